//! Triangle-mesh boundaries (design §10, `shape = "mesh"`): an OBJ or STL file read by `tobj`
//! or `stl_io`, and where a sphere touches it.
//!
//! **Candidates.** A voxel grid over the mesh (cells of `CELL` d0, coarser for a mesh so big
//! that they would exceed `MAX_CELLS`) lists, for each cell, every triangle within reach of
//! any sphere centred in it. A sphere's candidates are then one array lookup: none for the
//! many particles far from the surface, a few triangles near it, each first checked against
//! its plane. The grid lives in the mesh's own frame, so a moving or turning mesh needs no
//! rebuild.
//!
//! **One contact per touching feature.** A sphere on a flat surface made of many triangles is
//! within reach of several of them, but touches the surface once. The triangles are taken
//! nearest first; the nearest always touches. Another adds a contact unless its nearest point
//! is one already found (a shared edge or vertex), or lies on an edge or vertex across which a
//! neighbour is nearer (the surface goes on towards the sphere there). A concave corner keeps a
//! contact per face; a convex edge one contact.
//!
//! **Histories.** The contacts of one sphere are numbered by the direction of their normals
//! (sorted along a fixed direction), so a contact that slides from triangle to triangle keeps
//! its number, and with it its history slot ([`MESH_SLOTS`] per particle).

use super::Touch;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Triangle;
use rapier3d_f64::math::Vector;
use smallvec::SmallVec;
use std::path::Path;
use std::sync::Arc;

/// History slots per particle on one mesh: the contacts one sphere can have with it at once.
pub const MESH_SLOTS: usize = 4;

/// How far a sphere may move relative to a mesh before its list of nearby triangles
/// ([`NearTriangles`]) is made again, d0: the list holds every triangle within its radius
/// plus this, so it holds every one the sphere can touch until then.
pub const MESH_SKIN: f64 = 0.1;

/// Triangles a sphere's list holds at most; a sphere near more (a large one, a fine mesh)
/// searches the grid each step instead.
const NEAR_CAPACITY: usize = 16;

/// One sphere's nearby triangles on one mesh, kept from step to step: most spheres are far
/// from every triangle and then check only how far they have moved, and a sphere at the
/// wall tests the few triangles within its skin instead of its grid cell's list. What a
/// sphere touches does not depend on the list (its triangles are taken nearest first), so
/// results are the same with or without it.
#[derive(Debug, Clone, Copy)]
pub struct NearTriangles {
    /// Where the list was made (the mesh's frame), d0; NaN before the first.
    centre: Vector,
    /// The radius it was made for, d0.
    radius: f64,
    /// How many of `triangles` are listed, or `NEAR_CAPACITY + 1` for more than fit.
    len: u8,
    triangles: [u32; NEAR_CAPACITY],
}

impl Default for NearTriangles {
    fn default() -> Self {
        NearTriangles {
            centre: Vector::splat(f64::NAN),
            radius: f64::NAN,
            len: 0,
            triangles: [0; NEAR_CAPACITY],
        }
    }
}

/// Nearest points closer than this are one contact point, d0: a sphere's distinct contacts
/// with one surface are a fair part of its radius apart.
const SAME_POINT: f64 = 1e-7;

/// Edge of a candidate-grid cell, d0 (at most; see [`MAX_CELLS`]).
const CELL: f64 = 0.25;

/// Cells of the candidate grid at most (4 bytes each): a larger mesh gets larger cells.
const MAX_CELLS: f64 = 8e6;

/// Contacts are ordered by their normals' component along this (irrational, so no face of a
/// meshed box or cylinder is perpendicular to it).
const ORDER_DIRECTION: Vector =
    Vector::new(0.2672612419124244, 0.5345224838248488, 0.8017837257372732);

/// A triangle mesh in its own frame, with what the contact queries need.
#[derive(Debug)]
pub struct TriangleMesh {
    /// The file it was read from (for messages).
    pub file: String,
    /// Vertices, d0 (scaled and offset as the scene says).
    pub vertices: Vec<Vector>,
    /// Each triangle's vertex indices, wound with its normal towards the particles.
    pub triangles: Vec<[u32; 3]>,
    /// Each triangle's unit normal and the normal's dot with its first vertex (its plane).
    planes: Vec<(Vector, f64)>,
    /// Each triangle's three edge lines in its plane: the unit normal pointing out of the
    /// triangle and its dot with the edge (a point of the plane is inside when it is behind
    /// all three), so most near misses and every face contact need no closest-point search.
    edges: Vec<[(Vector, f64); 3]>,
    /// Each vertex's triangles.
    vertex_triangles: Vec<Vec<u32>>,
    /// The candidate grids, one per size of sphere the scene has (ascending radius).
    grids: Vec<CandidateGrid>,
    /// Whether the triangles face inwards: a container (closed or open like a tube), not an
    /// obstacle. Taken from the sign of the volume they wind about the vertices' centroid
    /// (for an open mesh, the volume of the cone each triangle makes with that point).
    faces_inwards: bool,
    /// Whether every edge is shared by exactly two triangles (a watertight surface, with no
    /// opening through which its inside reaches its outside).
    closed: bool,
    /// The side of the cells of the first grid that list no triangle, where one region
    /// decides it ([`TriangleMesh::encloses`]); made on the first call.
    free_cell_sides: std::sync::OnceLock<FreeCellSides>,
}

