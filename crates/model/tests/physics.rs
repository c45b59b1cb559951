//! Physical claims of docs/model.md, each as a test that can fail.

use recovol_model::params::{Connection, Params, PrechargeSource};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, MethodChoice, Outcome, SimOptions, Stroke};

fn run(p: &Params) -> Stroke {
    simulate(
        p,
        &SimOptions {
            trajectory: true,
            balances: true,
            ..Default::default()
        },
    )
    .expect("reference stroke simulates")
}

fn x_stop(p: &Params) -> f64 {
    let s = simulate(p, &SimOptions::default()).expect("stroke simulates");
    assert_eq!(s.result.outcome, Outcome::Stopped, "{:?}", s.result);
    s.result.x_stop_m.unwrap()
}

#[test]
fn reference_stroke_stops_inside_the_stroke() {
    let s = run(&reference_params());
    let r = &s.result;
    assert_eq!(r.outcome, Outcome::Stopped);
    let x = r.x_stop_m.unwrap();
    assert!(x > 0.3 && x < 0.5, "x_stop = {x}");
    assert!(r.t_switch_s.unwrap() < r.t_stop_s.unwrap());
    assert!(r.v_max_m_s > 0.1);
    assert!(r.supply_air_kg > 0.0);
    let savings = r.savings.unwrap();
    assert!(savings > 0.0 && savings < 1.0, "savings {savings}");
}

/// After the switch the working cavity is sealed: p V^k is constant (eq 7). The integration
/// error drifts it in proportion to rtol (5e-8 at the default 1e-6), so the law itself is checked
/// at a tight tolerance, and the drift is checked to shrink with the tolerance.
#[test]
fn sealed_working_cavity_is_isentropic() {
    let drift = |rtol: f64| {
        let mut p = reference_params();
        p.solver.rtol = rtol;
        p.solver.atol = rtol * 1e-3;
        let s = run(&p);
        let k = p.gas.adiabatic_index;
        let fp = p.cylinder.piston_area_m2();
        let t_sw = s.result.t_switch_s.unwrap();
        let pvk: Vec<f64> = s
            .trajectory
            .iter()
            .filter(|q| q.t_s >= t_sw)
            .map(|q| q.p_w_pa * (p.cylinder.dead_volume_work_m3 + fp * q.x_m).powf(k))
            .collect();
        assert!(pvk.len() > 5);
        pvk.iter()
            .map(|v| ((v - pvk[0]) / pvk[0]).abs())
            .fold(0.0, f64::max)
    };
    let (loose, tight) = (drift(1e-6), drift(1e-9));
    assert!(tight < 1e-8, "p V^k drifted by {tight:e} at rtol 1e-9");
    assert!(
        tight < loose,
        "drift {tight:e} at 1e-9 vs {loose:e} at 1e-6"
    );
}

/// While the exhaust cavity vents to the atmosphere its temperature follows eq 4:
/// T_E = T_0E (p_E / p_0E)^((k-1)/k).
#[test]
fn venting_exhaust_follows_eq4() {
    let p = reference_params();
    let s = run(&p);
    let k = p.gas.adiabatic_index;
    let t_sw = s.result.t_switch_s.unwrap();
    let p0 = p.cylinder.initial_pressure_exhaust_pa;
    let t0 = p.ambient.temperature_k;
    let mut n = 0;
    for q in s
        .trajectory
        .iter()
        .filter(|q| q.t_s < t_sw && q.p_e_pa > p0)
    {
        let expect = t0 * (q.p_e_pa / p0).powf((k - 1.0) / k);
        assert!(
            ((q.t_e_k - expect) / expect).abs() < 1e-7,
            "T_E {} vs eq 4 {} at t = {}",
            q.t_e_k,
            expect,
            q.t_s
        );
        n += 1;
    }
    assert!(n > 5, "too few venting samples: {n}");
}

