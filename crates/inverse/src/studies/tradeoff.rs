//! The air/stroke-time trade-off: the optimisation re-run (in parallel) for a sweep of
//! `design.limits.stroke_time` values between the fastest stroke seen on a design map and the
//! design that ignores the stroke time. Every re-optimisation is the problem's own (its
//! target, bounds, other limits and judgement: under the cycle the air is per steady cycle and
//! the stroke time the steady cycle's forward stroke's).

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::Params;

use crate::design::{DesignProblem, DesignResult, Optimizer, Payload};
use crate::error::InverseError;
use crate::judge::Judge;

/// Re-optimisations run together, from the loosest limit down.
const BATCH: usize = 2;

/// The least air for each stroke time.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Pareto {
    /// What every point was optimised under (the chosen design's judgement).
    pub judged_by: Judge,
    /// The stroke-time limits swept, s, ascending, and the optimum under each; then the chosen
    /// design under the configured limit and, if that limit binds, the design without one.
    pub points: Vec<ParetoPoint>,
    /// The design without any stroke-time limit (the right end of the front).
    pub free_stroke_time_s: Option<f64>,
    /// The fastest stroke seen on the design map that meets the other limits, s.
    pub fastest_on_map_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct ParetoPoint {
    /// The stroke-time limit the optimum was found under (null: none).
    pub stroke_time_limit_s: Option<f64>,
    /// Null when no design meets that limit (then `error` says why).
    pub stroke_time_s: Option<f64>,
    /// The air the design is judged by, kg and NL: per steady cycle (forward, return and
    /// top-up) under the cycle, per stroke (supply and precharge) under `--stroke-only`.
    pub air_kg: Option<f64>,
    pub free_air_nl: Option<f64>,
    /// Against the conventional cycle (cycle) or the throttled stroke (stroke).
    pub savings: Option<f64>,
    /// The steady cycle's time, s (cycle only).
    pub cycle_time_s: Option<f64>,
    /// The configured precharge p_PB (under the cycle with `"recovered"` only the first
    /// cycle's) and the steady cycle's (cycle only), Pa.
    pub precharge_pa: Option<f64>,
    pub steady_precharge_pa: Option<f64>,
    pub volume_m3: Option<f64>,
    pub switch_at_m: Option<f64>,
    pub error: Option<String>,
}

/// The sweep around one design of one problem.
#[derive(Clone, Debug)]
pub struct TradeoffStudy<'a> {
    optimizer: &'a Optimizer,
    /// The plant the problem was made from (its `[design]` is the problem's).
    params: &'a Params,
    problem: &'a DesignProblem,
    payload: Payload,
    design: &'a DesignResult,
    points: usize,
    fastest: Option<f64>,
}

impl<'a> TradeoffStudy<'a> {
    /// The trade-off around `design`, the optimum of `problem` made from `params` and
    /// `payload` (6 points, no map).
    pub fn new(
        optimizer: &'a Optimizer,
        params: &'a Params,
        problem: &'a DesignProblem,
        payload: Payload,
        design: &'a DesignResult,
    ) -> Self {
        TradeoffStudy {
            optimizer,
            params,
            problem,
            payload,
            design,
            points: 6,
            fastest: None,
        }
    }

    /// Points of the sweep, the chosen design included: 2 to 50.
    pub fn with_points(mut self, n: usize) -> Result<Self, InverseError> {
        if !(2..=50).contains(&n) {
            return Err(InverseError::BadInput(format!(
                "the trade-off needs 2 to 50 stroke times, not {n}"
            )));
        }
        self.points = n;
        Ok(self)
    }

    /// The fastest stroke a design map found that meets the other limits, s (the left end).
    pub fn with_fastest_stroke(mut self, t_s: Option<f64>) -> Self {
        self.fastest = t_s;
        self
    }

    fn solve(&self, limit: Option<f64>) -> Result<DesignResult, InverseError> {
        let mut d = self.problem.design().clone();
        d.limits.stroke_time_s = limit;
        let mut p = self.params.clone();
        p.design = Some(d);
        let problem = DesignProblem::new(p, self.payload)?.with_judge(self.problem.judge());
        // The sweep's designs need their air, not x_stop's interval (--confidence still binds).
        self.optimizer
            .clone()
            .with_interval(None)
            .optimize(&problem)
    }

