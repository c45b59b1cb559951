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
//! [`crate::numerics::lsq`]'s bounded trust-region Gauss-Newton method (clarabel solves the step
//! subproblem; see that module for why the step is trustworthy), with forward-difference
//! Jacobian columns in parallel. The surface has several local minima when friction, switching
//! point and geometry are fitted together (docs/model.md), so the solver runs from several starting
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
//! Standard errors and correlations are the linearised ones of [`crate::numerics::lsq::covariance`]
//! (`s² (JᵀJ)⁺` with `s²` the residual variance of the means, `N - D` degrees of freedom);
//! a near-singular `JᵀJ` gives a warning that names the keys the data cannot separate. The
//! adequacy block is [`adequacy::adequacy_test`] on the replicates and the calibrated
//! model with `D` = number of fitted keys.

pub mod adequacy;
pub mod measurements;

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use recovol_model::config::{key_dim, ConfigError};
use recovol_model::params::{Bounds, Fit, Params};
use recovol_model::units::{readable, Dim};
use recovol_model::{simulate, ModelError, Outcome, SimOptions};

use crate::calibration::adequacy::{adequacy_test, AdequacyReport, DEFAULT_ALPHA};
use crate::calibration::measurements::{Measurements, Row};
use crate::error::LsqError;
use crate::error::{CalibrationError, InverseError};
use crate::numerics::lsq::{self, FdScheme, LeastSquares, Termination, TrustRegionSolver};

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

/// How hard the calibration works.
#[derive(Clone, Debug)]
pub struct CalibrationOptions {
    /// Starting points of the solver (at least 1): the config's values, then the best points
    /// of the screening sample.
    pub starts: usize,
    /// Points of the Halton sequence over the box evaluated to choose the other starts (at
    /// least `starts - 1` are used).
    pub screen: usize,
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
            starts: 4,
            screen: 32,
            max_iterations: 60,
            fd_step: 1e-5,
            tolerances: (1e-7, 1e-6, 1e-6),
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

/// A JSON object whose values are `T`s (its keys are config keys).
impl<T: JsonSchema> JsonSchema for KeyMap<T> {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> std::borrow::Cow<'static, str> {
        format!("KeyMap_of_{}", T::schema_name()).into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "object",
            "additionalProperties": generator.subschema_for::<T>(),
        })
    }
}

/// One measurement row at the calibrated point.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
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
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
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
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Calibration {
    /// Fitted key -> value.
    pub fitted: KeyMap<f64>,
    /// Fitted key -> linearised standard error (null when N <= D).
    pub std_error: KeyMap<Option<f64>>,
    /// Fitted key -> fitted key -> correlation coefficient.
    pub correlation: KeyMap<KeyMap<f64>>,
    /// Fitted key -> fitted key -> linearised covariance s² (JᵀJ)⁺, SI (null when N <= D):
    /// what `--write-config` records in `[calibration.fit]`.
    pub covariance: Option<KeyMap<KeyMap<f64>>>,
    /// Residual degrees of freedom of the fit, N - D (rows minus fitted keys).
    pub dof: usize,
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
    /// Condition number of JᵀJ (columns scaled by the values) and whether it is
    /// near-singular.
    pub condition_number: f64,
    pub near_singular: bool,
    /// RMS against the means of every carried-along column with a value in every row (such
    /// as the paper's `x_theory`), for comparison, m.
    pub reference_rms_m: KeyMap<f64>,
    /// Starting points and where each went.
    pub starts: Vec<StartResult>,
    /// Index into `starts` of the answer.
    pub best_start: usize,
    /// Distinct local minima reached by the starts whose rows all stop (RMS levels differing
    /// by more than 1e-4 relative).
    pub local_minima: usize,
    /// Non-identifiability, strong correlations, values on a bound, failed starts.
    pub warnings: Vec<String>,
}

impl Calibration {
    /// The record `recovol calibrate --write-config` stores as `[calibration.fit]`, so that
    /// x_stop's interval needs nothing but the config: the keys, values, covariance (SI) and
    /// degrees of freedom of this fit and the data it was made on. None when there is no
    /// covariance (N <= D).
    pub fn fit_record(&self, data: &str, data_sha256: &str) -> Option<Fit> {
        let cov = self.covariance.as_ref()?;
        Some(Fit {
            data: data.to_string(),
            data_sha256: data_sha256.to_string(),
            keys: self.fitted.0.iter().map(|(k, _)| k.clone()).collect(),
            values: self.fitted.0.iter().map(|(_, v)| *v).collect(),
            covariance: cov
                .0
                .iter()
                .map(|(_, row)| row.0.iter().map(|(_, c)| *c).collect())
                .collect(),
            dof: self.dof,
        })
    }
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
    Stopped {
        x_m: f64,
        holds: Option<bool>,
    },
    NotStopped {
        residual_m: f64,
        what: String,
        advice: String,
    },
}