/// The textbook mu-f law of line 1 (docs/model.md "Orifice flow", written out here, not the
/// crate's): G = mu f p_M sqrt(2k/((k-1) R T_M)) sqrt(phi(max(sigma, beta))), sigma = p_W / p_M,
/// and in the linear band (1 - sigma < band) the straight line from the band edge to zero.
fn textbook_line1(p: &Params, p_w: f64) -> f64 {
    let (pm, band) = (p.supply.pressure_pa, p.solver.linear_band);
    if pm - p_w < band * pm {
        return textbook_line1(p, pm * (1.0 - band)) * (pm - p_w) / (band * pm);
    }
    let recovol_model::params::Orifice::MuF {
        area_m2,
        flow_coefficient,
    } = p.lines.supply
    else {
        panic!("the reference supply line is mu-f");
    };
    let (k, r) = (p.gas.adiabatic_index, p.gas.gas_constant_j_kg_k);
    let tm = p.supply.temperature_k;
    let beta = (2.0 / (k + 1.0)).powf(k / (k - 1.0));
    let s = (p_w / pm).max(beta);
    let phi = s.powf(2.0 / k) - s.powf((k + 1.0) / k);
    flow_coefficient * area_m2 * pm * (2.0 * k / ((k - 1.0) * r * tm)).sqrt() * phi.sqrt()
}

/// The trajectory, sampled at every step of a tight run.
fn fine_run(p: &Params) -> Stroke {
    let mut p = p.clone();
    p.solver.rtol = 1e-10;
    p.solver.atol = 1e-13;
    run(&p)
}

/// The first law for the working cavity, from the trajectory alone: W is adiabatic and only
/// line 1 brings air, at T_M, so c_p T_M m_in = Delta(p_W V_W)/(k-1) + F_p int p_W dx at every
/// sample (m_in the supply air; the work by the trapezoid rule over the samples). Independent
/// of the enthalpy quadrature the balance diagnostics use (which integrates the same G T_up as
/// the chambers and so closes for any law); catches T_W for T_M at the inflow, a wrong k or a
/// wrong dV/dt term in dp_W/dt, and mass that does not follow line 1.
#[test]
fn working_cavity_first_law_from_the_trajectory() {
    let p = reference_params();
    let s = fine_run(&p);
    let (k, r) = (p.gas.adiabatic_index, p.gas.gas_constant_j_kg_k);
    let cp = k * r / (k - 1.0);
    let fp = p.cylinder.piston_area_m2();
    let vw = |x: f64| p.cylinder.dead_volume_work_m3 + fp * x;
    let q0 = s.trajectory[0];
    let u0 = q0.p_w_pa * vw(q0.x_m) / (k - 1.0);
    let mut work = 0.0;
    let mut worst = 0.0f64;
    for w in s.trajectory.windows(2) {
        work += fp * 0.5 * (w[0].p_w_pa + w[1].p_w_pa) * (w[1].x_m - w[0].x_m);
        let q = w[1];
        let rhs = q.p_w_pa * vw(q.x_m) / (k - 1.0) - u0 + work;
        let lhs = cp * p.supply.temperature_k * q.supply_air_kg;
        worst = worst.max((lhs - rhs).abs() / lhs.max(1e-3));
    }
    println!(
        "first law of W: worst residual {worst:.1e} of c_p T_M m_in over {} samples",
        s.trajectory.len()
    );
    // Measured 3.7e-7 (the trapezoid rule's error on the work at rtol 1e-10 steps).
    assert!(worst < 1e-5, "first law of W off by {worst:e}");
}

