//! 95 % intervals of calibrated keys: the profile likelihood where it is computed, the
//! linearisation otherwise (flagged), for `recovol calibrate --compare`.
//!
//! # The criterion
//!
//! On the replicates' likelihood of [`crate::selection::assess`] (Gaussian, the pooled replicate
//! variance s_y² taken as known) a key's profile deviance at θ is n (SSR(θ) - SSR_min) / s_y²,
//! SSR(θ) the least sum of squared mean residuals with the key held at θ and the other keys
//! refitted. The interval is where it stays below F(1, N (n - 1)) at 1 - α, the quantile that
//! allows for s_y² being estimated from N (n - 1) degrees of freedom (the extra sum of squares
//! against pure error: D. M. Bates and D. G. Watts, "Nonlinear Regression Analysis and Its
//! Applications", Wiley 1988, ch. 6, with s_y² in place of the residual variance). Fisher's
//! adequacy test and the information criteria use the same s_y², so a key's interval and a
//! model's lack of fit are measured against the same scatter.
//!
//! # The search
//!
//! From the fitted value outwards on each side: steps of the linearised half-width, doubled
//! each time (at most [`EXPAND`] of them), until the deviance exceeds the quantile or the box's
//! bound is reached (the interval then ends on the bound, flagged: the data allow the rest of
//! the box); then [`BISECT`] bisections of the bracket, the end its middle. (Interpolating
//! the profile instead misleads: between the last point inside and a far point outside it is
//! far from straight, in the SSR as in its square root.) Profiling the origin, a fitted switch keeps its
//! travel from the piston's start. Each point refits the other keys from the
//! nearest point inside, with one start, within the box of the full fit. With one key fitted
//! there is nothing to refit: the point is the rows simulated. A point where the refit leaves
//! a row that does not stop is outside (its residual carries calibrate's penalty of 1 m).
//!
//! # The linearisation
//!
//! The quadratic approximation of the same deviance: value ± sqrt(F s_y² [(JᵀJ)⁻¹]_kk / n),
//! with [(JᵀJ)⁻¹]_kk = se² (N - D) / SSR from the calibration's standard error, clipped to the
//! box. It is used where the profile is not asked for, or fails (a point whose rows do not all
//! stop, a refit that fails), with the reason.

use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::params::{Bounds, Calibration as CalibrationBounds};
use recovol_model::Params;

use crate::calibration::measurements::Measurements;
use crate::calibration::{
    apply_fitted, fit_point, plant_of, recheck, Calibration, CalibrationOptions, KeyMap,
};
use crate::error::{CalibrationError, InverseError};
use crate::numerics::stats::f_upper_quantile;

/// Steps outwards on each side, each twice the last, before the search gives up.
pub const EXPAND: usize = 6;
/// Bisections of the bracket on each side: the end to 1/128 of the last step.
pub const BISECT: usize = 6;

const OFFSET: &str = "machine.coordinate_offset";
const SWITCH: &str = "recovery.switch_at";

/// A profile point inside the interval: where, and the other keys refitted there.
struct Point {
    theta: f64,
    fitted: KeyMap<f64>,
}

/// A 95 % interval (at 1 - α) of one fitted key.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Interval {
    /// The fitted key.
    pub key: String,
    /// Its fitted value, SI.
    pub value: f64,
    /// The interval's lower end, SI.
    pub lo: f64,
    /// The interval's upper end, SI.
    pub hi: f64,
    /// `"profile"` or `"linearised"`.
    pub method: &'static str,
    /// The end is the box's bound: the data exclude nothing of the box on that side.
    pub lo_at_bound: bool,
    /// The same for the upper end.
    pub hi_at_bound: bool,
    /// Why a linearised interval is not the profile's.
    pub note: Option<String>,
    /// Stroke simulations of the profile.
    pub simulations: usize,
}

/// What the profile of one key of a calibration needs.
pub struct Profile<'a> {
    /// The config the calibration started from (its `[calibration]` bounds included).
    pub base: &'a Params,
    pub data: &'a Measurements,
    pub calibration: &'a Calibration,
    pub opts: &'a CalibrationOptions,
}

/// One side's end: where, whether it is the box's bound, what it cost.
struct End {
    at: f64,
    at_bound: bool,
    simulations: usize,
}

