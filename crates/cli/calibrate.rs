//! `recovol calibrate`: fit config keys to measured stop coordinates; print the values, their
//! errors and correlations, the residuals and the adequacy test; optionally write the
//! calibrated config.
//!
//! `--write-config` edits the original config text in place of re-serialising it: only the
//! values of the fitted (and `--set`) keys change, each in the unit the config wrote it in,
//! with a trailing comment saying which data and command produced it, so the config's
//! comments (the provenance of every other value) survive. The edited text is parsed again and
//! checked against the calibrated parameters; if the simple line editor cannot place a value
//! (a key written as an inline table, say), the config is written by
//! `config::to_toml_string` instead, with a warning that the comments were lost.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::calibrate::{apply_fitted, calibrate, Calibration, CalibrationOptions};
use recovol_model::config::{self, key_dim};
use recovol_model::units::{self, readable, Dim};
use recovol_model::Params;

use crate::flags::{load_data, pairs, CalibrateArgs};
use crate::output::{to_json, write_atomic};

pub fn run(args: &CalibrateArgs) -> anyhow::Result<ExitCode> {
    let overrides = pairs(&args.set);
    let params = config::load(&args.config, &overrides)?;
    let data = load_data(&args.data, params.ambient.pressure_pa)?;
    let keys: Vec<String> = args.fit.iter().map(|k| k.trim().to_string()).collect();
    let opts = CalibrationOptions {
        starts: args.starts,
        alpha: args.alpha,
        ..Default::default()
    };
    let cal = calibrate(&params, &data, &keys, &opts).with_context(|| {
        format!(
            "calibrating {} on {}",
            args.config.display(),
            args.data.display()
        )
    })?;
    if let Some(out) = &args.write_config {
        write_config(args, &overrides, &params, &cal, out)?;
    }
    if args.json {
        print!("{}", to_json(&cal)?);
        // The human report lists the warnings; with --json they go to stderr.
        for w in &cal.warnings {
            tracing::warn!("{w}");
        }
    } else {
        print!("{}", report(&cal, args));
    }
    Ok(ExitCode::SUCCESS)
}

fn dim_of(key: &str) -> Dim {
    key_dim(key).unwrap_or(Dim::Dimensionless)
}

/// `x` with `sig` significant digits, plain.
fn sig(x: f64, sig: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..7).contains(&mag) {
        return format!("{:.*e}", (sig - 1).max(0) as usize, x);
    }
    let decimals = (sig - 1 - mag).max(0) as usize;
    format!("{x:.decimals$}")
}

/// `x` (SI) of `key` for a person: `digits` significant digits in a readable unit.
fn with_unit(x: f64, key: &str, digits: i32) -> String {
    units::readable_as(x, x, dim_of(key), digits.max(1) as usize)
}

/// `[lo, hi]` of `key` in the unit of the larger end.
fn bounds_text(b: [f64; 2], key: &str) -> String {
    let scale = b[0].abs().max(b[1].abs());
    let (unit, _) = units::display_unit(scale, dim_of(key));
    let number = |x: f64| units::readable_as(x, scale, dim_of(key), 4);
    let lo = number(b[0]);
    let lo = lo.strip_suffix(unit).map_or(lo.as_str(), str::trim_end);
    format!("[{lo}, {}]", number(b[1]))
}

fn mm(x: f64) -> String {
    format!("{:+.2} mm", x * 1e3)
}

