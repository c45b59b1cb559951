//! The solver's unit tests: known minima, bounds, degenerate problems and the covariance.

use nalgebra::DVector;

use super::*;

type Res = Result<Vec<f64>, String>;

fn rosenbrock(p: &[f64]) -> Res {
    Ok(vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]])
}

/// Deterministic pseudo-random numbers in [-1, 1] (an LCG), so the tests
/// need no random-number crate.
fn noise(k: usize) -> Vec<f64> {
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    (0..k)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn linear_least_squares_matches_nalgebra() {
    let m = 12;
    let e = noise(3 * m + m);
    let a = DMatrix::from_fn(m, 3, |i, j| {
        let t = i as f64 / m as f64;
        [1.0, t, t * t][j] + 0.1 * e[3 * i + j]
    });
    let b = DVector::from_fn(m, |i, _| 2.0 - (i as f64) * 0.3 + 0.5 * e[3 * m + i]);
    let exact = a.clone().svd(true, true).solve(&b, 1e-14).unwrap();
    let (a2, b2) = (a.clone(), b.clone());
    let problem = LeastSquares::unbounded(
        move |p: &[f64]| -> Res {
            let r = &a2 * DVector::from_column_slice(p) - &b2;
            Ok(r.iter().cloned().collect())
        },
        3,
    )
    .unwrap();
    for scheme in [FdScheme::Forward, FdScheme::Central] {
        let sol = TrustRegionSolver::new()
            .with_fd_scheme(scheme)
            .solve(&problem, &[0.0, 0.0, 0.0])
            .unwrap();
        assert!(sol.termination.converged(), "{:?}", sol.termination);
        for k in 0..3 {
            assert!(
                (sol.x[k] - exact[k]).abs() <= 1e-6 * (1.0 + exact[k].abs()),
                "{scheme:?}: {:?} vs {exact}",
                sol.x
            );
        }
        assert!(sol.iterations <= 5, "{}", sol.iterations);
        println!(
            "linear {scheme:?}: {:?} ({} iterations, {} evaluations, {})",
            sol.x, sol.iterations, sol.evaluations, sol.termination
        );
    }
}

#[test]
fn rosenbrock_unbounded() {
    let problem = LeastSquares::unbounded(rosenbrock, 2).unwrap();
    let sol = TrustRegionSolver::new()
        .solve(&problem, &[-1.2, 1.0])
        .unwrap();
    assert!(sol.termination.converged(), "{:?}", sol.termination);
    assert!(
        (sol.x[0] - 1.0).abs() < 1e-8 && (sol.x[1] - 1.0).abs() < 1e-8,
        "{:?}",
        sol.x
    );
    assert!(sol.cost < 1e-20);
    assert_eq!(sol.at_bound, vec![false, false]);
    // Evaluations: one per trial, one per Jacobian column per Jacobian,
    // plus the start.
    assert_eq!(
        sol.evaluations,
        1 + sol.iterations + 2 * sol.jacobian_evaluations
    );
    println!(
        "rosenbrock: {:?} in {} iterations, {} evaluations: {}",
        sol.x, sol.iterations, sol.evaluations, sol.termination
    );
}

#[test]
fn rosenbrock_bound_active() {
    // x <= 0.5 puts the minimum on the bound.
    let problem = LeastSquares::new(
        rosenbrock,
        vec![f64::NEG_INFINITY, f64::NEG_INFINITY],
        vec![0.5, f64::INFINITY],
    )
    .unwrap();
    // Independent check: along x = 0.5 a 1-D scan over y; and a coarse
    // 2-D scan of the feasible region finds nothing lower.
    let cost = |x: f64, y: f64| {
        let r = rosenbrock(&[x, y]).unwrap();
        0.5 * (r[0] * r[0] + r[1] * r[1])
    };
    let (mut y_best, mut c_best) = (0.0, f64::INFINITY);
    for k in 0..=200_000 {
        let y = -1.0 + 2.0 * k as f64 / 200_000.0;
        let c = cost(0.5, y);
        if c < c_best {
            (y_best, c_best) = (y, c);
        }
    }
    assert!((y_best - 0.25).abs() < 2e-5);
    for ix in 0..=300 {
        for iy in 0..=300 {
            let x = -2.0 + 2.5 * ix as f64 / 300.0;
            let y = -1.0 + 5.0 * iy as f64 / 300.0;
            assert!(cost(x, y) >= c_best - 1e-12);
        }
    }
    for solver in [
        TrustRegionSolver::new(),
        TrustRegionSolver::new().with_scaling(Scaling::BoundWidth),
    ] {
        let sol = solver.solve(&problem, &[-1.2, 1.0]).unwrap();
        assert!(sol.termination.converged(), "{:?}", sol.termination);
        assert_eq!(sol.x[0], 0.5, "{:?}", sol.x);
        assert!((sol.x[1] - y_best).abs() < 2e-5, "{:?}", sol.x);
        assert!((sol.x[1] - 0.25).abs() < 1e-9, "{:?}", sol.x);
        assert!((sol.cost - 0.125).abs() < 1e-12 && sol.cost <= c_best + 1e-15);
        assert_eq!(sol.at_bound, vec![true, false]);
        assert!(sol.qp_solves > 0, "clarabel was never needed");
        let cov = sol.covariance().unwrap();
        assert_eq!(cov.at_bound, vec![true, false]);
        println!(
            "rosenbrock x<=0.5: {:?} cost {} in {} iterations ({} QP solves, {} fallbacks): {}",
            sol.x, sol.cost, sol.iterations, sol.qp_solves, sol.qp_fallbacks, sol.termination
        );
    }
}

fn exp_data(a: f64, b: f64, sigma: f64) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..40).map(|i| i as f64 * 0.1).collect();
    let e = noise(t.len());
    let y = t
        .iter()
        .zip(&e)
        .map(|(t, e)| a * (-b * t).exp() + sigma * e)
        .collect();
    (t, y)
}

