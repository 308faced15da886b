//! `dem` mode: the spring-dashpot law of design.md §2 integrated by velocity Verlet, exactly
//! as LAMMPS `fix nve/sphere` does (half kick, drift, forces, half kick; the forces see the
//! half-step velocities). Forces always come from the current state: rapier only supplies
//! the candidate pairs, refreshed when some particle has moved more than half the skin.

use super::guards::{check_after_step, Bounds, EngineError};
use super::records::{ContactKind, ContactRecord, StepSummary};
use super::{Engine, EngineCore, EngineState};
use crate::contact::hook::PairFinderHook;
use crate::contact::law::{
    contact_force, contact_torque, damping_force, normal_spring_energy, ContactKinematics,
    LawParams,
};
use crate::scene::LoadedScene;
use crate::world::{Container, ParticleSet, RapierWorld, BASE_ID, WALL_ID};
use rapier3d_f64::math::Vector;
use std::time::{Duration, Instant};

/// Prediction distance used when the skin is 0 (refresh every step): a pair must be found the
/// step its overlap starts, so rapier is asked for pairs closer than this.
const MIN_PREDICTION: f64 = 1e-9;

/// Wall-clock time spent in each phase of the step since the engine was built.
#[derive(Debug, Clone, Copy, Default)]
pub struct PhaseTimes {
    /// rapier broad + narrow phase and pair-list merging.
    pub pair_finding: Duration,
    /// The contact law over all pairs and walls, gravity and damping.
    pub force_law: Duration,
    /// Velocity-Verlet kicks and drift.
    pub integration: Duration,
}

/// A candidate pair and its tangential history u_t (zero while not touching).
#[derive(Debug, Clone, Copy)]
struct PairHistory {
    i: u32,
    j: u32,
    shear: Vector,
}

/// The explicit DEM integrator over one scene.
pub struct DemEngine {
    core: EngineCore,
    world: RapierWorld,
    hook: PairFinderHook,
    particle_law: LawParams,
    wall_law: LawParams,
    /// Sorted by (i, j) so that forces are summed in a deterministic order.
    pairs: Vec<PairHistory>,
    base_shear: Vec<Vector>,
    wall_shear: Vec<Vector>,
    /// Positions at the last pair refresh.
    reference_positions: Vec<Vector>,
    force: Vec<Vector>,
    torque: Vec<Vector>,
    gravity: Vector,
    background_damping: f64,
    air_damping: f64,
    /// Whether any contact has tangential forces (else spins are never integrated).
    rotations: bool,
    skin: f64,
    refreshes: u64,
    times: PhaseTimes,
    /// Particles that ride with the base (index, position relative to the base), as the large
    /// sphere during bed preparation.
    held: Vec<(usize, Vector)>,
}

impl DemEngine {
    /// Builds the rapier world and the particle state, finds the first pairs and evaluates the
    /// forces at t = 0.
    pub fn new(loaded: &LoadedScene) -> DemEngine {
        let mut engine = DemEngine::build(loaded);
        engine.refresh_pairs();
        // The forces at t = 0 see every shear history at zero, as a contact starts with u_t = 0;
        // the first step advances it (LAMMPS likewise skips the history update in its setup).
        engine.compute_forces(0.0);
        engine
    }

    /// The rapier world and particle state of the scene, with no pairs and no forces yet.
    fn build(loaded: &LoadedScene) -> DemEngine {
        let scene = &loaded.scene;
        let particles = ParticleSet::from_scene(loaded);
        let container = Container::from_scene(scene);
        let (particle_law, wall_law) = (scene.particle_law(), scene.wall_law());
        let n = particles.len();
        let world = RapierWorld::build(&particles, &container);
        DemEngine {
            reference_positions: particles.position.clone(),
            world,
            hook: PairFinderHook::default(),
            rotations: particle_law.has_friction() || wall_law.has_friction(),
            particle_law,
            wall_law,
            pairs: Vec::new(),
            base_shear: vec![Vector::ZERO; n],
            wall_shear: vec![Vector::ZERO; n],
            force: vec![Vector::ZERO; n],
            torque: vec![Vector::ZERO; n],
            gravity: Vector::new(0.0, 0.0, -scene.gravity.g),
            background_damping: scene.damping.background,
            air_damping: scene.damping.air,
            skin: scene.run.skin,
            refreshes: 0,
            core: EngineCore::new(loaded, particles, container),
            times: PhaseTimes::default(),
            held: Vec::new(),
        }
    }