/// The human-readable report.
fn report(c: &Calibration, args: &CalibrateArgs) -> String {
    let mut out = String::new();
    let a = &c.adequacy;
    out.push_str(&format!(
        "calibration of {} on {} ({} rows x {} replicates): {} keys, {} starts, {} simulations\n\n",
        args.config.display(),
        args.data.display(),
        a.rows,
        a.replicates,
        c.fitted.0.len(),
        c.starts.len(),
        c.simulations
    ));
    let w = c
        .fitted
        .0
        .iter()
        .map(|(k, _)| k.len())
        .max()
        .unwrap_or(3)
        .max(3)
        + 2;
    out.push_str(&format!(
        "{:<w$}{:>16}  {:>14}  bounds\n",
        "key", "value", "std error"
    ));
    for (k, v) in &c.fitted.0 {
        let se = match c.std_error.get(k).copied().flatten() {
            Some(s) => with_unit(s, k, 2),
            None => "-".to_string(),
        };
        let b = c.bounds.get(k).copied().unwrap_or([f64::NAN; 2]);
        let flag = if c.at_bound.contains(k) {
            "  (on a bound)"
        } else {
            ""
        };
        out.push_str(&format!(
            "{k:<w$}{:>16}  {:>14}  {}{flag}\n",
            with_unit(*v, k, 5),
            se,
            bounds_text(b, k)
        ));
    }
    if c.fitted.0.len() > 1 {
        out.push_str(&format!(
            "\ncorrelation (condition number of the scaled JᵀJ {:.2e}{})\n",
            c.condition_number,
            if c.near_singular {
                ": near-singular"
            } else {
                ""
            }
        ));
        for (i, (k, row)) in c.correlation.0.iter().enumerate() {
            out.push_str(&format!("  {k:<w$}"));
            for (j, (_, r)) in row.0.iter().enumerate() {
                if j <= i {
                    out.push_str(&format!("{r:>8.3}"));
                }
            }
            out.push('\n');
        }
    }
    let settings: Vec<String> = c
        .rows
        .iter()
        .map(|r| {
            r.settings
                .0
                .iter()
                .map(|(k, v)| format!("{} = {}", k, readable(*v, dim_of(k))))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect();
    let sw = settings.iter().map(String::len).max().unwrap_or(8).max(8) + 2;
    out.push_str(&format!(
        "\n{:>5}  {:<sw$}{:>10}{:>10}{:>12}\n",
        "line", "settings", "x_mean", "x_model", "residual"
    ));
    for (r, s) in c.rows.iter().zip(&settings) {
        out.push_str(&format!(
            "{:>5}  {s:<sw$}{:>10}{:>10}{:>12}\n",
            r.line,
            readable(r.x_mean_m, Dim::Length),
            readable(r.x_model_m, Dim::Length),
            mm(r.residual_m)
        ));
    }
    out.push_str(&format!("\nRMS error {:.3} mm", c.rms_m * 1e3));
    if !c.reference_rms_m.0.is_empty() {
        let refs = c
            .reference_rms_m
            .0
            .iter()
            .map(|(k, v)| format!("column `{k}`: {:.3} mm", v * 1e3))
            .collect::<Vec<_>>()
            .join(", ");
        out.push_str(&format!(" (for comparison, {refs})"));
    }
    out.push_str("\n\n");
    out.push_str(&crate::adequacy::table(
        a,
        &format!("the calibrated model (D = {})", c.fitted.0.len()),
    ));
    if !c.warnings.is_empty() {
        out.push('\n');
        for w in &c.warnings {
            out.push_str(&format!("warning: {w}\n"));
        }
    }
    out
}

/// The calibrated config: the original text with the values edited, or (when that cannot be
/// done safely) a fresh serialisation.
fn write_config(
    args: &CalibrateArgs,
    overrides: &[(String, String)],
    params: &Params,
    cal: &Calibration,
    out: &Path,
) -> anyhow::Result<()> {
    let expected = apply_fitted(params, &cal.fitted).context("applying the fitted values")?;
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let fit_list = args.fit.join(",");
    let mut edits: Vec<(String, Edit)> = Vec::new();
    for (k, v) in overrides {
        if key_dim(k).is_some() {
            let si = params.get_si(k)?;
            edits.push((k.clone(), Edit::Si(si, format!("set by --set {k}={v}"))));
        } else {
            edits.push((
                k.clone(),
                Edit::Raw(v.clone(), format!("set by --set {k}={v}")),
            ));
        }
    }
    for (k, v) in &cal.fitted.0 {
        let unit = written_unit(&text, k);
        let se = cal
            .std_error
            .get(k)
            .copied()
            .flatten()
            .map(|s| match unit {
                Some(u) if !u.name.is_empty() => {
                    format!(" +- {} {}", sig(s / u.factor, 2), u.name)
                }
                _ => format!(" +- {}", with_unit(s, k, 2)),
            })
            .unwrap_or_default();
        let note = format!(
            "calibrated{se}: recovol calibrate --data {} --fit {fit_list} (RMS {:.2} mm)",
            args.data.display(),
            cal.rms_m * 1e3
        );
        edits.retain(|(key, _)| key != k);
        edits.push((k.clone(), Edit::Si(*v, note)));
    }
    let edited = edit_config(&text, &edits, params.ambient.pressure_pa)
        .filter(|t| matches_params(t, &expected));
    let bytes = match edited {
        Some(t) => t,
        None => {
            tracing::warn!(
                "could not edit {} in place: writing a fresh config (its comments are lost)",
                args.config.display()
            );
            format!(
                "# Calibrated from {} by recovol calibrate --data {} --fit {fit_list} \
                 (RMS {:.2} mm). SI units.\n{}",
                args.config.display(),
                args.data.display(),
                cal.rms_m * 1e3,
                config::to_toml_string(&expected)
            )
        }
    };
    write_atomic(out, bytes.as_bytes())
}

/// The unit a config text writes `key` in, if it writes it as a string with a unit.
fn written_unit(text: &str, key: &str) -> Option<units::Unit> {
    let (table, leaf) = key.rsplit_once('.')?;
    let mut current = String::new();
    for line in text.lines() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = h.split(']').next()?.trim().to_string();
        } else if current == table {
            let Some(rest) = t.strip_prefix(leaf) else {
                continue;
            };
            let Some(rest) = rest.trim_start().strip_prefix('=') else {
                continue;
            };
            let inner = rest.trim_start().strip_prefix('"')?;
            let inner = &inner[..inner.find('"')?];
            return units::parse_parts(inner, dim_of(key)).ok().map(|(_, u)| u);
        }
    }
    None
}

