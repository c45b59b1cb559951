//! What every section of the page shares: escaping, the tagged numbers, and the words for
//! outcomes, switches and limits.

use std::fmt::Write as _;

use recovol_inverse::design::DesignResult;
use recovol_inverse::judge::{Judge, SteadyCycle};
use recovol_model::config::key_dim;
use recovol_model::cycle::{CycleOutcome, SwitchReason};
use recovol_model::units::{self, Dim};
use recovol_model::Outcome;

use crate::signoff::SignOff;

/// Escape text for HTML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// A tagged number: `value * scale` with `dec` decimals.
pub fn num(key: &str, value: f64, scale: f64, dec: usize) -> String {
    if !value.is_finite() {
        return format!(
            r#"<span class="num" data-key="{}" data-si="{value}" data-scale="{scale}">&#8212;</span>"#,
            esc(key)
        );
    }
    let shown = value * scale;
    let shown = if shown == 0.0 { 0.0 } else { shown };
    format!(
        r#"<span class="num" data-key="{}" data-si="{value}" data-scale="{scale}">{shown:.dec$}</span>"#,
        esc(key)
    )
}

/// A tagged number in scientific notation with `dec` decimals of the mantissa (`2.14e-9`).
pub fn num_sci(key: &str, value: f64, dec: usize) -> String {
    if !value.is_finite() {
        return num(key, value, 1.0, dec);
    }
    format!(
        r#"<span class="num" data-key="{}" data-si="{value}" data-scale="1">{value:.dec$e}</span>"#,
        esc(key)
    )
}

/// The design's steady cycle when it was judged by the cycle (None under `--stroke-only`).
pub fn steady_of(d: &DesignResult) -> Option<&SteadyCycle> {
    d.steady.as_ref().filter(|_| d.judged_by == Judge::Cycle)
}

/// What the air is counted per: `cycle` or `stroke`.
pub(super) fn per(d: &DesignResult) -> &'static str {
    if steady_of(d).is_some() {
        "cycle"
    } else {
        "stroke"
    }
}

/// A configured limit's row in the design result (its index in `/limits`).
pub(super) fn limit_index(d: &DesignResult, name: &str) -> Option<usize> {
    d.limits.iter().position(|l| l.name == name)
}

/// "against the limit L (margin M %)" for the limit `name`, or that none is configured.
pub(super) fn against_limit(
    d: &DesignResult,
    name: &str,
    scale: f64,
    dec: usize,
    unit: &str,
) -> String {
    match limit_index(d, name) {
        Some(i) => {
            let l = &d.limits[i];
            format!(
                "{} limit {} {unit} (design.limits.{name}), margin {} %",
                if l.margin >= 0.0 {
                    "<span class=\"ok\">within</span> the"
                } else {
                    "<span class=\"bad\">over</span> the"
                },
                num(&format!("/limits/{i}/limit"), l.limit, scale, dec),
                num(&format!("/limits/{i}/margin"), l.margin, 100.0, 1)
            )
        }
        None => format!("no limit configured (design.limits.{name})"),
    }
}

pub(super) fn switch_reason(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Position => "the table reached x_R",
        SwitchReason::Stick => "the table stuck on the recovered air before x_R",
        SwitchReason::NoBreakaway => {
            "no breakaway: the air of E and A cannot start the return against friction, so A is \
             isolated at the stop and the whole return runs on the supply"
        }
    }
}

pub(super) fn switch_reason_short(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Position => "at x_R",
        SwitchReason::Stick => "stuck",
        SwitchReason::NoBreakaway => "no breakaway",
    }
}

pub(super) fn cycle_outcome_text(o: CycleOutcome) -> &'static str {
    match o {
        CycleOutcome::Stopped => "a whole cycle: stopped forward, returned home, dwelt there",
        CycleOutcome::EndOfStroke => "end of stroke (the forward stroke did not stop)",
        CycleOutcome::NoMotion => "no motion",
        CycleOutcome::NoReturn => "no return (the table does not get home)",
    }
}

/// A mass of air as normal litres of free air, from the reference density the result carries
/// (`air.anr_density_kg_m3`: the model's `free_air_nl` without the gas at hand).
pub(super) fn normal_litres(kg: f64, rho_kg_m3: f64) -> f64 {
    kg / rho_kg_m3 * 1e3
}

/// An untagged number for derived values (perturbations, sweeps) that live in the extra data
/// only through their own pointers.
pub(super) fn fmt(value: Option<f64>, scale: f64, dec: usize) -> String {
    match value {
        Some(v) if v.is_finite() => {
            let s = format!("{:.dec$}", v * scale);
            // No "-0.0": a value that rounds to zero is zero.
            match s.strip_prefix('-') {
                Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
                _ => s,
            }
        }
        _ => "&#8212;".to_string(),
    }
}

/// A config key's SI value as the terminal shows it ([`units::readable`]: 4 significant
/// digits in a readable unit), with the unit's powers as superscripts: `700.0 kPa`,
/// `42.00 cm³`, `61.53 N`.
pub(super) fn readable(key: &str, v: f64) -> String {
    let text = units::readable(v, key_dim(key).unwrap_or(Dim::Dimensionless));
    text.replace("m3", "m³").replace("m2", "m²")
}

pub(super) fn tr(out: &mut String, head: &str, cells: &[String]) {
    let _ = write!(out, "<tr><th>{head}</th>");
    for c in cells {
        let _ = write!(out, "<td>{c}</td>");
    }
    out.push_str("</tr>\n");
}

pub(super) fn outcome_text(o: Option<Outcome>) -> &'static str {
    match o {
        Some(Outcome::Stopped) => "stopped",
        Some(Outcome::EndOfStroke) => "end of stroke",
        Some(Outcome::NoMotion) => "no motion",
        None => "failed",
    }
}

pub(super) fn payload_text(s: &SignOff) -> String {
    let m = &s.design.payloads_kg;
    match m.as_slice() {
        [one] => format!("{} kg", num("/payloads_kg/0", *one, 1.0, 2)),
        ms => format!(
            "{} kg to {} kg ({} points)",
            num("/payloads_kg/0", ms[0], 1.0, 2),
            num(
                &format!("/payloads_kg/{}", ms.len() - 1),
                ms[ms.len() - 1],
                1.0,
                2
            ),
            ms.len()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_tagged() {
        let s = num("/settings/precharge_pa", 192269.4490528868, 1e-3, 1);
        assert!(s.contains("data-si=\"192269.4490528868\""));
        assert!(s.contains(">192.3<"));
        assert!(num("/x", f64::NAN, 1.0, 2).contains("&#8212;"));
        assert_eq!(fmt(Some(-0.01), 1.0, 1), "0.0");
        assert_eq!(readable("recovery.precharge", 700000.0), "700.0 kPa");
        assert_eq!(readable("recovery.volume", 0.000042), "42.00 cm³");
        assert_eq!(readable("machine.dry_friction", 61.53421), "61.53 N");
        assert_eq!(readable("recovery.switch_at", 0.1855), "185.5 mm");
        assert_eq!(readable("lines.supply.area", 7.85e-5), "78.50 mm²");
        assert_eq!(fmt(Some(-0.06), 1.0, 1), "-0.1");
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }
}
