//! The scene's rigid bodies in `dem` mode (design §15): their contacts with the spheres, the
//! boundaries and each other under the §2 law, and their motion. A scene without bodies holds
//! none of this (the engine's `bodies` is None), so it costs nothing.
//!
//! Each step the bodies' contacts are evaluated before the spheres' pair pass, at the same
//! half-step velocities; a sphere's share of them is added right after its weight, in body
//! order, so its force is summed in one fixed order on any thread count. A body's force is its
//! weight and drag, then its sphere contacts in sphere order, its boundary contacts in
//! boundary and point order, then its body contacts in pair order.

use super::guards::{Bounds, EngineError};
use super::records::{ContactKind, ContactRecord, StepSummary};
use super::world::{ParticleSet, BASE_ID, WALL_ID};
use crate::body::{Body, BoundaryCollider, PointHistories, PointTouch, RigidState};
use crate::boundary::{BoundaryRole, BoundarySet, PlacedBoundary};
use crate::contact::law::{
    contact_force, contact_torque, normal_spring_energy, ContactKinematics, LawParams,
};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Pose;
use rapier3d_f64::math::Vector;
use std::collections::BTreeMap;

/// The id a body has in contact records and guard messages: -1,000,000 - its index (sphere
/// ids are the packing's, walls and boundaries -1, -2, -(index + 1)).
pub fn body_id(k: usize) -> i64 {
    -1_000_000 - k as i64
}

/// Stops the run when free body `k` at state `s` is no longer finite, or its centre left
/// through a boundary.
pub(super) fn guard_body(
    k: usize,
    body: &Body,
    s: &RigidState,
    bounds: &Bounds,
) -> Result<(), EngineError> {
    if !(s.position.is_finite() && s.velocity.is_finite()) {
        return Err(EngineError::BodyBlewUp {
            name: body.name.clone(),
            time: bounds.time(),
        });
    }
    bounds
        .check(body_id(k), s.position)
        .map_err(|e| EngineError::BodyLeft {
            name: body.name.clone(),
            cause: e.to_string(),
            time: bounds.time(),
        })
}

/// A sphere's share of one body contact: what it adds to its force and torque.
#[derive(Debug, Clone, Copy)]
pub(super) struct SphereShare {
    pub sphere: u32,
    pub force: Vector,
    pub torque: Vector,
}

/// The bodies, their state, the last forces on them and every contact history.
#[derive(Clone)]
pub(super) struct BodySystem {
    pub bodies: Vec<Body>,
    pub states: Vec<RigidState>,
    /// Force (m0 g) and torque (m0 g d0, lab) of the last evaluation.
    pub force: Vec<Vector>,
    pub torque: Vec<Vector>,
    /// The force of the boundaries' contacts on each body at the last evaluation, m0 g.
    pub boundary_force: Vec<Vector>,
    /// The normal springs' energy of every body contact at the last evaluation, m0 g d0.
    pub spring_energy: f64,
    /// `[contact]`'s law (a body contact's, with the two bodies' overrides).
    particle_law: LawParams,
    /// Per body: the law of its sphere contacts, and of each boundary's.
    sphere_law: Vec<LawParams>,
    boundary_law: Vec<Vec<LawParams>>,
    colliders: Vec<Option<BoundaryCollider>>,
    /// Per body: the spheres near it at the last refresh (sorted) and their histories.
    pub near: Vec<Vec<(u32, Vector)>>,
    /// Per body, per boundary: the contact points' histories.
    pub boundary_points: Vec<Vec<PointHistories>>,
    /// Per pair of bodies (lower index first) in contact: the points' histories.
    pub pair_points: BTreeMap<(u32, u32), PointHistories>,
    /// The states at the last refresh.
    reference: Vec<RigidState>,
    /// The spheres' shares of this evaluation, by sphere (then body).
    pub shares: Vec<SphereShare>,
    /// Contacts of the last evaluation: sphere-body, body-boundary, body-body points.
    pub contacts: [usize; 3],
    /// The last evaluation's contact records, when recording (sphere-body in body and
    /// sphere order, then each body's boundary points, then the body pairs').
    pub records: Vec<ContactRecord>,
}

