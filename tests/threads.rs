//! `dem` mode gives the same run, bit for bit, on any number of threads: each pair's force is
//! computed on its own and each particle sums its pairs in pair-list order.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// A 0.08-cycle run of the shaken small bed (through the base's first impact on the bed) on
/// `threads` threads, with a snapshot (particles and every contact) at the end.
fn run_on(threads: usize, out: &Path) {
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--cycles", "0.08"])
        .args(["--set", &format!("run.threads={threads}")])
        .args([
            "--set",
            "run.snapshots=[0.08]",
            "--set",
            "run.series_every=0.002",
        ])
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

#[test]
fn one_two_and_four_threads_write_identical_series_and_snapshots() {
    let root = tempfile::tempdir().unwrap();
    let runs: Vec<_> = [1, 2, 4]
        .iter()
        .map(|&threads| {
            let out = root.path().join(format!("threads{threads}"));
            run_on(threads, &out);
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
        series.lines().count() > 40,
        "a series row every 0.002 cycle"
    );
    for (threads, files) in &runs[1..] {
        assert_eq!(files.len(), reference.len());
        for ((name, bytes), (_, expected)) in files.iter().zip(reference) {
            assert!(
                bytes == expected,
                "{} differs between 1 and {threads} threads",
                name.display()
            );
        }
    }
}
