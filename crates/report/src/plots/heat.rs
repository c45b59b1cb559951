//! The heat maps over the design box, with their contour lines.

use std::ops::Range;

use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

use super::style::{
    e2s, legend, padded, svg, tick_decimals, Area, Chart, DESC, FAMILY, MARK, TICK, TITLE,
};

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
pub(super) fn edges(v: &[f64]) -> Vec<f64> {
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
pub(super) fn room_for_marks(
    lo: f64,
    hi: f64,
    marks: impl Iterator<Item = f64>,
    px: f64,
) -> Range<f64> {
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
        let (vmin, vmax) = value_range(h);
        let norm = |v: f64| (v - vmin) / (vmax - vmin);
        let (ex, ey) = (edges(h.xs), edges(h.ys));
        let (xd, yd) = (
            tick_decimals(ex[ex.len() - 1] - ex[0]),
            tick_decimals(ey[ey.len() - 1] - ey[0]),
        );
        let xf = move |v: &f64| format!("{v:.xd$}");
        let yf = move |v: &f64| format!("{v:.yd$}");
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
        draw_levels(&mut chart, h)?;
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
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;

        colour_bar(&bar, h, (vmin, vmax))?;
        Ok(())
    })
}

/// The range of the colour scale: every finite value and `include`, padded.
fn value_range(h: &HeatMap) -> (f64, f64) {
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
    if vmin.is_finite() {
        padded(vmin, vmax, 0.0)
    } else {
        (0.0, 1.0)
    }
}

/// The contour levels over the cells and the marked points, with their legend entries.
fn draw_levels(chart: &mut Chart, h: &HeatMap) -> Result<(), String> {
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
    Ok(())
}

/// The colour bar, with its own axis.
fn colour_bar(bar: &Area, h: &HeatMap, (vmin, vmax): (f64, f64)) -> Result<(), String> {
    let norm = |v: f64| (v - vmin) / (vmax - vmin);
    let bd = tick_decimals(vmax - vmin);
    let bf = move |v: &f64| format!("{v:.bd$}");
    let mut cb = ChartBuilder::on(bar)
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
}
