//! Section 4, the design map over the `[design]` box.

use std::fmt::Write as _;

use super::common::{fmt, normal_litres, per, steady_of};
use crate::plots::{self, Cell, HeatMap, Level};
use crate::signoff::{judged_air, ReportError, SignOff};

pub(super) fn map_section(o: &mut String, s: &SignOff) -> Result<(), ReportError> {
    let m = &s.extras.map;
    let d = &s.design;
    let (stop_map, air_map) = heat_maps(s)?;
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

/// The two maps: x_stop at the chosen switch, and the air with the switch solved per point.
fn heat_maps(s: &SignOff) -> Result<(String, String), ReportError> {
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
                    let nl = normal_litres(p.solved_air_kg, rho);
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
    Ok((stop_map, air_map))
}
