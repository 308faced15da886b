//! `bnp bench scaling`: the cost of a `dem` step against the bed's size, bnp (one thread and
//! every core) beside LAMMPS (one and two processes), each run in its own process so that its
//! peak resident memory is its own.
//!
//! The beds keep the paper's packing and depth and widen the container: the 1501-sphere small
//! bed (the paper's cylinder, a shallower bed), the 7601 reference bed, the 30401 bed in a
//! cylinder twice as wide (`scenes/scaling/bed_30k.toml`), that bed stacked four high
//! (121604 spheres, 4 large ones), and stacked 33 high for a million (1003233 spheres, 33
//! large ones: a column 1800 d0 tall whose copies settle onto each other as it is timed).

use crate::lammps::vs_lammps::{export_deck_for_steps, lammps_command, loop_time};
use crate::scene::write_packing;
use crate::scene::{load_scene, PackedParticle};
use rapier3d_f64::math::Vector;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Particle-steps each timed run takes (the steps are this over the bed's size, at least 50),
/// so every run costs about the same wall time.
pub const PARTICLE_STEPS: f64 = 1.2e7;

/// Copies of the 30k bed stacked for the two largest beds, and the clearance between copies,
/// d0.
const STACK: usize = 4;
const MILLION_STACK: usize = 33;
const STACK_GAP: f64 = 0.05;

/// What one configuration measured on one bed.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Steps per wall second.
    pub steps_per_second: f64,
    /// Peak resident memory of the stepping, bytes: LAMMPS' process (on 2 processes: one of
    /// them; its deck writes nothing), bnp's before its recorded last step.
    pub peak_bytes: f64,
    /// bnp's peak with the last step's contact snapshot held and written, bytes (the kernel's
    /// record for the process).
    pub snapshot_peak_bytes: Option<f64>,
}

/// One bed's row.
#[derive(Debug, Clone)]
pub struct ScalingRow {
    /// Spheres in the bed.
    pub particles: usize,
    /// Steps timed.
    pub steps: u64,
    /// bnp on 1 thread, bnp on every core, LAMMPS on 1 and on 2 processes.
    pub timings: [Timing; 4],
    /// Mean touching particle pairs per step in bnp's run: a deeper bed is more compressed,
    /// with more contacts per sphere, so its cost per particle-step is higher for that reason
    /// alone (the cost per contact-step separates it from any cost of size).
    pub contacts: f64,
}

/// Labels of [`ScalingRow::timings`], in order.
pub const CONFIGURATIONS: [&str; 4] = [
    "bnp 1 thread",
    "bnp all cores",
    "LAMMPS 1 process",
    "LAMMPS 2 processes",
];

/// One bed of the scaling bench: a scene file, or a scene's bed stacked `copies` high
/// (written into the work folder just before it is timed: a child inherits its parent's
/// peak resident memory, so the parent holds no larger bed than the one being timed).
#[derive(Debug, Clone)]
pub enum ScalingBed {
    /// A scene as it is.
    Scene(PathBuf),
    /// The scene's packing stacked `copies` high.
    Stacked {
        /// The scene stacked.
        scene: PathBuf,
        /// Copies, one above the other.
        copies: usize,
    },
}

impl ScalingBed {
    /// The bed's scene file, writing it first if it is a stacked one.
    fn scene(&self, work: &Path) -> Result<PathBuf, String> {
        match self {
            ScalingBed::Scene(path) => Ok(path.clone()),
            ScalingBed::Stacked { scene, copies } => stacked_bed(scene, *copies, work),
        }
    }
}

/// The scaling beds, in size order; an error naming every scene the folder `scenes` lacks
/// (before anything is timed).
pub fn beds(scenes: &Path) -> Result<Vec<ScalingBed>, String> {
    let needed = ["small_bed.toml", "bnp_7601.toml", "scaling/bed_30k.toml"];
    let missing: Vec<&str> = (needed.iter().copied())
        .filter(|name| !scenes.join(name).is_file())
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "{} lacks {}: give --scenes the repository's scenes folder",
            scenes.display(),
            missing.join(", ")
        ));
    }
    let wide = scenes.join("scaling/bed_30k.toml");
    Ok(vec![
        ScalingBed::Scene(scenes.join("small_bed.toml")),
        ScalingBed::Scene(scenes.join("bnp_7601.toml")),
        ScalingBed::Scene(wide.clone()),
        ScalingBed::Stacked {
            scene: wide.clone(),
            copies: STACK,
        },
        ScalingBed::Stacked {
            scene: wide,
            copies: MILLION_STACK,
        },
    ])
}

