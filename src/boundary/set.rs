//! A scene's boundaries at run time: each boundary's facets numbered into one list of history
//! slots per particle, and every contact of a sphere with them in the world frame, with the
//! boundary's velocity at the contact.

use super::{Boundary, BoundaryRole, Container, Drive, Motion, MotionAt, Shape, Touch};
use rapier3d_f64::math::Vector;

/// One contact of a sphere with a boundary, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryTouch {
    /// The boundary's index in the scene's list.
    pub boundary: usize,
    /// The history slot of the contact (boundary facets numbered in order).
    pub slot: usize,
    /// d0, > 0.
    pub overlap: f64,
    /// Unit normal from the surface towards the sphere's centre.
    pub normal: Vector,
    /// The boundary's material velocity at the contact point, d0/t0.
    pub velocity: Vector,
}

/// The boundaries of a scene with their history slots.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundarySet {
    /// The boundaries, in the scene's order.
    pub boundaries: Vec<Boundary>,
    /// The first slot of each boundary.
    first_slot: Vec<usize>,
    /// Slots per particle.
    pub slots: usize,
    /// Whether the shutters are in place (while `bnp prepare` settles a bed; a run has none).
    shutters_closed: bool,
    /// The paper's container the set was made of (None: a `[[boundary]]` list), so a new
    /// drive moves it as a whole (its still wall reaching down to the new lowest base).
    container: Option<Container>,
}

impl BoundarySet {
    /// The set of `boundaries`, slots numbered in order.
    pub fn new(boundaries: Vec<Boundary>) -> BoundarySet {
        let mut first_slot = Vec::with_capacity(boundaries.len());
        let mut slots = 0;
        for b in &boundaries {
            first_slot.push(slots);
            slots += b.shape.facets();
        }
        BoundarySet {
            boundaries,
            first_slot,
            slots,
            shutters_closed: false,
            container: None,
        }
    }

    /// The paper's container the set was made of (None: a `[[boundary]]` list).
    pub fn container(&self) -> Option<&Container> {
        self.container.as_ref()
    }

    /// The first history slot of boundary `index`.
    pub fn first_slot(&self, index: usize) -> usize {
        self.first_slot[index]
    }

    /// The boundary playing `role` (the paper's base or wall), if the set has one.
    pub fn with_role(&self, role: BoundaryRole) -> Option<usize> {
        self.boundaries.iter().position(|b| b.role == role)
    }

    /// The set moved by a new drive of the base: the paper's container made anew with it; a
    /// `[[boundary]]` list has no drive to follow, so it stays.
    pub fn with_drive(&self, drive: &Drive) -> BoundarySet {
        match &self.container {
            Some(c) => BoundarySet {
                shutters_closed: self.shutters_closed,
                ..BoundarySet::of_container(&Container {
                    drive: drive.clone(),
                    ..c.clone()
                })
            },
            None => self.clone(),
        }
    }

    /// The set stopped at time `t`: the paper's container back at rest (a drive stopped at a
    /// whole period), every other boundary held where it is.
    pub fn stopped(&self, t: f64) -> BoundarySet {
        match self.container {
            Some(_) => self.with_drive(&Drive::still()),
            None => self.held_at(t),
        }
    }

    /// The set with its shutters in place (an orifice closed while the bed settles).
    pub fn with_shutters_closed(self) -> BoundarySet {
        BoundarySet {
            shutters_closed: true,
            ..self
        }
    }

    /// The paper's container as boundaries: the base plane (z = 0 at rest) moving with
    /// A sin(omega t), and the cylinder wall, moving with it (its rim `height` above the base)
    /// or still from the base's lowest position to its rim.
    pub fn of_container(c: &Container) -> BoundarySet {
        let sine = Motion::Drive {
            axis: Vector::Z,
            drive: c.drive.clone(),
        };
        let (bottom, top) = if c.wall_moves {
            (0.0, c.height)
        } else {
            c.wall_span(0.0)
        };
        let set = BoundarySet::new(vec![
            Boundary {
                name: "base".into(),
                shape: Shape::Plane {
                    point: Vector::ZERO,
                    normal: Vector::Z,
                },
                motion: sine.clone(),
                shutter: false,
                role: BoundaryRole::Base,
            },
            Boundary {
                name: "wall".into(),
                shape: Shape::Cylinder {
                    center: Vector::new(0.0, 0.0, 0.5 * (bottom + top)),
                    axis: Vector::Z,
                    radius: c.radius,
                    length: Some(top - bottom),
                    inside: true,
                },
                motion: if c.wall_moves { sine } else { Motion::Still },
                shutter: false,
                role: BoundaryRole::Wall,
            },
        ]);
        BoundarySet {
            container: Some(c.clone()),
            ..set
        }
    }

