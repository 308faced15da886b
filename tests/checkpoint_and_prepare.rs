//! Checkpoint and resume through the binary (SIGKILL mid-run), damaged checkpoints, and bed
//! preparation.

mod common;
use assert_cmd::Command;
use bnp::engine::Engine;
use predicates::prelude::*;
use std::path::{Path, PathBuf};

fn small_bed() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml")
}

fn run_args(out: &Path, cycles: &str) -> Vec<String> {
    [
        "run",
        "--quiet",
        "--cycles",
        cycles,
        "--set",
        "run.snapshots=[0.1,0.35]",
        "--set",
        "run.analyze_every=0.01",
        "--set",
        r#"run.analyses=["networks","strong","pdf","correlation"]"#,
        "--set",
        "run.contacts_every=1000",
        "--set",
        "run.frames_every=0.01",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .chain([small_bed().display().to_string()])
    .collect()
}

fn file(path: PathBuf) -> Vec<u8> {
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_killed_run_resumes_to_the_same_bits_as_an_uninterrupted_one() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));
    Command::cargo_bin("bnp")
        .unwrap()
        .args(run_args(&whole, "0.4"))
        .assert()
        .success();

    let mut args = run_args(&killed, "0.4");
    args.extend(["--checkpoint-every".into(), "0.05".into()]);
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("bnp"))
        .args(&args)
        .spawn()
        .unwrap();
    let checkpoint = killed.join("checkpoint.bin");
    // Kill after the second checkpoint, so rows past it must be dropped on resume.
    common::wait_for_rows_past_the_second_checkpoint(
        &mut child,
        &checkpoint,
        &killed.join("series.csv"),
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !killed.join("snapshots/particles_0.350.csv").exists(),
        "the run must be killed before it ends"
    );

    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--resume"])
        .arg(&killed)
        .assert()
        .success();
    let whole_series = String::from_utf8(file(whole.join("series.csv"))).unwrap();
    let resumed_series = String::from_utf8(file(killed.join("series.csv"))).unwrap();
    let times: Vec<&str> = resumed_series
        .lines()
        .map(|l| l.split(',').next().unwrap())
        .collect();
    let mut unique = times.clone();
    unique.dedup();
    assert_eq!(times.len(), unique.len(), "no duplicated rows");
    assert_eq!(
        whole_series, resumed_series,
        "series.csv has no gap or duplicate and equals the uninterrupted one"
    );
    // The in-run analysis (but its wall times) and the contact stream resume as the series do.
    let without_wall_time = |path: PathBuf| -> Vec<String> {
        String::from_utf8(file(path))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').map_or(l, |(rest, _)| rest).to_string())
            .collect()
    };
    let frames = bnp::output::FrameFile::open(&whole).unwrap();
    assert_eq!(
        frames.len(),
        41,
        "the view's frames at t = 0 and every 0.01 cycle"
    );
    let rows = without_wall_time(whole.join("analysis.csv"));
    assert_eq!(rows.len(), 41, "a header and a row every 0.01 cycle");
    assert_eq!(rows, without_wall_time(killed.join("analysis.csv")));
    for name in [
        "analysis_correlation.csv",
        "contacts.bin",
        "contacts.index",
        "frames.bin",
        "frames.index",
    ] {
        assert_eq!(
            file(whole.join(name)),
            file(killed.join(name)),
            "{name} bitwise equal"
        );
    }
    for name in [
        "particles_0.100.csv",
        "contacts_0.100.csv",
        "particles_0.350.csv",
        "contacts_0.350.csv",
    ] {
        assert_eq!(
            file(whole.join("snapshots").join(name)),
            file(killed.join("snapshots").join(name)),
            "{name} bitwise equal"
        );
    }
}

