//! `bnp import lammps`: turns the outputs of an exported deck's LAMMPS run (its `series.csv`,
//! `particles_<step>.dump`, `contacts_<step>.dump` and the `scene.toml` written beside the
//! deck) into a bnp run directory, so `bnp plot`, `bnp analyze` and `bnp compare` treat it as
//! any run. Dumped positions and velocities are in the container frame; they are moved back to
//! the lab frame with the base's z(t) and velocity.

use crate::output::{snapshot_stem, write_atomically, OutputError, RunDirectory, SeriesColumn};
use crate::scene::{Scene, SceneError};
use bnp_analysis::read::read_lammps_dump;
use bnp_analysis::AnalysisError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why a LAMMPS run could not be imported.
pub enum ImportError {
    #[error(transparent)]
    /// The exported scene is invalid.
    Scene(#[from] SceneError),
    #[error(transparent)]
    /// A dump could not be read.
    Read(#[from] AnalysisError),
    #[error(transparent)]
    /// An output could not be written.
    Output(#[from] OutputError),
    #[error("{0}")]
    /// A file the import needs is missing.
    Missing(String),
}

/// Imports the LAMMPS run in `lammps_dir` into the new run directory `out`; returns the
/// snapshot stems written.
pub fn import_lammps(lammps_dir: &Path, out: &Path) -> Result<Vec<String>, ImportError> {
    let scene_path = lammps_dir.join("scene.toml");
    let text = std::fs::read_to_string(&scene_path).map_err(|_| {
        ImportError::Missing(format!(
            "{} not found: import the directory `bnp export lammps` wrote and LAMMPS ran in",
            scene_path.display()
        ))
    })?;
    let mut scene = Scene::from_toml_str(&text, &scene_path)?;
    scene.resolve_defaults();
    let series = lammps_dir.join("series.csv");
    if !series.exists() {
        return Err(ImportError::Missing(format!(
            "{} not found: run the deck first (lmp -in in.bnp)",
            series.display()
        )));
    }
    let header = std::fs::read_to_string(&series)
        .ok()
        .and_then(|text| text.lines().next().map(String::from))
        .unwrap_or_default();
    if header != SeriesColumn::header() {
        return Err(ImportError::Missing(format!(
            "{}: its header `{header}` is not bnp's series columns `{}`; export the deck again with this bnp (bnp export lammps) and rerun it",
            series.display(),
            SeriesColumn::header()
        )));
    }
    let dir = RunDirectory::create(out)?;
    std::fs::copy(&series, dir.series_path()).map_err(|source| OutputError::Io {
        path: dir.series_path(),
        source,
    })?;
    dir.write_scene(&text)?;
    let dt = scene.run.dt.expect("resolve_defaults sets dt");
    let mut stems = Vec::new();
    let mut dumps: Vec<(u64, PathBuf)> = std::fs::read_dir(lammps_dir)
        .map_err(|source| OutputError::Io {
            path: lammps_dir.to_owned(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let step = name
                .strip_prefix("particles_")?
                .strip_suffix(".dump")?
                .parse()
                .ok()?;
            Some((step, p))
        })
        .collect();
    dumps.sort();
    for (step, particles) in dumps {
        let t = step as f64 * dt;
        let [base_z, base_vz, _] = scene.container_frame(t);
        let stem = snapshot_stem(t / scene.time_unit());
        write_lab_particles(
            &particles,
            &scene,
            base_z,
            base_vz,
            &dir.particles_csv(&stem),
        )?;
        let contacts = lammps_dir.join(format!("contacts_{step}.dump"));
        let snapshot = bnp_analysis::read::read_lammps(
            &particles,
            &contacts,
            bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS,
            None,
        )?;
        let mut text = String::from("i,j,kind,px,py,pz,fn\n");
        for c in &snapshot.contacts {
            let (a, b) = (&snapshot.particles[c.i], &snapshot.particles[c.j]);
            let _ = writeln!(
                text,
                "{},{},particle,{:e},{:e},{:e},{:e}",
                a.id,
                b.id,
                c.point[0],
                c.point[1],
                c.point[2] + base_z,
                c.normal_force
            );
        }
        write_atomically(&dir.contacts_csv(&stem), text.as_bytes())?;
        stems.push(stem);
    }
    Ok(stems)
}

/// A LAMMPS `dump custom` frame as bnp's particles CSV, in the lab frame.
fn write_lab_particles(
    dump: &Path,
    scene: &Scene,
    base_z: f64,
    base_vz: f64,
    out: &Path,
) -> Result<(), ImportError> {
    let frames = read_lammps_dump(dump)?;
    let frame = frames.last().expect("a dump holds a frame");
    let column =
        |name: &str| {
            frame.columns.iter().position(|c| c == name).ok_or_else(|| {
                ImportError::Missing(format!("{}: no `{name}` column", dump.display()))
            })
        };
    let (id, kind, radius, x, y, z) = (
        column("id")?,
        column("type")?,
        column("radius")?,
        column("x")?,
        column("y")?,
        column("z")?,
    );
    let (vx, vy, vz) = (column("vx")?, column("vy")?, column("vz")?);
    // Spins where the dump has them (decks of bnp 0.1 before omegax were dumped do not).
    let spin: Option<Vec<usize>> = ["omegax", "omegay", "omegaz"]
        .iter()
        .map(|name| frame.columns.iter().position(|c| c == name))
        .collect();
    let mut text = String::from("id,species,x,y,z,radius,vx,vy,vz,wx,wy,wz\n");
    for (_, row) in &frame.rows {
        let species = scene
            .species
            .get(row[kind] as usize - 1)
            .map_or("?", |s| s.name.as_str());
        let w = spin.as_ref().map_or(",,".to_string(), |k| {
            format!("{:e},{:e},{:e}", row[k[0]], row[k[1]], row[k[2]])
        });
        let _ = writeln!(
            text,
            "{},{species},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{w}",
            row[id] as i64,
            row[x],
            row[y],
            row[z] + base_z,
            row[radius],
            row[vx],
            row[vy],
            row[vz] + base_vz
        );
    }
    write_atomically(out, text.as_bytes())?;
    Ok(())
}
