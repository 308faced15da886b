//! Sweeps: expansion of the sweep file (product, zip, seeds, key paths into named species and
//! boundaries), bad files refused naming the key, a failing case recorded while the others
//! finish, `--case K`, the SLURM script, a killed sweep resumed to the uninterrupted one's
//! results, and `collect`.

mod common;

use assert_cmd::Command;
use bnp::sweep::Sweep;
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// The small bed as a sweep's base: `cycles` long, no snapshots, rows every 0.005 cycles,
/// its packing by absolute path; then `sweep`, the body of `[sweep]`.
fn sweep_file(dir: &Path, name: &str, cycles: &str, sweep: &str) -> PathBuf {
    let scene = std::fs::read_to_string(scenes().join("small_bed.toml"))
        .unwrap()
        .replace(
            "file = \"packings/small_bed.csv\"",
            &format!(
                "file = \"{}\"",
                scenes().join("packings/small_bed.csv").display()
            ),
        )
        .replace(
            "cycles = 5.0",
            &format!("cycles = {cycles}\nseries_every = 0.005"),
        )
        .replace("snapshots = [2.0, 5.0]", "snapshots = []");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{scene}\n[sweep]\n{sweep}\n")).unwrap();
    path
}

/// A sweep file of 0.08 cycle whose cases checkpoint every 0.02 cycle (for the killed-case tests).
fn checkpointed_sweep_file(dir: &Path, name: &str, sweep: &str) -> PathBuf {
    let file = sweep_file(dir, name, "0.08", sweep);
    let text = std::fs::read_to_string(&file).unwrap();
    std::fs::write(
        &file,
        text.replace("[run]\n", "[run]\ncheckpoint_every = 0.02\n"),
    )
    .unwrap();
    file
}

fn refused(dir: &Path, sweep: &str) -> String {
    let path = sweep_file(dir, "bad", "0.01", sweep);
    Sweep::read(&path, false).unwrap_err().to_string()
}

fn bnp() -> Command {
    Command::cargo_bin("bnp").unwrap()
}

#[test]
fn a_sweep_expands_as_a_product_or_a_zip_times_the_seeds_with_named_keys() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let product = sweep_file(
        dir.path(),
        "product",
        "0.01",
        "seeds = [1, 2]\n\"vibration.gamma\" = [2.0, 3.0]\n\"species.large.density\" = [10.0, 13.54]",
    );
    let sweep = Sweep::read(&product, false).unwrap();
    assert_eq!(sweep.keys, ["species.large.density", "vibration.gamma"]);
    assert_eq!(sweep.cases.len(), 8);
    assert_eq!(sweep.cases[0].name, "0000_density=10.0_gamma=2.0_seed1");
    assert_eq!(sweep.cases[7].name, "0007_density=13.54_gamma=3.0_seed2");
    assert!(
        sweep.warnings[0].contains("packing_per_seed"),
        "seeds sharing a packing are said"
    );
    let seeds: Vec<u64> = sweep.cases.iter().map(|c| c.seed).collect();
    assert_eq!(seeds, [1, 2, 1, 2, 1, 2, 1, 2]);
    let scene = sweep
        .scene_of(&sweep.cases[5], None)
        .unwrap()
        .checked()
        .unwrap();
    assert_eq!(scene.species[1].density, 13.54);
    assert_eq!(scene.species[0].density, 1.91);
    assert!((scene.vibration.unwrap().gamma_of(1.0) - 2.0).abs() < 1e-12);
    assert_eq!(scene.run.seed, 2);

    let zip = sweep_file(
        dir.path(),
        "zip",
        "0.01",
        "mode = \"zip\"\nseeds = [4]\n[sweep.contact]\nmu = [0.1, 0.2, 0.3]\nkn = [1e5, 2e5, 4e5]",
    );
    let sweep = Sweep::read(&zip, false).unwrap();
    assert_eq!(sweep.keys, ["contact.kn", "contact.mu"]);
    assert_eq!(sweep.cases[0].name, "0000_kn=100000.0_mu=0.1_seed4");
    let pairs: Vec<(f64, f64)> = sweep
        .cases
        .iter()
        .map(|c| {
            let s = sweep.scene_of(c, None).unwrap();
            (s.contact.kn, s.contact.mu)
        })
        .collect();
    assert_eq!(pairs, [(1e5, 0.1), (2e5, 0.2), (4e5, 0.3)]);

    // Keys that end alike are named by their whole paths.
    let alike = sweep_file(
        dir.path(),
        "alike",
        "0.01",
        "\"contact.mu\" = [0.1]\n\"wall.mu\" = [0.2]",
    );
    let sweep = Sweep::read(&alike, false).unwrap();
    assert_eq!(sweep.cases[0].name, "0000_contact.mu=0.1_wall.mu=0.2_seed1");

    let per_seed = sweep_file(
        dir.path(),
        "per_seed",
        "0.01",
        "seeds = [1, 2]\npacking_per_seed = [\"a.csv\", \"b.csv\"]",
    );
    let sweep = Sweep::read(&per_seed, false).unwrap();
    assert!(sweep.warnings.is_empty());
    let packing = sweep.scene_of(&sweep.cases[1], None).unwrap().packing.file;
    assert_eq!(packing, Some(dir.path().join("b.csv")));
}

