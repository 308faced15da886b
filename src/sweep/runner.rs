//! Running a sweep's cases: each an ordinary run directory `DIR/<case>/`, on a pool of jobs
//! over the machine's cores. A case's status (finished, failed with its error, stopped) is
//! `DIR/status/<case>.toml`; a second call skips finished cases, resumes stopped or killed ones
//! from their checkpoints and retries failed ones. Prepared packings go to `DIR/packings/`.

use super::plan::{Case, Sweep};
use super::SweepError;
use crate::output::RunDirectory;
use crate::prepare::{prepare_packing, PrepareParams};
use crate::run::{run_scene, Progress, RunObserver, RunOptions};
use crate::scene::{prepare_scene, Scene};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What became of a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CaseState {
    /// Ran to its end.
    Finished,
    /// Stopped with an error (recorded).
    Failed,
    /// Stopped (Ctrl-C) before its end: the next call resumes it.
    Stopped,
}

/// `DIR/status/<case>.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseStatus {
    /// What became of it.
    pub state: CaseState,
    /// Wall time of the case over every call that ran it (a killed call's part is lost), s.
    pub wall_seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    /// The error, for a failed case.
    pub error: Option<String>,
    /// The checkpoint time (t0) the call that wrote this status resumed the case from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resumed_from: Option<f64>,
}

impl CaseStatus {
    /// What became of the case, in a few words (for the progress lines and `--case`).
    pub fn describe(&self, skipped: bool) -> String {
        let resumed = self.resumed_from.map_or(String::new(), |t| {
            format!(", resumed from its checkpoint at t = {t:.4} t0")
        });
        match (self.state, skipped) {
            (_, true) => "finished before: skipped".to_string(),
            (CaseState::Finished, _) => format!("finished in {:.0} s{resumed}", self.wall_seconds),
            (CaseState::Stopped, _) => format!("stopped{resumed}; the next call resumes it"),
            (CaseState::Failed, _) => {
                format!("FAILED: {}", self.error.as_deref().unwrap_or("no message"))
            }
        }
    }
}

fn status_path(out: &Path, case: &Case) -> PathBuf {
    out.join("status").join(format!("{}.toml", case.name))
}

/// The recorded status of `case`, if any.
pub fn read_status(out: &Path, case: &Case) -> Option<CaseStatus> {
    let text = std::fs::read_to_string(status_path(out, case)).ok()?;
    toml::from_str(&text).ok()
}

fn write_status(out: &Path, case: &Case, status: &CaseStatus) -> Result<(), SweepError> {
    let path = status_path(out, case);
    let io = |source| SweepError::Io {
        path: path.clone(),
        source,
    };
    std::fs::create_dir_all(path.parent().expect("status files live in a folder")).map_err(io)?;
    let staged = path.with_extension("toml.partial");
    std::fs::write(
        &staged,
        toml::to_string(status).expect("a status serialises"),
    )
    .map_err(io)?;
    std::fs::rename(&staged, &path).map_err(io)
}

/// How a sweep runs.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Where the case directories go.
    pub out: PathBuf,
    /// Cases at once.
    pub jobs: usize,
    /// `run.threads` of each case whose scene leaves it at 0 (all cores): the machine's cores
    /// shared among the jobs. Results do not depend on it.
    pub threads_per_case: usize,
}

impl SweepOptions {
    /// `jobs` cases at once (0: one per core), sharing the machine's cores.
    pub fn new(out: PathBuf, jobs: usize) -> SweepOptions {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let jobs = if jobs == 0 { cores } else { jobs };
        SweepOptions {
            out,
            jobs,
            threads_per_case: (cores / jobs).max(1),
        }
    }
}

/// Where a sweep stands, for a progress line.
#[derive(Debug, Clone, Default)]
pub struct SweepProgress {
    /// Cases of the sweep.
    pub cases: usize,
    /// Finished cases (skipped ones included).
    pub finished: usize,
    /// Failed cases.
    pub failed: usize,
    /// Cases running now.
    pub running: usize,
    /// Finished cases plus the running ones' fractions done, over the cases: the sweep's share
    /// done (for an ETA).
    pub work_done: f64,
}

/// Tells the running cases' progress to whoever watches the sweep.
pub trait SweepObserver: Send + Sync {
    /// Called as the running cases advance.
    fn progress(&self, progress: &SweepProgress);
    /// A case ended (skipped cases too, with `skipped`).
    fn case_ended(&self, case: &Case, status: &CaseStatus, skipped: bool);
}

/// Shared state of the pool: each running case's fraction done.
struct Board {
    cases: usize,
    fractions: Mutex<HashMap<usize, f64>>,
    finished: AtomicUsize,
    failed: AtomicUsize,
}

