//! Model selection: which parameters to fit, judged on the same data.
//!
//! * [`assess`]: information criteria and leave-one-out cross-validation of one calibration;
//! * [`profile`]: profile-likelihood intervals of the fitted parameters;
//! * [`compare`]: a file of candidate fits, each calibrated and assessed, ranked.

pub mod assess;
pub mod compare;
pub mod profile;