    /// The set with every boundary held where it is at time `t` (a stopped drive).
    pub fn held_at(&self, t: f64) -> BoundarySet {
        BoundarySet {
            shutters_closed: self.shutters_closed,
            ..BoundarySet::new(
                self.boundaries
                    .iter()
                    .map(|b| Boundary {
                        motion: Motion::Held(b.motion.pose(t)),
                        ..b.clone()
                    })
                    .collect(),
            )
        }
    }

    /// The boundaries where they are at time `t`, computed once per step (without the
    /// shutters, unless they are closed).
    pub fn at(&self, t: f64) -> Vec<PlacedBoundary> {
        self.boundaries
            .iter()
            .zip(&self.first_slot)
            .enumerate()
            .filter(|(_, (b, _))| !b.shutter || self.shutters_closed)
            .map(|(index, (b, &first_slot))| {
                let motion = b.motion.at(t);
                let rotates = motion.pose.rotates();
                PlacedBoundary {
                    shape: if rotates {
                        b.shape.clone()
                    } else {
                        b.shape.moved_by(motion.pose.translation)
                    },
                    rotates,
                    motion,
                    index,
                    role: b.role,
                    first_slot,
                }
            })
            .collect()
    }

    /// Every contact of the sphere of centre `x` and radius `a` with the boundaries placed at
    /// one time (from [`BoundarySet::at`]), in boundary and facet order, handed to `out`.
    pub fn touches(
        placed: &[PlacedBoundary],
        x: Vector,
        a: f64,
        out: &mut impl Extend<BoundaryTouch>,
    ) {
        for b in placed {
            b.touches_of_chunk(&[x], &[a], |_, touch| out.extend(Some(touch)));
        }
    }
}

impl PlacedBoundary {
    /// Whether the world point `x` is on the particles' side of the boundary.
    pub fn holds(&self, x: Vector) -> bool {
        self.shape.holds(self.body_point(x))
    }

    /// The world point `x` in the boundary's own frame (the same point unless it rotates).
    fn body_point(&self, x: Vector) -> Vector {
        if self.rotates {
            self.motion.pose.to_body(x)
        } else {
            x
        }
    }

    /// Whether the world point `x` is in the space the boundary leaves to the particles, for
    /// the whole boundary (see [`Shape::encloses`]).
    pub fn encloses(&self, x: Vector) -> bool {
        self.shape.encloses(self.body_point(x))
    }

    /// See [`Shape::outside_hint`], for the world point `x`.
    pub fn outside_hint(&self, x: Vector) -> Option<String> {
        self.shape.outside_hint(self.body_point(x))
    }

    /// Every contact of the spheres of centres `x` and radii `a` (a chunk of the particles)
    /// with this boundary, in sphere and facet order, handed to `emit(k, touch)` with the
    /// sphere's index in the chunk.
    #[inline(always)]
    pub fn touches_of_chunk(
        &self,
        x: &[Vector],
        a: &[f64],
        emit: impl FnMut(usize, BoundaryTouch),
    ) {
        self.touches_of_chunk_near(x, a, &mut [], emit)
    }

    /// [`PlacedBoundary::touches_of_chunk`], with a mesh's per-sphere lists of nearby
    /// triangles kept in `near` (see [`Shape::touches_of_each_near`]).
    #[inline(always)]
    pub fn touches_of_chunk_near(
        &self,
        x: &[Vector],
        a: &[f64],
        near: &mut [super::mesh::NearTriangles],
        mut emit: impl FnMut(usize, BoundaryTouch),
    ) {
        let in_world = |touch: Touch| BoundaryTouch {
            boundary: self.index,
            slot: self.first_slot + touch.facet,
            overlap: touch.overlap,
            normal: touch.normal,
            velocity: self.motion.velocity_at(touch.point),
        };
        if !self.rotates {
            self.shape
                .touches_of_each_near(|k| x[k], a, near, |k, touch| emit(k, in_world(touch)));
            return;
        }
        let pose = &self.motion.pose;
        self.shape.touches_of_each_near(
            |k| pose.to_body(x[k]),
            a,
            near,
            |k, touch| {
                emit(
                    k,
                    in_world(Touch {
                        normal: pose.direction_to_world(touch.normal),
                        point: pose.to_world(touch.point),
                        ..touch
                    }),
                )
            },
        );
    }
}

