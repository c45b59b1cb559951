//! Section 1, the design: its settings, its limits and (under the cycle) its steady cycle.

use std::fmt::Write as _;

use recovol_inverse::design::StopCoordinates;
use recovol_inverse::judge::SteadyCycle;
use recovol_model::Outcome;

use super::common::{
    against_limit, cycle_outcome_text, esc, fmt, normal_litres, num, num_sci, outcome_text,
    payload_text, per, steady_of, switch_reason, tr,
};
use crate::signoff::SignOff;

fn limit_cells(i: usize, l: &recovol_inverse::design::LimitReport) -> Vec<String> {
    let k = |f: &str| format!("/limits/{i}/{f}");
    let (scale, dec, unit) = match l.unit {
        "Pa" => (1e-3, 1, "kPa (abs.)"),
        "m/s2" => (1.0, 3, "m/s&#178;"),
        "s" => (1.0, 4, "s"),
        "m" => (1e3, 3, "mm"),
        "m/s" => (1.0, 3, "m/s"),
        _ => (1.0, 0, ""),
    };
    if l.name == "must_hold" {
        return vec![
            esc(&l.name),
            format!(
                "{} ({})",
                if l.value <= 1.0 { "holds" } else { "rebounds" },
                num(&k("value"), l.value, 1.0, 0)
            ),
            format!("must hold ({})", num(&k("limit"), l.limit, 1.0, 0)),
            format!("{} %", num(&k("margin"), l.margin, 100.0, 1)),
        ];
    }
    vec![
        esc(&l.name),
        format!("{} {unit}", num(&k("value"), l.value, scale, dec)),
        format!("{} {unit}", num(&k("limit"), l.limit, scale, dec)),
        format!("{} %", num(&k("margin"), l.margin, 100.0, 1)),
    ]
}

fn unit_view(unit: &str) -> (f64, usize, &'static str) {
    match unit {
        "Pa" => (1e-3, 2, "kPa"),
        "m3" => (1e6, 3, "cm&#179;"),
        "m" => (1e3, 2, "mm"),
        "m/s2" => (1.0, 3, "m/s&#178;"),
        "s" => (1.0, 4, "s"),
        _ => (1.0, 4, ""),
    }
}

pub(super) fn design_section(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let cycle = steady_of(d);
    o.push_str("<section id=\"design\">\n<h2>1. The design</h2>\n");
    let _ = writeln!(
        o,
        "<p class=\"note\">Judged by: <b>{}</b>.</p>",
        if cycle.is_some() {
            "the periodic steady cycle (air per cycle, the precharge the cycle makes)"
        } else {
            "one stroke from the configured state (--stroke-only, the paper's single-stroke view)"
        }
    );
    settings_rows(o, s);
    cycle_rows(o, s);

    stop_table(o, s);

    stroke_table(o, s);

    limits_table(o, s);
    binding_table(o, s);
    let _ = writeln!(
        o,
        "<p class=\"note\">The optimiser's stated tolerance on the air: {} g per {}; {} \
         {}.</p>\n</section>",
        num("/air_tolerance_kg", d.air_tolerance_kg, 1e3, 5),
        per(d),
        num("/simulations", d.simulations as f64, 1.0, 0),
        if cycle.is_some() {
            "evaluations (each a steady cycle)"
        } else {
            "simulations"
        }
    );
}

