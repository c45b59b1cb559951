//! The plant: a double-acting pneumatic cylinder whose stroke is braked by back-pressure into an
//! additional volume (docs/model.md). Config types and units, orifice laws, chambers, motion, the
//! integrator and its events.
// No panic reachable from user input: library code neither unwraps nor expects (tests may).
#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod air;
pub mod cancel;
pub mod config;
pub mod error;
pub mod ode;
pub mod orifice;
pub mod params;
pub mod plant;
pub mod sim;
#[doc(hidden)]
pub mod testing;
pub mod units;

pub use error::ModelError;
pub use params::Params;
pub use sim::cycle;
pub use sim::{simulate, MethodChoice, Outcome, Sample, SimOptions, SimResult, Stroke};
