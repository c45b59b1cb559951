//! `recovol calibrate`: fit config keys to measured stop coordinates; print the values, their
//! errors and correlations, the residuals and the adequacy test; optionally write the
//! calibrated config. `--cross-validate` adds the leave-one-out cross-validation and the
//! information criteria (`recovol_inverse::selection::assess`); `--compare` is `compare.rs`
//! (`main.rs` chooses).
//!
//! `--write-config` edits the original config text in place of re-serialising it: only the
//! values of the fitted (and `--set`) keys change, each in the unit the config wrote it in,
//! with a trailing comment saying which data and command produced it, so the config's
//! comments (the provenance of every other value) survive. The edited text is parsed again and
//! checked against the calibrated parameters; if the editor (`config::edit_values`, on
//! `toml_edit`: dotted keys and inline tables too) cannot place a value, the config is written
//! by `config::to_toml_string` instead, with a warning that the comments were lost. The fit
//! itself is written as the `[calibration.fit]` table (`config::edit_fit`): the keys, values,
//! covariance and degrees of freedom, and the data file with its SHA-256, which is all that
//! `simulate`, `cycle` and `optimize` need for x_stop's interval.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::calibration::{apply_fitted, calibrate, Calibration, KeyMap};
use recovol_inverse::selection::assess::{assess, Assessment};
use recovol_model::config::{self, key_dim, CalibrationNote, Edit, NewValue};
use recovol_model::params::Fit;
use recovol_model::units::{self, readable, Dim};
use recovol_model::Params;
use recovol_report::signoff::sha256_hex;

use crate::flags::{load_data, pairs, CalibrateArgs};
use crate::keys::{dim_of, with_unit};
use crate::output::{to_json, write_atomic};

