//! Inverse problems on the plant.
pub mod adequacy;
pub mod lsq;
pub mod measurements;
