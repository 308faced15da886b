//! The bridge to LAMMPS, the field's reference DEM code: an input deck of the same scene
//! (`bnp export lammps`), its outputs read back as a bnp run (`bnp import lammps`), and the
//! speed and agreement benchmark (`bnp bench vs-lammps`).

pub mod deck;
mod error;
pub mod import;
mod regions;
pub mod vs_lammps;

pub use error::ExportError;