#[test]
fn a_damaged_checkpoint_is_refused_and_never_used() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut args = run_args(&run, "0.05");
    args.extend(["--checkpoint-every".into(), "0.02".into()]);
    Command::cargo_bin("bnp")
        .unwrap()
        .args(&args)
        .assert()
        .success();
    let checkpoint = run.join("checkpoint.bin");
    let good = file(checkpoint.clone());
    let series_before = file(run.join("series.csv"));

    std::fs::write(&checkpoint, &good[..good.len() / 2]).unwrap();
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--resume"])
        .arg(&run)
        .assert()
        .failure()
        .stderr(
            predicate::str::contains("checkpoint.bin is unusable")
                .and(predicate::str::contains("truncated")),
        );
    let mut flipped = good.clone();
    flipped[100] ^= 0x10;
    std::fs::write(&checkpoint, &flipped).unwrap();
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--resume"])
        .arg(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("checksum mismatch"));
    std::fs::write(&checkpoint, b"not a checkpoint at all").unwrap();
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--resume"])
        .arg(&run)
        .assert()
        .failure()
        .stderr(predicate::str::contains("bad header"));
    assert_eq!(
        series_before,
        file(run.join("series.csv")),
        "a refused resume touches nothing"
    );
}

/// `bnp prepare` reports a `[[boundary]]` bed's packing fraction too: the same cylinder as a
/// `[[boundary]]` (a tube on a floor plane) and as the paper's container, the same bed, give
/// the same fraction (the boundaries' space counted on a grid, the cylinder's analytic).
#[test]
fn prepare_reports_the_packing_fraction_of_a_boundary_bed_as_of_the_cylinder() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let species = "[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 150\n";
    let scenes = [
        ("paper", "[container]\ndiameter = 5.0\n".to_string()),
        (
            "boundary",
            "[[boundary]]\nname = \"floor\"\nshape = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n\
             [[boundary]]\nname = \"tube\"\nshape = \"cylinder\"\ncenter = [0, 0, 20]\naxis = [0, 0, 1]\nradius = 2.5\nlength = 40\n"
                .to_string(),
        ),
    ];
    let fraction = |(name, container): &(&str, String)| -> f64 {
        let scene = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &scene,
            format!(
                "name = \"{name}\"\n[run]\nduration = 1.0\nsnapshots = []\n{container}{species}"
            ),
        )
        .unwrap();
        Command::cargo_bin("bnp")
            .unwrap()
            .arg("prepare")
            .arg(&scene)
            .arg("--out")
            .arg(dir.path().join(format!("{name}.csv")))
            .args(["--seed", "2", "--compact-amplitude", "0", "--quiet"])
            .assert()
            .success();
        let report =
            std::fs::read_to_string(dir.path().join(format!("{name}.prepare.toml"))).unwrap();
        let line = report
            .lines()
            .find(|l| l.starts_with("packing_fraction = "))
            .unwrap_or_else(|| panic!("{name}: no packing fraction in\n{report}"));
        line["packing_fraction = ".len()..].parse().unwrap()
    };
    let (paper, boundary) = (fraction(&scenes[0]), fraction(&scenes[1]));
    println!("packing fraction: paper's cylinder {paper:.4}, as [[boundary]] {boundary:.4}");
    assert!(paper > 0.45 && paper < 0.65, "{paper}");
    assert!(
        (boundary / paper - 1.0).abs() < 0.02,
        "[[boundary]] {boundary} against the cylinder's {paper}"
    );
}

#[test]
fn prepare_gives_a_valid_settled_reproducible_bed() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("tiny.toml");
    std::fs::write(
        &scene,
        "name = \"tiny\"\n[container]\ndiameter = 5.0\n[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 120\n\
         [[species]]\nname = \"large\"\ndiameter = 3.16\ndensity = 13.54\ncount = 1\n[packing]\nfile = \"tiny.csv\"\n",
    )
    .unwrap();
    let prepare = |out: &Path| {
        let assert = Command::cargo_bin("bnp")
            .unwrap()
            .arg("prepare")
            .arg(&scene)
            .arg("--out")
            .arg(out)
            .args(["--seed", "4"])
            .assert()
            .success();
        String::from_utf8_lossy(&assert.get_output().stdout).to_string()
    };
    let report = prepare(&dir.path().join("tiny.csv"));
    assert!(
        report.contains("vibrated")
            && report.contains("packing fraction")
            && report.contains("coordination"),
        "{report}"
    );
    prepare(&dir.path().join("again.csv"));
    assert_eq!(
        file(dir.path().join("tiny.csv")),
        file(dir.path().join("again.csv")),
        "a fixed seed reproduces the bed"
    );

    // The bed validates (no overlap above the tolerance, inside the container) and is at rest.
    let loaded = bnp::scene::load_scene(&scene, &[]).expect("the prepared packing validates");
    let large = loaded
        .particles
        .iter()
        .find(|p| &*p.species == "large")
        .unwrap();
    let off_axis = large.position.x.hypot(large.position.y);
    assert!(
        large.position.z < 1.6 && off_axis < 0.5,
        "large sphere at the bottom near the axis: z {}, r {off_axis}",
        large.position.z
    );
    // A packing carries no tangential springs, so a reloaded bed shifts a little as friction
    // takes up the load again; it must stay put (a stable packing), not flow.
    let mut engine = bnp::engine::DemEngine::new(&loaded);
    let start = engine.particles().position.clone();
    for _ in 0..(2.0 / engine.dt()) as usize {
        engine.step().unwrap();
    }
    let moved = start
        .iter()
        .zip(&engine.particles().position)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    println!("largest displacement over 2 t0 after reloading: {moved:.2e} d0");
    assert!(
        moved < 5e-3,
        "the bed is stable: largest displacement {moved}"
    );
}

