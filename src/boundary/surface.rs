//! A boundary's surface as triangles, for ParaView (VTK) and pictures: each analytic shape
//! tessellated in its own frame, then placed where the boundary is. An infinite shape (a plane,
//! an endless tube) is drawn over `extent` d0 around its point, enough to frame the bed.

use super::{BoundarySet, PlacedBoundary, Shape};
use rapier3d_f64::math::Vector;
use std::f64::consts::PI;

/// Segments around a circle.
const AROUND: usize = 48;

/// Triangles of a surface: vertices and, per triangle, three vertex indices.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Surface {
    /// Vertices, d0.
    pub vertices: Vec<Vector>,
    /// Three indices into `vertices` per triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl Surface {
    fn vertex(&mut self, v: Vector) -> u32 {
        self.vertices.push(v);
        (self.vertices.len() - 1) as u32
    }

    fn quad(&mut self, [a, b, c, d]: [u32; 4]) {
        self.triangles.push([a, b, c]);
        self.triangles.push([a, c, d]);
    }

    /// A band between two circles about `axis` (a tube or a frustum): the circle of radius
    /// `r0` at `c0` and of `r1` at `c1`.
    fn band(&mut self, axis: Vector, (c0, r0): (Vector, f64), (c1, r1): (Vector, f64)) {
        let (u, v) = axis.any_orthonormal_pair();
        let first = self.vertices.len() as u32;
        for k in 0..AROUND {
            let phi = 2.0 * PI * k as f64 / AROUND as f64;
            let radial = phi.cos() * u + phi.sin() * v;
            self.vertex(c0 + r0 * radial);
            self.vertex(c1 + r1 * radial);
        }
        for k in 0..AROUND as u32 {
            let next = (k + 1) % AROUND as u32;
            let (a, b) = (first + 2 * k, first + 2 * next);
            self.quad([a, b, b + 1, a + 1]);
        }
    }
}

impl Shape {
    /// How far an infinite shape is drawn to frame the particles at `positions` (in its own
    /// frame): a plane over their spread within it, an endless tube over their span along
    /// its axis, each with a diameter to spare. 0 for a finite shape.
    pub fn extent_for(&self, positions: &[Vector]) -> f64 {
        let spread = |reach: &dyn Fn(Vector) -> f64| {
            positions.iter().map(|&x| reach(x)).fold(0.0, f64::max) + 1.0
        };
        match *self {
            Shape::Plane { point, normal } => spread(&|x| {
                let d = x - point;
                (d - d.dot(normal) * normal).length()
            }),
            Shape::Cylinder {
                center,
                axis,
                length: None,
                ..
            } => 2.0 * spread(&|x| (x - center).dot(axis).abs()),
            _ => 0.0,
        }
    }

    /// The shape's surface in its own frame; infinite shapes span `extent` d0 about their point.
    pub fn surface(&self, extent: f64) -> Surface {
        let mut s = Surface::default();
        match *self {
            Shape::Plane { point, normal } => {
                let (u, v) = normal.any_orthonormal_pair();
                let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                    .map(|(a, b)| s.vertex(point + extent * (a * u + b * v)));
                s.quad(corners);
            }
            Shape::Disk {
                center,
                normal,
                radius,
                hole,
            } if hole > 0.0 => s.band(normal, (center, hole), (center, radius)),
            Shape::Disk {
                center,
                normal,
                radius,
                ..
            } => {
                let (u, v) = normal.any_orthonormal_pair();
                let middle = s.vertex(center);
                for k in 0..AROUND as u32 {
                    let phi = 2.0 * PI * k as f64 / AROUND as f64;
                    s.vertex(center + radius * (phi.cos() * u + phi.sin() * v));
                    let next = (k + 1) % AROUND as u32;
                    s.triangles
                        .push([middle, middle + 1 + k, middle + 1 + next]);
                }
            }
            Shape::Cylinder {
                center,
                axis,
                radius,
                length,
                ..
            } => {
                let half = 0.5 * length.unwrap_or(extent);
                s.band(
                    axis,
                    (center - half * axis, radius),
                    (center + half * axis, radius),
                );
            }
            Shape::Cone {
                center,
                axis,
                radius_bottom,
                radius_top,
                length,
                ..
            } => s.band(
                axis,
                (center - 0.5 * length * axis, radius_bottom),
                (center + 0.5 * length * axis, radius_top),
            ),
            Shape::Mesh {
                ref mesh, offset, ..
            } => {
                s.vertices = mesh.vertices.iter().map(|&v| v + offset).collect();
                s.triangles = mesh.triangles.clone();
            }
            Shape::Box { center, size, .. } => {
                let half = 0.5 * size;
                let corner = |k: usize| {
                    let sign = |bit: usize| if k & bit != 0 { 1.0 } else { -1.0 };
                    center + Vector::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z)
                };
                let first = s.vertices.len() as u32;
                for k in 0..8 {
                    s.vertex(corner(k));
                }
                // The six faces by their corners' bits (x = 1, y = 2, z = 4).
                for face in [
                    [0, 2, 6, 4],
                    [1, 5, 7, 3],
                    [0, 4, 5, 1],
                    [2, 3, 7, 6],
                    [0, 1, 3, 2],
                    [4, 6, 7, 5],
                ] {
                    s.quad(face.map(|k| first + k));
                }
            }
            Shape::Sphere { center, radius, .. } => {
                let rings = AROUND / 2;
                let point = |i: usize, k: usize| {
                    let theta = PI * i as f64 / rings as f64;
                    let phi = 2.0 * PI * k as f64 / AROUND as f64;
                    center
                        + radius
                            * Vector::new(
                                theta.sin() * phi.cos(),
                                theta.sin() * phi.sin(),
                                theta.cos(),
                            )
                };
                for i in 0..=rings {
                    for k in 0..AROUND {
                        s.vertex(point(i, k));
                    }
                }
                let index = |i: usize, k: usize| (i * AROUND + k % AROUND) as u32;
                for i in 0..rings {
                    for k in 0..AROUND {
                        s.quad([
                            index(i, k),
                            index(i + 1, k),
                            index(i + 1, k + 1),
                            index(i, k + 1),
                        ]);
                    }
                }
            }
        }
        s
    }
}

