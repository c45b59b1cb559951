//! The adaptive driver shared by both methods: step-size loop, error test, non-finite and
//! singular-matrix recovery, events, budget.

use nalgebra::SVector;

use super::roots::find_crossing;
use super::{Events, OdeError, Problem, Quantity, Segment, Settings, Stats, System, MAX_EVENTS};

/// A non-finite value met while computing: what and which component.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Bad {
    Value(Quantity, usize),
    Jacobian(usize, usize),
}

/// Outcome of one step attempt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Trial {
    /// The step was computed; `err` is its error norm (accept when <= 1).
    Done { err: f64 },
    /// A stage produced a non-finite value: retry with a much shorter step.
    NonFinite(Bad),
    /// The Rosenbrock matrix could not be factorised: retry with a shorter step.
    Singular,
}

/// One method: its stages, error estimate, dense output and step-size controller.
///
/// Life cycle: `start(t0, y0)`; then repeatedly `attempt(t, y, h)` until its error test passes
/// (`on_reject` between attempts); then the dense output over the attempted step is valid until
/// `advance(t_new)` prepares the next step from `y_new` (and may fail, in which case the step is
/// rejected and `start(t, y)` is run again).
pub(crate) trait Stepper<const N: usize> {
    /// Classical order of the propagated solution (for the starting-step heuristic).
    const ORDER: i32;

    /// Evaluate at (t, y) what the next step needs: f (and J, df/dt for Rosenbrock).
    fn start<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        stats: &mut Stats,
    ) -> Result<(), Bad>;

    /// f(t, y) from the last `start`/`advance`.
    fn f0(&self) -> &SVector<f64, N>;

    /// Try a step of size h from (t, y).
    #[allow(clippy::too_many_arguments)]
    fn attempt<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h: f64,
        rtol: f64,
        atol: f64,
        stats: &mut Stats,
    ) -> Trial;

    /// The solution at the end of the last attempted step.
    fn y_new(&self) -> &SVector<f64, N>;

    /// Dense output at t_old + theta h over the last attempted step, theta in [0, 1].
    fn dense(&self, theta: f64) -> SVector<f64, N>;

    /// Prepare a step from (t_new, y_new()).
    fn advance<S: System<N>>(&mut self, sys: &S, t_new: f64, stats: &mut Stats) -> Result<(), Bad>;

    /// Next step size after an accepted step of size h with error norm err (before the h_max
    /// clamp and the after-rejection limit).
    fn h_accepted(&mut self, h: f64, err: f64) -> f64;

    /// Next step size after a rejected step of size h with error norm err > 1.
    fn h_rejected(&mut self, h: f64, err: f64) -> f64;

    /// Called once per accepted step: whether the method now finds the problem stiff (its
    /// steps held at its stability boundary rather than by accuracy). Default: never.
    fn accepted_is_stiff(&mut self) -> bool {
        false
    }
}

/// Whether every entry is finite (its exponent bits are not all ones). An integer OR
/// reduction without early exit, so that it vectorises (a `position` scan does not).
#[inline]
pub(crate) fn all_finite(v: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    let mut bad = 0u64;
    for x in v {
        bad |= ((x.to_bits() & EXP) == EXP) as u64;
    }
    bad == 0
}

/// Index of the first non-finite component.
#[inline]
pub(crate) fn first_nonfinite<const N: usize>(v: &SVector<f64, N>) -> Option<usize> {
    if all_finite(v.as_slice()) {
        return None;
    }
    v.iter().position(|x| !x.is_finite())
}

/// `Err(Bad::Value(q, i))` for the first non-finite component i of v.
#[inline]
pub(crate) fn check<const N: usize>(v: &SVector<f64, N>, q: Quantity) -> Result<(), Bad> {
    match first_nonfinite(v) {
        None => Ok(()),
        Some(i) => Err(Bad::Value(q, i)),
    }
}