/// The bed of `scene` stacked `copies` high: each copy above the highest particle top of
/// the one below, with fresh ids; written as a scene and packing into `work`.
fn stacked_bed(scene: &Path, copies: usize, work: &Path) -> Result<PathBuf, String> {
    let loaded = load_scene(scene, &[]).map_err(|e| e.to_string())?;
    let top = loaded
        .particles
        .iter()
        .map(|p| p.position.z + p.radius)
        .fold(0.0, f64::max);
    let mut particles: Vec<PackedParticle> = Vec::new();
    for copy in 0..copies {
        let lift = Vector::new(0.0, 0.0, copy as f64 * (top + STACK_GAP));
        for p in &loaded.particles {
            particles.push(PackedParticle {
                id: particles.len() as i64 + 1,
                position: p.position + lift,
                ..p.clone()
            });
        }
    }
    std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
    let packing = work.join(format!("stacked_{copies}.csv"));
    write_packing(&packing, &particles).map_err(|e| format!("{}: {e}", packing.display()))?;
    let mut stacked = loaded.scene.clone();
    stacked.name = format!("{}_x{copies}", loaded.scene.name);
    stacked.container.height = stacked
        .container
        .height
        .max(copies as f64 * (top + STACK_GAP) + 50.0);
    for s in stacked.species.iter_mut() {
        s.count *= copies;
    }
    stacked.packing.file = Some(PathBuf::from(format!("stacked_{copies}.csv")));
    let path = work.join(format!("stacked_{copies}.toml"));
    std::fs::write(&path, toml::to_string(&stacked).map_err(|e| e.to_string())?)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

/// Runs `command` to its end; its peak resident memory (bytes) and its standard output.
/// The peak is the kernel's record for the process and the children it waited for.
fn run_measured(command: &mut Command) -> Result<(f64, String), String> {
    let child = command
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {command:?}: {e}"))?;
    let pid = child.id() as libc::pid_t;
    // Drain the pipes on their own threads, so a chatty child never blocks on a full pipe.
    let read_all = |pipe: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut pipe) = pipe {
                let _ = pipe.read_to_string(&mut text);
            }
            text
        })
    };
    let stdout = read_all(child.stdout.map(|p| Box::new(p) as _));
    let stderr = read_all(child.stderr.map(|p| Box::new(p) as _));
    let mut status = 0;
    // SAFETY: rusage is plain data the kernel fills; pid is our own unwaited child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let (out, err) = (
        stdout.join().unwrap_or_default(),
        stderr.join().unwrap_or_default(),
    );
    if waited != pid {
        return Err(format!("waiting for {command:?} failed"));
    }
    if !(libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0) {
        return Err(format!("{command:?} failed: {err}"));
    }
    // Linux reports ru_maxrss in KiB.
    Ok((usage.ru_maxrss as f64 * 1024.0, out))
}

/// bnp's `bench dem` on the scene in a process of its own, and its mean contacts per step.
fn time_bnp(scene: &Path, steps: u64, threads: usize) -> Result<(Timing, f64), String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let (snapshot_peak_bytes, out) = run_measured(
        Command::new(exe)
            .args(["bench", "dem", "--steps", &steps.to_string()])
            .args(["--set", &format!("run.threads={threads}")])
            .arg(scene),
    )?;
    let steps_per_second = out
        .lines()
        .find_map(|l| l.strip_prefix("steps/s")?.trim().parse().ok())
        .ok_or_else(|| format!("no steps/s in bnp's output: {out}"))?;
    let contacts = out
        .lines()
        .find_map(|l| {
            l.split_once("(contacts ")?
                .1
                .strip_suffix(')')?
                .parse()
                .ok()
        })
        .ok_or_else(|| format!("no contacts in bnp's output: {out}"))?;
    let peak_bytes = out
        .lines()
        .find_map(|l| {
            let megabytes = l.strip_prefix("peak stepping")?.split_whitespace().next()?;
            megabytes.parse::<f64>().ok()
        })
        .map_or(snapshot_peak_bytes, |megabytes| megabytes * 1e6);
    Ok((
        Timing {
            steps_per_second,
            peak_bytes,
            snapshot_peak_bytes: Some(snapshot_peak_bytes),
        },
        contacts,
    ))
}