    /// Builds the engine at a checkpointed state: the pair list is found anew through rapier
    /// (histories carried over) and the saved forces are kept, so the run continues as if
    /// never stopped.
    pub fn from_state(loaded: &LoadedScene, state: &EngineState) -> DemEngine {
        let mut engine = DemEngine::build(loaded);
        let p = &mut engine.core.particles;
        p.position.clone_from(&state.position);
        p.velocity.clone_from(&state.velocity);
        p.spin.clone_from(&state.spin);
        engine.force.clone_from(&state.force);
        engine.torque.clone_from(&state.torque);
        engine.base_shear.clone_from(&state.base_shear);
        engine.wall_shear.clone_from(&state.wall_shear);
        engine.pairs = state
            .pairs
            .iter()
            .map(|&(i, j, shear)| PairHistory { i, j, shear })
            .collect();
        engine.core.time = state.time;
        engine.core.steps = state.steps;
        engine.refresh_pairs();
        engine
    }

    /// Pair-list rebuilds through rapier so far (including the initial one).
    pub fn refreshes(&self) -> u64 {
        self.refreshes
    }

    /// Candidate pairs currently held (touching or within the skin).
    pub fn candidate_pairs(&self) -> usize {
        self.pairs.len()
    }

    pub fn phase_times(&self) -> PhaseTimes {
        self.times
    }

    /// Fixes particle `i` to the base from now on: it moves with the container, feels no
    /// force and does not spin (the paper holds the large sphere so while preparing the bed).
    pub fn hold(&mut self, i: usize) {
        let base = Vector::new(0.0, 0.0, self.core.container.base_z(self.core.time));
        self.held.push((i, self.core.particles.position[i] - base));
        self.apply_holds(self.core.time);
    }

    /// Stops the base (and wall) where they are: the vibration ends, the container stays.
    pub fn stop_vibration(&mut self) {
        self.core.container.amplitude = 0.0;
    }

    /// Frees every held particle (at rest relative to the base).
    pub fn release_all(&mut self) {
        self.held.clear();
        if let Some(watch) = self.core.energy_watch.as_mut() {
            watch.reset();
        }
    }

    /// Puts held particles where the base carries them at time `t`.
    fn apply_holds(&mut self, t: f64) {
        let base = Vector::new(0.0, 0.0, self.core.container.base_z(t));
        let velocity = Vector::new(0.0, 0.0, self.core.container.base_vz(t));
        for &(i, offset) in &self.held {
            self.core.particles.position[i] = base + offset;
            self.core.particles.velocity[i] = velocity;
            self.core.particles.spin[i] = Vector::ZERO;
        }
    }

    /// First half kick and drift to the (already advanced) time; returns the largest squared
    /// displacement since the last pair refresh, measured from the mean displacement. A gap
    /// between two particles changes by at most |(dx_i - u) - (dx_j - u)| for any common u, so
    /// motion shared by the whole bed (flight with the base) does not force a refresh. The same
    /// pass applies the runtime guards: a non-finite position, or a particle through the wall or
    /// the base.
    fn kick_and_drift(&mut self) -> Result<f64, EngineError> {
        let (dt, half) = (self.core.dt, 0.5 * self.core.dt);
        let p = &mut self.core.particles;
        let mut total = Vector::ZERO;
        for i in 0..p.len() {
            p.velocity[i] += half * p.inv_mass[i] * self.force[i];
            p.position[i] += dt * p.velocity[i];
            total += p.position[i] - self.reference_positions[i];
        }
        if self.rotations {
            for i in 0..p.len() {
                p.spin[i] += half * p.inv_inertia[i] * self.torque[i];
            }
        }
        if !self.held.is_empty() {
            self.apply_holds(self.core.time);
        }
        let p = &self.core.particles;
        let bounds = Bounds::at(&self.core.container, self.core.time);
        let common = total / p.len().max(1) as f64;
        let mut max_sq: f64 = 0.0;
        for i in 0..p.len() {
            let x = p.position[i];
            max_sq = max_sq.max((x - self.reference_positions[i] - common).length_squared());
            if let Err(e) = bounds.check(p.ids[i], x) {
                self.core.guards.handle(e)?;
            }
        }
        Ok(max_sq)
    }

    /// Second half kick with the new forces.
    fn kick(&mut self) {
        let half = 0.5 * self.core.dt;
        let p = &mut self.core.particles;
        for i in 0..p.len() {
            p.velocity[i] += half * p.inv_mass[i] * self.force[i];
        }
        if self.rotations {
            for i in 0..p.len() {
                p.spin[i] += half * p.inv_inertia[i] * self.torque[i];
            }
        }
        if !self.held.is_empty() {
            self.apply_holds(self.core.time);
        }
    }

