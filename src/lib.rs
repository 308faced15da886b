//! bnp: the Brazil-nut problem of Sun, Battaglia & Subramaniam (PRE 74, 061307, 2006) on the
//! rapier physics engine. Reduced units throughout: d0 = m0 = g = 1, t0 = sqrt(d0/g).
//!
//! The modules are layers, each using only those above it in this list (`tests/layers.rs`
//! fails on an upward import): [`contact`] (the law) → [`boundary`] (shapes, motions, the
//! paper's container, sinks) → [`body`] (rigid bodies of any shape) → [`scene`] (parse,
//! defaults, validate, and hand each part its params) → [`engine`] (particles, pairs, `dem` and `impulse` steps, guards, records) →
//! [`output`] (sinks and files) → [`run`] (the [`Simulation`] and `bnp run`) → [`post`]
//! (metrics, comparisons, plots, the contact stream) → the tools ([`prepare`], [`lammps`],
//! [`sweep`], [`view`], [`mod@bench`]) → the binary.

#![warn(missing_docs)]

#[cfg(feature = "bench")]
pub mod bench;
pub mod body;
pub mod boundary;
pub mod contact;
pub mod engine;
pub mod lammps;
pub mod output;
pub mod post;
pub mod prepare;
pub mod run;
pub mod scene;
pub mod sweep;
#[cfg(feature = "view")]
pub mod view;

// The API a script needs, at the crate's root; the modules above hold the rest.
pub use bnp_analysis as analysis;
pub use boundary::{BoundaryParams, MotionKind, MotionParams, ShapeKind, SinkParams};
pub use engine::{ContactKind, ContactRecord, EngineError};
pub use output::SeriesRow;
/// The vector of positions, velocities and spins (rapier's, f64).
pub use rapier3d_f64::math::Vector;
pub use run::{Simulation, SimulationError};
pub use scene::{
    ContactParams, DampingParams, ForceModel, LoadedScene, Mode, PackedParticle, RunParams, Scene,
    SceneError, SpeciesParams, VibrationParams, WallParams,
};
