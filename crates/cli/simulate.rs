//! `recovol simulate`: one stroke, as a short table or JSON.

use std::process::ExitCode;

use anyhow::Context;
use recovol_model::{config, simulate, SimOptions, SimResult};

use crate::flags::SimulateArgs;
use crate::output::{to_json, write_atomic};
use crate::InputError;

pub fn run(args: &SimulateArgs) -> anyhow::Result<ExitCode> {
    let overrides = parse_overrides(&args.set)?;
    let params = config::load(&args.config, &overrides)?;
    let opts = SimOptions {
        trajectory: args.trajectory.is_some(),
        ..Default::default()
    };
    let stroke = simulate(&params, &opts)
        .with_context(|| format!("simulating {}", args.config.display()))?;
    if let Some(path) = &args.trajectory {
        let mut w = csv::Writer::from_writer(Vec::new());
        for s in &stroke.trajectory {
            w.serialize(s).context("cannot encode the trajectory")?;
        }
        let bytes = w.into_inner().context("cannot encode the trajectory")?;
        write_atomic(path, &bytes)?;
    }
    if args.json {
        print!("{}", to_json(&stroke.result)?);
    } else {
        print!("{}", table(&stroke.result));
    }
    Ok(ExitCode::SUCCESS)
}

/// `--set K=V` flags as (key, value) pairs.
pub fn parse_overrides(set: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    set.iter()
        .map(|s| config::parse_override(s).map_err(|e| InputError(e.into()).into()))
        .collect()
}

fn opt(v: Option<f64>, scale: f64, prec: usize, unit: &str) -> String {
    match v {
        Some(v) => format!("{:.prec$} {unit}", v * scale),
        None => "-".to_string(),
    }
}

/// The human-readable summary.
fn table(r: &SimResult) -> String {
    let outcome = match r.outcome {
        recovol_model::Outcome::Stopped => match r.holds {
            Some(true) => "stopped (holds)",
            _ => "stopped (rebounds)",
        },
        recovol_model::Outcome::EndOfStroke => "end of stroke",
        recovol_model::Outcome::NoMotion => "no motion",
    };
    let rows = [
        ("outcome", outcome.to_string()),
        ("stop coordinate", opt(r.x_stop_m, 1.0, 4, "m")),
        ("stop time", opt(r.t_stop_s, 1.0, 4, "s")),
        ("switch time", opt(r.t_switch_s, 1.0, 4, "s")),
        ("peak velocity", format!("{:.3} m/s", r.v_max_m_s)),
        ("impact velocity", opt(r.impact_velocity_m_s, 1.0, 3, "m/s")),
        (
            "peak pressure, work",
            format!("{:.1} kPa", r.peak_pressure_work_pa / 1e3),
        ),
        (
            "peak pressure, exhaust",
            format!("{:.1} kPa", r.peak_pressure_exhaust_pa / 1e3),
        ),
        (
            "peak deceleration",
            format!("{:.2} m/s2", r.peak_deceleration_m_s2),
        ),
        ("supply air", format!("{:.4} g", r.supply_air_kg * 1e3)),
        (
            "precharge air",
            format!("{:.4} g", r.precharge_air_kg * 1e3),
        ),
        ("free air", format!("{:.3} NL", r.free_air_nl)),
        ("baseline air", opt(r.baseline_air_kg, 1e3, 4, "g")),
        ("savings", opt(r.savings, 100.0, 1, "%")),
        (
            "steps / RHS evaluations",
            format!("{} / {}", r.steps, r.rhs_evaluations),
        ),
    ];
    let mut out = String::new();
    for (k, v) in rows {
        out.push_str(&format!("{k:<26}{v}\n"));
    }
    out
}
