//! Rigid bodies of any parry shape among the spheres (design §15): [`params`] is the
//! `[[body]]` table and its checks, [`rigid`] the motion (velocity Verlet and NO_SQUISH),
//! this file a checked body's geometry: where its shape is, and its contacts with a sphere,
//! another body or a boundary's shape, with the tangential history of each contact point.

pub mod params;
pub mod rigid;

pub use params::{BodyParams, BodyShapeKind};
pub use rigid::{Inertia, Quaternion, RigidState};

use crate::boundary::{Motion, PlacedBoundary, Shape as BoundaryShape};
use crate::contact::law::LawParams;
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Pose;
use parry3d_f64::query::{ContactManifold, DefaultQueryDispatcher, PersistentQueryDispatcher};
use parry3d_f64::shape::{Shape, SharedShape, SupportMap};
use rapier3d_f64::math::Vector;
use rigid::{conjugate, multiply, rotate};

/// A body's overrides of the law its contacts would have.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LawOverrides {
    /// m0 g / d0.
    pub kn: Option<f64>,
    /// m0 g / d0.
    pub kt: Option<f64>,
    /// 1/t0.
    pub gamma_n: Option<f64>,
    /// 1/t0.
    pub gamma_t: Option<f64>,
    /// Coulomb coefficient.
    pub mu: Option<f64>,
}

impl LawOverrides {
    /// `law` with these keys replaced.
    pub fn applied_to(&self, law: &LawParams) -> LawParams {
        LawParams {
            kn: self.kn.unwrap_or(law.kn),
            kt: self.kt.unwrap_or(law.kt),
            gamma_n: self.gamma_n.unwrap_or(law.gamma_n),
            gamma_t: self.gamma_t.unwrap_or(law.gamma_t),
            mu: self.mu.unwrap_or(law.mu),
            ..*law
        }
    }

    /// Each key this body sets, else `other`'s (the law of a contact of two bodies).
    pub fn or(&self, other: &LawOverrides) -> LawOverrides {
        LawOverrides {
            kn: self.kn.or(other.kn),
            kt: self.kt.or(other.kt),
            gamma_n: self.gamma_n.or(other.gamma_n),
            gamma_t: self.gamma_t.or(other.gamma_t),
            mu: self.mu.or(other.mu),
        }
    }
}

/// A checked body: its shape, mass, inertia and state at t = 0.
#[derive(Clone)]
pub struct Body {
    /// Its name (`body.<name>.*`).
    pub name: String,
    /// The shape in its own frame (parry's: a cylinder or cone along y).
    pub shape: SharedShape,
    /// Mass and principal moments.
    pub inertia: Inertia,
    /// The principal frame's rotation into the shape's frame.
    principal_in_shape: Quaternion,
    /// The principal frame's rotation into the body frame the scene writes.
    principal_in_user: Quaternion,
    /// The centre of mass in the shape's frame, d0.
    com_in_shape: Vector,
    /// The diameter of the sphere of its volume, d0: its contacts' Hertzian length with
    /// boundaries and bodies, and the scale its contact points are matched on.
    pub diameter: f64,
    /// The farthest any point of it is from its centre of mass, d0.
    pub reach: f64,
    /// Its law overrides.
    pub law: LawOverrides,
    /// None: the contacts move it. Some: it moves as this motion carries the pose the scene
    /// gives (`fixed` is `Still`), feeling forces it does not answer, as a boundary does.
    pub drive: Option<Motion>,
    /// Its state at t = 0.
    pub initial: RigidState,
}

impl std::fmt::Debug for Body {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Body")
            .field("name", &self.name)
            .field("inertia", &self.inertia)
            .field("initial", &self.initial)
            .finish_non_exhaustive()
    }
}

/// A sphere touching a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereTouch {
    /// d0, > 0.
    pub overlap: f64,
    /// Unit normal from the body towards the sphere's centre.
    pub normal: Vector,
    /// The point of the body's surface nearest the sphere's centre, lab frame, d0.
    pub surface: Vector,
}

/// One point of a contact between a body and another shape, lab frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointTouch {
    /// d0, > 0.
    pub overlap: f64,
    /// Unit normal from the other shape towards the body.
    pub normal: Vector,
    /// The contact point (between the two surfaces), d0.
    pub point: Vector,
    /// The point of the body's surface in contact, lab frame, d0: a contact's lever arm and
    /// velocity are the undeformed surface's, as a sphere's are its radius's.
    pub on_body: Vector,
    /// The other shape's, d0.
    pub on_other: Vector,
    /// The point on the body, in the body's shape frame: what its history is matched by.
    pub local: Vector,
}

