//! The tornado: x_stop under each perturbation, with the calibration's interval bars.

use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

use super::style::{
    e2s, legend, svg, tick_decimals, Area, Chart, DESC, FAMILY, HIGH, LOW, MARK, TICK, TITLE,
};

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
        draw_bars(&mut chart, bars, n, m)?;
        let row_y = |k: usize| n as f64 - k as f64 - 0.5;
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
        // The interval rows are at the foot: the legend goes above them.
        legend(
            &mut chart,
            if intervals.is_empty() {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            },
        )?;
        draw_names(&names, &plot, bars, intervals)?;
        Ok(())
    })
}

/// The bars of the perturbed plants, low and high, with a note where a plant does not stop.
fn draw_bars(chart: &mut Chart, bars: &[Bar], n: usize, m: f64) -> Result<(), String> {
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
    Ok(())
}

/// The factor names, aligned with the rows of the bars and intervals.
fn draw_names(
    names: &Area,
    plot: &Area,
    bars: &[Bar],
    intervals: &[IntervalBar],
) -> Result<(), String> {
    let n = bars.len() + intervals.len();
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
}
