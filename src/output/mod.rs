//! Run outputs (docs/outputs.md): the resolved scene, `series.csv`, and particle/contact
//! snapshots. Units: lengths d0, times t0, velocities d0/t0, forces m0 g, energies m0 g d0.

mod analysis_input;
mod analysis_sink;
mod appended;
pub mod checkpoint;
mod contact_stream;
mod events;
pub mod frame;
mod frame_file;
mod removed;
mod series;
mod sink;
mod snapshot_csv;
pub mod vtk;

pub use analysis_input::analysis_snapshot;
pub use analysis_sink::{AnalysisSink, AnalysisTables};
pub(crate) use appended::AppendedFrames;
pub use contact_stream::ContactStreamSink;
pub use events::EventsSink;
pub use frame::{decode_frame, encode_frame, FrameClock, ViewFrame, ViewMeta};
pub use frame_file::{FrameFile, FrameFileSink};
pub use removed::RemovedSink;
pub use series::{
    body_values, large_mask, series_record, SeriesColumn, SeriesFormat, SeriesRecord, SeriesRow,
    SeriesSink, SeriesTable, BODY_QUANTITIES,
};
pub use sink::{OutputPosition, Sink};
pub use snapshot_csv::{snapshot_stem, write_contacts, write_particles, SnapshotSink};
pub use vtk::VtkSink;

use std::path::{Path, PathBuf};

