//! Independent checks of the model: each reference value is derived on paper (in the test's
//! doc comment) and computed here without the crate's flow terms or `Plant`; the crate is
//! called only for the result under test. Each test names the bug it catches; every one was
//! seen to fail with that bug planted in `crates/model/src` (issue 15).

use recovol_model::params::{Orifice, Params, PrechargeSource};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, MethodChoice, Outcome, SimOptions, Stroke};

/// ISO 8778 reference state of the free-air volume and of ISO 6358's rho_0.
const P_ANR: f64 = 100_000.0;
const T_ANR: f64 = 293.15;

fn run(p: &Params) -> Stroke {
    let o = SimOptions {
        trajectory: true,
        ..Default::default()
    };
    simulate(p, &o).expect("stroke simulates")
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

// ------------------------------------------------------------------------------------------
// The textbook flow laws, written out (docs/model.md "Orifice flow")
// ------------------------------------------------------------------------------------------

/// Mass flow from an upstream (pu, tu) to a downstream pd <= pu, kg/s, outside the linear band.
///
/// mu-f (the paper's eqs 2-3): G = mu f p_u sqrt(2k/((k-1) R T_u)) sqrt(phi(sigma)),
/// phi = sigma^(2/k) - sigma^((k+1)/k), choked (sigma held at beta) below
/// beta = (2/(k+1))^(k/(k-1)). ISO 6358: G = C rho_0 p_u sqrt(T_0/T_u) psi, psi = 1 up to b,
/// sqrt(1 - ((sigma-b)/(1-b))^2) above (m = 1/2 only), rho_0 = p_0/(R T_0) at 100 kPa, 293.15 K.
fn textbook(line: &Orifice, k: f64, r: f64, pu: f64, tu: f64, pd: f64) -> f64 {
    let sigma = pd / pu;
    match *line {
        Orifice::MuF {
            area_m2,
            flow_coefficient,
        } => {
            let beta = (2.0 / (k + 1.0)).powf(k / (k - 1.0));
            let s = sigma.max(beta);
            let phi = s.powf(2.0 / k) - s.powf((k + 1.0) / k);
            flow_coefficient * area_m2 * pu * (2.0 * k / ((k - 1.0) * r * tu)).sqrt() * phi.sqrt()
        }
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa: c,
            critical_ratio: b,
            exponent,
        } => {
            assert_eq!(exponent, 0.5, "written out for m = 1/2 only");
            let psi = if sigma <= b {
                1.0
            } else {
                (1.0 - ((sigma - b) / (1.0 - b)).powi(2)).sqrt()
            };
            c * P_ANR / (r * T_ANR) * pu * (T_ANR / tu).sqrt() * psi
        }
    }
}

/// Signed flow 1 -> 2 with the model's linearised band (1 - sigma < band: the straight line
/// from the band edge's flow to zero at sigma = 1), upstream temperature taken from the side
/// the air comes from.
fn line_flow(line: &Orifice, k: f64, r: f64, band: f64, s1: (f64, f64), s2: (f64, f64)) -> f64 {
    let ((p1, t1), (p2, t2)) = (s1, s2);
    let (sign, pu, tu, pd) = if p1 >= p2 {
        (1.0, p1, t1, p2)
    } else {
        (-1.0, p2, t2, p1)
    };
    if pu <= 0.0 {
        return 0.0;
    }
    let g = if pu - pd < band * pu {
        textbook(line, k, r, pu, tu, pu * (1.0 - band)) * (pu - pd) / (band * pu)
    } else {
        textbook(line, k, r, pu, tu, pd)
    };
    sign * g
}

