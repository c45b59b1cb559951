//! Calibration (`recovol calibrate`): the values of chosen parameter keys that make the plant's
//! stop coordinates match measured ones, with their uncertainty and the paper's adequacy test.
//!
//! # Problem
//!
//! Each measurement row `j` sets some keys (`recovery.volume`, `recovery.precharge`, ...) and
//! has `n` replicate stop coordinates with mean `x̄_j`. For the fitted keys `θ` (in `--fit`
//! order) calibration minimises `Σ_j (x_model,j(θ) - x̄_j)²` within a box: the config's
//! `[calibration]` bounds, or the physical defaults of [`default_bounds`]. Row `j` is
//! simulated on a clone of the base config with `θ` set and then the row's settings set, both
//! through [`Params::set_si`] (so every value is validated); rows run in parallel.
//!
//! # Solver
//!
//! [`crate::lsq`]'s bounded trust-region Gauss-Newton method (clarabel solves the step
//! subproblem; see that module for why the step is trustworthy), with forward-difference
//! Jacobian columns in parallel. The surface has several local minima when friction, switching
//! point and geometry are fitted together (MODEL.md), so the solver runs from several starting
//! points in parallel: the config's own values (clamped into the box) and a Halton sequence
//! over the box; the best converged one wins (ties to the lower start index). Every parallel
//! result is collected in input order, so the answer does not depend on the thread count.
//!
//! # Rows that do not stop
//!
//! During the iteration a row that ends at the end of the stroke, never moves, or whose
//! simulation fails gets a large finite residual, continuous where it can be so that the
//! Jacobian points back: `end_of_stroke` counts as stopping at the stroke end plus the impact
//! velocity times 0.1 s, `no_motion` as stopping at the start minus the excess of the dry
//! friction over the driving force (1 mm per N), each plus [`PENALTY_M`]. The trust-region
//! ratio test rejects steps into that region. If the best point found still has such a row,
//! [`calibrate`] fails with [`CalibrationError::RowNotStopped`], naming the row.
//!
//! # Coordinates
//!
//! Positions are machine coordinates (`machine.coordinate_offset` + piston travel). When
//! `machine.coordinate_offset` and `recovery.switch_at` are fitted together, the switch is
//! fitted as its travel from the piston's start (`switch_at - coordinate_offset`), so that
//! moving the origin does not move the switch along the piston and the box stays a box; its
//! `[calibration]` bounds are then read relative to the config's own offset. The reported
//! values, errors and correlations are of the keys themselves (the Jacobian is transformed).
//!
//! # Statistics
//!
//! Standard errors and correlations are the linearised ones of [`crate::lsq::covariance`]
//! (`s² (JᵀJ)⁺` with `s²` the residual variance of the means, `N - D` degrees of freedom);
//! a near-singular `JᵀJ` gives a warning that names the keys the data cannot separate. The
//! adequacy block is [`crate::adequacy::adequacy_test`] on the replicates and the calibrated
//! model with `D` = number of fitted keys.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use recovol_model::config::{key_dim, ConfigError};
use recovol_model::params::{Bounds, Params};
use recovol_model::units::{format_value, Dim};
use recovol_model::{simulate, ModelError, Outcome, SimOptions};

use crate::adequacy::{adequacy_test, AdequacyReport, DEFAULT_ALPHA};
use crate::error::InverseError;
use crate::lsq::{self, FdScheme, LeastSquares, LsqError, Termination, TrustRegionSolver};
use crate::measurements::{Measurements, Row};

/// The jump added to the residual of a row that does not stop, m: far above any fitted
/// residual (the stops are a few hundred mm), so the solver always prefers a stopping point.
pub const PENALTY_M: f64 = 1.0;

/// The three keys that the config validates against each other (switch within the stroke):
/// written together, then validated once.
const COORDINATE_KEYS: [&str; 3] = [
    "machine.coordinate_offset",
    "cylinder.stroke",
    "recovery.switch_at",
];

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

