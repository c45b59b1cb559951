//! The header's summary: the design at a glance.

use std::fmt::Write as _;

use recovol_inverse::design::StopCoordinates;
use recovol_inverse::judge::SteadyCycle;

use super::common::{esc, num, num_sci, payload_text, steady_of};
use crate::signoff::SignOff;

pub(super) fn summary(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let st = &d.settings;
    let stop = match &d.x_stop_m {
        StopCoordinates::One(xs) => format!("stops at x = {} m", num("/x_stop_m", *xs, 1.0, 4)),
        StopCoordinates::Each(xs) => {
            let (lo, hi) = xs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            format!("stops between x = {lo:.4} m and {hi:.4} m over the payload range")
        }
    };
    let target = format!(
        "target {} m &#177; {} mm, payload {}",
        num("/target_x_m", d.target_x_m, 1.0, 4),
        num("/tolerance_m", d.tolerance_m, 1e3, 1),
        payload_text(s)
    );
    o.push_str("<div class=\"summary\" id=\"summary\">\n");
    match steady_of(d) {
        Some(c) => cycle_headline(o, s, c, &stop, &target),
        None => {
            let _ = writeln!(
                o,
                "<p id=\"judged-by\" data-judge=\"stroke\" class=\"judged\"><b>Judged by one stroke \
                 (--stroke-only): the paper's single-stroke view, not the machine's cycle.</b> The \
                 design is one forward stroke from the configured state (A at p_PB, as the paper's \
                 Table 2 runs were); the return, the periodic steady cycle and its air are not \
                 evaluated, and a \"recovered\" precharge is taken as given though the machine's own \
                 cycle may not make it. Without --stroke-only the report judges the design by its \
                 steady cycle.</p>"
            );
            let _ = writeln!(
                o,
                "<p><b>Design.</b> Precharge p_PB = {} kPa (absolute), additional volume V_A = {} \
                 cm&#179;, switch at x_SP = {} m: the table {stop}; {target}. Air per stroke {} \
                 NL, {} % less than the throttled baseline.</p>",
                num("/settings/precharge_pa", st.precharge_pa, 1e-3, 1),
                num("/settings/volume_m3", st.volume_m3, 1e6, 2),
                num("/settings/switch_at_m", st.switch_at_m, 1.0, 4),
                num("/free_air_nl", d.free_air_nl, 1.0, 3),
                num("/savings", d.savings, 100.0, 1),
            );
        }
    }
    summary_notes(o, s);
}

