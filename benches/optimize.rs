//! The reference optimisation (`configs/alur-1500.toml`, target 0.40 m) at one payload and over
//! a payload range, and the grid stage on 1 and 2 threads (its parallel speed-up).

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::design::{DesignProblem, Optimizer, Payload};
use recovol_model::config;

fn problem(payload: Payload) -> DesignProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    let p = config::load(&path, &[]).expect("reference config loads");
    DesignProblem::new(p, payload).expect("reference has a [design]")
}

fn bench(c: &mut Criterion) {
    let opt = Optimizer::default();
    let mut g = c.benchmark_group("optimize");
    g.sample_size(10);
    for (name, payload) in [
        ("one_payload", Payload::Single(34.0)),
        ("payload_range_32_36", Payload::Range { lo: 32.0, hi: 36.0 }),
    ] {
        let pr = problem(payload);
        let r = opt.optimize(&pr).expect("reference optimises");
        eprintln!(
            "{name}: {} simulations, {:.3} s wall",
            r.simulations, r.wall_time_s
        );
        g.bench_function(name, |b| b.iter(|| opt.optimize(black_box(&pr)).unwrap()));
    }
    let pr = problem(Payload::Single(34.0));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("grid_stage_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| opt.coarse_grid(black_box(&pr))))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