/// How hard the calibration works.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// Starting points (at least 1): the config's values, then a Halton sequence over the box.
    pub starts: usize,
    /// Trust-region subproblems per start.
    pub max_iterations: usize,
    /// Relative finite-difference step of the Jacobian (the stop coordinate is smooth in the
    /// parameters to ~1e-12 m, so 1e-5 keeps both truncation and integration noise below 1e-4
    /// relative).
    pub fd_step: f64,
    /// Relative cost, step and gradient tolerances of the solver.
    pub tolerances: (f64, f64, f64),
    /// Significance level of the adequacy test.
    pub alpha: f64,
    /// Simulation options (integrator choice).
    pub sim: SimOptions,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            starts: 6,
            max_iterations: 60,
            fd_step: 1e-5,
            tolerances: (1e-10, 1e-8, 1e-8),
            alpha: DEFAULT_ALPHA,
            sim: SimOptions::default(),
        }
    }
}

/// `(key, value)` pairs serialised as a JSON object in their order.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyMap<T>(pub Vec<(String, T)>);

impl<T> KeyMap<T> {
    pub fn get(&self, key: &str) -> Option<&T> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
}

impl<T: Serialize> Serialize for KeyMap<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// One measurement row at the calibrated point.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RowFit {
    /// Line of the measurement file.
    pub line: usize,
    /// The row's settings, SI.
    pub settings: KeyMap<f64>,
    pub x_mean_m: f64,
    pub x_model_m: f64,
    /// `x_model - x_mean`.
    pub residual_m: f64,
    /// Whether the table holds at the simulated stop (no rebound).
    pub holds: Option<bool>,
}

/// One starting point and where the solver went from it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StartResult {
    pub start: KeyMap<f64>,
    /// None when the solver failed from this start (see `error`).
    pub end: Option<KeyMap<f64>>,
    /// RMS of the residuals at `end`, penalties included, m.
    pub rms_m: Option<f64>,
    pub termination: Option<String>,
    pub iterations: usize,
    /// Whether every row stops at `end`.
    pub all_stop: bool,
    pub error: Option<String>,
}

/// The result of [`calibrate`] (and of `recovol calibrate --json`): SI values.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Calibration {
    /// Fitted key -> value.
    pub fitted: KeyMap<f64>,
    /// Fitted key -> linearised standard error (null when N <= D).
    pub std_error: KeyMap<Option<f64>>,
    /// Fitted key -> fitted key -> correlation coefficient.
    pub correlation: KeyMap<KeyMap<f64>>,
    /// `x_model - x_mean` per row, in file order, m.
    pub residuals_m: Vec<f64>,
    /// sqrt(mean of the squared residuals), m.
    pub rms_m: f64,
    /// The paper's adequacy test on the calibrated model, D = number of fitted keys.
    pub adequacy: AdequacyReport,
    /// Stroke simulations run (all starts, finite differences and the final check).
    pub simulations: usize,
    /// Per-row detail.
    pub rows: Vec<RowFit>,
    /// The box searched, key -> [lo, hi].
    pub bounds: KeyMap<[f64; 2]>,
    /// Fitted keys that ended on a bound.
    pub at_bound: Vec<String>,
    /// Condition number of JᵀJ and whether it is near-singular.
    pub condition_number: f64,
    pub near_singular: bool,
    /// RMS against the means of every carried-along column with a value in every row (such
    /// as the paper's `x_theory`), for comparison, m.
    pub reference_rms_m: KeyMap<f64>,
    /// Starting points and where each went.
    pub starts: Vec<StartResult>,
    /// Index into `starts` of the answer.
    pub best_start: usize,
    /// Distinct local minima among the converged starts (RMS differing by more than 1e-6 m or
    /// values by more than 1e-3 of the box), best first.
    pub local_minima: usize,
    /// Non-identifiability, strong correlations, values on a bound, failed starts.
    pub warnings: Vec<String>,
}

/// How one fitted key maps onto the solver's parameter vector.
#[derive(Clone, Debug)]
struct FitParam {
    key: String,
    /// Internal bounds (travel from the piston start for a relative switch).
    lo: f64,
    hi: f64,
    /// For `recovery.switch_at` fitted with `machine.coordinate_offset`: the index of the
    /// offset; the key's value is then `u[self] + u[offset]`.
    relative_to: Option<usize>,
}