/// [`TriangleMesh::encloses`] read once for whole regions of the first grid's free cells
/// (those listing no triangle), one bit per cell.
#[derive(Debug)]
struct FreeCellSides {
    /// Whether the cell's region has one side: a region enclosed by listed cells, or any region
    /// of a closed mesh. An open mesh's region reaching the grid's edge may run through an
    /// opening (a tube's ends), so its cells are read point by point.
    decided: Vec<u64>,
    /// Whether the cell's region is on the particles' side.
    enclosed: Vec<u64>,
}

/// Whether bit `index` of `bits` is set.
#[inline]
fn bit(bits: &[u64], index: usize) -> bool {
    bits[index / 64] & (1 << (index % 64)) != 0
}

/// Sets bit `index` of `bits`.
fn set_bit(bits: &mut [u64], index: usize) {
    bits[index / 64] |= 1 << (index % 64);
}

/// A voxel grid listing, per cell, every triangle within reach of a sphere of radius up to
/// `radius` centred anywhere in the cell: the lowest cell corner, the cell edge, the cells per
/// axis, and each cell's triangles (those of cell c are `listed[starts[c]..starts[c + 1]]`).
#[derive(Debug)]
struct CandidateGrid {
    radius: f64,
    origin: Vector,
    cell: f64,
    inverse_cell: f64,
    cells: [i64; 3],
    starts: Vec<u32>,
    listed: Vec<u32>,
    /// One bit per cell: whether it lists any triangle. Most particles are far from the
    /// surface, and this bitmap is small enough to stay in cache where `starts` is not.
    occupied: Vec<u64>,
    /// Per cell: every point of it is in front of every plane of its triangles, so it holds
    /// any centre there (the guards' check is then one lookup).
    in_front: Vec<bool>,
}

/// The meshes read so far in this process, by file, size and time of change, scale, offset
/// and grid radius: a scene's boundaries are checked and built several times (validation, the
/// engine, the VTK surfaces), and a large mesh takes a while to read and grid.
type MeshKey = (
    std::path::PathBuf,
    u64,
    Option<std::time::SystemTime>,
    [u64; 4],
    Vec<u64>,
);
static READ_MESHES: std::sync::Mutex<Vec<(MeshKey, Arc<TriangleMesh>)>> =
    std::sync::Mutex::new(Vec::new());

impl TriangleMesh {
    /// [`TriangleMesh::read`], once per file and parameters in a process.
    pub fn read_shared(
        path: &Path,
        scale: f64,
        offset: Vector,
        grid_radii: &[f64],
    ) -> Result<Arc<TriangleMesh>, String> {
        let meta = std::fs::metadata(path).ok();
        let key: MeshKey = (
            path.to_owned(),
            meta.as_ref().map_or(0, |m| m.len()),
            meta.and_then(|m| m.modified().ok()),
            [scale, offset.x, offset.y, offset.z].map(f64::to_bits),
            grid_radii.iter().map(|r| r.to_bits()).collect(),
        );
        let mut read = READ_MESHES.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, mesh)) = read.iter().find(|(k, _)| *k == key) {
            return Ok(mesh.clone());
        }
        let mesh = Arc::new(TriangleMesh::read(path, scale, offset, grid_radii)?);
        read.push((key, mesh.clone()));
        Ok(mesh)
    }
}

impl PartialEq for TriangleMesh {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices && self.triangles == other.triangles
    }
}

impl TriangleMesh {
    /// Reads `path` (OBJ or STL, by extension), scales it by `scale` and moves it by `offset`,
    /// and builds a candidate grid for each radius of `grid_radii`. Errors name the file and
    /// what is wrong with it.
    pub fn read(
        path: &Path,
        scale: f64,
        offset: Vector,
        grid_radii: &[f64],
    ) -> Result<TriangleMesh, String> {
        let (vertices, triangles) = read_triangles(path)?;
        let vertices: Vec<Vector> = vertices.into_iter().map(|v| scale * v + offset).collect();
        TriangleMesh::new(path.display().to_string(), vertices, triangles, grid_radii)
    }

