//! `bnp bench vs-lammps`: bnp `dem` and LAMMPS on the same bed, same dt and step count, in
//! one alternating run, and how far their states are apart after a short identical run.

use crate::engine::{DemEngine, Engine, Recording};
use crate::scene::{ContactForces, LoadedScene};
use bnp_analysis::diff::{diff, read_lammps_state, Diff, State};
use std::fmt::Write as _;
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
    if scene.scene.counts_cycles() {
        scene.scene.run.cycles = length;
    } else {
        scene.scene.run.duration = length;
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

/// bnp `dem` and LAMMPS on the same bed, same dt and `steps` (none: no timing), alternating
/// `repeats` times (LAMMPS with 1 and 2 processes); then how far apart the two codes are after
/// identical runs of each of `short_runs` steps.
pub fn bench_vs_lammps(
    loaded: &LoadedScene,
    steps: Option<u64>,
    short_runs: &[u64],
    repeats: usize,
) -> Result<String, String> {
    let dir = std::env::temp_dir().join(format!("bnp-vs-lammps-{}", std::process::id()));
    let mut report = format!(
        "{} particles, dt = {:e}\n",
        loaded.particles.len(),
        loaded.dt()
    );
    if let Some(steps) = steps {
        report.push_str(&timing(loaded, steps, repeats, &dir.join("timing"))?);
    }
    let rows = agreement(loaded, short_runs, true, &dir)?;
    let own = agreement(loaded, &[1], false, &dir)?;
    let _ = std::fs::remove_dir_all(&dir);
    let _ = write!(
        report,
        "agreement after identical runs from the same state (bnp with LAMMPS' rules; differences relative to each contact's |F|; docs/comparing.md):\n{}\n\
         with bnp's own rule at t = 0 (mu |F_n| for a contact sliding with no history, where LAMMPS' setup gives none):\n{}",
        agreement_table(&rows, loaded.dt()),
        agreement_table(&own, loaded.dt()),
    );
    Ok(report)
}

/// The timing part of [`bench_vs_lammps`]: best of `repeats` alternating runs of `steps`.
fn timing(
    loaded: &LoadedScene,
    steps: u64,
    repeats: usize,
    deck: &std::path::Path,
) -> Result<String, String> {
    export_deck_for_steps(loaded, steps, false, deck)?;
    let mut timings = Vec::new();
    let mut threads = 1;
    for _ in 0..repeats {
        let (bnp_1, _) = time_bnp(loaded, steps, 1)?;
        let (bnp_all, used) = time_bnp(loaded, steps, 0)?;
        threads = used;
        let lammps_1 = lammps_loop_time(deck, 1)?;
        let lammps_2 = lammps_loop_time(deck, 2)?;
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
    Ok(format!(
        "{steps} steps, best of {repeats} alternating runs\n\
         bnp dem, 1 thread    {:.1} steps/s   against LAMMPS 1 process: {:.2}\n\
         bnp dem, {threads} threads   {:.1} steps/s   against LAMMPS 1 process: {:.2}, against 2 processes: {:.2}\n\
         LAMMPS 1 process     {:.1} steps/s\n\
         LAMMPS 2 processes   {:.1} steps/s\n",
        rate(bnp_1),
        rate(bnp_1) / rate(l1),
        rate(bnp_all),
        rate(bnp_all) / rate(l1),
        rate(bnp_all) / rate(l2),
        rate(l1),
        rate(l2),
    ))
}

/// The scene as bnp runs it beside its deck: contact records at the end-of-step state (what
/// LAMMPS' `compute pair/local` dumps) and, with `zero_history_rule`, LAMMPS' rule for a
/// contact sliding with no history (what its setup evaluation meets), so that what still
/// differs is a class of docs/comparing.md, not a definition.
pub fn as_lammps_reports(loaded: &LoadedScene, zero_history_rule: bool) -> LoadedScene {
    let mut scene = loaded.clone();
    scene.scene.contact.lammps_zero_history = zero_history_rule;
    scene.scene.run.contact_forces = ContactForces::EndOfStep;
    scene
}

/// One row of the agreement table: bnp against LAMMPS after `steps` identical steps.
#[derive(Debug, Clone)]
pub struct AgreementRow {
    /// Steps from the common state.
    pub steps: u64,
    /// What the diff found.
    pub diff: Diff,
}

impl AgreementRow {
    fn largest(&self, quantity: &str) -> f64 {
        (self.diff.particles.iter().chain(&self.diff.contacts))
            .find(|c| c.quantity.starts_with(quantity))
            .map_or(f64::NAN, |c| c.spread.max)
    }

    /// The largest position difference, d0.
    pub fn position(&self) -> f64 {
        self.largest("position")
    }

    /// The largest contact force difference (normal or tangential), relative to |F|.
    pub fn force(&self) -> f64 {
        self.largest("normal").max(self.largest("tangential"))
    }
}

/// bnp's state after `steps` steps of the scene, with its contacts as LAMMPS reports them.
fn bnp_state(loaded: &LoadedScene, steps: u64, zero_history_rule: bool) -> Result<State, String> {
    let mut engine = DemEngine::new(&as_lammps_reports(loaded, zero_history_rule));
    for k in 0..steps {
        if k + 1 == steps {
            engine.set_recording(Recording::Full);
        }
        engine.step().map_err(|e| e.to_string())?;
    }
    Ok(crate::post::diff::state_of(
        engine.particles(),
        Some(engine.applied_forces()),
        engine.contact_records().unwrap_or(&[]),
    ))
}

/// LAMMPS' state from the exported deck in `deck` run for `steps` steps (its one dump pair),
/// in the lab frame.
fn lammps_state(loaded: &LoadedScene, deck: &std::path::Path, steps: u64) -> Result<State, String> {
    lammps_loop_time(deck, 1)?;
    let state = read_lammps_state(
        &deck.join(format!("particles_{steps}.dump")),
        Some(&deck.join(format!("contacts_{steps}.dump"))),
        bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS,
        Some(steps as i64),
    )
    .map_err(|e| e.to_string())?;
    Ok(state.shift(loaded.scene.container_frame(steps as f64 * loaded.dt())))
}

/// bnp and LAMMPS from the scene's state, each run `steps` steps (for each entry of
/// `steps`), compared particle by particle and contact by contact, bnp under LAMMPS' rule for
/// a contact sliding with no history or (`zero_history_rule` false) its own; LAMMPS' decks are
/// written under `dir`.
pub fn agreement(
    loaded: &LoadedScene,
    steps: &[u64],
    zero_history_rule: bool,
    dir: &std::path::Path,
) -> Result<Vec<AgreementRow>, String> {
    steps
        .iter()
        .map(|&n| {
            let deck = dir.join(format!("agreement_{n}"));
            export_deck_for_steps(loaded, n, true, &deck)?;
            let theirs = lammps_state(loaded, &deck, n)?;
            let ours = bnp_state(loaded, n, zero_history_rule)?;
            Ok(AgreementRow {
                steps: n,
                diff: diff(&ours, &theirs, 3),
            })
        })
        .collect()
}

/// The agreement rows as a Markdown table, each with the growth rate of the largest position
/// difference since the row above, and the worst entries of the first row.
pub fn agreement_table(rows: &[AgreementRow], dt: f64) -> String {
    let mut s = String::from(
        "| steps | t (t0) | position, max (d0) | velocity, max (d0/t0) | spin, max (1/t0) | particle force, max (m0 g) | normal force: median, 99th pct, max | tangential force: median, 99th pct, max | contacts compared (only bnp / only LAMMPS) | growth since the row above, lambda (1/t0) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut previous: Option<&AgreementRow> = None;
    for row in rows {
        let d = &row.diff;
        // ln(d2 / d1) / (t2 - t1): chaos grows the difference as exp(lambda t) at a constant
        // lambda, a systematic difference linearly (lambda falling as the rows lengthen).
        let growth = previous
            .filter(|p| p.position() > 0.0 && row.position() > 0.0)
            .map_or("-".to_string(), |p| {
                let rate =
                    (row.position() / p.position()).ln() / ((row.steps - p.steps) as f64 * dt);
                format!("{rate:.1}")
            });
        previous = Some(row);
        let find =
            |q: &str| (d.particles.iter().chain(&d.contacts)).find(|c| c.quantity.starts_with(q));
        let max = |q: &str| find(q).map_or("-".to_string(), |c| format!("{:.2e}", c.spread.max));
        let spread = |q: &str| {
            find(q).map_or("-".to_string(), |c| {
                let s = c.spread;
                format!("{:.1e}, {:.1e}, {:.1e}", s.median, s.p99, s.max)
            })
        };
        let _ = writeln!(
            s,
            "| {} | {:.4} | {} | {} | {} | {} | {} | {} | {} ({} / {}) | {growth} |",
            row.steps,
            row.steps as f64 * dt,
            max("position"),
            max("velocity"),
            max("spin"),
            max("force"),
            spread("normal"),
            spread("tangential"),
            d.contacts_matched,
            d.contacts_only[0].len(),
            d.contacts_only[1].len()
        );
    }
    if let Some(first) = rows.first() {
        let _ = write!(
            s,
            "\nafter {} steps, the worst entries:\n{}",
            first.steps,
            first.diff.text()
        );
    }
    s
}
