//! `bnp run`: steps a loaded scene and hands each state to the run's sinks (series,
//! snapshots, VTK, and any extra ones), checkpointing where asked, with a progress observer and
//! a stop flag (Ctrl-C) that leaves every file valid.

pub mod resources;
mod simulation;

pub use simulation::{Simulation, SimulationError};

use crate::engine::EngineError;
use crate::output::checkpoint::{read_checkpoint, CheckpointError, Checkpointer};
use crate::output::OutputPosition;
use crate::output::{
    write_particles, AnalysisSink, ContactStreamSink, EventsSink, OutputError, RemovedSink,
    RunDirectory, SeriesSink, Sink, SnapshotSink, VtkSink,
};
use crate::scene::{LoadedScene, SceneError};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How often (in steps) the observer hears about progress.
const PROGRESS_EVERY: u64 = 500;

#[derive(Debug, thiserror::Error)]
/// Why a run stopped with an error.
pub enum RunError {
    #[error(transparent)]
    /// The scene is invalid.
    Scene(#[from] SceneError),
    #[error(transparent)]
    /// An output could not be written.
    Output(#[from] OutputError),
    #[error("{cause}; the state at the failure is in {saved}")]
    /// The engine met an unphysical state.
    Engine {
        /// What happened.
        cause: EngineError,
        /// Where the state at the failure was written.
        saved: PathBuf,
    },
    #[error(transparent)]
    /// The checkpoint could not be read or written.
    Checkpoint(#[from] CheckpointError),
    #[error("{0}")]
    /// A resume was asked for something it cannot do.
    Resume(String),
    #[error("{0}")]
    /// The request does not fit the scene (a length in a unit it does not count in, a view
    /// that cannot be served).
    Request(String),
}

/// What `bnp run` is asked: a scene file with its overrides, or a run directory to resume,
/// and where to write.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    /// The scene file (None with `resume`).
    pub scene: Option<PathBuf>,
    /// A run directory to continue from its checkpoint.
    pub resume: Option<PathBuf>,
    /// `key.path=value` overrides of `--set` (on a resume, only [`RESUMABLE_KEYS`]).
    pub overrides: Vec<String>,
    /// The keys the run's options set (`--cycles` sets `run.cycles`, `--dt` `run.dt`, ...).
    pub option_keys: Vec<String>,
    /// Whether the length was given in cycles (`--cycles`) or in t0 (`--duration`).
    pub cycles_given: bool,
    /// See `cycles_given`.
    pub duration_given: bool,
    /// The run directory (default `runs/<scene name>`).
    pub out: Option<PathBuf>,
    /// Replace an existing run in `out`.
    pub overwrite: bool,
}

impl RunRequest {
    /// The scene the request runs, loaded and checked, and where its run goes: a resume takes
    /// only the overrides that change no result ([`RESUMABLE_KEYS`]), and a length in the unit
    /// the scene does not count in is refused (it would do nothing).
    pub fn resolve(&self) -> Result<(LoadedScene, RunOptions), RunError> {
        let (scene_path, out) = match (&self.resume, &self.scene) {
            (Some(dir), _) => (dir.join("scene.toml"), Some(dir.clone())),
            (None, Some(scene)) => (scene.clone(), self.out.clone()),
            (None, None) => {
                return Err(RunError::Request(
                    "give a scene file, or --resume DIR to continue a run".into(),
                ))
            }
        };
        if self.resume.is_some() {
            check_resume_overrides(&self.overrides)?;
            // Of the options, a resume takes only the run's length and its checkpoints.
            let lengths = ["run.cycles", "run.duration", "run.checkpoint_every"];
            if let Some(other) = (self.option_keys.iter())
                .map(|o| o.split_once('=').map_or(o.as_str(), |(k, _)| k))
                .find(|k| !lengths.contains(k))
            {
                return Err(RunError::Resume(format!(
                    "{other} cannot change on --resume: the run continues with the scene it started with"
                )));
            }
        }
        let all: Vec<String> = self
            .overrides
            .iter()
            .chain(&self.option_keys)
            .cloned()
            .collect();
        let loaded = crate::scene::load_scene(&scene_path, &all)?;
        let vibrating = loaded.scene.counts_cycles();
        let shown = scene_path.display();
        if self.cycles_given && !vibrating {
            return Err(RunError::Request(format!("--cycles does nothing here: scene {shown} has no [vibration], so its length is run.duration; give --duration (t0)")));
        }
        if self.duration_given && vibrating {
            return Err(RunError::Request(format!("--duration does nothing here: scene {shown} vibrates, so its length is run.cycles; give --cycles")));
        }
        let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&loaded.scene.name));
        let options = RunOptions {
            out,
            // A resume continues the run named; only a sweep continues a staged overwrite.
            overwrite: self.overwrite && self.resume.is_none(),
            resume: self.resume.is_some(),
        };
        Ok((loaded, options))
    }
}

