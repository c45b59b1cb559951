//! Model selection (`recovol_inverse::selection::assess`, `profile`) on synthetic data made by the model
//! itself: known parameters, Gaussian replicate noise from a seeded generator.

use recovol_inverse::calibration::measurements::Measurements;
use recovol_inverse::calibration::{
    apply_fitted, calibrate, plant_of, predict_row, CalibrationOptions,
};
use recovol_inverse::error::{CalibrationError, InverseError};
use recovol_inverse::numerics::rng::SplitMix64;
use recovol_inverse::numerics::stats::f_upper_quantile;
use recovol_inverse::selection::assess::{assess, cross_validate, information, without_row};
use recovol_inverse::selection::profile::Profile;
use recovol_inverse::testing::{self, truth, TABLE2_PRECHARGES, TABLE2_VOLUMES};
use recovol_model::params::{Bounds, Calibration as CalibrationBounds, Params};
use recovol_model::SimOptions;

const KEYS: [&str; 2] = ["machine.dry_friction", "recovery.switch_at"];

fn keys() -> Vec<String> {
    KEYS.iter().map(|k| k.to_string()).collect()
}

/// Where the fits start: the truth with the reference's 60 N and 35 mm.
fn base() -> Params {
    let mut p = truth();
    p.machine.dry_friction_n = 60.0;
    p.recovery.switch_at_m = 0.035;
    p
}

/// Rows at every (volume, precharge), each with `n` replicates: the truth's stop plus noise of
/// standard deviation `sigma`.
fn synthetic(volumes: &[f64], precharges: &[f64], n: usize, sigma: f64, seed: u64) -> Measurements {
    let mut g = SplitMix64::new(seed);
    testing::synthetic(&truth(), volumes, precharges, |_, x| {
        (0..n)
            .map(|_| x + sigma * testing::normal(&mut g))
            .collect()
    })
}

/// Table 2's design: 42 and 84 cm3 at 700, 400 and 100 kPa.
fn six_rows(sigma: f64, seed: u64) -> Measurements {
    synthetic(&TABLE2_VOLUMES, &TABLE2_PRECHARGES, 3, sigma, seed)
}

fn cheap() -> CalibrationOptions {
    CalibrationOptions {
        starts: 2,
        screen: 8,
        ..Default::default()
    }
}

/// Data made by the model with known parameters and 3 mm of replicate noise, 12 rows of 3
/// replicates, four seeds: the fit recovers the truth within its intervals, and the errors
/// match the noise. The means carry noise of variance s_m² = sigma² / 3; with D = 2 keys and
/// N = 12 rows, least squares leave E[in-sample MSE] ≈ s_m² (N - D) / N, and a left-out row
/// misses by its own noise plus the fit's, E[LOO MSE] ≈ s_m² N / (N - D) (the linear model's
/// mean 1 / (1 - leverage), leverage D / N on average). Pooled over the 48 rows the MSE has a
/// relative standard deviation of about sqrt(2 / 48) = 0.2, so each ratio must lie within
/// [0.55, 1.6] (about 2 standard deviations below, 3 above, where leverage spread adds); the
/// pooled replicate variance (96 df, relative sd 0.14) within [0.7, 1.3] of sigma². Every key
/// lies within 3 standard errors of the truth, and at least 6 of the 8 within their 95 % t
/// interval (a binomial 8 x 0.95 gives fewer than 6 with probability 0.006).
#[test]
fn synthetic_data_recover_the_truth_and_the_noise() {
    let sigma = 3e-3;
    let (n, big_n, d) = (3.0, 12.0, 2.0);
    let s2_means = sigma * sigma / n;
    let t95 = f_upper_quantile(0.05, 1.0, big_n - d).unwrap().sqrt();
    let truth = truth();
    let (mut loo_ss, mut in_ss, mut s2_sum, mut covered, mut rows) = (0.0, 0.0, 0.0, 0, 0.0);
    for seed in [11, 23, 37, 41] {
        let data = synthetic(
            &[30e-6, 55e-6, 90e-6],
            &[100e3, 300e3, 500e3, 700e3],
            3,
            sigma,
            seed,
        );
        let a = assess(&base(), &data, &keys(), &cheap()).unwrap();
        let c = &a.calibration;
        for k in KEYS {
            let (v, t) = (*c.fitted.get(k).unwrap(), truth.get_si(k).unwrap());
            let se = c.std_error.get(k).unwrap().unwrap();
            println!("seed {seed}: {k} = {v} +- {se} (truth {t})");
            assert!((v - t).abs() <= 3.0 * se, "{k}: {v} +- {se} against {t}");
            covered += usize::from((v - t).abs() <= t95 * se);
        }
        let cv = &a.cross_validation;
        assert_eq!(cv.rows.len(), 12);
        loo_ss += cv
            .rows
            .iter()
            .map(|f| f.error_m.unwrap().powi(2))
            .sum::<f64>();
        in_ss += c.residuals_m.iter().map(|r| r * r).sum::<f64>();
        s2_sum += c.adequacy.s2_reproducibility;
        rows += big_n;
    }
    let loo = loo_ss / rows / (s2_means * big_n / (big_n - d));
    let in_sample = in_ss / rows / (s2_means * (big_n - d) / big_n);
    let s2 = s2_sum / 4.0 / (sigma * sigma);
    println!("LOO MSE ratio {loo}, in-sample {in_sample}, s_y^2 {s2}, covered {covered} of 8");
    assert!(
        (0.55..=1.6).contains(&loo),
        "leave-one-out MSE / expected = {loo}"
    );
    assert!(
        (0.55..=1.6).contains(&in_sample),
        "in-sample MSE / expected = {in_sample}"
    );
    assert!((0.7..=1.3).contains(&s2), "s_y^2 / sigma^2 = {s2}");
    assert!(covered >= 6, "{covered} of 8 within the 95 % intervals");
}