impl Body {
    /// Whether its contacts move it (it is neither fixed nor driven).
    pub fn is_free(&self) -> bool {
        self.drive.is_none()
    }

    /// Its state at t = 0: where the scene puts it, as its drive (if any) has it then.
    pub fn start(&self) -> RigidState {
        self.driven_state(0.0).unwrap_or(self.initial)
    }

    /// A fixed or driven body's state at time `t` (None for a free one): its drive's pose
    /// applied to where the scene puts it, with the drive's velocity and spin there.
    pub fn driven_state(&self, t: f64) -> Option<RigidState> {
        let at = self.drive.as_ref()?.at(t);
        let position = at.pose.to_world(self.initial.position);
        let (sin, cos) = (0.5 * at.pose.angle).sin_cos();
        let axis = sin * at.pose.axis;
        let orientation = multiply(&[cos, axis.x, axis.y, axis.z], &self.initial.orientation);
        Some(RigidState {
            position,
            velocity: at.velocity_at(position),
            orientation,
            angular_momentum: self.inertia.angular_momentum(&orientation, at.spin()),
        })
    }

    /// Where the body's shape is at state `s`.
    pub fn shape_pose(&self, s: &RigidState) -> Pose {
        let q = multiply(&s.orientation, &conjugate(&self.principal_in_shape));
        params::pose(&q, s.position - rotate(&q, self.com_in_shape))
    }

    /// The state of the body whose shape is at `pose`, its centre moving at `velocity` and
    /// turning at `omega` (lab): what a rapier body of its shape reads back as.
    pub fn state_at(&self, pose: &Pose, velocity: Vector, omega: Vector) -> RigidState {
        let r = pose.rotation;
        let orientation = multiply(&[r.w, r.x, r.y, r.z], &self.principal_in_shape);
        RigidState {
            position: pose.transform_point(self.com_in_shape),
            velocity,
            orientation,
            angular_momentum: self.inertia.angular_momentum(&orientation, omega),
        }
    }

    /// The scene's body frame to lab at state `s` (what the outputs give).
    pub fn orientation(&self, s: &RigidState) -> Quaternion {
        let q = multiply(&s.orientation, &conjugate(&self.principal_in_user));
        // One sign of the double cover: w >= 0.
        if q[0] < 0.0 {
            q.map(|x| -x)
        } else {
            q
        }
    }

    /// The angle between the body's z axis and the lab's z, degrees.
    pub fn tilt(&self, s: &RigidState) -> f64 {
        let z = rotate(&self.orientation(s), Vector::Z);
        z.z.clamp(-1.0, 1.0).acos().to_degrees()
    }

    /// Its surface as triangles in the lab at state `s` (curved shapes 32 segments around):
    /// what VTK files draw.
    pub fn surface(&self, s: &RigidState) -> crate::boundary::Surface {
        let local = self.local_surface();
        let pose = self.shape_pose(s);
        crate::boundary::Surface {
            vertices: (local.vertices.into_iter())
                .map(|v| pose.transform_point(v))
                .collect(),
            triangles: local.triangles,
        }
    }

    /// Its surface in its shape's own frame (placed by [`Body::shape_pose`]): what the view
    /// draws once and moves every frame.
    pub fn local_surface(&self) -> crate::boundary::Surface {
        let shape = &*self.shape;
        let (vertices, triangles) = if let Some(b) = shape.as_ball() {
            b.to_trimesh(16, 32)
        } else if let Some(c) = shape.as_cuboid() {
            c.to_trimesh()
        } else if let Some(c) = shape.as_cylinder() {
            c.to_trimesh(32)
        } else if let Some(c) = shape.as_cone() {
            c.to_trimesh(32)
        } else if let Some(c) = shape.as_capsule() {
            c.to_trimesh(16, 16)
        } else if let Some(c) = shape.as_convex_polyhedron() {
            c.to_trimesh()
        } else if let Some(m) = shape.as_trimesh() {
            (m.vertices().to_vec(), m.indices().to_vec())
        } else {
            (Vec::new(), Vec::new())
        };
        crate::boundary::Surface {
            vertices,
            triangles,
        }
    }