pub fn run(args: &CalibrateArgs) -> anyhow::Result<ExitCode> {
    let overrides = pairs(&args.set);
    let params = config::load(&args.config, &overrides)?;
    let data = load_data(&args.data, params.ambient.pressure_pa)?;
    let keys: Vec<String> = args.fit.iter().map(|k| k.trim().to_string()).collect();
    let opts = args.request().options();
    let context = || {
        format!(
            "calibrating {} on {}",
            args.config.display(),
            args.data.display()
        )
    };
    let (cal, assessment) = if args.cross_validate {
        let a = assess(&params, &data, &keys, &opts).with_context(context)?;
        (a.calibration.clone(), Some(a))
    } else {
        (
            calibrate(&params, &data, &keys, &opts).with_context(context)?,
            None,
        )
    };
    if let Some(out) = &args.write_config {
        write_config(args, &overrides, &params, &cal, out)?;
    }
    if args.json {
        match &assessment {
            Some(a) => print!("{}", to_json(a)?),
            None => print!("{}", to_json(&cal)?),
        }
        // The human report lists the warnings; with --json they go to stderr.
        for w in &cal.warnings {
            tracing::warn!("{w}");
        }
    } else {
        print!("{}", report(&cal, args));
        if let Some(a) = &assessment {
            print!("{}", cross_validation_report(a));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// A row's settings for a person: `recovery.volume = 42.00 cm3, ...`.
pub fn settings_text(settings: &KeyMap<f64>) -> String {
    settings
        .0
        .iter()
        .map(|(k, v)| format!("{} = {}", k, readable(*v, dim_of(k))))
        .collect::<Vec<_>>()
        .join(", ")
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
    let settings: Vec<String> = c.rows.iter().map(|r| settings_text(&r.settings)).collect();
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

/// The leave-one-out folds and the information criteria (`--cross-validate`).
fn cross_validation_report(a: &Assessment) -> String {
    let (cv, info) = (&a.cross_validation, &a.information);
    let rows = cv.rows.len();
    let mut out = format!(
        "\nleave-one-out: each row predicted by the fit to the other {} rows\n",
        rows.saturating_sub(1)
    );
    let settings: Vec<String> = cv.rows.iter().map(|f| settings_text(&f.settings)).collect();
    let sw = settings.iter().map(String::len).max().unwrap_or(8).max(8) + 2;
    out.push_str(&format!(
        "{:>5}  {:<sw$}{:>10}{:>13}{:>12}{:>10}\n",
        "line", "settings", "x_mean", "x_predicted", "error", "fit RMS"
    ));
    for (f, s) in cv.rows.iter().zip(&settings) {
        let opt = |x: Option<f64>, text: fn(f64) -> String| x.map_or("-".to_string(), text);
        out.push_str(&format!(
            "{:>5}  {s:<sw$}{:>10}{:>13}{:>12}{:>10}\n",
            f.line,
            readable(f.x_mean_m, Dim::Length),
            opt(f.x_predicted_m, |x| readable(x, Dim::Length)),
            opt(f.error_m, mm),
            opt(f.fit_rms_m, |x| format!("{:.3} mm", x * 1e3)),
        ));
        if let Some(why) = &f.failure {
            out.push_str(&format!("       line {}: {why}\n", f.line));
        }
    }
    match cv.rms_m {
        Some(r) => out.push_str(&format!(
            "\nleave-one-out RMS {:.3} mm (in sample {:.3} mm)\n",
            r * 1e3,
            a.calibration.rms_m * 1e3
        )),
        None => out.push_str("\nleave-one-out RMS undefined: a fold gives no prediction\n"),
    }
    out.push_str(&format!(
        "\ninformation criteria on the replicates' likelihood (Gaussian, s_y^2 = {:.4e} m2 pooled \
         and known; N n = {} replicates, D = {}):\n  -2 ln L {:.3}   AIC {:.3}   AICc {}   BIC {:.3}\n",
        info.s2_reproducibility,
        info.observations,
        info.parameters,
        info.minus_two_log_likelihood,
        info.aic,
        info.aicc.map_or("-".to_string(), |x| format!("{x:.3}")),
        info.bic
    ));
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
    let mut expected = apply_fitted(params, &cal.fitted).context("applying the fitted values")?;
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let fit = fit_record(args, cal)?;
    let fit_list = args.fit.join(",");
    let mut edits: Vec<Edit> = Vec::new();
    for (k, v) in overrides {
        let value = match key_dim(k) {
            Some(_) => NewValue::Si(params.get_si(k)?),
            None => NewValue::Raw(v.clone()),
        };
        let note = format!("set by --set {k}={v}");
        edits.push(Edit {
            key: k.clone(),
            value,
            note,
        });
    }
    let note = CalibrationNote {
        data_file: args.data.display().to_string(),
        fit: args.fit.clone(),
        rms_m: Some(cal.rms_m),
    };
    for (k, v) in &cal.fitted.0 {
        let unit = config::written_unit(&text, k);
        let se = cal
            .std_error
            .get(k)
            .copied()
            .flatten()
            .map(|s| match unit {
                Some(u) if !u.name.is_empty() => {
                    format!(" +- {} {}", units::sig(s / u.factor, 2), u.name)
                }
                _ => format!(" +- {}", with_unit(s, k, 2)),
            })
            .unwrap_or_default();
        edits.retain(|e| &e.key != k);
        edits.push(Edit {
            key: k.clone(),
            value: NewValue::Si(*v),
            note: note.render(&se),
        });
    }
    if let Some(f) = &fit {
        expected
            .calibration
            .get_or_insert_with(Default::default)
            .fit = Some(f.clone());
    }
    let edited = config::edit_values(&text, &edits, params.ambient.pressure_pa)
        .and_then(|t| match &fit {
            Some(f) => config::edit_fit(&t, f),
            None => Ok(t),
        })
        .ok()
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

/// The `[calibration.fit]` record of this run: the data file as given and the SHA-256 of its
/// bytes. None (with a warning) when the fit has no covariance (as many keys as rows).
fn fit_record(args: &CalibrateArgs, cal: &Calibration) -> anyhow::Result<Option<Fit>> {
    let bytes = std::fs::read(&args.data)
        .with_context(|| format!("cannot read {}", args.data.display()))?;
    let fit = cal.fit_record(&args.data.display().to_string(), &sha256_hex(&bytes));
    if fit.is_none() {
        tracing::warn!(
            "the fit has no covariance (no residual degrees of freedom): [calibration.fit] is \
             not written, so the config gives x_stop no interval"
        );
    }
    Ok(fit)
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
        && p.cylinder.initial_state == q.cylinder.initial_state
        && p.heat.is_some() == q.heat.is_some()
        && p.design.is_some() == q.design.is_some()
        && p.calibration == q.calibration
}
