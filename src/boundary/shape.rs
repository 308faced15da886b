//! The analytic shapes of design §10 and where a sphere touches them. A shape is given in its
//! own frame (the boundary's motion moves that frame); a contact is an overlap, the unit
//! normal from the surface towards the sphere's centre, and the contact point on the surface.
//!
//! A shape is made of facets (a box's six faces, a tube's lateral surface and its two rims):
//! a sphere may touch several facets of one shape at once (a box's corner), and each facet
//! contact keeps its own tangential history.

use super::Each;
use rapier3d_f64::math::Vector;

/// Where a sphere touches one facet of a shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// Which facet (index below [`Shape::facets`]).
    pub facet: usize,
    /// a - distance from the centre to the facet, d0 (> 0).
    pub overlap: f64,
    /// Unit normal from the surface towards the sphere's centre.
    pub normal: Vector,
    /// The nearest point of the facet, d0.
    pub point: Vector,
}

/// One rigid shape, in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// The half-space behind a plane: the particles are on the side `normal` points to.
    Plane {
        /// A point of the plane, d0.
        point: Vector,
        /// Unit normal, towards the particles.
        normal: Vector,
    },
    /// A flat disk, touched from either side and on its rims; an annulus with a hole (a
    /// silo's floor and its orifice).
    Disk {
        /// Centre, d0.
        center: Vector,
        /// Unit normal.
        normal: Vector,
        /// Radius, d0.
        radius: f64,
        /// Radius of the central hole, d0 (0: none).
        hole: f64,
    },
    /// A cylinder about `axis` through `center`: infinite, or an open tube of `length`
    /// (lateral surface and its two rim circles). `inside`: the particles are within it.
    Cylinder {
        /// A point of the axis (the tube's middle), d0.
        center: Vector,
        /// Unit axis.
        axis: Vector,
        /// Radius, d0.
        radius: f64,
        /// Length of the tube, d0 (None: infinite).
        length: Option<f64>,
        /// Whether the particles are inside it.
        inside: bool,
    },
    /// An axis-aligned box of full edges `size`, closed on its six faces.
    Box {
        /// Centre, d0.
        center: Vector,
        /// Edge lengths along x, y, z, d0.
        size: Vector,
        /// Whether the particles are inside it.
        inside: bool,
    },
    /// An open frustum tube about `axis` (from the bottom circle to the top one).
    Cone {
        /// The middle of the axis between the two circles, d0.
        center: Vector,
        /// Unit axis, from the bottom circle to the top one.
        axis: Vector,
        /// Radius of the bottom circle, d0.
        radius_bottom: f64,
        /// Radius of the top circle, d0.
        radius_top: f64,
        /// Distance between the circles, d0.
        length: f64,
        /// Whether the particles are inside it.
        inside: bool,
    },
    /// A triangle mesh (`mesh::TriangleMesh`), moved by `offset`.
    Mesh {
        /// The triangles, in the mesh's own frame, shared by every placed copy.
        mesh: std::sync::Arc<super::mesh::TriangleMesh>,
        /// Where the mesh's frame is, d0 (a translating boundary's placement).
        offset: Vector,
        /// Touched from both sides, not only its front.
        two_sided: bool,
    },
    /// A sphere: an obstacle (`inside` false) or a spherical container.
    Sphere {
        /// Centre, d0.
        center: Vector,
        /// Radius, d0.
        radius: f64,
        /// Whether the particles are inside it.
        inside: bool,
    },
}

/// A contact with the point `q` of a facet when the centre `x` is within `a` of it, the normal
/// from `q` towards `x` (an edge or rim: the nearest point is a curve, not a face).
#[inline]
fn touch_point(facet: usize, x: Vector, a: f64, q: Vector) -> Option<Touch> {
    let d = x - q;
    let distance_sq = d.length_squared();
    if distance_sq >= a * a || distance_sq == 0.0 {
        return None;
    }
    let distance = distance_sq.sqrt();
    Some(Touch {
        facet,
        overlap: a - distance,
        normal: d / distance,
        point: q,
    })
}

