//! The optimiser's answer on the reference machine, checked independently.

use std::path::Path;

use recovol_inverse::design::{DesignProblem, Optimizer, Payload, Settings};
use recovol_inverse::judge::Judge;
use recovol_model::cycle::{steady_state, CycleOutcome, SteadyOptions};
use recovol_model::{config, simulate, Outcome, Params, SimOptions};

/// The reference machine without its `[calibration.fit]`: these tests check the design, not
/// x_stop's interval (tests/coverage.rs and the CLI's tests/interval.rs do), so each
/// optimisation skips the interval's 1000 Monte Carlo steady states.
fn reference() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    let mut p = config::load(&path, &[]).expect("reference config loads");
    if let Some(c) = p.calibration.as_mut() {
        c.fit = None;
    }
    p
}

/// No design on a fine grid around the answer (same target, same limits) draws less air per
/// cycle by more than the optimiser's stated tolerance. Under the cycle a "recovered"
/// precharge is no variable: the grid runs over the volume (and the precharge axis only
/// restarts the iteration from another first state).
#[test]
fn no_better_design_on_a_fine_grid_around_the_cycle_optimum() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
    let opt = Optimizer::default();
    let best = opt.optimize(&problem).unwrap();
    assert_eq!(best.judged_by, Judge::Cycle);
    let air = best.steady.as_ref().unwrap().result.air.total_kg;
    let va = design.volume_m3;
    let mut checked = 0;
    for j in -8..=8 {
        let v_a = (best.settings.volume_m3 + j as f64 * 0.01 * (va.hi - va.lo)).clamp(va.lo, va.hi);
        let e = opt.evaluate(&problem, best.settings.precharge_pa, v_a);
        if e.feasible {
            checked += 1;
            assert!(
                e.air_kg >= air - best.air_tolerance_kg,
                "{v_a} m3 draws {} kg per cycle < optimum {air} kg - tolerance {}",
                e.air_kg,
                best.air_tolerance_kg
            );
        }
    }
    assert!(
        checked >= 5,
        "only {checked} feasible neighbours: the check is empty"
    );
}

/// The same for the stroke-only judgement, over (p_PB, V_A).
#[test]
fn no_better_design_on_a_fine_grid_around_the_stroke_optimum() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p, Payload::Single(34.0))
        .unwrap()
        .with_judge(Judge::Stroke);
    let opt = Optimizer::default();
    let best = opt.optimize(&problem).unwrap();
    let air = best.supply_air_kg + best.precharge_air_kg;
    let (pb, va) = (design.precharge_pa, design.volume_m3);
    let mut checked = 0;
    for i in -4..=4 {
        for j in -4..=4 {
            let p_pb = (best.settings.precharge_pa + i as f64 * 0.02 * (pb.hi - pb.lo))
                .clamp(pb.lo, pb.hi);
            let v_a =
                (best.settings.volume_m3 + j as f64 * 0.02 * (va.hi - va.lo)).clamp(va.lo, va.hi);
            let e = opt.evaluate(&problem, p_pb, v_a);
            if e.feasible {
                checked += 1;
                assert!(
                    e.air_kg >= air - best.air_tolerance_kg,
                    "({p_pb} Pa, {v_a} m3) draws {} kg < optimum {air} kg - tolerance {}",
                    e.air_kg,
                    best.air_tolerance_kg
                );
            }
        }
    }
    assert!(
        checked >= 5,
        "only {checked} feasible neighbours: the check is empty"
    );
}

