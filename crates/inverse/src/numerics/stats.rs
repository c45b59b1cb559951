//! Distributions the tests and intervals need: the F distribution's upper tail and quantile
//! (the adequacy test, the profiles), Student's t (the intervals) and sample quantiles.
//!
//! The F tail is the regularised incomplete beta function
//! `P[F(d1, d2) > x] = I_{d2 / (d2 + d1 x)}(d2 / 2, d1 / 2)` (statrs `beta_reg`), and its
//! quantile bisection on that tail seeded by statrs' `FisherSnedecor::inverse_cdf`: working on
//! the upper tail keeps full relative precision for the small tail areas Cochran's test needs.

use statrs::distribution::{ContinuousCDF, FisherSnedecor, StudentsT};
use statrs::function::beta::checked_beta_reg;

use crate::error::{AdequacyError, InverseError};

pub(crate) fn check_alpha(alpha: f64) -> Result<(), AdequacyError> {
    if alpha.is_finite() && alpha > 0.0 && alpha < 1.0 {
        Ok(())
    } else {
        Err(AdequacyError::BadAlpha(alpha))
    }
}

fn check_dof(d1: f64, d2: f64) -> Result<(), AdequacyError> {
    if d1.is_finite() && d1 > 0.0 && d2.is_finite() && d2 > 0.0 {
        Ok(())
    } else {
        Err(AdequacyError::BadDegreesOfFreedom { d1, d2 })
    }
}

/// Upper tail `P[F(d1, d2) > x]` of the F distribution.
///
/// Computed as `I_{d2/(d2 + d1 x)}(d2/2, d1/2)`, which keeps relative
/// precision for small tail areas. Returns 1 for `x <= 0` and 0 for
/// `x = +inf`.
pub fn f_upper_tail(x: f64, d1: f64, d2: f64) -> Result<f64, AdequacyError> {
    check_dof(d1, d2)?;
    if x.is_nan() {
        return Ok(f64::NAN);
    }
    if x <= 0.0 {
        return Ok(1.0);
    }
    if x.is_infinite() {
        return Ok(0.0);
    }
    let z = d2 / (d2 + d1 * x);
    // The arguments are valid by construction (a, b > 0, 0 <= z <= 1).
    Ok(checked_beta_reg(d2 / 2.0, d1 / 2.0, z).unwrap_or(f64::NAN))
}

/// Upper `alpha` quantile of `F(d1, d2)`: the `x` with `P[F > x] = alpha`
/// (e.g. `f_upper_quantile(0.05, 2.0, 10.0) ≈ 4.103`).
///
/// Bisection on [`f_upper_tail`] to a relative width of 1e-14, seeded by
/// statrs' `FisherSnedecor::inverse_cdf(1 - alpha)`.
pub fn f_upper_quantile(alpha: f64, d1: f64, d2: f64) -> Result<f64, AdequacyError> {
    check_alpha(alpha)?;
    check_dof(d1, d2)?;
    let tail = |x: f64| f_upper_tail(x, d1, d2).unwrap_or(f64::NAN);
    let seed = FisherSnedecor::new(d1, d2)
        .map(|dist| dist.inverse_cdf(1.0 - alpha))
        .ok()
        .filter(|x| x.is_finite() && *x > 0.0)
        .unwrap_or(1.0);
    // Bracket: tail(lo) >= alpha >= tail(hi). The tail decreases in x.
    let mut lo = seed;
    let mut hi = seed;
    let mut guard = 0;
    while tail(lo) < alpha && guard < 2000 {
        lo *= 0.5;
        guard += 1;
    }
    guard = 0;
    while tail(hi) > alpha && guard < 2000 {
        hi *= 2.0;
        guard += 1;
    }
    if lo == hi {
        return Ok(lo);
    }
    for _ in 0..400 {
        let mid = 0.5 * (lo + hi);
        if tail(mid) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Student's t distribution with `dof` degrees of freedom.
pub fn student(dof: usize) -> Result<StudentsT, InverseError> {
    StudentsT::new(0.0, 1.0, dof as f64).map_err(|e| {
        InverseError::BadInput(format!("Student's t with {dof} degrees of freedom: {e}"))
    })
}

/// The `p` quantile of sorted values (linear interpolation between order statistics).
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let (i, f) = (h.floor() as usize, h - h.floor());
    match sorted.get(i + 1) {
        Some(next) => sorted[i] + f * (next - sorted[i]),
        None => sorted[i],
    }
}

/// P(lo <= x̂ + σ T <= hi), T Student's t with `dof` degrees of freedom.
pub fn probability_within(x: f64, sigma: f64, dof: usize, lo: f64, hi: f64) -> f64 {
    if sigma <= 0.0 {
        return if (lo..=hi).contains(&x) { 1.0 } else { 0.0 };
    }
    match student(dof) {
        Ok(t) => (t.cdf((hi - x) / sigma) - t.cdf((lo - x) / sigma)).max(0.0),
        Err(_) => f64::NAN,
    }
}