impl Board {
    fn progress(&self) -> SweepProgress {
        let fractions = self.fractions.lock().expect("no thread panics holding it");
        let finished = self.finished.load(Ordering::Relaxed);
        SweepProgress {
            cases: self.cases,
            finished,
            failed: self.failed.load(Ordering::Relaxed),
            running: fractions.len(),
            work_done: (finished as f64 + fractions.values().sum::<f64>())
                / self.cases.max(1) as f64,
        }
    }
}

/// A case's run observer: its fraction done on the board.
struct CaseObserver<'a> {
    index: usize,
    board: &'a Board,
    observer: &'a dyn SweepObserver,
}

impl RunObserver for CaseObserver<'_> {
    fn warn(&mut self, _message: &str) {}
    fn progress(&mut self, p: &Progress) {
        let fraction = p.steps as f64 / p.total_steps.max(1) as f64;
        self.board
            .fractions
            .lock()
            .expect("no thread panics holding it")
            .insert(self.index, fraction);
        self.observer.progress(&self.board.progress());
    }
    fn finish(&mut self, _p: &Progress) {}
}

/// One lock per prepared packing, so two cases that share one prepare it once.
type PackingLocks = Mutex<HashMap<String, Arc<Mutex<()>>>>;

/// The prepared packing of `case`, made if it does not exist yet.
fn prepared_packing(
    sweep: &Sweep,
    case: &Case,
    out: &Path,
    locks: &PackingLocks,
) -> Result<PathBuf, SweepError> {
    let name = sweep.packing_name(case);
    let path = out.join("packings").join(format!("{name}.csv"));
    let lock = locks
        .lock()
        .expect("no thread panics holding it")
        .entry(name)
        .or_default()
        .clone();
    let _held = lock.lock().expect("no thread panics holding it");
    if path.exists() {
        return Ok(path);
    }
    std::fs::create_dir_all(path.parent().expect("in a folder")).map_err(|source| {
        SweepError::Io {
            path: path.clone(),
            source,
        }
    })?;
    let scene = sweep.scene_of(case, None)?;
    let how = PrepareParams {
        seed: None,
        compact: Some(Default::default()),
        settle: Default::default(),
        layout: crate::prepare::Layout::default(),
    };
    prepare_packing(&scene, &sweep.path, &path, &how, &mut |_| {})?;
    Ok(path)
}

/// Refuses to resume a case whose run directory holds another scene (the sweep file changed
/// since it started): only the length and the checkpoint interval may differ.
fn check_same_scene(dir: &RunDirectory, scene: &Scene, case: &Case) -> Result<(), SweepError> {
    let path = dir.scene_path();
    let text = std::fs::read_to_string(&path).map_err(|source| SweepError::Io {
        path: path.clone(),
        source,
    })?;
    let comparable = |s: &Scene| {
        let mut t = toml::Table::try_from(s).unwrap_or_default();
        if let Some(toml::Value::Table(run)) = t.get_mut("run") {
            for key in ["cycles", "duration", "checkpoint_every", "threads"] {
                run.remove(key);
            }
        }
        t
    };
    let started = Scene::from_toml_str(&text, &path)?;
    if comparable(&started) != comparable(scene) {
        return Err(SweepError::Changed {
            case: case.name.clone(),
            dir: dir.root.clone(),
        });
    }
    Ok(())
}

/// Runs `case` into `DIR/<case>/` (resuming it from its checkpoint when it has one), unless it
/// is finished; records and returns its status (and whether it was skipped).
pub fn run_case(
    sweep: &Sweep,
    case: &Case,
    options: &SweepOptions,
    stop: &AtomicBool,
    observer: &mut dyn RunObserver,
    locks: &PackingLocks,
) -> Result<(CaseStatus, bool), SweepError> {
    let out = &options.out;
    let before = read_status(out, case);
    if let Some(status) = before.as_ref().filter(|s| s.state == CaseState::Finished) {
        return Ok((status.clone(), true));
    }
    let started = Instant::now();
    let outcome: Result<crate::run::RunSummary, SweepError> = (|| {
        let packing = if sweep.prepare {
            Some(prepared_packing(sweep, case, out, locks)?)
        } else {
            None
        };
        let mut scene = sweep.scene_of(case, packing.as_deref())?;
        if scene.run.threads == 0 {
            scene.run.threads = options.threads_per_case;
        }
        // Every case checkpoints (each cycle, or t0 without vibration, unless the file says).
        scene.run.checkpoint_every.get_or_insert(1.0);
        let loaded = prepare_scene(scene, sweep.base_dir()).map_err(|source| SweepError::Case {
            case: case.name.clone(),
            source,
        })?;
        let dir_path = out.join(&case.name);
        let resumable = |dir: &RunDirectory| {
            RunDirectory::holds_run(&dir.root) && dir.checkpoint_path().exists()
        };
        // A killed case resumes from its checkpoint: in its directory, or in the replacement
        // staged beside it when the attempt killed was one that started it afresh.
        let (dir, staged) = (
            RunDirectory::open(&dir_path),
            RunDirectory::replacement_of(&dir_path),
        );
        let (resume, overwrite) = if resumable(&staged) {
            check_same_scene(&staged, &loaded.scene, case)?;
            (true, true)
        } else if resumable(&dir) {
            check_same_scene(&dir, &loaded.scene, case)?;
            (true, false)
        } else {
            (false, true)
        };
        let options = RunOptions {
            out: dir_path,
            overwrite,
            resume,
        };
        Ok(run_scene(&loaded, &options, stop, observer)?)
    })();
    let earlier = before.map_or(0.0, |s| {
        if s.state == CaseState::Stopped {
            s.wall_seconds
        } else {
            0.0
        }
    });
    let wall_seconds = earlier + started.elapsed().as_secs_f64();
    let status = match outcome {
        Ok(summary) => CaseStatus {
            state: if summary.stopped_early {
                CaseState::Stopped
            } else {
                CaseState::Finished
            },
            wall_seconds,
            error: None,
            resumed_from: summary.resumed_from,
        },
        Err(e) => CaseStatus {
            state: CaseState::Failed,
            wall_seconds,
            error: Some(e.to_string()),
            resumed_from: None,
        },
    };
    write_status(out, case, &status)?;
    Ok((status, false))
}

