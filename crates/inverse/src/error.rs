//! Every error enum of the inverse crate: the crate's one error type [`InverseError`], which wraps
//! each layer's error, and the errors of the solver, the data, the adequacy test, the calibration
//! and the candidates file. This module imports no other module of the crate, so every module
//! can import it.

use std::path::PathBuf;

use thiserror::Error;

use recovol_model::config::ConfigError;
use recovol_model::units::{Dim, UnitError};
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
    Lsq(#[from] LsqError),
    #[error(transparent)]
    Adequacy(#[from] AdequacyError),
    #[error(transparent)]
    Measurement(#[from] MeasurementError),
    #[error(transparent)]
    Calibration(#[from] CalibrationError),
    #[error(transparent)]
    Candidates(#[from] CandidateError),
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
            InverseError::Candidates(CandidateError::Rejected { error, .. }) => {
                error.is_input_error()
            }
            InverseError::Candidates(_) => true,
            // A residual function's error is the calibration's own (boxed InverseError).
            InverseError::Lsq(LsqError::Residual { source, .. }) => source
                .downcast_ref::<InverseError>()
                .is_some_and(InverseError::is_input_error),
            InverseError::Lsq(_) => false,
        }
    }
}

/// A boxed error returned by a residual function.
pub type BoxedError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Errors of the least-squares solver and of [`covariance`]. The messages
/// say what to change.
#[derive(Debug, thiserror::Error)]
pub enum LsqError {
    /// The problem has no parameters.
    #[error("the problem has no parameters: give at least one lower/upper bound pair")]
    NoParameters,
    /// Lower and upper bound vectors of different lengths.
    #[error(
        "{lower} lower bounds but {upper} upper bounds: give one lower and one upper bound per \
         parameter"
    )]
    BoundLength {
        /// Length of `lower`.
        lower: usize,
        /// Length of `upper`.
        upper: usize,
    },
    /// A NaN bound.
    #[error(
        "a bound of parameter {index} is NaN: use f64::NEG_INFINITY / f64::INFINITY for \
         'no bound'"
    )]
    NanBound {
        /// Parameter index.
        index: usize,
    },
    /// `lower > upper`, or a bound that excludes every finite value.
    #[error(
        "parameter {index} has bounds [{lower}, {upper}], which contain no finite value: make \
         lower <= upper (swap them?) with lower < +inf and upper > -inf"
    )]
    BadBounds {
        /// Parameter index.
        index: usize,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// Start vector of the wrong length.
    #[error("the start has {found} entries but the problem has {expected} parameters")]
    StartLength {
        /// Number of parameters.
        expected: usize,
        /// Length of the start vector.
        found: usize,
    },
    /// Start value outside its bounds (or not finite).
    #[error(
        "start value {value} of parameter {index} is outside its bounds [{lower}, {upper}]: \
         start from a finite point inside the box (e.g. clamp it)"
    )]
    StartOutsideBounds {
        /// Parameter index.
        index: usize,
        /// Start value.
        value: f64,
        /// Lower bound.
        lower: f64,
        /// Upper bound.
        upper: f64,
    },
    /// The residual function returned an error.
    #[error(
        "the residual function failed at p = {point:?}: {source}; make it succeed everywhere in \
         the box, or tighten the bounds to exclude where it fails"
    )]
    Residual {
        /// Where it failed.
        point: Vec<f64>,
        /// The residual function's error.
        #[source]
        source: BoxedError,
    },
    /// No residuals at the start.
    #[error("the residual function returned no residuals at the start: nothing to fit")]
    NoResiduals,
    /// The number of residuals changed between evaluations.
    #[error(
        "the residual function returned {found} residuals at p = {point:?} but {expected} at the \
         start: the number of residuals must not depend on the parameters"
    )]
    ResidualLength {
        /// Number at the start.
        expected: usize,
        /// Number at `point`.
        found: usize,
        /// Where.
        point: Vec<f64>,
    },
    /// A NaN or infinite residual where one is required (start point or
    /// finite-difference point).
    #[error(
        "residual {index} is {value} at p = {point:?}: the residual function must return finite \
         values at the start and near every accepted point (tighten the bounds to keep away \
         from where the model breaks down)"
    )]
    NonFiniteResidual {
        /// Residual index.
        index: usize,
        /// Its value.
        value: f64,
        /// Where.
        point: Vec<f64>,
    },
    /// A solver setting outside its valid range.
    #[error("invalid solver setting: {0}")]
    BadSetting(String),
    /// clarabel refused the subproblem data.
    #[error(
        "clarabel rejected the trust-region subproblem ({0}); this is a bug in the subproblem \
         assembly: please report it with the problem dimensions and bounds"
    )]
    Qp(String),
    /// Inconsistent shapes given to [`covariance`].
    #[error(
        "covariance: {0}; pass the Jacobian as m rows of n_params entries and m residuals, \
         e.g. from a Solution"
    )]
    CovarianceShape(String),
}

