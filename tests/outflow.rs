//! Outflow (`[sink]`, design §10): a small flat-bottomed silo discharging through its orifice.
//! Every particle is accounted for (in the scene or in `removed.csv`, never both), the series
//! counts the particles left, the rate is steady over the middle of the discharge, a resumed
//! discharge writes what an uninterrupted one does, and bad sinks are refused naming the key.

mod common;
use bnp::prepare::{settle, SettleParams};
use bnp::run::{run_scene, RunOptions};
use bnp::scene::{LoadedScene, PackedParticle, Scene};
use common::Silent;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// `count` spheres inside `boundaries`, the sink 3 d0 below z = 0, soft springs (the shipped
/// silo's law).
fn discharge_scene(count: usize, duration: f64, boundaries: &str) -> Scene {
    let text = format!(
        r#"
[run]
duration = {duration}
series_every = 0.5
snapshots = []
[contact]
kn = 2e4
gamma_n = 13.0
gamma_t = 6.5
[wall]
kn = 2e4
gamma_n = 13.0
gamma_t = 6.5
[[species]]
name = "small"
diameter = 1.0
density = 1.91
count = {count}
{boundaries}
[sink]
z = -3
"#
    );
    Scene::from_toml_str(&text, Path::new("silo.toml")).expect("scene parses")
}

/// A silo of radius `radius` on a floor with an orifice of diameter `orifice`.
fn silo(radius: f64, orifice: f64, count: usize, duration: f64) -> Scene {
    let hole = 0.5 * orifice;
    let boundaries = format!(
        r#"
[[boundary]]
name = "tube"
shape = "cylinder"
center = [0, 0, 20]
axis = [0, 0, 1]
radius = {radius}
length = 40
[[boundary]]
name = "floor"
shape = "disk"
center = [0, 0, 0]
normal = [0, 0, 1]
radius = {radius}
hole_radius = {hole}
[[boundary]]
name = "shutter"
shape = "disk"
center = [0, 0, 0]
normal = [0, 0, 1]
radius = {hole}
shutter = true
"#
    );
    discharge_scene(count, duration, &boundaries)
}

/// A conical hopper: a cone of half-angle 30 degrees from the vertical converging to an open
/// rim of diameter `orifice` at z = 0, under a tube of radius `radius`; the shutter at the rim.
fn hopper(radius: f64, orifice: f64, count: usize, duration: f64) -> Scene {
    let rim = 0.5 * orifice;
    let cone_length = (radius - rim) / 30f64.to_radians().tan();
    let boundaries = format!(
        r#"
[[boundary]]
name = "cone"
shape = "cone"
center = [0, 0, {half}]
axis = [0, 0, 1]
radius_bottom = {rim}
radius_top = {radius}
length = {cone_length}
[[boundary]]
name = "tube"
shape = "cylinder"
center = [0, 0, {tube_centre}]
axis = [0, 0, 1]
radius = {radius}
length = 40
[[boundary]]
name = "shutter"
shape = "disk"
center = [0, 0, 0]
normal = [0, 0, 1]
radius = {shutter}
shutter = true
"#,
        half = 0.5 * cone_length,
        tube_centre = cone_length + 20.0,
        shutter = rim + 0.5,
    );
    discharge_scene(count, duration, &boundaries)
}

/// The bed settled on the shut orifice.
fn settled_bed(scene: &Scene) -> Vec<PackedParticle> {
    let lattice = bnp::prepare::lattice_bed_with(scene, 1, bnp::prepare::Layout::Mixed).unwrap();
    let params = SettleParams {
        kinetic_energy_per_particle: 1e-4,
        max_time: 30.0,
    };
    settle(scene, lattice, params).unwrap().particles
}

/// Runs `loaded` into `out` (or resumes the run there).
fn run(loaded: &LoadedScene, out: &Path, resume: bool) {
    let options = RunOptions {
        out: out.to_owned(),
        overwrite: false,
        resume,
    };
    run_scene(loaded, &options, &AtomicBool::new(false), &mut Silent).unwrap();
}

