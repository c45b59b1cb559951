//! `[calibration.fit]`: the checks a recorded fit must pass, and the table's text as
//! `recovol calibrate --write-config` writes it into a config.
//!
//! The record is what x_stop's interval needs (crates/inverse `interval`): the fitted keys,
//! their values, the linearised covariance s² (JᵀJ)⁺ of the values in SI units, its residual
//! degrees of freedom N - D, and the data file it came from (name and SHA-256). The key table
//! (`keys.rs`) reads its six fields; [`check`] then checks them as a whole, from
//! [`Params::validate`]:
//!
//! * every key a numeric parameter key (not `solver.max_steps`) that applies to the config,
//!   listed once;
//! * one value per key; a covariance of one row per key and one entry per key in each row;
//! * the covariance symmetric and positive semi-definite, judged on its correlation form
//!   `R = S⁻¹ C S⁻¹` (`S` the standard errors; 1 where a variance is 0), so that the keys'
//!   units do not matter: `|R_ij - R_ji| <= 1e-9`, every variance >= 0 and every eigenvalue of
//!   `R` >= -1e-9. A covariance that `calibrate` computed passes by construction (it is
//!   `s² V Σ⁻² Vᵀ` from an SVD), so a failure means the table was edited by hand;
//! * the SHA-256 64 hex digits, the data file named.
//!
//! The values are not checked against the config's own values of the keys: a config that
//! sets a fitted key elsewhere (`--set recovery.switch_at=...`) holds it at that setting, and
//! the interval says so.

use nalgebra::{DMatrix, SymmetricEigen};
use toml_edit::{DocumentMut, Value};

use crate::params::{Fit, Params};

use super::keys::{param, Kind};
use super::ConfigError;

/// The tolerance of the symmetry and semi-definiteness checks, on the correlation form.
const TOLERANCE: f64 = 1e-9;

fn fit_error(field: &str, advice: impl Into<String>) -> ConfigError {
    ConfigError::Fit {
        key: format!("calibration.fit.{field}"),
        location: String::new(),
        advice: advice.into(),
    }
}

/// Every check of a recorded fit (see the module doc).
pub(super) fn check(p: &Params, fit: &Fit) -> Result<(), ConfigError> {
    check_keys(p, fit)?;
    check_sizes(fit)?;
    check_covariance(fit)?;
    if fit.data.trim().is_empty() {
        return Err(fit_error("data", "name the data file the fit was made on"));
    }
    let sha = &fit.data_sha256;
    if sha.len() != 64 || !sha.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(fit_error(
            "data_sha256",
            format!(
                "\"{sha}\" is not a SHA-256: write the 64 hex digits `sha256sum {}` prints",
                fit.data
            ),
        ));
    }
    Ok(())
}

/// The keys: numeric parameter keys of this config, each once.
fn check_keys(p: &Params, fit: &Fit) -> Result<(), ConfigError> {
    if fit.keys.is_empty() {
        return Err(fit_error("keys", "list at least one fitted key"));
    }
    for (i, key) in fit.keys.iter().enumerate() {
        let numeric = matches!(param(key).map(|k| &k.kind), Some(Kind::Num { .. }));
        if !numeric {
            return Err(fit_error(
                "keys",
                format!(
                    "\"{key}\" is not a parameter key that can be fitted: list the keys of \
                     `recovol calibrate --fit` (physical values such as \"machine.dry_friction\")"
                ),
            ));
        }
        if fit.keys[..i].contains(key) {
            return Err(fit_error(
                "keys",
                format!("\"{key}\" is listed twice: list each fitted key once"),
            ));
        }
        p.get_si(key).map_err(|e| {
            fit_error(
                "keys",
                format!("\"{key}\" does not apply to this config: {e}"),
            )
        })?;
    }
    Ok(())
}

