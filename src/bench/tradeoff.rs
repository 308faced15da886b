//! `bnp bench tradeoff`: what each mode and time step costs and how far it is from the
//! reference (`dem` at t_c/50), on three tests of one scene's contact law and bed:
//! (a) a head-on two-sphere collision: restitution and contact time;
//! (b) the bed resting in a still container: base force over weight, mean overlap;
//! (c) the bed shaken for a few cycles over several seeds (chaotic: ensembles are compared,
//!     not trajectories): coordination and centre-of-mass curves, large-sphere rise, and the
//!     force PDF pooled over every sample.
//! Seeds are independent runs on rayon's pool; each run's wall time is its own.

use crate::engine::{build_engine, Engine, EngineError, Recording};
use crate::output::{large_mask, series_record};
use crate::scene::{LoadedScene, Mode, PackedParticle};
use rand::{Rng, SeedableRng};
use rapier3d_f64::math::Vector;
use rayon::prelude::*;
use std::time::Instant;

/// How the bench is run.
#[derive(Debug, Clone)]
pub struct TradeoffOptions {
    /// Length of each shaken run, cycles.
    pub cycles: f64,
    /// Shaken runs per setting (seed 0 is the packing as is; others add 1e-6 d0/t0 noise).
    pub seeds: u64,
    /// Length of the resting-bed test, t0.
    pub rest_time: f64,
    /// The reduced ladder.
    pub quick: bool,
}

/// One point of the ladder.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// `dem` or `impulse`.
    pub mode: Mode,
    /// Time step, t0.
    pub dt: f64,
    /// rapier solver iterations (impulse mode).
    pub substeps: usize,
}

impl Setting {
    /// The setting's name in tables and plots (`dem t_c/50`, `impulse 2e-3 x4`), given the contact time `tc`.
    pub fn label(&self, tc: f64) -> String {
        match self.mode {
            Mode::Dem => format!("dem t_c/{:.0}", tc / self.dt),
            Mode::Impulse => format!("impulse {:e} x{}", self.dt, self.substeps),
        }
    }

    /// The scene run at this setting.
    fn apply(&self, loaded: &LoadedScene) -> LoadedScene {
        let mut loaded = loaded.clone();
        let run = &mut loaded.scene.run;
        run.mode = self.mode;
        run.dt = Some(self.dt);
        run.substeps = self.substeps;
        loaded
    }
}

/// The ladder of docs/tradeoff.md: dem at t_c/50 (the reference, first), /25, /10, /5; impulse from
/// 2e-4 to 5e-2 with 1 and 4 substeps (the quick ladder keeps the cheap end).
pub fn ladder(tc: f64, quick: bool) -> Vec<Setting> {
    let dem_divisors: &[f64] = if quick {
        &[50.0, 10.0]
    } else {
        &[50.0, 25.0, 10.0, 5.0]
    };
    let impulse_steps: &[f64] = if quick {
        &[5e-3, 2e-2]
    } else {
        &[2e-4, 1e-3, 5e-3, 2e-2, 5e-2]
    };
    let mut settings: Vec<Setting> = dem_divisors
        .iter()
        .map(|d| Setting {
            mode: Mode::Dem,
            dt: tc / d,
            substeps: 1,
        })
        .collect();
    for &dt in impulse_steps {
        for substeps in [1, 4] {
            // The smallest impulse step with 4 substeps costs more than dem and says nothing new.
            if dt < 5e-4 && substeps > 1 {
                continue;
            }
            settings.push(Setting {
                mode: Mode::Impulse,
                dt,
                substeps,
            });
        }
    }
    settings
}