/// Options of one run beyond the scene itself.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The run directory.
    pub out: PathBuf,
    /// Replace an existing run in `out`.
    pub overwrite: bool,
    /// Continue the run in `out` from its checkpoint instead of starting one (with
    /// `overwrite`: continue the interrupted replacement staged beside `out`, and put it in
    /// place of the old run at its end).
    pub resume: bool,
}

/// Where a run is, for progress displays.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Steps done.
    pub steps: u64,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// Simulated time, t0.
    pub time: f64,
    /// Simulated time in the scene's unit (cycles, or t0 without vibration).
    pub scene_time: f64,
    /// Wall time the run has been held so far (a live view paused), s: rates and ETAs leave
    /// it out.
    pub held_seconds: f64,
}

/// Receives a run's progress and warnings (the CLI shows a progress bar).
pub trait RunObserver {
    /// A warning about the scene, before the first step.
    fn warn(&mut self, message: &str);
    /// Called every few hundred steps.
    fn progress(&mut self, progress: &Progress);
    /// Called once, at the end.
    fn finish(&mut self, progress: &Progress);
}

/// What a finished (or stopped) run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Steps done.
    pub steps: u64,
    /// Simulated time reached, t0.
    pub time: f64,
    /// Whether a stop request (Ctrl-C) ended the run before its end.
    pub stopped_early: bool,
    /// Wall time of the run, s.
    pub wall_seconds: f64,
    /// Guards that fired in `run.on_guard = "warn"` mode (each a row of `events.csv`).
    pub guard_events: usize,
    /// The checkpoint's time a resumed run continued from, t0.
    pub resumed_from: Option<f64>,
    /// The run directory.
    pub out: PathBuf,
}

/// Runs the scene to its end (or until `stop` is set), writing every output into
/// `options.out`.
pub fn run_scene(
    loaded: &LoadedScene,
    options: &RunOptions,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    run_scene_with(loaded, options, |_| Vec::new(), stop, observer)
}

/// As [`run_scene`], also handing every step to the sinks `extra` makes for the run's
/// directory (a live view, which records its drive changes there), after the run's own series, snapshot and VTK sinks.
pub fn run_scene_with<'a>(
    loaded: &LoadedScene,
    options: &RunOptions,
    extra: impl FnOnce(&RunDirectory) -> Vec<Box<dyn Sink + 'a>>,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    if let Some(warning) = scene.check_time_step()? {
        observer.warn(&warning);
    }
    for warning in scene.warnings() {
        observer.warn(&warning);
    }
    let started = Instant::now();
    let (dir, mut sim, resumed) = open_run(loaded, options)?;
    let resume_from = resumed.as_ref().map(|(p, _)| (p, sim.time()));
    let mut sinks = standard_sinks(&dir, loaded, resume_from)?;
    sinks.extend(extra(&dir));
    if let Some((_, checkpoint_time)) = resumed {
        // Recorded once every output has accepted the resume, so a refused one changes nothing.
        record_resumed_scene(&dir, loaded, checkpoint_time)?;
    }
    for sink in sinks.iter_mut() {
        sink.start(sim.engine())?;
    }
    let checkpointer = scene.run.checkpoint_every.map(|every| {
        let steps = (every * scene.time_unit() / sim.dt()).round() as u64;
        let base = resume_from.map_or_else(OutputPosition::default, |(p, _)| *p);
        Checkpointer::new(&dir, steps, base)
    });
    let total_steps = loaded.total_steps();
    let progress = |sim: &Simulation, sinks: &[Box<dyn Sink + 'a>]| Progress {
        steps: sim.steps(),
        total_steps,
        time: sim.time(),
        scene_time: sim.cycle(),
        held_seconds: sinks
            .iter()
            .map(|s| s.held())
            .sum::<Duration>()
            .as_secs_f64(),
    };

    observer.progress(&progress(&sim, &sinks));
    let mut stopped_early = false;
    while sim.steps() < total_steps {
        if stop.load(Ordering::Relaxed) {
            stopped_early = true;
            break;
        }
        for sink in sinks.iter_mut() {
            sink.steer(sim.engine_mut())?;
        }
        if stop.load(Ordering::Relaxed) {
            stopped_early = true;
            break;
        }
        let engine = sim.engine_mut();
        let needed = sinks
            .iter()
            .map(|s| s.recording_needed(engine))
            .max()
            .unwrap_or_default();
        if engine.recording() != needed {
            engine.set_recording(needed);
        }
        if let Err(cause) = engine.step() {
            let saved = dir.failed_particles();
            write_particles(&saved, scene, engine.particles())?;
            return Err(RunError::Engine { cause, saved });
        }
        for sink in sinks.iter_mut() {
            sink.write(sim.engine())?;
        }
        if let Some(checkpointer) = &checkpointer {
            checkpointer.write_if_due(sim.engine(), &sinks)?;
        }
        if sim.steps() % PROGRESS_EVERY == 0 {
            observer.progress(&progress(&sim, &sinks));
        }
        if sim.engine().particles().is_empty() && !sim.engine().removed().is_empty() {
            // A sink took the last particle: nothing is left to step or to average (a scene
            // of bodies alone has no particle to begin with).
            observer.warn(&format!(
                "the sink has removed every particle by t = {:.4} t0: the run ends there (removed.csv lists them all)",
                sim.time()
            ));
            break;
        }
    }
    for sink in sinks.iter_mut() {
        sink.finish()?;
    }
    if let Some(checkpointer) = &checkpointer {
        // The end (or the stop) too, so the run can be extended or continued from here.
        checkpointer.write_final(sim.engine(), &sinks)?;
    }
    observer.finish(&progress(&sim, &sinks));
    let dir = if dir.root != options.out {
        dir.replace(&options.out)?
    } else {
        dir
    };
    Ok(RunSummary {
        steps: sim.steps(),
        time: sim.time(),
        stopped_early,
        wall_seconds: started.elapsed().as_secs_f64(),
        guard_events: sim.engine().guard_events().len(),
        resumed_from: resume_from.map(|(_, t)| t),
        out: dir.root,
    })
}