#[test]
fn runs_write_plots_and_vtk_files_that_parse() {
    let _one_at_a_time = common::multi_threaded();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    Command::cargo_bin("bnp")
        .unwrap()
        .args(run_args(&run, "0.4"))
        .assert()
        .success()
        .stdout(predicate::str::contains("4 plots"));
    for plot in ["rise.svg", "cycle.svg", "coordination.svg", "networks.svg"] {
        let text = std::fs::read_to_string(run.join("plots").join(plot)).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("<polyline") && text.len() > 5000,
            "{plot} has curves"
        );
    }
    let rise = std::fs::read_to_string(run.join("plots/rise.svg")).unwrap();
    assert!(rise.contains("large sphere") && rise.contains("cycles"));

    // A still scene of three species: plotted against t0, its curves named by species.
    std::fs::write(
        dir.path().join("three.csv"),
        "id,species,x,y,z,radius\n1,small,0,0,0.5,0.5\n2,medium,2,0,0.75,0.75\n3,big,-3,0,1.5,1.5\n",
    )
    .unwrap();
    let still = dir.path().join("three.toml");
    std::fs::write(
        &still,
        "name = \"three\"\n[run]\nduration = 0.2\nsnapshots = []\n\
         [[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n\
         [[species]]\nname = \"medium\"\ndiameter = 1.5\ndensity = 1.91\ncount = 1\n\
         [[species]]\nname = \"big\"\ndiameter = 3.0\ndensity = 1.91\ncount = 1\n\
         [packing]\nfile = \"three.csv\"\n",
    )
    .unwrap();
    let still_run = dir.path().join("still");
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--out"])
        .arg(&still_run)
        .arg(&still)
        .assert()
        .success();
    let rise = std::fs::read_to_string(still_run.join("plots/rise.svg")).unwrap();
    assert!(
        rise.contains("big (largest species)") && rise.contains("t / t0"),
        "named by species, against t0"
    );
    assert!(!rise.contains("large sphere") && !rise.contains("cycles"));

    // Overlaying two runs.
    let out = dir.path().join("compare");
    Command::cargo_bin("bnp")
        .unwrap()
        .arg("plot")
        .arg(&run)
        .arg(&run)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    assert!(
        std::fs::read_to_string(out.join("rise.svg"))
            .unwrap()
            .matches("<polyline")
            .count()
            >= 3
    );

    use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, VertexNumbers};
    let particles = vtkio::Vtk::import(run.join("snapshots/particles_0.100.vtp"))
        .expect("particles VTK parses");
    let DataSet::PolyData { pieces, .. } = particles.data else {
        panic!("PolyData expected")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("inline piece")
    };
    assert_eq!(piece.num_points(), 1501);
    let names: Vec<&str> = piece.data.point.iter().map(Attribute::name).collect();
    assert_eq!(names, ["radius", "velocity", "species", "id"]);

    let contacts =
        vtkio::Vtk::import(run.join("snapshots/contacts_0.100.vtp")).expect("contacts VTK parses");
    let DataSet::PolyData { pieces, .. } = contacts.data else {
        panic!("PolyData expected")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("inline piece")
    };
    let csv_contacts = std::fs::read_to_string(run.join("snapshots/contacts_0.100.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    let Some(VertexNumbers::XML { offsets, .. }) = &piece.lines else {
        panic!("lines expected")
    };
    assert_eq!(offsets.len(), csv_contacts, "one line per contact");
    let Attribute::DataArray(fn_array) = &piece.data.cell[0] else {
        panic!("fn array")
    };
    assert_eq!(fn_array.name, "fn");
    let IOBuffer::F64(values) = &fn_array.data else {
        panic!("f64 forces")
    };
    assert_eq!(values.len(), csv_contacts);
    let pvd = std::fs::read_to_string(run.join("snapshots/contacts.pvd")).unwrap();
    assert!(pvd.contains("contacts_0.100.vtp") && pvd.contains("contacts_0.350.vtp"));

    // The container where it was: the base's square and the wall's tube, as triangles, each
    // vertex of the tube at the wall's radius and the base's at its height then.
    let boundaries = vtkio::Vtk::import(run.join("snapshots/boundaries_0.100.vtp"))
        .expect("boundaries VTK parses");
    let DataSet::PolyData { pieces, .. } = boundaries.data else {
        panic!("PolyData expected")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("inline piece")
    };
    let IOBuffer::F64(points) = &piece.points else {
        panic!("f64 points")
    };
    let vertices: Vec<&[f64]> = points.chunks(3).collect();
    let (base, wall) = vertices.split_at(4);
    // At cycle 0.1 the base is at A sin(0.2 pi) (Table I's A = 7.5, to the snapshot's step).
    let base_z = 7.5 * (0.2 * std::f64::consts::PI).sin();
    assert!(
        base.iter().all(|p| (p[2] - base_z).abs() < 0.01),
        "{base:?} vs {base_z}"
    );
    assert!(wall.iter().all(|p| (p[0].hypot(p[1]) - 6.125).abs() < 1e-9));
    let pvd = std::fs::read_to_string(run.join("snapshots/boundaries.pvd")).unwrap();
    assert!(pvd.contains("boundaries_0.100.vtp") && pvd.contains("boundaries_0.350.vtp"));
}

