//! The spring-dashpot contact law (design.md §2) and where it meets rapier.

pub mod hook;
pub mod law;