fn exp_problem(t: Vec<f64>, y: Vec<f64>) -> LeastSquares<impl Fn(&[f64]) -> Res + Sync> {
    LeastSquares::new(
        move |p: &[f64]| -> Res {
            Ok(t.iter()
                .zip(&y)
                .map(|(t, y)| p[0] * (-p[1] * t).exp() - y)
                .collect())
        },
        vec![0.0, 0.0],
        vec![100.0, 50.0],
    )
    .unwrap()
}

#[test]
fn exponential_fit_noiseless_and_noise_scaling() {
    let (a, b) = (2.5, 1.3);
    let (t, y) = exp_data(a, b, 0.0);
    let sol = TrustRegionSolver::new()
        .solve(&exp_problem(t, y), &[1.0, 0.5])
        .unwrap();
    assert!(sol.termination.converged());
    assert!(
        (sol.x[0] - a).abs() < 1e-8 && (sol.x[1] - b).abs() < 1e-8,
        "{:?}",
        sol.x
    );
    println!("exp noiseless: {:?}: {}", sol.x, sol.termination);

    let mut errors = Vec::new();
    for sigma in [0.01, 0.02] {
        let (t, y) = exp_data(a, b, sigma);
        let sol = TrustRegionSolver::new()
            .solve(&exp_problem(t, y), &[1.0, 0.5])
            .unwrap();
        assert!(sol.termination.converged());
        let cov = sol.covariance().unwrap();
        assert!(!cov.near_singular);
        assert_eq!(cov.dof, 38);
        let se = cov.std_errors.clone().unwrap();
        // The estimate is within a few standard errors of the truth.
        assert!((sol.x[0] - a).abs() < 5.0 * se[0] && (sol.x[1] - b).abs() < 5.0 * se[1]);
        assert!(cov.correlation[0][1] > 0.0 && cov.correlation[0][1] < 1.0);
        println!("exp sigma {sigma}: x = {:?}, se = {se:?}", sol.x);
        errors.push(se);
    }
    for (se1, se2) in errors[0].iter().zip(&errors[1]) {
        let ratio = se2 / se1;
        assert!((ratio - 2.0).abs() < 0.1, "ratio {ratio}");
    }
}

