//! One stroke of the reference machine (`configs/alur-1500.toml`) at its default tolerances
//! (rtol 1e-6, atol 1e-9) with the orifice connection: the default method choice (DOPRI5 in
//! every mode until its stiffness test hands over to Rodas4), each method alone for comparison,
//! and the paper's eq 8 closed form. Before timing, each prints its work counters and how far
//! its x_stop lies from a run at rtol 1e-12 (target: 1e-6 m; the test
//! `reference_config_x_stop_within_1e6_m_of_rtol_1e12` checks it).

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use recovol_model::params::Connection;
use recovol_model::{config, simulate, MethodChoice, SimOptions};

fn reference() -> recovol_model::Params {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/alur-1500.toml");
    config::load(&path, &[]).expect("reference config loads")
}

fn bench(c: &mut Criterion) {
    let p = reference();
    let mut tight = p.clone();
    tight.solver.rtol = 1e-12;
    tight.solver.atol = 1e-15;
    let x_ref = simulate(&tight, &SimOptions::default())
        .expect("simulates")
        .result
        .x_stop_m
        .expect("stops");
    let mut g = c.benchmark_group("simulate");
    for (name, method) in [
        ("orifice_auto", MethodChoice::Auto),
        ("orifice_rodas4", MethodChoice::Rodas4),
        ("orifice_dopri5", MethodChoice::Dopri5),
    ] {
        let opts = SimOptions {
            method,
            ..Default::default()
        };
        let s = simulate(&p, &opts).expect("simulates");
        let st = &s.diagnostics.stats;
        let x = s.result.x_stop_m.expect("stops");
        eprintln!(
            "{name}: x_stop {x} m ({:+.2e} m from rtol 1e-12: {:.2} of the 1e-6 m target), steps {}, \
             rejected {}, rhs {}, jacobians {}, LU {}",
            x - x_ref,
            (x - x_ref).abs() / 1e-6,
            st.steps,
            st.rejected,
            st.rhs_evals,
            st.jac_evals,
            st.lu_decomps
        );
        g.bench_function(name, |b| b.iter(|| simulate(black_box(&p), &opts).unwrap()));
    }
    let mut p8 = p.clone();
    p8.recovery.connection = Connection::PaperEq8;
    g.bench_function("paper_eq8", |b| {
        b.iter(|| simulate(black_box(&p8), &SimOptions::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