/// The settings table's first rows: the precharge, the volume and the switching point.
fn settings_rows(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let st = &d.settings;
    let g = &s.extras.geometry;
    let sim = &d.simulate;
    let cycle = steady_of(d);
    o.push_str("<table class=\"kv\">\n");
    match (cycle, g.precharge_source.as_str()) {
        (Some(_), "recovered") => tr(
            o,
            "Precharge",
            &[format!(
                "steady p_A* = {} kPa absolute ({} kPa gauge), made by the cycle (source: \
                 recovered): what the brake and the return switch leave in V_A; the configured \
                 p_PB = {} kPa only starts the first cycle",
                num(
                    "/settings/steady_precharge_pa",
                    st.steady_precharge_pa.unwrap_or(f64::NAN),
                    1e-3,
                    2
                ),
                fmt(
                    st.steady_precharge_pa.map(|p| p - g.ambient_pressure_pa),
                    1e-3,
                    2
                ),
                num("/settings/precharge_pa", st.precharge_pa, 1e-3, 2),
            )],
        ),
        (Some(_), _) => tr(
            o,
            "Precharge p_PB",
            &[format!(
                "{} kPa absolute ({} kPa gauge); source: {}, topped up by the regulator at the \
                 end of each dwell at home; steady p_A* before the top-up: see the steady cycle \
                 below",
                num("/settings/precharge_pa", st.precharge_pa, 1e-3, 2),
                fmt(Some(st.precharge_pa - g.ambient_pressure_pa), 1e-3, 2),
                esc(&g.precharge_source)
            )],
        ),
        (None, _) => tr(
            o,
            "Precharge p_PB",
            &[format!(
                "{} kPa absolute ({} kPa gauge); source: {}",
                num("/settings/precharge_pa", st.precharge_pa, 1e-3, 2),
                fmt(Some(st.precharge_pa - g.ambient_pressure_pa), 1e-3, 2),
                esc(&g.precharge_source)
            )],
        ),
    }
    tr(
        o,
        "Additional volume V_A",
        &[format!(
            "{} cm&#179;",
            num("/settings/volume_m3", st.volume_m3, 1e6, 2)
        )],
    );
    tr(
        o,
        "as the paper's hh = V_A / F_R",
        &[format!(
            "{} mm (F_R = {} cm&#178;, rod-side area)",
            num("/report/geometry/hh_m", g.hh_m, 1e3, 1),
            num(
                "/report/geometry/rod_side_area_m2",
                g.rod_side_area_m2,
                1e4,
                3
            )
        )],
    );
    tr(
        o,
        "Switching point x_SP",
        &[format!(
            "{} m (machine coordinates; switch at t = {} s)",
            num("/settings/switch_at_m", st.switch_at_m, 1.0, 4),
            num(
                "/simulate/t_switch_s",
                sim.t_switch_s.unwrap_or(f64::NAN),
                1.0,
                4
            )
        )],
    );
}

/// The settings table's last rows: the cycle's return switch and dwells, the payload and the design box.
fn cycle_rows(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let st = &d.settings;
    let g = &s.extras.geometry;
    let cycle = steady_of(d);
    if cycle.is_some() {
        let home = g.return_switch_at_m == g.coordinate_offset_m;
        let x_r = match st.return_switch_at_m {
            Some(x) => format!(
                "{} m (chosen by the optimiser)",
                num("/settings/return_switch_at_m", x, 1.0, 4)
            ),
            None => format!(
                "{} m ({})",
                num(
                    "/report/geometry/return_switch_at_m",
                    g.return_switch_at_m,
                    1.0,
                    4
                ),
                if home {
                    "home, the config's cycle.return_switch_at: the recovered air drives the \
                     return until home or until it stalls"
                } else {
                    "the config's cycle.return_switch_at"
                }
            ),
        };
        tr(o, "Return switch x_R", &[x_r]);
        tr(
            o,
            "Dwells",
            &[format!(
                "{} s at the stop, {} s at home (the config's [cycle])",
                num("/report/geometry/dwell_stop_s", g.dwell_stop_s, 1.0, 2),
                num("/report/geometry/dwell_home_s", g.dwell_home_s, 1.0, 2)
            )],
        );
    }
    tr(
        o,
        "Target x",
        &[format!(
            "{} m &#177; {} mm",
            num("/target_x_m", d.target_x_m, 1.0, 4),
            num("/tolerance_m", d.tolerance_m, 1e3, 1)
        )],
    );
    tr(o, "Payload", &[payload_text(s)]);
    tr(
        o,
        "Design box",
        &[format!(
            "p_PB {}..{} kPa, V_A {}..{} cm&#179;, x_SP {}..{} m",
            fmt(Some(g.precharge_bounds_pa[0]), 1e-3, 1),
            fmt(Some(g.precharge_bounds_pa[1]), 1e-3, 1),
            fmt(Some(g.volume_bounds_m3[0]), 1e6, 1),
            fmt(Some(g.volume_bounds_m3[1]), 1e6, 1),
            fmt(Some(g.switch_at_bounds_m[0]), 1.0, 4),
            fmt(Some(g.switch_at_bounds_m[1]), 1.0, 4)
        )],
    );
    o.push_str("</table>\n");
}

