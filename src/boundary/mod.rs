//! Boundaries (design §10): each a rigid shape, the side the particles are on, a motion and the
//! wall law's parameters. [`shape`] is the geometry in a boundary's own frame, [`motion`] how
//! that frame moves, [`params`] the `[[boundary]]` table of a scene and its checks, [`set`]
//! a scene's boundaries at run time.

mod drive;
pub mod mesh;
pub mod motion;
mod outflow;
pub mod params;
pub mod set;
pub mod shape;
pub mod surface;

pub use drive::{Container, Drive, DriveSegment};
pub use motion::{Motion, MotionAt, Pose};
pub use outflow::{Outflow, Removal, SinkParams};
pub use params::{
    Boundary, BoundaryParams, BoundaryRole, MotionKind, MotionParams, ParamError, ShapeKind,
};
pub use set::{BoundarySet, BoundaryTouch, Each, PlacedBoundary};
pub use shape::{Shape, Touch};
pub use surface::Surface;