/// `removed.csv`'s rows: (t, id, mass).
fn removals(run: &Path) -> Vec<(f64, i64, f64)> {
    let mut reader = csv::Reader::from_path(run.join("removed.csv")).unwrap();
    assert_eq!(
        reader.headers().unwrap().iter().collect::<Vec<_>>(),
        ["t", "id", "mass"]
    );
    reader
        .deserialize()
        .map(|r| r.expect("a (t, id, mass) row"))
        .collect()
}

/// `series.csv`'s (t, particles) column pairs.
fn particles_column(run: &Path) -> Vec<(f64, f64)> {
    let mut reader = csv::Reader::from_path(run.join("series.csv")).unwrap();
    let headers = reader.headers().unwrap().clone();
    let column = headers
        .iter()
        .position(|h| h == "particles")
        .expect("a particles column");
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            (r[0].parse().unwrap(), r[column].parse().unwrap())
        })
        .collect()
}

/// Runs `scene` for `duration` t0 on its settled bed and checks that every particle is
/// accounted for (in the last snapshot or in `removed.csv`, never both; the series counts
/// those left), that more than `min_removed` left while at least a quarter stayed, and that
/// the mass flow is steady over the middle of the discharge (a silo's or hopper's rate does
/// not depend on its fill height): its mean over the second and the last third of the run
/// agree within 10%.
fn discharges_steadily(mut scene: Scene, duration: f64, min_removed: usize) {
    scene.run.snapshots = vec![duration];
    let bed = settled_bed(&scene);
    let count = bed.len();
    let loaded = LoadedScene::from_parts(scene, bed.clone()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("discharge");
    run(&loaded, &out, false);

    let removed = removals(&out);
    let left: BTreeSet<i64> =
        bnp::scene::read_packing(&out.join(format!("snapshots/particles_{duration:.3}.csv")))
            .unwrap()
            .iter()
            .map(|p| p.id)
            .collect();
    let gone: BTreeSet<i64> = removed.iter().map(|r| r.1).collect();
    assert_eq!(gone.len(), removed.len(), "each particle leaves once");
    assert!(
        left.is_disjoint(&gone),
        "a removed particle is not in the scene"
    );
    let all: BTreeSet<i64> = bed.iter().map(|p| p.id).collect();
    assert_eq!(
        &left | &gone,
        all,
        "every particle is in the scene or in removed.csv"
    );
    assert!(removed
        .iter()
        .all(|r| r.2 > 0.0 && r.0 > 0.0 && r.0 <= duration));
    assert!(
        removed.windows(2).all(|w| w[0].0 <= w[1].0),
        "rows in the order the particles left"
    );

    // The series counts the particles left at each row.
    for (t, particles) in particles_column(&out) {
        let before = removed.iter().filter(|r| r.0 <= t + 1e-9).count();
        assert_eq!(particles as usize, count - before, "t = {t}");
    }

    let mass_between = |a: f64, b: f64| -> f64 {
        removed
            .iter()
            .filter(|r| r.0 > a && r.0 <= b)
            .map(|r| r.2)
            .sum()
    };
    let third = duration / 3.0;
    let (first, second) = (
        mass_between(third, 2.0 * third) / third,
        mass_between(2.0 * third, duration) / third,
    );
    println!(
        "{} of {count} removed; mass flow {first:.2} and {second:.2} m0/t0 over the second and last thirds",
        removed.len()
    );
    assert!(
        removed.len() > min_removed && 4 * left.len() > count,
        "{} removed",
        removed.len()
    );
    assert!(
        (first - second).abs() < 0.1 * 0.5 * (first + second),
        "steady discharge: {first} against {second}"
    );
    // `bnp metrics` gives that flow (its own window: 10% to 90% of the discharge, or half
    // the bed), and no time to empty: grains are left.
    let metrics = bnp::post::metrics::metrics_of_run(
        &bnp::output::RunDirectory::open(&out),
        bnp::post::metrics::DEFAULT_RISE_FRACTION,
    )
    .unwrap();
    let rate = metrics.discharge_rate.expect("a steady discharge");
    let thirds = 0.5 * (first + second);
    println!("discharge_rate {rate:.3} m0/t0 against {thirds:.3} over the last two thirds");
    assert!((rate / thirds - 1.0).abs() < 0.1, "{rate} against {thirds}");
    assert_eq!(metrics.time_to_empty, None);
}

#[test]
fn a_silo_discharges_steadily_and_accounts_for_every_particle() {
    // 1200 spheres in a silo of diameter 10 with an orifice of 5: about 16 leave per t0, so
    // 40 t0 take half of them while the bed is still several orifices deep.
    discharges_steadily(silo(5.0, 5.0, 1200, 40.0), 40.0, 400);
}

#[test]
fn a_conical_hopper_discharges_steadily_and_accounts_for_every_particle() {
    // The same tube over a 30-degree cone converging to an orifice of 4: its bed fills the
    // cone and rests on its wall, and flows out of the rim.
    discharges_steadily(hopper(5.0, 4.0, 1200, 36.0), 36.0, 300);
}

#[test]
fn a_resumed_discharge_writes_what_an_uninterrupted_one_does() {
    let mut scene = silo(4.0, 4.0, 300, 12.0);
    scene.run.checkpoint_every = Some(2.0);
    scene.run.frames_every = Some(bnp::scene::Interval::Time(0.5));
    let bed = settled_bed(&scene);
    let whole = LoadedScene::from_parts(scene.clone(), bed.clone()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    run(&whole, &dir.path().join("whole"), false);

    // The same run stopped at 7 t0 (after particles left), then extended to 12 t0.
    let mut first = scene.clone();
    first.run.duration = 7.0;
    let parts = dir.path().join("parts");
    run(
        &LoadedScene::from_parts(first, bed.clone()).unwrap(),
        &parts,
        false,
    );
    assert!(
        !removals(&parts).is_empty(),
        "particles left before the stop"
    );
    run(&LoadedScene::from_parts(scene, bed).unwrap(), &parts, true);

    // The frame file too: its meta is the run's particles at t = 0, not the resumed state's.
    let frame_files = ["frames.bin", "frames.index", "frames.json"];
    for file in ["series.csv", "removed.csv"].into_iter().chain(frame_files) {
        let (a, b) = (
            std::fs::read(dir.path().join("whole").join(file)).unwrap(),
            std::fs::read(parts.join(file)).unwrap(),
        );
        assert!(a == b, "{file} differs after the resume");
    }
}

/// A sink removes particles mid-run, so the threads' domains are cut anew over a shrinking
/// set: the discharge is still the same, byte for byte, on any thread count.
#[test]
fn a_discharge_is_the_same_on_one_two_and_three_threads() {
    let _one_at_a_time = common::multi_threaded();
    let mut scene = silo(4.0, 4.0, 600, 7.0);
    scene.run.snapshots = vec![7.0];
    let bed = settled_bed(&scene);
    let dir = tempfile::tempdir().unwrap();
    let files = |threads: usize| -> Vec<Vec<u8>> {
        let mut scene = scene.clone();
        scene.run.threads = threads;
        let out = dir.path().join(format!("threads{threads}"));
        run(
            &LoadedScene::from_parts(scene, bed.clone()).unwrap(),
            &out,
            false,
        );
        ["series.csv", "removed.csv", "snapshots/particles_7.000.csv"]
            .iter()
            .map(|f| std::fs::read(out.join(f)).unwrap())
            .collect()
    };
    let one = files(1);
    let removed = one[1].iter().filter(|&&b| b == b'\n').count() - 1;
    assert!(removed >= 10, "particles left during the run: {removed}");
    for threads in [2, 3] {
        assert!(
            files(threads) == one,
            "the discharge on {threads} threads differs from one thread's"
        );
    }
}

/// A silo whose orifice lets every grain out: the run ends when the last one leaves, and no
/// row of `series.csv` holds NaN (a quantity of no particle is an empty cell).
#[test]
fn a_sink_that_empties_the_scene_ends_the_run_without_nan() {
    let mut scene = silo(4.0, 7.0, 40, 60.0);
    scene.run.series_every = 0.05;
    let bed = settled_bed(&scene);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("emptied");
    let summary = run_scene(
        &LoadedScene::from_parts(scene, bed.clone()).unwrap(),
        &RunOptions {
            out: out.clone(),
            overwrite: false,
            resume: false,
        },
        &AtomicBool::new(false),
        &mut Silent,
    )
    .unwrap();
    assert!(
        summary.time < 59.0 && !summary.stopped_early,
        "the run ended when the scene emptied, at t = {}",
        summary.time
    );
    assert_eq!(removals(&out).len(), bed.len(), "every particle left once");
    let series = std::fs::read_to_string(out.join("series.csv")).unwrap();
    assert!(!series.to_lowercase().contains("nan"), "{series}");
    let counts = particles_column(&out);
    assert_eq!(counts[0].1, bed.len() as f64);
    assert!(
        counts.last().unwrap().1 < 5.0,
        "the last rows have (almost) no particle: {counts:?}"
    );
    // Its metrics are the discharge's: emptied when the last grain left; no rise (one
    // species), each absence with its reason.
    let metrics = bnp::post::metrics::metrics_of_run(
        &bnp::output::RunDirectory::open(&out),
        bnp::post::metrics::DEFAULT_RISE_FRACTION,
    )
    .unwrap();
    assert_eq!(
        metrics.time_to_empty,
        removals(&out).last().map(|r| r.0),
        "{metrics:?}"
    );
    assert_eq!(metrics.rise_rate, None);
    assert!(
        metrics.notes.iter().any(|n| n.contains("one species")),
        "{:?}",
        metrics.notes
    );
}

#[test]
fn bad_sinks_are_refused_naming_the_key_and_the_fix() {
    let refused = |text: &str| -> String {
        let mut scene = silo(4.0, 4.0, 10, 1.0);
        let sink: bnp::scene::SinkParams = toml::from_str(text).unwrap();
        scene.sink = Some(sink);
        scene.validate().unwrap_err().to_string()
    };
    assert!(refused("").contains("sink") && refused("").contains("give z"));
    let half_box = refused("min = [0, 0, 0]");
    assert!(half_box.contains("sink.max"), "{half_box}");
    let inverted = refused("min = [1, 0, 0]\nmax = [0, 1, 1]");
    assert!(
        inverted.contains("sink.min") && inverted.contains("min < max"),
        "{inverted}"
    );
    let unknown = toml::from_str::<bnp::scene::SinkParams>("height = 3").unwrap_err();
    assert!(unknown.to_string().contains("height"), "{unknown}");

    let mut impulse = silo(4.0, 4.0, 10, 1.0);
    impulse.boundary.clear();
    impulse.run.mode = bnp::scene::Mode::Impulse;
    let e = impulse.validate().unwrap_err().to_string();
    assert!(e.contains("sink") && e.contains("dem"), "{e}");

    // A packed particle already below the sink would leave at once.
    let scene = silo(4.0, 4.0, 1, 1.0);
    let below = common::particle(
        1,
        "small",
        0.5,
        rapier3d_f64::math::Vector::new(0.0, 0.0, -5.0),
        rapier3d_f64::math::Vector::ZERO,
    );
    let e = LoadedScene::from_parts(scene, vec![below])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("starts in the sink") && e.contains("sink.z"),
        "{e}"
    );

    // A hole as wide as its disk is no floor.
    let mut wide = silo(4.0, 4.0, 10, 1.0);
    wide.boundary[1].hole_radius = Some(4.0);
    let e = wide.validate().unwrap_err().to_string();
    assert!(e.contains("boundary.floor.hole_radius"), "{e}");
}

/// Issue 29 item 10: a discharge was refused `run.frames_every` (and the live view). Each frame
/// now holds the particles still in the scene: every one of the run's but those `removed.csv`
/// lists by the frame's time, each found by its index into the meta; the last frame is the
/// last snapshot, and `bnp render` draws the frames.
#[test]
fn a_discharge_is_framed_with_the_particles_still_in_the_scene() {
    let mut scene = silo(4.0, 4.0, 300, 8.0);
    scene.run.frames_every = Some(bnp::scene::Interval::Time(0.5));
    scene.run.snapshots = vec![8.0];
    let loaded = LoadedScene::from_parts(scene.clone(), settled_bed(&scene)).unwrap();
    let (_dir, out) = common::run_in_tempdir(&loaded);
    let removed = removals(&out);
    assert!(removed.len() >= 20, "{} left", removed.len());

    let mut frames = bnp::output::FrameFile::open(&out).unwrap();
    let meta_ids = frames.meta.ids.clone();
    let run_ids: Vec<i64> = loaded.particles.iter().map(|p| p.id).collect();
    assert_eq!(
        meta_ids, run_ids,
        "the meta names the run's particles at t = 0"
    );
    assert_eq!(frames.len(), 17, "t = 0 and every 0.5 t0 to 8");
    let mut shrank = false;
    for k in 0..frames.len() {
        let frame = frames.frame(k).unwrap();
        let gone: BTreeSet<i64> = (removed.iter())
            .filter(|r| r.0 <= frame.t)
            .map(|r| r.1)
            .collect();
        let expected: Vec<i64> = (run_ids.iter())
            .filter(|id| !gone.contains(id))
            .copied()
            .collect();
        let shown: Vec<i64> = (0..frame.positions.len())
            .map(|l| meta_ids[frame.meta_index(l)])
            .collect();
        assert_eq!(shown, expected, "frame {k} at t = {}", frame.t);
        assert_eq!(frame.indices.is_some(), !gone.is_empty(), "frame {k}");
        shrank |= !gone.is_empty();
    }
    assert!(shrank, "the frames follow the discharge");

    // The last frame is the end's snapshot, particle for particle (f32 positions).
    let last = frames.frame(frames.len() - 1).unwrap();
    let snapshot = out.join("snapshots/particles_8.000.csv");
    let mut reader = csv::Reader::from_path(&snapshot).unwrap();
    let headers = reader.headers().unwrap().clone();
    let column = |name: &str| headers.iter().position(|h| h == name).unwrap();
    let (id, x, z) = (column("id"), column("x"), column("z"));
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), last.positions.len());
    for (l, row) in rows.iter().enumerate() {
        assert_eq!(
            row[id].parse::<i64>().unwrap(),
            meta_ids[last.meta_index(l)]
        );
        for (axis, c) in [(0, x), (2, z)] {
            let value: f64 = row[c].parse().unwrap();
            assert!((value - last.positions[l][axis] as f64).abs() < 1e-5 * value.abs().max(1.0));
        }
    }

    // The views frame the fall to the sink.
    assert!(
        frames.meta.view_bottom <= -3.0,
        "{}",
        frames.meta.view_bottom
    );
    let pictures = out.join("pictures");
    let rendered = std::process::Command::new(env!("CARGO_BIN_EXE_bnp"))
        .args(["render", "--every", "16", "--view", "side", "--out"])
        .arg(&pictures)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        rendered.status.success(),
        "{}",
        String::from_utf8_lossy(&rendered.stderr)
    );
    assert!(pictures.join("frame_00016.png").exists());
}