    /// The mesh of `vertices` and `triangles`, checked (finite vertices, triangles of three
    /// distinct in-range vertices and a non-zero area), with a candidate grid for spheres of
    /// each radius of `grid_radii` (of d0 / 2 when it is empty).
    pub fn new(
        file: String,
        vertices: Vec<Vector>,
        triangles: Vec<[u32; 3]>,
        grid_radii: &[f64],
    ) -> Result<TriangleMesh, String> {
        if let Some(k) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "{file}: vertex {} is not finite ({:?})",
                k + 1,
                vertices[k].to_array()
            ));
        }
        if triangles.is_empty() {
            return Err(format!("{file}: the mesh has no triangles"));
        }
        let mut vertex_triangles = vec![Vec::new(); vertices.len()];
        for (t, tri) in triangles.iter().enumerate() {
            if tri.iter().any(|&v| v as usize >= vertices.len()) {
                return Err(format!(
                    "{file}: triangle {} names a vertex beyond the {} there are",
                    t + 1,
                    vertices.len()
                ));
            }
            let [a, b, c] = tri.map(|v| vertices[v as usize]);
            let area = 0.5 * (b - a).cross(c - a).length();
            let size = (b - a).length().max((c - a).length());
            if area <= 1e-12 * size * size || size == 0.0 {
                return Err(format!(
                    "{file}: triangle {} (vertices {}, {}, {}) is degenerate (area {area:e}); remove it or fix its vertices",
                    t + 1,
                    tri[0] + 1,
                    tri[1] + 1,
                    tri[2] + 1
                ));
            }
            for &v in tri {
                vertex_triangles[v as usize].push(t as u32);
            }
        }
        let planes = (triangles.iter())
            .map(|tri| {
                let [a, b, c] = tri.map(|v| vertices[v as usize]);
                let n = (b - a).cross(c - a).normalize();
                (n, n.dot(a))
            })
            .collect();
        let edges = (triangles.iter().zip(&planes))
            .map(|(tri, &(n, _)): (&[u32; 3], &(Vector, f64))| {
                let corners = tri.map(|v| vertices[v as usize]);
                [0, 1, 2].map(|k| {
                    let (from, to) = (corners[k], corners[(k + 1) % 3]);
                    // Wound counter-clockwise about n: (to - from) x n points out.
                    let out = (to - from).cross(n).normalize();
                    (out, out.dot(from))
                })
            })
            .collect();
        let mut mesh = TriangleMesh {
            file,
            vertices,
            triangles,
            planes,
            edges,
            vertex_triangles,
            grids: Vec::new(),
            faces_inwards: false,
            closed: false,
            free_cell_sides: std::sync::OnceLock::new(),
        };
        let centroid =
            mesh.vertices.iter().fold(Vector::ZERO, |sum, &v| sum + v) / mesh.vertices.len() as f64;
        let wound_volume: f64 = (mesh.triangles.iter())
            .map(|tri| {
                let [a, b, c] = tri.map(|v| mesh.vertices[v as usize] - centroid);
                a.dot(b.cross(c)) / 6.0
            })
            .sum();
        // A flat or nearly flat mesh (a ramp) winds no volume: it bounds no space of its own.
        let (lo, hi) = vertex_box(&mesh.vertices);
        mesh.faces_inwards = wound_volume < -1e-9 * (hi - lo).length().powi(3);
        let mut edge_uses = std::collections::HashMap::<(u32, u32), u32>::new();
        for tri in &mesh.triangles {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                *edge_uses.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        mesh.closed = edge_uses.values().all(|&uses| uses == 2);
        check_winding(&mesh.file, &mesh.triangles, &edge_uses)?;
        let mut radii = grid_radii.to_vec();
        if radii.is_empty() {
            radii.push(0.5);
        }
        radii.sort_by(f64::total_cmp);
        radii.dedup();
        // Wide enough for a sphere's list of nearby triangles to come from one cell.
        mesh.grids = radii
            .into_iter()
            .map(|r| CandidateGrid::build(&mesh, r + MESH_SKIN))
            .collect();
        Ok(mesh)
    }

    fn triangle(&self, t: u32) -> Triangle {
        let [a, b, c] = self.triangles[t as usize].map(|v| self.vertices[v as usize]);
        Triangle::new(a, b, c)
    }

    /// The triangles a sphere of radius `a` centred at `x` may touch: the list of its cell in
    /// the finest grid built for spheres that large. A sphere larger than every grid's radius
    /// r has its nearest point to any triangle it touches within r of a point within a - r of
    /// its centre, so it takes the lists of every cell of the largest grid that near.
    #[inline]
    fn candidates(&self, x: Vector, a: f64) -> std::borrow::Cow<'_, [u32]> {
        if let Some(grid) = self.grids.iter().find(|g| a <= g.radius) {
            return std::borrow::Cow::Borrowed(grid.cell_list(grid.cell_of(x)));
        }
        let grid = self.grids.last().expect("a mesh has a grid");
        let spread = Vector::splat(a - grid.radius);
        let (c0, c1) = (grid.cell_of(x - spread), grid.cell_of(x + spread));
        let mut all = Vec::new();
        for i in c0[0]..=c1[0] {
            for j in c0[1]..=c1[1] {
                for k in c0[2]..=c1[2] {
                    all.extend_from_slice(grid.cell_list([i, j, k]));
                }
            }
        }
        all.sort_unstable();
        all.dedup();
        std::borrow::Cow::Owned(all)
    }

    /// Every contact of the sphere of centre `x` and radius `a` with the mesh (from the front
    /// of each triangle, or either side when `two_sided`), numbered by normal direction, at
    /// most [`MESH_SLOTS`] (the deepest).
    pub fn touches(&self, x: Vector, a: f64, two_sided: bool, emit: impl FnMut(Touch)) {
        self.touches_among(&self.candidates(x, a), x, a, two_sided, emit)
    }

    /// [`TriangleMesh::touches`], taking the candidates from the sphere's list `near`, made
    /// again when the sphere has moved more than [`MESH_SKIN`] since it was made.
    #[inline]
    pub fn touches_near(
        &self,
        x: Vector,
        a: f64,
        two_sided: bool,
        near: &mut NearTriangles,
        emit: impl FnMut(Touch),
    ) {
        // Written so that the NaN of a list never made fails it.
        let current =
            near.radius == a && (x - near.centre).length_squared() <= MESH_SKIN * MESH_SKIN;
        if !current {
            let reach = a + MESH_SKIN;
            let mut listed = 0;
            for &t in self.candidates(x, reach).iter() {
                if self.distance(t, x) < reach {
                    if listed < NEAR_CAPACITY {
                        near.triangles[listed] = t;
                    }
                    listed += 1;
                }
            }
            *near = NearTriangles {
                centre: x,
                radius: a,
                len: listed.min(NEAR_CAPACITY + 1) as u8,
                ..*near
            };
        }
        if near.len as usize > NEAR_CAPACITY {
            self.touches(x, a, two_sided, emit);
        } else if near.len > 0 {
            let listed = near.triangles;
            self.touches_among(&listed[..near.len as usize], x, a, two_sided, emit);
        }
    }

    /// The contacts of [`TriangleMesh::touches`] among the triangles `candidates` (a superset
    /// of those the sphere touches).
    #[inline]
    fn touches_among(
        &self,
        candidates: &[u32],
        x: Vector,
        a: f64,
        two_sided: bool,
        mut emit: impl FnMut(Touch),
    ) {
        if candidates.is_empty() {
            return;
        }
        // Every triangle within reach: (distance, triangle, nearest point), nearest first.
        let mut near: SmallVec<[(f64, u32, Vector); 8]> = SmallVec::new();
        for &t in candidates {
            if let Some((distance, q)) = self.nearest_within(t, x, a, two_sided) {
                near.push((distance, t, q));
            }
        }
        near.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
        let mut found: SmallVec<[Touch; MESH_SLOTS]> = SmallVec::new();
        for &(distance, t, q) in &near {
            // The same point seen from another triangle (a shared edge or vertex, or within
            // round-off of it) is one contact, the nearest triangle's.
            if found
                .iter()
                .any(|f| (f.point - q).length_squared() < SAME_POINT * SAME_POINT)
            {
                continue;
            }
            // On an edge or a vertex, a neighbour across it that is nearer means the surface
            // goes on towards the sphere there: no contact of its own.
            let shared = self.feature_vertices(t, q);
            if !found.is_empty() && !shared.is_empty() && !self.nearest_on(t, &shared, x, distance)
            {
                continue;
            }
            let normal = (x - q) / distance;
            found.push(Touch {
                facet: 0,
                overlap: a - distance,
                normal,
                point: q,
            });
            if found.len() == MESH_SLOTS {
                break;
            }
        }
        found.sort_by(|p, q| {
            p.normal
                .dot(ORDER_DIRECTION)
                .total_cmp(&q.normal.dot(ORDER_DIRECTION))
        });
        for (slot, touch) in found.into_iter().enumerate() {
            emit(Touch {
                facet: slot,
                ..touch
            });
        }
    }

    /// The nearest point of triangle `t` to `x` and its distance, when that is below `a` and
    /// `x` is on a touching side. The plane first (most candidates are further from it than
    /// the radius), then the edge lines: the triangle is convex, so its distance from the foot
    /// on the plane is at least the foot's distance beyond any edge line.
    #[inline]
    fn nearest_within(&self, t: u32, x: Vector, a: f64, two_sided: bool) -> Option<(f64, Vector)> {
        let (n, offset) = self.planes[t as usize];
        let height = n.dot(x) - offset;
        if height.abs() >= a || (!two_sided && height < 0.0) {
            return None;
        }
        let reach_sq = a * a - height * height;
        let (q, off_plane_sq) = self.nearest_in_plane(t, x - height * n, reach_sq)?;
        let distance = (height * height + off_plane_sq).sqrt();
        (distance < a && distance > 0.0).then_some((distance, q))
    }

    /// The distance from `x` to triangle `t`.
    fn distance(&self, t: u32, x: Vector) -> f64 {
        let (n, offset) = self.planes[t as usize];
        let height = n.dot(x) - offset;
        let (_, off_plane_sq) = self
            .nearest_in_plane(t, x - height * n, f64::INFINITY)
            .expect("any distance is within an infinite reach");
        (height * height + off_plane_sq).sqrt()
    }

    /// The point of triangle `t` nearest to `foot` (a point of its plane) and their squared
    /// distance, unless that is at least `reach_sq`. Inside all three edge lines the foot is
    /// its own nearest point; outside, the nearest point is on an edge the foot is beyond
    /// (the triangle is convex), the nearest of their clamped projections.
    #[inline]
    fn nearest_in_plane(&self, t: u32, foot: Vector, reach_sq: f64) -> Option<(Vector, f64)> {
        let edges = &self.edges[t as usize];
        let mut beyond = [0.0; 3];
        for k in 0..3 {
            let (out, edge) = edges[k];
            beyond[k] = out.dot(foot) - edge;
            if beyond[k] > 0.0 && beyond[k] * beyond[k] >= reach_sq {
                return None;
            }
        }
        if beyond.iter().all(|&b| b <= 0.0) {
            return Some((foot, 0.0));
        }
        let corners = self.triangles[t as usize].map(|v| self.vertices[v as usize]);
        let mut nearest = (foot, f64::INFINITY);
        for k in (0..3).filter(|&k| beyond[k] > 0.0) {
            let (from, to) = (corners[k], corners[(k + 1) % 3]);
            let along = to - from;
            let s = ((foot - from).dot(along) / along.length_squared()).clamp(0.0, 1.0);
            let q = from + s * along;
            let gap_sq = (foot - q).length_squared();
            if gap_sq < nearest.1 {
                nearest = (q, gap_sq);
            }
        }
        (nearest.1 < reach_sq).then_some(nearest)
    }

    /// The barycentric weights of the point `q` of triangle `t`'s plane (all positive inside
    /// it).
    fn weights(&self, t: u32, q: Vector) -> [f64; 3] {
        let tri = self.triangle(t);
        let n = (tri.b - tri.a).cross(tri.c - tri.a);
        let area = n.length_squared();
        [
            (tri.c - tri.b).cross(q - tri.b).dot(n) / area,
            (tri.a - tri.c).cross(q - tri.c).dot(n) / area,
            (tri.b - tri.a).cross(q - tri.a).dot(n) / area,
        ]
    }

    /// The vertices of triangle `t` whose edge or corner the point `q` of the triangle lies
    /// on (its barycentric weight above a round-off's), none when `q` is inside the face: the
    /// same point is then seen on the same feature from every triangle that shares it.
    fn feature_vertices(&self, t: u32, q: Vector) -> SmallVec<[u32; 3]> {
        let weights = self.weights(t, q);
        let mut on: SmallVec<[u32; 3]> = (0..3)
            .filter(|&k| weights[k] > 1e-10)
            .map(|k| self.triangles[t as usize][k])
            .collect();
        if on.len() == 3 {
            on.clear();
        }
        on
    }

    /// Whether no triangle sharing the vertices `shared` (an edge or a corner of triangle `t`,
    /// where its nearest point to `x` lies, at `distance`) is nearer to `x`. Strictly: near the
    /// foot of a flat surface the distance changes by less than any tolerance (1e-14 d0 at 1e-7
    /// d0 from it), and the nearest of equals has been taken already.
    fn nearest_on(&self, t: u32, shared: &[u32], x: Vector, distance: f64) -> bool {
        self.vertex_triangles[shared[0] as usize]
            .iter()
            .filter(|&&n| {
                n != t
                    && shared
                        .iter()
                        .all(|v| self.triangles[n as usize].contains(v))
            })
            .all(|&n| self.distance(n, x) >= distance)
    }

    /// The box of the vertices when the triangles face inwards (a container), None when they
    /// face outwards (an obstacle bounds no space of its own).
    pub fn container_bounds(&self) -> Option<(Vector, Vector)> {
        self.faces_inwards.then(|| vertex_box(&self.vertices))
    }

    /// The generalized winding number of the wound triangles about `x` (Jacobson, Kavan and
    /// Sorkine-Hornung, "Robust inside-outside segmentation using generalized winding
    /// numbers", SIGGRAPH 2013): the solid angle they subtend over 4 pi, signed by their
    /// normals (Van Oosterom and Strackee's formula per triangle, positive seen from behind).
    /// It is -1 inside a closed container (its normals face in), +1 inside a closed obstacle,
    /// 0 outside either, and in between for an open mesh, where a magnitude of one half marks
    /// the opening.
    pub fn winding_number(&self, x: Vector) -> f64 {
        let solid_angle: f64 = (self.triangles.iter())
            .map(|tri| {
                let [a, b, c] = tri.map(|v| self.vertices[v as usize] - x);
                let (la, lb, lc) = (a.length(), b.length(), c.length());
                let volume = a.dot(b.cross(c));
                let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
                2.0 * volume.atan2(den)
            })
            .sum();
        solid_angle / (4.0 * std::f64::consts::PI)
    }

    /// Whether `x` is in the space the mesh leaves to the particles, decided for the whole
    /// mesh (for `bnp prepare` and packing validation; the guards' [`TriangleMesh::holds`]
    /// looks only nearby): inside a container, outside an obstacle, anywhere for a two-sided
    /// mesh. Near the surface, the side of the nearest triangle when `x` is nearest to its
    /// face; otherwise the winding number against one half. Away from the surface that is
    /// read once per connected region of cells listing no triangle (no surface runs through
    /// one, so its side is the same throughout, up to an open mesh's opening).
    pub fn encloses(&self, x: Vector, two_sided: bool) -> bool {
        if two_sided {
            return true;
        }
        let grid = &self.grids[0];
        let c = grid.cell_of(x);
        let within = (0..3).all(|k| (0..grid.cells[k]).contains(&c[k]));
        if within && grid.occupied_cell(c).is_none() {
            let index = grid.cell_index(c);
            let sides = self.free_cell_sides.get_or_init(|| self.free_cell_sides());
            if bit(&sides.decided, index) {
                return bit(&sides.enclosed, index);
            }
            return self.winding_side(self.winding_number(x));
        }
        // The nearest triangle, when it is near enough to be in the cell's list for sure.
        let nearest = (grid.cell_list(c).iter())
            .map(|&t| (self.distance(t, x), t))
            .min_by(|p, q| p.0.total_cmp(&q.0))
            .filter(|&(distance, _)| distance <= grid.radius);
        if let Some((_, t)) = nearest {
            let (n, offset) = self.planes[t as usize];
            let height = n.dot(x) - offset;
            let foot = x - height * n;
            // On the closed face: at an edge, the side of either triangle sharing it.
            let on_face =
                (self.edges[t as usize].iter()).all(|&(out, e)| out.dot(foot) <= e + SAME_POINT);
            if height != 0.0 && on_face {
                return height > 0.0;
            }
        }
        self.winding_side(self.winding_number(x))
    }

    /// A hint for a point `x` refused as outside the particles' space: when the mesh is
    /// closed, wound as an obstacle (normals out) and `x` is inside it, the user most likely
    /// meant a container wound the other way.
    pub fn outward_winding_hint(&self, x: Vector, two_sided: bool) -> Option<String> {
        (self.closed && !two_sided && !self.faces_inwards && self.winding_number(x) > 0.5).then(
            || {
                format!(
                    "{} is a closed mesh wound as an obstacle (its normals point out), so it keeps particles outside it; to hold them inside, reverse the vertex order of every triangle (or flip the normals when exporting)",
                    self.file
                )
            },
        )
    }

    /// Whether a point of winding number `w` is on the particles' side.
    fn winding_side(&self, w: f64) -> bool {
        if self.faces_inwards {
            w < -0.5
        } else {
            w < 0.5
        }
    }

    /// The sides of the first grid's free cells: they split into regions connected through
    /// faces; a region decided by one side (see [`FreeCellSides::decided`]) takes the side of
    /// its mean winding number over a few of its cells' centres.
    fn free_cell_sides(&self) -> FreeCellSides {
        const SAMPLES: usize = 9;
        let grid = &self.grids[0];
        let total = grid.starts.len() - 1;
        let free = |index: usize| !bit(&grid.occupied, index);
        let mut seen = vec![false; total];
        let mut decided = vec![0u64; total.div_ceil(64)];
        let mut enclosed = vec![0u64; total.div_ceil(64)];
        let [ni, nj, nk] = grid.cells;
        let cell_of_index = |index: usize| {
            let index = index as i64;
            [index / (nj * nk), index / nk % nj, index % nk]
        };
        for start in 0..total {
            if seen[start] || !free(start) {
                continue;
            }
            seen[start] = true;
            let mut region = vec![start];
            let mut reaches_edge = false;
            let mut next = 0;
            while next < region.len() {
                let [i, j, k] = cell_of_index(region[next]);
                next += 1;
                for [di, dj, dk] in [
                    [1, 0, 0],
                    [-1, 0, 0],
                    [0, 1, 0],
                    [0, -1, 0],
                    [0, 0, 1],
                    [0, 0, -1],
                ] {
                    let (a, b, c) = (i + di, j + dj, k + dk);
                    if !((0..ni).contains(&a) && (0..nj).contains(&b) && (0..nk).contains(&c)) {
                        reaches_edge = true;
                        continue;
                    }
                    let neighbour = grid.cell_index([a, b, c]);
                    if !seen[neighbour] && free(neighbour) {
                        seen[neighbour] = true;
                        region.push(neighbour);
                    }
                }
            }
            if reaches_edge && !self.closed {
                continue;
            }
            let samples = SAMPLES.min(region.len());
            let mean = (0..samples)
                .map(|s| {
                    let cell = cell_of_index(region[s * region.len() / samples]).map(|c| c as f64);
                    let centre = Vector::from(cell) + Vector::splat(0.5);
                    self.winding_number(grid.origin + grid.cell * centre)
                })
                .sum::<f64>()
                / samples as f64;
            let side = self.winding_side(mean);
            for &index in &region {
                set_bit(&mut decided, index);
                if side {
                    set_bit(&mut enclosed, index);
                }
            }
        }
        FreeCellSides { decided, enclosed }
    }

    /// Whether `x` is on the particles' side (for the guards and packing checks): not right
    /// behind any nearby triangle (its foot on the triangle's plane inside the triangle, less
    /// than a grid cell's reach behind it), or anywhere for a two-sided mesh. In front of the
    /// surface every nearby plane is ahead, so most calls compute one dot product per
    /// candidate.
    pub fn holds(&self, x: Vector, two_sided: bool) -> bool {
        if two_sided {
            return true;
        }
        let grid = &self.grids[0];
        let c = grid.cell_of(x);
        if grid
            .occupied_cell(c)
            .is_none_or(|index| grid.in_front[index])
        {
            return true;
        }
        grid.cell_list(c).iter().all(|&t| {
            let (n, offset) = self.planes[t as usize];
            let height = n.dot(x) - offset;
            height >= 0.0 || self.weights(t, x - height * n).iter().any(|&w| w < 0.0)
        })
    }
}