/// Both laws against the textbook at known pressures, either side of the choke ratio, in both
/// directions. Catches: a wrong choke ratio (beta or b), a wrong exponent in phi, rho_0 or T_0
/// off the ISO 8778 state, the flow reversed or the wrong side's temperature upstream.
#[test]
fn line_flow_matches_the_textbook_choked_and_subsonic() {
    let gas = recovol_model::params::Gas::default();
    let (k, r) = (gas.adiabatic_index, gas.gas_constant_j_kg_k);
    let beta = (2.0 / (k + 1.0)).powf(k / (k - 1.0));
    assert!((beta - 0.5283).abs() < 1e-4);
    let muf = Orifice::MuF {
        area_m2: 7.85e-5,
        flow_coefficient: 0.24,
    };
    let iso = Orifice::Iso6358 {
        sonic_conductance_m3_s_pa: 4.0e-8,
        critical_ratio: 0.3,
        exponent: 0.5,
    };
    let band = 1e-3;
    let (pu, tu, td) = (6.3e5, 313.15, 280.0);
    // Around beta and b, deep in each regime, and just outside the band.
    let sigmas = [
        0.1,
        0.29,
        0.31,
        0.45,
        beta - 0.01,
        beta + 0.01,
        0.7,
        0.9,
        0.99,
        0.998,
    ];
    for line in [muf, iso] {
        for &s in &sigmas {
            let expect = textbook(&line, k, r, pu, tu, s * pu);
            let fwd = line.flow(&gas, band, pu, tu, s * pu, td).g;
            let back = line.flow(&gas, band, s * pu, td, pu, tu).g;
            assert!(
                rel(fwd, expect) < 1e-12,
                "{line:?} sigma {s}: {fwd} vs textbook {expect}"
            );
            assert!(rel(-back, expect) < 1e-12, "{line:?} reversed, sigma {s}");
        }
        // Choked: independent of the downstream pressure; subsonic: not.
        let g = |s: f64| line.flow(&gas, band, pu, tu, s * pu, td).g;
        assert_eq!(g(0.05), g(0.2));
        assert!(g(0.8) < 0.99 * g(0.2));
    }
    // The choked mu-f flow in closed form: mu f p_u sqrt(k/(R T_u)) (2/(k+1))^((k+1)/(2(k-1))).
    let closed = 0.24
        * 7.85e-5
        * pu
        * (k / (r * tu)).sqrt()
        * (2.0 / (k + 1.0)).powf((k + 1.0) / (2.0 * (k - 1.0)));
    let g = muf.flow(&gas, band, pu, tu, 0.3 * pu, td).g;
    assert!(rel(g, closed) < 1e-12, "{g} vs {closed}");
}

// ------------------------------------------------------------------------------------------
// Stick phase: filling at constant volume
// ------------------------------------------------------------------------------------------

/// Before breakaway V_W = V_W0 is fixed and only line 1 carries air in, at T_M. The first law
/// for W, d(p V)/(k-1) = c_p T_M dm, gives m_W - m_W0 = (p_W - p_W0) V_W0 / (k R T_M)
/// whatever the orifice law. Catches: T_W (or T_B) instead of T_M as the inflow temperature,
/// a wrong k in the chamber equation, a mass that does not follow line 1's flow.
#[test]
fn stick_phase_fills_at_constant_volume() {
    let mut p = reference_params();
    p.supply.temperature_k = 313.15; // apart from T_B, so T_B in place of T_M shows
    p.machine.dry_friction_n = 350.0; // a long stick phase
    p.solver.rtol = 1e-10; // and many samples in it
    let s = run(&p);
    let k = p.gas.adiabatic_index;
    let r = p.gas.gas_constant_j_kg_k;
    let v_w0 = p.cylinder.dead_volume_work_m3;
    let p_w0 = p.ambient.pressure_pa;
    let stick: Vec<_> = s
        .trajectory
        .iter()
        .take_while(|q| q.v_m_s == 0.0 && q.x_m == 0.0)
        .collect();
    assert!(stick.len() > 5, "{} stick samples", stick.len());
    let last = stick.last().unwrap();
    // The stick phase ends where the net force beats the dry friction.
    let fp = p.cylinder.piston_area_m2();
    assert!(
        ((last.p_w_pa - p_w0) * fp - 350.0).abs() < 1e-3,
        "breakaway at p_W = {}",
        last.p_w_pa
    );
    for q in &stick[1..] {
        let expect = (q.p_w_pa - p_w0) * v_w0 / (k * r * p.supply.temperature_k);
        assert!(
            rel(q.supply_air_kg, expect) < 1e-9,
            "t = {}: m_W - m_W0 = {:e}, first law {expect:e}",
            q.t_s,
            q.supply_air_kg
        );
    }
}

