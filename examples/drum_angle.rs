//! The free surface's angle in each particle snapshot of a run (a rotating drum's dynamic
//! angle of repose; method in `bnp::post::free_surface`), seen along the drum's axis.
//!
//!     cargo run --release --example drum_angle RUN [x|y]

use bnp::post::free_surface::free_surface_angle;
use rapier3d_f64::math::Vector;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let run = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: drum_angle RUN [x|y]")?,
    );
    let axis = match std::env::args().nth(2).as_deref() {
        None | Some("x") => Vector::X,
        Some("y") => Vector::Y,
        Some(other) => return Err(format!("axis `{other}`: x or y").into()),
    };
    let mut snapshots: Vec<_> = std::fs::read_dir(run.join("snapshots"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().unwrap_or_default().to_string_lossy();
            name.starts_with("particles_") && name.ends_with(".csv")
        })
        .collect();
    snapshots.sort();
    println!("snapshot,angle_deg,bins");
    for path in snapshots {
        let particles = bnp::scene::read_packing(&path)?;
        let positions: Vec<Vector> = particles.iter().map(|p| p.position).collect();
        let radii: Vec<f64> = particles.iter().map(|p| p.radius).collect();
        match free_surface_angle(&positions, &radii, axis, 1.0) {
            Some(a) => println!(
                "{},{:.2},{}",
                path.file_name().unwrap_or_default().to_string_lossy(),
                a.degrees,
                a.bins
            ),
            None => println!("{},,0", path.display()),
        }
    }
    Ok(())
}
