//! The runs a reviewer looks at, sampled for plotting (the report's Figure 2 plots).
//!
//! * Under the cycle (what designs are judged by unless `--stroke-only`): the design's periodic
//!   steady cycle over all its legs (drive, brake, dwell at the stop, the return on the
//!   recovered air, the supplied return, the dwell at home), with the four events the plots
//!   mark: the switch x_SP, the stop, the return switch x_R and home.
//! * Under `--stroke-only`: the design's stroke from the configured state.
//! * Either way, for comparison, the plain cylinder's forward stroke (no recovery: the valves
//!   never switch, so the exhaust vents throughout) up to the design's stop. The model has no
//!   trajectory of a conventional return (a conventional actuator needs an end stop at x_stop,
//!   which the plant does not have), so the comparison is the forward stroke only; the
//!   conventional cycle's air is MODEL.md's closed form (the report's air section).
//!
//! The plotted runs are integrated at a tighter tolerance than the design run (`rtol` 1e-10
//! instead of the config's): the accepted steps are then short enough that the curves drawn
//! through them are smooth (the config's tolerance takes ~100 steps per stroke). Under the cycle
//! the plotted cycle is the steady cycle of that finer plant, iterated to its own fixed point
//! from the design's steady state (a few cycles: the two fixed points differ by the integration
//! error only). The design's own numbers stay those of the design run; [`Traces::x_stop_fine_m`]
//! says how far the fine run's stop lies from it.
//!
//! Two checks come with the traces: the design's steady cycle re-run from its steady state at
//! the design's tolerance equals the optimiser's exactly ([`Traces::design_matches_result`]),
//! and the steady state found afresh from the configured first state, as `recovol cycle` starts,
//! is the same fixed point ([`Traces::from_configured`]).

use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::cycle::{
    simulate_cycle, steady_state, Carried, CycleOutcome, Leg, ReturnSwitch, SteadyOptions,
};
use recovol_model::{simulate, Outcome, Params, Sample, SimOptions};

use crate::design::DesignResult;
use crate::error::InverseError;
use crate::judge::{Judge, SteadyCycle};

/// The relative tolerance of the plotted runs.
pub const TRACE_RTOL: f64 = 1e-10;

/// The runs drawn in the Figure 2 style plots.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Traces {
    /// The payload the traces are at, kg (the nominal one).
    pub mass_kg: f64,
    /// What the design was judged by: `cycle` (the traces are its steady cycle) or `stroke`.
    pub judged_by: Judge,
    /// The design's plotted run: its steady cycle (every sample names its leg in `phase`;
    /// `t_s` from the opening of S -> W), or under `--stroke-only` its stroke.
    pub design: Vec<Sample>,
    /// Whether re-running the design at its own tolerance gave exactly the design result (its
    /// steady cycle, or `simulate`): it must, the same deterministic computation.
    pub design_matches_result: bool,
    /// The relative tolerance the plotted runs were integrated at.
    pub trace_rtol: f64,
    /// x_stop of the plotted (fine) design run, m.
    pub x_stop_fine_m: Option<f64>,
    /// Cycle only: cycles the fine steady state took from the design's steady state, and its
    /// residual (the plotted cycle is that fixed point).
    pub fine_cycles: Option<usize>,
    pub fine_residual: Option<f64>,
    /// The plain cylinder (no recovery), forward stroke only, up to x_stop (or its end of
    /// stroke).
    pub baseline: Vec<Sample>,
    pub baseline_outcome: Outcome,
    /// When the plain cylinder reaches x_stop, s, and its velocity there, m/s.
    pub baseline_t_at_x_stop_s: Option<f64>,
    pub baseline_v_at_x_stop_m_s: Option<f64>,
    /// Supply air the plain cylinder has drawn by then, kg.
    pub baseline_air_at_x_stop_kg: Option<f64>,
    /// The events, from the design result: the switch, the stop and (cycle only) the return
    /// switch, home and the end of the cycle.
    pub t_switch_s: Option<f64>,
    pub x_switch_m: f64,
    pub t_stop_s: Option<f64>,
    pub x_stop_m: Option<f64>,
    pub return_switch: Option<ReturnSwitch>,
    pub home_time_s: Option<f64>,
    /// Machine coordinate of home (`machine.coordinate_offset`), m.
    pub home_x_m: f64,
    pub cycle_time_s: Option<f64>,
    /// Cycle only: each leg's time span, in cycle order (legs of zero length included).
    pub legs: Vec<LegSpan>,
    /// Cycle only: the steady state found from the configured first state.
    pub from_configured: Option<FromConfigured>,
}

/// One leg of the cycle and when it runs, s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct LegSpan {
    pub leg: Leg,
    pub t_start_s: f64,
    pub t_end_s: f64,
}

