//! `recovol cycle`: cycles from the configured state to the periodic steady state; the steady
//! cycle beside the first, as a two-column table or JSON; for a calibrated config with the
//! steady x_stop's interval (`recovol_inverse::uncertainty::interval`).

use std::process::ExitCode;

use anyhow::Context;
use recovol_model::cycle::{
    steady_state, CycleOutcome, CycleResult, Steady, SteadyOptions, SwitchReason, RETURN_CAP_S,
};
use recovol_model::units::{readable, sig, Dim};
use recovol_model::{config, Params, SimOptions};

use crate::flags::{pairs, CycleArgs};
use crate::interval::{lines, range};
use recovol_inverse::uncertainty::interval::{self, StopInterval};
use recovol_report::json::CycleReport;

use crate::output::{to_csv, to_json, write_atomic};
use crate::simulate::percent;

pub fn run(args: &CycleArgs) -> anyhow::Result<ExitCode> {
    let params = config::load(&args.config, &pairs(&args.set))?;
    let opts = SimOptions {
        trajectory: args.trajectory.is_some(),
        ..Default::default()
    };
    let context = || format!("running the cycles of {}", args.config.display());
    let steady =
        steady_state(&params, &opts, &SteadyOptions::default(), None).with_context(context)?;
    let interval = interval::of_cycle(
        &params,
        &steady,
        &crate::interval::options(args.calibration_data.as_deref(), &params)?,
    )
    .with_context(|| format!("x_stop's interval: {}", context()))?;
    if let Some(path) = &args.trajectory {
        let bytes = to_csv(&steady.steady.trajectory).context("cannot encode the trajectory")?;
        write_atomic(path, &bytes)?;
    }
    if args.json {
        // The table says so on stdout; JSON readers get it on stderr.
        if !steady.completed() {
            tracing::warn!("{}", incomplete(&steady, &params));
        }
        print!(
            "{}",
            to_json(&CycleReport::new(&steady, interval.as_ref()))?
        );
    } else {
        print!("{}", table(&steady, &params, interval.as_ref()));
    }
    Ok(ExitCode::SUCCESS)
}

fn outcome_name(o: CycleOutcome) -> &'static str {
    match o {
        CycleOutcome::Stopped => "stopped",
        CycleOutcome::EndOfStroke => "end of stroke",
        CycleOutcome::NoMotion => "no motion",
        CycleOutcome::NoReturn => "no return",
    }
}

fn reason_name(r: SwitchReason) -> &'static str {
    match r {
        SwitchReason::Position => "position",
        SwitchReason::Stick => "stick",
        SwitchReason::NoBreakaway => "no breakaway",
    }
}

/// What went wrong with a cycle that did not complete, in plain words.
fn incomplete(s: &Steady, params: &Params) -> String {
    let r = &s.steady.result;
    let why = match r.outcome {
        CycleOutcome::Stopped => return String::new(),
        CycleOutcome::EndOfStroke => format!(
            "the brake did not stop the table within the {} stroke; more precharge, more \
             volume or an earlier recovery.switch_at brakes harder",
            readable(params.cylinder.stroke_m, Dim::Length)
        ),
        CycleOutcome::NoMotion => {
            "the table never broke away forward: the supply cannot overcome the friction and the \
             load"
                .to_string()
        }
        CycleOutcome::NoReturn => {
            let from = r.x_stop_m.map_or(String::new(), |x| {
                format!(" from {}", readable(x, Dim::Length))
            });
            format!(
                "the table stopped forward but did not get back home{from}: neither the \
                 recovered air nor the supply on the rod side could push it back against the \
                 friction and the load (a return leg stalled or took over {} s)",
                sig(RETURN_CAP_S, 2)
            )
        }
    };
    format!(
        "cycle {} did not complete ({}): {why}; there is no steady state",
        s.cycles,
        outcome_name(r.outcome)
    )
}

/// A value for the table, `-` when it does not apply.
fn opt(v: Option<f64>, dim: Dim) -> String {
    v.map_or_else(|| "-".to_string(), |v| readable(v, dim))
}

/// The rows of one cycle's column, in the order of [`ROWS`].
fn column(r: &CycleResult) -> Vec<String> {
    let sw = r.return_switch;
    vec![
        readable(r.precharge_pa, Dim::Pressure),
        readable(r.precharge_temperature_k, Dim::Temperature),
        opt(r.x_stop_m, Dim::Length),
        opt(r.t_stop_s, Dim::Time),
        opt(sw.map(|s| s.t_s), Dim::Time),
        opt(sw.map(|s| s.x_m), Dim::Length),
        sw.map_or("-".into(), |s| reason_name(s.reason).to_string()),
        opt(r.home_time_s, Dim::Time),
        opt(r.return_impact_velocity_m_s, Dim::Velocity),
        opt(r.cycle_time_s, Dim::Time),
        readable(r.peak_pressure_exhaust_pa, Dim::Pressure),
        readable(r.peak_pressure_brake_pa, Dim::Pressure),
        readable(r.air.forward_supply_kg, Dim::Mass),
        readable(r.air.return_supply_kg, Dim::Mass),
        readable(r.air.topup_kg, Dim::Mass),
        readable(r.air.total_kg, Dim::Mass),
        format!("{} NL", sig(r.air.free_air_nl, 4)),
        opt(r.baseline_cycle_kg, Dim::Mass),
        percent(r.savings),
        outcome_name(r.outcome).to_string(),
    ]
}

const ROWS: [&str; 20] = [
    "precharge",
    "precharge temperature",
    "stop coordinate",
    "stop time",
    "return switch time",
    "return switch position",
    "return switch reason",
    "home time",
    "return impact velocity",
    "cycle time",
    "peak pressure, exhaust",
    "peak pressure, brake",
    "air, forward supply",
    "air, return supply",
    "air, top-up",
    "air, total",
    "free air",
    "conventional cycle air",
    "savings",
    "outcome",
];

/// The human-readable table: the first and the steady cycle side by side, readable units,
/// 4 significant digits, the steady stop's interval below its stop; then how the iteration
/// ended and how the interval was computed.
fn table(s: &Steady, params: &Params, interval: Option<&StopInterval>) -> String {
    let (first, steady) = (column(&s.first.result), column(&s.steady.result));
    let width = first.iter().map(String::len).max().unwrap_or(0).max(5) + 3;
    let mut out = format!("{:<26}{:<width$}{}\n", "", "first", "steady");
    for ((k, a), b) in ROWS.iter().zip(&first).zip(&steady) {
        out.push_str(&format!("{k:<26}{a:<width$}{b}\n"));
        if let (true, Some(i)) = (*k == "stop coordinate", interval) {
            let label = format!("  {:.0} % interval", 100.0 * i.level);
            let r = range(i.interval_m[0], i.interval_m[1], 4);
            out.push_str(&format!("{label:<26}{:<width$}{r}\n", "-"));
        }
    }
    if s.completed() {
        out.push_str(&format!(
            "steady state after {} cycles (residual {})\n",
            s.cycles,
            sig(s.residual, 2)
        ));
    } else {
        out.push_str(&format!("{}\n", incomplete(s, params)));
    }
    if let Some(i) = interval {
        out.push_str(&lines(i, 4));
    }
    out
}
