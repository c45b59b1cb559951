//! JSON and CSV as every command writes them: one encoder, so the CLI's `--json` and the
//! service's results are the same bytes for the same inputs.

use recovol_model::cycle::{Carried, CycleResult, Steady};
use recovol_model::units::csv_number;
use serde::Serialize;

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
    /// The steady cycle, or the first one that did not complete.
    pub steady: &'a CycleResult,
}

impl<'a> CycleReport<'a> {
    /// The report of a steady-state search.
    pub fn new(s: &'a Steady) -> Self {
        CycleReport {
            cycles: s.cycles,
            residual: Some(s.residual).filter(|r| r.is_finite()),
            completed: s.completed(),
            steady_state: &s.start,
            first: &s.first.result,
            steady: &s.steady.result,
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
