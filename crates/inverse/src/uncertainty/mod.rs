//! How far the stop can be from its prediction.
//!
//! * [`stop`]: where a run leaves the table, and the runs the intervals vary;
//! * [`interval`]: the stop's interval from the fit's covariance (linearised and Monte Carlo);
//! * [`prediction`]: the stop's profile-likelihood interval.

pub mod interval;
pub mod prediction;
pub mod stop;
