//! `removed.csv`: every particle that left the scene through its `[sink]`, one row per
//! particle in the order they left, flushed as written. Columns: t (t0), id, mass (m0).

use super::events::{append_text, drop_rows_after};
use super::sink::Sink;
use super::{OutputError, RunDirectory};
use crate::engine::Engine;
use std::path::PathBuf;

const HEADER: &str = "t,id,mass\n";

/// Appends the engine's new removals to `removed.csv` (created at the run's start).
pub struct RemovedSink {
    path: PathBuf,
    written: usize,
}

impl RemovedSink {
    /// A fresh run's `removed.csv`, with its header only.
    pub fn create(dir: &RunDirectory) -> Result<RemovedSink, OutputError> {
        let path = dir.removed_csv();
        super::write_atomically(&path, HEADER.as_bytes())?;
        Ok(RemovedSink { path, written: 0 })
    }

    /// A resumed run's: rows after the checkpoint time are dropped (the resumed run removes
    /// those particles again).
    pub fn resume(dir: &RunDirectory, checkpoint_time: f64) -> Result<RemovedSink, OutputError> {
        let path = dir.removed_csv();
        drop_rows_after(&path, checkpoint_time)?;
        Ok(RemovedSink { path, written: 0 })
    }
}

impl Sink for RemovedSink {
    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let removed = engine.removed();
        if removed.len() == self.written {
            return Ok(());
        }
        let text: String = (removed[self.written..].iter())
            .map(|r| format!("{:e},{},{:e}\n", r.time, r.id, r.mass))
            .collect();
        append_text(&self.path, &text)?;
        self.written = removed.len();
        Ok(())
    }
}