// ------------------------------------------------------------------------------------------
// Quasi-static drive: a nearly massless, frictionless table
// ------------------------------------------------------------------------------------------

/// A table of 1 g, a load F_L, light viscous damping k_v (no dry friction) and a very large
/// exhaust line (p_E = p_B) moves quasi-statically: the force balance holds W at
/// p_q = p_B + (F_L + k_v v) / F_p. At constant p the first law for W,
/// c_p T_M dm = p dV + dU with dU = p dV / (k-1), gives dm = p_q dV / (R T_M). Line 1 is choked
/// (p_q / p_M < beta), so G = mu f p_M sqrt(k/(R T_M)) (2/(k+1))^((k+1)/(2(k-1))) is constant and
/// the speed solves F_p p_q v = G R T_M, i.e. (p_B F_p + F_L) v + k_v v^2 = G R T_M. The air
/// drawn is G t; of it (p_q - p_B) V_W0 / (k R T_M) went into raising p at x = 0, the rest into
/// the travel: x(t) = (G t - (p_q - p_B) V_W0 / (k R T_M)) R T_M / (p_q F_p).
/// Catches: a sign in the motion equation, a missing p_B (F_p - F_R) or load term, a wrong
/// dV/dt term in dp_W/dt, T_W for T_M at the inflow.
#[test]
fn quasi_static_drive_of_a_massless_table() {
    let mut p = reference_params();
    p.machine.mass_kg = 1e-3;
    p.machine.dry_friction_n = 0.0;
    p.machine.viscous_friction_n_s_m = 1.0;
    p.machine.load_force_n = 80.0;
    p.supply.temperature_k = 313.15;
    let (mu, f) = (0.24, 7.85e-6);
    p.lines.supply = Orifice::MuF {
        area_m2: f,
        flow_coefficient: mu,
    };
    p.lines.exhaust = Orifice::MuF {
        area_m2: 2e-2,
        flow_coefficient: 1.0,
    };
    p.recovery.switch_at_m = 0.45;
    p.solver.rtol = 1e-10; // samples along a drive the integrator would cross in a few steps
    let s = run(&p);
    let (k, r) = (p.gas.adiabatic_index, p.gas.gas_constant_j_kg_k);
    let (tm, pm, pb) = (
        p.supply.temperature_k,
        p.supply.pressure_pa,
        p.ambient.pressure_pa,
    );
    let (fl, kv) = (p.machine.load_force_n, p.machine.viscous_friction_n_s_m);
    let fp = p.cylinder.piston_area_m2();
    let v_w0 = p.cylinder.dead_volume_work_m3;
    let g =
        mu * f * pm * (k / (r * tm)).sqrt() * (2.0 / (k + 1.0)).powf((k + 1.0) / (2.0 * (k - 1.0)));
    let a = pb * fp + fl;
    let v_q = (-a + (a * a + 4.0 * kv * g * r * tm).sqrt()) / (2.0 * kv);
    let p_q = pb + (fl + kv * v_q) / fp;
    assert!(p_q / pm < 0.5, "line 1 must be choked");
    let x_q = |t: f64| (g * t - (p_q - pb) * v_w0 / (k * r * tm)) * r * tm / (p_q * fp);
    let t_sw = s.result.t_switch_s.expect("switches");
    // From 20 % of the drive (past the start transient) to the switch.
    let drive: Vec<_> = s
        .trajectory
        .iter()
        .filter(|q| q.x_m > 0.2 * 0.45 && q.t_s < t_sw)
        .collect();
    assert!(drive.len() >= 3, "{} drive samples", drive.len());
    let (mut ex, mut ev, mut ep, mut em) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for q in &drive {
        ex = ex.max(rel(q.x_m, x_q(q.t_s)));
        ev = ev.max(rel(q.v_m_s, v_q));
        ep = ep.max(rel(q.p_w_pa, p_q));
        em = em.max(rel(q.supply_air_kg, g * q.t_s));
    }
    println!("quasi-static (v_q {v_q:.4} m/s, p_q {p_q:.0} Pa): x {ex:.1e}, v {ev:.1e}, p_W {ep:.1e}, air {em:.1e} (relative)");
    // Measured: x 2.6e-5 (the start transient's lag), v and p_W 1.7e-6, air 1e-15.
    assert!(
        ex < 1e-4 && ev < 1e-5 && ep < 1e-5 && em < 1e-9,
        "x {ex:e}, v {ev:e}, p_W {ep:e}, air {em:e}"
    );
}

