//! x_stop's profile likelihood (`recovol_inverse::uncertainty::prediction`) against its closed form.
//!
//! With one key θ and x_stop and the rows' stops straight in it over the interval, the data's
//! SSR is SSR_min + B (θ - θ̂)², B = Σ b_i², b_i = ∂x_i/∂θ, and the prediction x̂ + g (θ - θ̂):
//! the profile SSR(c) = SSR_min + B ((c - x̂) / g)², so the interval is
//! x̂ ± |g| sqrt(F s_y² / (n B)), F = F(1, N (n - 1)) at 95 %. Here B, g and s_y² are computed in
//! the test by its own strokes and sums (the model's `simulate`, the rows' settings set by
//! key), not by the calibration's residuals.

use std::path::PathBuf;

use recovol_inverse::calibration::measurements::{self, Measurements};
use recovol_inverse::calibration::{apply_fitted, calibrate, CalibrationOptions};
use recovol_inverse::uncertainty::prediction::Prediction;
use recovol_inverse::uncertainty::stop::stroke_stop;
use recovol_model::{config, simulate, Params, SimOptions};

/// F(1, 12) at 0.95 (tables: 4.7472).
const F_1_12: f64 = 4.747225;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The reference machine and Table 2's six rows.
fn reference() -> (Params, Measurements) {
    let p = config::load(&root().join("configs/alur-1500.toml"), &[]).unwrap();
    let data = measurements::load(
        &root().join("data/table2-calibration.csv"),
        p.ambient.pressure_pa,
    )
    .unwrap();
    (p, data)
}

fn stop(p: &Params) -> f64 {
    simulate(p, &SimOptions::default())
        .unwrap()
        .result
        .x_stop_m
        .expect("the stroke stops")
}

/// Each row's stop at dry friction `f`, by the rows' own settings.
fn row_stops(p: &Params, data: &Measurements, f: f64) -> Vec<f64> {
    data.rows
        .iter()
        .map(|row| {
            let mut q = p.clone();
            q.set_si("machine.dry_friction", f).unwrap();
            for (k, v) in &row.settings {
                q.set_si(k, *v).unwrap();
            }
            stop(&q)
        })
        .collect()
}

/// The reference calibrated on its dry friction alone (the other keys as the config has them):
/// the profile of one stroke's stop is the closed form's within 1 % on each side, and
/// encloses the stop.
#[test]
fn one_key_profile_is_the_closed_form() {
    let (p, data) = reference();
    let key = "machine.dry_friction".to_string();
    let opts = CalibrationOptions {
        starts: 2,
        ..Default::default()
    };
    let cal = calibrate(&p, &data, std::slice::from_ref(&key), &opts).unwrap();
    let fit = cal
        .fit_record("table2", &"0".repeat(64))
        .expect("a fit record");
    let mut p = apply_fitted(&p, &cal.fitted).unwrap();
    p.calibration.as_mut().unwrap().fit = Some(fit.clone());
    let f_hat = fit.values[0];
    let x_hat = stop(&p);

    // The closed form, from the test's own strokes.
    let h = 0.5;
    let up = row_stops(&p, &data, f_hat + h);
    let down = row_stops(&p, &data, f_hat - h);
    let b: f64 = up
        .iter()
        .zip(&down)
        .map(|(u, d)| ((u - d) / (2.0 * h)).powi(2))
        .sum();
    let mut q = p.clone();
    q.machine.dry_friction_n = f_hat + h;
    let g_up = stop(&q);
    q.machine.dry_friction_n = f_hat - h;
    let g = (g_up - stop(&q)) / (2.0 * h);
    let n = data.rows[0].replicates_m.len() as f64;
    let s2 = data
        .rows
        .iter()
        .map(|r| {
            let m = r.replicates_m.iter().sum::<f64>() / n;
            r.replicates_m.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
        })
        .sum::<f64>()
        / data.rows.len() as f64;
    let half = g.abs() * (F_1_12 * s2 / (n * b)).sqrt();

    let eval = stroke_stop;
    let profile = Prediction::new(&p, &p, &fit, &[], &data, &eval)
        .unwrap()
        .interval(x_hat, 2.0 * half, 0.95)
        .unwrap();
    let [lo, hi] = profile.interval_m;
    println!(
        "x_hat {x_hat}, closed form +-{half}, profile {lo}..{hi}, g {g}, B {b}, s2 {s2}, {} \
         points, {} evaluations",
        profile.points.len(),
        profile.evaluations
    );
    assert_eq!(profile.open, [false, false]);
    assert!((profile.quantile - F_1_12).abs() < 1e-5);
    assert!((profile.s2_reproducibility_m2 - s2).abs() < 1e-12 * s2.max(1e-30) + 1e-18);
    for (side, got) in [("lower", x_hat - lo), ("upper", hi - x_hat)] {
        assert!(
            (got - half).abs() < 0.01 * half,
            "{side} half-width {got} m against the closed form's {half} m"
        );
    }
}

