//! `bnp diff A B`: two states of one bed compared particle by particle and contact by contact
//! (the library's [`bnp_analysis::diff`]), each side a bnp run or snapshot, a user's CSV files
//! with named columns, or a LAMMPS dump pair; a dump of a deck bnp exported is moved from its
//! container's frame to the lab's first.

use crate::engine::{ContactRecord, ParticleSet};
use crate::scene::Scene;
use bnp_analysis::diff::{read_csv_state, read_lammps_state, ContactState, ParticleState, State};
use rapier3d_f64::math::Vector;
use std::path::{Path, PathBuf};

/// A bnp engine's state as the diff reads it: the particles (with each one's force and torque
/// where `forces` gives them), and the contacts of `records`.
pub fn state_of(
    particles: &ParticleSet,
    forces: Option<(&[Vector], &[Vector])>,
    records: &[ContactRecord],
) -> State {
    State {
        particles: (0..particles.len())
            .map(|k| ParticleState {
                id: particles.ids[k],
                position: particles.position[k].to_array(),
                velocity: Some(particles.velocity[k].to_array()),
                spin: Some(particles.spin[k].to_array()),
                force: forces.map(|f| f.0[k].to_array()),
                torque: forces.map(|f| f.1[k].to_array()),
                mass: Some(particles.mass[k]),
            })
            .collect(),
        contacts: records
            .iter()
            .map(|r| {
                let tangential = r.force - r.normal_force * r.normal;
                ContactState::keyed(r.i, r.j, r.normal_force, Some(tangential.to_array()))
            })
            .collect(),
        step: None,
    }
}

/// How one side of `bnp diff` is read.
#[derive(Debug, Clone)]
pub struct SideRequest {
    /// A run directory, a particle CSV, or a LAMMPS `dump custom`.
    pub path: PathBuf,
    /// The contacts file, when not the one found beside the particles.
    pub contacts: Option<PathBuf>,
}

/// Options of `bnp diff` that apply to both sides.
#[derive(Debug, Clone)]
pub struct DiffOptions {
    /// The time (cycles, or t0 without vibration) of a run directory's snapshot or a deck's
    /// dump.
    pub at: Option<f64>,
    /// Names of a LAMMPS local dump's columns.
    pub lammps_columns: String,
}

/// The sibling `contacts_<x>` of a `particles_<x>` file (a bnp snapshot or a deck's dump),
/// if it exists.
fn sibling_contacts(particles: &Path) -> Option<PathBuf> {
    bnp_analysis::read::bnp_contacts_path(particles).filter(|p| p.is_file())
}

/// The scene of an exported deck or a run beside `dir`, if there is one.
fn scene_in(dir: &Path) -> Result<Option<Scene>, String> {
    let path = dir.join("scene.toml");
    if !path.is_file() {
        return Ok(None);
    }
    Scene::load(&path)
        .map(Some)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Reads one side; returns the state and what it is, for the report.
pub fn read_side(side: &SideRequest, options: &DiffOptions) -> Result<(State, String), String> {
    let path = &side.path;
    if path.is_dir() {
        return read_directory(path, side.contacts.as_deref(), options);
    }
    let contacts = side.contacts.clone().or_else(|| sibling_contacts(path));
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        let state = read_csv_state(path, contacts.as_deref()).map_err(|e| e.to_string())?;
        return Ok((state, format!("{} (CSV)", path.display())));
    }
    read_dump(path, contacts.as_deref(), None, options)
}

/// A LAMMPS dump pair at `step` (the dump's last without one), moved to the lab frame when a
/// deck bnp exported wrote it.
fn read_dump(
    atoms: &Path,
    local: Option<&Path>,
    step: Option<i64>,
    options: &DiffOptions,
) -> Result<(State, String), String> {
    let state = read_lammps_state(atoms, local, &options.lammps_columns, step)
        .map_err(|e| e.to_string())?;
    let dir = atoms.parent().unwrap_or(Path::new("."));
    let mut what = format!("{} (LAMMPS dump)", atoms.display());
    let exported = dir.join("in.bnp").is_file();
    if let (true, Some(scene)) = (exported, scene_in(dir)?) {
        let step = state.step.expect("a dump frame has a timestep");
        let t = step as f64 * scene.run.dt.expect("a deck's scene is resolved");
        let frame = scene.container_frame(t);
        if frame != [0.0; 3] {
            let [z, vz, az] = frame;
            what.push_str(&format!(
                ", moved from the deck's container frame to the lab's (z + {z:.6e}, vz + {vz:.6e}, fz + m {az:.6e} at t = {t} t0)"
            ));
            return Ok((state.shift(frame), what));
        }
    }
    Ok((state, what))
}

/// A bnp run directory's snapshot at `--at`, or an exported deck's dump pair at that time.
fn read_directory(
    dir: &Path,
    contacts: Option<&Path>,
    options: &DiffOptions,
) -> Result<(State, String), String> {
    let Some(scene) = scene_in(dir)? else {
        return Err(format!(
            "{}: neither a bnp run nor an exported deck (no scene.toml); give the particles file",
            dir.display()
        ));
    };
    let at = options.at.ok_or_else(|| {
        format!(
            "{} is a directory: say which time with --at T ({})",
            dir.display(),
            if scene.counts_cycles() {
                "cycles"
            } else {
                "t0"
            }
        )
    })?;
    if dir.join("in.bnp").is_file() {
        let dt = scene.run.dt.expect("a deck's scene is resolved");
        let step = (at * scene.time_unit() / dt).round() as i64;
        let atoms = dir.join(format!("particles_{step}.dump"));
        if !atoms.is_file() {
            return Err(format!(
                "{}: no dump at step {step} (t = {at}); the deck dumps at its run.snapshots",
                atoms.display()
            ));
        }
        let local = contacts
            .map(Path::to_owned)
            .or_else(|| Some(dir.join(format!("contacts_{step}.dump"))).filter(|p| p.is_file()));
        return read_dump(&atoms, local.as_deref(), Some(step), options);
    }
    let stem = crate::output::snapshot_stem(at);
    let particles = dir.join("snapshots").join(format!("particles_{stem}.csv"));
    if !particles.is_file() {
        return Err(format!(
            "{}: no snapshot at {at} (its run.snapshots name the times written)",
            particles.display()
        ));
    }
    let contacts = contacts
        .map(Path::to_owned)
        .or_else(|| sibling_contacts(&particles));
    let state = read_csv_state(&particles, contacts.as_deref()).map_err(|e| e.to_string())?;
    Ok((state, format!("{} (bnp snapshot)", particles.display())))
}