/// LAMMPS on the scene's exported deck (`steps` steps), on `ranks` processes.
fn time_lammps(deck: &Path, steps: u64, ranks: usize) -> Result<Timing, String> {
    let mut command = lammps_command(ranks);
    command
        .args(["-in", "in.bnp", "-log", "log.lammps", "-screen", "none"])
        .current_dir(deck);
    let (peak_bytes, _) = run_measured(&mut command)?;
    let seconds = loop_time(&deck.join("log.lammps"))?;
    Ok(Timing {
        steps_per_second: steps as f64 / seconds,
        peak_bytes,
        snapshot_peak_bytes: None,
    })
}

/// Every bed in every configuration, `repeats` times in turn (each configuration's fastest
/// run and its largest peak are kept: the machine is shared); `progress` hears of each run.
pub fn bench_scaling(
    beds: &[ScalingBed],
    work: &Path,
    repeats: usize,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<ScalingRow>, String> {
    let mut rows = Vec::new();
    for bed in beds {
        let scene = &bed.scene(work)?;
        let loaded = load_scene(scene, &[]).map_err(|e| format!("{}: {e}", scene.display()))?;
        let particles = loaded.particles.len();
        let steps = ((PARTICLE_STEPS / particles as f64).round() as u64).max(50);
        let deck = work.join(format!("deck_{particles}"));
        export_deck_for_steps(&loaded, steps, false, &deck)?;
        let mut timings = [Timing {
            steps_per_second: 0.0,
            peak_bytes: 0.0,
            snapshot_peak_bytes: None,
        }; 4];
        let mut contacts = 0.0;
        for _ in 0..repeats.max(1) {
            let (one_thread, touching) = time_bnp(scene, steps, 1)?;
            contacts = touching;
            let runs = [
                one_thread,
                time_bnp(scene, steps, 0)?.0,
                time_lammps(&deck, steps, 1)?,
                time_lammps(&deck, steps, 2)?,
            ];
            for ((label, best), run) in CONFIGURATIONS.iter().zip(&mut timings).zip(runs) {
                progress(&format!(
                    "{particles} spheres, {label}: {:.1} steps/s, {:.0} MB",
                    run.steps_per_second,
                    run.peak_bytes / 1e6
                ));
                best.steps_per_second = best.steps_per_second.max(run.steps_per_second);
                best.peak_bytes = best.peak_bytes.max(run.peak_bytes);
                best.snapshot_peak_bytes = (best.snapshot_peak_bytes.into_iter())
                    .chain(run.snapshot_peak_bytes)
                    .reduce(f64::max);
            }
        }
        rows.push(ScalingRow {
            particles,
            steps,
            timings,
            contacts,
        });
    }
    Ok(rows)
}

/// The table of `docs/performance.md`: steps/s, particle-steps/s, the cost per particle-step
/// and per contact-step, and peak memory per particle (bnp's also with a contact snapshot).
pub fn to_markdown(rows: &[ScalingRow]) -> String {
    let mut text = String::from(
        "| spheres | steps | contacts per sphere | configuration | steps/s | particle-steps/s | µs per particle-step | ns per contact-step | peak memory | per particle | with a contact snapshot |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for row in rows {
        for (label, t) in CONFIGURATIONS.iter().zip(&row.timings) {
            let rate = t.steps_per_second * row.particles as f64;
            let per_particle = |bytes: f64| bytes / row.particles as f64 / 1e3;
            let with_snapshot = t.snapshot_peak_bytes.map_or("none written".into(), |b| {
                format!("{:.2} kB", per_particle(b))
            });
            text.push_str(&format!(
                "| {} | {} | {:.2} | {label} | {:.1} | {:.3e} | {:.3} | {:.1} | {:.0} MB | {:.2} kB | {with_snapshot} |\n",
                row.particles,
                row.steps,
                row.contacts / row.particles as f64,
                t.steps_per_second,
                rate,
                1e6 / rate,
                1e9 / (t.steps_per_second * row.contacts),
                t.peak_bytes / 1e6,
                per_particle(t.peak_bytes),
            ));
        }
    }
    text
}

/// Log-log plot of the cost per particle-step against the bed's size, one curve per
/// configuration.
pub fn plot(rows: &[ScalingRow], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let cost =
        |row: &ScalingRow, k: usize| 1e6 / (row.timings[k].steps_per_second * row.particles as f64);
    let (n_min, n_max) = (
        rows.iter().map(|r| r.particles).min().unwrap_or(1) as f64,
        rows.iter().map(|r| r.particles).max().unwrap_or(2) as f64,
    );
    let costs: Vec<f64> = rows
        .iter()
        .flat_map(|r| (0..CONFIGURATIONS.len()).map(move |k| cost(r, k)))
        .collect();
    let (c_min, c_max) = (
        costs.iter().copied().fold(f64::INFINITY, f64::min),
        costs.iter().copied().fold(0.0, f64::max),
    );
    let root = SVGBackend::new(path, (800, 560)).into_drawing_area();
    let draw = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(draw)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("dem step cost against bed size", ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        // Labelled within each decade: a log axis in plotters labels only the decades, which
        // left the costs (all within one decade) unreadable.
        .build_cartesian_2d(
            (n_min / 1.5..n_max * 1.5)
                .log_scale()
                .with_key_points(log_labels(n_min / 1.5, n_max * 1.5, &[1.0, 2.0, 5.0])),
            (c_min / 1.3..c_max * 1.3)
                .log_scale()
                .with_key_points(log_labels(
                    c_min / 1.3,
                    c_max * 1.3,
                    &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0],
                )),
        )
        .map_err(draw)?;
    chart
        .configure_mesh()
        .x_desc("spheres")
        .y_desc("wall µs per particle-step")
        .x_label_formatter(&|n| format!("{n:.0}"))
        .y_label_formatter(&|c| format!("{c:.2}"))
        .draw()
        .map_err(draw)?;
    let colours = [BLUE, CYAN, RED, MAGENTA];
    for (k, label) in CONFIGURATIONS.iter().enumerate() {
        let points: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r.particles as f64, cost(r, k)))
            .collect();
        let colour = colours[k];
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
            .map_err(draw)?
            .label(*label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 4, colour.filled())),
            )
            .map_err(draw)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(draw)?;
    root.present().map_err(draw)?;
    Ok(())
}