/// The measured row of one setting; errors are against the reference row.
#[derive(Debug, Clone, Default)]
pub struct TradeoffRow {
    /// The setting's name.
    pub label: String,
    /// `dem` or `impulse`.
    pub mode: String,
    /// Time step, t0.
    pub dt: f64,
    /// rapier solver iterations (impulse mode).
    pub substeps: usize,
    /// Wall seconds per simulated cycle of the shaken bed (mean over seeds).
    pub seconds_per_cycle: f64,
    /// Restitution of a binary collision.
    pub restitution: f64,
    /// Its error against the reference.
    pub restitution_error: f64,
    /// t0.
    pub contact_time: f64,
    /// Error of the contact time against the reference.
    pub contact_time_error: f64,
    /// Base force over the resting bed's weight.
    pub base_force_ratio: f64,
    /// Its error against the reference's.
    pub base_force_error: f64,
    /// d0.
    pub mean_overlap: f64,
    /// Error of the resting bed's mean overlap against the reference's.
    pub mean_overlap_error: f64,
    /// RMS over time of the ensemble-mean coordination minus the reference's.
    pub coordination_error: f64,
    /// RMS over time of the ensemble standard deviation of the coordination.
    pub coordination_spread: f64,
    /// RMS over time of the ensemble-mean small-sphere COM height minus the reference's, d0.
    pub com_error: f64,
    /// RMS over time of the ensemble standard deviation of the COM height, d0.
    pub com_spread: f64,
    /// Large-sphere rise over the run (ensemble mean and standard deviation), d0.
    pub rise: f64,
    /// Ensemble standard deviation of the rise, d0.
    pub rise_spread: f64,
    /// Rise minus the reference's, d0.
    pub rise_error: f64,
    /// L1 distance between the force PDFs pooled over the samples (0 = equal, 2 = disjoint).
    pub pdf_distance: f64,
    /// Mean L1 distance of each seed's PDF from the setting's pooled one: the noise floor
    /// below which `pdf_distance` means nothing.
    pub pdf_seed_spread: f64,
    /// Seeds a runtime guard stopped, with the first cause.
    pub stopped: String,
}

/// Column names of [`TradeoffRow::values`], with units.
pub const COLUMNS: [&str; 23] = [
    "setting",
    "mode",
    "dt_t0",
    "substeps",
    "wall_s_per_cycle",
    "restitution",
    "restitution_rel_error",
    "contact_time_t0",
    "contact_time_rel_error",
    "base_force_over_weight",
    "base_force_abs_error",
    "mean_overlap_d0",
    "mean_overlap_rel_error",
    "coordination_rms_error",
    "coordination_rms_spread",
    "com_rms_error_d0",
    "com_rms_spread_d0",
    "rise_d0",
    "rise_spread_d0",
    "rise_abs_error_d0",
    "pdf_l1_distance",
    "pdf_l1_seed_spread",
    "stopped_seeds",
];

impl TradeoffRow {
    /// The row's cells in the order of `tradeoff.csv`'s header.
    pub fn values(&self) -> Vec<String> {
        let g = |v: f64| format!("{v:.4e}");
        vec![
            self.label.clone(),
            self.mode.clone(),
            g(self.dt),
            self.substeps.to_string(),
            format!("{:.3}", self.seconds_per_cycle),
            format!("{:.5}", self.restitution),
            g(self.restitution_error),
            g(self.contact_time),
            g(self.contact_time_error),
            format!("{:.5}", self.base_force_ratio),
            g(self.base_force_error),
            g(self.mean_overlap),
            g(self.mean_overlap_error),
            format!("{:.4}", self.coordination_error),
            format!("{:.4}", self.coordination_spread),
            format!("{:.4}", self.com_error),
            format!("{:.4}", self.com_spread),
            format!("{:.3}", self.rise),
            format!("{:.3}", self.rise_spread),
            format!("{:.3}", self.rise_error),
            format!("{:.4}", self.pdf_distance),
            format!("{:.4}", self.pdf_seed_spread),
            self.stopped.clone(),
        ]
    }
}

