//! `bnp sweep`: many runs of one scene over lists of parameter values and seeds (design §12),
//! on every core or as a cluster job array, and their summary. [`plan`] reads and checks the
//! sweep file, [`runner`] runs the cases, [`collect`] sums them up.

pub mod collect;
pub mod plan;
pub mod runner;

#[cfg(feature = "plots")]
pub use collect::plot_sweep;
pub use collect::{collect_sweep, pooled, Summary};
pub use plan::{Case, Sweep, MAX_CASES_WITHOUT_YES};
pub use runner::{
    keep_sweep_file, read_status, run_case, run_sweep, slurm_script, write_slurm_script, CaseState,
    CaseStatus, SweepObserver, SweepOptions, SweepProgress, SweepReport,
};

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
/// Why a sweep could not be read, run or collected.
pub enum SweepError {
    #[error("cannot read or write {path}: {source}")]
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    #[error("sweep file {path}: {message}")]
    /// The sweep file is wrong.
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
    #[error("case {case}: {source}")]
    /// A case's scene is invalid.
    Case {
        /// The case.
        case: String,
        /// What is wrong with it.
        source: crate::scene::SceneError,
    },
    #[error("case {case}: {dir} holds a run of another scene (the sweep file changed since it started); move it away to run the case again")]
    /// A case directory holds another scene's run.
    Changed {
        /// The case.
        case: String,
        /// Its directory.
        dir: PathBuf,
    },
    #[error(transparent)]
    /// The scene is invalid.
    Scene(#[from] crate::scene::SceneError),
    #[error(transparent)]
    /// A run failed.
    Run(#[from] crate::run::RunError),
    #[error(transparent)]
    /// A packing could not be prepared.
    Prepare(#[from] crate::prepare::PrepareError),
    #[error(transparent)]
    /// An output could not be read or written.
    Output(#[from] crate::output::OutputError),
    #[error(transparent)]
    /// A plot could not be drawn.
    #[cfg(feature = "plots")]
    Plot(#[from] crate::post::plot::PlotError),
}
