//! The parse pipeline after the overrides: walk the key table section by section, convert each
//! value to SI (or take its default) and put it in its `Params` field; errors name the key,
//! the value as written and its line.

use std::collections::HashMap;

use toml::{Table, Value};

use crate::params::{
    Bounds, Calibration, Cylinder, Design, Economics, Fit, Gas, Heat, Limits, Lines, Machine,
    Orifice, Params, Recovery, Reservoir, Solver,
};
use crate::units::{self, Dim};

use super::keys::{
    allowed_names, key_dim, keys_in, unknown_param, Access, Fill, Kind, LINES, MUF_KEYS, SECTIONS,
};
use super::overrides::{join_key, quote_segment, split_key};
use super::validate::{not_applicable, to_steps};
use super::ConfigError;

type V<'a> = Option<&'a Value>;

/// Line (1-based) of every key in the text, by key path.
pub(super) fn line_index(text: &str) -> HashMap<Vec<String>, usize> {
    fn walk(
        t: &toml::de::DeTable<'_>,
        prefix: &mut Vec<String>,
        text: &str,
        out: &mut HashMap<Vec<String>, usize>,
    ) {
        for (k, v) in t.iter() {
            prefix.push(k.get_ref().to_string());
            let start = k.span().start.min(text.len());
            let line = text[..start].matches('\n').count() + 1;
            out.entry(prefix.clone()).or_insert(line);
            if let toml::de::DeValue::Table(inner) = v.get_ref() {
                walk(inner, prefix, text, out);
            }
            prefix.pop();
        }
    }
    let mut out = HashMap::new();
    if let Ok(doc) = toml::de::DeTable::parse(text) {
        walk(doc.get_ref(), &mut Vec::new(), text, &mut out);
    }
    out
}

/// The parsed tree (overrides applied) and what the error messages need to say where.
pub(super) struct Ctx<'a> {
    pub(super) tree: &'a Table,
    /// The line of every key in the text.
    pub(super) lines: HashMap<Vec<String>, usize>,
    /// The key paths set by `--set`.
    pub(super) overridden: Vec<Vec<String>>,
    /// The ambient pressure gauge pressures add (the file's own `[ambient]`).
    pub(super) ambient_pa: f64,
}

fn article(dim: Dim) -> &'static str {
    match dim.name().chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

impl<'a> Ctx<'a> {
    /// " (line 12)", " (from --set)" or "".
    fn location(&self, key: &str) -> String {
        let Ok(segs) = split_key(key) else {
            return String::new();
        };
        if self
            .overridden
            .iter()
            .any(|o| segs.starts_with(o) || o.starts_with(&segs))
        {
            return " (from --set)".to_string();
        }
        match self.lines.get(&segs) {
            Some(l) => format!(" (line {l})"),
            None => String::new(),
        }
    }

    fn lookup(&self, key: &str) -> Option<&Value> {
        let segs = split_key(key).ok()?;
        let (last, parents) = segs.split_last()?;
        let mut t = self.tree;
        for s in parents {
            t = t.get(s)?.as_table()?;
        }
        t.get(last)
    }

    /// Add the value as written and its line to an error from `validate`.
    pub(super) fn enrich(&self, e: ConfigError) -> ConfigError {
        match e {
            ConfigError::OutOfRange(mut o) => {
                match self.lookup(&o.key) {
                    Some(v) => {
                        o.written = Some(v.to_string());
                        o.location = self.location(&o.key);
                    }
                    None => o.location = " (the default)".to_string(),
                }
                ConfigError::OutOfRange(o)
            }
            ConfigError::Invalid {
                key,
                written,
                location,
                advice,
            } => {
                let (written, location) = match self.lookup(&key) {
                    Some(v) => (Some(v.to_string()), self.location(&key)),
                    None => (written, location),
                };
                ConfigError::Invalid {
                    key,
                    written,
                    location,
                    advice,
                }
            }
            ConfigError::Bound {
                key,
                which,
                value,
                inner,
                ..
            } => {
                let idx = if which == "lower" { 0 } else { 1 };
                let written = self
                    .lookup(&key)
                    .and_then(|v| v.as_array())
                    .and_then(|a| a.get(idx))
                    .map(|w| format!("{w} (= {value})"))
                    .unwrap_or(value);
                ConfigError::Bound {
                    location: self.location(&key),
                    key,
                    which,
                    value: written,
                    inner,
                }
            }
            ConfigError::Fit { key, advice, .. } => ConfigError::Fit {
                location: self.location(&key),
                key,
                advice,
            },
            e => e,
        }
    }