    /// Rebuilds the candidate pair list through rapier, keeping the tangential history of
    /// pairs that stay candidates.
    fn refresh_pairs(&mut self) {
        self.world
            .sync(&self.core.particles, &self.core.container, self.core.time);
        self.world
            .detect_pairs(self.skin.max(MIN_PREDICTION), &self.hook);
        let found = self.hook.take_sorted_pairs();
        let mut merged = Vec::with_capacity(found.len());
        let mut old = self.pairs.iter().peekable();
        for (i, j) in found {
            while old.peek().is_some_and(|p| (p.i, p.j) < (i, j)) {
                old.next();
            }
            let shear = match old.peek() {
                Some(p) if (p.i, p.j) == (i, j) => p.shear,
                _ => Vector::ZERO,
            };
            merged.push(PairHistory { i, j, shear });
        }
        self.pairs = merged;
        self.reference_positions
            .clone_from(&self.core.particles.position);
        self.refreshes += 1;
    }

    /// Gravity, damping, and every contact force and torque at the current state (Eqs. 5-8),
    /// advancing the shear histories by `history_dt`.
    fn compute_forces(&mut self, history_dt: f64) {
        let p = &self.core.particles;
        let mut summary = StepSummary::default();
        if let Some(records) = self.core.records.as_mut() {
            records.clear();
        }
        for i in 0..p.len() {
            self.force[i] = p.mass[i] * self.gravity;
            self.torque[i] = Vector::ZERO;
        }
        if self.background_damping > 0.0 || self.air_damping > 0.0 {
            // Air moves with the base.
            let air = Vector::new(0.0, 0.0, self.core.container.base_vz(self.core.time));
            for i in 0..p.len() {
                self.force[i] += damping_force(
                    self.background_damping,
                    self.air_damping,
                    p.velocity[i],
                    air,
                );
            }
        }

        self.pair_forces(history_dt, &mut summary);
        self.container_forces(history_dt, &mut summary);
        self.core.summary = summary;
    }

    /// Eqs. 5-8 over the candidate pairs: forces and torques on both particles of each
    /// touching pair, in pair-list order; a pair that stopped touching forgets its history.
    fn pair_forces(&mut self, history_dt: f64, summary: &mut StepSummary) {
        let p = &self.core.particles;
        for pair in self.pairs.iter_mut() {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let r_ij = p.position[i] - p.position[j];
            let contact_distance = p.radius[i] + p.radius[j];
            let distance_sq = r_ij.length_squared();
            if distance_sq >= contact_distance * contact_distance {
                pair.shear = Vector::ZERO;
                continue;
            }
            let distance = distance_sq.sqrt();
            let kinematics = ContactKinematics {
                normal: r_ij / distance,
                overlap: contact_distance - distance,
                hertz_length: contact_distance,
                effective_mass: p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]),
                relative_velocity: p.velocity[i] - p.velocity[j],
                rolling: p.radius[i] * p.spin[i] + p.radius[j] * p.spin[j],
            };
            let f = contact_force(&self.particle_law, &kinematics, history_dt, &mut pair.shear);
            let total = f.total();
            self.force[i] += total;
            self.force[j] -= total;
            if self.rotations {
                let unit = contact_torque(1.0, kinematics.normal, f.tangential);
                self.torque[i] += p.radius[i] * unit;
                self.torque[j] += p.radius[j] * unit;
            }
            summary.particle_contacts += 1;
            summary.repulsive_contacts += usize::from(f.normal_magnitude > 0.0);
            summary.max_overlap = summary.max_overlap.max(kinematics.overlap);
            summary.deepest.consider(
                p.ids[i],
                p.ids[j],
                kinematics.overlap,
                p.radius[i].min(p.radius[j]),
            );
            if let Some(records) = self.core.records.as_mut() {
                records.push(ContactRecord {
                    i: p.ids[i],
                    j: p.ids[j],
                    kind: ContactKind::Particle,
                    point: p.position[j]
                        + (p.radius[j] - 0.5 * kinematics.overlap) * kinematics.normal,
                    normal: kinematics.normal,
                    overlap: kinematics.overlap,
                    normal_force: f.normal_magnitude,
                    tangential_force: f.tangential.length(),
                    force: total,
                });
            }
        }
    }

    /// Eqs. 5-8 against the base and the cylinder wall (m_eff = m_i, the boundary's velocity).
    fn container_forces(&mut self, history_dt: f64, summary: &mut StepSummary) {
        let p = &self.core.particles;
        let c = &self.core.container;
        let base_z = c.base_z(self.core.time);
        let base_velocity = Vector::new(0.0, 0.0, c.base_vz(self.core.time));
        let wall_velocity = Vector::new(0.0, 0.0, c.wall_vz(self.core.time));
        let wall_bottom = c.wall_bottom(self.core.time);
        for i in 0..p.len() {
            let x = p.position[i];
            let a = p.radius[i];
            let base_overlap = a - (x.z - base_z);
            let wall_r = x.x.hypot(x.y);
            let wall_overlap = wall_r + a - c.radius;
            let under_rim = x.z >= wall_bottom && x.z <= wall_bottom + c.height;
            let walls = [
                (ContactKind::Base, base_overlap, Vector::Z, base_velocity),
                (
                    ContactKind::Wall,
                    if under_rim { wall_overlap } else { 0.0 },
                    Vector::new(-x.x / wall_r, -x.y / wall_r, 0.0),
                    wall_velocity,
                ),
            ];
            for (kind, overlap, normal, velocity) in walls {
                let shear = if kind == ContactKind::Base {
                    &mut self.base_shear[i]
                } else {
                    &mut self.wall_shear[i]
                };
                if overlap <= 0.0 {
                    *shear = Vector::ZERO;
                    continue;
                }
                let kinematics = ContactKinematics {
                    normal,
                    overlap,
                    hertz_length: 2.0 * a,
                    effective_mass: p.mass[i],
                    relative_velocity: p.velocity[i] - velocity,
                    rolling: a * p.spin[i],
                };
                let f = contact_force(&self.wall_law, &kinematics, history_dt, shear);
                let total = f.total();
                self.force[i] += total;
                if self.rotations {
                    self.torque[i] += contact_torque(a, normal, f.tangential);
                }
                summary.max_overlap = summary.max_overlap.max(overlap);
                let wall_id = if kind == ContactKind::Base {
                    BASE_ID
                } else {
                    WALL_ID
                };
                summary.deepest.consider(p.ids[i], wall_id, overlap, a);
                if kind == ContactKind::Base {
                    summary.base_contacts += 1;
                    summary.base_force_z += total.z;
                } else {
                    summary.wall_contacts += 1;
                }
                if let Some(records) = self.core.records.as_mut() {
                    records.push(ContactRecord {
                        i: p.ids[i],
                        j: wall_id,
                        kind,
                        point: x - (a - 0.5 * overlap) * normal,
                        normal,
                        overlap,
                        normal_force: f.normal_magnitude,
                        tangential_force: f.tangential.length(),
                        force: total,
                    });
                }
            }
        }
    }

    /// The candidate pairs (i, j) as particle indices, for tests of the pair finder.
    pub fn candidate_pair_indices(&self) -> Vec<(u32, u32)> {
        self.pairs.iter().map(|p| (p.i, p.j)).collect()
    }
}

