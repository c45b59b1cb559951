//! Tests written for the mutants that survived the model's own tests (issue 15, mutation pass):
//! each reference value comes from first principles (docs/model.md), not from the crate's
//! formulas, and each doc comment names the mutants it kills (`file:line:col: mutation`) and
//! the physics it checks. Line numbers are those of the run that found the mutant: commit
//! f8be348 for the tests up to `table_sliding_back_obeys_newton_and_static_friction`, commit
//! 38c7f54 (shards 4-7 of 8, and the mutants of shards 0-3 new since f8be348) for those after.

use nalgebra::SVector;
use recovol_model::ode::{System, MAX_EVENTS};
use recovol_model::params::{Connection, Heat, Orifice, Params};
use recovol_model::plant::{Mode, Motion, Phase, Plant, FULL, MA, ME, MW, PA, PE, PW, QH, X};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, ModelError, Outcome, SimOptions, Stroke};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

fn with_trajectory(p: &Params) -> Stroke {
    let o = SimOptions {
        trajectory: true,
        ..Default::default()
    };
    simulate(p, &o).expect("stroke simulates")
}

fn areas(p: &Params) -> (f64, f64) {
    let pi = std::f64::consts::PI;
    let fp = pi * p.cylinder.bore_m.powi(2) / 4.0;
    (fp, fp - pi * p.cylinder.rod_m.powi(2) / 4.0)
}

/// Wall heat into three chambers that are sealed and at rest (brake phase, stuck, E and A at
/// one pressure so line 3 carries nothing): with no flow and no work the chamber equation
/// reduces to dp/dt = (k-1) Q / V, Q = h A_wall (T_wall - T), with docs/model.md's walls
/// A_W = 2 F_p + pi D (x01 + x), A_E = 2 F_R + pi D (s + x02 - x), A_A = (36 pi)^(1/3) V_A^(2/3);
/// the heat quadrature is Q_W + Q_E + Q_A and no mass moves.
/// Kills plant.rs:508:26 (`*` -> `+` or `/` in 2 F_p) and plant.rs:510:21 (the same in 2 F_R),
/// which the Jacobian check cannot see (the Jacobian uses the same wall areas) and the energy
/// balance cannot either (its heat quadrature integrates the same Q).
#[test]
fn wall_heat_of_sealed_chambers_at_rest() {
    let mut p = reference_params();
    let (h, t_wall) = (45.0, 350.0);
    p.heat = Some(Heat {
        coefficient_w_m2_k: h,
        wall_temperature_k: t_wall,
    });
    let (k, r) = (p.gas.adiabatic_index, p.gas.gas_constant_j_kg_k);
    let (fp, fr) = areas(&p);
    let c = &p.cylinder;
    let (x01, x02) = (c.dead_volume_work_m3 / fp, c.dead_volume_exhaust_m3 / fr);
    let pi_d = std::f64::consts::PI * c.bore_m;
    let x = 0.13;
    let (vw, ve, va) = (
        fp * (x01 + x),
        fr * (c.stroke_m + x02 - x),
        p.recovery.volume_m3,
    );
    let (aw, ae) = (
        2.0 * fp + pi_d * (x01 + x),
        2.0 * fr + pi_d * (c.stroke_m + x02 - x),
    );
    let aa = 4.0 * std::f64::consts::PI * (3.0 * va / (4.0 * std::f64::consts::PI)).powf(2.0 / 3.0);
    let (pw, tw) = (4.1e5, 305.0);
    let (pe, te, ta) = (2.2e5, 280.0, 320.0);
    let mut z = SVector::<f64, FULL>::zeros();
    z[X] = x;
    z[PW] = pw;
    z[MW] = pw * vw / (r * tw);
    z[PE] = pe;
    z[ME] = pe * ve / (r * te);
    z[PA] = pe;
    z[MA] = pe * va / (r * ta);
    let plant = Plant::<FULL>::new(&p);
    let mode = Mode {
        plant: &plant,
        phase: Phase::Brake,
        motion: Motion::Stick,
        eq8: None,
        events: [None; MAX_EVENTS],
    };
    let dz = plant.unscale(&mode.rhs(0.0, &plant.rescale(&z)));
    let (qw, qe, qa) = (
        h * aw * (t_wall - tw),
        h * ae * (t_wall - te),
        h * aa * (t_wall - ta),
    );
    for (name, got, want) in [
        ("dp_W/dt", dz[PW], (k - 1.0) * qw / vw),
        ("dp_E/dt", dz[PE], (k - 1.0) * qe / ve),
        ("dp_A/dt", dz[PA], (k - 1.0) * qa / va),
        ("Q", dz[QH], qw + qe + qa),
    ] {
        assert!(
            rel(got, want) < 1e-12,
            "{name}: model {got}, first law {want}"
        );
    }
    for i in [MW, ME, MA] {
        assert_eq!(dz[i], 0.0, "mass rate {i}");
    }
}

