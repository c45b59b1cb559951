//! `recovol map`: the design map over a (p_PB, V_A) grid, every point judged by its steady
//! cycle (or one stroke: `--stroke-only`), as CSV, JSON or a short summary, with a progress
//! bar on stderr when stderr is a terminal.

use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use recovol_inverse::judge::Judge;
use recovol_inverse::studies::map::{self, DesignMap};
use recovol_model::config;
use recovol_model::cycle::CycleOutcome;

use crate::flags::{pairs, MapArgs};
use crate::output::{to_json, write_atomic};
use crate::InputError;

pub fn run(args: &MapArgs) -> anyhow::Result<ExitCode> {
    let params = config::load(&args.config, &pairs(&args.set))?;
    let input = |e: recovol_inverse::InverseError| -> anyhow::Error {
        if e.is_input_error() {
            InputError(e.into()).into()
        } else {
            e.into()
        }
    };
    let (precharge, volume) = (args.precharge, args.volume);
    let study = args.request().study(params).map_err(input)?;
    let total = precharge.n * volume.n;
    let started = Instant::now();
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(total as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg} [{bar:40}] {pos}/{len} points, {elapsed} (eta {eta})",
            )
            .expect("a valid progress template")
            .progress_chars("=> "),
        );
        bar.set_message("design map");
        bar
    });
    let tick = |_done: usize, _total: usize| {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let result = study.run(bar.as_ref().map(|_| &tick as map::Progress));
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let m = result.map_err(input)?;
    if recovol_model::cancel::requested() {
        // Ctrl-C: the points after it did not run; write nothing.
        anyhow::bail!("interrupted");
    }
    let elapsed = started.elapsed().as_secs_f64();
    if let Some(path) = &args.csv {
        let bytes = m.to_csv().context("cannot encode the map as CSV")?;
        write_atomic(path, &bytes)?;
    }
    if args.json {
        print!("{}", to_json(&m)?);
    } else {
        print!("{}", summary(args, &m, elapsed));
    }
    Ok(ExitCode::SUCCESS)
}

/// How many points are feasible and how many break each configured limit.
fn limits_line(m: &DesignMap) -> String {
    let feasible = m.points.iter().filter(|p| p.feasible == Some(true)).count();
    let done = match m.judged_by {
        Judge::Cycle => "stopped, returned home",
        Judge::Stroke => "stopped",
    };
    if m.limits_broken.is_empty() {
        return format!(
            "feasible ({done}; the config sets no [design.limits]): {feasible} of {} points\n",
            m.points.len()
        );
    }
    let broken: Vec<String> = m
        .limits_broken
        .iter()
        .map(|c| format!("{} {}", c.points, c.limit))
        .collect();
    format!(
        "feasible ({done}, every limit met): {feasible} of {} points; points breaking a limit: {}\n",
        m.points.len(),
        broken.join(", ")
    )
}

/// The human summary: what was mapped and how it was judged, the outcomes, the ranges over
/// the stopped points and the completed cycles, where the numbers are.
fn summary(args: &MapArgs, m: &DesignMap, elapsed_s: f64) -> String {
    let mut out = header(args, m);
    out.push_str(&outcomes_line(m));
    out.push_str(&limits_line(m));
    out.push_str(&stroke_ranges(m));
    out.push_str(&cycle_ranges(m));
    if let Some(e) = m.points.iter().find_map(|p| p.error.as_ref()) {
        out.push_str(&format!("first simulation error: {e}\n"));
    }
    match &args.csv {
        Some(path) => out.push_str(&format!(
            "wrote {} ({} rows)\n",
            path.display(),
            m.points.len()
        )),
        None => out.push_str("every point's numbers: --csv FILE or --json\n"),
    }
    out.push_str(&format!("{} points in {elapsed_s:.2} s\n", m.points.len()));
    out
}

/// The grid, what the points were judged by and the switching point.
fn header(args: &MapArgs, m: &DesignMap) -> String {
    let mut out = String::new();
    let (p, v) = (&m.precharge_pa, &m.volume_m3);
    let precharge = if m.precharge_is_input {
        format!("precharge {:.1}..{:.1} kPa", p.lo / 1e3, p.hi / 1e3)
    } else {
        format!("first precharge {:.1} kPa", p.lo / 1e3)
    };
    out.push_str(&format!(
        "design map of {}: {} x {} points, {precharge}, volume {:.2}..{:.2} cm3, mass {} kg\n",
        args.config.display(),
        p.n,
        v.n,
        v.lo * 1e6,
        v.hi * 1e6,
        m.mass_kg
    ));
    out.push_str(match (m.judged_by, m.precharge_is_input) {
        (Judge::Cycle, true) => {
            "judged by: the periodic steady cycle (forward stroke, dwell, return, dwell at \
             home; air per cycle)\n"
        }
        (Judge::Cycle, false) => {
            "judged by: the periodic steady cycle (forward stroke, dwell, return on the \
             recovered air, dwell at home; air per cycle): the precharge is what the brake \
             leaves, the first one only starts the iteration\n"
        }
        (Judge::Stroke, _) => {
            "judged by: one stroke from the configured state (--stroke-only: the precharge \
             an input, the return not counted)\n"
        }
    });
    match m.target_x_m {
        Some(t) => out.push_str(&format!(
            "switching point solved at each point for x_stop = {t:.4} m\n"
        )),
        None => out.push_str(&format!(
            "switching point: the config's recovery.switch_at = {:.4} m at every point\n",
            m.config_switch_at_m
        )),
    }
    out
}

