//! Inverse problems on the plant, one folder per job:
//!
//! * [`design`]: the design optimiser (the least air that meets the limits);
//! * [`calibration`]: the plant's parameters fitted to measured stops, and the adequacy test;
//! * [`selection`]: which parameters to fit (information criteria, cross-validation, profiles);
//! * [`uncertainty`]: how far the stop can be from its prediction (intervals, profiles);
//! * [`studies`]: maps, trade-offs, robustness, traces, regression and the catalogue;
//! * [`numerics`]: the least-squares solver and the random stream, free of the plant;
//! * [`judge`], [`document`], [`error`]: what every job shares;
//! * `testing`: the fixtures of the crate's tests (hidden).
// No panic reachable from user input: library code neither unwraps nor expects (tests may).
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]
pub mod calibration;
pub mod design;
pub mod document;
pub mod error;
pub mod judge;
pub mod numerics;
pub mod request;
pub mod selection;
pub mod studies;
#[doc(hidden)]
pub mod testing;
pub mod uncertainty;

pub use error::InverseError;