impl CandidateGrid {
    /// Lists in each cell every triangle of `mesh` within reach of a sphere of radius
    /// `radius` centred anywhere in the cell. Cells are `CELL` d0, or half the radius for
    /// large spheres (their lists grow with the radius anyway), or larger for a mesh that
    /// would need more than `MAX_CELLS`.
    fn build(mesh: &TriangleMesh, radius: f64) -> CandidateGrid {
        let mut grid = CandidateGrid {
            radius,
            origin: Vector::ZERO,
            cell: CELL,
            inverse_cell: 1.0 / CELL,
            cells: [0; 3],
            starts: Vec::new(),
            listed: Vec::new(),
            occupied: Vec::new(),
            in_front: Vec::new(),
        };
        let (lo, hi) = vertex_box(&mesh.vertices);
        let reach_for = |cell: f64| 0.5 * cell * 3f64.sqrt() + radius + 1e-9;
        let volume = |cell: f64| (hi - lo + Vector::splat(2.0 * reach_for(cell))).element_product();
        let cell = CELL.max(0.5 * radius);
        grid.cell = cell.max((volume(cell) / MAX_CELLS).cbrt());
        grid.inverse_cell = 1.0 / grid.cell;
        let reach = reach_for(grid.cell);
        grid.origin = lo - Vector::splat(reach);
        let span = hi - lo + Vector::splat(2.0 * reach);
        grid.cells = [0, 1, 2].map(|k| (span[k] / grid.cell).ceil() as i64 + 1);
        // (cell, triangle) for every triangle within reach of a cell's centre, then grouped.
        let mut entries: Vec<(u32, u32)> = Vec::new();
        for t in 0..mesh.triangles.len() as u32 {
            let tri = mesh.triangle(t);
            let (tlo, thi) = (
                tri.a.min(tri.b).min(tri.c) - Vector::splat(reach),
                tri.a.max(tri.b).max(tri.c) + Vector::splat(reach),
            );
            let (c0, c1) = (grid.cell_of(tlo), grid.cell_of(thi));
            for i in c0[0].max(0)..=c1[0].min(grid.cells[0] - 1) {
                for j in c0[1].max(0)..=c1[1].min(grid.cells[1] - 1) {
                    for k in c0[2].max(0)..=c1[2].min(grid.cells[2] - 1) {
                        let centre = grid.origin
                            + grid.cell
                                * (Vector::new(i as f64, j as f64, k as f64) + Vector::splat(0.5));
                        if tri.distance_to_local_point(centre, true) <= reach {
                            entries.push((grid.cell_index([i, j, k]) as u32, t));
                        }
                    }
                }
            }
        }
        entries.sort_unstable();
        let total = (grid.cells[0] * grid.cells[1] * grid.cells[2]) as usize;
        grid.starts = vec![0; total + 1];
        for &(c, _) in &entries {
            grid.starts[c as usize + 1] += 1;
        }
        for c in 0..total {
            grid.starts[c + 1] += grid.starts[c];
        }
        grid.listed = entries.into_iter().map(|(_, t)| t).collect();
        grid.occupied = vec![0; total.div_ceil(64)];
        for c in (0..total).filter(|&c| grid.starts[c + 1] > grid.starts[c]) {
            set_bit(&mut grid.occupied, c);
        }
        grid.in_front = (0..total)
            .map(|c| {
                let (i, j, k) = (
                    c as i64 / (grid.cells[1] * grid.cells[2]),
                    c as i64 / grid.cells[2] % grid.cells[1],
                    c as i64 % grid.cells[2],
                );
                let corner = grid.origin + grid.cell * Vector::new(i as f64, j as f64, k as f64);
                let list = &grid.listed[grid.starts[c] as usize..grid.starts[c + 1] as usize];
                list.iter().all(|&t| {
                    let (n, offset) = mesh.planes[t as usize];
                    (0..8).all(|bits| {
                        let d = Vector::new(
                            (bits & 1) as f64,
                            (bits >> 1 & 1) as f64,
                            (bits >> 2) as f64,
                        );
                        n.dot(corner + grid.cell * d) >= offset
                    })
                })
            })
            .collect();
        grid
    }

