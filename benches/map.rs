//! The design map of the reference machine (`configs/alur-1500.toml`): 50 x 50 points over
//! precharge 101.325 (ambient)..700 kPa and volume 10..200 cm3 at the config's switching
//! point, on 1 and 2 threads (its parallel speed-up). Target: under 1.5 s on 2 threads, speed-up >= 1.7.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_inverse::studies::map::MapStudy;
use recovol_inverse::studies::GridAxis;
use recovol_model::config;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    let params = config::load(&path, &[]).expect("reference config loads");
    let study = MapStudy::new(
        params,
        GridAxis::new("precharge", "Pa", 101.325e3, 700e3, 50).unwrap(),
        GridAxis::new("volume", "m3", 10e-6, 200e-6, 50).unwrap(),
    );
    let m = study.run(None).expect("the map computes");
    let counts: Vec<String> = m
        .outcome_counts()
        .iter()
        .map(|(o, n)| format!("{n} {o}"))
        .collect();
    eprintln!("map 50 x 50: {}", counts.join(", "));

    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .iter()
        .map(|&n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    let wall: Vec<f64> = pools
        .iter()
        .map(|pool| {
            let t = Instant::now();
            pool.install(|| study.run(None).unwrap());
            t.elapsed().as_secs_f64()
        })
        .collect();
    eprintln!(
        "map 50 x 50, one run each: {:.3} s on 1 thread, {:.3} s on 2 ({:.2} of the 1.5 s target), \
         speed-up {:.2} (target >= 1.7)",
        wall[0],
        wall[1],
        wall[1] / 1.5,
        wall[0] / wall[1]
    );

    let mut g = c.benchmark_group("map");
    g.sample_size(10);
    for (threads, pool) in [1, 2].into_iter().zip(&pools) {
        g.bench_function(format!("50x50_{threads}_threads"), |b| {
            b.iter(|| pool.install(|| black_box(&study).run(None).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
