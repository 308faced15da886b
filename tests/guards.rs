//! Stability at the extremes: cells that cannot be integrated are refused before the first
//! step, and every runtime guard fires on a scene made to trip it, naming the cause.

mod common;

use bnp::bench::stability::{matrix, run_cell};
use bnp::engine::{DemEngine, Engine, EngineError, EngineState, ImpulseEngine};
use bnp::scene::{LoadedScene, Mode, PackedParticle, Scene, VibrationParams};
use common::*;
use rapier3d_f64::math::Vector;

fn one_sphere(z: f64, velocity: Vector) -> Vec<PackedParticle> {
    vec![particle(
        1,
        "small",
        0.5,
        Vector::new(0.0, 0.0, z),
        velocity,
    )]
}

fn still_scene() -> Scene {
    let mut scene = free_scene(vec![small(0)]);
    scene.gravity.g = 1.0;
    scene
}

/// The engine of the scene's mode, continuing from `state`.
fn engine_from_state(loaded: &LoadedScene, state: &EngineState) -> Box<dyn Engine> {
    match loaded.scene.run.mode {
        Mode::Dem => Box::new(DemEngine::from_state(loaded, state)),
        Mode::Impulse => Box::new(ImpulseEngine::from_state(loaded, state)),
    }
}

/// Steps until the engine stops (or `steps` pass) and returns the error.
fn first_error(engine: &mut dyn Engine, steps: usize) -> EngineError {
    for _ in 0..steps {
        if let Err(e) = engine.step() {
            return e;
        }
    }
    panic!("no guard fired in {steps} steps");
}

#[test]
fn steps_beyond_the_limits_are_refused_before_the_first_step() {
    // dem: the contact time.
    let mut scene = still_scene();
    scene.run.dt = Some(3e-3);
    let message = scene.check_time_step().unwrap_err().to_string();
    assert!(
        message.contains("run.dt") && message.contains("t_c/5"),
        "{message}"
    );
    // dem: an overdamped dashpot (gamma_n = 1e5) limits the step before the contact does.
    let mut scene = still_scene();
    scene.contact.gamma_n = 1e5;
    scene.run.dt = Some(5e-5);
    let message = scene.check_time_step().unwrap_err().to_string();
    assert!(message.contains("1/gamma"), "{message}");
    // The default step obeys the dashpot limit as well.
    scene.run.dt = None;
    scene.resolve_defaults();
    assert!(scene.check_time_step().unwrap().is_none());
    // impulse: the base's stroke per step.
    let mut scene = Scene {
        vibration: Some(VibrationParams::default()),
        ..Scene::default()
    };
    scene.run.mode = Mode::Impulse;
    scene.run.dt = Some(0.2);
    let message = scene.check_time_step().unwrap_err().to_string();
    assert!(message.contains("peak speed"), "{message}");
    scene.run.dt = Some(5e-2);
    assert!(scene.check_time_step().unwrap().is_none());
}

#[test]
fn every_loaded_scene_has_its_step_checked_and_the_escape_is_recorded() {
    // Benches, prepare and the library load scenes as `run` does, so none can skip the check.
    let mut scene = still_scene();
    scene.run.dt = Some(3e-3);
    scene.species[0].count = 1;
    let particles = one_sphere(0.5, Vector::ZERO);
    let refusal = bnp::scene::LoadedScene::from_parts(scene.clone(), particles.clone())
        .unwrap_err()
        .to_string();
    assert!(
        refusal.contains("run.dt") && refusal.contains("--unsafe-dt"),
        "{refusal}"
    );
    scene.run.unsafe_dt = true;
    let loaded = bnp::scene::LoadedScene::from_parts(scene, particles).unwrap();
    assert!(loaded
        .scene
        .check_time_step()
        .unwrap()
        .unwrap()
        .starts_with("warning"));
    // The resolved scene says the step was forced; a normal one has no such key.
    assert!(loaded.scene.to_resolved_toml().contains("unsafe_dt = true"));
    assert!(!still_scene().to_resolved_toml().contains("unsafe_dt"));
}