/// Under the paper's eq 8 E and A are two sealed parcels compressed isentropically from their
/// switch states to one pressure p: T_E = T_E,SP (p / p_E,SP)^((k-1)/k) and, A being sealed
/// at T_B and p_PB until the switch, T_A = T_B (p / p_PB)^((k-1)/k), at every sample after
/// the switch. Kills plant.rs:353:46 (the exponent (k-1)/k, `-` -> `+` or `/`), plant.rs:356:30
/// (`*` -> `+` or `/` in T_E), plant.rs:357:37 (`/` -> `%` or `*` in T_A's pressure ratio), and in
/// the switch state stroke.rs:679:28 (`/` -> `%` or `*` in T_E,SP), stroke.rs:681:23 and 681:43
/// (`*` -> `+` or `/`, `/` -> `%` or `*` in T_A,SP).
#[test]
fn eq8_temperatures_follow_each_parcels_isentrope() {
    let mut p = reference_params();
    p.recovery.connection = Connection::PaperEq8;
    p.ambient.temperature_k = 288.15;
    let s = with_trajectory(&p);
    assert_eq!(s.result.outcome, Outcome::Stopped);
    let ex = (p.gas.adiabatic_index - 1.0) / p.gas.adiabatic_index;
    let t_sw = s.result.t_switch_s.expect("switches");
    // The first sample at the switch is the drive's last state: E's switch state.
    let sp = s
        .trajectory
        .iter()
        .find(|q| q.t_s == t_sw)
        .expect("a sample at the switch");
    let (p_e_sp, t_e_sp) = (sp.p_e_pa, sp.t_e_k);
    let (p_pb, t_b) = (p.recovery.precharge_pa, p.ambient.temperature_k);
    let brake: Vec<_> = s.trajectory.iter().filter(|q| q.t_s > t_sw).collect();
    assert!(brake.len() > 3, "{} brake samples", brake.len());
    for q in brake {
        let pr = q.p_e_pa;
        assert_eq!(q.p_a_pa, pr, "one pressure in E and A");
        let (te, ta) = (t_e_sp * (pr / p_e_sp).powf(ex), t_b * (pr / p_pb).powf(ex));
        assert!(
            rel(q.t_e_k, te) < 1e-12,
            "t = {}: T_E {} vs {te}",
            q.t_s,
            q.t_e_k
        );
        assert!(
            rel(q.t_a_k, ta) < 1e-12,
            "t = {}: T_A {} vs {ta}",
            q.t_s,
            q.t_a_k
        );
    }
}

/// Until the switch the additional volume is closed and adiabatic (no `[heat]`): its gas stays
/// at the state it was charged at, T_A = T_B, in every sample of the drive.
/// Kills plant.rs:363:23 and 363:40 (`*` -> `+` or `/`, `/` -> `%` or `*` in T_A = p_A V_A / (m_A R)).
#[test]
fn closed_additional_volume_stays_at_ambient_temperature() {
    let mut p = reference_params();
    p.ambient.temperature_k = 288.15;
    let s = with_trajectory(&p);
    let t_sw = s.result.t_switch_s.expect("switches");
    let drive: Vec<_> = s.trajectory.iter().filter(|q| q.t_s < t_sw).collect();
    assert!(drive.len() > 3);
    for q in drive {
        assert!(
            rel(q.t_a_k, 288.15) < 1e-12,
            "t = {}: T_A = {}",
            q.t_s,
            q.t_a_k
        );
        assert_eq!(q.p_a_pa, p.recovery.precharge_pa);
    }
}

/// The sampled acceleration is Newton's law at the sampled state (docs/model.md "Motion"):
/// m a = p_W F_p - p_E F_R - p_B (F_p - F_R) - F_L - P_0 - k_v v while sliding forward, from the
/// sample's own pressures and speed. Kills plant.rs:370:20 and 370:40 (`- P_0`, `- k_v v` -> `+`
/// or `/` in `derived`'s forward acceleration, which also feeds the peak deceleration).
#[test]
fn sampled_acceleration_is_newtons_law() {
    let mut p = reference_params();
    p.machine.load_force_n = 25.0;
    let s = with_trajectory(&p);
    let (fp, fr) = areas(&p);
    let m = &p.machine;
    let pb = p.ambient.pressure_pa;
    let scale = p.supply.pressure_pa * fp / m.mass_kg;
    let sliding: Vec<_> = s.trajectory.iter().filter(|q| q.v_m_s > 0.0).collect();
    assert!(sliding.len() > 10);
    for q in sliding {
        let f = q.p_w_pa * fp - q.p_e_pa * fr - pb * (fp - fr) - m.load_force_n;
        let a = (f - m.dry_friction_n - m.viscous_friction_n_s_m * q.v_m_s) / m.mass_kg;
        assert!(
            (q.a_m_s2 - a).abs() < 1e-12 * scale,
            "t = {}: a = {} vs Newton {a}",
            q.t_s,
            q.a_m_s2
        );
    }
}

/// Mass is conserved: what W, E and A hold at the end minus what they held at the start is
/// what line 1 brought in minus what line 2 let out. Kills stroke.rs:601:34, 601:63 and 601:74
/// (`-` -> `+` or `/` in the mass residual), which no test asserted.
#[test]
fn mass_balance_closes() {
    let p = reference_params();
    let o = SimOptions {
        balances: true,
        ..Default::default()
    };
    let s = simulate(&p, &o).expect("simulates");
    let b = s.diagnostics.balances.expect("balances");
    assert!(
        b.mass_residual_kg.abs() < 1e-9 * b.gas_mass_kg,
        "mass residual {:e} of {:e} kg",
        b.mass_residual_kg,
        b.gas_mass_kg
    );
}

/// The first law over W + E + A with wall heat and a load: the heat that crossed the walls and
/// the work against the load enter the balance with their signs, so the residual closes with
/// `[heat]` and F_L != 0 too (the property tests run adiabatic and unloaded, where Q = 0 and
/// F_L = 0 hide the signs). Kills stroke.rs:612:13 (`+ Q` -> `- Q`) and stroke.rs:610:17
/// (`p_B (F_p - F_R) + F_L` -> `-`).
#[test]
fn energy_balance_closes_with_wall_heat_and_load() {
    let mut p = reference_params();
    p.machine.load_force_n = 40.0;
    p.heat = Some(Heat {
        coefficient_w_m2_k: 100.0,
        wall_temperature_k: 350.0,
    });
    let o = SimOptions {
        balances: true,
        ..Default::default()
    };
    let s = simulate(&p, &o).expect("simulates");
    let b = s.diagnostics.balances.expect("balances");
    let e = b.energy_residual_j.abs() / b.energy_in_j;
    assert!(e < 1e-5, "energy residual {e:e} of {} J", b.energy_in_j);
}