#[test]
fn far_starts_converge() {
    let (a, b) = (2.5, 1.3);
    let (t, y) = exp_data(a, b, 0.0);
    let problem = exp_problem(t, y);
    for start in [[90.0, 40.0], [0.01, 0.0], [100.0, 0.001]] {
        let sol = TrustRegionSolver::new().solve(&problem, &start).unwrap();
        assert!(
            sol.termination.converged(),
            "{start:?}: {:?}",
            sol.termination
        );
        assert!(
            (sol.x[0] - a).abs() < 1e-7 && (sol.x[1] - b).abs() < 1e-7,
            "{start:?} -> {:?}",
            sol.x
        );
        println!(
            "exp from {start:?}: {:?} in {} iterations",
            sol.x, sol.iterations
        );
    }
    let ros = LeastSquares::unbounded(rosenbrock, 2).unwrap();
    let sol = TrustRegionSolver::new()
        .with_max_iterations(500)
        .unwrap()
        .solve(&ros, &[-50.0, 300.0])
        .unwrap();
    assert!(
        (sol.x[0] - 1.0).abs() < 1e-8 && (sol.x[1] - 1.0).abs() < 1e-8,
        "{:?}",
        sol.x
    );
    println!(
        "rosenbrock from (-50, 300): {:?} in {} iterations",
        sol.x, sol.iterations
    );
}

#[test]
fn non_identifiable_sum_is_flagged() {
    // y = (a + b) t: only a + b is determined.
    let t: Vec<f64> = (1..=10).map(|i| i as f64).collect();
    let e = noise(t.len());
    let y: Vec<f64> = t.iter().zip(&e).map(|(t, e)| 3.0 * t + 0.01 * e).collect();
    let problem = LeastSquares::unbounded(
        move |p: &[f64]| -> Res {
            Ok(t.iter()
                .zip(&y)
                .map(|(t, y)| (p[0] + p[1]) * t - y)
                .collect())
        },
        2,
    )
    .unwrap();
    let sol = TrustRegionSolver::new()
        .solve(&problem, &[1.0, 1.0])
        .unwrap();
    assert!(sol.termination.converged());
    assert!((sol.x[0] + sol.x[1] - 3.0).abs() < 1e-3, "{:?}", sol.x);
    let cov = sol.covariance().unwrap();
    assert!(cov.near_singular);
    assert!(cov.rank < 2);
    assert_eq!(cov.identifiable, vec![false, false]);
    let se = cov.std_errors.as_ref().unwrap();
    assert!(se.iter().all(|v| v.is_finite()));
    assert!(cov.correlation.iter().flatten().all(|v| v.is_finite()));
    assert!(cov.condition_number > 1e10);
    println!(
        "non-identifiable: x = {:?}, cond = {:e}, rank {}, se = {se:?}",
        sol.x, cov.condition_number, cov.rank
    );
}