/// The design's steady state searched for from the configured first state (W at p_B, E at
/// p_E0, A at the configured precharge), as `recovol cycle` does: the fixed point must be the
/// one the optimiser reached from its warm start.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct FromConfigured {
    /// The configured precharge the first cycle starts from, Pa.
    pub first_precharge_pa: f64,
    /// Cycles evaluated, and the steady cycle's residual (null when a cycle broke).
    pub cycles: Option<usize>,
    pub residual: Option<f64>,
    pub outcome: Option<CycleOutcome>,
    /// The steady precharge and stop found, Pa and m.
    pub precharge_pa: Option<f64>,
    pub x_stop_m: Option<f64>,
    /// Air per cycle there, kg.
    pub total_air_kg: Option<f64>,
    /// Largest relative difference of a carried value (W, E, A: p and m) from the design's
    /// steady state.
    pub state_difference: Option<f64>,
    /// Why the search failed (e.g. no steady state within 100 cycles).
    pub error: Option<String>,
}

/// The runs of a design at one payload.
#[derive(Clone, Debug)]
pub struct TracesStudy<'a> {
    /// The plant at the design's settings and the payload drawn.
    at_design: Params,
    design: &'a DesignResult,
}

impl<'a> TracesStudy<'a> {
    /// `at_design`: the plant with the design's settings, at the payload to draw (the nominal
    /// one: the design result's steady cycle is that payload's).
    pub fn new(at_design: Params, design: &'a DesignResult) -> Self {
        TracesStudy { at_design, design }
    }

    /// Simulate the design's run and the plain cylinder's stroke.
    pub fn run(&self) -> Result<Traces, InverseError> {
        let mut fine = self.at_design.clone();
        fine.solver.rtol = fine.solver.rtol.min(TRACE_RTOL);
        let base = simulate(&fine, &trajectory(true))?;
        let mut t = match (&self.design.judged_by, &self.design.steady) {
            (Judge::Cycle, Some(steady)) => self.cycle(&fine, steady)?,
            _ => self.stroke(&fine)?,
        };
        let (baseline, reach) = cut_at(base.trajectory, t.x_stop_m);
        t.baseline = baseline;
        t.baseline_outcome = base.result.outcome;
        t.baseline_t_at_x_stop_s = reach.map(|s| s.t_s);
        t.baseline_v_at_x_stop_m_s = reach.map(|s| s.v_m_s);
        t.baseline_air_at_x_stop_kg = reach.map(|s| s.supply_air_kg);
        Ok(t)
    }

    /// The traces' common part (events from the design result; no baseline yet).
    fn empty(&self, judged_by: Judge) -> Traces {
        let sim = &self.design.simulate;
        Traces {
            mass_kg: self.at_design.machine.mass_kg,
            judged_by,
            design: Vec::new(),
            design_matches_result: false,
            trace_rtol: self.at_design.solver.rtol.min(TRACE_RTOL),
            x_stop_fine_m: None,
            fine_cycles: None,
            fine_residual: None,
            baseline: Vec::new(),
            baseline_outcome: Outcome::NoMotion,
            baseline_t_at_x_stop_s: None,
            baseline_v_at_x_stop_m_s: None,
            baseline_air_at_x_stop_kg: None,
            t_switch_s: sim.t_switch_s,
            x_switch_m: self.design.settings.switch_at_m,
            t_stop_s: sim.t_stop_s,
            x_stop_m: sim.x_stop_m,
            return_switch: None,
            home_time_s: None,
            home_x_m: self.at_design.machine.coordinate_offset_m,
            cycle_time_s: None,
            legs: Vec::new(),
            from_configured: None,
        }
    }

    /// `--stroke-only`: the design's stroke.
    fn stroke(&self, fine: &Params) -> Result<Traces, InverseError> {
        let check = simulate(&self.at_design, &SimOptions::default())?;
        let matches = check.result == self.design.simulate;
        if !matches {
            tracing::warn!("the design re-simulated differs from the result");
        }
        let stroke = simulate(fine, &trajectory(false))?;
        Ok(Traces {
            design: stroke.trajectory,
            design_matches_result: matches,
            x_stop_fine_m: stroke.result.x_stop_m,
            ..self.empty(Judge::Stroke)
        })
    }

