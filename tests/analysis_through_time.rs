//! The in-run analysis (`analysis.csv`) and the contact stream (`contacts.bin`): rows equal
//! the analysis of snapshots written at the same steps, the stream reads back as those
//! snapshots and converts to LAMMPS dumps with the same analysis, neither changes the run,
//! and bad settings or damaged streams are reported.

use assert_cmd::Command;
use predicates::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn small_bed() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml")
}

fn bnp() -> Command {
    Command::cargo_bin("bnp").unwrap()
}

/// Snapshot times, cycles: the base's first impact on the bed and the compression after it.
const TIMES: [&str; 3] = ["0.02", "0.04", "0.06"];

/// What a test run observes besides its series and snapshots.
#[derive(Clone, Copy, PartialEq)]
enum Observed {
    Nothing,
    /// Every analysis every 0.02 cycles and the contact stream every 470 steps (0.01 cycles
    /// at this dt: a frame falls on the steps of the snapshots at 0.01 and 0.02 cycles).
    Everything,
    /// Only the analyses that need no positions (the engine then reports only its pushing
    /// pairs), every 0.02 cycles.
    GraphOnly,
}

/// A small-bed run of `cycles` with snapshots at `times`, observing `observed`.
fn run(out: &Path, cycles: &str, times: &[&str], observed: Observed) {
    let mut cmd = bnp();
    cmd.args(["run", "--quiet", "--cycles", cycles])
        .args(["--set", &format!("run.snapshots=[{}]", times.join(","))])
        .args(["--set", "run.series_every=0.002"]);
    if observed != Observed::Nothing {
        cmd.args(["--set", "run.analyze_every=0.02"]);
    }
    match observed {
        Observed::Nothing => {}
        Observed::Everything => {
            cmd.args([
                "--set",
                r#"run.analyses=["networks","strong","pdf","mst","correlation","length"]"#,
            ])
            .args(["--set", "run.contacts_every=470"]);
        }
        Observed::GraphOnly => {
            cmd.args(["--set", r#"run.analyses=["networks","strong","pdf"]"#]);
        }
    }
    cmd.arg("--out")
        .arg(out)
        .arg(small_bed())
        .assert()
        .success();
}

fn json(cmd: &mut Command) -> Value {
    let output = cmd.arg("--json").output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// `analysis.csv` as (header, rows of cells).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

fn snapshot(out: &Path, time: &str) -> PathBuf {
    out.join(format!(
        "snapshots/particles_{:.3}.csv",
        time.parse::<f64>().unwrap()
    ))
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()),
        "{what}: {a} against {b}"
    );
}

#[test]
fn analysis_rows_equal_the_analysis_of_snapshots_at_the_same_steps_and_change_nothing() {
    let root = tempfile::tempdir().unwrap();
    let (plain, observed) = (root.path().join("plain"), root.path().join("observed"));
    let graph_only = root.path().join("graph_only");
    run(&plain, "0.06", &TIMES, Observed::Nothing);
    run(&observed, "0.06", &TIMES, Observed::Everything);
    run(&graph_only, "0.06", &TIMES, Observed::GraphOnly);
    for other in [&observed, &graph_only] {
        assert_eq!(
            std::fs::read(plain.join("series.csv")).unwrap(),
            std::fs::read(other.join("series.csv")).unwrap(),
            "the in-run analysis and the stream leave series.csv bitwise as it was"
        );
    }
    assert!(!plain.join("analysis.csv").exists() && !plain.join("contacts.bin").exists());

    let (header, rows) = table(&observed.join("analysis.csv"));
    assert_eq!(rows.len(), TIMES.len());
    // From the pushing pairs alone, the same networks, strong subnetwork and fit to the digit.
    let (graph_header, graph_rows) = table(&graph_only.join("analysis.csv"));
    assert_eq!(graph_header, header);
    let graph_columns = header.iter().position(|h| h == "mst_edges_1").unwrap();
    for (row, graph_row) in rows.iter().zip(&graph_rows) {
        assert_eq!(row[..graph_columns], graph_row[..graph_columns]);
        assert!(graph_row[graph_columns..header.len() - 1]
            .iter()
            .all(String::is_empty));
    }
    assert_eq!(graph_rows.len(), rows.len());
    let col = |row: &[String], name: &str| -> f64 {
        let k = header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{name}"));
        row[k]
            .parse()
            .unwrap_or_else(|_| panic!("{name} = `{}`", row[k]))
    };
    for (row, time) in rows.iter().zip(TIMES) {
        let whole = json(bnp().arg("analyze").arg(snapshot(&observed, time)));
        assert!((col(row, "cycle") - time.parse::<f64>().unwrap()).abs() < 1e-4);
        let exact = [
            ("contacts", &whole["contacts"]),
            ("networks", &whole["networks"]["count"]),
            (
                "largest_particles",
                &whole["networks"]["largest"]["particles"],
            ),
            ("largest_edges", &whole["networks"]["largest"]["edges"]),
            ("rest_networks", &whole["networks"]["rest"]["count"]),
            ("rest_edges", &whole["networks"]["rest"]["edges"]),
            ("strong_networks", &whole["strong"]["count"]),
            (
                "strong_largest_particles",
                &whole["strong"]["largest"]["particles"],
            ),
            ("strong_largest_edges", &whole["strong"]["largest"]["edges"]),
        ];
        for (name, value) in exact {
            assert_eq!(
                col(row, name),
                value.as_f64().unwrap(),
                "{name} at cycle {time}"
            );
        }
        for (k, pass) in whole["mst"]["passes"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            let name = format!("mst_edges_{}", k + 1);
            assert_eq!(
                col(row, &name),
                pass["largest"]["edges"].as_f64().unwrap(),
                "{name}"
            );
        }
        close(
            col(row, "coordination"),
            whole["coordination"].as_f64().unwrap(),
            "coordination",
        );
        close(
            col(row, "mean_fn"),
            whole["strong"]["mean_fn"].as_f64().unwrap(),
            "mean_fn",
        );
        close(
            col(row, "length_scale"),
            whole["length_scale"].as_f64().unwrap(),
            "length",
        );
        let fit = &whole["pdf"]["fit"];
        for (name, key) in [("eq11_a", "a"), ("eq11_b", "b"), ("eq11_beta", "beta")] {
            close(col(row, name), fit[key].as_f64().unwrap(), name);
        }
    }
    // The correlation's rows at the first time are the snapshot's correlation.
    let whole = json(bnp().arg("analyze").arg(snapshot(&observed, TIMES[0])));
    let (_, correlation) = table(&observed.join("analysis_correlation.csv"));
    let first_t = &rows[0][0];
    let ours: Vec<(f64, f64)> = correlation
        .iter()
        .filter(|r| &r[0] == first_t)
        .map(|r| (r[2].parse().unwrap(), r[3].parse().unwrap()))
        .collect();
    let theirs: Vec<(f64, f64)> = whole["correlation"]["r"]
        .as_array()
        .unwrap()
        .iter()
        .zip(whole["correlation"]["value"].as_array().unwrap())
        .filter(|(_, v)| !v.is_null())
        .map(|(r, v)| (r.as_f64().unwrap(), v.as_f64().unwrap()))
        .collect();
    assert!(ours.len() > 20);
    assert_eq!(ours.len(), theirs.len());
    for ((r, a), (s, b)) in ours.into_iter().zip(theirs) {
        close(r, s, "bin centre");
        close(a, b, "F(r)");
    }
}

/// The analysis's own fields of a `--json` report (what it was read from left out).
fn analysis_fields(mut value: Value) -> Value {
    let object = value.as_object_mut().unwrap();
    for key in ["inputs", "options", "timings", "bnp_version"] {
        object.remove(key);
    }
    value
}

#[test]
fn the_stream_reads_back_as_the_snapshots_and_converts_to_lammps_dumps() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("run");
    let times = ["0.01", "0.02"];
    run(&out, "0.03", &times, Observed::Everything);
    let index_length = std::fs::metadata(out.join("contacts.index")).unwrap().len();
    assert_eq!(
        (index_length - 16) / 24,
        3,
        "a frame every 470 steps of 1411"
    );

    for time in times {
        let from_csv = json(bnp().arg("analyze").arg(snapshot(&out, time)));
        let from_stream = json(bnp().arg("analyze").arg(&out).args(["--at", time]));
        assert_eq!(
            analysis_fields(from_csv),
            analysis_fields(from_stream),
            "the stream's frame at cycle {time} is the snapshot's state"
        );
    }

    // `--every` writes the in-run table's row at the frame of its step (940).
    bnp()
        .arg("analyze")
        .arg(&out)
        .args(["--every", "1", "--analyses", "networks,strong,mst"])
        .assert()
        .success()
        .stdout(predicate::str::contains("3 rows from 3 frames"));
    let (header, stream_rows) = table(&out.join("stream_analysis/analysis.csv"));
    let (_, run_rows) = table(&out.join("analysis.csv"));
    assert_eq!(run_rows.len(), 1);
    let (ours, theirs) = (&stream_rows[1], &run_rows[0]);
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    for name in [
        "t",
        "contacts",
        "networks",
        "largest_edges",
        "strong_largest_particles",
        "mst_edges_5",
    ] {
        assert_eq!(ours[column(name)], theirs[column(name)], "{name}");
    }
    assert_eq!(ours[column("eq11_a")], "", "the PDF was not asked for");

    // The LAMMPS dumps, read by the LAMMPS reader, give the same analysis.
    bnp()
        .args(["export", "contacts"])
        .arg(&out)
        .arg("--lammps")
        .assert()
        .success()
        .stdout(predicate::str::contains("wrote 3 frames"));
    let dumps = out.join("lammps_contacts");
    for (time, step) in times.iter().zip(["470", "940"]) {
        let ours = json(bnp().arg("analyze").arg(&out).args(["--at", time]));
        let lammps = json(
            bnp()
                .arg("analyze")
                .arg(dumps.join("particles.dump"))
                .arg(dumps.join("contacts.dump"))
                .args(["--step", step]),
        );
        for path in [
            &["contacts"][..],
            &["networks", "count"],
            &["networks", "largest", "edges"],
            &["strong", "count"],
            &["strong", "largest", "edges"],
        ] {
            let get = |v: &Value| path.iter().fold(v.clone(), |v, k| v[*k].clone());
            assert_eq!(get(&ours), get(&lammps), "{path:?} at step {step}");
        }
        for key in ["a", "b", "beta"] {
            close(
                ours["pdf"]["fit"][key].as_f64().unwrap(),
                lammps["pdf"]["fit"][key].as_f64().unwrap(),
                key,
            );
        }
    }
}

