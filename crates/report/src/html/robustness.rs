//! Section 6, robustness: x_stop over the payload and perturbed plants, and the
//! calibration's interval.

use std::fmt::Write as _;

use recovol_inverse::judge::Judge;
use recovol_model::cycle::CycleOutcome;

use super::common::{esc, fmt, normal_litres, num, outcome_text};
use super::interval::interval_bars;
use crate::plots::{self, Bar};
use crate::signoff::{Perturbed, ReportError, SignOff};

/// What the calibration says of x_stop: the interval, how it was computed and checked, the
/// probability of stopping within the tolerance.
fn calibration_paragraph(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let Some(i) = &d.x_stop_interval else {
        o.push_str(
            "<p id=\"robustness-calibration\">The config records no calibration \
             (<code>[calibration.fit]</code>), so x_stop has no interval from one: \
             <code>recovol calibrate --write-config</code> records it.</p>\n",
        );
        return;
    };
    let m = |key: &str, v: f64| num(key, v, 1e3, 1);
    let held = if i.held.is_empty() {
        String::new()
    } else {
        format!(
            "; held at the design's own values: {}",
            i.held
                .iter()
                .map(|k| format!("<code>{}</code>", esc(k)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let _ = write!(
        o,
        "<p id=\"robustness-calibration\">From the config's calibration \
         (<code>[calibration.fit]</code>, {} keys fitted, {} residual degrees of freedom): x_stop \
         at the nominal payload lies in {} to {} mm with {:.0} % confidence ({}: \
         &#963; = {} mm, Student's t = {}; propagated: {}{held}). The probability of stopping \
         within &#177;{} mm of the target is {}",
        i.keys.len() + i.held.len(),
        i.dof,
        m("/x_stop_interval/interval_m/0", i.interval_m[0]),
        m("/x_stop_interval/interval_m/1", i.interval_m[1]),
        100.0 * i.level,
        match i.profile {
            Some(_) => format!(
                "the profile likelihood on the calibration's data; linearised {} to {} mm",
                m("/x_stop_interval/linearised_m/0", i.linearised_m[0]),
                m("/x_stop_interval/linearised_m/1", i.linearised_m[1]),
            ),
            None => "linearised".to_string(),
        },
        num("/x_stop_interval/sigma_m", i.sigma_m, 1e3, 2),
        num("/x_stop_interval/t", i.t, 1.0, 3),
        i.keys
            .iter()
            .map(|k| format!("<code>{}</code>", esc(k)))
            .collect::<Vec<_>>()
            .join(", "),
        fmt(Some(d.tolerance_m), 1e3, 1),
        d.p_within_tolerance
            .map_or("&#8212;".into(), |p| num("/p_within_tolerance", p, 1.0, 3)),
    );
    if let Some(c) = d.confidence {
        let _ = write!(o, " (the design was required to keep {c})");
    }
    o.push('.');
    let mc = i.monte_carlo.as_ref();
    if let (Some(mc), Some(ends)) = (mc, mc.and_then(|m| m.interval_m)) {
        let verdict = if i.linearisation_poor {
            "<b class=\"bad\">the linearisation is poor</b>"
        } else {
            "it agrees"
        };
        let _ = write!(
            o,
            " Monte Carlo check ({} draws of the keys, each judged as the design is): {} to {} mm, \
             probability {}: {verdict}.",
            mc.samples,
            m("/x_stop_interval/monte_carlo/interval_m/0", ends[0]),
            m("/x_stop_interval/monte_carlo/interval_m/1", ends[1]),
            d.p_within_tolerance_monte_carlo
                .map_or("&#8212;".into(), |p| num(
                    "/p_within_tolerance_monte_carlo",
                    p,
                    1.0,
                    3
                )),
        );
    }
    o.push_str("</p>\n");
    if !i.notes.is_empty() {
        o.push_str("<ul id=\"robustness-calibration-notes\">");
        for n in &i.notes {
            let _ = write!(o, "<li>{}</li>", esc(n));
        }
        o.push_str("</ul>\n");
    }
}

pub(super) fn robustness_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let r = &s.extras.robustness;
    let x0 = r.x_stop_nominal_m.unwrap_or(f64::NAN);
    let delta = |p: &Perturbed| p.x_stop_m.map(|x| (x - x0) * 1e3);
    let bars: Vec<Bar> = r
        .factors
        .iter()
        .map(|f| Bar {
            label: f.label.clone(),
            low: delta(&f.low),
            high: delta(&f.high),
        })
        .collect();
    let intervals = interval_bars(&s.design, x0);
    let svg = plots::tornado(&bars, &intervals, r.tolerance_m * 1e3)?;
    o.push_str("<section id=\"robustness\">\n<h2>6. Robustness</h2>\n");
    let cyc = r.judged_by == Judge::Cycle;
    let _ = writeln!(
        o,
        "<p>x_stop with the chosen settings when the plant differs from the config, one factor at \
         a time (the others at the config's values, payload {} kg), {}. The green band is the \
         design tolerance (&#177;{} mm); the purple rows, for a calibrated config, are \
         x_stop's 95 % interval from the calibration.</p>\n<figure class=\"single\">{svg}</figure>",
        fmt(Some(s.extras.traces.mass_kg), 1.0, 2),
        if cyc {
            "each perturbed plant judged as the design is: by its own periodic steady cycle \
             (warm-started from the design's steady state; the fixed point does not depend on \
             the start), so x_stop is that cycle's, with the precharge that cycle makes"
        } else {
            "each judged by one stroke from the configured state (--stroke-only)"
        },
        fmt(Some(r.tolerance_m), 1e3, 1),
    );
    calibration_paragraph(o, s);
    robustness_warnings(o, s);
    let _ = writeln!(
        o,
        "<table>\n<tr><th>factor</th><th>change</th><th>outcome</th><th class=\"r\">x_stop [m]</th>\
         <th class=\"r\">&#916; [mm]</th><th class=\"r\">stroke time [s]</th>\
         <th class=\"r\">peak decel. [m/s&#178;]</th><th>holds</th>{}</tr>",
        if cyc {
            "<th class=\"r\">steady p_A* [kPa]</th><th class=\"r\">cycle time [s]</th>\
             <th class=\"r\">air per cycle [NL]</th>"
        } else {
            ""
        }
    );
    let rho = s.extras.air.anr_density_kg_m3;
    for f in &r.factors {
        for (lbl, p) in [(&f.low_label, &f.low), (&f.high_label, &f.high)] {
            let holds = match p.holds {
                Some(true) => "yes",
                Some(false) => "no",
                None => "&#8212;",
            };
            let no_return = p.cycle_outcome == Some(CycleOutcome::NoReturn);
            let row = if p.beyond_tolerance || no_return {
                " class=\"beyond\""
            } else {
                ""
            };
            let extra = if cyc {
                format!(
                    "<td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td>",
                    fmt(p.steady_precharge_pa, 1e-3, 1),
                    fmt(p.cycle_time_s, 1.0, 3),
                    fmt(p.air_per_cycle_kg.map(|kg| normal_litres(kg, rho)), 1.0, 3),
                )
            } else {
                String::new()
            };
            let outcome = if no_return {
                "stopped, no return"
            } else {
                outcome_text(p.outcome)
            };
            let _ = writeln!(
                o,
                "<tr{row}><td>{}</td><td>{}</td><td>{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td>{holds}</td>{extra}</tr>",
                esc(&f.label),
                esc(lbl),
                outcome,
                fmt(p.x_stop_m, 1.0, 4),
                fmt(delta(p), 1.0, 1),
                fmt(p.t_stop_s, 1.0, 3),
                fmt(p.peak_deceleration_m_s2, 1.0, 2),
            );
        }
    }
    o.push_str("</table>\n");
    if !r.payload.is_empty() {
        o.push_str("<h3>Over the payload range</h3>\n<table>\n<tr><th class=\"r\">payload [kg]</th><th class=\"r\">x_stop [m]</th></tr>\n");
        for (i, p) in r.payload.iter().enumerate() {
            let _ = writeln!(
                o,
                "<tr><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
                num(&format!("/payloads_kg/{i}"), p.mass_kg, 1.0, 2),
                num(&format!("/x_stop_m/{i}"), p.x_stop_m, 1.0, 4)
            );
        }
        o.push_str("</table>\n");
    }
    o.push_str("</section>\n");
    Ok(())
}

/// The warning box: each perturbation that carries x_stop out of the tolerance band.
fn robustness_warnings(o: &mut String, s: &SignOff) {
    let r = &s.extras.robustness;
    if r.warnings.is_empty() {
        let _ = writeln!(
            o,
            "<p id=\"robustness-verdict\" class=\"ok\">Every perturbation keeps x_stop within the \
             tolerance of &#177;{} mm.</p>",
            fmt(Some(r.tolerance_m), 1e3, 1)
        );
        return;
    }
    let ends = r.factors.iter().flat_map(|f| [&f.low, &f.high]);
    let beyond = ends.clone().filter(|p| p.beyond_tolerance).count();
    let no_return = ends
        .filter(|p| p.cycle_outcome == Some(CycleOutcome::NoReturn))
        .count();
    let returns = if no_return > 0 {
        format!(", and {no_return} leave a return that does not get home")
    } else {
        String::new()
    };
    let _ = writeln!(
        o,
        "<div id=\"robustness-warning\" class=\"warn\"><b class=\"bad\">Warning: {beyond} of the \
         perturbations below move x_stop beyond the tolerance of &#177;{} mm{returns}</b> (rows \
         marked in the table): the design depends on these values more than the tolerance \
         allows, so check them on the machine (or calibrate them) before signing off.<ul>",
        fmt(Some(r.tolerance_m), 1e3, 1)
    );
    for w in &r.warnings {
        let _ = writeln!(o, "<li>{}</li>", esc(w));
    }
    o.push_str("</ul></div>\n");
}
