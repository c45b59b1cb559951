//! The trace panels: quantities over time with the events and the legs of the cycle.

use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

use super::style::{
    anchored, e2s, padded, svg, tick_decimals, Area, Chart, DESC, FAMILY, MARK, TICK, TITLE,
};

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
        draw_ybands(root, &mut chart, p, (y0, y1), foot)?;
        draw_hline(&mut chart, p, (y0, y1))?;
        draw_events(root, &mut chart, p, (y0, y1))?;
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

/// x_stop's intervals on the panel, each labelled in the lower right.
fn draw_ybands(
    root: &Area,
    chart: &mut Chart,
    p: &Panel,
    (y0, y1): (f64, f64),
    foot: f64,
) -> Result<(), String> {
    let t_max = p.t_max;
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
    Ok(())
}

/// The reference level (the target), labelled above its line.
fn draw_hline(chart: &mut Chart, p: &Panel, (y0, y1): (f64, f64)) -> Result<(), String> {
    let t_max = p.t_max;
    // A reference level (the target): solid black and labelled above the line, unlike
    // the dashed grey plain-cylinder curves.
    if let Some((y, label)) = p.hline {
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, y), (t_max, y)],
                BLACK.stroke_width(1),
            ))
            .map_err(e2s)?;
        let above =
            (FAMILY, TICK)
                .into_font()
                .color(&BLACK)
                .pos(plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Left,
                    plotters::style::text_anchor::VPos::Bottom,
                ));
        chart
            .draw_series(std::iter::once(Text::new(
                label.to_string(),
                (0.01 * t_max, y + 0.01 * (y1 - y0)),
                above,
            )))
            .map_err(e2s)?;
    }
    Ok(())
}

/// The events: a dashed line each and its label, one row per event.
fn draw_events(
    root: &Area,
    chart: &mut Chart,
    p: &Panel,
    (y0, y1): (f64, f64),
) -> Result<(), String> {
    let (px, _) = chart.plotting_area().get_pixel_range();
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
    Ok(())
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