// ------------------------------------------------------------------------------------------
// The whole stroke by an independent fixed-step RK4
// ------------------------------------------------------------------------------------------

/// The model's equations, written out: x, v and (p, m) of W, E, A.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Stick,
    Drive,
    Brake,
}

/// The reference machine's constants, read from `Params` directly.
struct Model {
    p: Params,
    fp: f64,
    fr: f64,
}

type Y = [f64; 8];

impl Model {
    fn new(p: &Params) -> Model {
        let fp = std::f64::consts::PI * p.cylinder.bore_m.powi(2) / 4.0;
        let fr = fp - std::f64::consts::PI * p.cylinder.rod_m.powi(2) / 4.0;
        Model {
            p: p.clone(),
            fp,
            fr,
        }
    }

    fn vw(&self, x: f64) -> f64 {
        self.p.cylinder.dead_volume_work_m3 + self.fp * x
    }

    fn ve(&self, x: f64) -> f64 {
        self.p.cylinder.dead_volume_exhaust_m3 + self.fr * (self.p.cylinder.stroke_m - x)
    }

    fn y0(&self) -> Y {
        let (r, tb) = (self.p.gas.gas_constant_j_kg_k, self.p.ambient.temperature_k);
        let (pw, pe, pa) = (
            self.p.ambient.pressure_pa,
            self.p.cylinder.initial_pressure_exhaust_pa,
            self.p.recovery.precharge_pa,
        );
        let va = self.p.recovery.volume_m3;
        [
            0.0,
            0.0,
            pw,
            pw * self.vw(0.0) / (r * tb),
            pe,
            pe * self.ve(0.0) / (r * tb),
            pa,
            pa * va / (r * tb),
        ]
    }

    /// Net pressure and load force forward, N.
    fn force(&self, y: &Y) -> f64 {
        let pb = self.p.ambient.pressure_pa;
        y[2] * self.fp - y[4] * self.fr - pb * (self.fp - self.fr) - self.p.machine.load_force_n
    }

    /// dy/dt: dm/dt = sum G, dp/dt = (k R / V)(sum G_in T_in - G_out T) - (k p / V) dV/dt,
    /// m dv/dt = p_W F_p - p_E F_R - p_B (F_p - F_R) - F_L - P_0 - k_v v (sliding forward).
    fn rhs(&self, ph: Phase, y: &Y) -> Y {
        let p = &self.p;
        let (k, r, band) = (
            p.gas.adiabatic_index,
            p.gas.gas_constant_j_kg_k,
            p.solver.linear_band,
        );
        let (x, v) = (y[0], if ph == Phase::Stick { 0.0 } else { y[1] });
        let (vw, ve, va) = (self.vw(x), self.ve(x), p.recovery.volume_m3);
        let (tw, te, ta) = (
            y[2] * vw / (y[3] * r),
            y[4] * ve / (y[5] * r),
            y[6] * va / (y[7] * r),
        );
        let s = (p.supply.pressure_pa, p.supply.temperature_k);
        let b = (p.ambient.pressure_pa, p.ambient.temperature_k);
        let (mut g1, mut g2, mut g3) = (0.0, 0.0, 0.0);
        let (mut h1, mut h2, mut h3) = (0.0, 0.0, 0.0);
        if ph == Phase::Brake {
            g3 = line_flow(&p.lines.recovery, k, r, band, (y[4], te), (y[6], ta));
            h3 = g3 * if g3 >= 0.0 { te } else { ta };
        } else {
            g1 = line_flow(&p.lines.supply, k, r, band, s, (y[2], tw));
            h1 = g1 * if g1 >= 0.0 { s.1 } else { tw };
            g2 = line_flow(&p.lines.exhaust, k, r, band, (y[4], te), b);
            h2 = g2 * if g2 >= 0.0 { te } else { b.1 };
        }
        let m = &p.machine;
        let a = if ph == Phase::Stick {
            0.0
        } else {
            (self.force(y) - m.dry_friction_n - m.viscous_friction_n_s_m * v) / m.mass_kg
        };
        [
            v,
            a,
            k * r / vw * h1 - k * y[2] / vw * self.fp * v,
            g1,
            k * r / ve * (-h2 - h3) + k * y[4] / ve * self.fr * v,
            -g2 - g3,
            k * r / va * h3,
            g3,
        ]
    }

