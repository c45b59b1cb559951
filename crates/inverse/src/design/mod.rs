//! Inverse design (`recovol optimize`): the precharge p_PB, additional volume V_A and switching
//! point x_SP that stop the table at the target while drawing the least compressed air, within
//! the bounds of `[design]` and the limits of `[design.limits]`.
//!
//! * Inner: for fixed (p_PB, V_A), x_stop rises with x_SP, so x_stop(x_SP) = target is solved by
//!   Brent's bracketed root finder (argmin's `BrentRoot`), stopping once |x_stop - target| is
//!   within the root tolerance. `end_of_stroke` counts as beyond the target (continuously: the
//!   stroke end plus the impact velocity times 0.1 s), `no_motion` as short of it. With a payload
//!   range the switching point is the one setting shared by all payloads: it centres the spread
//!   of x_stop on the target.
//! * Outer: Nelder-Mead (argmin) over (p_PB, V_A). argmin's Nelder-Mead has no bounds, so the box
//!   is mapped smoothly onto R^2 by the sine transform of MINUIT (x = lo + (hi - lo)(1 + sin u)/2);
//!   a limit violation or a failed simulation costs a finite penalty, above every feasible cost
//!   and growing with the violation, and the answer is the best *feasible* design evaluated,
//!   never the solver's last vertex, so an infeasible design cannot be returned.
//! * Global: Nelder-Mead is local, so it starts from the best points of a coarse grid over the
//!   bounds (evaluated in parallel with rayon), several starts in parallel.
//! * How sure (a config with `[calibration.fit]`): the answer carries x_stop's 95 % interval at
//!   each payload ([`crate::uncertainty::interval`]: linearised, with its Monte Carlo check at the nominal
//!   payload) and the probability P that the table stops within target +- tolerance by the
//!   linearised distribution x̂ + σ T (T Student's t with the fit's ν degrees of freedom; the
//!   worst payload's). The design's own variables ([`DESIGN_KEYS`]) are held, not propagated:
//!   a fitted `recovery.switch_at` is the calibration rig's switching point, not the design's,
//!   so the interval carries the marginal uncertainty of the plant keys.
//! * `--confidence p` makes P >= p a constraint of every candidate. At a candidate that meets
//!   every other limit, x_stop's linearised σ at each payload (central differences of the
//!   judged x_stop over the uncertain keys: 2 D more judgements per payload, warm-started from
//!   the candidate's steady state) must satisfy |x̂ - target| + t σ <= tolerance, t Student's
//!   quantile at (1 + p) / 2. For one payload x̂ is the target (the inner root, to 1e-6 m), so
//!   this is P = 2 F_T(tolerance / σ) - 1 >= p exactly; at a range's ends (x̂ off the target
//!   by d) it is sufficient, since then P is at least F_T((tolerance - |d|) / σ) -
//!   F_T(-(tolerance - |d|) / σ), which is at least p. Its excess, need / tolerance - 1, is a
//!   violation like a limit's (so an over-confident design is penalised in proportion and
//!   never returned). The reported P is the exact CDF.
//!
//! References: J. A. Nelder, R. Mead, "A simplex method for function minimization", Computer
//! Journal 7 (1965) 308-313; R. P. Brent, "Algorithms for Minimization without Derivatives"
//! (1973), ch. 4; F. James, M. Roos, "MINUIT", Comput. Phys. Commun. 10 (1975) 343 (the
//! transform for box bounds).

use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::brent::BrentRoot;
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::cycle::{baseline_cycle_air, Carried};
use recovol_model::params::{Bounds, Design, Params, PrechargeSource};
use recovol_model::units::{readable, readable_as, Dim};
use recovol_model::{ModelError, Outcome, SimResult};

use crate::error::InverseError;
pub use crate::judge::LimitReport;
use crate::judge::{judge, judge_with, limit_values, Judge, Point, SteadyCycle};
use crate::numerics::stats::probability_within;
use crate::uncertainty::interval::{
    linearise, stop_interval, IntervalOptions, StopInterval, Uncertain,
};
use crate::uncertainty::stop::{draw_steady, Stop};

/// The moving mass: one value, or a range the design must hold over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Payload {
    Single(f64),
    /// Masses from `lo` to `hi`, kg.
    Range {
        lo: f64,
        hi: f64,
    },
}

impl Payload {
    /// The masses checked: a single one, or `n` evenly spaced from end to end (both ends and
    /// the middle included for odd `n`). x_stop is smooth and monotone in the mass (a heavier
    /// table carries more momentum into the brake), so its extremes over the range sit at the
    /// ends; the points between guard against a non-monotone case, which `optimize` checks.
    pub fn points(&self, n: usize) -> Vec<f64> {
        match *self {
            Payload::Single(m) => vec![m],
            Payload::Range { lo, hi } => {
                let n = n.max(3);
                (0..n)
                    .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
                    .collect()
            }
        }
    }

    /// The payload at which air and the full simulation are reported.
    pub fn nominal(&self) -> f64 {
        match *self {
            Payload::Single(m) => m,
            Payload::Range { lo, hi } => 0.5 * (lo + hi),
        }
    }
}

/// How hard the optimiser works. `with_*` setters validate.
#[derive(Clone, Debug)]
pub struct Optimizer {
    grid: usize,
    starts: usize,
    max_iters: u64,
    sd_tolerance: f64,
    root_tolerance_m: f64,
    payload_points: usize,
    binding_margin: f64,
    max_simulations: usize,
    /// `--confidence`: the probability of stopping within the tolerance each design must keep.
    confidence: Option<f64>,
    /// How the answer's x_stop interval is computed (None: not computed).
    interval: Option<IntervalOptions>,
}

impl Default for Optimizer {
    fn default() -> Self {
        Optimizer {
            grid: 6,
            starts: 3,
            max_iters: 60,
            sd_tolerance: 1e-6,
            root_tolerance_m: 1e-6,
            payload_points: 5,
            binding_margin: 5e-3,
            max_simulations: 200_000,
            confidence: None,
            interval: Some(IntervalOptions::default()),
        }
    }
}

fn bad(msg: String) -> InverseError {
    InverseError::BadInput(msg)
}