    /// The cell of `x` (-1 on an axis where it lies before the grid). Truncation, not
    /// `floor`: without SSE4.1 `floor` is a library call, and this runs for every particle on
    /// every step.
    #[inline]
    fn cell_of(&self, x: Vector) -> [i64; 3] {
        let c = (x - self.origin) * self.inverse_cell;
        let cell = |v: f64| if v < 0.0 { -1 } else { v as i64 };
        [cell(c.x), cell(c.y), cell(c.z)]
    }

    fn cell_index(&self, c: [i64; 3]) -> usize {
        ((c[0] * self.cells[1] + c[1]) * self.cells[2] + c[2]) as usize
    }

    /// The index of cell `c` when it lists any triangle.
    #[inline]
    fn occupied_cell(&self, c: [i64; 3]) -> Option<usize> {
        if (0..3).any(|k| c[k] < 0 || c[k] >= self.cells[k]) {
            return None;
        }
        let index = self.cell_index(c);
        bit(&self.occupied, index).then_some(index)
    }

    /// The triangles of cell `c` (none outside the grid).
    #[inline]
    fn cell_list(&self, c: [i64; 3]) -> &[u32] {
        match self.occupied_cell(c) {
            Some(index) => {
                &self.listed[self.starts[index] as usize..self.starts[index + 1] as usize]
            }
            None => &[],
        }
    }
}

