//! Measured stop coordinates for calibration, from a CSV file.
//!
//! ```text
//! # comment lines and blank lines are skipped
//! recovery.volume [cm3],recovery.precharge [Pa],x_stop_1 [m],x_stop_2 [m],x_stop_3 [m],x_theory [m]
//! 42,700000,0.4036,0.3985,0.4012,0.3974
//! ```
//!
//! * A column named by a parameter key (any key that [`recovol_model::config::key_dim`] knows)
//!   with its unit in brackets sets that parameter for the row. Dimensionless keys need no
//!   unit. Gauge pressure units (`barg`) add the ambient pressure given to the parser.
//! * `x_stop_1 [m]`, `x_stop_2 [m]`, ... (any length unit) are the replicate stop coordinates,
//!   machine coordinates; at least two are required and every row needs all of them.
//! * Any other column (`x_theory [m]`) is carried along under its name without the unit
//!   (`x_theory`), converted to SI when it has a unit; a blank cell there reads as NaN.
//!
//! Every error names the file line and the column.

use std::path::Path;

use recovol_model::config::key_dim;
use recovol_model::units::{self, Dim, Unit};

use crate::error::MeasurementError;

/// The parsed file: which settings vary, what else was carried along, and the rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurements {
    /// The parameter keys set per row, in column order (`recovery.volume`, ...).
    pub settings_keys: Vec<String>,
    /// Names of the carried-along columns without their unit (`x_theory`), in column order.
    pub extra_columns: Vec<String>,
    pub rows: Vec<Row>,
}

/// One setting of the machine and its replicate stops.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Line of the file this row is on (1-based).
    pub line: usize,
    /// (key, value in SI), in the order of `Measurements::settings_keys`.
    pub settings: Vec<(String, f64)>,
    /// Replicate stop coordinates, m, in column order.
    pub replicates_m: Vec<f64>,
    /// The carried-along columns, SI if they have a unit, in the order of `extra_columns`;
    /// NaN for a blank cell.
    pub extra: Vec<f64>,
}

impl Row {
    /// Mean of the replicate stop coordinates, m.
    pub fn mean_m(&self) -> f64 {
        self.replicates_m.iter().sum::<f64>() / self.replicates_m.len() as f64
    }

    /// Sample variance of the replicates (n - 1 in the denominator), m^2.
    pub fn sample_variance_m2(&self) -> f64 {
        let n = self.replicates_m.len();
        if n < 2 {
            return f64::NAN;
        }
        let mean = self.mean_m();
        self.replicates_m
            .iter()
            .map(|x| (x - mean) * (x - mean))
            .sum::<f64>()
            / (n - 1) as f64
    }

    /// The SI value of a setting in this row.
    pub fn setting(&self, key: &str) -> Option<f64> {
        self.settings
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| *v)
    }
}

impl Measurements {
    /// Replicates per row (the same for every row).
    pub fn replicates(&self) -> usize {
        self.rows.first().map_or(0, |r| r.replicates_m.len())
    }

    /// The value of a carried-along column in a row.
    pub fn extra(&self, row: &Row, name: &str) -> Option<f64> {
        let i = self.extra_columns.iter().position(|c| c == name)?;
        row.extra.get(i).copied()
    }
}

enum Kind {
    Setting { key: String, unit: Unit },
    Replicate { unit: Unit },
    Extra { unit: Option<Unit> },
}

struct Column {
    header: String,
    kind: Kind,
}

/// `name [unit]` -> (name, Some(unit)); `name` -> (name, None).
fn split_header(h: &str) -> Result<(String, Option<String>), String> {
    let h = h.trim();
    match h.find('[') {
        None if h.contains(']') => Err("a `]` without `[`: write `name [unit]`".to_string()),
        None => Ok((h.to_string(), None)),
        Some(i) => {
            let rest = &h[i + 1..];
            let Some(rest) = rest.strip_suffix(']') else {
                return Err("the unit must close with `]` at the end: write `name [unit]`".into());
            };
            if rest.contains('[') || rest.contains(']') {
                return Err("one unit in brackets per column: write `name [unit]`".into());
            }
            let name = h[..i].trim();
            if name.is_empty() {
                return Err("a unit without a column name".into());
            }
            Ok((name.to_string(), Some(rest.trim().to_string())))
        }
    }
}

