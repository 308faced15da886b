//! Snapshots: `particles_<time>.csv` and `contacts_<time>.csv`, written atomically.

use super::{write_atomically, OutputError};
use crate::engine::ContactRecord;
use crate::scene::Scene;
use crate::world::ParticleSet;
use std::fmt::Write;
use std::path::Path;

/// File-name stem of a snapshot at `time` (in cycles, or t0 without vibration).
pub fn snapshot_stem(time: f64) -> String {
    format!("{time:.3}")
}

/// Particle snapshot: id, species, x, y, z, radius (d0), vx, vy, vz (d0/t0), wx, wy, wz (1/t0).
pub fn write_particles(
    path: &Path,
    scene: &Scene,
    particles: &ParticleSet,
) -> Result<(), OutputError> {
    let mut text = String::from("id,species,x,y,z,radius,vx,vy,vz,wx,wy,wz\n");
    for i in 0..particles.len() {
        let (x, v, w) = (
            particles.position[i],
            particles.velocity[i],
            particles.spin[i],
        );
        writeln!(
            text,
            "{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            particles.ids[i],
            scene.species[particles.species[i]].name,
            x.x,
            x.y,
            x.z,
            particles.radius[i],
            v.x,
            v.y,
            v.z,
            w.x,
            w.y,
            w.z
        )
        .expect("writing to a String cannot fail");
    }
    write_atomically(path, text.as_bytes())
}

/// Contact snapshot: i, j (wall -1, base -2), kind, contact point px py pz (d0), unit normal
/// nx ny nz (from j to i), overlap (d0), fn (signed normal force), ft (|tangential force|) and
/// the force on i fx fy fz, all forces in m0 g.
pub fn write_contacts(path: &Path, records: &[ContactRecord]) -> Result<(), OutputError> {
    let mut text = String::from("i,j,kind,px,py,pz,nx,ny,nz,overlap,fn,ft,fx,fy,fz\n");
    for r in records {
        writeln!(
            text,
            "{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            r.i,
            r.j,
            r.kind.as_str(),
            r.point.x,
            r.point.y,
            r.point.z,
            r.normal.x,
            r.normal.y,
            r.normal.z,
            r.overlap,
            r.normal_force,
            r.tangential_force,
            r.force.x,
            r.force.y,
            r.force.z
        )
        .expect("writing to a String cannot fail");
    }
    write_atomically(path, text.as_bytes())
}
