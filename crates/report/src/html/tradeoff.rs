//! Section 5, the trade-off between air and stroke time.

use std::fmt::Write as _;

use super::common::{fmt, normal_litres, per, steady_of};
use crate::plots::{self, Tradeoff};
use crate::signoff::{judged_air, ReportError, SignOff};

pub(super) fn tradeoff_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let p = &s.extras.pareto;
    let d = &s.design;
    let rho = s.extras.air.anr_density_kg_m3;
    // The map's stroke times are single strokes from the configured precharge (MapStudy):
    // under the cycle they are not the steady cycle's, so its points are not drawn here.
    let map_comparable = steady_of(d).is_none();
    let cloud: Vec<(f64, f64)> = s
        .extras
        .map
        .points
        .iter()
        .flatten()
        .filter(|_| map_comparable)
        .filter(|m| m.solved_other_limits_met && m.solved_air_kg.is_finite())
        .filter_map(|m| {
            m.solved_stroke_time_s
                .map(|t| (t, normal_litres(m.solved_air_kg, rho)))
        })
        .collect();
    let mut achieved: Vec<(f64, f64)> = p
        .points
        .iter()
        .filter_map(|q| Some((q.stroke_time_s?, q.free_air_nl?)))
        .collect();
    achieved.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    // The front as a staircase: the least air of any design found at least as fast, the
    // re-optimised ones and (for one payload, where a map point's limits are the design's)
    // the map's.
    let mut all: Vec<(f64, f64)> = achieved.clone();
    if d.payloads_kg.len() == 1 {
        all.extend(cloud.iter().copied());
    }
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for &(t, a) in &all {
        match front.last().copied() {
            None => front.push((t, a)),
            Some((_, best)) if a < best => {
                front.push((t, best));
                front.push((t, a));
            }
            Some(_) => {}
        }
    }
    if let (Some(&(_, a)), Some(&(t_end, _))) = (front.last(), all.last()) {
        front.push((t_end, a));
    }
    let chosen_t = d
        .limits
        .iter()
        .find(|l| l.name == "stroke_time")
        .map(|l| l.value)
        .or(d.simulate.t_stop_s)
        .unwrap_or(f64::NAN);
    let (_, chosen_nl, _) = judged_air(d);
    let y_desc = format!("air per {} [NL]", per(d));
    let svg = plots::tradeoff(&Tradeoff {
        y_desc: &y_desc,
        cloud: &cloud,
        front: &front,
        points: &achieved,
        chosen: (chosen_t, chosen_nl),
        limit: s.extras.limits_configured.stroke_time_s,
    })?;
    o.push_str("<section id=\"tradeoff\">\n<h2>5. The trade-off: air against stroke time</h2>\n");
    let _ = writeln!(
        o,
        "<figure class=\"single\">{svg}<figcaption>The blue staircase is the least air per {} found for each stroke time. \
         Blue dots: the optimisation re-run with design.limits.stroke_time set to each limit in \
         the table (in parallel; every other limit and bound as configured, each design judged \
         {}). {} The red dot is the chosen design.</figcaption></figure>",
        per(d),
        if steady_of(d).is_some() {
            "by its steady cycle, the stroke time that of the cycle's forward stroke"
        } else {
            "by one stroke"
        },
        if map_comparable {
            "Grey dots: the design map's points with x_SP solved for the target that meet the \
             other limits (for a single payload they count towards the staircase too: the \
             optimiser can miss a small feasible region that the map's grid hits)."
        } else {
            "The design map's points are not drawn: its stroke times are single strokes from \
             the configured precharge, not the steady cycle's."
        }
    );
    pareto_table(o, s);
    let tol_nl = normal_litres(d.air_tolerance_kg, rho);
    if let Some(&(t_fast, a_fast)) = achieved.first() {
        let a_min = achieved.iter().map(|q| q.1).fold(f64::INFINITY, f64::min);
        let t_min_air = achieved
            .iter()
            .find(|q| q.1 <= a_min + tol_nl)
            .map_or(t_fast, |q| q.0);
        let _ = writeln!(
            o,
            "<p class=\"note\">The fastest design found stops in {t_fast:.4} s on {a_fast:.4} NL; \
             no faster one within the bounds stops at the target within the other limits. The \
             least air, {a_min:.4} NL, is reached from {t_min_air:.4} s on.</p>"
        );
    }
    faster_alternative(o, s, chosen_t, chosen_nl);
    o.push_str("</section>\n");
    Ok(())
}

