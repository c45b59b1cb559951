//! Numerics that know nothing of the plant: the bounded least-squares solver, the
//! distributions of the tests and intervals, and the random stream.

pub mod lsq;
pub mod rng;
pub mod stats;