    /// The design's steady cycle.
    fn cycle(&self, fine: &Params, steady: &SteadyCycle) -> Result<Traces, InverseError> {
        let quiet = SimOptions::default();
        // The design's steady cycle is one cycle from its steady state (deterministic).
        let again = simulate_cycle(&self.at_design, &steady.start, &quiet)?;
        let matches = again.result == steady.result;
        if !matches {
            tracing::warn!("the design's steady cycle re-run differs from the result");
        }
        let with_traj = trajectory(false);
        let (design, x_fine, rtol, cycles, residual) = match steady_state(
            fine,
            &with_traj,
            &SteadyOptions::default(),
            Some(&steady.start),
        ) {
            Ok(s) if s.completed() => (
                s.steady.trajectory,
                s.steady.result.x_stop_m,
                fine.solver.rtol,
                Some(s.cycles),
                Some(s.residual),
            ),
            // The fine plant's fixed point not found (or a cycle broke there): draw the design's
            // own steady cycle at its tolerance instead, and say so (`trace_rtol`).
            other => {
                tracing::warn!(
                    error = other.err().map(|e| e.to_string()),
                    "the fine steady cycle failed; plotting the design's own"
                );
                let c = simulate_cycle(&self.at_design, &steady.start, &with_traj)?;
                (
                    c.trajectory,
                    c.result.x_stop_m,
                    self.at_design.solver.rtol,
                    None,
                    None,
                )
            }
        };
        let r = &steady.result;
        Ok(Traces {
            design,
            design_matches_result: matches,
            trace_rtol: rtol,
            x_stop_fine_m: x_fine,
            fine_cycles: cycles,
            fine_residual: residual,
            t_stop_s: r.t_stop_s,
            x_stop_m: r.x_stop_m,
            return_switch: r.return_switch,
            home_time_s: r.home_time_s,
            cycle_time_s: r.cycle_time_s,
            legs: leg_spans(&self.at_design, steady),
            from_configured: Some(self.search_from_configured(steady)),
            ..self.empty(Judge::Cycle)
        })
    }

    /// The steady state from the configured first state.
    fn search_from_configured(&self, steady: &SteadyCycle) -> FromConfigured {
        let p = &self.at_design;
        let mut f = FromConfigured {
            first_precharge_pa: Carried::configured(p).p_a_pa,
            cycles: None,
            residual: None,
            outcome: None,
            precharge_pa: None,
            x_stop_m: None,
            total_air_kg: None,
            state_difference: None,
            error: None,
        };
        match steady_state(p, &SimOptions::default(), &SteadyOptions::default(), None) {
            Ok(s) => {
                f.cycles = Some(s.cycles);
                f.residual = s.residual.is_finite().then_some(s.residual);
                f.outcome = Some(s.steady.result.outcome);
                f.precharge_pa = Some(s.start.p_a_pa);
                f.x_stop_m = s.steady.result.x_stop_m;
                f.total_air_kg = Some(s.steady.result.air.total_kg);
                f.state_difference = Some(steady.start.relative_change(&s.start));
            }
            Err(e) => f.error = Some(e.to_string()),
        }
        f
    }
}

/// The legs of a steady cycle from its events: drive to the switch, brake to the stop, the
/// dwell at the stop, R1 to the return switch, R2 to home, the dwell at home to the cycle's end.
fn leg_spans(params: &Params, steady: &SteadyCycle) -> Vec<LegSpan> {
    let r = &steady.result;
    let (Some(t_stop), Some(rs), Some(home), Some(end)) =
        (r.t_stop_s, r.return_switch, r.home_time_s, r.cycle_time_s)
    else {
        return Vec::new();
    };
    let t_switch = r.forward.t_switch_s.unwrap_or(t_stop).min(t_stop);
    let r1 = (t_stop + params.cycle.dwell_stop_s).min(rs.t_s);
    let span = |leg, t_start_s, t_end_s| LegSpan {
        leg,
        t_start_s,
        t_end_s,
    };
    vec![
        span(Leg::Drive, 0.0, t_switch),
        span(Leg::Brake, t_switch, t_stop),
        span(Leg::DwellStop, t_stop, r1),
        span(Leg::RecoveredReturn, r1, rs.t_s),
        span(Leg::SuppliedReturn, rs.t_s, home),
        span(Leg::DwellHome, home, end),
    ]
}

/// The trajectory options; `plain`: the plain cylinder (the valves never switch, so lines 1
/// and 2 stay open and the exhaust vents throughout).
fn trajectory(plain: bool) -> SimOptions {
    SimOptions {
        trajectory: true,
        plain_cylinder: plain,
        ..SimOptions::default()
    }
}

/// The trajectory up to where it first reaches `x_stop` (interpolated there), and that sample.
fn cut_at(mut traj: Vec<Sample>, x_stop: Option<f64>) -> (Vec<Sample>, Option<Sample>) {
    let Some(xs) = x_stop else {
        return (traj, None);
    };
    match traj.iter().position(|s| s.x_m >= xs) {
        Some(k) if k > 0 => {
            let (a, b) = (traj[k - 1], traj[k]);
            let f = if b.x_m > a.x_m {
                (xs - a.x_m) / (b.x_m - a.x_m)
            } else {
                1.0
            };
            let cut = lerp_sample(&a, &b, f);
            traj.truncate(k);
            traj.push(cut);
            (traj, Some(cut))
        }
        _ => (traj, None),
    }
}

