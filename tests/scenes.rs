//! Every committed scene loads, validates its packing, and runs in both modes.

mod common;
use bnp::engine::{build_engine, DemEngine, Engine};
use bnp::scene::load_scene;
use std::path::Path;

/// The scene files of `scenes/<folder>`, sorted.
fn scene_files(folder: &str) -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(folder);
    let mut scenes: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    scenes
}

/// Loads each scene and runs 100 dem steps, no contact deeper than 0.25 d0.
fn each_runs_100_steps(scenes: &[std::path::PathBuf]) {
    for path in scenes {
        let loaded = load_scene(path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut engine = DemEngine::new(&loaded);
        for _ in 0..100 {
            engine
                .step()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
        // The base starts at A omega = 5 d0/t0 under a bed at rest; the large sphere on it
        // (m = 223.7) then overlaps the base by up to v / sqrt(kn/m) = 0.17 d0.
        assert!(
            engine.summary().max_overlap < 0.25,
            "{}: overlap {}",
            path.display(),
            engine.summary().max_overlap
        );
        println!(
            "{}: {} particles, dt {:e}, 100 steps",
            path.display(),
            engine.particles().len(),
            engine.dt()
        );
    }
}

#[test]
fn every_committed_scene_loads_and_runs_100_steps() {
    let scenes = scene_files("");
    assert!(scenes.len() >= 15, "the per-figure scenes are committed");
    each_runs_100_steps(&scenes);
}

#[test]
fn every_committed_scene_runs_in_impulse_mode() {
    for path in scene_files("").into_iter().chain(scene_files("boundaries")) {
        let impulse = load_scene(&path, &["run.mode=\"impulse\"".into()]);
        // Particles leave through a sink in dem mode only.
        let has_sink = load_scene(&path, &[])
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .scene
            .sink
            .is_some();
        if has_sink {
            let e = match impulse {
                Ok(_) => panic!("a sink is refused in impulse mode"),
                Err(e) => e.to_string(),
            };
            assert!(e.contains("sink") && e.contains("dem"), "{e}");
            continue;
        }
        let loaded = impulse.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut engine = build_engine(&loaded);
        for _ in 0..10 {
            engine
                .step()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
        let s = engine.summary();
        println!(
            "{}: dt {:e}, {} contacts, max overlap {:.3e}",
            path.display(),
            engine.dt(),
            s.particle_contacts,
            s.max_overlap
        );
        assert!(s.particle_contacts > 0 && s.max_overlap < 0.25);
    }
}

fn small_bed_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml")
}

/// The error of reading the small bed with `overrides`.
fn refusal(overrides: &[&str]) -> String {
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    bnp::scene::read_scene(&small_bed_path(), &overrides)
        .map(|_| ())
        .expect_err("refused")
        .to_string()
}

#[test]
fn key_paths_address_a_species_by_name_and_name_the_key_when_wrong() {
    let set = |o: &str| bnp::scene::read_scene(&small_bed_path(), &[o.to_string()]).unwrap();
    let scene = set("species.large.density=10.5");
    assert_eq!(scene.species[1].name, "large");
    assert_eq!(scene.species[1].density, 10.5);
    assert_eq!(
        scene.species[0].density, 1.91,
        "the other species untouched"
    );
    assert_eq!(set("species.small.count=1499").species[0].count, 1499);

    let unknown_name = refusal(&["species.huge.count=3"]);
    assert!(
        unknown_name.contains("no entry named `huge`") && unknown_name.contains("small, large"),
        "{unknown_name}"
    );
    let no_name = refusal(&["species.count=3"]);
    assert!(no_name.contains("species.<name>.<key>"), "{no_name}");
    let unknown_key = refusal(&["species.small.colour=3"]);
    assert!(
        unknown_key.contains("unknown field `colour`"),
        "{unknown_key}"
    );
    let not_a_table = refusal(&["run.cycles.x=3"]);
    assert!(
        not_a_table.contains("`run.cycles` is not a table"),
        "{not_a_table}"
    );
}

#[test]
fn vibration_gamma_sets_the_amplitude_and_excludes_it() {
    let load = |o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        load_scene(&small_bed_path(), &o).unwrap()
    };
    // Table I: A = 7.5 d0 at f = 0.107 / t0 is Gamma = 3.39 (to the three digits quoted).
    let paper = load(&[]).scene.vibration.unwrap();
    assert!((paper.gamma_of(1.0) - 3.39).abs() < 5e-3);
    let by_gamma = load(&["vibration.gamma=3.39"]).scene.vibration.unwrap();
    assert!((by_gamma.gamma_of(1.0) - 3.39).abs() < 1e-12);
    assert!((by_gamma.amplitude - 7.5).abs() < 1e-3);
    assert_eq!(
        by_gamma.gamma, None,
        "the resolved scene states the amplitude"
    );
    let doubled = load(&["vibration.gamma=6.78", "gravity.g=2"])
        .scene
        .vibration
        .unwrap();
    assert!((doubled.amplitude - by_gamma.amplitude * 4.0).abs() < 1e-12);

    let both = refusal(&["vibration.gamma=3", "vibration.amplitude=2"]);
    assert!(
        both.contains("vibration.amplitude and vibration.gamma are both given"),
        "{both}"
    );
    let o = ["vibration.gamma=-1".to_string()];
    let negative = load_scene(&small_bed_path(), &o).map(|_| ()).unwrap_err();
    assert!(
        negative.to_string().contains("vibration.gamma"),
        "{negative}"
    );
}

#[test]
fn drive_changes_start_at_cycle_starts_keep_the_base_continuous_and_are_checked() {
    let load = |o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        load_scene(&small_bed_path(), &o)
    };
    // At cycle 2 to Gamma = 2 (same frequency); at cycle 3 to f = 0.214, whose third cycle
    // start is 1.5 of the scene's cycles later (a change falls on a cycle start of the drive
    // before it); there to Gamma = 1.
    let loaded = load(&[
        "vibration.changes=[{at_cycle = 2, gamma = 2.0}, {at_cycle = 3, amplitude = 1.0, frequency = 0.214}, {at_cycle = 4.5, gamma = 1.0}]",
    ])
    .unwrap();
    let v = loaded.scene.vibration.clone().unwrap();
    assert_eq!(v.changes[0].frequency, 0.107, "the frequency carries over");
    assert!((v.changes[0].gamma_of(1.0) - 2.0).abs() < 1e-12);
    assert_eq!(v.changes[2].frequency, 0.214);
    assert!((v.changes[2].gamma_of(1.0) - 1.0).abs() < 1e-12);
    let drive = loaded.scene.drive();
    let period = 1.0 / 0.107;
    for (k, &at) in [2.0, 3.0, 4.5].iter().enumerate() {
        let t = at * period;
        let (before, after) = (drive.z(t - 1e-9), drive.z(t + 1e-9));
        assert!(
            before.abs() < 1e-6 && after.abs() < 1e-6,
            "change {k}: z jumps"
        );
        assert_eq!(
            drive.at(t + 1e-9).amplitude,
            drive.segments()[k + 1].amplitude
        );
    }
    // Before the first change, the one-sine drive bit for bit.
    let omega = 2.0 * std::f64::consts::PI * 0.107;
    for t in [0.3, 5.0, 18.0] {
        assert_eq!(drive.z(t), v.amplitude * (omega * t).sin());
    }
    assert!((drive.next_cycle_start(3.0 * period + 0.1) - 3.5 * period).abs() < 1e-9);

    let refused = |o: &str| load(&[o]).map(|_| ()).unwrap_err().to_string();
    let off = refused("vibration.changes=[{at_cycle = 2.3, gamma = 2.0}]");
    assert!(
        off.contains("vibration.changes[0].at_cycle") && off.contains("at_cycle = 3"),
        "{off}"
    );
    let both = refused("vibration.changes=[{at_cycle = 2, gamma = 2.0, amplitude = 1.0}]");
    assert!(
        both.contains("amplitude and gamma are both given"),
        "{both}"
    );
    let late =
        refused("vibration.changes=[{at_cycle = 3, gamma = 2.0}, {at_cycle = 2, gamma = 1.0}]");
    assert!(late.contains("vibration.changes[1].at_cycle"), "{late}");
    let violent = refused("vibration.changes=[{at_cycle = 1, gamma = 1e7}]");
    assert!(
        violent.contains("vibration.changes[0].amplitude") && violent.contains("run.max_overlap"),
        "{violent}"
    );
}