/// Two triangles that share an edge must run along it in opposite directions (each wound
/// counter-clockwise about its own normal, both normals on the same side of the surface);
/// the same direction means one of them faces the other way, and grains behind it would be
/// pushed through it. Edges of more than two triangles (non-manifold) are not checked.
fn check_winding(
    file: &str,
    triangles: &[[u32; 3]],
    edge_uses: &std::collections::HashMap<(u32, u32), u32>,
) -> Result<(), String> {
    let mut along = std::collections::HashMap::<(u32, u32), usize>::new();
    for (t, tri) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if edge_uses[&(a.min(b), a.max(b))] != 2 {
                continue;
            }
            if let Some(other) = along.insert((a, b), t) {
                return Err(format!(
                    "{file}: triangles {} and {} both run from vertex {} to vertex {} along the edge they share, so they face opposite ways; reverse the vertex order of the one that faces the wrong way, or export the mesh with consistent normals",
                    other + 1,
                    t + 1,
                    a + 1,
                    b + 1
                ));
            }
        }
    }
    Ok(())
}

/// The smallest box holding `vertices`.
fn vertex_box(vertices: &[Vector]) -> (Vector, Vector) {
    vertices.iter().fold(
        (
            Vector::splat(f64::INFINITY),
            Vector::splat(f64::NEG_INFINITY),
        ),
        |(lo, hi), &v| (lo.min(v), hi.max(v)),
    )
}

