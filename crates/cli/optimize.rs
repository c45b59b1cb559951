//! `recovol optimize`: the design, as a short report or JSON; for a calibrated config with
//! x_stop's interval and the probability of stopping within the tolerance.

use std::process::ExitCode;

use recovol_inverse::design::{DesignResult, StopCoordinates, StopIntervals};
use recovol_inverse::judge::{Judge, SteadyCycle};
use recovol_model::config;
use recovol_model::units::{digits_for, readable, readable_as, sig, Dim, ALL_DIMS};

use crate::flags::{pairs, OptimizeArgs};
use crate::interval::{lines, range};
use crate::output::to_json;
use crate::InputError;

pub fn run(args: &OptimizeArgs) -> anyhow::Result<ExitCode> {
    let d = &args.design;
    let params = config::load(&args.config, &pairs(&d.set))?;
    let request = d.request();
    let optimizer = d.optimizer(&params)?;
    let problem = request.problem(&params)?;
    let result = optimizer.optimize(&problem).map_err(|e| {
        let err = match request
            .millimetre_hint(&problem)
            .filter(|_| e.is_input_error())
        {
            Some(hint) => InputError(anyhow::anyhow!("{e}; --target-x: {hint}")).into(),
            None => anyhow::Error::new(e),
        };
        err.context(format!("optimising {}", args.config.display()))
    })?;
    if args.json {
        // The text report says so on stdout; JSON readers get it on stderr.
        if !result.within_tolerance {
            tracing::warn!("{}", tolerance_warning(&result));
        }
        print!("{}", to_json(&result)?);
    } else {
        print!("{}", report(&result));
    }
    Ok(ExitCode::SUCCESS)
}

/// The dimension whose SI unit a limit report names (`Pa`, `m/s2`, `s`, ...).
fn dim_of_unit(unit: &str) -> Dim {
    ALL_DIMS
        .into_iter()
        .find(|d| d.si_unit() == unit)
        .unwrap_or(Dim::Dimensionless)
}

fn tolerance_warning(r: &DesignResult) -> String {
    format!(
        "no design holds x_stop within +-{} over the payload range; this is the design with \
         the smallest spread",
        readable(r.tolerance_m, Dim::Length)
    )
}

