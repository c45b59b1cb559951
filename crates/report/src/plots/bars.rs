//! The air bars: the design's air beside its baseline's, part by part.

use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

use super::style::{e2s, svg, tick_decimals, BASELINE, DESC, DESIGN, FAMILY, TICK, TITLE};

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
