//! Triangle-mesh boundaries (design §10, `shape = "mesh"`): an OBJ or STL file read by `tobj`
//! or `stl_io`, and where a sphere touches it.
//!
//! **Candidates.** A voxel grid over the mesh (cells of [`CELL`] d0) lists, for each cell,
//! every triangle within reach of any sphere centred in it. A sphere's candidates are then one
//! lookup: none for the many particles far from the surface, a few triangles near it. The grid
//! lives in the mesh's own frame, so a moving or turning mesh needs no rebuild.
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
use std::collections::HashMap;
use std::path::Path;

/// History slots per particle on one mesh: the contacts one sphere can have with it at once.
pub const MESH_SLOTS: usize = 4;

/// Nearest points closer than this are one contact point, d0: a sphere's distinct contacts
/// with one surface are a fair part of its radius apart.
const SAME_POINT: f64 = 1e-7;

/// Edge of a candidate-grid cell, d0.
const CELL: f64 = 1.0;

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
    /// Each vertex's triangles.
    vertex_triangles: Vec<Vec<u32>>,
    /// The candidate grid: the lowest cell corner, the cells per axis, and each non-empty
    /// cell's triangles.
    origin: Vector,
    cells: [i64; 3],
    grid: HashMap<[i64; 3], Vec<u32>>,
}

impl PartialEq for TriangleMesh {
    fn eq(&self, other: &Self) -> bool {
        self.vertices == other.vertices && self.triangles == other.triangles
    }
}

impl TriangleMesh {
    /// Reads `path` (OBJ or STL, by extension), scales it by `scale` and moves it by `offset`,
    /// and builds the candidate grid for spheres of radius up to `max_radius`. Errors name
    /// the file and what is wrong with it.
    pub fn read(
        path: &Path,
        scale: f64,
        offset: Vector,
        max_radius: f64,
    ) -> Result<TriangleMesh, String> {
        let file = path.display().to_string();
        let extension = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        let (vertices, triangles) = match extension.as_deref() {
            Some("obj") => read_obj(path)?,
            Some("stl") => read_stl(path)?,
            _ => return Err(format!("{file}: a mesh file must end in .obj or .stl")),
        };
        let vertices: Vec<Vector> = vertices.into_iter().map(|v| scale * v + offset).collect();
        TriangleMesh::new(file, vertices, triangles, max_radius)
    }

    /// The mesh of `vertices` and `triangles`, checked (finite vertices, triangles of three
    /// distinct in-range vertices and a non-zero area), with its candidate grid for spheres of
    /// radius up to `max_radius`.
    pub fn new(
        file: String,
        vertices: Vec<Vector>,
        triangles: Vec<[u32; 3]>,
        max_radius: f64,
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
        let mut mesh = TriangleMesh {
            file,
            vertices,
            triangles,
            vertex_triangles,
            origin: Vector::ZERO,
            cells: [0; 3],
            grid: HashMap::new(),
        };
        mesh.build_grid(max_radius);
        Ok(mesh)
    }

    fn triangle(&self, t: u32) -> Triangle {
        let [a, b, c] = self.triangles[t as usize].map(|v| self.vertices[v as usize]);
        Triangle::new(a, b, c)
    }

    /// Lists in each cell every triangle within reach of a sphere of radius up to
    /// `max_radius` centred anywhere in the cell.
    fn build_grid(&mut self, max_radius: f64) {
        let reach = 0.5 * CELL * 3f64.sqrt() + max_radius + 1e-9;
        let (lo, hi) = self.vertices.iter().fold(
            (
                Vector::splat(f64::INFINITY),
                Vector::splat(f64::NEG_INFINITY),
            ),
            |(lo, hi), &v| (lo.min(v), hi.max(v)),
        );
        self.origin = lo - Vector::splat(reach);
        let span = hi - lo + Vector::splat(2.0 * reach);
        self.cells = [0, 1, 2].map(|k| (span[k] / CELL).ceil() as i64 + 1);
        for t in 0..self.triangles.len() as u32 {
            let tri = self.triangle(t);
            let (tlo, thi) = (
                tri.a.min(tri.b).min(tri.c) - Vector::splat(reach),
                tri.a.max(tri.b).max(tri.c) + Vector::splat(reach),
            );
            let (c0, c1) = (self.cell_of(tlo), self.cell_of(thi));
            for i in c0[0]..=c1[0] {
                for j in c0[1]..=c1[1] {
                    for k in c0[2]..=c1[2] {
                        let centre = self.origin
                            + CELL
                                * (Vector::new(i as f64, j as f64, k as f64) + Vector::splat(0.5));
                        if tri.distance_to_local_point(centre, true) <= reach {
                            self.grid.entry([i, j, k]).or_default().push(t);
                        }
                    }
                }
            }
        }
    }

