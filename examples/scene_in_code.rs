//! A scene that is not the paper's, built in Rust and held as one `Simulation`: 300 grains
//! poured into a closed box with a tilted floor, settled for a while; the state is read
//! between steps and the grains are then kicked upwards.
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
    scene.species = vec![SpeciesParams {
        name: "grain".into(),
        count: 300,
        ..Default::default()
    }];
    let mut sim = Simulation::with_particles(&scene, bnp::prepare::lattice_bed(&scene, 1)?)?;
    sim.run_duration(duration)?;
    let row = sim.series_row();
    let cell = |name| row.get(name).unwrap_or(f64::NAN);
    println!(
        "t = {:.3} t0: kinetic energy {:.4} m0 g d0, centre of mass z {:.3} d0, {} contacts",
        sim.time(),
        cell("kinetic_energy"),
        cell("small_com_z"),
        sim.contacts().len()
    );
    let kicked: Vec<_> = sim
        .velocities()
        .iter()
        .map(|v| *v + bnp::Vector::Z)
        .collect();
    let positions = sim.positions().to_vec();
    sim.set_state(&positions, &kicked)?;
    sim.step(100)?;
    let top = sim.positions().iter().map(|x| x.z).fold(f64::MIN, f64::max);
    println!("kicked up at 1 d0/t0: highest centre {top:.3} d0 after 100 more steps");
    Ok(())
}
