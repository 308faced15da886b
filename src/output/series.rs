//! `series.csv`: one row per interval, flushed row by row so an interrupted run keeps a
//! valid file. [`SeriesColumn`] is the one list of its columns: the writer's header, the
//! LAMMPS deck's `fix print`, `bnp import` and `bnp compare` all take the names from it.

use super::sink::OutputPosition;
use super::sink::Sink;
use super::{OutputError, RunDirectory};
use crate::engine::Engine;
use crate::engine::ParticleSet;
use crate::scene::LoadedScene;
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// The columns of `series.csv`, in file order. Adding one: a variant here (with its unit), the
/// field of [`SeriesRecord`] in the same place (a test checks the two agree), its value in
/// [`series_record`], and the LAMMPS deck's match in `lammps::deck`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SeriesColumn {
    /// Time, t0.
    T,
    /// Time in cycles.
    Cycle,
    /// Base height, d0.
    BaseZ,
    /// Large sphere's height, d0.
    LargeZ,
    /// Large sphere's vertical velocity, d0/t0.
    LargeVz,
    /// Small spheres' centre-of-mass height, d0.
    SmallComZ,
    /// Small spheres' centre-of-mass vertical velocity, d0/t0.
    SmallComVz,
    /// Particle-particle contacts per particle (2 contacts / N).
    Coordination,
    /// The same with only contacts that push (F_n > 0).
    CoordinationRepulsive,
    /// Particle-particle contacts.
    Contacts,
    /// Particle-wall contacts.
    WallContacts,
    /// Particle-base contacts.
    BaseContacts,
    /// Vertical force of the base on the bed, m0 g.
    BaseForceZ,
    /// Kinetic energy, m0 g d0.
    KineticEnergy,
    /// Largest overlap, d0.
    MaxOverlap,
}