/// One value per key; a square covariance of the keys' size.
fn check_sizes(fit: &Fit) -> Result<(), ConfigError> {
    let n = fit.keys.len();
    if fit.values.len() != n {
        return Err(fit_error(
            "values",
            format!(
                "{} values for {n} keys: give one value per key, in the order of `keys`",
                fit.values.len()
            ),
        ));
    }
    if fit.covariance.len() != n {
        return Err(fit_error(
            "covariance",
            format!(
                "{} rows for {n} keys: the covariance has one row per key",
                fit.covariance.len()
            ),
        ));
    }
    if let Some((i, row)) = fit
        .covariance
        .iter()
        .enumerate()
        .find(|(_, r)| r.len() != n)
    {
        return Err(fit_error(
            "covariance",
            format!(
                "row {} has {} entries for {n} keys: each row has one entry per key",
                i + 1,
                row.len()
            ),
        ));
    }
    Ok(())
}

/// Variances >= 0, symmetric and positive semi-definite in correlation form.
fn check_covariance(fit: &Fit) -> Result<(), ConfigError> {
    let c = &fit.covariance;
    let n = c.len();
    if let Some(i) = (0..n).find(|&i| c[i][i] < 0.0) {
        return Err(fit_error(
            "covariance",
            format!(
                "the variance of {} (row {}, column {1}) is {}: a variance cannot be negative",
                fit.keys[i],
                i + 1,
                c[i][i]
            ),
        ));
    }
    let s: Vec<f64> = (0..n)
        .map(|i| if c[i][i] > 0.0 { c[i][i].sqrt() } else { 1.0 })
        .collect();
    let r = DMatrix::from_fn(n, n, |i, j| c[i][j] / (s[i] * s[j]));
    for i in 0..n {
        for j in i + 1..n {
            if (r[(i, j)] - r[(j, i)]).abs() > TOLERANCE {
                return Err(fit_error(
                    "covariance",
                    format!(
                        "is not symmetric: row {}, column {} is {} but row {1}, column {0} is {}",
                        i + 1,
                        j + 1,
                        c[i][j],
                        c[j][i]
                    ),
                ));
            }
        }
    }
    let sym = (&r + r.transpose()) * 0.5;
    let eigen = SymmetricEigen::new(sym);
    let smallest = eigen
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let largest = eigen.eigenvalues.iter().copied().fold(0.0_f64, f64::max);
    if smallest < -TOLERANCE * largest.max(1.0) {
        return Err(fit_error(
            "covariance",
            format!(
                "is not positive semi-definite: its correlation form has the eigenvalue {smallest:.3e} \
                 (a correlation beyond +-1, or correlations that contradict each other); rewrite \
                 the table with `recovol calibrate --write-config`"
            ),
        ));
    }
    Ok(())
}

// ------------------------------------------------------------------------------------------
// The table's text
// ------------------------------------------------------------------------------------------

/// A TOML number for an SI value: its shortest round-trip text (`134.55`, `2.0`, `4.86e-5`).
fn number(x: f64) -> String {
    format!("{x:?}")
}

/// A TOML string (quoted and escaped).
fn string(s: &str) -> String {
    Value::from(s).to_string().trim().to_string()
}

/// The `[calibration.fit]` table as `recovol calibrate --write-config` writes it: a comment
/// that says what it is, the fields, the covariance one row per line. Parsing it gives `fit`
/// back exactly (the numbers are written to round-trip).
pub fn fit_table_text(fit: &Fit) -> String {
    let list = |items: Vec<String>| format!("[{}]", items.join(", "));
    let rows: Vec<String> = fit
        .covariance
        .iter()
        .map(|row| format!("    {},\n", list(row.iter().map(|x| number(*x)).collect())))
        .collect();
    format!(
        "# CALIBRATED: the fit that gave the values above (`recovol calibrate --write-config`), \
         for\n# x_stop's 95 % interval in simulate, cycle and optimize: the fitted keys, their \
         values and\n# linearised covariance s² (JᵀJ)⁺ in SI units, its residual degrees of \
         freedom (rows minus\n# keys), and the data fitted.\n[calibration.fit]\ndata = {}\n\
         data_sha256 = {}\nkeys = {}\nvalues = {}\ndof = {}\ncovariance = [\n{}]\n",
        string(&fit.data),
        string(&fit.data_sha256),
        list(fit.keys.iter().map(|k| string(k)).collect()),
        list(fit.values.iter().map(|x| number(*x)).collect()),
        fit.dof,
        rows.concat()
    )
}

