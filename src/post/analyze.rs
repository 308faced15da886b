//! `bnp analyze` on one state: a bnp snapshot or a LAMMPS dump pair, or one frame of a run's
//! contact stream, analysed (Section III B-C) and reported as JSON with what it was made from
//! (the inputs, the bnp version and every option), so a result can be traced and redone.

use bnp_analysis::correlation::CorrelationParams;
use bnp_analysis::read::{read_snapshot, Format};
use bnp_analysis::report::{analyze, Analysis, AnalysisParams};
use bnp_analysis::Snapshot;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// How one state is read and analysed (the options of `bnp analyze`).
#[derive(Debug, Clone, Serialize)]
pub struct AnalyzeOptions {
    /// The input format (None: detected from the first file).
    #[serde(skip)]
    pub format: Option<Format>,
    /// With a run directory: the stream frame nearest this time (cycles, or t0).
    pub at: Option<f64>,
    /// The LAMMPS dump's column names for the analysis's quantities.
    pub lammps_columns: String,
    /// The LAMMPS timestep to read (None: the first).
    pub step: Option<i64>,
    /// Multipass MST passes.
    pub passes: usize,
    /// Elongation factor between passes.
    pub elongation: f64,
    /// Force PDF bin width, in mean forces.
    pub pdf_bin: f64,
    /// Correlation bin width, d0.
    pub correlation_bin: f64,
    /// Correlation range, d0.
    pub correlation_range: f64,
}

impl AnalyzeOptions {
    /// The analysis's parameters.
    pub fn params(&self) -> AnalysisParams {
        AnalysisParams {
            passes: self.passes,
            elongation: self.elongation,
            pdf_bin_width: self.pdf_bin,
            correlation: CorrelationParams {
                bin_width: self.correlation_bin,
                r_max: self.correlation_range,
            },
        }
    }
}

/// One analysed state, with where it came from.
pub struct AnalyzedState {
    /// The analysis.
    pub analysis: Analysis,
    /// The format read (None: a run's contact stream).
    pub format: Option<Format>,
}

/// Reads the state `files` name (a snapshot's files, a LAMMPS dump pair, or a run directory
/// with `options.at`) and analyses it, after checking that its bins fit in memory.
pub fn analyze_state(files: &[PathBuf], options: &AnalyzeOptions) -> Result<AnalyzedState, String> {
    let (snapshot, format): (Snapshot, Option<Format>) = match files {
        [run] if run.is_dir() => {
            let Some(at) = options.at else {
                return Err(format!(
                    "{} is a directory: give --at T (one frame of its contact stream) or --every K (analysis.csv of its frames)",
                    run.display()
                ));
            };
            let snapshot = crate::post::stream::stream_snapshot(run, at)
                .map_err(|e| e.to_string())?
                .0;
            (snapshot, None)
        }
        _ => {
            if options.at.is_some() {
                return Err(
                    "--at and --every read a run directory's contact stream; give the run directory"
                        .into(),
                );
            }
            let format = match options.format {
                Some(f) => f,
                None => Format::detect(&files[0]).map_err(|e| e.to_string())?,
            };
            let snapshot = read_snapshot(files, format, &options.lammps_columns, options.step)
                .map_err(|e| e.to_string())?;
            (snapshot, Some(format))
        }
    };
    let params = options.params();
    crate::run::resources::check_memory(
        "this analysis's PDF and correlation bins",
        params.binned_memory(&snapshot),
        "use a wider --pdf-bin or --correlation-bin, or a shorter --correlation-range",
    )?;
    Ok(AnalyzedState {
        analysis: analyze(&snapshot, &params),
        format,
    })
}

/// The analysis as `bnp analyze --json` prints it: its keys, and `bnp_version`, `inputs` and
/// `options` (the format read, or "stream").
pub fn analysis_json(
    state: &AnalyzedState,
    inputs: &[PathBuf],
    options: &AnalyzeOptions,
) -> serde_json::Value {
    let mut json = serde_json::to_value(&state.analysis).expect("an analysis serialises");
    let object = json
        .as_object_mut()
        .expect("an analysis serialises to an object");
    object.insert("bnp_version".into(), env!("CARGO_PKG_VERSION").into());
    let inputs: Vec<String> = inputs.iter().map(|f| f.display().to_string()).collect();
    object.insert("inputs".into(), inputs.into());
    let mut recorded = serde_json::to_value(options).expect("options serialise");
    let format = state
        .format
        .map_or("stream".into(), |f| format!("{f:?}").to_lowercase());
    recorded
        .as_object_mut()
        .expect("options serialise to an object")
        .insert("format".into(), format.into());
    object.insert("options".into(), recorded);
    json
}

/// Whether `files` name a run directory (its contact stream) rather than a snapshot.
pub fn is_run_directory(files: &[PathBuf]) -> Option<&Path> {
    match files {
        [run] if run.is_dir() => Some(run),
        _ => None,
    }
}
