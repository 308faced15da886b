//! `impulse` mode's rigid bodies (design §15): each `[[body]]` a rapier body of its own parry
//! shape (dynamic when free, kinematic when fixed or driven) whose contacts take the law
//! through the hook as the spheres' do, with what rapier fixes for spheres holding for them
//! too (no kt spring, the dashpot as restitution). Their states, the forces on them and their
//! contact records are read back from rapier after each step.

use super::bodies::{body_id, guard_body};
use super::guards::{Bounds, EngineError};
use super::records::{ContactKind, ContactRecord, StepSummary};
use super::world::{ImpulseFrame, ParticleSet, Tagged, BASE_ID, WALL_ID};
use super::{BodiesView, BodyState};
use crate::body::{Body, RigidState};
use crate::contact::law::damping_force;
use rapier3d_f64::prelude::*;

/// The damping of Eq. 7 as the bodies feel it: background and air coefficients (m0
/// sqrt(g/d0)) and the air's velocity, d0/t0.
#[derive(Debug, Clone, Copy)]
pub(super) struct BodyDamping {
    pub background: f64,
    pub air: f64,
    pub air_velocity: Vector,
}

/// The scene's bodies in rapier's world, and what was read back of them after the last step.
pub(super) struct ImpulseBodies {
    pub bodies: Vec<Body>,
    handles: Vec<RigidBodyHandle>,
    pub states: Vec<RigidState>,
    /// Force on each at the last step (weight, damping, contacts), m0 g.
    pub force: Vec<Vector>,
    /// Torque about each centre of mass, m0 g d0.
    pub torque: Vec<Vector>,
    /// The boundaries' share of `force`, m0 g.
    pub boundary_force: Vec<Vector>,
    /// The last step's body contacts, when recording (in rapier's pair order).
    pub records: Vec<ContactRecord>,
}

impl ImpulseBodies {
    /// The bodies of `handles` (None without any).
    pub fn new(bodies: Vec<Body>, handles: Vec<RigidBodyHandle>) -> Option<ImpulseBodies> {
        if bodies.is_empty() {
            return None;
        }
        let n = bodies.len();
        Some(ImpulseBodies {
            states: bodies.iter().map(Body::start).collect(),
            force: vec![Vector::ZERO; n],
            torque: vec![Vector::ZERO; n],
            boundary_force: vec![Vector::ZERO; n],
            records: Vec::new(),
            handles,
            bodies,
        })
    }

    /// Before a step to time `next`: each free body's damping held over the step, each
    /// fixed or driven body's pose at `next`.
    pub fn before_step(&self, world: &mut RigidBodySet, next: f64, damping: &BodyDamping) {
        for (k, body) in self.bodies.iter().enumerate() {
            let rapier_body = &mut world[self.handles[k]];
            match body.driven_state(next) {
                Some(driven) => {
                    rapier_body.set_next_kinematic_position(body.shape_pose(&driven));
                }
                None if damping.background > 0.0 || damping.air > 0.0 => {
                    let v = rapier_body.linvel();
                    let force =
                        damping_force(damping.background, damping.air, v, damping.air_velocity);
                    rapier_body.reset_forces(false);
                    rapier_body.add_force(force, false);
                }
                None => {}
            }
        }
    }

    /// Reads every body back after a step at `time`, and starts the forces on each with its
    /// weight (`g` along -z) and damping. A free body whose state is no longer finite, or
    /// whose centre left through a boundary, stops the run.
    pub fn read_back(
        &mut self,
        world: &RigidBodySet,
        (g, damping): (f64, &BodyDamping),
        bounds: &Bounds,
    ) -> Result<(), EngineError> {
        for (k, body) in self.bodies.iter().enumerate() {
            let b = &world[self.handles[k]];
            let s = body.state_at(b.position(), b.linvel(), b.angvel());
            self.states[k] = s;
            self.torque[k] = Vector::ZERO;
            self.boundary_force[k] = Vector::ZERO;
            self.force[k] = Vector::new(0.0, 0.0, -body.inertia.mass * g);
            if !body.is_free() {
                continue;
            }
            self.force[k] += damping_force(
                damping.background,
                damping.air,
                s.velocity,
                damping.air_velocity,
            );
            guard_body(k, body, &s, bounds)?;
        }
        self.records.clear();
        Ok(())
    }

    /// The body whose rapier handle this is, if any.
    pub fn of_handle(&self, handle: RigidBodyHandle) -> Option<&str> {
        (self.handles.iter().position(|&h| h == handle)).map(|k| self.bodies[k].name.as_str())
    }