/// `text` with its `[calibration.fit]` table replaced by `fit` (the old one, with the comments
/// above it, removed; the new one appended at the end). Everything else keeps its text.
pub fn edit_fit(text: &str, fit: &Fit) -> Result<String, ConfigError> {
    let mut doc: DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| ConfigError::Syntax {
                message: e.to_string().trim_end().to_string(),
            })?;
    if let Some(cal) = doc
        .get_mut("calibration")
        .and_then(|c| c.as_table_like_mut())
    {
        cal.remove("fit");
    }
    let mut out = doc.to_string();
    while out.ends_with("\n\n") {
        out.pop();
    }
    if !out.is_empty() && !out.ends_with('\n') {
        out.push('\n');
    }
    if !out.is_empty() {
        out.push('\n');
    }
    out.push_str(&fit_table_text(fit));
    out.parse::<DocumentMut>().map_err(|e| ConfigError::Edit {
        key: "calibration.fit".to_string(),
        reason: format!(
            "the config's [calibration] is written in a form a [calibration.fit] table \
                 cannot extend ({})",
            e.to_string().trim_end()
        ),
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{parse_str, to_toml_string};

    /// A small complete config with a `[calibration]` bound and comments.
    const BASE: &str = r#"# Rig 7
[machine]
mass = "34 kg"
# ENGINEERING ESTIMATE: catalogue
dry_friction = "60 N"
viscous_friction = "40 N s/m"

[cylinder]
bore = "32 mm"
rod = "12 mm"
stroke = "500 mm"
dead_volume_work = "1.71e-4 m3"
dead_volume_exhaust = "7.56e-5 m3"

[supply]
pressure = "630 kPa"

[lines.supply]
area = "7.85e-5 m2"
flow_coefficient = 0.24

[lines.exhaust]
area = "7.85e-5 m2"
flow_coefficient = 0.35

[recovery]
volume = "42 cm3"
precharge = "400 kPa"
switch_at = "0.20 m"

[calibration]
"machine.dry_friction" = ["0 N", "300 N"]
"#;

    fn fit() -> Fit {
        Fit {
            data: "data/rig 7.csv".into(),
            data_sha256: "ab".repeat(32),
            keys: vec!["machine.dry_friction".into(), "recovery.switch_at".into()],
            values: vec![61.25, 0.2],
            covariance: vec![vec![9.5, -0.012], vec![-0.012, 4.0e-5]],
            dof: 4,
        }
    }

    fn with_fit(f: &Fit) -> String {
        edit_fit(BASE, f).unwrap_or_else(|e| panic!("{e}"))
    }

    fn refused(f: &Fit, fragments: &[&str]) {
        let e = parse_str(&with_fit(f), &[]).unwrap_err();
        let msg = e.to_string();
        for frag in fragments {
            assert!(msg.contains(frag), "`{frag}` not in: {msg}");
        }
    }

    #[test]
    fn written_table_parses_back_exactly_and_keeps_the_rest() {
        let mut f = fit();
        f.values = vec![134.5536258625967, 0.18554961751458138];
        f.covariance = vec![vec![486064.3, -14.67], vec![-14.67, 0.0504451]];
        let text = with_fit(&f);
        println!("{text}");
        let p = parse_str(&text, &[]).unwrap();
        let cal = p.calibration.unwrap();
        assert_eq!(cal.fit.as_ref(), Some(&f));
        assert_eq!(cal.bounds.len(), 1);
        assert!(text.starts_with(BASE), "the text before the table changed");
        assert!(text.contains("[calibration.fit]\ndata = \"data/rig 7.csv\"\n"));
        // Written again: the old table replaced, not repeated.
        let again = edit_fit(&text, &fit()).unwrap();
        assert_eq!(again.matches("[calibration.fit]").count(), 1);
        assert_eq!(again.matches("# CALIBRATED: the fit").count(), 1);
        assert_eq!(
            parse_str(&again, &[]).unwrap().calibration.unwrap().fit,
            Some(fit())
        );
        // And through the fresh serialisation of `--write-config`'s fallback.
        let p = parse_str(&again, &[]).unwrap();
        assert_eq!(parse_str(&to_toml_string(&p), &[]).unwrap(), p);
    }

    #[test]
    fn a_config_without_calibration_gets_the_table_at_the_end() {
        let text = BASE.split("[calibration]").next().unwrap();
        let out = edit_fit(text, &fit()).unwrap();
        let p = parse_str(&out, &[]).unwrap();
        let cal = p.calibration.unwrap();
        assert!(cal.bounds.is_empty());
        assert_eq!(cal.fit, Some(fit()));
    }

    #[test]
    fn covariance_must_be_symmetric_and_semi_definite() {
        let mut f = fit();
        f.covariance[0][1] = -0.013;
        refused(
            &f,
            &[
                "calibration.fit.covariance",
                "not symmetric",
                "row 1, column 2",
            ],
        );
        let mut f = fit();
        // Correlation -0.012 / sqrt(9.5 * 4e-5) = -0.62; -0.03 makes it -1.54.
        f.covariance[0][1] = -0.03;
        f.covariance[1][0] = -0.03;
        refused(&f, &["not positive semi-definite", "line "]);
        let mut f = fit();
        f.covariance[1][1] = -1e-6;
        refused(&f, &["cannot be negative", "recovery.switch_at"]);
        // Perfectly correlated is semi-definite: accepted.
        let mut f = fit();
        let c = -(9.5f64 * 4.0e-5).sqrt();
        f.covariance = vec![vec![9.5, c], vec![c, 4.0e-5]];
        assert!(parse_str(&with_fit(&f), &[]).is_ok());
        // A zero variance with zero covariances is a key held exactly: accepted.
        let mut f = fit();
        f.covariance = vec![vec![9.5, 0.0], vec![0.0, 0.0]];
        assert!(parse_str(&with_fit(&f), &[]).is_ok());
    }

    #[test]
    fn sizes_and_keys_must_match() {
        let mut f = fit();
        f.values.push(1.0);
        refused(&f, &["calibration.fit.values", "3 values for 2 keys"]);
        let mut f = fit();
        f.covariance.pop();
        refused(&f, &["calibration.fit.covariance", "1 rows for 2 keys"]);
        let mut f = fit();
        f.covariance[1].push(0.0);
        refused(&f, &["row 2 has 3 entries for 2 keys"]);
        let mut f = fit();
        f.keys[1] = "recovery.switch".into();
        refused(
            &f,
            &[
                "calibration.fit.keys",
                "\"recovery.switch\"",
                "not a parameter key",
            ],
        );
        let mut f = fit();
        f.keys[1] = "solver.max_steps".into();
        refused(&f, &["\"solver.max_steps\"", "not a parameter key"]);
        let mut f = fit();
        f.keys[1] = "machine.dry_friction".into();
        refused(&f, &["listed twice"]);
        let mut f = fit();
        f.keys[1] = "heat.coefficient".into();
        refused(&f, &["does not apply to this config", "[heat]"]);
        let mut f = fit();
        f.data_sha256 = "abc".into();
        refused(&f, &["calibration.fit.data_sha256", "64 hex digits"]);
    }

    #[test]
    fn fields_have_their_forms() {
        let text = with_fit(&fit());
        let bad = |from: &str, to: &str, fragments: &[&str]| {
            assert!(text.contains(from), "{from}");
            let e = parse_str(&text.replace(from, to), &[]).unwrap_err();
            let msg = e.to_string();
            for f in fragments {
                assert!(msg.contains(f), "`{f}` not in: {msg}");
            }
        };
        bad(
            "dof = 4",
            "dof = 0",
            &["calibration.fit.dof", "whole number >= 1"],
        );
        bad(
            "dof = 4",
            "",
            &["missing", "calibration.fit.dof", "--write-config"],
        );
        bad(
            "values = [61.25, 0.2]",
            "values = [\"61.25 N\", 0.2]",
            &["calibration.fit.values", "no unit strings"],
        );
        bad(
            "values = [61.25, 0.2]",
            "values = [61.25, nan]",
            &["calibration.fit.values", "finite"],
        );
        bad(
            "dof = 4",
            "dof = 4\nrms = 1",
            &["calibration.fit.rms", "takes the keys `data`"],
        );
        bad(
            "keys = [",
            "keys = [1, ",
            &["calibration.fit.keys", "array of strings"],
        );
        bad(
            "covariance = [\n    [",
            "covariance = [\n    1, [",
            &["calibration.fit.covariance", "array of rows"],
        );
    }
}
