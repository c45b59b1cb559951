//! The inverse crate's one error type: each layer's error wrapped, plus the inverse problems' own.

use thiserror::Error;

use recovol_model::config::ConfigError;
use recovol_model::ModelError;

/// What can go wrong designing or calibrating.
#[derive(Debug, Error)]
pub enum InverseError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// No design within the bounds and limits reaches the target.
    #[error("{0}")]
    Unreachable(String),
    /// The config lacks what the command needs, or asks for something inconsistent.
    #[error("{0}")]
    BadInput(String),
    /// A search ran past its simulation budget.
    #[error(
        "the optimisation used its budget of {budget} simulations without finishing: the \
         objective is probably flat or noisy there; narrow the [design] bounds or raise the budget"
    )]
    Runaway { budget: usize },
    #[error(transparent)]
    Lsq(#[from] crate::lsq::LsqError),
    #[error(transparent)]
    Adequacy(#[from] crate::adequacy::AdequacyError),
    #[error(transparent)]
    Measurement(#[from] crate::measurements::MeasurementError),
    #[error(transparent)]
    Calibration(#[from] crate::calibrate::CalibrationError),
    #[error(transparent)]
    Candidates(#[from] crate::compare::CandidateError),
}

impl InverseError {
    /// Whether the user's input (config, flags, data) is at fault: the CLI exits 2.
    pub fn is_input_error(&self) -> bool {
        match self {
            InverseError::Model(ModelError::Config(_)) => true,
            InverseError::Model(_) | InverseError::Runaway { .. } => false,
            InverseError::Config(_) | InverseError::Unreachable(_) | InverseError::BadInput(_) => {
                true
            }
            InverseError::Adequacy(_) | InverseError::Measurement(_) => true,
            InverseError::Calibration(e) => e.is_input_error(),
            InverseError::Candidates(crate::compare::CandidateError::Rejected {
                error, ..
            }) => error.is_input_error(),
            InverseError::Candidates(_) => true,
            // A residual function's error is the calibration's own (boxed InverseError).
            InverseError::Lsq(crate::lsq::LsqError::Residual { source, .. }) => source
                .downcast_ref::<InverseError>()
                .is_some_and(InverseError::is_input_error),
            InverseError::Lsq(_) => false,
        }
    }
}