/// A contact with a face whose signed distance from the centre (towards the particles'
/// side) is `distance` along the unit `normal`.
#[inline]
fn touch_face(facet: usize, x: Vector, a: f64, distance: f64, normal: Vector) -> Option<Touch> {
    (distance < a).then(|| Touch {
        facet,
        overlap: a - distance,
        normal,
        point: x - distance * normal,
    })
}

/// `v` split along the unit `axis`: (component along it, the perpendicular rest).
fn split(v: Vector, axis: Vector) -> (f64, Vector) {
    let s = v.dot(axis);
    (s, v - s * axis)
}

/// A unit vector perpendicular to the unit `axis` (for a centre exactly on the axis).
fn any_perpendicular(axis: Vector) -> Vector {
    axis.any_orthonormal_vector()
}

impl Shape {
    /// The shape translated by `d` (a boundary frame that only translates is placed into the
    /// world once per step, so its contacts need no change of frame).
    pub fn moved_by(&self, d: Vector) -> Shape {
        let mut moved = self.clone();
        match &mut moved {
            Shape::Plane { point, .. } => *point += d,
            Shape::Disk { center, .. }
            | Shape::Cylinder { center, .. }
            | Shape::Box { center, .. }
            | Shape::Cone { center, .. }
            | Shape::Sphere { center, .. } => *center += d,
            Shape::Mesh { offset, .. } => *offset += d,
        }
        moved
    }

    /// Number of facets, each with its own contact history.
    pub fn facets(&self) -> usize {
        match self {
            Shape::Plane { .. } | Shape::Disk { .. } | Shape::Sphere { .. } => 1,
            Shape::Cylinder { length: None, .. } => 1,
            Shape::Cylinder { .. } | Shape::Cone { .. } => 3,
            Shape::Box { inside: true, .. } => 6,
            Shape::Box { inside: false, .. } => 1,
            Shape::Mesh { .. } => super::mesh::MESH_SLOTS,
        }
    }

    /// Every facet the sphere of centre `x` and radius `a` touches, in facet order.
    pub fn touches(&self, x: Vector, a: f64, out: &mut impl Extend<Touch>) {
        self.touches_of_each(|_| x, &[a], |_, touch| out.extend(Some(touch)));
    }

    /// Every facet each sphere `k` (centre `centre(k)`, radius `radii[k]`) touches, in sphere
    /// and facet order, handed to `emit(k, touch)`. The particle pass asks this for a chunk
    /// of particles at a time: the shape's kind is decided once per chunk, not per sphere.
    #[inline(always)]
    pub fn touches_of_each(
        &self,
        centre: impl Fn(usize) -> Vector,
        radii: &[f64],
        emit: impl FnMut(usize, Touch),
    ) {
        self.touches_of_each_near(centre, radii, &mut [], emit)
    }

