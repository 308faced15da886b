//! Boundaries (design §10): each a rigid shape, the side the particles are on, a motion and the
//! wall law's parameters. [`shape`] is the geometry.

pub mod shape;

pub use shape::{Shape, Touch};