/// Mass: the air W gained (from its p V / (R T) on the trajectory) against the textbook flow
/// of line 1 at the sampled states, integrated by the trapezoid rule. The balance diagnostics'
/// mass residual integrates the same G_1 and G_2 as the chambers, so it closes for any orifice
/// law; this does not. Catches a wrong flow law or choke ratio on line 1, mass that does not
/// follow the flow, line 1 left open after the switch.
#[test]
fn supply_air_is_the_integrated_textbook_flow() {
    let p = reference_params();
    let s = fine_run(&p);
    let r = p.gas.gas_constant_j_kg_k;
    let fp = p.cylinder.piston_area_m2();
    let vw = |x: f64| p.cylinder.dead_volume_work_m3 + fp * x;
    let t_sw = s.result.t_switch_s.unwrap();
    let mass = |q: &recovol_model::Sample| q.p_w_pa * vw(q.x_m) / (r * q.t_w_k);
    let m0 = mass(&s.trajectory[0]);
    let mut integral = 0.0;
    let mut worst = 0.0f64;
    for w in s.trajectory.windows(2) {
        if w[1].t_s <= t_sw {
            let g = |q: &recovol_model::Sample| textbook_line1(&p, q.p_w_pa);
            integral += 0.5 * (g(&w[0]) + g(&w[1])) * (w[1].t_s - w[0].t_s);
        }
        let gained = mass(&w[1]) - m0;
        assert!((gained - w[1].supply_air_kg).abs() < 1e-12 * gained.max(1e-9));
        worst = worst.max((gained - integral).abs() / gained.max(1e-9));
    }
    println!("supply air vs integrated textbook flow: worst {worst:.1e} relative");
    // Measured 7.6e-5: the trapezoid rule across the law's kinks (beta, the band edge); a wrong
    // choke ratio or upstream temperature moves it by percents.
    assert!(
        worst < 3e-4,
        "supply air off the textbook flow by {worst:e}"
    );
    let end = s.trajectory.last().unwrap();
    assert!(end.supply_air_kg > 0.0 && end.t_s > t_sw);
}

/// The bookkeeping quadratures change nothing: with and without them, every method takes the
/// same steps to the same result, to the last bit; and the supply air the design run takes
/// from W's mass is the line-1 quadrature's.
#[test]
fn balances_do_not_change_the_stroke() {
    let mut p = reference_params();
    for heat in [false, true] {
        p.heat = heat.then_some(recovol_model::params::Heat {
            coefficient_w_m2_k: 50.0,
            wall_temperature_k: 293.15,
        });
        for method in [
            MethodChoice::Auto,
            MethodChoice::Rodas4,
            MethodChoice::Dopri5,
        ] {
            let run = |balances| {
                let o = SimOptions {
                    method,
                    balances,
                    trajectory: true,
                    ..Default::default()
                };
                simulate(&p, &o).expect("simulates")
            };
            let (core, full) = (run(false), run(true));
            assert!(core.diagnostics.balances.is_none());
            assert_eq!(
                serde_json::to_string(&core.result).unwrap(),
                serde_json::to_string(&full.result).unwrap(),
                "{method:?}, heat {heat}"
            );
            assert_eq!(core.trajectory, full.trajectory, "{method:?}, heat {heat}");
            assert_eq!(core.diagnostics.stats, full.diagnostics.stats);
        }
    }
}

/// x_stop converges as the tolerance tightens: successive differences shrink.
#[test]
fn x_stop_converges_with_rtol() {
    let mut xs = Vec::new();
    for rtol in [1e-4, 1e-6, 1e-8, 1e-10] {
        let mut p = reference_params();
        p.solver.rtol = rtol;
        p.solver.atol = rtol * 1e-2;
        xs.push(x_stop(&p));
    }
    let d: Vec<f64> = xs.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    assert!(d[1] < d[0] && d[2] < d[1], "differences {d:?} of {xs:?}");
    assert!(d[2] < 1e-7, "{d:?}");
}