#[test]
fn a_non_finite_state_is_reported() {
    let loaded = loaded(still_scene(), one_sphere(2.0, Vector::ZERO));
    let mut state = DemEngine::new(&loaded).state();
    state.velocity[0] = Vector::new(f64::NAN, 0.0, 0.0);
    let mut engine = DemEngine::from_state(&loaded, &state);
    let e = first_error(&mut engine, 1);
    assert!(matches!(e, EngineError::NonFinite { id: 1, .. }), "{e}");
    assert!(e.to_string().contains("non-finite"));
}

#[test]
fn a_non_finite_state_is_reported_in_impulse_mode() {
    let mut scene = still_scene();
    scene.run.mode = Mode::Impulse;
    scene.run.dt = Some(1e-3);
    let loaded = loaded(scene, one_sphere(2.0, Vector::ZERO));
    let mut state = ImpulseEngine::new(&loaded).state();
    // rapier quarantines a body whose velocity is not finite (zeroed, disabled, put back):
    // the engine must report it, not go on with a frozen particle.
    state.velocity[0] = Vector::new(f64::NAN, 0.0, 0.0);
    let e = first_error(&mut *engine_from_state(&loaded, &state), 1);
    assert!(matches!(e, EngineError::NonFinite { id: 1, .. }), "{e}");
}

/// The position guard of `mode` on a sphere put below the base or outside the wall (a state
/// no step could reach from a valid one, so the guard is the only thing under test).
fn outside_is_reported(mode: Mode) {
    let mut scene = still_scene();
    scene.run.mode = mode;
    scene.run.dt = Some(1e-4);
    let loaded = loaded(scene, one_sphere(2.0, Vector::ZERO));
    let state = |x: Vector| {
        let mut state = DemEngine::new(&loaded).state();
        state.position[0] = x;
        state
    };
    let engine = |state| engine_from_state(&loaded, &state);
    let e = first_error(&mut *engine(state(Vector::new(0.0, 0.0, -3.0))), 1);
    assert!(
        matches!(e, EngineError::FellThrough { id: 1, z, .. } if z < -2.9),
        "{mode:?}: {e}"
    );
    let e = first_error(&mut *engine(state(Vector::new(9.0, 0.0, 5.0))), 1);
    assert!(
        matches!(e, EngineError::Escaped { id: 1, r, .. } if (r - 9.0).abs() < 0.1),
        "{mode:?}: {e}"
    );
}

#[test]
fn a_particle_outside_the_container_is_reported_in_both_modes() {
    outside_is_reported(Mode::Dem);
    outside_is_reported(Mode::Impulse);
}

#[test]
fn a_particle_through_the_base_or_the_wall_is_stopped() {
    let mut scene = still_scene();
    // Beyond t_c/5 on purpose: the guards, not the refusal, are under test.
    scene.run.dt = Some(1e-3);
    scene.run.unsafe_dt = true;
    let down = one_sphere(0.6, Vector::new(0.0, 0.0, -2000.0));
    let sideways = one_sphere(5.0, Vector::new(10_000.0, 0.0, 0.0));
    // dem: one step carries the sphere through; the position guard names it.
    let e = first_error(&mut engine(scene.clone(), down.clone()), 10);
    assert!(matches!(e, EngineError::FellThrough { id: 1, .. }), "{e}");
    assert!(e.to_string().contains("fell through the base"));
    let e = first_error(&mut engine(scene.clone(), sideways.clone()), 10);
    assert!(matches!(e, EngineError::Escaped { id: 1, .. }), "{e}");
    assert!(e.to_string().contains("left the container"));
    // impulse: the sphere passes through (the position guard names it), or rapier's
    // continuous collision detection catches it in the base (the overlap guard names the
    // contact) or bounces it back inside; it never leaves silently.
    for packing in [down, sideways] {
        let mut engine = impulse_engine(scene.clone(), packing, 1e-3);
        let mut outcome = Ok(());
        for _ in 0..10 {
            outcome = engine.step();
            if outcome.is_err() {
                break;
            }
        }
        match outcome {
            Err(e) => {
                println!("impulse: {e}");
                assert!(
                    matches!(
                        e,
                        EngineError::DeepOverlap { i: 1, .. }
                            | EngineError::FellThrough { id: 1, .. }
                            | EngineError::Escaped { id: 1, .. }
                    ),
                    "{e}"
                );
            }
            Ok(()) => {
                let x = engine.particles().position[0];
                println!("impulse: bounced back to {x:?}");
                assert!(x.x.hypot(x.y) < 6.125 && x.z > 0.0);
            }
        }
    }
}

