//! `series.csv`: one row per interval, flushed row by row so an interrupted run keeps a
//! valid file. [`SeriesColumn`] is the one list of its columns: the writer's header, the
//! LAMMPS deck's `fix print`, `bnp import` and `bnp compare` all take the names from it.

use super::OutputError;
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// The columns of `series.csv`, in file order. Adding one: a variant here (with its unit), the
/// field of [`SeriesRecord`] in the same place (a test checks the two agree), its value in
/// `output::series_sink::series_record`, and the LAMMPS deck's match in `lammps::deck`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SeriesColumn {
    T,
    Cycle,
    BaseZ,
    LargeZ,
    LargeVz,
    SmallComZ,
    SmallComVz,
    Coordination,
    Contacts,
    WallContacts,
    BaseContacts,
    BaseForceZ,
    KineticEnergy,
    MaxOverlap,
}

impl SeriesColumn {
    /// Every column, in file order.
    pub const ALL: [SeriesColumn; 14] = [
        SeriesColumn::T,
        SeriesColumn::Cycle,
        SeriesColumn::BaseZ,
        SeriesColumn::LargeZ,
        SeriesColumn::LargeVz,
        SeriesColumn::SmallComZ,
        SeriesColumn::SmallComVz,
        SeriesColumn::Coordination,
        SeriesColumn::Contacts,
        SeriesColumn::WallContacts,
        SeriesColumn::BaseContacts,
        SeriesColumn::BaseForceZ,
        SeriesColumn::KineticEnergy,
        SeriesColumn::MaxOverlap,
    ];

    /// The header name.
    pub fn name(self) -> &'static str {
        match self {
            SeriesColumn::T => "t",
            SeriesColumn::Cycle => "cycle",
            SeriesColumn::BaseZ => "base_z",
            SeriesColumn::LargeZ => "large_z",
            SeriesColumn::LargeVz => "large_vz",
            SeriesColumn::SmallComZ => "small_com_z",
            SeriesColumn::SmallComVz => "small_com_vz",
            SeriesColumn::Coordination => "coordination",
            SeriesColumn::Contacts => "contacts",
            SeriesColumn::WallContacts => "wall_contacts",
            SeriesColumn::BaseContacts => "base_contacts",
            SeriesColumn::BaseForceZ => "base_force_z",
            SeriesColumn::KineticEnergy => "kinetic_energy",
            SeriesColumn::MaxOverlap => "max_overlap",
        }
    }

    /// The unit, in reduced units (README, "Outputs").
    pub fn unit(self) -> &'static str {
        match self {
            SeriesColumn::T => "t0",
            SeriesColumn::Cycle => "cycles",
            SeriesColumn::BaseZ
            | SeriesColumn::LargeZ
            | SeriesColumn::SmallComZ
            | SeriesColumn::MaxOverlap => "d0",
            SeriesColumn::LargeVz | SeriesColumn::SmallComVz => "d0/t0",
            SeriesColumn::Coordination => "contacts per particle",
            SeriesColumn::Contacts | SeriesColumn::WallContacts | SeriesColumn::BaseContacts => {
                "count"
            }
            SeriesColumn::BaseForceZ => "m0 g",
            SeriesColumn::KineticEnergy => "m0 g d0",
        }
    }

    /// The header line of `series.csv`, comma-separated.
    pub fn header() -> String {
        SeriesColumn::ALL.map(SeriesColumn::name).join(",")
    }
}

/// One row of `series.csv`, its fields in [`SeriesColumn::ALL`]'s order. Units in the field
/// docs (and in the README).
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

/// A `series.csv` read back as named columns (empty cells are NaN): ours, or one imported from
/// another code, which may lack some columns.
pub struct SeriesTable {
    pub label: String,
    columns: HashMap<String, Vec<f64>>,
}

impl SeriesTable {
    /// Reads `path`, labelling the table `label` (the run's name in plots and reports).
    pub fn read(path: &Path, label: String) -> Result<SeriesTable, OutputError> {
        let err = |message: String| OutputError::Read {
            path: path.to_owned(),
            message,
        };
        let mut reader = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| err(e.to_string()))?
            .iter()
            .map(String::from)
            .collect();
        let mut columns: HashMap<String, Vec<f64>> =
            headers.iter().map(|h| (h.clone(), Vec::new())).collect();
        for record in reader.records() {
            let record = record.map_err(|e| err(e.to_string()))?;
            for (h, value) in headers.iter().zip(record.iter()) {
                columns
                    .get_mut(h)
                    .expect("header")
                    .push(value.parse().unwrap_or(f64::NAN));
            }
        }
        Ok(SeriesTable { label, columns })
    }

    /// The column's values; empty when the file has no such column.
    pub fn column(&self, column: SeriesColumn) -> &[f64] {
        self.columns.get(column.name()).map_or(&[], Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_record_serialises_in_the_column_list_order() {
        let record = SeriesRecord {
            t: 0.0,
            cycle: 0.0,
            base_z: 0.0,
            large_z: None,
            large_vz: None,
            small_com_z: 0.0,
            small_com_vz: 0.0,
            coordination: 0.0,
            contacts: 0,
            wall_contacts: 0,
            base_contacts: 0,
            base_force_z: 0.0,
            kinetic_energy: 0.0,
            max_overlap: 0.0,
        };
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.serialize(record).unwrap();
        let text = String::from_utf8(writer.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), SeriesColumn::header());
    }
}