#[test]
fn a_sweep_addresses_a_boundary_by_its_name() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ramp.toml");
    std::fs::write(
        &path,
        "[run]\nduration = 1\nsnapshots = []\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n\
         [[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n\
         [[boundary]]\nname = \"ramp\"\nshape = \"plane\"\npoint = [9, 0, 0]\nnormal = [-1, 0, 0]\n\
         [sweep]\n\"boundary.ramp.mu\" = [0.1, 0.3]\n\"boundary.floor.motion.omega\" = [0.5]\n",
    )
    .unwrap();
    let sweep = Sweep::read(&path, false).unwrap();
    assert_eq!(
        sweep.keys,
        ["boundary.floor.motion.omega", "boundary.ramp.mu"]
    );
    assert_eq!(sweep.cases.len(), 2);
    let ramp_mu: Vec<Option<f64>> = sweep
        .cases
        .iter()
        .map(|c| sweep.scene_of(c, None).unwrap().boundary[1].mu)
        .collect();
    assert_eq!(ramp_mu, [Some(0.1), Some(0.3)]);
    let scene = sweep.scene_of(&sweep.cases[0], None).unwrap();
    assert_eq!(
        scene.boundary[0].mu, None,
        "the other boundary keeps its law"
    );
    assert_eq!(scene.boundary[0].motion.omega, Some(0.5));
    // A boundary that is not in the scene is refused with the names there are.
    std::fs::write(
        &path,
        std::fs::read_to_string(&path)
            .unwrap()
            .replace("boundary.ramp.mu", "boundary.lid.mu"),
    )
    .unwrap();
    let err = Sweep::read(&path, false).unwrap_err().to_string();
    assert!(
        err.contains("no entry named `lid`") && err.contains("floor, ramp"),
        "{err}"
    );
}

/// A sweep of a one-species scene collects (the rise metrics are empty, not an error), and a
/// plot of a metric no case has is not written, with a warning.
#[test]
fn a_one_species_sweep_collects_and_a_metric_it_lacks_is_not_plotted() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("mono.toml");
    std::fs::write(
        &file,
        "name = \"mono\"\n[run]\ncycles = 0.05\nsnapshots = []\n[container]\ndiameter = 6.0\n\
         [vibration]\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 80\n\
         [sweep]\nprepare = true\n\"vibration.gamma\" = [2.0, 3.0]\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    bnp()
        .args(["sweep", "--quiet", "--out"])
        .arg(&out)
        .arg(&file)
        .assert()
        .success();
    let collect = bnp()
        .args(["sweep", "collect"])
        .arg(&out)
        .args(["--x", "vibration.gamma", "--y", "rise_rate"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&collect.stderr);
    assert!(collect.status.success(), "{stderr}");
    assert!(
        stderr.contains("no case has a value of rise_rate"),
        "{stderr}"
    );
    assert!(!out.join("rise_rate_vs_vibration.gamma.svg").exists());
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows.len(), 3, "{summary}");
    assert!(
        rows[1..].iter().all(|r| r.contains(",finished,")),
        "{summary}"
    );
}

