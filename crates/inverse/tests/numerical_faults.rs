//! Numerical faults become errors, not hangs: each test shows the message and bounds the time.

use std::path::Path;
use std::time::{Duration, Instant};

use nalgebra::{SMatrix, SVector};
use recovol_inverse::design::{DesignProblem, Optimizer, Payload};
use recovol_model::ode::{Method, Problem, Settings, Solver, Stats, System};
use recovol_model::testing::reference_params;
use recovol_model::{config, simulate, SimOptions};

fn quick<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "{what} took {:?}",
        t.elapsed()
    );
    out
}

/// A chamber volume that goes to zero (a dead volume of 0) is refused with advice.
#[test]
fn zero_dead_volume_is_an_error_naming_the_key() {
    let mut p = reference_params();
    p.cylinder.dead_volume_work_m3 = 0.0;
    let err = quick("zero dead volume", || simulate(&p, &SimOptions::default())).unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("cylinder.dead_volume_work") && msg.contains("vanish"),
        "{msg}"
    );
}

/// Chattering: the right-hand side flips sign across y = 1, so no step size resolves it and
/// the step collapses; the integrator reports it instead of looping.
struct Chatter;

impl System<1> for Chatter {
    fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::from([if y[0] < 1.0 { 1e3 } else { -1e3 }])
    }
    fn jacobian(&self, _t: f64, _y: &SVector<f64, 1>) -> SMatrix<f64, 1, 1> {
        SMatrix::zeros()
    }
}

#[test]
fn step_size_collapse_is_an_error() {
    let settings = Settings::new(1e-8, 1e-12, 100_000, f64::INFINITY).unwrap();
    for method in [Method::Dopri5, Method::Rodas4] {
        let mut stats = Stats::default();
        let res = quick("chattering", || {
            let problem = Problem::new(&Chatter, 0.0, SVector::from([0.0]), 10.0)?;
            Solver::new(method, settings)?.solve(&problem, &mut stats, |_, _| {})
        });
        let msg = res.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(
            msg.contains("step size underflow") || msg.contains("step budget"),
            "{method:?}: {msg:?}"
        );
    }
}

/// A runaway optimisation stops at its simulation budget with a message that says what to do.
#[test]
fn runaway_optimisation_stops_at_its_budget() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml");
    let p = config::load(&path, &[]).unwrap();
    let problem = DesignProblem::new(p, Payload::Single(34.0)).unwrap();
    let opt = Optimizer::default().with_max_simulations(50).unwrap();
    let msg = quick("runaway", || {
        opt.optimize(&problem).map_err(|e| e.to_string())
    })
    .unwrap_err();
    assert!(
        msg.contains("budget of 50 simulations") && msg.contains("narrow"),
        "{msg}"
    );
}
