//! Section 2, air: the design's air against its baseline, part by part, and priced.

use std::fmt::Write as _;

use recovol_inverse::judge::{Judge, SteadyCycle};

use super::common::{esc, fmt, num, per, steady_of};
use crate::plots::{self, AirGroup};
use crate::signoff::{ReportError, SignOff};

pub(super) fn air_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let d = &s.design;
    let a = &s.extras.air;
    let cycle = steady_of(d).zip(a.cycle.as_ref());
    let _ = writeln!(
        o,
        "<section id=\"air\">\n<h2>2. Air{}</h2>",
        if cycle.is_some() {
            " per cycle"
        } else {
            " per stroke (--stroke-only)"
        }
    );
    let _ = writeln!(
        o,
        "<p>Free air in normal litres (ISO 8778: 100 kPa, 293.15 K, &#961; = {} kg/m&#179;).</p>",
        num("/report/air/anr_density_kg_m3", a.anr_density_kg_m3, 1.0, 4)
    );
    if let Some((c, parts)) = cycle {
        cycle_air(o, c, parts)?;
        o.push_str(
            "<h3 id=\"single-stroke\">The paper's single-stroke view of the same design</h3>\n\
             <p class=\"note\">For comparison only: the steady cycle's forward stroke counted as \
             the paper counts a stroke, its supply (and precharge) air against a throttled \
             cylinder that fills W to the supply pressure over the same travel. It leaves out \
             the return (the design's return supply and the conventional cycle's return fill), \
             so its savings are not the machine's.</p>\n",
        );
    } else {
        o.push_str(
            "<p class=\"note\" id=\"stroke-only-air\">Judged by one stroke (--stroke-only): \
             the air of one forward stroke from the configured state, the paper's single-stroke \
             view; the return and the steady cycle are not counted.</p>\n",
        );
    }
    stroke_air(o, s);
    economics(o, s);
    o.push_str("</section>\n");
    Ok(())
}

/// The steady cycle's air part by part against the conventional cycle's: a table and the bars.
fn cycle_air(
    o: &mut String,
    c: &SteadyCycle,
    parts: &crate::signoff::CycleAirParts,
) -> Result<(), ReportError> {
    let r = &c.result;
    let _ = writeln!(
        o,
        "<p>The design is judged by its steady cycle, so its air is what the supply delivers in \
         one steady cycle: the forward supply (line 1, S &#8594; W, during the forward stroke), \
         the return supply (line 2, S &#8594; E, during the supplied return and the dwell at \
         home) and, with precharge_source = \"supply\", the regulator's top-up of A. The \
         conventional cycle is docs/model.md's over the same travel: a 5/2 valve without brake \
         fills W from p_B to p_M on the way out and E on the way back, m = (p_M V_W(x_stop) - \
         p_B V_W(0) + p_M V_E(0) - p_B V_E(x_stop)) / (R T_B).</p>"
    );
    o.push_str(
        "<table id=\"air-per-cycle\">\n<tr><th>per cycle</th><th class=\"r\">design [g]</th>\
         <th class=\"r\">design [NL]</th><th class=\"r\">conventional cycle [g]</th>\
         <th class=\"r\">conventional [NL]</th></tr>\n",
    );
    let design_key = [
        "forward_supply_kg",
        "return_supply_kg",
        "topup_kg",
        "total_kg",
    ];
    let what = [
        "forward supply (line 1, S &#8594; W)",
        "return supply (line 2, S &#8594; E)",
        "regulator top-up of A",
        "per cycle",
    ];
    for (i, p) in parts.parts.iter().enumerate() {
        let k = |f: &str| format!("/report/air/cycle/parts/{i}/{f}");
        let g = num(
            &format!("/steady/air/{}", design_key.get(i).copied().unwrap_or("")),
            p.design_kg,
            1e3,
            4,
        );
        let nl = if p.part == "total" {
            num("/steady/air/free_air_nl", r.air.free_air_nl, 1.0, 4)
        } else {
            num(&k("design_nl"), p.design_nl, 1.0, 4)
        };
        let (cg, cnl) = match (p.conventional_kg, p.conventional_nl) {
            (Some(kg), Some(n)) => (
                if p.part == "total" {
                    num("/steady/baseline_cycle_kg", kg, 1e3, 4)
                } else {
                    num(&k("conventional_kg"), kg, 1e3, 4)
                },
                num(&k("conventional_nl"), n, 1.0, 4),
            ),
            _ => ("none".to_string(), "none".to_string()),
        };
        let cell = if p.part == "total" { "th" } else { "td" };
        let _ = writeln!(
            o,
            "<tr><{cell}>{}</{cell}><td class=\"r\">{g}</td><td class=\"r\">{nl}</td><td class=\"r\">{cg}</td><td class=\"r\">{cnl}</td></tr>",
            what.get(i).copied().unwrap_or("")
        );
    }
    let _ = writeln!(
        o,
        "<tr><th>cycle savings</th><td class=\"r\" colspan=\"4\">{} %</td></tr>\n</table>",
        num("/steady/savings", r.savings.unwrap_or(f64::NAN), 100.0, 2)
    );
    let groups: Vec<AirGroup> = parts
        .parts
        .iter()
        .map(|p| AirGroup {
            label: p.label.clone(),
            design: p.design_nl,
            conventional: p.conventional_nl,
        })
        .collect();
    let bars = plots::air_bars("Air per cycle, part by part", "air per cycle [NL]", &groups)?;
    let _ = writeln!(
        o,
        "<figure id=\"air-bars\" class=\"single keep\"><p class=\"legend\"><span class=\"bar\" \
         style=\"background:#1f4eb4\"></span>design, steady cycle<span class=\"bar\" \
         style=\"background:#808080\"></span>conventional cycle (same travel)</p>{bars}\
         <figcaption>Each part of the air per cycle (NL, the bar's height and the number on \
         it): the design's steady cycle beside the conventional cycle's. The conventional cycle \
         has no additional volume, so no top-up. Cycle savings {} %.</figcaption></figure>",
        fmt(r.savings, 100.0, 1)
    );
    Ok(())
}

