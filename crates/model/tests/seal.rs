//! The pressure-dependent seal friction (`machine.seal_friction`, docs/model.md "Motion"): the
//! dry friction P0 + k_s F_p |p_W - p_E|. Each test says what it catches.

use recovol_model::cycle::{steady_state, SteadyOptions};
use recovol_model::params::Params;
use recovol_model::testing::reference_params;
use recovol_model::{simulate, Outcome, SimOptions, Stroke};

fn run(p: &Params) -> Stroke {
    let o = SimOptions {
        trajectory: true,
        balances: true,
        ..Default::default()
    };
    simulate(p, &o).expect("simulates")
}

fn with_seal(k_s: f64) -> Params {
    let mut p = reference_params();
    p.machine.seal_friction = k_s;
    p
}

fn piston_area(p: &Params) -> f64 {
    p.cylinder.piston_area_m2()
}

/// At the start E holds p_B and W fills from the supply: the table breaks away when
/// (p_W - p_B) F_p = P0 + k_s F_p (p_W - p_B), i.e. at p_W = p_B + P0 / ((1 - k_s) F_p). The
/// state logged at the breakaway event gives p_W to the event's accuracy. Catches a breakaway
/// event that ignores the seal term, or takes it with the wrong sign.
#[test]
fn breakaway_pressure_follows_the_seal_term() {
    for k_s in [0.0, 0.05, 0.2] {
        let p = with_seal(k_s);
        let s = run(&p);
        let moving = s.trajectory.iter().position(|q| q.v_m_s > 0.0).unwrap();
        let at = &s.trajectory[moving - 1];
        let p_b = p.ambient.pressure_pa;
        let expected = p_b + p.machine.dry_friction_n / ((1.0 - k_s) * piston_area(&p));
        assert!(
            ((at.p_w_pa - expected) / expected).abs() < 1e-6,
            "k_s = {k_s}: breakaway at p_W = {} Pa, expected {expected} Pa",
            at.p_w_pa
        );
        assert_eq!(
            at.p_e_pa, p_b,
            "E is still at ambient when the table breaks away"
        );
    }
}

/// Friction that grows with the pressure difference brakes harder: the stop comes earlier for
/// every larger k_s, and the friction's verdict at the stop (`holds`) is |F_net| <= P0 + k_s
/// F_p |p_W - p_E| from the last logged state. Catches a seal term left out of the motion or
/// of the static check.
#[test]
fn stop_comes_earlier_as_seal_friction_grows() {
    let mut last = f64::INFINITY;
    for k_s in [0.0, 0.02, 0.05, 0.1] {
        let p = with_seal(k_s);
        let s = run(&p);
        assert_eq!(s.result.outcome, Outcome::Stopped, "k_s = {k_s}");
        let x = s.result.x_stop_m.unwrap();
        assert!(
            x < last - 1e-4,
            "k_s = {k_s}: stop at {x} m, previous {last} m"
        );
        last = x;
        let q = s.trajectory.last().unwrap();
        let (fp, fr) = (piston_area(&p), p.cylinder.rod_side_area_m2());
        let f = q.p_w_pa * fp - q.p_e_pa * fr - p.ambient.pressure_pa * (fp - fr);
        let friction = p.machine.dry_friction_n + k_s * fp * (q.p_w_pa - q.p_e_pa).abs();
        assert_eq!(s.result.holds, Some(f.abs() <= friction), "k_s = {k_s}");
    }
}

/// The friction work the energy bookkeeping integrates includes the seal term: the first law
/// over W + E + A closes for the stroke and for the steady cycle (the return legs slide back
/// with the seal friction too). Catches a seal force in the motion but not in the work, or a
/// wrong sign of it backwards.
#[test]
fn energy_balances_close_with_seal_friction() {
    let p = with_seal(0.08);
    let b = run(&p).diagnostics.balances.expect("balances");
    let e = b.energy_residual_j.abs() / b.energy_in_j;
    assert!(
        e < 1e-5,
        "stroke: energy residual {e:e} of {} J",
        b.energy_in_j
    );
    assert!(b.mass_residual_kg.abs() < 1e-9 * b.gas_mass_kg);
    let o = SimOptions {
        balances: true,
        ..Default::default()
    };
    let s = steady_state(&p, &o, &SteadyOptions::default(), None).expect("steady state");
    assert!(s.completed(), "{:?}", s.steady.result.outcome);
    let b = s.steady.balances.expect("balances");
    let e = b.energy_residual_j.abs() / b.energy_in_j;
    assert!(
        e < 1e-5,
        "cycle: energy residual {e:e} of {} J",
        b.energy_in_j
    );
    // The steady cycle ends where it began to the iteration's tolerance (1e-8 of each carried
    // value), so what the supply gave is what the atmosphere took to that tolerance.
    let imbalance = (b.atmosphere_out_kg - b.supply_in_kg) / b.supply_in_kg;
    assert!(
        imbalance.abs() < 1e-8,
        "in {} kg, out {} kg over the steady cycle ({} cycles, residual {:e})",
        b.supply_in_kg,
        b.atmosphere_out_kg,
        s.cycles,
        s.residual
    );
}

/// The supply can no longer beat the friction once k_s F_p (p_M - p_B) + P0 exceeds the
/// largest driving force (p_M - p_B) F_p: `no_motion` at once, just above that level, and a
/// stroke just below it. Catches a no-motion screen that ignores the seal term (the stroke
/// would then integrate towards an equilibrium it never leaves).
#[test]
fn no_motion_threshold_includes_the_seal_term() {
    let mut p = reference_params();
    let drive = (p.supply.pressure_pa - p.ambient.pressure_pa) * piston_area(&p);
    // (1 - k_s) drive = P0 at the threshold.
    p.machine.dry_friction_n = 0.6 * drive;
    let k_crit = 1.0 - p.machine.dry_friction_n / drive;
    for (k_s, moves) in [(k_crit + 0.01, false), (k_crit - 0.05, true)] {
        p.machine.seal_friction = k_s;
        let s = simulate(&p, &SimOptions::default()).expect("simulates");
        assert_eq!(
            s.result.outcome != Outcome::NoMotion,
            moves,
            "k_s = {k_s} ({:?})",
            s.result.outcome
        );
    }
}