/// A boundary at one time: its shape in the world frame when its frame only translates (in
/// its own frame, with the pose to go between them, when it rotates) and its velocity field.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedBoundary {
    /// The shape, in the world frame unless `rotates`.
    pub shape: Shape,
    /// Whether the frame rotates (contacts then go through the pose).
    pub rotates: bool,
    /// The frame's pose and velocity field.
    pub motion: MotionAt,
    /// Its index in the scene's list.
    pub index: usize,
    /// The paper's base or wall, or a listed boundary.
    pub role: BoundaryRole,
    /// The first history slot of its facets.
    first_slot: usize,
}

/// Hands each item to a closure: lets a routine that extends a collection feed a loop body
/// directly, with no list in between (the contact loops run for every particle every step).
pub struct Each<F>(pub F);

impl<T, F: FnMut(T)> Extend<T> for Each<F> {
    #[inline(always)]
    fn extend<I: IntoIterator<Item = T>>(&mut self, items: I) {
        for item in items {
            (self.0)(item);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The paper's container as the dem engine has always computed it: the base's overlap,
    /// normal and velocity, then the wall's (the centre between its bottom and rim heights).
    fn container_contacts(c: &Container, t: f64, x: Vector, a: f64) -> Vec<(f64, Vector, Vector)> {
        let mut out = Vec::new();
        let base_overlap = a - (x.z - c.base_z(t));
        if base_overlap > 0.0 {
            out.push((base_overlap, Vector::Z, Vector::new(0.0, 0.0, c.base_vz(t))));
        }
        let (bottom, top) = c.wall_span(t);
        let inner = c.radius - a;
        if x.z >= bottom && x.z <= top && x.x * x.x + x.y * x.y >= inner * inner * (1.0 - 1e-9) {
            let r = x.x.hypot(x.y);
            let overlap = r + a - c.radius;
            if overlap > 0.0 {
                out.push((
                    overlap,
                    Vector::new(-x.x / r, -x.y / r, 0.0),
                    Vector::new(0.0, 0.0, c.wall_vz(t)),
                ));
            }
        }
        out
    }

    #[test]
    fn the_paper_container_as_boundaries_is_bitwise_the_container() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for wall_moves in [true, false] {
            let c = Container {
                radius: 6.125,
                height: 300.0,
                drive: crate::boundary::Drive::sine(7.5, 2.0 * std::f64::consts::PI * 0.107),
                wall_moves,
            };
            let set = BoundarySet::of_container(&c);
            assert_eq!(set.slots, 4, "the base's face, the wall and its two rims");
            let mut touches = Vec::new();
            let mut compared = 0;
            for _ in 0..200_000 {
                let t = rng.random_range(0.0..50.0);
                let a = if rng.random_bool(0.9) { 0.5 } else { 1.58 };
                let base = c.base_z(t);
                // Centres above the base (the guards stop a run with one below it).
                let x = Vector::new(
                    rng.random_range(-6.2..6.2),
                    rng.random_range(-6.2..6.2),
                    base + rng.random_range(0.0..4.0),
                );
                touches.clear();
                BoundarySet::touches(&set.at(t), x, a, &mut touches);
                let expected = container_contacts(&c, t, x, a);
                let got: Vec<(f64, Vector, Vector)> = touches
                    .iter()
                    .map(|t| (t.overlap, t.normal, t.velocity))
                    .collect();
                for ((o1, n1, v1), (o2, n2, v2)) in got.iter().zip(&expected) {
                    assert_eq!(o1.to_bits(), o2.to_bits(), "overlap at {x:?}");
                    for k in 0..3 {
                        assert_eq!(n1[k].to_bits(), n2[k].to_bits(), "normal at {x:?}");
                        assert_eq!(v1[k].to_bits(), v2[k].to_bits(), "velocity at {x:?}");
                    }
                }
                assert_eq!(
                    got.len(),
                    expected.len(),
                    "{x:?} at t {t}: {got:?} {expected:?}"
                );
                compared += got.len();
            }
            assert!(compared > 20_000, "{compared}");
        }
    }
}