    /// [`Shape::touches_of_each`], with each sphere's list of nearby mesh triangles kept in
    /// `near` from step to step (one per sphere; unused by the analytic shapes, and a mesh
    /// searches its grid when `near` is empty).
    #[inline(always)]
    pub fn touches_of_each_near(
        &self,
        centre: impl Fn(usize) -> Vector,
        radii: &[f64],
        near: &mut [super::mesh::NearTriangles],
        mut emit: impl FnMut(usize, Touch),
    ) {
        // The loop over the spheres, inside each kind's arm.
        macro_rules! each_sphere {
            (|$x:ident, $a:ident, $out:ident| $body:block) => {
                each_sphere!(|_k, $x, $a, $out| $body)
            };
            (|$k:ident, $x:ident, $a:ident, $out:ident| $body:block) => {
                for ($k, &$a) in radii.iter().enumerate() {
                    let $x = centre($k);
                    let $out = &mut Each(|touch| emit($k, touch));
                    $body
                }
            };
        }
        match *self {
            Shape::Plane { point, normal } => each_sphere!(|x, a, out| {
                out.extend(touch_face(0, x, a, (x - point).dot(normal), normal))
            }),
            Shape::Disk {
                center,
                normal,
                radius,
                hole,
            } => each_sphere!(|x, a, out| {
                let (s, radial) = split(x - center, normal);
                let rho = radial.length();
                if rho > radius {
                    let q = center + radius * (radial / rho);
                    out.extend(touch_point(0, x, a, q));
                } else if rho >= hole {
                    let side = if s < 0.0 { -normal } else { normal };
                    out.extend(touch_face(0, x, a, s.abs(), side));
                } else {
                    // Over the hole: the nearest point is on its rim.
                    let outward = if rho > 0.0 {
                        radial / rho
                    } else {
                        any_perpendicular(normal)
                    };
                    out.extend(touch_point(0, x, a, center + hole * outward));
                }
            }),
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
                inside,
            } => each_sphere!(|x, a, out| {
                let (s, radial) = split(x - center, axis);
                let half = length.map_or(f64::INFINITY, |l| 0.5 * l);
                if s.abs() <= half {
                    // The lateral surface. hypot is costly and most particles are far from a
                    // container's wall: it is evaluated only where the cheap squared radius
                    // cannot rule a contact out (the margin is far above round-off).
                    let inner = radius - a;
                    if inside
                        && inner > 0.0
                        && radial.length_squared() < inner * inner * (1.0 - 1e-9)
                    {
                        continue;
                    }
                    let rho = radial.x.hypot(radial.y).hypot(radial.z);
                    let outward = if rho > 0.0 {
                        radial / rho
                    } else {
                        any_perpendicular(axis)
                    };
                    // The overlap and normal as the paper container's wall has always computed
                    // them (bitwise: + ZERO turns the normal's -0 along the axis into +0).
                    let (overlap, normal) = if inside {
                        (rho + a - radius, -outward + Vector::ZERO)
                    } else {
                        (radius + a - rho, outward)
                    };
                    if overlap > 0.0 {
                        out.extend(Some(Touch {
                            facet: 0,
                            overlap,
                            normal,
                            point: x - (a - overlap) * normal,
                        }));
                    }
                } else {
                    let rho = radial.length();
                    let outward = if rho > 0.0 {
                        radial / rho
                    } else {
                        any_perpendicular(axis)
                    };
                    let (facet, end) = if s > 0.0 { (2, half) } else { (1, -half) };
                    let q = center + end * axis + radius * outward;
                    out.extend(touch_point(facet, x, a, q));
                }
            }),
            Shape::Box {
                center,
                size,
                inside: true,
            } => each_sphere!(|x, a, out| {
                let d = x - center;
                let half = 0.5 * size;
                for (k, axis) in [Vector::X, Vector::Y, Vector::Z].into_iter().enumerate() {
                    let (along, half_k) = (d.dot(axis), half.dot(axis));
                    out.extend(touch_face(2 * k, x, a, along + half_k, axis));
                    out.extend(touch_face(2 * k + 1, x, a, half_k - along, -axis));
                }
            }),
            Shape::Box {
                center,
                size,
                inside: false,
            } => each_sphere!(|x, a, out| {
                let half = 0.5 * size;
                let d = x - center;
                let nearest = d.clamp(-half, half);
                if nearest == d {
                    // The centre is inside the obstacle: push out through the nearest face.
                    let gaps = half - d.abs();
                    let k = if gaps.x <= gaps.y && gaps.x <= gaps.z {
                        0
                    } else if gaps.y <= gaps.z {
                        1
                    } else {
                        2
                    };
                    let axis = [Vector::X, Vector::Y, Vector::Z][k];
                    let sign = if d.dot(axis) < 0.0 { -1.0 } else { 1.0 };
                    out.extend(touch_face(0, x, a, -gaps.dot(axis), sign * axis));
                } else {
                    out.extend(touch_point(0, x, a, center + nearest));
                }
            }),
            Shape::Cone {
                center,
                axis,
                radius_bottom,
                radius_top,
                length,
                inside,
            } => each_sphere!(|x, a, out| {
                let (s, radial) = split(x - center, axis);
                let rho = radial.length();
                let outward = if rho > 0.0 {
                    radial / rho
                } else {
                    any_perpendicular(axis)
                };
                // In the plane of the axis and the centre: the generatrix from the bottom
                // rim (-L/2, R_b) to the top one (L/2, R_t); the nearest point on it.
                let (p0, p1) = ((-0.5 * length, radius_bottom), (0.5 * length, radius_top));
                let (ex, ey) = (p1.0 - p0.0, p1.1 - p0.1);
                let u = ((s - p0.0) * ex + (rho - p0.1) * ey) / (ex * ex + ey * ey);
                let (facet, u) = if u < 0.0 {
                    (1, 0.0)
                } else if u > 1.0 {
                    (2, 1.0)
                } else {
                    (0, u)
                };
                let (qs, qr) = (p0.0 + u * ex, p0.1 + u * ey);
                let q = center + qs * axis + qr * outward;
                if facet != 0 {
                    out.extend(touch_point(facet, x, a, q));
                } else {
                    // The generatrix's normal in the (s, rho) plane, away from the axis.
                    let length_e = (ex * ex + ey * ey).sqrt();
                    let (ns, nr) = (-ey / length_e, ex / length_e);
                    let outer = ns * axis + nr * outward;
                    let normal = if inside { -outer } else { outer };
                    let distance = (x - q).dot(normal);
                    out.extend(touch_face(0, x, a, distance, normal));
                }
            }),
            Shape::Sphere {
                center,
                radius,
                inside,
            } => each_sphere!(|x, a, out| {
                let d = x - center;
                let r = d.length();
                let outward = if r > 0.0 { d / r } else { Vector::Z };
                let (distance, normal) = if inside {
                    (radius - r, -outward)
                } else {
                    (r - radius, outward)
                };
                out.extend(touch_face(0, x, a, distance, normal));
            }),
            Shape::Mesh {
                ref mesh,
                offset,
                two_sided,
            } => {
                let cached = near.len() == radii.len();
                each_sphere!(|k, x, a, out| {
                    let moved = |touch: Touch| {
                        out.extend(Some(Touch {
                            point: touch.point + offset,
                            ..touch
                        }))
                    };
                    if cached {
                        mesh.touches_near(x - offset, a, two_sided, &mut near[k], moved);
                    } else {
                        mesh.touches(x - offset, a, two_sided, moved);
                    }
                })
            }
        }
    }

    /// A box holding the space the shape leaves to the particles (±infinity where it does not
    /// bound it): what `bnp prepare` fills, intersected over a scene's boundaries. Only
    /// containers bound it: a plane along its normal when that is a coordinate axis, a closed
    /// box, an inside tube or cone across its axis (and along it when finite), an inside
    /// sphere, a one-sided mesh that faces inwards.
    pub fn inside_bounds(&self) -> (Vector, Vector) {
        let unbounded = (
            Vector::splat(f64::NEG_INFINITY),
            Vector::splat(f64::INFINITY),
        );
        // Half-extents of a circle of radius r about the unit `axis`, per coordinate.
        let circle =
            |axis: Vector, r: f64| r * (Vector::ONE - axis * axis).max(Vector::ZERO).map(f64::sqrt);
        match *self {
            Shape::Plane { point, normal } => {
                let (mut lo, mut hi) = unbounded;
                for k in 0..3 {
                    if normal[k] == 1.0 {
                        lo[k] = point[k];
                    } else if normal[k] == -1.0 {
                        hi[k] = point[k];
                    }
                }
                (lo, hi)
            }
            Shape::Box {
                center,
                size,
                inside: true,
            } => (center - 0.5 * size, center + 0.5 * size),
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
                inside: true,
            } => {
                // An endless tube bounds only the coordinates it is not along.
                let along = axis.abs().map(|c| match length {
                    _ if c == 0.0 => 0.0,
                    None => f64::INFINITY,
                    Some(l) => 0.5 * l * c,
                });
                let reach = circle(axis, radius) + along;
                (center - reach, center + reach)
            }
            Shape::Cone {
                center,
                axis,
                radius_bottom,
                radius_top,
                length,
                inside: true,
            } => {
                let reach = circle(axis, radius_bottom.max(radius_top)) + 0.5 * length * axis.abs();
                (center - reach, center + reach)
            }
            Shape::Sphere {
                center,
                radius,
                inside: true,
            } => (
                center - Vector::splat(radius),
                center + Vector::splat(radius),
            ),
            Shape::Mesh {
                ref mesh,
                offset,
                two_sided: false,
            } => mesh
                .container_bounds()
                .map_or(unbounded, |(lo, hi)| (lo + offset, hi + offset)),
            _ => unbounded,
        }
    }

    /// Whether the shape is a finite tube the particles are inside (a cylinder with a length,
    /// a cone): its ends bound nothing, so tubes placed end to end make one container.
    pub fn is_open_tube(&self) -> bool {
        matches!(
            *self,
            Shape::Cylinder {
                length: Some(_),
                inside: true,
                ..
            } | Shape::Cone { inside: true, .. }
        )
    }

    /// Whether `x` is in the space the shape leaves to the particles, decided for the whole
    /// shape: [`Shape::holds`] except for a mesh, whose `holds` looks only at its nearby
    /// triangles (enough for the guards, which see particles that were inside a step ago) and
    /// which here is read by [`super::mesh::TriangleMesh::encloses`] (for `bnp prepare` and the packing
    /// check, which see points anywhere).
    pub fn encloses(&self, x: Vector) -> bool {
        match *self {
            Shape::Mesh {
                ref mesh,
                offset,
                two_sided,
            } => mesh.encloses(x - offset, two_sided),
            _ => self.holds(x),
        }
    }

    /// Why a point [`Self::encloses`] refuses may have been meant to be inside (a mesh wound
    /// the wrong way round), when the shape can tell.
    pub fn outside_hint(&self, x: Vector) -> Option<String> {
        match *self {
            Shape::Mesh {
                ref mesh,
                offset,
                two_sided,
            } => mesh.outward_winding_hint(x - offset, two_sided),
            _ => None,
        }
    }

    /// Whether the point `x` is on the particles' side of the shape (inside a container,
    /// outside an obstacle, in front of a plane), for packing validation and the guards.
    pub fn holds(&self, x: Vector) -> bool {
        match *self {
            Shape::Plane { point, normal } => (x - point).dot(normal) >= 0.0,
            Shape::Disk { .. } => true,
            Shape::Mesh {
                ref mesh,
                offset,
                two_sided,
            } => mesh.holds(x - offset, two_sided),
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
                inside,
            } => {
                let (s, radial) = split(x - center, axis);
                // An open tube: beyond its ends nothing holds a particle in or out.
                let beyond_ends = length.is_some_and(|l| s.abs() > 0.5 * l);
                beyond_ends || (radial.length() <= radius) == inside
            }
            Shape::Box {
                center,
                size,
                inside,
            } => {
                let d = (x - center).abs();
                let within = d.x <= 0.5 * size.x && d.y <= 0.5 * size.y && d.z <= 0.5 * size.z;
                within == inside
            }
            Shape::Cone {
                center,
                axis,
                radius_bottom,
                radius_top,
                length,
                inside,
            } => {
                let (s, radial) = split(x - center, axis);
                let u = s / length + 0.5;
                let wall = radius_bottom + u.clamp(0.0, 1.0) * (radius_top - radius_bottom);
                let within = radial.length() <= wall;
                // An open tube: beyond its ends nothing holds a particle in or out.
                !(0.0..=1.0).contains(&u) || within == inside
            }
            Shape::Sphere {
                center,
                radius,
                inside,
            } => ((x - center).length() <= radius) == inside,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The facets of each shape as dense point samples (surface points with the outward side
    /// towards the particles), for brute-force nearest points.
    fn samples(shape: &Shape) -> Vec<(usize, Vector)> {
        let n = 400;
        let mut points = Vec::new();
        let circle = |c: Vector, axis: Vector, r: f64, facet: usize, pts: &mut Vec<_>| {
            let e1 = axis.any_orthonormal_vector();
            let e2 = axis.cross(e1);
            for k in 0..4 * n {
                let t = 2.0 * std::f64::consts::PI * k as f64 / (4 * n) as f64;
                pts.push((facet, c + r * (t.cos() * e1 + t.sin() * e2)));
            }
        };
        match *shape {
            Shape::Cylinder {
                center,
                axis,
                radius,
                length: Some(l),
                ..
            } => {
                for j in 0..=n / 4 {
                    let s = -0.5 * l + l * j as f64 / (n / 4) as f64;
                    circle(center + s * axis, axis, radius, 0, &mut points);
                }
                circle(center - 0.5 * l * axis, axis, radius, 1, &mut points);
                circle(center + 0.5 * l * axis, axis, radius, 2, &mut points);
            }
            Shape::Cone {
                center,
                axis,
                radius_bottom,
                radius_top,
                length,
                ..
            } => {
                for j in 0..=n / 4 {
                    let u = j as f64 / (n / 4) as f64;
                    let r = radius_bottom + u * (radius_top - radius_bottom);
                    circle(center + (u - 0.5) * length * axis, axis, r, 0, &mut points);
                }
                circle(
                    center - 0.5 * length * axis,
                    axis,
                    radius_bottom,
                    1,
                    &mut points,
                );
                circle(
                    center + 0.5 * length * axis,
                    axis,
                    radius_top,
                    2,
                    &mut points,
                );
            }
            _ => unreachable!("sampled shapes only"),
        }
        points
    }

    /// The brute-force distance from `x` to the sampled facet `facet`.
    fn brute_distance(points: &[(usize, Vector)], facet: usize, x: Vector) -> f64 {
        points
            .iter()
            .filter(|(f, _)| *f == facet)
            .map(|(_, q)| (x - *q).length())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn tube_and_cone_contacts_match_brute_force_nearest_points() {
        let axis = Vector::new(0.3, -0.2, 1.0).normalize();
        let shapes = [
            Shape::Cylinder {
                center: Vector::new(1.0, 2.0, 3.0),
                axis,
                radius: 4.0,
                length: Some(6.0),
                inside: true,
            },
            Shape::Cone {
                center: Vector::new(-1.0, 0.5, 2.0),
                axis,
                radius_bottom: 1.5,
                radius_top: 5.0,
                length: 6.0,
                inside: true,
            },
        ];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for shape in &shapes {
            let points = samples(shape);
            let mut checked = 0;
            for _ in 0..20_000 {
                let x = Vector::new(
                    rng.random_range(-7.0..7.0),
                    rng.random_range(-7.0..7.0),
                    rng.random_range(-4.0..10.0),
                );
                let a = rng.random_range(0.3..1.2);
                let mut touches = Vec::new();
                shape.touches(x, a, &mut touches);
                for t in &touches {
                    let brute = brute_distance(&points, t.facet, x);
                    // a - overlap is the signed distance: positive for a centre on the
                    // particles' side, negative past the surface (which the contact pushes
                    // back). Rows of samples are 0.06 apart: the brute force is above the
                    // exact distance by a little.
                    let signed = a - t.overlap;
                    let distance = signed.abs();
                    assert!(
                        distance <= brute + 1e-9 && brute - distance < 4e-2,
                        "{shape:?} x {x:?} a {a}: {t:?} against brute force {brute}"
                    );
                    let (Shape::Cylinder { center, .. } | Shape::Cone { center, .. }) = *shape
                    else {
                        unreachable!()
                    };
                    // Between the rims, where `holds` tells the inside from the outside.
                    let between_rims = (x - center).dot(axis).abs() < 2.9;
                    if distance > 1e-6 && t.facet == 0 && between_rims {
                        assert_eq!(
                            signed > 0.0,
                            shape.holds(x),
                            "{shape:?} x {x:?}: the side of {t:?}"
                        );
                    }
                    assert!((t.normal.length() - 1.0).abs() < 1e-12);
                    assert!(((x - t.point).length() - distance).abs() < 1e-9);
                    checked += 1;
                }
            }
            assert!(checked > 500, "{checked} contacts checked");
        }
    }

    #[test]
    fn planes_boxes_disks_and_spheres_have_their_exact_distances() {
        let plane = Shape::Plane {
            point: Vector::new(0.0, 0.0, 1.0),
            normal: Vector::new(0.0, 0.6, 0.8),
        };
        let mut t = Vec::new();
        plane.touches(Vector::new(5.0, 0.0, 1.4), 0.5, &mut t);
        assert_eq!(t.len(), 1);
        assert!((t[0].overlap - (0.5 - 0.4 * 0.8)).abs() < 1e-15);

        // The inside box's corner: three faces at once, each its own facet.
        let boxed = Shape::Box {
            center: Vector::ZERO,
            size: Vector::new(4.0, 6.0, 8.0),
            inside: true,
        };
        t.clear();
        boxed.touches(Vector::new(1.7, -2.8, 3.9), 0.5, &mut t);
        let facets: Vec<usize> = t.iter().map(|t| t.facet).collect();
        assert_eq!(facets, [1, 2, 5]);
        let overlaps: Vec<f64> = t.iter().map(|t| t.overlap).collect();
        for (o, e) in overlaps.iter().zip([0.2, 0.3, 0.4]) {
            assert!((o - e).abs() < 1e-12, "{overlaps:?}");
        }
        assert!(
            boxed.holds(Vector::new(1.9, 2.9, -3.9)) && !boxed.holds(Vector::new(2.1, 0.0, 0.0))
        );

        // An obstacle box: its edge is a point contact.
        let obstacle = Shape::Box {
            center: Vector::ZERO,
            size: Vector::new(2.0, 2.0, 2.0),
            inside: false,
        };
        t.clear();
        obstacle.touches(Vector::new(1.3, 1.4, 0.0), 0.6, &mut t);
        assert!((t[0].overlap - (0.6 - 0.5)).abs() < 1e-12);
        assert!((t[0].normal - Vector::new(0.6, 0.8, 0.0)).length() < 1e-12);

        // A disk: its face from below, its rim from the side.
        let disk = Shape::Disk {
            center: Vector::ZERO,
            normal: Vector::Z,
            radius: 2.0,
            hole: 0.0,
        };
        t.clear();
        disk.touches(Vector::new(1.0, 0.0, -0.3), 0.5, &mut t);
        assert_eq!(t[0].normal, -Vector::Z);
        assert!((t[0].overlap - 0.2).abs() < 1e-15);
        t.clear();
        disk.touches(Vector::new(2.3, 0.0, 0.4), 0.6, &mut t);
        assert!((t[0].overlap - 0.1).abs() < 1e-12);

        // An annulus (a silo's floor): its face, and over the hole its inner rim.
        let floor = Shape::Disk {
            center: Vector::ZERO,
            normal: Vector::Z,
            radius: 5.0,
            hole: 2.0,
        };
        t.clear();
        floor.touches(Vector::new(2.5, 0.0, 0.3), 0.5, &mut t);
        assert_eq!(t[0].normal, Vector::Z);
        assert!((t[0].overlap - 0.2).abs() < 1e-15);
        t.clear();
        floor.touches(Vector::new(0.0, 1.7, 0.4), 0.6, &mut t);
        assert!((t[0].overlap - 0.1).abs() < 1e-12);
        assert!((t[0].point - Vector::new(0.0, 2.0, 0.0)).length() < 1e-12);
        assert!((t[0].normal - Vector::new(0.0, -0.6, 0.8)).length() < 1e-12);
        t.clear();
        // A sphere in the middle of the hole falls through untouched.
        floor.touches(Vector::new(0.3, 0.2, 0.0), 0.5, &mut t);
        assert!(t.is_empty());

        let container = Shape::Sphere {
            center: Vector::ZERO,
            radius: 5.0,
            inside: true,
        };
        t.clear();
        container.touches(Vector::new(0.0, 3.0, 3.8), 0.5, &mut t);
        assert!((t[0].overlap - (0.5 + Vector::new(0.0, 3.0, 3.8).length() - 5.0)).abs() < 1e-12);
        assert!(
            t[0].normal.dot(Vector::new(0.0, 3.0, 3.8)) < 0.0,
            "towards the centre"
        );
    }

    #[test]
    fn an_infinite_cylinder_has_one_facet_and_a_finite_tube_three() {
        let c = |length| Shape::Cylinder {
            center: Vector::ZERO,
            axis: Vector::Z,
            radius: 6.125,
            length,
            inside: true,
        };
        assert_eq!((c(None).facets(), c(Some(10.0)).facets()), (1, 3));
        let mut t = Vec::new();
        c(None).touches(Vector::new(5.9, 0.0, 1e6), 0.5, &mut t);
        assert!((t[0].overlap - 0.275).abs() < 1e-12);
        assert!((t[0].normal + Vector::X).length() < 1e-15);
        t.clear();
        // Above a finite tube's rim: only the rim circle can touch.
        c(Some(10.0)).touches(Vector::new(5.9, 0.0, 5.3), 0.5, &mut t);
        assert_eq!(t[0].facet, 2);
        let d = (0.225f64 * 0.225 + 0.09).sqrt();
        assert!((t[0].overlap - (0.5 - d)).abs() < 1e-12);
    }
}