/// Where a run writes, the simulation it steps, and (for a resume) where its outputs stood and
/// the checkpoint's time.
type OpenedRun = (RunDirectory, Simulation, Option<(OutputPosition, f64)>);

/// The run directory and the simulation a run starts from: a checkpoint's state for a resume
/// (checked first), or a fresh simulation in a new directory (beside the old run for
/// `--overwrite`) with the resolved scene written.
fn open_run(loaded: &LoadedScene, options: &RunOptions) -> Result<OpenedRun, RunError> {
    Ok(if options.resume {
        let dir = if options.overwrite {
            RunDirectory::replacement_of(&options.out)
        } else {
            RunDirectory::open(&options.out)
        };
        let checkpoint = read_checkpoint(&dir.checkpoint_path(), loaded.particles.len())?;
        check_resume_target(loaded, checkpoint.state.time)?;
        let time = checkpoint.state.time;
        let sim = Simulation::resumed(loaded.clone(), &checkpoint.state);
        (dir, sim, Some((checkpoint.output, time)))
    } else {
        let dir = if options.overwrite && RunDirectory::holds_run(&options.out) {
            RunDirectory::create_replacement(&options.out)?
        } else {
            RunDirectory::create(&options.out)?
        };
        dir.write_scene(&recorded_scene(loaded).to_resolved_toml())?;
        (dir, Simulation::of_loaded(loaded.clone()), None)
    })
}

/// The scene as the run directory records it: its packing named by absolute path, so
/// `--resume` and a rerun of the run's `scene.toml` find it from anywhere.
pub fn recorded_scene(loaded: &LoadedScene) -> crate::scene::Scene {
    let mut scene = loaded.scene.clone();
    scene.packing.file = scene
        .packing
        .file
        .map(|f| std::path::absolute(loaded.base_dir.join(f)).unwrap_or_default());
    scene
}

/// The run's outputs: `series.csv`, the CSV snapshots and their VTK twins, `events.csv`, and
/// the in-run analysis and the contact stream when the scene asks for them; opened fresh or at
/// a checkpoint's `position`.
fn standard_sinks<'a>(
    dir: &RunDirectory,
    loaded: &LoadedScene,
    resume_from: Option<(&OutputPosition, f64)>,
) -> Result<Vec<Box<dyn Sink + 'a>>, OutputError> {
    let (series, events) = match resume_from {
        Some((position, time)) => (
            SeriesSink::resume(dir, loaded, position)?,
            EventsSink::resume(dir, time)?,
        ),
        None => (SeriesSink::create(dir, loaded)?, EventsSink::create(dir)),
    };
    let position = resume_from.map(|(p, _)| p);
    let done = position.map_or(0, |p| p.snapshots_written as usize);
    let mut sinks: Vec<Box<dyn Sink + 'a>> = vec![
        Box::new(series),
        Box::new(SnapshotSink::new(dir, loaded, done)),
        Box::new(VtkSink::new(dir, loaded, done)),
        Box::new(events),
    ];
    if loaded.scene.sink.is_some() {
        sinks.push(Box::new(match resume_from {
            Some((_, time)) => RemovedSink::resume(dir, time)?,
            None => RemovedSink::create(dir)?,
        }));
    }
    if let Some(analysis) = AnalysisSink::new(dir, loaded, position)? {
        sinks.push(Box::new(analysis));
    }
    if let Some(stream) = ContactStreamSink::new(dir, loaded, position)? {
        sinks.push(Box::new(stream));
    }
    if let Some(frames) = crate::output::FrameFileSink::new(dir, loaded, position)? {
        sinks.push(Box::new(frames));
    }
    Ok(sinks)
}

