//! `series.csv`: one row per interval, flushed row by row so an interrupted run keeps a
//! valid file.

use super::OutputError;
use std::fs::File;
use std::path::{Path, PathBuf};

/// One row of `series.csv`. Units in the field docs (and in the README).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SeriesRecord {
    /// Time, t0.
    pub t: f64,
    /// Time in vibration cycles (t f); equals t without vibration.
    pub cycle: f64,
    /// Base height, d0.
    pub base_z: f64,
    /// Height of the large sphere (mean over the largest species), d0; empty with one species.
    pub large_z: Option<f64>,
    /// Its vertical velocity, d0/t0.
    pub large_vz: Option<f64>,
    /// Centre-of-mass height of the other (small) particles, d0.
    pub small_com_z: f64,
    /// Their centre-of-mass vertical velocity, d0/t0.
    pub small_com_vz: f64,
    /// Mean particle-particle contacts per particle.
    pub coordination: f64,
    /// Particle-particle contacts.
    pub contacts: usize,
    /// Particle-wall contacts.
    pub wall_contacts: usize,
    /// Particle-base contacts.
    pub base_contacts: usize,
    /// Vertical force of the base on the particles, m0 g (the weight it carries at rest).
    pub base_force_z: f64,
    /// Translational + rotational kinetic energy, m0 g d0.
    pub kinetic_energy: f64,
    /// Largest overlap, d0.
    pub max_overlap: f64,
}

/// Writer of `series.csv`.
pub struct SeriesSink {
    writer: csv::Writer<File>,
    path: PathBuf,
}

impl SeriesSink {
    pub fn create(path: &Path) -> Result<SeriesSink, OutputError> {
        let writer = csv::Writer::from_path(path).map_err(|source| OutputError::Csv {
            path: path.to_owned(),
            source,
        })?;
        Ok(SeriesSink {
            writer,
            path: path.to_owned(),
        })
    }

    /// Reopens an existing series for a resumed run: rows past `keep_bytes` (written after the
    /// checkpoint) are dropped, new rows are appended without a header.
    pub fn resume(path: &Path, keep_bytes: u64) -> Result<SeriesSink, OutputError> {
        let io_err = |source| OutputError::Io {
            path: path.to_owned(),
            source,
        };
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io_err)?;
        file.set_len(keep_bytes).map_err(io_err)?;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(io_err)?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        Ok(SeriesSink {
            writer,
            path: path.to_owned(),
        })
    }

    /// Appends one row and flushes it.
    pub fn write(&mut self, record: &SeriesRecord) -> Result<(), OutputError> {
        let csv_err = |source| OutputError::Csv {
            path: self.path.clone(),
            source,
        };
        self.writer.serialize(record).map_err(csv_err)?;
        self.writer.flush().map_err(|source| OutputError::Io {
            path: self.path.clone(),
            source,
        })
    }
}
