//! The profile likelihood of x_stop: the 95 % interval of a prediction where the linearisation
//! is poor, from the calibration's own data (`--data`, the file `[calibration.fit]` names,
//! checked by its SHA-256).
//!
//! # The criterion
//!
//! The same as a fitted key's profile ([`crate::selection::profile`]): on the replicates' likelihood
//! (Gaussian, the pooled replicate variance s_y² taken as known) the profile deviance of a
//! value c of x_stop is n (SSR(c) - SSR_min) / s_y², SSR(c) the least sum of squared mean
//! residuals of the data over the keys whose prediction is c, and the interval is where it
//! stays below F(1, N (n - 1)) at the level: SSR(c) <= SSR_min + F s_y² / n. For a model linear
//! in the keys it is the linearised interval with s_y² for the fit's s² (D. J. Venzon and S. H.
//! Moolgavkar, "A method for computing profile-likelihood-based confidence intervals", Applied
//! Statistics 37 (1988) 87-94; for the predictions of dynamic models, C. Kreutz, A. Raue and
//! J. Timmer, "Likelihood based observability analysis and confidence intervals for
//! predictions of dynamic models", BMC Systems Biology 6 (2012) 120).
//!
//! # The constrained fit
//!
//! SSR(c) is the least squares of the data rows plus one more residual, W (x_stop(θ) - c), with
//! W = [`WEIGHT`]: the prediction enters as a datum of small error (Kreutz et al.'s validation
//! profile), solved by the calibration's own trust-region least squares, from the nearest point
//! inside, in the calibration's box. The point it reaches is kept as the pair (x_stop(θ*),
//! SSR(θ*)) of its own prediction and the data's SSR there, not as (c, ...): θ* predicts
//! x_stop(θ*) exactly, so SSR(θ*) bounds the profile at that value from above whatever W, and
//! W only decides how close to c the pair lands.
//!
//! Held keys (a design's own switch, `--set`) are the run's in the prediction and free in the
//! data: the rig's switch of the Table 2 rows stays a fitted unknown while the design switches
//! where it chooses. The rows are simulated on the machine the data were taken on (the config
//! as loaded), not on the run's design or payload.
//!
//! # The search
//!
//! As for a key: from x̂ outwards on each side, steps of the linearised half-width doubled
//! (at most [`EXPAND`]) until the SSR exceeds the limit, then [`BISECT`] bisections; the end
//! is where the SSR, straight across the narrowed bracket, reaches the limit. When x_stop stops following c while
//! the SSR is still inside (the keys' box holds it), the end is open: the data exclude nothing
//! on that side up to the box, and the end is the last prediction reached (flagged).

use std::sync::atomic::{AtomicUsize, Ordering};

use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::params::{Fit, Params};

use crate::calibration::keys::{apply_values, bounds_of, plant_of};
use crate::calibration::measurements::Measurements;
use crate::calibration::{row_residuals, CalibrationOptions, PENALTY_M};
use crate::error::InverseError;
use crate::numerics::lsq::{FdScheme, LeastSquares, TrustRegionSolver};
use crate::numerics::stats::f_upper_quantile;
use crate::uncertainty::stop::Stop;

/// The weight of the prediction's residual against the data's (module doc).
pub const WEIGHT: f64 = 10.0;
/// Doubling steps outwards on each side.
const EXPAND: usize = 8;
/// Bisections of the bracket.
const BISECT: usize = 6;
/// x_stop follows c by less than this fraction of the step: the box holds it (an open end).
const STUCK: f64 = 0.25;

/// One point of the profile: a prediction and the data's SSR at the keys that give it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct ProfilePoint {
    /// x_stop at the point's keys, m.
    pub x_stop_m: f64,
    /// The data's sum of squared mean residuals there, m².
    pub ssr_m2: f64,
}

/// x_stop's profile-likelihood interval (module doc).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct PredictionProfile {
    /// The interval [lo, hi], m.
    pub interval_m: [f64; 2],
    /// An end where the keys' box, not the data, stopped the profile (lower, upper): the end is
    /// the last prediction reached.
    pub open: [bool; 2],
    /// The data's SSR at the calibrated keys, m².
    pub ssr_min_m2: f64,
    /// How far the SSR may rise inside the interval, F s_y² / n, m².
    pub allowance_m2: f64,
    /// F(1, N (n - 1)) at the level.
    pub quantile: f64,
    /// The pooled replicate variance s_y², m².
    pub s2_reproducibility_m2: f64,
    /// Every point computed, by x_stop.
    pub points: Vec<ProfilePoint>,
    /// Row simulations and judgements of the run spent.
    pub evaluations: usize,
}

