//! Post-processing of finished runs, from their directories: the metrics of a series, runs
//! compared, plots, the contact stream's uses, a silo's discharge, a drum's free surface, a
//! mixture's mixing index, a bed's packing fraction, and the least-squares line several of
//! them fit.

pub mod analyze;
#[cfg(feature = "plots")]
pub mod compare;
pub mod diff;
pub mod discharge;
pub mod free_surface;
pub mod line_fit;
pub mod metrics;
pub mod mixing;
pub mod packing;
#[cfg(feature = "plots")]
pub mod plot;
pub mod stream;
