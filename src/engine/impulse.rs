//! `impulse` mode: rapier's `PhysicsPipeline` and soft-constraint solver resolve every
//! contact, sphere-sphere and sphere-container (a kinematic base and a ring of cuboids).
//! [`ContactLawHook`] gives each manifold the law's friction, restitution and stiffness.
//!
//! What rapier fixes and bnp cannot change: contacts are rigid in the tangent direction
//! (Coulomb stick/slip, no kt spring), the dashpot acts only through the restitution
//! coefficient (applied once per step, after the substeps), and the softness is one natural
//! frequency per contact class, so other mass pairs get their stiffness through the hook's
//! penetration rescaling. Forces reported are the step's impulses divided by dt.

use super::guards::{check_after_step, Bounds, EngineError};
use super::hook::{BodyMaterial, ContactLawHook};
use super::impulse_bodies::{BodyDamping, ImpulseBodies};
use super::records::{ContactKind, ContactRecord, PushingPair, Recording, StepSummary};
use super::world::{
    rapier_pose, ImpulseFrame, ParticleSet, RapierBodies, Tagged, BASE_ID, WALL_ID,
};
use super::{thread_pool, Engine, EngineCore, EngineState};
use crate::boundary::BoundarySet;
use crate::contact::law::{damping_force, LawParams};
use crate::scene::LoadedScene;
use rapier3d_f64::prelude::*;
use std::sync::Arc;

/// rapier's default speculative-contact distance, d0; the prediction distance never goes below it.
const MIN_PREDICTION: f64 = 0.02;

/// The rapier-solver engine over one scene.
pub struct ImpulseEngine {
    core: EngineCore,
    world: PhysicsWorld,
    particle_bodies: Vec<RigidBodyHandle>,
    container_body: RigidBodyHandle,
    /// A `[[boundary]]` scene's boundaries (None: the paper's container) and the kinematic
    /// body of each, moved along its motion.
    boundaries: Option<BoundarySet>,
    boundary_bodies: Vec<RigidBodyHandle>,
    /// The scene's `[[body]]`s (None without any).
    bodies: Option<ImpulseBodies>,
    hook: ContactLawHook,
    background_damping: f64,
    air_damping: f64,
    /// `run.skin`: the cap on the speculative distance.
    skin: f64,
    /// The threads of rapier's parallel solver (`run.threads`; its results are the same on
    /// any number).
    pool: Arc<rayon::ThreadPool>,
}

/// Speculative contacts must catch what two steps at the base's peak speed can close.
fn prediction_distance(peak_speed: f64, dt: f64, skin: f64) -> f64 {
    (2.0 * peak_speed * dt).clamp(MIN_PREDICTION, skin.max(MIN_PREDICTION))
}

impl ImpulseEngine {
    /// The engine of `loaded` at t = 0, its bodies and colliders in a fresh rapier world.
    pub fn new(loaded: &LoadedScene) -> ImpulseEngine {
        let scene = &loaded.scene;
        let particles = ParticleSet::from_scene(loaded);
        let container = scene.container();
        let (particle_law, wall_law) = (scene.particle_law(), scene.wall_law());
        let dt = loaded.dt();

        // The global softness is tuned to the commonest pair (the most numerous species with
        // itself, and with the container); the hook rescales every other pair.
        let common = (0..scene.species.len())
            .max_by_key(|&s| scene.species[s].count)
            .expect("a scene has species");
        let m_common = scene.species[common].mass_of(scene.species[common].diameter);
        let softness = |law: &LawParams, m_eff: f64| {
            let omega = (law.kn / m_eff).sqrt();
            // The law's damping ratio. rapier's damping gives no bounce (restitution does);
            // zeta = 1 or rapier's 10 moved the quick trade-off's errors both ways, none
            // better throughout (docs/modes.md).
            let damping_ratio = law.gamma_n / (2.0 * omega);
            (
                SpringCoefficients::new(omega / (2.0 * std::f64::consts::PI), damping_ratio),
                omega * omega,
            )
        };
        let (particle_softness, particle_omega_sq) = softness(&particle_law, 0.5 * m_common);
        let boundaries = (!scene.boundary.is_empty()).then(|| scene.boundary_set(&container));
        let (bodies, _) = scene
            .bodies()
            .expect("the bodies were checked when the scene was loaded");
        let sets = RapierBodies::build(&particles, &container, boundaries.as_ref(), &bodies);

        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -scene.gravity.g);
        let params = &mut world.integration_parameters;
        // rapier steps by the engine's dt: both come from LoadedScene::dt.
        params.dt = dt;
        params.num_solver_iterations = scene.run.substeps;
        // The kinematic container has a solver body in rapier 0.36, so its contacts take
        // `contact_softness` too (`static_contact_softness` is for fixed bodies only).
        params.contact_softness = particle_softness;
        params.static_contact_softness = particle_softness;
        params.friction_model = FrictionModel::Coulomb;
        params.normalized_prediction_distance =
            prediction_distance(container.drive.peak_speed(), dt, scene.run.skin);
        world.bodies = sets.bodies;
        world.colliders = sets.colliders;

