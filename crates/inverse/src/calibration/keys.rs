//! The fitted keys and their values: the map of key to value the results carry ([`KeyMap`]),
//! the checks of a `--fit` request, the physical default bounds of a key, and a fit's values
//! applied to a config. Every module that reads a fit imports these, not the solver.

use schemars::JsonSchema;
use serde::ser::{SerializeMap, Serializer};
use serde::Serialize;

use recovol_model::config::{key_dim, ConfigError};
use recovol_model::params::{Bounds, Params};
use recovol_model::units::{readable, Dim};
use recovol_model::SimOptions;

use crate::calibration::measurements::{Measurements, Row};
use crate::error::{CalibrationError, InverseError};

use super::*;

/// The three keys that the config validates against each other (switch within the stroke):
/// written together, then validated once.
pub(super) const COORDINATE_KEYS: [&str; 3] = [
    "machine.coordinate_offset",
    "cylinder.stroke",
    "recovery.switch_at",
];

/// `(key, value)` pairs serialised as a JSON object in their order.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyMap<T>(pub Vec<(String, T)>);

impl<T> KeyMap<T> {
    pub fn get(&self, key: &str) -> Option<&T> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }
}

impl<T: Serialize> Serialize for KeyMap<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// A JSON object whose values are `T`s (its keys are config keys).
impl<T: JsonSchema> JsonSchema for KeyMap<T> {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> std::borrow::Cow<'static, str> {
        format!("KeyMap_of_{}", T::schema_name()).into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "object",
            "additionalProperties": generator.subschema_for::<T>(),
        })
    }
}

