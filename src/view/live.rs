//! The live view's sink: publishes a frame to the server's hub at most `FRAME_RATE` times a
//! wall-clock second while a browser watches, keeps the rise curve, and carries out the
//! page's controls before each step: pause, resume, and a drive change that takes effect at
//! the next cycle start and is written to the run's `scene.toml` and `drive_changes.csv`.

use super::server::{Control, ControlRequest, Hub};
use crate::engine::{Engine, Recording};
use crate::output::{encode_frame, FrameClock};
use crate::output::{large_mask, series_record, OutputError, RunDirectory, Sink};
use crate::scene::{DriveChange, Scene};
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// Frames per wall-clock second at most: a display's rate, whatever the run's speed.
pub const FRAME_RATE: f64 = 30.0;
/// Rise-curve points per scene time unit (cycle).
const HISTORY_PER_UNIT: f64 = 50.0;

/// The live view of one run.
pub struct LiveView {
    hub: Arc<Hub>,
    controls: mpsc::Receiver<ControlRequest>,
    stop: Arc<AtomicBool>,
    dir: RunDirectory,
    /// The scene as it runs now (with the drive changes made so far).
    scene: Scene,
    /// The run's last step.
    last_step: u64,
    large: Vec<bool>,
    history_every: u64,
    paused: bool,
    /// Wall time spent paused so far.
    held: Duration,
    last_frame: Option<Instant>,
    /// (wall time, steps, t) at the last frame, for the clock.
    last_clock: Option<(Instant, u64, f64)>,
    clock: FrameClock,
}

impl LiveView {
    /// The view of the run of `scene` in `dir`, publishing into `hub`; `controls` is the
    /// receiving end of the hub's control channel, `stop` the run's stop flag (a paused run
    /// still stops on Ctrl-C). A run that starts `paused` waits for the page's Resume.
    pub fn new(
        hub: Arc<Hub>,
        controls: mpsc::Receiver<ControlRequest>,
        stop: Arc<AtomicBool>,
        dir: RunDirectory,
        scene: Scene,
        paused: bool,
    ) -> LiveView {
        let dt = scene.run.dt.expect("defaults are resolved");
        let steps_per_unit = scene.time_unit() / dt;
        LiveView {
            hub,
            controls,
            stop,
            dir,
            large: Vec::new(),
            last_step: (scene.duration_t0() / dt).round() as u64,
            history_every: (steps_per_unit / HISTORY_PER_UNIT).round().max(1.0) as u64,
            scene,
            paused,
            held: Duration::ZERO,
            last_frame: None,
            last_clock: None,
            clock: FrameClock::default(),
        }
    }

