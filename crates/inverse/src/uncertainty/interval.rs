//! How sure a prediction is: x_stop's 95 % interval from the config's calibration
//! (`[calibration.fit]`), for `simulate`, `cycle` and `optimize`.
//!
//! # What is uncertain
//!
//! A calibrated config records the fitted keys θ̂, their linearised covariance C = s² (JᵀJ)⁺ and
//! the degrees of freedom ν = N - D of s² ([`Fit`]). A run evaluates x_stop at the config's
//! values. A fitted key whose value in the run is its calibrated one (within a thousandth of
//! its standard error: the config writes values to 7 digits) is uncertain. A fitted key the run
//! sets otherwise (`--set`, or a design variable of `optimize` such as `recovery.switch_at`,
//! which the Table 2 fit calibrated as the rig's switching point) is a setting of the run, not
//! the calibrated unknown: it is *held*, and the uncertain keys keep their marginal covariance
//! (C's rows and columns of those keys). That is what a design far from the calibration's
//! settings inherits: the keys the data only fixed in combination with the held one.
//!
//! # The linearised interval
//!
//! `g_i = ∂x_stop/∂θ_i` by central differences, the step `1e-5 max(|θ_i|, SE_i)` (one-sided
//! where the config refuses a step or the table does not stop there), the 2 D evaluations in
//! parallel. The step is the calibration's own (its Jacobian's relative step): where the fit
//! leaves a valley (keys correlated near ±1), `gᵀ C g` is a difference of large terms, and
//! only a derivative taken as the covariance's was keeps their cancellation (a secant over a
//! fraction of a standard error does not). `σ = sqrt(gᵀ C g)` and the interval `x̂ ± t σ` with
//! `t` Student's
//! quantile at `(1 + level) / 2` for ν degrees of freedom: C carries the estimated s², so with
//! few residual degrees of freedom the interval is wider than the normal one (ν = 2, as on the
//! reference machine: t = 4.30, not 1.96). This is the interval `x_stop_interval_m` reports,
//! unless the profile likelihood replaces it (below).
//!
//! # The Monte Carlo check
//!
//! Draws `θ = θ̂ + L z / sqrt(w)` with `z ~ N(0, I)`, `w ~ χ²_ν / ν` and `L Lᵀ = C` (from C's
//! eigen-decomposition, so a singular C is fine): the multivariate t distribution the linear
//! interval assumes, so for an x_stop linear in θ both intervals are the same and any
//! difference is the model's nonlinearity over the spread of the keys. A draw the config
//! refuses (a negative friction, a switch beyond the stroke) or outside the config's
//! `[calibration]` bounds is redrawn: the distribution is truncated to what is physically
//! possible. Each draw is judged as the run is (a stroke, or a steady cycle warm-started from
//! the run's), in parallel; a draw that reaches the end of the stroke counts as stopping at its
//! end, one that never moves as stopping at the start. The Monte Carlo interval is the
//! `(1 - level) / 2` and `(1 + level) / 2` quantiles of the draws.
//!
//! Deterministic: draw i comes from its own stream (SplitMix64 seeded with the seed and i;
//! Box-Muller normals), and results are kept in draw order, so a seed gives the same interval,
//! byte for byte, whatever the thread count.
//!
//! # When the linearisation is poor
//!
//! The two agree when each Monte Carlo end lies within [`AGREEMENT`] (10 %) of the linear
//! half-width plus two Monte Carlo standard errors of that quantile (from the order
//! statistics: `(Q(p + δ) - Q(p - δ)) / 2`, `δ = sqrt(p (1 - p) / n)`) of the linear end, and
//! at least [`MIN_ACCEPTED`] (90 %) of the draws were physically possible. Otherwise the
//! result says the linearisation is poor (`linearisation_poor`, with the reasons): the linear
//! interval then misstates the spread, and the Monte Carlo one propagates the same distribution
//! of the keys through the model without linearising it, but still from the linearised
//! covariance. A 95 % region of the keys that reaches far beyond the physical box means the fit
//! does not determine them (a valley of the least squares), and the interval of a prediction
//! then rests on the linearisation of that valley.
//!
//! # The profile likelihood
//!
//! Where the linearisation is poor and the calibration's data are given
//! ([`IntervalOptions::with_data`], `--data`: the file `[calibration.fit]` records, checked by
//! its SHA-256), the interval is x_stop's profile likelihood on them ([`crate::uncertainty::prediction`]):
//! the keys refitted to the data at each x_stop tried, no linearisation and no covariance.
//! `interval_m` is then the profile's, `method` is `profile`, and `linearised_m` keeps
//! x̂ ± t σ.
//!
//! # What it is not
//!
//! It is the uncertainty of the stop the calibrated model predicts (a confidence interval of
//! the model's x_stop), not of one stroke of the machine: the stroke-to-stroke scatter of the
//! replicates comes on top of it.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use nalgebra::{DMatrix, SymmetricEigen};
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::Serialize;
use sha2::{Digest, Sha256};
use statrs::distribution::ContinuousCDF;

