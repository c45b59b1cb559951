//! The report's plots as SVG text (plotters' SVG backend).
//!
//! Text is laid out with the DejaVu Sans shipped in `assets/` (registered once with plotters'
//! `ab_glyph` font support, pure Rust: no fontconfig, no freetype). The SVG names the family
//! `sans-serif`; the report's CSS asks for DejaVu Sans first and falls back to the usual sans
//! faces, which are no wider, so labels measured here fit wherever the page is opened.
//!
//! Every axis carries its quantity and unit in brackets (`t [s]`, `p_W abs. [kPa]`).

use std::ops::Range;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

pub use plotters::style::RGBColor;

use crate::signoff::ReportError;

/// DejaVu Sans (Bitstream Vera licence: `assets/DejaVuSans-LICENSE`).
pub static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

const FAMILY: &str = "sans-serif";
const TICK: u32 = 15;
const DESC: u32 = 17;
const TITLE: u32 = 18;

fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if plotters::style::register_font(FAMILY, style, FONT).is_err() {
                // Only if the shipped file were damaged; text would then fail to draw and
                // the plot reports that error.
                tracing::error!("the shipped DejaVu Sans font could not be read");
            }
        }
    });
}

fn plot_err<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        what: what.to_string(),
        message: format!("{e:?}"),
    }
}

/// Render into an SVG string of `size` pixels with `draw`.
fn svg<F>(what: &str, size: (u32, u32), draw: F) -> Result<String, ReportError>
where
    F: FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), String>,
{
    register();
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err(what))?;
        draw(&root).map_err(|m| ReportError::Plot {
            what: what.to_string(),
            message: m,
        })?;
        root.present().map_err(plot_err(what))?;
    }
    Ok(buf)
}

fn e2s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// The report's colours.
pub const DESIGN: RGBColor = RGBColor(0x1f, 0x4e, 0xb4);
pub const ACCUM: RGBColor = RGBColor(0x2a, 0x9d, 0x3c);
pub const BASELINE: RGBColor = RGBColor(0x80, 0x80, 0x80);
pub const MARK: RGBColor = RGBColor(0xc0, 0x1c, 0x28);
pub const LOW: RGBColor = RGBColor(0x3a, 0x75, 0xc4);
pub const HIGH: RGBColor = RGBColor(0xe6, 0x7e, 0x22);

/// A curve on a trace panel.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    pub dashed: bool,
    /// Line width, px.
    pub width: u32,
}

/// A vertical event line (switch, stop, return switch, home) on a trace panel.
pub struct Event {
    pub t: f64,
    pub label: String,
}

/// A shaded span of time on a trace panel (a leg of the cycle), labelled inside the plot
/// area when it is wide enough for its label.
pub struct Band {
    pub t0: f64,
    pub t1: f64,
    pub label: String,
    pub color: RGBColor,
}

/// The cycle's leg colours (light tints, drawn at [`BAND_ALPHA`] under the curves).
pub const LEG_DRIVE: RGBColor = RGBColor(0x4c, 0x8b, 0xf5);
pub const LEG_BRAKE: RGBColor = RGBColor(0xf0, 0x8c, 0x28);
pub const LEG_DWELL: RGBColor = RGBColor(0x9a, 0x9a, 0x9a);
pub const LEG_RECOVERED: RGBColor = RGBColor(0x2a, 0x9d, 0x3c);
pub const LEG_SUPPLIED: RGBColor = RGBColor(0x8e, 0x44, 0xad);
/// Opacity of the leg bands.
pub const BAND_ALPHA: f64 = 0.13;

/// Decimals for tick labels over a span of `span` with about six ticks.
pub fn tick_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 1;
    }
    let step = span / 5.0;
    (-step.log10().floor()).clamp(0.0, 6.0) as usize
}

/// Nice bounds around `lo..hi` with a margin (a flat range widens).
fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 1e-12 * hi.abs().max(1.0) {
        let d = 0.05 * hi.abs().max(1e-3);
        return (lo - d, hi + d);
    }
    (lo - frac * span, hi + frac * span)
}

fn anchored(h: plotters::style::text_anchor::HPos) -> plotters::style::text_anchor::Pos {
    plotters::style::text_anchor::Pos::new(h, plotters::style::text_anchor::VPos::Center)
}

/// One Figure 2 style panel: quantities over time with the events marked and (for a cycle)
/// its legs shaded; `size` in pixels.
pub struct Panel<'a> {
    pub title: &'a str,
    pub y_desc: &'a str,
    pub curves: &'a [Curve],
    pub events: &'a [Event],
    pub bands: &'a [Band],
    pub hline: Option<(f64, &'a str)>,
    /// x_stop's intervals, drawn as error bars at the stop (clipped to the panel's range,
    /// which they do not set).
    pub ybands: &'a [YBand],
    pub t_max: f64,
    pub size: (u32, u32),
}

/// An interval of a [`Panel`]: an error bar `lo..hi` at time `t` (an arrow head where the
/// panel clips it), explained by its label in the panel's lower right.
pub struct YBand {
    pub t: f64,
    pub lo: f64,
    pub hi: f64,
    pub label: String,
    pub color: RGBColor,
}

/// The colours of x_stop's intervals: linearised, and the Monte Carlo check.
pub const INTERVAL: RGBColor = RGBColor(0x8e, 0x44, 0xad);
pub const INTERVAL_MC: RGBColor = RGBColor(0xd3, 0x5f, 0xb7);

