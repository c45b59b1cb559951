//! x_stop's 95 % interval on the reference machine (`configs/alur-1500.toml`, calibrated on
//! Table 2: four keys, `[calibration.fit]`): the linearised interval alone (2 D = 8
//! judgements) and with its 1000-draw Monte Carlo check, for a stroke (`simulate`) and for
//! the steady cycle (`cycle`, each draw's steady state warm-started from the run's). Target
//! (issue 12): a 1,000-sample Monte Carlo interval <= 1 s on 2 cores. Before timing it prints
//! what each computes (draws, the fraction the config accepts, the intervals); after, the
//! medians against the target.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::uncertainty::interval::{
    cycle_interval, stroke_interval, IntervalOptions, StopInterval,
};
use recovol_model::cycle::{steady_state, SteadyOptions};
use recovol_model::{config, simulate, Params, SimOptions};

fn reference() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    config::load(&path, &[]).expect("reference config loads")
}

/// Median wall time of `f` over `n` runs, s.
fn median(n: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[n / 2]
}

fn describe(name: &str, i: &StopInterval) {
    let mc = i.monte_carlo.as_ref();
    eprintln!(
        "{name}: linearised {:.1}-{:.1} mm (sigma {:.2} mm); Monte Carlo {:?} mm from {} draws \
         ({} refused), {} evaluations",
        i.interval_m[0] * 1e3,
        i.interval_m[1] * 1e3,
        i.sigma_m * 1e3,
        mc.and_then(|m| m.interval_m)
            .map(|e| [(e[0] * 1e4).round() / 10.0, (e[1] * 1e4).round() / 10.0]),
        mc.map_or(0, |m| m.draws),
        mc.map_or(0, |m| m.refused),
        i.evaluations
    );
}

fn bench(c: &mut Criterion) {
    let p = reference();
    let o = SimOptions::default();
    let x = simulate(&p, &o).unwrap().result.x_stop_m.unwrap();
    let s = steady_state(&p, &o, &SteadyOptions::default(), None).unwrap();
    let xc = s.steady.result.x_stop_m.unwrap();
    let mc = IntervalOptions::default();
    let linear = IntervalOptions::default().with_samples(0).unwrap();
    describe("stroke", &stroke_interval(&p, x, &mc).unwrap().unwrap());
    describe(
        "cycle",
        &cycle_interval(&p, xc, s.start, &mc).unwrap().unwrap(),
    );
    let mut g = c.benchmark_group("interval");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("stroke_linearised", |b| {
        b.iter(|| stroke_interval(black_box(&p), x, &linear).unwrap())
    });
    g.bench_function("stroke_monte_carlo_1000", |b| {
        b.iter(|| stroke_interval(black_box(&p), x, &mc).unwrap())
    });
    g.bench_function("cycle_linearised", |b| {
        b.iter(|| cycle_interval(black_box(&p), xc, s.start, &linear).unwrap())
    });
    g.bench_function("cycle_monte_carlo_1000", |b| {
        b.iter(|| cycle_interval(black_box(&p), xc, s.start, &mc).unwrap())
    });
    g.finish();
    for (name, cycle) in [("stroke", false), ("cycle", true)] {
        let t = median(7, || {
            if cycle {
                cycle_interval(&p, xc, s.start, &mc).unwrap();
            } else {
                stroke_interval(&p, x, &mc).unwrap();
            }
        });
        eprintln!(
            "{name}, 1000-draw Monte Carlo interval: median {t:.3} s on {} threads (target <= 1 s: \
             {})",
            rayon::current_num_threads(),
            if t <= 1.0 { "met" } else { "missed" }
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