impl RowEval {
    /// The least squares' residual of a row whose mean stop is `mean`: model minus mean, or
    /// the penalty residual of a row that does not stop (module doc).
    fn residual(&self, mean: f64) -> f64 {
        match self {
            RowEval::Stopped { x_m, .. } => x_m - mean,
            RowEval::NotStopped { residual_m, .. } => *residual_m,
        }
    }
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
                readable(*v, key_dim(k).unwrap_or(Dim::Dimensionless))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value of `key` for messages, 4 significant digits in a readable unit: `134.5 N`,
/// `185.5 mm`.
fn short(value_si: f64, key: &str) -> String {
    readable(value_si, key_dim(key).unwrap_or(Dim::Dimensionless))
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
/// * `machine.seal_friction`: [0, 0.5], the key's own range (at 0.5 the seals would take half
///   the pressure force across the piston).
/// * `recovery.switch_at`: the stroke, and before the first (smallest) measured stop.
/// * `machine.coordinate_offset`: every measured stop inside [offset, offset + stroke].
/// * `cylinder.stroke`: from what the largest stop needs to 4 times the config's stroke.
/// * `recovery.valve_delay`: [0, 50 ms].
/// * any other key with a positive value v: [v / 4, 4 v] (a flow coefficient at most 1), if
///   the config accepts both ends.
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
            lo: (max_stop
                - if fitted("machine.coordinate_offset") {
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
        "machine.seal_friction" => Bounds { lo: 0.0, hi: 0.5 },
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
            if v.is_nan() || v <= 0.0 {
                return Err(CalibrationError::NoDefaultBounds {
                    key: key.to_string(),
                    advice: format!(
                        "its value {} is not positive, so no relative range applies",
                        readable(v, key_dim(key).unwrap_or(Dim::Dimensionless))
                    ),
                }
                .into());
            }
            // A flow coefficient is a fraction of the area: at most 1.
            let cap = if key.ends_with(".flow_coefficient") {
                1.0
            } else {
                f64::INFINITY
            };
            let b = Bounds {
                lo: v / 4.0,
                hi: (4.0 * v).min(cap),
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
                            readable(b.lo, key_dim(key).unwrap_or(Dim::Dimensionless)),
                            readable(b.hi, key_dim(key).unwrap_or(Dim::Dimensionless))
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
pub(crate) fn bounds_of(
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
    apply_values(base, &fitted.0)
}

/// `base` as calibration sees it: the plant and its `[calibration]` bounds, without the
/// `[design]` and `[economics]` tables (a fitted origin or stroke may move the plant away from
/// a design box that only `optimize` reads).
pub fn plant_of(base: &Params) -> Params {
    let mut p = base.clone();
    p.design = None;
    p.economics = None;
    p
}

/// `base` with `values` of parameter keys set (machine coordinates; the coordinate keys
/// together, then the others, each validated): fitted values, or a draw of them.
pub fn apply_values(base: &Params, values: &[(String, f64)]) -> Result<Params, ConfigError> {
    let mut p = base.clone();
    // The coordinate keys are checked against each other: write them together, validate once.
    // A return switch at home (its default) stays at home when the offset moves, as under
    // `set_si`.
    let home = p.cycle.return_switch_at_m == p.machine.coordinate_offset_m;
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
    if home {
        p.cycle.return_switch_at_m = p.machine.coordinate_offset_m;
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
            if let Some(e) = first_err {
                return Err(e);
            }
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
        let fitted = apply_values(&self.base, &self.values(u))?;
        self.data
            .rows
            .par_iter()
            .map(|row| self.evaluate_row(&fitted, row))
            .collect()
    }

    fn evaluate_row(&self, fitted: &Params, row: &Row) -> Result<RowEval, InverseError> {
        self.simulations.fetch_add(1, Ordering::Relaxed);
        evaluate_row(fitted, row, &self.sim)
    }

    /// The residuals at an internal point. A point whose fitted values the config refuses
    /// (possible only with `[calibration]` bounds that let the coordinate keys cross) gets a
    /// flat penalty: the solver rejects steps there.
    fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, InverseError> {
        if apply_values(&self.base, &self.values(u)).is_err() {
            return Ok(self.means.iter().map(|_| 3.0 * PENALTY_M).collect());
        }
        Ok(self
            .evaluate(u)?
            .iter()
            .zip(&self.means)
            .map(|(e, mean)| e.residual(*mean))
            .collect())
    }
}

/// What the model gives for one row of `fitted` (the row's settings set, one stroke): its
/// stop, or a large finite residual for a row that does not stop (module doc).
fn evaluate_row(fitted: &Params, row: &Row, sim: &SimOptions) -> Result<RowEval, InverseError> {
    let p = with_row_settings(fitted, row)?;
    let mean = row.mean_m();
    let end = p.machine.coordinate_offset_m + p.cylinder.stroke_m;
    Ok(match simulate(&p, sim) {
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
                            readable(end, Dim::Length)
                        ),
                        advice: "brake harder or earlier: widen the bounds of the friction \
                                 or the switching point, or check the stroke and the \
                                 row's settings"
                            .to_string(),
                    }
                }
                _ => {
                    let excess =
                        p.machine.dry_friction_n - max_drive_force(&p) + p.machine.load_force_n;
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

/// The residual of every row of `data` for `fitted` (model minus mean, m; a row that does not
/// stop gets calibrate's penalty residual, module doc), rows in parallel, in row order: what
/// the least squares of the calibration minimise, for a point that is not a calibration's.
pub fn row_residuals(
    fitted: &Params,
    data: &Measurements,
    sim: &SimOptions,
) -> Result<Vec<f64>, InverseError> {
    data.rows
        .par_iter()
        .map(|row| Ok(evaluate_row(fitted, row, sim)?.residual(row.mean_m())))
        .collect()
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

/// Check the keys against the data and the config: known, not duplicated, not set by the data,
/// at most `max_keys` of them.
fn check_keys(
    base: &Params,
    data: &Measurements,
    keys: &[String],
    max_keys: usize,
) -> Result<(), InverseError> {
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
    if keys.len() > max_keys {
        return Err(CalibrationError::TooManyKeys {
            keys: keys.len(),
            rows: data.rows.len(),
        }
        .into());
    }
    Ok(())
}

/// Everything [`calibrate`] checks before it simulates: the keys (known, not duplicated, not
/// set by the data, fewer than the rows), their box, and every row's settings. The errors are
/// the user's (exit 2); `recovol calibrate --compare` runs this on every candidate first.
pub fn check_request(
    base: &Params,
    data: &Measurements,
    keys: &[String],
) -> Result<(), InverseError> {
    check_keys(base, data, keys, data.rows.len().saturating_sub(1))?;
    let bounds = bounds_of(base, keys, data)?;
    Problem::new(base, data, keys, &bounds, SimOptions::default())?.check_row_settings()
}

/// The solver run from every start, before any statistics: what [`calibrate`] and
/// [`fit_point`] share.
struct Solved<'a> {
    problem: Problem<'a>,
    bounds: Vec<Bounds>,
    starts: Vec<Vec<f64>>,
    solutions: Vec<Result<lsq::Solution, LsqError>>,
    best_index: usize,
    /// The lowest-cost solution (ties to the lower start index).
    best: lsq::Solution,
}

/// Solve the least-squares problem of `keys` on `data` from every start (module doc, "Solver").
fn solve<'a>(
    base: &Params,
    data: &'a Measurements,
    keys: &[String],
    opts: &CalibrationOptions,
) -> Result<Solved<'a>, InverseError> {
    if opts.starts == 0 {
        return Err(CalibrationError::BadOption("at least one starting point".into()).into());
    }
    let bounds = bounds_of(base, keys, data)?;
    let problem = Problem::new(base, data, keys, &bounds, opts.sim)?;
    let starts = problem.starting_points(opts)?;
    problem.check_row_settings()?;
    let solutions = problem.solve(&starts, opts)?;
    let (best_index, best) = best_solution(&solutions)?;
    let best = best.clone();
    Ok(Solved {
        problem,
        bounds,
        starts,
        solutions,
        best_index,
        best,
    })
}

/// A fit without its statistics (a cross-validation fold, a profile point): the best point
/// the starts reach, its RMS and what it cost.
#[derive(Clone, Debug, PartialEq)]
pub struct FitPoint {
    /// Fitted key -> value (machine coordinates), in `keys` order.
    pub fitted: KeyMap<f64>,
    /// RMS of the residuals of the rows fitted, m.
    pub rms_m: f64,
    /// Stroke simulations run.
    pub simulations: usize,
    /// Whether the best start converged (not stopped by the iteration limit).
    pub converged: bool,
}

/// [`calibrate`]'s fit without the statistics, so that it also takes as many keys as rows (an
/// exact fit: no degrees of freedom are left for the adequacy test or the standard errors,
/// which is why [`calibrate`] refuses it). The same starts, solver and final check, so for
/// fewer keys than rows its values are [`calibrate`]'s, bit for bit.
pub fn fit_point(
    base: &Params,
    data: &Measurements,
    keys: &[String],
    opts: &CalibrationOptions,
) -> Result<FitPoint, InverseError> {
    check_keys(base, data, keys, data.rows.len())?;
    let s = solve(base, data, keys, opts)?;
    let best = &s.best;
    let rows = s.problem.final_rows(&best.x)?;
    let ss: f64 = rows.iter().map(|r| r.residual_m * r.residual_m).sum();
    Ok(FitPoint {
        fitted: KeyMap(s.problem.values(&best.x)),
        rms_m: (ss / rows.len() as f64).sqrt(),
        simulations: s.problem.simulations.load(Ordering::Relaxed),
        converged: best.termination.converged(),
    })
}

/// The stop coordinate of `row` predicted by `fitted` (the row's settings set, one stroke):
/// Ok(x) when it stops, Err(what happens instead) when it does not.
pub fn predict_row(
    fitted: &Params,
    row: &Row,
    sim: &SimOptions,
) -> Result<Result<f64, String>, InverseError> {
    Ok(match evaluate_row(fitted, row, sim)? {
        RowEval::Stopped { x_m, .. } => Ok(x_m),
        RowEval::NotStopped { what, .. } => Err(what),
    })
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
    check_keys(base, data, keys, data.rows.len().saturating_sub(1))?;
    let solved = solve(base, data, keys, opts)?;
    let Solved {
        problem,
        bounds,
        starts,
        solutions,
        best_index,
        best,
    } = &solved;
    let (bounds, best_index) = (bounds.as_slice(), *best_index);
    let start_results = problem.start_results(starts, solutions);
    let rows = problem.final_rows(&best.x)?;
    let m = rows.len();
    let residuals_m: Vec<f64> = rows.iter().map(|r| r.residual_m).collect();
    let rms_m = (residuals_m.iter().map(|r| r * r).sum::<f64>() / m as f64).sqrt();
    let stats = problem.statistics(best, bounds)?;
    let replicates: Vec<&[f64]> = data
        .rows
        .iter()
        .map(|r| r.replicates_m.as_slice())
        .collect();
    let model: Vec<f64> = rows.iter().map(|r| r.x_model_m).collect();
    let adequacy = adequacy_test(&replicates, &model, keys.len(), opts.alpha)?;
    let at_bound: Vec<String> = keys
        .iter()
        .zip(&best.at_bound)
        .filter(|(_, b)| **b)
        .map(|(k, _)| k.clone())
        .collect();
    let levels = problem.levels(solutions, best, bounds);
    let warnings = Warnings {
        keys,
        stats: &stats,
        at_bound: &at_bound,
        best,
        opts,
        starts: &start_results,
        levels: &levels,
    }
    .collect();
    Ok(Calibration {
        fitted: KeyMap(stats.values.clone()),
        std_error: stats.std_error,
        correlation: stats.correlation,
        covariance: stats.covariance,
        dof: stats.cov.dof,
        residuals_m,
        rms_m,
        adequacy,
        simulations: problem.simulations.load(Ordering::Relaxed),
        rows,
        bounds: KeyMap(
            keys.iter()
                .zip(bounds)
                .map(|(k, b)| (k.clone(), [b.lo, b.hi]))
                .collect(),
        ),
        at_bound,
        condition_number: stats.cov.condition_number,
        near_singular: stats.cov.near_singular,
        reference_rms_m: reference_rms(data, &problem.means),
        starts: start_results,
        best_start: best_index,
        local_minima: levels.minima.len(),
        warnings,
    })
}

/// `params` with a measurement row's settings set (validated), or the row's error.
fn with_row_settings(params: &Params, row: &Row) -> Result<Params, InverseError> {
    let mut p = params.clone();
    for (k, v) in &row.settings {
        p.set_si(k, *v)
            .map_err(|e| CalibrationError::BadRowSetting {
                line: row.line,
                key: k.clone(),
                error: e.to_string(),
            })?;
    }
    Ok(p)
}

/// One measured row against the config as it is (for a report's re-check of a calibration).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct RecheckRow {
    pub settings: Vec<(String, f64)>,
    pub replicates_m: Vec<f64>,
    pub mean_m: f64,
    /// The model's stop; None when the row does not stop (or its settings are refused).
    pub model_m: Option<f64>,
}

/// A calibrated config re-checked on its data: every row simulated as the config is, the
/// RMS and the paper's adequacy test with `fitted_keys` as D.
#[derive(Clone, Debug, PartialEq)]
pub struct Recheck {
    pub rows: Vec<RecheckRow>,
    pub rms_m: Option<f64>,
    pub adequacy: Option<AdequacyReport>,
    /// Why the RMS or the test could not be computed.
    pub error: Option<String>,
}

/// Re-check `params` on `data` (rows in parallel, results in file order).
pub fn recheck(params: &Params, data: &Measurements, fitted_keys: usize, alpha: f64) -> Recheck {
    let rows: Vec<RecheckRow> = data
        .rows
        .par_iter()
        .map(|row| {
            let model_m = with_row_settings(params, row)
                .ok()
                .and_then(|p| simulate(&p, &SimOptions::default()).ok())
                .and_then(|s| s.result.x_stop_m);
            RecheckRow {
                settings: row.settings.clone(),
                replicates_m: row.replicates_m.clone(),
                mean_m: row.mean_m(),
                model_m,
            }
        })
        .collect();
    let mut out = Recheck {
        rows,
        rms_m: None,
        adequacy: None,
        error: None,
    };
    let Some(model) = out
        .rows
        .iter()
        .map(|r| r.model_m)
        .collect::<Option<Vec<f64>>>()
    else {
        out.error = Some(
            "a measured row does not stop in the model with the config as it is: no adequacy \
             test"
                .into(),
        );
        return out;
    };
    let ss: f64 = out
        .rows
        .iter()
        .zip(&model)
        .map(|(r, x)| (x - r.mean_m).powi(2))
        .sum();
    out.rms_m = Some((ss / model.len() as f64).sqrt());
    let reps: Vec<&[f64]> = data
        .rows
        .iter()
        .map(|r| r.replicates_m.as_slice())
        .collect();
    match adequacy_test(&reps, &model, fitted_keys, alpha) {
        Ok(a) => out.adequacy = Some(a),
        Err(e) => out.error = Some(format!("adequacy test: {e}")),
    }
    out
}

/// RMS of a residual vector over `m` rows from the solver's cost (half the sum of squares).
fn rms_of_cost(cost: f64, m: usize) -> f64 {
    (2.0 * cost / m as f64).sqrt()
}

/// Whether every row stops at a solution (no penalty in its residuals).
fn all_stop(sol: &lsq::Solution) -> bool {
    sol.residuals.iter().all(|r| r.abs() < 0.5 * PENALTY_M)
}

/// The lowest-cost solution (ties to the lower start index), or the first start's error.
fn best_solution(
    solutions: &[Result<lsq::Solution, LsqError>],
) -> Result<(usize, &lsq::Solution), InverseError> {
    let best = solutions
        .iter()
        .enumerate()
        .filter_map(|(i, s)| s.as_ref().ok().map(|s| (i, s)))
        .min_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0)));
    match best {
        Some(b) => Ok(b),
        None => {
            let first = solutions
                .iter()
                .find_map(|s| s.as_ref().err())
                .map(|e| e.to_string())
                .unwrap_or_default();
            Err(CalibrationError::NoStartSucceeded { first }.into())
        }
    }
}