/// What one setting produced before comparing with the reference.
struct Measured {
    restitution: f64,
    contact_time: f64,
    base_force_ratio: f64,
    mean_overlap: f64,
    seconds_per_cycle: f64,
    /// Per sample: ensemble mean and standard deviation.
    coordination: Vec<(f64, f64)>,
    com: Vec<(f64, f64)>,
    rises: Vec<f64>,
    pdf: Vec<f64>,
    pdf_seed_spread: f64,
    stopped: Vec<String>,
}

/// Bin width and range of the compared force PDFs (f = F / mean F).
const PDF_BIN: f64 = 0.1;
const PDF_BINS: usize = 40;

/// Runs the whole bench on `loaded` (a vibrated bed), calling `progress` with each row.
pub fn bench_tradeoff(
    loaded: &LoadedScene,
    options: &TradeoffOptions,
    progress: &mut dyn FnMut(&TradeoffRow),
) -> Vec<TradeoffRow> {
    let tc = loaded.scene.time_step_limits().tc_min;
    let settings = ladder(tc, options.quick);
    let mut rows = Vec::new();
    let mut reference: Option<Measured> = None;
    for setting in &settings {
        let measured = measure(&setting.apply(loaded), options);
        let r = reference.as_ref().unwrap_or(&measured);
        let row = compare(setting, tc, &measured, r);
        progress(&row);
        rows.push(row);
        if reference.is_none() {
            reference = Some(measured);
        }
    }
    rows
}

fn compare(setting: &Setting, tc: f64, m: &Measured, r: &Measured) -> TradeoffRow {
    let rel = |a: f64, b: f64| (a - b) / b;
    // A setting whose every seed was stopped has no curves: its errors are NaN, not 0.
    let rms = |a: &[(f64, f64)], b: &[(f64, f64)]| {
        let n = a.len().min(b.len()) as f64;
        (a.iter()
            .zip(b)
            .map(|(x, y)| (x.0 - y.0).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    };
    let spread =
        |a: &[(f64, f64)]| (a.iter().map(|x| x.1 * x.1).sum::<f64>() / a.len() as f64).sqrt();
    let (rise, rise_spread) = mean_and_spread(&m.rises);
    let (reference_rise, _) = mean_and_spread(&r.rises);
    TradeoffRow {
        label: setting.label(tc),
        mode: format!("{:?}", setting.mode).to_lowercase(),
        dt: setting.dt,
        substeps: setting.substeps,
        seconds_per_cycle: m.seconds_per_cycle,
        restitution: m.restitution,
        restitution_error: rel(m.restitution, r.restitution),
        contact_time: m.contact_time,
        contact_time_error: rel(m.contact_time, r.contact_time),
        base_force_ratio: m.base_force_ratio,
        base_force_error: m.base_force_ratio - r.base_force_ratio,
        mean_overlap: m.mean_overlap,
        mean_overlap_error: rel(m.mean_overlap, r.mean_overlap),
        coordination_error: rms(&m.coordination, &r.coordination),
        coordination_spread: spread(&m.coordination),
        com_error: rms(&m.com, &r.com),
        com_spread: spread(&m.com),
        rise,
        rise_spread,
        rise_error: rise - reference_rise,
        pdf_distance: l1_distance(&m.pdf, &r.pdf),
        pdf_seed_spread: m.pdf_seed_spread,
        stopped: if m.stopped.is_empty() {
            "0".into()
        } else {
            format!("{}: {}", m.stopped.len(), m.stopped[0])
        },
    }
}

fn mean_and_spread(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    (mean, var.sqrt())
}

fn measure(loaded: &LoadedScene, options: &TradeoffOptions) -> Measured {
    // The seeds run side by side on rayon's pool: each engine on one thread of its own.
    let mut single = loaded.clone();
    single.scene.run.threads = 1;
    let loaded = &single;
    let (restitution, contact_time) = collision(loaded);
    let (base_force_ratio, mean_overlap) = resting_bed(loaded, options.rest_time);
    let runs: Vec<Result<ShakenRun, EngineError>> = (0..options.seeds)
        .into_par_iter()
        .map(|seed| shaken(loaded, seed, options.cycles))
        .collect();
    let mut finished = Vec::new();
    let mut stopped = Vec::new();
    for run in runs {
        match run {
            Ok(run) => finished.push(run),
            Err(e) => stopped.push(e.to_string()),
        }
    }
    let samples = finished
        .iter()
        .map(|r| r.coordination.len())
        .min()
        .unwrap_or(0);
    let ensemble = |pick: fn(&ShakenRun) -> &Vec<f64>| -> Vec<(f64, f64)> {
        (0..samples)
            .map(|k| mean_and_spread(&finished.iter().map(|r| pick(r)[k]).collect::<Vec<_>>()))
            .collect()
    };
    let forces: Vec<f64> = finished.iter().flat_map(|r| r.forces.clone()).collect();
    let pdf = force_pdf(&forces);
    let pdf_seed_spread = finished
        .iter()
        .map(|r| l1_distance(&force_pdf(&r.forces), &pdf))
        .sum::<f64>()
        / finished.len() as f64;
    Measured {
        restitution,
        contact_time,
        base_force_ratio,
        mean_overlap,
        seconds_per_cycle: finished.iter().map(|r| r.seconds).sum::<f64>()
            / (finished.len() as f64 * options.cycles),
        coordination: ensemble(|r| &r.coordination),
        com: ensemble(|r| &r.com),
        rises: finished.iter().map(|r| r.rise).collect(),
        pdf,
        pdf_seed_spread,
        stopped,
    }
}

/// The analysis crate's PDF of normalised forces, on the fixed bins [0, PDF_BINS PDF_BIN) so
/// that settings compare bin by bin; NaN for no forces.
fn force_pdf(forces: &[f64]) -> Vec<f64> {
    if forces.is_empty() {
        return vec![f64::NAN; PDF_BINS];
    }
    let mut density = bnp_analysis::pdf::histogram(forces, PDF_BIN).density;
    density.resize(PDF_BINS, 0.0);
    density
}

fn l1_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs() * PDF_BIN).sum()
}