#[test]
fn covariance_by_hand() {
    // J = [[1, 0], [0, 2], [0, 0]], r = [1, 1, 1]: s² = 3 / 1 = 3,
    // (JᵀJ)⁻¹ = diag(1, 1/4): se = [sqrt 3, sqrt 3 / 2].
    let j = vec![vec![1.0, 0.0], vec![0.0, 2.0], vec![0.0, 0.0]];
    let c = covariance(&j, &[1.0, 1.0, 1.0], 2).unwrap();
    let se = c.std_errors.unwrap();
    assert!((se[0] - 3f64.sqrt()).abs() < 1e-14 && (se[1] - 3f64.sqrt() / 2.0).abs() < 1e-14);
    assert!((c.condition_number - 4.0).abs() < 1e-12);
    assert!(!c.near_singular);
    assert_eq!(c.correlation[0][1], 0.0);
    // m == n: s² undefined.
    let c = covariance(&j[..2], &[1.0, 1.0], 2).unwrap();
    assert!(c.s2.is_none() && c.std_errors.is_none());
    // Zero column: flagged, no NaNs.
    let z = vec![vec![1.0, 0.0], vec![2.0, 0.0], vec![3.0, 0.0]];
    let c = covariance(&z, &[0.1, 0.2, 0.3], 2).unwrap();
    assert!(c.near_singular && c.rank == 1 && c.condition_number.is_infinite());
    assert_eq!(c.identifiable, vec![true, false]);
    assert!(c.std_errors.unwrap().iter().all(|v| v.is_finite()));
    assert!(covariance(&z, &[0.1, 0.2], 2).is_err());
    assert!(covariance(&z, &[0.1, 0.2, 0.3], 3).is_err());
}

#[test]
fn fixed_parameter_and_fd_at_bounds() {
    // Parameter 1 fixed; parameter 0 starts on its upper bound, so the
    // finite difference must step inward.
    let problem = LeastSquares::new(
        |p: &[f64]| -> Res { Ok(vec![p[0] - 3.0, p[1] - 5.0, p[0] * p[1] - 2.0]) },
        vec![0.0, 2.0],
        vec![1.0, 2.0],
    )
    .unwrap();
    for scheme in [FdScheme::Forward, FdScheme::Central] {
        let sol = TrustRegionSolver::new()
            .with_fd_scheme(scheme)
            .solve(&problem, &[1.0, 2.0])
            .unwrap();
        // cost(x0) = 0.5[(x0-3)² + 9 + (2 x0 - 2)²] is decreasing on
        // [0, 1]? derivative (x0 - 3) + 4 (x0 - 1) = 5 x0 - 7 < 0: yes,
        // so the minimum is on the bound x0 = 1.
        assert_eq!(sol.x, vec![1.0, 2.0]);
        assert_eq!(sol.at_bound, vec![true, true]);
        assert!((sol.jacobian[2][0] - 2.0).abs() < 1e-6);
        assert_eq!(sol.jacobian[0][1], 0.0);
    }
}

#[derive(Debug, thiserror::Error)]
#[error("model diverged")]
struct Diverged;

#[test]
fn errors_read_as_advice() {
    let ok = |p: &[f64]| -> Res { Ok(vec![p[0]]) };
    let e = LeastSquares::new(ok, vec![0.0, 2.0], vec![1.0, 1.0]).unwrap_err();
    assert!(matches!(e, LsqError::BadBounds { index: 1, .. }), "{e}");
    assert!(e.to_string().contains("parameter 1"));
    assert!(matches!(
        LeastSquares::new(ok, vec![0.0], vec![1.0, 2.0]),
        Err(LsqError::BoundLength { .. })
    ));
    assert!(matches!(
        LeastSquares::new(ok, vec![f64::NAN], vec![1.0]),
        Err(LsqError::NanBound { index: 0 })
    ));

    let problem = LeastSquares::new(ok, vec![0.0], vec![1.0]).unwrap();
    let e = TrustRegionSolver::new()
        .solve(&problem, &[2.0])
        .unwrap_err();
    assert!(matches!(e, LsqError::StartOutsideBounds { index: 0, .. }));
    assert!(e.to_string().contains("inside the box"), "{e}");
    assert!(matches!(
        TrustRegionSolver::new().solve(&problem, &[0.5, 0.5]),
        Err(LsqError::StartLength { .. })
    ));

    let failing = LeastSquares::unbounded(
        |p: &[f64]| -> Result<Vec<f64>, Diverged> {
            if p[0] > 1.0 {
                Err(Diverged)
            } else {
                Ok(vec![p[0] - 5.0])
            }
        },
        1,
    )
    .unwrap();
    let e = TrustRegionSolver::new()
        .solve(&failing, &[0.0])
        .unwrap_err();
    assert!(matches!(e, LsqError::Residual { .. }), "{e}");
    assert!(e.to_string().contains("model diverged"));
    assert!(std::error::Error::source(&e).is_some());

    let nan = LeastSquares::unbounded(|_: &[f64]| -> Res { Ok(vec![f64::NAN]) }, 1).unwrap();
    assert!(matches!(
        TrustRegionSolver::new().solve(&nan, &[0.0]),
        Err(LsqError::NonFiniteResidual { .. })
    ));

    assert!(TrustRegionSolver::new().with_max_iterations(0).is_err());
    assert!(TrustRegionSolver::new()
        .with_tolerances(-1.0, 1e-8, 1e-8)
        .is_err());
    assert!(TrustRegionSolver::new()
        .with_tolerances(0.0, 0.0, 0.0)
        .is_err());
    assert!(TrustRegionSolver::new().with_initial_radius(0.0).is_err());
    assert!(TrustRegionSolver::new().with_fd_step(f64::NAN).is_err());
    assert!(TrustRegionSolver::new().with_fd_step(1e-7).is_ok());
}

