//! A config's own text, through `toml_edit`: set keys to new values in the unit the text wrote
//! (comments and layout kept; inline tables and dotted keys too), and read the comments around
//! every key with its line, for the sign-off report's provenance.

use std::ops::Range;

use toml_edit::{Document, DocumentMut, InlineTable, Item, Table, TableLike, Value};

use crate::units::{self, Dim, Unit};

use super::keys::key_dim;
use super::overrides::split_key;
use super::ConfigError;

/// The new value of an edited key.
#[derive(Clone, Debug, PartialEq)]
pub enum NewValue {
    /// An SI value, written in the unit the text already uses for the key (SI if none).
    Si(f64),
    /// TOML value text as given on the command line (`supply`, `"x"`, `[1, 2]`, `0.3`).
    Raw(String),
}

/// One edit of a config text: the key path, its value and the note for its trailing comment.
#[derive(Clone, Debug, PartialEq)]
pub struct Edit {
    pub key: String,
    pub value: NewValue,
    pub note: String,
}

/// `text` with every edit applied in order; a missing key is added to its table (created at the
/// end when absent). The note replaces the value's trailing comment; a key inside an inline
/// table gets it on the inline table's line.
pub fn edit_values(text: &str, edits: &[Edit], ambient_pa: f64) -> Result<String, ConfigError> {
    let mut doc: DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| ConfigError::Syntax {
                message: e.to_string().trim_end().to_string(),
            })?;
    let mut notes: Vec<(Vec<String>, String)> = Vec::new();
    for e in edits {
        let segs = split_key(&e.key).map_err(|reason| edit_error(&e.key, reason))?;
        let inline_at = set_value(&mut doc, e, &segs, ambient_pa)?;
        if let Some(n) = inline_at {
            let path = segs[..n].to_vec();
            match notes.iter_mut().find(|(p, _)| *p == path) {
                Some((_, note)) => note.push_str(&format!("; {}", e.note)),
                None => notes.push((path, e.note.clone())),
            }
        }
    }
    for (path, note) in &notes {
        if let Some(v) = item_mut(doc.as_item_mut(), path).and_then(Item::as_value_mut) {
            v.decor_mut().set_suffix(format!("  # {note}"));
        }
    }
    Ok(doc.to_string())
}

fn edit_error(key: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError::Edit {
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// Set one key; returns the length of the path of the outermost inline table holding it.
fn set_value(
    doc: &mut DocumentMut,
    e: &Edit,
    segs: &[String],
    ambient_pa: f64,
) -> Result<Option<usize>, ConfigError> {
    let (leaf, parents) = segs
        .split_last()
        .ok_or_else(|| edit_error(&e.key, "empty key"))?;
    let mut item = doc.as_item_mut();
    let mut inline_at = None;
    for (i, s) in parents.iter().enumerate() {
        if inline_at.is_none() && item.is_inline_table() {
            inline_at = Some(i);
        }
        let new = if inline_at.is_some() {
            Item::Value(Value::InlineTable(InlineTable::new()))
        } else {
            Item::Table(Table::new())
        };
        let t = item
            .as_table_like_mut()
            .ok_or_else(|| not_table(e, &segs[..i]))?;
        item = t.entry(s).or_insert(new);
    }
    if inline_at.is_none() && item.is_inline_table() {
        inline_at = Some(parents.len());
    }
    let t = item
        .as_table_like_mut()
        .ok_or_else(|| not_table(e, parents))?;
    let old = match t.get(leaf) {
        None => None,
        Some(Item::Value(v)) => Some(v),
        Some(_) => return Err(edit_error(&e.key, "it is a table, not a value")),
    };
    let mut v = new_value(&e.key, &e.value, old, ambient_pa)?;
    if let Some(old) = old {
        *v.decor_mut() = old.decor().clone();
    }
    if inline_at.is_none() {
        v.decor_mut().set_suffix(format!("  # {}", e.note));
    }
    // In place: `insert` on a present key would reformat the key and drop the comments above.
    match t.get_mut(leaf) {
        Some(slot) => *slot = Item::Value(v),
        None => {
            t.insert(leaf, Item::Value(v));
        }
    }
    Ok(inline_at)
}

fn not_table(e: &Edit, path: &[String]) -> ConfigError {
    edit_error(&e.key, format!("`{}` is not a table", path.join(".")))
}

/// The item at `path`, through standard, dotted and inline tables.
fn item_mut<'d>(mut item: &'d mut Item, path: &[String]) -> Option<&'d mut Item> {
    for s in path {
        item = item.as_table_like_mut()?.get_mut(s)?;
    }
    Some(item)
}

