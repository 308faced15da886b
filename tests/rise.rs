//! The Brazil-nut rise itself, simulated: `scenes/quick_rise.toml` (the half-depth bed, 3800
//! small spheres, a D = 4.5 d0 sphere, Table I's drive and law) rises within three cycles, and
//! the same bed with frictionless walls does not (the paper's wall-driven convection).

mod common;

use bnp::post::metrics::{metrics_of_run, RunMetrics, DEFAULT_RISE_FRACTION};
use bnp::scene::load_scene;
use std::path::Path;

/// Four cycles of the quick-rise bed with `overrides`, and the metrics of the run.
fn four_cycles(overrides: &[&str]) -> RunMetrics {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick_rise.toml");
    let mut overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    overrides.push("run.snapshots=[]".into());
    let (_dir, run) = common::run_in_tempdir(&load_scene(&scene, &overrides).unwrap());
    metrics_of_run(
        &bnp::output::RunDirectory::open(&run),
        DEFAULT_RISE_FRACTION,
    )
    .unwrap()
}

/// The three packings of the scene (seeds 1, 2, 3; `bnp prepare scenes/quick_rise.toml --seed
/// S`), four cycles each, measured by 6909c62 (docs/results.md, "The quick rise"): rise cycle
/// 3, 3, 3; rise rate 7.16, 7.52, 7.41 d0/cycle; final height above the small spheres' centre
/// of mass 6.52, 6.00, 6.32 d0. The test runs seed 1's packing (the committed one) and holds
/// each metric to the three seeds' mean within twice their standard deviation.
const RISE_RATE: (f64, f64) = (7.364, 2.0 * 0.182);
const FINAL_HEIGHT_ABOVE_COM: (f64, f64) = (6.279, 2.0 * 0.263);

#[test]
fn the_large_sphere_rises_within_three_cycles_and_not_with_frictionless_walls() {
    let _one_at_a_time = common::multi_threaded();
    let rises = four_cycles(&[]);
    assert_eq!(rises.cycles, 4);
    assert_eq!(rises.rise_cycle, Some(3), "{rises:?}");
    let rate = rises.rise_rate.unwrap();
    assert!(
        (rate - RISE_RATE.0).abs() <= RISE_RATE.1,
        "rise rate {rate} d0/cycle, expected {} +- {}",
        RISE_RATE.0,
        RISE_RATE.1
    );
    let above = rises.final_height_above_com.unwrap();
    assert!(
        (above - FINAL_HEIGHT_ABOVE_COM.0).abs() <= FINAL_HEIGHT_ABOVE_COM.1,
        "final height above the centre of mass {above} d0, expected {} +- {}",
        FINAL_HEIGHT_ABOVE_COM.0,
        FINAL_HEIGHT_ABOVE_COM.1
    );
    // Without wall friction the convection roll that carries the sphere up has no driver:
    // it stays deep in the bed (measured: -10.9 d0 below the centre of mass, no rise cycle).
    let still = four_cycles(&["wall.mu=0.0"]);
    assert_eq!(still.rise_cycle, None, "{still:?}");
    let above = still.final_height_above_com.unwrap();
    assert!(
        above < 0.0,
        "frictionless walls: the sphere ends {above} d0 above the centre of mass"
    );
}
