//! Comparing calibrated models (`recovol calibrate --compare CANDIDATES.toml`): each candidate
//! is a reading of the machine (`--set` overrides) with the keys fitted to the data (`--fit`);
//! each is calibrated, assessed ([`crate::selection::assess`]: leave-one-out cross-validation, AICc and
//! BIC on the replicates' likelihood, Cochran and Fisher with D = its fitted keys) and given the
//! 95 % intervals of its poorly determined keys ([`crate::selection::profile`]).
//!
//! # The candidates file
//!
//! ```toml
//! # optional: overrides for every candidate, before each one's own `set`
//! set = ["machine.dry_friction=60N", "cylinder.stroke=500mm"]
//!
//! [[candidate]]
//! name = "supply-start"                       # unique, required
//! description = "rod side at the supply"      # optional
//! set = ["cylinder.initial_pressure_exhaust=630kPa"]   # optional, as --set KEY=VALUE
//! fit = ["machine.dry_friction", "recovery.switch_at"] # required, as --fit
//! intervals = "profile"                       # or "linearised"; optional, default "profile"
//! ```
//!
//! A candidate's config is the command's config with `--set`, then the file's common `set`,
//! then its own `set` applied (a later value of a key wins). Any other key, a missing `name` or
//! `fit`, a duplicate name or a malformed `set` entry is an error naming the candidate and the
//! key, before anything is computed; so is a candidate whose
//! overrides the config refuses or whose keys cannot be fitted ([`check_candidates`]).
//! `intervals = "linearised"` skips the profiles of a candidate whose simulations are costly
//! (a `"steady-cycle"` start runs the machine's cycle to its steady state for every stroke).
//!
//! # The table
//!
//! Sorted by leave-one-out RMS (ties, and candidates without one, in file order after those
//! with one). A candidate *passes* when its row variances are homogeneous (Cochran) and it is
//! adequate (Fisher) at α with D = its fitted keys. The chosen candidate is the first in that
//! order that passes: the lowest leave-one-out RMS among the adequate ones. Identifiability is
//! the largest |correlation| between two fitted keys and an interval for each poorly determined
//! key (standard error above half its value, or none, or every key when JᵀJ is near-singular): the profile likelihood's, or the
//! linearised one where the candidate asks for it or the profile fails (flagged).
//!
//! Candidates are assessed one after another, each with every core (its starts, rows, folds
//! and the profiles of its keys in parallel); the results do not depend on the thread count.

use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use recovol_model::config::parse_override;
use recovol_model::Params;

use crate::calibration::adequacy::AdequacyReport;
use crate::calibration::measurements::Measurements;
use crate::calibration::{check_request, CalibrationOptions, KeyMap};
use crate::error::CandidateError;
use crate::error::InverseError;
use crate::selection::assess::{assess, Assessment, CrossValidation, Information};
use crate::selection::profile::{Interval, Profile};

/// How a candidate's intervals are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize, Default, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum IntervalMethod {
    #[default]
    Profile,
    Linearised,
}

/// One candidate of the file.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Candidate {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// `KEY=VALUE` overrides, applied after the command line's `--set`.
    #[serde(default)]
    pub set: Vec<String>,
    pub fit: Vec<String>,
    #[serde(default)]
    pub intervals: IntervalMethod,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    /// Overrides for every candidate, before its own.
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    candidate: Vec<Candidate>,
}

impl Candidate {
    /// The `set` entries as (key, value) pairs.
    pub fn overrides(&self) -> Result<Vec<(String, String)>, CandidateError> {
        self.set
            .iter()
            .map(|entry| {
                parse_override(entry).map_err(|e| CandidateError::BadSet {
                    name: self.name.clone(),
                    entry: entry.clone(),
                    reason: e.to_string(),
                })
            })
            .collect()
    }
}

/// The candidates of a file's text, checked for names, keys and `set` syntax; each candidate's
/// `set` starts with the file's common `set`.
pub fn parse_candidates(text: &str) -> Result<Vec<Candidate>, CandidateError> {
    let mut file: File = toml::from_str(text).map_err(|e| CandidateError::Syntax(e.to_string()))?;
    if file.candidate.is_empty() {
        return Err(CandidateError::Empty);
    }
    for c in &mut file.candidate {
        c.set.splice(0..0, file.set.iter().cloned());
    }
    for (i, c) in file.candidate.iter().enumerate() {
        if c.name.trim().is_empty() {
            return Err(CandidateError::EmptyName { index: i + 1 });
        }
        if file.candidate[..i].iter().any(|d| d.name == c.name) {
            return Err(CandidateError::Duplicate {
                name: c.name.clone(),
            });
        }
        if c.fit.is_empty() {
            return Err(CandidateError::NoFit {
                name: c.name.clone(),
            });
        }
        c.overrides()?;
    }
    Ok(file.candidate)
}

