//! TOML config -> validated [`Params`] (SI, pressures absolute).
//!
//! Every physical value is either a TOML number, taken as SI, or a string with a unit
//! (`"32 mm"`, `"630 kPa"`, `"5 barg"`; see [`crate::units`]). `[ambient]` is read first, so a
//! gauge pressure anywhere adds the ambient pressure of the same file.
//!
//! The pipeline: parse the text to a `toml::Table`, apply the `--set KEY=VALUE` overrides on
//! that tree, then walk the one key table (`keys.rs`: name, unit, range, default, advice and
//! `Params` field of every key) section by section: a key the table does not know is an error
//! that names the key and its line; each value is converted to SI or takes its default. Then
//! [`Params::validate`] checks the ranges (from the same table) and the relations between
//! keys. [`Params::set_si`] (used by calibration and design optimisation) runs the same
//! validation, [`to_toml_string`] writes the table back, and [`edit_values`] edits a config's
//! own text (comments kept) with `toml_edit`.
//!
//! Keys (defaults in brackets):
//!
//! ```toml
//! [machine]     # mass, dry_friction, viscous_friction, seal_friction [0], load_force [0],
//!               # coordinate_offset [0]
//! [cylinder]    # bore, rod, stroke, dead_volume_work, dead_volume_exhaust,
//!               # initial_pressure_exhaust [ambient], rated_pressure ["10 barg"],
//!               # initial_state ["configured" | "steady-cycle"]
//! [supply]      # pressure, temperature [ambient temperature]
//! [ambient]     # pressure [101325 Pa], temperature [293.15 K]       (optional; absolute only)
//! [lines.supply], [lines.exhaust], [lines.recovery] [= lines.exhaust]
//!               # area + flow_coefficient (mu-f form), or
//!               # sonic_conductance + critical_ratio + exponent [0.5] (ISO 6358)
//! [recovery]    # volume, precharge, switch_at, precharge_source ["recovered" | "supply"],
//!               # connection ["orifice" | "paper-eq8"], valve_delay [0]
//! [gas]         # adiabatic_index [1.4], gas_constant [287.05]       (optional)
//! [heat]        # coefficient, wall_temperature [ambient]           (optional: absent = adiabatic)
//! [solver]      # rtol [1e-6], atol [1e-9], max_steps [100000], linear_band [1e-3],
//!               # max_time [1000 s]                                  (optional)
//! [cycle]       # dwell_stop [0 s], dwell_home [0.5 s],
//!               # return_switch_at [home: machine.coordinate_offset]  (optional)
//! [design]      # target_x, tolerance, precharge = [lo, hi], volume = [lo, hi], switch_at = [lo, hi],
//!               # return_switch_at = [lo, hi] (optional: absent, x_R is not a design variable)
//! [design.limits] # peak_pressure, peak_deceleration, stroke_time, must_hold [false],
//!               # cycle_time, return_impact_velocity                 (all optional)
//! [economics]   # cycles_per_hour, specific_energy (kWh/Nm3), energy_price (per kWh),
//!               # currency ["EUR"], hours_per_year [6000]            (optional)
//! [calibration] # "machine.dry_friction" = ["0 N", "400 N"], ...   (optional, order kept)
//! [calibration.fit] # data, data_sha256, keys, values, dof, covariance: the fit that
//!               # calibrated the config, as `calibrate --write-config` writes it (optional;
//!               # all six given together, SI numbers; checked in `fit.rs`)
//! ```
//!
//! Positions (`switch_at`, `cycle.return_switch_at`, `design.target_x`, the switch bounds) are
//! machine coordinates: `machine.coordinate_offset` + piston displacement (0 at the start,
//! `cylinder.stroke` at the end). The return switch x_R lies between home and the stop: within
//! the stroke, and not beyond `design.target_x` when there is a `[design]`.

mod edit;
mod error;
mod fit;
mod keys;
mod overrides;
mod parse;
#[cfg(test)]
mod tests;
mod validate;
mod write;

use std::path::Path;

use toml::Table;

use crate::params::Params;
use crate::units;

pub use edit::{
    edit_values, key_comments, written_unit, CalibrationNote, Comments, Edit, KeyComment, NewValue,
};
pub use error::{ConfigError, OutOfRange};
pub use fit::{edit_fit, fit_table_text};
pub use keys::{in_own_range, key_dim, param_keys};
pub use overrides::parse_override;
pub use write::to_toml_string;

/// The deepest nesting of arrays and inline tables a config may have. A config needs 2; a
/// "TOML bomb" of thousands of `[` would otherwise take the parser's stack.
pub const MAX_NESTING: usize = 32;

/// Refuse a text whose arrays and inline tables nest deeper than [`MAX_NESTING`], before the
/// TOML parser recurses into it. Brackets inside strings and comments do not count.
pub fn check_nesting(text: &str) -> Result<(), ConfigError> {
    let (mut depth, mut line) = (0usize, 1usize);
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\n' => line += 1,
            '#' => {
                for c in chars.by_ref() {
                    if c == '\n' {
                        line += 1;
                        break;
                    }
                }
            }
            '"' | '\'' => {
                // Multi-line strings (three quotes) end at three quotes; others at one, `\`
                // escaping in basic strings.
                let triple = chars.peek() == Some(&c) && {
                    let mut ahead = chars.clone();
                    ahead.next();
                    ahead.peek() == Some(&c)
                };
                if triple {
                    chars.next();
                    chars.next();
                }
                let mut run = 0;
                while let Some(d) = chars.next() {
                    if d == '\n' {
                        line += 1;
                    }
                    if d == '\\' && c == '"' {
                        chars.next();
                        run = 0;
                        continue;
                    }
                    run = if d == c { run + 1 } else { 0 };
                    if (triple && run == 3) || (!triple && run == 1) {
                        break;
                    }
                }
            }
            '[' | '{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Err(ConfigError::Syntax {
                        message: format!(
                            "arrays and inline tables nest more than {MAX_NESTING} deep at line \
                             {line}; allowed: at most {MAX_NESTING} levels"
                        ),
                    });
                }
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    Ok(())
}

/// Read a config file, apply `--set` overrides, parse and validate.
pub fn load(path: &Path, overrides: &[(String, String)]) -> Result<Params, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    parse_str(&text, overrides)
}

/// Parse a config text, apply `--set` overrides (`(key, value)` pairs), validate.
pub fn parse_str(text: &str, overrides: &[(String, String)]) -> Result<Params, ConfigError> {
    check_nesting(text)?;
    let mut tree: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Syntax {
            message: e.to_string().trim_end().to_string(),
        })?;
    let mut overridden = Vec::new();
    for (k, v) in overrides {
        overridden.push(overrides::apply_override(&mut tree, k, v)?);
    }
    let mut ctx = parse::Ctx {
        tree: &tree,
        lines: parse::line_index(text),
        overridden,
        ambient_pa: units::STANDARD_ATMOSPHERE_PA,
    };
    let params = ctx.build()?;
    params.validate().map_err(|e| ctx.enrich(e))?;
    Ok(params)
}
