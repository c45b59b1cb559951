//! The integrator: our own, because no Rust ODE crate locates events on its dense output
//! without allocating. (Interface pinned here; methods in submodules.)
//!
//! A [`Problem`] (system, events, span, initial state) is a value, and so is a [`Solver`] (a
//! method and its validated [`Settings`]); the two methods share one adaptive driver:
//!
//! * [`Method::Dopri5`]: Dormand–Prince 5(4), FSAL, Hairer's PI step control, Shampine's
//!   4th-order dense output (`dopri5.rs`);
//! * [`Method::Rodas4`]: Hairer & Wanner's L-stable, stiffly accurate Rosenbrock method
//!   RODAS 4(3) with its own 3rd-order dense output and an analytic Jacobian (`rodas4.rs`).
//!
//! Everything lives on the stack: states are `SVector<f64, N>`, the Rosenbrock matrix is an
//! `SMatrix<f64, N, N>` factorised by a small fixed-size LU (`lu.rs`), and the event root finder
//! (`roots.rs`) evaluates the dense output in place. Nothing allocates per step, nor in a whole
//! stroke without a trajectory (checked by `crates/model/tests/no_alloc.rs`).
//!
//! # Which method where (the stroke's `MethodChoice::Auto`)
//!
//! Every mode starts with DOPRI5; where its stiffness test fires the segment ends and the mode
//! goes on with Rodas4; a DOPRI5 segment still running after 3000 steps is redone with Rodas4.
//! The measurements behind this choice and every other figure of the hot path are in
//! `docs/performance.md`.
//!
//! A solve integrates one *segment*: from `t0` to `t_end` or to the first event, whichever comes
//! first. Events are located on the dense output to (about) machine precision in t, so the stop
//! time and state are smooth functions of the model parameters (never snapped to a step end).

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

mod dopri5;
mod driver;
mod lu;
mod rodas4;
mod roots;
#[cfg(test)]
mod test_problems;
#[cfg(test)]
mod tests;

/// Most event functions one segment watches.
pub const MAX_EVENTS: usize = 4;

/// dy/dt = f(t, y) with its analytic Jacobian.
pub trait System<const N: usize> {
    /// f(t, y).
    fn rhs(&self, t: f64, y: &SVector<f64, N>) -> SVector<f64, N>;
    /// df/dy at (t, y). Only the Rosenbrock method calls it.
    fn jacobian(&self, t: f64, y: &SVector<f64, N>) -> SMatrix<f64, N, N>;
    /// f(t, y), with df/dy at (t, y) written to `jac`: both in one pass through the model where
    /// it computes the Jacobian along with f anyway (the Rosenbrock method needs both at each
    /// step's start). Default: `jacobian` then `rhs`.
    fn rhs_and_jacobian(
        &self,
        t: f64,
        y: &SVector<f64, N>,
        jac: &mut SMatrix<f64, N, N>,
    ) -> SVector<f64, N> {
        *jac = self.jacobian(t, y);
        self.rhs(t, y)
    }
    /// df/dt at (t, y) (zero for autonomous systems, the default).
    fn dfdt(&self, _t: f64, _y: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::zeros()
    }
    /// Components `implicit_dim()..N` are quadratures: nothing depends on them (their
    /// Jacobian columns are zero), so Rodas4 factorises only the leading block, and they are
    /// left out of the error norm (as CVODES does by default, `CVodeSetQuadErrCon`): they are
    /// integrated by the same stages, and a system run with or without its quadratures takes
    /// the same steps. Default: none.
    fn implicit_dim(&self) -> usize {
        N
    }
}

/// Event functions g_i(t, y): event i fires where g_i crosses from < 0 to >= 0.
pub trait Events<const N: usize> {
    /// How many of the `MAX_EVENTS` slots are in use.
    fn count(&self) -> usize;
    /// Fill `g[..count()]`.
    fn eval(&self, t: f64, y: &SVector<f64, N>, g: &mut [f64; MAX_EVENTS]);
}

/// No event functions: integrate straight to `t_end`.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoEvents;

impl<const N: usize> Events<N> for NoEvents {
    #[inline]
    fn count(&self) -> usize {
        0
    }
    #[inline]
    fn eval(&self, _t: f64, _y: &SVector<f64, N>, _g: &mut [f64; MAX_EVENTS]) {}
}

/// Which integration method to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Linearly implicit Rosenbrock 4(3), L-stable: for stiff phases (needs `System::jacobian`).
    Rodas4,
    /// Explicit Dormand–Prince 5(4): for non-stiff phases (never calls `System::jacobian`).
    Dopri5,
}