/// The vertices and triangles of an OBJ or STL file (by its extension), as written in it;
/// errors name the file and what is wrong.
pub fn read_triangles(path: &Path) -> Result<(Vec<Vector>, Vec<[u32; 3]>), String> {
    let file = path.display().to_string();
    if !path.is_file() {
        return Err(format!(
            "{file}: no such file; `file` is relative to the scene file's directory"
        ));
    }
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match extension.as_deref() {
        Some("obj") => read_obj(path),
        Some("stl") => read_stl(path),
        _ => Err(format!("{file}: a mesh file must end in .obj or .stl")),
    }
}

fn read_obj(path: &Path) -> Result<(Vec<Vector>, Vec<[u32; 3]>), String> {
    let file = path.display();
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(path, &options)
        .map_err(|e| format!("{file}: cannot read the OBJ file: {e}"))?;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for model in models {
        let m = model.mesh;
        let first = vertices.len() as u32;
        vertices.extend(m.positions.chunks(3).map(|p| Vector::new(p[0], p[1], p[2])));
        triangles.extend(
            m.indices
                .chunks(3)
                .map(|t| [first + t[0], first + t[1], first + t[2]]),
        );
    }
    Ok((vertices, triangles))
}

fn read_stl(path: &Path) -> Result<(Vec<Vector>, Vec<[u32; 3]>), String> {
    let file = path.display();
    let mut reader =
        std::fs::File::open(path).map_err(|e| format!("{file}: cannot open the STL file: {e}"))?;
    let mesh = stl_io::read_stl(&mut reader)
        .map_err(|e| format!("{file}: cannot read the STL file: {e}"))?;
    let vertices = mesh
        .vertices
        .iter()
        .map(|v| Vector::new(v[0] as f64, v[1] as f64, v[2] as f64))
        .collect();
    let triangles = mesh
        .faces
        .iter()
        .map(|f| f.vertices.map(|v| v as u32))
        .collect();
    Ok((vertices, triangles))
}
