//! Property tests over machines drawn from wide physical ranges (bore 10-200 mm, mass
//! 0.1-500 kg, pressures 1.5-16 bar, orifices spanning 100x, volumes 1 cm3-10 l): every stroke
//! ends with an outcome within its step budget, has no NaN, fills W at constant volume before
//! breakaway by the first law (m_W - m_W0 = (p_W - p_W0) V_W0 / (k R T_M), whatever the
//! orifice law), compresses the sealed W isentropically after the switch, and closes the
//! energy bookkeeping. (The mass residual of the balance diagnostics is not asserted: it
//! integrates the same G_1 and G_2 as the chambers, so it closes for any orifice law; the
//! independent mass checks are in `independent.rs` and `physics.rs`.)
//!
//! CI runs 256 cases per property; `PROPTEST_CASES=5000 cargo test --release -p recovol-model
//! --test properties` is the long run.

use proptest::prelude::*;
use recovol_model::params::{Connection, Orifice, Params};
use recovol_model::testing::reference_params;
use recovol_model::{simulate, Outcome, SimOptions, SimResult};

/// log-uniform in [lo, hi].
fn log_range(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    (0.0..=1.0f64).prop_map(move |u| lo * (hi / lo).powf(u))
}

#[derive(Clone, Debug)]
struct Machine {
    bore_m: f64,
    rod_frac: f64,
    stroke_m: f64,
    mass_kg: f64,
    supply_bar: f64,
    precharge_bar: f64,
    area_m2: [f64; 3],
    mu: [f64; 3],
    volume_m3: f64,
    dead_m3: [f64; 2],
    switch_frac: f64,
    friction_frac: f64,
    viscous: f64,
    eq8: bool,
}

fn machine() -> impl Strategy<Value = Machine> {
    (
        (
            log_range(0.010, 0.200),
            0.2..0.5f64,
            log_range(0.05, 2.0),
            log_range(0.1, 500.0),
        ),
        (1.5..16.0f64, 1.0..16.0f64),
        (
            [
                log_range(1e-6, 1e-4),
                log_range(1e-6, 1e-4),
                log_range(1e-6, 1e-4),
            ],
            [0.2..0.8f64, 0.2..0.8f64, 0.2..0.8f64],
        ),
        (
            log_range(1e-6, 1e-2),
            [log_range(1e-6, 1e-3), log_range(1e-6, 1e-3)],
        ),
        (
            0.02..0.9f64,
            0.0..0.5f64,
            0.0..500.0f64,
            prop::bool::weighted(0.2),
        ),
    )
        .prop_map(
            |(
                (bore_m, rod_frac, stroke_m, mass_kg),
                (supply_bar, precharge_bar),
                (area_m2, mu),
                (volume_m3, dead_m3),
                (switch_frac, friction_frac, viscous, eq8),
            )| Machine {
                bore_m,
                rod_frac,
                stroke_m,
                mass_kg,
                supply_bar,
                precharge_bar,
                area_m2,
                mu,
                volume_m3,
                dead_m3,
                switch_frac,
                friction_frac,
                viscous,
                eq8,
            },
        )
}

fn params(m: &Machine) -> Params {
    let mut p = reference_params();
    p.cylinder.bore_m = m.bore_m;
    p.cylinder.rod_m = m.rod_frac * m.bore_m;
    p.cylinder.stroke_m = m.stroke_m;
    p.cylinder.dead_volume_work_m3 = m.dead_m3[0];
    p.cylinder.dead_volume_exhaust_m3 = m.dead_m3[1];
    p.cylinder.rated_pressure_pa = 17e5;
    p.machine.mass_kg = m.mass_kg;
    p.supply.pressure_pa = m.supply_bar * 1e5;
    p.recovery.precharge_pa = m.precharge_bar * 1e5;
    p.recovery.volume_m3 = m.volume_m3;
    p.recovery.switch_at_m = m.switch_frac * m.stroke_m;
    if m.eq8 {
        p.recovery.connection = Connection::PaperEq8;
    }
    let line = |i: usize| Orifice::MuF {
        area_m2: m.area_m2[i],
        flow_coefficient: m.mu[i],
    };
    p.lines.supply = line(0);
    p.lines.exhaust = line(1);
    p.lines.recovery = line(2);
    let force = (p.supply.pressure_pa - p.ambient.pressure_pa) * p.cylinder.piston_area_m2();
    p.machine.dry_friction_n = m.friction_frac * force;
    p.machine.viscous_friction_n_s_m = m.viscous;
    p.validate().expect("the strategy draws valid machines");
    p
}