use recovol_model::config;
use recovol_model::cycle::{Carried, Steady};
use recovol_model::params::{Fit, Params};
use recovol_model::units::{readable, Dim};
use recovol_model::{Outcome, SimResult};

use crate::calibration::keys::{apply_values, KeyMap};
use crate::calibration::measurements::{parse_measurements, Measurements};
use crate::error::InverseError;
use crate::numerics::rng::SplitMix64;
use crate::numerics::stats::{probability_within, quantile, student};
use crate::uncertainty::prediction::{Prediction, PredictionProfile};
use crate::uncertainty::stop::{cycle_draw, cycle_stop, stroke_stop, Stop};

/// The confidence level of the intervals.
pub const LEVEL: f64 = 0.95;
/// A fitted key whose value in the run is within this many of its standard errors of the
/// calibrated value is uncertain; farther, it is a setting of the run and held.
pub const HOLD_TOLERANCE: f64 = 1e-3;
/// The Monte Carlo and linear ends agree within this fraction of the linear half-width (plus
/// two Monte Carlo standard errors of the quantile).
pub const AGREEMENT: f64 = 0.10;
/// The least fraction of draws the config must accept for the two to agree.
pub const MIN_ACCEPTED: f64 = 0.9;
/// Draws usable below which the Monte Carlo interval is not given.
const MIN_SAMPLES: usize = 20;

fn bad(msg: String) -> InverseError {
    InverseError::BadInput(msg)
}

/// How the interval is computed.
#[derive(Clone, Debug, PartialEq)]
pub struct IntervalOptions {
    level: f64,
    samples: usize,
    seed: u64,
    tries: usize,
    step: f64,
    data: Option<Arc<CalibrationData>>,
}

/// The data a config was calibrated on, for the profile likelihood ([`crate::uncertainty::prediction`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationData {
    /// The SHA-256 of the file's bytes, as `[calibration.fit]` records it.
    pub sha256: String,
    pub measurements: Measurements,
    /// The machine the data were taken on: the config as loaded, before a run applies its
    /// design or payload (a design's mass is not the rig's).
    pub machine: Params,
}

impl CalibrationData {
    /// The bytes of a data file (`--data`, or a service request's `data`) for the profile of
    /// `params`' fit: refused unless the config has a `[calibration.fit]` that records their
    /// SHA-256; parsed as `calibrate` reads them. The message says what would be accepted.
    pub fn of_fit(params: &Params, bytes: &[u8]) -> Result<Self, InverseError> {
        let Some(fit) = params.calibration.as_ref().and_then(|c| c.fit.as_ref()) else {
            return Err(bad(
                "the config has no [calibration.fit] whose data these could be; allowed: data \
                 with a config `recovol calibrate --write-config` wrote"
                    .into(),
            ));
        };
        let sha256: String = Sha256::digest(bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        if sha256 != fit.data_sha256 {
            return Err(bad(format!(
                "not the data the config was calibrated on ([calibration.fit] records {} with \
                 SHA-256 {}; these are {sha256}); allowed: that file",
                fit.data, fit.data_sha256
            )));
        }
        let text = std::str::from_utf8(bytes).map_err(|e| bad(format!("not UTF-8 text: {e}")))?;
        let measurements =
            parse_measurements(text, params.ambient.pressure_pa).map_err(|e| bad(e.to_string()))?;
        Ok(CalibrationData {
            sha256,
            measurements,
            machine: params.clone(),
        })
    }
}

impl Default for IntervalOptions {
    fn default() -> Self {
        IntervalOptions {
            level: LEVEL,
            samples: 1000,
            seed: 0x2545_F491_4F6C_DD1D,
            tries: 1000,
            step: 1e-5,
            data: None,
        }
    }
}

impl IntervalOptions {
    /// The confidence level, in (0, 1) (default 0.95).
    pub fn with_level(mut self, level: f64) -> Result<Self, InverseError> {
        if !(level > 0.0 && level < 1.0) {
            return Err(bad(format!(
                "the confidence level must lie strictly between 0 and 1, not {level}"
            )));
        }
        self.level = level;
        Ok(self)
    }

