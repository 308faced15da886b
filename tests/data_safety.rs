//! No command truncates, overwrites or misreports a user's data: resumes that would cut a run
//! short, overrides on resume, packings written over, unrelaxed beds, comparisons against
//! missing columns, overwritten run directories, mismatched snapshot pairs.

mod common;

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn bnp() -> Command {
    Command::cargo_bin("bnp").unwrap()
}

fn small_bed() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml")
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A small-bed run of `cycles` into `out`, checkpointing every 0.1 cycle, snapshots at 0.1 and
/// 0.25.
fn run(out: &Path, cycles: &str) {
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            cycles,
            "--checkpoint-every",
            "0.1",
        ])
        .args(["--set", "run.snapshots=[0.1,0.25]", "--out"])
        .arg(out)
        .arg(small_bed())
        .assert()
        .success();
}

#[test]
fn a_resume_never_cuts_a_run_short_and_an_extension_is_recorded() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let (short, whole) = (dir.path().join("short"), dir.path().join("whole"));
    run(&short, "0.2");
    run(&whole, "0.3");
    let series = read(&short.join("series.csv"));

    // A target before the checkpoint (the run's end) is refused, and nothing is touched.
    bnp()
        .args(["run", "--quiet", "--cycles", "0.1", "--resume"])
        .arg(&short)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("past the requested end")
                .and(predicate::str::contains("--cycles")),
        );
    assert_eq!(
        read(&short.join("series.csv")),
        series,
        "a refused resume drops no row"
    );

    // Scene overrides are refused on resume: the series would diverge from scene.toml.
    bnp()
        .args(["run", "--quiet", "--set", "contact.mu=0.1", "--resume"])
        .arg(&short)
        .assert()
        .failure()
        .stderr(predicate::str::contains("--set"));
    assert_eq!(read(&short.join("series.csv")), series);

    // Extending continues from the final checkpoint: the same bits as one 0.3-cycle run, the
    // 0.25 snapshot written, and scene.toml says what changed and when, and still checkpoints.
    bnp()
        .args(["run", "--quiet", "--cycles", "0.3", "--resume"])
        .arg(&short)
        .assert()
        .success();
    assert_eq!(
        read(&short.join("series.csv")),
        read(&whole.join("series.csv"))
    );
    assert_eq!(
        read(&short.join("snapshots/particles_0.250.csv")),
        read(&whole.join("snapshots/particles_0.250.csv"))
    );
    let scene = String::from_utf8(read(&short.join("scene.toml"))).unwrap();
    assert!(scene.contains("cycles = 0.3"), "{scene}");
    assert!(
        scene.contains("# resumed at t = ") && scene.contains("run.cycles 0.2 -> 0.3"),
        "{scene}"
    );
    assert!(scene.contains("checkpoint_every = 0.1"), "{scene}");
    let loaded = bnp::scene::load_scene(&short.join("scene.toml"), &[]).unwrap();
    let checkpoint = bnp::output::checkpoint::read_checkpoint(
        &short.join("checkpoint.bin"),
        loaded.particles.len(),
    )
    .unwrap();
    assert_eq!(
        checkpoint.state.steps,
        loaded.total_steps(),
        "the resumed run kept checkpointing, to its new end"
    );
}

#[test]
fn a_resume_refuses_a_series_whose_columns_differ_and_changes_nothing() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("old");
    run(&run_dir, "0.2");
    // As a run made by a version whose columns differed would have it.
    let series_path = run_dir.join("series.csv");
    let text = String::from_utf8(read(&series_path)).unwrap();
    let old = text.replacen("coordination_repulsive", "coordination_old", 1);
    std::fs::write(&series_path, &old).unwrap();
    let scene = read(&run_dir.join("scene.toml"));
    bnp()
        .args(["run", "--quiet", "--cycles", "0.3", "--resume"])
        .arg(&run_dir)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("coordination_old")
                .and(predicate::str::contains("coordination_repulsive"))
                .and(predicate::str::contains("another version")),
        );
    assert_eq!(
        read(&series_path),
        old.as_bytes(),
        "the series is untouched"
    );
    assert_eq!(
        read(&run_dir.join("scene.toml")),
        scene,
        "no resume is recorded"
    );
}