/// A candidate with the config its overrides give.
#[derive(Clone, Debug)]
pub struct Entry {
    pub candidate: Candidate,
    pub params: Params,
}

/// Every candidate's keys against its config and the data (what `calibrate` checks first):
/// the first refusal, naming the candidate.
pub fn check_candidates(entries: &[Entry], data: &Measurements) -> Result<(), InverseError> {
    for e in entries {
        check_request(&e.params, data, &e.candidate.fit).map_err(|error| {
            CandidateError::Rejected {
                name: e.candidate.name.clone(),
                error: Box::new(error),
            }
        })?;
    }
    Ok(())
}

/// The pair of fitted keys with the largest |correlation|.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Correlation {
    /// The two keys.
    pub keys: [String; 2],
    /// Their correlation, -1 to 1.
    pub value: f64,
}

/// One candidate's line of the comparison.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct CandidateResult {
    /// Place in the sorted table, from 1.
    pub rank: usize,
    /// The candidate's name in the file.
    pub name: String,
    /// Its description in the file.
    pub description: String,
    /// Its `KEY=VALUE` overrides.
    pub set: Vec<String>,
    /// Its fitted keys.
    pub fit: Vec<String>,
    /// D, the keys fitted.
    pub keys: usize,
    /// In-sample RMS, m.
    pub rms_m: Option<f64>,
    /// The leave-one-out cross-validation (null when the candidate could not be calibrated).
    pub cross_validation: Option<CrossValidation>,
    /// The information criteria (null when the candidate could not be calibrated).
    pub information: Option<Information>,
    /// AICc minus the lowest AICc of the table.
    pub delta_aicc: Option<f64>,
    /// Cochran and Fisher with D = `keys`.
    pub adequacy: Option<AdequacyReport>,
    /// Homogeneous and adequate.
    pub passes: bool,
    /// Whether this is the chosen candidate.
    pub chosen: bool,
    /// The fitted values, key -> SI value.
    pub fitted: KeyMap<f64>,
    /// Their linearised standard errors (null where undetermined).
    pub std_error: KeyMap<Option<f64>>,
    /// The keys fitted at a bound of their box.
    pub at_bound: Vec<String>,
    /// The most correlated pair of fitted keys (null with one key).
    pub max_correlation: Option<Correlation>,
    /// Intervals of the poorly determined keys.
    pub intervals: Vec<Interval>,
    /// The calibration's warnings.
    pub warnings: Vec<String>,
    /// Stroke simulations: the fit, the folds and the profiles.
    pub simulations: usize,
    /// Why the candidate could not be calibrated.
    pub error: Option<String>,
}

/// The comparison (`recovol calibrate --compare --json`).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Comparison {
    /// The data's rows N.
    pub rows: usize,
    /// Replicates per row n.
    pub replicates: usize,
    /// The significance level of the tests and intervals.
    pub alpha: f64,
    /// How the table is sorted and the candidate chosen.
    pub rule: &'static str,
    /// Sorted (module doc).
    pub candidates: Vec<CandidateResult>,
    /// The chosen candidate's name (None when none passes).
    pub chosen: Option<String>,
    /// Stroke simulations of the whole comparison.
    pub simulations: usize,
}

/// The sorting and choice rule, as the JSON states it.
pub const RULE: &str = "sorted by leave-one-out RMS; chosen: the lowest leave-one-out RMS among \
                        the candidates that pass Cochran's and Fisher's tests with D = the keys \
                        fitted";