/// Scene keys a resume may `--set`: outputs that start from the checkpoint on and change no
/// result (the in-run analysis, the contact stream and the view's frames).
pub const RESUMABLE_KEYS: [&str; 8] = [
    "run.analyze_every",
    "run.analyses",
    "run.pdf_every",
    "run.mst_every",
    "run.correlation_every",
    "run.length_every",
    "run.contacts_every",
    "run.frames_every",
];

/// Refuses a `--set` on a resume that would change anything but [`RESUMABLE_KEYS`].
pub fn check_resume_overrides(overrides: &[String]) -> Result<(), RunError> {
    for o in overrides {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        if !RESUMABLE_KEYS.contains(&key) {
            return Err(RunError::Resume(format!(
                "--set {key} cannot change on --resume: the run continues with the scene it started with. A resume may set only {} (and --cycles, --duration, --checkpoint-every)",
                RESUMABLE_KEYS.join(", ")
            )));
        }
    }
    Ok(())
}

/// A resume continues to the scene's end, which must not lie before the checkpoint: rows and
/// snapshots past a shorter target would be cut off.
fn check_resume_target(loaded: &LoadedScene, checkpoint_time: f64) -> Result<(), RunError> {
    let scene = &loaded.scene;
    let end = scene.duration_t0();
    if checkpoint_time > end + 0.5 * loaded.dt() {
        let unit = scene.time_unit();
        let (key, flag) = if scene.counts_cycles() {
            ("run.cycles", "--cycles")
        } else {
            ("run.duration", "--duration")
        };
        return Err(RunError::Resume(format!(
            "the checkpoint is at {:.4} (t = {checkpoint_time:.4} t0), past the requested end {:.4} ({key}); nothing was changed. Give {flag} of at least {:.4} to extend the run",
            checkpoint_time / unit,
            end / unit,
            checkpoint_time / unit
        )));
    }
    Ok(())
}

/// Rewrites the run's `scene.toml` with the scene it resumes with, keeping its history: a
/// changed length or checkpoint interval gets a comment line with the time it took effect.
fn record_resumed_scene(
    dir: &RunDirectory,
    loaded: &LoadedScene,
    checkpoint_time: f64,
) -> Result<(), RunError> {
    let path = dir.scene_path();
    let old_text = std::fs::read_to_string(&path).map_err(|source| OutputError::Io {
        path: path.clone(),
        source,
    })?;
    let old = crate::scene::Scene::from_toml_str(&old_text, &path)?;
    let (was, now) = (&old.run, &loaded.scene.run);
    let mut changes = Vec::new();
    if was.cycles != now.cycles {
        changes.push(format!("run.cycles {} -> {}", was.cycles, now.cycles));
    }
    if was.duration != now.duration {
        changes.push(format!("run.duration {} -> {}", was.duration, now.duration));
    }
    if was.checkpoint_every != now.checkpoint_every {
        changes.push(format!(
            "run.checkpoint_every {:?} -> {:?}",
            was.checkpoint_every, now.checkpoint_every
        ));
    }
    // The outputs a resume may set (they change no result), named as in the scene.
    let table = |r: &crate::scene::RunParams| toml::Table::try_from(r).unwrap_or_default();
    let (was_table, now_table) = (table(was), table(now));
    for key in RESUMABLE_KEYS {
        let name = key.trim_start_matches("run.");
        let show = |t: &toml::Table| t.get(name).map_or("none".to_string(), |v| v.to_string());
        if was_table.get(name) != now_table.get(name) {
            changes.push(format!(
                "{key} {} -> {}",
                show(&was_table),
                show(&now_table)
            ));
        }
    }
    if changes.is_empty() {
        return Ok(());
    }
    let note = format!(
        "# resumed at t = {checkpoint_time} t0 with {}",
        changes.join(", ")
    );
    dir.rewrite_scene(&loaded.scene.to_resolved_toml(), &note)?;
    Ok(())
}