    fn frame_due(&self) -> bool {
        self.hub.clients() > 0
            && self
                .last_frame
                .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0 / FRAME_RATE)
    }

    fn publish(&mut self, engine: &dyn Engine) {
        let now = Instant::now();
        if let Some((then, steps, t)) = self.last_clock {
            let wall = now.duration_since(then).as_secs_f64();
            if wall > 0.0 && engine.steps() > steps {
                self.clock.steps_per_second = ((engine.steps() - steps) as f64 / wall) as f32;
                self.clock.real_time_factor = ((engine.time() - t) / wall) as f32;
            }
        }
        self.last_clock = Some((now, engine.steps(), engine.time()));
        self.last_frame = Some(now);
        self.clock.paused = self.paused;
        let mut bytes = Vec::new();
        encode_frame(engine, self.clock, &self.hub.meta().ids, &mut bytes);
        self.hub.publish(bytes);
    }

    fn add_history(&mut self, engine: &dyn Engine) {
        if self.large.len() != engine.particles().len() {
            // Particles left through the sink: the indices moved.
            self.large = large_mask(self.scene.large_species(), engine.particles());
        }
        let r = series_record(engine, &self.large, self.scene.time_unit());
        let large = r.large_z.map_or(f64::NAN, |z| z - r.base_z);
        let small = r.small_com_z.map_or(f64::NAN, |z| z - r.base_z);
        self.hub.add_history([r.cycle, large, small]);
    }

    /// Carries out one control; the answer goes back to the page.
    fn handle(&mut self, control: Control, engine: &mut dyn Engine) -> Result<String, String> {
        match control {
            Control::Pause => {
                self.paused = true;
                Ok(format!("paused at t = {:.4} t0", engine.time()))
            }
            Control::Resume => {
                self.paused = false;
                Ok("running".into())
            }
            Control::Drive {
                amplitude,
                gamma,
                frequency,
            } => self.change_drive(engine, amplitude, gamma, frequency),
        }
    }

    /// Queues a drive change at the next cycle start, in place of a change queued there not
    /// yet in effect, checked as a scene with it would be, and records it.
    fn change_drive(
        &mut self,
        engine: &mut dyn Engine,
        amplitude: Option<f64>,
        gamma: Option<f64>,
        frequency: Option<f64>,
    ) -> Result<String, String> {
        if self.scene.vibration.is_none() {
            return Err("the scene has no [vibration]: there is no drive to change".into());
        }
        if amplitude.is_some() && gamma.is_some() {
            return Err("give the amplitude or gamma, not both".into());
        }
        if amplitude.is_none() && gamma.is_none() && frequency.is_none() {
            return Err("a drive change needs gamma, amplitude or frequency".into());
        }
        for (field, value) in [("amplitude", amplitude), ("gamma", gamma)] {
            if let Some(v) = value.filter(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(format!("{field} must be a number >= 0, got {v}"));
            }
        }
        if let Some(f) = frequency.filter(|f| !(f.is_finite() && *f > 0.0)) {
            return Err(format!("frequency must be a positive number, got {f}"));
        }
        let (t, dt, g) = (engine.time(), engine.dt(), self.scene.gravity.g);
        let drive = &engine.container().drive;
        // Strictly after this step: the next cycle start of the drive in effect.
        let at = drive.next_cycle_start(t + 0.5 * dt);
        let in_effect = *drive.at(t + 0.5 * dt);
        let replaced = drive.segments().last().is_some_and(|s| s.start >= at);
        let frequency = frequency.unwrap_or(in_effect.omega / (2.0 * std::f64::consts::PI));
        let amplitude = match (amplitude, gamma) {
            (Some(a), _) => a,
            (None, Some(gamma)) => gamma * g / (2.0 * std::f64::consts::PI * frequency).powi(2),
            (None, None) => in_effect.amplitude,
        };
        let unit = self.scene.time_unit();
        let change = DriveChange::new(at / unit, amplitude, frequency);
        let mut candidate = self.scene.clone();
        if let Some(v) = candidate.vibration.as_mut() {
            v.changes.retain(|c| c.at_cycle * unit < at - 0.5 * dt);
            v.changes.push(change.clone());
        }
        let candidate = candidate.checked().map_err(|e| e.to_string())?;
        engine.change_drive(change.segment(unit));
        let note = format!(
            "# drive changed at t = {t} t0 (live view): from cycle {} A = {} d0, f = {} 1/t0",
            change.at_cycle, change.amplitude, change.frequency
        );
        self.scene = candidate;
        self.dir
            .rewrite_scene(&self.scene.to_resolved_toml(), &note)
            .map_err(|e| e.to_string())?;
        self.log_change(engine, &change)
            .map_err(|e| e.to_string())?;
        Ok(format!(
            "from cycle {:.3}: A = {:.4} d0, f = {:.4} 1/t0, Gamma = {:.3}{}",
            change.at_cycle,
            change.amplitude,
            change.frequency,
            change.gamma_of(g),
            if replaced {
                " (replaces the change queued there)"
            } else {
                ""
            }
        ))
    }

    /// Appends the change to `drive_changes.csv` (headed on first use), dropping the rows of
    /// changes it replaces (queued from its cycle on), so the file lists those that take effect.
    fn log_change(&self, engine: &dyn Engine, change: &DriveChange) -> std::io::Result<()> {
        let path = self.dir.drive_changes_csv();
        if let Ok(text) = std::fs::read_to_string(&path) {
            let before = |row: &&str| {
                let at_cycle = row.split(',').nth(2).and_then(|c| c.parse::<f64>().ok());
                at_cycle.is_none_or(|c| c < change.at_cycle - 1e-9)
            };
            let kept: Vec<&str> = text.lines().filter(before).collect();
            std::fs::write(&path, kept.join("\n") + "\n")?;
        }
        let fresh = !path.exists();
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)?;
        if fresh {
            writeln!(file, "step,t,at_cycle,amplitude,frequency,gamma")?;
        }
        writeln!(
            file,
            "{},{:e},{},{:e},{:e},{:e}",
            engine.steps(),
            engine.time(),
            change.at_cycle,
            change.amplitude,
            change.frequency,
            change.gamma_of(self.scene.gravity.g)
        )
    }

    fn answer(&mut self, request: ControlRequest, engine: &mut dyn Engine) {
        let answer = self.handle(request.control, engine);
        let _ = request.reply.send(answer);
    }
}

impl Sink for LiveView {
    fn start(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        self.add_history(engine);
        self.publish(engine);
        Ok(())
    }

    fn recording_needed(&self, _engine: &dyn Engine) -> Recording {
        Recording::PushingPairs.when(self.frame_due())
    }

    fn steer(&mut self, engine: &mut dyn Engine) -> Result<(), OutputError> {
        while let Ok(request) = self.controls.try_recv() {
            self.answer(request, engine);
        }
        if !self.paused {
            return Ok(());
        }
        // Held: the page still gets the (paused) state, and controls and Ctrl-C still act.
        let paused_at = Instant::now();
        self.publish(engine);
        while self.paused && !self.stop.load(Ordering::Relaxed) {
            if let Ok(request) = self.controls.recv_timeout(Duration::from_millis(50)) {
                self.answer(request, engine);
                self.publish(engine);
            }
        }
        self.held += paused_at.elapsed();
        Ok(())
    }

    fn held(&self) -> Duration {
        self.held
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        if engine.steps().is_multiple_of(self.history_every) {
            self.add_history(engine);
        }
        // Due frames go out from the step that recorded the force chains for them (a frame
        // that fell due during a step waits one more), and the last step's, so the page shows
        // where the run ended.
        let recorded = engine.recording() >= Recording::PushingPairs;
        if (self.frame_due() && recorded) || engine.steps() == self.last_step {
            self.publish(engine);
        }
        Ok(())
    }
}