    /// One manifold touching a body (`tags` of its colliders at `poses`): each point's force
    /// (the step's impulse over dt) added to the bodies it acts on and, when `recording`,
    /// recorded as `dem` records it: a sphere's contact as the force on the sphere, a
    /// boundary's as the force on the body, two bodies' as the force on the first.
    pub fn take(
        &mut self,
        (tags, poses): ((Tagged, Tagged), (&Pose, &Pose)),
        manifold: &ContactManifold,
        (p, inv_dt): (&ParticleSet, f64),
        (summary, recording): (&mut StepSummary, bool),
    ) {
        // The record's i comes first: a particle, else the lower body.
        let flipped = match tags {
            (Tagged::Particle(_), _) => false,
            (Tagged::Body(_), Tagged::Particle(_)) => true,
            (Tagged::Body(k1), Tagged::Body(k2)) => k2 < k1,
            (Tagged::Body(_), _) => false,
            _ => true,
        };
        let ((first, second), (pose_first, pose_second), sign) = if flipped {
            ((tags.1, tags.0), (poses.1, poses.0), -1.0)
        } else {
            (tags, poses, 1.0)
        };
        let id = |t: Tagged| match t {
            Tagged::Particle(i) => p.ids[i],
            Tagged::Body(k) => body_id(k),
            Tagged::Boundary(b) => -(b as i64 + 1),
            Tagged::Base => BASE_ID,
            Tagged::Wall => WALL_ID,
        };
        let kind = match second {
            Tagged::Body(_) => ContactKind::Body,
            Tagged::Boundary(_) => ContactKind::Boundary,
            Tagged::Base => ContactKind::Base,
            Tagged::Wall => ContactKind::Wall,
            Tagged::Particle(_) => unreachable!("a particle comes first"),
        };
        let frame = ImpulseFrame::of(manifold);
        let normal = sign * frame.force_dir;
        for pt in manifold.points.iter().filter(|pt| pt.data.impulse > 0.0) {
            let tangent = frame.tangent(&pt.data) * inv_dt;
            let normal_force = pt.data.impulse * inv_dt;
            let force = normal_force * normal + sign * tangent;
            let (local_first, local_second) = if flipped {
                (pt.local_p2, pt.local_p1)
            } else {
                (pt.local_p1, pt.local_p2)
            };
            let on_first = pose_first.transform_point(local_first);
            let on_second = pose_second.transform_point(local_second);
            let overlap = (-pt.dist).max(0.0);
            let walled = !matches!(second, Tagged::Body(_));
            let mut push = |k: usize, f: Vector, at: Vector, from_wall: bool| {
                self.force[k] += f;
                self.torque[k] += (at - self.states[k].position).cross(f);
                if from_wall {
                    self.boundary_force[k] += f;
                }
            };
            if let Tagged::Body(k) = first {
                push(k, force, on_first, walled);
            }
            if let Tagged::Body(k) = second {
                push(k, -force, on_second, false);
            }
            summary.max_overlap = summary.max_overlap.max(overlap);
            if let (Tagged::Particle(i), Tagged::Body(k)) = (first, second) {
                (summary.deepest).consider(p.ids[i], body_id(k), overlap, p.radius[i]);
            }
            if recording {
                self.records.push(ContactRecord {
                    i: id(first),
                    j: id(second),
                    kind,
                    point: 0.5 * (on_first + on_second),
                    normal,
                    overlap,
                    normal_force,
                    tangential_force: tangent.length(),
                    force,
                });
            }
        }
    }

    /// Puts rapier's bodies where a checkpoint's states have them.
    pub fn restore(&mut self, world: &mut RigidBodySet, saved: &[BodyState]) {
        for (k, body) in self.bodies.iter().enumerate() {
            let s = saved[k].rigid;
            let b = &mut world[self.handles[k]];
            b.set_position(body.shape_pose(&s), false);
            b.set_linvel(s.velocity, false);
            b.set_angvel(
                body.inertia.omega(&s.orientation, s.angular_momentum),
                false,
            );
            self.states[k] = s;
            self.force[k] = saved[k].force;
            self.torque[k] = saved[k].torque;
        }
    }

    /// The checkpoint's part of the bodies (rapier keeps no contact history to save).
    pub fn saved(&self) -> Vec<BodyState> {
        (0..self.bodies.len())
            .map(|k| BodyState {
                rigid: self.states[k],
                force: self.force[k],
                torque: self.torque[k],
                near: Vec::new(),
                boundary_points: Vec::new(),
            })
            .collect()
    }

    /// Kinetic and gravitational (`g` along -z) energy of the free bodies, m0 g d0.
    pub fn energy(&self, g: f64) -> f64 {
        self.view().energy(g)
    }

    /// What a script or an output reads of the bodies.
    pub fn view(&self) -> BodiesView<'_> {
        BodiesView {
            bodies: &self.bodies,
            states: &self.states,
            force: &self.force,
            torque: &self.torque,
            boundary_force: &self.boundary_force,
        }
    }
}