#[test]
fn non_finite_trial_points_are_rejected_not_fatal() {
    // r = atan(x - 1), NaN for x > 2. From x = -2 the Gauss-Newton step
    // overshoots to x = 10.5, into the NaN region: the step must be
    // rejected and the radius shrunk, not the solve aborted.
    let problem = LeastSquares::unbounded(
        |p: &[f64]| -> Res {
            if p[0] > 2.0 {
                Ok(vec![f64::NAN])
            } else {
                Ok(vec![(p[0] - 1.0).atan()])
            }
        },
        1,
    )
    .unwrap();
    let sol = TrustRegionSolver::new()
        .with_initial_radius(1e6)
        .unwrap()
        .solve(&problem, &[-2.0])
        .unwrap();
    assert!(sol.termination.converged());
    assert!((sol.x[0] - 1.0).abs() < 1e-8, "{:?}", sol.x);
}

#[test]
fn clarabel_subproblem_solves_bounded_qp() {
    // Run one step on a problem whose Gauss-Newton step leaves the box,
    // so clarabel must be used, and check the step against the known
    // answer: r = p - (3, -3) in the box [0, 1]²: from (0.5, 0.5) the
    // best step with a large radius goes to (1, 0).
    let problem = LeastSquares::new(
        |p: &[f64]| -> Res { Ok(vec![p[0] - 3.0, p[1] + 3.0]) },
        vec![0.0, 0.0],
        vec![1.0, 1.0],
    )
    .unwrap();
    let solver = TrustRegionSolver::new();
    let mut run = Run::new(&solver, &problem, &[0.5, 0.5]).unwrap();
    run.update_jacobian().unwrap();
    let (ju, gu) = run.scaled_model();
    let (ulo, uhi) = run.scaled_box();
    let u = run
        .clarabel_step(&ju, &gu, &ulo, &uhi, 100.0, 1.0)
        .unwrap()
        .expect("clarabel solved");
    let d = &run.d;
    assert!(
        (u[0] / d[0] - 0.5).abs() < 1e-6 && (u[1] / d[1] + 0.5).abs() < 1e-6,
        "{u:?}"
    );
    // With a small trust region (and JᵀJ = I) the step is on the sphere,
    // along -g = (2.5, -3.5).
    let u = run
        .clarabel_step(&ju, &gu, &ulo, &uhi, 0.1, 0.1)
        .unwrap()
        .unwrap();
    assert!((norm(&u) - 0.1).abs() < 1e-6);
    assert!(
        (3.5 * u[0] + 2.5 * u[1]).abs() < 1e-6 && u[0] > 0.0,
        "{u:?}"
    );
    let sol = solver.solve(&problem, &[0.5, 0.5]).unwrap();
    assert_eq!(sol.x, vec![1.0, 0.0]);
    assert!(sol.termination.converged());
}