/// The benchmark's accuracy target: on the reference machine (`configs/alur-1500.toml`), the
/// default tolerances put x_stop within 1e-6 m of a run at rtol 1e-12, with each method.
#[test]
fn reference_config_x_stop_within_1e6_m_of_rtol_1e12() {
    let p = reference_config();
    assert!(
        p.solver.rtol >= 1e-6,
        "the check is meant at the default tolerances"
    );
    let mut tight = p.clone();
    tight.solver.rtol = 1e-12;
    tight.solver.atol = 1e-15;
    let reference = x_stop(&tight);
    for method in [
        MethodChoice::Auto,
        MethodChoice::Rodas4,
        MethodChoice::Dopri5,
    ] {
        let s = simulate(
            &p,
            &SimOptions {
                method,
                ..Default::default()
            },
        )
        .expect("reference stroke simulates");
        let err = (s.result.x_stop_m.unwrap() - reference).abs();
        println!("{method:?}: |x_stop - x_stop(rtol 1e-12)| = {err:.2e} m");
        assert!(err < 1e-6, "{method:?}: {err:e} m");
    }
}

/// The reference machine, `configs/alur-1500.toml`.
fn reference_config() -> Params {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    recovol_model::config::load(&path, &[]).expect("reference config loads")
}

/// The default method choice earns its keep on the reference machine: DOPRI5 where it is not
/// stiff and Rodas4 from where it is cost fewer evaluations of f than either method throughout,
/// and under half of Rodas4's Jacobians and LUs.
#[test]
fn auto_method_does_less_work_than_either_alone() {
    let p = reference_config();
    let stats = |method| {
        let o = SimOptions {
            method,
            ..Default::default()
        };
        simulate(&p, &o).expect("simulates").diagnostics.stats
    };
    let (auto, rodas4, dopri5) = (
        stats(MethodChoice::Auto),
        stats(MethodChoice::Rodas4),
        stats(MethodChoice::Dopri5),
    );
    // Both methods ran: some Jacobians, but far fewer than Rodas4 alone needs.
    assert!(
        auto.jac_evals > 0 && 2 * auto.jac_evals < rodas4.jac_evals,
        "{auto:?} vs {rodas4:?}"
    );
    assert!(auto.rhs_evals < rodas4.rhs_evals, "{auto:?} vs {rodas4:?}");
    assert!(
        10 * auto.rhs_evals < dopri5.rhs_evals,
        "{auto:?} vs {dopri5:?}"
    );
}

/// The result does not depend on the integrator used (Rodas4 vs DOPRI5 vs auto).
#[test]
fn methods_agree() {
    let p = reference_params();
    let xs: Vec<f64> = [
        MethodChoice::Auto,
        MethodChoice::Rodas4,
        MethodChoice::Dopri5,
    ]
    .iter()
    .map(|&m| {
        let s = simulate(
            &p,
            &SimOptions {
                method: m,
                ..Default::default()
            },
        )
        .unwrap();
        s.result.x_stop_m.unwrap()
    })
    .collect();
    assert!(
        (xs[0] - xs[1]).abs() < 1e-6 && (xs[0] - xs[2]).abs() < 1e-6,
        "{xs:?}"
    );
}

/// Table 2's trends: x_stop falls as p_PB rises; at a high precharge a larger volume stops
/// earlier, at an atmospheric one later.
#[test]
fn table2_trends() {
    let at = |pb: f64, va: f64| {
        let mut p = reference_params();
        p.recovery.precharge_pa = pb;
        p.recovery.volume_m3 = va;
        x_stop(&p)
    };
    for va in [42e-6, 84e-6] {
        let xs: Vec<f64> = [101_325.0, 400e3, 700e3]
            .iter()
            .map(|&pb| at(pb, va))
            .collect();
        assert!(xs[0] > xs[1] && xs[1] > xs[2], "V_A {va}: {xs:?}");
    }
    assert!(at(700e3, 84e-6) < at(700e3, 42e-6));
    assert!(at(101_325.0, 84e-6) > at(101_325.0, 42e-6));
}