/// `holds` is static friction's verdict at the stop: the table stays put when the net pressure
/// force there, p_W F_p - p_E F_R - p_B (F_p - F_R) - F_L from the last sample, is within the dry
/// friction P_0. Checked on a stop where it holds and one where it does not.
/// Kills stroke.rs:523:66 (`<=` -> `>`).
#[test]
fn holds_is_static_friction_at_the_stop() {
    let mut seen = [false, false];
    for dry in [60.0, 400.0] {
        let mut p = reference_params();
        p.machine.dry_friction_n = dry;
        let s = with_trajectory(&p);
        assert_eq!(s.result.outcome, Outcome::Stopped);
        let (fp, fr) = areas(&p);
        let q = s.trajectory.last().unwrap();
        let f = q.p_w_pa * fp
            - q.p_e_pa * fr
            - p.ambient.pressure_pa * (fp - fr)
            - p.machine.load_force_n;
        assert!(
            (f.abs() - dry).abs() > 1.0,
            "force {f} too close to P_0 {dry}"
        );
        let holds = f.abs() <= dry;
        assert_eq!(s.result.holds, Some(holds), "P_0 {dry} N, force {f} N");
        seen[holds as usize] = true;
    }
    assert_eq!(
        seen,
        [true, true],
        "one stop that holds and one that does not"
    );
}

