//! The optimiser's stages: the coarse grid, the Nelder-Mead runs from its best points, the
//! check of the answer on every payload, its binding limits and its x_stop interval; and the
//! messages when no design works.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use recovol_model::params::{Design, Params};
use recovol_model::units::{readable, readable_as, Dim};
use recovol_model::Outcome;

use crate::error::InverseError;
use crate::judge::{judge, judge_with, limit_values, Point};
use crate::uncertainty::interval::{stop_interval, StopInterval, Uncertain};
use crate::uncertainty::stop::{draw_steady, Stop};

use super::evaluate::*;
use super::*;

/// The answer's x_stop intervals (see [`Optimizer::optimize`]).
pub(super) struct AnswerInterval {
    pub(super) intervals: StopIntervals,
    pub(super) nominal: StopInterval,
    /// The worst payload's probability of stopping within the tolerance.
    pub(super) p_within: f64,
    pub(super) p_within_mc: Option<f64>,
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
        let (best, switch_at_m, mut within_tolerance) =
            self.search(problem, &search_payloads, &sims, started)?;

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
        completes_its_cycle(&payloads, &results, &best, switch_at_m)?;
        let nominal = results[ev_full.nominal_index].clone();
        let (reports, binding) = self.limits_and_binding(
            problem,
            &search_payloads,
            &best,
            &results,
            spread,
            within_tolerance,
            &sims,
        );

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

    /// The grid and Nelder-Mead stages on the search payloads: the best design, its switching
    /// point, and whether it holds a payload range within tolerance (when none does: the
    /// design of the smallest spread).
    fn search(
        &self,
        problem: &DesignProblem,
        search_payloads: &[f64],
        sims: &AtomicUsize,
        started: Instant,
    ) -> Result<(Candidate, f64, bool), InverseError> {
        let design = &problem.design;
        let ev = Evaluator::new(
            problem,
            design,
            search_payloads.to_vec(),
            self,
            Objective::Air,
            sims,
        );
        let axes = axes_of(problem, design);

        // Global stage: the coarse grid, in parallel.
        let grid = self.grid_stage(&ev, axes);
        interrupted_or_spent(sims, self.max_simulations)?;
        // A job's progress, by stage (the grid is about a quarter of a run's simulations).
        recovol_model::cancel::progress(0.25);
        tracing::debug!(
            points = grid.len(),
            simulations = sims.load(Ordering::Relaxed),
            elapsed_s = started.elapsed().as_secs_f64(),
            "grid stage done"
        );
        let (mut best, closest) = self.local_stage(&ev, axes, &grid);
        interrupted_or_spent(sims, self.max_simulations)?;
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
                search_payloads.to_vec(),
                self,
                Objective::Spread,
                sims,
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
        Ok((best, switch_at_m, within_tolerance))
    }

    /// x_stop's interval at each payload of the answer (`results`, at `x` and `x_sp`): the
    /// linearised one at each, the Monte Carlo check at the nominal payload only (a check of
    /// the linearisation, which a range's neighbouring payloads share); and the probability of
    /// stopping within the tolerance. Each judged as the design is, warm-started from its
    /// payload's steady state. None for an uncalibrated config or without interval options.
    pub(super) fn answer_interval(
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
    pub(super) fn grid_stage(&self, ev: &Evaluator, axes: [Axis; AXES]) -> Vec<Candidate> {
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
    pub(super) fn local_stage(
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
pub(super) fn interrupted_or_spent(sims: &AtomicUsize, budget: usize) -> Result<(), InverseError> {
    if recovol_model::cancel::requested() {
        return Err(InverseError::Model(recovol_model::ModelError::Cancelled));
    }
    if sims.load(Ordering::Relaxed) >= budget {
        return Err(InverseError::Runaway { budget });
    }
    Ok(())
}

/// Why no design works: the reachable range of x_stop and what bounds it.
/// With `--confidence`: of the candidates that met every other limit (those whose probability
/// was evaluated), the one most likely to stop within the tolerance.
pub(super) fn most_certain<'c>(
    grid: &'c [Candidate],
    closest: Option<&'c Candidate>,
) -> Option<(&'c Candidate, Confidence)> {
    grid.iter()
        .chain(closest)
        .filter_map(|c| c.confidence.map(|k| (c, k)))
        .max_by(|a, b| a.1.probability.total_cmp(&b.1.probability))
}

/// Why `--confidence` finds no design: the best probability any design meeting the limits has.
pub(super) fn unsure_message(d: &Design, (c, k): (&Candidate, Confidence)) -> String {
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

pub(super) fn unreachable_message(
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
pub(super) fn limit_dim(name: &str) -> Dim {
    match name {
        "peak_pressure" => Dim::Pressure,
        "peak_deceleration" => Dim::Acceleration,
        "stroke_time" | "cycle_time" => Dim::Time,
        "return_impact_velocity" => Dim::Velocity,
        "tolerance" => Dim::Length,
        _ => Dim::Dimensionless,
    }
}

/// The check re-runs every payload from the configured first state: a payload whose stroke or
/// cycle does not complete there makes the answer no design (never NaN).
fn completes_its_cycle(
    payloads: &[f64],
    results: &[Point],
    best: &Candidate,
    switch_at_m: f64,
) -> Result<(), InverseError> {
    if let Some((m, r)) = payloads
        .iter()
        .zip(results)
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
    Ok(())
}
