//! `bnp run`: steps a loaded scene, writing the series, snapshots and resolved scene, with a
//! progress observer and a stop flag (Ctrl-C) that leaves every file valid.

use crate::engine::{build_engine, engine_from_state, Engine, EngineError};
use crate::output::checkpoint::{
    read_checkpoint, write_checkpoint, Checkpoint, CheckpointError, OutputPosition,
};
use crate::output::vtk::{write_collection, write_contacts_vtp, write_particles_vtp};
use crate::output::{
    snapshot_stem, write_contacts, write_particles, OutputError, RunDirectory, SeriesRecord,
    SeriesSink,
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
    pub snapshots: Vec<String>,
    pub out: PathBuf,
}

/// Which particles the series calls "large": the species with the largest diameter, when
/// there is more than one species.
pub fn large_mask(loaded: &LoadedScene, engine: &dyn Engine) -> Vec<bool> {
    let large = loaded.scene.large_species();
    engine
        .particles()
        .species
        .iter()
        .map(|&s| Some(s) == large)
        .collect()
}

/// The series row of the engine's current state.
pub fn series_record(engine: &dyn Engine, large: &[bool], time_unit: f64) -> SeriesRecord {
    let p = engine.particles();
    let (mut large_m, mut large_mz, mut large_mvz) = (0.0, 0.0, 0.0);
    let (mut small_m, mut small_mz, mut small_mvz) = (0.0, 0.0, 0.0);
    for i in 0..p.len() {
        let (m, z, vz) = (p.mass[i], p.position[i].z, p.velocity[i].z);
        if large[i] {
            large_m += m;
            large_mz += m * z;
            large_mvz += m * vz;
        } else {
            small_m += m;
            small_mz += m * z;
            small_mvz += m * vz;
        }
    }
    let s = engine.summary();
    let t = engine.time();
    SeriesRecord {
        t,
        cycle: t / time_unit,
        base_z: engine.container().base_z(t),
        large_z: (large_m > 0.0).then(|| large_mz / large_m),
        large_vz: (large_m > 0.0).then(|| large_mvz / large_m),
        small_com_z: if small_m > 0.0 {
            small_mz / small_m
        } else {
            f64::NAN
        },
        small_com_vz: if small_m > 0.0 {
            small_mvz / small_m
        } else {
            f64::NAN
        },
        coordination: 2.0 * s.particle_contacts as f64 / p.len() as f64,
        contacts: s.particle_contacts,
        wall_contacts: s.wall_contacts,
        base_contacts: s.base_contacts,
        base_force_z: s.base_force_z,
        kinetic_energy: p.kinetic_energy(),
        max_overlap: s.max_overlap,
    }
}