        let hook = ContactLawHook {
            mass: particles.mass.clone(),
            radius: particles.radius.clone(),
            omega_sq: particle_omega_sq,
            particle: particle_law,
            wall: wall_law,
            boundaries: scene
                .boundary
                .iter()
                .map(|b| scene.boundary_law(b))
                .collect(),
            bodies: (bodies.iter())
                .map(|b| BodyMaterial {
                    mass: b.inertia.mass,
                    free: b.is_free(),
                    diameter: b.diameter,
                    overrides: b.law,
                })
                .collect(),
        };
        ImpulseEngine {
            core: EngineCore::new(loaded, particles, container),
            world,
            particle_bodies: sets.particle_bodies,
            container_body: sets.container_body,
            boundaries,
            boundary_bodies: sets.boundary_bodies,
            bodies: ImpulseBodies::new(bodies, sets.body_handles),
            hook,
            background_damping: scene.damping.background,
            air_damping: scene.damping.air,
            skin: scene.run.skin,
            pool: thread_pool(scene.run.threads, "bnp-impulse"),
        }
    }

    /// Continues from a checkpointed state. rapier's warm-start impulses are not saved, so
    /// the first step after a resume starts its solver cold (unlike `dem`, not bitwise).
    pub fn from_state(loaded: &LoadedScene, state: &EngineState) -> ImpulseEngine {
        let mut engine = ImpulseEngine::new(loaded);
        for (i, &handle) in engine.particle_bodies.iter().enumerate() {
            let body = &mut engine.world.bodies[handle];
            body.set_translation(state.position[i], false);
            body.set_linvel(state.velocity[i], false);
            body.set_angvel(state.spin[i], false);
        }
        let base = Vector::new(0.0, 0.0, engine.core.container.base_z(state.time));
        engine.world.bodies[engine.container_body].set_translation(base, false);
        if let Some(set) = &engine.boundaries {
            for (b, &handle) in set.boundaries.iter().zip(&engine.boundary_bodies) {
                engine.world.bodies[handle]
                    .set_position(rapier_pose(&b.motion.pose(state.time)), false);
            }
        }
        if let Some(bodies) = engine.bodies.as_mut() {
            bodies.restore(&mut engine.world.bodies, &state.bodies);
        }
        engine.core.time = state.time;
        engine.core.steps = state.steps;
        engine.read_back();
        engine
    }

    /// Eq. 7's -b v and the air drag, as forces held over the step (explicit in v).
    fn apply_damping(&mut self) {
        if self.background_damping == 0.0 && self.air_damping == 0.0 {
            return;
        }
        let air = Vector::new(0.0, 0.0, self.core.container.base_vz(self.core.time));
        for &handle in &self.particle_bodies {
            let body = &mut self.world.bodies[handle];
            let v = body.linvel();
            let force = damping_force(self.background_damping, self.air_damping, v, air);
            body.reset_forces(false);
            body.add_force(force, false);
        }
    }

    /// Copies rapier's bodies into the particle state.
    fn read_back(&mut self) {
        let p = &mut self.core.particles;
        for (i, &handle) in self.particle_bodies.iter().enumerate() {
            let body = &self.world.bodies[handle];
            p.position[i] = body.translation();
            p.velocity[i] = body.linvel();
            p.spin[i] = body.angvel();
        }
    }

    /// Summarises (and records, when asked) every contact that carried an impulse this step.
    /// Overlaps come from the end-of-step geometry: exact spheres, plane and cylinder.
    fn collect_contacts(&mut self) {
        let p = &self.core.particles;
        let c = &self.core.container;
        let base_z = c.base_z(self.core.time);
        let placed = self.boundaries.as_ref().map(|set| set.at(self.core.time));
        let mut summary = StepSummary::default();
        let recording = self.core.recording;
        self.core.records.clear();
        self.core.pushing_pairs.clear();
        let inv_dt = 1.0 / self.core.dt;
        let colliders = &self.world.colliders;
        for pair in self.world.narrow_phase.contact_pairs() {
            let tag1 = colliders[pair.collider1].user_data;
            let tag2 = colliders[pair.collider2].user_data;
            let tags = (Tagged::of(tag1), Tagged::of(tag2));
            if let (Some(bodies), (Tagged::Body(_), _) | (_, Tagged::Body(_))) =
                (self.bodies.as_mut(), tags)
            {
                let poses = (
                    colliders[pair.collider1].position(),
                    colliders[pair.collider2].position(),
                );
                for manifold in pair.manifolds() {
                    let recorded = (&mut summary, recording == Recording::Full);
                    bodies.take((tags, poses), manifold, (p, inv_dt), recorded);
                }
                continue;
            }
            for manifold in pair.manifolds() {
                let normal_impulse: f64 = manifold.points.iter().map(|pt| pt.data.impulse).sum();
                if normal_impulse <= 0.0 {
                    continue;
                }
                let frame = ImpulseFrame::of(manifold);
                let force_dir = frame.force_dir;
                let tangent: Vector = manifold
                    .points
                    .iter()
                    .map(|pt| frame.tangent(&pt.data))
                    .sum();
                let (normal_force, tangent_force) = (normal_impulse * inv_dt, tangent * inv_dt);
                // Orient everything as the force on particle i (the lower tag, a particle).
                let (i, other, sign) = if tag1 < tag2 {
                    (tag1 as usize, tags.1, 1.0)
                } else {
                    (tag2 as usize, tags.0, -1.0)
                };
                let normal = sign * force_dir;
                let force = normal_force * normal + sign * tangent_force;
                let (x, a) = (p.position[i], p.radius[i]);
                let (kind, j_id, overlap, point, smaller_radius) = match other {
                    Tagged::Particle(j) => {
                        let distance = (x - p.position[j]).length();
                        let overlap = p.radius[i] + p.radius[j] - distance;
                        summary.particle_contacts += 1;
                        summary.repulsive_contacts +=
                            usize::from(overlap > 0.0 && normal_force > 0.0);
                        if recording > Recording::Off {
                            // The analysis's contacts: every particle pair that pushes.
                            self.core.pushing_pairs.push(PushingPair {
                                i: i as u32,
                                j: j as u32,
                                normal_force,
                            });
                        }
                        let point = p.position[j] + (p.radius[j] - 0.5 * overlap) * normal;
                        (
                            ContactKind::Particle,
                            p.ids[j],
                            overlap,
                            point,
                            a.min(p.radius[j]),
                        )
                    }
                    Tagged::Boundary(k) => {
                        // A boundary: the overlap of its exact shape, the deepest of its facets.
                        let mut overlap: f64 = 0.0;
                        let placed = placed
                            .as_ref()
                            .expect("a boundary scene's boundaries are placed");
                        if let Some(b) = placed.iter().find(|b| b.index == k) {
                            b.touches_of_chunk(&[x], &[a], |_, t| overlap = overlap.max(t.overlap));
                        }
                        summary.wall_contacts += 1;
                        (
                            ContactKind::Boundary,
                            -(k as i64 + 1),
                            overlap,
                            x - (a - 0.5 * overlap) * normal,
                            a,
                        )
                    }
                    Tagged::Base => {
                        let overlap = a - (x.z - base_z);
                        summary.base_contacts += 1;
                        summary.base_force_z += force.z;
                        (
                            ContactKind::Base,
                            BASE_ID,
                            overlap,
                            x - (a - 0.5 * overlap) * normal,
                            a,
                        )
                    }
                    Tagged::Body(_) => unreachable!("the bodies take their own manifolds"),
                    Tagged::Wall => {
                        let overlap = x.x.hypot(x.y) + a - c.radius;
                        summary.wall_contacts += 1;
                        (
                            ContactKind::Wall,
                            WALL_ID,
                            overlap,
                            x - (a - 0.5 * overlap) * normal,
                            a,
                        )
                    }
                };
                summary.max_overlap = summary.max_overlap.max(overlap);
                summary
                    .deepest
                    .consider(p.ids[i], j_id, overlap, smaller_radius);
                if recording == Recording::Full {
                    self.core.records.push(ContactRecord {
                        i: p.ids[i],
                        j: j_id,
                        kind,
                        point,
                        normal,
                        overlap,
                        normal_force,
                        tangential_force: tangent_force.length(),
                        force,
                    });
                }
            }
        }
        if let Some(bodies) = self.bodies.as_mut() {
            // After the spheres', as in `dem`.
            self.core.records.append(&mut bodies.records);
        }
        self.core.summary = summary;
    }

    /// Eq. 7's damping as the bodies feel it over the step from the current time.
    fn body_damping(&self) -> BodyDamping {
        BodyDamping {
            background: self.background_damping,
            air: self.air_damping,
            air_velocity: Vector::new(0.0, 0.0, self.core.container.base_vz(self.core.time)),
        }
    }
}

