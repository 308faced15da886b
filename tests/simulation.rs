//! The `Simulation` a script holds (design §14): it steps the state `bnp run` writes, bit for
//! bit; a scene built or changed in code is refused for every error a scene file is; its
//! state setter is checked as a packing is and kicks a sphere onto the free-flight parabola.

mod common;
use bnp::analysis::read::{read_snapshot, Format, DEFAULT_LAMMPS_COLUMNS};
use bnp::analysis::report::{analyze, AnalysisParams};
use bnp::run::{run_scene, Progress, RunObserver, RunOptions};
use bnp::scene::load_scene;
use bnp::{Scene, Simulation, SimulationError, Vector};
use common::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn scene_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

struct Quiet;
impl RunObserver for Quiet {
    fn warn(&mut self, _: &str) {}
    fn progress(&mut self, _: &Progress) {}
    fn finish(&mut self, _: &Progress) {}
}

/// The last row of a `series.csv`, by column name (empty cells None).
fn last_row(path: &Path) -> Vec<(String, Option<f64>)> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let names: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let last = reader.records().last().unwrap().unwrap();
    names
        .into_iter()
        .zip(last.iter().map(|c| c.parse::<f64>().ok()))
        .collect()
}

#[test]
fn a_simulation_steps_to_the_state_bnp_run_writes_bit_for_bit() {
    let path = scene_file("small_bed.toml");
    let overrides = [
        "run.snapshots=[0.02]".to_string(),
        "run.series_every=0.01".into(),
    ];
    let mut loaded = load_scene(&path, &overrides).unwrap();
    loaded.scene.run.cycles = 0.02;
    let dir = tempfile::tempdir().unwrap();
    let options = RunOptions {
        out: dir.path().join("run"),
        overwrite: false,
        resume: false,
    };
    run_scene(&loaded, &options, &AtomicBool::new(false), &mut Quiet).unwrap();

    let mut scene = Scene::load(&path).unwrap();
    scene.set("run.snapshots", "[0.02]").unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    sim.run_cycles(0.02).unwrap();
    assert_eq!(sim.steps(), loaded.total_steps());

    // The series row, every column to the last bit.
    let row = sim.series_row();
    let written = last_row(&options.out.join("series.csv"));
    assert_eq!(row.names.len(), written.len());
    for ((name, value), (written_name, written_value)) in
        row.names.iter().zip(&row.values).zip(&written)
    {
        assert_eq!(name, written_name);
        assert_eq!(
            value.map(f64::to_bits),
            written_value.map(f64::to_bits),
            "{name}"
        );
    }
    // The particles of the snapshot at the same step.
    let snapshot = options.out.join("snapshots/particles_0.020.csv");
    let mut reader = csv::Reader::from_path(&snapshot).unwrap();
    let mut compared = 0;
    for (k, record) in reader.records().enumerate() {
        let record = record.unwrap();
        let cell = |c: usize| record[c].parse::<f64>().unwrap();
        assert_eq!(record[0].parse::<i64>().unwrap(), sim.ids()[k]);
        let x = sim.positions()[k];
        assert_eq!([cell(2), cell(3), cell(4)], [x.x, x.y, x.z], "particle {k}");
        compared += 1;
    }
    assert_eq!(compared, sim.ids().len());
    // Its analysis is the snapshot's.
    let contacts = options.out.join("snapshots/contacts_0.020.csv");
    let files = [snapshot.clone(), contacts];
    let from_files = analyze(
        &read_snapshot(&files, Format::Bnp, DEFAULT_LAMMPS_COLUMNS, None).unwrap(),
        &AnalysisParams::default(),
    );
    let in_memory = sim.analyze();
    assert!(in_memory.contacts > 50, "{} contacts", in_memory.contacts);
    assert_eq!(in_memory.contacts, from_files.contacts);
    assert_eq!(in_memory.networks.count, from_files.networks.count);
    assert_eq!(
        in_memory.networks.largest.particles,
        from_files.networks.largest.particles
    );
    assert_eq!(in_memory.coordination, from_files.coordination);
    assert_eq!(
        in_memory.strong.largest.particles,
        from_files.strong.largest.particles
    );
}

/// Bad values that a scene file with `--set` refuses, each naming its key.
const BAD: [(&str, &str); 18] = [
    ("contact.kn", "-1"),
    ("contact.mu", "-0.1"),
    ("contact.gamma_n", "-40"),
    ("wall.kt", "-1"),
    ("run.dt", "0.01"),
    ("run.dt", "-1e-4"),
    ("run.series_every", "0"),
    ("run.analyses", "[\"networks\", \"nonsense\"]"),
    ("run.analyze_every", "-1"),
    ("run.frames_every", "\"1 fortnight\""),
    ("species.small.diameter", "-1"),
    ("species.small.count", "3"),
    ("vibration.frequency", "-0.1"),
    ("vibration.changes", "[{ at_cycle = 0.5, amplitude = 1.0 }]"),
    ("container.diameter", "2.0"),
    ("damping.background", "-1"),
    ("packing.overlap_tolerance", "-0.1"),
    ("contact.nonsense", "1"),
];

