//! One design point evaluated as the optimiser does: the switching point that reaches the
//! target, found by bracketing and Brent's method at each payload ([`Evaluator`]), scored by
//! its air and its limits; and the Nelder-Mead search over (p_PB, V_A, x_R) that calls it.

use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentRoot;
use argmin::solver::neldermead::NelderMead;

use recovol_model::air::{baseline_cycle_air, baseline_stroke_air};
use recovol_model::cycle::Carried;
use recovol_model::params::{Bounds, Design, Params};
use recovol_model::{ModelError, Outcome, SimResult};

use crate::error::InverseError;
use crate::judge::{judge, limit_values, Judge, Point};
use crate::numerics::stats::probability_within;
use crate::uncertainty::interval::{linearise, IntervalOptions, Uncertain};
use crate::uncertainty::stop::Stop;

use super::*;

/// How many coordinates the outer search has: p_PB, V_A and the return switch x_R (each fixed
/// where it is no variable).
pub(super) const AXES: usize = 3;

/// A point of the outer search: (p_PB, V_A, x_R), SI, machine coordinates.
pub(super) type Coords = [f64; AXES];

/// One evaluated (p_PB, V_A, x_R) with its solved switching point.
#[derive(Clone, Debug)]
pub(super) struct Candidate {
    pub(super) precharge_pa: f64,
    pub(super) volume_m3: f64,
    /// The return switch x_R, machine coordinates.
    pub(super) return_switch_at_m: f64,
    /// None when no switching point in the bounds reaches the target.
    pub(super) switch_at_m: Option<f64>,
    /// Per payload point, at the switching point (or the closest bound).
    pub(super) results: Vec<Point>,
    pub(super) air_kg: f64,
    /// Half the spread of x_stop over the payloads, m (0 for one payload).
    pub(super) spread_m: f64,
    pub(super) violation: f64,
    pub(super) cost: f64,
    /// x_stop reached at the earliest and the latest switch (the extremes over payloads);
    /// NaN when the root was found from a warm start.
    pub(super) reach: (f64, f64),
    /// d x_stop / d x_SP near the solution (for warm starts).
    pub(super) slope: f64,
    /// With `--confidence`, at the worst payload (None when not evaluated).
    pub(super) confidence: Option<Confidence>,
}

/// The probability constraint at a candidate, at its worst payload.
#[derive(Clone, Copy, Debug)]
pub(super) struct Confidence {
    /// |x_stop - target| + t σ, m: what the tolerance must cover.
    pub(super) need_m: f64,
    /// P(|x_stop - target| <= tolerance).
    pub(super) probability: f64,
    pub(super) sigma_m: f64,
}

/// The simulations at one switching point.
#[derive(Clone, Debug)]
pub(super) struct Probe {
    pub(super) x_sp: f64,
    /// Centre of x_stop over the payloads minus the target, m.
    pub(super) g: f64,
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) results: Vec<Point>,
}

/// Where the root search stands: a probe on the root, one that misses, or a bracket.
pub(super) enum Solved {
    At(usize),
    Miss(usize),
    Bracket(usize, usize),
}

/// A nearby solution to warm-start the root search from: its switching point, slope, and the
/// steady states of its payloads (to start the cycle iteration from).
#[derive(Clone, Debug)]
pub(super) struct Hint {
    pub(super) x_sp: f64,
    pub(super) slope: f64,
    pub(super) volume_m3: f64,
    pub(super) warm: Vec<Option<Carried>>,
}

impl Hint {
    pub(super) fn of(c: &Candidate) -> Option<Hint> {
        let x_sp = c.switch_at_m.filter(|_| c.slope.is_finite())?;
        Some(Hint {
            x_sp,
            slope: c.slope,
            volume_m3: c.volume_m3,
            warm: c.results.iter().map(Point::warm).collect(),
        })
    }

    /// The steady states for a design with volume `v_a`: A's gas at the same pressure and
    /// temperature, its mass scaled with the volume.
    pub(super) fn warm_for(&self, v_a: f64) -> Vec<Option<Carried>> {
        let ratio = v_a / self.volume_m3;
        self.warm
            .iter()
            .map(|w| {
                w.map(|mut c| {
                    c.m_a_kg *= ratio;
                    c
                })
            })
            .collect()
    }
}

