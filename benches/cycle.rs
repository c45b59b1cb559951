//! The cycle of the reference machine (`configs/alur-1500.toml`): one cycle from the configured
//! state, the periodic steady state from the configured state (Anderson depth 3, the default),
//! the same by plain iteration, and the steady state warm-started from a neighbouring design
//! (x_SP 1 mm later), each beside one stroke in the same process. Targets (issue 11): a steady
//! state <= 2 ms, the stroke <= 100 us. Before timing it prints the cycles and RHS
//! evaluations each needs, and after, the medians and their ratios to the stroke.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_model::cycle::{simulate_cycle, steady_state, Carried, SteadyOptions};
use recovol_model::{config, simulate, Params, SimOptions};

fn reference() -> Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    config::load(&path, &[]).expect("reference config loads")
}

/// Median wall time of `f` over `n` runs, s (the ratios printed after criterion's figures).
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

fn bench(c: &mut Criterion) {
    let p = reference();
    let o = SimOptions::default();
    let plain = SteadyOptions {
        depth: 0,
        ..SteadyOptions::default()
    };
    let acc = SteadyOptions::default();
    let mut near = p.clone();
    near.recovery.switch_at_m -= 1e-3;
    let warm = steady_state(&near, &o, &acc, None).expect("steady").start;
    for (name, opts, from) in [
        ("steady_anderson", acc, None),
        ("steady_plain", plain, None),
        ("steady_warm", acc, Some(warm)),
    ] {
        let s = steady_state(&p, &o, &opts, from.as_ref()).expect("steady");
        eprintln!(
            "{name}: {} cycles, residual {:.1e}, {} RHS evaluations in the steady cycle",
            s.cycles, s.residual, s.steady.result.rhs_evaluations
        );
    }
    let first = Carried::configured(&p);
    let mut g = c.benchmark_group("cycle");
    g.bench_function("stroke", |b| {
        b.iter(|| simulate(black_box(&p), &o).unwrap())
    });
    g.bench_function("one_cycle", |b| {
        b.iter(|| simulate_cycle(black_box(&p), &first, &o).unwrap())
    });
    g.bench_function("steady_anderson", |b| {
        b.iter(|| steady_state(black_box(&p), &o, &acc, None).unwrap())
    });
    g.bench_function("steady_plain", |b| {
        b.iter(|| steady_state(black_box(&p), &o, &plain, None).unwrap())
    });
    g.bench_function("steady_warm", |b| {
        b.iter(|| steady_state(black_box(&p), &o, &acc, Some(&warm)).unwrap())
    });
    g.finish();
    let stroke = median(201, || {
        simulate(&p, &o).unwrap();
    });
    for (name, opts, from) in [
        ("one cycle", None, None),
        ("steady (Anderson)", Some(acc), None),
        ("steady (plain)", Some(plain), None),
        ("steady (warm)", Some(acc), Some(warm)),
    ] {
        let t = median(51, || match opts {
            None => {
                simulate_cycle(&p, &first, &o).unwrap();
            }
            Some(so) => {
                steady_state(&p, &o, &so, from.as_ref()).unwrap();
            }
        });
        eprintln!(
            "{name}: median {:.3} ms = {:.1} strokes (stroke {:.1} us; target <= 2 ms: {})",
            t * 1e3,
            t / stroke,
            stroke * 1e6,
            if t <= 2e-3 { "met" } else { "missed" }
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
