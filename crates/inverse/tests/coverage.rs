//! Coverage of x_stop's 95 % interval: on synthetic data made by the model itself with known
//! parameters and replicate noise, calibrate, record the fit as `--write-config` does, and
//! ask whether the interval of a prediction holds the truth.
//!
//! The machine: the reference plant with 150 N s/m of viscous friction, 110 N of dry friction
//! and the switch at 120 mm (the truth). The data: four settings (42 and 84 cm3, 700 and
//! 100 kPa), three replicates each with 2 mm of normal scatter; dry friction and switching
//! point fitted (N - D = 2 degrees of freedom, so Student's t = 4.30 carries the interval).
//! The prediction: a setting between the rows (60 cm3, 400 kPa). Each replication draws its
//! own noise from its own seeded stream, so the count does not depend on the thread count.

use rayon::prelude::*;

use recovol_inverse::calibration::measurements::{Measurements, Row};
use recovol_inverse::calibration::{apply_fitted, calibrate, CalibrationOptions};
use recovol_inverse::numerics::rng::SplitMix64;
use recovol_inverse::testing::{at, truth};
use recovol_inverse::uncertainty::interval::{stroke_interval, IntervalOptions};
use recovol_inverse::uncertainty::stop::stroke_stop;
use recovol_model::params::{Calibration, Params};

const VOLUMES: [f64; 2] = [42e-6, 84e-6];
const PRECHARGES: [f64; 2] = [700e3, 100e3];
const SCATTER_M: f64 = 2e-3;
const REPLICATES: usize = 3;
const KEYS: [&str; 2] = ["machine.dry_friction", "recovery.switch_at"];

/// The truth's stop at each setting of the data.
fn stops(t: &Params) -> Vec<(f64, f64, f64)> {
    VOLUMES
        .iter()
        .flat_map(|&v| PRECHARGES.iter().map(move |&p| (v, p)))
        .map(|(v, p)| (v, p, stroke_stop(&at(t, v, p)).unwrap().x()))
        .collect()
}

/// Replication `r`'s measurements: each replicate the true stop plus normal scatter.
fn measurements(stops: &[(f64, f64, f64)], r: u64) -> Measurements {
    let mut rng = SplitMix64::stream(0xC0FF_EE00, r);
    let rows = stops
        .iter()
        .enumerate()
        .map(|(i, &(v, p, x))| Row {
            line: i + 2,
            settings: vec![
                ("recovery.volume".to_string(), v),
                ("recovery.precharge".to_string(), p),
            ],
            replicates_m: rng
                .normals(REPLICATES)
                .iter()
                .map(|z| x + SCATTER_M * z)
                .collect(),
            extra: vec![],
        })
        .collect();
    Measurements {
        settings_keys: vec!["recovery.volume".into(), "recovery.precharge".into()],
        extra_columns: vec![],
        rows,
    }
}

/// What one replication's intervals hold.
struct Held {
    /// The prediction's 95 % interval holds the true stop.
    prediction: bool,
    /// The same with the normal quantile 1.96 in place of Student's t.
    normal: bool,
    /// Each key's own interval (value +- t SE) holds its true value.
    keys: [bool; 2],
}

/// One replication.
fn replicate(t: &Params, stops: &[(f64, f64, f64)], truth_x: f64, r: u64) -> Held {
    let data = measurements(stops, r);
    let keys: Vec<String> = KEYS.iter().map(|k| k.to_string()).collect();
    let opts = CalibrationOptions {
        starts: 1,
        ..Default::default()
    };
    // Warm start: from the truth (the solver goes to the least-squares minimum from there).
    let c = calibrate(t, &data, &keys, &opts).unwrap();
    let mut fitted = apply_fitted(t, &c.fitted).unwrap();
    fitted.calibration = Some(Calibration {
        bounds: vec![],
        fit: c.fit_record("synthetic.csv", &"0".repeat(64)),
    });
    let predict = at(&fitted, 60e-6, 400e3);
    let x = stroke_stop(&predict).unwrap().x();
    let linear = IntervalOptions::default().with_samples(0).unwrap();
    let i = stroke_interval(&predict, x, &linear).unwrap().unwrap();
    let keys_hold = [0, 1].map(|k| {
        let v = c.fitted.0[k].1;
        let se = c.std_error.0[k].1.unwrap();
        let truth = t.get_si(KEYS[k]).unwrap();
        (v - truth).abs() <= i.t * se
    });
    Held {
        prediction: (i.interval_m[0]..=i.interval_m[1]).contains(&truth_x),
        normal: (x - truth_x).abs() <= 1.959964 * i.sigma_m,
        keys: keys_hold,
    }
}

/// 200 replications: the 95 % interval of the prediction holds the truth in 90-99 % of them
/// (the binomial standard deviation of the fraction at 95 % is 1.5 %, so the band is about
/// three of them either side); so does each key's own interval. The normal quantile in place
/// of Student's t (s² has only 2 degrees of freedom) would hold it in fewer than 90 %.
#[test]
fn the_95_percent_interval_holds_the_truth_in_90_to_99_percent() {
    let started = std::time::Instant::now();
    let t = truth();
    let stops = stops(&t);
    let truth_x = stroke_stop(&at(&t, 60e-6, 400e3)).unwrap().x();
    let n = 200;
    let results: Vec<Held> = (0..n as u64)
        .into_par_iter()
        .map(|r| replicate(&t, &stops, truth_x, r))
        .collect();
    let fraction =
        |f: &dyn Fn(&Held) -> bool| results.iter().filter(|r| f(r)).count() as f64 / n as f64;
    let prediction = fraction(&|r| r.prediction);
    let normal = fraction(&|r| r.normal);
    let keys = [fraction(&|r| r.keys[0]), fraction(&|r| r.keys[1])];
    println!(
        "coverage over {n} replications: prediction {prediction:.3} (with 1.96 for t: \
         {normal:.3}), {} {:.3}, {} {:.3} ({:.1} s)",
        KEYS[0],
        keys[0],
        KEYS[1],
        keys[1],
        started.elapsed().as_secs_f64()
    );
    assert!((0.90..=0.99).contains(&prediction), "{prediction}");
    assert!(normal < 0.90, "the normal quantile covers {normal}");
    for (k, f) in KEYS.iter().zip(keys) {
        assert!((0.90..=0.99).contains(&f), "{k}: {f}");
    }
}