fn item_at<'d>(mut item: &'d Item, path: &[String]) -> Option<&'d Item> {
    for s in path {
        item = item.as_table_like()?.get(s)?;
    }
    Some(item)
}

/// The TOML value to write: an SI value in the unit of `old` (a bare number stays a bare SI
/// number; a new key gets the SI unit), or raw TOML text (a plain word becomes a string).
fn new_value(
    key: &str,
    value: &NewValue,
    old: Option<&Value>,
    ambient_pa: f64,
) -> Result<Value, ConfigError> {
    let si = match value {
        NewValue::Raw(t) => {
            let t = t.trim();
            return Ok(t.parse::<Value>().unwrap_or_else(|_| Value::from(t)));
        }
        NewValue::Si(x) => *x,
    };
    let dim = key_dim(key).unwrap_or(Dim::Dimensionless);
    let text = match old {
        Some(Value::String(s)) => match units::parse_parts(s.value(), dim) {
            Ok((_, unit)) => in_unit(si, &unit, ambient_pa),
            Err(_) => in_si(si, dim),
        },
        Some(Value::Integer(_) | Value::Float(_)) => units::sig(si, 7),
        _ => in_si(si, dim),
    };
    text.parse::<Value>()
        .map_err(|e| edit_error(key, format!("the new value `{text}` is not TOML: {e}")))
}

/// `"12.5 kPa"`: an SI value in a unit (gauge units measured from the ambient pressure).
fn in_unit(si: f64, unit: &Unit, ambient_pa: f64) -> String {
    let base = if unit.gauge { si - ambient_pa } else { si };
    let v = (base - unit.offset) / unit.factor;
    match unit.name {
        "" => units::sig(v, 7),
        name => format!("\"{} {name}\"", units::sig(v, 7)),
    }
}

fn in_si(si: f64, dim: Dim) -> String {
    match dim.si_unit() {
        "" => units::sig(si, 7),
        u => format!("\"{} {u}\"", units::sig(si, 7)),
    }
}

/// The unit a config text writes `key` in, when it writes it as a string with a unit.
pub fn written_unit(text: &str, key: &str) -> Option<Unit> {
    let doc = Document::parse(text).ok()?;
    let segs = split_key(key).ok()?;
    let s = item_at(doc.as_item(), &segs)?.as_str()?;
    let dim = key_dim(key).unwrap_or(Dim::Dimensionless);
    units::parse_parts(s, dim).ok().map(|(_, u)| u)
}

// ------------------------------------------------------------------------------------------
// Comments around keys (provenance)
// ------------------------------------------------------------------------------------------

/// One `key = value` of a config (full dotted key) with the comments around it.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyComment {
    pub key: String,
    /// 1-based line of the key.
    pub line: usize,
    /// The value as the text writes it.
    pub text: String,
    /// The comment lines directly above it, joined; for a key right below another (no blank
    /// line, no comment of its own), that key's comment when it marks a source (PAPER, ...).
    pub above: String,
    /// `above` was taken from the key before.
    pub inherited: bool,
    /// The comment after the value on the same line (after an inline table's `}`).
    pub trailing: String,
}

/// A config's opening comment block and every key with its comments, in text order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Comments {
    pub preamble: Vec<String>,
    pub keys: Vec<KeyComment>,
}