impl SeriesColumn {
    /// Every column, in file order.
    pub const ALL: [SeriesColumn; 15] = [
        SeriesColumn::T,
        SeriesColumn::Cycle,
        SeriesColumn::BaseZ,
        SeriesColumn::LargeZ,
        SeriesColumn::LargeVz,
        SeriesColumn::SmallComZ,
        SeriesColumn::SmallComVz,
        SeriesColumn::Coordination,
        SeriesColumn::CoordinationRepulsive,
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
            SeriesColumn::CoordinationRepulsive => "coordination_repulsive",
            SeriesColumn::Contacts => "contacts",
            SeriesColumn::WallContacts => "wall_contacts",
            SeriesColumn::BaseContacts => "base_contacts",
            SeriesColumn::BaseForceZ => "base_force_z",
            SeriesColumn::KineticEnergy => "kinetic_energy",
            SeriesColumn::MaxOverlap => "max_overlap",
        }
    }

    /// The unit, in reduced units (docs/outputs.md).
    pub fn unit(self) -> &'static str {
        match self {
            SeriesColumn::T => "t0",
            SeriesColumn::Cycle => "cycles",
            SeriesColumn::BaseZ
            | SeriesColumn::LargeZ
            | SeriesColumn::SmallComZ
            | SeriesColumn::MaxOverlap => "d0",
            SeriesColumn::LargeVz | SeriesColumn::SmallComVz => "d0/t0",
            SeriesColumn::Coordination | SeriesColumn::CoordinationRepulsive => {
                "contacts per particle"
            }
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
/// docs (and in docs/outputs.md).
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
    /// Centre-of-mass height of the other (small) particles, d0; empty when none is left in
    /// the scene (a `[sink]` took them).
    pub small_com_z: Option<f64>,
    /// Their centre-of-mass vertical velocity, d0/t0.
    pub small_com_vz: Option<f64>,
    /// Mean particle-particle contacts per particle (`StepSummary::particle_contacts`); empty
    /// with no particle left.
    pub coordination: Option<f64>,
    /// The same over contacts with F_n > 0 and overlap > 0 only: the coordination
    /// `bnp analyze` reports for a snapshot of this state.
    pub coordination_repulsive: Option<f64>,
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

impl SeriesRecord {
    /// The fields in [`SeriesColumn::ALL`]'s order (None: an empty cell).
    pub fn values(&self) -> Vec<Option<f64>> {
        vec![
            Some(self.t),
            Some(self.cycle),
            Some(self.base_z),
            self.large_z,
            self.large_vz,
            self.small_com_z,
            self.small_com_vz,
            self.coordination,
            self.coordination_repulsive,
            Some(self.contacts as f64),
            Some(self.wall_contacts as f64),
            Some(self.base_contacts as f64),
            Some(self.base_force_z),
            Some(self.kinetic_energy),
            Some(self.max_overlap),
        ]
    }
}

/// Which particles the series calls "large": those of the scene's largest species, when
/// there is more than one species.
pub fn large_mask(large_species: Option<usize>, particles: &ParticleSet) -> Vec<bool> {
    particles
        .species
        .iter()
        .map(|&s| Some(s) == large_species)
        .collect()
}

/// The series row of the engine's current state (`large` from [`large_mask`]; `time_unit` is
/// the scene's cycle length, or 1 without vibration).
pub fn series_record(engine: &dyn Engine, large: &[bool], time_unit: f64) -> SeriesRecord {
    let p = engine.particles();
    let (mut large_m, mut large_mz, mut large_mvz) = (0.0, 0.0, 0.0);
    let (mut small_m, mut small_mz, mut small_mvz) = (0.0, 0.0, 0.0);
    for (i, &is_large) in large.iter().enumerate().take(p.len()) {
        let (m, z, vz) = (p.mass[i], p.position[i].z, p.velocity[i].z);
        if is_large {
            large_m += m;
            large_mz += m * z;
            large_mvz += m * vz;
        } else {
            small_m += m;
            small_mz += m * z;
            small_mvz += m * vz;
        }
    }
    let s = engine.summary();
    let t = engine.time();
    SeriesRecord {
        t,
        cycle: t / time_unit,
        base_z: engine.container().base_z(t),
        large_z: (large_m > 0.0).then(|| large_mz / large_m),
        large_vz: (large_m > 0.0).then(|| large_mvz / large_m),
        small_com_z: (small_m > 0.0).then(|| small_mz / small_m),
        small_com_vz: (small_m > 0.0).then(|| small_mvz / small_m),
        coordination: (!p.is_empty()).then(|| 2.0 * s.particle_contacts as f64 / p.len() as f64),
        coordination_repulsive: (!p.is_empty())
            .then(|| 2.0 * s.repulsive_contacts as f64 / p.len() as f64),
        contacts: s.particle_contacts,
        wall_contacts: s.wall_contacts,
        base_contacts: s.base_contacts,
        base_force_z: s.base_force_z,
        kinetic_energy: p.kinetic_energy(),
        max_overlap: s.max_overlap,
    }
}

/// The columns a scene adds after [`SeriesColumn::ALL`]: with three species or more, each
/// species' centre-of-mass height `com_z_<species>` (d0; with two, `large_z` and
/// `small_com_z` are those already), then the height `z_<id>` (d0) of each particle of
/// `run.track`.
#[derive(Debug, Clone, Default)]
pub struct ExtraColumns {
    /// Species names, when each gets its column.
    species: Vec<String>,
    /// Tracked particle ids.
    tracked: Vec<i64>,
    /// Whether particles leave (a `[sink]`): the count still in the scene gets a column.
    counts_particles: bool,
    /// The `[[body]]` names, each with its [`BODY_QUANTITIES`].
    bodies: Vec<String>,
}

/// What the series and `bodies_<time>.csv` give of each body, in order (lab frame: d0, d0/t0,
/// the body-to-lab quaternion, 1/t0, and the degrees between its z axis and the lab's).
pub const BODY_QUANTITIES: [&str; 14] = [
    "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "tilt",
];

/// Body `k`'s [`BODY_QUANTITIES`] in the engine's state.
pub fn body_values(view: &crate::engine::BodiesView, k: usize) -> [f64; 14] {
    let (body, s) = (&view.bodies[k], &view.states[k]);
    let q = body.orientation(s);
    let w = body.inertia.omega(&s.orientation, s.angular_momentum);
    let (x, v) = (s.position, s.velocity);
    [
        x.x,
        x.y,
        x.z,
        v.x,
        v.y,
        v.z,
        q[0],
        q[1],
        q[2],
        q[3],
        w.x,
        w.y,
        w.z,
        body.tilt(s),
    ]
}

impl ExtraColumns {
    /// The extra columns of `scene`.
    pub fn of_scene(scene: &crate::scene::Scene) -> ExtraColumns {
        ExtraColumns {
            species: if scene.species.len() >= 3 {
                scene.species.iter().map(|s| s.name.clone()).collect()
            } else {
                Vec::new()
            },
            tracked: scene.run.track.clone(),
            counts_particles: scene.sink.is_some(),
            bodies: scene.body.iter().map(|b| b.name.clone()).collect(),
        }
    }

    /// Their header names.
    pub fn names(&self) -> Vec<String> {
        let species = self.species.iter().map(|s| format!("com_z_{s}"));
        species
            .chain(self.tracked.iter().map(|id| format!("z_{id}")))
            .chain(self.counts_particles.then(|| "particles".to_string()))
            .chain(
                self.bodies
                    .iter()
                    .flat_map(|name| BODY_QUANTITIES.map(|q| format!("body_{name}_{q}"))),
            )
            .collect()
    }

    /// Their values for the particles `p`, d0 (empty for a species with no mass or a tracked
    /// particle that left the scene), and the particle count.
    fn values(&self, engine: &dyn Engine, tracked_index: &[Option<usize>]) -> Vec<Option<f64>> {
        let p = engine.particles();
        let mut mass = vec![0.0; self.species.len()];
        let mut moment = vec![0.0; self.species.len()];
        if !self.species.is_empty() {
            for i in 0..p.len() {
                mass[p.species[i]] += p.mass[i];
                moment[p.species[i]] += p.mass[i] * p.position[i].z;
            }
        }
        let com = mass
            .iter()
            .zip(&moment)
            .map(|(&m, &mz)| (m > 0.0).then(|| mz / m));
        com.chain((tracked_index.iter()).map(|&i| i.map(|i| p.position[i].z)))
            .chain(self.counts_particles.then_some(Some(p.len() as f64)))
            .chain(engine.bodies().into_iter().flat_map(|view| {
                (0..view.bodies.len()).flat_map(move |k| body_values(&view, k).map(Some))
            }))
            .collect()
    }
}

/// The column names of a scene's `series.csv`: [`SeriesColumn::ALL`], then its extra ones.
fn series_header(extra: &ExtraColumns) -> Vec<String> {
    let fixed = SeriesColumn::ALL.iter().map(|c| c.name().to_string());
    fixed.chain(extra.names()).collect()
}

/// The row of `series.csv` a scene's state makes: [`SeriesColumn::ALL`], then the scene's
/// extra columns; what `series.csv` writes and a script's `series_row` returns.
#[derive(Debug, Clone)]
pub struct SeriesFormat {
    large_species: Option<usize>,
    large: Vec<bool>,
    extra: ExtraColumns,
    /// The particle index of each tracked id (None once it left the scene).
    tracked_index: Vec<Option<usize>>,
    /// Scene time unit (cycle length, or 1), t0.
    unit: f64,
}

/// One state's series row, by column name (None: an empty cell, e.g. `large_z` with one
/// species). Units are those of `docs/outputs.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesRow {
    /// The column names, in the file's order.
    pub names: Vec<String>,
    /// Their values.
    pub values: Vec<Option<f64>>,
}