/// The stroke view: the design's stroke against the throttled stroke.
fn stroke_air(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let a = &s.extras.air;
    o.push_str(
        "<table id=\"air-per-stroke\">\n<tr><th>per stroke</th><th class=\"r\">[g]</th><th class=\"r\">[NL]</th></tr>\n",
    );
    let row = |o: &mut String, name: &str, kg_key: &str, kg: f64, nl_key: &str, nl: f64| {
        let _ = writeln!(
            o,
            "<tr><td>{name}</td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
            num(kg_key, kg, 1e3, 4),
            num(nl_key, nl, 1.0, 4)
        );
    };
    row(
        o,
        "supply air (line 1, start to stop)",
        "/supply_air_kg",
        d.supply_air_kg,
        "/report/air/supply_nl",
        a.supply_nl,
    );
    row(
        o,
        "precharge air",
        "/precharge_air_kg",
        d.precharge_air_kg,
        "/report/air/precharge_nl",
        a.precharge_nl,
    );
    let _ = writeln!(
        o,
        "<tr><th>drawn by the design's stroke</th><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
        fmt(Some(d.supply_air_kg + d.precharge_air_kg), 1e3, 4),
        num("/free_air_nl", d.free_air_nl, 1.0, 4)
    );
    row(
        o,
        "baseline (throttled cylinder, same travel)",
        "/baseline_air_kg",
        d.baseline_air_kg,
        "/report/air/baseline_nl",
        a.baseline_nl,
    );
    let _ = writeln!(
        o,
        "<tr><th>savings (single stroke)</th><td class=\"r\" colspan=\"2\">{} %</td></tr>\n</table>",
        num("/savings", d.savings, 100.0, 2)
    );
    let source = match (steady_of(d).is_some(), s.extras.geometry.precharge_source.as_str()) {
        (true, "recovered") => "The precharge is what the previous cycle's braking left in V_A (precharge_source = \"recovered\"): it costs no supply air.",
        (false, "recovered") => "The precharge is taken as left in V_A by a previous deceleration (precharge_source = \"recovered\"): it costs no supply air.",
        _ => "The precharge is filled from the supply before each stroke (precharge_source = \"supply\"): (p_PB - p_B) V_A / (R T_B) per stroke.",
    };
    let _ = writeln!(
        o,
        "<p class=\"note\">{source} The baseline is docs/model.md's: a conventional actuator moving the \
         same table the same travel fills its working cavity to the supply pressure, \
         m = (p_M V_W(x_stop) - p_B V_W(0)) / (R T_B). Savings = 1 - (supply + precharge) / baseline.</p>"
    );
}

