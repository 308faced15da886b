//! `bnp bench dem`: `dem` stepping throughput and where its time goes (rapier pair finding,
//! force law, integration, output).

use crate::engine::{DemEngine, Engine, Recording};
use crate::output::{write_contacts, write_particles};
use crate::scene::LoadedScene;
use std::time::Instant;

/// Throughput and phase shares of one benchmark.
#[derive(Debug, Clone)]
pub struct BenchReport {
    /// Particles in the bed.
    pub particles: usize,
    /// Steps timed.
    pub steps: u64,
    /// Time step, t0.
    pub dt: f64,
    /// Wall time of the steps, s.
    pub wall_seconds: f64,
    /// Rates of the stepping alone (the snapshot written at the end is in `shares`).
    pub steps_per_second: f64,
    /// Particles times steps per wall second.
    pub particle_steps_per_second: f64,
    /// Threads the engine used.
    pub threads: usize,
    /// The process's peak resident memory before the last step, bytes: the stepping's own,
    /// as a run without output holds it (None where the system does not say).
    pub stepping_peak_bytes: Option<f64>,
    /// The process's peak resident memory at the end, bytes: with the last step's contact
    /// records held and written as a snapshot, as a run's snapshot step holds them.
    pub peak_bytes: Option<f64>,
    /// Pair-list refreshes during the steps.
    pub pair_refreshes: u64,
    /// Shares of the wall time: pair finding, force law, integration, output.
    pub shares: [f64; 4],
    /// Mean candidate pairs in the list.
    pub mean_candidate_pairs: f64,
    /// Mean touching pairs per step.
    pub mean_contacts: f64,
}

/// Steps the bed `steps` times, writing one particle and contact snapshot at the end (the
/// output share), and times every phase.
pub fn bench_dem(loaded: &LoadedScene, steps: u64) -> BenchReport {
    let mut engine = DemEngine::new(loaded);
    let before = engine.phase_times();
    let refreshes_before = engine.refreshes();
    let (mut pairs, mut contacts) = (0.0, 0.0);
    let mut stepping_peak_bytes = None;
    let start = Instant::now();
    for k in 0..steps {
        if k + 1 == steps {
            stepping_peak_bytes = crate::run::resources::peak_resident_bytes();
            engine.set_recording(Recording::Full);
        }
        if let Err(e) = engine.step() {
            eprintln!("benchmark stopped early: {e}");
            break;
        }
        pairs += engine.candidate_pairs() as f64;
        contacts += engine.summary().particle_contacts as f64;
    }
    let stepping = start.elapsed().as_secs_f64();
    let output_start = Instant::now();
    let dir = std::env::temp_dir().join(format!("bnp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temporary directory is writable");
    write_particles(
        &dir.join("particles.csv"),
        &loaded.scene,
        engine.particles(),
    )
    .expect("temporary file is writable");
    write_contacts(
        &dir.join("contacts.csv"),
        engine.contact_records().unwrap_or(&[]),
        &loaded.scene.boundary_names(),
    )
    .expect("temporary file is writable");
    let _ = std::fs::remove_dir_all(&dir);
    let output = output_start.elapsed().as_secs_f64();
    let wall = start.elapsed().as_secs_f64();
    let t = engine.phase_times();
    let done = engine.steps();
    let phase =
        |now: std::time::Duration, then: std::time::Duration| (now - then).as_secs_f64() / wall;
    BenchReport {
        particles: engine.particles().len(),
        steps: done,
        dt: engine.dt(),
        wall_seconds: wall,
        steps_per_second: done as f64 / stepping,
        particle_steps_per_second: done as f64 * engine.particles().len() as f64 / stepping,
        threads: engine.threads(),
        stepping_peak_bytes,
        peak_bytes: crate::run::resources::peak_resident_bytes(),
        pair_refreshes: engine.refreshes() - refreshes_before,
        shares: [
            phase(t.pair_finding, before.pair_finding),
            phase(t.force_law, before.force_law),
            phase(t.integration, before.integration),
            output / wall,
        ],
        mean_candidate_pairs: pairs / done.max(1) as f64,
        mean_contacts: contacts / done.max(1) as f64,
    }
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "dem mode, {} particles, dt = {:e}, {} steps in {:.3} s (with the snapshot written at the end), {} threads",
            self.particles, self.dt, self.steps, self.wall_seconds, self.threads
        )?;
        writeln!(f, "steps/s            {:.1}", self.steps_per_second)?;
        writeln!(
            f,
            "particle-steps/s   {:.3e}",
            self.particle_steps_per_second
        )?;
        writeln!(
            f,
            "pair refreshes     {} (one per {:.1} steps)",
            self.pair_refreshes,
            self.steps as f64 / self.pair_refreshes.max(1) as f64
        )?;
        writeln!(
            f,
            "candidate pairs    {:.0} (contacts {:.0})",
            self.mean_candidate_pairs, self.mean_contacts
        )?;
        // To 0.1 MB: `bench scaling` reads the stepping peak from this line, and whole
        // megabytes would shift a small bed's figure by a third of a kB per particle.
        let per_particle = |bytes: f64| bytes / self.particles as f64 / 1e3;
        if let Some(bytes) = self.stepping_peak_bytes {
            writeln!(
                f,
                "peak stepping      {:.1} MB ({:.2} kB per particle)",
                bytes / 1e6,
                per_particle(bytes)
            )?;
        }
        if let Some(bytes) = self.peak_bytes {
            writeln!(
                f,
                "peak memory        {:.1} MB ({:.2} kB per particle) with the contact snapshot",
                bytes / 1e6,
                per_particle(bytes)
            )?;
        }
        let [pairs, law, integration, output] = self.shares.map(|s| 100.0 * s);
        write!(f, "time share         pair finding {pairs:.1}%, force law {law:.1}%, integration {integration:.1}%, output {output:.1}%")
    }
}
