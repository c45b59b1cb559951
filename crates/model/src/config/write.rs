//! Writing a config back with bare SI numbers (e.g. after calibration), from the key table:
//! `parse_str` of the text gives the same parameters.

use toml::{Table, Value};

use crate::params::Params;

use super::keys::{keys, Kind, SECTIONS};

/// The value of one key as TOML, None when it does not apply (an absent part, an unset
/// limit, the other flow law's keys).
fn value_of(p: &Params, kind: &Kind) -> Option<Value> {
    let bounds = |lo, hi| Value::Array(vec![Value::Float(lo), Value::Float(hi)]);
    Some(match kind {
        Kind::Num { at, .. } => Value::Float(*(at.get)(p).ok()?),
        Kind::Steps { at, .. } => Value::Integer(*(at.get)(p).ok()? as i64),
        Kind::Bounds { at, .. } => {
            let b = (at.get)(p).ok()?;
            bounds(b.lo, b.hi)
        }
        Kind::Choice(c) => Value::String(c.options[(c.get)(p)].to_string()),
        Kind::Flag { at, .. } => Value::Boolean(*(at.get)(p).ok()?),
        Kind::Text { at, .. } | Kind::Name { at } => Value::String((at.get)(p).ok()?.clone()),
        Kind::KeyList { at } => {
            let keys = (at.get)(p).ok()?;
            Value::Array(keys.iter().cloned().map(Value::String).collect())
        }
        Kind::Vector { at } => floats((at.get)(p).ok()?),
        Kind::Matrix { at } => Value::Array((at.get)(p).ok()?.iter().map(|r| floats(r)).collect()),
        Kind::Count { at } => Value::Integer(*(at.get)(p).ok()? as i64),
    })
}

fn floats(x: &[f64]) -> Value {
    Value::Array(x.iter().map(|v| Value::Float(*v)).collect())
}

/// Insert `value` at the dotted `path`, creating the tables on the way.
fn insert(root: &mut Table, path: &str, value: Value) {
    let mut t = root;
    let mut segs = path.split('.').peekable();
    while let Some(seg) = segs.next() {
        if segs.peek().is_none() {
            t.insert(seg.to_string(), value);
            return;
        }
        let entry = t
            .entry(seg.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        match entry {
            Value::Table(inner) => t = inner,
            _ => return,
        }
    }
}

/// The parameters as a TOML config with bare SI numbers: `parse_str` of it gives `p` back.
pub fn to_toml_string(p: &Params) -> String {
    let mut root = Table::new();
    for s in SECTIONS {
        root.insert(s.name.to_string(), Value::Table(Table::new()));
    }
    for k in keys() {
        if let Some(v) = value_of(p, &k.kind) {
            insert(&mut root, k.name, v);
        }
    }
    root.retain(|_, v| v.as_table().is_none_or(|t| !t.is_empty()));
    if let Some(cal) = &p.calibration {
        // The fit's keys went in above, as `calibration.fit.*`; the bounds join them.
        let mut ct = match root.remove("calibration") {
            Some(Value::Table(t)) => t,
            _ => Table::new(),
        };
        for (k, b) in &cal.bounds {
            ct.insert(
                k.clone(),
                Value::Array(vec![Value::Float(b.lo), Value::Float(b.hi)]),
            );
        }
        root.insert("calibration".to_string(), Value::Table(ct));
    }
    #[allow(clippy::expect_used)] // invariant: a table of finite numbers and strings serialises
    let text = toml::to_string(&root).expect("a table of numbers and strings serialises");
    text
}
