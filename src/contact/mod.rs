//! The spring-dashpot contact law (design.md §2) and where it meets rapier.

pub(crate) mod hook;
pub mod law;