    /// A table at `path` (None when absent), checked for misspelt keys.
    fn section(&self, v: V<'a>, path: &str) -> Result<Option<&'a Table>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let Value::Table(t) = v else {
            return Err(ConfigError::Invalid {
                key: path.to_string(),
                written: Some(v.to_string()),
                location: self.location(path),
                advice: format!(
                    "`{path}` must be a table: write a [{path}] header with its keys below it"
                ),
            });
        };
        self.check_keys(t, path)?;
        Ok(Some(t))
    }

    /// The first key of `t` that the key table does not allow in `path` is an error.
    fn check_keys(&self, t: &Table, path: &str) -> Result<(), ConfigError> {
        let allowed = allowed_names(path);
        let Some(name) = t.keys().find(|k| !allowed.contains(&k.as_str())) else {
            return Ok(());
        };
        let key = join_key(path, name);
        let list = one_of(&allowed);
        let hint = match super::keys::closest(name, &allowed).first() {
            Some(near) => format!("did you mean `{near}`? "),
            None => String::new(),
        };
        let advice = if path.is_empty() {
            format!("{hint}a config has the tables {list}; check the spelling")
        } else {
            format!("{hint}[{path}] takes the keys {list}; check the spelling")
        };
        Err(ConfigError::UnknownKey {
            location: self.location(&key),
            key,
            advice,
        })
    }