#[test]
fn a_contact_too_soft_for_its_impact_is_stopped() {
    // kn = 200 cannot stop a small sphere hitting the base at 30 d0/t0: the overlap passes
    // half the radius long before the sphere could bounce (it reaches v sqrt(m/kn) = 2.1 d0).
    // (impulse mode's solver stops the same sphere within 0.1 d0: rapier caps its
    // penetration, so only a state placed deep, below, trips its guard.)
    let mut scene = still_scene();
    scene.wall.kn = 200.0;
    scene.contact.kn = 200.0;
    let mut engine = engine(scene, one_sphere(0.6, Vector::new(0.0, 0.0, -30.0)));
    let e = first_error(&mut engine, 10_000);
    assert!(
        matches!(e, EngineError::DeepOverlap { i: 1, j: -2, fraction, .. } if fraction > 0.5),
        "{e}"
    );
    assert!(e.to_string().contains("too soft"), "{e}");
}

#[test]
fn an_overlap_past_the_limit_is_reported_in_both_modes() {
    // A sphere placed 60% of its radius into the base: after one step it is still past the
    // 50% limit in either mode (neither pushes it out by 0.05 d0 in a step of 1e-4 t0).
    for mode in [Mode::Dem, Mode::Impulse] {
        let mut scene = still_scene();
        scene.run.mode = mode;
        scene.run.dt = Some(1e-4);
        let loaded = loaded(scene, one_sphere(2.0, Vector::ZERO));
        let mut state = DemEngine::new(&loaded).state();
        state.position[0].z = 0.2;
        let e = first_error(&mut *engine_from_state(&loaded, &state), 1);
        assert!(
            matches!(e, EngineError::DeepOverlap { i: 1, j: -2, fraction, .. }
                if fraction > 0.5 && fraction < 0.61),
            "{mode:?}: {e}"
        );
    }
}

#[test]
fn an_unstable_step_is_stopped_by_the_energy_guard_in_dem_mode() {
    // Velocity Verlet on an undamped spring is stable only for omega dt < 2. Just above it
    // (omega dt = 2.002) a sphere resting on the base oscillates with an amplitude growing
    // 1.09 times a step: the energy guard (every 50 steps) sees it while the overlap is still
    // far below the overlap guard's limit.
    let mut scene = still_scene();
    scene.wall.gamma_n = 0.0;
    scene.wall.gamma_t = 0.0;
    let mass = 1.91 * std::f64::consts::PI / 6.0;
    let omega = (scene.wall.kn / mass).sqrt();
    scene.run.dt = Some(2.002 / omega);
    scene.run.unsafe_dt = true;
    let rest = 0.5 - mass / scene.wall.kn;
    let mut engine = engine(scene, one_sphere(rest - 1e-5, Vector::ZERO));
    let e = first_error(&mut engine, 1000);
    match e {
        EngineError::EnergyGrowth { start, now, .. } => assert!(now - start > 1e-4, "{e}"),
        e => panic!("expected the energy guard, got {e}"),
    }
    assert!(engine.steps() <= 150, "caught at step {}", engine.steps());
}