    fn rk4(&self, ph: Phase, y: &Y, h: f64) -> Y {
        let add = |a: &Y, b: &Y, s: f64| -> Y { std::array::from_fn(|i| a[i] + s * b[i]) };
        let k1 = self.rhs(ph, y);
        let k2 = self.rhs(ph, &add(y, &k1, h / 2.0));
        let k3 = self.rhs(ph, &add(y, &k2, h / 2.0));
        let k4 = self.rhs(ph, &add(y, &k3, h));
        std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }

    /// The event function of a phase: breakaway (force beats friction), the switch (x = x_SP),
    /// the stop (v = 0).
    fn event(&self, ph: Phase, y: &Y) -> f64 {
        match ph {
            Phase::Stick => self.force(y) - self.p.machine.dry_friction_n,
            Phase::Drive => y[0] - self.p.recovery.switch_at_m,
            Phase::Brake => -y[1],
        }
    }
}

/// (supply air kg, x_stop m, t_stop s, deceleration at the stop m/s^2) of the stroke by RK4
/// at step `h`. A step that crosses
/// its phase's event is redone with the sub-step that lands on it (secant on the sub-step),
/// so the events cost no order of accuracy.
fn rk4_stroke(p: &Params, h: f64) -> [f64; 4] {
    let m = Model::new(p);
    let mut y = m.y0();
    let (mut t, mut ph) = (0.0, Phase::Stick);
    let m_w0 = y[3];
    loop {
        let next = m.rk4(ph, &y, h);
        if m.event(ph, &next) <= 0.0 {
            y = next;
            t += h;
            assert!(t < 10.0, "runaway in {ph:?}");
            continue;
        }
        let (mut a, mut b) = (0.0, h);
        let (mut ga, mut gb) = (m.event(ph, &y), m.event(ph, &next));
        for _ in 0..60 {
            let c = b - gb * (b - a) / (gb - ga);
            let gc = m.event(ph, &m.rk4(ph, &y, c));
            (a, ga, b, gb) = (b, gb, c, gc);
            if gc.abs() < 1e-14 * (1.0 + ga.abs()) || (b - a).abs() < 1e-16 {
                break;
            }
        }
        y = m.rk4(ph, &y, b);
        t += b;
        ph = match ph {
            Phase::Stick => Phase::Drive,
            Phase::Drive => Phase::Brake,
            Phase::Brake => return [y[3] - m_w0, y[0], t, -m.rhs(Phase::Brake, &y)[1]],
        };
    }
}

