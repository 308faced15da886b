//! bnp: the Brazil-nut problem of Sun, Battaglia & Subramaniam (PRE 74, 061307, 2006) on the
//! rapier physics engine. Reduced units throughout: d0 = m0 = g = 1, t0 = sqrt(d0/g).
//!
//! Data flows one way: scene file → [`scene::LoadedScene`] → [`world`] (rapier sets, particle
//! state, container) → [`engine`] step loop → [`output`] records and sinks.

#![warn(missing_docs)]

pub mod analysis_input;
pub mod bench;
pub mod boundary;
pub mod compare;
pub mod contact;
pub mod discharge;
pub mod engine;
pub mod free_surface;
pub mod lammps;
pub mod line_fit;
pub mod metrics;
pub mod outflow;
pub mod output;
pub mod plot;
pub mod prepare;
pub mod resources;
pub mod run;
pub mod scene;
pub mod stream;
pub mod sweep;
pub mod view;
pub mod world;