impl SeriesRow {
    /// The value of column `name` (None for an empty cell or a column the row lacks).
    pub fn get(&self, name: &str) -> Option<f64> {
        let k = self.names.iter().position(|n| n == name)?;
        self.values[k]
    }
}

impl SeriesFormat {
    /// The series of `scene`.
    pub fn new(scene: &crate::scene::Scene) -> SeriesFormat {
        SeriesFormat {
            large_species: scene.large_species(),
            large: Vec::new(),
            extra: ExtraColumns::of_scene(scene),
            tracked_index: Vec::new(),
            unit: scene.time_unit(),
        }
    }

    /// The column names.
    pub fn names(&self) -> Vec<String> {
        series_header(&self.extra)
    }

    /// The row of the engine's state, as the CSV writes it.
    fn record(&mut self, engine: &dyn Engine) -> (SeriesRecord, Vec<Option<f64>>) {
        if self.large.len() != engine.particles().len() {
            // Particles left through the sink: the indices moved.
            self.index_particles(engine.particles());
        }
        let record = series_record(engine, &self.large, self.unit);
        let extra = self.extra.values(engine, &self.tracked_index);
        (record, extra)
    }

    /// The row of the engine's state, by column name.
    pub fn row(&mut self, engine: &dyn Engine) -> SeriesRow {
        let (record, extra) = self.record(engine);
        SeriesRow {
            names: self.names(),
            values: record.values().into_iter().chain(extra).collect(),
        }
    }

    /// Which particles are large, and where the tracked ones are.
    fn index_particles(&mut self, p: &ParticleSet) {
        self.large = large_mask(self.large_species, p);
        self.tracked_index = (self.extra.tracked.iter())
            .map(|id| p.ids.iter().position(|i| i == id))
            .collect();
    }
}

/// Writes `series.csv`: the start state, then a row every `run.series_every`, each flushed so
/// an interrupted run keeps a valid file.
pub struct SeriesSink {
    writer: csv::Writer<File>,
    path: PathBuf,
    format: SeriesFormat,
    /// Row interval, t0.
    interval: f64,
    /// Index of the next row due.
    next_row: u64,
}

impl SeriesSink {
    /// A new `series.csv` in `dir`; the start state becomes its first row.
    pub fn create(dir: &RunDirectory, loaded: &LoadedScene) -> Result<SeriesSink, OutputError> {
        let path = dir.series_path();
        let csv_err = |source| OutputError::Csv {
            path: path.clone(),
            source,
        };
        let mut writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_path(&path)
            .map_err(csv_err)?;
        writer
            .write_record(series_header(&ExtraColumns::of_scene(&loaded.scene)))
            .map_err(csv_err)?;
        Ok(SeriesSink::with_writer(writer, path, loaded, 0))
    }

