//! Section 3, traces: the design's cycle (or stroke) and the plain cylinder's stroke.

use std::fmt::Write as _;

use recovol_inverse::judge::Judge;
use recovol_model::cycle::Leg;

use super::common::{esc, fmt, num, outcome_text, steady_of, switch_reason_short};
use super::interval::interval_bands;
use crate::plots::{self, Band, Curve, Event, Panel};
use crate::signoff::{ReportError, SignOff, Traces};

fn leg_name(l: Leg) -> (&'static str, plots::RGBColor) {
    match l {
        Leg::Drive => ("drive", plots::LEG_DRIVE),
        Leg::Brake => ("brake", plots::LEG_BRAKE),
        Leg::DwellStop => ("dwell at the stop", plots::LEG_DWELL),
        Leg::RecoveredReturn => ("R1: recovered air", plots::LEG_RECOVERED),
        Leg::SuppliedReturn => ("R2: supplied return", plots::LEG_SUPPLIED),
        Leg::DwellHome => ("dwell at home", plots::LEG_DWELL),
    }
}

fn css_rgba(c: plots::RGBColor, alpha: f64) -> String {
    format!("rgba({},{},{},{alpha})", c.0, c.1, c.2)
}

pub(super) fn traces_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let t = &s.extras.traces;
    let d = &s.design;
    let des = &t.design;
    let base = &t.baseline;
    let cycle = t.judged_by == Judge::Cycle && !t.legs.is_empty();
    let t_end = trace_end(t);
    let t_max = t_end * if cycle { 1.02 } else { 1.03 };
    let events = trace_events(s);
    let bands = leg_bands(s);
    let pts = |v: &[recovol_model::Sample], f: &dyn Fn(&recovol_model::Sample) -> f64| {
        v.iter().map(|p| (p.t_s, f(p))).collect::<Vec<_>>()
    };
    let curve = |label: &str, points, color, dashed: bool| Curve {
        label: label.to_string(),
        points,
        color,
        dashed,
        width: if dashed { 2 } else { 3 },
    };
    let base_label = if cycle {
        "plain cylinder, forward stroke only (no recovery)"
    } else {
        "plain cylinder (no recovery)"
    };
    let size = if cycle { (1100, 330) } else { (560, 340) };
    let target_label = format!("target x_stop = {:.3} m", d.target_x_m);
    let intervals = interval_bands(d, t.t_stop_s);
    let panel = |title: &str, y_desc: &str, curves: &[Curve], hline: Option<(f64, &str)>| {
        plots::trace_panel(&Panel {
            title,
            y_desc,
            curves,
            events: &events,
            bands: &bands,
            hline,
            // x_stop's intervals on the displacement panel (the one with the target).
            ybands: if hline.is_some() { &intervals } else { &[] },
            t_max,
            size,
        })
    };
    let x_panel = panel(
        "a) Displacement",
        "x [m]",
        &[
            curve("design", pts(des, &|p| p.x_m), plots::DESIGN, false),
            curve(base_label, pts(base, &|p| p.x_m), plots::BASELINE, true),
        ],
        Some((d.target_x_m, &target_label)),
    )?;
    let v_panel = panel(
        "b) Velocity",
        "v [m/s]",
        &[
            curve("design", pts(des, &|p| p.v_m_s), plots::DESIGN, false),
            curve(base_label, pts(base, &|p| p.v_m_s), plots::BASELINE, true),
        ],
        None,
    )?;
    let w_panel = panel(
        "c) Working cavity W",
        "p_W abs. [kPa]",
        &[
            curve(
                "design p_W",
                pts(des, &|p| p.p_w_pa / 1e3),
                plots::DESIGN,
                false,
            ),
            curve(
                "plain cylinder p_W",
                pts(base, &|p| p.p_w_pa / 1e3),
                plots::BASELINE,
                true,
            ),
        ],
        None,
    )?;
    let e_panel = panel(
        "d) Exhaust cavity E and volume A",
        "p abs. [kPa]",
        &[
            // p_A under p_E and wider: once connected the two run together, both visible.
            Curve {
                width: 6,
                ..curve(
                    "design p_A",
                    pts(des, &|p| p.p_a_pa / 1e3),
                    plots::ACCUM,
                    false,
                )
            },
            curve(
                "design p_E",
                pts(des, &|p| p.p_e_pa / 1e3),
                plots::DESIGN,
                false,
            ),
            curve(
                "plain cylinder p_E",
                pts(base, &|p| p.p_e_pa / 1e3),
                plots::BASELINE,
                true,
            ),
        ],
        None,
    )?;
    trace_figures(
        o,
        s,
        &bands,
        base_label,
        [&x_panel, &v_panel, &w_panel, &e_panel],
    );
    trace_notes(o, s);
    Ok(())
}