    /// Re-optimise under each stroke-time limit of the sweep.
    pub fn run(&self) -> Pareto {
        let base = self.problem.design();
        // The right end: the design that ignores the stroke time (the chosen one, unless the
        // stroke-time limit binds).
        let binds = self.design.binding.iter().any(|b| b.name == "stroke_time");
        let mut free_result = None;
        let free = if base.limits.stroke_time_s.is_none() || !binds {
            stroke_time_of(self.design)
        } else {
            free_result = self.solve(None).ok();
            free_result.as_ref().and_then(stroke_time_of)
        };
        let Some(t_free) = free else {
            return Pareto {
                judged_by: self.problem.judge(),
                points: Vec::new(),
                free_stroke_time_s: None,
                fastest_on_map_s: self.fastest,
            };
        };
        // From the fastest stroke seen on the map to the free design's stroke time, which is
        // not re-solved: the chosen design (or, if the stroke-time limit binds, the free one)
        // is that end of the front.
        let t_lo = self.fastest.map_or(0.8 * t_free, |t| t).min(0.98 * t_free);
        let mut limits = sweep(t_lo, t_free, self.points);
        limits.pop();
        // From the loosest limit down, BATCH at a time in parallel: once no design meets a
        // limit, none meets a tighter one (its feasible set is a subset), so those are not
        // re-solved. A fixed batch keeps the answer the same whatever the thread count.
        let mut points: Vec<ParetoPoint> = Vec::with_capacity(limits.len() + 2);
        let mut none_at: Option<f64> = None;
        for batch in limits.rchunks(BATCH) {
            if let Some(looser) = none_at {
                points.extend(batch.iter().rev().map(|&limit| ParetoPoint {
                    error: Some(format!(
                        "not re-solved: no design meets the looser limit {looser:.4} s, and a \
                         tighter limit only removes designs"
                    )),
                    ..pareto_point(limit, Err(InverseError::BadInput(String::new())))
                }));
                continue;
            }
            let solved: Vec<(f64, Result<DesignResult, InverseError>)> = batch
                .par_iter()
                .rev()
                .map(|&limit| (limit, self.solve(Some(limit))))
                .collect();
            none_at = solved
                .iter()
                .filter(|(_, r)| matches!(r, Err(InverseError::Unreachable(_))))
                .map(|(l, _)| *l)
                .fold(None, |a: Option<f64>, l| Some(a.map_or(l, |a| a.max(l))));
            points.extend(solved.into_iter().map(|(limit, r)| pareto_point(limit, r)));
        }
        // Ascending in the limit, as the sweep.
        points.sort_by(|a, b| {
            let key = |q: &ParetoPoint| q.stroke_time_limit_s.unwrap_or(f64::INFINITY);
            key(a).total_cmp(&key(b))
        });
        let chosen_limit = base.limits.stroke_time_s.unwrap_or(f64::INFINITY);
        points.push(pareto_point(chosen_limit, Ok(self.design.clone())));
        if let Some(r) = free_result {
            points.push(pareto_point(f64::INFINITY, Ok(r)));
        }
        Pareto {
            judged_by: self.problem.judge(),
            points,
            free_stroke_time_s: Some(t_free),
            fastest_on_map_s: self.fastest,
        }
    }
}

/// `n` values from `lo` to `hi` (one when the range is empty).
fn sweep(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    super::GridAxis::spanning("stroke time", "s", lo, hi, n)
        .map(|a| a.values())
        .unwrap_or_else(|_| vec![lo])
}

/// The worst stroke time of a design result (over its payloads when the limit is set).
fn stroke_time_of(r: &DesignResult) -> Option<f64> {
    r.limits
        .iter()
        .find(|l| l.name == "stroke_time")
        .map(|l| l.value)
        .or(r.simulate.t_stop_s)
}

/// The air a design result was judged by: kg, NL and the savings against its baseline (the
/// steady cycle's under the cycle, the stroke's under `--stroke-only`).
pub fn judged_air(r: &DesignResult) -> (f64, f64, f64) {
    match &r.steady {
        Some(s) if r.judged_by == Judge::Cycle => (
            s.result.air.total_kg,
            s.result.air.free_air_nl,
            s.result.savings.unwrap_or(f64::NAN),
        ),
        _ => (
            r.supply_air_kg + r.precharge_air_kg,
            r.free_air_nl,
            r.savings,
        ),
    }
}

fn pareto_point(limit: f64, r: Result<DesignResult, InverseError>) -> ParetoPoint {
    let stroke_time_limit_s = limit.is_finite().then_some(limit);
    match r {
        Ok(r) => {
            let (kg, nl, savings) = judged_air(&r);
            ParetoPoint {
                stroke_time_limit_s,
                stroke_time_s: stroke_time_of(&r),
                air_kg: Some(kg),
                free_air_nl: Some(nl),
                savings: Some(savings),
                cycle_time_s: r.steady.as_ref().and_then(|s| s.result.cycle_time_s),
                precharge_pa: Some(r.settings.precharge_pa),
                steady_precharge_pa: r.settings.steady_precharge_pa,
                volume_m3: Some(r.settings.volume_m3),
                switch_at_m: Some(r.settings.switch_at_m),
                error: None,
            }
        }
        Err(e) => ParetoPoint {
            stroke_time_limit_s,
            stroke_time_s: None,
            air_kg: None,
            free_air_nl: None,
            savings: None,
            cycle_time_s: None,
            precharge_pa: None,
            steady_precharge_pa: None,
            volume_m3: None,
            switch_at_m: None,
            error: Some(e.to_string()),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep re-optimises the report's own problem: its judgement included.
    #[test]
    fn the_sweep_keeps_the_judgement() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
        let p = recovol_model::config::load(&path, &[]).unwrap();
        let payload = Payload::Single(p.machine.mass_kg);
        let opt = Optimizer::default();
        for judge in [Judge::Stroke, Judge::Cycle] {
            let problem = DesignProblem::new(p.clone(), payload)
                .unwrap()
                .with_judge(judge);
            let d = opt.optimize(&problem).unwrap();
            let study = TradeoffStudy::new(&opt, &p, &problem, payload, &d);
            let r = study.solve(None).unwrap();
            assert_eq!(r.judged_by, judge);
            assert_eq!(r.target_x_m, d.target_x_m);
            let q = pareto_point(f64::INFINITY, Ok(r.clone()));
            let (kg, nl, savings) = judged_air(&r);
            assert_eq!(
                (q.air_kg, q.free_air_nl, q.savings),
                (Some(kg), Some(nl), Some(savings))
            );
            match judge {
                Judge::Cycle => {
                    let s = r.steady.as_ref().unwrap();
                    assert_eq!(kg, s.result.air.total_kg);
                    assert!(q.cycle_time_s.is_some());
                }
                Judge::Stroke => {
                    assert_eq!(kg, r.supply_air_kg + r.precharge_air_kg);
                    assert!(q.cycle_time_s.is_none());
                }
            }
        }
    }
}
