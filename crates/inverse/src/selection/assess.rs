//! Model selection (`recovol calibrate --cross-validate`, and each candidate of `--compare`):
//! how well a calibrated model predicts rows it was not fitted to, and what the replicates'
//! likelihood says of it beside the in-sample RMS and the paper's adequacy test.
//!
//! # Leave-one-out cross-validation
//!
//! For each row j of the N rows the keys are fitted to the other N - 1 rows by the calibration
//! of [`crate::calibration`] (the same bounds rule, starts, solver and options), starting from the
//! full fit's values: fold j is `recovol calibrate` of the calibrated config on the file without
//! row j. Row j is then predicted by one stroke at that fit, and its error is
//! e_j = x_pred,j - x̄_j; the leave-one-out RMS is sqrt(Σ_j e_j² / N). A fit that has seen the
//! row cannot miss it by much; a fold that has not shows what a design far from the fitted
//! settings may expect. With D = N - 1 keys each fold fits its N - 1 rows exactly, which
//! [`crate::calibration::calibrate`] refuses (no degrees of freedom for its statistics); the fold
//! then uses the same fit without them ([`crate::calibration::fit_point`], bit for bit the same
//! values where both apply). A fold whose fit fails, or whose row does not stop at its fit, is
//! reported as such and leaves the leave-one-out RMS undefined. The folds run in parallel
//! (rayon); their results come in the file's row order whatever the thread count.
//!
//! # Information criteria: the replicates' likelihood
//!
//! The likelihood is that of the N n replicates y_ji, independent and Gaussian about the
//! model's stop x_j of their row with one variance for every row: the pooled replicate variance
//! s_y² of the adequacy test (its reproducibility variance, N (n - 1) degrees of freedom),
//! taken as known:
//!
//! ```text
//! -2 ln L = Σ_ji (y_ji - x_j)² / s_y² + N n ln(2π s_y²)
//!         = N (n - 1) + n SSR / s_y² + N n ln(2π s_y²),     SSR = Σ_j (x̄_j - x_j)²
//! AIC  = -2 ln L + 2 D
//! AICc = AIC + 2 D (D + 1) / (N n - D - 1)
//! BIC  = -2 ln L + D ln(N n)
//! ```
//!
//! s_y² comes from the replicates alone, so every model fitted to one file is measured against
//! the same scatter, and two models differ by n ΔSSR / s_y² (the lack of fit in replicate
//! variances, as in Fisher's test) plus their penalties. The means' likelihood with an
//! estimated variance would not do: with D = 4 keys on six rows it leaves N - D - 1 = 1 degree
//! of freedom, and its AICc is undefined. With the variance known, AIC is Mallows' C_p up to a
//! constant (C. L. Mallows, "Some comments on C_p", Technometrics 15 (1973) 661-675); AICc is
//! the small-sample correction of C. M. Hurvich and C.-L. Tsai ("Regression and time series
//! model selection in small samples", Biometrika 76 (1989) 297-307), here with the N n
//! replicates as the sample; BIC is G. Schwarz's ("Estimating the dimension of a model", Ann.
//! Statist. 6 (1978) 461-464); K. P. Burnham and D. R. Anderson, "Model Selection and Multimodel
//! Inference" (2nd ed., Springer 2002), ch. 2, treat all three. The correction was derived for
//! an estimated variance; with s_y² fixed it is slightly stricter than needed, equally for
//! every model with D keys.

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;

use recovol_model::Params;

use crate::calibration::measurements::Measurements;
use crate::calibration::{
    apply_fitted, calibrate, fit_point, plant_of, predict_row, Calibration, CalibrationOptions,
    KeyMap,
};
use crate::error::InverseError;

/// What the likelihood is, as the JSON names it.
pub const LIKELIHOOD: &str =
    "replicates, Gaussian, with the pooled replicate variance s_y^2 taken as known";

/// AIC, AICc and BIC of a calibration (module doc), on the replicates' likelihood.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Information {
    /// Which likelihood ([`LIKELIHOOD`]).
    pub likelihood: &'static str,
    /// The sample: N n replicates.
    pub observations: usize,
    /// D, the fitted keys.
    pub parameters: usize,
    /// The pooled replicate variance s_y², m².
    pub s2_reproducibility: f64,
    /// -2 ln L at the fit (densities in 1/m).
    pub minus_two_log_likelihood: f64,
    /// Akaike's criterion, -2 ln L + 2 D.
    pub aic: f64,
    /// None when N n <= D + 1.
    pub aicc: Option<f64>,
    /// Schwarz's criterion, -2 ln L + D ln(N n).
    pub bic: f64,
}

/// One fold of the leave-one-out cross-validation.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Fold {
    /// The row left out, counted from 1 in the file's row order.
    pub row: usize,
    /// Its line in the file.
    pub line: usize,
    /// The row's settings, key -> SI value.
    pub settings: KeyMap<f64>,
    /// The row's measured mean stop, m.
    pub x_mean_m: f64,
    /// The row's stop at the fit to the other rows (None when the fold failed).
    pub x_predicted_m: Option<f64>,
    /// `x_predicted - x_mean`, m.
    pub error_m: Option<f64>,
    /// The fit to the other rows, key -> value (empty when it failed).
    pub fitted: KeyMap<f64>,
    /// RMS of that fit on the rows it was fitted to, m.
    pub fit_rms_m: Option<f64>,
    /// Whether that fit converged (its best start did not stop at the iteration limit).
    pub converged: Option<bool>,
    /// Stroke simulations of this fold (the fit and the prediction).
    pub simulations: usize,
    /// Why the fold gives no prediction.
    pub failure: Option<String>,
}