impl BodySystem {
    /// The scene's bodies at t = 0 (None without any). `particle_law` is `[contact]`'s,
    /// `boundary_laws` each boundary's.
    pub fn new(
        bodies: Vec<Body>,
        particle_law: &LawParams,
        boundary_laws: &[LawParams],
        boundaries: &BoundarySet,
    ) -> Option<BodySystem> {
        if bodies.is_empty() {
            return None;
        }
        let n = bodies.len();
        Some(BodySystem {
            states: bodies.iter().map(Body::start).collect(),
            reference: bodies.iter().map(Body::start).collect(),
            force: vec![Vector::ZERO; n],
            torque: vec![Vector::ZERO; n],
            boundary_force: vec![Vector::ZERO; n],
            spring_energy: 0.0,
            particle_law: *particle_law,
            sphere_law: (bodies.iter())
                .map(|b| b.law.applied_to(particle_law))
                .collect(),
            boundary_law: (bodies.iter())
                .map(|b| boundary_laws.iter().map(|l| b.law.applied_to(l)).collect())
                .collect(),
            colliders: (boundaries.boundaries.iter())
                .map(|b| BoundaryCollider::of(&b.shape, crate::body::BOUNDARY_EXTENT))
                .collect(),
            near: vec![Vec::new(); n],
            boundary_points: vec![vec![PointHistories::default(); boundaries.boundaries.len()]; n],
            pair_points: BTreeMap::new(),
            shares: Vec::new(),
            contacts: [0; 3],
            records: Vec::new(),
            bodies,
        })
    }

    /// Whether some body's sphere contacts have tangential forces (the spheres' spins then
    /// need integrating).
    pub fn spheres_have_friction(&self) -> bool {
        self.sphere_law.iter().any(LawParams::has_friction)
    }

    /// First half kick and drift of every free body, each driven one put where its drive has
    /// it at the step's end `time`; a free body whose centre left the boundaries, or whose
    /// state is no longer finite, stops the run.
    pub fn kick_and_drift(
        &mut self,
        dt: f64,
        time: f64,
        bounds: &Bounds,
    ) -> Result<(), EngineError> {
        for (k, body) in self.bodies.iter().enumerate() {
            if let Some(driven) = body.driven_state(time) {
                self.states[k] = driven;
                continue;
            }
            let s = &mut self.states[k];
            s.kick(&body.inertia, 0.5 * dt, self.force[k], self.torque[k]);
            s.drift(&body.inertia, dt);
            guard_body(k, body, s, bounds)?;
        }
        Ok(())
    }

    /// The second half kick of every free body, with this evaluation's forces.
    pub fn kick(&mut self, half: f64) {
        for (k, body) in self.bodies.iter().enumerate() {
            if body.is_free() {
                self.states[k].kick(&body.inertia, half, self.force[k], self.torque[k]);
            }
        }
    }

    /// The farthest any point of a body has moved since the last refresh, beyond the bed's
    /// common displacement `common`, d0 (a bound: the centre's shift plus its reach times
    /// the angle turned).
    pub fn max_shift(&self, common: Vector) -> f64 {
        (self.bodies.iter().zip(&self.states).zip(&self.reference))
            .map(|((b, s), r)| {
                (s.position - r.position - common).length()
                    + b.reach * crate::body::rigid::angle_between(&s.orientation, &r.orientation)
            })
            .fold(0.0, f64::max)
    }

    /// The spheres that may touch each body before the next refresh: those whose box,
    /// loosened by half the skin, meets the body's loosened by as much (`meeting` finds them
    /// in the pairs' tree, sorted). Histories of spheres that stay near are kept.
    pub fn refresh(&mut self, skin: f64, meeting: impl Fn(&Aabb) -> Vec<u32>) {
        for (k, body) in self.bodies.iter().enumerate() {
            let aabb = body.aabb(&self.states[k]).loosened(0.5 * skin);
            let old = std::mem::take(&mut self.near[k]);
            let mut old = old.into_iter().peekable();
            let near = (meeting(&aabb).into_iter())
                .map(|i| {
                    while old.peek().is_some_and(|&(j, _)| j < i) {
                        old.next();
                    }
                    let shear = match old.peek() {
                        Some(&(j, u)) if j == i => u,
                        _ => Vector::ZERO,
                    };
                    (i, shear)
                })
                .collect();
            self.near[k] = near;
        }
        self.reference.clone_from(&self.states);
    }