/// Problems creating or writing a run directory.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("output directory {0} already holds a run (series.csv); pass another --out, or --overwrite to replace it")]
    /// The output directory holds a run already.
    Occupied(PathBuf),
    #[error("cannot write {path}: {source}")]
    /// A file could not be written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    /// A CSV file could not be written.
    Csv {
        /// The file.
        path: PathBuf,
        /// What the CSV writer said.
        source: csv::Error,
    },
    #[error("cannot read {path}: {message}")]
    /// A file could not be read back.
    Read {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A run's output directory, and the one place that knows each of its files' names.
#[derive(Debug, Clone)]
pub struct RunDirectory {
    /// The directory.
    pub root: PathBuf,
}

impl RunDirectory {
    /// Creates the directory (and `snapshots/`), refusing to write into an existing run (an
    /// `--overwrite` goes through [`RunDirectory::create_replacement`]).
    pub fn create(root: &Path) -> Result<RunDirectory, OutputError> {
        let dir = RunDirectory::open(root);
        if dir.series_path().exists() {
            return Err(OutputError::Occupied(root.to_owned()));
        }
        let snapshots = dir.snapshot_dir();
        std::fs::create_dir_all(&snapshots).map_err(|source| OutputError::Io {
            path: snapshots,
            source,
        })?;
        Ok(dir)
    }

    /// Where a run that replaces the one in `root` is written until it ends: beside it, so an
    /// interrupted `--overwrite` leaves the old run whole and never a mix of the two.
    pub fn create_replacement(root: &Path) -> Result<RunDirectory, OutputError> {
        let staging = RunDirectory::replacement_of(root).root;
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|source| OutputError::Io {
                path: staging.clone(),
                source,
            })?;
        }
        RunDirectory::create(&staging)
    }

    /// The staged replacement of the run in `root` (`ROOT.overwrite-partial`), which an
    /// interrupted `--overwrite` leaves with its checkpoint.
    pub fn replacement_of(root: &Path) -> RunDirectory {
        let name = root
            .file_name()
            .map_or_else(|| "run".to_string(), |n| n.to_string_lossy().into_owned());
        RunDirectory::open(&root.with_file_name(format!("{name}.overwrite-partial")))
    }

    /// Puts this (finished) replacement in place of the run in `root`, removing the old one.
    pub fn replace(self, root: &Path) -> Result<RunDirectory, OutputError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| OutputError::Io { path, source }
        };
        let old = self.root.with_extension("overwrite-old");
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        if root.exists() {
            std::fs::rename(root, &old).map_err(io(root))?;
        }
        std::fs::rename(&self.root, root).map_err(io(root))?;
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(io(&old))?;
        }
        Ok(RunDirectory::open(root))
    }

    /// Whether `root` holds a run (its series).
    pub fn holds_run(root: &Path) -> bool {
        RunDirectory::open(root).series_path().exists()
    }

    /// An existing run directory (ours, or one `bnp import` made), to read.
    pub fn open(root: &Path) -> RunDirectory {
        RunDirectory {
            root: root.to_owned(),
        }
    }

    /// The run's name in plots and reports: the directory's own name.
    pub fn label(&self) -> String {
        self.root.file_name().map_or_else(
            || self.root.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    /// `series.csv`.
    pub fn series_path(&self) -> PathBuf {
        self.root.join("series.csv")
    }

    /// The run's `series.csv`, read back.
    pub fn read_series(&self) -> Result<SeriesTable, OutputError> {
        SeriesTable::read(&self.series_path(), self.label())
    }

    /// `scene.toml`, the resolved scene (with a resume's history).
    pub fn scene_path(&self) -> PathBuf {
        self.root.join("scene.toml")
    }

    /// `checkpoint.bin`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.root.join("checkpoint.bin")
    }

    /// `plots/`.
    pub fn plots_dir(&self) -> PathBuf {
        self.root.join("plots")
    }

    /// `snapshots/`.
    pub fn snapshot_dir(&self) -> PathBuf {
        self.root.join("snapshots")
    }

    /// Particle snapshot at `stem` (see [`snapshot_stem`]).
    pub fn particles_csv(&self, stem: &str) -> PathBuf {
        self.snapshot_dir().join(format!("particles_{stem}.csv"))
    }

    /// The `[[body]]`s' snapshot at `stem`.
    pub fn bodies_csv(&self, stem: &str) -> PathBuf {
        self.snapshot_dir().join(format!("bodies_{stem}.csv"))
    }

    /// Contact snapshot at `stem`.
    pub fn contacts_csv(&self, stem: &str) -> PathBuf {
        self.snapshot_dir().join(format!("contacts_{stem}.csv"))
    }

    /// VTK file of `kind` ("particles" or "contacts") at `stem`.
    pub fn vtp(&self, kind: &str, stem: &str) -> PathBuf {
        self.snapshot_dir().join(format!("{kind}_{stem}.vtp"))
    }

    /// ParaView collection of every `kind` VTK file.
    pub fn collection(&self, kind: &str) -> PathBuf {
        self.snapshot_dir().join(format!("{kind}.pvd"))
    }

    /// The in-run analysis, one row per analysis time (`run.analyze_every`).
    pub fn analysis_csv(&self) -> PathBuf {
        self.root.join("analysis.csv")
    }

    /// The in-run force correlation, one row per (analysis time, bin).
    pub fn analysis_correlation_csv(&self) -> PathBuf {
        self.root.join("analysis_correlation.csv")
    }

    /// The contact-force stream (`run.contacts_every`); its index is beside it.
    pub fn contact_stream(&self) -> PathBuf {
        self.root.join("contacts.bin")
    }

    /// The contact stream's index by time.
    pub fn contact_stream_index(&self) -> PathBuf {
        self.root.join("contacts.index")
    }

    /// The view's frames (`run.frames_every`); its index and `frames.json` are beside it.
    pub fn frames(&self) -> PathBuf {
        self.root.join("frames.bin")
    }

    /// The frame file's index by time.
    pub fn frames_index(&self) -> PathBuf {
        self.root.join("frames.index")
    }

    /// What the view needs of the run besides its frames (radii, species, container).
    pub fn frames_meta(&self) -> PathBuf {
        self.root.join("frames.json")
    }

    /// Drive changes made during the run (a live view's controls).
    pub fn drive_changes_csv(&self) -> PathBuf {
        self.root.join("drive_changes.csv")
    }

    /// The particles that left through the scene's `[sink]`.
    pub fn removed_csv(&self) -> PathBuf {
        self.root.join("removed.csv")
    }

    /// Guard events of a `run.on_guard = "warn"` run.
    pub fn events_csv(&self) -> PathBuf {
        self.root.join("events.csv")
    }

    /// The particles at the state a guard stopped the run in.
    pub fn failed_particles(&self) -> PathBuf {
        self.snapshot_dir().join("particles_failed.csv")
    }

    /// Stems of the snapshots present (particle file written), sorted by time.
    pub fn stems(&self) -> Vec<String> {
        let mut stems: Vec<String> = std::fs::read_dir(self.snapshot_dir())
            .into_iter()
            .flatten()
            .filter_map(|e| {
                e.ok()?
                    .file_name()
                    .to_str()?
                    .strip_prefix("particles_")?
                    .strip_suffix(".csv")
                    .map(String::from)
            })
            .filter(|s| s.parse::<f64>().is_ok())
            .collect();
        stems.sort_by(|a, b| a.parse::<f64>().unwrap().total_cmp(&b.parse().unwrap()));
        stems
    }

    /// Writes the resolved scene, atomically (temporary file, then rename).
    pub fn write_scene(&self, text: &str) -> Result<(), OutputError> {
        write_atomically(&self.scene_path(), text.as_bytes())
    }

    /// Replaces the run's scene with `resolved` (a [`crate::scene::Scene::to_resolved_toml`])
    /// that a resume or a live control changed, keeping the history comments of the scene it
    /// replaces and adding `note` (a `# ...` line saying what changed, and when).
    pub fn rewrite_scene(&self, resolved: &str, note: &str) -> Result<(), OutputError> {
        let path = self.scene_path();
        let old = std::fs::read_to_string(&path).map_err(|source| OutputError::Io {
            path: path.clone(),
            source,
        })?;
        let mut history: Vec<&str> = old
            .lines()
            .filter(|l| HISTORY_PREFIXES.iter().any(|p| l.starts_with(p)))
            .collect();
        history.push(note);
        let (first, body) = resolved.split_once('\n').unwrap_or((resolved, ""));
        self.write_scene(&format!("{first}\n{}\n{body}", history.join("\n")))
    }
}

