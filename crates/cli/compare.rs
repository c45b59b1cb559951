//! `recovol calibrate CONFIG --data FILE --compare CANDIDATES.toml`: every candidate reading of
//! the machine calibrated and assessed (`recovol_inverse::selection::compare`), printed as one table
//! sorted by leave-one-out RMS, with the leave-one-out errors per row and the intervals of the
//! poorly determined keys. A bad candidates file, a candidate's override the config refuses or
//! a key it cannot fit is an error naming the candidate and the key (exit 2) before anything
//! is computed.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::calibration::measurements::Measurements;
use recovol_inverse::selection::compare::{
    check_candidates, compare, parse_candidates, Comparison, Entry,
};
use recovol_inverse::selection::profile::Interval;
use recovol_model::config;

use crate::flags::{load_data, pairs, CalibrateArgs};
use crate::keys::with_unit;
use crate::output::to_json;
use crate::InputError;

pub fn run(args: &CalibrateArgs, file: &Path) -> anyhow::Result<ExitCode> {
    let global = pairs(&args.set);
    let base = config::load(&args.config, &global)?;
    let data = load_data(&args.data, base.ambient.pressure_pa)?;
    let entries = entries(args, file, &global)?;
    check_candidates(&entries, &data).with_context(|| format!("{}", file.display()))?;
    let cmp = compare(&entries, &data, &args.request().options()).with_context(|| {
        format!(
            "comparing the candidates of {} on {}",
            file.display(),
            args.data.display()
        )
    })?;
    if args.json {
        print!("{}", to_json(&cmp)?);
    } else {
        print!("{}", table(&cmp, args, file, &data));
    }
    Ok(ExitCode::SUCCESS)
}

/// The candidates of `file`, each with the config its overrides (after `--set`) give.
fn entries(
    args: &CalibrateArgs,
    file: &Path,
    global: &[(String, String)],
) -> anyhow::Result<Vec<Entry>> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| InputError(anyhow::anyhow!("cannot read {}: {e}", file.display())))?;
    let candidates = parse_candidates(&text)
        .map_err(|e| InputError(anyhow::anyhow!("{}: {e}", file.display())))?;
    candidates
        .into_iter()
        .map(|candidate| {
            let mut overrides = global.to_vec();
            overrides.extend(candidate.overrides()?);
            let params = config::load(&args.config, &overrides).with_context(|| {
                format!(
                    "{}: candidate `{}`: its `set` on {}",
                    file.display(),
                    candidate.name,
                    args.config.display()
                )
            })?;
            Ok(Entry { candidate, params })
        })
        .collect()
}

/// The human table (module doc).
fn table(c: &Comparison, args: &CalibrateArgs, file: &Path, data: &Measurements) -> String {
    let mut out = format!(
        "model comparison on {} ({} rows x {} replicates): {} candidates of {}, {} simulations\n",
        args.data.display(),
        c.rows,
        c.replicates,
        c.candidates.len(),
        file.display(),
        c.simulations
    );
    if let Some(a) = c.candidates.iter().find_map(|r| r.adequacy.as_ref()) {
        out.push_str(&format!(
            "Cochran's G {:.4} (critical {:.4}): row variances {}; s_y^2 {:.4e} m2 ({} df), \
             alpha = {}\n",
            a.cochran_g,
            a.cochran_g_crit,
            if a.homogeneous {
                "homogeneous"
            } else {
                "NOT homogeneous"
            },
            a.s2_reproducibility,
            a.df_reproducibility,
            c.alpha
        ));
    }
    out.push('\n');
    out.push_str(&ranking(c));
    out.push_str(&folds(c, data));
    out.push_str(&identifiability(c));
    out.push_str(&match &c.chosen {
        Some(name) => format!(
            "\nchosen: {name}, the lowest leave-one-out RMS among the candidates that pass \
             Cochran's and Fisher's tests with D = the keys fitted\n"
        ),
        None => "\nchosen: none (no candidate passes Cochran's and Fisher's tests)\n".to_string(),
    });
    out
}

fn opt(x: Option<f64>, text: impl Fn(f64) -> String) -> String {
    x.map_or("-".to_string(), text)
}

