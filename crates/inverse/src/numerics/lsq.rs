//! Bounded nonlinear least squares by a trust-region Gauss-Newton
//! (Levenberg-Marquardt) method whose step subproblem is a convex conic
//! programme solved by clarabel.
//!
//! # Problem and solver
//!
//! The problem is a value, [`LeastSquares`]: a residual function
//! `r: R^n -> R^m` and a box `lower <= p <= upper` (infinite bounds allowed).
//! The solver is another value, [`TrustRegionSolver`], configured with
//! validating `with_*` setters and applied with
//! [`TrustRegionSolver::solve`]. It minimises `0.5 ||r(p)||²`.
//!
//! # The iteration
//!
//! At the current point `p` with residual `r` and Jacobian `J` (finite
//! differences, see below), the step `s` solves the trust-region subproblem
//!
//! ```text
//! min_s 0.5 sᵀ (JᵀJ) s + (Jᵀr)ᵀ s   s.t.  lower - p <= s <= upper - p,
//!                                         ||D s||₂ <= Δ
//! ```
//!
//! in the scaled variable `u = D s`, as a clarabel problem with box rows in
//! a nonnegative cone (fixed parameters, `lower == upper`, in a zero cone)
//! and `[Δ; u]` in a second-order cone. The step is accepted when the ratio
//! `ρ` of actual to predicted reduction exceeds `1e-4`; the radius is
//! shrunk to a quarter of the step length when `ρ < 0.25`, and doubled when
//! `ρ > 0.75` and the step reached the trust-region boundary.
//!
//! **Scaling `D`.** By default (Moré's scaling, [`Scaling::ColumnNorms`])
//! `D_i` is the largest Euclidean norm of Jacobian column `i` seen so far,
//! so `||D s||` approximates the change of the linearised residual and `Δ`
//! is measured in residual units; this makes the method invariant to the
//! units of the parameters. [`Scaling::BoundWidth`] uses
//! `D_i = 1 / (upper_i - lower_i)` instead (so `Δ` is a fraction of the
//! box), with `1 / typical_i` for parameters with an infinite bound (see the
//! finite-difference section for `typical_i`). The initial radius is
//! `100 ||D p0||` (or 100 if that is zero) unless set with
//! [`TrustRegionSolver::with_initial_radius`], in the same scaled units.
//!
//! # Why the step can be trusted
//!
//! * The subproblem is convex: `JᵀJ` is positive semi-definite, the box and
//!   the second-order cone are convex, and the feasible set contains `s = 0`
//!   (the iterate is always inside the box), so it has a global minimum and
//!   an interior-point method finds it; clarabel solves it to its default
//!   tolerances (1e-8). The problem is scaled so that the expected step is of
//!   order one and the objective of order one before it is handed over, so
//!   the absolute tolerances are meaningful.
//! * If the unconstrained Gauss-Newton step `u = -(J D⁻¹)⁺ r` (SVD,
//!   minimum norm) lies inside the box and the trust region it *is* the
//!   exact subproblem solution, and clarabel is not called.
//! * Every candidate step (clarabel's, a polished one that re-solves the
//!   Gauss-Newton equations with clarabel's active bounds fixed exactly on
//!   the bound, and the projected-gradient (Cauchy) steps) is clipped into
//!   the box and the trust region, and its predicted reduction
//!   `-(gᵀs + 0.5 ||J s||²)` is recomputed here. The one with the largest
//!   predicted reduction is taken, so every step achieves at least the
//!   Cauchy decrease, which is what the global convergence theory of
//!   trust-region methods requires. A step is only tried if its predicted
//!   reduction is positive.
//! * If clarabel reports anything other than `Solved` or `AlmostSolved`,
//!   its answer is ignored and the projected-gradient (Cauchy) step is used
//!   (counted in [`Solution::qp_fallbacks`]).
//!
//! # Stopping
//!
//! * [`Termination::GradientTolerance`]: the largest cosine between the
//!   residual and a Jacobian column, over parameters not held at a bound by
//!   the gradient (the projected gradient), is below `gtol` (scale free, as
//!   in MINPACK);
//! * [`Termination::StepTolerance`]: `||D s|| <= xtol (||D p|| + xtol)` for an
//!   accepted step, or the trust region shrank below that;
//! * [`Termination::CostTolerance`]: both the actual and the predicted
//!   relative reductions of the cost are below `ftol`;
//! * [`Termination::ZeroResidual`]: the cost is exactly zero;
//! * [`Termination::NoDescent`]: the linearised model predicts no decrease
//!   in any direction (a stationary point to rounding);
//! * [`Termination::MaxIterations`]: the budget of subproblems was spent.
//!
//! # Finite differences
//!
//! Jacobian columns are computed in parallel (rayon) by forward differences
//! (default) or central differences ([`FdScheme`]). The step of parameter
//! `i` is `h_i = fd_step · max(|p_i|, typical_i)` where
//! `typical_i = |p0_i|` if the start is non-zero, else the finite bound
//! width, else 1. Near a bound the difference is taken inward: a forward
//! difference becomes a backward one; a central difference becomes the
//! second-order three-point one-sided formula; if the box is narrower than
//! the step, the step is cut to the room available. Fixed parameters get a
//! zero column. Every residual evaluation is counted
//! ([`Solution::evaluations`]).
//!
//! # Covariance
//!
//! [`covariance`] (or [`Solution::covariance`]) gives the linearised
//! covariance `s² (JᵀJ)⁺` with `s² = ||r||² / (m - n)`, computed from the SVD
//! of `J` so that a near-singular `JᵀJ` yields a flag, not NaNs.

use std::sync::atomic::{AtomicUsize, Ordering};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use crate::error::{BoxedError, LsqError};

/// The bounded least-squares problem `min 0.5 ||r(p)||²,
/// lower <= p <= upper`.
///
/// `F: Fn(&[f64]) -> Result<Vec<f64>, E>`; `E` is anything convertible to a
/// boxed error (`String`, `&str`, any `std::error::Error + Send + Sync`).
/// `F` must be `Sync` because Jacobian columns are evaluated in parallel.
pub struct LeastSquares<F> {
    residual: F,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl<F> std::fmt::Debug for LeastSquares<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LeastSquares")
            .field("lower", &self.lower)
            .field("upper", &self.upper)
            .finish_non_exhaustive()
    }
}

