//! `recovol simulate`: one stroke, as a short table or JSON; for a calibrated config with
//! x_stop's interval (`recovol_inverse::uncertainty::interval`).

use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::uncertainty::interval::{self, StopInterval};
use recovol_model::units::{readable, Dim};
use recovol_model::{config, simulate, SimOptions, SimResult};
use recovol_report::json::SimulateReport;

use crate::flags::{pairs, SimulateArgs};
use crate::interval::{beside, lines};
use crate::output::{to_csv, to_json, write_atomic};

pub fn run(args: &SimulateArgs) -> anyhow::Result<ExitCode> {
    let params = config::load(&args.config, &pairs(&args.set))?;
    let opts = SimOptions {
        trajectory: args.trajectory.is_some(),
        ..Default::default()
    };
    let context = || format!("simulating {}", args.config.display());
    let stroke = simulate(&params, &opts).with_context(context)?;
    let interval = interval::of_stroke(
        &params,
        &stroke.result,
        &crate::interval::options(args.calibration_data.as_deref(), &params)?,
    )
    .with_context(|| format!("x_stop's interval: {}", context()))?;
    if let Some(path) = &args.trajectory {
        let bytes = to_csv(&stroke.trajectory).context("cannot encode the trajectory")?;
        write_atomic(path, &bytes)?;
    }
    if args.json {
        let report = SimulateReport::new(&stroke.result, interval.as_ref());
        print!("{}", to_json(&report)?);
    } else {
        print!("{}", table(&stroke.result, interval.as_ref()));
    }
    Ok(ExitCode::SUCCESS)
}

/// A value for the table, `-` when it does not apply.
fn opt(v: Option<f64>, dim: Dim) -> String {
    v.map_or_else(|| "-".to_string(), |v| readable(v, dim))
}

/// The human-readable summary: readable units, 4 significant digits; x_stop's interval beside
/// it and explained below.
fn table(r: &SimResult, interval: Option<&StopInterval>) -> String {
    let outcome = match r.outcome {
        recovol_model::Outcome::Stopped => match r.holds {
            Some(true) => "stopped (holds)",
            _ => "stopped (rebounds)",
        },
        recovol_model::Outcome::EndOfStroke => "end of stroke",
        recovol_model::Outcome::NoMotion => "no motion",
    };
    let speed = |v: f64| format!("{} m/s", recovol_model::units::sig(v, 4));
    let rows = [
        ("outcome", outcome.to_string()),
        (
            "stop coordinate",
            match interval {
                Some(i) => format!("{} {}", opt(r.x_stop_m, Dim::Length), beside(i, 4)),
                None => opt(r.x_stop_m, Dim::Length),
            },
        ),
        ("stop time", opt(r.t_stop_s, Dim::Time)),
        ("switch time", opt(r.t_switch_s, Dim::Time)),
        ("peak velocity", speed(r.v_max_m_s)),
        (
            "impact velocity",
            r.impact_velocity_m_s.map_or("-".into(), speed),
        ),
        (
            "peak pressure, work",
            readable(r.peak_pressure_work_pa, Dim::Pressure),
        ),
        (
            "peak pressure, exhaust",
            readable(r.peak_pressure_exhaust_pa, Dim::Pressure),
        ),
        (
            "peak deceleration",
            readable(r.peak_deceleration_m_s2, Dim::Acceleration),
        ),
        ("supply air", readable(r.supply_air_kg, Dim::Mass)),
        ("precharge air", readable(r.precharge_air_kg, Dim::Mass)),
        (
            "free air",
            format!("{} NL", recovol_model::units::sig(r.free_air_nl, 4)),
        ),
        ("baseline air", opt(r.baseline_air_kg, Dim::Mass)),
        ("savings", percent(r.savings)),
        (
            "steps / RHS evaluations",
            format!("{} / {}", r.steps, r.rhs_evaluations),
        ),
    ];
    let mut out = String::new();
    for (k, v) in rows {
        out.push_str(&format!("{k:<26}{v}\n"));
    }
    if let Some(i) = interval {
        out.push_str(&lines(i, 4));
    }
    out
}

/// A fraction as a percentage with one decimal, `-` when absent.
pub fn percent(f: Option<f64>) -> String {
    f.map_or_else(|| "-".to_string(), |f| format!("{:.1} %", f * 100.0))
}
