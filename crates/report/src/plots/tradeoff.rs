//! The trade-off plot: air against stroke time.

use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

use super::style::{
    e2s, legend, padded, svg, tick_decimals, BASELINE, DESC, DESIGN, FAMILY, MARK, TICK, TITLE,
};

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
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        Ok(())
    })
}
