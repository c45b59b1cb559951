//! `recovol optimize`: the design, as a short report or JSON.

use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::design::{DesignProblem, DesignResult, Optimizer, Payload, StopCoordinates};
use recovol_model::units::{parse_quantity, Dim};
use recovol_model::{config, Params};

use crate::flags::{DesignArgs, OptimizeArgs};
use crate::output::to_json;
use crate::simulate::parse_overrides;
use crate::InputError;

pub fn run(args: &OptimizeArgs) -> anyhow::Result<ExitCode> {
    let d = &args.design;
    let params = config::load(&args.config, &parse_overrides(&d.set)?)?;
    let payload = d.payload(&params)?;
    let mut problem = DesignProblem::new(params, payload)?;
    if let Some(x) = d.target_x_m()? {
        problem = problem.with_target(x)?;
    }
    let optimizer = d.optimizer()?;
    let result = optimizer
        .optimize(&problem)
        .with_context(|| format!("optimising {}", args.config.display()))?;
    if args.json {
        print!("{}", to_json(&result)?);
    } else {
        print!("{}", report(&result));
    }
    Ok(ExitCode::SUCCESS)
}

impl DesignArgs {
    /// `--payload`, or the config's machine.mass.
    pub fn payload(&self, params: &Params) -> anyhow::Result<Payload> {
        match &self.payload {
            Some(text) => parse_payload(text),
            None => Ok(Payload::Single(params.machine.mass_kg)),
        }
    }

    /// `--target-x` in metres, when given.
    pub fn target_x_m(&self) -> anyhow::Result<Option<f64>> {
        self.target_x
            .as_deref()
            .map(|t| parse_number_or(t, Dim::Length, "--target-x"))
            .transpose()
    }

    /// The optimiser with `--grid` and `--starts`.
    pub fn optimizer(&self) -> anyhow::Result<Optimizer> {
        Ok(Optimizer::default()
            .with_grid(self.grid)
            .map_err(|e| InputError(e.into()))?
            .with_starts(self.starts)
            .map_err(|e| InputError(e.into()))?)
    }
}

/// A bare number in SI units, or a string with a unit.
pub fn parse_number_or(text: &str, dim: Dim, flag: &str) -> anyhow::Result<f64> {
    let t = text.trim();
    if let Ok(v) = t.parse::<f64>() {
        if v.is_finite() {
            return Ok(v);
        }
    }
    parse_quantity(t, dim, recovol_model::units::STANDARD_ATMOSPHERE_PA)
        .map_err(|e| InputError(anyhow::anyhow!("{flag} {text:?}: {e}")).into())
}

/// `34kg` or `30kg..38kg` (a bare number is kg).
pub fn parse_payload(text: &str) -> anyhow::Result<Payload> {
    match text.split_once("..") {
        Some((lo, hi)) => Ok(Payload::Range {
            lo: parse_number_or(lo, Dim::Mass, "--payload")?,
            hi: parse_number_or(hi, Dim::Mass, "--payload")?,
        }),
        None => Ok(Payload::Single(parse_number_or(
            text,
            Dim::Mass,
            "--payload",
        )?)),
    }
}

fn report(r: &DesignResult) -> String {
    let mut out = String::new();
    let s = &r.settings;
    out.push_str(&format!(
        "design for x_stop = {:.4} m (tolerance {:.1} mm), payload {}\n",
        r.target_x_m,
        r.tolerance_m * 1e3,
        match r.payloads_kg.as_slice() {
            [m] => format!("{m} kg"),
            ms => format!(
                "{} kg..{} kg ({} points)",
                ms[0],
                ms[ms.len() - 1],
                ms.len()
            ),
        }
    ));
    if !r.within_tolerance {
        out.push_str(&format!(
            "WARNING: no design holds x_stop within +/-{:.1} mm over the payload range; this is \
             the design with the smallest spread (see the tolerance line below)\n",
            r.tolerance_m * 1e3
        ));
    }
    out.push_str(&format!(
        "  precharge p_PB     {:.1} kPa\n",
        s.precharge_pa / 1e3
    ));
    out.push_str(&format!(
        "  volume V_A         {:.2} cm3\n",
        s.volume_m3 * 1e6
    ));
    out.push_str(&format!("  switch at x_SP     {:.4} m\n", s.switch_at_m));
    match &r.x_stop_m {
        StopCoordinates::One(x) => out.push_str(&format!("  x_stop             {x:.6} m\n")),
        StopCoordinates::Each(xs) => {
            for (m, x) in r.payloads_kg.iter().zip(xs) {
                out.push_str(&format!("  x_stop at {m:>6.2} kg {x:.6} m\n"));
            }
        }
    }
    out.push_str(&format!(
        "air per stroke: supply {:.4} g + precharge {:.4} g = {:.3} NL; baseline {:.4} g; savings {:.1} %\n",
        r.supply_air_kg * 1e3,
        r.precharge_air_kg * 1e3,
        r.free_air_nl,
        r.baseline_air_kg * 1e3,
        r.savings * 100.0
    ));
    if !r.limits.is_empty() {
        out.push_str("limits (worst over the payloads):\n");
        for l in &r.limits {
            out.push_str(&format!(
                "  {:<18} {:>12.4} {} of {:.4} {} (margin {:.1} %)\n",
                l.name,
                l.value,
                l.unit,
                l.limit,
                l.unit,
                l.margin * 100.0
            ));
        }
    }
    if r.binding.is_empty() {
        out.push_str("binding: none\n");
    } else {
        out.push_str("binding:\n");
        for b in &r.binding {
            let saving = match b.marginal_saving_kg {
                Some(kg) => format!(
                    "relaxing it by {:.4} {} saves {:.4} g per stroke",
                    b.relaxed_by,
                    b.unit,
                    kg * 1e3
                ),
                None => "cannot be relaxed physically".to_string(),
            };
            out.push_str(&format!(
                "  {} {} = {:.4} {}: {saving}\n",
                b.kind, b.name, b.value, b.unit
            ));
        }
    }
    out.push_str(&format!(
        "{} simulations in {:.3} s\n",
        r.simulations, r.wall_time_s
    ));
    out
}