/// The air priced per hour and per year.
fn economics(o: &mut String, s: &SignOff) {
    let a = &s.extras.air;
    let Some(e) = &a.economics else {
        let _ = writeln!(
            o,
            "<p class=\"warn\" id=\"no-economics\">The config has no <code>[economics]</code> table, so \
             only the per-{} figures are shown. Add one (cycles_per_hour, specific_energy in \
             kWh/Nm&#179;, energy_price per kWh, currency, hours_per_year) for the hourly and \
             yearly air, energy and cost.</p>",
            per(&s.design)
        );
        return;
    };
    let k = |f: &str| format!("/report/air/economics/{f}");
    let cur = esc(&e.currency);
    let cycle = e.basis == Judge::Cycle;
    let _ =
        writeln!(
        o,
        "<h3 id=\"economics\">Per hour and per year</h3>\n<p>At {} machine cycles per hour, {} \
         operating hours per year, a compressor specific energy of {} kWh/Nm&#179; and {} {cur} \
         per kWh (the config's <code>[economics]</code>){}.</p>",
        num(&k("cycles_per_hour"), e.cycles_per_hour, 1.0, 0),
        num(&k("hours_per_year"), e.hours_per_year, 1.0, 0),
        num(&k("specific_energy_kwh_nm3"), e.specific_energy_kwh_nm3, 1.0, 3),
        num(&k("energy_price_per_kwh"), e.energy_price_per_kwh, 1.0, 3),
        if cycle {
            ": the air per steady cycle against the conventional cycle's, and below it, for \
             comparison, the paper's single-stroke view"
        } else {
            ": one stroke per cycle (--stroke-only, the paper's single-stroke view)"
        }
    );
    let _ = writeln!(
        o,
        "<table id=\"economics-table\">\n<tr><th></th><th class=\"r\">per cycle [NL]</th><th class=\"r\">air [Nm&#179;/h]</th>\
         <th class=\"r\">air [Nm&#179;/year]</th><th class=\"r\">energy [kWh/year]</th>\
         <th class=\"r\">cost [{cur}/year]</th></tr>"
    );
    let block = |o: &mut String, prefix: &str, p: &crate::signoff::Priced, names: [&str; 3]| {
        for (name, which) in names.iter().zip(["design", "baseline", "saved"]) {
            let v = |q: &str| match (which, q) {
                ("design", "c1") => p.design_nl_per_cycle,
                ("baseline", "c1") => p.baseline_nl_per_cycle,
                ("design", "h") => p.design_nm3_per_hour,
                ("design", "y") => p.design_nm3_per_year,
                ("design", "k") => p.design_kwh_per_year,
                ("design", "c") => p.design_cost_per_year,
                ("baseline", "h") => p.baseline_nm3_per_hour,
                ("baseline", "y") => p.baseline_nm3_per_year,
                ("baseline", "k") => p.baseline_kwh_per_year,
                ("baseline", "c") => p.baseline_cost_per_year,
                (_, "h") => p.saved_nm3_per_hour,
                (_, "y") => p.saved_nm3_per_year,
                (_, "k") => p.saved_kwh_per_year,
                _ => p.saved_cost_per_year,
            };
            let cell = if which == "saved" { "th" } else { "td" };
            let kk = |f: &str| k(&format!("{prefix}{which}_{f}"));
            let per_cycle = if which == "saved" {
                fmt(
                    Some(p.baseline_nl_per_cycle - p.design_nl_per_cycle),
                    1.0,
                    3,
                )
            } else {
                num(&kk("nl_per_cycle"), v("c1"), 1.0, 3)
            };
            let _ = writeln!(
                o,
                "<tr><{cell}>{name}</{cell}><td class=\"r\">{per_cycle}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td><td class=\"r\">{}</td></tr>",
                num(&kk("nm3_per_hour"), v("h"), 1.0, 3),
                num(&kk("nm3_per_year"), v("y"), 1.0, 0),
                num(&kk("kwh_per_year"), v("k"), 1.0, 0),
                num(&kk("cost_per_year"), v("c"), 1.0, 0),
            );
        }
    };
    if cycle {
        block(
            o,
            "",
            &e.priced,
            [
                "design (steady cycle)",
                "conventional cycle",
                "saved per cycle",
            ],
        );
        if let Some(p) = &e.single_stroke {
            o.push_str(
                "<tr><td colspan=\"6\" class=\"note\">The paper's single-stroke view of the same \
                 design, one stroke per cycle (not the machine's figures: the return's air is \
                 left out):</td></tr>\n",
            );
            block(
                o,
                "single_stroke/",
                p,
                [
                    "design, forward stroke",
                    "throttled stroke",
                    "saved (single-stroke view)",
                ],
            );
        }
    } else {
        block(
            o,
            "",
            &e.priced,
            [
                "design (one stroke)",
                "baseline (throttled stroke)",
                "saved",
            ],
        );
    }
    o.push_str("</table>\n");
}