/// Hairer's error norm over the leading `m` components (the others are quadratures, see
/// [`System::implicit_dim`]): RMS of e_i / (atol + rtol max(|y_i|, |y_new_i|)), i < m.
#[inline]
pub(crate) fn error_norm<const N: usize>(
    e: &SVector<f64, N>,
    y: &SVector<f64, N>,
    y_new: &SVector<f64, N>,
    rtol: f64,
    atol: f64,
    m: usize,
) -> f64 {
    let m = m.min(N);
    if m == 0 {
        return 0.0;
    }
    let mut s = 0.0;
    for i in 0..m {
        let sk = atol + rtol * y[i].abs().max(y_new[i].abs());
        let r = e[i] / sk;
        s += r * r;
    }
    (s / m as f64).sqrt()
}

/// Hairer's starting step (HINIT of DOPRI5, Hairer, Nørsett & Wanner I, Sec. II.4): a step
/// making an explicit Euler step's local error about 0.01 in the error norm, for a method of
/// order `order`, measured over the leading `implicit_dim()` components like the error norm.
/// Costs one evaluation of f.
#[allow(clippy::too_many_arguments)]
pub(crate) fn initial_step<const N: usize, S: System<N>>(
    sys: &S,
    t: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    order: i32,
    h_max: f64,
    settings: &Settings,
    stats: &mut Stats,
) -> f64 {
    let (rtol, atol) = (settings.rtol, settings.atol);
    let m = sys.implicit_dim().min(N);
    let mut dnf = 0.0;
    let mut dny = 0.0;
    for i in 0..m {
        let sk = atol + rtol * y[i].abs();
        dnf += (f0[i] / sk).powi(2);
        dny += (y[i] / sk).powi(2);
    }
    let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
        1e-6
    } else {
        (dny / dnf).sqrt() * 0.01
    };
    h = h.min(h_max);
    // Explicit Euler step, to estimate the second derivative.
    let y1 = y + f0 * h;
    let f1 = sys.rhs(t + h, &y1);
    stats.rhs_evals += 1;
    let mut der2 = 0.0;
    for i in 0..m {
        let sk = atol + rtol * y[i].abs();
        der2 += ((f1[i] - f0[i]) / sk).powi(2);
    }
    let der2 = der2.sqrt() / h;
    if !der2.is_finite() {
        // f blew up at the trial point: keep the cautious first guess.
        return h;
    }
    let der12 = der2.max(dnf.sqrt());
    let h1 = if der12 <= 1e-15 {
        (h * 1e-3).max(1e-6)
    } else {
        (0.01 / der12).powf(1.0 / order as f64)
    };
    (100.0 * h).min(h1).min(h_max)
}

/// Consecutive non-finite or singular retries of one step before giving up.
const MAX_RETRIES: usize = 30;
/// How many attempts back a non-finite value still explains a step-size underflow.
const RECENT: usize = 8;
/// Step reduction after a non-finite stage.
const SHRINK_NONFINITE: f64 = 0.25;
/// Step reduction after a singular Rosenbrock matrix.
const SHRINK_SINGULAR: f64 = 0.5;

