//! The interval's unit tests: Student's quantiles, the random streams, and intervals of known spread.

use super::*;
use recovol_model::params::Calibration;
use recovol_model::testing::reference_params;

#[test]
fn student_quantiles_are_the_tables() {
    // t(0.975) for 2, 4 and 30 degrees of freedom; the normal's 1.95996 as the limit.
    for (dof, t) in [
        (2, 4.302653),
        (4, 2.776445),
        (30, 2.042272),
        (100000, 1.959988),
    ] {
        let q = student(dof).unwrap().inverse_cdf(0.975);
        assert!((q - t).abs() < 1e-5, "t_{dof} = {q}, tables {t}");
    }
    let p = probability_within(0.0, 1.0, 2, -4.302653, 4.302653);
    assert!((p - 0.95).abs() < 1e-6, "{p}");
    assert_eq!(probability_within(0.4, 0.0, 2, 0.39, 0.41), 1.0);
}

#[test]
fn the_draws_are_reproducible_and_normal() {
    let a: Vec<f64> = SplitMix64::stream(7, 3).normals(5);
    assert_eq!(a, SplitMix64::stream(7, 3).normals(5));
    assert_ne!(a, SplitMix64::stream(7, 4).normals(5));
    let z = SplitMix64::stream(1, 0).normals(200_000);
    let n = z.len() as f64;
    let mean = z.iter().sum::<f64>() / n;
    let var = z.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    let within = z.iter().filter(|v| v.abs() <= 1.959964).count() as f64 / n;
    println!("mean {mean}, variance {var}, within 1.96: {within}");
    // 5 standard errors of each estimate.
    assert!(mean.abs() < 5.0 / n.sqrt(), "{mean}");
    assert!((var - 1.0).abs() < 5.0 * (2.0 / n).sqrt(), "{var}");
    assert!(
        (within - 0.95).abs() < 5.0 * (0.95 * 0.05 / n).sqrt(),
        "{within}"
    );
}

#[test]
fn the_factor_reproduces_a_singular_covariance() {
    let c = vec![vec![4.0, 2.0], vec![2.0, 1.0]];
    let l = factor(&c);
    let back = &l * l.transpose();
    for i in 0..2 {
        for j in 0..2 {
            assert!((back[(i, j)] - c[i][j]).abs() < 1e-12, "{back}");
        }
    }
}

/// The reference machine with a fit of its dry friction alone (+- 10 N, 3 degrees of
/// freedom) and, optionally, of its switching point.
fn calibrated(with_switch: bool) -> Params {
    let mut p = reference_params();
    let mut fit = Fit {
        data: "synthetic.csv".into(),
        data_sha256: "0".repeat(64),
        keys: vec!["machine.dry_friction".into()],
        values: vec![p.machine.dry_friction_n],
        covariance: vec![vec![100.0]],
        dof: 3,
    };
    if with_switch {
        fit.keys.push("recovery.switch_at".into());
        fit.values.push(p.recovery.switch_at_m);
        fit.covariance = vec![vec![100.0, 0.005], vec![0.005, 1e-6]];
    }
    p.calibration = Some(Calibration {
        bounds: vec![],
        fit: Some(fit),
    });
    p.validate().unwrap();
    p
}

#[test]
fn an_uncalibrated_config_has_no_interval() {
    let p = reference_params();
    let x = stroke_stop(&p).unwrap().x();
    assert_eq!(
        stroke_interval(&p, x, &IntervalOptions::default()).unwrap(),
        None
    );
}

/// A well-determined fit: the linear and Monte Carlo intervals agree, the same seed gives
/// the same interval on one thread as on three, and the interval is x̂ +- t sigma.
#[test]
fn a_well_determined_fit_agrees_and_is_deterministic() {
    let p = calibrated(false);
    let x = stroke_stop(&p).unwrap().x();
    let opts = IntervalOptions::default().with_samples(400).unwrap();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| stroke_interval(&p, x, &opts).unwrap().unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(3));
    println!("{one:#?}");
    assert!(one.agreement.as_ref().unwrap().agrees, "{:?}", one.notes);
    assert!(!one.linearisation_poor);
    let half = one.t * one.sigma_m;
    assert!((one.interval_m[1] - x - half).abs() < 1e-15);
    assert!((one.t - 3.182446).abs() < 1e-5, "t_3 = {}", one.t);
    // sigma = |dx/dF| 10 N.
    let g = one.sensitivities.get("machine.dry_friction").unwrap();
    assert!((one.sigma_m - g.abs() * 10.0).abs() < 1e-12);
    assert!(*g < 0.0, "more friction stops the table sooner: {g}");
    let mc = one.monte_carlo.as_ref().unwrap();
    assert_eq!((mc.samples, mc.failed), (400, 0));
    assert!(mc.accepted() > 0.99, "{}", mc.accepted());
    assert!((one.probability_within(one.interval_m[0], one.interval_m[1]) - 0.95).abs() < 1e-9);
}

/// A key the run sets away from its calibrated value is held: only the others propagate.
#[test]
fn a_key_set_elsewhere_is_held() {
    let mut p = calibrated(true);
    let both = Uncertain::of(&p, &[]).unwrap();
    assert_eq!(both.keys.len(), 2);
    assert!(both.held.is_empty());
    p.set_si("recovery.switch_at", p.recovery.switch_at_m + 0.01)
        .unwrap();
    let one = Uncertain::of(&p, &[]).unwrap();
    assert_eq!(one.keys, vec!["machine.dry_friction".to_string()]);
    assert_eq!(one.held, vec!["recovery.switch_at".to_string()]);
    assert_eq!(one.covariance, vec![vec![100.0]]);
    let p = calibrated(true);
    let design = Uncertain::of(&p, &["recovery.switch_at"]).unwrap();
    assert_eq!(design.held, vec!["recovery.switch_at".to_string()]);
}

/// A fit whose keys reach far beyond what is physical (a dry friction of 134 +- 700 N) is
/// said to be poorly linearised.
#[test]
fn a_fit_beyond_the_physical_box_is_flagged() {
    let mut p = calibrated(false);
    if let Some(f) = p.calibration.as_mut().and_then(|c| c.fit.as_mut()) {
        f.covariance = vec![vec![700.0 * 700.0]];
    }
    let x = stroke_stop(&p).unwrap().x();
    let opts = IntervalOptions::default().with_samples(200).unwrap();
    let i = stroke_interval(&p, x, &opts).unwrap().unwrap();
    println!("{:?} {:?}", i.agreement, i.notes);
    assert!(i.linearisation_poor);
    let a = i.agreement.unwrap();
    assert!(a.accepted < MIN_ACCEPTED && !a.agrees);
    assert!(
        i.notes.iter().any(|n| n.contains("physically possible")),
        "{:?}",
        i.notes
    );
}

#[test]
fn options_are_checked() {
    assert!(IntervalOptions::default().with_level(1.5).is_err());
    assert!(IntervalOptions::default().with_level(0.0).is_err());
    assert!(IntervalOptions::default().with_samples(5).is_err());
    assert!(IntervalOptions::default().with_samples(0).is_ok());
}