    /// Reopens the series of a resumed run: rows past the checkpoint's `series_bytes` (written
    /// after it) are dropped, new rows are appended without a header.
    pub fn resume(
        dir: &RunDirectory,
        loaded: &LoadedScene,
        position: &OutputPosition,
    ) -> Result<SeriesSink, OutputError> {
        let path = dir.series_path();
        let mut header = series_header(&ExtraColumns::of_scene(&loaded.scene)).join(",");
        header.push('\n');
        let file = super::reopen_at(&path, position.series_bytes, header.as_bytes())?;
        let writer = csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(file);
        Ok(SeriesSink::with_writer(
            writer,
            path,
            loaded,
            position.next_row,
        ))
    }

    fn with_writer(
        writer: csv::Writer<File>,
        path: PathBuf,
        loaded: &LoadedScene,
        next_row: u64,
    ) -> SeriesSink {
        SeriesSink {
            writer,
            path,
            format: SeriesFormat::new(&loaded.scene),
            interval: loaded.scene.run.series_every * loaded.scene.time_unit(),
            next_row,
        }
    }

    /// Appends the engine's row and flushes it.
    fn append(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let csv_err = |source| OutputError::Csv {
            path: self.path.clone(),
            source,
        };
        let row = self.format.record(engine);
        self.writer.serialize(row).map_err(csv_err)?;
        self.writer.flush().map_err(|source| OutputError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Sink for SeriesSink {
    fn start(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        self.format.index_particles(engine.particles());
        if self.next_row == 0 {
            self.append(engine)?;
            self.next_row = 1;
        }
        Ok(())
    }

    fn write(&mut self, engine: &dyn Engine) -> Result<(), OutputError> {
        let (t, dt) = (engine.time(), engine.dt());
        if t + 0.5 * dt >= self.next_row as f64 * self.interval {
            self.append(engine)?;
            self.next_row = (t / self.interval + 0.5).floor() as u64 + 1;
        }
        Ok(())
    }

    fn save_position(&self, position: &mut OutputPosition) -> Result<(), OutputError> {
        position.next_row = self.next_row;
        position.series_bytes = super::file_length(&self.path)?;
        Ok(())
    }
}

/// A `series.csv` read back as named columns (empty cells are NaN): ours, or one imported from
/// another code, which may lack some columns.
pub struct SeriesTable {
    /// The run's name in plots and reports.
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

    /// Takes another code's column `theirs` as our `column` (replacing ours, if any).
    pub fn rename(&mut self, theirs: &str, column: SeriesColumn) {
        if let Some(values) = self.columns.remove(theirs) {
            self.columns.insert(column.name().to_string(), values);
        }
    }

    /// The column's values; empty when the file has no such column.
    pub fn column(&self, column: SeriesColumn) -> &[f64] {
        self.named(column.name())
    }

    /// The `[[body]]` names of the table's `body_<name>_tilt` columns, sorted.
    pub fn body_names(&self) -> Vec<String> {
        let mut names: Vec<String> = (self.columns.keys())
            .filter_map(|c| c.strip_prefix("body_")?.strip_suffix("_tilt"))
            .map(str::to_string)
            .collect();
        names.sort();
        names
    }

    /// The values of the column called `name` (any table read this way, e.g. `analysis.csv`);
    /// empty when there is none.
    pub fn named(&self, name: &str) -> &[f64] {
        self.columns.get(name).map_or(&[], Vec::as_slice)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_record_serialises_in_the_column_list_order() {
        // Each field a different value, so a field out of place in `values` shows.
        let record = SeriesRecord {
            t: 1.0,
            cycle: 2.0,
            base_z: 3.0,
            large_z: None,
            large_vz: Some(5.0),
            small_com_z: Some(6.0),
            small_com_vz: Some(7.0),
            coordination: Some(8.0),
            coordination_repulsive: Some(9.0),
            contacts: 10,
            wall_contacts: 11,
            base_contacts: 12,
            base_force_z: 13.0,
            kinetic_energy: 14.0,
            max_overlap: 15.0,
        };
        let mut writer = csv::Writer::from_writer(Vec::new());
        writer.serialize(record).unwrap();
        let text = String::from_utf8(writer.into_inner().unwrap()).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), SeriesColumn::header());
        // `values` (a script's series row) is the written row, cell for cell.
        let written: Vec<Option<f64>> = (lines.next().unwrap().split(','))
            .map(|c| c.parse().ok())
            .collect();
        assert_eq!(record.values(), written);
    }
}