/// Why an adequacy test could not be carried out.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AdequacyError {
    /// Fewer than two rows.
    #[error(
        "the adequacy test needs at least 2 rows (experimental conditions), got {0}: add rows"
    )]
    TooFewRows(usize),
    /// Fewer than two replicates in the first row.
    #[error(
        "row 0 has {0} replicate(s): every row needs at least 2 replicates to estimate its variance"
    )]
    TooFewReplicates(usize),
    /// Rows with different numbers of replicates.
    #[error(
        "row {row} has {found} replicates but row 0 has {expected}: Cochran's test needs the same \
         number of replicates in every row (drop the extra replicates or use a test for unequal \
         replication such as Bartlett's)"
    )]
    RaggedReplicates {
        /// Index of the first offending row.
        row: usize,
        /// Replicates in row 0.
        expected: usize,
        /// Replicates in the offending row.
        found: usize,
    },
    /// The model vector does not have one value per row.
    #[error("{found} model values for {rows} rows: give exactly one model value per row")]
    ModelLength {
        /// Number of rows.
        rows: usize,
        /// Number of model values.
        found: usize,
    },
    /// `D >= N`: no degrees of freedom left for the adequacy variance.
    #[error(
        "{fitted} fitted parameters for {rows} rows: the adequacy variance needs D < N \
         (fit fewer parameters, or test on more rows)"
    )]
    TooManyParameters {
        /// `D`.
        fitted: usize,
        /// `N`.
        rows: usize,
    },
    /// A NaN or infinite replicate.
    #[error("replicate {replicate} of row {row} is {value}: every measurement must be finite")]
    NonFiniteReplicate {
        /// Row index.
        row: usize,
        /// Replicate index within the row.
        replicate: usize,
        /// The offending value.
        value: f64,
    },
    /// A NaN or infinite model value.
    #[error("the model value of row {row} is {value}: every model value must be finite")]
    NonFiniteModel {
        /// Row index.
        row: usize,
        /// The offending value.
        value: f64,
    },
    /// `alpha` outside (0, 1).
    #[error("significance level alpha = {0} must lie strictly between 0 and 1 (e.g. 0.05)")]
    BadAlpha(f64),
    /// Degrees of freedom not positive and finite.
    #[error("degrees of freedom ({d1}, {d2}) must both be positive and finite")]
    BadDegreesOfFreedom {
        /// Numerator degrees of freedom.
        d1: f64,
        /// Denominator degrees of freedom.
        d2: f64,
    },
    /// All replicates are identical within every row.
    #[error(
        "every row has zero scatter between its replicates: the reproducibility variance is 0, \
         so neither Cochran's G nor Fisher's F is defined (check the data were not rounded or \
         copied)"
    )]
    NoReplicateScatter,
}