/// How the history lines of a run's `scene.toml` begin.
pub const HISTORY_PREFIXES: [&str; 2] = ["# resumed", "# drive changed"];

/// Writes `bytes` to `path` through a temporary file and a rename, so a reader never sees a
/// half-written file.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomically_with(path, |out| out.write_all(bytes))
}

/// As [`write_atomically`], streaming: `fill` writes the content through a buffer, so a
/// large snapshot is never held in memory whole.
pub(crate) fn write_atomically_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<(), OutputError> {
    use std::io::Write;
    let tmp = path.with_extension("tmp");
    let io = |source| OutputError::Io {
        path: tmp.clone(),
        source,
    };
    let file = std::fs::File::create(&tmp).map_err(io)?;
    let mut out = std::io::BufWriter::new(file);
    fill(&mut out).map_err(io)?;
    out.flush().map_err(io)?;
    drop(out);
    std::fs::rename(&tmp, path).map_err(|source| OutputError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Opens `path` to append after its first `length` bytes (what a checkpoint saw; anything
/// later is dropped), or, for a file not yet written (`length` 0), creates it with `header`.
/// A file that does not start with `header` (written by another version, or for other
/// columns) is refused before anything is cut, so no row is appended under the wrong columns.
pub(crate) fn reopen_at(
    path: &Path,
    length: u64,
    header: &[u8],
) -> Result<std::fs::File, OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_owned(),
        source,
    };
    if length == 0 {
        std::fs::write(path, header).map_err(io)?;
    } else {
        check_header(path, header)?;
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        file.set_len(length).map_err(io)?;
    }
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io)
}

/// Refuses a file that does not start with `header`, naming both.
fn check_header(path: &Path, header: &[u8]) -> Result<(), OutputError> {
    use std::io::Read;
    let mut found = Vec::with_capacity(header.len());
    std::fs::File::open(path)
        .and_then(|f| f.take(header.len() as u64).read_to_end(&mut found))
        .map_err(|source| OutputError::Io {
            path: path.to_owned(),
            source,
        })?;
    if found == header {
        return Ok(());
    }
    let show = |bytes: &[u8]| {
        let text = String::from_utf8_lossy(bytes);
        text.lines().next().unwrap_or("").to_string()
    };
    Err(OutputError::Read {
        path: path.to_owned(),
        message: format!(
            "it starts with `{}` where this run writes `{}`: it was written by another version of bnp or for other columns, so rows appended now would not line up; resume it with the version that made it, or start a new run",
            show(&found),
            show(header)
        ),
    })
}

/// The length of `path` in bytes, for a checkpoint.
pub(crate) fn file_length(path: &Path) -> Result<u64, OutputError> {
    Ok(std::fs::metadata(path)
        .map_err(|source| OutputError::Io {
            path: path.to_owned(),
            source,
        })?
        .len())
}