/// Contact phases averaged over in [`collision`]: where a contact starts and ends between two
/// steps changes the discrete restitution by up to 0.4% at t_c/50 (one step of the dashpot's
/// pull at the end of the contact), so single collisions are not a fair reference.
const COLLISION_PHASES: usize = 8;

/// Two spheres of the commonest species meeting head on at 1 d0/t0 each, mid-container with
/// no gravity, started at [`COLLISION_PHASES`] offsets spanning one step: the mean
/// restitution and contact time.
fn collision(loaded: &LoadedScene) -> (f64, f64) {
    let dt = loaded.dt();
    let (mut restitution, mut contact_time) = (0.0, 0.0);
    for k in 0..COLLISION_PHASES {
        let gap = 0.05 + dt * k as f64 / COLLISION_PHASES as f64;
        let (e, tc) = one_collision(loaded, gap);
        restitution += e / COLLISION_PHASES as f64;
        contact_time += tc / COLLISION_PHASES as f64;
    }
    (restitution, contact_time)
}

/// One head-on collision from a gap of 2 `gap`: restitution and contact time (from the
/// overlap's interpolated zero crossings, or the steps that carried an impulse when the
/// overlap never opens).
fn one_collision(loaded: &LoadedScene, gap: f64) -> (f64, f64) {
    let mut scene = loaded.scene.clone();
    scene.vibration = None;
    scene.gravity.g = 0.0;
    let common = (0..scene.species.len())
        .max_by_key(|&s| scene.species[s].count)
        .expect("a scene has species");
    let species = scene.species[common].clone();
    let a = species.diameter / 2.0;
    let sphere = |id: i64, x: f64, vx: f64| PackedParticle {
        id,
        species: species.name.as_str().into(),
        position: Vector::new(x, 0.0, 20.0),
        radius: a,
        velocity: Vector::new(vx, 0.0, 0.0),
        spin: Vector::ZERO,
    };
    for s in scene.species.iter_mut() {
        s.count = usize::from(s.name == species.name) * 2;
    }
    let particles = vec![sphere(1, -a - gap, 1.0), sphere(2, a + gap, -1.0)];
    let two = LoadedScene {
        scene,
        base_dir: loaded.base_dir.clone(),
        particles,
    };
    let mut engine = build_engine(&two);
    let dt = engine.dt();
    let overlap = |e: &dyn Engine| {
        let p = e.particles();
        2.0 * a - (p.position[0] - p.position[1]).length()
    };
    let (mut previous, mut start, mut end) = ((0.0, overlap(engine.as_ref())), None, None);
    let mut impulse_steps = 0;
    while engine.time() < 2.0 * gap + 1.0 && end.is_none() {
        if engine.step().is_err() {
            return (f64::NAN, f64::NAN);
        }
        let now = (engine.time(), overlap(engine.as_ref()));
        let crossing = previous.0 + (now.0 - previous.0) * (-previous.1) / (now.1 - previous.1);
        if previous.1 <= 0.0 && now.1 > 0.0 {
            start = Some(crossing);
        }
        if start.is_some() && previous.1 > 0.0 && now.1 <= 0.0 {
            end = Some(crossing);
        }
        impulse_steps += usize::from(engine.summary().particle_contacts > 0);
        previous = now;
    }
    let p = engine.particles();
    let restitution = (p.velocity[1].x - p.velocity[0].x) / 2.0;
    let contact_time = match (start, end) {
        (Some(s), Some(e)) => e - s,
        _ => impulse_steps as f64 * dt,
    };
    (restitution, contact_time)
}