/// The ends are where the SSR crosses its limit: every point the search computed inside the
/// interval has an SSR within SSR_min + F s_y² / n, every point beyond an end exceeds it (the
/// reference's four keys, one stroke; the ends lie between points, so allow the bracket).
#[test]
fn the_reference_profile_separates_inside_from_outside() {
    let (p, data) = reference();
    let fit = p.calibration.as_ref().unwrap().fit.clone().unwrap();
    let x_hat = stop(&p);
    let eval = stroke_stop;
    let profile = Prediction::new(&p, &p, &fit, &[], &data, &eval)
        .unwrap()
        .interval(x_hat, 5e-3, 0.95)
        .unwrap();
    let [lo, hi] = profile.interval_m;
    let limit = profile.ssr_min_m2 + profile.allowance_m2;
    println!("{x_hat}: {lo}..{hi}, {:?}", profile.points);
    assert!(lo < x_hat && x_hat < hi);
    let inside: Vec<_> = profile
        .points
        .iter()
        .filter(|q| q.ssr_m2 <= limit)
        .collect();
    let outside: Vec<_> = profile.points.iter().filter(|q| q.ssr_m2 > limit).collect();
    assert!(!inside.is_empty() && !outside.is_empty());
    let (in_lo, in_hi) = inside
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.x_stop_m), b.max(q.x_stop_m))
        });
    assert!(lo <= in_lo + 1e-9 && in_hi <= hi + 1e-9, "{in_lo}..{in_hi}");
    for q in outside {
        assert!(
            q.x_stop_m < in_lo || q.x_stop_m > in_hi,
            "a point outside the limit between the points inside: {q:?}"
        );
    }
}

/// The rows are simulated on the machine the data were taken on, whatever the run: a run at
/// another payload (30 kg instead of the rig's 34 kg) has the same SSR at the calibrated keys,
/// and its own prediction inside its own interval.
#[test]
fn the_rows_are_the_rigs_whatever_the_run() {
    let (p, data) = reference();
    let fit = p.calibration.as_ref().unwrap().fit.clone().unwrap();
    let mut run = p.clone();
    run.machine.mass_kg = 30.0;
    let eval = stroke_stop;
    let rig = Prediction::new(&p, &p, &fit, &[], &data, &eval)
        .unwrap()
        .interval(stop(&p), 5e-3, 0.95)
        .unwrap();
    let x = stop(&run);
    let other = Prediction::new(&run, &p, &fit, &[], &data, &eval)
        .unwrap()
        .interval(x, 5e-3, 0.95)
        .unwrap();
    assert_eq!(rig.ssr_min_m2, other.ssr_min_m2);
    assert!((x - stop(&p)).abs() > 1e-3, "the payload moves the stop");
    assert!(other.interval_m[0] < x && x < other.interval_m[1]);
}