#[test]
fn a_frame_file_of_gigabytes_is_warned_of_with_its_size() {
    let load = |o: &[&str]| {
        let o: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        load_scene(&small_bed_path(), &o).unwrap()
    };
    // 1501 particles: about 64 + 24.4 x 1501 = 36.7 kB a frame.
    let every_step = load(&["run.frames_every=\"1 step\"", "run.cycles=10"]).scene;
    let steps = every_step.duration_t0() / every_step.run.dt.unwrap();
    let estimate = every_step.frame_file_estimate().unwrap();
    assert!((estimate / ((steps + 1.0) * (64.0 + 24.4 * 1501.0)) - 1.0).abs() < 1e-9);
    let warnings = every_step.warnings();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("run.frames_every") && w.contains("GB")),
        "{warnings:?}"
    );
    let sparse = load(&["run.frames_every=0.05", "run.cycles=10"]).scene;
    assert!(sparse.frame_file_estimate().unwrap() < 1e8);
    assert!(!sparse.warnings().iter().any(|w| w.contains("frames_every")));
    assert_eq!(load(&[]).scene.frame_file_estimate(), None);
}

#[test]
fn every_scene_beyond_the_paper_loads_and_runs_100_steps() {
    let scenes = scene_files("boundaries");
    assert!(
        scenes.len() >= 3,
        "the drum, the box shaker and its control"
    );
    each_runs_100_steps(&scenes);
}

