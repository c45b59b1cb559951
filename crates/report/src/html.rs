//! The sign-off report as one self-contained HTML page: inline CSS, inline SVG, no scripts and
//! nothing fetched; it prints to A4 (`@page`, `@media print`).
//!
//! Every number taken from the design result (or the report's extra data) is written as
//! `<span class="num" data-key="/json/pointer" data-si="SI value" data-scale="k">shown</span>`:
//! `data-key` is its JSON pointer in `report.json` (whose top level is `recovol optimize
//! --json`), `data-si` the exact value and the shown text is `data-si * data-scale`, rounded.
//! A reader (or a test) can check each printed number against the optimiser's output.

use std::fmt::Write as _;

use recovol_inverse::design::{DesignResult, StopCoordinates};
use recovol_inverse::judge::{Judge, SteadyCycle};
use recovol_model::config::key_dim;
use recovol_model::cycle::{CycleOutcome, Leg, SwitchReason};
use recovol_model::units::{self, Dim};
use recovol_model::Outcome;

use crate::plots::{
    self, AirGroup, Band, Bar, Cell, Curve, Event, HeatMap, Level, Panel, Tradeoff,
};
use crate::signoff::{judged_air, Perturbed, ReportError, SignOff};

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
fn per(d: &DesignResult) -> &'static str {
    if steady_of(d).is_some() {
        "cycle"
    } else {
        "stroke"
    }
}

/// A configured limit's row in the design result (its index in `/limits`).
fn limit_index(d: &DesignResult, name: &str) -> Option<usize> {
    d.limits.iter().position(|l| l.name == name)
}

/// "against the limit L (margin M %)" for the limit `name`, or that none is configured.
fn against_limit(d: &DesignResult, name: &str, scale: f64, dec: usize, unit: &str) -> String {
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

fn switch_reason(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Position => "the table reached x_R",
        SwitchReason::Stick => "the table stuck on the recovered air before x_R",
        SwitchReason::NoBreakaway => {
            "no breakaway: the air of E and A cannot start the return against friction, so A is \
             isolated at the stop and the whole return runs on the supply"
        }
    }
}

fn switch_reason_short(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Position => "at x_R",
        SwitchReason::Stick => "stuck",
        SwitchReason::NoBreakaway => "no breakaway",
    }
}

fn cycle_outcome_text(o: CycleOutcome) -> &'static str {
    match o {
        CycleOutcome::Stopped => "a whole cycle: stopped forward, returned home, dwelt there",
        CycleOutcome::EndOfStroke => "end of stroke (the forward stroke did not stop)",
        CycleOutcome::NoMotion => "no motion",
        CycleOutcome::NoReturn => "no return (the table does not get home)",
    }
}

