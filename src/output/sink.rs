//! The output lifecycle: the run loop steps the engine and hands its state to each sink it
//! was given (series, snapshots, VTK; a live view or a frame file are more of the same). A sink
//! decides by itself when it writes, asks for contact records before a step that needs them,
//! and says where it stands so a checkpoint can resume it.

use super::OutputError;
use crate::engine::{Engine, Recording};

/// Where the run's outputs stood at the checkpoint (each sink fills its part).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OutputPosition {
    /// Index of the next series row.
    pub next_row: u64,
    /// Snapshots already written.
    pub snapshots_written: u64,
    /// Length of series.csv in bytes (rows after it are dropped on resume).
    pub series_bytes: u64,
    /// Lengths in bytes of the in-run analysis files and the contact stream and its index
    /// (0 for a file the run does not write); what lies past them is dropped on resume.
    pub analysis_bytes: u64,
    /// Length of `analysis_correlation.csv`.
    pub correlation_bytes: u64,
    /// Length of `contacts.bin`.
    pub stream_bytes: u64,
    /// Length of `contacts.index`.
    pub stream_index_bytes: u64,
    /// Length of the view's `frames.bin`.
    pub frames_bytes: u64,
    /// Length of `frames.index`.
    pub frames_index_bytes: u64,
}

/// One output of a run.
pub trait Sink {
    /// Once before the first step, with the state the run starts (or resumes) from.
    fn start(&mut self, _engine: &dyn Engine) -> Result<(), OutputError> {
        Ok(())
    }

    /// What the engine's next step must report of each contact for this sink (records cost,
    /// so they are off unless some sink is about to write them).
    fn recording_needed(&self, _engine: &dyn Engine) -> Recording {
        Recording::Off
    }

    /// Before every step: a live view's controls (pause, a drive change) act on the engine
    /// here; every other sink leaves it.
    fn steer(&mut self, _engine: &mut dyn Engine) -> Result<(), OutputError> {
        Ok(())
    }

    /// Wall time this sink has held the run in [`Self::steer`] so far (a paused live view):
    /// progress rates and ETAs leave it out.
    fn held(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }

    /// After every step: writes if the sink is due at the engine's time.
    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError>;

    /// Records where this sink stands, for a checkpoint (sinks that do not resume leave it).
    fn save_position(&self, _position: &mut OutputPosition) -> Result<(), OutputError> {
        Ok(())
    }

    /// Once after the last step (or a stop).
    fn finish(&mut self) -> Result<(), OutputError> {
        Ok(())
    }
}

/// The times, t0, at which snapshot sinks write, and how many are done: the CSV and VTK
/// snapshot sinks each keep one, so they write at the same steps.
#[derive(Debug, Clone)]
pub struct SnapshotSchedule {
    /// Sorted, unique, within the run.
    times: Vec<f64>,
    next: usize,
    /// Scene time unit (cycles or t0), for file stems.
    unit: f64,
}

impl SnapshotSchedule {
    /// The scene's snapshot times (in its unit) that fall within a run of `end` t0 with step
    /// `dt`; the first `done` are already written (a resumed run).
    pub fn new(times: &[f64], unit: f64, end: f64, dt: f64, done: usize) -> SnapshotSchedule {
        let mut times: Vec<f64> = times
            .iter()
            .map(|s| s * unit)
            .filter(|&t| t <= end + 0.5 * dt)
            .collect();
        times.sort_by(f64::total_cmp);
        times.dedup();
        SnapshotSchedule {
            times,
            next: done,
            unit,
        }
    }

    /// Whether the step after `time` may reach the next snapshot (records must be on for it).
    pub fn due_soon(&self, time: f64, dt: f64) -> bool {
        self.times
            .get(self.next)
            .is_some_and(|&t| time + 1.5 * dt > t)
    }

    /// The stem of the snapshot the state at `time` stands for, if one is due.
    pub fn due(&self, time: f64, dt: f64) -> Option<String> {
        let &t = self.times.get(self.next)?;
        (time + 0.5 * dt >= t).then(|| super::snapshot_stem(t / self.unit))
    }

    /// Marks the due snapshot written.
    pub fn advance(&mut self) {
        self.next += 1;
    }

    /// Snapshots written so far.
    pub fn done(&self) -> usize {
        self.next
    }

    /// (time in the scene's unit, stem) of every snapshot written so far.
    pub fn written(&self) -> Vec<(f64, String)> {
        self.times[..self.next]
            .iter()
            .map(|t| (t / self.unit, super::snapshot_stem(t / self.unit)))
            .collect()
    }
}