/// RMS against the means of every carried-along column with a value in every row.
fn reference_rms(data: &Measurements, means: &[f64]) -> KeyMap<f64> {
    let m = data.rows.len();
    KeyMap(
        data.extra_columns
            .iter()
            .enumerate()
            .filter_map(|(c, name)| {
                let vals: Vec<f64> = data.rows.iter().map(|r| r.extra[c]).collect();
                vals.iter().all(|v| v.is_finite()).then(|| {
                    let ss: f64 = vals
                        .iter()
                        .zip(means)
                        .map(|(v, mean)| (v - mean) * (v - mean))
                        .sum();
                    (name.clone(), (ss / m as f64).sqrt())
                })
            })
            .collect(),
    )
}

/// The linearised statistics at the best point, in key coordinates.
struct Statistics {
    /// Fitted key -> value (machine coordinates).
    values: Vec<(String, f64)>,
    cov: lsq::Covariance,
    std_error: KeyMap<Option<f64>>,
    correlation: KeyMap<KeyMap<f64>>,
    /// The covariance in key coordinates, SI (None when N <= D).
    covariance: Option<KeyMap<KeyMap<f64>>>,
}

/// The RMS levels the starts reached.
struct Levels {
    /// Distinct local minima among the starts whose rows all stop, best first, m.
    minima: Vec<f64>,
    /// Starts at the best level.
    at_best: usize,
    /// Keys that differ visibly between the starts at the best level: `key from a to b`.
    valley: Vec<String>,
}