fn is_replicate(name: &str) -> bool {
    name.strip_prefix("x_stop_")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

fn column(header: &str, line: usize) -> Result<Column, MeasurementError> {
    let (name, unit) = split_header(header).map_err(|advice| MeasurementError::BadHeader {
        line,
        column: header.trim().to_string(),
        advice,
    })?;
    let col = header.trim().to_string();
    let unit_of = |key: &str, dim: Dim| -> Result<Unit, MeasurementError> {
        units::parse_unit(unit.as_deref().unwrap_or(""), dim).map_err(|error| {
            MeasurementError::UnitMismatch {
                line,
                column: col.clone(),
                key: key.to_string(),
                dim,
                error,
            }
        })
    };
    let kind = if is_replicate(&name) {
        Kind::Replicate {
            unit: unit_of(&name, Dim::Length)?,
        }
    } else if let Some(dim) = key_dim(&name) {
        Kind::Setting {
            unit: unit_of(&name, dim)?,
            key: name.clone(),
        }
    } else if name.contains('.') {
        let keys = recovol_model::config::param_keys();
        let last = name.rsplit('.').next().unwrap_or(&name);
        let similar: Vec<&str> = keys
            .iter()
            .copied()
            .filter(|k| k.rsplit('.').next() == Some(last))
            .collect();
        let advice = if similar.is_empty() {
            format!(
                "a dotted column name must be a parameter key: {}",
                keys.join(", ")
            )
        } else {
            format!("did you mean {}?", similar.join(" or "))
        };
        return Err(MeasurementError::UnknownKey {
            line,
            column: col,
            key: name,
            advice,
        });
    } else {
        let unit = match unit.as_deref() {
            None => None,
            Some(u) => Some(units::guess(u).map(|(_, unit)| unit).ok_or_else(|| {
                MeasurementError::BadHeader {
                    line,
                    column: col.clone(),
                    advice: format!("unknown unit `{u}`"),
                }
            })?),
        };
        Kind::Extra { unit }
    };
    Ok(Column { header: col, kind })
}

/// The text without comment and blank lines, and for each kept line its byte offset there
/// and its line number in the original (the csv crate's own line count skips comments).
fn strip(text: &str) -> (String, Vec<(usize, usize)>) {
    let mut kept = String::with_capacity(text.len());
    let mut starts = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        starts.push((kept.len(), i + 1));
        kept.push_str(line);
        kept.push('\n');
    }
    (kept, starts)
}

fn original_line(starts: &[(usize, usize)], byte: u64) -> usize {
    let i = starts.partition_point(|&(b, _)| b as u64 <= byte);
    if i == 0 {
        0
    } else {
        starts[i - 1].1
    }
}

/// One data row: a value for every column (an extra column may be empty), in SI units.
fn parse_row(
    rec: &csv::StringRecord,
    line: usize,
    header_line: usize,
    columns: &[Column],
    ambient_pa: f64,
) -> Result<Row, MeasurementError> {
    if rec.len() != columns.len() {
        return Err(MeasurementError::Ragged {
            line,
            header_line,
            expected: columns.len(),
            found: rec.len(),
        });
    }
    let mut row = Row {
        line,
        settings: Vec::new(),
        replicates_m: Vec::new(),
        extra: Vec::new(),
    };
    for (cell, col) in rec.iter().zip(columns) {
        let bad = |reason: &str| MeasurementError::BadCell {
            line,
            column: col.header.clone(),
            cell: cell.to_string(),
            reason: reason.to_string(),
        };
        let value = if cell.is_empty() {
            if matches!(col.kind, Kind::Extra { .. }) {
                row.extra.push(f64::NAN);
                continue;
            }
            return Err(bad(
                "is empty: settings and replicates need a value in every row",
            ));
        } else {
            let v: f64 = cell.parse().map_err(|_| {
                bad("is not a number (write it in the column's unit, without the unit)")
            })?;
            if !v.is_finite() {
                return Err(bad("is not a finite number"));
            }
            v
        };
        match &col.kind {
            Kind::Setting { key, unit } => row
                .settings
                .push((key.clone(), unit.to_si(value, ambient_pa))),
            Kind::Replicate { unit } => row.replicates_m.push(unit.to_si(value, ambient_pa)),
            Kind::Extra { unit } => row.extra.push(match unit {
                Some(u) => u.to_si(value, ambient_pa),
                None => value,
            }),
        }
    }
    Ok(row)
}