    /// Monte Carlo draws (default 1000; 0: the linearised interval only, unchecked).
    pub fn with_samples(mut self, n: usize) -> Result<Self, InverseError> {
        if n != 0 && !(MIN_SAMPLES..=1_000_000).contains(&n) {
            return Err(bad(format!(
                "the Monte Carlo check needs {MIN_SAMPLES} to 1000000 draws (or 0 for none), \
                 not {n}"
            )));
        }
        self.samples = n;
        Ok(self)
    }

    /// The calibration's data: where the linearisation is poor, the interval is then the
    /// profile likelihood's (module doc). A run whose `[calibration.fit]` records another
    /// SHA-256 is refused.
    pub fn with_data(mut self, data: Option<CalibrationData>) -> Self {
        self.data = data.map(Arc::new);
        self
    }

    /// The seed of the draws.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    pub fn level(&self) -> f64 {
        self.level
    }

    /// The finite-difference step, relative to max(|value|, standard error) of each key.
    pub fn step(&self) -> f64 {
        self.step
    }
}

/// The uncertain part of a calibrated run: the fitted keys not held, at their values, with
/// their marginal covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertain {
    pub keys: Vec<String>,
    /// The run's (= the calibrated) values, SI.
    pub values: Vec<f64>,
    /// The marginal covariance of `keys`, SI.
    pub covariance: Vec<Vec<f64>>,
    /// Fitted keys held at the run's own setting.
    pub held: Vec<String>,
    /// The fit's residual degrees of freedom.
    pub dof: usize,
}

impl Uncertain {
    /// The uncertain keys of `params` (None for a config without `[calibration.fit]`).
    /// `settings` are keys the run sets whatever their value (a design's variables).
    pub fn of(params: &Params, settings: &[&str]) -> Option<Uncertain> {
        let fit = params.calibration.as_ref()?.fit.as_ref()?;
        let mut index = Vec::new();
        let mut held = Vec::new();
        for (i, key) in fit.keys.iter().enumerate() {
            let value = params.get_si(key).ok()?;
            let off = (value - fit.values[i]).abs() > HOLD_TOLERANCE * fit.std_error(i);
            if off || settings.contains(&key.as_str()) {
                held.push(key.clone());
            } else {
                index.push(i);
            }
        }
        Some(Uncertain {
            keys: index.iter().map(|&i| fit.keys[i].clone()).collect(),
            values: index
                .iter()
                .map(|&i| params.get_si(&fit.keys[i]))
                .collect::<Result<_, _>>()
                .ok()?,
            covariance: index
                .iter()
                .map(|&i| index.iter().map(|&j| fit.covariance[i][j]).collect())
                .collect(),
            held,
            dof: fit.dof,
        })
    }

    fn std_error(&self, i: usize) -> f64 {
        self.covariance[i][i].max(0.0).sqrt()
    }

    /// `sqrt(gᵀ C g)` for sensitivities `g`.
    fn sigma(&self, g: &[f64]) -> f64 {
        let mut v = 0.0;
        for (a, ga) in g.iter().enumerate() {
            for (b, gb) in g.iter().enumerate() {
                v += ga * self.covariance[a][b] * gb;
            }
        }
        v.max(0.0).sqrt()
    }

    /// Student's t quantile at `(1 + level) / 2` for the fit's degrees of freedom.
    pub fn quantile(&self, level: f64) -> Result<f64, InverseError> {
        Ok(student(self.dof)?.inverse_cdf(0.5 * (1.0 + level)))
    }
}

/// The linearised part: x_stop's sensitivities and standard deviation.
#[derive(Clone, Debug, PartialEq)]
pub struct Linear {
    /// ∂x_stop/∂key, m per SI unit of the key, in the order of the uncertain keys.
    pub sensitivities: Vec<f64>,
    pub sigma_m: f64,
    /// Evaluations spent.
    pub evaluations: usize,
}

