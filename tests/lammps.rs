//! bnp against LAMMPS (the field's reference DEM code, `lmp` from Debian's package, which
//! `.ci/run` installs): exported decks run there and give the same collisions and bed.

use assert_cmd::Command;

mod common;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

/// LAMMPS' `lmp`, found on PATH as the benchmarks start it.
fn lmp() -> PathBuf {
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join("lmp"))
            .find(|p| p.is_file())
    });
    found.expect("LAMMPS is needed on PATH: apt-get install -y --no-install-recommends lammps (bash .ci/run does it)")
}

fn bnp() -> Command {
    Command::cargo_bin("bnp").unwrap()
}

/// Runs `scene` in bnp and, exported, in LAMMPS; returns both series as rows of named columns.
fn run_both(dir: &Path, scene: &Path, overrides: &[&str]) -> (Vec<Row>, Vec<Row>) {
    run_in_both(dir, scene, overrides);
    (
        read_series(&dir.join("bnp/series.csv")),
        read_series(&dir.join("lammps/series.csv")),
    )
}

/// Runs `scene` in bnp (into `dir/bnp`) and, exported, in LAMMPS (in `dir/lammps`).
fn run_in_both(dir: &Path, scene: &Path, overrides: &[&str]) {
    let sets: Vec<String> = overrides
        .iter()
        .flat_map(|o| ["--set".to_string(), o.to_string()])
        .collect();
    bnp()
        .args(["run", "--quiet", "--out"])
        .arg(dir.join("bnp"))
        .arg(scene)
        .args(&sets)
        .assert()
        .success();
    bnp()
        .args(["export", "lammps", "--out"])
        .arg(dir.join("lammps"))
        .arg(scene)
        .args(&sets)
        .assert()
        .success();
    let status = std::process::Command::new(lmp())
        .args(["-in", "in.bnp", "-log", "none", "-screen", "none"])
        .current_dir(dir.join("lammps"))
        .status()
        .unwrap();
    assert!(status.success(), "lmp failed on the exported deck");
}

type Row = std::collections::HashMap<String, f64>;

fn read_series(path: &Path) -> Vec<Row> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let headers: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    reader
        .records()
        .map(|r| {
            headers
                .iter()
                .cloned()
                .zip(r.unwrap().iter().map(|v| v.parse().unwrap_or(f64::NAN)))
                .collect()
        })
        .collect()
}

/// Duration of the one contact in a series, from the zero crossings of `overlap(row)`.
fn contact_time(rows: &[Row], overlap: impl Fn(&Row) -> f64) -> f64 {
    let (mut start, mut end) = (None, None);
    for pair in rows.windows(2) {
        let (d0, d1) = (overlap(&pair[0]), overlap(&pair[1]));
        let crossing = pair[0]["t"] + (pair[1]["t"] - pair[0]["t"]) * (-d0) / (d1 - d0);
        if d0 <= 0.0 && d1 > 0.0 {
            start = Some(crossing);
        }
        if d0 > 0.0 && d1 <= 0.0 {
            end = Some(crossing);
        }
    }
    end.expect("contact ended") - start.expect("contact started")
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const PAIR_SPECIES: &str = "[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n[[species]]\nname = \"large\"\ndiameter = 3.16\ndensity = 13.54\ncount = 1\n";

#[test]
fn large_small_collision_matches_lammps() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "pair.csv", "id,species,x,y,z,radius,vx,vy,vz\n1,large,0,0,5.0,1.58,0,0,0\n2,small,0,0,7.1,0.5,0,0,-1.0\n");
    let scene = write(
        dir.path(),
        "pair.toml",
        &format!("name = \"pair\"\n[run]\ndt = 3.5e-5\nduration = 0.2\nseries_every = 3.5e-5\nsnapshots = []\n[gravity]\ng = 0.0\n{PAIR_SPECIES}[packing]\nfile = \"pair.csv\"\n"),
    );
    let (ours, theirs) = run_both(dir.path(), &scene, &[]);
    assert_eq!(ours.len(), theirs.len());
    let overlap = |r: &Row| 2.08 - (r["small_com_z"] - r["large_z"]);
    let (tc_ours, tc_theirs) = (contact_time(&ours, overlap), contact_time(&theirs, overlap));
    let restitution = |rows: &[Row]| {
        let last = rows.last().unwrap();
        last["small_com_vz"] - last["large_vz"]
    };
    let (e_ours, e_theirs) = (restitution(&ours), restitution(&theirs));
    println!("large-small: t_c bnp {tc_ours:.10e} LAMMPS {tc_theirs:.10e} ({:.1e} apart); e_n bnp {e_ours:.10} LAMMPS {e_theirs:.10} ({:.1e} apart)", (tc_ours / tc_theirs - 1.0).abs(), (e_ours / e_theirs - 1.0).abs());
    // The same to 1e-9 relative (README: "the same to 10 digits"; measured 5.5e-13 and 3e-16).
    assert!((tc_ours - tc_theirs).abs() < 1e-9 * tc_theirs);
    assert!((e_ours - e_theirs).abs() < 1e-9 * e_theirs);
    assert!((e_ours - 0.8691).abs() < 0.005, "Eq. 9 large-small e_n");
}

