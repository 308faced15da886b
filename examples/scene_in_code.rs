//! A scene that is not the paper's, built in Rust and held as one `Simulation`: 300 small
//! spheres poured into a closed box with a tilted floor and settled for a while; the state is
//! read between steps, and the grains are then kicked upwards.
//!
//!     cargo run --release --example scene_in_code [DURATION_T0]

use bnp::{BoundaryParams, Scene, Simulation, SpeciesParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let duration: f64 = std::env::args().nth(1).map_or(Ok(2.0), |a| a.parse())?;
    let mut scene = Scene::from_toml("name = \"tilted_box\"\n[contact]\nmu = 0.3")?;
    scene.boundary = vec![
        BoundaryParams::cuboid("box", [0.0, 0.0, 10.0], [8.0, 8.0, 20.0]),
        BoundaryParams::plane("ramp", [0.0, 0.0, 1.0], [0.2, 0.0, 1.0]),
    ];
    let grain = SpeciesParams::default(); // Table I's small sphere
    scene.species = vec![SpeciesParams {
        count: 300,
        ..grain
    }];
    let mut sim = Simulation::with_particles(&scene, bnp::prepare::lattice_bed(&scene, 1)?)?;
    sim.run_duration(duration)?;
    let (t, contacts) = (sim.time(), sim.contacts().len());
    let energy = sim.series_row().get("kinetic_energy").unwrap_or(f64::NAN);
    println!("t = {t:.3} t0: kinetic energy {energy:.4} m0 g d0, {contacts} contacts");
    // Every grain kicked up at 1 d0/t0 (the new state is checked as a packing is).
    let kicked: Vec<_> = sim
        .velocities()
        .iter()
        .map(|v| *v + bnp::Vector::Z)
        .collect();
    // A copy: set_state changes the simulation the positions are borrowed from.
    let positions = sim.positions().to_vec();
    sim.set_state(&positions, &kicked)?;
    sim.step(100)?;
    let top = sim.positions().iter().map(|x| x.z).fold(f64::MIN, f64::max);
    println!("kicked: highest centre {top:.3} d0 after 100 more steps");
    Ok(())
}
