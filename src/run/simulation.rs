//! The one object a script holds (design §14): a scene, validated exactly as `bnp run`
//! validates it, made into a simulation to step, read and kick. `bnp run` is this object plus
//! its sinks and a progress bar.

use crate::engine::{
    build_engine, engine_from_state, ContactRecord, Engine, EngineError, EngineState, Recording,
};
use crate::output::{analysis_snapshot, SeriesFormat, SeriesRow};
use crate::scene::{prepare_scene, LoadedScene, PackedParticle, Scene, SceneError};
use bnp_analysis::report::{analyze, Analysis, AnalysisParams};
use rapier3d_f64::math::Vector;
use std::path::Path;

/// Why a simulation could not be built, stepped or changed.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    #[error(transparent)]
    /// The scene, its packing or a new state is invalid (the message names the key or the
    /// particle, and the fix).
    Scene(#[from] SceneError),
    #[error(transparent)]
    /// The engine met an unphysical state (the message names the cause and a fix).
    Engine(#[from] EngineError),
    #[error("{0}")]
    /// A request that does not fit the scene (cycles of a scene that does not vibrate, a
    /// state of the wrong length).
    Request(String),
}

/// A scene being simulated: its engine, clock and the state a script reads.
pub struct Simulation {
    loaded: LoadedScene,
    engine: Box<dyn Engine>,
    series: SeriesFormat,
    /// What the script asked the steps to record (the last step of each
    /// [`Simulation::step`] call records every contact, for [`Simulation::contacts`]).
    recording: Recording,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Simulation({:?}: {} particles, {:?} mode, t = {} t0 after {} steps of {} t0)",
            self.loaded.scene.name,
            self.engine.particles().len(),
            self.loaded.scene.run.mode,
            self.time(),
            self.steps(),
            self.dt()
        )
    }
}

impl Simulation {
    /// The simulation of `scene` at t = 0, after the checks `bnp run` makes: every key's
    /// range, the time step, the drive, the in-run analysis, and the packing (read from the
    /// scene's directory).
    pub fn new(scene: &Scene) -> Result<Simulation, SceneError> {
        let loaded = prepare_scene(scene.clone(), scene.dir.clone())?;
        Ok(Simulation::of_loaded(loaded))
    }

    /// The simulation of `scene` with its particles given in code instead of a packing file
    /// (a generated bed), checked as `bnp run` checks a scene and its packing.
    pub fn with_particles(
        scene: &Scene,
        particles: Vec<PackedParticle>,
    ) -> Result<Simulation, SceneError> {
        Ok(Simulation::of_loaded(LoadedScene::from_parts(
            scene.clone(),
            particles,
        )?))
    }