/// What the profile of x_stop needs (module doc).
pub struct Prediction<'a, F> {
    /// The plant the rows are simulated on (the run's, without its calibration).
    data_plant: Params,
    /// The plant the prediction is judged on.
    run_plant: Params,
    /// Every fitted key, in the fit's order, and which of them the prediction takes.
    keys: Vec<String>,
    predicted: Vec<bool>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    theta_hat: Vec<f64>,
    data: &'a Measurements,
    eval: &'a F,
    opts: CalibrationOptions,
    evaluations: AtomicUsize,
}

/// A point reached: its keys, its prediction, the data's SSR there.
#[derive(Clone, Debug)]
struct Reached {
    c: f64,
    theta: Vec<f64>,
    x: f64,
    ssr: f64,
}

impl<'a, F> Prediction<'a, F>
where
    F: Fn(&Params) -> Result<Stop, InverseError> + Sync,
{
    /// The profile of the run of `params`, calibrated by `fit` on `data` taken on `machine`
    /// (the config before the run's design or payload); `held` are the fitted keys the run sets
    /// itself; `eval` judges a parameter set as the run was judged.
    pub fn new(
        params: &Params,
        machine: &Params,
        fit: &Fit,
        held: &[String],
        data: &'a Measurements,
        eval: &'a F,
    ) -> Result<Self, InverseError> {
        let mut run_plant = params.clone();
        run_plant.calibration = None;
        let mut data_plant = plant_of(machine);
        if let Some(c) = data_plant.calibration.as_mut() {
            c.fit = None;
        }
        let bounds = bounds_of(&data_plant, &fit.keys, data)?;
        data_plant.calibration = None;
        let theta_hat: Vec<f64> = fit
            .values
            .iter()
            .zip(&bounds)
            .map(|(v, b)| v.clamp(b.lo, b.hi))
            .collect();
        Ok(Prediction {
            data_plant,
            run_plant,
            predicted: fit.keys.iter().map(|k| !held.contains(k)).collect(),
            keys: fit.keys.clone(),
            lower: bounds.iter().map(|b| b.lo).collect(),
            upper: bounds.iter().map(|b| b.hi).collect(),
            theta_hat,
            data,
            eval,
            opts: CalibrationOptions::default(),
            evaluations: AtomicUsize::new(0),
        })
    }

    /// The interval at `level` around the run's `x_hat`, searched in steps of the linearised
    /// half-width `half` (module doc).
    pub fn interval(
        &self,
        x_hat: f64,
        half: f64,
        level: f64,
    ) -> Result<PredictionProfile, InverseError> {
        let (s2, n, df) = replicate_variance(self.data)?;
        let quantile = f_upper_quantile(1.0 - level, 1.0, df as f64)?;
        let allowance = quantile * s2 / n as f64;
        let ssr_min = self.ssr(&self.theta_hat)?;
        let limit = ssr_min + allowance;
        let step = if half.is_finite() && half > 0.0 {
            half
        } else {
            1e-3
        };
        let start = Reached {
            c: x_hat,
            theta: self.theta_hat.clone(),
            x: x_hat,
            ssr: ssr_min,
        };
        let (lo, hi) = rayon::join(
            || self.side(-1.0, step, limit, &start),
            || self.side(1.0, step, limit, &start),
        );
        let (lo, hi) = (lo?, hi?);
        let mut points: Vec<ProfilePoint> = lo
            .points
            .iter()
            .chain(&hi.points)
            .map(|r| ProfilePoint {
                x_stop_m: r.x,
                ssr_m2: r.ssr,
            })
            .collect();
        points.sort_by(|a, b| a.x_stop_m.total_cmp(&b.x_stop_m));
        Ok(PredictionProfile {
            interval_m: [lo.end, hi.end],
            open: [lo.open, hi.open],
            ssr_min_m2: ssr_min,
            allowance_m2: allowance,
            quantile,
            s2_reproducibility_m2: s2,
            points,
            evaluations: self.evaluations.load(Ordering::Relaxed),
        })
    }

    /// The end on the side `dir` (module doc).
    fn side(&self, dir: f64, h: f64, limit: f64, start: &Reached) -> Result<End, InverseError> {
        let mut points = Vec::new();
        let mut inside = start.clone();
        let mut step = h;
        let mut outside = None;
        for _ in 0..EXPAND {
            let c = start.c + dir * step;
            let r = self.point(c, &inside.theta)?;
            points.push(r.clone());
            if r.ssr > limit {
                outside = Some(r);
                break;
            }
            let followed = dir * (r.x - inside.x);
            let asked = dir * (c - inside.c);
            if followed < STUCK * asked {
                let end = if dir * (r.x - inside.x) > 0.0 {
                    r.x
                } else {
                    inside.x
                };
                return Ok(End {
                    end,
                    open: true,
                    points,
                });
            }
            inside = r;
            step *= 2.0;
        }
        let Some(mut out) = outside else {
            return Ok(End {
                end: inside.x,
                open: true,
                points,
            });
        };
        for _ in 0..BISECT {
            let c = 0.5 * (inside.c + out.c);
            let r = self.point(c, &inside.theta)?;
            points.push(r.clone());
            if r.ssr > limit {
                out = r;
            } else {
                inside = r;
            }
        }
        // The narrowed bracket is short enough for the SSR to be straight across it.
        let w = ((limit - inside.ssr) / (out.ssr - inside.ssr)).clamp(0.0, 1.0);
        Ok(End {
            end: inside.x + w * (out.x - inside.x),
            open: false,
            points,
        })
    }

    /// The constrained fit at `c` from `warm` (module doc): where it lands.
    fn point(&self, c: f64, warm: &[f64]) -> Result<Reached, InverseError> {
        let ls = LeastSquares::new(
            |u: &[f64]| self.residuals(u, c).map_err(Box::new),
            self.lower.clone(),
            self.upper.clone(),
        )?;
        let (ftol, xtol, gtol) = self.opts.tolerances;
        let solver = TrustRegionSolver::new()
            .with_max_iterations(self.opts.max_iterations)?
            .with_tolerances(ftol, xtol, gtol)?
            .with_fd_step(self.opts.fd_step)?
            .with_fd_scheme(FdScheme::Forward);
        let sol = solver.solve(&ls, warm)?;
        let rows = self.data.rows.len();
        let ssr = sol.residuals[..rows].iter().map(|r| r * r).sum();
        Ok(Reached {
            c,
            x: c + sol.residuals[rows] / WEIGHT,
            ssr,
            theta: sol.x,
        })
    }

    /// The data's residuals at `theta` and the prediction's, weighted (module doc). Keys the
    /// config refuses get calibrate's flat penalty.
    fn residuals(&self, theta: &[f64], c: f64) -> Result<Vec<f64>, InverseError> {
        let all: Vec<(String, f64)> = self.keys.iter().cloned().zip(theta.to_vec()).collect();
        let predicted: Vec<(String, f64)> = all
            .iter()
            .zip(&self.predicted)
            .filter(|(_, p)| **p)
            .map(|(kv, _)| kv.clone())
            .collect();
        let (Ok(data_p), Ok(run_p)) = (
            apply_values(&self.data_plant, &all),
            apply_values(&self.run_plant, &predicted),
        ) else {
            return Ok(vec![3.0 * PENALTY_M; self.data.rows.len() + 1]);
        };
        let (rows, x) = rayon::join(
            || row_residuals(&data_p, self.data, &self.opts.sim),
            || (self.eval)(&run_p),
        );
        self.evaluations
            .fetch_add(self.data.rows.len() + 1, Ordering::Relaxed);
        let mut r = rows?;
        match x {
            Ok(stop) => r.push(WEIGHT * (stop.x() - c)),
            // A run that cannot be judged there (no periodic steady state): the solver
            // rejects the step, as at keys the config refuses. An interruption is an error.
            Err(_) if !recovol_model::cancel::requested() => {
                return Ok(vec![3.0 * PENALTY_M; self.data.rows.len() + 1])
            }
            Err(e) => return Err(e),
        }
        Ok(r)
    }

    /// The data's SSR at `theta`.
    fn ssr(&self, theta: &[f64]) -> Result<f64, InverseError> {
        let all: Vec<(String, f64)> = self.keys.iter().cloned().zip(theta.to_vec()).collect();
        let p = apply_values(&self.data_plant, &all)?;
        self.evaluations
            .fetch_add(self.data.rows.len(), Ordering::Relaxed);
        Ok(row_residuals(&p, self.data, &self.opts.sim)?
            .iter()
            .map(|r| r * r)
            .sum())
    }
}

/// One side's end.
struct End {
    end: f64,
    open: bool,
    points: Vec<Reached>,
}

/// The pooled replicate variance s_y², the replicates per row n and its degrees of freedom
/// N (n - 1) (every row with the same n >= 2, as the adequacy test needs).
pub fn replicate_variance(data: &Measurements) -> Result<(f64, usize, usize), InverseError> {
    let n = data.rows.first().map_or(0, |r| r.replicates_m.len());
    if n < 2 || data.rows.iter().any(|r| r.replicates_m.len() != n) {
        return Err(InverseError::BadInput(
            "the profile likelihood needs every row with the same number of replicates, at \
             least 2"
                .into(),
        ));
    }
    let s2 = data
        .rows
        .iter()
        .map(|r| r.sample_variance_m2())
        .sum::<f64>()
        / data.rows.len() as f64;
    Ok((s2, n, data.rows.len() * (n - 1)))
}