impl Optimizer {
    /// Points per axis of the coarse grid over (p_PB, V_A) (at least 2).
    pub fn with_grid(mut self, n: usize) -> Result<Self, InverseError> {
        if !(2..=100).contains(&n) {
            return Err(bad(format!(
                "the grid needs 2 to 100 points per axis, not {n}"
            )));
        }
        self.grid = n;
        Ok(self)
    }
    /// Nelder-Mead starts from the best grid points (at least 1).
    pub fn with_starts(mut self, n: usize) -> Result<Self, InverseError> {
        if n == 0 || n > 64 {
            return Err(bad(format!("the optimiser needs 1 to 64 starts, not {n}")));
        }
        self.starts = n;
        Ok(self)
    }
    /// Tolerance on |x_stop - target| of the inner root finder, m (default 1e-6).
    pub fn with_root_tolerance(mut self, tol_m: f64) -> Result<Self, InverseError> {
        if !(tol_m > 0.0 && tol_m < 1e-2) {
            return Err(bad(format!(
                "the root tolerance must be in (0, 0.01) m, not {tol_m} m"
            )));
        }
        self.root_tolerance_m = tol_m;
        Ok(self)
    }
    /// Payload points checked over a range (at least 3: both ends and the middle).
    pub fn with_payload_points(mut self, n: usize) -> Result<Self, InverseError> {
        if !(3..=41).contains(&n) {
            return Err(bad(format!(
                "a payload range needs 3 to 41 points, not {n}"
            )));
        }
        self.payload_points = n;
        Ok(self)
    }
    /// Simulations one optimisation may spend before it is declared a runaway (default
    /// 200,000, some 100 times what the reference needs).
    pub fn with_max_simulations(mut self, n: usize) -> Result<Self, InverseError> {
        if n == 0 {
            return Err(bad("the simulation budget must be at least 1".into()));
        }
        self.max_simulations = n;
        Ok(self)
    }

    /// Nelder-Mead iterations per start (default 60).
    pub fn with_max_iters(mut self, n: u64) -> Result<Self, InverseError> {
        if n == 0 {
            return Err(bad("Nelder-Mead needs at least one iteration".into()));
        }
        self.max_iters = n;
        Ok(self)
    }

    /// `--confidence`: every design must stop within `design.tolerance` of the target with at
    /// least this probability, by its linearised x_stop distribution from the config's
    /// calibration (see the module doc); in (0, 1).
    pub fn with_confidence(mut self, p: f64) -> Result<Self, InverseError> {
        if !(p > 0.0 && p < 1.0) {
            return Err(bad(format!(
                "--confidence is a probability strictly between 0 and 1, not {p}"
            )));
        }
        self.confidence = Some(p);
        Ok(self)
    }

    pub fn confidence(&self) -> Option<f64> {
        self.confidence
    }

    /// How the answer's x_stop interval is computed; None: not at all (studies that optimise
    /// many times for other figures: the trade-off, regress).
    pub fn with_interval(mut self, opts: Option<IntervalOptions>) -> Self {
        self.interval = opts;
        self
    }

    /// The optimiser's stated tolerance on the air drawn, relative: no design draws less air
    /// than the answer by more than this fraction of it (the Nelder-Mead spread tolerance,
    /// with a factor for the simplex's size in the flat direction).
    pub fn air_tolerance(&self) -> f64 {
        (self.sd_tolerance * 1e3).max(2e-3)
    }
}

/// The design inputs: the machine, its `[design]`, the payload.
#[derive(Clone, Debug)]
pub struct DesignProblem {
    base: Params,
    design: Design,
    payload: Payload,
    judge: Judge,
}

impl DesignProblem {
    /// `base.design` must be present (or pass `design` explicitly through `with_design`).
    pub fn new(base: Params, payload: Payload) -> Result<Self, InverseError> {
        let design = base.design.clone().ok_or_else(|| {
            bad(
                "the config has no [design] section: add target_x, tolerance, and the bounds \
                 precharge = [lo, hi], volume = [lo, hi], switch_at = [lo, hi]"
                    .into(),
            )
        })?;
        let mass_ok = |m: f64| m.is_finite() && m > 0.0;
        match payload {
            Payload::Single(m) if !mass_ok(m) => {
                return Err(bad(format!(
                    "--payload must be a positive mass, not {}",
                    readable(m, Dim::Mass)
                )))
            }
            Payload::Range { lo, hi } if !(mass_ok(lo) && mass_ok(hi) && lo < hi) => {
                return Err(bad(format!(
                    "--payload range {}..{} must have 0 < lo < hi",
                    readable(lo, Dim::Mass),
                    readable(hi, Dim::Mass)
                )))
            }
            _ => {}
        }
        Ok(DesignProblem {
            base,
            design,
            payload,
            judge: Judge::Cycle,
        })
    }

    /// Judge designs by one stroke (`Judge::Stroke`, the paper's view) instead of the
    /// periodic steady cycle (the default).
    pub fn with_judge(mut self, judge: Judge) -> Self {
        self.judge = judge;
        self
    }

    pub fn judge(&self) -> Judge {
        self.judge
    }

    /// Whether the precharge is searched over (not under the cycle with `"recovered"`).
    fn precharge_is_variable(&self) -> bool {
        self.judge.precharge_is_variable(&self.base)
    }

    /// Whether the return switch is searched over (`[design] return_switch_at` under the
    /// cycle).
    fn return_switch_is_variable(&self) -> bool {
        self.judge == Judge::Cycle && self.design.return_switch_at_m.is_some()
    }

    /// Replace the target stop coordinate (machine coordinates), m.
    pub fn with_target(mut self, target_x_m: f64) -> Result<Self, InverseError> {
        if !target_x_m.is_finite() {
            return Err(bad(format!("--target-x must be finite, not {target_x_m}")));
        }
        self.design.target_x_m = target_x_m;
        Ok(self)
    }

    pub fn design(&self) -> &Design {
        &self.design
    }

    /// For a target given as a bare number (metres) beyond the stroke: the hint that it reads
    /// as millimetres within the stroke ("did you mean 400 mm?"), if it does. Numbers below
    /// 1 (0.7 for a 0.66 m stroke) are plainly metres and get none.
    pub fn millimetre_hint(&self, bare_number: f64) -> Option<String> {
        let x0 = self.base.machine.coordinate_offset_m;
        let x1 = x0 + self.base.cylinder.stroke_m;
        let as_mm = bare_number * 1e-3;
        (bare_number > x1.max(1.0) && (x0..=x1).contains(&as_mm)).then(|| {
            format!("did you mean {bare_number} mm? A number without a unit is read as metres")
        })
    }
}

/// The chosen settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Settings {
    /// The configured precharge p_PB: under the cycle with `"recovered"` only the first
    /// cycle's (the steady one is `steady_precharge_pa`).
    pub precharge_pa: f64,
    pub volume_m3: f64,
    /// Machine coordinates.
    pub switch_at_m: f64,
    /// The precharge of the steady cycle at the nominal payload (null under `--stroke-only`).
    #[serde(default)]
    pub steady_precharge_pa: Option<f64>,
    /// The return switch x_R, machine coordinates (null when it is not a design variable).
    #[serde(default)]
    pub return_switch_at_m: Option<f64>,
}

impl Settings {
    /// The three recovery inputs (nothing steady known yet).
    pub fn inputs(precharge_pa: f64, volume_m3: f64, switch_at_m: f64) -> Settings {
        Settings {
            precharge_pa,
            volume_m3,
            switch_at_m,
            steady_precharge_pa: None,
            return_switch_at_m: None,
        }
    }

