//! Studies around a design: each is a value holding its inputs (`with_*` setters validate) and
//! a `run` that computes it. The report crate only formats what they return.
//!
//! * [`map`]: one stroke per point of a (p_PB, V_A) grid (`recovol map`, the report's maps);
//! * [`tradeoff`]: the least air for each stroke-time limit (the report's Pareto front);
//! * [`robustness`]: x_stop when the plant differs from the config;
//! * [`traces`]: the design's stroke and the plain cylinder's, sampled for plotting;
//! * [`regress`]: every config of a folder optimised and compared with a baseline;
//! * [`catalogue`]: a seeded catalogue of plausible machines to run the regression on;
//! * [`signoff`]: the sign-off report's design and every study around it, and its provenance re-check.

pub mod catalogue;
pub mod grid;
pub mod map;
pub mod regress;
pub mod robustness;
pub mod signoff;
pub mod traces;
pub mod tradeoff;

pub use grid::{broken_limits, GridAxis, MAX_POINTS_PER_AXIS};