/// A key found in the document: path, value span and the end of its line's outermost value.
struct Leaf {
    key: String,
    key_start: usize,
    value: Range<usize>,
    outer_end: usize,
}

fn collect(t: &dyn TableLike, prefix: &mut Vec<String>, outer: Option<usize>, out: &mut Vec<Leaf>) {
    for (name, item) in t.iter() {
        let key_start = t.key(name).and_then(|k| k.span()).map(|s| s.start);
        prefix.push(name.to_string());
        match item {
            Item::Table(sub) => collect(sub, prefix, None, out),
            Item::Value(Value::InlineTable(sub)) => {
                let end = outer.or(sub.span().map(|s| s.end));
                collect(sub, prefix, end, out)
            }
            Item::Value(v) => {
                if let (Some(key_start), Some(value)) = (key_start, v.span()) {
                    out.push(Leaf {
                        key: prefix.join("."),
                        key_start,
                        outer_end: outer.unwrap_or(value.end),
                        value,
                    });
                }
            }
            Item::ArrayOfTables(_) | Item::None => {}
        }
        prefix.pop();
    }
}

/// The comments of a config text (empty when it is not valid TOML).
pub fn key_comments(text: &str) -> Comments {
    let Ok(doc) = Document::parse(text) else {
        return Comments::default();
    };
    let mut leaves = Vec::new();
    collect(doc.as_table(), &mut Vec::new(), None, &mut leaves);
    leaves.sort_by_key(|l| l.key_start);
    let lines: Vec<&str> = text.lines().collect();
    let (preamble, body_start) = preamble(&lines);
    let line_of = |offset: usize| text[..offset.min(text.len())].matches('\n').count();
    let marked = |c: &str| c.contains("PAPER") || c.contains("ENGINEERING ESTIMATE");
    let mut keys = Vec::new();
    let mut group: Option<String> = None;
    let mut prev_end: Option<usize> = None;
    for l in leaves {
        let line = line_of(l.key_start);
        let end = line_of(l.outer_end);
        if prev_end.is_none_or(|p| p + 1 < line) {
            group = None;
        }
        let own = above(&lines, line, body_start);
        let inherited = own.is_empty() && group.as_deref().is_some_and(marked);
        let shown = match (&group, inherited) {
            (Some(g), true) => g.clone(),
            _ => own.clone(),
        };
        if !own.is_empty() {
            group = Some(own);
        }
        prev_end = Some(end);
        keys.push(KeyComment {
            key: l.key,
            line: line + 1,
            text: text[l.value].to_string(),
            above: shown,
            inherited,
            trailing: trailing(&text[l.outer_end.min(text.len())..]),
        });
    }
    Comments { preamble, keys }
}

/// The opening comment block (up to the first blank or other line) and the index after it.
fn preamble(lines: &[&str]) -> (Vec<String>, usize) {
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim();
        match t.strip_prefix('#') {
            Some(c) => out.push(c.trim().to_string()),
            None if t.is_empty() && out.is_empty() => {}
            None => return (out, i),
        }
    }
    (out, lines.len())
}

/// The comment lines directly above line `line` (0-based), not reaching into the preamble.
fn above(lines: &[&str], line: usize, body_start: usize) -> String {
    let mut out = Vec::new();
    for l in lines[body_start.min(line)..line].iter().rev() {
        match l.trim().strip_prefix('#') {
            Some(c) => out.push(c.trim()),
            None => break,
        }
    }
    out.reverse();
    out.join(" ")
}

/// The comment after a value: `rest` is the text after it.
fn trailing(rest: &str) -> String {
    let line = rest.lines().next().unwrap_or("");
    match line.trim_start().strip_prefix('#') {
        Some(c) => c.trim().to_string(),
        None => String::new(),
    }
}

// ------------------------------------------------------------------------------------------
// The calibration note
// ------------------------------------------------------------------------------------------