/// What a sweep call did.
#[derive(Debug, Clone, Default)]
pub struct SweepReport {
    /// Cases that ran to their end in this call.
    pub finished: usize,
    /// Cases that failed.
    pub failed: usize,
    /// Cases stopped by Ctrl-C (resumed by the next call).
    pub stopped: usize,
    /// Finished before this call.
    pub skipped: usize,
    /// Wall time of the call, s.
    pub wall_seconds: f64,
}

/// Keeps a copy of the sweep file in `out` (what `bnp sweep collect` reads the cases from),
/// headed by the original's path.
pub fn keep_sweep_file(sweep: &Sweep, out: &Path) -> Result<(), SweepError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| SweepError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let copy = out.join(super::plan::SWEEP_COPY);
    // A sweep read from its own copy (a resubmitted SLURM task) leaves it alone: other tasks
    // may be reading it.
    let same = |a: &Path, b: &Path| matches!((a.canonicalize(), b.canonicalize()), (Ok(a), Ok(b)) if a == b);
    if same(&sweep.path, &copy) {
        return Ok(());
    }
    let text = std::fs::read_to_string(&sweep.path).map_err(io(&sweep.path))?;
    // The copy's relative paths still start where the original's do: it records the place.
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| SweepError::Invalid {
        path: sweep.path.clone(),
        message: e.to_string(),
    })?;
    let base = std::path::absolute(sweep.base_dir()).unwrap_or_else(|_| sweep.base_dir());
    if let Some(toml::Value::Table(t)) = table.get_mut("sweep") {
        t.entry("base_dir")
            .or_insert_with(|| toml::Value::String(base.display().to_string()));
    }
    let source = std::path::absolute(&sweep.path).unwrap_or_else(|_| sweep.path.clone());
    let body = format!(
        "# copy of {}, kept by the sweep (its relative paths start at sweep.base_dir)\n{}",
        source.display(),
        toml::to_string(&table).expect("a TOML table serialises")
    );
    // Written whole, then renamed: a task never reads half a file.
    let partial = copy.with_extension("toml.partial");
    std::fs::write(&partial, body).map_err(io(&partial))?;
    std::fs::rename(&partial, &copy).map_err(io(&copy))
}

