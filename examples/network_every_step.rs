//! Stepping a `dem` engine by hand and reading every contact force each step, the way a custom
//! DEM study would: the small shaken bed, and at every step the force network and the strong
//! subnetwork of that step's pushing contacts (i, j, F_n), computed by `bnp-analysis`. Every
//! `PRINT_EVERY` steps it prints where the network stands.
//!
//!     cargo run --release --example network_every_step [STEPS]

use bnp::engine::{DemEngine, Engine, Recording};
use bnp_analysis::report::AnalysisParams;
use bnp_analysis::timeline::{analyze_graph, ContactGraph, Part};
use std::path::Path;

const PRINT_EVERY: u64 = 500;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let steps: u64 = std::env::args().nth(1).map_or(Ok(5000), |a| a.parse())?;
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/small_bed.toml");
    let loaded = bnp::scene::load_scene(&scene, &["run.threads=1".into()])?;
    let mut engine = DemEngine::new(&loaded);
    // Only the pushing pairs: all the network analysis needs, and cheap to hand out each step.
    engine.set_recording(Recording::PushingPairs);
    let params = AnalysisParams::default();
    let (mut contact_steps, mut largest_sum) = (0u64, 0.0);
    for _ in 0..steps {
        engine.step()?;
        let pairs = engine.pushing_pairs().expect("recording is on");
        let graph = ContactGraph {
            particles: engine.particles().len(),
            edges: pairs.iter().map(|p| (p.i as usize, p.j as usize)).collect(),
            normal_forces: pairs.iter().map(|p| p.normal_force).collect(),
        };
        let row = analyze_graph(&graph, &[Part::Networks, Part::Strong], &params)?;
        let networks = row.networks.expect("asked for");
        let strong = row.strong.expect("asked for");
        contact_steps += row.contacts as u64;
        largest_sum += networks.largest.particles as f64;
        if engine.steps().is_multiple_of(PRINT_EVERY) {
            println!(
                "step {:5} cycle {:.3}: {:5} contacts, {:3} networks, largest {:4} particles, strong subnetwork {:4} particles (mean F_n {:.2} m0 g)",
                engine.steps(),
                engine.time() / loaded.scene.time_unit(),
                row.contacts,
                networks.count,
                networks.largest.particles,
                strong.largest.particles,
                strong.mean_fn
            );
        }
    }
    println!(
        "{steps} steps: {contact_steps} contact forces read, mean largest network {:.0} particles",
        largest_sum / steps.max(1) as f64
    );
    Ok(())
}