impl<F, E> LeastSquares<F>
where
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
    E: Into<BoxedError>,
{
    /// A bounded problem. Bounds may be infinite; `lower[i] == upper[i]`
    /// fixes parameter `i`.
    pub fn new(residual: F, lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, LsqError> {
        if lower.len() != upper.len() {
            return Err(LsqError::BoundLength {
                lower: lower.len(),
                upper: upper.len(),
            });
        }
        if lower.is_empty() {
            return Err(LsqError::NoParameters);
        }
        for (index, (&lo, &hi)) in lower.iter().zip(&upper).enumerate() {
            if lo.is_nan() || hi.is_nan() {
                return Err(LsqError::NanBound { index });
            }
            if lo > hi || lo == f64::INFINITY || hi == f64::NEG_INFINITY {
                return Err(LsqError::BadBounds {
                    index,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(Self {
            residual,
            lower,
            upper,
        })
    }

    /// An unbounded problem in `n` parameters.
    pub fn unbounded(residual: F, n: usize) -> Result<Self, LsqError> {
        Self::new(residual, vec![f64::NEG_INFINITY; n], vec![f64::INFINITY; n])
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.lower.len()
    }

    /// Lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }

    /// Upper bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }

    /// Evaluate the residual function once (not counted).
    pub fn residuals(&self, p: &[f64]) -> Result<Vec<f64>, LsqError> {
        (self.residual)(p).map_err(|e| LsqError::Residual {
            point: p.to_vec(),
            source: e.into(),
        })
    }
}

/// Finite-difference scheme for the Jacobian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum FdScheme {
    /// `(r(p + h e_i) - r(p)) / h`: one evaluation per column, error O(h).
    #[default]
    Forward,
    /// `(r(p + h e_i) - r(p - h e_i)) / 2h`: two evaluations per column,
    /// error O(h²).
    Central,
}

impl FdScheme {
    /// Default relative step: `sqrt(eps)` (forward) or `cbrt(eps)` (central).
    pub fn default_step(self) -> f64 {
        match self {
            FdScheme::Forward => f64::EPSILON.sqrt(),
            FdScheme::Central => f64::EPSILON.cbrt(),
        }
    }
}

/// Choice of the trust-region scaling matrix `D` (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub enum Scaling {
    /// Moré: `D_i` = running maximum of the norm of Jacobian column `i`.
    #[default]
    ColumnNorms,
    /// `D_i = 1 / (upper_i - lower_i)`; `1 / typical_i` for infinite widths.
    BoundWidth,
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Termination {
    /// The projected gradient is small (largest cosine below `gtol`).
    GradientTolerance,
    /// The step (or the trust region) is small relative to the parameters.
    StepTolerance,
    /// The actual and predicted relative reductions are below `ftol`.
    CostTolerance,
    /// The residuals are exactly zero.
    ZeroResidual,
    /// The linearised model predicts no decrease in any feasible direction.
    NoDescent,
    /// The iteration budget was exhausted.
    MaxIterations,
}

impl Termination {
    /// All reasons but [`Termination::MaxIterations`] indicate convergence.
    pub fn converged(self) -> bool {
        !matches!(self, Termination::MaxIterations)
    }

    /// A human-readable reason.
    pub fn reason(self) -> &'static str {
        match self {
            Termination::GradientTolerance => "projected gradient below tolerance",
            Termination::StepTolerance => "step or trust region below tolerance",
            Termination::CostTolerance => "relative cost reduction below tolerance",
            Termination::ZeroResidual => "residuals are exactly zero",
            Termination::NoDescent => "no feasible descent predicted (stationary point)",
            Termination::MaxIterations => "iteration limit reached before convergence",
        }
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.reason())
    }
}

/// The result of [`TrustRegionSolver::solve`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Solution {
    /// The parameters found.
    pub x: Vec<f64>,
    /// `0.5 ||r(x)||²`.
    pub cost: f64,
    /// `r(x)`.
    pub residuals: Vec<f64>,
    /// Finite-difference Jacobian at `x`, row-major: `jacobian[i][j] =
    /// ∂r_i/∂p_j`.
    pub jacobian: Vec<Vec<f64>>,
    /// `Jᵀ r` at `x`.
    pub gradient: Vec<f64>,
    /// Whether each parameter sits on one of its bounds.
    pub at_bound: Vec<bool>,
    /// Number of trust-region subproblems solved (accepted or rejected).
    pub iterations: usize,
    /// Number of residual-function evaluations (including finite
    /// differences).
    pub evaluations: usize,
    /// Number of Jacobian evaluations.
    pub jacobian_evaluations: usize,
    /// Number of subproblems handed to clarabel (the others were solved
    /// exactly by the unconstrained Gauss-Newton step).
    pub qp_solves: usize,
    /// Number of subproblems where clarabel did not report
    /// Solved/AlmostSolved and the projected-gradient step was used.
    pub qp_fallbacks: usize,
    /// Why the solver stopped.
    pub termination: Termination,
}

impl Solution {
    /// The Jacobian as a matrix.
    pub fn jacobian_matrix(&self) -> DMatrix<f64> {
        let m = self.jacobian.len();
        let n = self.x.len();
        DMatrix::from_fn(m, n, |i, j| self.jacobian[i][j])
    }

    /// Linearised covariance at the solution, with parameters on a bound
    /// marked in [`Covariance::at_bound`].
    pub fn covariance(&self) -> Result<Covariance, LsqError> {
        let mut c = covariance(&self.jacobian, &self.residuals, self.x.len())?;
        c.at_bound = self.at_bound.clone();
        Ok(c)
    }
}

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
const SINGULAR_RTOL: f64 = 1e-8;
/// Condition number of `JᵀJ` above which the problem is flagged.
const CONDITION_LIMIT: f64 = 1e10;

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

/// The trust-region solver and its settings.
#[derive(Debug, Clone, PartialEq)]
pub struct TrustRegionSolver {
    max_iterations: usize,
    ftol: f64,
    xtol: f64,
    gtol: f64,
    initial_radius: Option<f64>,
    fd_step: Option<f64>,
    fd_scheme: FdScheme,
    scaling: Scaling,
}

impl Default for TrustRegionSolver {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            ftol: 1e-12,
            xtol: 1e-10,
            gtol: 1e-10,
            initial_radius: None,
            fd_step: None,
            fd_scheme: FdScheme::Forward,
            scaling: Scaling::ColumnNorms,
        }
    }
}

impl TrustRegionSolver {
    /// Defaults: 200 iterations, `ftol = 1e-12`, `xtol = 1e-10`,
    /// `gtol = 1e-10`, forward differences with `sqrt(eps)`, Moré scaling.
    pub fn new() -> Self {
        Self::default()
    }

    /// Maximum number of trust-region subproblems (at least 1).
    pub fn with_max_iterations(mut self, max_iterations: usize) -> Result<Self, LsqError> {
        if max_iterations == 0 {
            return Err(LsqError::BadSetting(
                "max_iterations must be at least 1".into(),
            ));
        }
        self.max_iterations = max_iterations;
        Ok(self)
    }

    /// Relative cost reduction `ftol`, relative step `xtol` and
    /// projected-gradient cosine `gtol` tolerances (finite, >= 0, not all
    /// zero).
    pub fn with_tolerances(mut self, ftol: f64, xtol: f64, gtol: f64) -> Result<Self, LsqError> {
        for (name, v) in [("ftol", ftol), ("xtol", xtol), ("gtol", gtol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(LsqError::BadSetting(format!(
                    "{name} = {v} must be finite and >= 0"
                )));
            }
        }
        if ftol == 0.0 && xtol == 0.0 && gtol == 0.0 {
            return Err(LsqError::BadSetting(
                "ftol, xtol and gtol are all 0: set at least one positive tolerance, or the \
                 solver can only stop at max_iterations"
                    .into(),
            ));
        }
        self.ftol = ftol;
        self.xtol = xtol;
        self.gtol = gtol;
        Ok(self)
    }

