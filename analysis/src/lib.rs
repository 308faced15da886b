//! Contact-network analysis of granular snapshots (Sun, Battaglia & Subramaniam 2006,
//! Sections III B-C): coordination number, force networks and the strong subnetwork, the
//! normal-force PDF with the fits of Eqs. 11 and 13, the force-force correlation of Eq. 12,
//! and the multipass Euclidean minimum spanning tree of Table II.
//!
//! It knows nothing of any simulator: a [`Snapshot`] comes from bnp's CSV files or from a
//! LAMMPS `dump custom` + `dump local` pair (see [`read`]).

#![warn(missing_docs)]

pub mod cells;
pub mod correlation;
pub mod diff;
pub mod fit;
pub mod mst;
pub mod network;
pub mod pdf;
#[cfg(feature = "plots")]
pub mod plot;
pub mod read;
pub mod report;
mod snapshot;
pub mod stream;
mod tables;
pub mod timeline;

pub use snapshot::{AnalysisError, Contact, Particle, Snapshot};