    /// `params` with these recovery settings (everything else, the mass included, as
    /// `params` has it).
    pub fn applied_to(&self, params: &Params) -> Params {
        let mut p = params.clone();
        p.recovery.precharge_pa = self.precharge_pa;
        p.recovery.volume_m3 = self.volume_m3;
        p.recovery.switch_at_m = self.switch_at_m;
        if let Some(x_r) = self.return_switch_at_m {
            p.cycle.return_switch_at_m = x_r;
        }
        p
    }
}

/// x_stop at the nominal payload, or at each payload point of a range.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum StopCoordinates {
    One(f64),
    Each(Vec<f64>),
}

/// x_stop's interval at the nominal payload, or at each payload point of a range, [lo, hi] m.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum StopIntervals {
    One([f64; 2]),
    Each(Vec<[f64; 2]>),
}

/// A limit or bound that shapes the answer, with what relaxing it would save.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Binding {
    /// A limit name (`stroke_time`, ...) or a bound (`precharge.lo`, `volume.hi`, `switch_at.lo`).
    pub name: String,
    pub kind: &'static str,
    /// Its value in SI units.
    pub value: f64,
    pub unit: &'static str,
    /// How far it was relaxed for the marginal estimate, SI units.
    pub relaxed_by: f64,
    /// Air saved per stroke by that relaxation, kg (0 when nothing is gained; null when the
    /// bound cannot be relaxed physically, or when no design holds the payload range).
    pub marginal_saving_kg: Option<f64>,
    /// When no design holds the payload range within tolerance (the answer then minimises the
    /// spread): how much that relaxation narrows the spread of x_stop, m. Absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub marginal_spread_m: Option<f64>,
}

/// The answer of `recovol optimize --json`.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct DesignResult {
    pub settings: Settings,
    pub target_x_m: f64,
    pub tolerance_m: f64,
    /// False when no design holds x_stop within the tolerance over the whole payload range:
    /// the settings are then the design with the smallest spread.
    pub within_tolerance: bool,
    pub payloads_kg: Vec<f64>,
    pub x_stop_m: StopCoordinates,
    /// With a payload range: the spread of x_stop over it, max - min, m (half of it is held
    /// against +- tolerance_m). Absent for one payload.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x_stop_spread_m: Option<f64>,
    /// x_stop's 95 % interval from the config's calibration (`[calibration.fit]`), [lo, hi] m,
    /// as `x_stop_m` has x_stop (one, or one per payload point): the linearised interval;
    /// null for an uncalibrated config.
    pub x_stop_interval_m: Option<StopIntervals>,
    /// The interval at the nominal payload: how it was computed, the keys held (the design's
    /// own variables), its Monte Carlo check.
    pub x_stop_interval: Option<StopInterval>,
    /// The probability that the table stops within target +- tolerance at the worst payload,
    /// by the linearised distribution (x̂ + σ T, T Student's t); null for an uncalibrated
    /// config.
    pub p_within_tolerance: Option<f64>,
    /// The same at the nominal payload, the fraction of the Monte Carlo draws.
    pub p_within_tolerance_monte_carlo: Option<f64>,
    /// `--confidence`: the probability the design was required to keep (null without).
    pub confidence: Option<f64>,
    pub supply_air_kg: f64,
    pub precharge_air_kg: f64,
    pub free_air_nl: f64,
    pub baseline_air_kg: f64,
    pub savings: f64,
    pub limits: Vec<LimitReport>,
    pub binding: Vec<Binding>,
    /// The optimiser's stated tolerance on the air drawn, kg.
    pub air_tolerance_kg: f64,
    pub simulations: usize,
    pub wall_time_s: f64,
    /// The full `simulate` result of the answer at the nominal payload (under the cycle: the
    /// steady cycle's forward stroke).
    pub simulate: SimResult,
    /// What the design was judged by.
    pub judged_by: Judge,
    /// The steady cycle at the nominal payload (null under `--stroke-only`).
    pub steady: Option<SteadyCycle>,
}

/// The answer's x_stop intervals (see [`Optimizer::optimize`]).
struct AnswerInterval {
    intervals: StopIntervals,
    nominal: StopInterval,
    /// The worst payload's probability of stopping within the tolerance.
    p_within: f64,
    p_within_mc: Option<f64>,
}

/// How many coordinates the outer search has: p_PB, V_A and the return switch x_R (each fixed
/// where it is no variable).
const AXES: usize = 3;

/// A point of the outer search: (p_PB, V_A, x_R), SI, machine coordinates.
type Coords = [f64; AXES];

/// One evaluated (p_PB, V_A, x_R) with its solved switching point.
#[derive(Clone, Debug)]
struct Candidate {
    precharge_pa: f64,
    volume_m3: f64,
    /// The return switch x_R, machine coordinates.
    return_switch_at_m: f64,
    /// None when no switching point in the bounds reaches the target.
    switch_at_m: Option<f64>,
    /// Per payload point, at the switching point (or the closest bound).
    results: Vec<Point>,
    air_kg: f64,
    /// Half the spread of x_stop over the payloads, m (0 for one payload).
    spread_m: f64,
    violation: f64,
    cost: f64,
    /// x_stop reached at the earliest and the latest switch (the extremes over payloads);
    /// NaN when the root was found from a warm start.
    reach: (f64, f64),
    /// d x_stop / d x_SP near the solution (for warm starts).
    slope: f64,
    /// With `--confidence`, at the worst payload (None when not evaluated).
    confidence: Option<Confidence>,
}

/// The probability constraint at a candidate, at its worst payload.
#[derive(Clone, Copy, Debug)]
struct Confidence {
    /// |x_stop - target| + t σ, m: what the tolerance must cover.
    need_m: f64,
    /// P(|x_stop - target| <= tolerance).
    probability: f64,
    sigma_m: f64,
}

/// The simulations at one switching point.
#[derive(Clone, Debug)]
struct Probe {
    x_sp: f64,
    /// Centre of x_stop over the payloads minus the target, m.
    g: f64,
    lo: f64,
    hi: f64,
    results: Vec<Point>,
}

/// Where the root search stands: a probe on the root, one that misses, or a bracket.
enum Solved {
    At(usize),
    Miss(usize),
    Bracket(usize, usize),
}

/// A nearby solution to warm-start the root search from: its switching point, slope, and the
/// steady states of its payloads (to start the cycle iteration from).
#[derive(Clone, Debug)]
struct Hint {
    x_sp: f64,
    slope: f64,
    volume_m3: f64,
    warm: Vec<Option<Carried>>,
}