#[test]
fn a_resume_that_writes_the_stream_again_keeps_the_earlier_parts_stream() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    let segment = |cycles: &str, contacts_every: &str, resume: bool| {
        let mut cmd = bnp();
        cmd.args(["run", "--quiet", "--cycles", cycles]);
        cmd.args(["--set", &format!("run.contacts_every={contacts_every}")]);
        if resume {
            cmd.arg("--resume").arg(&run_dir);
        } else {
            cmd.args(["--checkpoint-every", "0.05", "--out"])
                .arg(&run_dir)
                .arg(small_bed());
        }
        cmd.assert().success();
    };
    segment("0.1", "500", false);
    let stream = read(&run_dir.join("contacts.bin"));
    assert!(stream.len() > 1000, "the first part wrote its stream");
    // A part without the stream, then one with it again.
    segment("0.15", "0", true);
    segment("0.2", "500", true);
    let after = read(&run_dir.join("contacts.bin"));
    assert!(
        after.len() > stream.len() && after[..stream.len()] == stream[..],
        "the first part's stream is kept ({} bytes, now {})",
        stream.len(),
        after.len()
    );
}

/// A resume may add the in-run analysis (`--set run.analyze_every`): its rows start after the
/// checkpoint, one per interval to the new end, and the series goes on unbroken.
#[test]
fn a_resume_may_start_the_in_run_analysis() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("run");
    run(&run_dir, "0.1");
    assert!(
        !run_dir.join("analysis.csv").exists(),
        "no analysis asked for yet"
    );
    let rows_before = std::fs::read_to_string(run_dir.join("series.csv"))
        .unwrap()
        .lines()
        .count();
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.2",
            "--set",
            "run.analyze_every=0.02",
            "--set",
            "run.analyses=[\"networks\", \"pdf\"]",
            "--resume",
        ])
        .arg(&run_dir)
        .assert()
        .success();
    let mut reader = csv::Reader::from_path(run_dir.join("analysis.csv")).unwrap();
    let cycle = reader
        .headers()
        .unwrap()
        .iter()
        .position(|h| h == "cycle")
        .unwrap();
    let cycles: Vec<f64> = (reader.records())
        .map(|r| r.unwrap()[cycle].parse().unwrap())
        .collect();
    assert!(
        !cycles.is_empty() && cycles.iter().all(|&c| c > 0.1 - 1e-9 && c < 0.2 + 1e-9),
        "{cycles:?}"
    );
    assert!(
        cycles.len() >= 4,
        "a row every 0.02 cycle from 0.1 to 0.2: {cycles:?}"
    );
    let rows_after = std::fs::read_to_string(run_dir.join("series.csv"))
        .unwrap()
        .lines()
        .count();
    assert!(
        rows_after > rows_before + 4,
        "the series went on: {rows_before} -> {rows_after}"
    );
}

fn tiny_scene(dir: &Path) -> PathBuf {
    let scene = dir.join("tiny.toml");
    std::fs::write(
        &scene,
        "name = \"tiny\"\n[container]\ndiameter = 5.0\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 60\n[packing]\nfile = \"tiny.csv\"\n",
    )
    .unwrap();
    scene
}

fn prepare(scene: &Path, out: &Path, extra: &[&str]) -> assert_cmd::assert::Assert {
    bnp()
        .arg("prepare")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args(["--compact-amplitude", "0"])
        .args(extra)
        .assert()
}

#[test]
fn prepare_never_overwrites_a_packing_and_says_when_a_bed_is_not_relaxed() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let scene = tiny_scene(dir.path());
    let out = dir.path().join("tiny.csv");
    prepare(&scene, &out, &[]).success();
    let record = std::fs::read_to_string(dir.path().join("tiny.prepare.toml")).unwrap();
    assert!(record.contains("relaxed = true"), "{record}");
    let packing = read(&out);

    prepare(&scene, &out, &["--seed", "9"])
        .failure()
        .stderr(predicate::str::contains("exists").and(predicate::str::contains("--overwrite")));
    assert_eq!(
        read(&out),
        packing,
        "the refused prepare left the packing as it was"
    );

    // --max-time before the target: the bed is written with its record, a warning and exit 3.
    prepare(&scene, &out, &["--overwrite", "--max-time", "0.05"])
        .code(3)
        .stderr(
            predicate::str::contains("not at rest")
                .and(predicate::str::contains("--allow-unrelaxed")),
        );
    let record = std::fs::read_to_string(dir.path().join("tiny.prepare.toml")).unwrap();
    assert!(record.contains("relaxed = false"), "{record}");
    let energy: f64 = record
        .lines()
        .find_map(|l| l.strip_prefix("kinetic_energy_per_particle = "))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap();
    assert!(
        energy > 1e-6,
        "the record holds the final kinetic energy {energy}"
    );
    prepare(
        &scene,
        &out,
        &["--overwrite", "--max-time", "0.05", "--allow-unrelaxed"],
    )
    .success();
}

