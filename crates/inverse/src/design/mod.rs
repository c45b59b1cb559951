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

mod binding;
mod evaluate;
mod stages;

pub use evaluate::DESIGN_KEYS;
pub use stages::Evaluated;

use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::params::{Design, Params};
use recovol_model::units::{readable, Dim};
use recovol_model::SimResult;

use crate::error::InverseError;
pub use crate::judge::LimitReport;
use crate::judge::{Judge, SteadyCycle};
use crate::uncertainty::interval::{IntervalOptions, StopInterval};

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

#[cfg(test)]
mod tests {
    use super::evaluate::Axis;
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
