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
pub mod keys;
pub mod measurements;
mod problem;

use std::sync::atomic::Ordering;

use keys::*;
pub use keys::{
    apply_fitted, apply_values, check_request, default_bounds, describe_settings, plant_of, KeyMap,
};
pub use problem::row_residuals;
use problem::*;
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::params::{Bounds, Fit, Params};
use recovol_model::{simulate, SimOptions};

use crate::calibration::adequacy::{adequacy_test, AdequacyReport, DEFAULT_ALPHA};
use crate::calibration::measurements::{Measurements, Row};
use crate::error::LsqError;
use crate::error::{CalibrationError, InverseError};
use crate::numerics::lsq;

/// The jump added to the residual of a row that does not stop, m: far above any fitted
/// residual (the stops are a few hundred mm), so the solver always prefers a stopping point.
pub const PENALTY_M: f64 = 1.0;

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

#[cfg(test)]
mod tests {
    use super::*;
    use recovol_model::params::Calibration as CalibrationBounds;
    use recovol_model::testing::reference_params;

    use crate::testing::{self, fit_base as base, truth};
    use crate::testing::{TABLE2_PRECHARGES as PRECHARGES, TABLE2_VOLUMES as VOLUMES};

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
        testing::synthetic(truth, &VOLUMES, &PRECHARGES, |j, x| {
            let x = x + mean_noise[j];
            vec![x + 1e-4, x, x - 1e-4]
        })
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