#[test]
fn bad_sweep_files_are_refused_naming_the_key() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        ("\"vibration.gama\" = [1.0, 2.0]", "vibration.gama"),
        ("\"species.huge.count\" = [3]", "no entry named `huge`"),
        ("\"contact.mu\" = []", "`contact.mu` has an empty list"),
        ("\"contact.mu\" = 0.3", "expected a list of values"),
        (
            "mode = \"zip\"\n\"contact.mu\" = [0.1, 0.2]\n\"contact.kn\" = [1e5]",
            "`contact.kn` 1, `contact.mu` 2",
        ),
        ("mode = \"grid\"\n\"contact.mu\" = [0.1]", "sweep.mode"),
        (
            "seeds = [1, 2]\npacking_per_seed = [\"a.csv\"]",
            "1 files for 2 seeds",
        ),
        (
            "prepare = true\nseeds = [1]\npacking_per_seed = [\"a.csv\"]",
            "both given",
        ),
        ("\"contact.mu\" = [0.1, -0.2]", "contact.mu"),
        // Misspelt keys of [sweep] itself are named as such, with what was meant.
        (
            "mdoe = \"zip\"\n\"contact.mu\" = [0.1]",
            "did you mean `mode`?",
        ),
        (
            "seed = [1, 2]\n\"contact.mu\" = [0.1]",
            "did you mean `seeds`? (the values of run.seed",
        ),
    ];
    for (sweep, expected) in cases {
        let message = refused(d, sweep);
        assert!(message.contains(expected), "{sweep}: {message}");
    }
    let values = (0..101)
        .map(|k| format!("{}", 0.1 + k as f64 * 1e-3))
        .collect::<Vec<_>>();
    let many = format!(
        "\"contact.mu\" = [{}]\n\"wall.mu\" = [{}]",
        values.join(", "),
        values.join(", ")
    );
    let message = refused(d, &many);
    assert!(
        message.contains("10201 cases") && message.contains("--yes"),
        "{message}"
    );
    let path = sweep_file(d, "many", "0.01", &many);
    assert_eq!(Sweep::read(&path, true).unwrap().cases.len(), 10201);
    let no_sweep = d.join("plain.toml");
    std::fs::copy(scenes().join("small_bed.toml"), &no_sweep).unwrap();
    let message = Sweep::read(&no_sweep, false).unwrap_err().to_string();
    assert!(message.contains("no [sweep] table"), "{message}");
}

fn table(path: &Path) -> Vec<Vec<String>> {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(path)
        .unwrap()
        .records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect()
}

/// summary.csv without its wall-time column.
fn summary_without_wall_time(dir: &Path) -> Vec<Vec<String>> {
    let rows = table(&dir.join("summary.csv"));
    let wall = rows[0].iter().position(|h| h == "wall_s").unwrap();
    rows.into_iter()
        .map(|mut r| {
            r.remove(wall);
            r
        })
        .collect()
}

#[test]
fn a_failing_case_is_recorded_while_the_others_finish_and_collect_reports_it() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let packing = scenes().join("packings/small_bed.csv");
    let file = sweep_file(
        dir.path(),
        "failing",
        "0.01",
        &format!(
            "seeds = [1, 2, 3]\npacking_per_seed = [\"{0}\", \"missing.csv\", \"{0}\"]",
            packing.display()
        ),
    );
    let out = dir.path().join("out");
    bnp()
        .args(["sweep", "--quiet", "--jobs", "2", "--out"])
        .arg(&out)
        .arg(&file)
        .assert()
        .failure();
    bnp()
        .args(["sweep", "collect"])
        .arg(&out)
        .assert()
        .success();
    let rows = table(&out.join("summary.csv"));
    let col = |name: &str| rows[0].iter().position(|h| h == name).unwrap();
    let (status, error, rate) = (col("status"), col("error"), col("bed_height"));
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[1][status], "finished");
    assert_eq!(rows[2][status], "failed");
    assert_eq!(rows[3][status], "finished");
    assert!(rows[2][error].contains("missing.csv"), "{}", rows[2][error]);
    assert!(rows[2][rate].is_empty() && !rows[1][rate].is_empty());
    assert!(
        out.join("0000_seed1/series.csv").exists() && out.join("0002_seed3/series.csv").exists()
    );
    // A case's directory is not a sweep's: the message says what to give instead.
    let output = bnp()
        .args(["sweep", "collect"])
        .arg(out.join("0000_seed1"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("is not a sweep's output directory"),
        "{stderr}"
    );
}