    /// The simulation of the scene file at `path` (as [`Scene::load`], then [`Simulation::new`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Simulation, SceneError> {
        Simulation::new(&Scene::load(path)?)
    }

    /// The simulation of a scene already validated with its particles, at t = 0.
    pub fn of_loaded(loaded: LoadedScene) -> Simulation {
        let engine = build_engine(&loaded);
        Simulation::with_engine(loaded, engine)
    }

    /// The simulation of a scene continued from a checkpointed `state`.
    pub fn resumed(loaded: LoadedScene, state: &EngineState) -> Simulation {
        let engine = engine_from_state(&loaded, state);
        Simulation::with_engine(loaded, engine)
    }

    fn with_engine(loaded: LoadedScene, engine: Box<dyn Engine>) -> Simulation {
        let series = SeriesFormat::new(&loaded.scene);
        Simulation {
            loaded,
            engine,
            series,
            recording: Recording::Off,
        }
    }

    /// Advances `n` steps of dt; the last one records every contact for
    /// [`Simulation::contacts`]. An unphysical state stops it with the cause (the state then
    /// is the failing step's).
    pub fn step(&mut self, n: u64) -> Result<(), SimulationError> {
        for k in 0..n {
            let level = if k + 1 == n {
                Recording::Full
            } else {
                self.recording
            };
            if self.engine.recording() != level {
                self.engine.set_recording(level);
            }
            self.engine.step()?;
        }
        Ok(())
    }

    /// Advances `cycles` vibration cycles (rounded to whole steps as `bnp run --cycles`).
    pub fn run_cycles(&mut self, cycles: f64) -> Result<(), SimulationError> {
        if !self.loaded.scene.counts_cycles() {
            return Err(SimulationError::Request(format!(
                "scene {} has no [vibration], so it has no cycles; run a duration (t0) instead",
                self.loaded.scene.name
            )));
        }
        self.step(self.steps_for(cycles * self.loaded.scene.time_unit(), "cycles")?)
    }

    /// Advances `duration` t0 (rounded to whole steps).
    pub fn run_duration(&mut self, duration: f64) -> Result<(), SimulationError> {
        self.step(self.steps_for(duration, "duration")?)
    }

    fn steps_for(&self, t0: f64, what: &str) -> Result<u64, SimulationError> {
        if !(t0.is_finite() && t0 >= 0.0) {
            return Err(SimulationError::Request(format!(
                "{what} must be a finite number >= 0, got {t0}"
            )));
        }
        Ok((t0 / self.dt()).round() as u64)
    }

    /// The scene as it runs (defaults resolved).
    pub fn scene(&self) -> &Scene {
        &self.loaded.scene
    }

    /// The scene with its particles.
    pub fn loaded(&self) -> &LoadedScene {
        &self.loaded
    }

    /// The engine, for sinks and benches.
    pub fn engine(&self) -> &dyn Engine {
        self.engine.as_ref()
    }

    /// The engine, to step with sinks (the run loop).
    pub fn engine_mut(&mut self) -> &mut dyn Engine {
        self.engine.as_mut()
    }

    /// Simulated time, t0.
    pub fn time(&self) -> f64 {
        self.engine.time()
    }

    /// Simulated time in vibration cycles (t f); t in t0 for a scene that does not vibrate.
    pub fn cycle(&self) -> f64 {
        self.time() / self.loaded.scene.time_unit()
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.engine.steps()
    }

    /// Time step, t0.
    pub fn dt(&self) -> f64 {
        self.engine.dt()
    }

    /// Particle centres, d0 (in the particle order of [`Simulation::ids`]).
    pub fn positions(&self) -> &[Vector] {
        &self.engine.particles().position
    }

    /// Velocities, d0/t0.
    pub fn velocities(&self) -> &[Vector] {
        &self.engine.particles().velocity
    }

    /// Angular velocities, 1/t0.
    pub fn spins(&self) -> &[Vector] {
        &self.engine.particles().spin
    }

    /// Radii, d0.
    pub fn radii(&self) -> &[f64] {
        &self.engine.particles().radius
    }

    /// Masses, m0.
    pub fn masses(&self) -> &[f64] {
        &self.engine.particles().mass
    }

    /// Each particle's id in the packing.
    pub fn ids(&self) -> &[i64] {
        &self.engine.particles().ids
    }

    /// Each particle's species name.
    pub fn species(&self) -> Vec<&str> {
        let names = &self.loaded.scene.species;
        (self.engine.particles().species.iter())
            .map(|&s| names[s].name.as_str())
            .collect()
    }

    /// Every contact of the last step (particle pairs, walls, base and boundaries; columns
    /// and units as `contacts_<time>.csv`); empty before the first step.
    pub fn contacts(&self) -> &[ContactRecord] {
        self.engine.contact_records().unwrap_or(&[])
    }

    /// The `series.csv` row of the current state, by column name.
    pub fn series_row(&mut self) -> SeriesRow {
        self.series.row(self.engine.as_ref())
    }

    /// The force-network analysis of the last step's contacts (the keys of `bnp analyze
    /// --json`, Section III B-C of the paper), with the default parameters.
    pub fn analyze(&self) -> Analysis {
        self.analyze_with(&AnalysisParams::default())
    }

    /// The same with `params` (MST passes, elongation, bins).
    pub fn analyze_with(&self, params: &AnalysisParams) -> Analysis {
        analyze(
            &analysis_snapshot(self.engine.particles(), self.contacts()),
            params,
        )
    }

    /// Places the particles at `positions` (d0) with `velocities` (d0/t0), in the order of
    /// [`Simulation::ids`], keeping their spins and contact histories: a script's kick or
    /// move between steps. Checked as a packing is, with the boundaries where they are now
    /// (inside the container, out of the sink, no overlap above `packing.overlap_tolerance`);
    /// the forces are then evaluated afresh at the new state. Nothing changes on an error.
    pub fn set_state(
        &mut self,
        positions: &[Vector],
        velocities: &[Vector],
    ) -> Result<(), SimulationError> {
        let n = self.engine.particles().len();
        for (what, len) in [
            ("positions", positions.len()),
            ("velocities", velocities.len()),
        ] {
            if len != n {
                return Err(SimulationError::Request(format!(
                    "{what}: {len} given for the {n} particles of the simulation; give one per particle, in the order of ids"
                )));
            }
        }
        let p = self.engine.particles();
        let particles: Vec<PackedParticle> = (0..n)
            .map(|i| PackedParticle {
                id: p.ids[i],
                species: self.loaded.scene.species[p.species[i]].name.as_str().into(),
                position: positions[i],
                radius: p.radius[i],
                velocity: velocities[i],
                spin: p.spin[i],
            })
            .collect();
        for (i, q) in particles.iter().enumerate() {
            if !(q.position.is_finite() && q.velocity.is_finite()) {
                return Err(SimulationError::Request(format!(
                    "particle {} (index {i}): its position or velocity is not finite",
                    q.id
                )));
            }
        }
        self.loaded.scene.check_state(&particles, self.time())?;
        let mut state = self.engine.state();
        state.position = positions.to_vec();
        state.velocity = velocities.to_vec();
        self.engine = engine_from_state(&self.loaded, &state);
        self.engine.reevaluate();
        Ok(())
    }
}
