//! Beverloo's law from a sweep of silo or hopper discharges (`scenes/sweeps/silo_orifice.toml`,
//! `scenes/sweeps/hopper_orifice.toml`): each case's steady mass flow
//! (`bnp::post::discharge::steady_discharge` on its removed.csv), the bed's bulk density from its
//! packing, and C and k fitted with their errors.
//!
//!     cargo run --release --example beverloo SWEEP_DIR
//!
//! Also draws the flows against D with the fit and the literature's law: SWEEP_DIR/beverloo.svg.

use bnp::post::discharge::{bulk_density, fit_beverloo, hopper_bulk_density, steady_discharge};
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
    // Half the difference of each flow's two halves: how steady it was.
    let mut spreads = Vec::new();
    let mut rho_b = f64::NAN;
    let mut g = 1.0;
    let mut silo_radius = f64::NAN;
    println!("case,D_d0,discharged_m0,window_start_t0,window_end_t0,W_m0_per_t0,W_first_half,W_second_half");
    for case in &cases {
        let loaded = load_scene(&case.join("scene.toml"), &[])?;
        let scene = &loaded.scene;
        g = scene.gravity.g;
        let named = |name: &str| scene.boundary.iter().find(|b| b.name == name);
        let tube = named("tube").ok_or("the silo has no boundary named `tube`")?;
        silo_radius = tube.radius.unwrap_or(f64::NAN);
        let density = scene.species[0].density;
        let mass = |p: &bnp::scene::PackedParticle| {
            density * std::f64::consts::PI / 6.0 * (2.0 * p.radius).powi(3)
        };
        let packing = read_packing(&loaded.base_dir.join(scene.packing.file.as_ref().unwrap()))?;
        let masses: Vec<f64> = packing.iter().map(mass).collect();
        let heights: Vec<f64> = packing.iter().map(|p| p.position.z).collect();
        // A flat-bottomed silo's orifice is its floor's hole; a hopper's, its cone's open rim.
        let orifice = match (named("floor"), named("cone")) {
            (Some(floor), _) => {
                rho_b = bulk_density(&heights, &masses, silo_radius);
                2.0 * floor.hole_radius.unwrap_or(0.0)
            }
            (None, Some(cone)) => {
                let (rim, top) = (cone.radius_bottom.unwrap_or(0.0), silo_radius);
                let (length, centre) = (
                    cone.length.unwrap_or(0.0),
                    cone.center.unwrap_or([0.0; 3])[2],
                );
                let bottom = centre - 0.5 * length;
                rho_b =
                    hopper_bulk_density(&heights, &masses, (bottom, rim), (bottom + length, top));
                2.0 * rim
            }
            (None, None) => return Err("the silo has neither a `floor` nor a `cone`".into()),
        };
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
                spreads.push(0.5 * (d.halves.0 - d.halves.1).abs());
            }
            None => println!(
                "{name},{orifice},{},,,,,(clogged or too few removals)",
                removed.len()
            ),
        }
    }
    println!("bulk density rho_b = {rho_b:.4} m0/d0^3");
    // All orifices, and those the silo is wide enough for by the usual rule (silo diameter
    // at least 2.5 D: Nedderman, Statics and Kinematics of Granular Materials, 1992).
    let narrow: Vec<(f64, f64)> = (flows.iter().copied())
        .filter(|&(o, _)| 2.0 * silo_radius >= 2.5 * o)
        .collect();
    let mut fitted = None;
    for (which, flows) in [("all", &flows), ("D <= silo diameter / 2.5", &narrow)] {
        let fit = fit_beverloo(flows, rho_b, g, 1.0).ok_or("fewer than two orifices flowed")?;
        fitted.get_or_insert(fit);
        println!(
            "Beverloo fit, {which} ({} orifices): C = {:.3} +- {:.3}, k = {:.2} +- {:.2}",
            flows.len(),
            fit.c,
            fit.c_error,
            fit.k,
            fit.k_error
        );
    }
    let fit = fitted.expect("fitted above");
    let law = |c: f64, k: f64| -> Vec<(f64, f64, f64)> {
        (0..=12)
            .map(|n| 4.0 + 0.5 * n as f64)
            .map(|o| (o, c * rho_b * g.sqrt() * (o - k).max(0.0).powf(2.5), 0.0))
            .collect()
    };
    let measured = (flows.iter().zip(&spreads))
        .map(|(&(o, w), &s)| (o, w, s))
        .collect();
    let path = bnp::post::plot::plot_spread(
        &sweep.join("beverloo.svg"),
        &format!(
            "{}: mass flow against orifice diameter",
            sweep.file_name().unwrap_or_default().to_string_lossy()
        ),
        ("orifice diameter D (d0)", "mass flow W (m0/t0)"),
        &[
            (
                "bnp (bars: half the difference of the two halves)".into(),
                measured,
            ),
            (
                format!("fit: C = {:.3}, k = {:.2}", fit.c, fit.k),
                law(fit.c, fit.k),
            ),
            ("Beverloo 1961: C = 0.58, k = 1.5".into(), law(0.58, 1.5)),
        ],
    )?;
    println!("plot: {}", path.display());
    Ok(())
}