#[test]
fn case_k_runs_that_case_alone_and_the_slurm_script_runs_it_too() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(
        dir.path(),
        "array",
        "0.01",
        "\"vibration.gamma\" = [2.0, 3.0, 4.0]",
    );
    // A packing named relative to the sweep file: the copy the tasks read still finds it.
    let packing = scenes().join("packings/small_bed.csv");
    std::fs::copy(&packing, dir.path().join("bed.csv")).unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains(&packing.display().to_string()));
    std::fs::write(
        &file,
        text.replace(&packing.display().to_string(), "bed.csv"),
    )
    .unwrap();
    // A directory with a space and a quote in its name: the script quotes every path.
    let out = dir.path().join("out dir's");
    bnp()
        .args(["sweep", "--quiet", "--case", "1", "--out"])
        .arg(&out)
        .arg(&file)
        .assert()
        .success();
    let dirs = |out: &Path| -> Vec<String> {
        let mut d: Vec<String> = std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| n.starts_with("000"))
            .collect();
        d.sort();
        d
    };
    assert_eq!(dirs(&out), ["0001_gamma=3.0_seed1"]);
    bnp()
        .args(["sweep", "--quiet", "--case", "3", "--out"])
        .arg(&out)
        .arg(&file)
        .assert()
        .failure()
        .stderr(predicates::str::contains("cases 0 to 2"));

    bnp()
        .args(["sweep", "--slurm", "--out"])
        .arg(&out)
        .arg(&file)
        .assert()
        .success();
    let script = std::fs::read_to_string(out.join("sweep.slurm")).unwrap();
    assert!(script.starts_with("#!/bin/bash\n"));
    assert!(script.contains("#SBATCH --array=0-2\n"), "{script}");
    // --mem from the largest case's estimate: 1501 spheres at 3 kB and the program's 256 MiB.
    let mem = 256 + (1501.0 * 3e3 / 1048576.0f64).ceil() as u64;
    assert!(
        script.contains(&format!("#SBATCH --mem={mem}M\n")),
        "{script}"
    );
    let abs_out = std::path::absolute(&out).unwrap();
    let word = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', "'\\''"));
    assert!(
        script.contains(&format!(
            "{} sweep {} --out {} --case \"$SLURM_ARRAY_TASK_ID\"",
            word(&abs_out.join("bnp")),
            word(&abs_out.join("sweep.toml")),
            word(&abs_out)
        )),
        "the sweep's own binary and copy of the file: {script}"
    );
    assert!(script.contains(&format!(
        "#SBATCH --output=\"{}/slurm-%A_%a.out\"",
        abs_out.display()
    )));
    // The sweep file edited after submitting changes no task: they read the copy.
    std::fs::write(&file, "garbage").unwrap();
    // What a SLURM array task does: the script with its task id runs that case.
    let ran = std::process::Command::new("bash")
        .arg(out.join("sweep.slurm"))
        .env("SLURM_ARRAY_TASK_ID", "2")
        .output()
        .unwrap();
    assert!(
        ran.status.success(),
        "{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    assert_eq!(dirs(&out), ["0001_gamma=3.0_seed1", "0002_gamma=4.0_seed1"]);
}

