//! The `bnp` binary: good runs, bad-input fixtures and their messages, no lost outputs,
//! and a clean stop on Ctrl-C.

use assert_cmd::Command;

mod common;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn bnp() -> Command {
    Command::cargo_bin("bnp").expect("bnp binary is built")
}

/// Runs `bnp run` on a fixture into a fresh directory; expects failure with every fragment
/// in the message and no output directory created.
fn refused(scene: &str, fragments: &[&str]) {
    let out = tempfile::tempdir().unwrap();
    let target = out.path().join("run");
    let mut assert = bnp()
        .args(["run", "--quiet", "--out"])
        .arg(&target)
        .arg(fixture(scene))
        .assert()
        .failure();
    for fragment in fragments {
        assert = assert.stderr(predicate::str::contains(*fragment));
    }
    assert!(
        !target.exists(),
        "{scene}: a refused run must not create its output directory"
    );
}

#[test]
fn malformed_toml_names_the_line() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "malformed.toml",
        &["malformed.toml", "line 2", "unclosed table"],
    );
}

#[test]
fn unknown_key_is_rejected_with_the_allowed_keys() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "unknown_key.toml",
        &["unknown field `colour`", "line 11", "expected one of"],
    );
}

#[test]
fn negative_radius_names_line_and_column() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "negative_radius.toml",
        &[
            "negative_radius.csv",
            "line 3",
            "`radius`",
            "must be positive",
        ],
    );
}

#[test]
fn negative_stiffness_names_the_key() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "negative_stiffness.toml",
        &["contact.kn", "must be a positive number"],
    );
}

#[test]
fn overlapping_particles_are_refused_with_the_tolerance() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "overlapping.toml",
        &[
            "particles 1 (line 2) and 2 (line 3) overlap",
            "packing.overlap_tolerance",
        ],
    );
}

#[test]
fn particle_outside_the_wall_is_refused() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "outside_wall.toml",
        &["line 3", "outside the wall", "container.diameter"],
    );
}

#[test]
fn too_large_time_step_gives_the_contact_time_and_the_limit() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "dt_too_large.toml",
        &[
            "run.dt",
            "t_c = 4.9700e-3",
            "at most t_c/5 = 9.9399e-4",
            "--unsafe-dt",
        ],
    );
}

#[test]
fn missing_packing_file_names_the_key() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "missing_packing.toml",
        &["no_such_packing.csv", "packing.file"],
    );
}

#[test]
fn unknown_species_and_bad_numbers_are_refused() {
    let _one_at_a_time = common::multi_threaded();
    refused(
        "unknown_species.toml",
        &[
            "species `medium` is not in the scene",
            "known species: small",
        ],
    );
    refused(
        "bad_number.toml",
        &["line 3", "column `y`", "`zero` is not a number"],
    );
}

#[test]
fn unsafe_dt_runs_with_a_warning() {
    let _one_at_a_time = common::multi_threaded();
    let out = tempfile::tempdir().unwrap();
    bnp()
        .args(["run", "--quiet", "--unsafe-dt", "--out"])
        .arg(out.path().join("run"))
        .arg(fixture("dt_too_large.toml"))
        .assert()
        .success()
        .stderr(predicate::str::contains("warning").and(predicate::str::contains("too large")));
}

#[test]
fn good_run_writes_resolved_scene_series_and_snapshots() {
    let _one_at_a_time = common::multi_threaded();
    let out = tempfile::tempdir().unwrap();
    let run = out.path().join("run");
    bnp()
        .args(["run", "--quiet", "--set", "contact.mu=0.3", "--out"])
        .arg(&run)
        .arg(fixture("good.toml"))
        .assert()
        .success();
    let scene = std::fs::read_to_string(run.join("scene.toml")).unwrap();
    assert!(
        scene.contains("mu = 0.3") && scene.contains("kt = 57142.85"),
        "resolved scene:\n{scene}"
    );
    let series = std::fs::read_to_string(run.join("series.csv")).unwrap();
    let rows: Vec<&str> = series.lines().collect();
    assert!(rows[0].starts_with(
        "t,cycle,base_z,large_z,large_vz,small_com_z,small_com_vz,coordination,coordination_repulsive,contacts"
    ));
    assert_eq!(rows.len(), 1 + 6, "rows at t = 0, 0.1, ..., 0.5");
    let particles = std::fs::read_to_string(run.join("snapshots/particles_0.200.csv")).unwrap();
    assert_eq!(particles.lines().count(), 3);
    let contacts = std::fs::read_to_string(run.join("snapshots/contacts_0.200.csv")).unwrap();
    assert!(contacts.starts_with("i,j,kind,px,py,pz,nx,ny,nz,overlap,fn,ft,fx,fy,fz"));
    // The two-sphere column rests on the base: one base contact and one pair contact.
    assert!(
        contacts.contains(",-2,base,") && contacts.contains(",particle,"),
        "{contacts}"
    );
}