    fn required_table(&self, path: &str, needs: &str) -> Result<&'a Table, ConfigError> {
        self.section(self.tree.get(path), path)?
            .ok_or_else(|| ConfigError::MissingKey {
                key: path.to_string(),
                advice: format!("add a [{path}] table with {needs}"),
            })
    }

    fn q(&self, v: V, key: &str, dim: Dim) -> Result<Option<f64>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        units::from_toml(v, dim, self.ambient_pa)
            .map(Some)
            .map_err(|error| ConfigError::Unit {
                key: key.to_string(),
                written: v.to_string(),
                location: self.location(key),
                error,
            })
    }

    fn req(&self, v: V, key: &str, dim: Dim) -> Result<f64, ConfigError> {
        self.q(v, key, dim)?.ok_or_else(|| {
            let last = key.rsplit('.').next().unwrap_or(key);
            ConfigError::MissingKey {
                key: key.to_string(),
                advice: format!(
                    "give {} {}, e.g. `{last} = {}`",
                    article(dim),
                    dim.name(),
                    dim.example()
                ),
            }
        })
    }

    fn text(&self, v: V, key: &str) -> Result<Option<String>, ConfigError> {
        match v {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => Err(ConfigError::Invalid {
                key: key.to_string(),
                written: Some(other.to_string()),
                location: self.location(key),
                advice: format!("expected a string, found a TOML {}", other.type_str()),
            }),
        }
    }

    /// The index of the option written (`default` when absent).
    fn choice(
        &self,
        v: V,
        key: &str,
        options: &[&str],
        default: usize,
    ) -> Result<usize, ConfigError> {
        let Some(s) = self.text(v, key)? else {
            return Ok(default);
        };
        options
            .iter()
            .position(|name| *name == s)
            .ok_or_else(|| ConfigError::Invalid {
                key: key.to_string(),
                written: Some(format!("\"{s}\"")),
                location: self.location(key),
                advice: format!(
                    "allowed values are {}",
                    options
                        .iter()
                        .map(|n| format!("\"{n}\""))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
    }

    fn flag(&self, v: V, key: &str) -> Result<Option<bool>, ConfigError> {
        match v {
            None => Ok(None),
            Some(Value::Boolean(b)) => Ok(Some(*b)),
            Some(other) => Err(ConfigError::Invalid {
                key: key.to_string(),
                written: Some(other.to_string()),
                location: self.location(key),
                advice: "expected true or false".to_string(),
            }),
        }
    }

    fn bounds(&self, v: V, key: &str, dim: Dim) -> Result<Option<Bounds>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let example = dim.example().split(" or ").next().unwrap_or("");
        let bad = || {
            ConfigError::Invalid {
            key: key.to_string(),
            written: Some(v.to_string()),
            location: self.location(key),
            advice: format!(
                "write bounds as a two-element array [lo, hi] of {} values, e.g. [{example}, {example}]",
                dim.name(),
            ),
        }
        };
        let arr = v.as_array().ok_or_else(bad)?;
        if arr.len() != 2 {
            return Err(bad());
        }
        let conv = |w: &Value| {
            units::from_toml(w, dim, self.ambient_pa).map_err(|error| ConfigError::Unit {
                key: key.to_string(),
                written: w.to_string(),
                location: self.location(key),
                error,
            })
        };
        Ok(Some(Bounds {
            lo: conv(&arr[0])?,
            hi: conv(&arr[1])?,
        }))
    }

    fn need_bounds(&self, v: V, key: &str, dim: Dim) -> Result<Bounds, ConfigError> {
        self.bounds(v, key, dim)?.ok_or_else(|| {
            let example = dim.example().split(" or ").next().unwrap_or("");
            ConfigError::MissingKey {
                key: key.to_string(),
                advice: format!(
                    "give the search interval as [lo, hi], e.g. `{} = [{example}, {example}]`",
                    key.rsplit('.').next().unwrap_or(key),
                ),
            }
        })
    }

    /// The SI value of a numeric key: as written, its default, or None (unset / not this form).
    fn number(
        &self,
        p: &Params,
        name: &str,
        v: V,
        fill: Fill,
        dim: Dim,
    ) -> Result<Option<f64>, ConfigError> {
        let default = match fill {
            Fill::Required => return self.req(v, name, dim).map(Some),
            Fill::Unset => return self.q(v, name, dim),
            Fill::Value(x) => x,
            Fill::AmbientPressure => p.ambient.pressure_pa,
            Fill::AboveAmbient(dp) => p.ambient.pressure_pa + dp,
            Fill::AmbientTemperature => p.ambient.temperature_k,
            Fill::Home => p.machine.coordinate_offset_m,
        };
        Ok(Some(self.q(v, name, dim)?.unwrap_or(default)))
    }

    /// Convert every key directly in `table` (given as `t`) and put it in `p`, in table order.
    fn fill(&self, p: &mut Params, table: &str, t: Option<&Table>) -> Result<(), ConfigError> {
        for k in keys_in(table) {
            let v = t.and_then(|t| t.get(k.split().1));
            match &k.kind {
                Kind::Num { spec, fill, at } => {
                    // A key of the other flow law, or of an absent part: not read.
                    if *fill != Fill::Unset && (at.get)(p).is_err() {
                        continue;
                    }
                    if let Some(x) = self.number(p, k.name, v, *fill, spec.dim)? {
                        put(p, at, k.name, x)?;
                    }
                }
                Kind::Steps { default, at, .. } => {
                    let n = match self.q(v, k.name, Dim::Dimensionless)? {
                        None => *default,
                        Some(x) => to_steps(k.name, x).map_err(|e| self.enrich(e))?,
                    };
                    put(p, at, k.name, n)?;
                }
                Kind::Bounds {
                    dim, optional, at, ..
                } => {
                    let b = match optional {
                        true => self.bounds(v, k.name, *dim)?,
                        false => Some(self.need_bounds(v, k.name, *dim)?),
                    };
                    if let Some(b) = b {
                        put(p, at, k.name, b)?;
                    }
                }
                Kind::Choice(c) => {
                    let i = self.choice(v, k.name, c.options, c.default)?;
                    (c.set)(p, i);
                }
                Kind::Flag { default, at } => {
                    let b = self.flag(v, k.name)?.unwrap_or(*default);
                    put(p, at, k.name, b)?;
                }
                Kind::Text { default, at } => {
                    let s = self.text(v, k.name)?.unwrap_or_else(|| default.to_string());
                    put(p, at, k.name, s)?;
                }
                Kind::Name { at } => {
                    let s = self.text(v, k.name)?;
                    put(p, at, k.name, self.given(s, k.name, "a string")?)?;
                }
                Kind::KeyList { at } => {
                    let keys = self.key_list(v, k.name)?;
                    put(p, at, k.name, self.given(keys, k.name, "a list of keys")?)?;
                }
                Kind::Vector { at } => {
                    let x = self.vector(v, k.name)?;
                    put(p, at, k.name, self.given(x, k.name, "a list of numbers")?)?;
                }
                Kind::Matrix { at } => {
                    let rows = self.matrix(v, k.name)?;
                    put(p, at, k.name, self.given(rows, k.name, "an array of rows")?)?;
                }
                Kind::Count { at } => {
                    let n = self.count(v, k.name)?;
                    put(p, at, k.name, self.given(n, k.name, "a whole number >= 1")?)?;
                }
            }
        }
        Ok(())
    }

    /// A required `[calibration.fit]` value: missing is an error that says what writes it.
    fn given<T>(&self, v: Option<T>, key: &str, what: &str) -> Result<T, ConfigError> {
        v.ok_or_else(|| ConfigError::MissingKey {
            key: key.to_string(),
            advice: format!(
                "[calibration.fit] needs {what} here; `recovol calibrate --write-config` writes \
                 the whole table (data, data_sha256, keys, values, dof, covariance)"
            ),
        })
    }

    /// The error for a `[calibration.fit]` value of the wrong form.
    fn bad_form(&self, key: &str, v: &Value, advice: &str) -> ConfigError {
        ConfigError::Invalid {
            key: key.to_string(),
            written: Some(v.to_string()),
            location: self.location(key),
            advice: advice.to_string(),
        }
    }

    /// An array of strings.
    fn key_list(&self, v: V, key: &str) -> Result<Option<Vec<String>>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let advice = "write the fitted keys as an array of strings, e.g. \
                      [\"machine.dry_friction\", \"recovery.switch_at\"]";
        let arr = v.as_array().ok_or_else(|| self.bad_form(key, v, advice))?;
        arr.iter()
            .map(|w| {
                w.as_str()
                    .map(str::to_string)
                    .ok_or_else(|| self.bad_form(key, v, advice))
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// One bare finite number (a TOML float or integer), SI.
    fn bare(&self, key: &str, whole: &Value, w: &Value, advice: &str) -> Result<f64, ConfigError> {
        let x = match w {
            Value::Float(x) => *x,
            Value::Integer(i) => *i as f64,
            _ => return Err(self.bad_form(key, whole, advice)),
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.bad_form(key, whole, advice))
        }
    }

    /// An array of bare finite numbers.
    fn vector(&self, v: V, key: &str) -> Result<Option<Vec<f64>>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let advice = "write the fitted values as an array of finite bare numbers in SI units \
                      (no unit strings), one per key";
        let arr = v.as_array().ok_or_else(|| self.bad_form(key, v, advice))?;
        arr.iter()
            .map(|w| self.bare(key, v, w, advice))
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// An array of rows, each an array of bare finite numbers.
    fn matrix(&self, v: V, key: &str) -> Result<Option<Vec<Vec<f64>>>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let advice = "write the covariance as an array of rows, each an array of finite bare \
                      numbers in SI units (the units of two keys multiplied, so no unit strings)";
        let rows = v.as_array().ok_or_else(|| self.bad_form(key, v, advice))?;
        rows.iter()
            .map(|row| {
                let row = row
                    .as_array()
                    .ok_or_else(|| self.bad_form(key, v, advice))?;
                row.iter().map(|w| self.bare(key, v, w, advice)).collect()
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Some)
    }

    /// A whole number >= 1 (a TOML integer).
    fn count(&self, v: V, key: &str) -> Result<Option<usize>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        match v {
            Value::Integer(n) if *n >= 1 => Ok(Some(*n as usize)),
            _ => Err(self.bad_form(
                key,
                v,
                "the residual degrees of freedom are a whole number >= 1 (rows minus fitted keys)",
            )),
        }
    }

    /// One line: its table checked, its flow law chosen by the keys given, then its values.
    fn line(&self, p: &mut Params, lines: &'a Table, name: &str) -> Result<(), ConfigError> {
        let path = format!("lines.{name}");
        let forms = "either area + flow_coefficient (the paper's mu-f form) or sonic_conductance + critical_ratio (+ exponent, ISO 6358)";
        let Some(t) = self.section(lines.get(name), &path)? else {
            if name == "recovery" {
                p.lines.recovery = p.lines.exhaust;
                return Ok(());
            }
            return Err(ConfigError::MissingKey {
                advice: format!("add a [{path}] table with {forms}"),
                key: path,
            });
        };
        let muf = t.keys().any(|k| MUF_KEYS.contains(&k.as_str()));
        let iso = t.keys().any(|k| !MUF_KEYS.contains(&k.as_str()));
        let blank = match (muf, iso) {
            (true, true) => {
                return Err(ConfigError::Invalid {
                    written: None,
                    location: self.location(&path),
                    advice: format!("mixes the two flow laws: give {forms}, not both"),
                    key: path,
                })
            }
            (false, false) => {
                return Err(ConfigError::MissingKey {
                    advice: format!("[{path}] is empty: give {forms}"),
                    key: path,
                })
            }
            (true, false) => Orifice::MuF {
                area_m2: f64::NAN,
                flow_coefficient: f64::NAN,
            },
            (false, true) => Orifice::Iso6358 {
                sonic_conductance_m3_s_pa: f64::NAN,
                critical_ratio: f64::NAN,
                exponent: f64::NAN,
            },
        };
        match name {
            "supply" => p.lines.supply = blank,
            "exhaust" => p.lines.exhaust = blank,
            _ => p.lines.recovery = blank,
        }
        self.fill(p, &path, Some(t))
    }

    /// `[ambient]` first: gauge pressures everywhere else are measured from it.
    fn ambient(&mut self, p: &mut Params) -> Result<(), ConfigError> {
        let t = self.section(self.tree.get("ambient"), "ambient")?;
        if let Some(Value::String(s)) = t.and_then(|t| t.get("pressure")) {
            if let Ok((_, unit)) = units::parse_parts(s, Dim::Pressure) {
                if unit.gauge {
                    return Err(ConfigError::Invalid {
                        key: "ambient.pressure".to_string(),
                        written: Some(format!("\"{s}\"")),
                        location: self.location("ambient.pressure"),
                        advice: "the ambient pressure must be absolute (gauge pressures are measured from it): write e.g. \"101.325 kPa\"".to_string(),
                    });
                }
            }
        }
        self.fill(p, "ambient", t)?;
        self.ambient_pa = p.ambient.pressure_pa;
        Ok(())
    }

    /// `[design]`, its `[design.limits]` (both checked for misspelt keys first), then values.
    fn design(&self, p: &mut Params) -> Result<(), ConfigError> {
        let Some(d) = self.section(self.tree.get("design"), "design")? else {
            return Ok(());
        };
        let limits = self.section(d.get("limits"), "design.limits")?;
        p.design = Some(blank_design());
        self.fill(p, "design", Some(d))?;
        self.fill(p, "design.limits", limits)
    }

    /// `[calibration]`: parameter keys (quoted or dotted) mapped to `[lo, hi]`, in order, and
    /// the `[calibration.fit]` table (`fit` is no parameter key, so the name is free).
    fn calibration(&self, p: &mut Params) -> Result<(), ConfigError> {
        let t = match self.tree.get("calibration") {
            None => return Ok(()),
            Some(Value::Table(t)) => t,
            Some(other) => {
                return Err(ConfigError::Invalid {
                    key: "calibration".to_string(),
                    written: Some(other.to_string()),
                    location: self.location("calibration"),
                    advice: "`calibration` must be a table mapping keys to [lo, hi]".to_string(),
                })
            }
        };
        let mut flat = Vec::new();
        let bounds_only: Table = t
            .iter()
            .filter(|(k, _)| k.as_str() != "fit")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        flatten(&bounds_only, "", &mut flat);
        let mut bounds = Vec::new();
        for (key, v) in flat {
            let path = format!("calibration.{}", quote_segment(&key));
            let dim = key_dim(&key).ok_or_else(|| ConfigError::UnknownKey {
                location: self.location(&path),
                key: path.clone(),
                advice: match unknown_param(&key) {
                    ConfigError::UnknownParam { advice, .. } => {
                        format!("[calibration] maps a parameter key to [lo, hi]; {advice}")
                    }
                    _ => unreachable!(),
                },
            })?;
            #[allow(clippy::expect_used)] // invariant: Some value in, Some bounds out
            let b = self
                .bounds(Some(&v), &path, dim)?
                .expect("a value was given");
            bounds.push((key, b));
        }
        p.calibration = Some(Calibration { bounds, fit: None });
        if let Some(f) = self.section(t.get("fit"), "calibration.fit")? {
            if let Some(c) = p.calibration.as_mut() {
                c.fit = Some(Fit::default());
            }
            self.fill(p, "calibration.fit", Some(f))?;
        }
        Ok(())
    }

    /// The whole config, section by section in the key table's order (ambient first).
    pub(super) fn build(&mut self) -> Result<Params, ConfigError> {
        self.check_keys(self.tree, "")?;
        let mut p = blank_params();
        self.ambient(&mut p)?;
        for s in SECTIONS {
            match s.name {
                "ambient" => {}
                "lines" => {
                    let lines = self.required_table("lines", s.needs.unwrap_or(""))?;
                    for name in LINES {
                        self.line(&mut p, lines, name)?;
                    }
                }
                "design" => self.design(&mut p)?,
                "calibration" => self.calibration(&mut p)?,
                name => {
                    let t = match s.needs {
                        Some(needs) => Some(self.required_table(name, needs)?),
                        None => self.section(self.tree.get(name), name)?,
                    };
                    // `[heat]` and `[economics]` are optional parts: absent means None.
                    match (name, t) {
                        ("heat" | "economics", None) => continue,
                        ("heat", Some(_)) => p.heat = Some(blank_heat()),
                        ("economics", Some(_)) => p.economics = Some(blank_economics()),
                        _ => {}
                    }
                    self.fill(&mut p, name, t)?;
                }
            }
        }
        Ok(p)
    }
}

/// Put a value in its field (the part exists: `build` created it before filling it).
fn put<T>(p: &mut Params, at: &Access<T>, key: &str, value: T) -> Result<(), ConfigError> {
    *(at.get_mut)(p).map_err(|r| not_applicable(key, r))? = value;
    Ok(())
}

/// The allowed names as serde lists them: `a` or `b`; `a`, `b`, `c`.
fn one_of(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.len() {
        2 => quoted.join(" or "),
        _ => quoted.join(", "),
    }
}

/// `[calibration]` entries in order: `"machine.mass" = [..]` and `machine.mass = [..]` (a
/// dotted key, i.e. nested tables) both give `machine.mass`.
fn flatten(t: &Table, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(inner) => flatten(inner, &key, out),
            v => out.push((key, v.clone())),
        }
    }
}