/// The adaptive loop (see [`Solver::solve`](super::Solver::solve) for the contract); the
/// problem and the settings were validated when they were built. Comparisons are written
/// `!(x <= y)` on purpose: a NaN must take the failing branch.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub(crate) fn run<const N: usize, M, S, E, O>(
    stepper: &mut M,
    problem: &Problem<'_, N, S, E>,
    settings: &Settings,
    stats: &mut Stats,
    mut observer: O,
) -> Result<Segment<N>, OdeError>
where
    M: Stepper<N>,
    S: System<N>,
    E: Events<N>,
    O: FnMut(f64, &SVector<f64, N>),
{
    let (sys, events) = (problem.sys, problem.events);
    let (t0, y0, t_end, h0) = (problem.t0, problem.y0, problem.t_end, problem.h0);
    let span = t_end - t0;
    let h_max = settings.h_max.min(span);
    if span == 0.0 {
        let h = h0.or(settings.h_init).unwrap_or(1e-6).min(settings.h_max);
        return Ok(Segment::at(t0, y0, h));
    }
    let (mut t, mut y) = (t0, y0);
    stepper.start(sys, t, &y, stats).map_err(|b| bad_at(b, t))?;

    let n_ev = events.count().min(MAX_EVENTS);
    debug_assert!(events.count() <= MAX_EVENTS, "at most MAX_EVENTS events");
    let (mut g_old, mut g_new) = ([0.0; MAX_EVENTS], [0.0; MAX_EVENTS]);
    if n_ev > 0 {
        events.eval(t, &y, &mut g_old);
    }

    let mut h = match h0.or(settings.h_init) {
        Some(h) => h,
        None => initial_step(sys, t, &y, stepper.f0(), M::ORDER, h_max, settings, stats),
    }
    .min(h_max);

    let mut n_steps = 0usize;
    let mut rej = Rejections::default();
    loop {
        if n_steps >= settings.max_steps {
            return Err(OdeError::StepBudget {
                steps: n_steps,
                t,
                t_end,
            });
        }
        // Underflow: h below ~ 1e-14 of the time scale (and of the float spacing at t).
        let h_min = 1e-14 * t.abs().max(span);
        if let Some(e) = rej.give_up(h >= h_min, n_steps, t, h) {
            return Err(e);
        }
        // Stretch the last step to t_end rather than leave a sliver (as in Hairer's codes).
        let h_opt = h;
        let last = t + 1.0001 * h >= t_end;
        if last {
            h = t_end - t;
        }
        n_steps += 1;
        let err = match stepper.attempt(sys, t, &y, h, settings.rtol, settings.atol, stats) {
            Trial::Done { err } => err,
            Trial::NonFinite(b) => {
                rej.retry(stats, Some((b, n_steps)));
                h *= SHRINK_NONFINITE;
                continue;
            }
            Trial::Singular => {
                rej.retry(stats, None);
                h *= SHRINK_SINGULAR;
                continue;
            }
        };
        if !(err <= 1.0) {
            rej.too_large(stats);
            h = stepper.h_rejected(h, err);
            continue;
        }

        // The error test passed.
        let t_new = if last { t_end } else { t + h };
        let mut h_new = stepper.h_accepted(h, err).min(h_max);
        if rej.reject {
            h_new = h_new.min(h);
        }
        if last {
            // A stretched or shortened last step says little about the step to come.
            h_new = h_new.max(h_opt.min(h_max));
        }

        if n_ev > 0 {
            events.eval(t_new, stepper.y_new(), &mut g_new);
            let g = (&g_old, &g_new);
            if let Some(seg) = event_segment(stepper, events, n_ev, (t, h, t_new), g, h_new) {
                stats.steps += 1;
                return Ok(seg);
            }
        }

        if let Err(b) = stepper.advance(sys, t_new, stats) {
            // f or J is non-finite at the new point: reject, restore the old point.
            rej.retry(stats, Some((b, n_steps)));
            h *= SHRINK_NONFINITE;
            stepper.start(sys, t, &y, stats).map_err(|b| bad_at(b, t))?;
            continue;
        }
        stats.steps += 1;
        t = t_new;
        y = *stepper.y_new();
        g_old = g_new;
        observer(t, &y);
        let stiff = stepper.accepted_is_stiff() && settings.stop_if_stiff;
        if last || stiff {
            let mut seg = Segment::at(t, y, h_new);
            seg.stiff = stiff;
            return Ok(seg);
        }
        h = h_new;
        (rej.reject, rej.retries) = (false, 0);
    }
}

impl<const N: usize> Segment<N> {
    /// A segment that stopped at `t` in state `y` on no event, not stiff.
    fn at(t: f64, y: SVector<f64, N>, h_next: f64) -> Self {
        Segment {
            t,
            y,
            event: None,
            h_next,
            stiff: false,
        }
    }
}

/// The error for a non-finite value met at `t`.
fn bad_at(b: Bad, t: f64) -> OdeError {
    match b {
        Bad::Value(quantity, index) => OdeError::NonFinite { quantity, index, t },
        Bad::Jacobian(row, col) => OdeError::NonFiniteJacobian { row, col, t },
    }
}