impl BoundarySet {
    /// How far each boundary is drawn to frame the particles at `positions` (see
    /// [`Shape::extent_for`]), in the set's order.
    pub fn extents_for(&self, positions: &[Vector]) -> Vec<f64> {
        self.boundaries
            .iter()
            .map(|b| b.shape.extent_for(positions))
            .collect()
    }

    /// Each boundary's surface where it is at time `t`, drawn over `extents`.
    pub fn surfaces_at(&self, t: f64, extents: &[f64]) -> Vec<Surface> {
        self.at(t)
            .iter()
            .zip(extents)
            .map(|(placed, &extent)| placed.surface(extent))
            .collect()
    }
}

impl PlacedBoundary {
    /// The boundary's surface where it is, in the world frame.
    pub fn surface(&self, extent: f64) -> Surface {
        let mut s = self.shape.surface(extent);
        if self.rotates {
            let pose = &self.motion.pose;
            for v in &mut s.vertices {
                *v = pose.to_world(*v);
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::BoundarySet;

    /// Every vertex of every shape's surface lies on the shape: a small sphere centred within
    /// `eps` of it overlaps the shape by its radius to within `eps` (a probe off the vertex,
    /// since on a rim's very circle the normal is undefined).
    #[test]
    fn every_surface_vertex_lies_on_its_shape() {
        let axis = Vector::new(1.0, 2.0, 2.0) / 3.0;
        let c = Vector::new(0.5, -1.0, 2.0);
        let shapes = [
            Shape::Plane {
                point: c,
                normal: axis,
            },
            Shape::Disk {
                center: c,
                normal: axis,
                radius: 2.0,
                hole: 0.0,
            },
            Shape::Disk {
                center: c,
                normal: axis,
                radius: 2.0,
                hole: 0.7,
            },
            Shape::Cylinder {
                center: c,
                axis,
                radius: 3.0,
                length: Some(4.0),
                inside: true,
            },
            Shape::Cone {
                center: c,
                axis,
                radius_bottom: 1.0,
                radius_top: 4.0,
                length: 3.0,
                inside: true,
            },
            Shape::Box {
                center: c,
                size: Vector::new(2.0, 3.0, 4.0),
                inside: true,
            },
            Shape::Sphere {
                center: c,
                radius: 2.5,
                inside: false,
            },
        ];
        let (a, eps) = (1e-3, 1e-5);
        let off = eps * Vector::new(0.48, -0.6, 0.64);
        for shape in &shapes {
            let surface = shape.surface(10.0);
            assert!(!surface.triangles.is_empty(), "{shape:?}");
            for v in &surface.vertices {
                let mut deepest = 0.0f64;
                let mut touches = Vec::new();
                shape.touches(*v + off, a, &mut touches);
                for t in &touches {
                    deepest = deepest.max(t.overlap);
                }
                assert!(
                    (deepest - a).abs() <= eps * (1.0 + 1e-6),
                    "{shape:?} at {v:?}: {deepest}"
                );
            }
            for t in &surface.triangles {
                assert!(t.iter().all(|&k| (k as usize) < surface.vertices.len()));
            }
        }
    }

    #[test]
    fn a_rotating_boundary_s_surface_turns_with_it() {
        let set = BoundarySet::new(vec![crate::boundary::Boundary {
            name: "drum".into(),
            shape: Shape::Box {
                center: Vector::new(1.0, 0.0, 0.0),
                size: Vector::splat(0.5),
                inside: false,
            },
            motion: crate::boundary::Motion::Rotate {
                axis: Vector::Z,
                point: Vector::ZERO,
                omega: 0.5 * PI,
                ramp: 0.0,
            },
            shutter: false,
            role: crate::boundary::BoundaryRole::Listed,
        }]);
        // A quarter turn: the box about x = 1 is now about y = 1.
        let placed = &set.at(1.0)[0];
        let s = placed.surface(1.0);
        let mean = s.vertices.iter().copied().sum::<Vector>() / s.vertices.len() as f64;
        assert!(
            (mean - Vector::new(0.0, 1.0, 0.0)).length() < 1e-12,
            "{mean:?}"
        );
    }
}