/// x_stop's sensitivities to the uncertain keys at `base` (central differences, one-sided
/// where a step is refused or does not stop; 2 D evaluations in parallel) and its σ.
pub fn linearise<F>(
    base: &Params,
    x0: f64,
    unc: &Uncertain,
    step: f64,
    eval: &F,
) -> Result<Linear, InverseError>
where
    F: Fn(&Params) -> Result<Stop, InverseError> + Sync,
{
    let steps: Vec<(usize, f64)> = (0..unc.keys.len())
        .flat_map(|i| {
            let h = step * unc.values[i].abs().max(unc.std_error(i));
            [(i, h), (i, -h)]
        })
        .filter(|(_, h)| *h != 0.0)
        .collect();
    let evaluations = AtomicUsize::new(0);
    let x: Vec<Option<f64>> = steps
        .par_iter()
        .map(|&(i, h)| {
            let values = [(unc.keys[i].clone(), unc.values[i] + h)];
            let Ok(p) = apply_values(base, &values) else {
                return Ok(None);
            };
            evaluations.fetch_add(1, Ordering::Relaxed);
            Ok(eval(&p)?.stopped())
        })
        .collect::<Result<_, InverseError>>()?;
    let mut g = vec![0.0; unc.keys.len()];
    for (k, pair) in steps.chunks(2).zip(x.chunks(2)) {
        let (i, h) = k[0];
        g[i] = match pair {
            [Some(up), Some(down)] => (up - down) / (2.0 * h),
            [Some(up), None] => (up - x0) / h,
            [None, Some(down)] => (x0 - down) / h,
            _ => {
                return Err(bad(format!(
                    "x_stop cannot be differentiated with respect to {} at {}: the config \
                     refuses, or the table does not stop at, both {} and {}",
                    unc.keys[i],
                    short(unc.values[i], &unc.keys[i]),
                    short(unc.values[i] + h, &unc.keys[i]),
                    short(unc.values[i] - h, &unc.keys[i]),
                )))
            }
        };
    }
    Ok(Linear {
        sigma_m: unc.sigma(&g),
        sensitivities: g,
        evaluations: evaluations.into_inner(),
    })
}

fn short(v: f64, key: &str) -> String {
    readable(v, config::key_dim(key).unwrap_or(Dim::Dimensionless))
}

// ------------------------------------------------------------------------------------------
// Monte Carlo
// ------------------------------------------------------------------------------------------

/// A factor L with L Lᵀ = C (C's eigen-decomposition, negative rounding clipped to 0).
fn factor(c: &[Vec<f64>]) -> DMatrix<f64> {
    let n = c.len();
    let m = DMatrix::from_fn(n, n, |i, j| 0.5 * (c[i][j] + c[j][i]));
    let e = SymmetricEigen::new(m);
    let mut l = e.eigenvectors;
    for (k, lambda) in e.eigenvalues.iter().enumerate() {
        let s = lambda.max(0.0).sqrt();
        l.column_mut(k).scale_mut(s);
    }
    l
}

// ------------------------------------------------------------------------------------------
// Monte Carlo
// ------------------------------------------------------------------------------------------

/// The Monte Carlo check's result.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct MonteCarlo {
    /// Draws asked for (each redrawn until the config accepts it).
    pub samples: usize,
    /// The seed of the draws (the same seed, the same draws on any number of threads).
    pub seed: u64,
    /// Draws made, refused ones included.
    pub draws: usize,
    /// Draws the config refused or that lay outside its `[calibration]` bounds.
    pub refused: usize,
    /// Samples judged whose table reached the stroke's end or never moved (counted at the end
    /// or the start).
    pub not_stopped: usize,
    /// Samples whose simulation failed (not counted).
    pub failed: usize,
    /// The quantiles at `(1 - level) / 2` and `(1 + level) / 2`, m (null with fewer than 20
    /// samples counted).
    pub interval_m: Option<[f64; 2]>,
    /// The samples' median x_stop, m (null with fewer than 20 samples counted).
    pub median_m: Option<f64>,
    /// The Monte Carlo standard error of each end, m.
    pub interval_se_m: Option<[f64; 2]>,
    /// The counted x_stop of every sample, sorted (for probabilities).
    #[serde(skip)]
    pub sorted_m: Vec<f64>,
}

impl MonteCarlo {
    /// The fraction of draws the config accepted.
    pub fn accepted(&self) -> f64 {
        if self.draws == 0 {
            return 1.0;
        }
        (self.draws - self.refused) as f64 / self.draws as f64
    }