#[test]
fn an_existing_run_is_never_overwritten_without_asking() {
    let _one_at_a_time = common::multi_threaded();
    let out = tempfile::tempdir().unwrap();
    let run = out.path().join("run");
    bnp()
        .args(["run", "--quiet", "--out"])
        .arg(&run)
        .arg(fixture("good.toml"))
        .assert()
        .success();
    let before = std::fs::read(run.join("series.csv")).unwrap();
    bnp()
        .args(["run", "--quiet", "--duration", "0.2", "--out"])
        .arg(&run)
        .arg(fixture("good.toml"))
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("already holds a run")
                .and(predicate::str::contains("--overwrite")),
        );
    assert_eq!(before, std::fs::read(run.join("series.csv")).unwrap());
}

/// Lines `  NAME  description` of a help text's section `heading` (e.g. "Commands:"), as
/// (name, description).
fn help_entries(help: &str, heading: &str) -> Vec<(String, String)> {
    let section = help.split(heading).nth(1).unwrap_or("");
    section
        .lines()
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| {
            let l = l.trim_start();
            let name_end = l.find("  ")?;
            Some((
                l[..name_end].trim().to_string(),
                l[name_end..].trim().to_string(),
            ))
        })
        .collect()
}

/// What `bnp ARGS` prints to stdout, which must succeed.
fn stdout_of(args: &[&str]) -> String {
    let output = bnp()
        .args(args)
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    String::from_utf8(output).unwrap()
}

/// `bnp --help` lists every command with what it does, and each command's `--help` says what
/// each of its options does (docs.rs checks the commands page against the same help).
#[test]
fn help_documents_every_command() {
    let _one_at_a_time = common::multi_threaded();
    let help = stdout_of(&["--help"]);
    let commands = help_entries(&help, "Commands:");
    let names: Vec<&str> = commands.iter().map(|(n, _)| n.as_str()).collect();
    for expected in [
        "run", "prepare", "bench", "analyze", "export", "import", "compare", "diff", "plot",
        "sweep", "metrics", "view", "render",
    ] {
        assert!(
            names.contains(&expected),
            "bnp --help lists {expected}: {names:?}"
        );
    }
    for (name, description) in commands.iter().filter(|(n, _)| n != "help") {
        assert!(description.len() > 20, "{name}: `{description}`");
        let help = stdout_of(&[name.as_str(), "--help"]);
        for (option, what) in help_entries(&help, "Options:") {
            assert!(!what.is_empty(), "bnp {name} {option} has no description");
        }
    }
    let run = stdout_of(&["run", "--help"]);
    let options: Vec<String> = help_entries(&run, "Options:")
        .into_iter()
        .map(|(o, _)| o)
        .collect();
    for expected in [
        "--set",
        "--resume",
        "--cycles",
        "--unsafe-dt",
        "--view",
        "--checkpoint-every",
    ] {
        assert!(
            options.iter().any(|o| o.starts_with(expected)),
            "run --help: {expected} in {options:?}"
        );
    }
}

#[test]
fn ctrl_c_stops_cleanly_with_valid_outputs() {
    let _one_at_a_time = common::multi_threaded();
    let out = tempfile::tempdir().unwrap();
    let run = out.path().join("run");
    let binary = assert_cmd::cargo::cargo_bin("bnp");
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml");
    // Every kind of output: snapshots, the contact stream, checkpoints.
    let mut child = std::process::Command::new(binary)
        .args([
            "run",
            "--quiet",
            "--cycles",
            "100",
            "--checkpoint-every",
            "0.01",
        ])
        .args([
            "--set",
            "run.snapshots=[0.0]",
            "--set",
            "run.contacts_every=50",
            "--out",
        ])
        .arg(&run)
        .arg(&scene)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for some rows, then interrupt.
    let series = run.join("series.csv");
    common::wait_while_running(&mut child, "five rows of series.csv", || {
        std::fs::read_to_string(&series).map_or(0, |s| s.lines().count()) >= 5
    });
    std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let output = child.wait_with_output().unwrap();
    assert_eq!(
        output.status.code(),
        Some(130),
        "a stopped run exits with 130"
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("stopped early"));
    let text = std::fs::read_to_string(&series).unwrap();
    assert!(text.ends_with('\n'), "last row is complete");
    let columns = text.lines().next().unwrap().split(',').count();
    for line in text.lines() {
        assert_eq!(
            line.split(',').count(),
            columns,
            "every row complete: {line}"
        );
    }
    // The other files are whole: the snapshot and the stream's first frame analyse, and the
    // checkpoint resumes.
    let snapshot = common::json_of(
        bnp()
            .args(["analyze", "--json"])
            .arg(run.join("snapshots/particles_0.000.csv")),
    );
    assert_eq!(snapshot["particles"], 1501);
    // Every frame of the stream reads (networks of each, into a table).
    let frames = out.path().join("frames");
    bnp()
        .args(["analyze", "--every", "1", "--analyses", "networks", "--out"])
        .arg(&frames)
        .arg(&run)
        .assert()
        .success();
    let table = std::fs::read_to_string(frames.join("analysis.csv")).unwrap();
    assert!(table.lines().count() > 5, "a row per frame: {table}");
    bnp()
        .args(["run", "--quiet", "--cycles", "0.5", "--resume"])
        .arg(&run)
        .assert()
        .success();
}