/// As line 3 grows the orifice connection tends to instantaneous adiabatic mixing at the
/// switch followed by isentropic compression of E + A (docs/model.md, line 3). The limit is
/// computed here independently: a 2-state motion with closed-form pressures, RK4 on a fine grid.
#[test]
fn large_line3_tends_to_adiabatic_mixing() {
    let base = reference_params();
    let s = run(&base);
    let t_sw = s.result.t_switch_s.unwrap();
    let at_sw = s
        .trajectory
        .iter()
        .find(|q| (q.t_s - t_sw).abs() < 1e-12)
        .copied()
        .expect("switch sample");
    let k = base.gas.adiabatic_index;
    let cyl = &base.cylinder;
    let fp = cyl.piston_area_m2();
    let fr = cyl.rod_side_area_m2();
    let vw = |x: f64| cyl.dead_volume_work_m3 + fp * x;
    let ve = |x: f64| cyl.dead_volume_exhaust_m3 + fr * (cyl.stroke_m - x);
    let va = base.recovery.volume_m3;
    let x_sp = at_sw.x_m;
    // Mixing conserves internal energy: p_mix = (p_E V_E + p_A V_A) / (V_E + V_A).
    let p_mix = (at_sw.p_e_pa * ve(x_sp) + at_sw.p_a_pa * va) / (ve(x_sp) + va);
    let m = &base.machine;
    let pb = base.ambient.pressure_pa;
    let acc = |x: f64, v: f64| {
        let pw = at_sw.p_w_pa * (vw(x_sp) / vw(x)).powf(k);
        let pe = p_mix * ((ve(x_sp) + va) / (ve(x) + va)).powf(k);
        (pw * fp - pe * fr - pb * (fp - fr) - m.dry_friction_n - m.viscous_friction_n_s_m * v)
            / m.mass_kg
    };
    let (mut x, mut v, dt) = (x_sp, at_sw.v_m_s, 1e-6);
    let limit = loop {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (
            v + 0.5 * dt * k1v,
            acc(x + 0.5 * dt * k1x, v + 0.5 * dt * k1v),
        );
        let (k3x, k3v) = (
            v + 0.5 * dt * k2v,
            acc(x + 0.5 * dt * k2x, v + 0.5 * dt * k2v),
        );
        let (k4x, k4v) = (v + dt * k3v, acc(x + dt * k3x, v + dt * k3v));
        let vn = v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        let xn = x + dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        if vn <= 0.0 {
            break x + (xn - x) * v / (v - vn);
        }
        x = xn;
        v = vn;
    };
    let mut gaps = Vec::new();
    for factor in [1.0, 10.0, 100.0, 1000.0] {
        let mut p = base.clone();
        if let recovol_model::params::Orifice::MuF { area_m2, .. } = &mut p.lines.recovery {
            *area_m2 *= factor;
        }
        gaps.push((x_stop(&p) - limit).abs());
    }
    assert!(
        gaps.windows(2).all(|w| w[1] < w[0]),
        "gaps {gaps:?} to the limit {limit}"
    );
    assert!(gaps[3] < 1e-4, "gaps {gaps:?}");
}

/// The paper's eq 8 closed form runs and lands near the orifice model (it is a different
/// model: isentropic parcels without mixing loss): on the reference machine it stops
/// 7.7 mm beyond the orifice connection.
#[test]
fn paper_eq8_connection_runs() {
    let mut p = reference_params();
    p.recovery.connection = Connection::PaperEq8;
    let x8 = x_stop(&p);
    let x = x_stop(&reference_params());
    println!("eq 8 {x8} m, orifice {x} m: gap {:.3} mm", (x8 - x) * 1e3);
    assert!(
        ((x8 - x) * 1e3 - GAP_EQ8_MM).abs() < 0.05,
        "eq8 {x8} vs orifice {x}"
    );
}

/// x_stop(eq 8) - x_stop(orifice) on the reference machine, mm.
const GAP_EQ8_MM: f64 = 7.7;