fn lerp_sample(a: &Sample, b: &Sample, f: f64) -> Sample {
    let l = |x: f64, y: f64| x + (y - x) * f;
    Sample {
        phase: a.phase,
        t_s: l(a.t_s, b.t_s),
        x_m: l(a.x_m, b.x_m),
        v_m_s: l(a.v_m_s, b.v_m_s),
        a_m_s2: l(a.a_m_s2, b.a_m_s2),
        p_w_pa: l(a.p_w_pa, b.p_w_pa),
        p_e_pa: l(a.p_e_pa, b.p_e_pa),
        p_a_pa: l(a.p_a_pa, b.p_a_pa),
        t_w_k: l(a.t_w_k, b.t_w_k),
        t_e_k: l(a.t_e_k, b.t_e_k),
        t_a_k: l(a.t_a_k, b.t_a_k),
        supply_air_kg: l(a.supply_air_kg, b.supply_air_kg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{DesignProblem, Optimizer, Payload};

    fn reference_design(judge: Judge) -> (Params, DesignResult) {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
        let p = recovol_model::config::load(&path, &[]).unwrap();
        let problem = DesignProblem::new(p.clone(), Payload::Single(p.machine.mass_kg))
            .unwrap()
            .with_judge(judge);
        let d = Optimizer::default().optimize(&problem).unwrap();
        (d.settings.applied_to(&p), d)
    }

    /// The plotted cycle is the design's steady cycle: it starts at home at the steady
    /// precharge, passes every leg in order, stops where the design stops and ends at home
    /// at the cycle time; every sample lies in its leg's span.
    #[test]
    fn the_cycle_traces_are_the_steady_cycle() {
        let (at, d) = reference_design(Judge::Cycle);
        let t = TracesStudy::new(at, &d).run().unwrap();
        let s = d.steady.as_ref().unwrap();
        assert!(t.design_matches_result);
        assert_eq!(t.judged_by, Judge::Cycle);
        let first = t.design.first().unwrap();
        let last = t.design.last().unwrap();
        assert!(first.t_s == 0.0 && first.x_m == t.home_x_m);
        assert!((first.p_a_pa - s.start.p_a_pa).abs() < 1e-4 * s.start.p_a_pa);
        // The plot (rtol 1e-10) and the design run (the config's 1e-6) differ by the design
        // run's integration error: 3.3e-6 s in the reference's cycle time, whose return on the
        // recovered air runs slowly home.
        assert!((last.t_s - s.result.cycle_time_s.unwrap()).abs() < 1e-5);
        assert!((last.x_m - t.home_x_m).abs() < 1e-9);
        assert!((t.x_stop_fine_m.unwrap() - s.result.x_stop_m.unwrap()).abs() < 1e-5);
        assert_eq!(t.legs.len(), 6);
        for w in t.legs.windows(2) {
            assert_eq!(w[0].t_end_s, w[1].t_start_s);
        }
        for smp in &t.design {
            let leg = smp.phase.expect("every sample of a cycle names its leg");
            let span = t.legs.iter().find(|l| l.leg == leg).unwrap();
            assert!(
                smp.t_s >= span.t_start_s - 1e-3 && smp.t_s <= span.t_end_s + 1e-3,
                "{leg:?} sample at {} outside {span:?}",
                smp.t_s
            );
        }
        let c = t.from_configured.as_ref().unwrap();
        assert!(c.error.is_none(), "{c:?}");
        assert!(c.state_difference.unwrap() < 1e-6, "{c:?}");
        assert!((c.x_stop_m.unwrap() - s.result.x_stop_m.unwrap()).abs() < 1e-6);
        // The plain cylinder's forward stroke, up to the design's stop.
        let b = t.baseline.last().unwrap();
        assert!((b.x_m - s.result.x_stop_m.unwrap()).abs() < 1e-9);
    }

    #[test]
    fn the_stroke_traces_are_the_stroke() {
        let (at, d) = reference_design(Judge::Stroke);
        let t = TracesStudy::new(at, &d).run().unwrap();
        assert!(t.design_matches_result);
        assert_eq!(t.judged_by, Judge::Stroke);
        assert!(t.legs.is_empty() && t.return_switch.is_none() && t.from_configured.is_none());
        assert!(t.design.iter().all(|s| s.phase.is_none()));
        let last = t.design.last().unwrap();
        assert!((last.x_m - d.simulate.x_stop_m.unwrap()).abs() < 1e-6);
    }
}