/// The bed in a still container for `time` t0: base force over weight (mean over the second
/// half) and the mean particle overlap at the end.
pub fn resting_bed(loaded: &LoadedScene, time: f64) -> (f64, f64) {
    let mut still = loaded.clone();
    still.scene.vibration = None;
    let mut engine = build_engine(&still);
    let steps = (time / engine.dt()).round().max(2.0) as u64;
    let weight: f64 = engine.particles().mass.iter().sum::<f64>() * still.scene.gravity.g;
    let (mut force, mut samples) = (0.0, 0);
    for k in 0..steps {
        if k + 1 == steps {
            engine.set_recording(Recording::Full);
        }
        if engine.step().is_err() {
            return (f64::NAN, f64::NAN);
        }
        if 2 * k >= steps {
            force += engine.summary().base_force_z;
            samples += 1;
        }
    }
    let overlaps: Vec<f64> = engine
        .contact_records()
        .unwrap_or(&[])
        .iter()
        .filter(|r| r.kind == crate::engine::ContactKind::Particle && r.overlap > 0.0)
        .map(|r| r.overlap)
        .collect();
    (
        force / samples.max(1) as f64 / weight,
        overlaps.iter().sum::<f64>() / overlaps.len().max(1) as f64,
    )
}

/// One shaken run's curves, sampled every series interval.
struct ShakenRun {
    seconds: f64,
    coordination: Vec<f64>,
    com: Vec<f64>,
    rise: f64,
    /// Normal forces of the particle contacts at every sample, each over that sample's mean.
    forces: Vec<f64>,
}