/// The answer's steady cycle, re-computed with the model directly from the configured first
/// state (not the optimiser's warm starts), stops at the target and meets every limit.
#[test]
fn answer_steady_cycle_resimulates_within_tolerance_and_limits() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p.clone(), Payload::Single(34.0)).unwrap();
    let best = Optimizer::default().optimize(&problem).unwrap();
    let q = best.settings.applied_to(&p);
    let s = steady_state(&q, &SimOptions::default(), &SteadyOptions::default(), None).unwrap();
    let r = &s.steady.result;
    assert_eq!(r.outcome, CycleOutcome::Stopped);
    let x = r.x_stop_m.unwrap();
    assert!((x - design.target_x_m).abs() <= 1e-6, "root tolerance: {x}");
    let reported = best.steady.as_ref().unwrap();
    assert!((x - reported.result.x_stop_m.unwrap()).abs() < 1e-8);
    assert!((s.start.p_a_pa / best.settings.steady_precharge_pa.unwrap() - 1.0).abs() < 1e-8);
    let l = &design.limits;
    assert!(r.forward.peak_pressure_exhaust_pa <= l.peak_pressure_pa.unwrap());
    assert!(r.forward.peak_deceleration_m_s2 <= l.peak_deceleration_m_s2.unwrap());
    assert!(r.t_stop_s.unwrap() <= l.stroke_time_s.unwrap());
    assert!(r.cycle_time_s.unwrap() <= l.cycle_time_s.unwrap());
    assert_eq!(best.simulate, reported.result.forward);
}

/// The stroke-only answer, re-simulated with the model directly, stops at the target and
/// meets every limit.
#[test]
fn stroke_answer_resimulates_within_tolerance_and_limits() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p.clone(), Payload::Single(34.0))
        .unwrap()
        .with_judge(Judge::Stroke);
    let best = Optimizer::default().optimize(&problem).unwrap();
    let mut q = p.clone();
    q.recovery.precharge_pa = best.settings.precharge_pa;
    q.recovery.volume_m3 = best.settings.volume_m3;
    q.recovery.switch_at_m = best.settings.switch_at_m;
    q.validate().unwrap();
    let r = simulate(&q, &SimOptions::default()).unwrap().result;
    assert_eq!(r.outcome, Outcome::Stopped);
    assert!((r.x_stop_m.unwrap() - design.target_x_m).abs() <= design.tolerance_m);
    assert!(
        (r.x_stop_m.unwrap() - design.target_x_m).abs() <= 1e-6,
        "root tolerance"
    );
    let l = &design.limits;
    assert!(r.peak_pressure_exhaust_pa <= l.peak_pressure_pa.unwrap());
    assert!(r.peak_deceleration_m_s2 <= l.peak_deceleration_m_s2.unwrap());
    assert!(r.t_stop_s.unwrap() <= l.stroke_time_s.unwrap());
    assert_eq!(r, best.simulate, "the reported simulation is the answer's");
}

/// A binding limit is named: on the calibrated reference with a 0.62 s turn, judged by one
/// stroke, the stroke time shapes the answer (the least air without it takes 0.646 s).
#[test]
fn the_stroke_time_binds_and_is_reported() {
    let mut p = reference();
    p.design.as_mut().unwrap().limits.stroke_time_s = Some(0.62);
    let problem = DesignProblem::new(p, Payload::Single(34.0))
        .unwrap()
        .with_judge(Judge::Stroke);
    let best = Optimizer::default().optimize(&problem).unwrap();
    let st = best
        .limits
        .iter()
        .find(|l| l.name == "stroke_time")
        .unwrap();
    assert!(st.margin >= 0.0, "limit met: {st:?}");
    assert!(
        best.binding
            .iter()
            .any(|b| b.name == "stroke_time" && b.marginal_saving_kg.unwrap() > 0.0),
        "stroke_time should bind with a positive marginal saving: {:?} {:?}",
        best.binding,
        best.limits
    );
}