    /// The fraction of the samples counted within [lo, hi].
    pub fn fraction_within(&self, lo: f64, hi: f64) -> Option<f64> {
        if self.sorted_m.is_empty() {
            return None;
        }
        let n = self
            .sorted_m
            .iter()
            .filter(|x| (lo..=hi).contains(*x))
            .count();
        Some(n as f64 / self.sorted_m.len() as f64)
    }
}

/// One draw: the keys' values, or None when every try was refused; and the tries made.
fn draw(
    unc: &Uncertain,
    l: &DMatrix<f64>,
    bounds: &[(f64, f64)],
    base: &Params,
    rng: &mut SplitMix64,
    tries: usize,
) -> (Option<Params>, usize) {
    let n = unc.keys.len();
    for t in 1..=tries {
        let z = rng.normals(n);
        let w = rng.normals(unc.dof).iter().map(|v| v * v).sum::<f64>() / unc.dof as f64;
        let scale = 1.0 / w.sqrt();
        let theta: Vec<f64> = (0..n)
            .map(|i| unc.values[i] + scale * (0..n).map(|k| l[(i, k)] * z[k]).sum::<f64>())
            .collect();
        // The keys' own ranges first (a negative friction): cheaper than validating a config.
        let outside = theta
            .iter()
            .zip(bounds)
            .zip(&unc.keys)
            .any(|((v, (lo, hi)), k)| !(lo..=hi).contains(&v) || !config::in_own_range(k, *v));
        if outside {
            continue;
        }
        let values: Vec<(String, f64)> = unc.keys.iter().cloned().zip(theta).collect();
        if let Ok(p) = apply_values(base, &values) {
            return (Some(p), t);
        }
    }
    (None, tries)
}

/// The Monte Carlo check: `opts.samples` draws of the keys, each judged by `eval`.
pub fn monte_carlo<F>(
    base: &Params,
    unc: &Uncertain,
    opts: &IntervalOptions,
    eval: &F,
) -> MonteCarlo
where
    F: Fn(&Params) -> Result<Stop, InverseError> + Sync,
{
    let l = factor(&unc.covariance);
    let bounds: Vec<(f64, f64)> = unc
        .keys
        .iter()
        .map(|k| {
            let b = base.calibration.as_ref().and_then(|c| {
                c.bounds
                    .iter()
                    .find(|(x, _)| x == k)
                    .map(|(_, b)| (b.lo, b.hi))
            });
            b.unwrap_or((f64::NEG_INFINITY, f64::INFINITY))
        })
        .collect();
    let mut plant = base.clone();
    plant.calibration = None;
    let slots: Vec<(Option<Result<Stop, InverseError>>, usize)> = (0..opts.samples)
        .into_par_iter()
        .map(|i| {
            let mut rng = SplitMix64::stream(opts.seed, i as u64);
            let (p, tries) = draw(unc, &l, &bounds, &plant, &mut rng, opts.tries);
            (p.map(|p| eval(&p)), tries)
        })
        .collect();
    summarise(opts, slots)
}

/// Counts, quantiles and their standard errors of the judged draws.
fn summarise(
    opts: &IntervalOptions,
    slots: Vec<(Option<Result<Stop, InverseError>>, usize)>,
) -> MonteCarlo {
    let draws: usize = slots.iter().map(|(_, t)| t).sum();
    let judged = slots.iter().filter(|(r, _)| r.is_some()).count();
    let mut xs = Vec::with_capacity(judged);
    let (mut not_stopped, mut failed) = (0, 0);
    for (r, _) in slots {
        match r {
            Some(Ok(s)) => {
                if s.stopped().is_none() {
                    not_stopped += 1;
                }
                xs.push(s.x());
            }
            Some(Err(_)) => failed += 1,
            None => {}
        }
    }
    xs.sort_by(f64::total_cmp);
    let p = 0.5 * (1.0 - opts.level);
    let enough = xs.len() >= MIN_SAMPLES;
    let se = |q: f64| {
        let d = (q * (1.0 - q) / xs.len() as f64).sqrt();
        0.5 * (quantile(&xs, q + d) - quantile(&xs, q - d))
    };
    MonteCarlo {
        samples: opts.samples,
        seed: opts.seed,
        draws,
        refused: draws - judged,
        not_stopped,
        failed,
        interval_m: enough.then(|| [quantile(&xs, p), quantile(&xs, 1.0 - p)]),
        median_m: enough.then(|| quantile(&xs, 0.5)),
        interval_se_m: enough.then(|| [se(p), se(1.0 - p)]),
        sorted_m: xs,
    }
}