#[test]
fn an_impulse_run_resumes_from_its_checkpoint() {
    let _one_at_a_time = common::multi_threaded();
    // rapier's warm-start impulses are not checkpointed, so the resumed run only stays close
    // to the uninterrupted one: resumed at cycle 0.02, while the base drives into the bed, the
    // bed's centre of mass is 0.03 d0 off a hundredth of a cycle later.
    let dir = tempfile::tempdir().unwrap();
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    let run = |out: &Path, cycles: &str, extra: &[&str]| {
        Command::cargo_bin("bnp")
            .unwrap()
            .args([
                "run",
                "--quiet",
                "--cycles",
                cycles,
                "--set",
                "run.mode=impulse",
            ])
            .args(["--set", "run.snapshots=[]", "--out"])
            .arg(out)
            .args(extra)
            .arg(small_bed())
            .assert()
            .success();
    };
    run(&whole, "0.03", &[]);
    run(&parts, "0.02", &["--checkpoint-every", "0.01"]);
    Command::cargo_bin("bnp")
        .unwrap()
        .args(["run", "--quiet", "--cycles", "0.03", "--resume"])
        .arg(&parts)
        .assert()
        .success();
    let last_row = |dir: &Path| -> Vec<f64> {
        let series = String::from_utf8(file(dir.join("series.csv"))).unwrap();
        let times: Vec<&str> = series
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        let mut unique = times.clone();
        unique.dedup();
        assert_eq!(times.len(), unique.len(), "no duplicated rows");
        let last = series.lines().last().unwrap();
        last.split(',')
            .map(|v| v.parse().unwrap_or(f64::NAN))
            .collect()
    };
    let (a, b) = (last_row(&whole), last_row(&parts));
    // Columns: t, cycle, base_z, large_z, large_vz, small_com_z, ...
    assert_eq!(a[0], b[0], "both end at the same time");
    println!("small COM z: uninterrupted {}, resumed {}", a[5], b[5]);
    assert!((a[5] - b[5]).abs() < 0.1, "small COM {} vs {}", a[5], b[5]);
    assert!((a[3] - b[3]).abs() < 0.1, "large z {} vs {}", a[3], b[3]);
}

