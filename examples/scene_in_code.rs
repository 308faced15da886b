//! A scene built in Rust instead of TOML, run for a cycle: 400 small spheres and a large one in
//! the paper's cylinder, shaken at Gamma = 3.39 and the paper's frequency, the bed placed on a
//! lattice in memory (no packing file). Its outputs go to a temporary run directory, and the
//! large sphere's height and the bed's metrics are printed.
//!
//!     cargo run --release --example scene_in_code [CYCLES]

use bnp::run::{run_scene, Progress, RunObserver, RunOptions};
use bnp::scene::{LoadedScene, Scene, SpeciesParams, VibrationParams};
use std::sync::atomic::AtomicBool;

/// Prints a line at each tenth of the run.
struct Tenths;

impl RunObserver for Tenths {
    fn warn(&mut self, message: &str) {
        eprintln!("{message}");
    }
    fn progress(&mut self, p: &Progress) {
        if p.steps % (p.total_steps / 10).max(1) < 500 {
            println!(
                "cycle {:.2}: step {} of {}",
                p.scene_time, p.steps, p.total_steps
            );
        }
    }
    fn finish(&mut self, p: &Progress) {
        println!("done at cycle {:.2}", p.scene_time);
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cycles: f64 = std::env::args().nth(1).map_or(Ok(1.0), |a| a.parse())?;
    let mut scene = Scene {
        name: "scene_in_code".into(),
        ..Scene::default()
    };
    scene.run.cycles = cycles;
    scene.run.snapshots = vec![cycles];
    scene.vibration = Some(VibrationParams {
        gamma: Some(3.39),
        ..VibrationParams::default()
    });
    scene.species = vec![
        SpeciesParams {
            name: "small".into(),
            diameter: 1.0,
            density: 1.91,
            count: 400,
            polydispersity: 0.0,
        },
        SpeciesParams {
            name: "large".into(),
            diameter: 3.16,
            density: 13.54,
            count: 1,
            polydispersity: 0.0,
        },
    ];
    let particles = bnp::prepare::lattice_bed(&scene, 7)?;
    let loaded = LoadedScene::from_parts(scene, particles)?;
    println!(
        "{} particles, dt = {:.3e} t0, {} steps per cycle, amplitude {:.3} d0 from Gamma",
        loaded.particles.len(),
        loaded.dt(),
        (loaded.scene.time_unit() / loaded.dt()).round(),
        loaded.scene.vibration.as_ref().map_or(0.0, |v| v.amplitude)
    );
    let out = std::env::temp_dir().join(format!("bnp-scene-in-code-{}", std::process::id()));
    let options = RunOptions {
        out: out.clone(),
        overwrite: true,
        resume: false,
    };
    let summary = run_scene(&loaded, &options, &AtomicBool::new(false), &mut Tenths)?;
    let dir = bnp::output::RunDirectory::open(&summary.out);
    let metrics =
        bnp::post::metrics::metrics_of_run(&dir, bnp::post::metrics::DEFAULT_RISE_FRACTION)?;
    println!(
        "{} steps in {:.1} s; outputs in {}",
        summary.steps,
        summary.wall_seconds,
        out.display()
    );
    for (name, value) in metrics.cells() {
        println!("  {name}: {}", if value.is_empty() { "-" } else { &value });
    }
    Ok(())
}