impl<'a> Problem<'a> {
    /// The problem of fitting `keys` within `bounds` (machine coordinates).
    fn new(
        base: &Params,
        data: &'a Measurements,
        keys: &[String],
        bounds: &[Bounds],
        sim: SimOptions,
    ) -> Result<Self, InverseError> {
        let offset_index = keys.iter().position(|k| k == "machine.coordinate_offset");
        let mut params = Vec::with_capacity(keys.len());
        for (k, b) in keys.iter().zip(bounds) {
            let dim = key_dim(k).unwrap_or(Dim::Dimensionless);
            if b.lo.is_nan() || b.hi.is_nan() || b.lo > b.hi {
                return Err(CalibrationError::EmptyBounds {
                    key: k.clone(),
                    lo: readable(b.lo, dim),
                    hi: readable(b.hi, dim),
                }
                .into());
            }
            let relative_to = (k == "recovery.switch_at")
                .then_some(offset_index)
                .flatten();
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
        Ok(Problem {
            base: plant,
            data,
            params,
            means: data.rows.iter().map(Row::mean_m).collect(),
            sim,
            simulations: AtomicUsize::new(0),
        })
    }

    fn lower(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.lo).collect()
    }

    fn upper(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.hi).collect()
    }

    /// Starting points: the config's values (clamped into the box), then the best points of
    /// a Halton sample of the box, screened in parallel: from a point where some row does not
    /// stop, the first steps mostly leap to any stopping point at all, often a poor one.
    fn starting_points(&self, opts: &CalibrationOptions) -> Result<Vec<Vec<f64>>, InverseError> {
        let (lower, upper) = (self.lower(), self.upper());
        let config_values: Vec<f64> = self
            .params
            .iter()
            .map(|fp| self.base.get_si(&fp.key))
            .collect::<Result<_, _>>()?;
        let first: Vec<f64> = self
            .internal(&config_values)
            .iter()
            .enumerate()
            .map(|(i, v)| v.clamp(lower[i], upper[i]))
            .collect();
        let mut starts = vec![first];
        if opts.starts > 1 {
            let n = self.params.len();
            let pool: Vec<Vec<f64>> = (1..=opts.screen.max(opts.starts - 1))
                .map(|s| {
                    (0..n)
                        .map(|i| {
                            lower[i] + halton(s, PRIMES[i % PRIMES.len()]) * (upper[i] - lower[i])
                        })
                        .collect()
                })
                .collect();
            let costs: Vec<f64> = pool
                .par_iter()
                .map(|u| {
                    self.residuals(u)
                        .map(|r| r.iter().map(|v| v * v).sum::<f64>())
                })
                .collect::<Result<_, _>>()?;
            let mut order: Vec<usize> = (0..pool.len()).collect();
            order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
            starts.extend(order.iter().take(opts.starts - 1).map(|&i| pool[i].clone()));
        }
        Ok(starts)
    }

    /// Every row's settings must be acceptable on their own (named errors before any work).
    fn check_row_settings(&self) -> Result<(), InverseError> {
        for row in &self.data.rows {
            with_row_settings(&self.base, row)?;
        }
        Ok(())
    }

    /// The trust-region solver from every start, in parallel, results in start order.
    fn solve(
        &self,
        starts: &[Vec<f64>],
        opts: &CalibrationOptions,
    ) -> Result<Vec<Result<lsq::Solution, LsqError>>, InverseError> {
        let ls = LeastSquares::new(
            |u: &[f64]| self.residuals(u).map_err(Box::new),
            self.lower(),
            self.upper(),
        )?;
        let (ftol, xtol, gtol) = opts.tolerances;
        let solver = TrustRegionSolver::new()
            .with_max_iterations(opts.max_iterations)?
            .with_tolerances(ftol, xtol, gtol)?
            .with_fd_step(opts.fd_step)?
            .with_fd_scheme(FdScheme::Forward);
        Ok(starts.par_iter().map(|x0| solver.solve(&ls, x0)).collect())
    }

    /// Where each start went, for the report.
    fn start_results(
        &self,
        starts: &[Vec<f64>],
        solutions: &[Result<lsq::Solution, LsqError>],
    ) -> Vec<StartResult> {
        let m = self.means.len();
        let key_values = |u: &[f64]| KeyMap(self.values(u));
        starts
            .iter()
            .zip(solutions)
            .map(|(x0, sol)| match sol {
                Ok(s) => StartResult {
                    start: key_values(x0),
                    end: Some(key_values(&s.x)),
                    rms_m: Some(rms_of_cost(s.cost, m)),
                    termination: Some(s.termination.reason().to_string()),
                    iterations: s.iterations,
                    all_stop: all_stop(s),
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
            .collect()
    }

    /// The final point, checked row by row: every row must stop there.
    fn final_rows(&self, u: &[f64]) -> Result<Vec<RowFit>, InverseError> {
        self.data
            .rows
            .iter()
            .zip(self.evaluate(u)?)
            .map(|(row, e)| match e {
                RowEval::Stopped { x_m, holds } => Ok(RowFit {
                    line: row.line,
                    settings: KeyMap(row.settings.clone()),
                    x_mean_m: row.mean_m(),
                    x_model_m: x_m,
                    residual_m: x_m - row.mean_m(),
                    holds,
                }),
                RowEval::NotStopped { what, advice, .. } => Err(CalibrationError::RowNotStopped {
                    line: row.line,
                    settings: describe_settings(row),
                    what,
                    advice,
                }
                .into()),
            })
            .collect()
    }

    /// Standard errors and correlations of the keys at the best point.
    ///
    /// The solver's Jacobian is in internal coordinates: J_v = J_u A⁻¹ with v = A u (A = I
    /// plus the offset column of a relative switch), i.e. ∂r/∂offset|switch fixed =
    /// ∂r/∂u_offset - ∂r/∂u_travel. Columns are scaled by each value's magnitude (its box width
    /// when it is 0), so that the conditioning and the near-singular verdict do not depend on
    /// the units (N against m).
    fn statistics(
        &self,
        best: &lsq::Solution,
        bounds: &[Bounds],
    ) -> Result<Statistics, InverseError> {
        let mut jac = best.jacobian.clone();
        for (i, fp) in self.params.iter().enumerate() {
            if let Some(j) = fp.relative_to {
                for row in jac.iter_mut() {
                    row[j] -= row[i];
                }
            }
        }
        let values = self.values(&best.x);
        let scale: Vec<f64> = values
            .iter()
            .zip(bounds)
            .map(|((_, v), b)| {
                if v.abs() > 0.0 {
                    v.abs()
                } else if b.hi > b.lo {
                    b.hi - b.lo
                } else {
                    1.0
                }
            })
            .collect();
        for row in jac.iter_mut() {
            for (j, c) in row.iter_mut().zip(&scale) {
                *j *= c;
            }
        }
        let cov = lsq::covariance(&jac, &best.residuals, self.params.len())?;
        let keys: Vec<&String> = self.params.iter().map(|fp| &fp.key).collect();
        let std_error = KeyMap(
            keys.iter()
                .enumerate()
                .map(|(i, k)| {
                    let se = cov.std_errors.as_ref().map(|s| s[i] * scale[i]);
                    ((*k).clone(), se)
                })
                .collect(),
        );
        let correlation = KeyMap(
            keys.iter()
                .enumerate()
                .map(|(a, ka)| {
                    let row = keys
                        .iter()
                        .enumerate()
                        .map(|(b, kb)| ((*kb).clone(), cov.correlation[a][b]))
                        .collect();
                    ((*ka).clone(), KeyMap(row))
                })
                .collect(),
        );
        // Unscaled to key units: C_ab = C'_ab s_a s_b.
        let covariance = cov.covariance.as_ref().map(|c| {
            KeyMap(
                keys.iter()
                    .enumerate()
                    .map(|(a, ka)| {
                        let row = keys
                            .iter()
                            .enumerate()
                            .map(|(b, kb)| {
                                // The upper triangle mirrored: exactly symmetric.
                                let (i, j) = (a.min(b), a.max(b));
                                ((*kb).clone(), c[i][j] * (scale[i] * scale[j]))
                            })
                            .collect();
                        ((*ka).clone(), KeyMap(row))
                    })
                    .collect(),
            )
        });
        Ok(Statistics {
            values,
            cov,
            std_error,
            correlation,
            covariance,
        })
    }

    /// The distinct RMS levels the converged starts reached (whose rows all stop: a start
    /// that ran out of iterations on a slope is no minimum), and the keys that
    /// differ between the starts at the best level: a valley the data do not pin down.
    fn levels(
        &self,
        solutions: &[Result<lsq::Solution, LsqError>],
        best: &lsq::Solution,
        bounds: &[Bounds],
    ) -> Levels {
        let m = self.means.len();
        let mut order: Vec<(usize, &lsq::Solution)> = solutions
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.as_ref().ok().map(|s| (i, s)))
            .filter(|(_, s)| all_stop(s) && s.termination.converged())
            .collect();
        order.sort_by(|a, b| a.1.cost.total_cmp(&b.1.cost).then(a.0.cmp(&b.0)));
        let mut minima: Vec<f64> = Vec::new();
        for (_, s) in &order {
            let rms = rms_of_cost(s.cost, m);
            if !minima.iter().any(|r| (r - rms).abs() <= 1e-4 * r + 1e-9) {
                minima.push(rms);
            }
        }
        let best_rms = rms_of_cost(best.cost, m);
        let level: Vec<&lsq::Solution> = order
            .iter()
            .map(|(_, s)| *s)
            .filter(|s| (rms_of_cost(s.cost, m) - best_rms).abs() <= 1e-4 * best_rms + 1e-9)
            .collect();
        let mut valley = Vec::new();
        if level.len() > 1 {
            for (i, fp) in self.params.iter().enumerate() {
                let vals: Vec<f64> = level.iter().map(|s| self.values(&s.x)[i].1).collect();
                let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = vals.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                if hi - lo > 1e-2 * (bounds[i].hi - bounds[i].lo) {
                    let k = &fp.key;
                    valley.push(format!("{k} from {} to {}", short(lo, k), short(hi, k)));
                }
            }
        }
        Levels {
            minima,
            at_best: level.len(),
            valley,
        }
    }
}

/// What the calibration warns about: non-identifiability, strong correlations, values on a
/// bound, the iteration limit, failed starts, several minima, a valley.
struct Warnings<'a> {
    keys: &'a [String],
    stats: &'a Statistics,
    at_bound: &'a [String],
    best: &'a lsq::Solution,
    opts: &'a CalibrationOptions,
    starts: &'a [StartResult],
    levels: &'a Levels,
}