    /// Initial trust-region radius in the scaled norm `||D s||` (positive,
    /// finite). Default `100 ||D p0||`, or 100 if that is zero.
    pub fn with_initial_radius(mut self, radius: f64) -> Result<Self, LsqError> {
        if !(radius.is_finite() && radius > 0.0) {
            return Err(LsqError::BadSetting(format!(
                "initial radius {radius} must be positive and finite"
            )));
        }
        self.initial_radius = Some(radius);
        Ok(self)
    }

    /// Relative finite-difference step (in (0, 0.1]). Default `sqrt(eps)`
    /// for forward and `cbrt(eps)` for central differences.
    pub fn with_fd_step(mut self, step: f64) -> Result<Self, LsqError> {
        if !(step.is_finite() && step > 0.0 && step <= 0.1) {
            return Err(LsqError::BadSetting(format!(
                "finite-difference step {step} must lie in (0, 0.1] (it is relative to the \
                 parameter magnitude)"
            )));
        }
        self.fd_step = Some(step);
        Ok(self)
    }

    /// Forward or central differences.
    pub fn with_fd_scheme(mut self, scheme: FdScheme) -> Self {
        self.fd_scheme = scheme;
        self
    }

    /// Trust-region scaling.
    pub fn with_scaling(mut self, scaling: Scaling) -> Self {
        self.scaling = scaling;
        self
    }

    /// Minimise `0.5 ||r(p)||²` over the box of `problem`, from `x0` (inside
    /// the box).
    pub fn solve<F, E>(&self, problem: &LeastSquares<F>, x0: &[f64]) -> Result<Solution, LsqError>
    where
        F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
        E: Into<BoxedError>,
    {
        Run::new(self, problem, x0)?.run()
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One solve: the state shared by the iteration's helpers.
struct Run<'a, F> {
    settings: &'a TrustRegionSolver,
    problem: &'a LeastSquares<F>,
    n: usize,
    m: usize,
    typical: Vec<f64>,
    fd_step: f64,
    evaluations: AtomicUsize,
    jacobian_evaluations: usize,
    qp_solves: usize,
    qp_fallbacks: usize,
    x: Vec<f64>,
    r: Vec<f64>,
    cost: f64,
    /// Jacobian, m x n.
    j: DMatrix<f64>,
    g: Vec<f64>,
    d: Vec<f64>,
}

/// A candidate step: the scaled step `u`, the trial point, and its
/// predicted reduction.
struct Candidate {
    u: Vec<f64>,
    trial: Vec<f64>,
    pred: f64,
}

impl<'a, F, E> Run<'a, F>
where
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
    E: Into<BoxedError>,
{
    fn new(
        settings: &'a TrustRegionSolver,
        problem: &'a LeastSquares<F>,
        x0: &[f64],
    ) -> Result<Self, LsqError> {
        let n = problem.n_params();
        if x0.len() != n {
            return Err(LsqError::StartLength {
                expected: n,
                found: x0.len(),
            });
        }
        for (index, &value) in x0.iter().enumerate() {
            let (lower, upper) = (problem.lower[index], problem.upper[index]);
            if !value.is_finite() || value < lower || value > upper {
                return Err(LsqError::StartOutsideBounds {
                    index,
                    value,
                    lower,
                    upper,
                });
            }
        }
        let typical = (0..n)
            .map(|i| {
                let width = problem.upper[i] - problem.lower[i];
                if x0[i] != 0.0 {
                    x0[i].abs()
                } else if width.is_finite() && width > 0.0 {
                    width
                } else {
                    1.0
                }
            })
            .collect();
        let mut run = Run {
            settings,
            problem,
            n,
            m: 0,
            typical,
            fd_step: settings
                .fd_step
                .unwrap_or_else(|| settings.fd_scheme.default_step()),
            evaluations: AtomicUsize::new(0),
            jacobian_evaluations: 0,
            qp_solves: 0,
            qp_fallbacks: 0,
            x: x0.to_vec(),
            r: Vec::new(),
            cost: 0.0,
            j: DMatrix::zeros(0, n),
            g: vec![0.0; n],
            d: vec![0.0; n],
        };
        let r = run.eval_raw(x0)?;
        if r.is_empty() {
            return Err(LsqError::NoResiduals);
        }
        run.m = r.len();
        check_finite(&r, x0)?;
        run.cost = 0.5 * dot(&r, &r);
        run.r = r;
        Ok(run)
    }

    /// Evaluate the residuals (counted), checking only the length.
    fn eval_raw(&self, p: &[f64]) -> Result<Vec<f64>, LsqError> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let r = self.problem.residuals(p)?;
        if self.m != 0 && r.len() != self.m {
            return Err(LsqError::ResidualLength {
                expected: self.m,
                found: r.len(),
                point: p.to_vec(),
            });
        }
        Ok(r)
    }

    /// Evaluate at `p` with parameter `i` set to `value`, requiring finite
    /// residuals.
    fn eval_shifted(&self, i: usize, value: f64) -> Result<Vec<f64>, LsqError> {
        let mut p = self.x.clone();
        p[i] = value;
        let r = self.eval_raw(&p)?;
        check_finite(&r, &p)?;
        Ok(r)
    }

    /// One Jacobian column by finite differences, stepping inward at bounds.
    fn jacobian_column(&self, i: usize) -> Result<Vec<f64>, LsqError> {
        let (lo, hi) = (self.problem.lower[i], self.problem.upper[i]);
        let xi = self.x[i];
        let m = self.m;
        if lo == hi {
            return Ok(vec![0.0; m]);
        }
        let h = self.fd_step * xi.abs().max(self.typical[i]);
        let r0 = &self.r;
        let one_sided = |h: f64| -> Result<Vec<f64>, LsqError> {
            // Forward if it fits, else backward, else the larger room.
            let target = if xi + h <= hi {
                xi + h
            } else if xi - h >= lo {
                xi - h
            } else if hi - xi >= xi - lo {
                hi
            } else {
                lo
            };
            let step = target - xi;
            let r1 = self.eval_shifted(i, target)?;
            Ok(r1.iter().zip(r0).map(|(a, b)| (a - b) / step).collect())
        };
        match self.settings.fd_scheme {
            FdScheme::Forward => one_sided(h),
            FdScheme::Central => {
                if xi - h >= lo && xi + h <= hi {
                    let (xp, xm) = (xi + h, xi - h);
                    let rp = self.eval_shifted(i, xp)?;
                    let rm = self.eval_shifted(i, xm)?;
                    let step = xp - xm;
                    Ok(rp.iter().zip(&rm).map(|(a, b)| (a - b) / step).collect())
                } else if xi + 2.0 * h <= hi || xi - 2.0 * h >= lo {
                    // Second-order one-sided: (-3 r0 + 4 r1 - r2) / (2 h).
                    let sign = if xi + 2.0 * h <= hi { 1.0 } else { -1.0 };
                    let x1 = xi + sign * h;
                    let h_eff = x1 - xi;
                    let x2 = xi + 2.0 * h_eff;
                    let r1 = self.eval_shifted(i, x1)?;
                    let r2 = self.eval_shifted(i, x2)?;
                    Ok((0..m)
                        .map(|k| (-3.0 * r0[k] + 4.0 * r1[k] - r2[k]) / (2.0 * h_eff))
                        .collect())
                } else {
                    one_sided(h)
                }
            }
        }
    }