impl Probe {
    /// Its payloads' steady states, to warm-start a neighbouring probe from.
    pub(super) fn warm(&self) -> Vec<Option<Carried>> {
        self.results.iter().map(Point::warm).collect()
    }
}

/// What the outer search minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Objective {
    /// Air per stroke, subject to every limit and the payload tolerance.
    Air,
    /// Spread of x_stop over the payloads, subject to every other limit (the fallback when
    /// no design holds the range within tolerance).
    Spread,
}

impl Candidate {
    pub(super) fn feasible(&self) -> bool {
        self.violation == 0.0 && self.switch_at_m.is_some()
    }
    pub(super) fn coords(&self) -> Coords {
        [self.precharge_pa, self.volume_m3, self.return_switch_at_m]
    }
    /// Deterministic order: cost, then the coordinates.
    pub(super) fn better_than(&self, other: &Candidate) -> bool {
        let [p, v, r] = self.coords();
        let [po, vo, ro] = other.coords();
        (self.cost, p, v, r).partial_cmp(&(other.cost, po, vo, ro))
            == Some(std::cmp::Ordering::Less)
    }
}

/// Penalty floor: every infeasible design costs more than any feasible one (whose cost is air
/// relative to the throttled baseline at the target, below 1 for any design worth having).
pub(super) const PENALTY: f64 = 10.0;

/// Evaluates candidates; counts simulations.
pub(super) struct Evaluator<'a> {
    pub(super) problem: &'a DesignProblem,
    pub(super) design: &'a Design,
    pub(super) payloads: Vec<f64>,
    pub(super) nominal_index: usize,
    pub(super) root_tol: f64,
    pub(super) air_ref: f64,
    pub(super) objective: Objective,
    pub(super) sims: &'a AtomicUsize,
    pub(super) budget: usize,
    /// `--confidence`: (the probability, Student's t at (1 + p) / 2 for the fit's dof).
    pub(super) confidence: Option<(f64, f64)>,
}

/// The keys a design sets: held in x_stop's interval whatever their calibrated values.
pub const DESIGN_KEYS: [&str; 4] = [
    "recovery.precharge",
    "recovery.volume",
    "recovery.switch_at",
    "cycle.return_switch_at",
];