impl Warnings<'_> {
    fn collect(&self) -> Vec<String> {
        let mut w = self.identifiability();
        for k in self.at_bound {
            w.push(format!(
                "{k} ended on a bound of its box: the best value may lie outside it (widen \
                 [calibration] \"{k}\" if that is physically possible); its standard error \
                 describes the unconstrained linearisation only"
            ));
        }
        if self.best.termination == Termination::MaxIterations {
            w.push(format!(
                "the best start stopped at the iteration limit ({}) before converging",
                self.opts.max_iterations
            ));
        }
        let unconverged: Vec<String> = self
            .starts
            .iter()
            .filter(|s| s.termination.as_deref() == Some(Termination::MaxIterations.reason()))
            .filter_map(|s| s.rms_m.map(|r| format!("{:.3} mm", r * 1e3)))
            .collect();
        if self.best.termination.converged() && !unconverged.is_empty() {
            w.push(format!(
                "{} of {} starts stopped at the iteration limit ({}) before converging (RMS {}); \
                 they are not counted as minima",
                unconverged.len(),
                self.starts.len(),
                self.opts.max_iterations,
                unconverged.join(", ")
            ));
        }
        let failed = self.starts.iter().filter(|s| s.error.is_some()).count();
        if failed > 0 {
            w.push(format!(
                "{failed} of {} starting points failed",
                self.starts.len()
            ));
        }
        let minima = &self.levels.minima;
        if minima.len() > 1 {
            w.push(format!(
                "the starts reached {} distinct local minima (RMS {}); the best is reported",
                minima.len(),
                minima
                    .iter()
                    .map(|r| format!("{:.3} mm", r * 1e3))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        if !self.levels.valley.is_empty() {
            w.push(format!(
                "{} starts reach the best RMS with {}: the data do not pin these values down",
                self.levels.at_best,
                self.levels.valley.join(", ")
            ));
        }
        w
    }

    /// A near-singular JᵀJ, correlations beyond 0.99 and standard errors above half a value.
    fn identifiability(&self) -> Vec<String> {
        let (keys, cov) = (self.keys, &self.stats.cov);
        let mut w = Vec::new();
        if cov.near_singular {
            let weak: Vec<&str> = keys
                .iter()
                .zip(&cov.identifiable)
                .filter(|(_, ok)| !**ok)
                .map(|(k, _)| k.as_str())
                .collect();
            w.push(format!(
                "JᵀJ is near-singular (condition number {:.2e}): the data do not determine {} \
                 separately; their standard errors are not to be trusted. Fit fewer keys, fix \
                 one at a known value, or add rows that move them differently",
                cov.condition_number,
                if weak.is_empty() {
                    "every fitted key".to_string()
                } else {
                    weak.join(", ")
                }
            ));
        }
        for a in 0..keys.len() {
            for b in a + 1..keys.len() {
                let r = cov.correlation[a][b];
                if r.abs() > 0.99 {
                    w.push(format!(
                        "{} and {} are correlated at {r:+.4}: the data mostly fix a combination \
                         of the two",
                        keys[a], keys[b]
                    ));
                }
            }
        }
        for (k, v) in &self.stats.values {
            if let Some(Some(se)) = self.stats.std_error.get(k) {
                if *se > 0.5 * v.abs() {
                    w.push(format!(
                        "{k} is poorly determined: {} +- {}",
                        short(*v, k),
                        short(*se, k)
                    ));
                }
            }
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recovol_model::params::Calibration as CalibrationBounds;
    use recovol_model::testing::reference_params;

    const VOLUMES: [f64; 2] = [42e-6, 84e-6];
    const PRECHARGES: [f64; 3] = [700e3, 400e3, 100e3];

    /// Deterministic pseudo-random numbers in [-1, 1] (an LCG).
    fn noise(k: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..k)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    /// Table 2's design (2 volumes x 3 precharges) simulated on `truth`; the replicates are
    /// the stop + `mean_noise[j]` and +-1e-4 m around it (so every row has scatter and the
    /// mean is exactly the noisy stop).
    fn synthetic(truth: &Params, mean_noise: &[f64]) -> Measurements {
        let mut rows = Vec::new();
        for &v in &VOLUMES {
            for &p in &PRECHARGES {
                let mut q = truth.clone();
                q.set_si("recovery.volume", v).unwrap();
                q.set_si("recovery.precharge", p).unwrap();
                let r = simulate(&q, &SimOptions::default()).unwrap().result;
                let x = r.x_stop_m.expect("the truth stops") + mean_noise[rows.len()];
                rows.push(Row {
                    line: rows.len() + 2,
                    settings: vec![
                        ("recovery.volume".to_string(), v),
                        ("recovery.precharge".to_string(), p),
                    ],
                    replicates_m: vec![x + 1e-4, x, x - 1e-4],
                    extra: vec![],
                });
            }
        }
        Measurements {
            settings_keys: vec!["recovery.volume".into(), "recovery.precharge".into()],
            extra_columns: vec![],
            rows,
        }
    }

    /// The reference machine with 150 N s/m of viscous friction: the base of every fit.
    fn base() -> Params {
        let mut p = reference_params();
        p.machine.viscous_friction_n_s_m = 150.0;
        p
    }

    /// The machine that made the synthetic data: the base with 110 N of dry friction
    /// (base: 60 N) and the switch at 120 mm (base: 35 mm).
    fn truth() -> Params {
        let mut p = base();
        p.machine.dry_friction_n = 110.0;
        p.recovery.switch_at_m = 0.12;
        p
    }

    fn keys(k: &[&str]) -> Vec<String> {
        k.iter().map(|s| s.to_string()).collect()
    }

    fn one_start() -> CalibrationOptions {
        CalibrationOptions {
            starts: 1,
            ..Default::default()
        }
    }

    #[test]
    fn recovers_noiseless_parameters_from_far_away() {
        let t = truth();
        let data = synthetic(&t, &[0.0; 6]);
        // The start: the base's 60 N and 35 mm, far from 110 N and 120 mm.
        let base = base();
        let k = keys(&["machine.dry_friction", "recovery.switch_at"]);
        let c = calibrate(&base, &data, &k, &one_start()).unwrap();
        let dry = c.fitted.get("machine.dry_friction").unwrap();
        let sw = c.fitted.get("recovery.switch_at").unwrap();
        println!(
            "noiseless: {dry} N, {sw} m, RMS {} m, {} sims",
            c.rms_m, c.simulations
        );
        assert!((dry - 110.0).abs() < 1e-3, "{dry}");
        assert!((sw - 0.12).abs() < 1e-6, "{sw}");
        assert!(c.rms_m < 1e-8, "{}", c.rms_m);
        assert_eq!(c.residuals_m.len(), 6);
        assert_eq!(c.adequacy.df_adequacy, 4);
        assert!(c.adequacy.homogeneous && c.adequacy.adequate);
        assert!(c.starts[0].all_stop);
    }

    #[test]
    fn recovers_three_keys_including_the_relative_switch() {
        // Offset and switch fitted together: the switch is fitted as travel internally.
        let mut t = truth();
        t.machine.coordinate_offset_m = 0.2;
        t.cycle.return_switch_at_m = 0.2;
        t.recovery.switch_at_m = 0.2 + 0.12;
        let data = synthetic(&t, &[0.0; 6]);
        let mut base = base();
        base.machine.coordinate_offset_m = 0.15;
        base.cycle.return_switch_at_m = 0.15;
        base.recovery.switch_at_m = 0.15 + 0.06;
        base.machine.dry_friction_n = 80.0;
        let k = keys(&[
            "machine.dry_friction",
            "recovery.switch_at",
            "machine.coordinate_offset",
        ]);
        let opts = CalibrationOptions {
            starts: 3,
            ..Default::default()
        };
        let c = calibrate(&base, &data, &k, &opts).unwrap();
        println!("{:?} RMS {} ({} sims)", c.fitted, c.rms_m, c.simulations);
        let get = |key: &str| *c.fitted.get(key).unwrap();
        assert!((get("machine.dry_friction") - 110.0).abs() < 0.01);
        assert!((get("machine.coordinate_offset") - 0.2).abs() < 1e-5);
        assert!((get("recovery.switch_at") - 0.32).abs() < 1e-5);
        assert!(c.rms_m < 1e-7);
        // Bounds are reported in machine coordinates.
        let b = c.bounds.get("recovery.switch_at").unwrap();
        assert!(b[0] >= 0.15 - 1e-12 && b[1] > b[0]);
    }

    #[test]
    fn noisier_data_give_wider_errors() {
        let t = truth();
        let base = base();
        let k = keys(&["machine.dry_friction", "recovery.switch_at"]);
        let pattern = noise(6, 0x2545_F491_4F6C_DD1D);
        let mut errors = Vec::new();
        for sigma in [1e-3, 4e-3] {
            let offsets: Vec<f64> = pattern.iter().map(|e| sigma * e).collect();
            let data = synthetic(&t, &offsets);
            let c = calibrate(&base, &data, &k, &one_start()).unwrap();
            let se: Vec<f64> = k
                .iter()
                .map(|key| c.std_error.get(key).unwrap().unwrap())
                .collect();
            println!(
                "sigma {sigma}: {:?} +- {se:?}, RMS {} m",
                c.fitted.0, c.rms_m
            );
            // Within 4 standard errors of the truth.
            for (i, (key, truth_value)) in [(k[0].as_str(), 110.0), (k[1].as_str(), 0.12)]
                .iter()
                .enumerate()
            {
                let v = c.fitted.get(key).unwrap();
                assert!(
                    (v - truth_value).abs() <= 4.0 * se[i],
                    "{key}: {v} vs {truth_value} +- {}",
                    se[i]
                );
            }
            assert!(c.rms_m > 0.2 * sigma && c.rms_m < 2.0 * sigma);
            errors.push(se);
        }
        for i in 0..2 {
            assert!(
                errors[1][i] > 2.0 * errors[0][i],
                "noisier data must widen the errors: {errors:?}"
            );
        }
    }

    #[test]
    fn the_covariance_is_recorded_for_the_config() {
        let t = truth();
        let offsets: Vec<f64> = noise(6, 11).iter().map(|e| 1e-3 * e).collect();
        let data = synthetic(&t, &offsets);
        let k = keys(&["machine.dry_friction", "recovery.switch_at"]);
        let c = calibrate(&base(), &data, &k, &one_start()).unwrap();
        let fit = c.fit_record("synthetic.csv", &"0".repeat(64)).unwrap();
        println!("{fit:?}");
        assert_eq!((fit.keys.clone(), fit.dof), (k.clone(), 4));
        for (i, key) in k.iter().enumerate() {
            let se = c.std_error.get(key).unwrap().unwrap();
            assert!((fit.std_error(i) - se).abs() <= 1e-12 * se, "{key}");
            assert_eq!(fit.values[i], *c.fitted.get(key).unwrap());
        }
        assert_eq!(fit.covariance[0][1], fit.covariance[1][0]);
        let r = c.correlation.get(&k[0]).unwrap().get(&k[1]).unwrap();
        let r_fit = fit.covariance[0][1] / (fit.std_error(0) * fit.std_error(1));
        assert!((r - r_fit).abs() < 1e-12, "{r} vs {r_fit}");
        // The config takes it: the record passes the config's own checks.
        let mut p = apply_fitted(&base(), &c.fitted).unwrap();
        p.calibration = Some(CalibrationBounds {
            bounds: vec![],
            fit: Some(fit.clone()),
        });
        let text = recovol_model::config::to_toml_string(&p);
        let back = recovol_model::config::parse_str(&text, &[]).unwrap();
        assert_eq!(back.calibration.unwrap().fit, Some(fit));
    }

    #[test]
    fn deterministic_whatever_the_thread_count() {
        let t = truth();
        let data = synthetic(
            &t,
            &noise(6, 7).iter().map(|e| 2e-3 * e).collect::<Vec<_>>(),
        );
        let base = base();
        let k = keys(&["machine.dry_friction", "recovery.switch_at"]);
        let opts = CalibrationOptions {
            starts: 3,
            screen: 6,
            ..Default::default()
        };
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| calibrate(&base, &data, &k, &opts).unwrap())
        };
        let one = run(1);
        let three = run(3);
        assert_eq!(one, three);
        assert_eq!(one.starts.len(), 3);
    }

    #[test]
    fn a_row_that_cannot_stop_is_named() {
        // A short stroke and friction held near zero: the table hits the end in every row.
        let t = truth();
        let data = synthetic(&t, &[0.0; 6]);
        let mut base = base();
        base.cylinder.stroke_m = 0.3;
        base.recovery.switch_at_m = 0.29;
        base.machine.dry_friction_n = 0.5;
        base.calibration = Some(CalibrationBounds {
            bounds: vec![(
                "machine.dry_friction".to_string(),
                Bounds { lo: 0.0, hi: 1.0 },
            )],
            fit: None,
        });
        let k = keys(&["machine.dry_friction"]);
        let e = calibrate(&base, &data, &k, &one_start()).unwrap_err();
        let msg = e.to_string();
        println!("{msg}");
        assert!(matches!(
            e,
            InverseError::Calibration(CalibrationError::RowNotStopped { line: 2, .. })
        ));
        assert!(
            msg.contains("line 2") && msg.contains("end of the stroke"),
            "{msg}"
        );
        assert!(msg.contains("recovery.volume"), "{msg}");
        assert!(e.is_input_error());
    }

    #[test]
    fn bad_requests_read_as_advice() {
        let data = synthetic(&truth(), &[0.0; 6]);
        let base = base();
        let fails = |k: &[&str], frag: &str| {
            let e = calibrate(&base, &data, &keys(k), &one_start()).unwrap_err();
            let msg = e.to_string();
            assert!(msg.contains(frag), "`{frag}` not in: {msg}");
            assert!(e.is_input_error(), "{msg}");
        };
        fails(&[], "--fit");
        fails(&["recovery.precharge"], "set by the data");
        fails(&["machine.dry_friction", "machine.dry_friction"], "twice");
        fails(&["machine.dry_frictio"], "machine.dry_frictio");
        fails(
            &[
                "machine.dry_friction",
                "machine.viscous_friction",
                "recovery.switch_at",
                "cylinder.stroke",
                "machine.mass",
                "machine.coordinate_offset",
            ],
            "fewer fitted keys than rows",
        );
        fails(&["machine.load_force", "design.target_x"], "design");
    }

    #[test]
    fn default_bounds_are_physical() {
        let data = synthetic(&truth(), &[0.0; 6]);
        let p = reference_params();
        let all = keys(&[
            "machine.dry_friction",
            "recovery.switch_at",
            "cylinder.stroke",
        ]);
        let b = |k: &str| default_bounds(&p, k, &all, &data).unwrap();
        let drive = (630e3 - 101_325.0) * p.cylinder.piston_area_m2();
        assert_eq!(b("machine.dry_friction").lo, 0.0);
        assert!((b("machine.dry_friction").hi - 0.5 * drive).abs() < 1e-9);
        assert_eq!(b("machine.viscous_friction").lo, 0.0);
        let max_stop = data.rows.iter().map(Row::mean_m).fold(0.0, f64::max);
        let min_stop = data.rows.iter().map(Row::mean_m).fold(1.0, f64::min);
        // The stroke must hold every measured stop; the switch comes before the first stop
        // and within the shortest stroke.
        assert!((b("cylinder.stroke").lo - max_stop).abs() < 1e-12);
        let sw = b("recovery.switch_at");
        assert_eq!(sw.lo, 0.0);
        assert!(sw.hi <= min_stop && sw.hi <= b("cylinder.stroke").lo);
        let mass = b("machine.mass");
        assert_eq!((mass.lo, mass.hi), (34.0 / 4.0, 136.0));
        let mu = b("lines.exhaust.flow_coefficient");
        assert_eq!(mu.hi, 1.0);
    }
}