/// A value to write: SI (converted to the unit already in the text), or raw TOML text.
enum Edit {
    Si(f64, String),
    Raw(String, String),
}

/// Whether `text` parses to the same numeric values (to 1e-6 relative) and modes as `p`.
fn matches_params(text: &str, p: &Params) -> bool {
    let Ok(q) = config::parse_str(text, &[]) else {
        return false;
    };
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-15;
    config::param_keys()
        .iter()
        .all(|k| match (p.get_si(k), q.get_si(k)) {
            (Ok(a), Ok(b)) => close(a, b),
            (Err(_), Err(_)) => true,
            _ => false,
        })
        && p.recovery.connection == q.recovery.connection
        && p.recovery.precharge_source == q.recovery.precharge_source
        && p.heat.is_some() == q.heat.is_some()
        && p.design.is_some() == q.design.is_some()
        && p.calibration == q.calibration
}

/// The TOML text of an SI value in the unit `old` (the value as the config wrote it) uses.
fn render(si: f64, old: Option<&str>, dim: Dim, ambient_pa: f64) -> String {
    if let Some(old) = old {
        if let Some(inner) = old.strip_prefix('"').and_then(|s| s.strip_suffix('"')) {
            if let Ok((_, unit)) = units::parse_parts(inner, dim) {
                let base = if unit.gauge { si - ambient_pa } else { si };
                let v = (base - unit.offset) / unit.factor;
                let name = unit.name;
                return if name.is_empty() {
                    sig(v, 7)
                } else {
                    format!("\"{} {name}\"", sig(v, 7))
                };
            }
        }
    }
    match dim.si_unit() {
        "" => sig(si, 7),
        u => format!("\"{} {u}\"", sig(si, 7)),
    }
}

/// Edit `key = value` lines of `text`: replace the value (keeping its unit) and put `note` in
/// a trailing comment; insert a line after the table header when the key is absent, or a new
/// table at the end. None when a key cannot be placed this way.
fn edit_config(text: &str, edits: &[(String, Edit)], ambient_pa: f64) -> Option<String> {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for (key, edit) in edits {
        let (table, leaf) = key.rsplit_once('.')?;
        if key.contains('"') || leaf.is_empty() {
            return None;
        }
        let mut current = String::new();
        let mut header = None;
        let mut found = None;
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim();
            if t.starts_with("[[") {
                current.clear();
            } else if let Some(h) = t.strip_prefix('[') {
                let name = h.split(']').next()?.trim();
                current = name.split('.').map(str::trim).collect::<Vec<_>>().join(".");
                if current == table {
                    header = Some(i);
                }
            } else if current == table {
                if let Some(rest) = t.strip_prefix(leaf) {
                    if rest.trim_start().starts_with('=') {
                        found = Some(i);
                        break;
                    }
                }
            }
        }
        let (value_of, note) = match edit {
            Edit::Si(v, note) => (Some(*v), note),
            Edit::Raw(_, note) => (None, note),
        };
        let dim = key_dim(key).unwrap_or(Dim::Dimensionless);
        let raw_text = |old: Option<&str>| match edit {
            Edit::Si(..) => render(value_of.unwrap_or(f64::NAN), old, dim, ambient_pa),
            Edit::Raw(v, _) => {
                let t = v.trim();
                if t.parse::<f64>().is_ok()
                    || matches!(t, "true" | "false")
                    || t.starts_with('"')
                    || t.starts_with('[')
                {
                    v.clone()
                } else {
                    format!("\"{v}\"")
                }
            }
        };
        match found {
            Some(i) => {
                let line = &lines[i];
                let indent: String = line.chars().take_while(|c| c.is_whitespace()).collect();
                let after_eq = line.split_once('=')?.1.trim_start();
                let old = if let Some(s) = after_eq.strip_prefix('"') {
                    let end = s.find('"')?;
                    format!("\"{}\"", &s[..end])
                } else {
                    after_eq
                        .split(|c: char| c.is_whitespace() || c == '#')
                        .next()?
                        .to_string()
                };
                lines[i] = format!("{indent}{leaf} = {}  # {note}", raw_text(Some(&old)));
            }
            None => {
                let new = format!("{leaf} = {}  # {note}", raw_text(None));
                match header {
                    Some(h) => lines.insert(h + 1, new),
                    None => {
                        lines.push(String::new());
                        lines.push(format!("[{table}]"));
                        lines.push(new);
                    }
                }
            }
        }
    }
    let mut out = lines.join("\n");
    out.push('\n');
    Some(out)
}