/// The summary under the cycle: the steady cycle's air, savings and stop.
fn cycle_headline(o: &mut String, s: &SignOff, c: &SteadyCycle, stop: &str, target: &str) {
    let d = &s.design;
    let st = &d.settings;
    let r = &c.result;
    let a = &r.air;
    let recovered = s.extras.geometry.precharge_source == "recovered";
    let precharge = if recovered {
        format!(
            "The cycle makes its own precharge: A holds p_A* = {} kPa (absolute) at the \
             start of each forward stroke; the configured {} kPa only starts the first cycle",
            num(
                "/settings/steady_precharge_pa",
                st.steady_precharge_pa.unwrap_or(f64::NAN),
                1e-3,
                1
            ),
            num("/settings/precharge_pa", st.precharge_pa, 1e-3, 1),
        )
    } else {
        format!(
            "Precharge p_PB = {} kPa (absolute), topped up from the supply by the \
             regulator before each stroke",
            num("/settings/precharge_pa", st.precharge_pa, 1e-3, 1),
        )
    };
    let xr = match st.return_switch_at_m {
        Some(x) => format!(
            ", return switch x_R = {} m",
            num("/settings/return_switch_at_m", x, 1.0, 4)
        ),
        None => String::new(),
    };
    let _ = writeln!(
        o,
        "<p id=\"judged-by\" data-judge=\"cycle\" class=\"judged\"><b>Judged by the periodic \
         steady cycle</b>: forward stroke, dwell at the stop, return on the recovered air, \
         return switch, supplied return, dwell at home, repeated until the cycle returns to \
         its own start (docs/model.md, \"The cycle\").</p>\n<p><b>Design.</b> Additional \
         volume V_A = {} cm&#179;, switch at x_SP = {} m{xr}: the table {stop}; {target}. \
         {precharge} (steady state after {} cycles, residual {}). Air per cycle {} NL \
         (forward supply {}, return supply {}, top-up {} NL), {} % less than the \
         conventional cycle; cycle time {} s, return impact velocity {} m/s.</p>",
        num("/settings/volume_m3", st.volume_m3, 1e6, 2),
        num("/settings/switch_at_m", st.switch_at_m, 1.0, 4),
        num("/steady/cycles", c.cycles as f64, 1.0, 0),
        num_sci("/steady/residual", c.residual.unwrap_or(f64::NAN), 1),
        num("/steady/air/free_air_nl", a.free_air_nl, 1.0, 3),
        num(
            "/report/air/cycle/parts/0/design_nl",
            s.extras
                .air
                .cycle
                .as_ref()
                .map_or(f64::NAN, |c| c.parts[0].design_nl),
            1.0,
            3
        ),
        num(
            "/report/air/cycle/parts/1/design_nl",
            s.extras
                .air
                .cycle
                .as_ref()
                .map_or(f64::NAN, |c| c.parts[1].design_nl),
            1.0,
            3
        ),
        num(
            "/report/air/cycle/parts/2/design_nl",
            s.extras
                .air
                .cycle
                .as_ref()
                .map_or(f64::NAN, |c| c.parts[2].design_nl),
            1.0,
            3
        ),
        num("/steady/savings", r.savings.unwrap_or(f64::NAN), 100.0, 1),
        num(
            "/steady/cycle_time_s",
            r.cycle_time_s.unwrap_or(f64::NAN),
            1.0,
            3
        ),
        num(
            "/steady/return_impact_velocity_m_s",
            r.return_impact_velocity_m_s.unwrap_or(f64::NAN),
            1.0,
            2
        ),
    );
    let _ = writeln!(
        o,
        "<p class=\"note\" id=\"single-stroke-view\">The paper's single-stroke view of \
         the same design (its forward stroke against a throttled cylinder filling W to \
         the supply pressure, the return left out): {} NL per stroke, {} % less than the \
         throttled stroke. It is not what the machine saves: the return's air counts too \
         (section 2).</p>",
        num("/free_air_nl", d.free_air_nl, 1.0, 3),
        num("/savings", d.savings, 100.0, 1),
    );
}

/// The summary's end and its warnings: out of tolerance, traces that differ from the result, a
/// configured precharge the cycle does not keep.
fn summary_notes(o: &mut String, s: &SignOff) {
    let d = &s.design;
    o.push_str("</div>\n");
    if !d.within_tolerance {
        o.push_str(
            "<div class=\"warn\"><b>Not within tolerance:</b> no design holds x_stop within the \
             tolerance over the whole payload range; these settings have the smallest spread.</div>\n",
        );
    }
    if !s.extras.traces.design_matches_result {
        o.push_str(
            "<div class=\"warn\">The design re-simulated for the plots differs from the \
             optimiser's result: the plots may not match the numbers.</div>\n",
        );
    }
    if let Some(f) = &s.extras.traces.from_configured {
        let off = f.state_difference.is_none_or(|x| x.is_nan() || x >= 1e-6);
        if off {
            let _ = writeln!(
                o,
                "<div class=\"warn\" id=\"fixed-point-warning\">The steady state searched for \
                 from the configured first state {}: the fixed point the optimiser reached may \
                 not be the machine's.</div>",
                match (&f.error, f.state_difference) {
                    (Some(e), _) => format!("failed ({})", esc(e)),
                    (None, Some(x)) => format!("differs from the design's by {x:.1e} (relative)"),
                    (None, None) => "did not complete a cycle".to_string(),
                }
            );
        }
    }
}