/// The sorted table: one line per candidate.
fn ranking(c: &Comparison) -> String {
    let w = name_width(c);
    let mut out = format!(
        "rank  {:<w$}{:>3}{:>9}{:>9}{:>9}{:>9}{:>17}  {:<8}{:>8}\n",
        "candidate", "D", "RMS", "LOO RMS", "dAICc", "BIC", "Fisher F (crit)", "passes", "max |r|"
    );
    for r in &c.candidates {
        let a = r.adequacy.as_ref();
        let fisher = a.map_or("-".to_string(), |a| {
            format!("{:.3} ({:.3})", a.fisher_f, a.fisher_f_crit)
        });
        let loo = r.cross_validation.as_ref().and_then(|v| v.rms_m);
        out.push_str(&format!(
            "{:>4}{} {:<w$}{:>3}{:>9}{:>9}{:>9}{:>9}{:>17}  {:<8}{:>8}\n",
            r.rank,
            if r.chosen { "*" } else { " " },
            r.name,
            r.keys,
            opt(r.rms_m, |x| format!("{:.3}", x * 1e3)),
            opt(loo, |x| format!("{:.3}", x * 1e3)),
            opt(r.delta_aicc, |x| format!("{x:.2}")),
            opt(r.information.as_ref().map(|i| i.bic), |x| format!("{x:.2}")),
            fisher,
            match (a, r.passes) {
                (None, _) => "-",
                (Some(_), true) => "yes",
                (Some(_), false) => "no",
            },
            opt(
                r.max_correlation.as_ref().map(|m| m.value.abs()),
                |x| format!("{x:.3}")
            ),
        ));
        if let Some(e) = &r.error {
            out.push_str(&format!("      {}: {e}\n", r.name));
        }
    }
    out.push_str(
        "(RMS and LOO RMS in mm, in sample and leave-one-out; dAICc: AICc minus the lowest; \
         * chosen)\n",
    );
    out
}

fn name_width(c: &Comparison) -> usize {
    c.candidates
        .iter()
        .map(|r| r.name.len())
        .max()
        .unwrap_or(9)
        .max(9)
        + 2
}

/// Each candidate's leave-one-out error per row, mm.
fn folds(c: &Comparison, data: &Measurements) -> String {
    let w = name_width(c);
    let mut out = format!(
        "\nleave-one-out errors (model - mean, mm), by line of {}:\n      {:<w$}",
        "the data file", "candidate"
    );
    for row in &data.rows {
        out.push_str(&format!("{:>8}", row.line));
    }
    out.push('\n');
    for r in &c.candidates {
        let Some(cv) = &r.cross_validation else {
            continue;
        };
        out.push_str(&format!("      {:<w$}", r.name));
        for f in &cv.rows {
            out.push_str(&format!(
                "{:>8}",
                opt(f.error_m, |x| format!("{:+.2}", x * 1e3))
            ));
        }
        out.push('\n');
        for f in cv.rows.iter().filter(|f| f.failure.is_some()) {
            out.push_str(&format!(
                "        line {}: {}\n",
                f.line,
                f.failure.as_deref().unwrap_or_default()
            ));
        }
    }
    out
}

/// The largest correlation and the intervals of the poorly determined keys.
fn identifiability(c: &Comparison) -> String {
    let mut out = "\nidentifiability: largest |correlation| of two fitted keys; 95 % intervals of \
                   the poorly determined keys (profile likelihood unless marked linearised)\n"
        .to_string();
    for r in &c.candidates {
        if r.error.is_some() {
            continue;
        }
        out.push_str(&format!("  {}", r.name));
        match &r.max_correlation {
            Some(m) => out.push_str(&format!(
                ": {} ~ {} {:+.3}\n",
                m.keys[0], m.keys[1], m.value
            )),
            None => out.push_str(": one key\n"),
        }
        for i in &r.intervals {
            out.push_str(&format!("    {}\n", interval_text(i)));
        }
    }
    out
}

/// `machine.dry_friction 134.5 N in [0 N (bound), 180.2 N]`, with the method when linearised.
fn interval_text(i: &Interval) -> String {
    let end = |x: f64, at_bound: bool| {
        format!(
            "{}{}",
            with_unit(x, &i.key, 3),
            if at_bound { " (bound)" } else { "" }
        )
    };
    let method = match &i.note {
        Some(note) => format!("  linearised ({note})"),
        None => String::new(),
    };
    format!(
        "{} {} in [{}, {}]{method}",
        i.key,
        with_unit(i.value, &i.key, 4),
        end(i.lo, i.lo_at_bound),
        end(i.hi, i.hi_at_bound)
    )
}