#[test]
fn bench_scaling_names_a_scenes_folder_without_its_beds() {
    let _one_at_a_time = common::multi_threaded();
    let empty = tempfile::tempdir().unwrap();
    bnp()
        .args(["bench", "scaling", "--scenes"])
        .arg(empty.path())
        .arg("--out")
        .arg(empty.path().join("out"))
        .assert()
        .failure()
        .stderr(predicate::str::contains("bed_30k.toml"));
}

#[test]
fn run_threads_beyond_any_machine_is_refused_naming_the_key() {
    let _one_at_a_time = common::multi_threaded();
    let out = tempfile::tempdir().unwrap();
    bnp()
        .args(["run", "--quiet", "--set", "run.threads=100000", "--out"])
        .arg(out.path().join("run"))
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml"))
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("run.threads")
                .and(predicate::str::contains("0 uses one thread per core")),
        );
    assert!(!out.path().join("run").exists());
}

/// `bnp diff` reads a LAMMPS dump pair and a code's own CSV files alike: the same pair listed
/// from either particle meets itself (the tangential forces agree once keyed), a moved particle
/// and a changed normal force are found and named, and what it cannot read is refused naming
/// the file and the column.
#[test]
fn diff_matches_a_lammps_dump_pair_with_named_csv_files() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let header = |item: &str, n: usize| {
        format!("ITEM: TIMESTEP\n5\nITEM: NUMBER OF {item}\n{n}\nITEM: BOX BOUNDS ff ff ff\n-5 5\n-5 5\n-5 5\n")
    };
    let atoms = dir.path().join("particles_5.dump");
    std::fs::write(&atoms, format!("{}ITEM: ATOMS id type radius x y z vx vy vz\n1 1 0.5 0 0 0 0 0 0\n2 1 0.5 0.99 0 0 0 0 0\n3 1 0.5 0 0.99 0 0 0 1\n", header("ATOMS", 3))).unwrap();
    // Pair 1-2 as LAMMPS lists it (force on 1), pair 3-1 from particle 3 (force on 3).
    std::fs::write(dir.path().join("contacts_5.dump"), format!("{}ITEM: ENTRIES c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4] c_pf[5] c_pf[6] c_pf[7] c_pf[8]\n1 2 0.99 2 -2 0 0 0 0.3 0\n3 1 0.99 1 0 1 0 0.1 0 0\n", header("ENTRIES", 2))).unwrap();
    let particles = dir.path().join("mine.csv");
    std::fs::write(
        &particles,
        "id,x,y,z,vx,vy,vz\n1,0,0,0,0,0,0\n2,0.991,0,0,0,0,0\n3,0,0.99,0,0,0,1\n",
    )
    .unwrap();
    let contacts = dir.path().join("mine_contacts.csv");
    std::fs::write(
        &contacts,
        "i,j,fn,ftx,fty,ftz\n1,2,2.5,0,0.3,0\n1,3,1,-0.1,0,0\n",
    )
    .unwrap();
    let json = common::json_of(
        bnp()
            .args(["diff", "--json"])
            .arg(&atoms)
            .arg(&particles)
            .arg("--contacts-b")
            .arg(&contacts),
    );
    let diff = &json["diff"];
    assert_eq!(diff["particles_matched"], 3);
    assert_eq!(diff["contacts_matched"], 2);
    let quantity = |list: &str, name: &str| {
        (diff[list].as_array().unwrap().iter())
            .find(|c| c["quantity"].as_str().unwrap().starts_with(name))
            .unwrap()
            .clone()
    };
    let position = quantity("particles", "position");
    assert!((position["spread"]["max"].as_f64().unwrap() - 1e-3).abs() < 1e-12);
    assert_eq!(position["worst"][0]["entry"], "particle 2");
    let normal = quantity("contacts", "normal");
    let scale = 2.5f64.hypot(0.3);
    assert!((normal["spread"]["max"].as_f64().unwrap() - 0.5 / scale).abs() < 1e-12);
    assert_eq!(normal["worst"][0]["entry"], "contact 1-2");
    let tangential = quantity("contacts", "tangential");
    assert_eq!(tangential["spread"]["max"].as_f64().unwrap(), 0.0);

    // Refusals: a plot over an existing file (left as it was), a directory that is neither a
    // run nor a deck, and a file short of a column.
    bnp()
        .args(["diff", "--plot"])
        .arg(&contacts)
        .arg(&atoms)
        .arg(&particles)
        .assert()
        .failure()
        .stderr(predicate::str::contains("the file exists"));
    assert!(std::fs::read_to_string(&contacts)
        .unwrap()
        .starts_with("i,j,fn"));
    bnp()
        .args(["diff"])
        .arg(dir.path())
        .arg(&particles)
        .assert()
        .failure()
        .stderr(predicate::str::contains(
            "neither a bnp run nor an exported deck",
        ));
    let broken = dir.path().join("broken.csv");
    std::fs::write(&broken, "id,x,z\n1,0,0\n").unwrap();
    bnp()
        .args(["diff"])
        .arg(&atoms)
        .arg(&broken)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("broken.csv")
                .and(predicate::str::contains("missing column `y`")),
        );
}
