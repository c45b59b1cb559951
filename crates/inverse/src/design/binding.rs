//! Which limits and bounds bind at the answer, and what relaxing each would gain (a short
//! Nelder-Mead run from the answer with that limit or bound relaxed).

use std::sync::atomic::AtomicUsize;

use rayon::prelude::*;

use recovol_model::params::{Bounds, Design, Params, PrechargeSource};

use crate::judge::LimitReport;
use crate::judge::{limit_values, Point};

use super::evaluate::*;
use super::*;

/// What the answer's neighbourhood tells a reviewer: which limits (at their worst payload)
/// and bounds bind. A payload tolerance no design meets is the objective, not a binding limit.
pub(super) fn binding_items(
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
pub(super) fn relaxed(design: &Design, base: &Params, name: &str) -> Option<(Design, f64)> {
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
    /// The answer's limits (with the payload tolerance of a range), and the marginal saving
    /// of relaxing each binding limit and bound.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn limits_and_binding(
        &self,
        problem: &DesignProblem,
        search_payloads: &[f64],
        best: &Candidate,
        results: &[Point],
        spread: f64,
        within_tolerance: bool,
        sims: &AtomicUsize,
    ) -> (Vec<LimitReport>, Vec<Binding>) {
        let design = &problem.design;
        let mut reports = limit_values(&design.limits, results);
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
        let items = binding_items(self, problem, design, best, &reports, within_tolerance);
        let binding: Vec<Binding> = items
            .par_iter()
            .map(|item| self.marginal(problem, search_payloads, best, item, objective, sims))
            .collect();
        (reports, binding)
    }

    /// What relaxing one binding limit or bound gains (a short Nelder-Mead run from the
    /// answer with the relaxed design): air saved, or under the spread objective the spread
    /// of x_stop narrowed.
    pub(super) fn marginal(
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