/// What `recovol calibrate --write-config` notes on each fitted value.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrationNote {
    /// The data file, as given to `--data`.
    pub data_file: String,
    /// The fitted keys, as given to `--fit`.
    pub fit: Vec<String>,
    /// The RMS error of the fit, m.
    pub rms_m: Option<f64>,
}

impl CalibrationNote {
    /// `calibrated{se}: recovol calibrate --data FILE --fit K1,K2 (RMS X mm)`; `se` is
    /// `" +- 3.2 N"` or empty.
    pub fn render(&self, se: &str) -> String {
        let rms = self
            .rms_m
            .map(|r| format!(" (RMS {:.2} mm)", r * 1e3))
            .unwrap_or_default();
        format!(
            "calibrated{se}: recovol calibrate --data {} --fit {}{rms}",
            self.data_file,
            self.fit.join(",")
        )
    }

    /// Read back from a comment that contains such a note.
    pub fn parse(note: &str) -> Option<CalibrationNote> {
        let i = note.find("--data ")?;
        let rest = &note[i + "--data ".len()..];
        let (data, rest) = rest.split_once(" --fit ")?;
        let fit_end = rest.find(" (").unwrap_or(rest.len());
        let fit = rest[..fit_end]
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect();
        let rms_m = rest
            .find("(RMS ")
            .and_then(|j| rest[j + 5..].split_whitespace().next())
            .and_then(|s| s.parse::<f64>().ok())
            .map(|mm| mm * 1e-3);
        Some(CalibrationNote {
            data_file: data.trim().to_string(),
            fit,
            rms_m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_str;

    /// A config in the forms the old line editors broke on: top-level dotted keys, an inline
    /// table, trailing comments, bare SI numbers.
    const TEXT: &str = r#"# Rig 7: the test bench
# second line

# PAPER: table 1
machine.mass = "34 kg"
machine.dry_friction = "60 N"  # ENGINEERING ESTIMATE: catalogue
machine.viscous_friction = 40

[cylinder]
bore = "32 mm"
rod = "12 mm"
stroke = "500 mm"
dead_volume_work = "171 cm3"
dead_volume_exhaust = "75.6 cm3"
rated_pressure = "10 barg"

[supply]
pressure = "5.3 barg"  # PAPER: p_s

[lines]
supply = { area = "78.5 mm2", flow_coefficient = 0.24 }  # PAPER: both
exhaust = { area = "78.5 mm2", flow_coefficient = 0.35 }

[recovery]
volume = "42 cm3"
precharge = "400 kPa"
switch_at = 0.2
"#;

    fn edit(key: &str, si: f64) -> Edit {
        Edit {
            key: key.to_string(),
            value: NewValue::Si(si),
            note: format!("set {key}"),
        }
    }

    fn edited(edits: &[Edit]) -> String {
        let out = edit_values(TEXT, edits, units::STANDARD_ATMOSPHERE_PA)
            .unwrap_or_else(|e| panic!("{e}"));
        parse_str(&out, &[]).unwrap_or_else(|e| panic!("{e}\n{out}"));
        out
    }

    fn line_of<'t>(text: &'t str, start: &str) -> &'t str {
        text.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no line `{start}` in\n{text}"))
    }

    #[test]
    fn dotted_top_level_key_keeps_its_unit_and_comment_above() {
        let out = edited(&[edit("machine.mass", 40.0)]);
        assert_eq!(
            line_of(&out, "machine.mass"),
            "machine.mass = \"40.00000 kg\"  # set machine.mass"
        );
        assert!(out.contains("# PAPER: table 1\nmachine.mass"), "{out}");
        let p = parse_str(&out, &[]).unwrap();
        assert_eq!(p.machine.mass_kg, 40.0);
        assert_eq!(p.machine.dry_friction_n, 60.0);
    }

    #[test]
    fn inline_table_member_is_edited_in_place() {
        let out = edited(&[
            edit("lines.supply.area", 80e-6),
            edit("lines.supply.flow_coefficient", 0.3),
        ]);
        assert_eq!(
            line_of(&out, "supply = "),
            "supply = { area = \"80.00000 mm2\", flow_coefficient = 0.3000000 }  \
             # set lines.supply.area; set lines.supply.flow_coefficient"
        );
        let p = parse_str(&out, &[]).unwrap();
        assert!((p.get_si("lines.supply.area").unwrap() - 80e-6).abs() < 1e-18);
        assert_eq!(p.get_si("lines.exhaust.flow_coefficient").unwrap(), 0.35);
    }

    #[test]
    fn trailing_comment_is_replaced_by_the_note_others_kept() {
        let out = edited(&[edit("machine.dry_friction", 61.25)]);
        assert_eq!(
            line_of(&out, "machine.dry_friction"),
            "machine.dry_friction = \"61.25000 N\"  # set machine.dry_friction"
        );
        assert!(
            out.contains("pressure = \"5.3 barg\"  # PAPER: p_s"),
            "{out}"
        );
        // Nothing else changed.
        let rest = |t: &str| {
            t.lines()
                .filter(|l| !l.starts_with("machine.dry_friction"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(rest(&out), rest(TEXT));
    }

    #[test]
    fn bare_si_number_stays_bare_and_gauge_stays_gauge() {
        let out = edited(&[
            edit("machine.viscous_friction", 45.5),
            edit("recovery.switch_at", 0.25),
            edit("supply.pressure", 600e3 + units::STANDARD_ATMOSPHERE_PA),
        ]);
        assert!(
            out.contains("machine.viscous_friction = 45.50000  # set"),
            "{out}"
        );
        assert!(out.contains("switch_at = 0.2500000  # set"), "{out}");
        assert!(out.contains("pressure = \"6.000000 barg\"  # set"), "{out}");
        let p = parse_str(&out, &[]).unwrap();
        assert_eq!(p.machine.viscous_friction_n_s_m, 45.5);
        assert!((p.supply.pressure_pa - 701_325.0).abs() < 1e-6);
    }

    #[test]
    fn absent_keys_and_tables_are_added() {
        let mut edits = vec![edit("recovery.valve_delay", 0.004)];
        edits.push(Edit {
            key: "recovery.precharge_source".into(),
            value: NewValue::Raw("supply".into()),
            note: "set by --set".into(),
        });
        edits.push(edit("heat.coefficient", 20.0));
        let out = edited(&edits);
        assert!(
            out.contains("valve_delay = \"0.004000000 s\"  # set"),
            "{out}"
        );
        assert!(out.contains("precharge_source = \"supply\"  # set by --set"));
        assert!(
            out.contains("[heat]\ncoefficient = \"20.00000 W/(m2 K)\""),
            "{out}"
        );
        let p = parse_str(&out, &[]).unwrap();
        assert_eq!(p.recovery.valve_delay_s, 0.004);
        assert_eq!(p.heat.map(|h| h.coefficient_w_m2_k), Some(20.0));
    }

    #[test]
    fn a_value_is_not_a_table() {
        let e = edit_values(TEXT, &[edit("recovery.volume.x", 1.0)], 1e5).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cannot edit `recovery.volume.x` in the config text: `recovery.volume` is not a table"
        );
        assert!(matches!(
            edit_values("a = [", &[], 1e5),
            Err(ConfigError::Syntax { .. })
        ));
    }

    #[test]
    fn written_units() {
        assert_eq!(
            written_unit(TEXT, "machine.mass").map(|u| u.name),
            Some("kg")
        );
        assert_eq!(
            written_unit(TEXT, "lines.supply.area").map(|u| u.name),
            Some("mm2")
        );
        assert_eq!(written_unit(TEXT, "recovery.switch_at"), None);
        assert_eq!(written_unit(TEXT, "heat.coefficient"), None);
    }

    #[test]
    fn comments_of_dotted_inline_and_trailing() {
        let c = key_comments(TEXT);
        assert_eq!(c.preamble, vec!["Rig 7: the test bench", "second line"]);
        let k = |key: &str| {
            c.keys
                .iter()
                .find(|k| k.key == key)
                .unwrap_or_else(|| panic!("no {key}"))
        };
        assert_eq!(k("machine.mass").line, 5);
        assert_eq!(k("machine.mass").text, "\"34 kg\"");
        assert_eq!(k("machine.mass").above, "PAPER: table 1");
        let f = k("machine.dry_friction");
        assert_eq!((f.inherited, f.above.as_str()), (true, "PAPER: table 1"));
        assert_eq!(f.trailing, "ENGINEERING ESTIMATE: catalogue");
        let a = k("lines.supply.area");
        assert_eq!((a.line, a.text.as_str()), (21, "\"78.5 mm2\""));
        assert_eq!(a.trailing, "PAPER: both");
        assert_eq!(k("lines.supply.flow_coefficient").trailing, "PAPER: both");
        assert_eq!(k("lines.exhaust.area").trailing, "");
        assert_eq!(k("recovery.switch_at").text, "0.2");
        let order: Vec<&str> = c.keys.iter().map(|k| k.key.as_str()).collect();
        assert_eq!(
            order[..3],
            [
                "machine.mass",
                "machine.dry_friction",
                "machine.viscous_friction"
            ]
        );
        assert_eq!(order.len(), 17);
    }

    #[test]
    fn comments_in_standard_tables() {
        let text =
            "# Machine X: the test rig\n# second\n\n[machine]\n# PAPER: m\nmass = \"34 kg\"\n\
             dry_friction = \"61.5 N\"  # calibrated +- 3.2 N: recovol calibrate --data \
             d/t 2.csv --fit machine.dry_friction,recovery.switch_at (RMS 2.10 mm)\n\
             [lines.supply]\narea = \"1 # 2\" # a\n";
        let c = key_comments(text);
        assert_eq!(c.preamble, vec!["Machine X: the test rig", "second"]);
        let l = &c.keys;
        assert_eq!(l[0].key, "machine.mass");
        assert_eq!(l[0].above, "PAPER: m");
        assert_eq!(l[1].text, "\"61.5 N\"");
        assert!(l[1].trailing.starts_with("calibrated"));
        assert_eq!(l[2].key, "lines.supply.area");
        assert_eq!(l[2].text, "\"1 # 2\"");
        assert_eq!(l[2].trailing, "a");
        let g =
            key_comments("[l]\n# PAPER: both\narea = 1\nmu = 2\n\nk = 3\n# note\nq = 1\nr = 2\n")
                .keys;
        assert!(g[1].inherited && g[1].above == "PAPER: both");
        assert!(!g[2].inherited && g[2].above.is_empty());
        assert!(!g[4].inherited && g[4].above.is_empty());
        let n = CalibrationNote::parse(&l[1].trailing).unwrap();
        assert_eq!(n.data_file, "d/t 2.csv");
        assert_eq!(n.fit, vec!["machine.dry_friction", "recovery.switch_at"]);
        assert!((n.rms_m.unwrap() - 2.1e-3).abs() < 1e-12);
        assert_eq!(key_comments("a = ["), Comments::default());
    }

    #[test]
    fn calibration_note_round_trip() {
        let n = CalibrationNote {
            data_file: "data/table 2.csv".into(),
            fit: vec!["machine.dry_friction".into(), "recovery.switch_at".into()],
            rms_m: Some(2.104e-3),
        };
        let text = n.render(" +- 3.2 N");
        assert_eq!(
            text,
            "calibrated +- 3.2 N: recovol calibrate --data data/table 2.csv \
             --fit machine.dry_friction,recovery.switch_at (RMS 2.10 mm)"
        );
        let back = CalibrationNote::parse(&text).unwrap();
        assert_eq!((back.data_file, back.fit), (n.data_file, n.fit));
        assert!((back.rms_m.unwrap() - 2.10e-3).abs() < 1e-12);
    }
}
