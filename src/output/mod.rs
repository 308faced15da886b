//! Run outputs (design.md §5): the resolved scene, `series.csv`, and particle/contact
//! snapshots. Units: lengths d0, times t0, velocities d0/t0, forces m0 g, energies m0 g d0.

pub mod checkpoint;
mod series;
mod snapshot;
pub mod vtk;

pub use series::{SeriesRecord, SeriesSink};
pub use snapshot::{snapshot_stem, write_contacts, write_particles};

use std::path::{Path, PathBuf};

/// Problems creating or writing a run directory.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("output directory {0} already holds a run (series.csv); pass another --out, or --overwrite to replace it")]
    Occupied(PathBuf),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Csv { path: PathBuf, source: csv::Error },
}

/// A run's output directory.
#[derive(Debug, Clone)]
pub struct RunDirectory {
    pub root: PathBuf,
}

impl RunDirectory {
    /// Creates the directory (and `snapshots/`), refusing to overwrite an existing run unless
    /// `overwrite` is set.
    pub fn create(root: &Path, overwrite: bool) -> Result<RunDirectory, OutputError> {
        let dir = RunDirectory {
            root: root.to_owned(),
        };
        if dir.series_path().exists() && !overwrite {
            return Err(OutputError::Occupied(root.to_owned()));
        }
        let snapshots = dir.snapshot_dir();
        std::fs::create_dir_all(&snapshots).map_err(|source| OutputError::Io {
            path: snapshots,
            source,
        })?;
        Ok(dir)
    }

    pub fn series_path(&self) -> PathBuf {
        self.root.join("series.csv")
    }

    pub fn scene_path(&self) -> PathBuf {
        self.root.join("scene.toml")
    }

    pub fn checkpoint_path(&self) -> PathBuf {
        self.root.join("checkpoint.bin")
    }

    pub fn snapshot_dir(&self) -> PathBuf {
        self.root.join("snapshots")
    }

    /// Writes the resolved scene, atomically (temporary file, then rename).
    pub fn write_scene(&self, text: &str) -> Result<(), OutputError> {
        write_atomically(&self.scene_path(), text.as_bytes())
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename, so a reader never sees a
/// half-written file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|source| OutputError::Io {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(|source| OutputError::Io {
        path: path.to_owned(),
        source,
    })
}