/// The trade-off's points as a table: each stroke-time limit and the design it gives.
fn pareto_table(o: &mut String, s: &SignOff) {
    let p = &s.extras.pareto;
    let d = &s.design;
    let cyc = steady_of(d).is_some();
    let _ = writeln!(
        o,
        "<table>\n<tr><th class=\"r\">stroke-time limit [s]</th><th class=\"r\">stroke time [s]</th>{}\
         <th class=\"r\">air per {} [NL]</th><th class=\"r\">savings [%]</th><th class=\"r\">{}</th>\
         <th class=\"r\">V_A [cm&#179;]</th><th class=\"r\">x_SP [m]</th><th></th></tr>",
        if cyc {
            "<th class=\"r\">cycle time [s]</th>"
        } else {
            ""
        },
        per(d),
        if cyc {
            "steady p_A* [kPa]"
        } else {
            "p_PB [kPa]"
        }
    );
    let cols = if cyc { 8 } else { 7 };
    // By stroke-time limit, the unlimited design last.
    let mut rows: Vec<&crate::signoff::ParetoPoint> = p.points.iter().collect();
    rows.sort_by(|a, b| {
        let key = |q: &crate::signoff::ParetoPoint| q.stroke_time_limit_s.unwrap_or(f64::INFINITY);
        key(a).total_cmp(&key(b))
    });
    for q in rows {
        let limit = match q.stroke_time_limit_s {
            Some(l) => fmt(Some(l), 1.0, 4),
            None => "none".to_string(),
        };
        let which = if q.error.is_none()
            && q.precharge_pa == Some(d.settings.precharge_pa)
            && q.volume_m3 == Some(d.settings.volume_m3)
            && q.switch_at_m == Some(d.settings.switch_at_m)
        {
            "chosen design"
        } else if q.stroke_time_limit_s.is_none() {
            "without a stroke-time limit"
        } else {
            ""
        };
        if q.error.is_some() {
            let _ = writeln!(
                o,
                "<tr><td class=\"r\">{limit}</td><td colspan=\"{cols}\">no design stops at the target this fast within the other limits</td></tr>"
            );
            continue;
        }
        let _ = writeln!(
            o,
            "<tr><td class=\"r\">{limit}</td><td class=\"r\">{}</td>{}<td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td>{which}</td></tr>",
            fmt(q.stroke_time_s, 1.0, 4),
            if cyc {
                format!("<td class=\"r\">{}</td>", fmt(q.cycle_time_s, 1.0, 4))
            } else {
                String::new()
            },
            fmt(q.free_air_nl, 1.0, 4),
            fmt(q.savings, 100.0, 1),
            fmt(
                if cyc {
                    q.steady_precharge_pa
                } else {
                    q.precharge_pa
                },
                1e-3,
                1
            ),
            fmt(q.volume_m3, 1e6, 1),
            fmt(q.switch_at_m, 1.0, 4),
        );
    }
    o.push_str("</table>\n");
}

/// A design as cheap as the chosen one (within the optimiser's air tolerance) but faster.
fn faster_alternative(o: &mut String, s: &SignOff, chosen_t: f64, chosen_nl: f64) {
    let p = &s.extras.pareto;
    let d = &s.design;
    let rho = s.extras.air.anr_density_kg_m3;
    let cyc = steady_of(d).is_some();
    let tol_nl = normal_litres(d.air_tolerance_kg, rho);
    // An equally cheap design (within the optimiser's air tolerance) that is faster: the
    // optimiser minimises air only and is indifferent between them.
    let faster = p
        .points
        .iter()
        .filter(|q| q.error.is_none())
        .filter(|q| q.free_air_nl.is_some_and(|a| a <= chosen_nl + tol_nl))
        .filter(|q| q.stroke_time_s.is_some_and(|t| t < chosen_t - 1e-3))
        .min_by(|a, b| {
            a.stroke_time_s
                .unwrap_or(f64::NAN)
                .total_cmp(&b.stroke_time_s.unwrap_or(f64::NAN))
        });
    if let Some(q) = faster {
        let _ = writeln!(
            o,
            "<p class=\"warn\" id=\"faster-alternative\">A design with the same air (within the \
             optimiser's tolerance of {tol_nl:.4} NL) stops {} s sooner: {} = {} kPa, V_A = {} \
             cm&#179;, x_SP = {} m, stroke time {} s. The optimiser minimises air only, so it does \
             not prefer it; tighten design.limits.stroke_time to {} s to get it.</p>",
            fmt(q.stroke_time_s.map(|t| chosen_t - t), 1.0, 4),
            if cyc { "steady p_A*" } else { "p_PB" },
            fmt(
                if cyc {
                    q.steady_precharge_pa
                } else {
                    q.precharge_pa
                },
                1e-3,
                1
            ),
            fmt(q.volume_m3, 1e6, 1),
            fmt(q.switch_at_m, 1.0, 4),
            fmt(q.stroke_time_s, 1.0, 4),
            fmt(q.stroke_time_limit_s, 1.0, 4),
        );
    }
}