    /// Renumbers the spheres' histories after particles left (`new_index` of each old one).
    pub fn renumber(&mut self, new_index: &[Option<u32>]) {
        for near in &mut self.near {
            *near = (near.iter())
                .filter_map(|&(i, u)| Some((new_index[i as usize]?, u)))
                .collect();
        }
    }

    /// Every body contact at the current state (Eqs. 5-8), advancing the histories by
    /// `history_dt`: the forces and torques on the bodies (their weight and `drag` first),
    /// and the spheres' shares, by sphere. Counts the contacts, and the deepest into `summary`.
    pub fn evaluate(
        &mut self,
        p: &ParticleSet,
        placed: &[PlacedBoundary],
        own_force: impl Fn(f64, Vector) -> Vector,
        history_dt: f64,
        (summary, recording): (&mut StepSummary, bool),
    ) {
        self.records.clear();
        self.shares.clear();
        self.contacts = [0; 3];
        self.spring_energy = 0.0;
        let poses: Vec<Pose> = (self.bodies.iter().zip(&self.states))
            .map(|(b, s)| b.shape_pose(s))
            .collect();
        let omegas: Vec<Vector> = (self.bodies.iter().zip(&self.states))
            .map(|(b, s)| b.inertia.omega(&s.orientation, s.angular_momentum))
            .collect();
        let mut touches = Vec::new();
        for (k, body) in self.bodies.iter().enumerate() {
            let s = self.states[k];
            let velocity = s.velocity;
            let mut force = own_force(body.inertia.mass, velocity);
            let mut torque = Vector::ZERO;
            let at = |point: Vector| velocity + omegas[k].cross(point - s.position);
            // Spheres.
            for (i, shear) in &mut self.near[k] {
                let i = *i as usize;
                let (x, a) = (p.position[i], p.radius[i]);
                // Beyond the body's bounding sphere: apart, with no projection to compute.
                let reach = body.reach + a;
                let far = (x - s.position).length_squared() > reach * reach;
                let touch = if far {
                    None
                } else {
                    body.touch_sphere(&poses[k], x, a)
                };
                let Some(touch) = touch else {
                    *shear = Vector::ZERO;
                    continue;
                };
                let n = touch.normal;
                let m = p.mass[i];
                let kinematics = ContactKinematics {
                    normal: n,
                    overlap: touch.overlap,
                    hertz_length: a + 0.5 * body.diameter,
                    effective_mass: if body.is_free() {
                        m * body.inertia.mass / (m + body.inertia.mass)
                    } else {
                        m
                    },
                    relative_velocity: p.velocity[i] + p.spin[i].cross(-a * n) - at(touch.surface),
                    rolling: Vector::ZERO,
                };
                let f = contact_force(&self.sphere_law[k], &kinematics, history_dt, shear);
                let total = f.total();
                if recording {
                    self.records.push(ContactRecord {
                        i: p.ids[i],
                        j: body_id(k),
                        kind: ContactKind::Body,
                        point: x - (a - 0.5 * touch.overlap) * n,
                        normal: n,
                        overlap: touch.overlap,
                        normal_force: f.normal_magnitude,
                        tangential_force: f.tangential.length(),
                        force: total,
                    });
                }
                self.shares.push(SphereShare {
                    sphere: i as u32,
                    force: total,
                    torque: contact_torque(a, n, f.tangential),
                });
                force -= total;
                torque -= (touch.surface - s.position).cross(total);
                self.contacts[0] += 1;
                self.spring_energy += normal_spring_energy(
                    &self.sphere_law[k],
                    touch.overlap,
                    kinematics.hertz_length,
                );
                summary.max_overlap = summary.max_overlap.max(touch.overlap);
                summary
                    .deepest
                    .consider(p.ids[i], body_id(k), touch.overlap, a);
            }
            // Boundaries (none push a fixed or driven body: neither would answer).
            let mut boundary_force = Vector::ZERO;
            for b in placed.iter().filter(|_| body.is_free()) {
                let Some(collider) = &self.colliders[b.index] else {
                    continue;
                };
                // A boundary the body's bounding sphere does not reach has no contact with
                // it (a centre past it stops the run first).
                let mut within_reach = false;
                b.touches_of_chunk(&[s.position], &[body.reach], |_, _| within_reach = true);
                if !within_reach {
                    self.boundary_points[k][b.index].points.clear();
                    continue;
                }
                let pose = collider.placed(b);
                body.touch_shape(&poses[k], &*collider.shape, &pose, &mut touches);
                let histories = &mut self.boundary_points[k][b.index];
                let mut shears = histories.matched(&touches, body.diameter);
                for (t, shear) in touches.iter().zip(&mut shears) {
                    let kinematics = ContactKinematics {
                        normal: t.normal,
                        overlap: t.overlap,
                        hertz_length: body.diameter,
                        effective_mass: body.inertia.mass,
                        relative_velocity: at(t.on_body) - b.motion.velocity_at(t.on_other),
                        rolling: Vector::ZERO,
                    };
                    let law = &self.boundary_law[k][b.index];
                    let f = contact_force(law, &kinematics, history_dt, shear);
                    let total = f.total();
                    if recording {
                        let (kind, j) = match b.role {
                            BoundaryRole::Base => (ContactKind::Base, BASE_ID),
                            BoundaryRole::Wall => (ContactKind::Wall, WALL_ID),
                            BoundaryRole::Listed => (ContactKind::Boundary, -(b.index as i64 + 1)),
                        };
                        self.records
                            .push(point_record((body_id(k), j), kind, t, &f));
                    }
                    self.spring_energy +=
                        normal_spring_energy(law, t.overlap, kinematics.hertz_length);
                    boundary_force += total;
                    force += total;
                    torque += (t.on_body - s.position).cross(total);
                    summary.max_overlap = summary.max_overlap.max(t.overlap);
                }
                self.contacts[1] += touches.len();
                histories.points = remember(&touches, &shears);
            }
            self.force[k] = force;
            self.torque[k] = torque;
            self.boundary_force[k] = boundary_force;
        }
        self.body_pairs(
            &poses,
            &omegas,
            history_dt,
            (summary, recording),
            &mut touches,
        );
        // By sphere, then (stable) in body order.
        self.shares.sort_by_key(|s| s.sphere);
    }

