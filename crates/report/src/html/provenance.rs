//! Section 7, provenance: where each plant value comes from.

use std::fmt::Write as _;

use super::common::{esc, fmt, readable, tr};
use crate::signoff::SignOff;

pub(super) fn provenance_section(o: &mut String, s: &SignOff) {
    let p = &s.extras.provenance;
    o.push_str("<section id=\"provenance\">\n<h2>7. Model provenance</h2>\n");
    // The design replaces the config's recovery settings: those are not the model's.
    let designed = [
        "recovery.precharge",
        "recovery.volume",
        "recovery.switch_at",
    ];
    let keys_of = |src: &str| -> String {
        p.entries
            .iter()
            .filter(|e| e.source == src && !designed.contains(&e.key.as_str()))
            .map(|e| format!("<code>{}</code>", esc(&e.key)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let estimates = keys_of("estimate");
    let estimates = if estimates.is_empty() {
        String::new()
    } else {
        format!(" Engineering estimates: {estimates}.")
    };
    if p.status == "calibrated" {
        let fitted: Vec<String> = p
            .entries
            .iter()
            .filter(|e| e.source == "calibrated")
            .map(|e| format!("<code>{}</code>", esc(&e.key)))
            .collect();
        let _ = writeln!(
            o,
            "<p id=\"calibration-status\"><b class=\"ok\">Calibrated:</b> {} fitted to measured \
             stop coordinates (<span class=\"tag tag-calibrated\">calibrated</span> below).{estimates} \
             The fit and its adequacy test follow; section 6 shows what the stop depends on.</p>",
            fitted.join(", ")
        );
    } else {
        let _ = writeln!(
            o,
            "<p id=\"calibration-status\"><b class=\"bad\">Uncalibrated:</b> no value of this config \
             was fitted to measurements by <code>recovol calibrate</code>.{estimates} The stop \
             coordinate depends on them (section 6): check the design on the machine, or \
             calibrate first.</p>"
        );
    }
    if !p.preamble.is_empty() {
        let _ = writeln!(
            o,
            "<blockquote class=\"note\">{}</blockquote>",
            p.preamble
                .iter()
                .map(|l| esc(l))
                .collect::<Vec<_>>()
                .join("<br>")
        );
    }
    calibration_check(o, s);
    if !p.calibration_bounds.is_empty() {
        o.push_str("<h3>[calibration] bounds in the config</h3>\n<table>\n<tr><th>key</th><th class=\"r\">lower</th><th class=\"r\">upper</th></tr>\n");
        for (k, b) in &p.calibration_bounds {
            let _ = writeln!(
                o,
                "<tr><td><code>{}</code></td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
                esc(k),
                esc(&readable(k, b[0])),
                esc(&readable(k, b[1]))
            );
        }
        o.push_str("</table>\n");
    }
    o.push_str("<h3>Where each plant value comes from (the config's comments)</h3>\n<p class=\"note\">recovery.precharge, \
                recovery.volume and recovery.switch_at are the config's own settings; the report's design \
                (section 1) replaces them.</p>\n<table class=\"wide\">\n<tr><th>key</th><th>value</th><th>source</th><th>comment</th></tr>\n");
    for e in &p.entries {
        let _ = writeln!(
            o,
            "<tr><td class=\"nowrap\"><code>{}</code></td><td class=\"mono nowrap\">{}</td><td><span class=\"tag tag-{}\">{}</span></td><td class=\"note\">{}</td></tr>",
            esc(&e.key),
            esc(&e.text),
            esc(&e.source),
            esc(&e.source),
            esc(&e.comment)
        );
    }
    o.push_str("</table>\n</section>\n");
}

/// The calibration the config names, re-checked: its data, fit and adequacy test.
fn calibration_check(o: &mut String, s: &SignOff) {
    let p = &s.extras.provenance;
    if let Some(c) = &p.calibration {
        o.push_str("<h3>Calibration</h3>\n<table class=\"kv\">\n");
        tr(
            o,
            "Fitted keys (values in this config)",
            &[c.fitted
                .iter()
                .map(|(k, v)| format!("<code>{}</code> = {}", esc(k), esc(&readable(k, *v))))
                .collect::<Vec<_>>()
                .join("<br>")],
        );
        tr(
            o,
            "Data",
            &[format!(
                "<code>{}</code>{}",
                esc(&c.data_file),
                c.data_sha256
                    .as_ref()
                    .map(|h| format!(" (SHA-256 <code>{h}</code>)"))
                    .unwrap_or_default()
            )],
        );
        tr(
            o,
            "RMS of the fit",
            &[format!(
                "{} mm quoted by the config; {} mm recomputed here",
                fmt(c.quoted_rms_m, 1e3, 2),
                fmt(c.rms_m, 1e3, 2)
            )],
        );
        if let Some(a) = &c.adequacy {
            tr(
                o,
                "Adequacy (the paper's test)",
                &[format!(
                    "<span id=\"adequacy\" class=\"{}\">{}</span>: Fisher F = {:.3} against F_crit = {:.3} \
                     (p = {:.3}, {} and {} degrees of freedom); Cochran G = {:.3} against G_crit = {:.3} \
                     ({}); alpha = {}",
                    if a.adequate { "ok" } else { "bad" },
                    if a.adequate { "adequate" } else { "not adequate" },
                    a.fisher_f,
                    a.fisher_f_crit,
                    a.p_value,
                    a.df_adequacy,
                    a.df_reproducibility,
                    a.cochran_g,
                    a.cochran_g_crit,
                    if a.homogeneous {
                        "row variances homogeneous"
                    } else {
                        "row variances NOT homogeneous"
                    },
                    a.alpha
                )],
            );
        }
        if let Some(e) = &c.error {
            tr(
                o,
                "Check",
                &[format!("<span class=\"bad\">{}</span>", esc(e))],
            );
        }
        o.push_str("</table>\n");
        if !c.rows.is_empty() {
            o.push_str("<table>\n<tr><th>settings</th><th class=\"r\">measured mean [m]</th><th class=\"r\">model [m]</th><th class=\"r\">residual [mm]</th></tr>\n");
            for r in &c.rows {
                let settings = r
                    .settings
                    .iter()
                    .map(|(k, v)| format!("{} = {}", esc(k), esc(&readable(k, *v))))
                    .collect::<Vec<_>>()
                    .join(", ");
                let _ = writeln!(
                    o,
                    "<tr><td>{settings}</td><td class=\"r\">{:.4}</td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
                    r.mean_m,
                    fmt(r.model_m, 1.0, 4),
                    fmt(r.model_m.map(|x| x - r.mean_m), 1e3, 2)
                );
            }
            o.push_str("</table>\n");
        }
    }
}