/// A scene of `species` (TOML tables) inside `boundaries`, for the lattice tests.
fn lattice_scene(species: &str, boundaries: &str) -> bnp::scene::Scene {
    bnp::scene::Scene::from_toml(&format!(
        "name = \"lattice\"\n[run]\nduration = 1.0\nsnapshots = []\n{species}{boundaries}"
    ))
    .unwrap()
}

/// Issue 29 item 3: every site was spaced by the largest diameter, so this bidisperse drum
/// (11% of its volume) was refused ("the boundaries hold 268 of the 330 particles").
#[test]
fn the_lattice_fills_a_bidisperse_drum_by_each_species_size_in_every_layout() {
    let drum = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/boundaries/drum.toml"),
    )
    .unwrap();
    let boundaries = &drum[drum.find("[[boundary]]").unwrap()..drum.find("[packing]").unwrap()];
    let scene = lattice_scene(
        "[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 300\n\
         [[species]]\nname = \"big\"\ndiameter = 1.5\ndensity = 1.91\ncount = 30\n",
        boundaries,
    );
    for layout in ["large-bottom", "layered", "mixed"] {
        let bed = bnp::prepare::lattice_bed_with(&scene, 1, layout.parse().unwrap())
            .unwrap_or_else(|e| panic!("{layout}: {e}"));
        let count = |name: &str| bed.iter().filter(|p| *p.species == *name).count();
        assert_eq!((count("small"), count("big")), (300, 30), "{layout}");
        // With no lone large sphere, large-bottom stacks the species from the largest up;
        // layered keeps the scene's order (small first, so at the bottom).
        let mean_z = |name: &str| {
            bed.iter()
                .filter(|p| *p.species == *name)
                .map(|p| p.position.z)
                .sum::<f64>()
                / count(name) as f64
        };
        match layout {
            "large-bottom" => assert!(mean_z("big") < mean_z("small"), "{layout}"),
            "layered" => assert!(mean_z("big") > mean_z("small"), "{layout}"),
            _ => {}
        }
        // Inside the drum and no two overlapping: the scene's own validation.
        bnp::scene::LoadedScene::from_parts(scene.clone(), bed)
            .unwrap_or_else(|e| panic!("{layout}: the lattice does not validate: {e}"));
    }
}

/// A closed 10 d0 cube: the paper's loose lattice holds about 650 unit spheres, so 800 need
/// the compact one; 900 are more than even that holds and are refused with the count.
#[test]
fn a_bed_beyond_the_loose_lattice_takes_the_compact_one_and_beyond_that_is_refused() {
    let cube =
        "[[boundary]]\nname = \"box\"\nshape = \"box\"\ncenter = [0, 0, 5]\nsize = [10, 10, 10]\n";
    let species = |n: usize| {
        format!("[[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = {n}\n")
    };
    let height = |n: usize| {
        let scene = lattice_scene(&species(n), cube);
        let bed = bnp::prepare::lattice_bed(&scene, 1).map(|bed| {
            let top = bed.iter().map(|p| p.position.z).fold(0.0, f64::max);
            bnp::scene::LoadedScene::from_parts(scene, bed).expect("the lattice validates");
            top
        });
        bed
    };
    // The loose lattice's layers are 1.05 d0 apart, the compact one's 1.05 / sqrt 2, the
    // first 0.52 d0 (a radius and the gap) above the floor.
    let on_layers = |top: f64, pitch: f64| {
        let layers = (top - 0.52) / pitch;
        (layers - layers.round()).abs() < 1e-9
    };
    let compact_pitch = 1.05 / std::f64::consts::SQRT_2;
    let loose = height(300).unwrap();
    assert!(
        on_layers(loose, 1.05) && !on_layers(loose, compact_pitch),
        "{loose}"
    );
    let compact = height(800).unwrap();
    assert!(
        on_layers(compact, compact_pitch) && !on_layers(compact, 1.05),
        "{compact}"
    );
    let refused = height(900).unwrap_err().to_string();
    assert!(
        refused.contains("hold 870 of the 900") && refused.contains("compact lattice"),
        "{refused}"
    );
}