/// Calibrate, assess and bound every candidate on `data`, then sort and choose (module doc).
/// Run [`check_candidates`] first: a candidate that fails here (no start converges, a row that
/// does not stop) is kept with its error, ranked last.
pub fn compare(
    entries: &[Entry],
    data: &Measurements,
    opts: &CalibrationOptions,
) -> Result<Comparison, InverseError> {
    let mut results = Vec::with_capacity(entries.len());
    for e in entries {
        results.push(evaluate(e, data, opts)?);
    }
    let best_aicc = results
        .iter()
        .filter_map(|r| r.information.as_ref().and_then(|i| i.aicc))
        .fold(f64::INFINITY, f64::min);
    for r in &mut results {
        r.delta_aicc = r
            .information
            .as_ref()
            .and_then(|i| i.aicc)
            .map(|a| a - best_aicc);
    }
    let loo = |r: &CandidateResult| r.cross_validation.as_ref().and_then(|c| c.rms_m);
    // A stable sort: ties and the candidates without a leave-one-out RMS keep file order.
    results.sort_by(|a, b| match (loo(a), loo(b)) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    let chosen = results.iter().position(|r| r.passes && loo(r).is_some());
    for (i, r) in results.iter_mut().enumerate() {
        r.rank = i + 1;
        r.chosen = chosen == Some(i);
    }
    Ok(Comparison {
        rows: data.rows.len(),
        replicates: data.replicates(),
        alpha: opts.alpha,
        rule: RULE,
        chosen: chosen.map(|i| results[i].name.clone()),
        simulations: results.iter().map(|r| r.simulations).sum(),
        candidates: results,
    })
}

/// One candidate: its assessment and intervals, or the error that stopped it.
fn evaluate(
    e: &Entry,
    data: &Measurements,
    opts: &CalibrationOptions,
) -> Result<CandidateResult, InverseError> {
    let c = &e.candidate;
    let mut out = CandidateResult {
        rank: 0,
        name: c.name.clone(),
        description: c.description.clone(),
        set: c.set.clone(),
        fit: c.fit.clone(),
        keys: c.fit.len(),
        rms_m: None,
        cross_validation: None,
        information: None,
        delta_aicc: None,
        adequacy: None,
        passes: false,
        chosen: false,
        fitted: KeyMap(Vec::new()),
        std_error: KeyMap(Vec::new()),
        at_bound: Vec::new(),
        max_correlation: None,
        intervals: Vec::new(),
        warnings: Vec::new(),
        simulations: 0,
        error: None,
    };
    let a = match assess(&e.params, data, &c.fit, opts) {
        Ok(a) => a,
        Err(err) => {
            if recovol_model::cancel::requested() {
                return Err(recovol_model::ModelError::Cancelled.into());
            }
            out.error = Some(err.to_string());
            return Ok(out);
        }
    };
    out.intervals = intervals(e, data, &a, opts)?;
    let cal = &a.calibration;
    out.simulations = cal.simulations
        + a.cross_validation.simulations
        + out.intervals.iter().map(|i| i.simulations).sum::<usize>();
    out.rms_m = Some(cal.rms_m);
    out.passes = cal.adequacy.homogeneous && cal.adequacy.adequate;
    out.max_correlation = max_correlation(cal);
    out.fitted = cal.fitted.clone();
    out.std_error = cal.std_error.clone();
    out.at_bound = cal.at_bound.clone();
    out.warnings = cal.warnings.clone();
    out.adequacy = Some(cal.adequacy.clone());
    out.information = Some(a.information);
    out.cross_validation = Some(a.cross_validation);
    Ok(out)
}

/// Whether a fitted value is poorly determined: no standard error, one above half its value
/// (the calibration's own warning), or a near-singular JᵀJ, whose standard errors leave out
/// the directions the data do not determine.
fn poorly_determined(value: f64, se: Option<f64>, near_singular: bool) -> bool {
    near_singular || se.is_none_or(|s| s > 0.5 * value.abs())
}

/// The intervals of the poorly determined keys, in fit order.
fn intervals(
    e: &Entry,
    data: &Measurements,
    a: &Assessment,
    opts: &CalibrationOptions,
) -> Result<Vec<Interval>, InverseError> {
    let cal = &a.calibration;
    let profile = Profile {
        base: &e.params,
        data,
        calibration: cal,
        opts,
    };
    let keys: Vec<&String> = cal
        .fitted
        .0
        .iter()
        .filter(|(k, v)| {
            poorly_determined(
                *v,
                cal.std_error.get(k).copied().flatten(),
                cal.near_singular,
            )
        })
        .map(|(k, _)| k)
        .collect();
    // The keys' profiles in parallel, collected in fit order.
    keys.par_iter()
        .map(|k| match e.candidate.intervals {
            IntervalMethod::Profile => profile.interval(k),
            IntervalMethod::Linearised => profile.linearised(
                k,
                Some(match cal.near_singular {
                    true => "asked for; JᵀJ near-singular: it leaves out what the data do not \
                             determine"
                        .to_string(),
                    false => "asked for".to_string(),
                }),
            ),
        })
        .collect()
}

/// The pair of distinct fitted keys with the largest |correlation| (None with one key).
fn max_correlation(cal: &crate::calibration::Calibration) -> Option<Correlation> {
    let mut best: Option<Correlation> = None;
    for (i, (a, row)) in cal.correlation.0.iter().enumerate() {
        for (b, r) in row.0.iter().skip(i + 1) {
            if best.as_ref().is_none_or(|c| r.abs() > c.value.abs()) {
                best = Some(Correlation {
                    keys: [a.clone(), b.clone()],
                    value: *r,
                });
            }
        }
    }
    best
}
