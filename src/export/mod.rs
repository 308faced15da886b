//! Exports of scenes to other DEM codes.

pub mod lammps;
