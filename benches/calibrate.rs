//! The reference calibration: `configs/alur-1500.toml` on the paper's Table 2
//! (`data/table2-calibration.csv`), fitting dry and viscous friction, the switching
//! point and the stroke, from the plant issue's engineering estimates (60 N, 40 N s/m, 35 mm,
//! 500 mm) as `recovol calibrate` would start on an uncalibrated config. Prints the
//! simulations used. Target: under 2 s.
//!
//! Then the leave-one-out cross-validation of one candidate (`recovol calibrate
//! --cross-validate`, `recovol_inverse::selection::assess::assess`: the full fit and six folds) on the
//! six rows, for two readings of `data/candidates.toml` from the same estimates: the rod side
//! vented at the start (`leave_one_out_ambient`) and at the supply pressure
//! (`leave_one_out_supply`). Target: under 10 s each on 2 cores. The steady-cycle start, whose
//! every simulation runs the machine's cycle to its steady state, is timed once and printed.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::calibration::measurements::{self, Measurements};
use recovol_inverse::calibration::{calibrate, CalibrationOptions};
use recovol_inverse::selection::assess::assess;
use recovol_model::params::InitialState;
use recovol_model::{config, Params};

const KEYS: [&str; 4] = [
    "machine.dry_friction",
    "machine.viscous_friction",
    "recovery.switch_at",
    "cylinder.stroke",
];

fn uncalibrated() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    let mut p = config::load(&path, &[]).expect("reference config loads");
    for (k, v) in [
        ("machine.dry_friction", 60.0),
        ("machine.viscous_friction", 40.0),
        ("cylinder.stroke", 0.5),
        ("recovery.switch_at", 0.035),
        ("cylinder.initial_pressure_exhaust", 101_325.0),
    ] {
        p.set_si(k, v).expect("the estimates are valid");
    }
    p.cylinder.initial_state = InitialState::Configured;
    p
}

/// The estimates with the rod side starting at `p_e0` (or from the steady cycle).
fn reading(p_e0: f64, state: InitialState) -> Params {
    let mut p = uncalibrated();
    p.set_si("cylinder.initial_pressure_exhaust", p_e0)
        .expect("a valid pressure");
    p.cylinder.initial_state = state;
    p
}

fn table2(p: &Params) -> Measurements {
    let data_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/table2-calibration.csv");
    measurements::load(&data_path, p.ambient.pressure_pa).expect("Table 2 loads")
}

fn bench(c: &mut Criterion) {
    let p = uncalibrated();
    let data = table2(&p);
    let keys: Vec<String> = KEYS.iter().map(|k| k.to_string()).collect();
    let opts = CalibrationOptions::default();
    let t = Instant::now();
    let r = calibrate(&p, &data, &keys, &opts).expect("the reference calibrates");
    eprintln!(
        "reference calibration: {} simulations, {} starts, RMS {:.3} mm, {:.3} s wall (one run; \
         {:.2} of the 2 s target)",
        r.simulations,
        r.starts.len(),
        r.rms_m * 1e3,
        t.elapsed().as_secs_f64(),
        t.elapsed().as_secs_f64() / 2.0
    );
    let steady = reading(101_325.0, InitialState::SteadyCycle);
    let t = Instant::now();
    let a = assess(&steady, &data, &keys, &opts).expect("the steady-cycle reading calibrates");
    eprintln!(
        "leave-one-out, steady-cycle start: {} + {} simulations, LOO RMS {:?} m, {:.2} s wall \
         (one run)",
        a.calibration.simulations,
        a.cross_validation.simulations,
        a.cross_validation.rms_m,
        t.elapsed().as_secs_f64()
    );
    let mut g = c.benchmark_group("calibrate");
    g.sample_size(10);
    g.bench_function("reference_table2", |b| {
        b.iter(|| calibrate(black_box(&p), &data, &keys, &opts).unwrap())
    });
    for (name, p_e0) in [
        ("leave_one_out_ambient", 101_325.0),
        ("leave_one_out_supply", 630e3),
    ] {
        let p = reading(p_e0, InitialState::Configured);
        g.bench_function(name, |b| {
            b.iter(|| assess(black_box(&p), &data, &keys, &opts).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