/// The loop's record of the attempts rejected since the last accepted step.
#[derive(Default)]
struct Rejections {
    /// Whether the step now tried follows a rejection (the next step may then not grow).
    reject: bool,
    /// Consecutive non-finite or singular attempts.
    retries: usize,
    /// The last non-finite value met, and at which attempt: an underflow soon after one is
    /// reported as that non-finite value (the usual cause: a state pushed out of the model's
    /// domain, e.g. a pressure through zero, which shorter steps only approach).
    last_bad: Option<(Bad, usize)>,
}

impl Rejections {
    /// The error to stop with when the step `h` underflowed (`!h_ok`) or the retries ran out.
    fn give_up(&self, h_ok: bool, n_steps: usize, t: f64, h: f64) -> Option<OdeError> {
        if h_ok && self.retries <= MAX_RETRIES {
            return None;
        }
        Some(match self.last_bad {
            Some((b, at)) if n_steps - at <= RECENT => bad_at(b, t),
            _ if self.retries > MAX_RETRIES => OdeError::SingularMatrix { t },
            _ => OdeError::StepSizeUnderflow { t, h },
        })
    }

    /// An attempt whose error estimate failed the test.
    fn too_large(&mut self, stats: &mut Stats) {
        stats.rejected += 1;
        self.reject = true;
    }

    /// A non-finite (`bad`) or singular attempt, to be retried with a shorter step.
    fn retry(&mut self, stats: &mut Stats, bad: Option<(Bad, usize)>) {
        if bad.is_some() {
            self.last_bad = bad;
        }
        self.retries += 1;
        stats.rejected += 1;
        self.reject = true;
    }
}

/// The segment up to the earliest event firing in the step (t, t_new] of length `h`, if one
/// does: the state there from the dense output, `h_next` the step to go on with.
fn event_segment<const N: usize, M: Stepper<N>, E: Events<N>>(
    stepper: &M,
    events: &E,
    n_ev: usize,
    (t, h, t_new): (f64, f64, f64),
    (g_old, g_new): (&[f64; MAX_EVENTS], &[f64; MAX_EVENTS]),
    h_next: f64,
) -> Option<Segment<N>> {
    let (i, t_ev) = locate(stepper, events, n_ev, t, h, t_new, g_old, g_new)?;
    let y_ev = if t_ev >= t_new {
        *stepper.y_new()
    } else {
        stepper.dense(((t_ev - t) / h).clamp(0.0, 1.0))
    };
    let mut seg = Segment::at(t_ev, y_ev, h_next);
    seg.event = Some(i);
    Some(seg)
}

/// The earliest event firing in the step (t, t + h], located on the dense output.
#[allow(clippy::too_many_arguments)]
#[inline]
fn locate<const N: usize, M: Stepper<N>, E: Events<N>>(
    stepper: &M,
    events: &E,
    n_ev: usize,
    t: f64,
    h: f64,
    t_new: f64,
    g_old: &[f64; MAX_EVENTS],
    g_new: &[f64; MAX_EVENTS],
) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    let g_at = |i: usize, s: f64| {
        let mut g = [0.0; MAX_EVENTS];
        events.eval(s, &stepper.dense(((s - t) / h).clamp(0.0, 1.0)), &mut g);
        g[i]
    };
    for i in 0..n_ev {
        let (mut a, mut ga) = (t, g_old[i]);
        if ga == 0.0 && g_new[i] > 0.0 {
            // g starts the step exactly on its zero (a motion started from rest: v = 0) and
            // ends it past. If it dipped below first and crossed back within the step (a table
            // that breaks away and is stopped again before the step's end), that crossing is
            // the event: without this check it was missed, and the motion ran on with the
            // friction of the wrong direction. If it never dipped, it left its zero upwards:
            // no crossing from below, no event (as when the step ends at g > 0 later on).
            match first_dip(|s| g_at(i, s), t, h) {
                Some((s, gs)) => (a, ga) = (s, gs),
                None => continue,
            }
        } else if !(ga < 0.0 && g_new[i] >= 0.0) {
            continue;
        }
        // Search only up to the best time so far when g_i has already crossed there.
        let (mut b, mut gb) = (t_new, g_new[i]);
        if let Some((_, tb)) = best {
            if tb <= a {
                continue; // crosses after the earliest so far
            }
            let g = g_at(i, tb);
            if g < 0.0 {
                continue; // crosses after the earliest so far
            }
            (b, gb) = (tb, g);
        }
        let t_i = find_crossing(|s| g_at(i, s), a, ga, b, gb, 1e-12);
        if best.is_none_or(|(_, tb)| t_i < tb) {
            best = Some((i, t_i));
        }
    }
    best
}