#[test]
fn sphere_thrown_at_the_base_matches_lammps() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "drop.csv",
        "id,species,x,y,z,radius,vx,vy,vz\n1,small,0,0,0.52,0.5,0,0,-1.0\n",
    );
    let scene = write(
        dir.path(),
        "drop.toml",
        "name = \"drop\"\n[run]\ndt = 3.5e-5\nduration = 0.05\nseries_every = 3.5e-5\nsnapshots = []\n[gravity]\ng = 0.0\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n[packing]\nfile = \"drop.csv\"\n",
    );
    let (ours, theirs) = run_both(dir.path(), &scene, &[]);
    let overlap = |r: &Row| 0.5 - r["small_com_z"];
    let (tc_ours, tc_theirs) = (contact_time(&ours, overlap), contact_time(&theirs, overlap));
    let (e_ours, e_theirs) = (
        ours.last().unwrap()["small_com_vz"],
        theirs.last().unwrap()["small_com_vz"],
    );
    println!("small-base: t_c bnp {tc_ours:.10e} LAMMPS {tc_theirs:.10e} ({:.1e} apart); e_n bnp {e_ours:.10} LAMMPS {e_theirs:.10} ({:.1e} apart)", (tc_ours / tc_theirs - 1.0).abs(), (e_ours / e_theirs - 1.0).abs());
    // The same to 1e-9 relative (README: "the same to 10 digits").
    assert!((tc_ours - tc_theirs).abs() < 1e-9 * tc_theirs);
    assert!((e_ours - e_theirs).abs() < 1e-9 * e_theirs);
}

