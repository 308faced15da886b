//! Exports of scenes to other DEM codes.

pub mod import;
pub mod lammps;