    /// The contacts between bodies whose boxes meet, pair by pair in order.
    fn body_pairs(
        &mut self,
        poses: &[Pose],
        omegas: &[Vector],
        history_dt: f64,
        (summary, recording): (&mut StepSummary, bool),
        touches: &mut Vec<PointTouch>,
    ) {
        let n = self.bodies.len();
        let mut kept = BTreeMap::new();
        for k1 in 0..n {
            for k2 in k1 + 1..n {
                let (b1, b2) = (&self.bodies[k1], &self.bodies[k2]);
                // Bodies whose bounding spheres are apart have no contact: no box to compute.
                let reach = b1.reach + b2.reach;
                let (s1, s2) = (&self.states[k1], &self.states[k2]);
                if !(b1.is_free() || b2.is_free())
                    || (s1.position - s2.position).length_squared() > reach * reach
                    || !b1.aabb(s1).intersects(&b2.aabb(s2))
                {
                    continue;
                }
                b1.touch_shape(&poses[k1], &*b2.shape, &poses[k2], touches);
                if touches.is_empty() {
                    continue;
                }
                let key = (k1 as u32, k2 as u32);
                let histories = self.pair_points.remove(&key).unwrap_or_default();
                let mut shears = histories.matched(touches, b1.diameter);
                let law = b1.law.or(&b2.law).applied_to(&self.particle_law);
                let (s1, s2) = (self.states[k1], self.states[k2]);
                let (m1, m2) = (b1.inertia.mass, b2.inertia.mass);
                let effective_mass = match (b1.is_free(), b2.is_free()) {
                    (false, _) => m2,
                    (_, false) => m1,
                    _ => m1 * m2 / (m1 + m2),
                };
                for (t, shear) in touches.iter().zip(&mut shears) {
                    let (r1, r2) = (t.on_body - s1.position, t.on_other - s2.position);
                    let kinematics = ContactKinematics {
                        normal: t.normal,
                        overlap: t.overlap,
                        hertz_length: 0.5 * (b1.diameter + b2.diameter),
                        effective_mass,
                        relative_velocity: s1.velocity + omegas[k1].cross(r1)
                            - s2.velocity
                            - omegas[k2].cross(r2),
                        rolling: Vector::ZERO,
                    };
                    let f = contact_force(&law, &kinematics, history_dt, shear);
                    let total = f.total();
                    if recording {
                        let ids = (body_id(k1), body_id(k2));
                        self.records
                            .push(point_record(ids, ContactKind::Body, t, &f));
                    }
                    self.spring_energy +=
                        normal_spring_energy(&law, t.overlap, kinematics.hertz_length);
                    self.force[k1] += total;
                    self.torque[k1] += r1.cross(total);
                    self.force[k2] -= total;
                    self.torque[k2] -= r2.cross(total);
                    summary.max_overlap = summary.max_overlap.max(t.overlap);
                }
                self.contacts[2] += touches.len();
                kept.insert(
                    key,
                    PointHistories {
                        points: remember(touches, &shears),
                    },
                );
            }
        }
        self.pair_points = kept;
    }
}

