//! Step loops, one per `run.mode`: `dem` integrates the spring-dashpot law explicitly with
//! rapier as pair finder; `impulse` lets rapier's soft-constraint solver resolve contacts.
//! Both report the same summaries and contact records, and stop on the same guards.

mod bodies;
mod dem;
mod guards;
mod hook;
mod impulse;
mod impulse_bodies;
mod lanes;
mod pair_kernel;
mod pairs;
mod records;
mod world;

pub use bodies::body_id;
pub use dem::{DemEngine, PhaseTimes};
pub use guards::{DeepestContact, EngineError, GuardEvent};

use guards::{EnergyWatch, GuardPolicy};
pub use impulse::ImpulseEngine;
pub use records::{ContactKind, ContactRecord, PushingPair, Recording, StepSummary};

use crate::boundary::{Container, DriveSegment, Removal};
use crate::scene::{LoadedScene, Mode};
use rapier3d_f64::math::Vector;
use std::sync::Arc;
pub use world::{keep_where, IdIndex, ParticleSet, BASE_ID, WALL_ID};

/// Everything a run needs to continue where it was: the particles' state and, in `dem`
/// mode, the last forces (the next half kick uses them) and every tangential history.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineState {
    /// Simulated time, t0.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Particle centres, d0.
    pub position: Vec<Vector>,
    /// Velocities, d0/t0.
    pub velocity: Vec<Vector>,
    /// Angular velocities, 1/t0.
    pub spin: Vec<Vector>,
    /// Forces of the last evaluation, m0 g.
    pub force: Vec<Vector>,
    /// Torques of the last evaluation, m0 g d0.
    pub torque: Vec<Vector>,
    /// (i, j, u_t) of every candidate pair.
    pub pairs: Vec<(u32, u32, Vector)>,
    /// Each particle's tangential history with each boundary facet, d0: `boundary_slots`
    /// per particle (the paper's container: the base's face, the wall, its two rims).
    pub boundary_shear: Vec<Vector>,
    /// Facet slots per particle in `boundary_shear` (0: none saved). A checkpoint from before
    /// per-facet histories holds 2: the base's and the wall's.
    pub boundary_slots: usize,
    /// With a `[sink]`: the packing index of each particle still in the scene, increasing
    /// (None: every particle of the packing, in order).
    pub present: Option<Vec<u32>>,
    /// Each `[[body]]`'s state and histories, in the scene's order (empty: none).
    pub bodies: Vec<BodyState>,
    /// The contact-point histories of each pair of bodies in contact (lower index first).
    pub body_pairs: Vec<BodyPairState>,
}

/// A pair of bodies in contact (their indices, lower first) and its contact points (in the
/// first body's shape frame) with their tangential histories, d0.
pub type BodyPairState = (u32, u32, Vec<(Vector, Vector)>);

/// A body's part of a checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyState {
    /// Where it is and how it moves.
    pub rigid: crate::body::RigidState,
    /// Force (m0 g) and torque (m0 g d0) of the last evaluation.
    pub force: Vector,
    /// m0 g d0.
    pub torque: Vector,
    /// The spheres near it (indices) and their histories, d0.
    pub near: Vec<(u32, Vector)>,
    /// Per boundary: its contact points (in the body's shape frame) and their histories.
    pub boundary_points: Vec<Vec<(Vector, Vector)>>,
}

/// The bodies of a `dem` run as a script or an output reads them.
#[derive(Debug, Clone, Copy)]
pub struct BodiesView<'a> {
    /// The bodies, in the scene's order.
    pub bodies: &'a [crate::body::Body],
    /// Their states.
    pub states: &'a [crate::body::RigidState],
    /// The force on each at the last evaluation (weight and contacts), m0 g.
    pub force: &'a [Vector],
    /// The torque on each about its centre of mass, m0 g d0.
    pub torque: &'a [Vector],
    /// The force of the boundaries' contacts on each, m0 g.
    pub boundary_force: &'a [Vector],
}

impl BodiesView<'_> {
    /// Kinetic and gravitational (`g` along -z) energy of the free bodies, m0 g d0 (a fixed
    /// or driven one's is the drive's).
    pub fn energy(&self, g: f64) -> f64 {
        (self.bodies.iter().zip(self.states))
            .filter(|(b, _)| b.is_free())
            .map(|(b, s)| b.inertia.kinetic_energy(s) + b.inertia.mass * g * s.position.z)
            .sum()
    }
}

impl EngineState {
    /// The particles' state at the core's time, with no forces or contact histories (what
    /// `impulse` mode saves; `dem` adds its own).
    pub fn of_core(core: &EngineCore) -> EngineState {
        let p = &core.particles;
        let zeros = vec![Vector::ZERO; p.len()];
        EngineState {
            time: core.time,
            steps: core.steps,
            position: p.position.clone(),
            velocity: p.velocity.clone(),
            spin: p.spin.clone(),
            force: zeros.clone(),
            torque: zeros.clone(),
            pairs: Vec::new(),
            boundary_shear: Vec::new(),
            boundary_slots: 0,
            present: None,
            bodies: Vec::new(),
            body_pairs: Vec::new(),
        }
    }
}