fn finite_fields(r: &SimResult) -> Result<(), String> {
    let v = serde_json::to_value(r).map_err(|e| e.to_string())?;
    for (k, x) in v.as_object().unwrap() {
        if let Some(f) = x.as_f64() {
            if !f.is_finite() {
                return Err(format!("{k} = {f}"));
            }
        }
    }
    Ok(())
}

/// The two laws that hold whatever the flow law: before breakaway (x = 0, v = 0) W fills at
/// constant volume from line 1 at T_M, so m_W - m_W0 = (p_W - p_W0) V_W0 / (k R T_M); after
/// the switch W is sealed, so p_W V_W^k is constant (to the integration tolerance).
fn stick_and_sealed_laws(p: &Params, s: &recovol_model::Stroke) -> Result<(), String> {
    let (k, r) = (p.gas.adiabatic_index, p.gas.gas_constant_j_kg_k);
    let fp = p.cylinder.piston_area_m2();
    let vw = |x: f64| p.cylinder.dead_volume_work_m3 + fp * x;
    let p_w0 = p.ambient.pressure_pa;
    let scale = p.supply.pressure_pa * vw(p.cylinder.stroke_m) / (r * p.supply.temperature_k);
    for q in s
        .trajectory
        .iter()
        .take_while(|q| q.v_m_s == 0.0 && q.x_m == 0.0)
    {
        let first_law = (q.p_w_pa - p_w0) * vw(0.0) / (k * r * p.supply.temperature_k);
        if (q.supply_air_kg - first_law).abs() > 1e-9 * scale {
            return Err(format!(
                "stick at t = {}: m_W - m_W0 = {:e}, first law {first_law:e}",
                q.t_s, q.supply_air_kg
            ));
        }
    }
    if let Some(t_sw) = s.result.t_switch_s {
        let pvk: Vec<f64> = s
            .trajectory
            .iter()
            .filter(|q| q.t_s >= t_sw)
            .map(|q| q.p_w_pa * vw(q.x_m - p.machine.coordinate_offset_m).powf(k))
            .collect();
        if let Some(first) = pvk.first() {
            let drift = pvk
                .iter()
                .map(|v| ((v - first) / first).abs())
                .fold(0.0, f64::max);
            if drift > 1e-4 {
                return Err(format!("sealed W: p V^k drifted by {drift:e}"));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn every_stroke_ends_conserves_and_balances(m in machine()) {
        let p = params(&m);
        let s = simulate(&p, &SimOptions { balances: true, trajectory: true, ..Default::default() });
        let s = match s {
            Ok(s) => s,
            Err(e) => return Err(TestCaseError::fail(format!("{e:#}"))),
        };
        let r = &s.result;
        prop_assert!(matches!(r.outcome, Outcome::Stopped | Outcome::EndOfStroke | Outcome::NoMotion));
        prop_assert!(r.steps <= p.solver.max_steps, "steps {}", r.steps);
        if let Err(e) = finite_fields(r) {
            return Err(TestCaseError::fail(format!("non-finite field {e}: {r:?}")));
        }
        let Some(d) = &s.diagnostics.balances else {
            return Err(TestCaseError::fail("no balances"));
        };
        if let Err(e) = stick_and_sealed_laws(&p, &s) {
            return Err(TestCaseError::fail(e));
        }
        if !m.eq8 && d.energy_in_j > 0.0 {
            let energy = d.energy_residual_j.abs() / d.energy_in_j.max(1e-12);
            prop_assert!(energy < 1e-5, "energy residual {energy:e} of {} J", d.energy_in_j);
        }
    }
}