#[test]
fn precharge_from_supply_costs_air() {
    let mut p = reference_params();
    let free = run(&p).result;
    p.recovery.precharge_source = PrechargeSource::Supply;
    let paid = run(&p).result;
    let expect = (p.recovery.precharge_pa - p.ambient.pressure_pa) * p.recovery.volume_m3
        / (p.gas.gas_constant_j_kg_k * p.ambient.temperature_k);
    assert!((paid.precharge_air_kg - expect).abs() < 1e-15);
    assert_eq!(free.precharge_air_kg, 0.0);
    assert!(paid.savings.unwrap() < free.savings.unwrap());
}

#[test]
fn outcomes_end_of_stroke_and_no_motion() {
    let mut p = reference_params();
    p.recovery.precharge_pa = 101_325.0;
    p.recovery.switch_at_m = 0.45;
    let r = run(&p).result;
    assert_eq!(r.outcome, Outcome::EndOfStroke);
    assert!(r.impact_velocity_m_s.unwrap() > 0.0);
    assert!(r.x_stop_m.is_none());

    let mut p = reference_params();
    p.machine.dry_friction_n = 1e4;
    let r = run(&p).result;
    assert_eq!(r.outcome, Outcome::NoMotion);
}

/// A valve delay moves the switch later by exactly the delay: the motion up to x_SP is the
/// same, so t_switch(delay) - t_switch(0) = delay to the event location's accuracy, and the
/// table travels further.
#[test]
fn valve_delay_shifts_the_switch() {
    let s0 = run(&reference_params());
    let mut p = reference_params();
    let delay = 0.01;
    p.recovery.valve_delay_s = delay;
    let s = run(&p);
    let shift = s.result.t_switch_s.unwrap() - s0.result.t_switch_s.unwrap();
    assert!(
        (shift - delay).abs() < 1e-9,
        "switch moved by {shift} s for a {delay} s delay"
    );
    assert!(s.result.x_stop_m.unwrap() > s0.result.x_stop_m.unwrap() + 1e-3);
}

/// x_stop is smooth in the design: a fine scan of x_SP has no steps (second differences
/// stay small relative to first differences).
#[test]
fn x_stop_is_smooth_in_switch_point() {
    let xs: Vec<f64> = (0..21)
        .map(|i| {
            let mut p = reference_params();
            p.recovery.switch_at_m = 0.035 + 1e-4 * i as f64;
            x_stop(&p)
        })
        .collect();
    let d1: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
    let d2: Vec<f64> = d1.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    let mean = d1.iter().sum::<f64>() / d1.len() as f64;
    assert!(mean > 0.0, "x_stop must rise with x_SP: {xs:?}");
    for (i, dd) in d2.iter().enumerate() {
        assert!(
            *dd < 0.02 * mean.abs(),
            "kink at {i}: {dd:e} vs slope {mean:e}; {d1:?}"
        );
    }
}

/// Found by the property tests: an overdamped table (0.1 kg, 370 N s/m) creeping towards the
/// point where the net force equals the dry friction never crosses v = 0; it must still stop.
#[test]
fn regression_overdamped_creep_stops() {
    use recovol_model::params::Orifice;
    let mut p = reference_params();
    p.cylinder.bore_m = 0.01;
    p.cylinder.rod_m = 0.0046;
    p.cylinder.stroke_m = 0.05;
    p.cylinder.dead_volume_work_m3 = 1e-6;
    p.cylinder.dead_volume_exhaust_m3 = 1e-6;
    p.cylinder.rated_pressure_pa = 17e5;
    p.machine.mass_kg = 0.1;
    p.supply.pressure_pa = 9.92e5;
    p.recovery.precharge_pa = 10.65e5;
    p.recovery.volume_m3 = 8.58e-4;
    p.recovery.switch_at_m = 0.001;
    p.recovery.connection = Connection::PaperEq8;
    p.lines.supply = Orifice::MuF {
        area_m2: 8.6e-6,
        flow_coefficient: 0.2,
    };
    p.lines.exhaust = Orifice::MuF {
        area_m2: 1e-6,
        flow_coefficient: 0.2,
    };
    p.lines.recovery = p.lines.exhaust;
    p.machine.viscous_friction_n_s_m = 371.5;
    for friction in [0.0, 8.2] {
        p.machine.dry_friction_n = friction;
        let r = simulate(&p, &SimOptions::default()).expect("stops").result;
        assert_eq!(r.outcome, Outcome::Stopped, "dry friction {friction} N");
        assert!(r.x_stop_m.unwrap() > 0.001 && r.x_stop_m.unwrap() < 0.05);
    }
}