/// Fold j is `calibrate` of the fully calibrated config on the data without row j, and its
/// prediction is that calibration's stroke of row j: the same numbers, bit for bit.
#[test]
fn folds_are_ordinary_calibrations_of_the_reduced_data() {
    let data = six_rows(2e-3, 5);
    let (base, opts) = (base(), cheap());
    let full = calibrate(&base, &data, &keys(), &opts).unwrap();
    let cv = cross_validate(&base, &full, &data, &opts).unwrap();
    let start = apply_fitted(&plant_of(&base), &full.fitted).unwrap();
    let mut ss = 0.0;
    for (j, fold) in cv.rows.iter().enumerate() {
        let reduced = without_row(&data, j);
        let c = calibrate(&start, &reduced, &keys(), &opts).unwrap();
        assert_eq!(fold.row, j + 1);
        assert_eq!(fold.line, data.rows[j].line);
        assert_eq!(fold.fitted, c.fitted, "row {}", j + 1);
        assert_eq!(fold.fit_rms_m, Some(c.rms_m));
        let fitted = apply_fitted(&start, &c.fitted).unwrap();
        let x = predict_row(&fitted, &data.rows[j], &SimOptions::default())
            .unwrap()
            .unwrap();
        assert_eq!(fold.x_predicted_m, Some(x));
        assert_eq!(fold.error_m, Some(x - data.rows[j].mean_m()));
        ss += (x - data.rows[j].mean_m()).powi(2);
    }
    assert_eq!(cv.rms_m, Some((ss / 6.0).sqrt()));
}

/// With as many keys as the fold has rows (D = N - 1) the fold fits its rows exactly, where
/// `calibrate` refuses for want of degrees of freedom.
#[test]
fn folds_with_as_many_keys_as_rows_fit_exactly() {
    let mut data = six_rows(2e-3, 9);
    data.rows.truncate(3);
    let (base, opts) = (base(), cheap());
    let full = calibrate(&base, &data, &keys(), &opts).unwrap();
    let reduced = without_row(&data, 0);
    let refused = calibrate(&base, &reduced, &keys(), &opts).unwrap_err();
    assert!(
        matches!(
            refused,
            InverseError::Calibration(CalibrationError::TooManyKeys { keys: 2, rows: 2 })
        ),
        "{refused:?}"
    );
    let cv = cross_validate(&base, &full, &data, &opts).unwrap();
    for fold in &cv.rows {
        assert!(fold.failure.is_none(), "{fold:?}");
        let rms = fold.fit_rms_m.unwrap();
        assert!(
            rms < 1e-7,
            "row {}: the exact fit misses by {rms} m",
            fold.row
        );
    }
    assert!(cv.rms_m.unwrap() > 0.0);
}