impl Engine for ImpulseEngine {
    fn change_drive(&mut self, segment: crate::boundary::DriveSegment) {
        self.core.container.drive.push(segment);
        let peak_speed = self.core.container.drive.peak_speed();
        self.world
            .integration_parameters
            .normalized_prediction_distance =
            prediction_distance(peak_speed, self.core.dt, self.skin);
    }

    fn step(&mut self) -> Result<(), EngineError> {
        self.apply_damping();
        let next = self.core.time + self.core.dt;
        self.world.bodies[self.container_body].set_next_kinematic_translation(Vector::new(
            0.0,
            0.0,
            self.core.container.base_z(next),
        ));
        if let Some(set) = &self.boundaries {
            for (b, &handle) in set.boundaries.iter().zip(&self.boundary_bodies) {
                self.world.bodies[handle]
                    .set_next_kinematic_position(rapier_pose(&b.motion.pose(next)));
            }
        }
        let damping = self.body_damping();
        if let Some(bodies) = &self.bodies {
            bodies.before_step(&mut self.world.bodies, next, &damping);
        }
        let (world, hook) = (&mut self.world, &self.hook);
        self.pool.install(|| world.step_with_events(hook, &()));
        self.core.time = next;
        self.core.steps += 1;
        // rapier quarantines a body whose state went non-finite (zeroed, disabled, put back
        // where it was): a frozen particle the position guard below would never see.
        if let Some(&body) = self.world.physics_pipeline.quarantine().bodies().first() {
            if let Some(i) = self.particle_bodies.iter().position(|&h| h == body) {
                return Err(EngineError::NonFinite {
                    id: self.core.particles.ids[i],
                    time: self.core.time,
                });
            }
            if let Some(name) = self.bodies.as_ref().and_then(|b| b.of_handle(body)) {
                return Err(EngineError::BodyBlewUp {
                    name: name.to_owned(),
                    time: self.core.time,
                });
            }
        }
        self.read_back();
        let bounds = match &self.boundaries {
            Some(set) => Bounds::of_boundaries(set, self.core.time),
            None => Bounds::at(&self.core.container, self.core.time),
        };
        for i in 0..self.core.particles.len() {
            if let Err(e) =
                bounds.check(self.core.particles.ids[i], self.core.particles.position[i])
            {
                self.core.guards.handle(e)?;
            }
        }
        if let Some(bodies) = self.bodies.as_mut() {
            let g = -self.world.gravity.z;
            if let Err(e) = bodies.read_back(&self.world.bodies, (g, &damping), &bounds) {
                self.core.guards.handle(e)?;
            }
        }
        self.collect_contacts();
        check_after_step(self)
    }

    fn state(&self) -> EngineState {
        EngineState {
            bodies: self.bodies.as_ref().map(|b| b.saved()).unwrap_or_default(),
            ..EngineState::of_core(&self.core)
        }
    }

    fn bodies(&self) -> Option<super::BodiesView<'_>> {
        self.bodies.as_ref().map(|b| b.view())
    }

    /// Kinetic + gravitational: rapier's contacts store no elastic energy one can sum.
    fn mechanical_energy(&self) -> f64 {
        let (p, g) = (&self.core.particles, -self.world.gravity.z);
        p.kinetic_energy()
            + (0..p.len())
                .map(|i| p.mass[i] * g * p.position[i].z)
                .sum::<f64>()
            + self.bodies.as_ref().map_or(0.0, |b| b.energy(g))
    }

    fn core(&self) -> &EngineCore {
        &self.core
    }

    fn core_mut(&mut self) -> &mut EngineCore {
        &mut self.core
    }
}