/// Why a measurement file was refused.
#[derive(Debug, thiserror::Error)]
pub enum MeasurementError {
    #[error("cannot read measurement file `{}`: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("the measurement file is empty: it needs a header such as `recovery.volume [cm3],recovery.precharge [Pa],x_stop_1 [m],x_stop_2 [m]` and one row per setting")]
    Empty,
    #[error("the measurement file has a header (line {header_line}) but no data rows")]
    NoRows { header_line: usize },
    #[error("line {line}: not readable as CSV: {message}")]
    Csv { line: usize, message: String },
    #[error("line {line}, column `{column}`: {advice}")]
    BadHeader {
        line: usize,
        column: String,
        advice: String,
    },
    #[error("line {line}, column `{column}`: `{key}` is not a parameter key; {advice}")]
    UnknownKey {
        line: usize,
        column: String,
        key: String,
        advice: String,
    },
    #[error("line {line}, column `{column}`: `{key}` is a {dim}, and {error}")]
    UnitMismatch {
        line: usize,
        column: String,
        key: String,
        dim: Dim,
        error: UnitError,
    },
    #[error("line {line}: need at least two replicate columns `x_stop_1 [m]`, `x_stop_2 [m]`, ...; found {}", if columns.is_empty() { "none".to_string() } else { columns.join(", ") })]
    TooFewReplicates { line: usize, columns: Vec<String> },
    #[error("line {line}, column `{column}`: the column appears twice")]
    DuplicateColumn { line: usize, column: String },
    #[error(
        "line {line}: {found} cells, but the header (line {header_line}) has {expected} columns"
    )]
    Ragged {
        line: usize,
        header_line: usize,
        expected: usize,
        found: usize,
    },
    #[error("line {line}, column `{column}`: `{cell}` {reason}")]
    BadCell {
        line: usize,
        column: String,
        cell: String,
        reason: String,
    },
}

/// Why a calibration could not be done (beyond the errors of the layers below).
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("nothing to fit: give --fit KEY[,KEY...], e.g. --fit machine.dry_friction,recovery.switch_at")]
    NoKeys,
    #[error("`{key}` is listed twice in --fit: list each key once")]
    DuplicateKey { key: String },
    #[error("`{key}` is not a parameter key that can be fitted: {advice}")]
    UnknownKey { key: String, advice: String },
    #[error(
        "`{key}` is both fitted and set by the data (column `{key} [...]`): a key the \
         measurements vary cannot also be fitted; drop it from --fit"
    )]
    KeyInData { key: String },
    #[error(
        "{keys} fitted keys for {rows} measurement rows: the adequacy test needs fewer fitted \
         keys than rows (fit fewer keys, or measure more settings)"
    )]
    TooManyKeys { keys: usize, rows: usize },
    #[error("no default bounds for `{key}`: {advice}; add bounds to the config, e.g. [calibration] \"{key}\" = [lo, hi]")]
    NoDefaultBounds { key: String, advice: String },
    #[error(
        "the bounds of `{key}` are empty after taking the other fitted keys into account \
         ([{lo}, {hi}]): widen the [calibration] bounds of `{key}` or of the keys it depends on"
    )]
    EmptyBounds { key: String, lo: String, hi: String },
    #[error(
        "row on line {line} ({settings}): at the best fit found {what}, so the model cannot \
         give its stop coordinate; {advice}"
    )]
    RowNotStopped {
        line: usize,
        settings: String,
        what: String,
        advice: String,
    },
    #[error("row on line {line}, column `{key}`: the config refuses this setting: {error}")]
    BadRowSetting {
        line: usize,
        key: String,
        error: String,
    },
    #[error(
        "no starting point gave a calibration: {first}; widen or move the [calibration] bounds"
    )]
    NoStartSucceeded { first: String },
    #[error("calibration setting: {0}")]
    BadOption(String),
}

impl CalibrationError {
    /// Whether the user's input (config, flags, data) is at fault: the CLI exits 2.
    pub fn is_input_error(&self) -> bool {
        !matches!(self, CalibrationError::BadOption(_))
    }
}

/// What the candidates file is wrong about. Every message names the candidate and the key.
#[derive(Debug, thiserror::Error)]
pub enum CandidateError {
    #[error("the candidates file is not valid: {0}")]
    Syntax(String),
    #[error(
        "the candidates file has no [[candidate]] tables: give at least one, with name and fit"
    )]
    Empty,
    #[error("candidate {index}: `name` is empty; give every candidate a name")]
    EmptyName { index: usize },
    #[error("candidate `{name}` is defined twice: names must be unique")]
    Duplicate { name: String },
    #[error("candidate `{name}`: `fit` is empty; list the keys to fit, e.g. fit = [\"machine.dry_friction\"]")]
    NoFit { name: String },
    #[error("candidate `{name}`: `set` entry `{entry}`: {reason}")]
    BadSet {
        name: String,
        entry: String,
        reason: String,
    },
    #[error("candidate `{name}`: {error}")]
    Rejected {
        name: String,
        error: Box<InverseError>,
    },
}