#[test]
fn compare_reports_missing_columns_and_maps_another_codes_names() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let ours = dir.path().join("ours");
    bnp()
        .args(["run", "--quiet", "--cycles", "0.05", "--out"])
        .arg(&ours)
        .arg(small_bed())
        .assert()
        .success();
    // Another code's series: only time and the large sphere's height, under its own name.
    let table = bnp::output::RunDirectory::open(&ours)
        .read_series()
        .unwrap();
    let mut text = String::from("t,zlarge\n");
    for (t, z) in table
        .column(bnp::output::SeriesColumn::T)
        .iter()
        .zip(table.column(bnp::output::SeriesColumn::LargeZ))
    {
        text += &format!("{t},{}\n", z + 0.5);
    }
    let theirs = dir.path().join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("series.csv"), text).unwrap();

    let report = bnp()
        .arg("compare")
        .arg(&ours)
        .arg(&theirs)
        .assert()
        .success();
    let report = String::from_utf8_lossy(&report.get_output().stdout).to_string();
    assert!(
        report.contains("| theirs | large_z | missing in theirs |")
            && report.contains("| theirs | coordination | missing in theirs |"),
        "absent columns are missing, never agreement:\n{report}"
    );
    assert!(!report.contains("0.0000e0"), "{report}");

    // With the name mapped, the height is compared: 0.5 off everywhere.
    let report = bnp()
        .arg("compare")
        .arg(&ours)
        .arg(&theirs)
        .args(["--column", "zlarge=large_z"])
        .assert()
        .success();
    let report = String::from_utf8_lossy(&report.get_output().stdout).to_string();
    assert!(
        report.contains("| theirs | large_z | 5.0000e-1 | 5.0000e-1 |"),
        "{report}"
    );
    assert!(
        report.contains("| theirs | small_com_z | missing in theirs |"),
        "{report}"
    );
    bnp()
        .arg("compare")
        .arg(&ours)
        .arg(&theirs)
        .args(["--column", "zlarge=height"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("not a bnp series column"));
}

/// Every file under `dir`, by path, with its bytes.
fn tree(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    let mut pending = vec![dir.to_path_buf()];
    while let Some(d) = pending.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                pending.push(path);
            } else {
                files.insert(path.strip_prefix(dir).unwrap().to_path_buf(), read(&path));
            }
        }
    }
    files
}

/// An `--overwrite` killed mid-run (SIGKILL: no cleanup runs) leaves the old run whole, file
/// for file, and the next `--overwrite` still replaces it.
#[test]
fn a_killed_overwrite_leaves_the_old_run_whole() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    run(&out, "0.3");
    let before = tree(&out);
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("bnp"))
        .args(["run", "--quiet", "--cycles", "100", "--overwrite", "--out"])
        .arg(&out)
        .arg(small_bed())
        .spawn()
        .unwrap();
    // The new run is under way: its staged series has rows.
    let staged = dir.path().join("run.overwrite-partial/series.csv");
    common::wait_while_running(&mut child, "three staged rows", || {
        std::fs::read_to_string(&staged).map_or(0, |s| s.lines().count()) >= 3
    });
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(tree(&out) == before, "the old run is unchanged");
    bnp()
        .args(["run", "--quiet", "--cycles", "0.05", "--overwrite", "--out"])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    assert!(tree(&out) != before, "a later --overwrite replaces it");
    assert!(
        !dir.path().join("run.overwrite-partial").exists(),
        "and leaves no staging"
    );
}

#[test]
fn an_overwritten_run_directory_holds_only_the_new_runs_files() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    run(&out, "0.3");
    assert!(out.join("snapshots/particles_0.250.csv").exists());
    // The new run has one snapshot, at 0.05: nothing of the old run may stay beside it.
    bnp()
        .args(["run", "--quiet", "--cycles", "0.1", "--overwrite"])
        .args(["--set", "run.snapshots=[0.05]", "--out"])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    let mut files: Vec<String> = std::fs::read_dir(out.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "boundaries.pvd",
            "boundaries_0.050.vtp",
            "contacts.pvd",
            "contacts_0.050.csv",
            "contacts_0.050.vtp",
            "particles.pvd",
            "particles_0.050.csv",
            "particles_0.050.vtp"
        ]
    );
    assert!(
        !out.join("checkpoint.bin").exists(),
        "the old run's checkpoint is gone too"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers, ["run"], "no staging directory is left behind");
}