/// The earliest point of the step (t, t + h) where `g`, zero at t, is negative: searched on
/// the dense output at t + h / 2^k from k = 40 up to 1 (a dip just after the start is found
/// however short), then at 5/8, 3/4 and 7/8 of the step; None when there is none.
fn first_dip(g: impl Fn(f64) -> f64, t: f64, h: f64) -> Option<(f64, f64)> {
    (1..=40)
        .rev()
        .map(|k| 0.5f64.powi(k))
        .chain([0.625, 0.75, 0.875])
        .find_map(|theta| {
            let s = t + h * theta;
            let gs = g(s);
            (s > t && gs < 0.0).then_some((s, gs))
        })
}

#[cfg(test)]
pub(crate) mod testing {
    //! Fixed-step runs for order-of-convergence tests.
    use super::super::dopri5::Dopri5;
    use super::super::rodas4::Rodas4;
    use super::super::test_problems::TestProblem;
    use super::super::Method;
    use super::*;

    /// Take `n` steps of size `h` from (t0, y0), ignoring the error test. Returns y(t0 + n h)
    /// and the largest deviation of the dense output at the step midpoints from `exact`.
    pub(crate) fn fixed_steps<const N: usize, M: Stepper<N>, S: System<N>>(
        stepper: &mut M,
        sys: &S,
        t0: f64,
        y0: SVector<f64, N>,
        h: f64,
        n: usize,
        exact: impl Fn(f64) -> SVector<f64, N>,
    ) -> (SVector<f64, N>, f64) {
        let mut stats = Stats::default();
        let mut y = y0;
        stepper.start(sys, t0, &y, &mut stats).unwrap();
        let mut dense_err: f64 = 0.0;
        for k in 0..n {
            let t = t0 + k as f64 * h;
            match stepper.attempt(sys, t, &y, h, 1e-3, 1e-3, &mut stats) {
                Trial::Done { .. } => {}
                other => panic!("fixed step failed: {other:?}"),
            }
            for theta in [0.3, 0.5, 0.8] {
                let e = (stepper.dense(theta) - exact(t + theta * h)).amax();
                dense_err = dense_err.max(e);
            }
            let t_new = t0 + (k + 1) as f64 * h;
            stepper.advance(sys, t_new, &mut stats).unwrap();
            y = *stepper.y_new();
        }
        (y, dense_err)
    }

    /// For each step size in `hs`: the error at `t_end` of fixed steps with a fresh stepper from
    /// `new`, and the largest error of its dense output (the inputs of `observed_orders`).
    pub(crate) fn errors_by_step<const N: usize, M: Stepper<N>, P: TestProblem<N>>(
        new: impl Fn() -> M,
        p: &P,
        hs: &[f64],
        t_end: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut errs = vec![];
        let mut derrs = vec![];
        for &h in hs {
            let n = (t_end / h).round() as usize;
            let (y, de) = fixed_steps(&mut new(), p, 0.0, p.y0(), h, n, |t| p.exact(t));
            errs.push((y - p.exact(t_end)).amax());
            derrs.push(de);
        }
        (errs, derrs)
    }

    /// [`errors_by_step`] for `method`, with a fresh stepper per step size.
    pub(crate) fn errors_by_method<const N: usize, P: TestProblem<N>>(
        method: Method,
        p: &P,
        hs: &[f64],
        t_end: f64,
    ) -> (Vec<f64>, Vec<f64>) {
        match method {
            Method::Dopri5 => errors_by_step(Dopri5::new, p, hs, t_end),
            Method::Rodas4 => errors_by_step(Rodas4::new, p, hs, t_end),
        }
    }
}
