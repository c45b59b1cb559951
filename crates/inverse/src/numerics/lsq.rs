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

mod covariance;
mod iteration;

pub use covariance::{covariance, Covariance};
use iteration::*;

use nalgebra::DMatrix;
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

#[cfg(test)]
mod tests;
