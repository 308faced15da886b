//! Beverloo's law from a sweep of silo discharges (`scenes/sweeps/silo_orifice.toml`): each
//! case's steady mass flow (`bnp::discharge::steady_discharge` on its removed.csv), the bed's
//! bulk density from its packing, and C and k fitted with their errors.
//!
//!     cargo run --release --example beverloo SWEEP_DIR

use bnp::discharge::{bulk_density, fit_beverloo, steady_discharge};
use bnp::scene::{load_scene, read_packing};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let sweep = PathBuf::from(std::env::args().nth(1).ok_or("usage: beverloo SWEEP_DIR")?);
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&sweep)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("removed.csv").exists())
        .collect();
    cases.sort();
    let mut flows = Vec::new();
    let mut rho_b = f64::NAN;
    let mut g = 1.0;
    println!("case,D_d0,discharged_m0,window_start_t0,window_end_t0,W_m0_per_t0,W_first_half,W_second_half");
    for case in &cases {
        let loaded = load_scene(&case.join("scene.toml"), &[])?;
        let scene = &loaded.scene;
        g = scene.gravity.g;
        let floor = (scene.boundary.iter())
            .find(|b| b.name == "floor")
            .ok_or("the silo has no boundary named `floor`")?;
        let tube = (scene.boundary.iter())
            .find(|b| b.name == "tube")
            .ok_or("the silo has no boundary named `tube`")?;
        let orifice = 2.0 * floor.hole_radius.unwrap_or(0.0);
        let density = scene.species[0].density;
        let mass = |p: &bnp::scene::PackedParticle| {
            density * std::f64::consts::PI / 6.0 * (2.0 * p.radius).powi(3)
        };
        let packing = read_packing(&loaded.base_dir.join(scene.packing.file.as_ref().unwrap()))?;
        let masses: Vec<f64> = packing.iter().map(mass).collect();
        let heights: Vec<f64> = packing.iter().map(|p| p.position.z).collect();
        // The bed's bulk density between 3 d0 above the floor and 3 d0 below its surface.
        let top = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        rho_b = bulk_density(
            &heights,
            &masses,
            tube.radius.unwrap_or(0.0),
            (3.0, top - 3.0),
        );
        let mut reader = csv::Reader::from_path(case.join("removed.csv"))?;
        let removed: Vec<(f64, f64)> = reader
            .deserialize::<(f64, i64, f64)>()
            .map(|r| r.map(|(t, _, m)| (t, m)))
            .collect::<Result<_, _>>()?;
        let name = case.file_name().unwrap_or_default().to_string_lossy();
        match steady_discharge(&removed, masses.iter().sum()) {
            Some(d) => {
                println!(
                    "{name},{orifice},{:.1},{:.2},{:.2},{:.3},{:.3},{:.3}",
                    d.discharged, d.window.0, d.window.1, d.rate, d.halves.0, d.halves.1
                );
                flows.push((orifice, d.rate));
            }
            None => println!(
                "{name},{orifice},{},,,,,(clogged or too few removals)",
                removed.len()
            ),
        }
    }
    println!("bulk density rho_b = {rho_b:.4} m0/d0^3");
    let fit = fit_beverloo(&flows, rho_b, g, 1.0).ok_or("fewer than two orifices flowed")?;
    println!(
        "Beverloo fit over {} orifices: C = {:.3} +- {:.3}, k = {:.2} +- {:.2}",
        flows.len(),
        fit.c,
        fit.c_error,
        fit.k,
        fit.k_error
    );
    Ok(())
}