/// Leave-one-out cross-validation of a calibration (module doc).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct CrossValidation {
    /// sqrt(mean of the squared fold errors), m; None when a fold failed.
    pub rms_m: Option<f64>,
    /// One fold per row, in the file's row order.
    pub rows: Vec<Fold>,
    /// Stroke simulations of all folds.
    pub simulations: usize,
}

/// A calibration with its information criteria and its cross-validation (`recovol calibrate
/// --cross-validate --json`: the calibration's fields, then these two).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Assessment {
    #[serde(flatten)]
    pub calibration: Calibration,
    /// The information criteria of the fit.
    pub information: Information,
    /// The leave-one-out cross-validation.
    pub cross_validation: CrossValidation,
}

/// The information criteria of `c` (module doc).
pub fn information(c: &Calibration) -> Information {
    let a = &c.adequacy;
    let (rows, n) = (a.rows, a.replicates);
    let observations = rows * n;
    let d = c.fitted.0.len();
    let s2 = a.s2_reproducibility;
    let ssr: f64 = c.residuals_m.iter().map(|r| r * r).sum();
    let obs = observations as f64;
    let m2ll = (rows * (n - 1)) as f64
        + n as f64 * ssr / s2
        + obs * (2.0 * std::f64::consts::PI * s2).ln();
    let aic = m2ll + 2.0 * d as f64;
    let aicc = (observations > d + 1)
        .then(|| aic + 2.0 * (d * (d + 1)) as f64 / (observations - d - 1) as f64);
    Information {
        likelihood: LIKELIHOOD,
        observations,
        parameters: d,
        s2_reproducibility: s2,
        minus_two_log_likelihood: m2ll,
        aic,
        aicc,
        bic: m2ll + d as f64 * obs.ln(),
    }
}

/// Calibrate `keys` of `base` on `data`, with the information criteria and the leave-one-out
/// cross-validation of the fit.
pub fn assess(
    base: &Params,
    data: &Measurements,
    keys: &[String],
    opts: &CalibrationOptions,
) -> Result<Assessment, InverseError> {
    let calibration = calibrate(base, data, keys, opts)?;
    let information = information(&calibration);
    let cross_validation = cross_validate(base, &calibration, data, opts)?;
    Ok(Assessment {
        calibration,
        information,
        cross_validation,
    })
}

/// Leave-one-out cross-validation of `full`, the calibration of `base` on `data` (module doc).
pub fn cross_validate(
    base: &Params,
    full: &Calibration,
    data: &Measurements,
    opts: &CalibrationOptions,
) -> Result<CrossValidation, InverseError> {
    let start = apply_fitted(&plant_of(base), &full.fitted)?;
    let keys: Vec<String> = full.fitted.0.iter().map(|(k, _)| k.clone()).collect();
    let rows: Vec<Fold> = (0..data.rows.len())
        .into_par_iter()
        .map(|j| fold(&start, data, &keys, opts, j))
        .collect::<Result<_, _>>()?;
    let errors: Option<Vec<f64>> = rows.iter().map(|f| f.error_m).collect();
    let rms_m = errors.map(|e| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt());
    Ok(CrossValidation {
        rms_m,
        simulations: rows.iter().map(|f| f.simulations).sum(),
        rows,
    })
}

/// `data` without row `j`.
pub fn without_row(data: &Measurements, j: usize) -> Measurements {
    let mut reduced = data.clone();
    reduced.rows.remove(j);
    reduced
}

/// Fold `j`: fit the other rows from `start`, predict row `j`. A failed fit or a row that does
/// not stop is the fold's `failure`; only an interruption is an error.
fn fold(
    start: &Params,
    data: &Measurements,
    keys: &[String],
    opts: &CalibrationOptions,
    j: usize,
) -> Result<Fold, InverseError> {
    let row = &data.rows[j];
    let mut out = Fold {
        row: j + 1,
        line: row.line,
        settings: KeyMap(row.settings.clone()),
        x_mean_m: row.mean_m(),
        x_predicted_m: None,
        error_m: None,
        fitted: KeyMap(Vec::new()),
        fit_rms_m: None,
        converged: None,
        simulations: 0,
        failure: None,
    };
    let fit = match fit_point(start, &without_row(data, j), keys, opts) {
        Ok(fit) => fit,
        Err(e) => {
            interrupted()?;
            out.failure = Some(format!("the fit to the other rows failed: {e}"));
            return Ok(out);
        }
    };
    let fitted = apply_fitted(start, &fit.fitted)?;
    let prediction = predict_row(&fitted, row, &opts.sim)?;
    interrupted()?;
    out.simulations = fit.simulations + 1;
    out.fit_rms_m = Some(fit.rms_m);
    out.converged = Some(fit.converged);
    out.fitted = fit.fitted;
    match prediction {
        Ok(x) => {
            out.x_predicted_m = Some(x);
            out.error_m = Some(x - out.x_mean_m);
        }
        Err(what) => {
            out.failure = Some(format!("at the fit to the other rows {what}"));
        }
    }
    Ok(out)
}

/// An interruption (Ctrl-C) as an error, so that no fold reports it as its failure.
fn interrupted() -> Result<(), InverseError> {
    if recovol_model::cancel::requested() {
        return Err(recovol_model::ModelError::Cancelled.into());
    }
    Ok(())
}