#[test]
fn analyze_refuses_a_particles_contacts_pair_of_different_times_or_runs() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    run(&out, "0.3");
    let snaps = out.join("snapshots");
    let (p1, c1, c2) = (
        snaps.join("particles_0.100.csv"),
        snaps.join("contacts_0.100.csv"),
        snaps.join("contacts_0.250.csv"),
    );
    let analyze = |a: &Path, b: &Path| bnp().arg("analyze").arg(a).arg(b).assert();
    // One snapshot, in either order: the file kinds come from their headers.
    let forward = analyze(&p1, &c1).success();
    let results = |assert: &assert_cmd::assert::Assert| {
        // Everything but the wall times.
        String::from_utf8_lossy(&assert.get_output().stdout)
            .lines()
            .filter(|l| !l.starts_with("time:"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let reverse = analyze(&c1, &p1).success();
    assert_eq!(results(&forward), results(&reverse));
    // Names of different times.
    analyze(&p1, &c2).failure().stderr(
        predicate::str::contains("at time 0.100 but").and(predicate::str::contains("0.250")),
    );
    // The same pair under names that agree: the geometry gives it away.
    let disguised = dir.path().join("contacts_0.100.csv");
    std::fs::copy(&c2, &disguised).unwrap();
    analyze(&p1, &disguised).failure().stderr(
        predicate::str::contains("not touching")
            .and(predicate::str::contains("different runs or times")),
    );
    analyze(&p1, &p1)
        .failure()
        .stderr(predicate::str::contains("both particle snapshots"));
}

#[test]
fn the_bnp_reader_keeps_only_touching_pushing_contacts_as_the_lammps_reader_does() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let particles = dir.path().join("particles_1.000.csv");
    let contacts = dir.path().join("contacts_1.000.csv");
    // Three spheres in a row: 1-2 overlapping, 2-3 just apart (an impulse-mode record of a
    // speculative contact carries a negative overlap and may carry a force).
    std::fs::write(
        &particles,
        "id,species,x,y,z,radius\n1,small,0,0,1,0.5\n2,small,0.999,0,1,0.5\n3,small,2.0,0,1,0.5\n",
    )
    .unwrap();
    std::fs::write(
        &contacts,
        "i,j,kind,px,py,pz,nx,ny,nz,overlap,fn,ft,fx,fy,fz\n\
         2,1,particle,0.4995,0,1,1,0,0,1e-3,200,0,200,0,0\n\
         3,2,particle,1.4995,0,1,1,0,0,-1e-3,5,0,5,0,0\n",
    )
    .unwrap();
    let snapshot = bnp_analysis::read::read_bnp(&particles, &contacts).unwrap();
    assert_eq!(
        snapshot.contacts.len(),
        1,
        "the negative-overlap record is not a contact"
    );
    assert_eq!(snapshot.contacts[0].normal_force, 200.0);
}

#[test]
fn the_series_and_the_analysis_agree_on_the_coordination_of_a_snapshot() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // At series rows (every 0.02 cycle), in flight and in the first impact, where contacts
    // with F_n <= 0 (a dashpot pulling at the end of a contact) exist.
    bnp()
        .args(["run", "--quiet", "--cycles", "0.3"])
        .args(["--set", "run.snapshots=[0.1,0.2,0.26,0.28,0.3]", "--out"])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    let table = bnp::output::RunDirectory::open(&out).read_series().unwrap();
    use bnp::output::SeriesColumn::{Coordination, CoordinationRepulsive, Cycle};
    let mut pulling = 0.0;
    for stem in ["0.100", "0.200", "0.260", "0.280", "0.300"] {
        let cycle: f64 = stem.parse().unwrap();
        let row = table
            .column(Cycle)
            .iter()
            .position(|c| (c - cycle).abs() < 1e-4)
            .unwrap_or_else(|| panic!("a series row at cycle {cycle}"));
        let snapshot = bnp_analysis::read::read_bnp(
            &out.join(format!("snapshots/particles_{stem}.csv")),
            &out.join(format!("snapshots/contacts_{stem}.csv")),
        )
        .unwrap();
        let analysed = 2.0 * snapshot.contacts.len() as f64 / snapshot.particles.len() as f64;
        assert_eq!(
            table.column(CoordinationRepulsive)[row],
            analysed,
            "cycle {cycle}"
        );
        let touching = table.column(Coordination)[row];
        assert!(touching >= analysed);
        pulling += touching - analysed;
    }
    assert!(
        pulling > 0.0,
        "some snapshot holds touching contacts with F_n <= 0"
    );
}