/// Runs the scene to its end (or until `stop` is set), writing every output into
/// `options.out`.
pub fn run_scene(
    loaded: &LoadedScene,
    options: &RunOptions,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let scene = &loaded.scene;
    if let Some(warning) = scene.check_time_step()? {
        observer.warn(&warning);
    }
    let dir = if options.resume {
        RunDirectory {
            root: options.out.clone(),
        }
    } else {
        RunDirectory::create(&options.out, options.overwrite)?
    };
    let started = Instant::now();
    let large;
    let (mut engine, mut series, mut next_row, snapshots_done) = if options.resume {
        let checkpoint = read_checkpoint(&dir.checkpoint_path(), loaded.particles.len())?;
        let engine = engine_from_state(loaded, &checkpoint.state);
        large = large_mask(loaded, engine.as_ref());
        let series = SeriesSink::resume(&dir.series_path(), checkpoint.output.series_bytes)?;
        (
            engine,
            series,
            checkpoint.output.next_row,
            checkpoint.output.snapshots_written as usize,
        )
    } else {
        // The run directory's scene names its packing by absolute path, so `--resume` finds it.
        let mut resolved = scene.clone();
        resolved.packing.file = resolved
            .packing
            .file
            .map(|f| std::path::absolute(loaded.base_dir.join(f)).unwrap_or_default());
        dir.write_scene(&resolved.to_resolved_toml())?;
        let mut series = SeriesSink::create(&dir.series_path())?;
        let engine = build_engine(loaded);
        large = large_mask(loaded, engine.as_ref());
        series.write(&series_record(engine.as_ref(), &large, scene.time_unit()))?;
        (engine, series, 1u64, 0)
    };
    let dt = engine.dt();
    let unit = scene.time_unit();
    let end = scene.duration_t0();
    let total_steps = loaded.total_steps();
    let series_interval = scene.run.series_every * unit;
    let checkpoint_steps = options
        .checkpoint_every
        .map(|c| ((c * unit / dt).round() as u64).max(1));
    let mut snapshot_times: Vec<f64> = scene
        .run
        .snapshots
        .iter()
        .map(|s| s * unit)
        .filter(|&t| t <= end + 0.5 * dt)
        .collect();
    snapshot_times.sort_by(f64::total_cmp);
    snapshot_times.dedup();
    let mut snapshots = snapshot_times.iter().skip(snapshots_done).peekable();
    let mut written = Vec::new();
    let mut snapshots_written = snapshots_done as u64;
    // Snapshots already in the .pvd collections (a resumed run lists the earlier ones too).
    let mut vtk_times: Vec<(f64, String)> = snapshot_times
        .iter()
        .take(snapshots_done)
        .map(|t| (t / unit, snapshot_stem(t / unit)))
        .collect();

    let mut stopped_early = false;
    while engine.steps() < total_steps {
        if stop.load(Ordering::Relaxed) {
            stopped_early = true;
            break;
        }
        let due = snapshots
            .peek()
            .is_some_and(|&&t| engine.time() + 1.5 * dt > t);
        if due && engine.contact_records().is_none() {
            engine.set_recording(true);
        }
        if let Err(cause) = engine.step() {
            let saved = dir.snapshot_dir().join("particles_failed.csv");
            write_particles(&saved, scene, engine.particles())?;
            return Err(RunError::Engine { cause, saved });
        }
        let t = engine.time();
        if t + 0.5 * dt >= next_row as f64 * series_interval {
            series.write(&series_record(engine.as_ref(), &large, unit))?;
            next_row = (t / series_interval + 0.5).floor() as u64 + 1;
        }
        if let Some(&&ts) = snapshots.peek() {
            if t + 0.5 * dt >= ts {
                let stem = snapshot_stem(ts / unit);
                write_particles(
                    &dir.snapshot_dir().join(format!("particles_{stem}.csv")),
                    scene,
                    engine.particles(),
                )?;
                let records = engine.contact_records().unwrap_or(&[]);
                write_contacts(
                    &dir.snapshot_dir().join(format!("contacts_{stem}.csv")),
                    records,
                )?;
                write_particles_vtp(
                    &dir.snapshot_dir().join(format!("particles_{stem}.vtp")),
                    engine.particles(),
                )?;
                write_contacts_vtp(
                    &dir.snapshot_dir().join(format!("contacts_{stem}.vtp")),
                    engine.particles(),
                    records,
                )?;
                vtk_times.push((ts / unit, stem.clone()));
                for kind in ["particles", "contacts"] {
                    let entries: Vec<(f64, String)> = vtk_times
                        .iter()
                        .map(|(t, s)| (*t, format!("{kind}_{s}.vtp")))
                        .collect();
                    write_collection(&dir.snapshot_dir().join(format!("{kind}.pvd")), &entries)?;
                }
                engine.set_recording(false);
                written.push(stem);
                snapshots.next();
                snapshots_written += 1;
            }
        }
        if checkpoint_steps.is_some_and(|every| engine.steps() % every == 0) {
            let series_bytes = std::fs::metadata(dir.series_path())
                .map_err(|source| OutputError::Io {
                    path: dir.series_path(),
                    source,
                })?
                .len();
            let output = OutputPosition {
                next_row,
                snapshots_written,
                series_bytes,
            };
            write_checkpoint(
                &dir.checkpoint_path(),
                &Checkpoint {
                    state: engine.state(),
                    output,
                },
            )?;
        }
        if engine.steps() % PROGRESS_EVERY == 0 {
            observer.progress(&Progress {
                steps: engine.steps(),
                total_steps,
                time: t,
                scene_time: t / unit,
            });
        }
    }
    let t = engine.time();
    observer.finish(&Progress {
        steps: engine.steps(),
        total_steps,
        time: t,
        scene_time: t / unit,
    });
    Ok(RunSummary {
        steps: engine.steps(),
        time: t,
        stopped_early,
        wall_seconds: started.elapsed().as_secs_f64(),
        snapshots: written,
        out: dir.root,
    })
}
