//! Every committed scene loads, validates its packing, and runs in both modes.

use bnp::engine::{build_engine, DemEngine, Engine};
use bnp::scene::load_scene;
use std::path::Path;

#[test]
fn every_committed_scene_loads_and_runs_100_steps() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut scenes: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    assert!(scenes.len() >= 15, "the per-figure scenes are committed");
    for path in &scenes {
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
fn every_committed_scene_runs_in_impulse_mode() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "toml") {
            continue;
        }
        let loaded = load_scene(&path, &["run.mode=\"impulse\"".into()])
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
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