impl Hint {
    fn of(c: &Candidate) -> Option<Hint> {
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
    fn warm_for(&self, v_a: f64) -> Vec<Option<Carried>> {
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
    fn warm(&self) -> Vec<Option<Carried>> {
        self.results.iter().map(Point::warm).collect()
    }
}

/// What the outer search minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Objective {
    /// Air per stroke, subject to every limit and the payload tolerance.
    Air,
    /// Spread of x_stop over the payloads, subject to every other limit (the fallback when
    /// no design holds the range within tolerance).
    Spread,
}

impl Candidate {
    fn feasible(&self) -> bool {
        self.violation == 0.0 && self.switch_at_m.is_some()
    }
    fn coords(&self) -> Coords {
        [self.precharge_pa, self.volume_m3, self.return_switch_at_m]
    }
    /// Deterministic order: cost, then the coordinates.
    fn better_than(&self, other: &Candidate) -> bool {
        let [p, v, r] = self.coords();
        let [po, vo, ro] = other.coords();
        (self.cost, p, v, r).partial_cmp(&(other.cost, po, vo, ro))
            == Some(std::cmp::Ordering::Less)
    }
}

/// Penalty floor: every infeasible design costs more than any feasible one (whose cost is air
/// relative to the throttled baseline at the target, below 1 for any design worth having).
const PENALTY: f64 = 10.0;

/// Evaluates candidates; counts simulations.
struct Evaluator<'a> {
    problem: &'a DesignProblem,
    design: &'a Design,
    payloads: Vec<f64>,
    nominal_index: usize,
    root_tol: f64,
    air_ref: f64,
    objective: Objective,
    sims: &'a AtomicUsize,
    budget: usize,
    /// `--confidence`: (the probability, Student's t at (1 + p) / 2 for the fit's dof).
    confidence: Option<(f64, f64)>,
}

/// The keys a design sets: held in x_stop's interval whatever their calibrated values.
pub const DESIGN_KEYS: [&str; 4] = [
    "recovery.precharge",
    "recovery.volume",
    "recovery.switch_at",
    "cycle.return_switch_at",
];