/// The last time of the traces (the design's, the plain cylinder's, the cycle's), s.
fn trace_end(t: &Traces) -> f64 {
    t.design
        .iter()
        .chain(t.baseline.iter())
        .map(|p| p.t_s)
        .chain(t.cycle_time_s)
        .fold(0.0, f64::max)
}

/// The panels' events: the switch and the stop, under the cycle the return switch and home.
fn trace_events(s: &SignOff) -> Vec<Event> {
    let t = &s.extras.traces;
    let d = &s.design;
    let mut events = Vec::new();
    if let Some(ts) = t.t_switch_s {
        events.push(Event {
            t: ts,
            label: format!("switch x_SP = {:.3} m", t.x_switch_m),
        });
    }
    if let (Some(ts), Some(xs)) = (t.t_stop_s, t.x_stop_m) {
        events.push(Event {
            t: ts,
            label: format!("stop x = {xs:.3} m"),
        });
    }
    if let Some(rs) = &t.return_switch {
        events.push(Event {
            t: rs.t_s,
            label: format!(
                "return switch x = {:.3} m ({})",
                rs.x_m,
                switch_reason_short(rs.reason)
            ),
        });
    }
    if let Some(th) = t.home_time_s {
        let v = steady_of(d).and_then(|c| c.result.return_impact_velocity_m_s);
        events.push(Event {
            t: th,
            label: match v {
                Some(v) => format!("home, impact {v:.2} m/s"),
                None => "home".to_string(),
            },
        });
    }
    events
}

/// The legs of the cycle as the panels' shaded spans.
fn leg_bands(s: &SignOff) -> Vec<Band> {
    let t = &s.extras.traces;
    t.legs
        .iter()
        .map(|l| {
            let (label, color) = leg_name(l.leg);
            Band {
                t0: l.t_start_s,
                t1: l.t_end_s,
                label: label.to_string(),
                color,
            }
        })
        .collect()
}

/// The four panels with their legend (under the cycle, the legs' colours too).
fn trace_figures(o: &mut String, s: &SignOff, bands: &[Band], base_label: &str, panels: [&str; 4]) {
    let t = &s.extras.traces;
    let cycle = t.judged_by == Judge::Cycle && !t.legs.is_empty();
    let [x_panel, v_panel, w_panel, e_panel] = panels;
    let legend_curves = format!(
        "<span class=\"sw\" style=\"border-color:#1f4eb4\"></span>design (p_W in c, p_E in d)\
         <span class=\"sw\" style=\"border-color:#2a9d3c\"></span>design p_A (d)\
         <span class=\"sw dashed\" style=\"border-color:#808080\"></span>{base_label}\
         <span class=\"sw thin\" style=\"border-color:#000\"></span>target x_stop (a)\
         <span class=\"dot\"></span>{}",
        if cycle {
            "switch, stop, return switch, home"
        } else {
            "switch and stop"
        }
    );
    if cycle {
        o.push_str(
            "<section id=\"traces\">\n<h2>3. The steady cycle (the paper's Figure 2, over the \
             whole cycle)</h2>\n",
        );
        let mut legs = String::new();
        let mut seen = Vec::new();
        for b in bands {
            if seen.contains(&b.label) {
                continue;
            }
            seen.push(b.label.clone());
            let _ = write!(
                legs,
                "<span class=\"box\" style=\"background:{}\"></span>{}",
                css_rgba(b.color, plots::BAND_ALPHA * 2.0),
                esc(&b.label)
            );
        }
        let _ = writeln!(
            o,
            "<div class=\"keep\"><p class=\"legend\">{legend_curves}</p>\n<p class=\"legend\" \
             id=\"legs\">legs of the cycle:{legs}</p></div>\n<div class=\"figs one\">\n\
             <figure>{x_panel}</figure>\n<figure>{v_panel}</figure>\n<figure>{w_panel}</figure>\n\
             <figure>{e_panel}</figure>\n</div>"
        );
    } else {
        o.push_str(
            "<section id=\"traces\">\n<h2>3. The stroke (as the paper's Figure 2; \
             --stroke-only: one stroke, not the cycle)</h2>\n",
        );
        let _ = writeln!(
            o,
            "<div class=\"keep\"><p class=\"legend\">{legend_curves}</p>\n\
             <div class=\"figs\">\n<figure>{x_panel}</figure>\n<figure>{v_panel}</figure>\n\
             <figure>{w_panel}</figure>\n<figure>{e_panel}</figure>\n</div></div>"
        );
    }
}