#[test]
fn a_scene_changed_in_code_is_refused_for_every_error_a_scene_file_is() {
    let path = scene_file("small_bed.toml");
    for (key, value) in BAD {
        let from_file = load_scene(&path, &[format!("{key}={value}")])
            .err()
            .unwrap_or_else(|| panic!("{key}={value}: the file was accepted"))
            .to_string();
        let leaf = key.rsplit('.').next().unwrap();
        assert!(from_file.contains(leaf), "{key}: {from_file}");
        let mut scene = Scene::load(&path).unwrap();
        let in_code = match scene.set(key, value) {
            Err(e) => e.to_string(),
            Ok(()) => Simulation::new(&scene)
                .err()
                .unwrap_or_else(|| panic!("{key}={value}: the scene in code was accepted"))
                .to_string(),
        };
        assert_eq!(in_code, from_file, "{key}={value}");
    }
    // A field set directly, as Rust code does, meets the same check.
    let mut scene = Scene::load(&path).unwrap();
    scene.contact.kn = -1.0;
    assert_eq!(
        Simulation::new(&scene).unwrap_err().to_string(),
        load_scene(&path, &["contact.kn=-1".into()])
            .unwrap_err()
            .to_string()
    );
    // And so does a scene handed its particles in code (once validated less than a file).
    let mut scene = free_scene(vec![small(1)]);
    scene.run.analyses = vec!["nonsense".into()];
    let one = vec![particle(
        1,
        "small",
        0.5,
        Vector::new(0.0, 0.0, 2.0),
        Vector::ZERO,
    )];
    let refused = Simulation::with_particles(&scene, one)
        .unwrap_err()
        .to_string();
    assert!(refused.contains("run.analyses"), "{refused}");
}

#[test]
fn get_reads_the_values_a_run_uses_and_set_replaces_amplitude_by_gamma() {
    let mut scene = Scene::load(scene_file("small_bed.toml")).unwrap();
    // The default dt is t_c,min / 25 of the small-small contact: 4.970e-3 / 25.
    let dt = scene.get("run.dt").unwrap().as_float().unwrap();
    assert!((dt - 4.970e-3 / 25.0).abs() < 1e-7, "dt {dt}");
    assert_eq!(
        scene.get("species.large.diameter").unwrap().as_float(),
        Some(3.16)
    );
    let missing = scene.get("contact.nonsense").unwrap_err().to_string();
    assert!(missing.contains("contact.nonsense"), "{missing}");
    scene.set("vibration.gamma", "6.0").unwrap();
    let sim = Simulation::new(&scene).unwrap();
    let v = sim.scene().vibration.as_ref().unwrap();
    let gamma = v.amplitude * (2.0 * std::f64::consts::PI * v.frequency).powi(2);
    assert!((gamma - 6.0).abs() < 1e-12, "Gamma {gamma}");
    let error = scene
        .set("species.huge.count", "3")
        .unwrap_err()
        .to_string();
    assert!(error.contains("--set species.huge.count=3") && error.contains("small, large"));
}

#[test]
fn a_kicked_sphere_follows_the_free_flight_parabola_and_bad_states_change_nothing() {
    let mut scene = free_scene(vec![small(2)]);
    scene.gravity.g = 1.0;
    let (z0, v0) = (0.6, 1.5);
    let start = vec![
        particle(1, "small", 0.5, Vector::new(-2.0, 0.0, z0), Vector::ZERO),
        particle(2, "small", 0.5, Vector::new(2.0, 0.0, z0), Vector::ZERO),
    ];
    let mut sim = Simulation::with_particles(&scene, start).unwrap();
    sim.step(10).unwrap();
    let before = sim.positions().to_vec();
    let resting = sim.velocities().to_vec();

    // Overlapping the two spheres, and pushing one through the base, are refused whole.
    let overlapping = [Vector::new(0.0, 0.0, z0), Vector::new(0.5, 0.0, z0)];
    let error = sim
        .set_state(&overlapping, &resting)
        .unwrap_err()
        .to_string();
    assert!(error.contains("overlap"), "{error}");
    let mut below = before.clone();
    below[1].z = -1.0;
    let error = sim.set_state(&below, &resting).unwrap_err().to_string();
    assert!(error.contains("particle index 1") && error.contains("outside the container"));
    let error = sim.set_state(&before[..1], &[Vector::ZERO]).unwrap_err();
    assert!(matches!(error, SimulationError::Request(_)), "{error}");
    assert_eq!(
        sim.positions(),
        &before[..],
        "a refused state changes nothing"
    );

    // Kicked upwards, sphere 1 flies on z = z1 + v0 t - t^2 / 2 (velocity Verlet is exact for
    // constant acceleration), clear of the base until it comes back near z1.
    let (z1, t1) = (before[0].z, sim.time());
    let mut velocities = resting.clone();
    velocities[0] = Vector::new(0.0, 0.0, v0);
    sim.set_state(&before, &velocities).unwrap();
    sim.run_duration(2.0).unwrap();
    let t = sim.time() - t1;
    let expected = z1 + v0 * t - 0.5 * t * t;
    let z = sim.positions()[0].z;
    assert!(
        (z - expected).abs() < 1e-12 * expected.abs().max(1.0),
        "z {z} vs {expected}"
    );
    assert!(sim.positions()[1].z < z1, "the other one kept falling");
}

#[test]
fn a_simulation_moves_to_another_thread_and_cycles_need_a_vibration() {
    let scene = free_scene(vec![small(1)]);
    let one = vec![particle(
        1,
        "small",
        0.5,
        Vector::new(0.0, 0.0, 2.0),
        Vector::ZERO,
    )];
    let sim = Simulation::with_particles(&scene, one).unwrap();
    let mut sim = std::thread::spawn(move || {
        let mut sim = sim;
        sim.step(5).unwrap();
        sim
    })
    .join()
    .unwrap();
    assert_eq!(sim.steps(), 5);
    let error = sim.run_cycles(1.0).unwrap_err().to_string();
    assert!(error.contains("no [vibration]"), "{error}");
}