impl<'a> Evaluator<'a> {
    pub(super) fn new(
        problem: &'a DesignProblem,
        design: &'a Design,
        payloads: Vec<f64>,
        opt: &Optimizer,
        objective: Objective,
        sims: &'a AtomicUsize,
    ) -> Self {
        let nominal = problem.payload.nominal();
        let nominal_index = payloads
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - nominal).abs().total_cmp(&(b.1 - nominal).abs()))
            .map(|(i, _)| i)
            .unwrap_or(0);
        let b = &problem.base;
        let travel = (design.target_x_m - b.machine.coordinate_offset_m).max(1e-3);
        // The conventional air over the travel to the target: a scale for the cost.
        let air_ref = match problem.judge {
            Judge::Stroke => baseline_stroke_air(b, travel),
            Judge::Cycle => baseline_cycle_air(b, travel),
        };
        Evaluator {
            problem,
            design,
            payloads,
            nominal_index,
            root_tol: opt.root_tolerance_m,
            air_ref,
            objective,
            sims,
            budget: opt.max_simulations,
            confidence: opt.confidence.and_then(|p| {
                let unc = Uncertain::of(&problem.base, &DESIGN_KEYS)?;
                Some((p, unc.quantile(p).ok()?))
            }),
        }
    }

    /// The probability constraint at a solved candidate: at each payload x_stop's linearised σ
    /// (its sensitivities judged as the design is, warm-started from the payload's steady
    /// state), the worst |x_stop - target| + t σ and probability. None without
    /// `--confidence`, or (a violation) when a sensitivity cannot be had.
    pub(super) fn confidence_at(
        &self,
        x: &Coords,
        x_sp: f64,
        results: &[Point],
    ) -> Option<Confidence> {
        let (_, t) = self.confidence?;
        let d = self.design;
        let mut worst: Option<Confidence> = None;
        for (m, r) in self.payloads.iter().zip(results) {
            let x_stop = r.stroke.x_stop_m?;
            let p = self.params(x, x_sp, *m);
            let unc = Uncertain::of(&p, &DESIGN_KEYS)?;
            let warm = r.warm();
            let eval = |q: &Params| self.run(q, warm.as_ref()).map(|pt| Stop::of(q, &pt.stroke));
            let mut plant = p.clone();
            plant.calibration = None;
            let lin = linearise(
                &plant,
                x_stop,
                &unc,
                IntervalOptions::default().step(),
                &eval,
            )
            .ok()?;
            let (lo, hi) = (d.target_x_m - d.tolerance_m, d.target_x_m + d.tolerance_m);
            let c = Confidence {
                need_m: (x_stop - d.target_x_m).abs() + t * lin.sigma_m,
                probability: probability_within(x_stop, lin.sigma_m, unc.dof, lo, hi),
                sigma_m: lin.sigma_m,
            };
            if worst.is_none_or(|w| c.need_m > w.need_m) {
                worst = Some(c);
            }
        }
        worst
    }

    pub(super) fn params(&self, x: &Coords, x_sp: f64, mass: f64) -> Params {
        let mut p = Settings::inputs(x[0], x[1], x_sp).applied_to(&self.problem.base);
        p.cycle.return_switch_at_m = x[2];
        p.machine.mass_kg = mass;
        p
    }

    /// One design point as judged; `warm`: a neighbouring point's steady state.
    pub(super) fn run(&self, p: &Params, warm: Option<&Carried>) -> Result<Point, InverseError> {
        if self.sims.fetch_add(1, Ordering::Relaxed) >= self.budget {
            return Err(InverseError::Runaway {
                budget: self.budget,
            });
        }
        judge(p, self.problem.judge, warm)
    }

    /// The stop coordinate as a continuous "how far" for the root finder.
    pub(super) fn reach_of(&self, r: &SimResult) -> f64 {
        let b = &self.problem.base;
        match r.outcome {
            Outcome::Stopped => r.x_stop_m.unwrap_or(f64::NAN),
            Outcome::EndOfStroke => {
                b.machine.coordinate_offset_m
                    + b.cylinder.stroke_m
                    + 0.1 * r.impact_velocity_m_s.unwrap_or(0.0)
            }
            Outcome::NoMotion => b.machine.coordinate_offset_m,
        }
    }

    /// Simulate every payload at one switching point, each warm-started from `warm` (the
    /// same payload's steady state at a neighbouring design) or else from the previous payload
    /// of this probe. The warm states come from the same sequence of evaluations whatever the
    /// thread count, so the answer stays deterministic.
    pub(super) fn at_switch(
        &self,
        x: &Coords,
        x_sp: f64,
        warm: &[Option<Carried>],
    ) -> Result<Probe, InverseError> {
        let mut results: Vec<Point> = Vec::with_capacity(self.payloads.len());
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, &m) in self.payloads.iter().enumerate() {
            let start = warm
                .get(i)
                .copied()
                .flatten()
                .or_else(|| results.last().and_then(Point::warm));
            let r = self.run(&self.params(x, x_sp, m), start.as_ref())?;
            let reach = self.reach_of(&r.stroke);
            lo = lo.min(reach);
            hi = hi.max(reach);
            results.push(r);
        }
        Ok(Probe {
            x_sp,
            g: 0.5 * (lo + hi) - self.design.target_x_m,
            lo,
            hi,
            results,
        })
    }

    /// Solve the switching point for (p_PB, V_A, x_R) and score the result. `hint` is a
    /// previous solution nearby (switching point and slope d x_stop / d x_SP) to start from.
    pub(super) fn evaluate(&self, x: Coords, hint: Option<Hint>) -> Candidate {
        match self.try_evaluate(&x, hint) {
            Ok(c) => c,
            // A simulation that fails outright (step budget, ...) is a penalised design.
            Err(_) => Candidate {
                precharge_pa: x[0],
                volume_m3: x[1],
                return_switch_at_m: x[2],
                switch_at_m: None,
                results: Vec::new(),
                air_kg: f64::NAN,
                spread_m: f64::NAN,
                violation: 1.0,
                cost: PENALTY * 2.0,
                reach: (f64::NAN, f64::NAN),
                slope: f64::NAN,
                confidence: None,
            },
        }
    }

    fn try_evaluate(&self, x: &Coords, hint: Option<Hint>) -> Result<Candidate, InverseError> {
        let v_a = x[1];
        let Bounds { lo: s_lo, hi: s_hi } = self.design.switch_at_m;
        let tol = self.root_tol;
        let mut memo: Vec<Probe> = Vec::new();
        let mut reach = (f64::NAN, f64::NAN);
        let mut miss = 0.0;
        // Near a previous solution: a secant step or two usually brackets the root.
        let mut solved = None;
        let seed = hint.as_ref().map_or(Vec::new(), |h| h.warm_for(v_a));
        if let Some(h) = &hint {
            solved = self.bracket_near(x, h, &seed, &mut memo)?;
        }
        if solved.is_none() {
            let warm = nearest(&memo, s_lo).map_or(seed, Probe::warm);
            let p_lo = self.at_switch(x, s_lo, &warm)?;
            let p_hi = self.bracket_top(x, s_lo, s_hi, &p_lo)?;
            reach = (p_lo.lo, p_hi.hi);
            let (g_lo, g_hi) = (p_lo.g, p_hi.g);
            // After any probes of a warm start that did not bracket the root.
            let (i_lo, i_hi) = (memo.len(), memo.len() + 1);
            memo.push(p_lo);
            memo.push(p_hi);
            solved = if g_lo.abs() <= tol {
                Some(Solved::At(i_lo))
            } else if g_hi.abs() <= tol {
                Some(Solved::At(i_hi))
            } else if g_lo > 0.0 {
                // Even the earliest switch carries the table past the target.
                miss = g_lo / self.problem.base.cylinder.stroke_m;
                Some(Solved::Miss(i_lo))
            } else if g_hi < 0.0 {
                // Even the latest switch stops it short.
                miss = -g_hi / self.problem.base.cylinder.stroke_m;
                Some(Solved::Miss(i_hi))
            } else {
                Some(Solved::Bracket(i_lo, i_hi))
            };
        }
        let (index, switch) = match solved {
            Some(Solved::At(i)) => (i, Some(memo[i].x_sp)),
            Some(Solved::Miss(i)) => (i, None),
            Some(Solved::Bracket(i, j)) => {
                let i = self.brent(x, i, j, &mut memo)?;
                let g = memo[i].g;
                if g.abs() <= tol {
                    (i, Some(memo[i].x_sp))
                } else {
                    // Brent closed in on a jump of x_stop (a stroke that stalls on one side
                    // and carries on on the other), not a root: the target is missed here.
                    miss = g.abs() / self.problem.base.cylinder.stroke_m;
                    (i, None)
                }
            }
            None => {
                return Err(bad(
                    "internal: the switching point search ended without a verdict".into(),
                ))
            }
        };
        let slope = local_slope(&memo, index);
        let probe = memo.swap_remove(index);
        let mut cand = Candidate {
            precharge_pa: x[0],
            volume_m3: x[1],
            return_switch_at_m: x[2],
            switch_at_m: switch,
            spread_m: 0.5 * (probe.hi - probe.lo),
            results: probe.results,
            air_kg: 0.0,
            violation: 0.0,
            cost: 0.0,
            reach,
            slope,
            confidence: None,
        };
        cand.air_kg = cand.results[self.nominal_index].air_kg();
        let limits = self.violation(&cand);
        let spread_excess = (cand.spread_m / self.design.tolerance_m - 1.0).max(0.0);
        // The probability constraint, where everything else holds (its sensitivities cost 2 D
        // judgements per payload).
        let mut unsure = 0.0;
        let constrained = self.confidence.is_some() && self.objective == Objective::Air;
        if constrained && miss + limits + spread_excess == 0.0 {
            if let Some(x_sp) = switch {
                cand.confidence = self.confidence_at(x, x_sp, &cand.results);
                unsure = cand
                    .confidence
                    .map_or(1.0, |c| (c.need_m / self.design.tolerance_m - 1.0).max(0.0));
            }
        }
        // Under the spread objective the tolerance is what is minimised, not a constraint.
        cand.violation = match self.objective {
            Objective::Air => miss + limits + spread_excess + unsure,
            Objective::Spread => miss + limits,
        };
        cand.cost = match self.objective {
            Objective::Air if cand.violation > 0.0 || switch.is_none() => {
                PENALTY * (1.0 + cand.violation.min(1e3))
            }
            Objective::Air => cand.air_kg / self.air_ref,
            // Smallest spread among designs meeting every other limit.
            Objective::Spread if miss + limits > 0.0 || switch.is_none() => {
                PENALTY * (1.0 + (miss + limits).min(1e3))
            }
            Objective::Spread => cand.spread_m / self.design.tolerance_m,
        };
        Ok(cand)
    }

    /// The bracket's upper end: the latest switch, or, where its cycle cannot be judged (no
    /// periodic steady state: a table that alternates between reaching the stroke end and
    /// stopping short of it), the middle of the switching bounds; the first failure when that
    /// cannot be judged either. Without this a volume whose root lies well inside the bounds
    /// was discarded (generated machines of 16-20 mm bores, tests/catalogue/short-stroke-*.toml).
    pub(super) fn bracket_top(
        &self,
        x: &Coords,
        s_lo: f64,
        s_hi: f64,
        p_lo: &Probe,
    ) -> Result<Probe, InverseError> {
        let warm = p_lo.warm();
        let first = match self.at_switch(x, s_hi, &warm) {
            Ok(p) => return Ok(p),
            Err(e) => e,
        };
        if matches!(
            first,
            InverseError::Runaway { .. } | InverseError::Model(ModelError::Cancelled)
        ) {
            return Err(first);
        }
        match self.at_switch(x, 0.5 * (s_lo + s_hi), &warm) {
            Ok(p) => Ok(p),
            Err(
                e @ (InverseError::Runaway { .. } | InverseError::Model(ModelError::Cancelled)),
            ) => Err(e),
            Err(_) => Err(first),
        }
    }

    /// From a previous solution: probe its switching point, then secant steps until the root
    /// is bracketed or found. None when a step leaves the bounds (the caller then brackets
    /// over the whole range).
    pub(super) fn bracket_near(
        &self,
        at: &Coords,
        h: &Hint,
        seed: &[Option<Carried>],
        memo: &mut Vec<Probe>,
    ) -> Result<Option<Solved>, InverseError> {
        let Bounds { lo, hi } = self.design.switch_at_m;
        if !(h.slope.is_finite() && h.slope > 0.0) {
            return Ok(None);
        }
        let mut x = h.x_sp.clamp(lo, hi);
        let mut slope = h.slope;
        for _ in 0..4 {
            let warm = memo.last().map_or(seed.to_vec(), Probe::warm);
            let q = self.at_switch(at, x, &warm)?;
            let g = q.g;
            memo.push(q);
            let k = memo.len() - 1;
            if g.abs() <= self.root_tol {
                return Ok(Some(Solved::At(k)));
            }
            if k > 0 {
                let prev = &memo[k - 1];
                if prev.g * g < 0.0 {
                    return Ok(Some(Solved::Bracket(k - 1, k)));
                }
                let s = (g - prev.g) / (x - prev.x_sp);
                if s.is_finite() && s > 0.0 {
                    slope = s;
                }
            }
            // Overshoot the secant step a little so that the next probe brackets the root.
            let next = x - 1.3 * g / slope;
            if !(lo..=hi).contains(&next) {
                return Ok(None);
            }
            x = next;
        }
        Ok(None)
    }

    /// Brent on centre(x_SP) = target inside a bracket of two probes, stopping once within the
    /// root tolerance; returns the index of the solution's probe in `memo`.
    pub(super) fn brent(
        &self,
        at: &Coords,
        i: usize,
        j: usize,
        memo: &mut Vec<Probe>,
    ) -> Result<usize, InverseError> {
        struct Root<'e, 'a> {
            ev: &'e Evaluator<'a>,
            at: Coords,
            memo: RefCell<Vec<Probe>>,
            failure: RefCell<Option<InverseError>>,
        }
        impl CostFunction for Root<'_, '_> {
            type Param = f64;
            type Output = f64;
            fn cost(&self, x: &f64) -> Result<f64, argmin::core::Error> {
                let known = self
                    .memo
                    .borrow()
                    .iter()
                    .find(|q| q.x_sp == *x)
                    .map(|q| q.g);
                let g = match known {
                    Some(g) => g,
                    None => {
                        let warm = nearest(&self.memo.borrow(), *x).map(Probe::warm);
                        match self.ev.at_switch(&self.at, *x, &warm.unwrap_or_default()) {
                            Ok(q) => {
                                let g = q.g;
                                self.memo.borrow_mut().push(q);
                                g
                            }
                            Err(e) => {
                                *self.failure.borrow_mut() = Some(e);
                                return Err(argmin::core::Error::msg("simulation failed"));
                            }
                        }
                    }
                };
                // Zero within tolerance ends Brent's iteration at once.
                Ok(if g.abs() <= self.ev.root_tol { 0.0 } else { g })
            }
        }
        let (a, b) = (memo[i].x_sp, memo[j].x_sp);
        let root = Root {
            ev: self,
            at: *at,
            memo: RefCell::new(std::mem::take(memo)),
            failure: RefCell::new(None),
        };
        let res = Executor::new(root, BrentRoot::new(a.min(b), a.max(b), 1e-10))
            .configure(|s| s.max_iters(100))
            .run();
        let mut r = res.map_err(|e| bad(format!("root finding on switch_at failed: {e}")))?;
        let x = r.state.get_best_param().or(r.state.get_param()).copied();
        let root = r
            .problem
            .take_problem()
            .ok_or_else(|| bad("root finding on switch_at lost its problem".into()))?;
        if let Some(e) = root.failure.into_inner() {
            return Err(e);
        }
        *memo = root.memo.into_inner();
        // The probe closest to the root (Brent's best point is one of the probes).
        let x = x.unwrap_or(a);
        memo.iter()
            .enumerate()
            .min_by(|p, q| {
                let key = |z: &Probe| (z.g.abs(), (z.x_sp - x).abs());
                key(p.1)
                    .partial_cmp(&key(q.1))
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .map(|(k, _)| k)
            .ok_or_else(|| bad("root finding on switch_at made no evaluation".into()))
    }

    /// A candidate evaluated under another objective, scored under this one (the same
    /// simulations; only the cost changes).
    pub(super) fn rescore(&self, c: &Candidate) -> Candidate {
        let mut c = c.clone();
        if c.results.is_empty() {
            return c;
        }
        let limits = self.violation(&c);
        let miss = if c.switch_at_m.is_none() { 1.0 } else { 0.0 };
        if self.objective == Objective::Spread {
            c.violation = limits + miss;
        }
        c.cost = match self.objective {
            Objective::Spread if limits + miss > 0.0 => PENALTY * (1.0 + (limits + miss).min(1e3)),
            Objective::Spread => c.spread_m / self.design.tolerance_m,
            Objective::Air => c.cost,
        };
        c
    }

    /// Sum of relative limit violations over the payloads (0 when all limits hold).
    pub(super) fn violation(&self, c: &Candidate) -> f64 {
        let mut v = 0.0;
        for r in &c.results {
            if r.stroke.outcome != Outcome::Stopped || !r.returns() {
                v += 1.0;
                continue;
            }
            for rep in limit_values(&self.design.limits, std::slice::from_ref(r)) {
                v += (-rep.margin).max(0.0);
            }
        }
        v
    }
}

/// The local slope of the miss at probe `index`, from its nearest other probe: for the next
/// warm start (NaN when there is none, or it is not positive).
fn local_slope(memo: &[Probe], index: usize) -> f64 {
    let x = memo[index].x_sp;
    memo.iter()
        .filter(|q| q.x_sp != x)
        .min_by(|a, b| (a.x_sp - x).abs().total_cmp(&(b.x_sp - x).abs()))
        .map(|q| (q.g - memo[index].g) / (q.x_sp - x))
        .filter(|k| k.is_finite() && *k > 0.0)
        .unwrap_or(f64::NAN)
}

/// The probe whose switching point lies closest to `x` (the warm start for a probe at `x`).
pub(super) fn nearest(memo: &[Probe], x: f64) -> Option<&Probe> {
    memo.iter()
        .min_by(|a, b| (a.x_sp - x).abs().total_cmp(&(b.x_sp - x).abs()))
}

/// The sine map of one bounded coordinate onto R (MINUIT).
#[derive(Clone, Copy, Debug)]
pub(super) struct Axis {
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Axis {
    pub(super) fn fixed(&self) -> bool {
        self.hi <= self.lo
    }
    pub(super) fn to_x(self, u: f64) -> f64 {
        if self.fixed() {
            return self.lo;
        }
        (self.lo + (self.hi - self.lo) * 0.5 * (1.0 + u.sin())).clamp(self.lo, self.hi)
    }
    pub(super) fn to_u(self, x: f64) -> f64 {
        if self.fixed() {
            return 0.0;
        }
        (2.0 * (x - self.lo) / (self.hi - self.lo) - 1.0)
            .clamp(-1.0, 1.0)
            .asin()
    }
}

/// Nelder-Mead's view: u in R^k -> cost; remembers the best feasible candidate it saw.
pub(super) struct Outer<'e, 'a> {
    pub(super) ev: &'e Evaluator<'a>,
    pub(super) axes: [Axis; AXES],
    /// Indices of the free axes (a zero-width bound fixes its axis).
    pub(super) free: Vec<usize>,
    pub(super) base: Coords,
    pub(super) best: RefCell<Option<Candidate>>,
    pub(super) best_any: RefCell<Option<Candidate>>,
    /// The last solved switching point, to warm-start the next root search.
    pub(super) hint: RefCell<Option<Hint>>,
}

impl Outer<'_, '_> {
    pub(super) fn point(&self, u: &[f64]) -> Coords {
        let mut x = self.base;
        for (k, &i) in self.free.iter().enumerate() {
            x[i] = self.axes[i].to_x(u[k]);
        }
        x
    }
}

impl CostFunction for Outer<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let hint = self.hint.borrow().clone();
        let c = self.ev.evaluate(self.point(u), hint);
        if let Some(h) = Hint::of(&c) {
            *self.hint.borrow_mut() = Some(h);
        }
        let cost = c.cost;
        let keep = |slot: &RefCell<Option<Candidate>>, c: &Candidate| {
            let mut s = slot.borrow_mut();
            if s.as_ref().is_none_or(|b| c.better_than(b)) {
                *s = Some(c.clone());
            }
        };
        keep(&self.best_any, &c);
        if c.feasible() {
            keep(&self.best, &c);
        }
        Ok(cost)
    }
}