    /// Its bounding box at state `s`.
    pub fn aabb(&self, s: &RigidState) -> Aabb {
        self.shape.compute_aabb(&self.shape_pose(s))
    }

    /// The sphere of centre `x` and radius `a` against the body at `pose`: overlap, normal
    /// and the surface point nearest the centre (None: apart). Exact for every shape: the
    /// centre projected on the surface, inside or out.
    pub fn touch_sphere(&self, pose: &Pose, x: Vector, a: f64) -> Option<SphereTouch> {
        let local = pose.inverse_transform_point(x);
        // A hull's projection is GJK, several support points; one support point along the
        // line from its centre of mass often proves the sphere apart first (the plane there
        // separates them), exactly.
        if let Some(hull) = self.shape.as_convex_polyhedron() {
            let along = local - self.com_in_shape;
            let reach = (hull.local_support_point(along) - self.com_in_shape).dot(along);
            if along.length_squared() - reach > a * along.length() {
                return None;
            }
        }
        let projection = self.shape.project_local_point(local, false);
        let offset = local - projection.point;
        let distance = offset.length();
        let (overlap, normal_local) = if projection.is_inside {
            (a + distance, -offset / distance)
        } else {
            (a - distance, offset / distance)
        };
        (overlap > 0.0 && distance > 0.0).then(|| SphereTouch {
            overlap,
            normal: pose.transform_vector(normal_local),
            surface: pose.transform_point(projection.point),
        })
    }

    /// The contact points of the body at `pose` with `other` at `other_pose` (parry's contact
    /// manifolds: a face on a face gives several points), into `out`, cleared first.
    pub fn touch_shape(
        &self,
        pose: &Pose,
        other: &dyn Shape,
        other_pose: &Pose,
        out: &mut Vec<PointTouch>,
    ) {
        out.clear();
        let pos12 = pose.inv_mul(other_pose);
        let mut manifolds: Vec<ContactManifold<(), ()>> = Vec::new();
        // A fresh workspace and manifolds each time: the result is then the state's alone,
        // so a resumed run computes what the uninterrupted one did.
        let mut workspace = None;
        if DefaultQueryDispatcher
            .contact_manifolds(
                &pos12,
                &*self.shape,
                other,
                0.0,
                &mut manifolds,
                &mut workspace,
            )
            .is_err()
        {
            return;
        }
        for m in &manifolds {
            let (sub1, sub2) = m
                .subshape_poses
                .as_ref()
                .map_or((None, None), |p| (p.pos1, p.pos2));
            let normal_local = sub1.map_or(m.local_n1, |p| p.transform_vector(m.local_n1));
            let normal = -pose.transform_vector(normal_local);
            for c in &m.points {
                if c.dist >= 0.0 {
                    continue;
                }
                let p1 = sub1.map_or(c.local_p1, |p| p.transform_point(c.local_p1));
                let p2 = sub2.map_or(c.local_p2, |p| p.transform_point(c.local_p2));
                let world1 = pose.transform_point(p1);
                let world2 = other_pose.transform_point(p2);
                out.push(PointTouch {
                    overlap: -c.dist,
                    normal,
                    point: 0.5 * (world1 + world2),
                    on_body: world1,
                    on_other: world2,
                    local: p1,
                });
            }
        }
    }
}

/// How far an unbounded boundary (a plane's surface, an endless tube) reaches for the bodies'
/// contacts, d0.
pub const BOUNDARY_EXTENT: f64 = 1e3;

/// A boundary's shape for the bodies' contacts: parry's, in the boundary's own frame.
#[derive(Clone)]
pub struct BoundaryCollider {
    /// The shape.
    pub shape: SharedShape,
    /// Its pose in the boundary's own frame.
    pub local: Pose,
}