impl<'a> Evaluator<'a> {
    fn new(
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
        let fp = b.cylinder.piston_area_m2();
        let x01 = b.cylinder.dead_volume_work_m3 / fp;
        let travel = (design.target_x_m - b.machine.coordinate_offset_m).max(1e-3);
        // The conventional air over the travel to the target: a scale for the cost.
        let air_ref = match problem.judge {
            Judge::Stroke => {
                (b.supply.pressure_pa * fp * (x01 + travel) - b.ambient.pressure_pa * fp * x01)
                    / (b.gas.gas_constant_j_kg_k * b.ambient.temperature_k)
            }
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
    fn confidence_at(&self, x: &Coords, x_sp: f64, results: &[Point]) -> Option<Confidence> {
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

    fn params(&self, x: &Coords, x_sp: f64, mass: f64) -> Params {
        let mut p = Settings::inputs(x[0], x[1], x_sp).applied_to(&self.problem.base);
        p.cycle.return_switch_at_m = x[2];
        p.machine.mass_kg = mass;
        p
    }

    /// One design point as judged; `warm`: a neighbouring point's steady state.
    fn run(&self, p: &Params, warm: Option<&Carried>) -> Result<Point, InverseError> {
        if self.sims.fetch_add(1, Ordering::Relaxed) >= self.budget {
            return Err(InverseError::Runaway {
                budget: self.budget,
            });
        }
        judge(p, self.problem.judge, warm)
    }

    /// The stop coordinate as a continuous "how far" for the root finder.
    fn reach_of(&self, r: &SimResult) -> f64 {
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
    fn at_switch(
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
    fn evaluate(&self, x: Coords, hint: Option<Hint>) -> Candidate {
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
        // Local slope for the next warm start.
        let slope = {
            let x = memo[index].x_sp;
            memo.iter()
                .filter(|q| q.x_sp != x)
                .min_by(|a, b| (a.x_sp - x).abs().total_cmp(&(b.x_sp - x).abs()))
                .map(|q| (q.g - memo[index].g) / (q.x_sp - x))
                .filter(|k| k.is_finite() && *k > 0.0)
                .unwrap_or(f64::NAN)
        };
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
    fn bracket_top(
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
    fn bracket_near(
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
    fn brent(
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
    fn rescore(&self, c: &Candidate) -> Candidate {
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
    fn violation(&self, c: &Candidate) -> f64 {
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

/// The probe whose switching point lies closest to `x` (the warm start for a probe at `x`).
fn nearest(memo: &[Probe], x: f64) -> Option<&Probe> {
    memo.iter()
        .min_by(|a, b| (a.x_sp - x).abs().total_cmp(&(b.x_sp - x).abs()))
}

/// The sine map of one bounded coordinate onto R (MINUIT).
#[derive(Clone, Copy, Debug)]
struct Axis {
    lo: f64,
    hi: f64,
}

impl Axis {
    fn fixed(&self) -> bool {
        self.hi <= self.lo
    }
    fn to_x(self, u: f64) -> f64 {
        if self.fixed() {
            return self.lo;
        }
        (self.lo + (self.hi - self.lo) * 0.5 * (1.0 + u.sin())).clamp(self.lo, self.hi)
    }
    fn to_u(self, x: f64) -> f64 {
        if self.fixed() {
            return 0.0;
        }
        (2.0 * (x - self.lo) / (self.hi - self.lo) - 1.0)
            .clamp(-1.0, 1.0)
            .asin()
    }
}

/// Nelder-Mead's view: u in R^k -> cost; remembers the best feasible candidate it saw.
struct Outer<'e, 'a> {
    ev: &'e Evaluator<'a>,
    axes: [Axis; AXES],
    /// Indices of the free axes (a zero-width bound fixes its axis).
    free: Vec<usize>,
    base: Coords,
    best: RefCell<Option<Candidate>>,
    best_any: RefCell<Option<Candidate>>,
    /// The last solved switching point, to warm-start the next root search.
    hint: RefCell<Option<Hint>>,
}

impl Outer<'_, '_> {
    fn point(&self, u: &[f64]) -> Coords {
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
fn local_search(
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

/// What the answer's neighbourhood tells a reviewer: which limits (at their worst payload)
/// and bounds bind. A payload tolerance no design meets is the objective, not a binding limit.
fn binding_items(
    opt: &Optimizer,
    problem: &DesignProblem,
    design: &Design,
    best: &Candidate,
    reports: &[LimitReport],
    within_tolerance: bool,
) -> Vec<(String, &'static str, f64, &'static str)> {
    let mut out = Vec::new();
    for r in reports {
        if r.name == "tolerance" && !within_tolerance {
            continue;
        }
        if r.margin < opt.binding_margin {
            out.push((r.name.clone(), "limit", r.limit, r.unit));
        }
    }
    let near = |x: f64, b: Bounds| {
        let w = (b.hi - b.lo).max(f64::MIN_POSITIVE);
        ((x - b.lo) / w < 1e-3, (b.hi - x) / w < 1e-3)
    };
    let mut bound = |name: &str, x: f64, b: Bounds, unit: &'static str| {
        if b.hi <= b.lo {
            return;
        }
        let (at_lo, at_hi) = near(x, b);
        if at_lo {
            out.push((format!("{name}.lo"), "bound", b.lo, unit));
        }
        if at_hi {
            out.push((format!("{name}.hi"), "bound", b.hi, unit));
        }
    };
    if problem.precharge_is_variable() {
        bound("precharge", best.precharge_pa, design.precharge_pa, "Pa");
    }
    bound("volume", best.volume_m3, design.volume_m3, "m3");
    if let Some(x) = best.switch_at_m {
        bound("switch_at", x, design.switch_at_m, "m");
    }
    if let Some(b) = design
        .return_switch_at_m
        .filter(|_| problem.return_switch_is_variable())
    {
        bound("return_switch_at", best.return_switch_at_m, b, "m");
    }
    out
}

/// The design with one limit or bound relaxed, and by how much (None if it cannot be).
fn relaxed(design: &Design, base: &Params, name: &str) -> Option<(Design, f64)> {
    let mut d = design.clone();
    // Widen a bound by 5 % of its range, no further than `floor` / `ceiling` (the physical
    // edge); None when it already sits there.
    let widen = |b: &mut Bounds, lo: bool, floor: f64, ceiling: f64| -> Option<f64> {
        let step = 0.05 * (b.hi - b.lo);
        let (old, new) = if lo {
            let new = (b.lo - step).max(floor);
            (std::mem::replace(&mut b.lo, new), new)
        } else {
            let new = (b.hi + step).min(ceiling);
            (std::mem::replace(&mut b.hi, new), new)
        };
        let by = (new - old).abs();
        (by > 0.0).then_some(by)
    };
    // Relax a configured limit by 1 %.
    let bump = |l: &mut Option<f64>| -> Option<f64> {
        let l = l.as_mut()?;
        let s = 0.01 * *l;
        *l += s;
        Some(s)
    };
    let x0 = base.machine.coordinate_offset_m;
    let x1 = x0 + base.cylinder.stroke_m;
    let p_max = match base.recovery.precharge_source {
        PrechargeSource::Supply => base.supply.pressure_pa,
        PrechargeSource::Recovered => base.cylinder.rated_pressure_pa,
    };
    let by = match name {
        "peak_pressure" => bump(&mut d.limits.peak_pressure_pa)?,
        "peak_deceleration" => bump(&mut d.limits.peak_deceleration_m_s2)?,
        "stroke_time" => bump(&mut d.limits.stroke_time_s)?,
        "cycle_time" => bump(&mut d.limits.cycle_time_s)?,
        "return_impact_velocity" => bump(&mut d.limits.return_impact_velocity_m_s)?,
        "tolerance" => {
            let s = 0.01 * d.tolerance_m;
            d.tolerance_m += s;
            s
        }
        // A recovered precharge cannot sit below the atmosphere it was vented to.
        "precharge.lo" => widen(&mut d.precharge_pa, true, base.ambient.pressure_pa, p_max)?,
        "precharge.hi" => widen(&mut d.precharge_pa, false, 0.0, p_max)?,
        "volume.lo" => {
            let floor = 0.5 * d.volume_m3.lo;
            widen(&mut d.volume_m3, true, floor, f64::INFINITY)?
        }
        "volume.hi" => widen(&mut d.volume_m3, false, 0.0, f64::INFINITY)?,
        "switch_at.lo" => widen(&mut d.switch_at_m, true, x0, x1)?,
        "switch_at.hi" => widen(&mut d.switch_at_m, false, x0, x1)?,
        // x_R lies between home and the target stop.
        "return_switch_at.lo" => widen(d.return_switch_at_m.as_mut()?, true, x0, d.target_x_m)?,
        "return_switch_at.hi" => widen(d.return_switch_at_m.as_mut()?, false, x0, d.target_x_m)?,
        _ => return None,
    };
    // Only physically possible relaxations: the plant must still validate at the new bounds.
    let mut p = base.clone();
    p.recovery.precharge_pa = d.precharge_pa.lo;
    p.recovery.volume_m3 = d.volume_m3.lo;
    p.recovery.switch_at_m = d.switch_at_m.lo;
    p.validate().ok()?;
    p.recovery.precharge_pa = d.precharge_pa.hi;
    p.recovery.volume_m3 = d.volume_m3.hi;
    p.recovery.switch_at_m = d.switch_at_m.hi;
    p.validate().ok()?;
    Some((d, by))
}

impl Optimizer {
    /// Solve the design problem.
    pub fn optimize(&self, problem: &DesignProblem) -> Result<DesignResult, InverseError> {
        let started = Instant::now();
        if self.confidence.is_some() && Uncertain::of(&problem.base, &DESIGN_KEYS).is_none() {
            return Err(bad(
                "--confidence needs a calibrated config: one with a [calibration.fit] table \
                 (recovol calibrate --write-config writes it), whose covariance gives x_stop's \
                 spread"
                    .into(),
            ));
        }
        let sims = AtomicUsize::new(0);
        let design = &problem.design;
        // Search over the ends and the middle of a payload range; verify the answer on a
        // finer set of points afterwards.
        let search_payloads = problem.payload.points(3);
        let ev = Evaluator::new(
            problem,
            design,
            search_payloads.clone(),
            self,
            Objective::Air,
            &sims,
        );
        let axes = axes_of(problem, design);

        // Global stage: the coarse grid, in parallel.
        let grid = self.grid_stage(&ev, axes);
        interrupted_or_spent(&sims, self.max_simulations)?;
        // A job's progress, by stage (the grid is about a quarter of a run's simulations).
        recovol_model::cancel::progress(0.25);
        tracing::debug!(
            points = grid.len(),
            simulations = sims.load(Ordering::Relaxed),
            elapsed_s = started.elapsed().as_secs_f64(),
            "grid stage done"
        );
        let (mut best, closest) = self.local_stage(&ev, axes, &grid);
        interrupted_or_spent(&sims, self.max_simulations)?;
        recovol_model::cancel::progress(0.75);
        tracing::debug!(
            simulations = sims.load(Ordering::Relaxed),
            elapsed_s = started.elapsed().as_secs_f64(),
            "Nelder-Mead stage done"
        );

        // No design holds a payload range within tolerance: the one with the smallest spread.
        let mut within_tolerance = true;
        if best.is_none() && search_payloads.len() > 1 {
            let ev_spread = Evaluator::new(
                problem,
                design,
                search_payloads.clone(),
                self,
                Objective::Spread,
                &sims,
            );
            let grid_s: Vec<Candidate> = grid.iter().map(|c| ev_spread.rescore(c)).collect();
            let (b, _) = self.local_stage(&ev_spread, axes, &grid_s);
            if b.is_some() {
                within_tolerance = false;
                // The result says so (`within_tolerance`); the caller tells the user once.
                tracing::debug!("no design holds the whole payload range within design.tolerance");
            }
            best = b;
        }
        let Some(best) = best else {
            return Err(InverseError::Unreachable(unreachable_message(
                problem,
                &grid,
                closest.as_ref(),
            )));
        };
        let Some(switch_at_m) = best.switch_at_m else {
            return Err(bad(
                "internal: a feasible design without a switching point".into()
            ));
        };

        interrupted_or_spent(&sims, self.max_simulations)?;
        // Verify on the full payload set (the search used the ends and the middle).
        let payloads = problem.payload.points(self.payload_points);
        let ev_full = Evaluator::new(
            problem,
            design,
            payloads.clone(),
            self,
            Objective::Air,
            &sims,
        );
        let check = ev_full.at_switch(&best.coords(), switch_at_m, &[])?;
        let spread = 0.5 * (check.hi - check.lo);
        if spread > design.tolerance_m * (1.0 + 1e-9) {
            within_tolerance = false;
        }
        let results = check.results;
        // The check re-runs every payload from the configured first state: a payload whose
        // stroke or cycle does not complete there makes the answer no design (never NaN).
        if let Some((m, r)) = payloads
            .iter()
            .zip(&results)
            .find(|(_, r)| r.stroke.outcome != Outcome::Stopped || !r.returns())
        {
            let name = |v: serde_json::Result<serde_json::Value>| {
                v.ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default()
            };
            let outcome = match (&r.cycle, r.stroke.outcome) {
                (Some(c), _) => name(serde_json::to_value(c.result.outcome)),
                (None, o) => name(serde_json::to_value(o)),
            };
            return Err(InverseError::Unreachable(format!(
                "the best design found (volume {}, switch at {}) does not complete its cycle at \
                 {} when re-run from the configured state (outcome {outcome}); widen the \
                 [design] bounds or check the payload range",
                readable(best.volume_m3, Dim::Volume),
                readable(switch_at_m, Dim::Length),
                readable(*m, Dim::Mass),
            )));
        }
        let nominal = results[ev_full.nominal_index].clone();

        // Binding limits and bounds, and the marginal saving of relaxing each.
        let mut reports = limit_values(&design.limits, &results);
        if results.len() > 1 {
            reports.push(LimitReport {
                name: "tolerance".into(),
                value: spread,
                limit: design.tolerance_m,
                unit: "m",
                margin: 1.0 - spread / design.tolerance_m,
            });
        }
        // As for one payload, at the worst payload of a range; without a design that holds
        // the range, relaxing a limit is worth the spread it narrows, not air.
        let objective = if within_tolerance {
            Objective::Air
        } else {
            Objective::Spread
        };
        let items = binding_items(self, problem, design, &best, &reports, within_tolerance);
        let binding: Vec<Binding> = items
            .par_iter()
            .map(|item| self.marginal(problem, &search_payloads, &best, item, objective, &sims))
            .collect();

        interrupted_or_spent(&sims, self.max_simulations)?;
        let x_stop = if results.len() == 1 {
            StopCoordinates::One(nominal.stroke.x_stop_m.unwrap_or(f64::NAN))
        } else {
            StopCoordinates::Each(
                results
                    .iter()
                    .map(|r| r.stroke.x_stop_m.unwrap_or(f64::NAN))
                    .collect(),
            )
        };
        let air = nominal.air_kg();
        let uncertainty =
            self.answer_interval(problem, &ev_full, &best.coords(), switch_at_m, &results)?;
        let Point {
            stroke: nominal,
            cycle: steady,
        } = nominal;
        Ok(DesignResult {
            settings: Settings {
                steady_precharge_pa: steady.as_ref().map(|c| c.start.p_a_pa),
                return_switch_at_m: problem
                    .return_switch_is_variable()
                    .then_some(best.return_switch_at_m),
                ..Settings::inputs(best.precharge_pa, best.volume_m3, switch_at_m)
            },
            target_x_m: design.target_x_m,
            tolerance_m: design.tolerance_m,
            within_tolerance,
            payloads_kg: payloads,
            x_stop_m: x_stop,
            x_stop_spread_m: (results.len() > 1).then_some(check.hi - check.lo),
            x_stop_interval_m: uncertainty.as_ref().map(|u| u.intervals.clone()),
            p_within_tolerance: uncertainty.as_ref().map(|u| u.p_within),
            p_within_tolerance_monte_carlo: uncertainty.as_ref().and_then(|u| u.p_within_mc),
            x_stop_interval: uncertainty.map(|u| u.nominal),
            confidence: self.confidence,
            supply_air_kg: nominal.supply_air_kg,
            precharge_air_kg: nominal.precharge_air_kg,
            free_air_nl: nominal.free_air_nl,
            baseline_air_kg: nominal.baseline_air_kg.unwrap_or(f64::NAN),
            savings: nominal.savings.unwrap_or(f64::NAN),
            limits: reports,
            binding,
            air_tolerance_kg: self.air_tolerance() * air,
            simulations: sims.load(Ordering::Relaxed),
            wall_time_s: started.elapsed().as_secs_f64(),
            simulate: nominal,
            judged_by: problem.judge,
            steady,
        })
    }

    /// x_stop's interval at each payload of the answer (`results`, at `x` and `x_sp`): the
    /// linearised one at each, the Monte Carlo check at the nominal payload only (a check of
    /// the linearisation, which a range's neighbouring payloads share); and the probability of
    /// stopping within the tolerance. Each judged as the design is, warm-started from its
    /// payload's steady state. None for an uncalibrated config or without interval options.
    fn answer_interval(
        &self,
        problem: &DesignProblem,
        ev: &Evaluator,
        x: &Coords,
        x_sp: f64,
        results: &[Point],
    ) -> Result<Option<AnswerInterval>, InverseError> {
        let Some(opts) = &self.interval else {
            return Ok(None);
        };
        let d = &problem.design;
        let (lo, hi) = (d.target_x_m - d.tolerance_m, d.target_x_m + d.tolerance_m);
        let mut each = Vec::with_capacity(results.len());
        for (j, (m, r)) in ev.payloads.iter().zip(results).enumerate() {
            let p = ev.params(x, x_sp, *m);
            let x_stop = r.stroke.x_stop_m.unwrap_or(f64::NAN);
            let warm = r.warm();
            let eval = |q: &Params| {
                judge(q, problem.judge, warm.as_ref()).map(|pt| Stop::of(q, &pt.stroke))
            };
            let draw = |q: &Params| {
                judge_with(q, problem.judge, warm.as_ref(), &draw_steady())
                    .map(|pt| Stop::of(q, &pt.stroke))
            };
            let o = match j == ev.nominal_index {
                true => opts.clone(),
                false => opts.clone().with_samples(0)?,
            };
            match stop_interval(&p, x_stop, &DESIGN_KEYS, &o, eval, draw)? {
                Some(i) => each.push(i),
                None => return Ok(None),
            }
        }
        let p_within = each
            .iter()
            .map(|i| i.probability_within(lo, hi))
            .fold(1.0, f64::min);
        let nominal = each.remove(ev.nominal_index);
        let intervals = match results.len() {
            1 => StopIntervals::One(nominal.interval_m),
            _ => {
                let mut all: Vec<[f64; 2]> = each.iter().map(|i| i.interval_m).collect();
                all.insert(ev.nominal_index, nominal.interval_m);
                StopIntervals::Each(all)
            }
        };
        let p_within_mc = nominal
            .monte_carlo
            .as_ref()
            .and_then(|mc| mc.fraction_within(lo, hi));
        Ok(Some(AnswerInterval {
            intervals,
            nominal,
            p_within,
            p_within_mc,
        }))
    }

    /// Every point of the coarse grid over the (p_PB, V_A, x_R) box (one point along each
    /// fixed axis), evaluated in parallel.
    fn grid_stage(&self, ev: &Evaluator, axes: [Axis; AXES]) -> Vec<Candidate> {
        let n = self.grid;
        let at = |a: &Axis, i: usize| {
            if a.fixed() {
                a.lo
            } else {
                a.lo + (a.hi - a.lo) * i as f64 / (n - 1) as f64
            }
        };
        let steps = |a: &Axis| if a.fixed() { 1 } else { n };
        let (n0, n1, n2) = (steps(&axes[0]), steps(&axes[1]), steps(&axes[2]));
        let points: Vec<Coords> = (0..n0)
            .flat_map(|i| (0..n1).flat_map(move |j| (0..n2).map(move |k| (i, j, k))))
            .map(|(i, j, k)| [at(&axes[0], i), at(&axes[1], j), at(&axes[2], k)])
            .collect();
        points.par_iter().map(|x| ev.evaluate(*x, None)).collect()
    }

    /// Nelder-Mead from the best grid points, in parallel: the best feasible candidate of all
    /// (grid included) and the closest infeasible one.
    fn local_stage(
        &self,
        ev: &Evaluator,
        axes: [Axis; AXES],
        grid: &[Candidate],
    ) -> (Option<Candidate>, Option<Candidate>) {
        let mut order: Vec<usize> = (0..grid.len()).collect();
        order.sort_by(|&a, &b| {
            if grid[a].better_than(&grid[b]) {
                std::cmp::Ordering::Less
            } else if grid[b].better_than(&grid[a]) {
                std::cmp::Ordering::Greater
            } else {
                a.cmp(&b)
            }
        });
        let locals: Vec<(Option<Candidate>, Option<Candidate>)> = order
            .iter()
            .take(self.starts)
            .collect::<Vec<_>>()
            .par_iter()
            .map(|&&i| local_search(ev, axes, &grid[i], self.max_iters, self.sd_tolerance))
            .collect();
        let pick = |acc: Option<Candidate>, c: &Candidate| match acc {
            Some(a) if !c.better_than(&a) => Some(a),
            _ => Some(c.clone()),
        };
        let feasible = grid
            .iter()
            .chain(locals.iter().filter_map(|(f, _)| f.as_ref()))
            .filter(|c| c.feasible())
            .fold(None, pick);
        let closest = grid
            .iter()
            .chain(locals.iter().filter_map(|(_, a)| a.as_ref()))
            .fold(None, pick);
        (feasible, closest)
    }

    /// What relaxing one binding limit or bound gains (a short Nelder-Mead run from the
    /// answer with the relaxed design): air saved, or under the spread objective the spread
    /// of x_stop narrowed.
    fn marginal(
        &self,
        problem: &DesignProblem,
        payloads: &[f64],
        best: &Candidate,
        item: &(String, &'static str, f64, &'static str),
        objective: Objective,
        sims: &AtomicUsize,
    ) -> Binding {
        let (name, kind, value, unit) = item;
        let mut binding = Binding {
            name: name.clone(),
            kind,
            value: *value,
            unit,
            relaxed_by: 0.0,
            marginal_saving_kg: None,
            marginal_spread_m: None,
        };
        let Some((d, by)) = relaxed(&problem.design, &problem.base, name) else {
            return binding;
        };
        let ev = Evaluator::new(problem, &d, payloads.to_vec(), self, objective, sims);
        let (b, _) = local_search(
            &ev,
            axes_of(problem, &d),
            best,
            self.max_iters / 2,
            self.sd_tolerance,
        );
        binding.relaxed_by = by;
        match objective {
            Objective::Air => {
                let saving = b.map_or(0.0, |c| (best.air_kg - c.air_kg).max(0.0));
                binding.marginal_saving_kg = Some(saving);
            }
            // spread_m is half the spread.
            Objective::Spread => {
                let narrower = b.map_or(0.0, |c| 2.0 * (best.spread_m - c.spread_m).max(0.0));
                binding.marginal_spread_m = Some(narrower);
            }
        }
        binding
    }
}

/// One (p_PB, V_A) evaluated as the optimiser does: its switching point and air.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Evaluated {
    pub precharge_pa: f64,
    pub volume_m3: f64,
    /// None when no switching point within the bounds reaches the target.
    pub switch_at_m: Option<f64>,
    /// Air per stroke at the nominal payload (supply + precharge), kg.
    pub air_kg: f64,
    /// Every limit, the payload tolerance and the target met.
    pub feasible: bool,
}

impl Optimizer {
    /// Evaluate one (p_PB, V_A) of `problem` as the optimiser would (for checks and maps).
    pub fn evaluate(
        &self,
        problem: &DesignProblem,
        precharge_pa: f64,
        volume_m3: f64,
    ) -> Evaluated {
        let sims = AtomicUsize::new(0);
        let ev = Evaluator::new(
            problem,
            &problem.design,
            problem.payload.points(3),
            self,
            Objective::Air,
            &sims,
        );
        let x_r = problem.base.cycle.return_switch_at_m;
        let c = ev.evaluate([precharge_pa, volume_m3, x_r], None);
        Evaluated {
            precharge_pa,
            volume_m3,
            switch_at_m: c.switch_at_m,
            air_kg: c.air_kg,
            feasible: c.feasible(),
        }
    }
}

impl Optimizer {
    /// The global stage alone: every point of the coarse grid, evaluated in parallel.
    pub fn coarse_grid(&self, problem: &DesignProblem) -> Vec<Evaluated> {
        let sims = AtomicUsize::new(0);
        let ev = Evaluator::new(
            problem,
            &problem.design,
            problem.payload.points(3),
            self,
            Objective::Air,
            &sims,
        );
        self.grid_stage(&ev, axes_of(problem, &problem.design))
            .into_iter()
            .map(|c| Evaluated {
                precharge_pa: c.precharge_pa,
                volume_m3: c.volume_m3,
                switch_at_m: c.switch_at_m,
                air_kg: c.air_kg,
                feasible: c.feasible(),
            })
            .collect()
    }
}

/// Failed simulations are penalties inside a stage; a Ctrl-C or a spent budget must end the
/// whole run instead.
fn interrupted_or_spent(sims: &AtomicUsize, budget: usize) -> Result<(), InverseError> {
    if recovol_model::cancel::requested() {
        return Err(InverseError::Model(recovol_model::ModelError::Cancelled));
    }
    if sims.load(Ordering::Relaxed) >= budget {
        return Err(InverseError::Runaway { budget });
    }
    Ok(())
}

/// The search axes over `d`'s box; the precharge fixed at the configured first state where
/// the cycle makes it (it then only starts the iteration: the fixed point does not depend on it).
fn axes_of(problem: &DesignProblem, d: &Design) -> [Axis; AXES] {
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

/// Why no design works: the reachable range of x_stop and what bounds it.
/// With `--confidence`: of the candidates that met every other limit (those whose probability
/// was evaluated), the one most likely to stop within the tolerance.
fn most_certain<'c>(
    grid: &'c [Candidate],
    closest: Option<&'c Candidate>,
) -> Option<(&'c Candidate, Confidence)> {
    grid.iter()
        .chain(closest)
        .filter_map(|c| c.confidence.map(|k| (c, k)))
        .max_by(|a, b| a.1.probability.total_cmp(&b.1.probability))
}

/// Why `--confidence` finds no design: the best probability any design meeting the limits has.
fn unsure_message(d: &Design, (c, k): (&Candidate, Confidence)) -> String {
    let len = |x: f64| readable(x, Dim::Length);
    format!(
        "no design meets --confidence: with the uncertainty of the config's calibration the \
         designs that meet every limit stop within +-{} of the target with probability at most \
         {:.3} (precharge {}, volume {}: x_stop's sigma {}, so |x_stop - target| + t sigma = {} \
         against the tolerance). Lower --confidence, widen design.tolerance, or calibrate on \
         data that determine the fitted keys better",
        len(d.tolerance_m),
        k.probability,
        readable(c.precharge_pa, Dim::Pressure),
        readable(c.volume_m3, Dim::Volume),
        len(k.sigma_m),
        len(k.need_m)
    )
}

fn unreachable_message(
    problem: &DesignProblem,
    grid: &[Candidate],
    closest: Option<&Candidate>,
) -> String {
    let d = &problem.design;
    let b = &problem.base;
    let end = b.machine.coordinate_offset_m + b.cylinder.stroke_m;
    let lo = grid
        .iter()
        .map(|c| c.reach.0)
        .filter(|x| x.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = grid
        .iter()
        .map(|c| c.reach.1)
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max)
        .min(end);
    let len = |x: f64| readable(x, Dim::Length);
    let t = d.target_x_m;
    let range = format!("{} to {}", len(lo), len(hi));
    if !(lo.is_finite() && hi.is_finite()) {
        // No point of the grid could be simulated to an outcome: there is no range to quote.
        format!(
            "target x = {} cannot be judged: the simulation failed (no periodic steady state, or \
             a numerical fault) at every point of the coarse grid over the [design] bounds; run \
             `recovol cycle` on the config to see why (cycle.dwell_home, the friction), or narrow \
             the bounds",
            len(t)
        )
    } else if t > end {
        format!(
            "target x = {} cannot be reached: it lies beyond the stroke end at {} \
             (cylinder.stroke plus machine.coordinate_offset); within the design bounds x_stop \
             ranges over {range}",
            len(t),
            len(end)
        )
    } else if t > hi {
        format!(
            "target x = {} cannot be reached: within the design bounds x_stop ranges over \
             {range}, limited above by the upper bound of design.switch_at and the weakest brake \
             (design.precharge lower bound, design.volume); choose a target inside that range or \
             widen the bounds",
            len(t)
        )
    } else if t < lo {
        format!(
            "target x = {} cannot be reached: within the design bounds x_stop ranges over {range}; \
             even the earliest switch (design.switch_at lower bound {}) with the strongest brake \
             (design.precharge upper bound, design.volume) carries the table further. Lower \
             design.switch_at's lower bound or raise design.precharge's upper bound",
            len(t),
            len(d.switch_at_m.lo)
        )
    } else if let Some(sure) = most_certain(grid, closest).filter(|c| c.1.need_m > d.tolerance_m) {
        unsure_message(d, sure)
    } else {
        let detail = closest
            .map(|c| {
                let reps = limit_values(&d.limits, &c.results);
                let worst: Vec<String> = reps
                    .iter()
                    .filter(|r| r.margin < 0.0)
                    .map(|r| {
                        let dim = limit_dim(&r.name);
                        format!(
                            "{} {} over the limit {}",
                            r.name,
                            readable_as(r.value, r.limit, dim, 4),
                            readable(r.limit, dim)
                        )
                    })
                    .collect();
                if worst.is_empty() {
                    "the payload range spreads x_stop beyond design.tolerance".to_string()
                } else {
                    format!(
                        "the closest design (precharge {}, volume {}) has {}",
                        readable(c.precharge_pa, Dim::Pressure),
                        readable(c.volume_m3, Dim::Volume),
                        worst.join(", ")
                    )
                }
            })
            .unwrap_or_default();
        format!(
            "target x = {} lies in the reachable range {range} but no design meets the limits: {detail}; \
             relax [design.limits] or widen the bounds",
            len(t)
        )
    }
}

/// The dimension of a limit, for messages.
fn limit_dim(name: &str) -> Dim {
    match name {
        "peak_pressure" => Dim::Pressure,
        "peak_deceleration" => Dim::Acceleration,
        "stroke_time" | "cycle_time" => Dim::Time,
        "return_impact_velocity" => Dim::Velocity,
        "tolerance" => Dim::Length,
        _ => Dim::Dimensionless,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_maps_the_box_onto_r() {
        let a = Axis { lo: 2.0, hi: 5.0 };
        for x in [2.0, 2.5, 3.7, 5.0] {
            assert!((a.to_x(a.to_u(x)) - x).abs() < 1e-12);
        }
        for u in [-100.0, -1.0, 0.0, 3.0, 1e6] {
            let x = a.to_x(u);
            assert!((2.0..=5.0).contains(&x));
        }
    }

    #[test]
    fn payload_points_include_ends_and_middle() {
        let p = Payload::Range { lo: 30.0, hi: 38.0 }.points(5);
        assert_eq!(p, vec![30.0, 32.0, 34.0, 36.0, 38.0]);
        assert_eq!(Payload::Range { lo: 30.0, hi: 38.0 }.nominal(), 34.0);
        assert_eq!(Payload::Single(34.0).points(5), vec![34.0]);
    }

    #[test]
    fn setters_validate() {
        assert!(Optimizer::default().with_grid(1).is_err());
        assert!(Optimizer::default().with_starts(0).is_err());
        assert!(Optimizer::default().with_root_tolerance(-1.0).is_err());
        assert!(Optimizer::default().with_payload_points(2).is_err());
        assert!(Optimizer::default().with_grid(8).is_ok());
    }
}