    /// Recompute the Jacobian (parallel over columns), gradient and scaling.
    fn update_jacobian(&mut self) -> Result<(), LsqError> {
        let columns: Vec<Vec<f64>> = (0..self.n)
            .into_par_iter()
            .map(|i| self.jacobian_column(i))
            .collect::<Result<_, _>>()?;
        self.jacobian_evaluations += 1;
        let m = self.m;
        self.j = DMatrix::from_fn(m, self.n, |row, col| columns[col][row]);
        self.g = (0..self.n).map(|c| dot(&columns[c], &self.r)).collect();
        for (i, col) in columns.iter().enumerate() {
            let width = self.problem.upper[i] - self.problem.lower[i];
            self.d[i] = match self.settings.scaling {
                Scaling::ColumnNorms => {
                    let cn = norm(col);
                    let di = self.d[i].max(cn);
                    if di > 0.0 {
                        di
                    } else {
                        1.0 / self.typical[i]
                    }
                }
                Scaling::BoundWidth => {
                    if width.is_finite() && width > 0.0 {
                        1.0 / width
                    } else {
                        1.0 / self.typical[i]
                    }
                }
            };
        }
        Ok(())
    }

    fn at_lower(&self, i: usize) -> bool {
        self.x[i] <= self.problem.lower[i]
    }

    fn at_upper(&self, i: usize) -> bool {
        self.x[i] >= self.problem.upper[i]
    }

    /// Is parameter `i` held on a bound by the gradient (or fixed)?
    fn blocked(&self, i: usize) -> bool {
        (self.at_lower(i) && self.g[i] >= 0.0) || (self.at_upper(i) && self.g[i] <= 0.0)
    }

