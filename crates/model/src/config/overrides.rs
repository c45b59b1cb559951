//! Key paths (`a.b."c.d"`) and `--set KEY=VALUE` overrides, applied to the parsed TOML tree
//! before anything is converted, so an override is checked exactly like the file's own value.

use toml::{Table, Value};

use super::ConfigError;

/// `a.b."c.d"` -> ["a", "b", "c.d"].
pub(super) fn split_key(key: &str) -> Result<Vec<String>, String> {
    let mut segs = Vec::new();
    let mut chars = key.trim().chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        let mut seg = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            let mut closed = false;
            for c in chars.by_ref() {
                if c == '"' {
                    closed = true;
                    break;
                }
                seg.push(c);
            }
            if !closed {
                return Err("unclosed quote in the key".to_string());
            }
            while chars.peek().is_some_and(|c| c.is_whitespace()) {
                chars.next();
            }
        } else {
            while let Some(&c) = chars.peek() {
                if c == '.' {
                    break;
                }
                seg.push(c);
                chars.next();
            }
            seg = seg.trim().to_string();
            if seg.is_empty() {
                return Err("empty segment in the key (two dots, or a dot at an end)".to_string());
            }
        }
        segs.push(seg);
        match chars.next() {
            None => return Ok(segs),
            Some('.') => continue,
            Some(c) => return Err(format!("unexpected `{c}` after a quoted segment")),
        }
    }
}

pub(super) fn quote_segment(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        s.to_string()
    } else {
        format!("\"{s}\"")
    }
}

pub(super) fn join_key(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        quote_segment(name)
    } else {
        format!("{prefix}.{}", quote_segment(name))
    }
}

/// Split `KEY=VALUE` (at the first `=`) for `--set`.
pub fn parse_override(s: &str) -> Result<(String, String), ConfigError> {
    let bad = |reason: &str| ConfigError::BadOverride {
        text: s.to_string(),
        reason: reason.to_string(),
    };
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE, e.g. recovery.precharge=400kPa"))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(bad("the key before `=` is empty"));
    }
    split_key(k).map_err(|r| bad(&r))?;
    Ok((k.to_string(), v.trim().to_string()))
}

/// A `--set` value: a TOML value if it parses as one (`400`, `0.35`, `true`, `"x"`,
/// `["0 N", "400 N"]`), else the plain string (`400kPa`, `recovered`).
fn override_value(text: &str) -> Value {
    text.trim()
        .parse::<Value>()
        .unwrap_or_else(|_| Value::String(text.trim().to_string()))
}

/// Put one override into the tree, creating missing tables; returns the key's segments.
pub(super) fn apply_override(
    tree: &mut Table,
    key: &str,
    value: &str,
) -> Result<Vec<String>, ConfigError> {
    let text = format!("{key}={value}");
    let segs = split_key(key).map_err(|reason| ConfigError::BadOverride {
        text: text.clone(),
        reason,
    })?;
    #[allow(clippy::expect_used)] // invariant: split_key returns at least one segment
    let (last, parents) = segs.split_last().expect("split_key gives a segment");
    let mut t: &mut Table = tree;
    for (i, s) in parents.iter().enumerate() {
        t = match t
            .entry(s.clone())
            .or_insert_with(|| Value::Table(Table::new()))
        {
            Value::Table(inner) => inner,
            other => {
                return Err(ConfigError::BadOverride {
                    text,
                    reason: format!(
                        "`{}` is a {}, not a table: it has no key `{}`",
                        segs[..=i].join("."),
                        other.type_str(),
                        segs[i + 1]
                    ),
                })
            }
        };
    }
    t.insert(last.clone(), override_value(value));
    Ok(segs)
}
