//! `bnp sweep`: many runs of one scene over lists of parameter values and seeds (design §12),
//! on every core or as a cluster job array, and their summary. [`plan`] reads and checks the
//! sweep file, [`runner`] runs the cases, [`collect`] sums them up.

pub mod collect;
pub mod plan;
pub mod runner;

pub use collect::{collect_sweep, plot_sweep, pooled, Summary};
pub use plan::{Case, Sweep, MAX_CASES_WITHOUT_YES};
pub use runner::{
    keep_sweep_file, read_status, run_case, run_sweep, slurm_script, write_slurm_script, CaseState,
    CaseStatus, SweepObserver, SweepOptions, SweepProgress, SweepReport,
};

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error("cannot read or write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("sweep file {path}: {message}")]
    Invalid { path: PathBuf, message: String },
    #[error("case {case}: {source}")]
    Case {
        case: String,
        source: crate::scene::SceneError,
    },
    #[error("case {case}: {dir} holds a run of another scene (the sweep file changed since it started); move it away to run the case again")]
    Changed { case: String, dir: PathBuf },
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error(transparent)]
    Run(#[from] crate::run::RunError),
    #[error(transparent)]
    Prepare(#[from] crate::prepare::PrepareError),
    #[error(transparent)]
    Output(#[from] crate::output::OutputError),
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
}