/// Run Nelder-Mead from (p, V); the best feasible and the best overall candidates it evaluated.
pub(super) fn local_search(
    ev: &Evaluator,
    axes: [Axis; AXES],
    start: &Candidate,
    max_iters: u64,
    sd_tol: f64,
) -> (Option<Candidate>, Option<Candidate>) {
    let free: Vec<usize> = (0..AXES).filter(|&i| !axes[i].fixed()).collect();
    let hint = Hint::of(start);
    let start = start.coords();
    let outer = Outer {
        ev,
        axes,
        free: free.clone(),
        base: start,
        best: RefCell::new(None),
        best_any: RefCell::new(None),
        hint: RefCell::new(hint),
    };
    if free.is_empty() {
        let _ = outer.cost(&Vec::new());
        return (outer.best.into_inner(), outer.best_any.into_inner());
    }
    let u0: Vec<f64> = free.iter().map(|&i| axes[i].to_u(start[i])).collect();
    // Initial simplex: steps of 0.3 rad towards the interior of the box.
    let mut simplex = vec![u0.clone()];
    for k in 0..free.len() {
        let mut u = u0.clone();
        u[k] += if u0[k] > 0.0 { -0.3 } else { 0.3 };
        simplex.push(u);
    }
    let solver = match NelderMead::new(simplex).with_sd_tolerance(sd_tol) {
        Ok(s) => s,
        Err(_) => return (None, None),
    };
    let res = Executor::new(outer, solver)
        .configure(|s| s.max_iters(max_iters))
        .run();
    match res {
        Ok(mut r) => match r.problem.take_problem() {
            Some(o) => (o.best.into_inner(), o.best_any.into_inner()),
            None => (None, None),
        },
        Err(_) => (None, None),
    }
}

/// The search axes over `d`'s box; the precharge fixed at the configured first state where
/// the cycle makes it (it then only starts the iteration: the fixed point does not depend on it).
pub(super) fn axes_of(problem: &DesignProblem, d: &Design) -> [Axis; AXES] {
    let b = &problem.base;
    let fixed = |x: f64| Axis { lo: x, hi: x };
    let of = |b: Bounds| Axis { lo: b.lo, hi: b.hi };
    [
        match problem.precharge_is_variable() {
            true => of(d.precharge_pa),
            false => fixed(b.recovery.precharge_pa),
        },
        of(d.volume_m3),
        match d
            .return_switch_at_m
            .filter(|_| problem.judge == Judge::Cycle)
        {
            Some(r) => of(r),
            None => fixed(b.cycle.return_switch_at_m),
        },
    ]
}
