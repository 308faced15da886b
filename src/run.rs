//! `bnp run`: steps a loaded scene and hands each state to the run's sinks (series,
//! snapshots, VTK, and any extra ones), checkpointing where asked, with a progress observer and
//! a stop flag (Ctrl-C) that leaves every file valid.

use crate::engine::{build_engine, engine_from_state, Engine, EngineError};
use crate::output::checkpoint::{read_checkpoint, CheckpointError, Checkpointer, OutputPosition};
use crate::output::{
    write_particles, OutputError, RunDirectory, SeriesSink, Sink, SnapshotSink, VtkSink,
};
use crate::scene::{LoadedScene, SceneError};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How often (in steps) the observer hears about progress.
const PROGRESS_EVERY: u64 = 500;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{cause}; the state at the failure is in {saved}")]
    Engine { cause: EngineError, saved: PathBuf },
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
}

/// Options of one run beyond the scene itself.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Replace an existing run in `out`.
    pub overwrite: bool,
    /// Write `checkpoint.bin` this often (cycles, or t0 without vibration).
    pub checkpoint_every: Option<f64>,
    /// Continue the run in `out` from its checkpoint instead of starting one.
    pub resume: bool,
}

/// Where a run is, for progress displays.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    pub steps: u64,
    pub total_steps: u64,
    /// Simulated time, t0.
    pub time: f64,
    /// Simulated time in the scene's unit (cycles, or t0 without vibration).
    pub scene_time: f64,
}

/// Receives a run's progress and warnings (the CLI shows a progress bar).
pub trait RunObserver {
    fn warn(&mut self, message: &str);
    fn progress(&mut self, progress: &Progress);
    fn finish(&mut self, progress: &Progress);
}

/// What a finished (or stopped) run did.
#[derive(Debug, Clone)]
pub struct RunSummary {
    pub steps: u64,
    /// Simulated time reached, t0.
    pub time: f64,
    pub stopped_early: bool,
    pub wall_seconds: f64,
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
    run_scene_with(loaded, options, Vec::new(), stop, observer)
}

/// As [`run_scene`], also handing every step to the `extra` sinks (a live view, a frame file)
/// after the run's own series, snapshot and VTK sinks.
pub fn run_scene_with<'a>(
    loaded: &LoadedScene,
    options: &RunOptions,
    extra: Vec<Box<dyn Sink + 'a>>,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    if let Some(warning) = scene.check_time_step()? {
        observer.warn(&warning);
    }
    let started = Instant::now();
    let (dir, mut engine, position) = if options.resume {
        let dir = RunDirectory::open(&options.out);
        let checkpoint = read_checkpoint(&dir.checkpoint_path(), loaded.particles.len())?;
        let engine = engine_from_state(loaded, &checkpoint.state);
        (dir, engine, Some(checkpoint.output))
    } else {
        let dir = RunDirectory::create(&options.out, options.overwrite)?;
        // The run directory's scene names its packing by absolute path, so `--resume` finds it.
        let mut resolved = scene.clone();
        resolved.packing.file = resolved
            .packing
            .file
            .map(|f| std::path::absolute(loaded.base_dir.join(f)).unwrap_or_default());
        dir.write_scene(&resolved.to_resolved_toml())?;
        (dir, build_engine(loaded), None)
    };
    let mut sinks = standard_sinks(&dir, loaded, position.as_ref())?;
    sinks.extend(extra);
    for sink in sinks.iter_mut() {
        sink.start(engine.as_ref())?;
    }
    let checkpointer = options.checkpoint_every.map(|every| {
        let steps = (every * scene.time_unit() / engine.dt()).round() as u64;
        Checkpointer::new(&dir, steps)
    });
    let total_steps = loaded.total_steps();
    let progress = |engine: &dyn Engine| Progress {
        steps: engine.steps(),
        total_steps,
        time: engine.time(),
        scene_time: engine.time() / scene.time_unit(),
    };

    let mut stopped_early = false;
    while engine.steps() < total_steps {
        if stop.load(Ordering::Relaxed) {
            stopped_early = true;
            break;
        }
        let wants_contacts = |engine: &dyn Engine, sinks: &[Box<dyn Sink + 'a>]| {
            sinks.iter().any(|s| s.wants_contacts(engine))
        };
        if engine.contact_records().is_none() && wants_contacts(engine.as_ref(), &sinks) {
            engine.set_recording(true);
        }
        if let Err(cause) = engine.step() {
            let saved = dir.failed_particles();
            write_particles(&saved, scene, engine.particles())?;
            return Err(RunError::Engine { cause, saved });
        }
        for sink in sinks.iter_mut() {
            sink.write(engine.as_ref())?;
        }
        if engine.contact_records().is_some() && !wants_contacts(engine.as_ref(), &sinks) {
            engine.set_recording(false);
        }
        if let Some(checkpointer) = &checkpointer {
            checkpointer.write_if_due(engine.as_ref(), &sinks)?;
        }
        if engine.steps() % PROGRESS_EVERY == 0 {
            observer.progress(&progress(engine.as_ref()));
        }
    }
    for sink in sinks.iter_mut() {
        sink.finish()?;
    }
    observer.finish(&progress(engine.as_ref()));
    Ok(RunSummary {
        steps: engine.steps(),
        time: engine.time(),
        stopped_early,
        wall_seconds: started.elapsed().as_secs_f64(),
        out: dir.root,
    })
}

/// The outputs every run writes: `series.csv`, the CSV snapshots and their VTK twins, opened
/// fresh or at a checkpoint's `position`.
fn standard_sinks<'a>(
    dir: &RunDirectory,
    loaded: &LoadedScene,
    position: Option<&OutputPosition>,
) -> Result<Vec<Box<dyn Sink + 'a>>, OutputError> {
    let series = match position {
        Some(position) => SeriesSink::resume(dir, loaded, position)?,
        None => SeriesSink::create(dir, loaded)?,
    };
    let done = position.map_or(0, |p| p.snapshots_written as usize);
    Ok(vec![
        Box::new(series),
        Box::new(SnapshotSink::new(dir, loaded, done)),
        Box::new(VtkSink::new(dir, loaded, done)),
    ])
}
