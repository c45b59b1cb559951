//! The least-squares problem of a calibration: the fitted keys' internal coordinates, each
//! row's residual (penalised where a row does not stop), the starting points, the solves, and
//! the statistics and warnings of the best one.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use recovol_model::config::key_dim;
use recovol_model::params::{Bounds, Params};
use recovol_model::units::{readable, Dim};
use recovol_model::{simulate, ModelError, Outcome, SimOptions};

use crate::calibration::measurements::{Measurements, Row};
use crate::error::LsqError;
use crate::error::{CalibrationError, InverseError};
use crate::numerics::lsq::{self, FdScheme, LeastSquares, Termination, TrustRegionSolver};

use super::keys::*;
use super::*;

/// How one fitted key maps onto the solver's parameter vector.
#[derive(Clone, Debug)]
pub(super) struct FitParam {
    pub(super) key: String,
    /// Internal bounds (travel from the piston start for a relative switch).
    pub(super) lo: f64,
    pub(super) hi: f64,
    /// For `recovery.switch_at` fitted with `machine.coordinate_offset`: the index of the
    /// offset; the key's value is then `u[self] + u[offset]`.
    pub(super) relative_to: Option<usize>,
}

/// What the model gives for one row at one point.
#[derive(Clone, Debug)]
pub(super) enum RowEval {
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
    pub(super) fn residual(&self, mean: f64) -> f64 {
        match self {
            RowEval::Stopped { x_m, .. } => x_m - mean,
            RowEval::NotStopped { residual_m, .. } => *residual_m,
        }
    }
}

pub(super) struct Problem<'a> {
    pub(super) base: Params,
    pub(super) data: &'a Measurements,
    pub(super) params: Vec<FitParam>,
    pub(super) means: Vec<f64>,
    pub(super) sim: SimOptions,
    pub(super) simulations: AtomicUsize,
}

impl Problem<'_> {
    /// Key values (machine coordinates) of an internal point.
    pub(super) fn values(&self, u: &[f64]) -> Vec<(String, f64)> {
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
    pub(super) fn internal(&self, values: &[f64]) -> Vec<f64> {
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
    pub(super) fn evaluate(&self, u: &[f64]) -> Result<Vec<RowEval>, InverseError> {
        let fitted = apply_values(&self.base, &self.values(u))?;
        self.data
            .rows
            .par_iter()
            .map(|row| self.evaluate_row(&fitted, row))
            .collect()
    }

    pub(super) fn evaluate_row(&self, fitted: &Params, row: &Row) -> Result<RowEval, InverseError> {
        self.simulations.fetch_add(1, Ordering::Relaxed);
        evaluate_row(fitted, row, &self.sim)
    }

    /// The residuals at an internal point. A point whose fitted values the config refuses
    /// (possible only with `[calibration]` bounds that let the coordinate keys cross) gets a
    /// flat penalty: the solver rejects steps there.
    pub(super) fn residuals(&self, u: &[f64]) -> Result<Vec<f64>, InverseError> {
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
pub(super) fn evaluate_row(
    fitted: &Params,
    row: &Row,
    sim: &SimOptions,
) -> Result<RowEval, InverseError> {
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
pub(super) fn halton(mut i: usize, b: usize) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= b as f64;
        r += f * (i % b) as f64;
        i /= b;
    }
    r
}

pub(super) const PRIMES: [usize; 12] = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37];

/// The linearised statistics at the best point, in key coordinates.
pub(super) struct Statistics {
    /// Fitted key -> value (machine coordinates).
    pub(super) values: Vec<(String, f64)>,
    pub(super) cov: lsq::Covariance,
    pub(super) std_error: KeyMap<Option<f64>>,
    pub(super) correlation: KeyMap<KeyMap<f64>>,
    /// The covariance in key coordinates, SI (None when N <= D).
    pub(super) covariance: Option<KeyMap<KeyMap<f64>>>,
}

/// The RMS levels the starts reached.
pub(super) struct Levels {
    /// Distinct local minima among the starts whose rows all stop, best first, m.
    pub(super) minima: Vec<f64>,
    /// Starts at the best level.
    pub(super) at_best: usize,
    /// Keys that differ visibly between the starts at the best level: `key from a to b`.
    pub(super) valley: Vec<String>,
}

impl<'a> Problem<'a> {
    /// The problem of fitting `keys` within `bounds` (machine coordinates).
    pub(super) fn new(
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

    pub(super) fn lower(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.lo).collect()
    }

    pub(super) fn upper(&self) -> Vec<f64> {
        self.params.iter().map(|p| p.hi).collect()
    }

    /// Starting points: the config's values (clamped into the box), then the best points of
    /// a Halton sample of the box, screened in parallel: from a point where some row does not
    /// stop, the first steps mostly leap to any stopping point at all, often a poor one.
    pub(super) fn starting_points(
        &self,
        opts: &CalibrationOptions,
    ) -> Result<Vec<Vec<f64>>, InverseError> {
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
    pub(super) fn check_row_settings(&self) -> Result<(), InverseError> {
        for row in &self.data.rows {
            with_row_settings(&self.base, row)?;
        }
        Ok(())
    }

    /// The trust-region solver from every start, in parallel, results in start order.
    pub(super) fn solve(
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
    pub(super) fn start_results(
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
    pub(super) fn final_rows(&self, u: &[f64]) -> Result<Vec<RowFit>, InverseError> {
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
    pub(super) fn statistics(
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
    pub(super) fn levels(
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
pub(super) struct Warnings<'a> {
    pub(super) keys: &'a [String],
    pub(super) stats: &'a Statistics,
    pub(super) at_bound: &'a [String],
    pub(super) best: &'a lsq::Solution,
    pub(super) opts: &'a CalibrationOptions,
    pub(super) starts: &'a [StartResult],
    pub(super) levels: &'a Levels,
}

impl Warnings<'_> {
    pub(super) fn collect(&self) -> Vec<String> {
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
    pub(super) fn identifiability(&self) -> Vec<String> {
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
