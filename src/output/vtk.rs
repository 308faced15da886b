//! ParaView output (vtkio): particles as a `.vtp` point cloud (radius, velocity, species, id)
//! and contacts as a `.vtp` of lines carrying F_n, F_t and the kind (wall and base contacts
//! end at their contact point), the boundaries' surfaces where they were as triangles, plus
//! `.pvd` collections that list the snapshots by time.
//! Fig. 11 is these contacts filtered on F_n > mean F_n, coloured and sized by F_n.

use super::sink::{Sink, SnapshotSchedule};
use super::snapshot_csv::snapshot_schedule;
use super::{write_atomically, OutputError, RunDirectory};
use crate::boundary::Surface;
use crate::engine::ParticleSet;
use crate::engine::{ContactKind, ContactRecord, Engine, Recording};
use crate::scene::LoadedScene;
use std::path::Path;
use vtkio::model::*;

fn vtk_error(path: &Path, e: impl std::fmt::Display) -> OutputError {
    OutputError::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn export(path: &Path, title: &str, piece: PolyDataPiece) -> Result<(), OutputError> {
    let vtk = Vtk {
        version: Version::new((1, 0)),
        title: title.into(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    // vtkio picks the format from the extension: stage as `x.partial.vtp`, then rename.
    let staged = path.with_extension("partial.vtp");
    vtk.export(&staged).map_err(|e| vtk_error(&staged, e))?;
    std::fs::rename(&staged, path).map_err(|source| OutputError::Io {
        path: path.to_owned(),
        source,
    })
}

fn scalars(name: &str, values: Vec<f64>) -> Attribute {
    Attribute::DataArray(DataArray::scalars(name, 1).with_data(values))
}

fn vectors(name: &str, values: Vec<f64>) -> Attribute {
    Attribute::DataArray(DataArray::vectors(name).with_data(values))
}

/// Particles: points at the centres, one vertex each, with radius (d0), velocity (d0/t0),
/// species index and id.
pub fn write_particles_vtp(path: &Path, particles: &ParticleSet) -> Result<(), OutputError> {
    let n = particles.len();
    let flat = |v: &[rapier3d_f64::math::Vector]| {
        v.iter().flat_map(|x| [x.x, x.y, x.z]).collect::<Vec<f64>>()
    };
    let piece = PolyDataPiece {
        points: IOBuffer::F64(flat(&particles.position)),
        verts: Some(VertexNumbers::XML {
            connectivity: (0..n as u64).collect(),
            offsets: (1..=n as u64).collect(),
        }),
        lines: None,
        polys: None,
        strips: None,
        data: Attributes {
            point: vec![
                scalars("radius", particles.radius.clone()),
                vectors("velocity", flat(&particles.velocity)),
                scalars(
                    "species",
                    particles.species.iter().map(|&s| s as f64).collect(),
                ),
                scalars("id", particles.ids.iter().map(|&i| i as f64).collect()),
            ],
            cell: vec![],
        },
    };
    export(path, "bnp particles", piece)
}

/// Contacts: a line per contact between the two centres (to the contact point for wall and
/// base), with F_n and |F_t| (m0 g) and kind (0 particle, 1 wall, 2 base, 3 a `[[boundary]]`)
/// as cell data.
pub fn write_contacts_vtp(
    path: &Path,
    particles: &ParticleSet,
    records: &[ContactRecord],
) -> Result<(), OutputError> {
    let index = particles.index_by_id();
    let mut points: Vec<f64> = particles
        .position
        .iter()
        .flat_map(|x| [x.x, x.y, x.z])
        .collect();
    let mut connectivity = Vec::with_capacity(2 * records.len());
    let (mut fn_values, mut ft_values, mut kinds) = (Vec::new(), Vec::new(), Vec::new());
    // A body's own contacts (its id as i) are not drawn: the body is no point of the file.
    let records: Vec<&ContactRecord> = (records.iter())
        .filter(|r| r.i > crate::engine::body_id(0))
        .collect();
    for r in &records {
        let i = index.of(r.i) as u64;
        let j = match r.kind {
            ContactKind::Particle => index.of(r.j) as u64,
            ContactKind::Wall | ContactKind::Base | ContactKind::Boundary | ContactKind::Body => {
                points.extend([r.point.x, r.point.y, r.point.z]);
                (points.len() / 3 - 1) as u64
            }
        };
        connectivity.extend([i, j]);
        fn_values.push(r.normal_force);
        ft_values.push(r.tangential_force);
        kinds.push(match r.kind {
            ContactKind::Particle => 0.0,
            ContactKind::Wall => 1.0,
            ContactKind::Base => 2.0,
            ContactKind::Boundary => 3.0,
            ContactKind::Body => 4.0,
        });
    }
    let piece = PolyDataPiece {
        points: IOBuffer::F64(points),
        verts: None,
        lines: Some(VertexNumbers::XML {
            offsets: (1..=records.len() as u64).map(|k| 2 * k).collect(),
            connectivity,
        }),
        polys: None,
        strips: None,
        data: Attributes {
            point: vec![],
            cell: vec![
                scalars("fn", fn_values),
                scalars("ft", ft_values),
                scalars("kind", kinds),
            ],
        },
    };
    export(path, "bnp contacts", piece)
}

/// The boundaries' `surfaces` (in the scene's order) as triangles, each with its boundary's
/// index as cell data (`boundary`).
pub fn write_boundaries_vtp(path: &Path, surfaces: &[Surface]) -> Result<(), OutputError> {
    write_surfaces_vtp(path, surfaces, "boundary")
}

/// `surfaces` as triangles, each with its surface's index as the cell data `label`.
fn write_surfaces_vtp(path: &Path, surfaces: &[Surface], label: &str) -> Result<(), OutputError> {
    let (mut points, mut connectivity, mut index) = (Vec::new(), Vec::new(), Vec::new());
    for (k, surface) in surfaces.iter().enumerate() {
        let first = (points.len() / 3) as u64;
        points.extend(surface.vertices.iter().flat_map(|v| [v.x, v.y, v.z]));
        for t in &surface.triangles {
            connectivity.extend(t.map(|v| first + v as u64));
            index.push(k as f64);
        }
    }
    let triangles = index.len() as u64;
    let piece = PolyDataPiece {
        points: IOBuffer::F64(points),
        verts: None,
        lines: None,
        polys: Some(VertexNumbers::XML {
            connectivity,
            offsets: (1..=triangles).map(|k| 3 * k).collect(),
        }),
        strips: None,
        data: Attributes {
            point: vec![],
            cell: vec![scalars(label, index)],
        },
    };
    export(path, &format!("bnp {label} surfaces"), piece)
}

/// A ParaView collection listing `(time, file name)` entries, rewritten atomically.
pub fn write_collection(path: &Path, entries: &[(f64, String)]) -> Result<(), OutputError> {
    let mut text = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
    );
    for (time, file) in entries {
        text.push_str(&format!(
            "    <DataSet timestep=\"{time}\" part=\"0\" file=\"{file}\"/>\n"
        ));
    }
    text.push_str("  </Collection>\n</VTKFile>\n");
    write_atomically(path, text.as_bytes())
}

/// Writes the particle and contact `.vtp` files at the scene's snapshot times, and keeps the
/// `.pvd` collections listing every one written (a resumed run's earlier ones included).
pub struct VtkSink {
    dir: RunDirectory,
    schedule: SnapshotSchedule,
    scene: crate::scene::Scene,
    /// Each boundary's drawn size (infinite shapes), from the packing, d0.
    extents: Vec<f64>,
}

impl VtkSink {
    /// The sink of `loaded`'s VTK snapshots into `dir`, the first `done` already written.
    pub fn new(dir: &RunDirectory, loaded: &LoadedScene, done: usize) -> VtkSink {
        let scene = loaded.scene.clone();
        let set = scene.boundary_set(&scene.container());
        let positions: Vec<_> = loaded.particles.iter().map(|p| p.position).collect();
        let extents = set.extents_for(&positions);
        VtkSink {
            dir: dir.clone(),
            schedule: snapshot_schedule(loaded, done),
            scene,
            extents,
        }
    }
}

impl Sink for VtkSink {
    fn recording_needed(&self, engine: &dyn Engine) -> Recording {
        Recording::Full.when(self.schedule.due_soon(engine.time(), engine.dt()))
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let Some(stem) = self.schedule.due(engine.time(), engine.dt()) else {
            return Ok(());
        };
        let records = engine.contact_records().unwrap_or(&[]);
        write_particles_vtp(&self.dir.vtp("particles", &stem), engine.particles())?;
        write_contacts_vtp(
            &self.dir.vtp("contacts", &stem),
            engine.particles(),
            records,
        )?;
        // The container's boundaries follow its drive as it is now (a live change included).
        let set = self.scene.boundary_set(engine.container());
        write_boundaries_vtp(
            &self.dir.vtp("boundaries", &stem),
            &set.surfaces_at(engine.time(), &self.extents),
        )?;
        // Each body's surface at its pose, the body's index as cell data (`body`).
        if let Some(view) = engine.bodies() {
            let surfaces: Vec<Surface> = (0..view.bodies.len())
                .map(|k| view.bodies[k].surface(&view.states[k]))
                .collect();
            write_surfaces_vtp(&self.dir.vtp("bodies", &stem), &surfaces, "body")?;
        }
        self.schedule.advance();
        let written = self.schedule.written();
        let kinds: &[&str] = if engine.bodies().is_some() {
            &["particles", "contacts", "boundaries", "bodies"]
        } else {
            &["particles", "contacts", "boundaries"]
        };
        for &kind in kinds {
            let entries: Vec<(f64, String)> = written
                .iter()
                .map(|(t, s)| (*t, format!("{kind}_{s}.vtp")))
                .collect();
            write_collection(&self.dir.collection(kind), &entries)?;
        }
        Ok(())
    }
}
