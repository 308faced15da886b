//! `bnp bench vs-lammps`: bnp `dem` and LAMMPS on the same bed, same dt and step count, in
//! one alternating run, and how far their states are apart after a short identical run.

use crate::engine::{DemEngine, Engine};
use crate::scene::LoadedScene;
use std::time::Instant;

/// One timing of `bnp bench vs-lammps`.
#[derive(Debug, Clone, Copy)]
pub struct VsLammpsTiming {
    pub bnp: f64,
    pub lammps_1: f64,
    pub lammps_2: f64,
}

/// Runs the exported deck in `dir` with `ranks` MPI processes; returns LAMMPS' own loop time
/// (from "Loop time of X on P procs"), seconds.
fn lammps_loop_time(dir: &std::path::Path, ranks: usize) -> Result<f64, String> {
    let mut command = if ranks > 1 {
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
    };
    let output = command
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
    let log = std::fs::read_to_string(dir.join("log.lammps")).map_err(|e| e.to_string())?;
    log.lines()
        .filter_map(|l| {
            l.strip_prefix("Loop time of ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .last()
        .ok_or_else(|| "no loop time in the LAMMPS log".into())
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
        let mut scene = loaded.clone();
        let unit = scene.scene.time_unit();
        let length = n as f64 * loaded.dt() / unit;
        match scene.scene.vibration {
            Some(_) => scene.scene.run.cycles = length,
            None => scene.scene.run.duration = length,
        }
        scene.scene.run.series_every = length;
        scene.scene.run.snapshots = if snapshot { vec![length] } else { vec![] };
        let out = dir.join(if snapshot { "short" } else { "timing" });
        crate::lammps::deck::export_lammps(&scene, &out).map_err(|e| e.to_string())?;
        Ok(out)
    };
    let timing_deck = deck_for(steps, false)?;
    let mut timings = Vec::new();
    for _ in 0..repeats {
        let mut engine = DemEngine::new(loaded);
        let start = Instant::now();
        for _ in 0..steps {
            engine.step().map_err(|e| e.to_string())?;
        }
        let bnp = start.elapsed().as_secs_f64();
        let lammps_1 = lammps_loop_time(&timing_deck, 1)?;
        let lammps_2 = lammps_loop_time(&timing_deck, 2)?;
        timings.push(VsLammpsTiming {
            bnp,
            lammps_1,
            lammps_2,
        });
    }
    let best = |f: fn(&VsLammpsTiming) -> f64| timings.iter().map(f).fold(f64::INFINITY, f64::min);
    let (bnp, l1, l2) = (best(|t| t.bnp), best(|t| t.lammps_1), best(|t| t.lammps_2));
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
         bnp dem          {:.1} steps/s\n\
         LAMMPS 1 process {:.1} steps/s   bnp/LAMMPS = {:.2}\n\
         LAMMPS 2 procs   {:.1} steps/s   bnp/LAMMPS = {:.2}\n\
         per-contact agreement after identical runs from the same state:\n\
         {agreement}",
        loaded.particles.len(),
        loaded.dt(),
        rate(bnp),
        rate(l1),
        rate(bnp) / rate(l1),
        rate(l2),
        rate(bnp) / rate(l2),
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