/// Integrator settings. Build with [`Settings::new`] (which validates); [`Solver::new`] validates
/// again, so a struct literal with bad values is reported, not silently used.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Relative tolerance (> 10 machine epsilons, < 1).
    pub rtol: f64,
    /// Absolute tolerance, applied to every component (> 0). The error norm is Hairer's:
    /// RMS over i of err_i / (atol + rtol * max(|y_i|, |y_new_i|)).
    pub atol: f64,
    /// Most steps (accepted + rejected) one [`Solver::solve`] may take (>= 1).
    pub max_steps: usize,
    /// Largest step size (> 0; may be infinite).
    pub h_max: f64,
    /// First step size when the caller passes none (`None`: Hairer's starting-step heuristic).
    pub h_init: Option<f64>,
    /// End the segment early, with [`Segment::stiff`], when the method's stiffness test says
    /// the problem has become stiff (DOPRI5 only), so the caller can go on with Rodas4.
    pub stop_if_stiff: bool,
}

impl Settings {
    /// Validated settings with no fixed initial step (use [`Settings::with_h_init`] for one).
    pub fn new(rtol: f64, atol: f64, max_steps: usize, h_max: f64) -> Result<Self, OdeError> {
        let s = Settings {
            rtol,
            atol,
            max_steps,
            h_max,
            h_init: None,
            stop_if_stiff: false,
        };
        s.validate()?;
        Ok(s)
    }

    /// The same settings with a fixed first step `h_init` (> 0, finite).
    pub fn with_h_init(mut self, h_init: f64) -> Result<Self, OdeError> {
        self.h_init = Some(h_init);
        self.validate()?;
        Ok(self)
    }

    /// Check every field; the error names the offending setting and what it must satisfy.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail
    pub fn validate(&self) -> Result<(), OdeError> {
        let bad = |name, value, requirement| {
            Err(OdeError::InvalidSetting {
                name,
                value,
                requirement,
            })
        };
        if !(self.rtol.is_finite() && self.rtol > 10.0 * f64::EPSILON && self.rtol < 1.0) {
            return bad(
                "rtol",
                self.rtol,
                "must lie between 2.2e-15 (ten machine epsilons) and 1",
            );
        }
        if !(self.atol.is_finite() && self.atol > 0.0) {
            return bad("atol", self.atol, "must be positive and finite");
        }
        if self.max_steps == 0 {
            return bad("max_steps", 0.0, "must be at least 1");
        }
        if !(self.h_max > 0.0) {
            return bad("h_max", self.h_max, "must be positive (it may be infinite)");
        }
        if let Some(h) = self.h_init {
            if !(h.is_finite() && h > 0.0) {
                return bad("h_init", h, "must be positive and finite");
            }
        }
        Ok(())
    }
}

impl Default for Settings {
    /// rtol 1e-6, atol 1e-9, 100 000 steps, no step limit, automatic first step.
    fn default() -> Self {
        Settings {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 100_000,
            h_max: f64::INFINITY,
            h_init: None,
            stop_if_stiff: false,
        }
    }
}

/// Work counters, accumulated across calls (pass the same `&mut Stats` to each segment).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error test failed, or a non-finite value or singular matrix forced a
    /// smaller step).
    pub rejected: usize,
    /// Evaluations of `System::rhs`.
    pub rhs_evals: usize,
    /// Evaluations of `System::jacobian`.
    pub jac_evals: usize,
    /// LU factorisations of the Rosenbrock matrix.
    pub lu_decomps: usize,
}

/// Where one [`Solver::solve`] stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment<const N: usize> {
    /// Stop time: `t_end`, or the located event time.
    pub t: f64,
    /// State at `t` (at an event: the dense-output value there).
    pub y: SVector<f64, N>,
    /// The event that stopped the segment (index into the `Events` slots), if any.
    pub event: Option<usize>,
    /// A good first step for the next segment (pass it to [`Problem::with_h0`]).
    pub h_next: f64,
    /// The segment ended early because it became stiff (see [`Settings::stop_if_stiff`]).
    pub stiff: bool,
}

/// Which computed quantity turned out non-finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// The state (initial, or a step's result).
    State,
    /// `System::rhs`.
    Rhs,
    /// `System::dfdt`.
    DfDt,
}

impl std::fmt::Display for Quantity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Quantity::State => "state",
            Quantity::Rhs => "right-hand side",
            Quantity::DfDt => "time derivative df/dt",
        })
    }
}

/// Why an integration failed. The messages say what to change.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum OdeError {
    #[error("invalid solver setting {name} = {value}: it {requirement}; fix solver.{name}")]
    InvalidSetting {
        name: &'static str,
        value: f64,
        requirement: &'static str,
    },
    #[error(
        "invalid integration interval from t0 = {t0} s to t_end = {t_end} s: both must be \
         finite and t_end >= t0 (the integrator only steps forward in time)"
    )]
    InvalidInterval { t0: f64, t_end: f64 },
    #[error(
        "step budget exhausted: {steps} steps taken and t = {t} s reached, short of \
         t_end = {t_end} s; raise solver.max_steps or loosen solver.rtol (if the model is stiff \
         there, use the Rodas4 method)"
    )]
    StepBudget { steps: usize, t: f64, t_end: f64 },
    #[error(
        "step size underflow at t = {t} s (h = {h:e} s): the solution is not smooth there; \
         check the model for a discontinuity or singularity near that time, or loosen \
         solver.atol if a component hovers near zero"
    )]
    StepSizeUnderflow { t: f64, h: f64 },
    #[error(
        "non-finite {quantity} in component {index} at t = {t} s, and shorter steps did not \
         help; check the model equations near that state (division by zero, sqrt or log of a \
         negative number, a pressure or volume reaching zero)"
    )]
    NonFinite {
        quantity: Quantity,
        index: usize,
        t: f64,
    },
    #[error(
        "non-finite Jacobian entry ({row}, {col}) at t = {t} s; check System::jacobian near \
         that state"
    )]
    NonFiniteJacobian { row: usize, col: usize, t: f64 },
    #[error(
        "the Rosenbrock matrix I/(h gamma) - J is singular at t = {t} s even with much shorter \
         steps; check System::jacobian there (a row of NaN or inf?), or use the Dopri5 method"
    )]
    SingularMatrix { t: f64 },
}

