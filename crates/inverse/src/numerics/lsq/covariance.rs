//! The linearised covariance of a least-squares solution, `s² (JᵀJ)⁺`, from the SVD of the
//! Jacobian, with the rank and condition checks that say when it is not to be trusted.

use nalgebra::DMatrix;
use serde::Serialize;

use crate::error::LsqError;

/// Linearised parameter statistics from [`covariance`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Covariance {
    /// Residual degrees of freedom `m - n` (0 when `m <= n`).
    pub dof: usize,
    /// `s² = ||r||² / (m - n)`; `None` (undefined) when `m <= n`.
    pub s2: Option<f64>,
    /// `sqrt(diag(Cov))`; `None` when `s2` is undefined.
    pub std_errors: Option<Vec<f64>>,
    /// `Cov = s² (JᵀJ)⁺`, row-major; `None` when `s2` is undefined.
    pub covariance: Option<Vec<Vec<f64>>>,
    /// Correlation matrix of `(JᵀJ)⁺` (independent of `s²`). Entries
    /// involving a parameter with zero variance are 0 off the diagonal;
    /// the diagonal is 1.
    pub correlation: Vec<Vec<f64>>,
    /// Singular values of `J`, descending (`n` values; zeros when `m < n`).
    pub singular_values: Vec<f64>,
    /// Condition number of `JᵀJ`, `(σ_max / σ_min)²`; infinite if singular.
    pub condition_number: f64,
    /// Number of singular values above `1e-8 σ_max` (those kept in the
    /// pseudo-inverse).
    pub rank: usize,
    /// `condition_number > 1e10`, or a singular value below `1e-8 σ_max`
    /// (so `rank < n`): the standard errors are not to be trusted, some
    /// combination of parameters is not determined by the data.
    pub near_singular: bool,
    /// Whether each parameter has a component (above 1e-4) along a
    /// direction of the near-null space of `J`: if not, its standard error
    /// is meaningful even when `near_singular` is set.
    pub identifiable: Vec<bool>,
    /// Parameters sitting on a bound (all false from [`covariance`]; set by
    /// [`Solution::covariance`]). Their standard errors are reported but
    /// the unconstrained linearisation does not describe them.
    pub at_bound: Vec<bool>,
}

/// Relative singular-value threshold of the pseudo-inverse and of the
/// near-singular flag.
pub(super) const SINGULAR_RTOL: f64 = 1e-8;
/// Condition number of `JᵀJ` above which the problem is flagged.
pub(super) const CONDITION_LIMIT: f64 = 1e10;

/// Linearised covariance of least-squares estimates.
///
/// `jacobian` has `m` rows of `n_params` entries, `residuals` `m` entries.
/// `s² = ||r||² / (m - n)` (undefined when `m <= n`) and
/// `Cov = s² (JᵀJ)⁺ = s² V Σ⁻² Vᵀ` from the SVD `J = U Σ Vᵀ`, keeping
/// singular values above `1e-8 σ_max`. A near-singular `JᵀJ` is flagged
/// (`near_singular`), never turned into NaNs.
pub fn covariance(
    jacobian: &[Vec<f64>],
    residuals: &[f64],
    n_params: usize,
) -> Result<Covariance, LsqError> {
    let m = residuals.len();
    if n_params == 0 {
        return Err(LsqError::CovarianceShape("n_params is 0".into()));
    }
    if jacobian.len() != m {
        return Err(LsqError::CovarianceShape(format!(
            "the Jacobian has {} rows but there are {m} residuals",
            jacobian.len()
        )));
    }
    if let Some((i, row)) = jacobian
        .iter()
        .enumerate()
        .find(|(_, row)| row.len() != n_params)
    {
        return Err(LsqError::CovarianceShape(format!(
            "Jacobian row {i} has {} entries, expected n_params = {n_params}",
            row.len()
        )));
    }
    if let Some(v) = jacobian
        .iter()
        .flatten()
        .chain(residuals)
        .find(|v| !v.is_finite())
    {
        return Err(LsqError::CovarianceShape(format!(
            "non-finite entry {v} in the Jacobian or residuals"
        )));
    }
    let n = n_params;
    // Pad with zero rows to at least n rows so that V is the full n x n
    // basis (the null space of a wide J included).
    let rows = m.max(n);
    let j = DMatrix::from_fn(rows, n, |i, k| if i < m { jacobian[i][k] } else { 0.0 });
    let svd = j.svd(false, true);
    let sigma: Vec<f64> = svd.singular_values.iter().cloned().collect();
    #[allow(clippy::expect_used)] // invariant: svd(_, true) computes V^T
    let v_t = svd.v_t.expect("V requested");
    let sigma_max = sigma.iter().cloned().fold(0.0_f64, f64::max);
    let sigma_min = sigma.iter().cloned().fold(f64::INFINITY, f64::min);
    let threshold = SINGULAR_RTOL * sigma_max;
    let keep: Vec<bool> = sigma.iter().map(|&s| s > threshold && s > 0.0).collect();
    let rank = keep.iter().filter(|&&k| k).count();
    let condition_number = if sigma_min > 0.0 {
        (sigma_max / sigma_min).powi(2)
    } else {
        f64::INFINITY
    };
    let near_singular = rank < n || condition_number.is_nan() || condition_number > CONDITION_LIMIT;

    // (JᵀJ)⁺ = Σ_k v_k v_kᵀ / σ_k² over kept k; v_k is row k of Vᵀ.
    let mut pinv = DMatrix::<f64>::zeros(n, n);
    let mut null_weight = vec![0.0_f64; n];
    for (k, &s) in sigma.iter().enumerate() {
        let v = v_t.row(k);
        if keep[k] {
            let w = 1.0 / (s * s);
            for a in 0..n {
                for b in 0..n {
                    pinv[(a, b)] += w * v[a] * v[b];
                }
            }
        } else {
            for a in 0..n {
                null_weight[a] += v[a] * v[a];
            }
        }
    }
    let identifiable: Vec<bool> = null_weight.iter().map(|w| w.sqrt() <= 1e-4).collect();

    let diag: Vec<f64> = (0..n).map(|a| pinv[(a, a)].max(0.0)).collect();
    let correlation: Vec<Vec<f64>> = (0..n)
        .map(|a| {
            (0..n)
                .map(|b| {
                    if a == b {
                        1.0
                    } else if diag[a] > 0.0 && diag[b] > 0.0 {
                        (pinv[(a, b)] / (diag[a] * diag[b]).sqrt()).clamp(-1.0, 1.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        })
        .collect();

    let dof = m.saturating_sub(n);
    let s2 = if m > n {
        Some(residuals.iter().map(|r| r * r).sum::<f64>() / dof as f64)
    } else {
        None
    };
    let std_errors = s2.map(|s2| diag.iter().map(|d| (s2 * d).sqrt()).collect());
    let covariance = s2.map(|s2| {
        (0..n)
            .map(|a| (0..n).map(|b| s2 * pinv[(a, b)]).collect())
            .collect()
    });

    Ok(Covariance {
        dof,
        s2,
        std_errors,
        covariance,
        correlation,
        singular_values: sigma,
        condition_number,
        rank,
        near_singular,
        identifiable,
        at_bound: vec![false; n],
    })
}