/// The `steps` (multiples of a power of ten) within `low..high`: a log axis's labels.
fn log_labels(low: f64, high: f64, steps: &[f64]) -> Vec<f64> {
    let first = low.log10().floor() as i32;
    let last = high.log10().ceil() as i32;
    (first..=last)
        .flat_map(|e| steps.iter().map(move |m| m * 10f64.powi(e)))
        .filter(|v| (low..=high).contains(v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axis_labels_are_the_steps_of_each_decade_within_the_range() {
        let labels = log_labels(700.0, 180_000.0, &[1.0, 2.0, 5.0]);
        assert_eq!(labels, vec![1e3, 2e3, 5e3, 1e4, 2e4, 5e4, 1e5]);
        let costs = log_labels(0.03, 0.23, &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0]);
        let expected = [0.03, 0.05, 0.07, 0.1, 0.15, 0.2];
        assert_eq!(costs.len(), expected.len(), "{costs:?}");
        for (got, want) in costs.iter().zip(expected) {
            assert!((got - want).abs() < 1e-12, "{costs:?}");
        }
    }

    #[test]
    fn the_deepest_bed_is_the_wide_bed_four_times_over_without_overlaps() {
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let work = tempfile::tempdir().unwrap();
        let wide = load_scene(&scenes.join("scaling/bed_30k.toml"), &[]).unwrap();
        // Loading validates the packing: inside the container, no overlaps beyond tolerance.
        let stacked = load_scene(
            &stacked_bed(&scenes.join("scaling/bed_30k.toml"), STACK, work.path()).unwrap(),
            &[],
        )
        .unwrap();
        assert_eq!(stacked.particles.len(), STACK * wide.particles.len());
        let large = |l: &crate::scene::LoadedScene| {
            l.particles
                .iter()
                .filter(|p| &*p.species == "large")
                .count()
        };
        assert_eq!(large(&stacked), STACK * large(&wide));
        let top = |l: &crate::scene::LoadedScene| {
            l.particles.iter().map(|p| p.position.z).fold(0.0, f64::max)
        };
        assert!(top(&stacked) > (STACK as f64 - 1.0) * top(&wide));
    }
}
