//! The benchmarks behind `bnp bench`: stepping throughput and its scaling with the bed's size,
//! analysis cost (of a snapshot, and in a run), the live view's cost, the speed/accuracy
//! trade-off of the two modes, and the stability matrix at the extremes. The comparison with
//! LAMMPS lives with the rest of the LAMMPS bridge, in [`crate::lammps`].

pub mod analysis;
pub mod bodies;
pub mod dem;
pub mod in_run;
pub mod mesh;
pub mod scaling;
pub mod stability;
pub mod tradeoff;
pub mod view;
