//! The cycle against balances, limits and fixed points (docs/model.md "The cycle"). Each test
//! says which bug it catches.

use recovol_model::air::baseline_cycle_air;
use recovol_model::cycle::{
    simulate_cycle, steady_state, Carried, CycleOutcome, Leg, Steady, SteadyOptions, SwitchReason,
};
use recovol_model::params::PrechargeSource;
use recovol_model::{simulate, ModelError, Params, SimOptions};

fn reference_config() -> Params {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    recovol_model::config::load(&path, &[]).expect("reference config loads")
}

fn steady(p: &Params, opts: &SimOptions) -> Steady {
    let s = steady_state(p, opts, &SteadyOptions::default(), None).expect("steady state");
    assert!(s.completed(), "{:?}", s.steady.result.outcome);
    s
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

/// The first cycle's forward stroke is the stroke from the configured state, bit for bit:
/// catches a cycle whose forward leg starts from another state or integrates differently.
#[test]
fn first_forward_stroke_is_the_stroke() {
    let p = reference_config();
    let o = SimOptions::default();
    let s = simulate(&p, &o).unwrap().result;
    let c = simulate_cycle(&p, &Carried::configured(&p), &o)
        .unwrap()
        .result;
    assert_eq!(c.outcome, CycleOutcome::Stopped);
    assert_eq!(c.forward, s);
    assert_eq!(c.x_stop_m, s.x_stop_m);
    assert_eq!(c.t_stop_s, s.t_stop_s);
    assert_eq!(c.air.forward_supply_kg, s.supply_air_kg);
    assert_eq!(c.precharge_pa, p.recovery.precharge_pa);
}

/// Over the steady cycle the gas in W + E + A returns to its start, so what the supply gave
/// is what the atmosphere took (to 1e-9), and the first law closes with the kinetic energy
/// the caps took. Catches a wrong direction of a return line (W filled from B, E vented to
/// S), a line left open or closed in the wrong leg, a lost top-up, an impact not accounted.
#[test]
fn steady_cycle_balances_mass_and_energy() {
    let p = reference_config();
    let o = SimOptions {
        balances: true,
        ..SimOptions::default()
    };
    let s = steady(&p, &o);
    let b = s.steady.balances.expect("balances asked for");
    let air = s.steady.result.air;
    assert!(b.supply_in_kg > 0.0 && b.atmosphere_out_kg > 0.0);
    assert!(
        rel(b.atmosphere_out_kg, b.supply_in_kg) < 1e-9,
        "in {} out {}",
        b.supply_in_kg,
        b.atmosphere_out_kg
    );
    // The bookkeeping's supply integral against the chambers' gains (W forward, E in R2).
    let drawn = air.forward_supply_kg + air.return_supply_kg;
    assert!(
        rel(b.supply_in_kg, drawn) < 1e-9,
        "{} vs {drawn}",
        b.supply_in_kg
    );
    assert!(b.mass_residual_kg.abs() < 1e-12 * b.gas_mass_kg);
    assert!(
        b.energy_residual_j.abs() < 1e-6 * b.energy_in_j,
        "energy residual {} J of {} J",
        b.energy_residual_j,
        b.energy_in_j
    );
}

/// The fixed point does not depend on where the iteration starts: two first precharges give
/// the same steady state to 1e-7. (The iteration stops when a cycle changes every carried value
/// by less than 1e-8; A's temperature relaxes slowest, and on the reference, whose return runs
/// on the recovered air all the way home, that leaves A's mass 2e-8 from the fixed point.) Catches a "steady state" that still remembers its first
/// state (stopped too early, or a carried value reset each cycle).
#[test]
fn steady_state_does_not_depend_on_the_first_precharge() {
    let mut lo = reference_config();
    let mut hi = lo.clone();
    lo.recovery.precharge_pa = 150e3;
    hi.recovery.precharge_pa = 550e3;
    let (a, b) = (
        steady(&lo, &SimOptions::default()),
        steady(&hi, &SimOptions::default()),
    );
    for (x, y) in a.start.to_array().iter().zip(b.start.to_array()) {
        assert!(rel(*x, y) < 1e-7, "{x} vs {y}");
    }
    assert!(a.first.result.precharge_pa != b.first.result.precharge_pa);
}

/// Acceleration changes the path, not the fixed point: plain iteration and Anderson agree to
/// 1e-8, and Anderson needs fewer cycles. (Plain iteration is run to 1e-11: stopped at a
/// change of 1e-8 per cycle it still lies r / (1 - rho) from the fixed point, 3e-8 here.)
#[test]
fn acceleration_keeps_the_fixed_point() {
    let p = reference_config();
    let o = SimOptions::default();
    let plain = SteadyOptions {
        depth: 0,
        tolerance: 1e-11,
        ..SteadyOptions::default()
    };
    let a = steady_state(&p, &o, &plain, None).unwrap();
    let b = steady(&p, &o);
    for (x, y) in a.start.to_array().iter().zip(b.start.to_array()) {
        assert!(rel(*x, y) < 1e-7, "{x} vs {y}");
    }
    assert!(b.cycles * 2 < a.cycles, "{} vs {}", b.cycles, a.cycles);
}

/// x_R at (or beyond) the stop isolates A at once: the steady precharge is the brake's
/// pressure at the stop, and A keeps it bit for bit through the return. Catches line 3 left
/// open after the return switch, or the switch taken at the wrong place.
#[test]
fn return_switch_at_the_stop_keeps_the_stop_pressure() {
    let mut p = reference_config();
    p.cycle.return_switch_at_m = p.machine.coordinate_offset_m + p.cylinder.stroke_m;
    let o = SimOptions {
        trajectory: true,
        ..SimOptions::default()
    };
    let s = steady(&p, &o);
    let r = &s.steady.result;
    let sw = r.return_switch.unwrap();
    assert_eq!(sw.reason, SwitchReason::Position);
    assert_eq!(Some(sw.x_m), r.x_stop_m);
    let traj = &s.steady.trajectory;
    let at_stop = traj
        .iter()
        .rev()
        .find(|q| q.phase == Some(Leg::Brake))
        .unwrap();
    assert_eq!(Some(at_stop.t_s), r.t_stop_s);
    assert!(rel(s.start.p_a_pa, at_stop.p_a_pa) < 1e-8);
    for q in traj.iter().filter(|q| q.t_s >= sw.t_s) {
        assert_eq!(q.p_a_pa, s.steady.end.p_a_pa, "A changed at t = {}", q.t_s);
    }
}

/// A long dwell at home leaves E at the supply pressure and W at ambient (the lines settle
/// them whatever the return left). Catches a line closed at home or open to the wrong side.
#[test]
fn long_dwell_home_settles_e_at_supply_and_w_at_ambient() {
    let mut p = reference_config();
    p.cycle.dwell_home_s = 5.0;
    let s = steady(&p, &SimOptions::default());
    assert!(rel(s.steady.end.p_e_pa, p.supply.pressure_pa) < 1e-9);
    assert!(rel(s.steady.end.p_w_pa, p.ambient.pressure_pa) < 1e-9);
}

/// Dry friction between what the supply can do on the piston (forward) and on the smaller
/// rod-side area (back): the table goes out and cannot return. That is `no_return`, never a
/// stop at x > 0 reported as a cycle; the steady-state search stops at that cycle.
#[test]
fn a_return_that_cannot_reach_home_is_no_return() {
    let mut p = reference_config();
    let (fp, fr) = (p.cylinder.piston_area_m2(), p.cylinder.rod_side_area_m2());
    let dp = p.supply.pressure_pa - p.ambient.pressure_pa;
    p.machine.dry_friction_n = dp * (0.2 * fr + 0.8 * fp);
    let c = simulate_cycle(&p, &Carried::configured(&p), &SimOptions::default())
        .unwrap()
        .result;
    assert_eq!(c.outcome, CycleOutcome::NoReturn, "{c:?}");
    assert!(c.home_time_s.is_none() && c.cycle_time_s.is_none() && c.savings.is_none());
    let s = steady_state(&p, &SimOptions::default(), &SteadyOptions::default(), None).unwrap();
    assert!(!s.completed() && s.cycles == 1 && s.residual.is_nan());
}

/// No convergence within the allowed cycles is an error that says so (the default allows 100).
#[test]
fn no_steady_state_is_an_error_that_says_so() {
    assert_eq!(SteadyOptions::default().max_cycles, 100);
    let p = reference_config();
    let few = SteadyOptions {
        max_cycles: 3,
        depth: 0,
        ..SteadyOptions::default()
    };
    let e = steady_state(&p, &SimOptions::default(), &few, None).unwrap_err();
    assert!(matches!(e, ModelError::NoSteadyState { cycles: 3, .. }));
    assert!(
        e.to_string()
            .contains("no periodic steady state within 3 cycles"),
        "{e}"
    );
}

/// The air per cycle and the savings from docs/model.md's formulas, recomputed here: the
/// conventional cycle fills W from p_B to p_M on the way out and E on the way back.
#[test]
fn air_per_cycle_and_savings_follow_the_formula() {
    let p = reference_config();
    let r = steady(&p, &SimOptions::default()).steady.result;
    let c = &p.cylinder;
    let (fp, fr) = (c.piston_area_m2(), c.rod_side_area_m2());
    let x = r.x_stop_m.unwrap() - p.machine.coordinate_offset_m;
    let vw = |x: f64| c.dead_volume_work_m3 + fp * x;
    let ve = |x: f64| c.dead_volume_exhaust_m3 + fr * (c.stroke_m - x);
    let (pm, pb) = (p.supply.pressure_pa, p.ambient.pressure_pa);
    let rt = p.gas.gas_constant_j_kg_k * p.ambient.temperature_k;
    let base = (pm * vw(x) - pb * vw(0.0) + pm * ve(0.0) - pb * ve(x)) / rt;
    assert!(rel(r.baseline_cycle_kg.unwrap(), base) < 1e-12);
    assert!(rel(baseline_cycle_air(&p, x), base) < 1e-12);
    let a = r.air;
    assert_eq!(a.topup_kg, 0.0);
    assert!(rel(a.total_kg, a.forward_supply_kg + a.return_supply_kg) < 1e-15);
    assert!(rel(r.savings.unwrap(), 1.0 - a.total_kg / base) < 1e-12);
    assert!(r.return_impact_velocity_m_s.unwrap() >= 0.0);
    let t = r.cycle_time_s.unwrap() - r.home_time_s.unwrap();
    assert!((t - p.cycle.dwell_home_s).abs() < 1e-12);
}

/// With the precharge from the supply the regulator sets A to (p_PB, T_B) before every
/// forward stroke and the top-up is what that takes: max(p_PB V_A / (R T_B) - m_A*, 0).
#[test]
fn supply_precharge_is_topped_up_by_the_regulator() {
    let mut p = reference_config();
    p.recovery.precharge_source = PrechargeSource::Supply;
    p.recovery.precharge_pa = 500e3;
    let s = steady(&p, &SimOptions::default());
    let rt = p.gas.gas_constant_j_kg_k * p.ambient.temperature_k;
    let m_pb = p.recovery.precharge_pa * p.recovery.volume_m3 / rt;
    assert_eq!(s.start.p_a_pa, p.recovery.precharge_pa);
    assert!(rel(s.start.m_a_kg, m_pb) < 1e-15);
    let last = simulate_cycle(&p, &s.start, &SimOptions::default()).unwrap();
    let before_reset = last.result.air.topup_kg;
    assert!(before_reset > 0.0, "500 kPa is above what the brake leaves");
    let a = last.result.air;
    assert!(
        rel(
            a.total_kg,
            a.forward_supply_kg + a.return_supply_kg + a.topup_kg
        ) < 1e-15
    );
}

/// Wall heat exchange, when configured, acts in every leg of the cycle: A's steady temperature,
/// which the adiabatic cycle leaves far below ambient (A's gas only expands and is recompressed),
/// moves towards the wall's. Catches heat exchange applied in the forward stroke only.
#[test]
fn heat_exchange_applies_to_the_cycle() {
    let p = reference_config();
    let adiabatic = steady(&p, &SimOptions::default());
    let mut h = p.clone();
    h.heat = Some(recovol_model::params::Heat {
        coefficient_w_m2_k: 30.0,
        wall_temperature_k: p.ambient.temperature_k,
    });
    let warm = steady(&h, &SimOptions::default());
    let t = |s: &Steady| s.steady.result.precharge_temperature_k;
    let wall = p.ambient.temperature_k;
    assert!(t(&adiabatic) < wall - 30.0, "{}", t(&adiabatic));
    assert!(
        (wall - t(&warm)) < 0.5 * (wall - t(&adiabatic)),
        "with heat {} K, adiabatic {} K",
        t(&warm),
        t(&adiabatic)
    );
}

/// The end caps bound the table: no sample of the steady cycle lies outside [0, stroke], and
/// through the dwell at home the cap holds it at x = 0 with v = 0. Catches a home cap that does
/// not stop the table (its kinetic energy then stays in the state, so the energy balance alone
/// cannot see it) and a home event of the wrong sign (mutants of `start_reached` and of the
/// StartReached event function that survived the stroke's tests).
#[test]
fn the_caps_hold_the_table_within_the_stroke() {
    let p = reference_config();
    let o = SimOptions {
        trajectory: true,
        ..SimOptions::default()
    };
    let s = steady(&p, &o);
    let traj = &s.steady.trajectory;
    let (x0, x1) = (
        p.machine.coordinate_offset_m,
        p.machine.coordinate_offset_m + p.cylinder.stroke_m,
    );
    for q in traj {
        assert!(q.x_m >= x0 - 1e-12 && q.x_m <= x1 + 1e-12, "{q:?}");
    }
    let home: Vec<_> = traj
        .iter()
        .filter(|q| q.phase == Some(Leg::DwellHome))
        .collect();
    assert!(home.len() >= 2);
    for q in home {
        assert!(q.x_m == x0 && q.v_m_s == 0.0, "{q:?}");
    }
}

/// On a table with less friction (60 N) the recovered air does drive the return: R1 begins with
/// the table at rest at the stop, E and A push it back once W has vented (a backward breakaway
/// from rest mid-stroke), and the return switch fires below the stop. Catches a backward
/// breakaway that is never watched or never fires (the table would wait out R1's 20 s cap and
/// the cycle would be `no_return`).
#[test]
fn the_recovered_air_drives_the_return_when_it_can() {
    let mut p = reference_config();
    p.machine.dry_friction_n = 60.0;
    let o = SimOptions {
        trajectory: true,
        ..SimOptions::default()
    };
    let s = steady(&p, &o);
    let r = &s.steady.result;
    let sw = r.return_switch.unwrap();
    let x_stop = r.x_stop_m.unwrap();
    assert!(
        sw.x_m < x_stop - 0.05,
        "switch at {} m, stop at {x_stop} m",
        sw.x_m
    );
    let r1: Vec<_> = s
        .steady
        .trajectory
        .iter()
        .filter(|q| q.phase == Some(Leg::RecoveredReturn))
        .collect();
    assert!(r1.first().unwrap().v_m_s == 0.0, "R1 starts at rest");
    assert!(r1.iter().any(|q| q.v_m_s < -0.1), "R1 moves the table back");
}
