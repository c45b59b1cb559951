//! The air/stroke-time trade-off: the optimisation re-run (in parallel) for a sweep of
//! `design.limits.stroke_time` values between the fastest stroke seen on a design map and the
//! design that ignores the stroke time.

use rayon::prelude::*;
use serde::Serialize;

use recovol_model::Params;

use crate::design::{DesignProblem, DesignResult, Optimizer, Payload};
use crate::error::InverseError;

/// The least air for each stroke time.
#[derive(Clone, Debug, Serialize)]
pub struct Pareto {
    /// The stroke-time limits swept, s, ascending, and the optimum under each; then the chosen
    /// design under the configured limit and, if that limit binds, the design without one.
    pub points: Vec<ParetoPoint>,
    /// The design without any stroke-time limit (the right end of the front).
    pub free_stroke_time_s: Option<f64>,
    /// The fastest stroke seen on the design map that meets the other limits, s.
    pub fastest_on_map_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ParetoPoint {
    /// The stroke-time limit the optimum was found under (null: none).
    pub stroke_time_limit_s: Option<f64>,
    /// Null when no design meets that limit (then `error` says why).
    pub stroke_time_s: Option<f64>,
    pub air_kg: Option<f64>,
    pub free_air_nl: Option<f64>,
    pub savings: Option<f64>,
    pub precharge_pa: Option<f64>,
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
        self.optimizer
            .optimize(&DesignProblem::new(p, self.payload)?)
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
        let solved: Vec<(f64, Result<DesignResult, InverseError>)> = limits
            .par_iter()
            .map(|&limit| (limit, self.solve(Some(limit))))
            .collect();
        let mut points: Vec<ParetoPoint> = solved
            .into_iter()
            .map(|(limit, r)| pareto_point(limit, r))
            .collect();
        let chosen_limit = base.limits.stroke_time_s.unwrap_or(f64::INFINITY);
        points.push(pareto_point(chosen_limit, Ok(self.design.clone())));
        if let Some(r) = free_result {
            points.push(pareto_point(f64::INFINITY, Ok(r)));
        }
        Pareto {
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

fn pareto_point(limit: f64, r: Result<DesignResult, InverseError>) -> ParetoPoint {
    let stroke_time_limit_s = limit.is_finite().then_some(limit);
    match r {
        Ok(r) => ParetoPoint {
            stroke_time_limit_s,
            stroke_time_s: stroke_time_of(&r),
            air_kg: Some(r.supply_air_kg + r.precharge_air_kg),
            free_air_nl: Some(r.free_air_nl),
            savings: Some(r.savings),
            precharge_pa: Some(r.settings.precharge_pa),
            volume_m3: Some(r.settings.volume_m3),
            switch_at_m: Some(r.settings.switch_at_m),
            error: None,
        },
        Err(e) => ParetoPoint {
            stroke_time_limit_s,
            stroke_time_s: None,
            air_kg: None,
            free_air_nl: None,
            savings: None,
            precharge_pa: None,
            volume_m3: None,
            switch_at_m: None,
            error: Some(e.to_string()),
        },
    }
}