    fn cell_of(&self, x: Vector) -> [i64; 3] {
        let c = (x - self.origin) / CELL;
        [c.x.floor() as i64, c.y.floor() as i64, c.z.floor() as i64]
    }

    /// The triangles a sphere centred at `x` may touch.
    #[inline]
    fn candidates(&self, x: Vector) -> &[u32] {
        let c = self.cell_of(x);
        if (0..3).any(|k| c[k] < 0 || c[k] >= self.cells[k]) {
            return &[];
        }
        self.grid.get(&c).map_or(&[], Vec::as_slice)
    }

    /// The unit normal of triangle `t` (its winding's, towards the particles).
    fn normal(&self, t: u32) -> Vector {
        let tri = self.triangle(t);
        (tri.b - tri.a).cross(tri.c - tri.a).normalize()
    }

    /// Every contact of the sphere of centre `x` and radius `a` with the mesh (from the front
    /// of each triangle, or either side when `two_sided`), numbered by normal direction, at
    /// most [`MESH_SLOTS`] (the deepest).
    pub fn touches(&self, x: Vector, a: f64, two_sided: bool, mut emit: impl FnMut(Touch)) {
        let candidates = self.candidates(x);
        if candidates.is_empty() {
            return;
        }
        // Every triangle within reach: (distance, triangle, nearest point), nearest first.
        let mut near: Vec<(f64, u32, Vector)> = Vec::new();
        for &t in candidates {
            let q = self.triangle(t).project_local_point(x, true).point;
            let distance = (x - q).length();
            if distance < a && distance > 0.0 && (two_sided || (x - q).dot(self.normal(t)) >= 0.0) {
                near.push((distance, t, q));
            }
        }
        near.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
        let mut found: Vec<Touch> = Vec::new();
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

    /// The vertices of triangle `t` whose edge or corner the point `q` of the triangle lies
    /// on (its barycentric weight above a round-off's), none when `q` is inside the face: the
    /// same point is then seen on the same feature from every triangle that shares it.
    fn feature_vertices(&self, t: u32, q: Vector) -> Vec<u32> {
        let tri = self.triangle(t);
        let n = (tri.b - tri.a).cross(tri.c - tri.a);
        let area = n.length_squared();
        let weights = [
            (tri.c - tri.b).cross(q - tri.b).dot(n) / area,
            (tri.a - tri.c).cross(q - tri.c).dot(n) / area,
            (tri.b - tri.a).cross(q - tri.a).dot(n) / area,
        ];
        let on: Vec<u32> = (0..3)
            .filter(|&k| weights[k] > 1e-10)
            .map(|k| self.triangles[t as usize][k])
            .collect();
        if on.len() == 3 {
            Vec::new()
        } else {
            on
        }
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
            .all(|&n| self.triangle(n).distance_to_local_point(x, true) >= distance)
    }

    /// Whether `x` is on the particles' side: in front of the nearest triangle, or far from
    /// the surface (no candidate), or anywhere for a two-sided mesh.
    pub fn holds(&self, x: Vector, two_sided: bool) -> bool {
        if two_sided {
            return true;
        }
        let nearest = self.candidates(x).iter().map(|&t| {
            let tri = self.triangle(t);
            let q = tri.project_local_point(x, true).point;
            ((x - q).length(), t, q)
        });
        match nearest.min_by(|p, q| p.0.total_cmp(&q.0)) {
            None => true,
            Some((_, t, q)) => (x - q).dot(self.normal(t)) >= 0.0,
        }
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
        vertices.extend(
            m.positions
                .chunks(3)
                .map(|p| Vector::new(p[0], p[1], p[2])),
        );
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