/// Draw a [`Panel`].
pub fn trace_panel(p: &Panel) -> Result<String, ReportError> {
    let t_max = p.t_max;
    svg(p.title, p.size, |root| {
        let ys = p
            .curves
            .iter()
            .flat_map(|c| c.points.iter().map(|q| q.1))
            .chain(p.hline.map(|h| h.0));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        let (y0, y1) = padded(lo, hi, 0.08);
        // Head room for the event labels, one row each, and a row at the foot for the legs.
        let rows = p.events.len().max(2) as f64;
        let foot = if p.bands.is_empty() { 0.0 } else { 0.09 };
        let y0 = y0 - foot * (y1 - y0);
        // The head takes this fraction of the whole range.
        let head = 0.03 + 0.075 * rows;
        let y1 = y1 + head / (1.0 - head) * (y1 - y0);
        let (xd, yd) = (tick_decimals(t_max), tick_decimals(y1 - y0));
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
        let mut chart = ChartBuilder::on(root)
            .caption(p.title, (FAMILY, TITLE))
            .margin(8)
            .margin_right(18)
            .x_label_area_size(50)
            .y_label_area_size(78)
            .build_cartesian_2d(0.0..t_max, y0..y1)
            .map_err(e2s)?;
        // The legs first, under the grid and the curves.
        for b in p.bands.iter().filter(|b| b.t1 > b.t0) {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(b.t0, y0), (b.t1, y1)],
                    b.color.mix(BAND_ALPHA).filled(),
                )))
                .map_err(e2s)?;
        }
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(p.y_desc)
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .light_line_style(RGBColor(0xf1, 0xf1, 0xf1))
            .max_light_lines(1)
            .x_labels(if p.size.0 > 700 { 14 } else { 8 })
            .y_labels(6)
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .draw()
            .map_err(e2s)?;
        let (px, _) = chart.plotting_area().get_pixel_range();
        let small = (FAMILY, TICK - 2).into_font();
        // Leg names at the foot, centred in their band where they fit.
        for b in p.bands.iter().filter(|b| b.t1 > b.t0) {
            let (a, _) = chart.backend_coord(&(b.t0, y0));
            let (c, yb) = chart.backend_coord(&(b.t1, y0));
            let (w, _) = root
                .estimate_text_size(&b.label, &TextStyle::from(small.clone()))
                .map_err(e2s)?;
            if (c - a) as u32 > w + 6 {
                root.draw(&Text::new(
                    b.label.clone(),
                    ((a + c) / 2, yb - 12),
                    small
                        .clone()
                        .color(&b.color.mix(1.0))
                        .pos(anchored(plotters::style::text_anchor::HPos::Center)),
                ))
                .map_err(e2s)?;
            }
        }
        // x_stop's intervals: error bars side by side at the stop, clipped to the range (a
        // triangle marks a clipped end), each explained in the lower right.
        for (k, b) in p.ybands.iter().enumerate() {
            let t = b.t + (k as f64 - 0.5 * (p.ybands.len() as f64 - 1.0)) * 0.012 * t_max;
            let (lo, hi) = (b.lo.max(y0), b.hi.min(y1));
            if lo >= hi {
                continue;
            }
            let style = b.color.stroke_width(4);
            chart
                .draw_series(LineSeries::new(vec![(t, lo), (t, hi)], style))
                .map_err(e2s)?;
            for (end, clipped, dir) in [(lo, b.lo < y0, 1), (hi, b.hi > y1, -1)] {
                let (px, py) = chart.backend_coord(&(t, end));
                if clipped {
                    let head = vec![(px - 7, py + 10 * dir), (px + 7, py + 10 * dir), (px, py)];
                    root.draw(&Polygon::new(head, b.color.filled()))
                        .map_err(e2s)?;
                } else {
                    let cap = vec![(px - 7, py), (px + 7, py)];
                    root.draw(&PathElement::new(cap, b.color.stroke_width(2)))
                        .map_err(e2s)?;
                }
            }
            let font = (FAMILY, TICK - 1).into_font().color(&b.color).pos(
                plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Right,
                    plotters::style::text_anchor::VPos::Bottom,
                ),
            );
            let row = (p.ybands.len() - k) as f64;
            chart
                .draw_series(std::iter::once(Text::new(
                    b.label.clone(),
                    (0.99 * t_max, y0 + (foot + 0.02 + 0.065 * row) * (y1 - y0)),
                    font,
                )))
                .map_err(e2s)?;
        }
        // A reference level (the target): solid black and labelled above the line, unlike
        // the dashed grey plain-cylinder curves.
        if let Some((y, label)) = p.hline {
            chart
                .draw_series(LineSeries::new(
                    vec![(0.0, y), (t_max, y)],
                    BLACK.stroke_width(1),
                ))
                .map_err(e2s)?;
            let above = (FAMILY, TICK).into_font().color(&BLACK).pos(
                plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Bottom,
                ),
            );
            chart
                .draw_series(std::iter::once(Text::new(
                    label.to_string(),
                    (0.01 * t_max, y + 0.01 * (y1 - y0)),
                    above,
                )))
                .map_err(e2s)?;
        }
        let label_font = (FAMILY, TICK).into_font();
        for (k, ev) in p.events.iter().enumerate() {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(ev.t, y0), (ev.t, y1 - 0.05 * (y1 - y0))],
                    5,
                    4,
                    MARK.mix(0.8).stroke_width(1),
                ))
                .map_err(e2s)?;
            // One row per event, so that close (or equal) events do not overlap; the label
            // on the right of its line where it fits, else on the left, else against the
            // nearer edge of the plot.
            let yl = y1 - (0.045 + 0.075 * k as f64) * (y1 - y0);
            let (xe, ye) = chart.backend_coord(&(ev.t, yl));
            let (w, _) = root
                .estimate_text_size(&ev.label, &TextStyle::from(label_font.clone()))
                .map_err(e2s)?;
            let w = w as i32;
            let gap = 5;
            let (x, h) = if xe + gap + w <= px.end {
                (xe + gap, plotters::style::text_anchor::HPos::Left)
            } else if xe - gap - w >= px.start {
                (xe - gap, plotters::style::text_anchor::HPos::Right)
            } else if xe - px.start > px.end - xe {
                (px.end, plotters::style::text_anchor::HPos::Right)
            } else {
                (px.start, plotters::style::text_anchor::HPos::Left)
            };
            root.draw(&Text::new(
                ev.label.clone(),
                (x, ye),
                label_font.clone().color(&MARK).pos(anchored(h)),
            ))
            .map_err(e2s)?;
        }
        // The legend is the page's (one for all four panels), so no curve is hidden under it.
        for c in p.curves {
            let style = c.color.stroke_width(c.width);
            if c.dashed {
                chart
                    .draw_series(DashedLineSeries::new(c.points.clone(), 7, 5, style))
                    .map_err(e2s)?;
            } else {
                chart
                    .draw_series(LineSeries::new(c.points.clone(), style))
                    .map_err(e2s)?;
            }
        }
        // Markers where the design's curve meets the events.
        if let Some(c) = p.curves.first() {
            for ev in p.events {
                if let Some(y) = interpolate(&c.points, ev.t) {
                    chart
                        .draw_series(std::iter::once(Circle::new((ev.t, y), 5, MARK.filled())))
                        .map_err(e2s)?;
                }
            }
        }
        Ok(())
    })
}

