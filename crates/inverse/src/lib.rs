//! Inverse problems on the plant.
pub mod adequacy;
pub mod calibrate;
pub mod lsq;
pub mod measurements;
pub mod design;
pub mod error;

pub use error::InverseError;