#[test]
fn numeric_options_are_range_checked_naming_the_option() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    // Each is refused by the option parser, before any file is read.
    let particles = dir.path().join("particles_0.000.csv");
    let cases: &[(&[&str], &str)] = &[
        (&["analyze", "P", "--pdf-bin", "0"], "--pdf-bin"),
        (&["analyze", "P", "--pdf-bin", "-1"], "--pdf-bin"),
        (&["analyze", "P", "--pdf-bin", "NaN"], "--pdf-bin"),
        (&["analyze", "P", "--elongation", "1"], "--elongation"),
        (&["analyze", "P", "--passes", "0"], "--passes"),
        (
            &["analyze", "P", "--correlation-bin", "0"],
            "--correlation-bin",
        ),
        (
            &["analyze", "P", "--correlation-range", "-6"],
            "--correlation-range",
        ),
        (
            &["prepare", "S", "--out", "x.csv", "--kinetic-energy", "-1"],
            "--kinetic-energy",
        ),
        (
            &[
                "prepare",
                "S",
                "--out",
                "x.csv",
                "--compact-amplitude",
                "-0.1",
            ],
            "--compact-amplitude",
        ),
        (
            &["run", "S", "--checkpoint-every", "0"],
            "--checkpoint-every",
        ),
        (&["run", "S", "--cycles", "-1"], "--cycles"),
        (&["run", "S", "--cycles", "nan"], "--cycles"),
        (&["run", "S", "--dt", "NaN"], "--dt"),
    ];
    for (args, option) in cases {
        let args: Vec<String> = args
            .iter()
            .map(|a| match *a {
                "P" => particles.display().to_string(),
                "S" => small_bed().display().to_string(),
                a => a.to_string(),
            })
            .collect();
        bnp().args(&args).assert().code(2).stderr(
            predicate::str::contains(format!("'{option} <"))
                .and(predicate::str::contains("--set").not()),
        );
    }
}

#[test]
fn work_that_cannot_fit_in_memory_is_refused_with_its_size() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.02",
            "--set",
            "run.snapshots=[0.02]",
            "--out",
        ])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    bnp()
        .arg("analyze")
        .arg(out.join("snapshots/particles_0.020.csv"))
        .args(["--correlation-bin", "1e-9"])
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("would need about")
                .and(predicate::str::contains("--correlation-bin")),
        );
    // A bed of 10^7 spheres: the estimate first, then the refusal, and no file.
    let scene = dir.path().join("huge.toml");
    std::fs::write(
        &scene,
        "name = \"huge\"\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 10000000\n[packing]\nfile = \"huge.csv\"\n",
    )
    .unwrap();
    bnp()
        .arg("prepare")
        .arg(&scene)
        .arg("--out")
        .arg(dir.path().join("huge.csv"))
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("preparing 10000000 particles: about")
                .and(predicate::str::contains("more than the")),
        );
    assert!(!dir.path().join("huge.csv").exists());
}