#[test]
fn shaken_bed_series_agree_with_lammps_early_on() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml");
    // 0.1 cycle: the base's first kick and the bed's take-off, 4700 steps.
    let (ours, theirs) = run_both(
        dir.path(),
        &scene,
        &[
            "run.cycles=0.1",
            "run.snapshots=[]",
            "run.series_every=0.005",
        ],
    );
    assert_eq!(ours.len(), theirs.len());
    let mut worst = std::collections::HashMap::new();
    for (a, b) in ours.iter().zip(&theirs) {
        for column in [
            "large_z",
            "small_com_z",
            "small_com_vz",
            "kinetic_energy",
            "coordination",
        ] {
            let scale = match column {
                "kinetic_energy" => b[column].abs().max(1.0),
                _ => 1.0,
            };
            let e = worst.entry(column).or_insert(0.0f64);
            *e = e.max((a[column] - b[column]).abs() / scale);
        }
    }
    println!("largest bnp-LAMMPS differences over 0.1 cycle: {worst:?}");
    // Same law, same start (LAMMPS in the container frame): measured here (printed above),
    // positions agree to 1.5e-3 d0, kinetic energy to 2.8e-4 of itself, coordination to 0.016.
    assert!(
        worst["large_z"] < 5e-3 && worst["small_com_z"] < 5e-3,
        "{worst:?}"
    );
    assert!(worst["small_com_vz"] < 5e-3, "{worst:?}");
    let ke = ours.iter().map(|r| r["kinetic_energy"]).fold(0.0, f64::max);
    assert!(worst["kinetic_energy"] * 1.0 < 1e-3 * ke, "{worst:?}");
    assert!(worst["coordination"] < 0.03, "{worst:?}");

    // bnp compare reports the same differences from the two run directories.
    bnp()
        .args(["import", "lammps"])
        .arg(dir.path().join("lammps"))
        .arg("--out")
        .arg(dir.path().join("imported"))
        .assert()
        .success();
    let report = bnp()
        .arg("compare")
        .arg(dir.path().join("bnp"))
        .arg(dir.path().join("imported"))
        .assert()
        .success();
    let text = String::from_utf8_lossy(&report.get_output().stdout).to_string();
    let row = text
        .lines()
        .find(|l| l.starts_with("| imported | large_z |"))
        .unwrap_or_else(|| panic!("no large_z row in\n{text}"));
    let largest: f64 = row.split('|').nth(4).unwrap().trim().parse().unwrap();
    // compare aligns on time (bnp's rows sit on the step nearest k * interval, LAMMPS prints
    // every round(interval / dt) steps), so its difference is positive and at most the row-wise one.
    assert!(
        largest > 0.0 && largest <= worst["large_z"] * (1.0 + 1e-9),
        "compare says {largest}, row by row {}",
        worst["large_z"]
    );
    assert!(text.contains("Rise cycle"));
}

#[test]
fn every_committed_scene_exports_a_deck_lammps_accepts() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let dir = tempfile::tempdir().unwrap();
    let mut count = 0;
    let paper_s_and_beyond = (std::fs::read_dir(&scenes).unwrap())
        .chain(std::fs::read_dir(scenes.join("boundaries")).unwrap());
    for entry in paper_s_and_beyond {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let out = dir.path().join(path.file_stem().unwrap());
        let export = bnp()
            .args(["export", "lammps", "--out"])
            .arg(&out)
            .arg(&path)
            .output()
            .unwrap();
        // Scenes LAMMPS cannot express are refused, naming what.
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let refused = [
            ("_air", "air (slip-velocity) damping"),
            ("_still_wall", "a still wall around a vibrating base"),
            ("mesh_", "a triangle mesh"),
        ];
        if let Some((_, why)) = refused.iter().find(|(part, _)| stem.contains(part)) {
            assert!(!export.status.success(), "{stem} must be refused");
            assert!(
                String::from_utf8_lossy(&export.stderr).contains(why),
                "{stem}"
            );
            continue;
        }
        assert!(
            export.status.success(),
            "{}: {}",
            path.display(),
            String::from_utf8_lossy(&export.stderr)
        );
        // Accepted and run: its first five steps, to the end of LAMMPS' loop.
        let output = std::process::Command::new(lmp())
            .args(["-in", "in.bnp", "-var", "steps", "5", "-log", "none"])
            .current_dir(&out)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            output.status.success()
                && !stdout.contains("ERROR")
                && stdout.contains("Loop time of")
                && stdout.contains("5 steps"),
            "{}: {stdout}",
            path.display()
        );
        count += 1;
    }
    assert!(count >= 18, "{count} decks");
}

