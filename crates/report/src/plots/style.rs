//! What every plot shares: the font, the text sizes, the colours, the SVG wrapper and the
//! axis helpers.

use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::RGBColor;

use crate::signoff::ReportError;

/// DejaVu Sans (Bitstream Vera licence: `assets/DejaVuSans-LICENSE`).
pub static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

pub(super) const FAMILY: &str = "sans-serif";

pub(super) const TICK: u32 = 15;

pub(super) const DESC: u32 = 17;

pub(super) const TITLE: u32 = 18;

pub(super) fn register() {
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

pub(super) fn plot_err<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Plot {
        what: what.to_string(),
        message: format!("{e:?}"),
    }
}

/// Render into an SVG string of `size` pixels with `draw`.
pub(super) fn svg<F>(what: &str, size: (u32, u32), draw: F) -> Result<String, ReportError>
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

/// The drawing area of a plot.
pub(super) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
/// A chart with two f64 axes, as every plot draws on.
pub(super) type Chart<'a, 'b> = ChartContext<
    'a,
    SVGBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The series legend as every plot draws it: at `position`, on a light box with a grey border.
pub(super) fn legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FAMILY, TICK))
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(e2s)
}

pub(super) fn e2s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// The report's colours.
pub const DESIGN: RGBColor = RGBColor(0x1f, 0x4e, 0xb4);

pub const ACCUM: RGBColor = RGBColor(0x2a, 0x9d, 0x3c);

pub const BASELINE: RGBColor = RGBColor(0x80, 0x80, 0x80);

pub const MARK: RGBColor = RGBColor(0xc0, 0x1c, 0x28);

pub const LOW: RGBColor = RGBColor(0x3a, 0x75, 0xc4);

pub const HIGH: RGBColor = RGBColor(0xe6, 0x7e, 0x22);

/// Decimals for tick labels over a span of `span` with about six ticks.
pub fn tick_decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 1;
    }
    let step = span / 5.0;
    (-step.log10().floor()).clamp(0.0, 6.0) as usize
}

/// Nice bounds around `lo..hi` with a margin (a flat range widens).
pub(super) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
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

pub(super) fn anchored(h: plotters::style::text_anchor::HPos) -> plotters::style::text_anchor::Pos {
    plotters::style::text_anchor::Pos::new(h, plotters::style::text_anchor::VPos::Center)
}
