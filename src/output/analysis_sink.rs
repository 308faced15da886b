//! `analysis.csv` (and `analysis_correlation.csv`): the in-run analysis. At each analysis time
//! the engine's contacts go straight into `bnp-analysis` (no files), and the parts due then
//! (`scene::analysis_plan`) become one row; a part not due is an empty cell. When no part due
//! needs positions, the engine reports only its pushing pairs (no full records), which keeps
//! an every-step network analysis cheap.

use super::sink::OutputPosition;
use super::{file_length, reopen_at, OutputError, RunDirectory, Sink};
use crate::engine::{Engine, PushingPair, Recording};
use crate::output::analysis_snapshot;
use crate::scene::{analysis_plan, Every, LoadedScene};
use bnp_analysis::report::AnalysisParams;
use bnp_analysis::timeline::{
    self, analyze_graph, analyze_parts, ContactGraph, Part, Row, CORRELATION_HEADER,
};
use bnp_analysis::Snapshot;
use std::path::PathBuf;
use std::sync::mpsc;

/// One CSV file the sink appends to.
struct Table {
    path: PathBuf,
    writer: csv::Writer<std::fs::File>,
}

impl Table {
    /// Reopened at `length` bytes (a resume), or created with `header`.
    fn open(path: PathBuf, length: u64, header: &[String]) -> Result<Table, OutputError> {
        let mut line = header.join(",");
        line.push('\n');
        let file = reopen_at(&path, length, line.as_bytes())?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        Ok(Table { path, writer })
    }

