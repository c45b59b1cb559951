//! `cylinder.initial_state = "steady-cycle"` (docs/model.md "The stroke, as events", Start): a
//! single stroke from what the machine's steady cycle leaves in W and E, with A set to the
//! precharge. Each test says what it catches.

use recovol_model::cycle::{steady_state, SteadyOptions};
use recovol_model::params::{Heat, InitialState, Params, PrechargeSource};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, ModelError, Outcome, SimOptions, Stroke};

fn run(p: &Params) -> Stroke {
    let o = SimOptions {
        trajectory: true,
        ..Default::default()
    };
    simulate(p, &o).expect("simulates")
}

fn steady_start(mut p: Params) -> Params {
    p.cylinder.initial_state = InitialState::SteadyCycle;
    p
}

/// The stroke is the forward stroke of the bench cycle's steady state (the machine's cycle with
/// A reset to the precharge before every stroke), found here from the configured first state:
/// the same fixed point, so the same stop to the iteration's tolerance. The stroke starts with A
/// at exactly (p_PB, T_B), above the supply here as Table 2's 700 kPa rows are, and E at the
/// supply pressure the return and the dwell at home leave. Catches a stroke that starts from
/// the configured state, or from a cycle whose precharge was not reset.
#[test]
fn the_stroke_is_the_bench_cycles_steady_forward_stroke() {
    let mut p = reference_params();
    p.recovery.precharge_pa = 700e3;
    let s = run(&steady_start(p.clone()));
    assert_eq!(s.result.outcome, Outcome::Stopped);
    let mut bench = p.clone();
    bench.recovery.precharge_source = PrechargeSource::Supply;
    let cycle = steady_state(
        &bench,
        &SimOptions::default(),
        &SteadyOptions::default(),
        None,
    )
    .expect("the bench cycle has a steady state");
    let forward = cycle.steady.result.forward;
    let (x, x_cycle) = (s.result.x_stop_m.unwrap(), forward.x_stop_m.unwrap());
    assert!(
        (x - x_cycle).abs() < 1e-7,
        "stroke {x} m, steady cycle {x_cycle} m"
    );
    let configured = run(&p).result.x_stop_m.unwrap();
    assert!(
        (x - configured).abs() > 1e-3,
        "the steady start must differ from the configured one: {x} vs {configured}"
    );
    let first = s.trajectory.first().unwrap();
    assert_eq!(first.p_a_pa, 700e3);
    assert!((first.t_a_k - p.ambient.temperature_k).abs() < 1e-9);
    let p_m = p.supply.pressure_pa;
    assert!(
        ((first.p_e_pa - p_m) / p_m).abs() < 1e-3,
        "E at {} Pa",
        first.p_e_pa
    );
}

/// With strong wall heat (h = 200 W/(m2 K), walls at T_B) and a 5 s dwell at home, the dwell
/// cools W and E to T_B with W vented to p_B and E filled to p_M: the steady-cycle start is then
/// the configured state with p_E0 = p_M, and the two strokes stop at the same point. Catches a
/// start that keeps the wrong chamber's state, or the return's state instead of the dwell's.
#[test]
fn a_long_cooling_dwell_leaves_supply_in_e_and_ambient_in_w() {
    let mut p = reference_params();
    p.heat = Some(Heat {
        coefficient_w_m2_k: 200.0,
        wall_temperature_k: p.ambient.temperature_k,
    });
    p.cycle.dwell_home_s = 5.0;
    let x = run(&steady_start(p.clone())).result.x_stop_m.unwrap();
    p.cylinder.initial_pressure_exhaust_pa = p.supply.pressure_pa;
    let x_configured = run(&p).result.x_stop_m.unwrap();
    assert!(
        (x - x_configured).abs() < 1e-8,
        "steady-cycle start {x} m, configured p_E0 = p_M {x_configured} m"
    );
}

/// A machine whose return cannot get home ((p_M - p_B) F_R < P0 < (p_M - p_B) F_p: the supply
/// moves the table out but not back) has no steady cycle: the stroke is an error that names
/// the key and the outcome, not a stroke from some other state.
#[test]
fn a_cycle_that_never_gets_home_has_no_steady_start() {
    let mut p = reference_params();
    let drive = p.supply.pressure_pa - p.ambient.pressure_pa;
    let (fp, fr) = (p.cylinder.piston_area_m2(), p.cylinder.rod_side_area_m2());
    p.machine.dry_friction_n = drive * (0.5 * fp + 0.5 * fr);
    assert_eq!(run(&p).result.outcome, Outcome::Stopped);
    let e = simulate(&steady_start(p), &SimOptions::default()).unwrap_err();
    assert!(matches!(e, ModelError::NoSteadyStart { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("steady-cycle") && msg.contains("no_return"),
        "{msg}"
    );
}

/// The outcome named in that error is the one the JSON writes.
#[test]
fn outcome_names_are_the_json_names() {
    use recovol_model::cycle::CycleOutcome::*;
    for o in [Stopped, EndOfStroke, NoMotion, NoReturn] {
        assert_eq!(serde_json::to_value(o).unwrap(), o.as_str());
    }
}

/// Near a stop that only just holds (dry friction 105 N, no viscous friction) the reference
/// machine's bench cycle settles only to the integration's scatter: the iteration to 1e-8 ends
/// without a steady state (residual ~1e-7), and the start is then taken to 1e-6. Its stop agrees
/// within 1e-7 m (a tenth of the stroke's own accuracy, docs/model.md "Numerics") with a deeper
/// Anderson iteration (depth 5) that does reach 1e-8. Catches a stroke that fails there, or a
/// fallback that stops far from the fixed point.
#[test]
fn a_cycle_settling_only_to_the_integrators_scatter_still_starts() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    let mut p = recovol_model::config::load(&path, &[]).expect("reference config loads");
    p.machine.dry_friction_n = 104.96198263646805;
    p.machine.viscous_friction_n_s_m = 0.0;
    p.recovery.switch_at_m = 0.038737569953503824;
    p.cylinder.stroke_m = 1.1722894673590099;
    p.recovery.precharge_pa = 400e3;
    // The configured first state with the rod side vented, where the iteration stalls.
    p.cylinder.initial_pressure_exhaust_pa = p.ambient.pressure_pa;
    let mut bench = p.clone();
    bench.recovery.precharge_source = PrechargeSource::Supply;
    let o = SimOptions::default();
    let strict = steady_state(&bench, &o, &SteadyOptions::default(), None).unwrap_err();
    assert!(
        matches!(strict, ModelError::NoSteadyState { residual, .. } if residual < 1e-6),
        "{strict:?}"
    );
    let deep = SteadyOptions {
        depth: 5,
        ..SteadyOptions::default()
    };
    let reference = steady_state(&bench, &o, &deep, None).expect("depth 5 converges");
    let x_ref = reference.steady.result.forward.x_stop_m.unwrap();
    let x = run(&steady_start(p)).result.x_stop_m.unwrap();
    assert!((x - x_ref).abs() < 1e-7, "{x} m against {x_ref} m");
}
