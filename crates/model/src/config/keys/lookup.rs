//! Look-ups in the key table: every key, the keys of a table, a numeric key by name with its
//! dimension and range, and the suggestions for a misspelt key.

use crate::units::Dim;

use super::{Key, Spec, KEYS, LINE_KEYS, SECTIONS};
use crate::config::ConfigError;

/// Every key, the lines' last.
pub(crate) fn keys() -> impl Iterator<Item = &'static Key> {
    KEYS.iter().chain(LINE_KEYS.iter())
}

/// The keys directly in table `table` (`"design"` gives `design.target_x`, not the limits).
pub(crate) fn keys_in(table: &str) -> impl Iterator<Item = &'static Key> + '_ {
    keys().filter(move |k| k.split().0 == table)
}

/// The key names a table allows, in order: its keys and its sub-tables.
pub(crate) fn allowed_names(table: &str) -> Vec<&'static str> {
    if table.is_empty() {
        return SECTIONS.iter().map(|s| s.name).collect();
    }
    let mut names: Vec<&'static str> = Vec::new();
    for k in keys() {
        let Some(rest) = k.name.strip_prefix(table).and_then(|r| r.strip_prefix('.')) else {
            continue;
        };
        let first = rest.split('.').next().unwrap_or(rest);
        if !names.contains(&first) {
            names.push(first);
        }
    }
    names
}

/// A numeric parameter key (`get_si`/`set_si` know it) by name.
pub(crate) fn param(key: &str) -> Option<&'static Key> {
    keys().find(|k| k.name == key && k.spec().is_some())
}

/// The range spec of a numeric parameter key.
pub(crate) fn spec_of(key: &str) -> Option<&'static Spec> {
    param(key).and_then(Key::spec)
}

/// The dimension of a numeric parameter key (`"recovery.volume"` -> `Dim::Volume`), for CSV
/// column headers and calibration bounds; None for keys that are not numeric parameters.
pub fn key_dim(key: &str) -> Option<Dim> {
    spec_of(key).map(|s| s.dim)
}

/// Whether `value` lies in the numeric parameter key's own allowed range (not checked against
/// the other keys: [`Params::validate`] does that): a cheap first test of a candidate value.
/// False for a key that is no numeric parameter.
pub fn in_own_range(key: &str, value: f64) -> bool {
    spec_of(key).is_some_and(|s| s.range.contains(value))
}

/// Every numeric parameter key that [`Params::get_si`] / [`Params::set_si`] know.
pub fn param_keys() -> Vec<&'static str> {
    keys()
        .filter(|k| k.spec().is_some())
        .map(|k| k.name)
        .collect()
}

pub(crate) fn unknown_param(key: &str) -> ConfigError {
    let keys = param_keys();
    let advice = match closest(key, &keys).as_slice() {
        [] => format!("the parameter keys are: {}", grouped(&keys)),
        close => format!(
            "did you mean {}? (the parameter keys are: {})",
            close.join(" or "),
            grouped(&keys)
        ),
    };
    ConfigError::UnknownParam {
        key: key.to_string(),
        advice,
    }
}

/// The candidates a misspelt `word` most likely means: the same last segment of a dotted
/// key, or an edit distance of at most a fifth of its length (at least 2); the nearest first.
pub(crate) fn closest<'a>(word: &str, candidates: &[&'a str]) -> Vec<&'a str> {
    let last = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
    let limit = (word.chars().count() / 5).max(2);
    let mut near: Vec<(usize, &str)> = candidates
        .iter()
        .map(|c| (strsim::levenshtein(word, c), *c))
        .filter(|(d, c)| *d <= limit || (last(c) == last(word) && word.contains('.')))
        .collect();
    near.sort();
    near.into_iter().take(3).map(|(_, c)| c).collect()
}

/// Dotted keys grouped by their table: `machine: mass, dry_friction; cylinder: bore, ...`.
fn grouped(keys: &[&str]) -> String {
    let mut groups: Vec<(&str, Vec<&str>)> = Vec::new();
    for k in keys {
        let (table, name) = k.rsplit_once('.').unwrap_or(("", k));
        match groups.iter_mut().find(|(t, _)| *t == table) {
            Some((_, names)) => names.push(name),
            None => groups.push((table, vec![name])),
        }
    }
    groups
        .iter()
        .map(|(t, names)| format!("{t}: {}", names.join(", ")))
        .collect::<Vec<_>>()
        .join("; ")
}
