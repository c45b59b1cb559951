//! Writing results: atomically (a temp file beside the target, then a rename), so an
//! interrupted or failed run never leaves a half-written file.

use std::io::Write;
use std::path::Path;

use anyhow::Context;
use recovol_model::units::csv_number;

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    // An interrupted run writes nothing, even when its last computation finished.
    if recovol_model::cancel::requested() {
        anyhow::bail!("interrupted before writing {}", path.display());
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
    tmp.write_all(bytes)
        .and_then(|_| tmp.as_file().sync_all())
        .with_context(|| format!("cannot write {}", path.display()))?;
    tmp.persist(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// A JSON value as pretty-printed text with a trailing newline.
pub fn to_json<T: serde::Serialize>(value: &T) -> anyhow::Result<String> {
    let mut s = serde_json::to_string_pretty(value).context("cannot encode the result as JSON")?;
    s.push('\n');
    Ok(s)
}

/// Rows as CSV (a header from the field names): every number as its shortest text after
/// rounding to 12 significant digits (`293.15`, not `293.15000000000003`); other cells as
/// serde writes them.
pub fn to_csv<T: serde::Serialize>(rows: &[T]) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)?;
    }
    let full = w.into_inner().context("cannot finish the CSV")?;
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
    out.into_inner().context("cannot finish the CSV")
}