#[test]
fn a_silo_discharges_in_lammps_as_in_bnp() {
    // The region export's check on physics: a silo of diameter 10, 1200 spheres, its floor's
    // orifice of 5 d0 a flat cone region in LAMMPS; the particles gone after 20 t0 agree.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root.join("scenes/boundaries/silo.toml"))
        .unwrap()
        .replace("../packings/silo.csv", "silo.csv");
    let scene = write(dir.path(), "silo.toml", &text);
    let small: Vec<String> = [
        "species.small.count=1200",
        "boundary.tube.radius=5",
        "boundary.floor.radius=5",
        "boundary.floor.hole_radius=2.5",
        "boundary.shutter.radius=2.5",
        "run.duration=20",
        "run.snapshots=[]",
    ]
    .iter()
    .flat_map(|o| ["--set".to_string(), o.to_string()])
    .collect();
    bnp()
        .args([
            "prepare",
            "--quiet",
            "--max-time",
            "30",
            "--kinetic-energy",
            "1e-4",
        ])
        .args(["--allow-unrelaxed", "--out"])
        .arg(dir.path().join("silo.csv"))
        .arg(&scene)
        .args(&small)
        .assert()
        .success();
    bnp()
        .args(["run", "--quiet", "--out"])
        .arg(dir.path().join("bnp"))
        .arg(&scene)
        .args(&small)
        .assert()
        .success();
    bnp()
        .args(["export", "lammps", "--out"])
        .arg(dir.path().join("lammps"))
        .arg(&scene)
        .args(&small)
        .assert()
        .success();
    let output = std::process::Command::new(lmp())
        .args(["-in", "in.bnp", "-log", "none"])
        .current_dir(dir.path().join("lammps"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    let lammps_left: f64 = (stdout.lines())
        .find_map(|l| {
            l.strip_prefix("Loop time of ")?
                .split(" with ")
                .nth(1)?
                .split(' ')
                .next()?
                .parse()
                .ok()
        })
        .expect("LAMMPS reports the atoms left");
    let bnp_left = read_series(&dir.path().join("bnp/series.csv"))
        .last()
        .unwrap()["particles"];
    let (bnp_out, lammps_out) = (1200.0 - bnp_left, 1200.0 - lammps_left);
    println!("after 20 t0: {bnp_out} particles left the silo in bnp, {lammps_out} in LAMMPS");
    assert!(bnp_out > 150.0, "the silo flows: {bnp_out}");
    // Grains leave one at a time: two counts of a flow agree to about the square root of
    // their sum (14 here), so three of those is the test; a clogged orifice or a wall where
    // the hole is would be off by far more.
    assert!(
        (bnp_out - lammps_out).abs() < 3.0 * (bnp_out + lammps_out).sqrt(),
        "bnp {bnp_out} against LAMMPS {lammps_out}"
    );
}

#[test]
fn features_lammps_cannot_express_are_refused_or_noted() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bnp_6001.toml");
    let dir = tempfile::tempdir().unwrap();
    bnp()
        .args([
            "export",
            "lammps",
            "--set",
            "contact.clip_attractive=true",
            "--out",
        ])
        .arg(dir.path().join("a"))
        .arg(&scene)
        .assert()
        .failure()
        .stderr(predicate::str::contains("contact.clip_attractive"));
    bnp()
        .args(["export", "lammps", "--set", "contact.model=hertz", "--out"])
        .arg(dir.path().join("b"))
        .arg(&scene)
        .assert()
        .success()
        .stderr(predicate::str::contains("Hertzian stiffness converted"));
    let deck = std::fs::read_to_string(dir.path().join("b/in.bnp")).unwrap();
    assert!(
        deck.contains("# NOTE: Hertzian stiffness converted")
            && deck.contains("gran/hertz/history")
    );
}

#[test]
fn a_still_wall_around_a_shaken_base_throws_the_bed_in_lammps_as_in_bnp() {
    // The half-depth bed with only its base shaken (Gamma = 3.39, f = 0.107, A = 7.5 d0): the
    // base drives into a column that the still wall's friction holds (a Janssen jam), the
    // soft contacts store the imposed squeeze and throw the bed up (docs/scenes.md, "Still
    // wall"). LAMMPS, its walls moving regions, does the same: over the first 0.2 cycles both
    // series agree within 2%.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let packing = root.join("scenes/packings/cylinder_3801.csv");
    let dir = tempfile::tempdir().unwrap();
    let scene = write(
        dir.path(),
        "still.toml",
        &format!(
            "name = \"still\"\n[run]\ncycles = 0.2\nseries_every = 0.05\nsnapshots = []\non_guard = \"warn\"\ndt = 2e-4\n\
             [[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 3800\n\
             [[species]]\nname = \"large\"\ndiameter = 3.16\ndensity = 13.54\ncount = 1\n\
             [[boundary]]\nname = \"base\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n\
             [boundary.motion]\nkind = \"sine\"\naxis = [0, 0, 1]\nfrequency = 0.107\ngamma = 3.39\n\
             [[boundary]]\nname = \"wall\"\nshape = \"cylinder\"\ncenter = [0, 0, 146.25]\naxis = [0, 0, 1]\nradius = 6.125\nlength = 307.5\n\
             [packing]\nfile = \"{}\"\n",
            packing.display()
        ),
    );
    let (ours, theirs) = run_both(dir.path(), &scene, &[]);
    assert_eq!(ours.len(), theirs.len());
    for (a, b) in ours.iter().zip(&theirs).skip(1) {
        for column in ["small_com_z", "kinetic_energy"] {
            let (x, y) = (a[column], b[column]);
            println!("t {:.3}: {column} bnp {x:.4} LAMMPS {y:.4}", a["t"]);
            assert!(
                (x - y).abs() < 0.02 * y.abs(),
                "t {}: {column} {x} against {y}",
                a["t"]
            );
        }
    }
    // The bed is thrown: faster than the base ever moves (A omega = 5 d0/t0).
    let last = ours.last().unwrap();
    assert!(
        last["kinetic_energy"] > 0.5 * 3800.0 * 25.0,
        "{}",
        last["kinetic_energy"]
    );
}

/// What the two codes' agreement rows are made of.
type Agreement = (
    bnp::scene::LoadedScene,
    Vec<bnp::lammps::vs_lammps::AgreementRow>,
);

/// bnp and LAMMPS from the small bed's state, `steps` steps each, bnp under LAMMPS' rule for
/// a contact sliding with no history (`zero_history_rule`) or its own.
fn agreement(overrides: &[&str], steps: &[u64], zero_history_rule: bool) -> Agreement {
    agreement_of("scenes/small_bed.toml", overrides, steps, zero_history_rule)
}

/// The same from `scene`'s state.
fn agreement_of(
    scene: &str,
    overrides: &[&str],
    steps: &[u64],
    zero_history_rule: bool,
) -> Agreement {
    lmp();
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let loaded = bnp::scene::load_scene(Path::new(scene), &overrides).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rows =
        bnp::lammps::vs_lammps::agreement(&loaded, steps, zero_history_rule, dir.path()).unwrap();
    (loaded, rows)
}

/// Issue 30's target on a still bed: from the same state the two codes agree to round-off,
/// every particle after 1 and 10 steps and every pair contact's forces after 1 step. (Broken
/// on purpose, by giving the exported deck's pair style kn * (1 + 1e-9), the 1-step forces
/// part by 1e-9 and the test fails.)
#[test]
fn a_still_bed_agrees_with_lammps_contact_by_contact() {
    let (_, rows) = agreement(&["vibration.gamma=0"], &[1, 10], true);
    let (one, ten) = (&rows[0], &rows[1]);
    assert!(one.position() < 1e-12, "{}", one.diff.text());
    assert!(ten.position() < 1e-9, "{}", ten.diff.text());
    assert!(one.force() < 1e-9, "{}", one.diff.text());
    // Each particle's applied force and torque (the deck dumps fx..tqz): an ulp of a wall
    // distance times kn, 2e-10 m0 g, at most.
    let largest = |q: &str| {
        (one.diff.particles.iter())
            .find(|c| c.quantity.starts_with(q))
            .unwrap()
            .spread
            .max
    };
    assert!(largest("force") < 1e-9, "{}", one.diff.text());
    assert!(largest("torque") < 1e-11, "{}", one.diff.text());
    let d = &one.diff;
    assert!(d.contacts_matched > 2000, "{}", d.text());
    assert!(d.contacts_only.iter().all(Vec::is_empty), "{}", d.text());
    assert_eq!(d.particles_matched, 1501);
}

/// The one difference a shaken bed keeps, proved by its size: the deck runs in the
/// container's frame (LAMMPS' wiggle cannot start a sine at bnp's phase), where velocity
/// Verlet's drift misses the base's own third-order motion, so every particle sits
/// z(t+dt) - z(t) - V dt - a dt^2 / 2 (about A omega^3 dt^3 / 6) further from the base each
/// step: the same in every particle and growing linearly, which a free particle integrated both
/// ways gives exactly.
#[test]
fn a_shaken_bed_differs_from_its_deck_by_the_frame_drift_alone() {
    let steps = [1, 2, 10];
    let (loaded, rows) = agreement(&[], &steps, true);
    let dt = loaded.dt();
    let g = loaded.scene.gravity.g;
    let frame = |t: f64| {
        let [z, vz, _] = loaded.scene.container_frame(t);
        (z, vz)
    };
    let base_acceleration = |t: f64| {
        let v = loaded.scene.vibration.as_ref().unwrap();
        let omega = 2.0 * std::f64::consts::PI * v.frequency;
        -v.amplitude * omega * omega * (omega * t).sin()
    };
    // A free particle, velocity Verlet in the lab and in the container frame.
    let (mut lab, mut lab_v) = (10.0, 0.0);
    let (z0, v0) = frame(0.0);
    let (mut own, mut own_v) = (10.0 - z0, -v0);
    let mut expected = Vec::new();
    for n in 1..=10u64 {
        let (t0, t1) = ((n - 1) as f64 * dt, n as f64 * dt);
        let (a0, a1) = (-g, -g);
        lab += lab_v * dt + 0.5 * a0 * dt * dt;
        lab_v += 0.5 * (a0 + a1) * dt;
        let (c0, c1) = (-g - base_acceleration(t0), -g - base_acceleration(t1));
        own += own_v * dt + 0.5 * c0 * dt * dt;
        own_v += 0.5 * (c0 + c1) * dt;
        expected.push((own + frame(t1).0 - lab).abs());
    }
    for (row, &n) in rows.iter().zip(&steps) {
        let drift = expected[n as usize - 1];
        let median = row.diff.particles[0].spread.median;
        assert!(drift > 1e-12, "the drift is measurable: {drift}");
        assert!(
            (median / drift - 1.0).abs() < 0.01,
            "{n} steps: median {median:e} against the frame drift {drift:e}"
        );
        assert!(
            (row.position() / drift - 1.0).abs() < 0.05,
            "{n} steps: {}",
            row.diff.text()
        );
    }
    assert!(rows[2].position() < 1e-9);
}

/// The other class, shown by its size: at t = 0 a grain sliding past the wall (the base starts
/// at A omega) with no history gets mu |F_n| from bnp and nothing from LAMMPS' setup, for the
/// first half kick: 1e-6 d0 apart after one step under bnp's own rule, round-off under LAMMPS'.
#[test]
fn the_t0_rule_for_a_sliding_contact_with_no_history_is_the_setup_difference() {
    let (_, own) = agreement(&["vibration.gamma=0"], &[1], false);
    let (_, lammps) = agreement(&["vibration.gamma=0"], &[1], true);
    assert!(lammps[0].position() < 1e-12);
    let (_, shaken_own) = agreement(&[], &[1], false);
    assert!(
        shaken_own[0].position() > 1e-8,
        "bnp's rule differs where grains slide at t = 0: {}",
        shaken_own[0].diff.text()
    );
    // In a still bed nothing slides at t = 0: the rules agree.
    assert!(own[0].position() < 1e-12, "{}", own[0].diff.text());
}

/// `bnp diff --json A B --at T` (and `--plot`), parsed.
fn diff_json(a: &Path, b: &Path, at: f64, plot: Option<&Path>) -> serde_json::Value {
    let mut command = bnp();
    command
        .args(["diff", "--json", "--at", &at.to_string()])
        .arg(a)
        .arg(b);
    if let Some(plot) = plot {
        command.arg("--plot").arg(plot);
    }
    common::json_of(&mut command)
}

/// The largest difference of `quantity` in a `bnp diff --json` list (`particles`, `contacts`).
fn largest(diff: &serde_json::Value, list: &str, quantity: &str) -> f64 {
    let entry = (diff[list].as_array().unwrap().iter())
        .find(|c| c["quantity"].as_str().unwrap().starts_with(quantity))
        .unwrap_or_else(|| panic!("{quantity} compared: {diff}"));
    entry["spread"]["max"].as_f64().unwrap()
}

/// What a user runs on their own code's output after the same deck: `bnp diff` of a bnp
/// snapshot against the LAMMPS dump pair of the same step (moved to the lab frame) reports
/// what the benchmark measures: every particle and every pair contact the same to round-off.
#[test]
fn bnp_diff_of_a_snapshot_against_the_lammps_dump_of_the_same_step() {
    lmp();
    let dir = tempfile::tempdir().unwrap();
    let still = "vibration.gamma=0".to_string();
    let scene = Path::new("scenes/small_bed.toml");
    let loaded = bnp::scene::load_scene(scene, std::slice::from_ref(&still)).unwrap();
    let at = 10.0 * loaded.dt() / loaded.scene.time_unit();
    let sets = |records: &str| {
        vec![
            still.clone(),
            format!("run.cycles={at}"),
            format!("run.snapshots=[{at}]"),
            "contact.lammps_zero_history=true".to_string(),
            format!("run.contact_forces=\"{records}\""),
        ]
    };
    let end_of_step = sets("end_of_step");
    let end_of_step: Vec<&str> = end_of_step.iter().map(String::as_str).collect();
    run_in_both(dir.path(), scene, &end_of_step);
    let plot = dir.path().join("diff.svg");
    let json = diff_json(
        &dir.path().join("bnp"),
        &dir.path().join("lammps"),
        at,
        Some(&plot),
    );
    let diff = &json["diff"];
    assert_eq!(diff["particles_matched"], 1501);
    assert!(diff["contacts_matched"].as_u64().unwrap() > 2000);
    assert!(largest(diff, "particles", "position") < 1e-12, "{diff}");
    assert!(largest(diff, "particles", "velocity") < 1e-9, "{diff}");
    assert!(largest(diff, "particles", "spin") < 1e-9, "{diff}");
    assert!(largest(diff, "contacts", "normal") < 1e-8, "{diff}");
    assert!(largest(diff, "contacts", "tangential") < 1e-8, "{diff}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(
        svg.contains("position (d0)") && svg.contains("<rect"),
        "the histogram"
    );
    // bnp's own (applied) records are not LAMMPS' definition: their dashpots used the
    // half-step velocity, and the diff sees it.
    let applied = sets("applied");
    let applied: Vec<&str> = applied.iter().map(String::as_str).collect();
    let other = dir.path().join("applied");
    run_in_both(&other, scene, &applied);
    let json = diff_json(&other.join("bnp"), &dir.path().join("lammps"), at, None);
    let normal = largest(&json["diff"], "contacts", "normal");
    assert!(
        normal > 1e-6,
        "applied forces differ from end-of-step ones: {normal:e}"
    );
}

/// A class that must remain, shown by its size: `fix wall/gran/region` infers a moving region's
/// velocity by a backward difference of its displacement, zero at step 0, so at t = 0 the
/// shaken box's floor pushes its resting grains with no dashpot of its velocity A omega: after
/// one step they are gamma_n A omega dt / 2 apart in vz. The same box held still agrees to
/// round-off.
#[test]
fn a_moving_region_wall_differs_by_its_inferred_velocity() {
    let box_scene = "scenes/boundaries/box_shaker_3801.toml";
    let (_, still) = agreement_of(box_scene, &["boundary.box.motion.gamma=0"], &[1], true);
    assert!(still[0].position() < 1e-12, "{}", still[0].diff.text());
    assert!(still[0].force() < 1e-9, "{}", still[0].diff.text());
    let (loaded, shaken) = agreement_of(box_scene, &[], &[1], true);
    let law = loaded.scene.boundary_law(&loaded.scene.boundary[0]);
    let speed = loaded.scene.boundaries().unwrap()[0]
        .motion
        .velocity_at(0.0, bnp::Vector::ZERO)
        .length();
    let expected = law.gamma_n * speed * 0.5 * loaded.dt();
    let velocity = shaken[0].diff.particles[1].spread.max;
    assert!(
        (velocity / expected - 1.0).abs() < 0.05,
        "vz apart by {velocity:e}, the floor's missing dashpot gives {expected:e}"
    );
}
