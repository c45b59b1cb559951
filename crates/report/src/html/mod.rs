//! The sign-off report as one self-contained HTML page: inline CSS, inline SVG, no scripts and
//! nothing fetched; it prints to A4 (`@page`, `@media print`).
//!
//! Every number taken from the design result (or the report's extra data) is written as
//! `<span class="num" data-key="/json/pointer" data-si="SI value" data-scale="k">shown</span>`:
//! `data-key` is its JSON pointer in `report.json` (whose top level is `recovol optimize
//! --json`), `data-si` the exact value and the shown text is `data-si * data-scale`, rounded.
//! A reader (or a test) can check each printed number against the optimiser's output.
//!
//! `mod.rs` assembles the page (header, sections in order, sign-off, footer) and holds the CSS;
//! each section is its own module; `common` holds the number and text formatting they share.

mod air;
mod common;
mod design;
mod interval;
mod map;
mod provenance;
mod robustness;
mod summary;
mod traces;
mod tradeoff;

pub use common::{esc, num, num_sci, steady_of};

use air::air_section;
use design::design_section;
use map::map_section;
use provenance::provenance_section;
use robustness::robustness_section;
use summary::summary;
use traces::traces_section;
use tradeoff::tradeoff_section;

use std::fmt::Write as _;

use crate::signoff::{ReportError, SignOff};
use common::tr;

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
