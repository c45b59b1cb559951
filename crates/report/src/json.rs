//! JSON and CSV as every command writes them: one encoder, so the CLI's `--json` and the
//! service's results are the same bytes for the same inputs.

use recovol_inverse::interval::StopInterval;
use recovol_model::cycle::{Carried, CycleResult, Steady};
use recovol_model::units::csv_number;
use recovol_model::SimResult;
use serde::Serialize;

/// `recovol simulate --json`: the stroke's result, and beside its x_stop the interval from the
/// config's calibration.
#[derive(Debug, Serialize)]
pub struct SimulateReport<'a> {
    #[serde(flatten)]
    pub result: &'a SimResult,
    /// x_stop's 95 % interval [lo, hi], m: the linearised one (null for an uncalibrated config,
    /// or a stroke that did not stop).
    pub x_stop_interval_m: Option<[f64; 2]>,
    /// How the interval was computed, and its Monte Carlo check.
    pub x_stop_interval: Option<&'a StopInterval>,
}

impl<'a> SimulateReport<'a> {
    pub fn new(result: &'a SimResult, interval: Option<&'a StopInterval>) -> Self {
        SimulateReport {
            result,
            x_stop_interval_m: interval.map(|i| i.interval_m),
            x_stop_interval: interval,
        }
    }
}

/// One cycle's results, and beside its x_stop the interval from the config's calibration.
#[derive(Debug, Serialize)]
pub struct CycleWithInterval<'a> {
    #[serde(flatten)]
    pub result: &'a CycleResult,
    /// x_stop's 95 % interval [lo, hi], m (null for an uncalibrated config, or a cycle that
    /// did not complete).
    pub x_stop_interval_m: Option<[f64; 2]>,
    /// How the interval was computed, and its Monte Carlo check.
    pub x_stop_interval: Option<&'a StopInterval>,
}

/// `recovol cycle --json`: SI units, names carry the unit; null where a value does not apply.
#[derive(Debug, Serialize)]
pub struct CycleReport<'a> {
    /// Cycles evaluated, the first and the steady one included.
    pub cycles: usize,
    /// The steady cycle's largest relative change of a carried value (null when a cycle did
    /// not complete).
    pub residual: Option<f64>,
    /// Whether the steady cycle is a whole cycle (its outcome is `stopped`).
    pub completed: bool,
    /// The steady state: W, E and A at the start of the steady cycle's forward stroke.
    pub steady_state: &'a Carried,
    /// The cycle from the configured state.
    pub first: &'a CycleResult,
    /// The steady cycle, or the first one that did not complete; with x_stop's interval.
    pub steady: CycleWithInterval<'a>,
}

impl<'a> CycleReport<'a> {
    /// The report of a steady-state search and the steady x_stop's interval.
    pub fn new(s: &'a Steady, interval: Option<&'a StopInterval>) -> Self {
        CycleReport {
            cycles: s.cycles,
            residual: Some(s.residual).filter(|r| r.is_finite()),
            completed: s.completed(),
            steady_state: &s.start,
            first: &s.first.result,
            steady: CycleWithInterval {
                result: &s.steady.result,
                x_stop_interval_m: interval.map(|i| i.interval_m),
                x_stop_interval: interval,
            },
        }
    }
}

/// A JSON value as pretty-printed text with a trailing newline.
pub fn to_json<T: serde::Serialize>(value: &T) -> Result<String, serde_json::Error> {
    let mut s = serde_json::to_string_pretty(value)?;
    s.push('\n');
    Ok(s)
}

/// Rows as CSV (a header from the field names): every number as its shortest text after
/// rounding to 12 significant digits (`293.15`, not `293.15000000000003`); other cells as
/// serde writes them.
pub fn to_csv<T: serde::Serialize>(rows: &[T]) -> Result<Vec<u8>, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let full = w.into_inner().map_err(|e| e.into_error())?;
    // Read back what serde wrote (its numbers round-trip exactly) and shorten the numbers.
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(full.as_slice());
    let mut out = csv::Writer::from_writer(Vec::new());
    for (i, record) in r.records().enumerate() {
        let record = record?;
        let cells = record.iter().map(|c| match c.parse::<f64>() {
            Ok(x) if i > 0 => csv_number(x),
            _ => c.to_string(),
        });
        out.write_record(cells)?;
    }
    out.into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))
}