#[test]
fn a_cut_off_stream_is_read_to_its_last_whole_frame_and_bad_settings_are_refused() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("run");
    run(&out, "0.03", &["0.03"], Observed::Everything);
    let stream = out.join("contacts.bin");
    let length = std::fs::metadata(&stream).unwrap().len();
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&stream)
        .unwrap();
    file.set_len(length - 1000).unwrap();
    bnp()
        .arg("analyze")
        .arg(&out)
        .args(["--every", "1", "--analyses", "networks"])
        .assert()
        .success()
        .stdout(predicate::str::contains("2 rows from 2 frames"))
        .stderr(predicate::str::contains("bytes of a frame cut off"));

    let mut bytes = std::fs::read(&stream).unwrap();
    bytes[8..16].copy_from_slice(&2u64.to_le_bytes());
    std::fs::write(&stream, bytes).unwrap();
    bnp()
        .arg("analyze")
        .arg(&out)
        .args(["--at", "0.01"])
        .assert()
        .failure()
        .stderr(predicate::str::contains("layout version 2"));

    let refused = |key: &str, value: &str, expected: &str| {
        bnp()
            .args(["run", "--quiet", "--cycles", "0.01"])
            .args(["--set", "run.analyze_every=0.01"])
            .args(["--set", r#"run.analyses=["networks"]"#])
            .args(["--set", &format!("{key}={value}")])
            .arg("--out")
            .arg(root.path().join("refused"))
            .arg(small_bed())
            .assert()
            .failure()
            .stderr(predicate::str::contains(expected));
    };
    refused("run.analyses", r#"["networks","msts"]"#, "run.analyses[1]");
    refused(
        "run.analyses",
        r#"["nets"]"#,
        "networks, strong, pdf, mst, correlation, length",
    );
    refused("run.analyze_every", "1e-7", "below one step");
    refused("run.analyze_every", r#""0 steps""#, "\"N steps\"");
    refused("run.mst_every", "0.01", "`mst` is not in run.analyses");
    assert!(
        !root.path().join("refused").exists(),
        "nothing written for a refused scene"
    );
}

/// A frame of the stream whose contact count is damaged (2^62) is refused before anything is
/// allocated, by every command that reads the stream: in the middle (the index names a frame
/// after it) naming its step; as the first and only frame, as a stream with no whole frame.
#[test]
fn a_damaged_contact_count_is_refused_by_every_reader_of_the_stream() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("run");
    run(&out, "0.03", &["0.03"], Observed::Everything);
    let stream = out.join("contacts.bin");
    let pristine = std::fs::read(&stream).unwrap();
    let entries = bnp_analysis::stream::StreamReader::open(&stream)
        .unwrap()
        .entries()
        .to_vec();
    assert!(
        entries.len() >= 3,
        "frames at 0, 0.01, 0.02 and 0.03 cycles"
    );
    let damage = |k: usize| {
        let mut bytes = pristine.clone();
        let at = entries[k].offset as usize + 40;
        bytes[at..at + 8].copy_from_slice(&(1u64 << 62).to_le_bytes());
        std::fs::write(&stream, bytes).unwrap();
    };
    let readers: [&[&str]; 3] = [
        &["analyze", "--every", "1", "--analyses", "networks", "--out"],
        &["analyze", "--at", "0.01", "--out"],
        &["export", "contacts", "--lammps", "--out"],
    ];
    let refused = |expected: &str| {
        for (n, args) in readers.iter().enumerate() {
            let (command, options) = args.split_at(if args[0] == "export" { 2 } else { 1 });
            bnp()
                .args(command)
                .arg(&out)
                .args(options)
                .arg(root.path().join(format!("out{n}-{}", expected.len())))
                .assert()
                .failure()
                .stderr(predicate::str::contains(expected));
        }
    };
    damage(1);
    refused(&format!("(step {}) is damaged", entries[1].step));
    // Only the first frame left, damaged: nothing in the stream is whole.
    damage(0);
    let first_frame_only = &std::fs::read(&stream).unwrap()[..entries[1].offset as usize];
    std::fs::write(&stream, first_frame_only).unwrap();
    std::fs::remove_file(out.join("contacts.index")).unwrap();
    refused("holds no complete frame");
}