fn interpolate(points: &[(f64, f64)], t: f64) -> Option<f64> {
    let k = points.iter().position(|p| p.0 >= t)?;
    if k == 0 {
        return Some(points[0].1);
    }
    let (a, b) = (points[k - 1], points[k]);
    let f = if b.0 > a.0 {
        (t - a.0) / (b.0 - a.0)
    } else {
        1.0
    };
    Some(a.1 + f * (b.1 - a.1))
}

/// Viridis (matplotlib's), by interpolation between nine of its colours.
pub fn viridis(f: f64) -> RGBColor {
    const C: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = f * (C.len() - 1) as f64;
    let i = (x.floor() as usize).min(C.len() - 2);
    let g = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + g * (b as f64 - a as f64)).round() as u8;
    RGBColor(
        mix(C[i].0, C[i + 1].0),
        mix(C[i].1, C[i + 1].1),
        mix(C[i].2, C[i + 1].2),
    )
}

/// What a heat-map cell shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// A value, coloured.
    Value(f64),
    /// A value that breaks a limit: coloured, then washed out.
    Infeasible(f64),
    /// Nothing to show (no stop, out of reach): grey.
    Missing,
}

/// A contour level to draw.
pub struct Level {
    pub value: f64,
    pub label: String,
    pub dashed: bool,
}