impl BoundaryCollider {
    /// parry's shape of a boundary: a half-space, a ball or a cuboid where the shape is one,
    /// else its surface as a triangle mesh (`extent` d0 across where it is unbounded; the
    /// paper's wall is then a 48-sided tube). None: a surface parry refuses. The bodies' contacts
    /// and `impulse` mode's colliders both take it.
    pub fn of(shape: &BoundaryShape, extent: f64) -> Option<BoundaryCollider> {
        let at = Pose::from_translation;
        Some(match *shape {
            BoundaryShape::Plane { point, normal } => BoundaryCollider {
                shape: SharedShape::halfspace(normal),
                local: at(point),
            },
            BoundaryShape::Sphere {
                center,
                radius,
                inside: false,
            } => BoundaryCollider {
                shape: SharedShape::ball(radius),
                local: at(center),
            },
            BoundaryShape::Box {
                center,
                size,
                inside: false,
            } => BoundaryCollider {
                shape: SharedShape::cuboid(0.5 * size.x, 0.5 * size.y, 0.5 * size.z),
                local: at(center),
            },
            _ => {
                let surface = shape.surface(extent);
                BoundaryCollider {
                    shape: SharedShape::trimesh(surface.vertices, surface.triangles).ok()?,
                    local: Pose::identity(),
                }
            }
        })
    }

    /// Its pose in the lab with the boundary placed as `b` (x = R (x0 - c) + c + d).
    pub fn placed(&self, b: &PlacedBoundary) -> Pose {
        let pose = &b.motion.pose;
        let rotation = parry3d_f64::math::Rotation::from_mat3(&pose.rotation);
        let frame = Pose::from_parts(
            pose.point + pose.translation - pose.rotation * pose.point,
            rotation,
        );
        frame * self.local
    }
}

/// The tangential histories of one contact of a body with another shape, one per contact
/// point, matched from step to step by where the point is on the body: a point takes the
/// history of the nearest point of the last step within [`MATCH_FRACTION`] of the body's
/// diameter, each at most once. A point sliding over a face or an edge keeps its history
/// however parry numbers its features.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointHistories {
    /// (the point in the body's shape frame, its history u_t in d0).
    pub points: Vec<(Vector, Vector)>,
}

/// How far a contact point may move on the body between steps and keep its history, in body
/// diameters.
pub const MATCH_FRACTION: f64 = 0.1;

impl PointHistories {
    /// The histories for this step's points `touches` (in order): each the last step's
    /// nearest match, or zero.
    pub fn matched(&self, touches: &[PointTouch], diameter: f64) -> Vec<Vector> {
        let reach_sq = (MATCH_FRACTION * diameter).powi(2);
        let mut used = vec![false; self.points.len()];
        touches
            .iter()
            .map(|t| {
                let best = (self.points.iter().enumerate())
                    .filter(|(k, _)| !used[*k])
                    .map(|(k, (p, _))| (k, (*p - t.local).length_squared()))
                    .filter(|&(_, d)| d < reach_sq)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                best.map_or(Vector::ZERO, |(k, _)| {
                    used[k] = true;
                    self.points[k].1
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn a_hull_s_separating_plane_shortcut_leaves_every_sphere_contact_as_the_projection_gives_it() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let points: Vec<[f64; 3]> = (0..40)
            .map(|_| {
                [
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-0.6..0.6),
                    rng.random_range(-0.4..0.4),
                ]
            })
            .collect();
        let params = params::BodyParams {
            name: "nut".into(),
            shape: params::BodyShapeKind::Convex,
            points: Some(points),
            density: Some(1.0),
            position: [0.3, -0.2, 2.0],
            axis_angle: Some([1.0, 2.0, 0.5, 0.7]),
            ..Default::default()
        };
        let (body, _) = params.checked(std::path::Path::new("."), 1.0).unwrap();
        let pose = body.shape_pose(&body.initial);
        let (mut touching, mut apart) = (0, 0);
        for _ in 0..20_000 {
            let x = body.initial.position
                + Vector::new(
                    rng.random_range(-1.8..1.8),
                    rng.random_range(-1.8..1.8),
                    rng.random_range(-1.8..1.8),
                );
            let a = rng.random_range(0.05..0.6);
            // The projection alone, as before the shortcut.
            let local = pose.inverse_transform_point(x);
            let projection = body.shape.project_local_point(local, false);
            let distance = (local - projection.point).length();
            let overlap = if projection.is_inside {
                a + distance
            } else {
                a - distance
            };
            match body.touch_sphere(&pose, x, a) {
                Some(t) => {
                    assert_eq!(t.overlap, overlap, "{x:?}");
                    touching += 1;
                }
                None => {
                    assert!(overlap <= 0.0, "{x:?}: overlap {overlap} missed");
                    apart += 1;
                }
            }
        }
        assert!(touching > 1000 && apart > 1000, "{touching} {apart}");
    }
}
