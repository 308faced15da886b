//! What a run's contact stream (`contacts.bin`, `run.contacts_every`) is used for: the in-run
//! analysis's table made afterwards from it (`bnp analyze RUN --every K`), one frame as a
//! snapshot (`bnp analyze RUN --at T`), and its conversion to LAMMPS dumps (`bnp export
//! contacts RUN --lammps`) that LAMMPS-side tools and bnp's own LAMMPS reader read.

use crate::output::{AnalysisTables, OutputError, RunDirectory};
use bnp_analysis::report::AnalysisParams;
use bnp_analysis::stream::{Frame, StreamKind, StreamReader};
use bnp_analysis::timeline::{analyze_parts, Part};
use bnp_analysis::{AnalysisError, Snapshot};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
/// Why a contact stream could not be read or converted.
pub enum StreamError {
    #[error(transparent)]
    /// A frame could not be read.
    Analysis(#[from] AnalysisError),
    #[error(transparent)]
    /// An output could not be written.
    Output(#[from] OutputError),
    #[error("{0}")]
    /// The request cannot be met.
    Usage(String),
}

/// Opens `run`'s contact stream, saying how to get one when the run has none.
pub fn open_stream(run: &Path) -> Result<StreamReader, StreamError> {
    let path = RunDirectory::open(run).contact_stream();
    if !path.exists() {
        return Err(StreamError::Usage(format!(
            "{} holds no contact stream ({} is missing); run the scene with run.contacts_every = N (steps) to write one",
            run.display(),
            path.display()
        )));
    }
    let reader = StreamReader::open(&path)?;
    if reader.entries().is_empty() && reader.lost_bytes > 0 {
        return Err(StreamError::Usage(format!(
            "{} holds no complete frame: the {} bytes after its header do not make one (damaged, or cut off before its first frame was written)",
            path.display(),
            reader.lost_bytes
        )));
    }
    Ok(reader)
}

/// A new output directory, refusing one that exists (nothing already written is replaced).
fn new_directory(out: &Path) -> Result<(), StreamError> {
    if out.exists() {
        return Err(StreamError::Usage(format!(
            "{} exists; choose a new --out directory",
            out.display()
        )));
    }
    std::fs::create_dir_all(out).map_err(|source| {
        StreamError::Output(OutputError::Io {
            path: out.to_owned(),
            source,
        })
    })
}

/// What `analyze_stream` did.
pub struct StreamAnalysis {
    /// Rows written to `analysis.csv`.
    pub rows: usize,
    /// Frames in the stream.
    pub frames: usize,
    /// Bytes of a frame cut off at the stream's end (a killed run), not analysed.
    pub lost_bytes: u64,
    /// Where the output went.
    pub out: PathBuf,
}

/// `parts` of the analysis of every `every`-th frame of `run`'s stream, written as
/// `analysis.csv` (and `analysis_correlation.csv`) into the new directory `out`: the rows the
/// in-run analysis writes at the same steps.
pub fn analyze_stream(
    run: &Path,
    every: usize,
    parts: &[Part],
    params: &AnalysisParams,
    out: &Path,
) -> Result<StreamAnalysis, StreamError> {
    let mut reader = open_stream(run)?;
    new_directory(out)?;
    let correlation = parts
        .contains(&Part::Correlation)
        .then(|| (out.join("analysis_correlation.csv"), 0));
    let mut tables =
        AnalysisTables::open((out.join("analysis.csv"), 0), correlation, params.passes)?;
    let frames = reader.entries().len();
    let mut rows = 0;
    for k in (0..frames).step_by(every.max(1)) {
        let frame = reader.read(k)?;
        let row = analyze_parts(&frame.snapshot()?, parts, params);
        tables.write(frame.t, frame.cycle, &row)?;
        rows += 1;
    }
    Ok(StreamAnalysis {
        rows,
        frames,
        lost_bytes: reader.lost_bytes,
        out: out.to_owned(),
    })
}

/// The frame of `run`'s stream nearest `at` (cycles when the run vibrates, else t0), as a
/// snapshot, with its time; a time outside the stream's span is refused.
pub fn stream_snapshot(run: &Path, at: f64) -> Result<(Snapshot, Frame), StreamError> {
    let mut reader = open_stream(run)?;
    let entries = reader.entries().to_vec();
    let (Some(first), Some(last)) = (entries.first(), entries.last()) else {
        return Err(StreamError::Usage(format!(
            "the contact stream of {} holds no complete frame",
            run.display()
        )));
    };
    // Frame times are stored in t0; a vibrating run's frames also carry their cycle.
    let unit = {
        let frame = reader.read(0)?;
        match frame.cycle {
            Some(c) if c > 0.0 => frame.t / c,
            _ => 1.0,
        }
    };
    let target = at * unit;
    let spacing = if entries.len() > 1 {
        (last.t - first.t) / (entries.len() - 1) as f64
    } else {
        0.0
    };
    let nearest = (0..entries.len())
        .min_by(|&a, &b| {
            (entries[a].t - target)
                .abs()
                .total_cmp(&(entries[b].t - target).abs())
        })
        .expect("not empty");
    if (entries[nearest].t - target).abs() > 0.5 * spacing + 1e-9 * target.abs().max(1.0) {
        return Err(StreamError::Usage(format!(
            "--at {at}: the stream holds frames from {:.6} to {:.6} ({} frames); choose a time within them",
            first.t / unit,
            last.t / unit,
            entries.len()
        )));
    }
    let frame = reader.read(nearest)?;
    Ok((frame.snapshot()?, frame))
}

/// Writes every `every`-th frame of `run`'s stream as LAMMPS dumps in the new directory
/// `out`: `particles.dump` (`dump custom`: id type radius x y z) and `contacts.dump` (`dump
/// local` of the particle-particle contacts: id1 id2 dist fn fx fy fz ftx fty ftz, the
/// columns of bnp's exported decks and of `bnp_analysis::read::DEFAULT_LAMMPS_COLUMNS`).
/// Returns the frames written.
pub fn export_stream_lammps(run: &Path, every: usize, out: &Path) -> Result<usize, StreamError> {
    let mut reader = open_stream(run)?;
    new_directory(out)?;
    let create = |name: &str| -> Result<(PathBuf, std::io::BufWriter<std::fs::File>), StreamError> {
        let path = out.join(name);
        let file = std::fs::File::create(&path).map_err(|source| OutputError::Io {
            path: path.clone(),
            source,
        })?;
        Ok((path, std::io::BufWriter::new(file)))
    };
    let (particles_path, mut particles) = create("particles.dump")?;
    let (contacts_path, mut contacts) = create("contacts.dump")?;
    let mut written = 0;
    for k in (0..reader.entries().len()).step_by(every.max(1)) {
        let frame = reader.read(k)?;
        write_lammps_frame(&frame, &mut particles, &mut contacts).map_err(|source| {
            OutputError::Io {
                path: particles_path.clone(),
                source,
            }
        })?;
        written += 1;
    }
    for (path, mut file) in [(particles_path, particles), (contacts_path, contacts)] {
        file.flush()
            .map_err(|source| OutputError::Io { path, source })?;
    }
    Ok(written)
}

/// One frame as a `dump custom` and a `dump local` timestep (full precision: %.17g).
fn write_lammps_frame(
    frame: &Frame,
    particles: &mut impl Write,
    contacts: &mut impl Write,
) -> std::io::Result<()> {
    let mut low = [f64::INFINITY; 3];
    let mut high = [f64::NEG_INFINITY; 3];
    for p in &frame.particles {
        for a in 0..3 {
            low[a] = low[a].min(p.position[a] - p.radius);
            high[a] = high[a].max(p.position[a] + p.radius);
        }
    }
    let bounds: String = (0..3)
        .map(|a| format!("{:e} {:e}\n", low[a], high[a]))
        .collect();
    writeln!(particles, "ITEM: TIMESTEP\n{}", frame.step)?;
    writeln!(
        particles,
        "ITEM: NUMBER OF ATOMS\n{}",
        frame.particles.len()
    )?;
    write!(particles, "ITEM: BOX BOUNDS ff ff ff\n{bounds}")?;
    writeln!(particles, "ITEM: ATOMS id type radius x y z")?;
    for p in &frame.particles {
        let [x, y, z] = p.position;
        writeln!(particles, "{} 1 {:e} {x:e} {y:e} {z:e}", p.id, p.radius)?;
    }
    let pairs: Vec<_> = frame
        .contacts
        .iter()
        .filter(|c| c.kind == StreamKind::Particle)
        .collect();
    let radius: std::collections::HashMap<i64, f64> =
        frame.particles.iter().map(|p| (p.id, p.radius)).collect();
    writeln!(contacts, "ITEM: TIMESTEP\n{}", frame.step)?;
    writeln!(contacts, "ITEM: NUMBER OF ENTRIES\n{}", pairs.len())?;
    write!(contacts, "ITEM: BOX BOUNDS ff ff ff\n{bounds}")?;
    writeln!(
        contacts,
        "ITEM: ENTRIES c_pl[1] c_pl[2] c_pf[1] c_pf[2] c_pf[3] c_pf[4] c_pf[5] c_pf[6] c_pf[7] c_pf[8]"
    )?;
    for c in pairs {
        let distance = radius[&c.i] + radius[&c.j] - c.overlap;
        let tangential: [f64; 3] =
            std::array::from_fn(|a| c.force[a] - c.normal_force * c.normal[a]);
        writeln!(
            contacts,
            "{} {} {distance:e} {:e} {:e} {:e} {:e} {:e} {:e} {:e}",
            c.i,
            c.j,
            c.normal_force,
            c.force[0],
            c.force[1],
            c.force[2],
            tangential[0],
            tangential[1],
            tangential[2]
        )?;
    }
    Ok(())
}