/// What every engine holds, whatever resolves its contacts: the particles, the container,
/// the clock and what the last step reports. Its fields are the engines' own; the rest of the
/// crate reads them through [`Engine`]'s accessors, so dt (from [`LoadedScene::dt`]) and the
/// clock change only by stepping.
#[derive(Debug, Clone)]
pub struct EngineCore {
    particles: ParticleSet,
    container: Container,
    /// Time step, t0.
    dt: f64,
    /// Simulated time, t0.
    time: f64,
    steps: u64,
    summary: StepSummary,
    /// What the steps report of each contact.
    recording: Recording,
    /// Per-contact records of the last step (filled with `Recording::Full`).
    records: Vec<ContactRecord>,
    /// The last step's pushing particle pairs (filled with `Recording::PushingPairs` and up).
    pushing_pairs: Vec<PushingPair>,
    /// Present when nothing drives the bed (its energy must not grow).
    energy_watch: Option<EnergyWatch>,
    /// The scene's overlap limit and stop-or-warn choice, and the events recorded.
    guards: GuardPolicy,
    /// The particles that left through the scene's `[sink]` since the engine started.
    removed: Vec<Removal>,
}

impl EngineCore {
    fn new(loaded: &LoadedScene, particles: ParticleSet, container: Container) -> EngineCore {
        EngineCore {
            energy_watch: EnergyWatch::for_scene(loaded, &particles.mass, &particles.radius),
            particles,
            container,
            dt: loaded.dt(),
            time: 0.0,
            steps: 0,
            summary: StepSummary::default(),
            recording: Recording::Off,
            records: Vec::new(),
            pushing_pairs: Vec::new(),
            guards: GuardPolicy::of_scene(loaded),
            removed: Vec::new(),
        }
    }
}

/// What the run loop, the benches and the tests need of either mode.
pub trait Engine: Send {
    /// Advances one time step; an unphysical state stops the run with the cause.
    fn step(&mut self) -> Result<(), EngineError>;
    /// The state to checkpoint.
    fn state(&self) -> EngineState;
    /// Kinetic + gravitational (+ elastic, where the mode has springs) energy, m0 g d0.
    fn mechanical_energy(&self) -> f64;
    /// The state every engine holds.
    fn core(&self) -> &EngineCore;
    /// The same, to change (the engines' own use).
    fn core_mut(&mut self) -> &mut EngineCore;

    /// Simulated time, t0.
    fn time(&self) -> f64 {
        self.core().time
    }
    /// Time step, t0.
    fn dt(&self) -> f64 {
        self.core().dt
    }
    /// Steps taken so far.
    fn steps(&self) -> u64 {
        self.core().steps
    }
    /// The particles' state.
    fn particles(&self) -> &ParticleSet {
        &self.core().particles
    }
    /// The container, analytic.
    fn container(&self) -> &Container {
        &self.core().container
    }
    /// Counts of the last step's contacts.
    fn summary(&self) -> &StepSummary {
        &self.core().summary
    }
    /// Asks the next steps to report `level` of each contact (off by default: it costs). What
    /// a lower level no longer fills is freed.
    fn set_recording(&mut self, level: Recording) {
        let core = self.core_mut();
        core.recording = level;
        if level < Recording::Full {
            core.records = Vec::new();
        }
        if level < Recording::PushingPairs {
            core.pushing_pairs = Vec::new();
        }
    }
    /// What the steps report now.
    fn recording(&self) -> Recording {
        self.core().recording
    }
    /// Records of the last step, with `Recording::Full`.
    fn contact_records(&self) -> Option<&[ContactRecord]> {
        let core = self.core();
        (core.recording == Recording::Full).then_some(&core.records[..])
    }
    /// The last step's pushing particle pairs, in the order of its records, with
    /// `Recording::PushingPairs` and up.
    fn pushing_pairs(&self) -> Option<&[PushingPair]> {
        let core = self.core();
        (core.recording >= Recording::PushingPairs).then_some(&core.pushing_pairs[..])
    }
    /// Adds a drive from `segment.start` on (a cycle start of the drive in force, not before
    /// the engine's time): what a live view's control does.
    fn change_drive(&mut self, segment: DriveSegment) {
        self.core_mut().container.drive.push(segment);
    }
    /// The particles that left through the `[sink]` since the engine started, in order.
    fn removed(&self) -> &[Removal] {
        &self.core().removed
    }
    /// Evaluates the forces afresh at the current state, histories not advanced (after a
    /// script moved or kicked particles: the next half kick must use the new state's forces).
    /// An engine whose step computes its forces from the state alone needs nothing.
    fn reevaluate(&mut self) {}
    /// The scene's bodies (None: it has none).
    fn bodies(&self) -> Option<BodiesView<'_>> {
        None
    }
    /// Guard events (`run.on_guard = "warn"`) since the engine started, in order.
    fn guard_events(&self) -> &[GuardEvent] {
        self.core().guards.events()
    }
}

/// The engine of the scene's mode, at t = 0.
pub fn build_engine(loaded: &LoadedScene) -> Box<dyn Engine> {
    match loaded.scene.run.mode {
        Mode::Dem => Box::new(DemEngine::new(loaded)),
        Mode::Impulse => Box::new(ImpulseEngine::new(loaded)),
    }
}

/// The engine of the scene's mode, continuing from a checkpointed state.
pub fn engine_from_state(loaded: &LoadedScene, state: &EngineState) -> Box<dyn Engine> {
    match loaded.scene.run.mode {
        Mode::Dem => Box::new(DemEngine::from_state(loaded, state)),
        Mode::Impulse => Box::new(ImpulseEngine::from_state(loaded, state)),
    }
}

/// The thread pool of `run.threads` (0: one thread per core), its threads named `name-k`.
fn thread_pool(threads: usize, name: &'static str) -> Arc<rayon::ThreadPool> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(move |k| format!("{name}-{k}"))
        .build()
        .expect("the engine's thread pool starts");
    Arc::new(pool)
}