#[test]
fn a_closed_pipe_ends_output_quietly_and_progress_is_logged_off_a_terminal() {
    let _one_at_a_time = common::multi_threaded();
    use std::io::Read;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // Off a terminal (stderr is a pipe here), the run logs its progress.
    let assert = bnp()
        .args([
            "run",
            "--cycles",
            "0.05",
            "--set",
            "run.snapshots=[0.05]",
            "--out",
        ])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    let log = String::from_utf8_lossy(&assert.get_output().stderr).to_string();
    assert!(
        log.lines().filter(|l| l.starts_with("progress ")).count() >= 2,
        "{log}"
    );
    assert!(log.contains("steps/s") && log.contains("ETA"), "{log}");
    // `bnp analyze --json ... | head -c 1`: the reader goes away after one byte.
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("bnp"))
        .arg("analyze")
        .arg("--json")
        .arg(out.join("snapshots/particles_0.050.csv"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut byte = [0u8; 1];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut byte)
        .unwrap();
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    // Quietly, as `| head` expects of a Unix tool: nothing on stderr, and either done (the
    // JSON fitted in the pipe before the reader left) or ended by SIGPIPE, never a panic or
    // an error exit.
    use std::os::unix::process::ExitStatusExt;
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() || output.status.signal() == Some(libc::SIGPIPE),
        "{:?}: {stderr}",
        output.status
    );
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn options_that_would_do_nothing_warn_or_refuse() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("one.csv"),
        "id,species,x,y,z,radius\n1,small,0,0,0.5,0.5\n",
    )
    .unwrap();
    let still = dir.path().join("still.toml");
    std::fs::write(
        &still,
        "name = \"still\"\n[run]\nduration = 0.1\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n[packing]\nfile = \"one.csv\"\n",
    )
    .unwrap();
    bnp()
        .args(["run", "--quiet", "--cycles", "2", "--out"])
        .arg(dir.path().join("a"))
        .arg(&still)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("--cycles does nothing")
                .and(predicate::str::contains("--duration")),
        );
    let out = dir.path().join("b");
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.02",
            "--set",
            "run.snapshots=[0.01,5.0]",
            "--out",
        ])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success()
        .stderr(predicate::str::contains("run.snapshots 5 are past the end"));
    bnp()
        .args(["plot", "--cycle", "3"])
        .arg(&out)
        .assert()
        .failure()
        .stderr(predicate::str::contains("past the end of the shortest run"));
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.01",
            "--set",
            "vibration.amplitude=0",
            "--out",
        ])
        .arg(dir.path().join("c"))
        .arg(small_bed())
        .assert()
        .success()
        .stderr(
            predicate::str::contains("vibration.amplitude = 0")
                .and(predicate::str::contains("run.duration")),
        );
    // A container narrower than the large sphere names the diameter, not the height.
    bnp()
        .args([
            "prepare",
            "--quiet",
            "--set",
            "container.diameter=3.0",
            "--out",
        ])
        .arg(dir.path().join("narrow.csv"))
        .arg(small_bed())
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("container.diameter")
                .and(predicate::str::contains("too narrow for species `large`")),
        );
}

#[test]
fn the_analysis_json_names_its_inputs_and_options_and_flags_what_it_cannot_fit() {
    let _one_at_a_time = common::multi_threaded();
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lammps-sample");
    let json = |args: &[&std::ffi::OsStr]| -> serde_json::Value {
        let assert = bnp()
            .arg("analyze")
            .arg("--json")
            .args(args)
            .assert()
            .success();
        serde_json::from_slice(&assert.get_output().stdout).unwrap()
    };
    let (particles, contacts) = (sample.join("particles.dump"), sample.join("contacts.dump"));
    let lammps = json(&[
        particles.as_os_str(),
        contacts.as_os_str(),
        std::ffi::OsStr::new("--passes"),
        std::ffi::OsStr::new("3"),
    ]);
    assert_eq!(lammps["bnp_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(lammps["inputs"][0], particles.display().to_string());
    assert_eq!(lammps["options"]["passes"], 3);
    assert_eq!(lammps["options"]["format"], "lammps");
    // Eq. 11 has no alpha: null, not 0. Eq. 13 has one.
    assert!(
        lammps["pdf"]["fit"]["alpha"].is_null(),
        "{}",
        lammps["pdf"]["fit"]
    );
    assert!(lammps["pdf"]["fit_eq13"]["alpha"].is_f64());
    assert_eq!(
        lammps["pdf"]["fit"]["unconstrained"], false,
        "1044 contacts fix the fit"
    );

    // 23 contacts of a bed in flight cannot fix three parameters: flagged.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    bnp()
        .args([
            "run",
            "--quiet",
            "--cycles",
            "0.1",
            "--set",
            "run.snapshots=[0.1]",
            "--out",
        ])
        .arg(&out)
        .arg(small_bed())
        .assert()
        .success();
    let sparse = json(&[out.join("snapshots/particles_0.100.csv").as_os_str()]);
    let fit = &sparse["pdf"]["fit"];
    let overrun = ["a", "b", "beta"]
        .iter()
        .any(|p| fit[format!("{p}_err")].as_f64().unwrap() > fit[*p].as_f64().unwrap().abs());
    assert!(
        overrun,
        "this snapshot's fit has an error above its value: {fit}"
    );
    assert_eq!(fit["unconstrained"], true, "{fit}");
    let summary = bnp()
        .arg("analyze")
        .arg(out.join("snapshots/particles_0.100.csv"))
        .assert()
        .success();
    assert!(String::from_utf8_lossy(&summary.get_output().stdout).contains("UNCONSTRAINED"));
}