/// Parse a measurement CSV. `ambient_pa` is the ambient pressure that gauge units add.
pub fn parse_measurements(text: &str, ambient_pa: f64) -> Result<Measurements, MeasurementError> {
    let (kept, starts) = strip(text);
    let line_of = |rec: &csv::StringRecord| {
        rec.position()
            .map_or(0, |p| original_line(&starts, p.byte()))
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(kept.as_bytes());
    let mut records = reader.records();
    let csv_err = |e: csv::Error| MeasurementError::Csv {
        line: e.position().map_or(0, |p| original_line(&starts, p.byte())),
        message: e.to_string(),
    };
    let header = records
        .next()
        .ok_or(MeasurementError::Empty)?
        .map_err(csv_err)?;
    let header_line = line_of(&header);
    let mut columns = Vec::new();
    for (i, h) in header.iter().enumerate() {
        if header.iter().take(i).any(|prev| prev == h) {
            return Err(MeasurementError::DuplicateColumn {
                line: header_line,
                column: h.to_string(),
            });
        }
        columns.push(column(h, header_line)?);
    }
    let replicate_names: Vec<String> = columns
        .iter()
        .filter(|c| matches!(c.kind, Kind::Replicate { .. }))
        .map(|c| c.header.clone())
        .collect();
    if replicate_names.len() < 2 {
        return Err(MeasurementError::TooFewReplicates {
            line: header_line,
            columns: replicate_names,
        });
    }
    let name_of = |c: &Column| split_header(&c.header).map(|(n, _)| n).unwrap_or_default();
    let settings_keys: Vec<String> = columns
        .iter()
        .filter_map(|c| match &c.kind {
            Kind::Setting { key, .. } => Some(key.clone()),
            _ => None,
        })
        .collect();
    let extra_columns: Vec<String> = columns
        .iter()
        .filter(|c| matches!(c.kind, Kind::Extra { .. }))
        .map(name_of)
        .collect();
    if let Some(dup) = extra_columns
        .iter()
        .enumerate()
        .find(|(i, n)| extra_columns[..*i].contains(n))
    {
        return Err(MeasurementError::DuplicateColumn {
            line: header_line,
            column: dup.1.clone(),
        });
    }

    let mut rows = Vec::new();
    for rec in records {
        let rec = rec.map_err(csv_err)?;
        let line = line_of(&rec);
        rows.push(parse_row(&rec, line, header_line, &columns, ambient_pa)?);
    }
    if rows.is_empty() {
        return Err(MeasurementError::NoRows { header_line });
    }
    Ok(Measurements {
        settings_keys,
        extra_columns,
        rows,
    })
}

/// Read and parse a measurement CSV file.
pub fn load(path: &Path, ambient_pa: f64) -> Result<Measurements, MeasurementError> {
    let text = std::fs::read_to_string(path).map_err(|error| MeasurementError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    parse_measurements(&text, ambient_pa)
}

#[cfg(test)]
mod tests {
    use super::*;

    const AMB: f64 = 101_325.0;
    const TABLE2: &str = "\
recovery.volume [cm3],recovery.precharge [Pa],x_stop_1 [m],x_stop_2 [m],x_stop_3 [m],x_theory [m]
42,700000,0.4036,0.3985,0.4012,0.3974
42,400000,0.4308,0.4213,0.4265,0.4225
";

    fn parse(text: &str) -> Result<Measurements, MeasurementError> {
        parse_measurements(text, AMB)
    }

    fn fails(text: &str, fragments: &[&str]) -> MeasurementError {
        let e = parse(text).expect_err("accepted");
        let msg = e.to_string();
        for f in fragments {
            assert!(msg.contains(f), "message lacks `{f}`:\n{msg}");
        }
        e
    }

    #[test]
    fn parses_settings_replicates_and_extras() {
        let m = parse(TABLE2).unwrap();
        assert_eq!(m.settings_keys, ["recovery.volume", "recovery.precharge"]);
        assert_eq!(m.extra_columns, ["x_theory"]);
        assert_eq!(m.rows.len(), 2);
        assert_eq!(m.replicates(), 3);
        let r = &m.rows[0];
        assert_eq!(r.line, 2);
        assert!((r.setting("recovery.volume").unwrap() - 4.2e-5).abs() < 1e-18);
        assert_eq!(r.setting("recovery.precharge"), Some(700_000.0));
        assert_eq!(r.replicates_m, [0.4036, 0.3985, 0.4012]);
        assert!((r.mean_m() - 0.401_1).abs() < 1e-4);
        // The paper's sum of squares for this row, 1.302e-5 m^2, over n - 1 = 2.
        assert!((r.sample_variance_m2() * 2.0 - 1.302e-5).abs() < 1e-8);
        assert_eq!(m.extra(r, "x_theory"), Some(0.3974));
    }

    #[test]
    fn the_shipped_table2_file_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/table2-calibration.csv");
        let m = load(&path, AMB).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(m.rows.len(), 6);
        assert_eq!(m.replicates(), 3);
        assert_eq!(m.settings_keys, ["recovery.volume", "recovery.precharge"]);
        assert_eq!(m.extra_columns, ["x_theory"]);
        let volumes: Vec<f64> = m
            .rows
            .iter()
            .map(|r| r.setting("recovery.volume").unwrap())
            .collect();
        assert!(volumes
            .iter()
            .all(|v| [4.2e-5, 8.4e-5].iter().any(|w| (v - w).abs() < 1e-15)));
    }

    #[test]
    fn comments_blank_lines_units_and_gauge() {
        let text = "\
# Table 2, converted
\n\
recovery.volume [l], recovery.precharge [barg], machine.mass [g], lines.exhaust.flow_coefficient, x_stop_1 [mm], x_stop_2 [cm], note\n\
\n\
# first setting\n\
0.042, 3, 34000, 0.35, 403.6, 39.85, 7\n\
   \n\
0.084, 0, 34000, 0.35, 372.1, 37.85,\n";
        let m = parse(text).unwrap();
        assert_eq!(
            m.settings_keys,
            [
                "recovery.volume",
                "recovery.precharge",
                "machine.mass",
                "lines.exhaust.flow_coefficient"
            ]
        );
        let r = &m.rows[0];
        assert_eq!(r.line, 6);
        assert_eq!(r.setting("recovery.precharge"), Some(300_000.0 + AMB));
        assert_eq!(r.setting("machine.mass"), Some(34.0));
        assert!((r.replicates_m[0] - 0.4036).abs() < 1e-12);
        assert!((r.replicates_m[1] - 0.3985).abs() < 1e-12);
        assert_eq!(m.extra(r, "note"), Some(7.0));
        assert_eq!(m.rows[1].line, 8);
        assert_eq!(m.rows[1].setting("recovery.precharge"), Some(AMB));
        assert!(m.extra(&m.rows[1], "note").unwrap().is_nan());
    }

    #[test]
    fn empty_file_and_no_rows() {
        assert!(matches!(fails("", &["empty"]), MeasurementError::Empty));
        fails("# only a comment\n\n", &["empty"]);
        let e = fails("x_stop_1 [m],x_stop_2 [m]\n", &["no data rows", "line 1"]);
        assert!(matches!(e, MeasurementError::NoRows { .. }));
    }

    #[test]
    fn replicate_columns_required() {
        fails(
            "recovery.volume [cm3],x_theory [m]\n42,0.4\n",
            &["at least two", "found none"],
        );
        let e = fails(
            "recovery.volume [cm3],x_stop_1 [m]\n42,0.4\n",
            &["at least two", "x_stop_1 [m]"],
        );
        assert!(matches!(e, MeasurementError::TooFewReplicates { .. }));
    }

    #[test]
    fn ragged_rows() {
        let e = fails(
            "x_stop_1 [m],x_stop_2 [m]\n0.4,0.41\n0.4\n",
            &["line 3", "1 cells", "2 columns"],
        );
        assert!(matches!(e, MeasurementError::Ragged { line: 3, .. }));
        fails(
            "x_stop_1 [m],x_stop_2 [m]\n0.4,0.41,0.42\n",
            &["line 2", "3 cells"],
        );
    }

    #[test]
    fn bad_cells() {
        let e = fails(
            "x_stop_1 [m],x_stop_2 [m]\n0.4,abc\n",
            &["line 2", "x_stop_2 [m]", "`abc`", "not a number"],
        );
        assert!(matches!(e, MeasurementError::BadCell { .. }));
        fails(
            "x_stop_1 [m],x_stop_2 [m]\n0.4,\n",
            &["line 2", "x_stop_2", "empty"],
        );
        fails("x_stop_1 [m],x_stop_2 [m]\n0.4,NaN\n", &["finite"]);
        fails(
            "recovery.volume [cm3],x_stop_1 [m],x_stop_2 [m]\n42 cm3,0.4,0.41\n",
            &["recovery.volume [cm3]", "without the unit"],
        );
    }

    #[test]
    fn unknown_key_column() {
        let e = fails(
            "recovery.volum [cm3],x_stop_1 [m],x_stop_2 [m]\n42,0.4,0.41\n",
            &["line 1", "recovery.volum [cm3]", "not a parameter key"],
        );
        assert!(matches!(e, MeasurementError::UnknownKey { .. }));
        fails(
            "machine.volume [cm3],x_stop_1 [m],x_stop_2 [m]\n42,0.4,0.41\n",
            &["did you mean recovery.volume"],
        );
    }

    #[test]
    fn unit_mismatch() {
        let e = fails(
            "recovery.volume [kg],x_stop_1 [m],x_stop_2 [m]\n42,0.4,0.41\n",
            &["recovery.volume [kg]", "volume", "`kg`", "cm3"],
        );
        assert!(matches!(e, MeasurementError::UnitMismatch { .. }));
        fails(
            "recovery.volume,x_stop_1 [m],x_stop_2 [m]\n42,0.4,0.41\n",
            &["recovery.volume", "no unit"],
        );
        fails(
            "x_stop_1 [m],x_stop_2 [s]\n0.4,0.41\n",
            &["x_stop_2 [s]", "length"],
        );
        fails(
            "x_stop_1 [m],x_stop_2 [m],foo [furlong]\n0.4,0.41,1\n",
            &["foo [furlong]", "unknown unit"],
        );
    }

    #[test]
    fn malformed_and_duplicate_headers() {
        fails(
            "x_stop_1 [m,x_stop_2 [m]\n0.4,0.41\n",
            &["x_stop_1 [m", "`]`"],
        );
        let e = fails(
            "x_stop_1 [m],x_stop_1 [m]\n0.4,0.41\n",
            &["x_stop_1 [m]", "twice"],
        );
        assert!(matches!(e, MeasurementError::DuplicateColumn { .. }));
        fails(
            "x_stop_1 [m],x_stop_2 [m],note [m],note [mm]\n0.4,0.41,1,2\n",
            &["note", "twice"],
        );
    }

    #[test]
    fn io_error_names_the_file() {
        let e = load(Path::new("/nonexistent/m.csv"), AMB).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/m.csv"), "{e}");
    }
}