/// An initial value problem for one segment: the system, the events that may end it early,
/// and the span from `(t0, y0)` to `t_end`. Build with [`Problem::new`] (which validates), then
/// [`Problem::with_events`] and [`Problem::with_h0`].
pub struct Problem<'a, const N: usize, S, E = NoEvents> {
    sys: &'a S,
    events: &'a E,
    t0: f64,
    y0: SVector<f64, N>,
    t_end: f64,
    h0: Option<f64>,
}

impl<'a, const N: usize, S: System<N>> Problem<'a, N, S> {
    /// `sys` from `(t0, y0)` to `t_end`, without events. Both times must be finite with
    /// `t_end >= t0` (the integrator only steps forward), and `y0` finite.
    pub fn new(sys: &'a S, t0: f64, y0: SVector<f64, N>, t_end: f64) -> Result<Self, OdeError> {
        #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN must fail
        if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
            return Err(OdeError::InvalidInterval { t0, t_end });
        }
        if let Some(index) = driver::first_nonfinite(&y0) {
            let quantity = Quantity::State;
            return Err(OdeError::NonFinite {
                quantity,
                index,
                t: t0,
            });
        }
        let (events, h0) = (&NoEvents, None);
        Ok(Problem {
            sys,
            events,
            t0,
            y0,
            t_end,
            h0,
        })
    }
}

impl<'a, const N: usize, S: System<N>, E: Events<N>> Problem<'a, N, S, E> {
    /// The same problem, ended early by the first event of `events`.
    pub fn with_events<F: Events<N>>(self, events: &'a F) -> Problem<'a, N, S, F> {
        let Problem {
            sys,
            t0,
            y0,
            t_end,
            h0,
            ..
        } = self;
        Problem {
            sys,
            events,
            t0,
            y0,
            t_end,
            h0,
        }
    }

    /// The same problem with a first step size `h0` (> 0, finite; e.g. the previous segment's
    /// [`Segment::h_next`]). Without one the solver falls back to [`Settings::h_init`], then
    /// to Hairer's starting-step heuristic.
    pub fn with_h0(mut self, h0: f64) -> Result<Self, OdeError> {
        if !(h0.is_finite() && h0 > 0.0) {
            let requirement = "must be positive and finite";
            return Err(OdeError::InvalidSetting {
                name: "h0",
                value: h0,
                requirement,
            });
        }
        self.h0 = Some(h0);
        Ok(self)
    }
}

/// A solver: a method with its validated settings. One value solves any number of problems.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solver {
    method: Method,
    settings: Settings,
}

impl Solver {
    /// `method` with `settings`, validated (a struct literal with bad values is reported here).
    pub fn new(method: Method, settings: Settings) -> Result<Self, OdeError> {
        settings.validate()?;
        Ok(Solver { method, settings })
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Integrate `problem` to its `t_end` or to its first event, whichever comes first.
    ///
    /// * `stats`: counters, added to (not reset).
    /// * `observer(t, y)`: called after every accepted step, at its end, including the last
    ///   step that lands on `t_end`; not for the step in which an event fires (the event point
    ///   is returned instead, for the caller to handle), and not at `t0`.
    ///
    /// Event i fires in a step from t_a to t_b when g_i(t_a) < 0 and g_i(t_b) >= 0 (so a g that
    /// starts at exactly 0 and goes negative does not fire). The crossing is located on the
    /// dense output by a bracketing (Anderson–Björck) root finder to about machine precision in
    /// t (well within 1e-12 s); if several events fire in one step the earliest is reported.
    /// The returned time is the bracket end where g_i >= 0, so a restart from it does not fire
    /// again.
    pub fn solve<const N: usize, S, E, O>(
        &self,
        problem: &Problem<'_, N, S, E>,
        stats: &mut Stats,
        observer: O,
    ) -> Result<Segment<N>, OdeError>
    where
        S: System<N>,
        E: Events<N>,
        O: FnMut(f64, &SVector<f64, N>),
    {
        let s = &self.settings;
        match self.method {
            Method::Dopri5 => driver::run(&mut dopri5::Dopri5::new(), problem, s, stats, observer),
            Method::Rodas4 => driver::run(&mut rodas4::Rodas4::new(), problem, s, stats, observer),
        }
    }
}