/// Params built in code skip the config parser; sizes that make a chamber vanish (a rod as
/// wide as the bore: no rod-side area), or the motion undefined (a negative mass or friction,
/// an infinite stroke) must still be refused as a config error, not integrated. Kills
/// stroke.rs:630:5 (the screen -> `true`), 645:43 (`is_finite() && > 0` -> `||`), 646:9 (`&&` ->
/// `||`) and 647:20 (`rod < bore` -> `<=`).
#[test]
fn impossible_sizes_are_refused() {
    type Case = (&'static str, fn(&mut Params));
    let cases: [Case; 6] = [
        ("negative mass", |p| p.machine.mass_kg = -34.0),
        ("infinite stroke", |p| p.cylinder.stroke_m = f64::INFINITY),
        ("rod = bore", |p| p.cylinder.rod_m = p.cylinder.bore_m),
        ("rod > bore", |p| p.cylinder.rod_m = 2.0 * p.cylinder.bore_m),
        ("negative dry friction", |p| p.machine.dry_friction_n = -1.0),
        ("negative viscous friction", |p| {
            p.machine.viscous_friction_n_s_m = -1.0
        }),
    ];
    for (name, bad) in cases {
        let mut p = reference_params();
        bad(&mut p);
        match simulate(&p, &SimOptions::default()) {
            Err(ModelError::Config(_)) => {}
            other => panic!("{name}: {:?}", other.map(|s| s.result)),
        }
    }
}

/// A prepared orifice reports the linear band it was prepared with.
/// Kills orifice.rs:327:9 (`band` -> 0.0, 1.0 or -1.0; the accessor has no caller yet).
#[test]
fn prepared_orifice_keeps_its_band() {
    let gas = recovol_model::params::Gas::default();
    let line = Orifice::MuF {
        area_m2: 7.85e-5,
        flow_coefficient: 0.24,
    };
    for band in [1e-3, 0.05] {
        assert_eq!(line.prepare(&gas, band).band(), band);
    }
}

/// The analytic Jacobian against central differences where every line flows backwards (W above
/// the supply, E below the atmosphere, A above E): the upstream temperature of lines 1 and 3 is
/// then the chamber's own, whose gradient enters d(G T_up)/dz. The crate's own check samples
/// forward flows only. Kills plant.rs:488:24 (`+` -> `-` in d(G_1 T_1)/dz).
#[test]
fn jacobian_matches_finite_differences_with_reverse_flows() {
    for heat in [false, true] {
        let mut p = reference_params();
        p.heat = heat.then_some(Heat {
            coefficient_w_m2_k: 30.0,
            wall_temperature_k: 300.0,
        });
        let plant = Plant::<FULL>::new(&p);
        let r = p.gas.gas_constant_j_kg_k;
        let mut z = plant.initial_state(&p);
        z[X] = 0.2;
        z[recovol_model::plant::V] = 0.6;
        let (vw, ve, va) = (plant.vol_w(0.2), plant.vol_e(0.2), p.recovery.volume_m3);
        let (pw, pe, pa) = (7.0e5, 0.9e5, 3.0e5);
        z[PW] = pw;
        z[MW] = pw * vw / (r * 330.0);
        z[PE] = pe;
        z[ME] = pe * ve / (r * 270.0);
        z[PA] = pa;
        z[MA] = pa * va / (r * 310.0);
        for phase in [Phase::Drive, Phase::Brake] {
            for motion in [Motion::Forward, Motion::Backward] {
                let m = Mode {
                    plant: &plant,
                    phase,
                    motion,
                    eq8: None,
                    events: [None; MAX_EVENTS],
                };
                let y = plant.rescale(&z);
                let ja = m.jacobian(0.0, &y);
                for c in 0..FULL {
                    let h = 1e-6 * y[c].abs().max(1e-3);
                    let (mut yp, mut ym) = (y, y);
                    yp[c] += h;
                    ym[c] -= h;
                    let col = (m.rhs(0.0, &yp) - m.rhs(0.0, &ym)) / (2.0 * h);
                    for row in 0..FULL {
                        let err = (ja[(row, c)] - col[row]).abs();
                        let tol = 1e-5 * col[row].abs().max(ja[(row, c)].abs()) + 1e-6;
                        assert!(
                            err <= tol,
                            "J[{row},{c}] {phase:?} {motion:?} heat={heat}: analytic {} vs fd {}",
                            ja[(row, c)],
                            col[row]
                        );
                    }
                }
            }
        }
    }
}

/// The mu-f law's subsonic branch for two gases in one thread: each prepared orifice must use
/// its own gas's exponents, G = mu f p_u sqrt(2k/((k-1) R T_u)) sqrt(sigma^(2/k) - sigma^((k+1)/k)),
/// whatever table was built before. Kills orifice.rs:254:24 (the per-thread power-table memo's
/// guard -> `true`: the first gas's table reused for the second).
#[test]
fn mu_f_flow_uses_each_gases_own_exponents() {
    let line = Orifice::MuF {
        area_m2: 7.85e-5,
        flow_coefficient: 0.24,
    };
    let (pu, tu) = (6.0e5, 300.0);
    for k in [1.4, 1.3, 1.667, 1.4] {
        let gas = recovol_model::params::Gas {
            adiabatic_index: k,
            ..Default::default()
        };
        let r = gas.gas_constant_j_kg_k;
        let prepared = line.prepare(&gas, 1e-3);
        for sigma in [0.7_f64, 0.8, 0.95] {
            let phi = sigma.powf(2.0 / k) - sigma.powf((k + 1.0) / k);
            let want = 0.24 * 7.85e-5 * pu * (2.0 * k / ((k - 1.0) * r * tu)).sqrt() * phi.sqrt();
            let got = prepared.flow(pu, tu, sigma * pu, tu).g;
            assert!(
                rel(got, want) < 1e-12,
                "k {k}, sigma {sigma}: {got} vs {want}"
            );
        }
    }
}

/// If the largest force the supply can ever make, (p_M - p_B) F_p - F_L, does not beat the dry
/// friction, the table never moves: `no_motion`, at once. With P_0 just above that force
/// (and below (p_M + p_B) F_p - F_L). Kills stroke.rs:272:51 (`p_M - p_B` -> `p_M + p_B`: the
/// stroke then waits for a breakaway that never comes and times out).
#[test]
fn no_motion_when_the_full_supply_force_cannot_beat_friction() {
    let mut p = reference_params();
    p.machine.load_force_n = 10.0;
    let (fp, _) = areas(&p);
    let max_force = (p.supply.pressure_pa - p.ambient.pressure_pa) * fp - p.machine.load_force_n;
    p.machine.dry_friction_n = max_force + 20.0;
    let s = simulate(&p, &SimOptions::default()).expect("simulates");
    assert_eq!(s.result.outcome, Outcome::NoMotion);
    assert_eq!(s.result.x_stop_m, None);
    assert_eq!(s.diagnostics.x_end_m, 0.0);
}

/// The coordinate offset only relabels positions: a machine whose coordinates start at 0.2 m,
/// with its switching point moved by the same 0.2 m, makes the same stroke, stopping 0.2 m
/// further along in its own coordinates at the same time. Kills stroke.rs:567:44
/// (`switch_at - offset` -> `+`: the piston-coordinate switching point moves).
#[test]
fn coordinate_offset_only_shifts_positions() {
    let p0 = reference_params();
    let mut p = reference_params();
    p.machine.coordinate_offset_m = 0.2;
    p.recovery.switch_at_m += 0.2;
    let (a, b) = (
        simulate(&p0, &SimOptions::default())
            .expect("simulates")
            .result,
        simulate(&p, &SimOptions::default())
            .expect("simulates")
            .result,
    );
    let (xa, xb) = (a.x_stop_m.unwrap(), b.x_stop_m.unwrap());
    assert!((xb - 0.2 - xa).abs() < 1e-9, "x_stop {xa} vs {xb} - 0.2");
    assert!((a.t_switch_s.unwrap() - b.t_switch_s.unwrap()).abs() < 1e-9);
    assert!((a.t_stop_s.unwrap() - b.t_stop_s.unwrap()).abs() < 1e-9);
}

/// docs/model.md "Air drawn": a precharge from the supply costs (p_PB - p_B) V_A / (R T_B) only
/// when p_PB > p_B; a volume precharged below the atmosphere costs no supply air.
/// Kills stroke.rs:581:36 (the guard `p_PB > p_B` -> `true`: a negative cost).
#[test]
fn precharge_below_ambient_costs_no_air() {
    let mut p = reference_params();
    p.recovery.precharge_source = recovol_model::params::PrechargeSource::Supply;
    p.recovery.precharge_pa = 0.9e5;
    let r = simulate(&p, &SimOptions::default())
        .expect("simulates")
        .result;
    assert_eq!(r.precharge_air_kg, 0.0);
}

/// A stroke cut off by `solver.max_time` reports where the table was, in machine coordinates
/// (offset + piston displacement), and that it was still moving. Kills stroke.rs:429:34
/// (`offset + x` -> `offset - x` in the time-out's position).
#[test]
fn timeout_reports_the_machine_coordinate() {
    let mut p = reference_params();
    p.machine.coordinate_offset_m = 0.1;
    p.recovery.switch_at_m = 0.1 + 0.45;
    p.solver.max_time_s = 0.1;
    match simulate(&p, &SimOptions::default()) {
        Err(ModelError::Timeout {
            x_m,
            v_m_s,
            max_time_s,
        }) => {
            assert_eq!(max_time_s, 0.1);
            assert!(v_m_s > 0.0, "still moving: v = {v_m_s}");
            assert!(x_m > 0.1 + 1e-3, "x = {x_m} (offset 0.1)");
        }
        other => panic!("expected a time-out: {:?}", other.map(|s| s.result)),
    }
}

/// A table that slides back: a charged exhaust cavity (3 bar at the start) behind a small exhaust
/// line works as a gas spring, so the table overshoots, stops in the drive, slides back and
/// sticks and slips several times before it reaches x_SP (12 modes). Three laws from first
/// principles, on every sample of the drive:
/// * Newton's law with the friction against the motion, m a = F - P_0 sign(v) - k_v v, from the
///   sample's own p_W, p_E and v (F = p_W F_p - p_E F_R - p_B (F_p - F_R) - F_L);
/// * the velocity is the integral of that acceleration: between two samples of one sliding
///   mode, v_2 - v_1 = (a_1 + a_2) (t_2 - t_1) / 2 to the trapezoid rule's error;
/// * static friction holds at most P_0: a stuck table has |F| <= P_0 (+ a round-off margin),
///   except that at x = 0 the end cap also holds it against a backward force; and the piston
///   never passes the end cap (x >= 0).
///
/// Kills plant.rs:373:20 and 373:40 (signs of P_0 and k_v v in `derived`'s backward
/// acceleration), plant.rs:550:33 (the backward friction's sign in the motion equation), and
/// the rest decision after a stop in the drive: stroke.rs:624:5 (`exhaust_of` -> constants),
/// 656:9 (`-` -> `/` in its force), 659:37 (`+` -> `*`: friction ignored), 662:17 (`<` -> `==`).
#[test]
fn table_sliding_back_obeys_newton_and_static_friction() {
    let mut p = reference_params();
    p.cylinder.initial_pressure_exhaust_pa = 3.0e5;
    p.lines.exhaust = Orifice::MuF {
        area_m2: 5e-7,
        flow_coefficient: 0.35,
    };
    p.recovery.switch_at_m = 0.45;
    p.machine.dry_friction_n = 30.0;
    p.machine.viscous_friction_n_s_m = 10.0;
    p.solver.rtol = 1e-9;
    let s = with_trajectory(&p);
    let t_sw = s.result.t_switch_s.expect("switches");
    let (fp, fr) = areas(&p);
    let m = &p.machine;
    let pb = p.ambient.pressure_pa;
    let force =
        |q: &recovol_model::Sample| q.p_w_pa * fp - q.p_e_pa * fr - pb * (fp - fr) - m.load_force_n;
    let drive: Vec<_> = s.trajectory.iter().filter(|q| q.t_s < t_sw).collect();
    let back = drive.iter().filter(|q| q.v_m_s < 0.0).count();
    assert!(back > 20, "{back} samples sliding back");
    let scale = p.supply.pressure_pa * fp;
    let (mut stuck, mut sum_dv, mut sum_gap) = (0, 0.0, 0.0);
    for q in &drive {
        assert!(
            q.x_m >= 0.0,
            "t = {}: x = {} behind the end cap",
            q.t_s,
            q.x_m
        );
        let f = force(q);
        if q.v_m_s != 0.0 {
            let a = (f - m.dry_friction_n * q.v_m_s.signum() - m.viscous_friction_n_s_m * q.v_m_s)
                / m.mass_kg;
            assert!(
                (q.a_m_s2 - a).abs() < 1e-12 * scale / m.mass_kg,
                "t = {}, v = {}: a = {} vs Newton {a}",
                q.t_s,
                q.v_m_s,
                q.a_m_s2
            );
        } else if q.a_m_s2 == 0.0 {
            stuck += 1;
            let held_by_cap = q.x_m == 0.0 && f < 0.0;
            assert!(
                held_by_cap || f.abs() <= m.dry_friction_n + 1e-6 * scale,
                "t = {}, x = {}: stuck under a force of {f} N (P_0 {} N)",
                q.t_s,
                q.x_m,
                m.dry_friction_n
            );
        }
    }
    for w in drive.windows(2) {
        let (a, b) = (w[0], w[1]);
        if a.v_m_s != 0.0 && a.v_m_s.signum() == b.v_m_s.signum() && b.t_s > a.t_s {
            let dv = b.v_m_s - a.v_m_s;
            sum_dv += dv.abs();
            sum_gap += (dv - 0.5 * (a.a_m_s2 + b.a_m_s2) * (b.t_s - a.t_s)).abs();
        }
    }
    println!(
        "sliding back: {back} samples, {stuck} stuck, trapezoid gap {sum_gap:.3e} of {sum_dv:.3e} m/s, segments {}, min x after start {:e}",
        s.diagnostics.segments,
        drive.iter().filter(|q| q.t_s > 0.01).map(|q| q.x_m).fold(f64::INFINITY, f64::min)
    );
    assert!(stuck > 3, "{stuck} stuck samples");
    assert!(
        sum_gap < 1e-2 * sum_dv,
        "v is not the integral of a: {sum_gap:e} of {sum_dv:e}"
    );
}

/// A stroke that runs out of modes reports where it was, in machine coordinates. The reference
/// stroke is stuck until breakaway, drives to x_SP and brakes to the stop (more than two
/// segments); allowed two (`SimOptions::max_segments`), it fails with `StickSlip` as the third
/// begins, at the switch: at t_switch of the unlimited stroke (the same steps up to there, so
/// the same time to the bit) and at x_SP = `switch_at_m` (offset 0.1 m + 35 mm of piston
/// travel), to the event location's tolerance. Kills stroke.rs:430:34 (`offset + x` -> `-` or `*` in the
/// error's coordinate) and the limit's test at 425:23 (`+=` -> `-=` or `*=`: never reached) and
/// 426:26 (`>` -> `==`, `<` or `>=`: reached a mode early, at the breakaway or the start).
#[test]
fn stick_slip_reports_the_machine_coordinate_at_the_switch() {
    let mut p = reference_params();
    p.machine.coordinate_offset_m = 0.1;
    p.recovery.switch_at_m = 0.135;
    let whole = simulate(&p, &SimOptions::default()).expect("simulates");
    assert_eq!(whole.result.outcome, Outcome::Stopped);
    assert!(
        whole.diagnostics.segments > 2,
        "stick, drive, then the brake"
    );
    let t_sw = whole.result.t_switch_s.expect("switches");
    let o = SimOptions {
        max_segments: Some(2),
        ..Default::default()
    };
    match simulate(&p, &o) {
        Err(ModelError::StickSlip { segments, t_s, x_m }) => {
            assert_eq!(segments, 2);
            assert_eq!(t_s, t_sw, "at the switch");
            assert!((x_m - 0.135).abs() < 1e-9, "x = {x_m} m, x_SP 0.135 m");
        }
        other => panic!("expected StickSlip: {:?}", other.map(|s| s.result)),
    }
}

/// At the start the end cap holds the piston against any backward force (docs/model.md "The
/// stroke, as events", step 1): a table whose load (100 N) pulls back harder than dry friction
/// (60 N) holds is not pulled into the cap. Here the exhaust cavity starts at 0.3 bar: at t = 0
/// its suction nearly balances the load (F = (p_B - p_E0) F_R - F_L = -51 N, within P_0, so
/// the table is stuck), then it fills from the atmosphere faster than a small supply line fills
/// W, so the net force falls to about -80 N while the table is still at x = 0, before W wins and
/// the stroke runs normally. On every sample x >= 0, and a stuck table has |F| <= P_0 unless it
/// is at x = 0 under a backward force (the cap). Kills stroke.rs:392:55 (`x <= 0` -> `x > 0` in
/// `next_mode`'s at-start test) and 815:16 (`!at_start` -> `at_start` in `mode_events`): both
/// watch a backward breakaway at the start, and the table then slides behind the end cap.
#[test]
fn end_cap_holds_the_table_against_a_backward_pull_at_the_start() {
    let mut p = reference_params();
    p.cylinder.initial_pressure_exhaust_pa = 0.3e5;
    p.lines.supply = Orifice::MuF {
        area_m2: 2e-6,
        flow_coefficient: 0.24,
    };
    p.machine.load_force_n = 100.0;
    let s = with_trajectory(&p);
    assert_eq!(s.result.outcome, Outcome::Stopped);
    let (fp, fr) = areas(&p);
    let m = &p.machine;
    let pb = p.ambient.pressure_pa;
    let force =
        |q: &recovol_model::Sample| q.p_w_pa * fp - q.p_e_pa * fr - pb * (fp - fr) - m.load_force_n;
    let f0 = force(&s.trajectory[0]);
    assert!(
        (f0 - ((pb - 0.3e5) * fr - 100.0)).abs() < 1e-9,
        "F(0) = {f0} N"
    );
    let scale = p.supply.pressure_pa * fp;
    let mut pull = f64::INFINITY;
    for q in &s.trajectory {
        assert!(
            q.x_m >= 0.0,
            "t = {}: x = {} behind the end cap",
            q.t_s,
            q.x_m
        );
        if q.v_m_s == 0.0 && q.a_m_s2 == 0.0 {
            let f = force(q);
            if q.x_m == 0.0 {
                pull = pull.min(f);
            }
            assert!(
                (q.x_m == 0.0 && f < 0.0) || f.abs() <= m.dry_friction_n + 1e-6 * scale,
                "t = {}, x = {}: stuck under {f} N (P_0 {} N)",
                q.t_s,
                q.x_m,
                m.dry_friction_n
            );
        }
    }
    assert!(
        pull < -m.dry_friction_n - 10.0,
        "the cap must hold more than friction could: {pull} N"
    );
}

fn reference_config() -> Params {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    recovol_model::config::load(&path, &[]).expect("reference config loads")
}

/// A cycle whose return switch x_R lies half-way back: on an 80 N table the recovered air drives
/// the table back from the stop (leg `recovered_return`) until it stalls; with x_R half-way
/// between the stop and that stall, line 3 closes at x_R and S -> E opens (`supplied_return`) for
/// the rest of the way home. The switch is reported at x_R (to the event location's
/// round-off) for the reason `position`, and the trajectory changes leg there, at the switch.
/// The sampled supply air is the air drawn so far: at the end of the cycle it is the
/// bookkeeping's integral of every flow from S (the balances' `supply_in_kg`, a quadrature of
/// G over the supply lines, independent of the chamber masses it is compared with), it starts
/// the supplied return at the forward stroke's air, and it only grows there (S feeds E).
/// Kills plant.rs:698:44 (`x_R - x` -> `x_R / x` in the ReturnAt event: positive throughout,
/// it never fires and the table runs back on the recovered air until it stalls) and
/// stroke.rs:222:78 (`+ m_E - m_E0` -> `+ m_E0` in the return's supply air).
#[test]
fn return_switch_half_way_back() {
    use recovol_model::cycle::{simulate_cycle, Carried, CycleOutcome, Leg, SwitchReason};
    let mut p = reference_config();
    // The calibrated 34 N table gets home on the recovered air; at 80 N R1 stalls at 100 mm.
    p.machine.dry_friction_n = 80.0;
    let home = simulate_cycle(&p, &Carried::configured(&p), &SimOptions::default())
        .expect("cycles")
        .result;
    let x_stop = home.x_stop_m.expect("stops");
    let stall = home.return_switch.expect("switches back");
    assert_eq!(stall.reason, SwitchReason::Stick, "x_R at home: R1 stalls");
    assert!(stall.x_m < x_stop - 0.05, "stall at {} m", stall.x_m);
    let x_r = 0.5 * (x_stop + stall.x_m);
    p.cycle.return_switch_at_m = x_r;
    let o = SimOptions {
        trajectory: true,
        balances: true,
        ..Default::default()
    };
    let c = simulate_cycle(&p, &Carried::configured(&p), &o).expect("cycles");
    let r = &c.result;
    assert_eq!(r.outcome, CycleOutcome::Stopped);
    let sw = r.return_switch.expect("switches back");
    assert_eq!(sw.reason, SwitchReason::Position);
    assert!(
        (sw.x_m - x_r).abs() < 1e-9,
        "switch at {} m, x_R {x_r} m",
        sw.x_m
    );
    let last_r1 = c
        .trajectory
        .iter()
        .rev()
        .find(|q| q.phase == Some(Leg::RecoveredReturn))
        .expect("a recovered return");
    let first_r2 = c
        .trajectory
        .iter()
        .find(|q| q.phase == Some(Leg::SuppliedReturn))
        .expect("a supplied return");
    for q in [last_r1, first_r2] {
        assert!((q.x_m - x_r).abs() < 1e-9, "t = {}: x = {}", q.t_s, q.x_m);
        assert_eq!(q.t_s, sw.t_s);
    }
    let b = c.balances.expect("balances");
    let end = c.trajectory.last().unwrap();
    assert!(
        rel(end.supply_air_kg, b.supply_in_kg) < 1e-9,
        "sampled {} kg, drawn {} kg",
        end.supply_air_kg,
        b.supply_in_kg
    );
    let r2: Vec<_> = c
        .trajectory
        .iter()
        .filter(|q| matches!(q.phase, Some(Leg::SuppliedReturn | Leg::DwellHome)))
        .collect();
    assert!(r2.len() > 3);
    assert!(rel(r2[0].supply_air_kg, r.air.forward_supply_kg) < 1e-12);
    for w in r2.windows(2) {
        assert!(
            w[1].supply_air_kg >= w[0].supply_air_kg - 1e-15,
            "t = {}",
            w[1].t_s
        );
    }
}

/// The cheap screen of `Params` built in code passes only positive sizes: a zero mass, bore,
/// stroke, dead volume, volume, pressure or temperature makes a chamber vanish or the motion
/// undefined, and must be refused as a config error like a negative one. Kills
/// stroke.rs:762:49 (`x > 0` -> `x >= 0`: a zero passed the screen and was integrated).
#[test]
fn zero_sizes_are_refused() {
    type Case = (&'static str, fn(&mut Params));
    let cases: [Case; 12] = [
        ("mass", |p| p.machine.mass_kg = 0.0),
        ("bore", |p| p.cylinder.bore_m = 0.0),
        ("stroke", |p| p.cylinder.stroke_m = 0.0),
        ("dead volume W", |p| p.cylinder.dead_volume_work_m3 = 0.0),
        ("dead volume E", |p| p.cylinder.dead_volume_exhaust_m3 = 0.0),
        ("volume A", |p| p.recovery.volume_m3 = 0.0),
        ("supply pressure", |p| p.supply.pressure_pa = 0.0),
        ("ambient pressure", |p| p.ambient.pressure_pa = 0.0),
        ("precharge", |p| p.recovery.precharge_pa = 0.0),
        ("initial p_E", |p| {
            p.cylinder.initial_pressure_exhaust_pa = 0.0
        }),
        ("supply temperature", |p| p.supply.temperature_k = 0.0),
        ("ambient temperature", |p| p.ambient.temperature_k = 0.0),
    ];
    for (name, zero) in cases {
        let mut p = reference_params();
        zero(&mut p);
        match simulate(&p, &SimOptions::default()) {
            Err(ModelError::Config(_)) => {}
            other => panic!("zero {name}: {:?}", other.map(|s| s.result)),
        }
    }
}

/// A table that never breaks away still has a trajectory: the one state it stayed in, the
/// configured start (docs/model.md "The stroke, as events", 1): at t = 0, at home, at rest,
/// W at p_B, E at its initial pressure, A at the precharge, all three at T_B, no air drawn.
/// Kills stroke.rs:626:58 (`segments == 0` -> `!= 0`: the no-motion stroke's only sample lost).
#[test]
fn no_motion_trajectory_is_the_configured_start() {
    let mut p = reference_params();
    p.machine.coordinate_offset_m = 0.05;
    p.recovery.switch_at_m = 0.05 + 0.035;
    p.cylinder.initial_pressure_exhaust_pa = 1.5e5;
    p.machine.dry_friction_n = 1000.0;
    let s = with_trajectory(&p);
    assert_eq!(s.result.outcome, Outcome::NoMotion);
    assert_eq!(s.trajectory.len(), 1, "{:?}", s.trajectory);
    let q = s.trajectory[0];
    let t_b = p.ambient.temperature_k;
    assert_eq!((q.t_s, q.x_m, q.v_m_s, q.a_m_s2), (0.0, 0.05, 0.0, 0.0));
    assert_eq!(
        (q.p_w_pa, q.p_e_pa, q.p_a_pa),
        (p.ambient.pressure_pa, 1.5e5, p.recovery.precharge_pa)
    );
    for t in [q.t_w_k, q.t_e_k, q.t_a_k] {
        assert!(rel(t, t_b) < 1e-12, "T = {t} K");
    }
    assert_eq!(q.supply_air_kg, 0.0);
}

/// A switch at home with no valve delay brakes before the table moves: the stroke stops at
/// the start having run no mode, and its one state is still logged, so its peak pressures are
/// the configured W and E (they were reported as 0 and the trajectory was empty, which let a
/// peak-pressure limit pass at any precharge). Kills stroke.rs's `segments == 0` condition
/// widened to `outcome == NoMotion || ...` or narrowed back to no-motion strokes only.
#[test]
fn a_stroke_braked_at_home_keeps_its_one_state() {
    let mut p = reference_params();
    p.recovery.switch_at_m = p.machine.coordinate_offset_m;
    p.recovery.valve_delay_s = 0.0;
    p.cylinder.initial_pressure_exhaust_pa = 1.5e5;
    let s = with_trajectory(&p);
    assert_eq!(s.result.outcome, Outcome::Stopped, "{:?}", s.result);
    assert_eq!(s.trajectory.len(), 1, "{:?}", s.trajectory);
    let q = s.trajectory[0];
    assert_eq!((q.t_s, q.v_m_s), (0.0, 0.0));
    assert_eq!(s.result.peak_pressure_work_pa, q.p_w_pa);
    // Braking, A is joined to the exhaust cavity: the exhaust peak counts A's precharge.
    assert_eq!(q.p_e_pa, 1.5e5);
    assert_eq!(
        s.result.peak_pressure_exhaust_pa,
        q.p_e_pa.max(p.recovery.precharge_pa)
    );
    assert!(s.result.peak_pressure_work_pa >= p.ambient.pressure_pa);
}

/// The return legs' event functions, on their own: the integrator fires an event where its
/// function crosses zero from below, so each must be negative before the event and reach zero
/// exactly at it. ReturnAt(x_R): a table sliding back reaches x_R (negative at x > x_R, zero at
/// x_R, positive below). CreepBack(v_rest): a backward slide slows to the creep speed
/// (negative while |v| > v_rest, zero at v = -v_rest, positive below it). Kills
/// plant.rs:698:44 (`x_R - x` -> `x_R / x`: positive throughout) and plant.rs:699:50
/// (`v + v_rest` -> `v - v_rest`: negative at every backward speed, so a return that creeps
/// towards rest without reaching v = 0 is never declared stalled).
#[test]
fn return_event_functions_cross_zero_from_below_at_their_events() {
    use recovol_model::ode::Events;
    use recovol_model::plant::{EventKind, V};
    let p = reference_params();
    let plant = Plant::<FULL>::new(&p);
    let (x_r, v_rest) = (0.2, 1e-6);
    let mut events = [None; MAX_EVENTS];
    events[0] = Some(EventKind::ReturnAt(x_r));
    events[1] = Some(EventKind::CreepBack(v_rest));
    let mode = Mode {
        plant: &plant,
        phase: Phase::Recovered,
        motion: Motion::Backward,
        eq8: None,
        events,
    };
    let g = |x: f64, v: f64| {
        let mut z = plant.initial_state(&p);
        (z[X], z[V]) = (x, v);
        let mut g = [0.0; MAX_EVENTS];
        mode.eval(0.0, &plant.rescale(&z), &mut g);
        (g[0], g[1])
    };
    assert_eq!(Events::<FULL>::count(&mode), 2);
    let (before, at, after) = (g(0.3, -0.2).0, g(x_r, -0.2).0, g(0.1, -0.2).0);
    assert!(
        before < 0.0 && at == 0.0 && after > 0.0,
        "ReturnAt: {before} {at} {after}"
    );
    let (before, at, after) = (g(0.3, -0.2).1, g(0.3, -v_rest).1, g(0.3, -0.5 * v_rest).1);
    assert!(
        before < 0.0 && at == 0.0 && after > 0.0,
        "CreepBack: {before} {at} {after}"
    );
}

/// The reported peaks are the extremes of the stroke itself: the peak deceleration is the largest
/// -a of the table over the stroke, the peak speed the largest v (from the same states as the
/// samples, whose accelerations `sampled_acceleration_is_newtons_law` checks against Newton's
/// law). The drive's largest acceleration is far from the brake's deceleration, so a peak of
/// +a would be told apart. Kills stroke.rs:185:37 (`-a` -> `a` in `Peaks::update`: the peak
/// deceleration became the peak acceleration).
#[test]
fn peaks_are_the_extremes_of_the_trajectory() {
    let s = with_trajectory(&reference_params());
    let t = &s.trajectory;
    let decel = t
        .iter()
        .map(|q| -q.a_m_s2)
        .fold(f64::NEG_INFINITY, f64::max);
    let accel = t.iter().map(|q| q.a_m_s2).fold(f64::NEG_INFINITY, f64::max);
    let v_max = t.iter().map(|q| q.v_m_s).fold(f64::NEG_INFINITY, f64::max);
    assert!(
        decel > 1.0 && (accel - decel).abs() > 1.0,
        "a in [{}, {accel}]",
        -decel
    );
    assert_eq!(s.result.peak_deceleration_m_s2, decel);
    assert_eq!(s.result.v_max_m_s, v_max);
}

/// A cycle's trajectory names each sample's leg: the forward stroke's samples are `drive` up to
/// the forward switch and `brake` from it to the stop. Kills stroke.rs:252:17 (the `Drive` arm
/// of the leg's match deleted: the whole forward stroke tagged `brake`).
#[test]
fn cycle_samples_name_the_forward_legs() {
    use recovol_model::cycle::{simulate_cycle, Carried, Leg};
    let p = reference_config();
    let o = SimOptions {
        trajectory: true,
        ..Default::default()
    };
    let c = simulate_cycle(&p, &Carried::configured(&p), &o).expect("cycles");
    let (t_sw, t_stop) = (
        c.result.forward.t_switch_s.expect("switches"),
        c.result.t_stop_s.expect("stops"),
    );
    let (mut drive, mut brake) = (0, 0);
    for q in &c.trajectory {
        match q.phase {
            Some(Leg::Drive) => {
                assert!(q.t_s <= t_sw, "drive sample at {} s", q.t_s);
                drive += 1;
            }
            Some(Leg::Brake) => {
                assert!(
                    t_sw <= q.t_s && q.t_s <= t_stop,
                    "brake sample at {} s",
                    q.t_s
                );
                brake += 1;
            }
            _ => assert!(q.t_s >= t_stop, "{:?} sample at {} s", q.phase, q.t_s),
        }
    }
    assert!(
        drive > 3 && brake > 3,
        "{drive} drive, {brake} brake samples"
    );
}

/// x_SP at the home position (docs/model.md "The stroke, as events", step 2): the switch is a
/// time, t_d after the start, not a position the table must cross. Without a delay the valves
/// switch at t = 0, before line 1 lets any air into W: the table never moves and the stroke
/// stops at home at once, drawing no supply air. With t_d = 1 ms, shorter than the table
/// needs to break away (its force starts at 0 and P_0 is 60 N), the switch seals W at
/// t = t_d with the table still at rest: it stops there, at home, and the trajectory logs that
/// instant twice, the drive's last state and the stop (a table switched while moving has one
/// sample at the switch: the reference stroke). Kills stroke.rs:664:20 (`x_SP > 0` -> `>=` in
/// `first_switch`: a switch at x = 0 that never fires, so the table is never braked) and
/// 552:24 (`Stick` -> `!= Stick` in `switch_at_event`: the stopped sample logged for a moving
/// table instead of a stuck one).
#[test]
fn switch_at_home_is_a_time() {
    let moving = with_trajectory(&reference_params());
    let t_sw = moving.result.t_switch_s.unwrap();
    assert_eq!(
        moving.trajectory.iter().filter(|q| q.t_s == t_sw).count(),
        1
    );
    for delay in [0.0, 1e-3] {
        let mut p = reference_params();
        p.machine.coordinate_offset_m = 0.02;
        p.recovery.switch_at_m = 0.02;
        p.recovery.valve_delay_s = delay;
        let s = with_trajectory(&p);
        let r = &s.result;
        assert_eq!(r.outcome, Outcome::Stopped, "t_d {delay}");
        let t_sw = r.t_switch_s.expect("switches");
        assert!(
            (t_sw - delay).abs() < 1e-9,
            "t_d {delay}: switch at {t_sw} s"
        );
        assert_eq!((r.x_stop_m, r.t_stop_s), (Some(0.02), Some(t_sw)));
        assert_eq!(r.v_max_m_s, 0.0);
        if delay == 0.0 {
            assert_eq!(r.supply_air_kg, 0.0);
        } else {
            assert!(r.supply_air_kg > 0.0);
            let last: Vec<_> = s.trajectory.iter().filter(|q| q.t_s == t_sw).collect();
            assert_eq!(last.len(), 2, "before and after the switch: {last:?}");
            assert_eq!(s.trajectory.last().unwrap().t_s, t_sw);
        }
    }
}