/// An untagged number for derived values (perturbations, sweeps) that live in the extra data
/// only through their own pointers.
fn fmt(value: Option<f64>, scale: f64, dec: usize) -> String {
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
fn readable(key: &str, v: f64) -> String {
    let text = units::readable(v, key_dim(key).unwrap_or(Dim::Dimensionless));
    text.replace("m3", "m³").replace("m2", "m²")
}

const CSS: &str = r#"
@page { size: A4; margin: 13mm 12mm 14mm 12mm; }
* { box-sizing: border-box; }
html { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
body { font-family: "DejaVu Sans", Verdana, Arial, Helvetica, sans-serif; font-size: 14px;
  line-height: 1.4; color: #1d1d1d; max-width: 1180px; margin: 0 auto; padding: 18px 22px; }
svg text { font-family: "DejaVu Sans", Verdana, Arial, Helvetica, sans-serif; }
h1 { font-size: 24px; margin: 0 0 4px 0; }
h1 small { display: block; font-size: 15px; font-weight: normal; color: #555; }
h2 { font-size: 19px; margin: 26px 0 8px 0; padding-bottom: 3px; border-bottom: 2px solid #1f4eb4; }
h3 { font-size: 15px; margin: 16px 0 6px 0; }
p { margin: 6px 0; }
table { border-collapse: collapse; margin: 6px 0 10px 0; }
th, td { border: 1px solid #c9c9c9; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #eef2fa; font-weight: bold; }
td.r, th.r { text-align: right; }
.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
.kv th { width: 30%; }
.wide { width: 100%; }
code, .mono { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 12.5px; }
.break { word-break: break-all; }
.nowrap { white-space: nowrap; }
.legend { font-size: 13px; margin: 2px 0 4px 0; }
.legend span.sw { display: inline-block; width: 26px; height: 0; border-top: 3px solid; vertical-align: middle; margin: 0 5px 0 14px; }
.legend span.sw.dashed { border-top-style: dashed; border-top-width: 2px; }
.legend span.sw.thin { border-top-width: 1px; }
.legend span.box { display: inline-block; width: 20px; height: 12px; vertical-align: middle; margin: 0 5px 0 14px; border: 1px solid #bbb; }
.legend span.bar { display: inline-block; width: 14px; height: 14px; vertical-align: middle; margin: 0 5px 0 14px; }
.legend span.dot { display: inline-block; width: 10px; height: 10px; border-radius: 5px; background: #c01c28; vertical-align: middle; margin: 0 5px 0 14px; }
.summary { background: #f4f7fd; border: 1px solid #c7d3ee; padding: 8px 12px; margin: 10px 0; }
.warn { background: #fff4e0; border: 1px solid #e0b060; padding: 6px 10px; margin: 8px 0; }
.warn ul { margin: 4px 0 0 0; padding-left: 20px; }
tr.beyond td { background: #fde2e2; }
.ok { color: #176b2c; font-weight: bold; }
.bad { color: #a4161a; font-weight: bold; }
.figs { display: grid; grid-template-columns: repeat(2, minmax(0, 1fr)); gap: 10px 14px; }
figure { margin: 6px 0; }
figure svg { display: block; width: 100%; height: auto; }
figure.single svg { max-width: 780px; }
.figs.one { grid-template-columns: minmax(0, 1fr); gap: 4px; }
.judged { font-size: 15px; }
figcaption { font-size: 12.5px; color: #444; margin-top: 4px; }
.note { font-size: 12.5px; color: #444; }
.tag { display: inline-block; padding: 0 5px; border-radius: 3px; font-size: 12px; }
.tag-paper { background: #dbeafe; } .tag-estimate { background: #fde7c8; }
.tag-calibrated { background: #d3f2d9; } .tag-override { background: #f3d9f3; }
.tag-unmarked { background: #eee; }
.sign { display: grid; grid-template-columns: repeat(3, 1fr); gap: 18px; margin-top: 10px; }
.sign div { border-top: 1px solid #333; padding-top: 4px; height: 64px; font-size: 12.5px; }
footer { margin-top: 24px; font-size: 12px; color: #666; border-top: 1px solid #ccc; padding-top: 6px; }
@media print {
  body { max-width: none; padding: 0; font-size: 11px; }
  h2, h3 { break-after: avoid; page-break-after: avoid; }
  figure, .figs, .keep, .summary, .sign, .warn, tr { break-inside: avoid; page-break-inside: avoid; }
  .figs.one { break-inside: auto; page-break-inside: auto; }
  code, .mono { font-size: 10px; }
  figcaption, .note { font-size: 10px; }
}
"#;

fn tr(out: &mut String, head: &str, cells: &[String]) {
    let _ = write!(out, "<tr><th>{head}</th>");
    for c in cells {
        let _ = write!(out, "<td>{c}</td>");
    }
    out.push_str("</tr>\n");
}

fn outcome_text(o: Option<Outcome>) -> &'static str {
    match o {
        Some(Outcome::Stopped) => "stopped",
        Some(Outcome::EndOfStroke) => "end of stroke",
        Some(Outcome::NoMotion) => "no motion",
        None => "failed",
    }
}

/// The whole page.
pub fn render(s: &SignOff) -> Result<String, ReportError> {
    let d = &s.design;
    let x = &s.extras;
    let h = &x.header;
    let g = &x.geometry;
    let mut o = String::with_capacity(200_000);
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <meta name=\"generator\" content=\"recovol {}\">\n\
         <title>Sign-off report: {}</title>\n<style>{CSS}</style>\n</head>\n<body>\n",
        esc(&h.recovol_version),
        esc(&h.machine)
    );

    // ---- header -------------------------------------------------------------------------
    let _ = write!(
        o,
        "<header id=\"header\">\n<h1>Back-pressure braking with energy recovery: sign-off report\
         <small>{}</small></h1>\n<table class=\"kv wide\">\n",
        esc(&h.machine)
    );
    tr(&mut o, "Machine", &[esc(&h.machine)]);
    tr(
        &mut o,
        "Config file",
        &[format!(
            "<code class=\"break\">{}</code>",
            esc(&h.config_path)
        )],
    );
    tr(
        &mut o,
        "Config SHA-256",
        &[format!(
            "<code id=\"sha256\" class=\"break\">{}</code>",
            esc(&h.config_sha256)
        )],
    );
    tr(&mut o, "recovol version", &[esc(&h.recovol_version)]);
    tr(
        &mut o,
        "Date (UTC)",
        &[format!("<span id=\"date\">{}</span>", esc(&h.date_utc))],
    );
    tr(
        &mut o,
        "Command line",
        &[format!(
            "<code id=\"command\" class=\"break\">{}</code>",
            esc(&h.command_line)
        )],
    );
    if !h.overrides.is_empty() {
        tr(
            &mut o,
            "Overrides (--set)",
            &[h.overrides
                .iter()
                .map(|s| format!("<code>{}</code>", esc(s)))
                .collect::<Vec<_>>()
                .join(", ")],
        );
    }
    o.push_str("</table>\n");
    summary(&mut o, s);
    o.push_str("</header>\n");

    design_section(&mut o, s);
    air_section(&mut o, s)?;
    traces_section(&mut o, s)?;
    map_section(&mut o, s)?;
    tradeoff_section(&mut o, s)?;
    robustness_section(&mut o, s)?;
    provenance_section(&mut o, s);

    // ---- signature ----------------------------------------------------------------------
    o.push_str(
        "<section id=\"signoff\">\n<h2>Sign-off</h2>\n<p class=\"note\">The design above was \
         computed by the command in the header from the config whose SHA-256 is given there; \
         re-running it reproduces every number.</p>\n<div class=\"sign\"><div>Prepared by \
         (name, date)</div><div>Reviewed by (name, date)</div><div>Approved by (name, date, \
         signature)</div></div>\n</section>\n",
    );
    let t = &x.timing;
    let _ = write!(
        o,
        "<footer>recovol {} &#183; {} simulations in the optimisation ({} s) &#183; report \
         computed in {:.2} s (optimisation {:.2} s, traces {:.2} s, map {:.2} s, trade-off \
         {:.2} s, robustness {:.2} s, provenance {:.2} s) &#183; cylinder bore {} mm, rod {} \
         mm, stroke {} mm</footer>\n</body>\n</html>\n",
        esc(&h.recovol_version),
        num("/simulations", d.simulations as f64, 1.0, 0),
        num("/wall_time_s", d.wall_time_s, 1.0, 2),
        t.total_s,
        t.optimize_s,
        t.traces_s,
        t.map_s,
        t.pareto_s,
        t.robustness_s,
        t.provenance_s,
        num("/report/geometry/bore_m", g.bore_m, 1e3, 1),
        num("/report/geometry/rod_m", g.rod_m, 1e3, 1),
        num("/report/geometry/stroke_m", g.stroke_m, 1e3, 1),
    );
    Ok(o)
}

fn payload_text(s: &SignOff) -> String {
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

fn summary(o: &mut String, s: &SignOff) {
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
        Some(c) => {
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
                    s.extras.air.cycle.as_ref().map_or(f64::NAN, |c| c.parts[0].design_nl),
                    1.0,
                    3
                ),
                num(
                    "/report/air/cycle/parts/1/design_nl",
                    s.extras.air.cycle.as_ref().map_or(f64::NAN, |c| c.parts[1].design_nl),
                    1.0,
                    3
                ),
                num(
                    "/report/air/cycle/parts/2/design_nl",
                    s.extras.air.cycle.as_ref().map_or(f64::NAN, |c| c.parts[2].design_nl),
                    1.0,
                    3
                ),
                num("/steady/savings", r.savings.unwrap_or(f64::NAN), 100.0, 1),
                num("/steady/cycle_time_s", r.cycle_time_s.unwrap_or(f64::NAN), 1.0, 3),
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

fn design_section(o: &mut String, s: &SignOff) {
    let d = &s.design;
    let st = &d.settings;
    let g = &s.extras.geometry;
    let sim = &d.simulate;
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
                    fmt(Some(kg / rho * 1e3), 1.0, 4),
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

/// The steady cycle at the nominal payload: how it was found and its events against the
/// cycle's limits.
fn steady_table(o: &mut String, s: &SignOff, c: &SteadyCycle) {
    let d = &s.design;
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
    o.push_str("</table>\n");
}

fn air_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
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

fn traces_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let t = &s.extras.traces;
    let d = &s.design;
    let des = &t.design;
    let base = &t.baseline;
    let cycle = t.judged_by == Judge::Cycle && !t.legs.is_empty();
    let t_end = des
        .iter()
        .chain(base.iter())
        .map(|p| p.t_s)
        .chain(t.cycle_time_s)
        .fold(0.0, f64::max);
    let t_max = t_end * if cycle { 1.02 } else { 1.03 };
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
    let bands: Vec<Band> = t
        .legs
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
        .collect();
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
        for b in &bands {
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
    Ok(())
}

fn map_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let m = &s.extras.map;
    let d = &s.design;
    let xs: Vec<f64> = m.precharge_pa.iter().map(|p| p / 1e3).collect();
    let ys: Vec<f64> = m.volume_m3.iter().map(|v| v * 1e6).collect();
    let stop_cells: Vec<Vec<Cell>> = m
        .points
        .iter()
        .map(|row| {
            row.iter()
                .map(|p| match p.x_stop_m {
                    Some(x) => Cell::Value(x),
                    None => Cell::Missing,
                })
                .collect()
        })
        .collect();
    let rho = s.extras.air.anr_density_kg_m3;
    let air_cells: Vec<Vec<Cell>> = m
        .points
        .iter()
        .map(|row| {
            row.iter()
                .map(|p| {
                    let nl = p.solved_air_kg / rho * 1e3;
                    match (p.solved_switch_at_m, p.solved_feasible) {
                        (Some(_), true) if nl.is_finite() => Cell::Value(nl),
                        (Some(_), false) if nl.is_finite() => Cell::Infeasible(nl),
                        _ => Cell::Missing,
                    }
                })
                .collect()
        })
        .collect();
    let opt = (
        d.settings.precharge_pa / 1e3,
        d.settings.volume_m3 * 1e6,
        "optimum".to_string(),
    );
    let levels = [
        Level {
            value: d.target_x_m,
            label: format!("x_stop = target {:.3} m", d.target_x_m),
            dashed: false,
        },
        Level {
            value: d.target_x_m - d.tolerance_m,
            label: format!("target ± {:.1} mm", d.tolerance_m * 1e3),
            dashed: true,
        },
        Level {
            value: d.target_x_m + d.tolerance_m,
            label: String::new(),
            dashed: true,
        },
    ];
    let stop_map = plots::heat_map(&HeatMap {
        title: &format!("x_stop at x_SP = {:.4} m", m.switch_at_m),
        x_desc: "precharge p_PB abs. [kPa]",
        y_desc: "additional volume V_A [cm³]",
        bar_desc: "x_stop [m]",
        xs: &xs,
        ys: &ys,
        cells: &stop_cells,
        levels: &levels,
        marks: std::slice::from_ref(&opt),
        include: &[],
        missing_label: "no stop before the stroke end",
        infeasible_label: "",
    })?;
    let (_, judged_nl, _) = judged_air(d);
    let air_desc = format!("air per {} [NL]", per(d));
    let air_map = plots::heat_map(&HeatMap {
        title: "Air with x_SP solved for the target",
        x_desc: "precharge p_PB abs. [kPa]",
        y_desc: "additional volume V_A [cm³]",
        bar_desc: &air_desc,
        xs: &xs,
        ys: &ys,
        cells: &air_cells,
        levels: &[],
        marks: std::slice::from_ref(&opt),
        include: &[judged_nl],
        missing_label: "target out of reach",
        infeasible_label: "breaks a limit",
    })?;
    let n = m.precharge_pa.len() * m.volume_m3.len();
    let feasible = m
        .points
        .iter()
        .flatten()
        .filter(|p| p.solved_feasible)
        .count();
    let reach = m
        .points
        .iter()
        .flatten()
        .filter(|p| p.solved_switch_at_m.is_some())
        .count();
    o.push_str("<section id=\"map\">\n<h2>4. Design map</h2>\n");
    let _ = writeln!(
        o,
        "<div class=\"figs\">\n<figure>{stop_map}<figcaption>Left: x_stop with the switching point \
         fixed at the chosen x_SP, one stroke per grid point{}. The black line is x_stop = target, \
         the dashed lines the tolerance; grey: the table does not stop before the stroke end. \
         The optimum lies on the target line.</figcaption></figure>\n<figure>{air_map}<figcaption>Right: \
         the air per {} when x_SP is solved at each point so that the table stops at the \
         target, as the optimiser does ({}).{} Washed-out cells break a limit; grey: no x_SP within the \
         bounds reaches the target. An optimum at a bound of x_SP (section 1, binding) lies on the \
         edge of the grey region.</figcaption></figure>\n</div>",
        if steady_of(d).is_some() {
            " from the configured state (not the steady cycle)"
        } else {
            ""
        },
        per(d),
        if steady_of(d).is_some() {
            "each point judged by its steady cycle"
        } else {
            "each point judged by one stroke"
        },
        if m.solved_per_precharge {
            ""
        } else {
            " The cycle makes the precharge (\"recovered\"): p_PB only starts the first \
             cycle, so each V_A's steady cycle holds for every p_PB (computed once per V_A)."
        }
    );
    let _ = writeln!(
        o,
        "<p class=\"note\">{} x {} grid over the design box ({n} points, computed in parallel) at \
         payload {} kg: {reach} points reach the target, {feasible} of them meet every limit.</p>\n</section>",
        m.precharge_pa.len(),
        m.volume_m3.len(),
        fmt(Some(m.mass_kg), 1.0, 2)
    );
    Ok(())
}

fn tradeoff_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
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
                .map(|t| (t, m.solved_air_kg / rho * 1e3))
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
    let tol_nl = d.air_tolerance_kg / rho * 1e3;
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
    o.push_str("</section>\n");
    Ok(())
}

/// x_stop's 95 % intervals at the nominal payload as error bars at the stop of the
/// displacement panel: the linearised one, and the Monte Carlo check's when the two disagree.
fn interval_bands(d: &DesignResult, t_stop: Option<f64>) -> Vec<plots::YBand> {
    let (Some(i), Some(t)) = (&d.x_stop_interval, t_stop) else {
        return Vec::new();
    };
    let pct = 100.0 * i.level;
    let mut out = vec![plots::YBand {
        t,
        lo: i.interval_m[0],
        hi: i.interval_m[1],
        label: format!(
            "{pct:.0} % interval of x_stop (calibration, {}): {:.3} to {:.3} m",
            method_words(i),
            i.interval_m[0],
            i.interval_m[1]
        ),
        color: plots::INTERVAL,
    }];
    if let (true, Some(mc)) = (
        i.linearisation_poor,
        i.monte_carlo.as_ref().and_then(|m| m.interval_m),
    ) {
        out.push(plots::YBand {
            t,
            lo: mc[0],
            hi: mc[1],
            label: format!(
                "{pct:.0} %, Monte Carlo (the linearisation is poor): {:.3} to {:.3} m",
                mc[0], mc[1]
            ),
            color: plots::INTERVAL_MC,
        });
    }
    out
}

/// How x_stop's reported interval was computed, in words.
fn method_words(i: &recovol_inverse::uncertainty::interval::StopInterval) -> &'static str {
    match i.profile {
        Some(_) => "profile likelihood",
        None => "linearised",
    }
}

/// The tornado's rows for x_stop's intervals about `x0`, mm.
fn interval_bars(d: &DesignResult, x0: f64) -> Vec<plots::IntervalBar> {
    let Some(i) = &d.x_stop_interval else {
        return Vec::new();
    };
    let mm = |x: f64| (x - x0) * 1e3;
    let mut out = vec![plots::IntervalBar {
        label: format!(
            "calibration, {:.0} % ({})",
            100.0 * i.level,
            method_words(i)
        ),
        lo: mm(i.interval_m[0]),
        hi: mm(i.interval_m[1]),
        color: plots::INTERVAL,
    }];
    if i.profile.is_some() {
        out.push(plots::IntervalBar {
            label: format!("calibration, {:.0} % (linearised)", 100.0 * i.level),
            lo: mm(i.linearised_m[0]),
            hi: mm(i.linearised_m[1]),
            color: plots::INTERVAL,
        });
    }
    if let Some(mc) = i.monte_carlo.as_ref().and_then(|m| m.interval_m) {
        out.push(plots::IntervalBar {
            label: format!("calibration, {:.0} % (Monte Carlo)", 100.0 * i.level),
            lo: mm(mc[0]),
            hi: mm(mc[1]),
            color: plots::INTERVAL_MC,
        });
    }
    out
}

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

fn robustness_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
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
                    fmt(p.air_per_cycle_kg.map(|kg| kg / rho * 1e3), 1.0, 3),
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

fn provenance_section(o: &mut String, s: &SignOff) {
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