/// The human-readable report: readable units, x_stop to a hundredth of the tolerance.
fn report(r: &DesignResult) -> String {
    let mut out = String::new();
    let x_digits = |x: f64| digits_for(x, r.tolerance_m / 100.0);
    let length = |x: f64| readable_as(x, x, Dim::Length, x_digits(x));
    let kg = |m: f64| readable(m, Dim::Mass);
    let payload = match r.payloads_kg.as_slice() {
        [m] => kg(*m),
        ms => format!(
            "{}..{} ({} points)",
            kg(ms[0]),
            kg(ms[ms.len() - 1]),
            ms.len()
        ),
    };
    let judged = match r.judged_by {
        Judge::Cycle => "judged by its steady cycle",
        Judge::Stroke => "judged by one stroke (--stroke-only)",
    };
    out.push_str(&format!(
        "design for x_stop = {} (tolerance +-{}), payload {payload}, {judged}\n",
        length(r.target_x_m),
        readable(r.tolerance_m, Dim::Length)
    ));
    if !r.within_tolerance {
        out.push_str(&format!(
            "WARNING: {} (see the spread below)\n",
            tolerance_warning(r)
        ));
    }
    let s = &r.settings;
    out.push_str(&match &r.steady {
        Some(c) if s.steady_precharge_pa != Some(s.precharge_pa) => format!(
            "  precharge (steady) {} at {}, what the brake leaves in V_A\n",
            readable(c.result.precharge_pa, Dim::Pressure),
            readable(c.result.precharge_temperature_k, Dim::Temperature),
        ),
        _ => format!(
            "  precharge p_PB     {}\n",
            readable(s.precharge_pa, Dim::Pressure)
        ),
    });
    out.push_str(&format!(
        "  volume V_A         {}\n",
        readable(s.volume_m3, Dim::Volume)
    ));
    out.push_str(&format!("  switch at x_SP     {}\n", length(s.switch_at_m)));
    let digits = x_digits(r.target_x_m);
    let beside = |k: usize| match &r.x_stop_interval_m {
        Some(StopIntervals::One(i)) => format!(" (95 %: {})", range(i[0], i[1], digits)),
        Some(StopIntervals::Each(is)) => is.get(k).map_or(String::new(), |i| {
            format!(" (95 %: {})", range(i[0], i[1], digits))
        }),
        None => String::new(),
    };
    match &r.x_stop_m {
        StopCoordinates::One(x) => out.push_str(&format!(
            "  x_stop             {}{}\n",
            length(*x),
            beside(0)
        )),
        StopCoordinates::Each(xs) => {
            for (k, (m, x)) in r.payloads_kg.iter().zip(xs).enumerate() {
                out.push_str(&format!(
                    "  x_stop at {:>9}  {}{}\n",
                    kg(*m),
                    length(*x),
                    beside(k)
                ));
            }
            out.push_str(&spread_line(r, xs));
        }
    }
    out.push_str(&probability_line(r));
    if let Some(c) = &r.steady {
        out.push_str(&cycle_lines(c));
    }
    out.push_str(&format!(
        "{}supply {} + precharge {} = {} NL; baseline {}; savings {:.1} %\n",
        match r.judged_by {
            Judge::Cycle => "stroke only (the paper's view of this design): ",
            Judge::Stroke => "air per stroke: ",
        },
        readable(r.supply_air_kg, Dim::Mass),
        readable(r.precharge_air_kg, Dim::Mass),
        sig(r.free_air_nl, 4),
        readable(r.baseline_air_kg, Dim::Mass),
        r.savings * 100.0
    ));
    out.push_str(&limits(r));
    out.push_str(&binding(r));
    if let Some(i) = &r.x_stop_interval {
        out.push_str(&lines(i, digits));
    }
    out.push_str(&format!(
        "{} simulations in {:.3} s\n",
        r.simulations, r.wall_time_s
    ));
    out
}

/// `  within +-2.000 mm  probability 0.062 (Monte Carlo 0.071); --confidence 0.95`: the
/// probability of stopping within the tolerance (at the worst payload of a range).
fn probability_line(r: &DesignResult) -> String {
    let Some(p) = r.p_within_tolerance else {
        return String::new();
    };
    let range = r.payloads_kg.len() > 1;
    let mc = r.p_within_tolerance_monte_carlo.map_or(String::new(), |m| {
        let at = if range { " at the nominal payload" } else { "" };
        format!(" (Monte Carlo{at} {m:.3})")
    });
    let asked = r.confidence.map_or(String::new(), |c| {
        format!(
            "; --confidence {c}{}",
            if p + 1e-9 < c { ": NOT MET" } else { "" }
        )
    });
    let worst = if range { " at the worst payload" } else { "" };
    let label = format!("within +-{}", readable(r.tolerance_m, Dim::Length));
    format!("  {label:<19}probability {p:.3}{worst}{mc}{asked}\n")
}

/// The steady cycle: its air against the conventional cycle, and its return.
fn cycle_lines(c: &SteadyCycle) -> String {
    let r = &c.result;
    let a = &r.air;
    let g = |m: f64| readable(m, Dim::Mass);
    let mut out = format!(
        "air per cycle: forward {} + return {} + top-up {} = {} ({} NL); conventional cycle {}; \
         savings {}\n",
        g(a.forward_supply_kg),
        g(a.return_supply_kg),
        g(a.topup_kg),
        g(a.total_kg),
        sig(a.free_air_nl, 4),
        r.baseline_cycle_kg.map_or("-".into(), g),
        r.savings
            .map_or("-".into(), |s| format!("{:.1} %", s * 100.0)),
    );
    if let (Some(sw), Some(home), Some(v), Some(t)) = (
        r.return_switch,
        r.home_time_s,
        r.return_impact_velocity_m_s,
        r.cycle_time_s,
    ) {
        let reason = serde_json::to_value(sw.reason)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        out.push_str(&format!(
            "  return: switch at {} ({reason}), home at {} at {}, cycle {} (steady after {} \
             cycles)\n",
            readable(sw.x_m, Dim::Length),
            readable(home, Dim::Time),
            readable(v, Dim::Velocity),
            readable(t, Dim::Time),
            c.cycles
        ));
    }
    out
}

