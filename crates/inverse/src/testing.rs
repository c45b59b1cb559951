//! Fixtures shared by the crate's tests, unit and integration (not part of the API): the truth
//! machine that makes synthetic data, and synthetic data at Table 2's settings simulated on it.
// Fixtures of tests: a machine that does not stop is a broken test, so they unwrap.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use recovol_model::params::Params;
use recovol_model::testing::reference_params;
use recovol_model::{simulate, SimOptions};

use crate::calibration::measurements::{Measurements, Row};
use crate::numerics::rng::SplitMix64;

/// Table 2's volumes, m³.
pub const TABLE2_VOLUMES: [f64; 2] = [42e-6, 84e-6];
/// Table 2's precharges, Pa.
pub const TABLE2_PRECHARGES: [f64; 3] = [700e3, 400e3, 100e3];

/// The reference machine with 150 N s/m of viscous friction: the base of every fit.
pub fn fit_base() -> Params {
    let mut p = reference_params();
    p.machine.viscous_friction_n_s_m = 150.0;
    p
}

/// The machine that makes the synthetic data: the base with 110 N of dry friction (base: 60 N)
/// and the switch at 120 mm (base: 35 mm).
pub fn truth() -> Params {
    let mut p = fit_base();
    p.machine.dry_friction_n = 110.0;
    p.recovery.switch_at_m = 0.12;
    p
}

/// `p` at one setting of the data.
pub fn at(p: &Params, volume: f64, precharge: f64) -> Params {
    let mut q = p.clone();
    q.set_si("recovery.volume", volume).unwrap();
    q.set_si("recovery.precharge", precharge).unwrap();
    q
}

/// One row per (volume, precharge), volumes outermost: `truth`'s stop there, and the
/// replicates `replicates(row index, stop)` makes of it.
pub fn synthetic(
    truth: &Params,
    volumes: &[f64],
    precharges: &[f64],
    mut replicates: impl FnMut(usize, f64) -> Vec<f64>,
) -> Measurements {
    let mut rows = Vec::new();
    for &v in volumes {
        for &p in precharges {
            let q = at(truth, v, p);
            let r = simulate(&q, &SimOptions::default()).unwrap().result;
            let x = r.x_stop_m.expect("the truth stops");
            rows.push(Row {
                line: rows.len() + 2,
                settings: vec![
                    ("recovery.volume".to_string(), v),
                    ("recovery.precharge".to_string(), p),
                ],
                replicates_m: replicates(rows.len(), x),
                extra: vec![],
            });
        }
    }
    Measurements {
        settings_keys: vec!["recovery.volume".into(), "recovery.precharge".into()],
        extra_columns: vec![],
        rows,
    }
}

/// A standard normal from two centred uniforms (Box-Muller, its cosine half).
pub fn normal(rng: &mut SplitMix64) -> f64 {
    let (u, v) = (rng.unit_centred(), rng.unit_centred());
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}