/// The parameters before any key is read: every value NaN, the optional parts absent.
fn blank_params() -> Params {
    let nan = f64::NAN;
    let reservoir = Reservoir {
        pressure_pa: nan,
        temperature_k: nan,
    };
    let line = Orifice::MuF {
        area_m2: nan,
        flow_coefficient: nan,
    };
    Params {
        machine: Machine {
            mass_kg: nan,
            dry_friction_n: nan,
            viscous_friction_n_s_m: nan,
            seal_friction: nan,
            load_force_n: nan,
            coordinate_offset_m: nan,
        },
        cylinder: Cylinder {
            bore_m: nan,
            rod_m: nan,
            stroke_m: nan,
            dead_volume_work_m3: nan,
            dead_volume_exhaust_m3: nan,
            initial_pressure_exhaust_pa: nan,
            rated_pressure_pa: nan,
            initial_state: crate::params::InitialState::Configured,
        },
        supply: reservoir,
        ambient: reservoir,
        lines: Lines {
            supply: line,
            exhaust: line,
            recovery: line,
        },
        recovery: Recovery {
            volume_m3: nan,
            precharge_pa: nan,
            switch_at_m: nan,
            precharge_source: crate::params::PrechargeSource::Recovered,
            connection: crate::params::Connection::Orifice,
            valve_delay_s: nan,
        },
        gas: Gas::default(),
        heat: None,
        solver: Solver::default(),
        cycle: crate::params::Cycle::default(),
        design: None,
        economics: None,
        calibration: None,
    }
}

fn blank_heat() -> Heat {
    Heat {
        coefficient_w_m2_k: f64::NAN,
        wall_temperature_k: f64::NAN,
    }
}

fn blank_design() -> Design {
    let b = Bounds {
        lo: f64::NAN,
        hi: f64::NAN,
    };
    Design {
        target_x_m: f64::NAN,
        tolerance_m: f64::NAN,
        precharge_pa: b,
        volume_m3: b,
        switch_at_m: b,
        return_switch_at_m: None,
        limits: Limits::default(),
    }
}

fn blank_economics() -> Economics {
    Economics {
        cycles_per_hour: f64::NAN,
        specific_energy_kwh_nm3: f64::NAN,
        energy_price_per_kwh: f64::NAN,
        currency: String::new(),
        hours_per_year: f64::NAN,
    }
}