/// The `series.csv` of `scene` (under scenes/) run with `overrides`, in process.
fn series_of(scene: &str, overrides: &[String]) -> Vec<u8> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let loaded = load_scene(&root.join(format!("scenes/{scene}.toml")), overrides).unwrap();
    let (_dir, run) = common::run_in_tempdir(&loaded);
    std::fs::read(run.join("series.csv")).unwrap()
}

fn fixture(path: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures")
            .join(path),
    )
    .unwrap()
}

#[test]
fn the_paper_s_container_as_boundaries_gives_bitwise_the_series_of_before() {
    // tests/fixtures/before_boundaries/: series.csv of these runs by the container code that
    // preceded the boundary module (commit 484de20), moving wall and still wall.
    for (scene, cycles) in [("small_bed", "0.05"), ("bnp_7601_still_wall", "0.01")] {
        let series = series_of(
            scene,
            &[
                format!("run.cycles={cycles}"),
                "run.series_every=0.001".into(),
                "run.snapshots=[]".into(),
            ],
        );
        assert!(series.len() > 500, "{scene}: a series with rows");
        assert!(
            series == fixture(&format!("before_boundaries/{scene}.series.csv")),
            "{scene}: series.csv differs from before the boundary module"
        );
    }
}

/// tests/fixtures/bitwise/SCENE.series.csv: 0.01 cycle of each scene (a row every 0.001
/// cycle) written by commit 6909c62 (`bnp run scenes/SCENE.toml --set run.cycles=0.01 --set
/// run.series_every=0.001 --set 'run.snapshots=[]'`). A change that alters the order of a sum
/// fails here: then show the difference is round-off (docs/testing.md) and write the files anew.
#[test]
fn six_scenes_give_bitwise_the_series_of_the_fixtures_on_1_2_and_3_threads() {
    let _one_at_a_time = common::multi_threaded();
    for scene in [
        "small_bed",
        "bnp_7601",
        "bnp_6001_hertz",
        "bnp_6001_air",
        "bnp_7601_poly",
        "bnp_6001_mu0",
    ] {
        let expected = fixture(&format!("bitwise/{scene}.series.csv"));
        assert!(
            expected.iter().filter(|&&b| b == b'\n').count() == 12,
            "{scene}: a header and 11 rows"
        );
        for threads in [1, 2, 3] {
            let series = series_of(
                scene,
                &[
                    "run.cycles=0.01".into(),
                    "run.series_every=0.001".into(),
                    "run.snapshots=[]".into(),
                    format!("run.threads={threads}"),
                ],
            );
            assert!(
                series == expected,
                "{scene} on {threads} threads: series.csv differs from the fixture"
            );
        }
    }
}

#[test]
fn series_has_each_species_centre_of_mass_with_three_species_and_the_tracked_heights() {
    use bnp::scene::{LoadedScene, Scene, SpeciesParams};
    let species = |name: &str, diameter: f64, count: usize| SpeciesParams {
        name: name.into(),
        diameter,
        density: 1.91,
        count,
        polydispersity: 0.0,
    };
    let mut scene = Scene {
        name: "three".into(),
        ..Scene::default()
    };
    scene.species = vec![
        species("small", 1.0, 60),
        species("medium", 1.5, 20),
        species("large", 3.16, 1),
    ];
    scene.run.cycles = 0.002;
    scene.run.snapshots.clear();
    let particles = bnp::prepare::lattice_bed(&scene, 3).unwrap();
    let tracked = [particles[0].id, particles[70].id];
    scene.run.track = tracked.to_vec();
    let loaded = LoadedScene::from_parts(scene, particles).unwrap();
    let (_dir, run) = common::run_in_tempdir(&loaded);
    let series = bnp::output::SeriesTable::read(&run.join("series.csv"), "three".into()).unwrap();
    // The first row is the packing itself: each species' mass-weighted mean height by hand
    // (one density, so mass goes as d^3).
    for s in &loaded.scene.species {
        let (mut m, mut mz) = (0.0, 0.0);
        for p in loaded.particles.iter().filter(|p| *p.species == *s.name) {
            let mass = p.radius.powi(3);
            m += mass;
            mz += mass * p.position.z;
        }
        let column = series.named(&format!("com_z_{}", s.name));
        assert!(column.len() >= 2, "com_z_{}: {column:?}", s.name);
        assert!(
            (column[0] - mz / m).abs() < 1e-9,
            "{}: {} vs {}",
            s.name,
            column[0],
            mz / m
        );
    }
    for id in tracked {
        let z = loaded
            .particles
            .iter()
            .find(|p| p.id == id)
            .unwrap()
            .position
            .z;
        assert_eq!(series.named(&format!("z_{id}"))[0], z);
    }
}