/// Describe a row's settings for messages: `recovery.volume = 4.2e-5 m3, ...`.
pub fn describe_settings(row: &Row) -> String {
    if row.settings.is_empty() {
        return "no settings".to_string();
    }
    row.settings
        .iter()
        .map(|(k, v)| {
            format!(
                "{k} = {}",
                readable(*v, key_dim(k).unwrap_or(Dim::Dimensionless))
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A value of `key` for messages, 4 significant digits in a readable unit: `134.5 N`,
/// `185.5 mm`.
pub(super) fn short(value_si: f64, key: &str) -> String {
    readable(value_si, key_dim(key).unwrap_or(Dim::Dimensionless))
}

/// The driving force the supply can produce at most, N: (p_M - p_B) F_p.
pub(super) fn max_drive_force(p: &Params) -> f64 {
    (p.supply.pressure_pa - p.ambient.pressure_pa) * p.cylinder.piston_area_m2()
}

/// The bounds of a key when the config's `[calibration]` table does not give them, SI, in
/// machine coordinates. `keys` are all the fitted keys (the geometry keys depend on each
/// other), `data` the measurements (the stops must lie inside the stroke).
///
/// * `machine.dry_friction`: [0, (p_M - p_B) F_p / 2]: above half the largest driving force
///   the table would barely move.
/// * `machine.viscous_friction`: [0, (p_M - p_B) F_p / (1 m/s)].
/// * `machine.load_force`: ± (p_M - p_B) F_p / 2.
/// * `machine.seal_friction`: [0, 0.5], the key's own range (at 0.5 the seals would take half
///   the pressure force across the piston).
/// * `recovery.switch_at`: the stroke, and before the first (smallest) measured stop.
/// * `machine.coordinate_offset`: every measured stop inside [offset, offset + stroke].
/// * `cylinder.stroke`: from what the largest stop needs to 4 times the config's stroke.
/// * `recovery.valve_delay`: [0, 50 ms].
/// * any other key with a positive value v: [v / 4, 4 v] (a flow coefficient at most 1), if
///   the config accepts both ends.
pub fn default_bounds(
    base: &Params,
    key: &str,
    keys: &[String],
    data: &Measurements,
) -> Result<Bounds, InverseError> {
    let fitted = |k: &str| keys.iter().any(|x| x == k);
    let means: Vec<f64> = data.rows.iter().map(Row::mean_m).collect();
    let min_stop = means.iter().cloned().fold(f64::INFINITY, f64::min);
    let max_stop = means.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let drive = max_drive_force(base);
    let offset = base.machine.coordinate_offset_m;
    let stroke = base.cylinder.stroke_m;
    let stroke_hi = 4.0 * stroke.max(max_stop - offset);
    let explicit = |k: &str| -> Option<Bounds> {
        base.calibration
            .as_ref()
            .and_then(|c| c.bounds.iter().find(|(x, _)| x == k).map(|(_, b)| *b))
    };
    let stroke_bounds = || {
        explicit("cylinder.stroke").unwrap_or(Bounds {
            lo: (max_stop
                - if fitted("machine.coordinate_offset") {
                    min_stop
                } else {
                    offset
                })
            .max(1e-3),
            hi: stroke_hi,
        })
    };
    let offset_bounds = || {
        explicit("machine.coordinate_offset").unwrap_or(Bounds {
            lo: max_stop
                - if fitted("cylinder.stroke") {
                    stroke_bounds().hi
                } else {
                    stroke
                },
            hi: min_stop,
        })
    };
    let b = match key {
        "machine.dry_friction" => Bounds {
            lo: 0.0,
            hi: 0.5 * drive,
        },
        "machine.viscous_friction" => Bounds { lo: 0.0, hi: drive },
        "machine.load_force" => Bounds {
            lo: -0.5 * drive,
            hi: 0.5 * drive,
        },
        "recovery.valve_delay" => Bounds { lo: 0.0, hi: 0.05 },
        "machine.seal_friction" => Bounds { lo: 0.0, hi: 0.5 },
        "cylinder.stroke" => stroke_bounds(),
        "machine.coordinate_offset" => offset_bounds(),
        "recovery.switch_at" => {
            let s_lo = if fitted("cylinder.stroke") {
                stroke_bounds().lo
            } else {
                stroke
            };
            if fitted("machine.coordinate_offset") {
                // Fitted as travel from the piston's start (given here relative to the
                // config's offset): within the shortest stroke, before the first stop
                // whatever the offset.
                let o = offset_bounds();
                let travel = s_lo.min(min_stop - o.hi).max(0.0);
                let travel = if travel > 0.0 { travel } else { s_lo };
                Bounds {
                    lo: offset,
                    hi: offset + travel,
                }
            } else {
                Bounds {
                    lo: offset,
                    hi: (offset + s_lo).min(min_stop).max(offset),
                }
            }
        }
        _ => relative_bounds(base, key)?,
    };
    Ok(b)
}

/// The default box of any other key with a positive value v: [v / 4, 4 v] (a flow
/// coefficient at most 1), if the config accepts both ends.
fn relative_bounds(base: &Params, key: &str) -> Result<Bounds, InverseError> {
    let v = base.get_si(key)?;
    if v.is_nan() || v <= 0.0 {
        return Err(CalibrationError::NoDefaultBounds {
            key: key.to_string(),
            advice: format!(
                "its value {} is not positive, so no relative range applies",
                readable(v, key_dim(key).unwrap_or(Dim::Dimensionless))
            ),
        }
        .into());
    }
    // A flow coefficient is a fraction of the area: at most 1.
    let cap = if key.ends_with(".flow_coefficient") {
        1.0
    } else {
        f64::INFINITY
    };
    let b = Bounds {
        lo: v / 4.0,
        hi: (4.0 * v).min(cap),
    };
    for end in [b.lo, b.hi] {
        let mut p = base.clone();
        p.design = None;
        p.economics = None;
        p.calibration = None;
        if let Err(e) = p.set_si(key, end) {
            return Err(CalibrationError::NoDefaultBounds {
                key: key.to_string(),
                advice: format!(
                    "the default range [v/4, 4 v] = [{}, {}] is not allowed ({e})",
                    readable(b.lo, key_dim(key).unwrap_or(Dim::Dimensionless)),
                    readable(b.hi, key_dim(key).unwrap_or(Dim::Dimensionless))
                ),
            }
            .into());
        }
    }
    Ok(b)
}

/// The box of every fitted key: `[calibration]` bounds where given, else [`default_bounds`].
pub(crate) fn bounds_of(
    base: &Params,
    keys: &[String],
    data: &Measurements,
) -> Result<Vec<Bounds>, InverseError> {
    keys.iter()
        .map(|k| {
            let explicit = base
                .calibration
                .as_ref()
                .and_then(|c| c.bounds.iter().find(|(x, _)| x == k).map(|(_, b)| *b));
            match explicit {
                Some(b) => Ok(b),
                None => default_bounds(base, k, keys, data),
            }
        })
        .collect()
}

/// `base` with the calibrated values set (validated), e.g. to write a calibrated config.
pub fn apply_fitted(base: &Params, fitted: &KeyMap<f64>) -> Result<Params, ConfigError> {
    apply_values(base, &fitted.0)
}

/// `base` as calibration sees it: the plant and its `[calibration]` bounds, without the
/// `[design]` and `[economics]` tables (a fitted origin or stroke may move the plant away from
/// a design box that only `optimize` reads).
pub fn plant_of(base: &Params) -> Params {
    let mut p = base.clone();
    p.design = None;
    p.economics = None;
    p
}

/// `base` with `values` of parameter keys set (machine coordinates; the coordinate keys
/// together, then the others, each validated): fitted values, or a draw of them.
pub fn apply_values(base: &Params, values: &[(String, f64)]) -> Result<Params, ConfigError> {
    let mut p = base.clone();
    // The coordinate keys are checked against each other: write them together, validate once.
    // A return switch at home (its default) stays at home when the offset moves, as under
    // `set_si`.
    let home = p.cycle.return_switch_at_m == p.machine.coordinate_offset_m;
    let mut coords = false;
    for (k, v) in values {
        match k.as_str() {
            "machine.coordinate_offset" => p.machine.coordinate_offset_m = *v,
            "cylinder.stroke" => p.cylinder.stroke_m = *v,
            "recovery.switch_at" => p.recovery.switch_at_m = *v,
            _ => continue,
        }
        coords = true;
    }
    if home {
        p.cycle.return_switch_at_m = p.machine.coordinate_offset_m;
    }
    if coords {
        p.validate()?;
    }
    // The others one by one; a key refused because of another (a pressure above a rating
    // being raised) is retried after the rest.
    let mut pending: Vec<&(String, f64)> = values
        .iter()
        .filter(|(k, _)| !COORDINATE_KEYS.contains(&k.as_str()))
        .collect();
    while !pending.is_empty() {
        let mut left = Vec::new();
        let mut first_err = None;
        for kv in &pending {
            if let Err(e) = p.set_si(&kv.0, kv.1) {
                first_err.get_or_insert(e);
                left.push(*kv);
            }
        }
        if left.len() == pending.len() {
            if let Some(e) = first_err {
                return Err(e);
            }
        }
        pending = left;
    }
    Ok(p)
}

/// Check the keys against the data and the config: known, not duplicated, not set by the data,
/// at most `max_keys` of them.
pub(super) fn check_keys(
    base: &Params,
    data: &Measurements,
    keys: &[String],
    max_keys: usize,
) -> Result<(), InverseError> {
    if keys.is_empty() {
        return Err(CalibrationError::NoKeys.into());
    }
    for (i, k) in keys.iter().enumerate() {
        if keys[..i].contains(k) {
            return Err(CalibrationError::DuplicateKey { key: k.clone() }.into());
        }
        if k == "solver.max_steps" || key_dim(k).is_none() {
            let advice = match base.get_si(k) {
                Err(e) => e.to_string(),
                Ok(_) => "it is a whole-number setting, not a physical value".to_string(),
            };
            return Err(CalibrationError::UnknownKey {
                key: k.clone(),
                advice,
            }
            .into());
        }
        base.get_si(k)?;
        if data.settings_keys.contains(k) {
            return Err(CalibrationError::KeyInData { key: k.clone() }.into());
        }
    }
    if keys.len() > max_keys {
        return Err(CalibrationError::TooManyKeys {
            keys: keys.len(),
            rows: data.rows.len(),
        }
        .into());
    }
    Ok(())
}

/// Everything [`calibrate`] checks before it simulates: the keys (known, not duplicated, not
/// set by the data, fewer than the rows), their box, and every row's settings. The errors are
/// the user's (exit 2); `recovol calibrate --compare` runs this on every candidate first.
pub fn check_request(
    base: &Params,
    data: &Measurements,
    keys: &[String],
) -> Result<(), InverseError> {
    check_keys(base, data, keys, data.rows.len().saturating_sub(1))?;
    let bounds = bounds_of(base, keys, data)?;
    Problem::new(base, data, keys, &bounds, SimOptions::default())?.check_row_settings()
}
