//! Inverse problems on the plant.
// No panic reachable from user input: library code neither unwraps nor expects (tests may).
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]
pub mod adequacy;
pub mod calibrate;
pub mod compare;
pub mod design;
pub mod document;
pub mod error;
pub mod interval;
pub mod judge;
pub mod lsq;
pub mod measurements;
pub mod prediction;
pub mod profile;
pub mod request;
pub mod selection;
pub mod studies;

pub use error::InverseError;
