//! How far the stop can be from its prediction.
//!
//! * [`interval`]: the stop's interval from the fit's covariance (linearised and Monte Carlo);
//! * [`prediction`]: the stop's profile-likelihood interval.

pub mod interval;
pub mod prediction;