impl BodySystem {
    /// Kinetic, gravitational (`g` along -z) and contact-spring energy, m0 g d0.
    pub fn energy(&self, g: f64) -> f64 {
        self.view().energy(g) + self.spring_energy
    }

    /// The checkpoint's part of the bodies.
    pub fn saved(&self) -> (Vec<super::BodyState>, Vec<super::BodyPairState>) {
        let bodies = (0..self.bodies.len())
            .map(|k| super::BodyState {
                rigid: self.states[k],
                force: self.force[k],
                torque: self.torque[k],
                near: self.near[k].clone(),
                boundary_points: (self.boundary_points[k].iter())
                    .map(|h| h.points.clone())
                    .collect(),
            })
            .collect();
        let pairs = (self.pair_points.iter())
            .map(|(&(a, b), h)| (a, b, h.points.clone()))
            .collect();
        (bodies, pairs)
    }

    /// Continues from a checkpoint's bodies (the same scene's).
    pub fn restore(&mut self, bodies: &[super::BodyState], pairs: &[super::BodyPairState]) {
        assert_eq!(
            bodies.len(),
            self.bodies.len(),
            "the checkpoint's bodies are the scene's"
        );
        for (k, saved) in bodies.iter().enumerate() {
            self.states[k] = saved.rigid;
            self.force[k] = saved.force;
            self.torque[k] = saved.torque;
            self.near[k].clone_from(&saved.near);
            for (h, points) in self.boundary_points[k]
                .iter_mut()
                .zip(&saved.boundary_points)
            {
                h.points.clone_from(points);
            }
        }
        self.pair_points = (pairs.iter())
            .map(|(a, b, points)| {
                (
                    (*a, *b),
                    PointHistories {
                        points: points.clone(),
                    },
                )
            })
            .collect();
    }

    /// What a script or an output reads of the bodies.
    pub fn view(&self) -> super::BodiesView<'_> {
        super::BodiesView {
            bodies: &self.bodies,
            states: &self.states,
            force: &self.force,
            torque: &self.torque,
            boundary_force: &self.boundary_force,
        }
    }
}

/// The record of one contact point of body `i` with `j` (the force on the body).
fn point_record(
    (i, j): (i64, i64),
    kind: ContactKind,
    t: &PointTouch,
    f: &crate::contact::law::ContactForce,
) -> ContactRecord {
    ContactRecord {
        i,
        j,
        kind,
        point: t.point,
        normal: t.normal,
        overlap: t.overlap,
        normal_force: f.normal_magnitude,
        tangential_force: f.tangential.length(),
        force: f.total(),
    }
}

/// The points of this step with their histories, for the next step's match.
fn remember(touches: &[PointTouch], shears: &[Vector]) -> Vec<(Vector, Vector)> {
    touches
        .iter()
        .zip(shears)
        .map(|(t, &u)| (t.local, u))
        .collect()
}