/// Line segments of `grid == level` by marching squares over the nodes (`grid[i][j]` at
/// `xs[i]`, `ys[j]`); a square with a missing corner gets none.
pub fn contour(
    xs: &[f64],
    ys: &[f64],
    grid: &[Vec<Option<f64>>],
    level: f64,
) -> Vec<[(f64, f64); 2]> {
    let mut out = Vec::new();
    for i in 0..xs.len().saturating_sub(1) {
        for j in 0..ys.len().saturating_sub(1) {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let v: Vec<Option<f64>> = corners.iter().map(|&(a, b)| grid[a][b]).collect();
            if v.iter().any(Option::is_none) {
                continue;
            }
            let v: Vec<f64> = v.into_iter().flatten().collect();
            let p: Vec<(f64, f64)> = corners.iter().map(|&(a, b)| (xs[a], ys[b])).collect();
            // Crossing points on the four edges.
            let mut cross = Vec::new();
            for e in 0..4 {
                let (a, b) = (e, (e + 1) % 4);
                let (va, vb) = (v[a] - level, v[b] - level);
                if (va < 0.0) != (vb < 0.0) {
                    let f = va / (va - vb);
                    cross.push((
                        p[a].0 + f * (p[b].0 - p[a].0),
                        p[a].1 + f * (p[b].1 - p[a].1),
                    ));
                }
            }
            match cross.len() {
                2 => out.push([cross[0], cross[1]]),
                4 => {
                    // A saddle: pair the crossings by the centre's side.
                    let centre = v.iter().sum::<f64>() / 4.0 - level;
                    if (centre < 0.0) == (v[0] - level < 0.0) {
                        out.push([cross[0], cross[3]]);
                        out.push([cross[1], cross[2]]);
                    } else {
                        out.push([cross[0], cross[1]]);
                        out.push([cross[2], cross[3]]);
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// A heat map over (x, y) nodes with a colour bar, contours and marked points.
pub struct HeatMap<'a> {
    pub title: &'a str,
    pub x_desc: &'a str,
    pub y_desc: &'a str,
    pub bar_desc: &'a str,
    pub xs: &'a [f64],
    pub ys: &'a [f64],
    /// `cells[i][j]` at `xs[i]`, `ys[j]`.
    pub cells: &'a [Vec<Cell>],
    pub levels: &'a [Level],
    /// (x, y, label): drawn as a marker.
    pub marks: &'a [(f64, f64, String)],
    /// Values the colour scale must include (the marked design's).
    pub include: &'a [f64],
    /// Legend text of the grey (missing) cells and of the washed-out (infeasible) ones.
    pub missing_label: &'a str,
    pub infeasible_label: &'a str,
}

/// Edges of the cells around nodes: half-way between neighbours, the ends at the nodes.
fn edges(v: &[f64]) -> Vec<f64> {
    let n = v.len();
    if n == 1 {
        return vec![v[0] - 0.5, v[0] + 0.5];
    }
    let mut e = vec![v[0] - 0.5 * (v[1] - v[0])];
    for k in 0..n - 1 {
        e.push(0.5 * (v[k] + v[k + 1]));
    }
    e.push(v[n - 1] + 0.5 * (v[n - 1] - v[n - 2]));
    e
}

/// The axis range `lo..hi` widened where a mark (radius 8 px with its halo) would otherwise
/// stick out of the plot area of about `px` pixels: the mark stays where it is, whole.
fn room_for_marks(lo: f64, hi: f64, marks: impl Iterator<Item = f64>, px: f64) -> Range<f64> {
    const ROOM_PX: f64 = 10.0;
    let per_px = (hi - lo) / (px - 2.0 * ROOM_PX);
    let (mut a, mut b) = (lo, hi);
    for m in marks.filter(|m| m.is_finite()) {
        a = a.min(m - ROOM_PX * per_px);
        b = b.max(m + ROOM_PX * per_px);
    }
    a..b
}

pub fn heat_map(h: &HeatMap) -> Result<String, ReportError> {
    svg(h.title, (560, 470), |root| {
        let (main, bar) = root.split_horizontally(446);
        let values: Vec<f64> = h
            .cells
            .iter()
            .flatten()
            .filter_map(|c| match c {
                Cell::Value(v) | Cell::Infeasible(v) => Some(*v),
                Cell::Missing => None,
            })
            .chain(h.include.iter().copied())
            .filter(|v| v.is_finite())
            .collect();
        let (vmin, vmax) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (vmin, vmax) = if vmin.is_finite() {
            padded(vmin, vmax, 0.0)
        } else {
            (0.0, 1.0)
        };
        let norm = |v: f64| (v - vmin) / (vmax - vmin);
        let (ex, ey) = (edges(h.xs), edges(h.ys));
        let (xd, yd) = (
            tick_decimals(ex[ex.len() - 1] - ex[0]),
            tick_decimals(ey[ey.len() - 1] - ey[0]),
        );
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
        let bd = tick_decimals(vmax - vmin);
        let bf = move |v: &f64| format!("{v:.bd$}");
        let mut chart = ChartBuilder::on(&main)
            .caption(h.title, (FAMILY, TITLE))
            .margin(8)
            .margin_right(14)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                room_for_marks(ex[0], ex[ex.len() - 1], h.marks.iter().map(|m| m.0), 354.0),
                room_for_marks(ey[0], ey[ey.len() - 1], h.marks.iter().map(|m| m.1), 370.0),
            )
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(h.x_desc)
            .y_desc(h.y_desc)
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .x_labels(7)
            .y_labels(7)
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .draw()
            .map_err(e2s)?;
        let mut rects = Vec::new();
        let mut hatch = Vec::new();
        for (i, row) in h.cells.iter().enumerate() {
            for (j, c) in row.iter().enumerate() {
                let r = [(ex[i], ey[j]), (ex[i + 1], ey[j + 1])];
                match *c {
                    Cell::Value(v) => rects.push(Rectangle::new(r, viridis(norm(v)).filled())),
                    Cell::Infeasible(v) => {
                        rects.push(Rectangle::new(r, viridis(norm(v)).filled()));
                        rects.push(Rectangle::new(r, WHITE.mix(0.62).filled()));
                        hatch.push(PathElement::new(
                            vec![(ex[i], ey[j]), (ex[i + 1], ey[j + 1])],
                            WHITE.stroke_width(1),
                        ));
                    }
                    Cell::Missing => {
                        rects.push(Rectangle::new(r, RGBColor(0xc8, 0xc8, 0xc8).filled()))
                    }
                }
            }
        }
        chart.draw_series(rects).map_err(e2s)?;
        chart.draw_series(hatch).map_err(e2s)?;
        let has = |f: fn(&Cell) -> bool| h.cells.iter().flatten().any(f);
        if has(|c| matches!(c, Cell::Missing)) {
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(e2s)?
                .label(h.missing_label)
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x, y - 6), (x + 22, y + 6)],
                        RGBColor(0xc8, 0xc8, 0xc8).filled(),
                    )
                });
        }
        if has(|c| matches!(c, Cell::Infeasible(_))) {
            chart
                .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
                .map_err(e2s)?
                .label(h.infeasible_label)
                .legend(|(x, y)| {
                    Rectangle::new(
                        [(x, y - 6), (x + 22, y + 6)],
                        RGBColor(0xd8, 0xcc, 0xe0).filled(),
                    )
                });
        }
        let grid: Vec<Vec<Option<f64>>> = h
            .cells
            .iter()
            .map(|row| {
                row.iter()
                    .map(|c| match c {
                        Cell::Value(v) | Cell::Infeasible(v) => Some(*v),
                        Cell::Missing => None,
                    })
                    .collect()
            })
            .collect();
        for lv in h.levels {
            let segs = contour(h.xs, h.ys, &grid, lv.value);
            // Black on a white halo: visible on every colour of the scale.
            let (halo, line) = if lv.dashed { (3, 1) } else { (6, 3) };
            for s in &segs {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        s.to_vec(),
                        WHITE.stroke_width(halo),
                    )))
                    .map_err(e2s)?;
            }
            let mut first = true;
            for s in segs {
                let style = BLACK.stroke_width(line);
                let series = if lv.dashed {
                    chart.draw_series(DashedLineSeries::new(s.to_vec(), 4, 3, style))
                } else {
                    chart.draw_series(LineSeries::new(s.to_vec(), style))
                }
                .map_err(e2s)?;
                if first && !lv.label.is_empty() {
                    series.label(lv.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 22, y)], BLACK.stroke_width(line))
                    });
                    first = false;
                }
            }
        }
        for (k, (x, y, label)) in h.marks.iter().enumerate() {
            let series = chart
                .draw_series([
                    Circle::new((*x, *y), 8, WHITE.filled()),
                    Circle::new((*x, *y), 6, MARK.filled()),
                ])
                .map_err(e2s)?;
            if k == 0 {
                series
                    .label(label.clone())
                    .legend(|(x, y)| Circle::new((x + 11, y), 6, MARK.filled()));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, TICK))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(e2s)?;

        // The colour bar, with its own axis.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(38)
            .margin_bottom(58)
            .margin_right(4)
            .y_label_area_size(0)
            .right_y_label_area_size(78)
            .build_cartesian_2d(0.0..1.0, vmin..vmax)
            .map_err(e2s)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(h.bar_desc)
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .y_labels(6)
            .y_label_formatter(&bf)
            .draw()
            .map_err(e2s)?;
        let n = 80;
        cb.draw_series((0..n).map(|k| {
            let a = vmin + (vmax - vmin) * k as f64 / n as f64;
            let b = vmin + (vmax - vmin) * (k + 1) as f64 / n as f64;
            Rectangle::new([(0.0, a), (1.0, b)], viridis(norm(0.5 * (a + b))).filled())
        }))
        .map_err(e2s)?;
        Ok(())
    })
}