/// -2 ln L is the replicates' Gaussian log-likelihood with the pooled variance, summed here
/// replicate by replicate; AIC, AICc and BIC add their penalties (selection's module doc).
#[test]
fn information_criteria_are_the_replicates_likelihood() {
    let data = six_rows(2e-3, 3);
    let c = calibrate(&base(), &data, &keys(), &cheap()).unwrap();
    let i = information(&c);
    let s2 = c.adequacy.s2_reproducibility;
    let mut m2ll = 0.0;
    for (row, fit) in data.rows.iter().zip(&c.rows) {
        for y in &row.replicates_m {
            let r = y - fit.x_model_m;
            m2ll += r * r / s2 + (2.0 * std::f64::consts::PI * s2).ln();
        }
    }
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    assert_eq!((i.observations, i.parameters), (18, 2));
    assert!(close(i.minus_two_log_likelihood, m2ll), "{i:?} vs {m2ll}");
    assert!(close(i.aic, m2ll + 4.0));
    assert!(close(i.aicc.unwrap(), m2ll + 4.0 + 12.0 / 15.0));
    assert!(close(i.bic, m2ll + 2.0 * 18f64.ln()));
}

/// For a well-determined key of a nearly linear problem the profile interval is the
/// linearised one (within 15 % on each side), and at its ends the profile deviance
/// n (SSR - SSR_min) / s_y², recomputed by an independent refit with two starts, is the
/// quantile F(1, 12) within 15 %.
#[test]
fn profile_interval_ends_where_the_deviance_reaches_the_quantile() {
    let data = six_rows(2e-3, 17);
    let (base, opts) = (base(), cheap());
    let c = calibrate(&base, &data, &keys(), &opts).unwrap();
    let profile = Profile {
        base: &base,
        data: &data,
        calibration: &c,
        opts: &opts,
    };
    let key = "machine.dry_friction";
    let prof = profile.interval(key).unwrap();
    let lin = profile.linearised(key, None).unwrap();
    println!("profile {prof:?}\nlinearised {lin:?}");
    assert_eq!(prof.method, "profile");
    assert!(!prof.lo_at_bound && !prof.hi_at_bound);
    assert!(prof.lo < prof.value && prof.value < prof.hi);
    let (v, h) = (lin.value, lin.hi - lin.value);
    assert!(((v - prof.lo) / h - 1.0).abs() < 0.15, "{prof:?} {lin:?}");
    assert!(((prof.hi - v) / h - 1.0).abs() < 0.15, "{prof:?} {lin:?}");
    let ssr_min: f64 = c.residuals_m.iter().map(|r| r * r).sum();
    let f = f_upper_quantile(0.05, 1.0, 12.0).unwrap();
    for end in [prof.lo, prof.hi] {
        let mut p = base.clone();
        p.machine.dry_friction_n = end;
        let refit = calibrate(&p, &data, &keys()[1..], &opts).unwrap();
        let ssr: f64 = refit.residuals_m.iter().map(|r| r * r).sum();
        let deviance = 3.0 * (ssr - ssr_min) / c.adequacy.s2_reproducibility;
        assert!(
            (deviance / f - 1.0).abs() < 0.15,
            "deviance {deviance} at {end}, F {f}"
        );
    }
}

/// A box narrower than the interval: the profile stops at the bounds and says so.
#[test]
fn a_profile_reaching_the_box_is_flagged() {
    let data = six_rows(2e-3, 17);
    let mut base = base();
    base.calibration = Some(CalibrationBounds {
        bounds: vec![(
            KEYS[0].to_string(),
            Bounds {
                lo: 105.0,
                hi: 115.0,
            },
        )],
        fit: None,
    });
    let opts = cheap();
    let c = calibrate(&base, &data, &keys(), &opts).unwrap();
    let profile = Profile {
        base: &base,
        data: &data,
        calibration: &c,
        opts: &opts,
    };
    let i = profile.interval(KEYS[0]).unwrap();
    println!("{i:?}");
    assert_eq!(i.method, "profile");
    assert!(i.lo_at_bound && i.hi_at_bound, "{i:?}");
    assert_eq!((i.lo, i.hi), (105.0, 115.0));
}