fn shaken(loaded: &LoadedScene, seed: u64, cycles: f64) -> Result<ShakenRun, EngineError> {
    let mut loaded = loaded.clone();
    if seed > 0 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for p in loaded.particles.iter_mut() {
            let noise = Vector::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            p.velocity += 1e-6 * noise;
        }
    }
    let unit = loaded.scene.time_unit();
    let interval = loaded.scene.run.series_every * unit;
    let mut engine = build_engine(&loaded);
    let dt = engine.dt();
    let large = large_mask(loaded.scene.large_species(), engine.particles());
    let total = (cycles * unit / dt).round() as u64;
    let samples = (cycles * unit / interval).round() as u64;
    let (mut coordination, mut com) = (Vec::new(), Vec::new());
    let mut forces = Vec::new();
    let mut sample = |engine: &dyn Engine| {
        let row = series_record(engine, &large, unit);
        coordination.push(row.coordination.unwrap_or(f64::NAN));
        com.push(row.small_com_z.unwrap_or(f64::NAN));
        forces.extend(normalised_forces(engine));
        row.large_z.unwrap_or(f64::NAN)
    };
    let sample_step = |k: u64| (k as f64 * interval / dt).round() as u64;
    let start = Instant::now();
    // t = 0 is not sampled: the impulse engine has no contact impulses before its first step.
    let z0 = series_record(engine.as_ref(), &large, unit)
        .large_z
        .unwrap_or(f64::NAN);
    let mut z_end = z0;
    let mut next = 1;
    for step in 1..=total {
        let is_sample = next <= samples && step == sample_step(next);
        engine.set_recording(Recording::Full.when(is_sample));
        engine.step()?;
        if is_sample {
            z_end = sample(engine.as_ref());
            next += 1;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(ShakenRun {
        seconds,
        coordination,
        com,
        rise: z_end - z0,
        forces,
    })
}

/// The particle contacts' normal forces of the last step over their mean (none unless the
/// step recorded).
fn normalised_forces(engine: &dyn Engine) -> Vec<f64> {
    let normal: Vec<f64> = engine
        .contact_records()
        .unwrap_or(&[])
        .iter()
        .filter(|r| r.kind == crate::engine::ContactKind::Particle && r.normal_force > 0.0)
        .map(|r| r.normal_force)
        .collect();
    bnp_analysis::pdf::normalised(&normal)
}

/// The rows as CSV (header with units in the column names).
pub fn to_csv(rows: &[TradeoffRow]) -> String {
    let mut out = COLUMNS.join(",") + "\n";
    for row in rows {
        let values: Vec<String> = row
            .values()
            .into_iter()
            .map(|v| {
                if v.contains(',') {
                    format!("\"{v}\"")
                } else {
                    v
                }
            })
            .collect();
        out += &(values.join(",") + "\n");
    }
    out
}

/// The rows as a Markdown table.
pub fn to_markdown(rows: &[TradeoffRow]) -> String {
    let mut out = format!("| {} |\n", COLUMNS.join(" | "));
    out += &format!("|{}\n", "---|".repeat(COLUMNS.len()));
    for row in rows {
        out += &format!("| {} |\n", row.values().join(" | "));
    }
    out
}

/// `pareto.svg`: every setting's centre-of-mass error against its cost, the Pareto front joined.
pub fn plot_pareto(
    rows: &[TradeoffRow],
    path: &std::path::Path,
) -> Result<std::path::PathBuf, crate::post::plot::PlotError> {
    let points: Vec<(f64, f64, &str)> = rows
        .iter()
        .filter(|r| r.seconds_per_cycle > 0.0 && r.com_error.is_finite())
        .map(|r| (r.seconds_per_cycle, r.com_error, r.label.as_str()))
        .collect();
    let front: Vec<(f64, f64)> = pareto_front(rows)
        .iter()
        .map(|&i| (rows[i].seconds_per_cycle, rows[i].com_error))
        .collect();
    crate::post::plot::plot_pareto(&points, &front, path)
}

/// Settings no other setting beats on both cost and the centre-of-mass curve's error.
pub fn pareto_front(rows: &[TradeoffRow]) -> Vec<usize> {
    let finite = |r: &TradeoffRow| r.seconds_per_cycle.is_finite() && r.com_error.is_finite();
    (0..rows.len())
        .filter(|&i| {
            finite(&rows[i])
                && !rows.iter().any(|o| {
                    finite(o)
                        && o.seconds_per_cycle <= rows[i].seconds_per_cycle
                        && o.com_error <= rows[i].com_error
                        && (o.seconds_per_cycle < rows[i].seconds_per_cycle
                            || o.com_error < rows[i].com_error)
                })
        })
        .collect()
}