/// x_stop at each payload against the target.
fn stop_table(o: &mut String, s: &SignOff) {
    let d = &s.design;
    o.push_str("<h3>Stop coordinate at each payload</h3>\n<table>\n<tr><th>payload [kg]</th><th>x_stop [m]</th><th>x_stop - target [mm]</th></tr>\n");
    let xs: Vec<(String, f64)> = match &d.x_stop_m {
        StopCoordinates::One(x) => vec![("/x_stop_m".to_string(), *x)],
        StopCoordinates::Each(xs) => xs
            .iter()
            .enumerate()
            .map(|(i, x)| (format!("/x_stop_m/{i}"), *x))
            .collect(),
    };
    for (i, (key, xv)) in xs.iter().enumerate() {
        let m = d.payloads_kg.get(i).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            o,
            "<tr><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
            num(&format!("/payloads_kg/{i}"), m, 1.0, 2),
            num(key, *xv, 1.0, 6),
            fmt(Some(xv - d.target_x_m), 1e3, 3)
        );
    }
    o.push_str("</table>\n");
}

/// The stroke at the nominal payload (under the cycle, the steady cycle and its forward stroke).
fn stroke_table(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let sim = &d.simulate;
    let cycle = steady_of(d);
    if let Some(c) = cycle {
        steady_table(o, s, c);
        o.push_str(
            "<h3>The forward stroke of the steady cycle (nominal payload)</h3>\n<table class=\"kv\">\n",
        );
    } else {
        o.push_str("<h3>The stroke at the nominal payload</h3>\n<table class=\"kv\">\n");
    }
    let outcome = match sim.outcome {
        Outcome::Stopped => format!(
            "stopped; static friction {} the table there",
            match sim.holds {
                Some(true) => "holds",
                Some(false) => "does not hold (it rebounds)",
                None => "&#8212;",
            }
        ),
        other => outcome_text(Some(other)).to_string(),
    };
    tr(o, "Outcome", &[outcome]);
    tr(
        o,
        "Stroke time (start to stop)",
        &[format!(
            "{} s",
            num(
                "/simulate/t_stop_s",
                sim.t_stop_s.unwrap_or(f64::NAN),
                1.0,
                4
            )
        )],
    );
    tr(
        o,
        "Peak velocity",
        &[format!(
            "{} m/s",
            num("/simulate/v_max_m_s", sim.v_max_m_s, 1.0, 3)
        )],
    );
    tr(
        o,
        "Peak pressure, working cavity W",
        &[format!(
            "{} kPa (abs.)",
            num(
                "/simulate/peak_pressure_work_pa",
                sim.peak_pressure_work_pa,
                1e-3,
                1
            )
        )],
    );
    tr(
        o,
        "Peak pressure, exhaust E and volume A",
        &[format!(
            "{} kPa (abs.)",
            num(
                "/simulate/peak_pressure_exhaust_pa",
                sim.peak_pressure_exhaust_pa,
                1e-3,
                1
            )
        )],
    );
    tr(
        o,
        "Peak deceleration",
        &[format!(
            "{} m/s&#178; ({} g)",
            num(
                "/simulate/peak_deceleration_m_s2",
                sim.peak_deceleration_m_s2,
                1.0,
                3
            ),
            fmt(Some(sim.peak_deceleration_m_s2 / 9.80665), 1.0, 3)
        )],
    );
    o.push_str("</table>\n");
}

