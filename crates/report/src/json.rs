//! JSON and CSV as every command writes them: one encoder, so the CLI's `--json` and the
//! service's results are the same bytes for the same inputs.
//!
//! Every JSON output is a [`Document`] of one kind (`simulate`, `cycle`, ..., [`schemas`] lists
//! them), written by [`to_json`] in the envelope of [`recovol_inverse::document`]:
//! `schema_version` and `recovol_version` first, then the document's fields. Each kind's JSON
//! Schema is generated from its Rust types (their doc comments are the descriptions) and
//! committed as `docs/schema/KIND.json`; the CLI's schema test keeps the files equal to
//! [`schemas`] and validates every command's output against them.

use recovol_inverse::calibration::adequacy::AdequacyReport;
use recovol_inverse::calibration::Calibration;
use recovol_inverse::design::DesignResult;
use recovol_inverse::selection::assess::Assessment;
use recovol_inverse::selection::compare::Comparison;
use recovol_inverse::studies::map::DesignMap;
use recovol_inverse::studies::regress::{Baseline, Run};
use recovol_inverse::uncertainty::interval::StopInterval;
use recovol_model::cycle::{Carried, CycleResult, Steady};
use recovol_model::units::csv_number;
use recovol_model::SimResult;
use schemars::generate::SchemaSettings;
use schemars::transform::{transform_subschemas, Transform};
use schemars::{JsonSchema, Schema};
use serde::Serialize;

use crate::signoff::ReportJson;

pub use recovol_inverse::document::{Versioned, RECOVOL_VERSION, SCHEMA_VERSION};

/// A JSON output of recovol: one kind of document, with its schema in docs/schema/.
pub trait Document: Serialize + JsonSchema {
    /// The kind: its schema is `docs/schema/{KIND}.json`.
    const KIND: &'static str;
}

/// Each kind of document: its name, the outputs it is (the schema's title), its type.
macro_rules! documents {
    ($($kind:literal, $title:literal => $ty:ty;)*) => {
        $(impl Document for $ty {
            const KIND: &'static str = $kind;
        })*

        /// Every kind of document and its JSON Schema's text (`docs/schema/{kind}.json`), in
        /// the order of the commands.
        pub fn schemas() -> Vec<(&'static str, String)> {
            vec![$((<$ty as Document>::KIND, schema_text::<$ty>($title))),*]
        }
    };
}

documents! {
    "simulate", "recovol simulate --json" => SimulateReport<'_>;
    "cycle", "recovol cycle --json" => CycleReport<'_>;
    "optimize", "recovol optimize --json" => DesignResult;
    "report", "recovol report --json FILE" => ReportJson<'_>;
    "map", "recovol map --json" => DesignMap;
    "calibrate", "recovol calibrate --json" => Calibration;
    "calibrate-cross-validate", "recovol calibrate --cross-validate --json" => Assessment;
    "calibrate-compare", "recovol calibrate --compare FILE --json" => Comparison;
    "adequacy", "recovol adequacy --json" => AdequacyReport;
    "regress", "recovol regress --json, --out FILE and regress merge --out FILE (a shard's output has `shard`)" => Run;
    "regress-baseline", "recovol regress --baseline FILE (written by --update)" => Baseline;
}

/// `recovol simulate --json`: the stroke's result, and beside its x_stop the interval from the
/// config's calibration.
#[derive(Debug, Serialize, JsonSchema)]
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
#[derive(Debug, Serialize, JsonSchema)]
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
#[derive(Debug, Serialize, JsonSchema)]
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

/// A document as pretty-printed text with a trailing newline: `schema_version` and
/// `recovol_version` first, then its fields.
pub fn to_json<T: Document>(value: &T) -> Result<String, serde_json::Error> {
    let mut s = serde_json::to_string_pretty(&Versioned::new(value))?;
    s.push('\n');
    Ok(s)
}

/// The JSON Schema (draft 2020-12) of a document of type `T`, as text: what the serialiser
/// writes (an `Option` field is required and may be null, unless it is left out when empty),
/// and no object admits a field its type does not have.
fn schema_text<T: Document>(title: &str) -> String {
    let settings = SchemaSettings::draft2020_12()
        .for_serialize()
        .with_transform(Closed);
    let mut schema = settings
        .clone()
        .into_generator()
        .into_root_schema_for::<Versioned<'_, T>>();
    schema.insert("title".into(), title.into());
    // The document's description is its own type's, not the envelope's.
    let own = settings.into_generator().into_root_schema_for::<T>();
    match own.get("description") {
        Some(d) => schema.insert("description".into(), d.clone()),
        None => schema.remove("description"),
    };
    let mut s = serde_json::to_string_pretty(&schema).unwrap_or_default();
    s.push('\n');
    s
}

/// Every object with named fields admits no other field: a renamed or added field fails
/// validation until the schema is regenerated. (Maps, `additionalProperties` of a schema, are
/// left as they are; so are the flattened parts, whose fields the transform sees merged.)
#[derive(Clone)]
struct Closed;

impl Transform for Closed {
    fn transform(&mut self, schema: &mut Schema) {
        if let Some(obj) = schema.as_object_mut() {
            if obj.contains_key("properties")
                && !obj.contains_key("additionalProperties")
                && !obj.contains_key("unevaluatedProperties")
            {
                obj.insert("additionalProperties".into(), false.into());
            }
        }
        transform_subschemas(self, schema);
    }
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