// ------------------------------------------------------------------------------------------
// The interval
// ------------------------------------------------------------------------------------------

/// How the Monte Carlo check compares with the linearised interval.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Agreement {
    /// Monte Carlo end minus linear end, low and high, m.
    pub end_difference_m: [f64; 2],
    /// What each may differ by: [`AGREEMENT`] of the linear half-width plus two Monte Carlo
    /// standard errors of the end, m.
    pub tolerance_m: [f64; 2],
    /// The fraction of draws the config accepted.
    pub accepted: f64,
    /// Both ends within their tolerance and enough draws accepted.
    pub agrees: bool,
}

/// x_stop's interval from the calibration (`recovol simulate`, `cycle`, `optimize --json`).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct StopInterval {
    /// The interval's confidence level (0.95).
    pub level: f64,
    /// How `interval_m` was computed: `linearised`, or `profile` where the linearisation is
    /// poor and the calibration's data were given.
    pub method: &'static str,
    /// The interval, m: the profile likelihood's when computed, else `linearised_m`.
    pub interval_m: [f64; 2],
    /// x̂ ± t σ, m.
    pub linearised_m: [f64; 2],
    /// The run's own x_stop, m (the interval's centre).
    pub x_stop_m: f64,
    /// The fitted keys propagated.
    pub keys: Vec<String>,
    /// Fitted keys held at the run's own setting (not propagated).
    pub held: Vec<String>,
    /// The fit's residual degrees of freedom.
    pub dof: usize,
    /// Student's t at (1 + level) / 2 with `dof` degrees of freedom.
    pub t: f64,
    /// x_stop's linearised standard deviation, m.
    pub sigma_m: f64,
    /// ∂x_stop/∂key, m per SI unit of the key.
    pub sensitivities: KeyMap<f64>,
    /// Null when the check was not asked for (0 draws).
    pub monte_carlo: Option<MonteCarlo>,
    /// How the Monte Carlo check compares with the linearised interval (null without it).
    pub agreement: Option<Agreement>,
    /// The Monte Carlo check disagrees with the linearised interval (see `notes`).
    pub linearisation_poor: bool,
    /// The profile likelihood of x_stop on the calibration's data (null unless the
    /// linearisation is poor and the data were given).
    pub profile: Option<PredictionProfile>,
    /// What a reader needs to know about this interval.
    pub notes: Vec<String>,
    /// Evaluations spent (sensitivities and draws).
    pub evaluations: usize,
}

impl StopInterval {
    /// The probability that x_stop lies in [lo, hi] by the linearised distribution
    /// (x̂ + σ T, T Student's t with `dof` degrees of freedom).
    pub fn probability_within(&self, lo: f64, hi: f64) -> f64 {
        probability_within(self.x_stop_m, self.sigma_m, self.dof, lo, hi)
    }
}

/// x_stop's interval for a run of `params` that stopped at `x_stop_m`; `eval` judges a
/// parameter set as the run was judged, `draw` a Monte Carlo draw (the same, or a steady
/// state to [`DRAW_TOLERANCE`](crate::uncertainty::stop::DRAW_TOLERANCE)); `settings` are keys the run sets (held whatever their value).
/// None when the config has no `[calibration.fit]`.
pub fn stop_interval<F, G>(
    params: &Params,
    x_stop_m: f64,
    settings: &[&str],
    opts: &IntervalOptions,
    eval: F,
    draw: G,
) -> Result<Option<StopInterval>, InverseError>
where
    F: Fn(&Params) -> Result<Stop, InverseError> + Sync,
    G: Fn(&Params) -> Result<Stop, InverseError> + Sync,
{
    let Some(unc) = Uncertain::of(params, settings) else {
        return Ok(None);
    };
    let mut plant = params.clone();
    plant.calibration = None;
    let lin = linearise(&plant, x_stop_m, &unc, opts.step, &eval)?;
    let t = unc.quantile(opts.level)?;
    let half = t * lin.sigma_m;
    let interval = [x_stop_m - half, x_stop_m + half];
    let mc =
        (opts.samples > 0 && !unc.keys.is_empty()).then(|| monte_carlo(params, &unc, opts, &draw));
    let agreement = mc.as_ref().and_then(|m| agreement(m, interval));
    let linearisation_poor = agreement.as_ref().is_some_and(|a| !a.agrees);
    let mut notes = notes(&unc, mc.as_ref(), agreement.as_ref(), interval, opts.level);
    let profile = match (&opts.data, linearisation_poor) {
        (Some(data), true) => Some(profile_of(params, &unc, data, x_stop_m, half, opts, &eval)?),
        _ => None,
    };
    notes.extend(profile_note(profile.as_ref(), opts, linearisation_poor));
    let evaluations = lin.evaluations
        + mc.as_ref().map_or(0, |m| m.draws - m.refused)
        + profile.as_ref().map_or(0, |p| p.evaluations);
    Ok(Some(StopInterval {
        level: opts.level,
        method: if profile.is_some() {
            "profile"
        } else {
            "linearised"
        },
        interval_m: profile.as_ref().map_or(interval, |p| p.interval_m),
        linearised_m: interval,
        x_stop_m,
        sensitivities: KeyMap(unc.keys.iter().cloned().zip(lin.sensitivities).collect()),
        keys: unc.keys,
        held: unc.held,
        dof: unc.dof,
        t,
        sigma_m: lin.sigma_m,
        monte_carlo: mc,
        agreement,
        linearisation_poor,
        profile,
        notes,
        evaluations,
    }))
}