/// Judged by the cycle, the precharge is an output: no precharge bound binds, the reported
/// steady precharge is the steady state's, above ambient (what the design's own brake leaves),
/// and the cycle-time limit is met.
#[test]
fn under_the_cycle_the_precharge_never_binds() {
    let p = reference();
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
    let best = Optimizer::default().optimize(&problem).unwrap();
    assert!(best
        .binding
        .iter()
        .all(|b| !b.name.starts_with("precharge")));
    assert!(best
        .limits
        .iter()
        .any(|l| l.name == "cycle_time" && l.margin >= 0.0));
    let steady = best.steady.unwrap();
    assert_eq!(Some(steady.start.p_a_pa), best.settings.steady_precharge_pa);
    assert!(
        steady.start.p_a_pa > 1.5e5,
        "the brake leaves more than ambient in V_A"
    );
}

/// With `[design] return_switch_at` bounds the optimiser chooses x_R too. On a table whose
/// recovered air can move it back (80 N of dry friction, the calibrated 34 N plus 46) but only
/// slowly, x_R at home makes the cycle too long (no design within the 2.4 s limit); with x_R
/// free the return switch comes early enough (about 200 mm), fires there by position, and the
/// cycle time binds.
#[test]
fn the_return_switch_is_chosen_when_bounded() {
    let mut p = reference();
    p.machine.dry_friction_n = 80.0;
    let at_home = DesignProblem::new(p.clone(), Payload::Single(34.0)).unwrap();
    let e = Optimizer::default().optimize(&at_home).unwrap_err();
    assert!(e.to_string().contains("cycle_time"), "{e}");
    let bounds = recovol_model::params::Bounds { lo: 0.0, hi: 0.35 };
    p.design.as_mut().unwrap().return_switch_at_m = Some(bounds);
    let free = DesignProblem::new(p.clone(), Payload::Single(34.0)).unwrap();
    let best = Optimizer::default().optimize(&free).unwrap();
    let x_r = best
        .settings
        .return_switch_at_m
        .expect("x_R is a design variable");
    assert!(bounds.lo < x_r && x_r <= bounds.hi, "{x_r}");
    let steady = best.steady.as_ref().unwrap();
    let sw = steady.result.return_switch.unwrap();
    assert_eq!(sw.reason, recovol_model::cycle::SwitchReason::Position);
    assert!((sw.x_m - x_r).abs() < 1e-9, "{} vs {x_r}", sw.x_m);
    let limit = p.design.unwrap().limits.cycle_time_s.unwrap();
    assert!(steady.result.cycle_time_s.unwrap() <= limit);
    assert!(
        best.binding.iter().any(|b| b.name == "cycle_time"),
        "{:?}",
        best.binding
    );
}

/// With the precharge from the supply it stays a design variable under the cycle: the steady
/// precharge is the regulated p_PB itself, and the air per cycle counts the regulator's top-up.
#[test]
fn a_supply_precharge_stays_a_variable_under_the_cycle() {
    let mut p = reference();
    p.recovery.precharge_source = recovol_model::params::PrechargeSource::Supply;
    let d = p.design.as_mut().unwrap();
    d.precharge_pa.hi = p.supply.pressure_pa;
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
    let best = Optimizer::default().optimize(&problem).unwrap();
    let s = &best.settings;
    // The same to rounding: the iteration carries the state scaled to order one and back.
    let steady = s.steady_precharge_pa.expect("a steady precharge");
    assert!(
        (steady / s.precharge_pa - 1.0).abs() < 1e-14,
        "{steady} vs {}",
        s.precharge_pa
    );
    let a = best.steady.as_ref().unwrap().result.air;
    let parts = a.forward_supply_kg + a.return_supply_kg + a.topup_kg;
    assert!((a.total_kg / parts - 1.0).abs() < 1e-15);
    // A fixed precharge above what the brake leaves must be topped up every cycle.
    let high = Settings {
        precharge_pa: 500e3,
        ..*s
    };
    let q = high.applied_to(&reference_supply());
    let c = steady_state(&q, &SimOptions::default(), &SteadyOptions::default(), None).unwrap();
    assert!(c.steady.result.air.topup_kg > 0.0);
}

fn reference_supply() -> Params {
    let mut p = reference();
    p.recovery.precharge_source = recovol_model::params::PrechargeSource::Supply;
    p
}
