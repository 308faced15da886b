//! A run is the same, bit for bit, on any number of threads: in `dem` mode each particle sums
//! its pairs in pair-list order whatever domain computes them; in `impulse` mode rapier's
//! parallel solver is deterministic.

mod common;

use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// A run of `scene` (the shaken small bed unless given) in `mode` for `cycles` on `threads`
/// threads, a series row every 0.002 cycle and a snapshot (particles and every contact) at the
/// end, with the scene keys `sets` besides.
fn run_on(scene: &str, mode: &str, cycles: f64, threads: usize, sets: &[&str], out: &Path) {
    let mut command = Command::cargo_bin("bnp").unwrap();
    command
        .args(["run", "--quiet", "--cycles", &cycles.to_string()])
        .args(["--set", &format!("run.mode=\"{mode}\"")])
        .args(["--set", &format!("run.threads={threads}")])
        .args(["--set", &format!("run.snapshots=[{cycles}]")])
        .args(["--set", "run.series_every=0.002"]);
    for set in sets {
        command.args(["--set", set]);
    }
    command
        .arg("--out")
        .arg(out)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join(scene))
        .assert()
        .success();
}

/// Every output file of a run, by name, with its bytes (the contact stream where it has one).
fn outputs(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = vec![dir.join("series.csv")];
    for stream in ["contacts.bin", "contacts.index"] {
        if dir.join(stream).exists() {
            files.push(dir.join(stream));
        }
    }
    let mut snapshots: Vec<PathBuf> = std::fs::read_dir(dir.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    snapshots.sort();
    files.extend(snapshots);
    files
        .into_iter()
        .map(|f| {
            let bytes = std::fs::read(&f).unwrap();
            (f.strip_prefix(dir).unwrap().to_path_buf(), bytes)
        })
        .collect()
}

/// Runs of `mode` for `cycles` on 1, 2 and 4 threads write the same bytes in every file.
fn assert_same_on_any_thread_count(mode: &str, cycles: f64) {
    assert_scene_same_on_any_thread_count("scenes/small_bed.toml", mode, cycles, &[]);
}

/// The same for `scene` with the keys `sets`; returns the names of the files compared.
fn assert_scene_same_on_any_thread_count(
    scene: &str,
    mode: &str,
    cycles: f64,
    sets: &[&str],
) -> Vec<PathBuf> {
    let root = tempfile::tempdir().unwrap();
    let runs: Vec<_> = [1, 2, 4]
        .iter()
        .map(|&threads| {
            let out = root.path().join(format!("threads{threads}"));
            run_on(scene, mode, cycles, threads, sets, &out);
            (threads, outputs(&out))
        })
        .collect();
    let (_, reference) = &runs[0];
    assert!(
        reference.len() >= 3,
        "series, particles and contacts snapshots written"
    );
    let series = String::from_utf8(reference[0].1.clone()).unwrap();
    assert!(
        series.lines().count() as f64 > cycles / 0.002,
        "a series row every 0.002 cycle"
    );
    for (threads, files) in &runs[1..] {
        assert_eq!(files.len(), reference.len());
        for ((name, bytes), (_, expected)) in files.iter().zip(reference) {
            assert!(
                bytes == expected,
                "{mode}: {} differs between 1 and {threads} threads",
                name.display()
            );
        }
    }
    reference.iter().map(|(name, _)| name.clone()).collect()
}

/// Through the base's first impact on the bed.
#[test]
fn dem_on_one_two_and_four_threads_writes_identical_series_and_snapshots() {
    let _one_at_a_time = common::multi_threaded();
    assert_same_on_any_thread_count("dem", 0.08);
}

#[test]
fn impulse_on_one_two_and_four_threads_writes_identical_series_and_snapshots() {
    let _one_at_a_time = common::multi_threaded();
    assert_same_on_any_thread_count("impulse", 0.3);
}

/// A `[[boundary]]` scene (the box shaker: the box's six faces, its own sine), through the
/// base's first impact.
#[test]
fn a_boundary_scene_is_the_same_on_any_thread_count() {
    let _one_at_a_time = common::multi_threaded();
    assert_scene_same_on_any_thread_count(
        "scenes/boundaries/box_shaker_3801.toml",
        "dem",
        0.02,
        &[],
    );
}

/// The contact stream (every contact every 20 steps), byte for byte.
#[test]
fn the_contact_stream_is_the_same_on_any_thread_count() {
    let _one_at_a_time = common::multi_threaded();
    let files = assert_scene_same_on_any_thread_count(
        "scenes/small_bed.toml",
        "dem",
        0.02,
        &["run.contacts_every=20"],
    );
    assert!(
        files.iter().any(|f| f.ends_with("contacts.bin")),
        "{files:?}"
    );
}
