//! Progress of long work: a bar (runs) or a spinner (prepare) on a terminal, and off a
//! terminal (under nohup or a scheduler) a log line every few percent or minute, so a log shows
//! where the work is.

use bnp::run::{Progress, RunObserver};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Off a terminal: a line at least every this much of the run, and every [`LOG_EVERY`].
const LOG_PERCENT: u64 = 5;
const LOG_EVERY: Duration = Duration::from_secs(60);

/// Writes a progress line to stderr when stderr is not a terminal (where indicatif draws
/// nothing), at most every [`LOG_PERCENT`] percent or [`LOG_EVERY`].
struct LogLines {
    on: bool,
    started: Instant,
    last: Instant,
    last_percent: u64,
}

impl LogLines {
    fn new(quiet: bool) -> LogLines {
        let now = Instant::now();
        LogLines {
            on: !quiet && !std::io::stderr().is_terminal(),
            started: now,
            last: now,
            last_percent: 0,
        }
    }

    /// Logs `line` if due; `percent` of the work is done (None when unknown).
    fn maybe(&mut self, percent: Option<u64>, line: impl FnOnce(Duration) -> String) {
        if !self.on {
            return;
        }
        let by_percent = percent.is_some_and(|p| p >= self.last_percent + LOG_PERCENT);
        if by_percent || self.last.elapsed() >= LOG_EVERY {
            self.last = Instant::now();
            if let Some(p) = percent {
                self.last_percent = p - p % LOG_PERCENT;
            }
            eprintln!("{}", line(self.started.elapsed()));
        }
    }
}

/// Held time below this (s) is the sinks' own steering, not a pause: not reported.
const HELD_NOTICED: f64 = 0.5;

/// Shows a run's progress with indicatif (or nothing when quiet), and log lines off a terminal.
pub struct ProgressBarObserver {
    bar: ProgressBar,
    /// Whether the scene vibrates (its progress is also shown in cycles).
    vibrating: bool,
    log: LogLines,
    /// The step of the first report (a resumed run starts past 0): rates count from it.
    first_step: Option<u64>,
    /// The run's held time at the last report, s.
    held_seconds: f64,
}

impl ProgressBarObserver {
    pub fn new(total_steps: u64, vibrating: bool, quiet: bool) -> Self {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total_steps)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} | {per_sec} | ETA {eta}")
                .expect("static template is valid"),
        );
        ProgressBarObserver {
            bar,
            vibrating,
            log: LogLines::new(quiet),
            first_step: None,
            held_seconds: 0.0,
        }
    }
}

impl RunObserver for ProgressBarObserver {
    fn warn(&mut self, message: &str) {
        self.bar.suspend(|| eprintln!("{message}"));
    }

    fn progress(&mut self, p: &Progress) {
        if p.held_seconds > self.held_seconds + HELD_NOTICED {
            // The run was held (a paused view): the bar's rate and ETA start afresh.
            self.held_seconds = p.held_seconds;
            self.bar.reset_eta();
        }
        self.bar.set_position(p.steps);
        let message = if self.vibrating {
            format!(
                "t = {:.3} t0, cycle {:.3}, step {}/{}",
                p.time, p.scene_time, p.steps, p.total_steps
            )
        } else {
            format!("t = {:.3} t0, step {}/{}", p.time, p.steps, p.total_steps)
        };
        let percent = 100 * p.steps / p.total_steps.max(1);
        let Some(first) = self.first_step else {
            // The starting point: nothing run yet, so no rate to log.
            self.first_step = Some(p.steps);
            self.bar.reset_eta();
            self.bar.set_message(message);
            return;
        };
        self.log.maybe(Some(percent), |elapsed| {
            let running = (elapsed.as_secs_f64() - p.held_seconds).max(1e-9);
            let rate = p.steps.saturating_sub(first) as f64 / running;
            let eta = p.total_steps.saturating_sub(p.steps) as f64 / rate.max(1e-9);
            let held = if p.held_seconds >= HELD_NOTICED {
                format!(" ({:.0} s of it paused)", p.held_seconds)
            } else {
                String::new()
            };
            format!(
                "progress {percent:>3}%: {message}, {rate:.0} steps/s, {:.0} s elapsed{held}, ETA {eta:.0} s",
                elapsed.as_secs_f64()
            )
        });
        self.bar.set_message(message);
    }

    fn finish(&mut self, p: &Progress) {
        self.progress(p);
        self.bar.finish();
    }
}

/// A spinner for `bnp prepare`: phase, simulated time and the phase's measure.
pub fn prepare_spinner(quiet: bool) -> (ProgressBar, impl FnMut(&bnp::prepare::PrepareProgress)) {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    let mut log = LogLines::new(quiet);
    bar.set_style(
        ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .expect("static template is valid"),
    );
    let handle = bar.clone();
    let update = move |p: &bnp::prepare::PrepareProgress| {
        let measure = if p.phase == "compacting" {
            format!("bed centre of mass {:.3} d0", p.value)
        } else {
            format!("kinetic energy per particle {:.2e}", p.value)
        };
        let message = format!("{}: t = {:.1} t0, {measure}", p.phase, p.time);
        log.maybe(None, |elapsed| {
            format!("prepare: {message}, {:.0} s elapsed", elapsed.as_secs_f64())
        });
        handle.set_message(message);
        handle.tick();
    };
    (bar, update)
}

/// One progress line for a sweep: cases finished / running / failed and an ETA from the share
/// of the work done (running cases count by their fraction); each case's end on its own line.
pub struct SweepBar {
    bar: ProgressBar,
    log: std::sync::Mutex<LogLines>,
}

/// Bar positions per case (the bar counts thousandths of cases).
const SWEEP_BAR_PER_CASE: f64 = 1000.0;

impl SweepBar {
    pub fn new(cases: usize, quiet: bool) -> SweepBar {
        let bar = if quiet {
            ProgressBar::hidden()
        } else {
            ProgressBar::new((cases as f64 * SWEEP_BAR_PER_CASE) as u64)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {percent:>3}% {msg} | {elapsed} | ETA {eta}")
                .expect("static template is valid"),
        );
        SweepBar {
            bar,
            log: std::sync::Mutex::new(LogLines::new(quiet)),
        }
    }

    pub fn finish(&self) {
        self.bar.finish();
    }
}

impl bnp::sweep::SweepObserver for SweepBar {
    fn progress(&self, p: &bnp::sweep::SweepProgress) {
        let message = format!(
            "cases: {} finished, {} running, {} failed, of {}",
            p.finished, p.running, p.failed, p.cases
        );
        let percent = (100.0 * p.work_done) as u64;
        if let Ok(mut log) = self.log.lock() {
            log.maybe(Some(percent), |elapsed| {
                let eta = elapsed.as_secs_f64() * (1.0 - p.work_done) / p.work_done.max(1e-9);
                format!(
                    "sweep {percent:>3}%: {message}, {:.0} s elapsed, ETA {eta:.0} s",
                    elapsed.as_secs_f64()
                )
            });
        }
        self.bar
            .set_position((p.work_done * p.cases as f64 * SWEEP_BAR_PER_CASE) as u64);
        self.bar.set_message(message);
    }

    fn case_ended(&self, case: &bnp::sweep::Case, status: &bnp::sweep::CaseStatus, skipped: bool) {
        let what = status.describe(skipped);
        self.bar.suspend(|| eprintln!("case {}: {what}", case.name));
    }
}