/// The note under the panels: what they show and the plain cylinder's stroke beside it.
fn trace_notes(o: &mut String, s: &SignOff) {
    let t = &s.extras.traces;
    let cycle = t.judged_by == Judge::Cycle && !t.legs.is_empty();
    let baseline_text = match (t.baseline_t_at_x_stop_s, t.baseline_v_at_x_stop_m_s) {
        (Some(tb), Some(vb)) => format!(
            "The dashed grey curves are the same cylinder without recovery (the switch moved beyond \
             the stroke end: supply open, exhaust venting throughout{}), drawn up to x_stop, which it \
             reaches at t = {} s still moving at {} m/s: a conventional actuator needs an end stop \
             or shock absorber there, and its working cavity then fills to the supply pressure. \
             By then it has drawn {} NL; the air baseline of section 2 is that cavity filled to \
             p_M{}.",
            if cycle {
                ", from the configured state with E vented"
            } else {
                ""
            },
            num("/report/traces/baseline_t_at_x_stop_s", tb, 1.0, 3),
            num("/report/traces/baseline_v_at_x_stop_m_s", vb, 1.0, 2),
            fmt(
                t.baseline_air_at_x_stop_kg
                    .map(|kg| kg / s.extras.air.anr_density_kg_m3 * 1e3),
                1.0,
                3
            ),
            if cycle {
                " (and, for the conventional cycle, E filled to p_M on the way back); recovol \
                 has no trajectory of a conventional return, so only the forward stroke is drawn"
            } else {
                ""
            },
        ),
        _ => format!(
            "The dashed grey curves are the same cylinder without recovery; it does not reach \
             x_stop (outcome: {}).",
            outcome_text(Some(t.baseline_outcome))
        ),
    };
    let fine = format!(
        "The curves are integrated at rtol {:.0e} (the design's numbers at the config's \
         tolerance; the plotted stop lies {} mm from the design's).",
        t.trace_rtol,
        fmt(
            t.x_stop_fine_m.zip(t.x_stop_m).map(|(a, b)| (a - b).abs()),
            1e3,
            4
        )
    );
    if cycle {
        let _ = writeln!(
            o,
            "<p class=\"note\">The design's steady cycle at payload {} kg (solid), from the \
             opening of S &#8594; W at t = 0 to the end of the dwell at home: the valves switch \
             at x_SP (supply and exhaust closed, V_A connected to the exhaust cavity), the table \
             brakes on its own air and stops; the main valve reverses (W vented, E and A push \
             the table back: R1) until the return switch closes line 3, A keeping the next \
             cycle's precharge, and the supply drives the rest of the way home (R2); the table \
             then waits at home with E at the supply pressure. The shaded spans are the legs; a \
             leg of zero length (no dwell at the stop, an R1 that cannot break away) has no span. \
             Pressures are absolute. {baseline_text} {fine}</p>\n</section>",
            fmt(Some(t.mass_kg), 1.0, 2)
        );
    } else {
        let _ = writeln!(
            o,
            "<p class=\"note\">The design at payload {} kg (solid): the valves switch at x_SP \
             (supply and exhaust closed, V_A connected to the exhaust cavity), the table brakes \
             on its own air and stops. Pressures are absolute. {baseline_text}</p>\n</section>",
            fmt(Some(t.mass_kg), 1.0, 2)
        );
    }
}