    /// Writes `rows` and flushes them (a checkpoint then sees them in the file's length).
    fn write(&mut self, rows: &[Vec<String>]) -> Result<(), OutputError> {
        for cells in rows {
            self.writer
                .write_record(cells)
                .map_err(|source| OutputError::Csv {
                    path: self.path.clone(),
                    source,
                })?;
        }
        self.writer.flush().map_err(|source| OutputError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

/// The lengths of `analysis.csv` and of the correlation's table (0 without it).
fn lengths(
    rows: &std::path::Path,
    correlation: Option<&std::path::Path>,
) -> Result<(u64, u64), OutputError> {
    Ok((file_length(rows)?, correlation.map_or(Ok(0), file_length)?))
}

/// `analysis.csv` and, when the correlation is computed, `analysis_correlation.csv`: the in-run
/// sink and `bnp analyze RUN --every` write them the same way.
pub struct AnalysisTables {
    rows: Table,
    correlation: Option<Table>,
    passes: usize,
}

impl AnalysisTables {
    /// The tables at `rows_path` and `correlation_path` (the latter only with the correlation),
    /// reopened at a checkpoint's lengths or created (lengths 0).
    pub fn open(
        (rows_path, rows_length): (PathBuf, u64),
        correlation: Option<(PathBuf, u64)>,
        passes: usize,
    ) -> Result<AnalysisTables, OutputError> {
        let rows = Table::open(rows_path, rows_length, &timeline::header(passes))?;
        let correlation = match correlation {
            Some((path, length)) => Some(Table::open(
                path,
                length,
                &CORRELATION_HEADER.map(String::from),
            )?),
            None => None,
        };
        Ok(AnalysisTables {
            rows,
            correlation,
            passes,
        })
    }

    /// The tables' lengths in bytes, for a checkpoint.
    fn lengths(&self) -> Result<(u64, u64), OutputError> {
        lengths(
            &self.rows.path,
            self.correlation.as_ref().map(|t| t.path.as_path()),
        )
    }

    /// Writes the row of time `t` (t0; `cycle` without vibration None).
    pub fn write(&mut self, t: f64, cycle: Option<f64>, row: &Row) -> Result<(), OutputError> {
        if let (Some(table), Some(c)) = (&mut self.correlation, &row.correlation) {
            table.write(&timeline::correlation_cells(t, cycle, c))?;
        }
        self.rows
            .write(&[timeline::cells(t, cycle, row, self.passes)])
    }
}

/// The contacts of one analysis time, as the stepping thread copied them.
enum Contacts {
    /// Particles and contacts, for parts that need positions.
    Snapshot(Snapshot),
    /// The pushing pairs among `particles` particles, for the others.
    PushingPairs {
        particles: usize,
        pairs: Vec<PushingPair>,
    },
}

impl Contacts {
    /// The row of `parts` of these contacts.
    fn analyze(&self, parts: &[Part], params: &AnalysisParams) -> Row {
        match self {
            Contacts::Snapshot(snapshot) => analyze_parts(snapshot, parts, params),
            Contacts::PushingPairs { particles, pairs } => {
                let graph = ContactGraph {
                    particles: *particles,
                    edges: pairs.iter().map(|p| (p.i as usize, p.j as usize)).collect(),
                    normal_forces: pairs.iter().map(|p| p.normal_force).collect(),
                };
                analyze_graph(&graph, parts, params)
                    .expect("pushing pairs are sent only for parts without positions")
            }
        }
    }
}

/// What the stepping thread hands the analysis thread.
enum Job {
    /// Analyse `parts` of `contacts`, the state at `t` (t0) and `cycle`, into a row.
    Row {
        t: f64,
        cycle: Option<f64>,
        contacts: Contacts,
        parts: Vec<Part>,
    },
    /// Reply with the tables' lengths once every earlier row is written (for a checkpoint).
    Lengths(mpsc::Sender<Result<(u64, u64), OutputError>>),
}

/// Rows in flight at most: the stepping thread waits beyond it, so memory stays bounded.
const JOBS_IN_FLIGHT: usize = 4;

/// Writes the scene's in-run analysis. The stepping thread builds each due time's snapshot
/// and goes on; one analysis thread computes and writes the rows in order, so the tables are
/// those an inline analysis would write, and the simulation waits only for the snapshot.
pub struct AnalysisSink {
    plan: Vec<(Part, Every)>,
    dt: f64,
    /// One cycle in t0, when the container vibrates.
    period: Option<f64>,
    jobs: Option<mpsc::SyncSender<Job>>,
    worker: Option<std::thread::JoinHandle<Result<(), OutputError>>>,
    /// `analysis.csv` and `analysis_correlation.csv` (when computed), for the lengths once the
    /// thread is done.
    paths: (PathBuf, Option<PathBuf>),
}

/// The analysis thread: rows in the order sent, until the sender is dropped or a write fails.
fn analyse(
    jobs: mpsc::Receiver<Job>,
    mut tables: AnalysisTables,
    params: AnalysisParams,
) -> Result<(), OutputError> {
    for job in jobs {
        match job {
            Job::Row {
                t,
                cycle,
                contacts,
                parts,
            } => tables.write(t, cycle, &contacts.analyze(&parts, &params))?,
            Job::Lengths(reply) => {
                let lengths = tables.lengths();
                let _ = reply.send(lengths);
            }
        }
    }
    Ok(())
}

impl AnalysisSink {
    /// The sink of `loaded`'s in-run analysis into `dir`, or None when the scene asks for
    /// none; `position` is a checkpoint's, for a resume.
    pub fn new(
        dir: &RunDirectory,
        loaded: &LoadedScene,
        position: Option<&OutputPosition>,
    ) -> Result<Option<AnalysisSink>, OutputError> {
        let scene = &loaded.scene;
        let plan = analysis_plan(scene, loaded.dt()).map_err(|e| OutputError::Read {
            path: dir.scene_path(),
            message: e.to_string(),
        })?;
        if plan.is_empty() {
            return Ok(None);
        }
        let params = AnalysisParams::default();
        let at = position.copied().unwrap_or_default();
        let correlation = plan
            .iter()
            .any(|(p, _)| *p == Part::Correlation)
            .then(|| (dir.analysis_correlation_csv(), at.correlation_bytes));
        let tables = AnalysisTables::open(
            (dir.analysis_csv(), at.analysis_bytes),
            correlation,
            params.passes,
        )?;
        let paths = (
            tables.rows.path.clone(),
            tables.correlation.as_ref().map(|t| t.path.clone()),
        );
        let (jobs, received) = mpsc::sync_channel(JOBS_IN_FLIGHT);
        let worker = std::thread::Builder::new()
            .name("bnp-analysis".into())
            .spawn(move || analyse(received, tables, params))
            .map_err(|source| OutputError::Io {
                path: dir.analysis_csv(),
                source,
            })?;
        Ok(Some(AnalysisSink {
            plan,
            dt: loaded.dt(),
            period: scene.counts_cycles().then(|| scene.time_unit()),
            jobs: Some(jobs),
            worker: Some(worker),
            paths,
        }))
    }

    /// Sends `job`; if the analysis thread has stopped, its error.
    fn send(&mut self, job: Job) -> Result<(), OutputError> {
        let sent = self.jobs.as_ref().map(|jobs| jobs.send(job).is_ok());
        if sent == Some(true) {
            Ok(())
        } else {
            self.join()
        }
    }

    /// Waits for the analysis thread to write every row sent, and returns what it met.
    fn join(&mut self) -> Result<(), OutputError> {
        self.jobs = None;
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(OutputError::Read {
                path: "analysis.csv".into(),
                message: "the in-run analysis thread panicked".into(),
            }),
            None => Ok(()),
        }
    }

    /// The parts due after `step`, at time `t` (none at step 0: no force is computed yet).
    fn due(&self, step: u64, t: f64) -> impl Iterator<Item = Part> + '_ {
        self.plan
            .iter()
            .filter(move |(_, every)| every.due(step, t, self.dt))
            .map(|(part, _)| *part)
    }
}

/// What the engine must report for `parts`: full records where a part needs positions.
fn recording_for(parts: impl Iterator<Item = Part>) -> Recording {
    parts.fold(Recording::Off, |level, part| {
        level.max(if part.needs_positions() {
            Recording::Full
        } else {
            Recording::PushingPairs
        })
    })
}

impl Sink for AnalysisSink {
    fn recording_needed(&self, engine: &dyn Engine) -> Recording {
        recording_for(self.due(engine.steps() + 1, engine.time() + self.dt))
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let parts: Vec<Part> = self.due(engine.steps(), engine.time()).collect();
        let contacts = match recording_for(parts.iter().copied()) {
            Recording::Off => return Ok(()),
            Recording::PushingPairs => Contacts::PushingPairs {
                particles: engine.particles().len(),
                pairs: engine.pushing_pairs().unwrap_or(&[]).to_vec(),
            },
            Recording::Full => Contacts::Snapshot(analysis_snapshot(
                engine.particles(),
                engine.contact_records().unwrap_or(&[]),
            )),
        };
        let t = engine.time();
        self.send(Job::Row {
            t,
            cycle: self.period.map(|p| t / p),
            contacts,
            parts,
        })
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        if self.worker.is_none() {
            // Finished: every row is in the files.
            (position.analysis_bytes, position.correlation_bytes) =
                lengths(&self.paths.0, self.paths.1.as_deref())?;
            return Ok(());
        }
        let (reply, lengths) = mpsc::channel();
        let asked = self
            .jobs
            .as_ref()
            .is_some_and(|jobs| jobs.send(Job::Lengths(reply)).is_ok());
        match lengths.recv() {
            Ok(result) if asked => {
                (position.analysis_bytes, position.correlation_bytes) = result?;
                Ok(())
            }
            // The thread stopped on an error, which `write` or `finish` reports.
            _ => Err(OutputError::Read {
                path: "analysis.csv".into(),
                message: "the in-run analysis stopped before this checkpoint".into(),
            }),
        }
    }

    fn finish(&mut self) -> Result<(), OutputError> {
        self.join()
    }
}

impl Drop for AnalysisSink {
    /// A run that ends on an error still gets every row already sent.
    fn drop(&mut self) {
        let _ = self.join();
    }
}
