//! The optimiser's answer on the reference machine, checked independently.

use std::path::Path;

use recovol_inverse::design::{DesignProblem, Optimizer, Payload};
use recovol_model::{config, simulate, Outcome, Params, SimOptions};

fn reference() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    config::load(&path, &[]).expect("reference config loads")
}

/// No design on a fine grid around the answer (same target, same limits) draws less air by
/// more than the optimiser's stated tolerance.
#[test]
fn no_better_design_on_a_fine_grid_around_the_optimum() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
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

/// The answer, re-simulated with the model directly, stops at the target and meets every limit.
#[test]
fn answer_resimulates_within_tolerance_and_limits() {
    let p = reference();
    let design = p.design.clone().unwrap();
    let problem = DesignProblem::new(p.clone(), Payload::Single(34.0)).unwrap();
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

/// A binding limit is named: on the calibrated reference the stroke time shapes the answer.
#[test]
fn the_stroke_time_binds_and_is_reported() {
    let p = reference();
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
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