impl Engine for DemEngine {
    fn step(&mut self) -> Result<(), EngineError> {
        let start = Instant::now();
        self.core.time += self.core.dt;
        self.core.steps += 1;
        let max_displacement_sq = self.kick_and_drift()?;
        let drifted = Instant::now();
        self.times.integration += drifted - start;

        let half_skin = 0.5 * self.skin;
        if self.skin == 0.0 || max_displacement_sq > half_skin * half_skin {
            self.refresh_pairs();
        }
        let refreshed = Instant::now();
        self.times.pair_finding += refreshed - drifted;

        self.compute_forces(self.core.dt);
        let forced = Instant::now();
        self.times.force_law += forced - refreshed;

        self.kick();
        self.times.integration += forced.elapsed();
        check_after_step(self)
    }

    /// The state to checkpoint.
    fn state(&self) -> EngineState {
        EngineState {
            force: self.force.clone(),
            torque: self.torque.clone(),
            pairs: self.pairs.iter().map(|h| (h.i, h.j, h.shear)).collect(),
            base_shear: self.base_shear.clone(),
            wall_shear: self.wall_shear.clone(),
            ..EngineState::of_core(&self.core)
        }
    }

    /// Kinetic + gravitational + normal-spring energy (conserved with no damping, no
    /// friction and a still container).
    fn mechanical_energy(&self) -> f64 {
        let (p, c) = (&self.core.particles, &self.core.container);
        let g = -self.gravity.z;
        let mut energy = p.kinetic_energy();
        for i in 0..p.len() {
            energy += p.mass[i] * g * p.position[i].z;
        }
        for pair in &self.pairs {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let d = p.radius[i] + p.radius[j];
            energy += normal_spring_energy(
                &self.particle_law,
                d - (p.position[i] - p.position[j]).length(),
                d,
            );
        }
        let base_z = c.base_z(self.core.time);
        for i in 0..p.len() {
            let x = p.position[i];
            let a = p.radius[i];
            energy += normal_spring_energy(&self.wall_law, a - (x.z - base_z), 2.0 * a);
            energy += normal_spring_energy(&self.wall_law, x.x.hypot(x.y) + a - c.radius, 2.0 * a);
        }
        energy
    }

    fn core(&self) -> &EngineCore {
        &self.core
    }

    fn core_mut(&mut self) -> &mut EngineCore {
        &mut self.core
    }
}
