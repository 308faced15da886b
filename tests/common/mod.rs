//! Builders for the small scenes the physics tests use.
#![allow(dead_code)]

use bnp::engine::{DemEngine, Engine, ImpulseEngine};
use bnp::scene::{LoadedScene, Mode, PackedParticle, Scene, SpeciesParams};
use rapier3d_f64::math::Vector;

/// A still, gravity-free scene with the Table I contact parameters and the given species.
pub fn free_scene(species: Vec<SpeciesParams>) -> Scene {
    let mut scene = Scene::default();
    scene.gravity.g = 0.0;
    scene.vibration = None;
    scene.species = species;
    scene.run.snapshots.clear();
    scene
}

pub fn small(count: usize) -> SpeciesParams {
    SpeciesParams {
        name: "small".into(),
        diameter: 1.0,
        density: 1.91,
        count,
        polydispersity: 0.0,
    }
}

pub fn large(count: usize) -> SpeciesParams {
    SpeciesParams {
        name: "large".into(),
        diameter: 3.16,
        density: 13.54,
        count,
        polydispersity: 0.0,
    }
}

pub fn particle(
    id: i64,
    species: &str,
    radius: f64,
    position: Vector,
    velocity: Vector,
) -> PackedParticle {
    PackedParticle {
        id,
        species: species.into(),
        position,
        radius,
        velocity,
        spin: Vector::ZERO,
    }
}

/// Sets the counts of `scene`'s species from the particles and validates it.
pub fn loaded(mut scene: Scene, particles: Vec<PackedParticle>) -> LoadedScene {
    for s in scene.species.iter_mut() {
        s.count = particles.iter().filter(|p| *p.species == *s.name).count();
    }
    LoadedScene::from_parts(scene, particles).expect("test scene is valid")
}

/// The `dem` engine of a test scene.
pub fn engine(scene: Scene, particles: Vec<PackedParticle>) -> DemEngine {
    DemEngine::new(&loaded(scene, particles))
}

/// The `impulse` engine of a test scene, at time step `dt`.
pub fn impulse_engine(mut scene: Scene, particles: Vec<PackedParticle>, dt: f64) -> ImpulseEngine {
    scene.run.mode = Mode::Impulse;
    scene.run.dt = Some(dt);
    ImpulseEngine::new(&loaded(scene, particles))
}

/// Runs until `overlap` has been positive and is negative again; returns the contact time
/// found by linear interpolation of the overlap's two zero crossings.
pub fn measure_contact(
    engine: &mut DemEngine,
    overlap: impl Fn(&DemEngine) -> f64,
    max_steps: usize,
) -> f64 {
    let mut previous = (engine.time(), overlap(engine));
    let mut start = None;
    for _ in 0..max_steps {
        engine.step().expect("step");
        let now = (engine.time(), overlap(engine));
        let crossing = previous.0 + (now.0 - previous.0) * (-previous.1) / (now.1 - previous.1);
        if previous.1 <= 0.0 && now.1 > 0.0 {
            start = Some(crossing);
        }
        if previous.1 > 0.0 && now.1 <= 0.0 {
            return crossing - start.expect("contact started before it ended");
        }
        previous = now;
    }
    panic!("contact did not end within {max_steps} steps");
}

/// Polls `condition` until it holds, and fails if `child` exits first: a wait on an event,
/// not on the clock (a shared 2-core machine may be slow, and a dead process is known at once).
pub fn wait_while_running(
    child: &mut std::process::Child,
    what: &str,
    mut condition: impl FnMut() -> bool,
) {
    while !condition() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the process exited ({status}) before {what}");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Waits until the run `child` has written the checkpoint at `path` twice, then until its
/// `series` has grown past what it held then: a run killed after that has rows past its
/// checkpoint that a resume must drop.
pub fn wait_for_rows_past_the_second_checkpoint(
    child: &mut std::process::Child,
    path: &std::path::Path,
    series: &std::path::Path,
) {
    let modified = || std::fs::metadata(path).and_then(|m| m.modified()).ok();
    let length = || std::fs::metadata(series).map_or(0, |m| m.len());
    wait_while_running(child, "its first checkpoint", || modified().is_some());
    let first = modified();
    wait_while_running(child, "its second checkpoint", || modified() != first);
    let at_checkpoint = length();
    wait_while_running(child, "rows past its second checkpoint", || {
        length() > at_checkpoint
    });
}

/// Runs `loaded` to its end, silently, in a new temporary directory; returns the directory
/// (the run is gone when it is dropped) and the run's own directory in it.
pub fn run_in_tempdir(loaded: &LoadedScene) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let options = bnp::run::RunOptions {
        out: dir.path().join("run"),
        overwrite: false,
        resume: false,
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    bnp::run::run_scene(loaded, &options, &stop, &mut Silent).unwrap();
    (dir, options.out)
}

/// A run observer that shows nothing.
pub struct Silent;

impl bnp::run::RunObserver for Silent {
    fn warn(&mut self, _message: &str) {}
    fn progress(&mut self, _progress: &bnp::run::Progress) {}
    fn finish(&mut self, _progress: &bnp::run::Progress) {}
}

/// Runs a `bnp ... --json` command, asserts it succeeded (showing its stderr if not), and
/// parses what it printed.
pub fn json_of(command: &mut assert_cmd::Command) -> serde_json::Value {
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// Held by every test of a binary that runs on more than one thread (a multi-threaded run,
/// or a `bnp` process): on a shared 2-core machine two of them at once would each wait on
/// the other's cores.
pub fn multi_threaded() -> std::sync::MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    // A test that failed while holding it poisons it; the next one may still run.
    ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The acceleration a of a least-squares fit of s = c0 + c1 t + a t^2 / 2 to `samples` (t, s).
pub fn quadratic_acceleration(samples: &[(f64, f64)]) -> f64 {
    // Normal equations of the quadratic fit, in time from the window's middle (conditioning).
    let t_mid = 0.5 * (samples[0].0 + samples[samples.len() - 1].0);
    let mut m = [[0.0f64; 3]; 3];
    let mut rhs = [0.0f64; 3];
    for &(t, s) in samples {
        let basis = [1.0, t - t_mid, 0.5 * (t - t_mid) * (t - t_mid)];
        for r in 0..3 {
            rhs[r] += basis[r] * s;
            for c in 0..3 {
                m[r][c] += basis[r] * basis[c];
            }
        }
    }
    solve3(m, rhs)[2]
}

/// Gaussian elimination of a 3x3 system.
#[allow(clippy::needless_range_loop)]
fn solve3(mut m: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
    for k in 0..3 {
        for r in k + 1..3 {
            let f = m[r][k] / m[k][k];
            for c in k..3 {
                m[r][c] -= f * m[k][c];
            }
            b[r] -= f * b[k];
        }
    }
    let mut x = [0.0; 3];
    for k in (0..3).rev() {
        let tail: f64 = (k + 1..3).map(|c| m[k][c] * x[c]).sum();
        x[k] = (b[k] - tail) / m[k][k];
    }
    x
}
