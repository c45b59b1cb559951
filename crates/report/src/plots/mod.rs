//! The report's plots as SVG text (plotters' SVG backend).
//!
//! Text is laid out with the DejaVu Sans shipped in `assets/` (registered once with plotters'
//! `ab_glyph` font support, pure Rust: no fontconfig, no freetype). The SVG names the family
//! `sans-serif`; the report's CSS asks for DejaVu Sans first and falls back to the usual sans
//! faces, which are no wider, so labels measured here fit wherever the page is opened.
//!
//! Every axis carries its quantity and unit in brackets (`t [s]`, `p_W abs. [kPa]`).
//!
//! One module per kind of plot; `style` holds the font, colours, SVG wrapper and axis helpers
//! they share.

mod bars;
mod heat;
mod style;
mod tornado;
mod trace;
mod tradeoff;

pub use plotters::style::RGBColor;

pub use bars::{air_bars, AirGroup, BAR_CONVENTIONAL, BAR_DESIGN};
pub use heat::{contour, heat_map, viridis, Cell, HeatMap, Level};
pub use style::{tick_decimals, ACCUM, BASELINE, DESIGN, FONT, HIGH, LOW, MARK};
pub use tornado::{tornado, Bar, IntervalBar};
pub use trace::{
    trace_panel, Band, Curve, Event, Panel, YBand, BAND_ALPHA, INTERVAL, INTERVAL_MC, LEG_BRAKE,
    LEG_DRIVE, LEG_DWELL, LEG_RECOVERED, LEG_SUPPLIED,
};
pub use tradeoff::{tradeoff, Tradeoff};

#[cfg(test)]
mod tests {
    use super::heat::room_for_marks;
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