impl Profile<'_> {
    /// The profile interval of `key`, or the linearised one (with the reason) if it fails.
    pub fn interval(&self, key: &str) -> Result<Interval, InverseError> {
        let lin = self.linearised(key, None)?;
        let h = self.half_width(key)?;
        let sides = rayon::join(
            || self.side(key, -1.0, lin.value, h),
            || self.side(key, 1.0, lin.value, h),
        );
        let (lo, hi) = match sides {
            (Ok(lo), Ok(hi)) => (lo, hi),
            (Err(e), _) | (_, Err(e)) => {
                interrupted()?;
                return self.linearised(key, Some(format!("the profile failed: {e}")));
            }
        };
        Ok(Interval {
            lo: lo.at,
            hi: hi.at,
            method: "profile",
            lo_at_bound: lo.at_bound,
            hi_at_bound: hi.at_bound,
            note: None,
            simulations: lo.simulations + hi.simulations,
            ..lin
        })
    }

    /// The linearised interval of `key` (module doc), with `note` saying why it is used.
    pub fn linearised(&self, key: &str, note: Option<String>) -> Result<Interval, InverseError> {
        let c = self.calibration;
        let value = *c.fitted.get(key).unwrap_or(&f64::NAN);
        let [b_lo, b_hi] = self.box_of(key);
        let h = self.half_width(key)?;
        let (lo, hi) = (value - h, value + h);
        Ok(Interval {
            key: key.to_string(),
            value,
            lo: lo.max(b_lo),
            hi: hi.min(b_hi),
            method: "linearised",
            lo_at_bound: lo <= b_lo,
            hi_at_bound: hi >= b_hi,
            note,
            simulations: 0,
        })
    }

    /// The box of `key` at the fit, machine coordinates. A switch fitted with the origin is
    /// boxed as travel from the piston's start (calibrate's module doc), its bounds reported at
    /// the offset the calibration started from: here they follow the fitted offset.
    fn box_of(&self, key: &str) -> [f64; 2] {
        let c = self.calibration;
        let [lo, hi] = c.bounds.get(key).copied().unwrap_or([f64::NAN; 2]);
        match (key, c.fitted.get(OFFSET)) {
            (SWITCH, Some(offset)) => {
                let shift = offset - self.base.machine.coordinate_offset_m;
                [lo + shift, hi + shift]
            }
            _ => [lo, hi],
        }
    }

    /// The linearised half-width sqrt(F s_y² se² (N - D) / (n SSR)) (NaN without a standard
    /// error or with a zero SSR).
    fn half_width(&self, key: &str) -> Result<f64, InverseError> {
        let c = self.calibration;
        let a = &c.adequacy;
        let se = c.std_error.get(key).copied().flatten().unwrap_or(f64::NAN);
        let ssr: f64 = c.residuals_m.iter().map(|r| r * r).sum();
        let d = c.fitted.0.len() as f64;
        let dof = (a.rows as f64 - d) / (a.replicates as f64 * ssr);
        Ok((self.quantile()? * a.s2_reproducibility * se * se * dof).sqrt())
    }

    /// F(1, N (n - 1)) at 1 - α.
    fn quantile(&self) -> Result<f64, InverseError> {
        let a = &self.calibration.adequacy;
        Ok(f_upper_quantile(a.alpha, 1.0, a.df_reproducibility as f64)?)
    }

    /// How far the SSR of the means may rise inside the interval: F s_y² / n.
    fn allowance(&self) -> Result<f64, InverseError> {
        let a = &self.calibration.adequacy;
        Ok(self.quantile()? * a.s2_reproducibility / a.replicates as f64)
    }

    /// The largest SSR of the means inside the interval.
    fn limit(&self) -> Result<f64, InverseError> {
        let ssr: f64 = self.calibration.residuals_m.iter().map(|r| r * r).sum();
        Ok(ssr + self.allowance()?)
    }

    /// The end of the interval on the side `dir` (-1 down, +1 up): steps of the linearised
    /// half-width `h`, doubled, to the first point outside or the bound, then the bracket
    /// narrowed (module doc).
    fn side(&self, key: &str, dir: f64, value: f64, h: f64) -> Result<End, InverseError> {
        let limit = self.limit()?;
        let [b_lo, b_hi] = self.box_of(key);
        let bound = if dir < 0.0 { b_lo } else { b_hi };
        let room = (bound - value).abs();
        let at_bound = |simulations| End {
            at: bound,
            at_bound: true,
            simulations,
        };
        if room.is_nan() || room <= 0.0 {
            return Ok(at_bound(0));
        }
        let mut step = if h.is_finite() && h > 0.0 {
            h
        } else {
            room / 4.0
        };
        let mut inside = Point {
            theta: value,
            fitted: self.calibration.fitted.clone(),
        };
        let mut simulations = 0;
        let mut outside = None;
        for _ in 0..EXPAND {
            let last = step >= room;
            let theta = if last { bound } else { value + dir * step };
            let (ssr, fitted, sims) = self.point(key, theta, &inside.fitted)?;
            simulations += sims;
            if ssr > limit {
                outside = Some(theta);
                break;
            }
            if last {
                return Ok(at_bound(simulations));
            }
            inside = Point { theta, fitted };
            step *= 2.0;
        }
        let Some(mut out) = outside else {
            return Err(InverseError::BadInput(format!(
                "{key}: still inside after {EXPAND} doubling steps from the linearised \
                 half-width"
            )));
        };
        for _ in 0..BISECT {
            let theta = 0.5 * (inside.theta + out);
            let (ssr, fitted, sims) = self.point(key, theta, &inside.fitted)?;
            simulations += sims;
            if ssr > limit {
                out = theta;
            } else {
                inside = Point { theta, fitted };
            }
        }
        Ok(End {
            at: 0.5 * (inside.theta + out),
            at_bound: false,
            simulations,
        })
    }

    /// SSR of the means with `key` at `theta` and the other keys refitted from `warm`; the
    /// refitted values; the simulations it took.
    fn point(
        &self,
        key: &str,
        theta: f64,
        warm: &KeyMap<f64>,
    ) -> Result<(f64, KeyMap<f64>, usize), InverseError> {
        let mut values = warm.clone();
        // The origin moved with the switch fitted: the switch keeps its travel.
        let shift = match (key, warm.get(OFFSET)) {
            (OFFSET, Some(old)) => theta - old,
            _ => 0.0,
        };
        for (k, v) in values.0.iter_mut() {
            if k == key {
                *v = theta;
            } else if k == SWITCH {
                *v += shift;
            }
        }
        let mut p = apply_fitted(&plant_of(self.base), &values)?;
        let others: Vec<String> = values
            .0
            .iter()
            .map(|(k, _)| k.clone())
            .filter(|k| k != key)
            .collect();
        let n = self.data.rows.len() as f64;
        if others.is_empty() {
            // A row that does not stop there is far outside (calibrate's penalty, module doc).
            let r = recheck(&p, self.data, 0, self.calibration.adequacy.alpha);
            let ssr = r.rms_m.map_or(f64::INFINITY, |rms| n * rms * rms);
            return Ok((ssr, values, self.data.rows.len()));
        }
        p.calibration = Some(self.pinned_bounds(key, &others, &p));
        let opts = CalibrationOptions {
            starts: 1,
            ..self.opts.clone()
        };
        let fit = match fit_point(&p, self.data, &others, &opts) {
            Ok(fit) => fit,
            // The least squares at theta leave a row that does not stop: its residual carries
            // calibrate's penalty of at least 1 m, far outside the interval.
            Err(InverseError::Calibration(CalibrationError::RowNotStopped { .. })) => {
                return Ok((f64::INFINITY, values, 0));
            }
            Err(e) => return Err(e),
        };
        let mut refitted = values;
        for (k, v) in refitted.0.iter_mut() {
            if let Some(x) = fit.fitted.get(k) {
                *v = *x;
            }
        }
        Ok((n * fit.rms_m * fit.rms_m, refitted, fit.simulations))
    }

    /// The full fit's box for the keys refitted, as `[calibration]` bounds of `p`. The switch's
    /// bounds are machine coordinates at the offset the calibration started from; they follow
    /// the offset of `p`, so that its travel box stays the one fitted.
    fn pinned_bounds(&self, key: &str, others: &[String], p: &Params) -> CalibrationBounds {
        let shift = p.machine.coordinate_offset_m - self.base.machine.coordinate_offset_m;
        let mut bounds: Vec<(String, Bounds)> = self
            .base
            .calibration
            .as_ref()
            .map(|c| c.bounds.clone())
            .unwrap_or_default();
        bounds.retain(|(k, _)| k != key && !others.contains(k));
        for k in others {
            if let Some([lo, hi]) = self.calibration.bounds.get(k).copied() {
                let s = if k == "recovery.switch_at" {
                    shift
                } else {
                    0.0
                };
                bounds.push((
                    k.clone(),
                    Bounds {
                        lo: lo + s,
                        hi: hi + s,
                    },
                ));
            }
        }
        CalibrationBounds { bounds, fit: None }
    }
}

/// An interruption (Ctrl-C) is an error, never a failed profile.
fn interrupted() -> Result<(), InverseError> {
    if recovol_model::cancel::requested() {
        return Err(recovol_model::ModelError::Cancelled.into());
    }
    Ok(())
}