/// x_stop's profile likelihood on `data`, which must be the data `[calibration.fit]` records.
fn profile_of<F>(
    params: &Params,
    unc: &Uncertain,
    data: &CalibrationData,
    x_stop_m: f64,
    half: f64,
    opts: &IntervalOptions,
    eval: &F,
) -> Result<PredictionProfile, InverseError>
where
    F: Fn(&Params) -> Result<Stop, InverseError> + Sync,
{
    // The options were made for this run's config ([`CalibrationData::of_fit`]); a fit that is
    // gone, or another fit's data, is a caller's mistake, refused all the same.
    let fit = params
        .calibration
        .as_ref()
        .and_then(|c| c.fit.as_ref())
        .filter(|f| f.data_sha256 == data.sha256)
        .ok_or_else(|| bad("the profile's data are not this config's fit's".into()))?;
    Prediction::new(
        params,
        &data.machine,
        fit,
        &unc.held,
        &data.measurements,
        eval,
    )?
    .interval(x_stop_m, half, opts.level)
}

/// What the notes say of the profile likelihood.
fn profile_note(
    p: Option<&PredictionProfile>,
    opts: &IntervalOptions,
    poor: bool,
) -> Option<String> {
    match (p, &opts.data) {
        (Some(p), Some(d)) => Some(format!(
            "the interval is the profile likelihood's on the calibration's data ({} rows, \
             SHA-256 {}...): {}{}",
            d.measurements.rows.len(),
            &d.sha256[..d.sha256.len().min(12)],
            mm(p.interval_m),
            match p.open {
                [true, true] => ", open at both ends (the keys' box, not the data, stops it)",
                [true, false] => ", open below (the keys' box, not the data, stops it)",
                [false, true] => ", open above (the keys' box, not the data, stops it)",
                [false, false] => "",
            }
        )),
        (None, Some(_)) if !poor => Some(
            "the linearisation agrees with its Monte Carlo check: the profile likelihood was \
             not needed"
                .into(),
        ),
        (None, None) if poor => Some(
            "the profile likelihood, the interval to trust here, needs the calibration's data: \
             --data FILE"
                .into(),
        ),
        _ => None,
    }
}

/// The Monte Carlo ends against the linear ones (None without a Monte Carlo interval).
fn agreement(mc: &MonteCarlo, lin: [f64; 2]) -> Option<Agreement> {
    let (ends, se) = (mc.interval_m?, mc.interval_se_m?);
    let half = 0.5 * (lin[1] - lin[0]);
    let diff = [ends[0] - lin[0], ends[1] - lin[1]];
    let tol = [
        AGREEMENT * half + 2.0 * se[0],
        AGREEMENT * half + 2.0 * se[1],
    ];
    let accepted = mc.accepted();
    let agrees = diff[0].abs() <= tol[0] && diff[1].abs() <= tol[1] && accepted >= MIN_ACCEPTED;
    Some(Agreement {
        end_difference_m: diff,
        tolerance_m: tol,
        accepted,
        agrees,
    })
}