    /// Largest cosine between the residual and a free Jacobian column.
    fn gradient_cosine(&self) -> f64 {
        let rn = norm(&self.r);
        if rn == 0.0 {
            return 0.0;
        }
        (0..self.n)
            .filter(|&i| !self.blocked(i))
            .map(|i| {
                let cn = self.j.column(i).norm();
                if cn > 0.0 {
                    self.g[i].abs() / (cn * rn)
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    }

    /// Scaled box for `u = D s`.
    fn scaled_box(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = (0..self.n)
            .map(|i| ((self.problem.lower[i] - self.x[i]) * self.d[i]).min(0.0))
            .collect();
        let hi = (0..self.n)
            .map(|i| ((self.problem.upper[i] - self.x[i]) * self.d[i]).max(0.0))
            .collect();
        (lo, hi)
    }

    /// Scaled Jacobian `J D⁻¹` and gradient `D⁻¹ g`.
    fn scaled_model(&self) -> (DMatrix<f64>, Vec<f64>) {
        let mut ju = self.j.clone();
        for (c, mut col) in ju.column_iter_mut().enumerate() {
            col /= self.d[c];
        }
        let gu = (0..self.n).map(|i| self.g[i] / self.d[i]).collect();
        (ju, gu)
    }

    /// Clip `u` into the box and the trust region, build the trial point
    /// (snapping to a bound where `u` reached it) and the predicted
    /// reduction.
    fn candidate(
        &self,
        mut u: Vec<f64>,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
    ) -> Candidate {
        for i in 0..self.n {
            if !u[i].is_finite() {
                u[i] = 0.0;
            }
            u[i] = u[i].clamp(ulo[i], uhi[i]);
        }
        let un = norm(&u);
        if un > radius {
            let f = radius / un;
            u.iter_mut().for_each(|v| *v *= f);
        }
        let trial: Vec<f64> = (0..self.n)
            .map(|i| {
                let (lo, hi) = (self.problem.lower[i], self.problem.upper[i]);
                if u[i] == uhi[i] && hi.is_finite() && uhi[i] > 0.0 {
                    hi
                } else if u[i] == ulo[i] && lo.is_finite() && ulo[i] < 0.0 {
                    lo
                } else {
                    (self.x[i] + u[i] / self.d[i]).clamp(lo, hi)
                }
            })
            .collect();
        // Predicted reduction of the step actually taken.
        let s_u: Vec<f64> = (0..self.n)
            .map(|i| (trial[i] - self.x[i]) * self.d[i])
            .collect();
        let ju_s = ju * DVector::from_column_slice(&s_u);
        let pred = -(dot(gu, &s_u) + 0.5 * ju_s.norm_squared());
        Candidate { u, trial, pred }
    }

    /// Minimum-norm Gauss-Newton step in the scaled space with the
    /// parameters in `fixed` held at the given scaled values.
    fn gauss_newton(&self, ju: &DMatrix<f64>, fixed: &[Option<f64>]) -> Option<Vec<f64>> {
        let free: Vec<usize> = (0..self.n).filter(|&i| fixed[i].is_none()).collect();
        let mut u = vec![0.0; self.n];
        let mut rhs = DVector::from_column_slice(&self.r);
        for i in 0..self.n {
            if let Some(v) = fixed[i] {
                u[i] = v;
                rhs += ju.column(i) * v;
            }
        }
        if !free.is_empty() {
            let jf = DMatrix::from_fn(self.m, free.len(), |r, c| ju[(r, free[c])]);
            let svd = jf.svd(true, true);
            let smax = svd.singular_values.max();
            if smax.is_nan() || smax <= 0.0 {
                return Some(u);
            }
            let sol = svd.solve(&(-rhs), 1e-12 * smax).ok()?;
            for (c, &i) in free.iter().enumerate() {
                u[i] = sol[c];
            }
        }
        u.iter().all(|v| v.is_finite()).then_some(u)
    }

    /// Projected steepest-descent (Cauchy) steps in the scaled space: the
    /// one stopped at the first bound and the projected one.
    fn cauchy(
        &self,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
    ) -> [Vec<f64>; 2] {
        let dvec: Vec<f64> = (0..self.n)
            .map(|i| {
                let di = -gu[i];
                if (di < 0.0 && ulo[i] >= 0.0) || (di > 0.0 && uhi[i] <= 0.0) {
                    0.0
                } else {
                    di
                }
            })
            .collect();
        let dd = dot(&dvec, &dvec);
        if dd == 0.0 {
            return [vec![0.0; self.n], vec![0.0; self.n]];
        }
        let curv = (ju * DVector::from_column_slice(&dvec)).norm_squared();
        let t_quad = if curv > 0.0 { dd / curv } else { f64::INFINITY };
        let t_tr = radius / dd.sqrt();
        let t = t_quad.min(t_tr);
        let t_box = (0..self.n)
            .filter_map(|i| {
                if dvec[i] > 0.0 {
                    Some(uhi[i] / dvec[i])
                } else if dvec[i] < 0.0 {
                    Some(ulo[i] / dvec[i])
                } else {
                    None
                }
            })
            .fold(f64::INFINITY, f64::min);
        let stopped = dvec.iter().map(|v| v * t.min(t_box)).collect();
        let projected = dvec.iter().map(|v| v * t).collect();
        [stopped, projected]
    }

    /// clarabel's solution of the scaled subproblem, or `None` if it did not
    /// report Solved/AlmostSolved.
    fn clarabel_step(
        &mut self,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
        scale: f64,
    ) -> Result<Option<Vec<f64>>, LsqError> {
        let n = self.n;
        // Variables w = u / scale.
        let h = ju.transpose() * ju;
        let mut p_vals = vec![0.0; n * (n + 1) / 2];
        let mut q: Vec<f64> = gu.iter().map(|g| g * scale).collect();
        let mut k = 0;
        for col in 0..n {
            for row in 0..=col {
                p_vals[k] = h[(row, col)] * scale * scale;
                k += 1;
            }
        }
        let obj_scale = p_vals.iter().chain(&q).fold(0.0_f64, |a, v| a.max(v.abs()));
        if !(obj_scale > 0.0 && obj_scale.is_finite()) {
            return Ok(None);
        }
        p_vals.iter_mut().for_each(|v| *v /= obj_scale);
        q.iter_mut().for_each(|v| *v /= obj_scale);
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(p_vals.len());
        colptr.push(0);
        for col in 0..n {
            for row in 0..=col {
                rowval.push(row);
            }
            colptr.push(rowval.len());
        }
        let p_mat = CscMatrix::new(n, n, colptr, rowval, p_vals);

        // Constraints A w + slack = b, slack in cones.
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut cones = Vec::new();
        let mut row = 0;
        // Fixed parameters: w_i = 0 (zero cone).
        let fixed: Vec<usize> = (0..n)
            .filter(|&i| self.problem.lower[i] == self.problem.upper[i])
            .collect();
        for &i in &fixed {
            ai.push(row);
            aj.push(i);
            av.push(1.0);
            b.push(0.0);
            row += 1;
        }
        if !fixed.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(fixed.len()));
        }
        let mut n_box = 0;
        for i in 0..n {
            if self.problem.lower[i] == self.problem.upper[i] {
                continue;
            }
            if uhi[i].is_finite() {
                ai.push(row);
                aj.push(i);
                av.push(1.0);
                b.push(uhi[i] / scale);
                row += 1;
                n_box += 1;
            }
            if ulo[i].is_finite() {
                ai.push(row);
                aj.push(i);
                av.push(-1.0);
                b.push(-ulo[i] / scale);
                row += 1;
                n_box += 1;
            }
        }
        if n_box > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_box));
        }
        // [radius; w] in the second-order cone: slack = b - A w.
        b.push(radius / scale);
        row += 1;
        for i in 0..n {
            ai.push(row);
            aj.push(i);
            av.push(-1.0);
            b.push(0.0);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(n + 1));
        let a_mat = CscMatrix::new_from_triplets(row, n, ai, aj, av);
        self.qp_solves += 1;

        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings)
            .map_err(|e| LsqError::Qp(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let w = &solver.solution.x;
                if w.iter().all(|v| v.is_finite()) {
                    Ok(Some(w.iter().map(|v| v * scale).collect()))
                } else {
                    Ok(None)
                }
            }
            status => {
                tracing::debug!(
                    ?status,
                    "clarabel did not solve the trust-region subproblem"
                );
                Ok(None)
            }
        }
    }

    /// The best step for the current trust region.
    fn step(&mut self, radius: f64) -> Result<Candidate, LsqError> {
        let (ju, gu) = self.scaled_model();
        let (ulo, uhi) = self.scaled_box();
        let n = self.n;
        let tol = |bound: f64| 1e-12 * bound.abs().max(1e-300);

        // 1. The unconstrained Gauss-Newton step: exact if feasible.
        let free = vec![None; n];
        let gn = self.gauss_newton(&ju, &free);
        let mut scale = radius;
        if let Some(u) = &gn {
            let inside =
                (0..n).all(|i| u[i] <= uhi[i] + tol(uhi[i]) && u[i] >= ulo[i] - tol(ulo[i]));
            let un = norm(u);
            if inside && un <= radius * (1.0 + 1e-12) {
                return Ok(self.candidate(u.clone(), &ju, &gu, &ulo, &uhi, radius));
            }
            if un > 0.0 {
                scale = radius.min(un);
            }
        }

        let mut candidates = Vec::new();
        if let Some(u) = gn {
            candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
        }
        for u in self.cauchy(&ju, &gu, &ulo, &uhi, radius) {
            candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
        }
        // 2. Gauss-Newton with the parameters held by the gradient fixed.
        let held: Vec<Option<f64>> = (0..n).map(|i| self.blocked(i).then_some(0.0)).collect();
        if held.iter().any(|h| h.is_some()) {
            if let Some(u) = self.gauss_newton(&ju, &held) {
                candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
            }
        }
        // 3. clarabel, and its polished version.
        match self.clarabel_step(&ju, &gu, &ulo, &uhi, radius, scale)? {
            Some(u) => {
                let active: Vec<Option<f64>> = (0..n)
                    .map(|i| {
                        let band = 1e-7 * scale;
                        if uhi[i].is_finite() && u[i] >= uhi[i] - band {
                            Some(uhi[i])
                        } else if ulo[i].is_finite() && u[i] <= ulo[i] + band {
                            Some(ulo[i])
                        } else {
                            None
                        }
                    })
                    .collect();
                if let Some(polished) = self.gauss_newton(&ju, &active) {
                    candidates.push(self.candidate(polished, &ju, &gu, &ulo, &uhi, radius));
                }
                // clarabel's point with the active bounds snapped.
                let snapped: Vec<f64> = (0..n).map(|i| active[i].unwrap_or(u[i])).collect();
                candidates.push(self.candidate(snapped, &ju, &gu, &ulo, &uhi, radius));
                candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
            }
            None => self.qp_fallbacks += 1,
        }
        Ok(candidates
            .into_iter()
            .filter(|c| c.pred.is_finite())
            .max_by(|a, b| a.pred.total_cmp(&b.pred))
            .unwrap_or_else(|| self.candidate(vec![0.0; n], &ju, &gu, &ulo, &uhi, radius)))
    }

    fn scaled_norm_x(&self) -> f64 {
        (0..self.n)
            .map(|i| (self.d[i] * self.x[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    fn run(mut self) -> Result<Solution, LsqError> {
        let s = self.settings;
        self.update_jacobian()?;
        let mut radius = s.initial_radius.unwrap_or_else(|| {
            let dx = self.scaled_norm_x();
            if dx > 0.0 {
                100.0 * dx
            } else {
                100.0
            }
        });
        let mut iterations = 0;
        let termination = loop {
            if self.cost == 0.0 {
                break Termination::ZeroResidual;
            }
            if self.gradient_cosine() <= s.gtol {
                break Termination::GradientTolerance;
            }
            if iterations >= s.max_iterations {
                break Termination::MaxIterations;
            }
            let cand = self.step(radius)?;
            if cand.pred.is_nan() || cand.pred <= 0.0 {
                break Termination::NoDescent;
            }
            iterations += 1;
            let step_norm = norm(&cand.u);
            let r_trial = self.eval_raw(&cand.trial)?;
            let cost_trial = if r_trial.iter().all(|v| v.is_finite()) {
                0.5 * dot(&r_trial, &r_trial)
            } else {
                f64::INFINITY
            };
            let ared = self.cost - cost_trial;
            let rho = ared / cand.pred;
            if rho < 0.25 {
                radius = 0.25 * step_norm.min(radius);
            } else if rho > 0.75 && step_norm >= 0.9 * radius {
                radius *= 2.0;
            }
            let cost_small = cand.pred <= s.ftol * self.cost && ared.abs() <= s.ftol * self.cost;
            if rho > 1e-4 {
                self.x = cand.trial;
                self.r = r_trial;
                self.cost = cost_trial;
                self.update_jacobian()?;
                if cost_small && rho <= 2.0 {
                    break Termination::CostTolerance;
                }
                if step_norm <= s.xtol * (self.scaled_norm_x() + s.xtol) {
                    break Termination::StepTolerance;
                }
            } else {
                if cost_small {
                    break Termination::CostTolerance;
                }
                if radius <= s.xtol * self.scaled_norm_x() || radius <= f64::MIN_POSITIVE {
                    break Termination::StepTolerance;
                }
            }
        };
        let at_bound = (0..self.n)
            .map(|i| self.at_lower(i) || self.at_upper(i))
            .collect();
        let jacobian = (0..self.m)
            .map(|row| (0..self.n).map(|c| self.j[(row, c)]).collect())
            .collect();
        Ok(Solution {
            x: self.x,
            cost: self.cost,
            residuals: self.r,
            jacobian,
            gradient: self.g,
            at_bound,
            iterations,
            evaluations: self.evaluations.load(Ordering::Relaxed),
            jacobian_evaluations: self.jacobian_evaluations,
            qp_solves: self.qp_solves,
            qp_fallbacks: self.qp_fallbacks,
            termination,
        })
    }
}

fn check_finite(r: &[f64], p: &[f64]) -> Result<(), LsqError> {
    match r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(LsqError::NonFiniteResidual {
            index,
            value,
            point: p.to_vec(),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Res = Result<Vec<f64>, String>;

    fn rosenbrock(p: &[f64]) -> Res {
        Ok(vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]])
    }

    /// Deterministic pseudo-random numbers in [-1, 1] (an LCG), so the tests
    /// need no random-number crate.
    fn noise(k: usize) -> Vec<f64> {
        let mut state: u64 = 0x2545_F491_4F6C_DD1D;
        (0..k)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn linear_least_squares_matches_nalgebra() {
        let m = 12;
        let e = noise(3 * m + m);
        let a = DMatrix::from_fn(m, 3, |i, j| {
            let t = i as f64 / m as f64;
            [1.0, t, t * t][j] + 0.1 * e[3 * i + j]
        });
        let b = DVector::from_fn(m, |i, _| 2.0 - (i as f64) * 0.3 + 0.5 * e[3 * m + i]);
        let exact = a.clone().svd(true, true).solve(&b, 1e-14).unwrap();
        let (a2, b2) = (a.clone(), b.clone());
        let problem = LeastSquares::unbounded(
            move |p: &[f64]| -> Res {
                let r = &a2 * DVector::from_column_slice(p) - &b2;
                Ok(r.iter().cloned().collect())
            },
            3,
        )
        .unwrap();
        for scheme in [FdScheme::Forward, FdScheme::Central] {
            let sol = TrustRegionSolver::new()
                .with_fd_scheme(scheme)
                .solve(&problem, &[0.0, 0.0, 0.0])
                .unwrap();
            assert!(sol.termination.converged(), "{:?}", sol.termination);
            for k in 0..3 {
                assert!(
                    (sol.x[k] - exact[k]).abs() <= 1e-6 * (1.0 + exact[k].abs()),
                    "{scheme:?}: {:?} vs {exact}",
                    sol.x
                );
            }
            assert!(sol.iterations <= 5, "{}", sol.iterations);
            println!(
                "linear {scheme:?}: {:?} ({} iterations, {} evaluations, {})",
                sol.x, sol.iterations, sol.evaluations, sol.termination
            );
        }
    }

    #[test]
    fn rosenbrock_unbounded() {
        let problem = LeastSquares::unbounded(rosenbrock, 2).unwrap();
        let sol = TrustRegionSolver::new()
            .solve(&problem, &[-1.2, 1.0])
            .unwrap();
        assert!(sol.termination.converged(), "{:?}", sol.termination);
        assert!(
            (sol.x[0] - 1.0).abs() < 1e-8 && (sol.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            sol.x
        );
        assert!(sol.cost < 1e-20);
        assert_eq!(sol.at_bound, vec![false, false]);
        // Evaluations: one per trial, one per Jacobian column per Jacobian,
        // plus the start.
        assert_eq!(
            sol.evaluations,
            1 + sol.iterations + 2 * sol.jacobian_evaluations
        );
        println!(
            "rosenbrock: {:?} in {} iterations, {} evaluations: {}",
            sol.x, sol.iterations, sol.evaluations, sol.termination
        );
    }

    #[test]
    fn rosenbrock_bound_active() {
        // x <= 0.5 puts the minimum on the bound.
        let problem = LeastSquares::new(
            rosenbrock,
            vec![f64::NEG_INFINITY, f64::NEG_INFINITY],
            vec![0.5, f64::INFINITY],
        )
        .unwrap();
        // Independent check: along x = 0.5 a 1-D scan over y; and a coarse
        // 2-D scan of the feasible region finds nothing lower.
        let cost = |x: f64, y: f64| {
            let r = rosenbrock(&[x, y]).unwrap();
            0.5 * (r[0] * r[0] + r[1] * r[1])
        };
        let (mut y_best, mut c_best) = (0.0, f64::INFINITY);
        for k in 0..=200_000 {
            let y = -1.0 + 2.0 * k as f64 / 200_000.0;
            let c = cost(0.5, y);
            if c < c_best {
                (y_best, c_best) = (y, c);
            }
        }
        assert!((y_best - 0.25).abs() < 2e-5);
        for ix in 0..=300 {
            for iy in 0..=300 {
                let x = -2.0 + 2.5 * ix as f64 / 300.0;
                let y = -1.0 + 5.0 * iy as f64 / 300.0;
                assert!(cost(x, y) >= c_best - 1e-12);
            }
        }
        for solver in [
            TrustRegionSolver::new(),
            TrustRegionSolver::new().with_scaling(Scaling::BoundWidth),
        ] {
            let sol = solver.solve(&problem, &[-1.2, 1.0]).unwrap();
            assert!(sol.termination.converged(), "{:?}", sol.termination);
            assert_eq!(sol.x[0], 0.5, "{:?}", sol.x);
            assert!((sol.x[1] - y_best).abs() < 2e-5, "{:?}", sol.x);
            assert!((sol.x[1] - 0.25).abs() < 1e-9, "{:?}", sol.x);
            assert!((sol.cost - 0.125).abs() < 1e-12 && sol.cost <= c_best + 1e-15);
            assert_eq!(sol.at_bound, vec![true, false]);
            assert!(sol.qp_solves > 0, "clarabel was never needed");
            let cov = sol.covariance().unwrap();
            assert_eq!(cov.at_bound, vec![true, false]);
            println!(
                "rosenbrock x<=0.5: {:?} cost {} in {} iterations ({} QP solves, {} fallbacks): {}",
                sol.x, sol.cost, sol.iterations, sol.qp_solves, sol.qp_fallbacks, sol.termination
            );
        }
    }

    fn exp_data(a: f64, b: f64, sigma: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
        let e = noise(t.len());
        let y = t
            .iter()
            .zip(&e)
            .map(|(t, e)| a * (-b * t).exp() + sigma * e)
            .collect();
        (t, y)
    }

    fn exp_problem(t: Vec<f64>, y: Vec<f64>) -> LeastSquares<impl Fn(&[f64]) -> Res + Sync> {
        LeastSquares::new(
            move |p: &[f64]| -> Res {
                Ok(t.iter()
                    .zip(&y)
                    .map(|(t, y)| p[0] * (-p[1] * t).exp() - y)
                    .collect())
            },
            vec![0.0, 0.0],
            vec![100.0, 50.0],
        )
        .unwrap()
    }

    #[test]
    fn exponential_fit_noiseless_and_noise_scaling() {
        let (a, b) = (2.5, 1.3);
        let (t, y) = exp_data(a, b, 0.0);
        let sol = TrustRegionSolver::new()
            .solve(&exp_problem(t, y), &[1.0, 0.5])
            .unwrap();
        assert!(sol.termination.converged());
        assert!(
            (sol.x[0] - a).abs() < 1e-8 && (sol.x[1] - b).abs() < 1e-8,
            "{:?}",
            sol.x
        );
        println!("exp noiseless: {:?}: {}", sol.x, sol.termination);

        let mut errors = Vec::new();
        for sigma in [0.01, 0.02] {
            let (t, y) = exp_data(a, b, sigma);
            let sol = TrustRegionSolver::new()
                .solve(&exp_problem(t, y), &[1.0, 0.5])
                .unwrap();
            assert!(sol.termination.converged());
            let cov = sol.covariance().unwrap();
            assert!(!cov.near_singular);
            assert_eq!(cov.dof, 38);
            let se = cov.std_errors.clone().unwrap();
            // The estimate is within a few standard errors of the truth.
            assert!((sol.x[0] - a).abs() < 5.0 * se[0] && (sol.x[1] - b).abs() < 5.0 * se[1]);
            assert!(cov.correlation[0][1] > 0.0 && cov.correlation[0][1] < 1.0);
            println!("exp sigma {sigma}: x = {:?}, se = {se:?}", sol.x);
            errors.push(se);
        }
        for (se1, se2) in errors[0].iter().zip(&errors[1]) {
            let ratio = se2 / se1;
            assert!((ratio - 2.0).abs() < 0.1, "ratio {ratio}");
        }
    }

    #[test]
    fn far_starts_converge() {
        let (a, b) = (2.5, 1.3);
        let (t, y) = exp_data(a, b, 0.0);
        let problem = exp_problem(t, y);
        for start in [[90.0, 40.0], [0.01, 0.0], [100.0, 0.001]] {
            let sol = TrustRegionSolver::new().solve(&problem, &start).unwrap();
            assert!(
                sol.termination.converged(),
                "{start:?}: {:?}",
                sol.termination
            );
            assert!(
                (sol.x[0] - a).abs() < 1e-7 && (sol.x[1] - b).abs() < 1e-7,
                "{start:?} -> {:?}",
                sol.x
            );
            println!(
                "exp from {start:?}: {:?} in {} iterations",
                sol.x, sol.iterations
            );
        }
        let ros = LeastSquares::unbounded(rosenbrock, 2).unwrap();
        let sol = TrustRegionSolver::new()
            .with_max_iterations(500)
            .unwrap()
            .solve(&ros, &[-50.0, 300.0])
            .unwrap();
        assert!(
            (sol.x[0] - 1.0).abs() < 1e-8 && (sol.x[1] - 1.0).abs() < 1e-8,
            "{:?}",
            sol.x
        );
        println!(
            "rosenbrock from (-50, 300): {:?} in {} iterations",
            sol.x, sol.iterations
        );
    }

    #[test]
    fn non_identifiable_sum_is_flagged() {
        // y = (a + b) t: only a + b is determined.
        let t: Vec<f64> = (1..=10).map(|i| i as f64).collect();
        let e = noise(t.len());
        let y: Vec<f64> = t.iter().zip(&e).map(|(t, e)| 3.0 * t + 0.01 * e).collect();
        let problem = LeastSquares::unbounded(
            move |p: &[f64]| -> Res {
                Ok(t.iter()
                    .zip(&y)
                    .map(|(t, y)| (p[0] + p[1]) * t - y)
                    .collect())
            },
            2,
        )
        .unwrap();
        let sol = TrustRegionSolver::new()
            .solve(&problem, &[1.0, 1.0])
            .unwrap();
        assert!(sol.termination.converged());
        assert!((sol.x[0] + sol.x[1] - 3.0).abs() < 1e-3, "{:?}", sol.x);
        let cov = sol.covariance().unwrap();
        assert!(cov.near_singular);
        assert!(cov.rank < 2);
        assert_eq!(cov.identifiable, vec![false, false]);
        let se = cov.std_errors.as_ref().unwrap();
        assert!(se.iter().all(|v| v.is_finite()));
        assert!(cov.correlation.iter().flatten().all(|v| v.is_finite()));
        assert!(cov.condition_number > 1e10);
        println!(
            "non-identifiable: x = {:?}, cond = {:e}, rank {}, se = {se:?}",
            sol.x, cov.condition_number, cov.rank
        );
    }

    #[test]
    fn covariance_by_hand() {
        // J = [[1, 0], [0, 2], [0, 0]], r = [1, 1, 1]: s² = 3 / 1 = 3,
        // (JᵀJ)⁻¹ = diag(1, 1/4): se = [sqrt 3, sqrt 3 / 2].
        let j = vec![vec![1.0, 0.0], vec![0.0, 2.0], vec![0.0, 0.0]];
        let c = covariance(&j, &[1.0, 1.0, 1.0], 2).unwrap();
        let se = c.std_errors.unwrap();
        assert!((se[0] - 3f64.sqrt()).abs() < 1e-14 && (se[1] - 3f64.sqrt() / 2.0).abs() < 1e-14);
        assert!((c.condition_number - 4.0).abs() < 1e-12);
        assert!(!c.near_singular);
        assert_eq!(c.correlation[0][1], 0.0);
        // m == n: s² undefined.
        let c = covariance(&j[..2], &[1.0, 1.0], 2).unwrap();
        assert!(c.s2.is_none() && c.std_errors.is_none());
        // Zero column: flagged, no NaNs.
        let z = vec![vec![1.0, 0.0], vec![2.0, 0.0], vec![3.0, 0.0]];
        let c = covariance(&z, &[0.1, 0.2, 0.3], 2).unwrap();
        assert!(c.near_singular && c.rank == 1 && c.condition_number.is_infinite());
        assert_eq!(c.identifiable, vec![true, false]);
        assert!(c.std_errors.unwrap().iter().all(|v| v.is_finite()));
        assert!(covariance(&z, &[0.1, 0.2], 2).is_err());
        assert!(covariance(&z, &[0.1, 0.2, 0.3], 3).is_err());
    }

    #[test]
    fn fixed_parameter_and_fd_at_bounds() {
        // Parameter 1 fixed; parameter 0 starts on its upper bound, so the
        // finite difference must step inward.
        let problem = LeastSquares::new(
            |p: &[f64]| -> Res { Ok(vec![p[0] - 3.0, p[1] - 5.0, p[0] * p[1] - 2.0]) },
            vec![0.0, 2.0],
            vec![1.0, 2.0],
        )
        .unwrap();
        for scheme in [FdScheme::Forward, FdScheme::Central] {
            let sol = TrustRegionSolver::new()
                .with_fd_scheme(scheme)
                .solve(&problem, &[1.0, 2.0])
                .unwrap();
            // cost(x0) = 0.5[(x0-3)² + 9 + (2 x0 - 2)²] is decreasing on
            // [0, 1]? derivative (x0 - 3) + 4 (x0 - 1) = 5 x0 - 7 < 0: yes,
            // so the minimum is on the bound x0 = 1.
            assert_eq!(sol.x, vec![1.0, 2.0]);
            assert_eq!(sol.at_bound, vec![true, true]);
            assert!((sol.jacobian[2][0] - 2.0).abs() < 1e-6);
            assert_eq!(sol.jacobian[0][1], 0.0);
        }
    }

    #[derive(Debug, thiserror::Error)]
    #[error("model diverged")]
    struct Diverged;

    #[test]
    fn errors_read_as_advice() {
        let ok = |p: &[f64]| -> Res { Ok(vec![p[0]]) };
        let e = LeastSquares::new(ok, vec![0.0, 2.0], vec![1.0, 1.0]).unwrap_err();
        assert!(matches!(e, LsqError::BadBounds { index: 1, .. }), "{e}");
        assert!(e.to_string().contains("parameter 1"));
        assert!(matches!(
            LeastSquares::new(ok, vec![0.0], vec![1.0, 2.0]),
            Err(LsqError::BoundLength { .. })
        ));
        assert!(matches!(
            LeastSquares::new(ok, vec![f64::NAN], vec![1.0]),
            Err(LsqError::NanBound { index: 0 })
        ));

        let problem = LeastSquares::new(ok, vec![0.0], vec![1.0]).unwrap();
        let e = TrustRegionSolver::new()
            .solve(&problem, &[2.0])
            .unwrap_err();
        assert!(matches!(e, LsqError::StartOutsideBounds { index: 0, .. }));
        assert!(e.to_string().contains("inside the box"), "{e}");
        assert!(matches!(
            TrustRegionSolver::new().solve(&problem, &[0.5, 0.5]),
            Err(LsqError::StartLength { .. })
        ));

        let failing = LeastSquares::unbounded(
            |p: &[f64]| -> Result<Vec<f64>, Diverged> {
                if p[0] > 1.0 {
                    Err(Diverged)
                } else {
                    Ok(vec![p[0] - 5.0])
                }
            },
            1,
        )
        .unwrap();
        let e = TrustRegionSolver::new()
            .solve(&failing, &[0.0])
            .unwrap_err();
        assert!(matches!(e, LsqError::Residual { .. }), "{e}");
        assert!(e.to_string().contains("model diverged"));
        assert!(std::error::Error::source(&e).is_some());

        let nan = LeastSquares::unbounded(|_: &[f64]| -> Res { Ok(vec![f64::NAN]) }, 1).unwrap();
        assert!(matches!(
            TrustRegionSolver::new().solve(&nan, &[0.0]),
            Err(LsqError::NonFiniteResidual { .. })
        ));

        assert!(TrustRegionSolver::new().with_max_iterations(0).is_err());
        assert!(TrustRegionSolver::new()
            .with_tolerances(-1.0, 1e-8, 1e-8)
            .is_err());
        assert!(TrustRegionSolver::new()
            .with_tolerances(0.0, 0.0, 0.0)
            .is_err());
        assert!(TrustRegionSolver::new().with_initial_radius(0.0).is_err());
        assert!(TrustRegionSolver::new().with_fd_step(f64::NAN).is_err());
        assert!(TrustRegionSolver::new().with_fd_step(1e-7).is_ok());
    }

    #[test]
    fn non_finite_trial_points_are_rejected_not_fatal() {
        // r = atan(x - 1), NaN for x > 2. From x = -2 the Gauss-Newton step
        // overshoots to x = 10.5, into the NaN region: the step must be
        // rejected and the radius shrunk, not the solve aborted.
        let problem = LeastSquares::unbounded(
            |p: &[f64]| -> Res {
                if p[0] > 2.0 {
                    Ok(vec![f64::NAN])
                } else {
                    Ok(vec![(p[0] - 1.0).atan()])
                }
            },
            1,
        )
        .unwrap();
        let sol = TrustRegionSolver::new()
            .with_initial_radius(1e6)
            .unwrap()
            .solve(&problem, &[-2.0])
            .unwrap();
        assert!(sol.termination.converged());
        assert!((sol.x[0] - 1.0).abs() < 1e-8, "{:?}", sol.x);
    }

    #[test]
    fn clarabel_subproblem_solves_bounded_qp() {
        // Run one step on a problem whose Gauss-Newton step leaves the box,
        // so clarabel must be used, and check the step against the known
        // answer: r = p - (3, -3) in the box [0, 1]²: from (0.5, 0.5) the
        // best step with a large radius goes to (1, 0).
        let problem = LeastSquares::new(
            |p: &[f64]| -> Res { Ok(vec![p[0] - 3.0, p[1] + 3.0]) },
            vec![0.0, 0.0],
            vec![1.0, 1.0],
        )
        .unwrap();
        let solver = TrustRegionSolver::new();
        let mut run = Run::new(&solver, &problem, &[0.5, 0.5]).unwrap();
        run.update_jacobian().unwrap();
        let (ju, gu) = run.scaled_model();
        let (ulo, uhi) = run.scaled_box();
        let u = run
            .clarabel_step(&ju, &gu, &ulo, &uhi, 100.0, 1.0)
            .unwrap()
            .expect("clarabel solved");
        let d = &run.d;
        assert!(
            (u[0] / d[0] - 0.5).abs() < 1e-6 && (u[1] / d[1] + 0.5).abs() < 1e-6,
            "{u:?}"
        );
        // With a small trust region (and JᵀJ = I) the step is on the sphere,
        // along -g = (2.5, -3.5).
        let u = run
            .clarabel_step(&ju, &gu, &ulo, &uhi, 0.1, 0.1)
            .unwrap()
            .unwrap();
        assert!((norm(&u) - 0.1).abs() < 1e-6);
        assert!(
            (3.5 * u[0] + 2.5 * u[1]).abs() < 1e-6 && u[0] > 0.0,
            "{u:?}"
        );
        let sol = solver.solve(&problem, &[0.5, 0.5]).unwrap();
        assert_eq!(sol.x, vec![1.0, 0.0]);
        assert!(sol.termination.converged());
    }
}
