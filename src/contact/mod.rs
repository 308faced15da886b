//! The spring-dashpot contact law (Eqs. 1-10 of the paper; docs/architecture.md lists where each lives) and where it meets rapier.

pub(crate) mod hook;
pub mod law;
