//! The reference optimisation (`configs/alur-1500.toml`, target 0.40 m) at one payload and over
//! a payload range, judged by the steady cycle (the default) and by one stroke
//! (`--stroke-only`), and the grid stage on 1 and 2 threads (its parallel speed-up). Targets
//! (issue 11): under the cycle one payload <= 1 s, a payload range <= 3 s; each run's wall
//! time is printed against its target before criterion's figures.

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::design::{DesignProblem, Optimizer, Payload};
use recovol_inverse::judge::Judge;
use recovol_model::config;

fn problem(payload: Payload, judge: Judge) -> DesignProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    let p = config::load(&path, &[]).expect("reference config loads");
    DesignProblem::new(p, payload)
        .expect("reference has a [design]")
        .with_judge(judge)
}

fn bench(c: &mut Criterion) {
    let opt = Optimizer::default();
    let mut g = c.benchmark_group("optimize");
    g.sample_size(10);
    let range = Payload::Range { lo: 32.0, hi: 36.0 };
    for (name, payload, judge, target_s) in [
        (
            "cycle_one_payload",
            Payload::Single(34.0),
            Judge::Cycle,
            1.0,
        ),
        ("cycle_payload_range_32_36", range, Judge::Cycle, 3.0),
        (
            "stroke_one_payload",
            Payload::Single(34.0),
            Judge::Stroke,
            f64::NAN,
        ),
        ("stroke_payload_range_32_36", range, Judge::Stroke, f64::NAN),
    ] {
        let pr = problem(payload, judge);
        let r = opt.optimize(&pr).expect("reference optimises");
        eprintln!(
            "{name}: {} simulations, {:.3} s wall{}",
            r.simulations,
            r.wall_time_s,
            if target_s.is_nan() {
                String::new()
            } else {
                format!(
                    " (target <= {target_s} s: {})",
                    if r.wall_time_s <= target_s {
                        "met"
                    } else {
                        "missed"
                    }
                )
            }
        );
        g.bench_function(name, |b| b.iter(|| opt.optimize(black_box(&pr)).unwrap()));
    }
    let pr = problem(Payload::Single(34.0), Judge::Cycle);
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
