//! One stroke of the reference machine (`configs/alur-1500.toml`) at its default tolerances
//! (rtol 1e-7, atol 1e-9), with the orifice connection (DOPRI5 for the drive, Rodas4 for the
//! brake) and, for comparison, each method alone, the paper's eq 8 closed form, and the
//! default method choice at rtol 1e-6 (the loosest tolerance the crate's physics tests accept
//! is about 2e-7: at 1e-6 the sealed cavity's p V^k drifts by 5e-8, over its 1e-8 test).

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
        eprintln!(
            "{name}: x_stop {:?} m, steps {}, rejected {}, rhs {}, jacobians {}, LU {}",
            s.result.x_stop_m, st.steps, st.rejected, st.rhs_evals, st.jac_evals, st.lu_decomps
        );
        g.bench_function(name, |b| b.iter(|| simulate(black_box(&p), &opts).unwrap()));
    }
    let mut loose = p.clone();
    loose.solver.rtol = 1e-6;
    let s = simulate(&loose, &SimOptions::default()).expect("simulates");
    let st = &s.diagnostics.stats;
    eprintln!(
        "orifice_auto_rtol_1e-6: x_stop {:?} m, steps {}, rejected {}, rhs {}, jacobians {}, LU {}",
        s.result.x_stop_m, st.steps, st.rejected, st.rhs_evals, st.jac_evals, st.lu_decomps
    );
    g.bench_function("orifice_auto_rtol_1e-6", |b| {
        b.iter(|| simulate(black_box(&loose), &SimOptions::default()).unwrap())
    });
    let mut p8 = p.clone();
    p8.recovery.connection = Connection::PaperEq8;
    g.bench_function("paper_eq8", |b| {
        b.iter(|| simulate(black_box(&p8), &SimOptions::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