/// How many points had each outcome (and, under the cycle, each cycle outcome).
fn outcomes_line(m: &DesignMap) -> String {
    let counts: Vec<String> = m
        .outcome_counts()
        .iter()
        .map(|(o, n)| format!("{n} {o}"))
        .collect();
    let cycles: Vec<String> = m
        .cycle_outcome_counts()
        .iter()
        .map(|(o, n)| match o {
            CycleOutcome::Stopped => format!("{n} completed"),
            _ => format!("{n} {}", cycle_outcome_name(*o)),
        })
        .collect();
    match m.judged_by {
        Judge::Cycle => format!(
            "outcomes: {} (forward stroke); cycles: {}\n",
            counts.join(", "),
            if cycles.is_empty() {
                "none ran".to_string()
            } else {
                cycles.join(", ")
            }
        ),
        Judge::Stroke => format!("outcomes: {}\n", counts.join(", ")),
    }
}

/// The smallest and largest value of `f` over `points` (where it has one).
fn span(points: &[&map::MapPoint], f: &dyn Fn(&map::MapPoint) -> Option<f64>) -> (f64, f64) {
    points
        .iter()
        .filter_map(|p| f(p))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        })
}

/// The ranges over the stopped points: x_stop, the air per stroke (one stroke), the stroke
/// time; nothing when none stopped.
fn stroke_ranges(m: &DesignMap) -> String {
    let stopped: Vec<_> = m.points.iter().filter(|p| p.outcome == "stopped").collect();
    let mut out = String::new();
    if stopped.is_empty() {
        return out;
    }
    let (a, b) = span(&stopped, &|p| p.x_stop_m);
    out.push_str(&format!("x_stop (stopped points): {a:.4}..{b:.4} m\n"));
    if m.judged_by == Judge::Stroke {
        let (a, b) = span(&stopped, &|p| p.free_air_nl);
        out.push_str(&format!(
            "air per stroke (stopped points): {a:.3}..{b:.3} NL\n"
        ));
    }
    let (a, b) = span(&stopped, &|p| p.stroke_time_s);
    out.push_str(&format!("stroke time (stopped points): {a:.3}..{b:.3} s\n"));
    out
}

/// The ranges over the completed cycles; nothing when none completed.
fn cycle_ranges(m: &DesignMap) -> String {
    let completed: Vec<_> = m
        .points
        .iter()
        .filter(|p| p.cycle_outcome == Some(CycleOutcome::Stopped))
        .collect();
    let mut out = String::new();
    if completed.is_empty() {
        return out;
    }
    let range = |f: &dyn Fn(&map::MapPoint) -> Option<f64>| span(&completed, f);
    let (a, b) = range(&|p| p.steady_precharge_pa);
    out.push_str(&format!(
        "steady precharge (completed cycles): {:.1}..{:.1} kPa\n",
        a / 1e3,
        b / 1e3
    ));
    let (a, b) = range(&|p| p.free_air_per_cycle_nl);
    out.push_str(&format!(
        "air per cycle (completed cycles): {a:.3}..{b:.3} NL\n"
    ));
    let (a, b) = range(&|p| p.cycle_savings);
    out.push_str(&format!(
        "cycle savings (completed cycles): {:.1}..{:.1} %\n",
        a * 100.0,
        b * 100.0
    ));
    let (a, b) = range(&|p| p.cycle_time_s);
    out.push_str(&format!(
        "cycle time (completed cycles): {a:.3}..{b:.3} s\n"
    ));
    let (a, b) = range(&|p| p.return_impact_velocity_m_s);
    out.push_str(&format!(
        "return impact velocity (completed cycles): {a:.3}..{b:.3} m/s\n"
    ));
    let (a, b) = range(&|p| p.cycles.map(|n| n as f64));
    out.push_str(&format!("cycles to the steady state: {a}..{b}\n"));
    out
}

/// A cycle outcome as the JSON and CSV name it.
fn cycle_outcome_name(o: CycleOutcome) -> String {
    serde_json::to_value(o)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}
