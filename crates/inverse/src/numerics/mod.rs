//! Numerics that know nothing of the plant: the bounded least-squares solver.

pub mod lsq;
