//! `analysis.csv` (and `analysis_correlation.csv`): the in-run analysis. At each analysis time
//! the engine's contact records go straight into `bnp-analysis` (no files), and the parts
//! due then (`scene::analysis_plan`) become one row; a part not due is an empty cell.

use super::checkpoint::OutputPosition;
use super::{file_length, reopen_at, OutputError, RunDirectory, Sink};
use crate::analysis_input::analysis_snapshot;
use crate::engine::Engine;
use crate::scene::{analysis_plan, Every, LoadedScene};
use bnp_analysis::report::AnalysisParams;
use bnp_analysis::timeline::{self, analyze_parts, Part, Row, CORRELATION_HEADER};
use std::path::PathBuf;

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

    /// Writes the row of time `t` (t0; `cycle` without vibration None).
    pub fn write(&mut self, t: f64, cycle: Option<f64>, row: &Row) -> Result<(), OutputError> {
        if let (Some(table), Some(c)) = (&mut self.correlation, &row.correlation) {
            table.write(&timeline::correlation_cells(t, cycle, c))?;
        }
        self.rows
            .write(&[timeline::cells(t, cycle, row, self.passes)])
    }
}

/// Writes the scene's in-run analysis.
pub struct AnalysisSink {
    plan: Vec<(Part, Every)>,
    dt: f64,
    params: AnalysisParams,
    tables: AnalysisTables,
    /// One cycle in t0, when the container vibrates.
    period: Option<f64>,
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
        Ok(Some(AnalysisSink {
            plan,
            dt: loaded.dt(),
            params,
            tables,
            period: scene.vibration.is_some().then(|| scene.time_unit()),
        }))
    }

    /// The parts due after `step`, at time `t` (none at step 0: no force is computed yet).
    fn due(&self, step: u64, t: f64) -> Vec<Part> {
        self.plan
            .iter()
            .filter(|(_, every)| every.due(step, t, self.dt))
            .map(|(part, _)| *part)
            .collect()
    }
}

impl Sink for AnalysisSink {
    fn wants_contacts(&self, engine: &dyn Engine) -> bool {
        !self
            .due(engine.steps() + 1, engine.time() + self.dt)
            .is_empty()
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let parts = self.due(engine.steps(), engine.time());
        if parts.is_empty() {
            return Ok(());
        }
        let records = engine.contact_records().unwrap_or(&[]);
        let snapshot = analysis_snapshot(engine.particles(), records);
        let row = analyze_parts(&snapshot, &parts, &self.params);
        let t = engine.time();
        let cycle = self.period.map(|p| t / p);
        self.tables.write(t, cycle, &row)
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        position.analysis_bytes = file_length(&self.tables.rows.path)?;
        if let Some(table) = &self.tables.correlation {
            position.correlation_bytes = file_length(&table.path)?;
        }
        Ok(())
    }
}
