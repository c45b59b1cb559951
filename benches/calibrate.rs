//! The reference calibration: `configs/alur-1500.toml` on the paper's Table 2
//! (`data/table2-calibration.csv`), fitting dry and viscous friction, the switching
//! point and the stroke, from the plant issue's engineering estimates (60 N, 40 N s/m, 35 mm,
//! 500 mm) as `recovol calibrate` would start on an uncalibrated config. Prints the
//! simulations used. Target: under 2 s.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::calibrate::{calibrate, CalibrationOptions};
use recovol_inverse::measurements;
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
    ] {
        p.set_si(k, v).expect("the estimates are valid");
    }
    p
}

fn bench(c: &mut Criterion) {
    let p = uncalibrated();
    let data_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/table2-calibration.csv");
    let data = measurements::load(&data_path, p.ambient.pressure_pa).expect("Table 2 loads");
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
    let mut g = c.benchmark_group("calibrate");
    g.sample_size(10);
    g.bench_function("reference_table2", |b| {
        b.iter(|| calibrate(black_box(&p), &data, &keys, &opts).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