/// The limits, worst over the payloads, and their margins.
fn limits_table(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let cycle = steady_of(d);
    o.push_str("<h3>Limits (worst over the payloads) and their margins</h3>\n");
    if d.limits.is_empty() {
        o.push_str("<p>The config sets no limits in [design.limits].</p>\n");
    } else {
        o.push_str("<table>\n<tr><th>limit</th><th>value</th><th>limit</th><th>margin</th></tr>\n");
        for (i, l) in d.limits.iter().enumerate() {
            let mut c = limit_cells(i, l);
            // One stroke has no cycle: its limits are not evaluated (limit_values gives 0).
            let of_cycle = ["cycle_time", "return_impact_velocity"].contains(&l.name.as_str());
            if of_cycle && cycle.is_none() {
                c[1] = "not evaluated (--stroke-only: no cycle)".to_string();
                c[3] = "&#8212;".to_string();
            }
            let _ = writeln!(
                o,
                "<tr><td>{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
                c[0], c[1], c[2], c[3]
            );
        }
        o.push_str("</table>\n");
    }
}

/// The binding constraints and the air a relaxed one would save.
fn binding_table(o: &mut String, s: &SignOff) {
    let d = &s.design;
    o.push_str("<h3>Binding constraints</h3>\n");
    if d.binding.is_empty() {
        o.push_str("<p>None: no limit or bound is active at the answer.</p>\n");
    } else {
        let _ = writeln!(
            o,
            "<table>\n<tr><th>constraint</th><th>kind</th><th>value</th><th>relaxed by</th>\
             <th>air saved per {} [g]</th><th>[NL]</th></tr>",
            per(d)
        );
        let rho = s.extras.air.anr_density_kg_m3;
        for (i, b) in d.binding.iter().enumerate() {
            let (scale, dec, unit) = unit_view(b.unit);
            let k = |f: &str| format!("/binding/{i}/{f}");
            let (saved, saved_nl) = match b.marginal_saving_kg {
                Some(kg) => (
                    num(&k("marginal_saving_kg"), kg, 1e3, 4),
                    fmt(Some(normal_litres(kg, rho)), 1.0, 4),
                ),
                None => ("cannot be relaxed physically".to_string(), String::new()),
            };
            let _ = writeln!(
                o,
                "<tr><td>{}</td><td>{}</td><td class=\"r\">{} {unit}</td><td class=\"r\">{} {unit}</td><td class=\"r\">{saved}</td><td class=\"r\">{saved_nl}</td></tr>",
                esc(&b.name),
                esc(b.kind),
                num(&k("value"), b.value, scale, dec),
                num(&k("relaxed_by"), b.relaxed_by, scale, dec),
            );
        }
        o.push_str(
            "</table>\n<p class=\"note\">The saving is what a short re-optimisation with that \
                    limit or bound relaxed by the amount shown finds (0: nothing gained).</p>\n",
        );
    }
}

