//! The spring-dashpot contact law (Eqs. 1-10 of the paper; docs/architecture.md lists where
//! each lives): pure functions of a contact's kinematics, below everything that uses them.

pub mod law;
