//! The strokes a reviewer looks at: the design's, with its trajectory, and the plain
//! cylinder's (no recovery: the valves never switch, so the exhaust vents throughout) up to
//! the design's stop.
//!
//! The plotted strokes are integrated at a tighter tolerance than the design run (`rtol`
//! 1e-10 instead of the config's): the accepted steps are then short enough that the curves
//! drawn through them are smooth (the config's tolerance takes ~100 steps per stroke). The
//! design's own numbers stay those of the design run; [`Traces::x_stop_fine_m`] says how far
//! the fine run's stop lies from it.

use serde::Serialize;

use recovol_model::{simulate, Outcome, Params, Sample, SimOptions};

use crate::design::DesignResult;
use crate::error::InverseError;

/// The relative tolerance of the plotted strokes.
pub const TRACE_RTOL: f64 = 1e-10;

/// The strokes drawn in the Figure 2 style plots.
#[derive(Clone, Debug, Serialize)]
pub struct Traces {
    /// The payload the traces are at, kg (the nominal one).
    pub mass_kg: f64,
    pub design: Vec<Sample>,
    /// Whether re-simulating the design gave exactly `simulate` of the design result (it
    /// must: the same deterministic computation).
    pub design_matches_result: bool,
    /// The relative tolerance the plotted strokes were integrated at.
    pub trace_rtol: f64,
    /// x_stop of the plotted (fine) design stroke, m.
    pub x_stop_fine_m: Option<f64>,
    /// The plain cylinder (no recovery) up to x_stop (or its end of stroke).
    pub baseline: Vec<Sample>,
    pub baseline_outcome: Outcome,
    /// When the plain cylinder reaches x_stop, s, and its velocity there, m/s.
    pub baseline_t_at_x_stop_s: Option<f64>,
    pub baseline_v_at_x_stop_m_s: Option<f64>,
    /// Supply air the plain cylinder has drawn by then, kg.
    pub baseline_air_at_x_stop_kg: Option<f64>,
    pub t_switch_s: Option<f64>,
    pub x_switch_m: f64,
    pub t_stop_s: Option<f64>,
    pub x_stop_m: Option<f64>,
}

/// The two strokes of a design at one payload.
#[derive(Clone, Debug)]
pub struct TracesStudy<'a> {
    /// The plant at the design's settings and the payload drawn.
    at_design: Params,
    design: &'a DesignResult,
}

impl<'a> TracesStudy<'a> {
    /// `at_design`: the plant with the design's settings, at the payload to draw.
    pub fn new(at_design: Params, design: &'a DesignResult) -> Self {
        TracesStudy { at_design, design }
    }

    /// Simulate both strokes.
    pub fn run(&self) -> Result<Traces, InverseError> {
        let check = simulate(&self.at_design, &SimOptions::default())?;
        let matches = check.result == self.design.simulate;
        if !matches {
            tracing::warn!("the design re-simulated differs from the result");
        }
        let mut fine = self.at_design.clone();
        fine.solver.rtol = fine.solver.rtol.min(TRACE_RTOL);
        let stroke = simulate(&fine, &with_trajectory(false))?;
        let base = simulate(&fine, &with_trajectory(true))?;
        let x_stop = self.design.simulate.x_stop_m;
        let (baseline, reach) = cut_at(base.trajectory, x_stop);
        Ok(Traces {
            mass_kg: self.at_design.machine.mass_kg,
            design: stroke.trajectory,
            design_matches_result: matches,
            trace_rtol: fine.solver.rtol,
            x_stop_fine_m: stroke.result.x_stop_m,
            baseline,
            baseline_outcome: base.result.outcome,
            baseline_t_at_x_stop_s: reach.map(|s| s.t_s),
            baseline_v_at_x_stop_m_s: reach.map(|s| s.v_m_s),
            baseline_air_at_x_stop_kg: reach.map(|s| s.supply_air_kg),
            t_switch_s: self.design.simulate.t_switch_s,
            x_switch_m: self.design.settings.switch_at_m,
            t_stop_s: self.design.simulate.t_stop_s,
            x_stop_m: x_stop,
        })
    }
}

/// The trajectory options; `plain`: the plain cylinder (the valves never switch, so lines 1
/// and 2 stay open and the exhaust vents throughout).
fn with_trajectory(plain: bool) -> SimOptions {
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