/// `409.8-634.8 mm`.
fn mm(i: [f64; 2]) -> String {
    let sep = if i[0] < 0.0 { " to " } else { "-" };
    format!("{:.1}{sep}{:.1} mm", i[0] * 1e3, i[1] * 1e3)
}

/// The notes of an interval: held keys, and why the linearisation is poor.
fn notes(
    unc: &Uncertain,
    mc: Option<&MonteCarlo>,
    a: Option<&Agreement>,
    lin: [f64; 2],
    level: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    if !unc.held.is_empty() {
        out.push(format!(
            "{} held at this run's setting: the interval propagates the marginal uncertainty \
             of {}",
            unc.held.join(", "),
            if unc.keys.is_empty() {
                "no key (every fitted key is held)".to_string()
            } else {
                unc.keys.join(", ")
            }
        ));
    }
    let (Some(mc), Some(a)) = (mc, a) else {
        if let Some(m) = mc.filter(|m| m.interval_m.is_none()) {
            out.push(format!(
                "the Monte Carlo check counted only {} of {} draws: no check",
                m.sorted_m.len(),
                m.samples
            ));
        }
        return out;
    };
    if a.accepted < MIN_ACCEPTED {
        out.push(format!(
            "only {:.1} % of the keys' draws are physically possible (the config refuses the \
             rest): the {:.0} % region of the fitted keys reaches far beyond what they can be, \
             so the fit does not determine them and the linearisation does not describe their \
             uncertainty",
            100.0 * a.accepted,
            100.0 * level
        ));
    }
    if let Some(ends) = mc.interval_m {
        let off = (0..2).any(|k| a.end_difference_m[k].abs() > a.tolerance_m[k]);
        if off {
            out.push(format!(
                "the Monte Carlo interval {} differs from the linearised {} by more than {:.0} % \
                 of its half-width (plus the Monte Carlo error): x_stop is not linear in the keys \
                 over their spread",
                mm(ends),
                mm(lin),
                100.0 * AGREEMENT
            ));
        }
    }
    if mc.not_stopped > 0 {
        out.push(format!(
            "{} of {} draws do not stop (they reach the end of the stroke or never move)",
            mc.not_stopped,
            mc.sorted_m.len()
        ));
    }
    if mc.failed > 0 {
        out.push(format!("{} draws failed to simulate", mc.failed));
    }
    out
}

// ------------------------------------------------------------------------------------------
// The runs
// ------------------------------------------------------------------------------------------

/// `recovol simulate`'s interval of a stroke of `params` (None: uncalibrated, or no stop).
pub fn of_stroke(
    params: &Params,
    r: &SimResult,
    opts: &IntervalOptions,
) -> Result<Option<StopInterval>, InverseError> {
    match (r.outcome, r.x_stop_m) {
        (Outcome::Stopped, Some(x)) => stroke_interval(params, x, opts),
        _ => Ok(None),
    }
}

/// `recovol cycle`'s interval of the steady cycle of `params` (None: uncalibrated, or a cycle
/// that did not complete).
pub fn of_cycle(
    params: &Params,
    s: &Steady,
    opts: &IntervalOptions,
) -> Result<Option<StopInterval>, InverseError> {
    match (s.completed(), s.steady.result.x_stop_m) {
        (true, Some(x)) => cycle_interval(params, x, s.start, opts),
        _ => Ok(None),
    }
}

/// The interval of a stroke of `params`, which stopped at `x_stop_m`.
pub fn stroke_interval(
    params: &Params,
    x_stop_m: f64,
    opts: &IntervalOptions,
) -> Result<Option<StopInterval>, InverseError> {
    stop_interval(params, x_stop_m, &[], opts, stroke_stop, stroke_stop)
}

/// The interval of the steady cycle of `params` (its state `warm`), which stopped at
/// `x_stop_m`.
pub fn cycle_interval(
    params: &Params,
    x_stop_m: f64,
    warm: Carried,
    opts: &IntervalOptions,
) -> Result<Option<StopInterval>, InverseError> {
    stop_interval(
        params,
        x_stop_m,
        &[],
        opts,
        cycle_stop(warm),
        cycle_draw(warm),
    )
}

/// A fit's standard errors, for messages: `key +- se`.
pub fn describe(fit: &Fit) -> String {
    fit.keys
        .iter()
        .enumerate()
        .map(|(i, k)| format!("{k} +- {}", short(fit.std_error(i), k)))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests;
