//! `events.csv`: every runtime guard that fired in `run.on_guard = "warn"` mode, one row per
//! event (a condition lasting several steps is one event, when it starts), flushed as written.
//! Columns: t (t0), kind, i, j (ids; j = -1 wall, -2 base, 0 none), value (d0: the overlap, a
//! particle's distance from the axis or its height; m0 g d0 for energy), fraction (overlap over
//! the smaller radius; energy over its reference), message.

use super::sink::Sink;
use super::{OutputError, RunDirectory};
use crate::engine::Engine;
use std::io::Write;
use std::path::PathBuf;

const HEADER: &str = "t,kind,i,j,value,fraction,message\n";

/// Appends the engine's new guard events to `events.csv` (created at the first one).
pub struct EventsSink {
    path: PathBuf,
    written: usize,
}

impl EventsSink {
    /// A fresh run: no events file until an event happens.
    pub fn create(dir: &RunDirectory) -> EventsSink {
        EventsSink {
            path: dir.events_csv(),
            written: 0,
        }
    }

    /// A resumed run: rows after the checkpoint time are dropped (the resumed run records
    /// them again).
    pub fn resume(dir: &RunDirectory, checkpoint_time: f64) -> Result<EventsSink, OutputError> {
        let path = dir.events_csv();
        drop_rows_after(&path, checkpoint_time)?;
        Ok(EventsSink { path, written: 0 })
    }
}

/// Appends `text` to the file at `path` (creating it).
pub(super) fn append_text(path: &std::path::Path, text: &str) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_owned(),
        source,
    };
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)
}

/// Drops the rows of the CSV file at `path` (if there is one) whose first column, a time, is
/// past `checkpoint_time`: a resumed run writes them again.
pub(super) fn drop_rows_after(
    path: &std::path::Path,
    checkpoint_time: f64,
) -> Result<(), OutputError> {
    if let Ok(text) = std::fs::read_to_string(path) {
        let kept: String = text
            .lines()
            .enumerate()
            .filter(|(k, line)| {
                *k == 0
                    || line
                        .split(',')
                        .next()
                        .and_then(|t| t.parse::<f64>().ok())
                        .is_some_and(|t| t <= checkpoint_time)
            })
            .map(|(_, line)| format!("{line}\n"))
            .collect();
        super::write_atomically(path, kept.as_bytes())?;
    }
    Ok(())
}

impl Sink for EventsSink {
    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let events = engine.guard_events();
        if events.len() == self.written {
            return Ok(());
        }
        let mut text = String::new();
        if !self.path.exists() {
            text.push_str(HEADER);
        }
        for e in &events[self.written..] {
            text.push_str(&format!(
                "{:e},{},{},{},{:e},{:e},\"{}\"\n",
                e.time,
                e.kind,
                e.i,
                e.j,
                e.value,
                e.fraction,
                e.message.replace('"', "\"\"")
            ));
        }
        append_text(&self.path, &text)?;
        self.written = events.len();
        Ok(())
    }
}