/// One group of the air bars: a part of the air per cycle, the design's bar beside the
/// conventional cycle's.
pub struct AirGroup {
    pub label: String,
    pub design: f64,
    /// None: the conventional cycle has no such part (it draws no bar, and says so).
    pub conventional: Option<f64>,
}

/// The bars' colours: the design's and the conventional cycle's.
pub const BAR_DESIGN: RGBColor = DESIGN;
pub const BAR_CONVENTIONAL: RGBColor = BASELINE;

/// The air per cycle, a bar per part (the design's, filled [`BAR_DESIGN`]) against the
/// conventional cycle's ([`BAR_CONVENTIONAL`]), each labelled with its value; the y axis starts
/// at 0, so a bar's height is its value. Bars are drawn in group order, design then
/// conventional; the legend is the page's.
pub fn air_bars(title: &str, y_desc: &str, groups: &[AirGroup]) -> Result<String, ReportError> {
    svg(title, (760, 400), |root| {
        let n = groups.len().max(1) as f64;
        let top = groups
            .iter()
            .flat_map(|g| [Some(g.design), g.conventional])
            .flatten()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let top = if top > 0.0 { top * 1.16 } else { 1.0 };
        let yd = tick_decimals(top);
        let yf = move |v: &f64| format!("{v:.yd$}");
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, TITLE))
            .margin(8)
            .margin_right(18)
            .x_label_area_size(40)
            .y_label_area_size(78)
            .build_cartesian_2d(0.0..n, 0.0..top)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(y_desc)
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .light_line_style(RGBColor(0xf1, 0xf1, 0xf1))
            .max_light_lines(1)
            .y_labels(6)
            .y_label_formatter(&yf)
            .draw()
            .map_err(e2s)?;
        let value = |v: f64| format!("{v:.3}");
        let above =
            (FAMILY, TICK)
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Bottom,
                ));
        let name =
            (FAMILY, TICK)
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Top,
                ));
        for (i, g) in groups.iter().enumerate() {
            let x = i as f64;
            let bars = [
                (x + 0.14, x + 0.48, Some(g.design), BAR_DESIGN),
                (x + 0.52, x + 0.86, g.conventional, BAR_CONVENTIONAL),
            ];
            for (a, b, v, color) in bars {
                let mid = 0.5 * (a + b);
                match v.filter(|v| v.is_finite()) {
                    Some(v) => {
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(a, 0.0), (b, v)],
                                color.filled(),
                            )))
                            .map_err(e2s)?;
                        chart
                            .draw_series(std::iter::once(Text::new(
                                value(v),
                                (mid, v + 0.012 * top),
                                above.clone(),
                            )))
                            .map_err(e2s)?;
                    }
                    None => {
                        chart
                            .draw_series(std::iter::once(Text::new(
                                "none".to_string(),
                                (mid, 0.012 * top),
                                above.clone(),
                            )))
                            .map_err(e2s)?;
                    }
                }
            }
            let (cx, cy) = chart.backend_coord(&(x + 0.5, 0.0));
            root.draw(&Text::new(g.label.clone(), (cx, cy + 10), name.clone()))
                .map_err(e2s)?;
        }
        Ok(())
    })
}

