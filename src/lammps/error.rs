//! Why a scene could not be written as a LAMMPS deck (the deck and its regions share it).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
/// Why a scene could not be written as a LAMMPS deck.
pub enum ExportError {
    #[error("LAMMPS cannot express {feature}: {why}; change the scene (e.g. --set {key}=...) to export it")]
    /// The scene uses something LAMMPS cannot express.
    Unsupported {
        /// The feature.
        feature: String,
        /// Why LAMMPS cannot have it.
        why: String,
        /// The scene key that asks for it.
        key: String,
    },
    #[error("cannot write {path}: {source}")]
    /// A deck file could not be written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}