/// `x_stop 396.16-403.84 mm over 32-36 kg: spread 7.67 mm (+-3.84 mm) against +-2 mm`.
fn spread_line(r: &DesignResult, xs: &[f64]) -> String {
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let digits = digits_for(hi, r.tolerance_m / 100.0);
    let (m_lo, m_hi) = (r.payloads_kg[0], r.payloads_kg[r.payloads_kg.len() - 1]);
    let lo_text = readable_as(lo, hi, Dim::Length, digits);
    let lo_number = lo_text.split(' ').next().unwrap_or(&lo_text);
    let spread = hi - lo;
    format!(
        "  x_stop {lo_number}-{} over {}-{}: spread {} (+-{}) against +-{}{}\n",
        readable_as(hi, hi, Dim::Length, digits),
        sig(m_lo, 4),
        readable(m_hi, Dim::Mass),
        readable(spread, Dim::Length),
        readable(0.5 * spread, Dim::Length),
        readable(r.tolerance_m, Dim::Length),
        if r.within_tolerance { "" } else { ": TOO WIDE" }
    )
}

/// Every limit at its worst payload, value and limit in one unit.
fn limits(r: &DesignResult) -> String {
    if r.limits.is_empty() {
        return String::new();
    }
    let mut out = String::from("limits (worst over the payloads):\n");
    for l in &r.limits {
        let (value, limit) = match l.name.as_str() {
            "must_hold" => (
                if l.value <= l.limit {
                    "holds"
                } else {
                    "rebounds"
                }
                .to_string(),
                "must hold".to_string(),
            ),
            // The half-spread against the +- tolerance.
            "tolerance" => (
                format!("+-{}", readable(l.value, Dim::Length)),
                format!("+-{}", readable(l.limit, Dim::Length)),
            ),
            _ => {
                let dim = dim_of_unit(l.unit);
                (
                    readable_as(l.value, l.limit, dim, 4),
                    readable_as(l.limit, l.limit, dim, 4),
                )
            }
        };
        out.push_str(&format!(
            "  {:<18} {value:>12} of {limit} (margin {:.1} %)\n",
            l.name,
            l.margin * 100.0
        ));
    }
    out
}

/// The binding limits and bounds, with what relaxing each would save.
fn binding(r: &DesignResult) -> String {
    if r.binding.is_empty() {
        return "binding: none\n".to_string();
    }
    let mut out = String::from("binding:\n");
    for b in &r.binding {
        let dim = dim_of_unit(b.unit);
        let by = readable(b.relaxed_by, dim);
        let effect = match (b.marginal_saving_kg, b.marginal_spread_m) {
            (Some(kg), _) => format!(
                "relaxing it by {by} saves {} per {}",
                readable(kg, Dim::Mass),
                match r.judged_by {
                    Judge::Cycle => "cycle",
                    Judge::Stroke => "stroke",
                }
            ),
            (None, Some(m)) => format!(
                "relaxing it by {by} narrows the spread by {}",
                readable(m, Dim::Length)
            ),
            (None, None) => "cannot be relaxed physically".to_string(),
        };
        out.push_str(&format!(
            "  {} {} = {}: {effect}\n",
            b.kind,
            b.name,
            readable(b.value, dim)
        ));
    }
    out
}