/// The steady cycle at the nominal payload: how it was found and its events against the
/// cycle's limits.
fn steady_table(o: &mut String, s: &SignOff, c: &SteadyCycle) {
    let r = &c.result;
    o.push_str("<h3 id=\"steady-cycle\">The steady cycle at the nominal payload</h3>\n<table class=\"kv\">\n");
    tr(o, "Outcome", &[esc(cycle_outcome_text(r.outcome))]);
    tr(
        o,
        "Steady state",
        &[format!(
            "reached after {} cycles (the optimiser's, from a neighbouring design's steady \
             state), residual {}: one more cycle changes no carried pressure or mass (W, E, A) \
             by more than that, relative (the criterion is 1e-8)",
            num("/steady/cycles", c.cycles as f64, 1.0, 0),
            num_sci("/steady/residual", c.residual.unwrap_or(f64::NAN), 2),
        )],
    );
    if let Some(f) = &s.extras.traces.from_configured {
        let k = |f: &str| format!("/report/traces/from_configured/{f}");
        let text = match &f.error {
            Some(e) => format!("<span class=\"bad\">failed: {}</span>", esc(e)),
            None => format!(
                "from the configured first state (W at p_B, E at p_E0, A at {} kPa), as \
                 <code>recovol cycle</code> starts: {} cycles, residual {}; the same fixed point: \
                 the largest relative difference of a carried value is {}, x_stop {} m",
                num(&k("first_precharge_pa"), f.first_precharge_pa, 1e-3, 1),
                num(
                    &k("cycles"),
                    f.cycles.map_or(f64::NAN, |n| n as f64),
                    1.0,
                    0
                ),
                num_sci(&k("residual"), f.residual.unwrap_or(f64::NAN), 2),
                match f.state_difference {
                    // The same iteration as the optimiser's (both from the configured state).
                    Some(0.0) =>
                        format!("{} (identical)", num(&k("state_difference"), 0.0, 1.0, 0)),
                    x => num_sci(&k("state_difference"), x.unwrap_or(f64::NAN), 1),
                },
                num(&k("x_stop_m"), f.x_stop_m.unwrap_or(f64::NAN), 1.0, 6),
            ),
        };
        tr(o, "Checked", &[text]);
    }
    tr(
        o,
        "Start of the forward stroke",
        &[format!(
            "A at {} kPa, {} K (the precharge); W at {} kPa, E at {} kPa (absolute)",
            num("/steady/precharge_pa", r.precharge_pa, 1e-3, 2),
            num(
                "/steady/precharge_temperature_k",
                r.precharge_temperature_k,
                1.0,
                1
            ),
            num("/steady/start/p_w_pa", c.start.p_w_pa, 1e-3, 1),
            num("/steady/start/p_e_pa", c.start.p_e_pa, 1e-3, 1),
        )],
    );
    tr(
        o,
        "Stop",
        &[format!(
            "x_stop = {} m at t = {} s",
            num("/steady/x_stop_m", r.x_stop_m.unwrap_or(f64::NAN), 1.0, 6),
            num("/steady/t_stop_s", r.t_stop_s.unwrap_or(f64::NAN), 1.0, 4),
        )],
    );
    steady_event_rows(o, s, c);
    o.push_str("</table>\n");
}

/// The steady cycle's return switch and its events against the cycle's limits.
fn steady_event_rows(o: &mut String, s: &SignOff, c: &SteadyCycle) {
    let d = &s.design;
    let r = &c.result;
    if let Some(rs) = &r.return_switch {
        tr(
            o,
            "Return switch",
            &[format!(
                "at t = {} s, x = {} m: {}",
                num("/steady/return_switch/t_s", rs.t_s, 1.0, 4),
                num("/steady/return_switch/x_m", rs.x_m, 1.0, 4),
                esc(switch_reason(rs.reason)),
            )],
        );
    }
    tr(
        o,
        "Home",
        &[format!(
            "at t = {} s; return impact velocity {} m/s, {}",
            num(
                "/steady/home_time_s",
                r.home_time_s.unwrap_or(f64::NAN),
                1.0,
                4
            ),
            num(
                "/steady/return_impact_velocity_m_s",
                r.return_impact_velocity_m_s.unwrap_or(f64::NAN),
                1.0,
                3
            ),
            against_limit(d, "return_impact_velocity", 1.0, 3, "m/s"),
        )],
    );
    tr(
        o,
        "Cycle time",
        &[format!(
            "{} s (home + the dwell at home), {}",
            num(
                "/steady/cycle_time_s",
                r.cycle_time_s.unwrap_or(f64::NAN),
                1.0,
                4
            ),
            against_limit(d, "cycle_time", 1.0, 4, "s"),
        )],
    );
    tr(
        o,
        "Peak pressure, E and A",
        &[format!(
            "{} kPa (abs.) over the forward stroke and the dwell at the stop",
            num(
                "/steady/peak_pressure_exhaust_pa",
                r.peak_pressure_exhaust_pa,
                1e-3,
                1
            ),
        )],
    );
    tr(
        o,
        "Air per cycle",
        &[format!(
            "{} g = {} NL, {} % less than the conventional cycle's {} g (section 2)",
            num("/steady/air/total_kg", r.air.total_kg, 1e3, 4),
            num("/steady/air/free_air_nl", r.air.free_air_nl, 1.0, 4),
            num("/steady/savings", r.savings.unwrap_or(f64::NAN), 100.0, 1),
            num(
                "/steady/baseline_cycle_kg",
                r.baseline_cycle_kg.unwrap_or(f64::NAN),
                1e3,
                4
            ),
        )],
    );
}
