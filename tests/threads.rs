//! A run is the same, bit for bit, on any number of threads: in `dem` mode each particle sums
//! its pairs in pair-list order whatever domain computes them; in `impulse` mode rapier's
//! parallel solver is deterministic.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// A run of the shaken small bed in `mode` for `cycles` on `threads` threads, a series row
/// every 0.002 cycle and a snapshot (particles and every contact) at the end.
fn run_on(mode: &str, cycles: f64, threads: usize, out: &Path) {
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--cycles", &cycles.to_string()])
        .args(["--set", &format!("run.mode=\"{mode}\"")])
        .args(["--set", &format!("run.threads={threads}")])
        .args(["--set", &format!("run.snapshots=[{cycles}]")])
        .args(["--set", "run.series_every=0.002"])
        .arg("--out")
        .arg(out)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml"))
        .assert()
        .success();
}

/// Every output file of a run, by name, with its bytes.
fn outputs(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = vec![dir.join("series.csv")];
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
    let root = tempfile::tempdir().unwrap();
    let runs: Vec<_> = [1, 2, 4]
        .iter()
        .map(|&threads| {
            let out = root.path().join(format!("threads{threads}"));
            run_on(mode, cycles, threads, &out);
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
}

/// Through the base's first impact on the bed.
#[test]
fn dem_on_one_two_and_four_threads_writes_identical_series_and_snapshots() {
    assert_same_on_any_thread_count("dem", 0.08);
}

#[test]
fn impulse_on_one_two_and_four_threads_writes_identical_series_and_snapshots() {
    assert_same_on_any_thread_count("impulse", 0.3);
}