/// The trade-off plot: air against stroke time.
pub struct Tradeoff<'a> {
    /// The y axis: `air per cycle [NL]` or `air per stroke [NL]`.
    pub y_desc: &'a str,
    /// (stroke time s, air NL) of the map's designs (meeting the other limits).
    pub cloud: &'a [(f64, f64)],
    /// The front as a staircase, ascending in time.
    pub front: &'a [(f64, f64)],
    /// The re-optimised designs (stroke time s, air NL).
    pub points: &'a [(f64, f64)],
    pub chosen: (f64, f64),
    pub limit: Option<f64>,
}

pub fn tradeoff(t: &Tradeoff) -> Result<String, ReportError> {
    svg("the trade-off", (760, 420), |root| {
        let xs = t
            .cloud
            .iter()
            .chain(t.front)
            .map(|p| p.0)
            .chain([t.chosen.0])
            .chain(t.limit);
        let ys = t
            .cloud
            .iter()
            .chain(t.front)
            .map(|p| p.1)
            .chain([t.chosen.1]);
        let mm = |it: &mut dyn Iterator<Item = f64>| {
            it.filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        };
        let (x0, x1) = mm(&mut xs.into_iter());
        let (y0, y1) = mm(&mut ys.into_iter());
        let (x0, x1) = padded(x0, x1, 0.05);
        let (y0, y1) = padded(y0, y1, 0.08);
        let y1 = y1 + 0.15 * (y1 - y0);
        let (xd, yd) = (tick_decimals(x1 - x0), tick_decimals(y1 - y0));
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
        let mut chart = ChartBuilder::on(root)
            .caption("Least air for each stroke time", (FAMILY, TITLE))
            .margin(8)
            .margin_right(20)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc("stroke time (start to stop) [s]")
            .y_desc(t.y_desc)
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .light_line_style(RGBColor(0xf1, 0xf1, 0xf1))
            .max_light_lines(1)
            .x_label_formatter(&xf)
            .y_label_formatter(&yf)
            .draw()
            .map_err(e2s)?;
        if !t.cloud.is_empty() {
            chart
                .draw_series(
                    t.cloud
                        .iter()
                        .map(|&p| Circle::new(p, 3, BASELINE.mix(0.55).filled())),
                )
                .map_err(e2s)?
                .label("map designs (switch solved for the target)")
                .legend(|(x, y)| Circle::new((x + 11, y), 3, BASELINE.filled()));
        }
        if let Some(l) = t.limit {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(l, y0), (l, y1)],
                    6,
                    4,
                    BLACK.mix(0.6).stroke_width(1),
                ))
                .map_err(e2s)?
                .label("configured stroke-time limit")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], BLACK.mix(0.6).stroke_width(1))
                });
        }
        if !t.front.is_empty() {
            chart
                .draw_series(LineSeries::new(t.front.to_vec(), DESIGN.stroke_width(3)))
                .map_err(e2s)?
                .label("re-optimised under each stroke-time limit")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], DESIGN.stroke_width(3))
                });
            chart
                .draw_series(t.points.iter().map(|&p| Circle::new(p, 5, DESIGN.filled())))
                .map_err(e2s)?;
        }
        chart
            .draw_series([
                Circle::new(t.chosen, 9, WHITE.filled()),
                Circle::new(t.chosen, 7, MARK.filled()),
            ])
            .map_err(e2s)?
            .label("chosen design")
            .legend(|(x, y)| Circle::new((x + 11, y), 6, MARK.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, TICK))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(e2s)?;
        Ok(())
    })
}