#[test]
fn the_stability_matrix_refuses_or_stops_its_unstable_cells() {
    let cells = matrix();
    // dem at t_c/2 is refused up front, in every cell.
    let refused = cells
        .iter()
        .find(|c| c.mode == Mode::Dem && c.dt_label == "t_c/2" && c.kn == 1e10)
        .unwrap();
    let outcome = run_cell(refused);
    assert_eq!(outcome.outcome, "refused", "{}", outcome.detail);
    assert!(outcome.detail.contains("run.dt"));
    // rapier's solver pumps energy into a heavy sphere on a stiff contact with friction: the
    // energy guard stops it.
    let pumped = cells
        .iter()
        .find(|c| {
            c.mode == Mode::Impulse
                && c.kn == 1e10
                && c.dt_label == "2e-4"
                && c.mass_ratio > 1.0
                && c.mu == 0.5
                && c.damping_label == "0"
        })
        .unwrap();
    let outcome = run_cell(pumped);
    assert_eq!(outcome.outcome, "stopped", "{}", outcome.detail);
    assert!(outcome.detail.contains("energy grew"), "{}", outcome.detail);
    // The Table I cell is stable in both modes, with small overlaps.
    for mode in [Mode::Dem, Mode::Impulse] {
        let table = cells
            .iter()
            .find(|c| {
                c.mode == mode
                    && c.kn == 2e5
                    && c.damping_label == "table"
                    && c.mu == 0.5
                    && c.mass_ratio > 1.0
                    && (c.dt_label == "t_c/25" || c.dt_label == "5e-3")
            })
            .unwrap();
        let outcome = run_cell(table);
        assert_eq!(outcome.outcome, "stable", "{mode:?}: {}", outcome.detail);
    }
}

/// A still one-sphere scene on disk whose sphere hits the base at 30 d0/t0 with kn = 200: the
/// overlap passes half a radius, then the sphere goes through the base.
fn too_soft_scene(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::write(
        dir.join("drop.csv"),
        "id,species,x,y,z,radius,vx,vy,vz,wx,wy,wz\n1,small,0,0,0.6,0.5,0,0,-30,0,0,0\n",
    )
    .unwrap();
    let scene = dir.join("drop.toml");
    std::fs::write(
        &scene,
        "name = \"drop\"\n[run]\nduration = 0.5\nsnapshots = []\n[contact]\nkn = 200.0\n[wall]\nkn = 200.0\n\
         [[species]]\nname = \"small\"\ndiameter = 1.0\ndensity = 1.91\ncount = 1\n[packing]\nfile = \"drop.csv\"\n",
    )
    .unwrap();
    scene
}

#[test]
fn guards_stop_by_default_and_record_events_in_warn_mode() {
    use assert_cmd::Command;
    use predicates::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let scene = too_soft_scene(dir.path());
    let run = |out: &str, extra: &[&str]| {
        Command::cargo_bin("bnp")
            .unwrap()
            .args(["run", "--quiet", "--out"])
            .arg(dir.path().join(out))
            .args(extra)
            .arg(&scene)
            .assert()
    };
    // stop: the overlap guard ends the run with its cause and the state.
    run("stop", &[]).failure().stderr(
        predicate::str::contains("too soft").and(predicate::str::contains("run.max_overlap")),
    );
    assert!(dir
        .path()
        .join("stop/snapshots/particles_failed.csv")
        .exists());
    // warn: the run goes to its end; each event once, when it starts, in events.csv.
    run("warn", &["--set", "run.on_guard=\"warn\""])
        .success()
        .stderr(predicate::str::contains("guard events"));
    let events = std::fs::read_to_string(dir.path().join("warn/events.csv")).unwrap();
    let rows: Vec<&str> = events.lines().skip(1).collect();
    assert!(
        events.starts_with("t,kind,i,j,value,fraction,message"),
        "{events}"
    );
    let deep: Vec<&&str> = rows
        .iter()
        .filter(|r| r.contains(",deep_overlap,1,-2,"))
        .collect();
    assert_eq!(
        deep.len(),
        1,
        "one episode of deep overlap is one event:\n{events}"
    );
    assert!(
        rows.iter().any(|r| r.contains(",fell_through,1,")),
        "{events}"
    );
    let series = std::fs::read_to_string(dir.path().join("warn/series.csv")).unwrap();
    let last_t: f64 = series
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (last_t - 0.5).abs() < 1e-3,
        "the warned run reached its end, t = {last_t}"
    );
    // A larger limit: no overlap event before the sphere passes the base.
    run(
        "lenient",
        &[
            "--set",
            "run.on_guard=\"warn\"",
            "--set",
            "run.max_overlap=10.0",
        ],
    )
    .success();
    let events = std::fs::read_to_string(dir.path().join("lenient/events.csv")).unwrap();
    assert!(
        !events.contains("deep_overlap") && events.contains("fell_through"),
        "{events}"
    );
}