/// What the model gives for one row at one point.
#[derive(Clone, Debug)]
enum RowEval {
    Stopped { x_m: f64, holds: Option<bool> },
    NotStopped { residual_m: f64, what: String, advice: String },
}

/// Describe a row's settings for messages: `recovery.volume = 4.2e-5 m3, ...`.
pub fn describe_settings(row: &Row) -> String {
    if row.settings.is_empty() {
        return "no settings".to_string();
    }
    row.settings
        .iter()
        .map(|(k, v)| {
            format!(
                "{k} = {}",
                format_value(*v, key_dim(k).unwrap_or(Dim::Dimensionless))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The driving force the supply can produce at most, N: (p_M - p_B) F_p.
fn max_drive_force(p: &Params) -> f64 {
    (p.supply.pressure_pa - p.ambient.pressure_pa) * p.cylinder.piston_area_m2()
}

/// The bounds of a key when the config's `[calibration]` table does not give them, SI, in
/// machine coordinates. `keys` are all the fitted keys (the geometry keys depend on each
/// other), `data` the measurements (the stops must lie inside the stroke).
///
/// * `machine.dry_friction`: [0, (p_M - p_B) F_p / 2]: above half the largest driving force
///   the table would barely move.
/// * `machine.viscous_friction`: [0, (p_M - p_B) F_p / (1 m/s)].
/// * `machine.load_force`: ± (p_M - p_B) F_p / 2.
/// * `recovery.switch_at`: the stroke, and before the first (smallest) measured stop.
/// * `machine.coordinate_offset`: every measured stop inside [offset, offset + stroke].
/// * `cylinder.stroke`: from what the largest stop needs to 4 times the config's stroke.
/// * `recovery.valve_delay`: [0, 50 ms].
/// * any other key with a positive value v: [v / 4, 4 v], if the config accepts both ends.
pub fn default_bounds(
    base: &Params,
    key: &str,
    keys: &[String],
    data: &Measurements,
) -> Result<Bounds, InverseError> {
    let fitted = |k: &str| keys.iter().any(|x| x == k);
    let means: Vec<f64> = data.rows.iter().map(Row::mean_m).collect();
    let min_stop = means.iter().cloned().fold(f64::INFINITY, f64::min);
    let max_stop = means.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let drive = max_drive_force(base);
    let offset = base.machine.coordinate_offset_m;
    let stroke = base.cylinder.stroke_m;
    let stroke_hi = 4.0 * stroke.max(max_stop - offset);
    let explicit = |k: &str| -> Option<Bounds> {
        base.calibration
            .as_ref()
            .and_then(|c| c.bounds.iter().find(|(x, _)| x == k).map(|(_, b)| *b))
    };
    let stroke_bounds = || {
        explicit("cylinder.stroke").unwrap_or(Bounds {
            lo: (max_stop - if fitted("machine.coordinate_offset") {
                min_stop
            } else {
                offset
            })
            .max(1e-3),
            hi: stroke_hi,
        })
    };
    let offset_bounds = || {
        explicit("machine.coordinate_offset").unwrap_or(Bounds {
            lo: max_stop
                - if fitted("cylinder.stroke") {
                    stroke_bounds().hi
                } else {
                    stroke
                },
            hi: min_stop,
        })
    };
    let b = match key {
        "machine.dry_friction" => Bounds {
            lo: 0.0,
            hi: 0.5 * drive,
        },
        "machine.viscous_friction" => Bounds { lo: 0.0, hi: drive },
        "machine.load_force" => Bounds {
            lo: -0.5 * drive,
            hi: 0.5 * drive,
        },
        "recovery.valve_delay" => Bounds { lo: 0.0, hi: 0.05 },
        "cylinder.stroke" => stroke_bounds(),
        "machine.coordinate_offset" => offset_bounds(),
        "recovery.switch_at" => {
            let s_lo = if fitted("cylinder.stroke") {
                stroke_bounds().lo
            } else {
                stroke
            };
            if fitted("machine.coordinate_offset") {
                // Fitted as travel from the piston's start (given here relative to the
                // config's offset): within the shortest stroke, before the first stop
                // whatever the offset.
                let o = offset_bounds();
                let travel = s_lo.min(min_stop - o.hi).max(0.0);
                let travel = if travel > 0.0 { travel } else { s_lo };
                Bounds {
                    lo: offset,
                    hi: offset + travel,
                }
            } else {
                Bounds {
                    lo: offset,
                    hi: (offset + s_lo).min(min_stop).max(offset),
                }
            }
        }
        _ => {
            let v = base.get_si(key)?;
            if !(v > 0.0) {
                return Err(CalibrationError::NoDefaultBounds {
                    key: key.to_string(),
                    advice: format!(
                        "its value {} is not positive, so no relative range applies",
                        format_value(v, key_dim(key).unwrap_or(Dim::Dimensionless))
                    ),
                }
                .into());
            }
            let b = Bounds {
                lo: v / 4.0,
                hi: 4.0 * v,
            };
            for end in [b.lo, b.hi] {
                let mut p = base.clone();
                p.design = None;
                p.economics = None;
                p.calibration = None;
                if let Err(e) = p.set_si(key, end) {
                    return Err(CalibrationError::NoDefaultBounds {
                        key: key.to_string(),
                        advice: format!(
                            "the default range [v/4, 4 v] = [{}, {}] is not allowed ({e})",
                            format_value(b.lo, key_dim(key).unwrap_or(Dim::Dimensionless)),
                            format_value(b.hi, key_dim(key).unwrap_or(Dim::Dimensionless))
                        ),
                    }
                    .into());
                }
            }
            b
        }
    };
    Ok(b)
}

/// The box of every fitted key: `[calibration]` bounds where given, else [`default_bounds`].
fn bounds_of(
    base: &Params,
    keys: &[String],
    data: &Measurements,
) -> Result<Vec<Bounds>, InverseError> {
    keys.iter()
        .map(|k| {
            let explicit = base
                .calibration
                .as_ref()
                .and_then(|c| c.bounds.iter().find(|(x, _)| x == k).map(|(_, b)| *b));
            match explicit {
                Some(b) => Ok(b),
                None => default_bounds(base, k, keys, data),
            }
        })
        .collect()
}

/// `base` with the calibrated values set (validated), e.g. to write a calibrated config.
pub fn apply_fitted(base: &Params, fitted: &KeyMap<f64>) -> Result<Params, ConfigError> {
    apply(base, &fitted.0)
}

/// Set the fitted values (machine coordinates) on a clone of `base`.
fn apply(base: &Params, values: &[(String, f64)]) -> Result<Params, ConfigError> {
    let mut p = base.clone();
    // The coordinate keys are checked against each other: write them together, validate once.
    let mut coords = false;
    for (k, v) in values {
        match k.as_str() {
            "machine.coordinate_offset" => p.machine.coordinate_offset_m = *v,
            "cylinder.stroke" => p.cylinder.stroke_m = *v,
            "recovery.switch_at" => p.recovery.switch_at_m = *v,
            _ => continue,
        }
        coords = true;
    }
    if coords {
        p.validate()?;
    }
    // The others one by one; a key refused because of another (a pressure above a rating
    // being raised) is retried after the rest.
    let mut pending: Vec<&(String, f64)> = values
        .iter()
        .filter(|(k, _)| !COORDINATE_KEYS.contains(&k.as_str()))
        .collect();
    while !pending.is_empty() {
        let mut left = Vec::new();
        let mut first_err = None;
        for kv in &pending {
            if let Err(e) = p.set_si(&kv.0, kv.1) {
                first_err.get_or_insert(e);
                left.push(*kv);
            }
        }
        if left.len() == pending.len() {
            return Err(first_err.expect("a key failed"));
        }
        pending = left;
    }
    Ok(p)
}

struct Problem<'a> {
    base: Params,
    data: &'a Measurements,
    params: Vec<FitParam>,
    means: Vec<f64>,
    sim: SimOptions,
    simulations: AtomicUsize,
}

impl Problem<'_> {
    /// Key values (machine coordinates) of an internal point.
    fn values(&self, u: &[f64]) -> Vec<(String, f64)> {
        self.params
            .iter()
            .enumerate()
            .map(|(i, fp)| {
                let v = match fp.relative_to {
                    Some(j) => u[i] + u[j],
                    None => u[i],
                };
                (fp.key.clone(), v)
            })
            .collect()
    }

    /// Internal point of key values.
    fn internal(&self, values: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .enumerate()
            .map(|(i, fp)| match fp.relative_to {
                Some(j) => values[i] - values[j],
                None => values[i],
            })
            .collect()
    }

    /// Simulate every row at an internal point (rows in parallel, results in row order).
    fn evaluate(&self, u: &[f64]) -> Result<Vec<RowEval>, InverseError> {
        let fitted = apply(&self.base, &self.values(u))?;
        self.data
            .rows
            .par_iter()
            .map(|row| self.evaluate_row(&fitted, row))
            .collect()
    }

    fn evaluate_row(&self, fitted: &Params, row: &Row) -> Result<RowEval, InverseError> {
        let mut p = fitted.clone();
        for (k, v) in &row.settings {
            p.set_si(k, *v).map_err(|e| CalibrationError::BadRowSetting {
                line: row.line,
                key: k.clone(),
                error: e.to_string(),
            })?;
        }
        self.simulations.fetch_add(1, Ordering::Relaxed);
        let mean = row.mean_m();
        let end = p.machine.coordinate_offset_m + p.cylinder.stroke_m;
        Ok(match simulate(&p, &self.sim) {
            Ok(stroke) => {
                let r = stroke.result;
                match (r.outcome, r.x_stop_m) {
                    (Outcome::Stopped, Some(x)) => RowEval::Stopped {
                        x_m: x,
                        holds: r.holds,
                    },
                    (Outcome::EndOfStroke, _) => {
                        let v = r.impact_velocity_m_s.unwrap_or(0.0).abs();
                        RowEval::NotStopped {
                            residual_m: end + 0.1 * v - mean + PENALTY_M,
                            what: format!(
                                "the piston reaches the end of the stroke ({}) at {v:.3} m/s",
                                format_value(end, Dim::Length)
                            ),
                            advice: "brake harder or earlier: widen the bounds of the friction \
                                     or the switching point, or check the stroke and the \
                                     row's settings"
                                .to_string(),
                        }
                    }
                    _ => {
                        let excess = p.machine.dry_friction_n - max_drive_force(&p)
                            + p.machine.load_force_n;
                        RowEval::NotStopped {
                            residual_m: p.machine.coordinate_offset_m
                                - 1e-3 * excess.max(0.0)
                                - mean
                                - PENALTY_M,
                            what: "the table never breaks away (no motion)".to_string(),
                            advice: "lower the upper bound of the dry friction".to_string(),
                        }
                    }
                }
            }
            Err(ModelError::Config(e)) => return Err(e.into()),
            Err(e) => RowEval::NotStopped {
                residual_m: end - mean + 2.0 * PENALTY_M,
                what: format!("the simulation fails ({e})"),
                advice: "check the config's solver settings".to_string(),
            },
        })
    }

    /// The residuals at an internal point. A point whose fitted values the config refuses
    /// (possible only with `[calibration]` bounds that let the coordinate keys cross) gets a
    /// flat penalty: the solver rejects steps there.
    fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, InverseError> {
        if apply(&self.base, &self.values(u)).is_err() {
            return Ok(self.means.iter().map(|_| 3.0 * PENALTY_M).collect());
        }
        Ok(self
            .evaluate(u)?
            .iter()
            .zip(&self.means)
            .map(|(e, mean)| match e {
                RowEval::Stopped { x_m, .. } => x_m - mean,
                RowEval::NotStopped { residual_m, .. } => *residual_m,
            })
            .collect())
    }
}

/// The `i`-th point (from 1) of the Halton sequence in base `b`, in (0, 1).
fn halton(mut i: usize, b: usize) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

const PRIMES: [usize; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];

/// Check the keys against the data and the config: known, not duplicated, not set by the data.
fn check_keys(base: &Params, data: &Measurements, keys: &[String]) -> Result<(), InverseError> {
    if keys.is_empty() {
        return Err(CalibrationError::NoKeys.into());
    }
    for (i, k) in keys.iter().enumerate() {
        if keys[..i].contains(k) {
            return Err(CalibrationError::DuplicateKey { key: k.clone() }.into());
        }
        if k == "solver.max_steps" || key_dim(k).is_none() {
            let advice = match base.get_si(k) {
                Err(e) => e.to_string(),
                Ok(_) => "it is a whole-number setting, not a physical value".to_string(),
            };
            return Err(CalibrationError::UnknownKey {
                key: k.clone(),
                advice,
            }
            .into());
        }
        base.get_si(k)?;
        if data.settings_keys.contains(k) {
            return Err(CalibrationError::KeyInData { key: k.clone() }.into());
        }
    }
    if keys.len() >= data.rows.len() {
        return Err(CalibrationError::TooManyKeys {
            keys: keys.len(),
            rows: data.rows.len(),
        }
        .into());
    }
    Ok(())
}

/// Calibrate the `keys` of `base` on `data`.
pub fn calibrate(
    base: &Params,
    data: &Measurements,
    keys: &[String],
    opts: &CalibrationOptions,
) -> Result<Calibration, InverseError> {
    if opts.starts == 0 {
        return Err(CalibrationError::BadOption("at least one starting point".into()).into());
    }
    check_keys(base, data, keys)?;
    let bounds = bounds_of(base, keys, data)?;
    let offset_index = keys.iter().position(|k| k == "machine.coordinate_offset");
    let mut params = Vec::with_capacity(keys.len());
    for (k, b) in keys.iter().zip(&bounds) {
        let dim = key_dim(k).unwrap_or(Dim::Dimensionless);
        if !(b.lo <= b.hi) {
            return Err(CalibrationError::EmptyBounds {
                key: k.clone(),
                lo: format_value(b.lo, dim),
                hi: format_value(b.hi, dim),
            }
            .into());
        }
        let relative_to = (k == "recovery.switch_at").then_some(offset_index).flatten();
        let (lo, hi) = match relative_to {
            // Travel from the piston's start, relative to the config's own offset.
            Some(_) => (
                b.lo - base.machine.coordinate_offset_m,
                b.hi - base.machine.coordinate_offset_m,
            ),
            None => (b.lo, b.hi),
        };
        params.push(FitParam {
            key: k.clone(),
            lo,
            hi,
            relative_to,
        });
    }
    let mut plant = base.clone();
    plant.design = None;
    plant.economics = None;
    plant.calibration = None;
    let problem = Problem {
        base: plant,
        data,
        params,
        means: data.rows.iter().map(Row::mean_m).collect(),
        sim: opts.sim,
        simulations: AtomicUsize::new(0),
    };
    let n = keys.len();
    let lower: Vec<f64> = problem.params.iter().map(|p| p.lo).collect();
    let upper: Vec<f64> = problem.params.iter().map(|p| p.hi).collect();

    // Starting points: the config's values (clamped), then Halton points over the box.
    let config_values: Vec<f64> = keys
        .iter()
        .map(|k| problem.base.get_si(k))
        .collect::<Result<_, _>>()?;
    let first: Vec<f64> = problem
        .internal(&config_values)
        .iter()
        .enumerate()
        .map(|(i, v)| v.clamp(lower[i], upper[i]))
        .collect();
    let mut starts = vec![first];
    for s in 1..opts.starts {
        starts.push(
            (0..n)
                .map(|i| lower[i] + halton(s, PRIMES[i % PRIMES.len()]) * (upper[i] - lower[i]))
                .collect(),
        );
    }

    // Every row's settings must be acceptable on their own (named errors before any work).
    for row in &data.rows {
        let mut p = problem.base.clone();
        for (k, v) in &row.settings {
            p.set_si(k, *v).map_err(|e| CalibrationError::BadRowSetting {
                line: row.line,
                key: k.clone(),
                error: e.to_string(),
            })?;
        }
    }

    let ls = LeastSquares::new(
        |u: &[f64]| problem.residuals(u).map_err(Box::new),
        lower.clone(),
        upper.clone(),
    )?;
    let (ftol, xtol, gtol) = opts.tolerances;
    let solver = TrustRegionSolver::new()
        .with_max_iterations(opts.max_iterations)?
        .with_tolerances(ftol, xtol, gtol)?
        .with_fd_step(opts.fd_step)?
        .with_fd_scheme(FdScheme::Forward);
    let solutions: Vec<Result<lsq::Solution, LsqError>> = starts
        .par_iter()
        .map(|x0| solver.solve(&ls, x0))
        .collect();

    let key_values = |u: &[f64]| -> KeyMap<f64> { KeyMap(problem.values(u)) };
    let m = data.rows.len();
    let stops = |sol: &lsq::Solution| {
        sol.residuals
            .iter()
            .all(|r| r.abs() < 0.5 * PENALTY_M)
    };
    let start_results: Vec<StartResult> = starts
        .iter()
        .zip(&solutions)
        .map(|(x0, sol)| match sol {
            Ok(s) => StartResult {
                start: key_values(x0),
                end: Some(key_values(&s.x)),
                rms_m: Some((2.0 * s.cost / m as f64).sqrt()),
                termination: Some(s.termination.reason().to_string()),
                iterations: s.iterations,
                all_stop: stops(s),
                error: None,
            },
            Err(e) => StartResult {
                start: key_values(x0),
                end: None,
                rms_m: None,
                termination: None,
                iterations: 0,
                all_stop: false,
                error: Some(e.to_string()),
            },
        })
        .collect();

    // The best: lowest cost (ties to the lower index).
    let best = solutions
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.as_ref().ok().map(|s| (i, s)))
        .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0)));
    let Some((best_index, best)) = best else {
        let first = match &solutions[0] {
            Err(e) => e.to_string(),
            Ok(_) => unreachable!("no solution means every start failed"),
        };
        return Err(CalibrationError::NoStartSucceeded { first }.into());
    };

    // The final point, checked row by row.
    let final_rows = problem.evaluate(&best.x)?;
    let mut rows = Vec::with_capacity(m);
    for (row, e) in data.rows.iter().zip(&final_rows) {
        match e {
            RowEval::Stopped { x_m, holds } => rows.push(RowFit {
                line: row.line,
                settings: KeyMap(row.settings.clone()),
                x_mean_m: row.mean_m(),
                x_model_m: *x_m,
                residual_m: x_m - row.mean_m(),
                holds: *holds,
            }),
            RowEval::NotStopped { what, advice, .. } => {
                return Err(CalibrationError::RowNotStopped {
                    line: row.line,
                    settings: describe_settings(row),
                    what: what.clone(),
                    advice: advice.clone(),
                }
                .into())
            }
        }
    }
    let residuals_m: Vec<f64> = rows.iter().map(|r| r.residual_m).collect();
    let rms_m = (residuals_m.iter().map(|r| r * r).sum::<f64>() / m as f64).sqrt();

    // Statistics in key coordinates: J_v = J_u A⁻¹ with v = A u (A = I plus the offset
    // column of a relative switch), i.e. ∂r/∂offset|switch fixed = ∂r/∂u_offset - ∂r/∂u_travel.
    let mut jac = best.jacobian.clone();
    for (i, fp) in problem.params.iter().enumerate() {
        if let Some(j) = fp.relative_to {
            for row in jac.iter_mut() {
                row[j] -= row[i];
            }
        }
    }
    let cov = lsq::covariance(&jac, &best.residuals, n)?;
    let values = problem.values(&best.x);
    let fitted = KeyMap(values.clone());
    let std_error = KeyMap(
        keys.iter()
            .enumerate()
            .map(|(i, k)| (k.clone(), cov.std_errors.as_ref().map(|s| s[i])))
            .collect(),
    );
    let correlation = KeyMap(
        keys.iter()
            .enumerate()
            .map(|(a, ka)| {
                (
                    ka.clone(),
                    KeyMap(
                        keys.iter()
                            .enumerate()
                            .map(|(b, kb)| (kb.clone(), cov.correlation[a][b]))
                            .collect(),
                    ),
                )
            })
            .collect(),
    );
    let replicates: Vec<&[f64]> = data.rows.iter().map(|r| r.replicates_m.as_slice()).collect();
    let model: Vec<f64> = rows.iter().map(|r| r.x_model_m).collect();
    let adequacy = adequacy_test(&replicates, &model, n, opts.alpha)?;

    let reference_rms_m = KeyMap(
        data.extra_columns
            .iter()
            .enumerate()
            .filter_map(|(c, name)| {
                let vals: Vec<f64> = data.rows.iter().map(|r| r.extra[c]).collect();
                vals.iter().all(|v| v.is_finite()).then(|| {
                    let ss: f64 = vals
                        .iter()
                        .zip(&problem.means)
                        .map(|(v, mean)| (v - mean) * (v - mean))
                        .sum();
                    (name.clone(), (ss / m as f64).sqrt())
                })
            })
            .collect(),
    );

    let at_bound: Vec<String> = keys
        .iter()
        .zip(&best.at_bound)
        .filter(|(_, b)| **b)
        .map(|(k, _)| k.clone())
        .collect();

    // Distinct local minima among the starts whose rows all stop.
    let mut minima: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut order: Vec<(usize, &lsq::Solution)> = solutions
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.as_ref().ok().filter(|s| stops(s)).map(|s| (i, s)))
        .collect();
    order.sort_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0)));
    for (_, s) in &order {
        let rms = (2.0 * s.cost / m as f64).sqrt();
        let same = minima.iter().any(|(r, x)| {
            (r - rms).abs() <= 1e-6
                && x.iter().zip(&s.x).enumerate().all(|(i, (a, b))| {
                    (a - b).abs() <= 1e-3 * (upper[i] - lower[i]).max(f64::MIN_POSITIVE)
                })
        });
        if !same {
            minima.push((rms, s.x.clone()));
        }
    }

    let mut warnings = Vec::new();
    if cov.near_singular {
        let weak: Vec<&str> = keys
            .iter()
            .zip(&cov.identifiable)
            .filter(|(_, ok)| !**ok)
            .map(|(k, _)| k.as_str())
            .collect();
        warnings.push(format!(
            "JᵀJ is near-singular (condition number {:.2e}): the data do not determine {} \
             separately; their standard errors are not to be trusted. Fit fewer keys, fix one \
             at a known value, or add rows that move them differently",
            cov.condition_number,
            if weak.is_empty() {
                "every fitted key".to_string()
            } else {
                weak.join(", ")
            }
        ));
    }
    for a in 0..n {
        for b in a + 1..n {
            let r = cov.correlation[a][b];
            if r.abs() > 0.99 {
                warnings.push(format!(
                    "{} and {} are correlated at {r:+.4}: the data mostly fix a combination of \
                     the two",
                    keys[a], keys[b]
                ));
            }
        }
    }
    for k in &at_bound {
        warnings.push(format!(
            "{k} ended on a bound of its box: the best value may lie outside it (widen \
             [calibration] \"{k}\" if that is physically possible); its standard error \
             describes the unconstrained linearisation only"
        ));
    }
    if best.termination == Termination::MaxIterations {
        warnings.push(format!(
            "the best start stopped at the iteration limit ({}) before converging",
            opts.max_iterations
        ));
    }
    let failed = start_results.iter().filter(|s| s.error.is_some()).count();
    if failed > 0 {
        warnings.push(format!(
            "{failed} of {} starting points failed",
            start_results.len()
        ));
    }
    if minima.len() > 1 {
        warnings.push(format!(
            "the starts reached {} distinct local minima (RMS {}); the best is reported",
            minima.len(),
            minima
                .iter()
                .map(|(r, _)| format!("{:.3} mm", r * 1e3))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }

    Ok(Calibration {
        fitted,
        std_error,
        correlation,
        residuals_m,
        rms_m,
        adequacy,
        simulations: problem.simulations.load(Ordering::Relaxed),
        rows,
        bounds: KeyMap(
            keys.iter()
                .zip(&bounds)
                .map(|(k, b)| (k.clone(), [b.lo, b.hi]))
                .collect(),
        ),
        at_bound,
        condition_number: cov.condition_number,
        near_singular: cov.near_singular,
        reference_rms_m,
        starts: start_results,
        best_start: best_index,
        local_minima: minima.len(),
        warnings,
    })
}
