//! What a design is judged by (docs/model.md "The cycle"): its periodic steady cycle, the
//! default, or one stroke from the configured state (`--stroke-only`, the paper's view).
//!
//! In the cycle a `"recovered"` precharge is an output of the design (what its own brake and
//! return switch leave in A), so the optimiser does not search over it; a `"supply"` precharge
//! stays a variable and its regulator top-up counts in the air per cycle.

use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::cycle::{steady_state, Carried, CycleOutcome, CycleResult, SteadyOptions};
use recovol_model::params::{Limits, Params, PrechargeSource};
use recovol_model::{simulate, SimOptions, SimResult};

use crate::error::InverseError;

/// How designs are judged.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Judge {
    /// By the periodic steady cycle: air per cycle, the precharge the cycle makes.
    #[default]
    Cycle,
    /// By one stroke from the configured state (the precharge an input).
    Stroke,
}

impl Judge {
    /// Whether the precharge is a design variable under this judgement for `params`.
    pub fn precharge_is_variable(self, params: &Params) -> bool {
        self == Judge::Stroke || params.recovery.precharge_source == PrechargeSource::Supply
    }
}

/// The steady cycle of one design point at one payload.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct SteadyCycle {
    /// Cycles evaluated to reach it.
    pub cycles: usize,
    /// Its largest relative change of a carried value (null when a cycle broke).
    pub residual: Option<f64>,
    /// The steady state: W, E, A at the start of the forward stroke.
    pub start: Carried,
    #[serde(flatten)]
    pub result: CycleResult,
}

/// One design point at one payload, as judged.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// The stroke (under the cycle: the steady cycle's forward stroke).
    pub stroke: SimResult,
    /// The steady cycle (cycle judgement only).
    pub cycle: Option<SteadyCycle>,
}

impl Point {
    /// The air a design is judged by, kg: per cycle (forward + return + top-up), or per
    /// stroke (supply + precharge).
    pub fn air_kg(&self) -> f64 {
        match &self.cycle {
            Some(c) => c.result.air.total_kg,
            None => self.stroke.supply_air_kg + self.stroke.precharge_air_kg,
        }
    }

    /// False when the cycle did not complete though the stroke stopped (`no_return`).
    pub fn returns(&self) -> bool {
        self.cycle
            .as_ref()
            .is_none_or(|c| c.result.outcome != CycleOutcome::NoReturn)
    }

    /// The steady state to warm-start a neighbouring design from.
    pub fn warm(&self) -> Option<Carried> {
        self.cycle
            .as_ref()
            .filter(|c| c.result.outcome == CycleOutcome::Stopped)
            .map(|c| c.start)
    }
}

/// Judge `params`; `warm` is a neighbouring design's steady state to start the iteration from
/// (the fixed point is the same; it takes fewer cycles).
pub fn judge(params: &Params, judge: Judge, warm: Option<&Carried>) -> Result<Point, InverseError> {
    judge_with(params, judge, warm, &SteadyOptions::default())
}

/// [`judge`] with the steady state found to `steady`'s tolerance (a Monte Carlo draw's).
pub fn judge_with(
    params: &Params,
    judge: Judge,
    warm: Option<&Carried>,
    steady: &SteadyOptions,
) -> Result<Point, InverseError> {
    let opts = SimOptions::default();
    match judge {
        Judge::Stroke => Ok(Point {
            stroke: simulate(params, &opts)?.result,
            cycle: None,
        }),
        Judge::Cycle => {
            let s = steady_state(params, &opts, steady, warm)?;
            let result = s.steady.result;
            Ok(Point {
                stroke: result.forward.clone(),
                cycle: Some(SteadyCycle {
                    cycles: s.cycles,
                    residual: s.residual.is_finite().then_some(s.residual),
                    start: s.start,
                    result,
                }),
            })
        }
    }
}

/// One limit at the answer: its worst value over the payloads and its margin.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct LimitReport {
    /// `peak_pressure`, `peak_deceleration`, `stroke_time`, `must_hold`, `tolerance`.
    pub name: String,
    pub value: f64,
    pub limit: f64,
    pub unit: &'static str,
    /// 1 - value / limit (0 when the limit is met exactly).
    pub margin: f64,
}

/// A cycle limit: its configured value, name, the cycle's value and the SI unit.
type CycleLimit = (
    Option<f64>,
    &'static str,
    fn(&CycleResult) -> Option<f64>,
    &'static str,
);

/// Each configured limit's worst value over `results` and its margin (the optimiser's
/// constraints; a limit is broken where its margin is negative).
pub fn limit_values(l: &Limits, results: &[Point]) -> Vec<LimitReport> {
    let mut out = Vec::new();
    let mut push = |name: &str, value: f64, limit: f64, unit: &'static str| {
        out.push(LimitReport {
            name: name.to_string(),
            value,
            limit,
            unit,
            margin: 1.0 - value / limit,
        });
    };
    let worst = |f: fn(&Point) -> f64| results.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
    if let Some(lim) = l.peak_pressure_pa {
        push(
            "peak_pressure",
            worst(|r| r.stroke.peak_pressure_exhaust_pa),
            lim,
            "Pa",
        );
    }
    if let Some(lim) = l.peak_deceleration_m_s2 {
        push(
            "peak_deceleration",
            worst(|r| r.stroke.peak_deceleration_m_s2),
            lim,
            "m/s2",
        );
    }
    if let Some(lim) = l.stroke_time_s {
        push(
            "stroke_time",
            worst(|r| r.stroke.t_stop_s.unwrap_or(f64::INFINITY)),
            lim,
            "s",
        );
    }
    // The cycle's own limits: not reported for a stroke-only judgement (no cycle to judge); a
    // cycle that did not complete breaks them.
    let cycles = results.iter().any(|r| r.cycle.is_some());
    let cycle_limits: [CycleLimit; 2] = [
        (l.cycle_time_s, "cycle_time", |c| c.cycle_time_s, "s"),
        (
            l.return_impact_velocity_m_s,
            "return_impact_velocity",
            |c| c.return_impact_velocity_m_s,
            "m/s",
        ),
    ];
    for (limit, name, value, unit) in cycle_limits {
        let Some(lim) = limit.filter(|_| cycles) else {
            continue;
        };
        let of = |r: &Point| match &r.cycle {
            Some(c) => value(&c.result).unwrap_or(f64::INFINITY),
            None => 0.0,
        };
        let v = results.iter().map(of).fold(f64::NEG_INFINITY, f64::max);
        push(name, v, lim, unit);
    }
    if l.must_hold {
        let held = results.iter().all(|r| r.stroke.holds == Some(true));
        // 1 when held, 2 when not: margin 0 or -1.
        push("must_hold", if held { 1.0 } else { 2.0 }, 1.0, "");
    }
    out
}