/// A case that is started afresh (its directory holds a run without a checkpoint: killed
/// before its first one) stages the new run beside the old; killed again, the next call
/// resumes the staged run from its checkpoint instead of starting a third time, and `--case`
/// says so.
#[test]
fn a_case_killed_twice_resumes_from_the_staged_run_s_checkpoint() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let file = checkpointed_sweep_file(dir.path(), "twice", "\"vibration.gamma\" = [3.0]");
    let (whole, out) = (dir.path().join("whole"), dir.path().join("killed"));
    bnp()
        .args(["sweep", "--quiet", "--out"])
        .arg(&whole)
        .arg(&file)
        .assert()
        .success();
    let case = "0000_gamma=3.0_seed1";
    let spawn = || {
        std::process::Command::new(assert_cmd::cargo::cargo_bin("bnp"))
            .args(["sweep", "--quiet", "--case", "0", "--out"])
            .arg(&out)
            .arg(&file)
            .spawn()
            .unwrap()
    };
    // The first call killed once it has rows; its checkpoint removed, as if it had been
    // killed before the first one.
    let mut first = spawn();
    let series = out.join(case).join("series.csv");
    common::wait_while_running(&mut first, "rows of the case", || {
        std::fs::read_to_string(&series).map_or(0, |s| s.lines().count()) >= 3
    });
    first.kill().unwrap();
    first.wait().unwrap();
    let _ = std::fs::remove_file(out.join(case).join("checkpoint.bin"));
    // The second call starts the case afresh in CASE.overwrite-partial; killed past its
    // second checkpoint there.
    let staged = out.join(format!("{case}.overwrite-partial"));
    let mut second = spawn();
    common::wait_for_rows_past_the_second_checkpoint(
        &mut second,
        &staged.join("checkpoint.bin"),
        &staged.join("series.csv"),
    );
    second.kill().unwrap();
    second.wait().unwrap();
    // The third resumes the staged run and puts it in place.
    let output = bnp()
        .args(["sweep", "--case", "0", "--out"])
        .arg(&out)
        .arg(&file)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!("case {case}: finished in"))
            && stdout.contains("resumed from its checkpoint at t = "),
        "{stdout}"
    );
    assert!(!staged.exists(), "the staged run was put in place");
    assert_eq!(
        std::fs::read(whole.join(case).join("series.csv")).unwrap(),
        std::fs::read(&series).unwrap(),
        "bitwise the uninterrupted case's"
    );
}

#[test]
fn a_killed_sweep_resumes_its_interrupted_case_and_skips_the_finished_one() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let file = checkpointed_sweep_file(dir.path(), "resumed", "\"vibration.gamma\" = [2.0, 3.0]");
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));
    bnp()
        .args(["sweep", "--quiet", "--jobs", "1", "--out"])
        .arg(&whole)
        .arg(&file)
        .assert()
        .success();

    // Case 0 to its end; case 1 killed after its second checkpoint.
    bnp()
        .args(["sweep", "--quiet", "--case", "0", "--out"])
        .arg(&killed)
        .arg(&file)
        .assert()
        .success();
    let finished_series = killed.join("0000_gamma=2.0_seed1/series.csv");
    let finished_at = std::fs::metadata(&finished_series)
        .unwrap()
        .modified()
        .unwrap();
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("bnp"))
        .args(["sweep", "--quiet", "--case", "1", "--out"])
        .arg(&killed)
        .arg(&file)
        .spawn()
        .unwrap();
    let checkpoint = killed.join("0001_gamma=3.0_seed1/checkpoint.bin");
    common::wait_for_rows_past_the_second_checkpoint(
        &mut child,
        &checkpoint,
        &killed.join("0001_gamma=3.0_seed1/series.csv"),
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        bnp::sweep::read_status(&killed, &Sweep::read(&file, false).unwrap().cases[1]).is_none(),
        "the case was killed before it ended"
    );

    bnp()
        .args(["sweep", "--jobs", "2", "--out"])
        .arg(&killed)
        .arg(&file)
        .assert()
        .success()
        .stdout(predicates::str::contains("1 cases finished, 1 skipped"));
    assert_eq!(
        std::fs::metadata(&finished_series)
            .unwrap()
            .modified()
            .unwrap(),
        finished_at,
        "the finished case is left as it was"
    );
    for case in ["0000_gamma=2.0_seed1", "0001_gamma=3.0_seed1"] {
        assert_eq!(
            std::fs::read(whole.join(case).join("series.csv")).unwrap(),
            std::fs::read(killed.join(case).join("series.csv")).unwrap(),
            "{case}: bitwise the uninterrupted sweep's"
        );
    }
    for out in [&whole, &killed] {
        bnp().args(["sweep", "collect"]).arg(out).assert().success();
    }
    let summary = summary_without_wall_time(&whole);
    assert_eq!(summary, summary_without_wall_time(&killed));
    assert_eq!(summary.len(), 3);
}
