//! `bnp bench vs-lammps`: bnp `dem` and LAMMPS on the same bed, same dt and step count, in
//! one alternating run, and how far their states are apart after a short identical run.

use crate::engine::{DemEngine, Engine};
use crate::scene::LoadedScene;
use std::time::Instant;

/// One timing of `bnp bench vs-lammps`.
#[derive(Debug, Clone, Copy)]
pub struct VsLammpsTiming {
    /// bnp on one thread and on every core, seconds.
    pub bnp_1: f64,
    /// bnp on every core, s.
    pub bnp_all: f64,
    /// LAMMPS on one process, s.
    pub lammps_1: f64,
    /// LAMMPS on two MPI processes, s.
    pub lammps_2: f64,
}

/// The command that starts LAMMPS on `ranks` MPI processes (arguments still to add).
pub(crate) fn lammps_command(ranks: usize) -> std::process::Command {
    if ranks > 1 {
        let mut c = std::process::Command::new("mpirun");
        c.args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &ranks.to_string(),
            "lmp",
        ]);
        c
    } else {
        std::process::Command::new("lmp")
    }
}

/// LAMMPS' own loop time in a log ("Loop time of X on P procs"), seconds.
pub(crate) fn loop_time(log: &std::path::Path) -> Result<f64, String> {
    let text = std::fs::read_to_string(log).map_err(|e| format!("{}: {e}", log.display()))?;
    text.lines()
        .rev()
        .find_map(|l| {
            l.strip_prefix("Loop time of ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .ok_or_else(|| format!("no loop time in {}", log.display()))
}

/// Runs the exported deck in `dir` with `ranks` MPI processes; returns LAMMPS' own loop time,
/// seconds.
fn lammps_loop_time(dir: &std::path::Path, ranks: usize) -> Result<f64, String> {
    let output = lammps_command(ranks)
        .args(["-in", "in.bnp", "-log", "log.lammps", "-screen", "none"])
        .current_dir(dir)
        .output()
        .map_err(|e| format!("cannot start LAMMPS: {e}"))?;
    if !output.status.success() {
        return Err(format!(
            "LAMMPS failed: {}",
            String::from_utf8_lossy(&output.stderr)
        ));
    }
    loop_time(&dir.join("log.lammps"))
}

/// Exports the scene's LAMMPS deck into `out`, run for exactly `steps` steps, with one
/// snapshot at the end when `snapshot` (else no output but its log).
pub(crate) fn export_deck_for_steps(
    loaded: &LoadedScene,
    steps: u64,
    snapshot: bool,
    out: &std::path::Path,
) -> Result<(), String> {
    let mut scene = loaded.clone();
    let length = steps as f64 * loaded.dt() / scene.scene.time_unit();
    match scene.scene.vibration {
        Some(_) => scene.scene.run.cycles = length,
        None => scene.scene.run.duration = length,
    }
    scene.scene.run.series_every = length;
    scene.scene.run.snapshots = if snapshot { vec![length] } else { vec![] };
    crate::lammps::deck::export_lammps(&scene, out).map_err(|e| e.to_string())?;
    Ok(())
}

/// Wall seconds of `steps` bnp `dem` steps of the bed on `threads` threads (0: every core),
/// and the threads used.
fn time_bnp(loaded: &LoadedScene, steps: u64, threads: usize) -> Result<(f64, usize), String> {
    let mut scene = loaded.clone();
    scene.scene.run.threads = threads;
    let mut engine = DemEngine::new(&scene);
    let start = Instant::now();
    for _ in 0..steps {
        engine.step().map_err(|e| e.to_string())?;
    }
    Ok((start.elapsed().as_secs_f64(), engine.threads()))
}

/// bnp `dem` and LAMMPS on the same bed, same dt and step count, alternating `repeats` times
/// (LAMMPS with 1 and 2 processes), then the per-contact normal-force difference after a
/// short identical run of `short_steps`.
pub fn bench_vs_lammps(
    loaded: &LoadedScene,
    steps: u64,
    short_runs: &[u64],
    repeats: usize,
) -> Result<String, String> {
    let dir = std::env::temp_dir().join(format!("bnp-vs-lammps-{}", std::process::id()));
    let deck_for = |n: u64, snapshot: bool| -> Result<std::path::PathBuf, String> {
        let out = dir.join(if snapshot { "short" } else { "timing" });
        export_deck_for_steps(loaded, n, snapshot, &out)?;
        Ok(out)
    };
    let timing_deck = deck_for(steps, false)?;
    let mut timings = Vec::new();
    let mut threads = 1;
    for _ in 0..repeats {
        let (bnp_1, _) = time_bnp(loaded, steps, 1)?;
        let (bnp_all, used) = time_bnp(loaded, steps, 0)?;
        threads = used;
        let lammps_1 = lammps_loop_time(&timing_deck, 1)?;
        let lammps_2 = lammps_loop_time(&timing_deck, 2)?;
        timings.push(VsLammpsTiming {
            bnp_1,
            bnp_all,
            lammps_1,
            lammps_2,
        });
    }
    let best = |f: fn(&VsLammpsTiming) -> f64| timings.iter().map(f).fold(f64::INFINITY, f64::min);
    let (bnp_1, bnp_all) = (best(|t| t.bnp_1), best(|t| t.bnp_all));
    let (l1, l2) = (best(|t| t.lammps_1), best(|t| t.lammps_2));
    let rate = |s: f64| steps as f64 / s;

    let mut agreement = String::new();
    for &short_steps in short_runs {
        agreement.push_str(&force_agreement(
            loaded,
            &deck_for(short_steps, true)?,
            short_steps,
        )?);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(format!(
        "{} particles, dt = {:e}, {steps} steps, best of {repeats} alternating runs\n\
         bnp dem, 1 thread    {:.1} steps/s   against LAMMPS 1 process: {:.2}\n\
         bnp dem, {threads} threads   {:.1} steps/s   against LAMMPS 1 process: {:.2}, against 2 processes: {:.2}\n\
         LAMMPS 1 process     {:.1} steps/s\n\
         LAMMPS 2 processes   {:.1} steps/s\n\
         per-contact agreement after identical runs from the same state:\n\
         {agreement}",
        loaded.particles.len(),
        loaded.dt(),
        rate(bnp_1),
        rate(bnp_1) / rate(l1),
        rate(bnp_all),
        rate(bnp_all) / rate(l1),
        rate(bnp_all) / rate(l2),
        rate(l1),
        rate(l2),
    ))
}
/// Runs the exported deck in `deck` (one snapshot after `steps`) and bnp for as many steps;
/// one line on how far apart their states are: each contact's overlap, and each particle's
/// position (LAMMPS' dumped positions moved from the container frame to the lab frame).
/// Overlaps, not dumped forces: LAMMPS' `compute pair/local` re-evaluates a force at dump time
/// with the end-of-step velocities, while the force applied used the half-step ones, so its
/// damping term is not the one integrated.
fn force_agreement(
    loaded: &LoadedScene,
    deck: &std::path::Path,
    steps: u64,
) -> Result<String, String> {
    lammps_loop_time(deck, 1)?;
    let mut engine = DemEngine::new(loaded);
    for _ in 0..steps {
        engine.step().map_err(|e| e.to_string())?;
    }
    let particles = deck.join(format!("particles_{steps}.dump"));
    let contacts = deck.join(format!("contacts_{steps}.dump"));
    let theirs = bnp_analysis::read::read_lammps(
        &particles,
        &contacts,
        bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS,
        None,
    )
    .map_err(|e| e.to_string())?;
    let base_z = engine.container().base_z(engine.time());
    let p = engine.particles();
    let index: std::collections::HashMap<i64, usize> =
        p.ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    let mut position_difference: f64 = 0.0;
    for q in &theirs.particles {
        let i = index[&q.id];
        let lab =
            rapier3d_f64::math::Vector::new(q.position[0], q.position[1], q.position[2] + base_z);
        position_difference = position_difference.max((p.position[i] - lab).length());
    }
    let mut differences = Vec::new();
    for c in &theirs.contacts {
        let (a, b) = (&theirs.particles[c.i], &theirs.particles[c.j]);
        let separation = rapier3d_f64::math::Vector::from(a.position)
            - rapier3d_f64::math::Vector::from(b.position);
        let lammps_overlap = a.radius + b.radius - separation.length();
        let (i, j) = (index[&a.id], index[&b.id]);
        let our_overlap = p.radius[i] + p.radius[j] - (p.position[i] - p.position[j]).length();
        differences.push((our_overlap - lammps_overlap).abs() / lammps_overlap.abs());
    }
    differences.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        differences
            .get(((differences.len() as f64 - 1.0) * q) as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    Ok(format!(
        "  {steps:>6} steps (t = {:.4} t0): largest position difference {position_difference:.2e} d0; over LAMMPS' {} contacts the relative overlap difference has median {:.2e}, 99th percentile {:.2e}, max {:.2e}\n",
        steps as f64 * loaded.dt(),
        theirs.contacts.len(),
        quantile(0.5),
        quantile(0.99),
        differences.last().copied().unwrap_or(f64::NAN),
    ))
}