/// Runs every case not finished yet, `options.jobs` at a time, until all are done or `stop`
/// is set (running cases then stop at a checkpoint). A failed case is recorded and the others
/// go on.
pub fn run_sweep(
    sweep: &Sweep,
    options: &SweepOptions,
    stop: &AtomicBool,
    observer: &dyn SweepObserver,
) -> Result<SweepReport, SweepError> {
    let started = Instant::now();
    keep_sweep_file(sweep, &options.out)?;
    let board = Board {
        cases: sweep.cases.len(),
        fractions: Mutex::new(HashMap::new()),
        finished: AtomicUsize::new(0),
        failed: AtomicUsize::new(0),
    };
    let next = AtomicUsize::new(0);
    let report = Mutex::new(SweepReport::default());
    let first_error: Mutex<Option<SweepError>> = Mutex::new(None);
    let locks = PackingLocks::default();
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.min(sweep.cases.len()).max(1) {
            scope.spawn(|| loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let Some(case) = sweep.cases.get(next.fetch_add(1, Ordering::Relaxed)) else {
                    break;
                };
                let mut case_observer = CaseObserver {
                    index: case.index,
                    board: &board,
                    observer,
                };
                let ran = run_case(sweep, case, options, stop, &mut case_observer, &locks);
                board
                    .fractions
                    .lock()
                    .expect("no thread panics holding it")
                    .remove(&case.index);
                match ran {
                    Ok((status, skipped)) => {
                        let mut r = report.lock().expect("no thread panics holding it");
                        match (status.state, skipped) {
                            (CaseState::Finished, true) => r.skipped += 1,
                            (CaseState::Finished, false) => r.finished += 1,
                            (CaseState::Failed, _) => r.failed += 1,
                            (CaseState::Stopped, _) => r.stopped += 1,
                        }
                        match status.state {
                            CaseState::Finished => board.finished.fetch_add(1, Ordering::Relaxed),
                            CaseState::Failed => board.failed.fetch_add(1, Ordering::Relaxed),
                            CaseState::Stopped => 0,
                        };
                        drop(r);
                        observer.case_ended(case, &status, skipped);
                        observer.progress(&board.progress());
                    }
                    // The status itself could not be written: stop taking cases.
                    Err(e) => {
                        first_error
                            .lock()
                            .expect("no thread panics holding it")
                            .get_or_insert(e);
                        break;
                    }
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().expect("the threads are done") {
        return Err(e);
    }
    let mut report = report.into_inner().expect("the threads are done");
    report.wall_seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// Writes `out/sweep.slurm` (and the copy of the sweep file) and returns its path.
pub fn write_slurm_script(sweep: &Sweep, out: &Path, bnp: &Path) -> Result<PathBuf, SweepError> {
    keep_sweep_file(sweep, out)?;
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| SweepError::Io { path, source }
    };
    // The tasks run this binary, not the build's: a rebuild while they queue replaces the
    // build's file (a new one), never this link to the old one (or copy, across devices).
    let binary = out.join("bnp");
    if binary.exists() {
        std::fs::remove_file(&binary).map_err(io(&binary))?;
    }
    if std::fs::hard_link(bnp, &binary).is_err() {
        std::fs::copy(bnp, &binary).map_err(io(&binary))?;
    }
    let path = out.join("sweep.slurm");
    let script = slurm_script(sweep, out, &binary, case_memory_bytes(sweep)?);
    std::fs::write(&path, script).map_err(io(&path))?;
    Ok(path)
}

/// Memory one case needs at most (the sweep's largest scene), bytes: the `dem` state per
/// particle and the program itself.
fn case_memory_bytes(sweep: &Sweep) -> Result<f64, SweepError> {
    const PROGRAM_BYTES: f64 = 256.0 * 1024.0 * 1024.0;
    let mut particles = 0usize;
    for case in &sweep.cases {
        let scene = sweep.scene_of(case, None)?;
        particles = particles.max(scene.species.iter().map(|s| s.count).sum());
    }
    Ok(PROGRAM_BYTES + particles as f64 * crate::run::resources::DEM_BYTES_PER_PARTICLE)
}

/// `path` as one shell word.
fn shell_word(path: &Path) -> String {
    format!("'{}'", path.display().to_string().replace('\'', "'\\''"))
}

/// The SLURM job-array script of the sweep (design §12): task K runs case K of the sweep
/// file's copy in `out`, with the binary `bnp`, reserving `memory` bytes.
pub fn slurm_script(sweep: &Sweep, out: &Path, bnp: &Path, memory: f64) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_owned());
    let out = abs(out);
    format!(
        "#!/bin/bash\n\
         # {cases} cases of {file} (its copy {copy}): submit with `sbatch {script}`.\n\
         # Each task runs one case; a resubmitted task skips a finished case and resumes an\n\
         # interrupted one from its checkpoint. The tasks run the copy of the sweep file and\n\
         # the binary kept here, so editing the file or rebuilding bnp changes no queued task.\n\
         # --mem is the largest case's estimate; add --time and --partition for your site.\n\
         #SBATCH --job-name=bnp-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --mem={mem}M\n\
         #SBATCH --output=\"{out_dir}/slurm-%A_%a.out\"\n\
         \n\
         {bnp} sweep {copy_word} --out {out_word} --case \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
        cases = sweep.cases.len(),
        file = abs(&sweep.path).display(),
        copy = out.join(super::plan::SWEEP_COPY).display(),
        script = shell_word(&out.join("sweep.slurm")),
        name = sweep.name,
        last = sweep.cases.len().saturating_sub(1),
        mem = (memory / (1024.0 * 1024.0)).ceil() as u64,
        out_dir = out.display(),
        bnp = shell_word(&abs(bnp)),
        copy_word = shell_word(&out.join(super::plan::SWEEP_COPY)),
        out_word = shell_word(&out),
    )
}
