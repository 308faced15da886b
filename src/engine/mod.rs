//! Step loops. `dem` integrates the spring-dashpot law explicitly with rapier as pair finder.

mod dem;
mod records;

pub use dem::{DemEngine, EngineError, EngineState, PhaseTimes};
pub use records::{ContactKind, ContactRecord, StepSummary};
