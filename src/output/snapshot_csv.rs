//! Snapshots: `particles_<time>.csv`, `contacts_<time>.csv` and, with `[[body]]`s,
//! `bodies_<time>.csv`, written atomically at the scene's snapshot times by [`SnapshotSink`].

use super::sink::OutputPosition;
use super::sink::{Sink, SnapshotSchedule};
use super::{write_atomically_with, OutputError, RunDirectory};
use crate::engine::{BodiesView, ParticleSet};
use crate::engine::{ContactRecord, Engine, Recording};
use crate::scene::{LoadedScene, Scene};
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
    write_atomically_with(path, |text| {
        writeln!(text, "id,species,x,y,z,radius,vx,vy,vz,wx,wy,wz")?;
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
            )?;
        }
        Ok(())
    })
}

/// Contact snapshot: i, j (wall -1, base -2; boundary k of the scene's `[[boundary]]` list
/// -(k + 1)), kind (particle, wall, base or the boundary's name), contact point px py pz (d0), unit normal
/// nx ny nz (from j to i), overlap (d0), fn (signed normal force), ft (|tangential force|) and
/// the force on i fx fy fz, all forces in m0 g.
pub fn write_contacts(
    path: &Path,
    records: &[ContactRecord],
    boundary_names: &[String],
) -> Result<(), OutputError> {
    write_atomically_with(path, |text| {
        writeln!(text, "i,j,kind,px,py,pz,nx,ny,nz,overlap,fn,ft,fx,fy,fz")?;
        for r in records {
            writeln!(
                text,
                "{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
                r.i,
                r.j,
                r.kind.name(r.j, boundary_names),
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
            )?;
        }
        Ok(())
    })
}

/// Bodies' snapshot: name, then each body's [`super::series::BODY_QUANTITIES`] (x, y, z in
/// d0, vx, vy, vz in d0/t0, the body-to-lab quaternion qw, qx, qy, qz, wx, wy, wz in 1/t0,
/// tilt in degrees), then its force fx, fy, fz (m0 g) and torque tx, ty, tz (m0 g d0, about
/// its centre of mass) at the last evaluation.
pub fn write_bodies(path: &Path, bodies: &BodiesView) -> Result<(), OutputError> {
    write_atomically_with(path, |text| {
        let quantities = super::series::BODY_QUANTITIES.join(",");
        writeln!(text, "name,{quantities},fx,fy,fz,tx,ty,tz")?;
        for k in 0..bodies.bodies.len() {
            write!(text, "{}", bodies.bodies[k].name)?;
            let (f, t) = (bodies.force[k], bodies.torque[k]);
            let values = super::series::body_values(bodies, k);
            for v in values.iter().chain(&[f.x, f.y, f.z, t.x, t.y, t.z]) {
                write!(text, ",{v:e}")?;
            }
            writeln!(text)?;
        }
        Ok(())
    })
}

/// Writes the particle and contact CSV snapshots at the scene's snapshot times.
pub struct SnapshotSink {
    dir: RunDirectory,
    scene: Scene,
    schedule: SnapshotSchedule,
}

impl SnapshotSink {
    /// The sink of `loaded`'s snapshots into `dir`, the first `done` already written.
    pub fn new(dir: &RunDirectory, loaded: &LoadedScene, done: usize) -> SnapshotSink {
        SnapshotSink {
            dir: dir.clone(),
            scene: loaded.scene.clone(),
            schedule: snapshot_schedule(loaded, done),
        }
    }
}

/// The snapshot times of a loaded scene, the first `done` already written.
pub(crate) fn snapshot_schedule(loaded: &LoadedScene, done: usize) -> SnapshotSchedule {
    let scene = &loaded.scene;
    SnapshotSchedule::new(
        &scene.run.snapshots,
        scene.time_unit(),
        scene.duration_t0(),
        loaded.dt(),
        done,
    )
}

impl Sink for SnapshotSink {
    fn recording_needed(&self, engine: &dyn Engine) -> Recording {
        Recording::Full.when(self.schedule.due_soon(engine.time(), engine.dt()))
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let Some(stem) = self.schedule.due(engine.time(), engine.dt()) else {
            return Ok(());
        };
        write_particles(
            &self.dir.particles_csv(&stem),
            &self.scene,
            engine.particles(),
        )?;
        write_contacts(
            &self.dir.contacts_csv(&stem),
            engine.contact_records().unwrap_or(&[]),
            &self.scene.boundary_names(),
        )?;
        if let Some(bodies) = engine.bodies() {
            write_bodies(&self.dir.bodies_csv(&stem), &bodies)?;
        }
        self.schedule.advance();
        Ok(())
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        position.snapshots_written = self.schedule.done() as u64;
        Ok(())
    }
}
