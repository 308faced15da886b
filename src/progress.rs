//! Terminal progress bar for runs: simulated time, cycles, steps/s and ETA.

use bnp::run::{Progress, RunObserver};
use indicatif::{ProgressBar, ProgressStyle};

/// Shows a run's progress with indicatif (or nothing when quiet).
pub struct ProgressBarObserver {
    bar: ProgressBar,
    unit_name: &'static str,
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
            unit_name: if vibrating { "cycle" } else { "t0" },
        }
    }
}

impl RunObserver for ProgressBarObserver {
    fn warn(&mut self, message: &str) {
        self.bar.suspend(|| eprintln!("{message}"));
    }

    fn progress(&mut self, p: &Progress) {
        self.bar.set_position(p.steps);
        self.bar.set_message(format!(
            "t = {:.3} t0, {} {:.3}, step {}/{}",
            p.time, self.unit_name, p.scene_time, p.steps, p.total_steps
        ));
    }

    fn finish(&mut self, p: &Progress) {
        self.progress(p);
        self.bar.finish();
    }
}

/// A spinner for `bnp prepare`: phase, simulated time and the phase's measure.
pub fn prepare_spinner() -> (ProgressBar, impl FnMut(&bnp::prepare::PrepareProgress)) {
    let bar = ProgressBar::new_spinner();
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
        handle.set_message(format!("{}: t = {:.1} t0, {measure}", p.phase, p.time));
        handle.tick();
    };
    (bar, update)
}