/// One bar pair of the tornado: the change of x_stop at the low and the high value, mm
/// (None: the stroke did not stop).
pub struct Bar {
    pub label: String,
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// A row of the tornado for x_stop's interval from the calibration: `lo..hi` about the
/// nominal stop, mm.
pub struct IntervalBar {
    pub label: String,
    pub lo: f64,
    pub hi: f64,
    pub color: RGBColor,
}

/// The tornado: the perturbations' bars, then x_stop's intervals (one bar each, clipped to
/// four times the perturbations' extent with the true ends written at the clipped edge).
pub fn tornado(
    bars: &[Bar],
    intervals: &[IntervalBar],
    tolerance_mm: f64,
) -> Result<String, ReportError> {
    let rows = bars.len() + intervals.len();
    let h = 90 + 44 * rows as u32;
    svg("the tornado", (760, h), |root| {
        let factors = bars
            .iter()
            .flat_map(|b| [b.low, b.high])
            .flatten()
            .map(f64::abs)
            .fold(tolerance_mm, f64::max);
        let m = intervals
            .iter()
            .flat_map(|i| [i.lo.abs(), i.hi.abs()])
            .map(|v| v.min(4.0 * factors))
            .fold(factors, f64::max)
            * 1.15;
        let n = rows;
        let xd = tick_decimals(2.0 * m);
        let xf = move |v: &f64| format!("{v:.xd$}");
        let (top, rest) = root.split_vertically(34);
        top.draw(&Text::new(
            "Change of x_stop at the chosen settings",
            (380, 8),
            (FAMILY, TITLE)
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Top,
                )),
        ))
        .map_err(e2s)?;
        // Factor names on the left, drawn as text so that long names get their room.
        let (names, plot) = rest.split_horizontally(330);
        let mut chart = ChartBuilder::on(&plot)
            .margin_right(20)
            .margin_top(4)
            .x_label_area_size(50)
            .y_label_area_size(0)
            .build_cartesian_2d(-m..m, 0.0..n as f64)
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .x_desc("x_stop - x_stop(nominal) [mm]")
            .label_style((FAMILY, TICK))
            .axis_desc_style((FAMILY, DESC))
            .light_line_style(RGBColor(0xf1, 0xf1, 0xf1))
            .max_light_lines(1)
            .x_label_formatter(&xf)
            .draw()
            .map_err(e2s)?;
        // The tolerance band.
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(-tolerance_mm, 0.0), (tolerance_mm, n as f64)],
                RGBColor(0xe8, 0xf4, 0xe8).filled(),
            )))
            .map_err(e2s)?
            .label("design tolerance")
            .legend(|(x, y)| {
                Rectangle::new(
                    [(x, y - 6), (x + 22, y + 6)],
                    RGBColor(0xc8, 0xe4, 0xc8).filled(),
                )
            });
        let row_y = |k: usize| n as f64 - k as f64 - 0.5;
        let mut lows = Vec::new();
        let mut highs = Vec::new();
        let mut missing = Vec::new();
        for (k, b) in bars.iter().enumerate() {
            let y = row_y(k);
            match b.low {
                Some(d) => lows.push(Rectangle::new([(0.0, y), (d, y + 0.32)], LOW.filled())),
                None => missing.push((y + 0.16, "low: no stop")),
            }
            match b.high {
                Some(d) => highs.push(Rectangle::new([(0.0, y - 0.32), (d, y)], HIGH.filled())),
                None => missing.push((y - 0.16, "high: no stop")),
            }
        }
        chart
            .draw_series(lows)
            .map_err(e2s)?
            .label("low value")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 22, y + 6)], LOW.filled()));
        chart
            .draw_series(highs)
            .map_err(e2s)?
            .label("high value")
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 22, y + 6)], HIGH.filled()));
        for (y, text) in missing {
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    (-0.95 * m, y),
                    (FAMILY, TICK).into_font().color(&MARK),
                )))
                .map_err(e2s)?;
        }
        for (k, i) in intervals.iter().enumerate() {
            let y = row_y(bars.len() + k);
            let (lo, hi) = (i.lo.max(-m), i.hi.min(m));
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(lo, y - 0.2), (hi, y + 0.2)],
                    i.color.mix(0.75).filled(),
                )))
                .map_err(e2s)?;
            if lo > i.lo || hi < i.hi {
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("clipped: {:.1} to {:.1} mm", i.lo, i.hi),
                        (-0.95 * m, y - 0.24),
                        (FAMILY, TICK - 2).into_font().color(&i.color),
                    )))
                    .map_err(e2s)?;
            }
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0.0), (0.0, n as f64)],
                BLACK.stroke_width(1),
            )))
            .map_err(e2s)?;
        chart
            .configure_series_labels()
            // The interval rows are at the foot: the legend goes above them.
            .position(if intervals.is_empty() {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            })
            .label_font((FAMILY, TICK))
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(e2s)?;
        // Names, aligned with the bars' rows.
        let (_, plot_h) = plot.dim_in_pixel();
        let usable = plot_h as f64 - 4.0 - 50.0;
        let labels = bars
            .iter()
            .map(|b| &b.label)
            .chain(intervals.iter().map(|i| &i.label));
        for (k, label) in labels.enumerate() {
            let y = 4.0 + usable * (k as f64 + 0.5) / n as f64;
            names
                .draw(&Text::new(
                    label.clone(),
                    (322, y as i32),
                    (FAMILY, TICK).into_font().color(&BLACK).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Right,
                            plotters::style::text_anchor::VPos::Center,
                        ),
                    ),
                ))
                .map_err(e2s)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contour_of_a_plane() {
        let xs = [0.0, 1.0, 2.0];
        let ys = [0.0, 1.0];
        // v = x: the level 0.5 crosses at x = 0.5 on both rows.
        let grid = vec![
            vec![Some(0.0), Some(0.0)],
            vec![Some(1.0), Some(1.0)],
            vec![Some(2.0), Some(2.0)],
        ];
        let segs = contour(&xs, &ys, &grid, 0.5);
        assert_eq!(segs.len(), 1);
        for p in segs[0] {
            assert!((p.0 - 0.5).abs() < 1e-12);
        }
        let mut holed = grid.clone();
        holed[0][0] = None;
        assert!(contour(&xs, &ys, &holed, 0.5).is_empty());
    }

    #[test]
    fn viridis_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), RGBColor(68, 1, 84));
    }

    #[test]
    fn panel_has_axis_labels_with_units() {
        let s = trace_panel(&Panel {
            title: "x",
            y_desc: "x [m]",
            curves: &[Curve {
                label: "design".into(),
                points: vec![(0.0, 0.0), (1.0, 0.4)],
                color: DESIGN,
                dashed: false,
                width: 3,
            }],
            events: &[Event {
                t: 0.5,
                label: "switch".into(),
            }],
            bands: &[],
            hline: None,
            ybands: &[],
            t_max: 1.0,
            size: (560, 340),
        })
        .unwrap();
        assert!(s.contains("t [s]") && s.contains("x [m]"));
    }

    /// The target is a solid black labelled line; the plain-cylinder curve is dashed grey:
    /// the two can no longer be taken for each other.
    #[test]
    fn the_target_line_differs_from_the_plain_cylinder_curve() {
        let plain = Curve {
            label: "no recovery".into(),
            points: vec![(0.0, 0.0), (1.0, 0.5)],
            color: RGBColor(128, 128, 128),
            dashed: true,
            width: 2,
        };
        let s = trace_panel(&Panel {
            title: "x",
            y_desc: "x [m]",
            curves: &[plain],
            events: &[],
            bands: &[],
            hline: Some((0.4, "target 0.4 m")),
            ybands: &[],
            t_max: 1.0,
            size: (560, 340),
        })
        .unwrap();
        assert!(s.contains("target 0.4 m"), "the target is labelled");
        let lines: Vec<&str> = s.split('<').filter(|e| e.starts_with("polyline")).collect();
        let black = lines
            .iter()
            .filter(|l| l.contains("stroke=\"#000000\""))
            .count();
        assert!(black >= 1, "no solid black target line in {lines:?}");
        assert!(
            lines
                .iter()
                .filter(|l| l.contains("#808080"))
                .all(|l| !l.contains("#000000")),
            "the plain curve is grey, the target black"
        );
    }

    /// Four events, two of them at the same time and one near the right edge: every label is
    /// drawn, inside the drawing, on a row of its own; a leg wide enough is named.
    #[test]
    fn event_labels_stay_inside_and_apart() {
        let ev = |t: f64, label: &str| Event {
            t,
            label: label.into(),
        };
        let events = [
            ev(0.3, "switch x_SP = 0.149 m"),
            ev(0.73, "stop x = 0.400 m"),
            ev(0.73, "return switch x = 0.400 m (no breakaway)"),
            ev(1.29, "home, impact 1.04 m/s"),
        ];
        let bands = [Band {
            t0: 0.73,
            t1: 1.29,
            label: "R2 supplied return".into(),
            color: LEG_SUPPLIED,
        }];
        let s = trace_panel(&Panel {
            title: "x",
            y_desc: "x [m]",
            curves: &[Curve {
                label: "design".into(),
                points: vec![(0.0, 0.0), (0.73, 0.4), (1.29, 0.0), (1.8, 0.0)],
                color: DESIGN,
                dashed: false,
                width: 3,
            }],
            events: &events,
            bands: &bands,
            hline: None,
            ybands: &[],
            t_max: 1.85,
            size: (560, 340),
        })
        .unwrap();
        let mut ys = Vec::new();
        for e in &events {
            let at = s.find(&format!(">\n{}\n<", e.label)).expect(&e.label);
            let tag = &s[s[..at].rfind("<text").unwrap()..at];
            let attr = |name: &str| -> f64 {
                let i = tag.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
                tag[i..i + tag[i..].find('"').unwrap()].parse().unwrap()
            };
            let x = attr("x");
            assert!((0.0..=560.0).contains(&x), "{} at x = {x}", e.label);
            ys.push(attr("y"));
        }
        for w in ys.windows(2) {
            assert!(w[1] - w[0] >= 14.0, "labels on rows too close: {ys:?}");
        }
        assert!(s.contains(">\nR2 supplied return\n<"));
    }

    /// The bars start at zero and their heights are their values on the y axis; a part the
    /// conventional cycle does not have gets no bar but a "none".
    #[test]
    fn air_bars_are_their_values() {
        let groups = [
            AirGroup {
                label: "forward".into(),
                design: 1.5,
                conventional: Some(3.0),
            },
            AirGroup {
                label: "top-up".into(),
                design: 0.0,
                conventional: None,
            },
        ];
        let s = air_bars("air", "air per cycle [NL]", &groups).unwrap();
        let heights: Vec<f64> = s
            .split("<rect")
            .skip(1)
            .filter(|r| r.contains("#1F4EB4") || r.contains("#808080"))
            .map(|r| {
                let i = r.find("height=\"").unwrap() + 8;
                r[i..i + r[i..].find('"').unwrap()].parse().unwrap()
            })
            .collect();
        assert_eq!(heights.len(), 3, "{heights:?}");
        assert!((heights[1] - 2.0 * heights[0]).abs() <= 1.0, "{heights:?}");
        assert_eq!(heights[2], 0.0);
        for text in ["none", "3.000", "1.500", "0.000", "top-up"] {
            assert!(s.contains(&format!(">\n{text}\n<")), "no {text}");
        }
    }

    /// A mark on the edge of the data range gets its radius of room: the axis widens by 10 px
    /// each side where needed and not where the mark is inside.
    #[test]
    fn marks_at_the_edge_stay_inside_the_plot() {
        let r = room_for_marks(0.0, 1.0, [1.0].into_iter(), 420.0);
        let per_px = 1.0 / 400.0;
        assert!((r.end - (1.0 + 10.0 * per_px)).abs() < 1e-12, "{r:?}");
        assert_eq!(r.start, 0.0);
        let r = room_for_marks(0.0, 1.0, [0.5].into_iter(), 420.0);
        assert_eq!((r.start, r.end), (0.0, 1.0));
        let r = room_for_marks(0.0, 1.0, [0.0].into_iter(), 420.0);
        assert!(r.start < 0.0 && r.end == 1.0, "{r:?}");
    }
}