/// The reference stroke against RK4 of the model's equations written out above (not `Plant`):
/// supply air, x_stop and t_stop. Explicit RK4 is stable here below h ~ 1.6e-4 s (the fastest
/// chamber mode, line 3's linear band into V_A, has tau ~ 1e-4 s); from 1e-4 s down its
/// truncation error is already below round-off (measured: halving to 5e-5 and 2.5e-5 s moves
/// x_stop by 2e-11 m and 2e-12 m, while 2e-4 -> 1.6e-4 s still moved it 2.6e-8 m). So the
/// model at rtol 1e-10 must match the RK4 to 1e-9 relative on the air and x_stop; t_stop
/// may come earlier by the creep stop (v < 1e-6 m/s counts as stopped: 1e-6 / a_stop s).
/// Catches: a sign in the motion or chamber equations, a missing p_B (F_p - F_R) term, T_W for
/// T_M at the inflow, a wrong choke ratio, a switch that leaves a line open, V_A or F_R wrong.
#[test]
fn whole_stroke_matches_an_independent_rk4() {
    let mut p = reference_params();
    p.supply.temperature_k = 303.15;
    p.machine.load_force_n = 20.0;
    p.solver.rtol = 1e-10;
    p.solver.atol = 1e-13;
    let r = simulate(
        &p,
        &SimOptions {
            method: MethodChoice::Rodas4,
            ..Default::default()
        },
    )
    .expect("simulates")
    .result;
    assert_eq!(r.outcome, Outcome::Stopped);
    let model = [r.supply_air_kg, r.x_stop_m.unwrap(), r.t_stop_s.unwrap()];
    let runs: Vec<[f64; 4]> = [1e-4, 5e-5, 2.5e-5]
        .iter()
        .map(|&h| rk4_stroke(&p, h))
        .collect();
    let a_stop = runs[2][3];
    assert!(a_stop > 0.1, "deceleration at the stop {a_stop}");
    for (i, name) in ["supply air", "x_stop", "t_stop"].iter().enumerate() {
        let d: Vec<f64> = runs.windows(2).map(|w| (w[0][i] - w[1][i]).abs()).collect();
        let f = runs[2][i];
        let gap = model[i] - f;
        println!(
            "{name}: model {:.10e}, RK4(25 us) {f:.10e}, change per halving {d:?}, model - RK4 {gap:.1e}",
            model[i]
        );
        assert!(
            d.iter().all(|d| *d < 1e-9 * f.abs()),
            "{name}: RK4 not converged {d:?}"
        );
        let creep = if i == 2 { 1e-6 / a_stop } else { 0.0 };
        assert!(
            gap.abs() < 1e-9 * f.abs() + creep,
            "{name}: model {} vs RK4 {f} (gap {gap:e})",
            model[i]
        );
    }
}

// ------------------------------------------------------------------------------------------
// Air drawn: baseline, savings, free air
// ------------------------------------------------------------------------------------------

/// docs/model.md "Air drawn": the throttled baseline fills V_W from p_B to p_M over the same travel,
/// m_base = (p_M V_W(x_stop) - p_B V_W(0)) / (R T_B); a "supply" precharge costs
/// (p_PB - p_B) V_A / (R T_B), a "recovered" one nothing; savings = 1 - (stroke + precharge)
/// / m_base; free air = mass / rho_ANR (100 kPa, 293.15 K), in litres. Catches: T_M for T_B,
/// V_W(x) from the wrong area or dead volume, the precharge air left out or always charged,
/// the ANR density at another state.
#[test]
fn baseline_savings_and_free_air_from_the_formula() {
    for source in [PrechargeSource::Recovered, PrechargeSource::Supply] {
        let mut p = reference_params();
        p.supply.temperature_k = 313.15;
        p.ambient.temperature_k = 288.15;
        p.machine.coordinate_offset_m = 0.1;
        p.recovery.switch_at_m += 0.1;
        p.recovery.precharge_source = source;
        let r = run(&p).result;
        assert_eq!(r.outcome, Outcome::Stopped);
        let rg = p.gas.gas_constant_j_kg_k;
        let (pm, pb, tb) = (
            p.supply.pressure_pa,
            p.ambient.pressure_pa,
            p.ambient.temperature_k,
        );
        let fp = std::f64::consts::PI * p.cylinder.bore_m.powi(2) / 4.0;
        let vw = |x: f64| p.cylinder.dead_volume_work_m3 + fp * x;
        let travel = r.x_stop_m.unwrap() - p.machine.coordinate_offset_m;
        let base = (pm * vw(travel) - pb * vw(0.0)) / (rg * tb);
        let pre = match source {
            PrechargeSource::Supply => {
                (p.recovery.precharge_pa - pb) * p.recovery.volume_m3 / (rg * tb)
            }
            PrechargeSource::Recovered => 0.0,
        };
        let drawn = r.supply_air_kg + pre;
        assert!(
            rel(r.baseline_air_kg.unwrap(), base) < 1e-12,
            "{source:?} baseline"
        );
        assert!(
            (r.precharge_air_kg - pre).abs() <= 1e-12 * pre.max(1e-9),
            "{source:?} precharge {} vs {pre}",
            r.precharge_air_kg
        );
        assert!(
            rel(r.savings.unwrap(), 1.0 - drawn / base) < 1e-12,
            "{source:?} savings"
        );
        let free = drawn / (P_ANR / (rg * T_ANR)) * 1000.0;
        assert!(rel(r.free_air_nl, free) < 1e-12, "{source:?} free air");
    }
}