/// The tiny actuator the property tests found both regressions below with: 10 mm bore, 2 mm
/// rod, 1 cm3 dead volumes and additional volume, 1.5 bar supply, no dry friction, every line a
/// 1 mm2 orifice (mu 0.2).
fn tiny_actuator(stroke_m: f64, switch_at_m: f64) -> Params {
    use recovol_model::params::Orifice;
    let mut p = reference_params();
    p.cylinder.bore_m = 0.01;
    p.cylinder.rod_m = 0.002;
    p.cylinder.stroke_m = stroke_m;
    p.cylinder.dead_volume_work_m3 = 1e-6;
    p.cylinder.dead_volume_exhaust_m3 = 1e-6;
    p.machine.dry_friction_n = 0.0;
    p.supply.pressure_pa = 1.5e5;
    p.recovery.precharge_pa = 1e5;
    p.recovery.volume_m3 = 1e-6;
    p.recovery.switch_at_m = switch_at_m;
    let line = Orifice::MuF {
        area_m2: 1e-6,
        flow_coefficient: 0.2,
    };
    p.lines.supply = line;
    p.lines.exhaust = line;
    p.lines.recovery = line;
    p
}

/// Found by the property tests: a slow actuator (1.5 bar, 1 mm2 orifices, 229 N s/m) takes
/// tens of seconds; that is a result, not a timeout: it stops, after more than 10 s.
#[test]
fn regression_slow_actuator_finishes() {
    let mut p = tiny_actuator(0.419, 0.303);
    p.machine.mass_kg = 0.1;
    p.machine.viscous_friction_n_s_m = 228.7;
    let r = simulate(&p, &SimOptions::default())
        .expect("finishes")
        .result;
    println!(
        "slow actuator: {:?} at t = {:?} s, x = {:?} m",
        r.outcome, r.t_stop_s, r.x_stop_m
    );
    assert_eq!(r.outcome, Outcome::Stopped, "{r:?}");
    assert!(r.t_stop_s.unwrap() > 10.0, "{r:?}");
}

/// Found by calibration: without dry friction the start is balanced to round-off, and a
/// force of -1e-12 N sent the piston backwards through its end cap (step-size underflow).
#[test]
fn regression_frictionless_start_moves_forward() {
    let mut p = reference_params();
    p.machine.dry_friction_n = 0.0;
    let r = simulate(&p, &SimOptions::default())
        .expect("simulates")
        .result;
    assert_eq!(r.outcome, Outcome::Stopped);
    assert!(r.x_stop_m.unwrap() > p.recovery.switch_at_m);
}

/// Found by the long property run: a 1 cm3 dead volume filling against 246 kg at 1.5 bar is
/// stiff in the drive phase; DOPRI5 crawled into the step budget, Rodas4 takes over.
#[test]
fn regression_stiff_drive_phase_finishes() {
    let mut p = tiny_actuator(0.38, 0.272);
    p.machine.mass_kg = 246.0;
    p.machine.viscous_friction_n_s_m = 0.0;
    p.lines.supply = recovol_model::params::Orifice::MuF {
        area_m2: 5.98e-5,
        flow_coefficient: 0.2,
    };
    let s = simulate(&p, &SimOptions::default()).expect("finishes within the step budget");
    assert!(s.result.steps < p.solver.max_steps);
}
