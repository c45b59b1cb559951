//! TOML config -> validated [`Params`] (SI, pressures absolute).
//!
//! Every physical value is either a TOML number, taken as SI, or a string with a unit
//! (`"32 mm"`, `"630 kPa"`, `"5 barg"`; see [`crate::units`]). `[ambient]` is read first, so a
//! gauge pressure anywhere adds the ambient pressure of the same file.
//!
//! The pipeline: parse the text to a `toml::Table`, apply the `--set KEY=VALUE` overrides on
//! that tree, deserialise each table into a raw struct (`deny_unknown_fields`: a misspelt key
//! is an error that names the key and its line), convert the values to SI with defaults, then
//! run [`Params::validate`], the one place where ranges are checked. [`Params::set_si`] (used
//! by calibration and design optimisation) runs the same validation.
//!
//! Keys (defaults in brackets):
//!
//! ```toml
//! [machine]     # mass, dry_friction, viscous_friction, load_force [0], coordinate_offset [0]
//! [cylinder]    # bore, rod, stroke, dead_volume_work, dead_volume_exhaust,
//!               # initial_pressure_exhaust [ambient], rated_pressure ["10 barg"]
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
//! [design]      # target_x, tolerance, precharge = [lo, hi], volume = [lo, hi], switch_at = [lo, hi]
//! [design.limits] # peak_pressure, peak_deceleration, stroke_time, must_hold [false] (all optional)
//! [economics]   # cycles_per_hour, specific_energy (kWh/Nm3), energy_price (per kWh),
//!               # currency ["EUR"], hours_per_year [6000]            (optional)
//! [calibration] # "machine.dry_friction" = ["0 N", "400 N"], ...   (optional, order kept)
//! ```
//!
//! Positions (`switch_at`, `design.target_x`, the switch bounds) are machine coordinates:
//! `machine.coordinate_offset` + piston displacement (0 at the start, `cylinder.stroke` at the end).

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::Deserialize;
use toml::{Table, Value};

use crate::orifice::Orifice;
use crate::params::{
    Bounds, Calibration, Connection, Cylinder, Design, Economics, Gas, Heat, Limits, Lines,
    Machine, Params, PrechargeSource, Recovery, Reservoir, Solver,
};
use crate::units::{self, format_value, Dim, UnitError};

// ------------------------------------------------------------------------------------------
// Errors
// ------------------------------------------------------------------------------------------

/// Why a config was refused. Every message names the key path; most say what to write instead.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file `{}`: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("the config is not valid TOML: {message}")]
    Syntax { message: String },
    #[error("bad --set `{text}`: {reason}")]
    BadOverride { text: String, reason: String },
    #[error("unknown key `{key}`{location}: {advice}")]
    UnknownKey {
        key: String,
        location: String,
        advice: String,
    },
    #[error("missing required key `{key}`: {advice}")]
    MissingKey { key: String, advice: String },
    #[error("`{key}` = {written}{location}: {error}")]
    Unit {
        key: String,
        written: String,
        location: String,
        error: UnitError,
    },
    #[error("`{key}`{}{location}: {advice}", written.as_ref().map(|w| format!(" = {w}")).unwrap_or_default())]
    Invalid {
        key: String,
        written: Option<String>,
        location: String,
        advice: String,
    },
    #[error("{0}")]
    OutOfRange(Box<OutOfRange>),
    #[error("`{key}` {which} bound {value}{location} is not allowed: {inner}")]
    Bound {
        key: String,
        /// "lower" or "upper".
        which: &'static str,
        value: String,
        location: String,
        inner: Box<ConfigError>,
    },
    #[error("unknown parameter key `{key}`: {advice}")]
    UnknownParam { key: String, advice: String },
    #[error("`{key}` does not apply to this config: {reason}")]
    NotApplicable { key: String, reason: String },
}

impl ConfigError {
    /// The key path the error is about, where it has one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } | ConfigError::Syntax { .. } => None,
            ConfigError::BadOverride { text, .. } => Some(text),
            ConfigError::UnknownKey { key, .. }
            | ConfigError::MissingKey { key, .. }
            | ConfigError::Unit { key, .. }
            | ConfigError::Invalid { key, .. }
            | ConfigError::Bound { key, .. }
            | ConfigError::UnknownParam { key, .. }
            | ConfigError::NotApplicable { key, .. } => Some(key),
            ConfigError::OutOfRange(o) => Some(&o.key),
        }
    }
}

/// A value outside its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct OutOfRange {
    pub key: String,
    /// The value as the config wrote it (None when it came from `set_si` or a default).
    pub written: Option<String>,
    /// " (line 12)", " (from --set)", " (default)" or "".
    pub location: String,
    pub value_si: f64,
    pub dim: Dim,
    /// The allowed range, with units ("(0, 1]", "<= cylinder.rated_pressure (1101325 Pa)").
    pub allowed: String,
    pub advice: String,
}

impl fmt::Display for OutOfRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let value = format_value(self.value_si, self.dim);
        match &self.written {
            // A bare TOML number is SI already: no need to repeat it.
            Some(w) if w.parse::<f64>() == Ok(self.value_si) && self.dim.si_unit().is_empty() => {
                write!(f, "`{}` = {w}{}", self.key, self.location)?
            }
            Some(w) => write!(f, "`{}` = {w}{} (= {value})", self.key, self.location)?,
            None => write!(f, "`{}` = {value}{}", self.key, self.location)?,
        }
        write!(f, " is out of range: allowed {}", self.allowed)?;
        let mut advice = self.advice.chars();
        if let Some(first) = advice.next() {
            write!(f, ". {}{}", first.to_uppercase(), advice.as_str())?;
        }
        Ok(())
    }
}

// ------------------------------------------------------------------------------------------
// Parameter keys: dimension and intrinsic range of every numeric key
// ------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
struct Range {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

const INF: f64 = f64::INFINITY;
const ANY: Range = Range {
    lo: -INF,
    lo_open: true,
    hi: INF,
    hi_open: true,
};
const POS: Range = Range {
    lo: 0.0,
    lo_open: true,
    hi: INF,
    hi_open: true,
};
const NONNEG: Range = Range {
    lo: 0.0,
    lo_open: false,
    hi: INF,
    hi_open: true,
};
const fn range(lo: f64, lo_open: bool, hi: f64, hi_open: bool) -> Range {
    Range {
        lo,
        lo_open,
        hi,
        hi_open,
    }
}

impl Range {
    fn contains(&self, x: f64) -> bool {
        x.is_finite()
            && (if self.lo_open {
                x > self.lo
            } else {
                x >= self.lo
            })
            && (if self.hi_open {
                x < self.hi
            } else {
                x <= self.hi
            })
    }

    fn show(&self, dim: Dim) -> String {
        let n = units::format_number;
        let unit = match dim.si_unit() {
            "" => String::new(),
            u => format!(" {u}"),
        };
        match (self.lo.is_finite(), self.hi.is_finite()) {
            (false, false) => "any finite value".to_string(),
            (true, false) => {
                format!(
                    "{} {}{unit}",
                    if self.lo_open { ">" } else { ">=" },
                    n(self.lo)
                )
            }
            (false, true) => {
                format!(
                    "{} {}{unit}",
                    if self.hi_open { "<" } else { "<=" },
                    n(self.hi)
                )
            }
            (true, true) => format!(
                "{}{}, {}{}{unit}",
                if self.lo_open { "(" } else { "[" },
                n(self.lo),
                n(self.hi),
                if self.hi_open { ")" } else { "]" }
            ),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    Plant,
    Design,
    Economics,
}

struct Spec {
    key: &'static str,
    dim: Dim,
    range: Range,
    part: Part,
    advice: &'static str,
}

const P_ADV: &str = "pressures are absolute and must be positive; write a gauge pressure with a gauge unit such as \"5 barg\"";
const T_ADV: &str = "temperatures are absolute and must be positive: write Celsius as \"20 degC\"";
const DEAD_ADV: &str = "a zero dead volume makes the chamber vanish at the end of the stroke (its pressure rate becomes infinite): give the volume of the port and the tubing up to the valve, typically a few cm3";
const MU_ADV: &str =
    "the flow coefficient mu is a fraction of the area: 0.2-0.8 for a real line, at most 1";
const B_ADV: &str = "the ISO 6358 critical pressure ratio b lies in [0, 1) (0.528 for an ideal nozzle; catalogues give 0.2-0.5)";

macro_rules! line_specs {
    ($($line:literal),*) => {
        [$(
            Spec { key: concat!("lines.", $line, ".area"), dim: Dim::Area, range: POS, part: Part::Plant,
                   advice: "the line's effective area must be positive, e.g. \"78.5 mm2\"" },
            Spec { key: concat!("lines.", $line, ".flow_coefficient"), dim: Dim::Dimensionless,
                   range: range(0.0, true, 1.0, false), part: Part::Plant, advice: MU_ADV },
            Spec { key: concat!("lines.", $line, ".sonic_conductance"), dim: Dim::SonicConductance,
                   range: POS, part: Part::Plant,
                   advice: "the sonic conductance C must be positive, e.g. \"0.5 dm3/(s*bar)\"" },
            Spec { key: concat!("lines.", $line, ".critical_ratio"), dim: Dim::Dimensionless,
                   range: range(0.0, false, 1.0, true), part: Part::Plant, advice: B_ADV },
            Spec { key: concat!("lines.", $line, ".exponent"), dim: Dim::Dimensionless, range: POS,
                   part: Part::Plant, advice: "the ISO 6358 subsonic exponent m must be positive (0.5 by default)" },
        )*]
    };
}

static LINE_SPECS: [Spec; 15] = line_specs!("supply", "exhaust", "recovery");

static SPECS: &[Spec] = &[
    Spec {
        key: "machine.mass",
        dim: Dim::Mass,
        range: range(0.0, true, 1e5, false),
        part: Part::Plant,
        advice: "give the reduced moving mass of the table, e.g. \"34 kg\" (at most 100 t)",
    },
    Spec {
        key: "machine.dry_friction",
        dim: Dim::Force,
        range: range(0.0, false, 1e6, false),
        part: Part::Plant,
        advice: "friction cannot be negative: use 0 for none (at most 1 MN)",
    },
    Spec {
        key: "machine.viscous_friction",
        dim: Dim::ViscousFriction,
        range: range(0.0, false, 1e6, false),
        part: Part::Plant,
        advice: "friction cannot be negative: use 0 for none (at most 1e6 N s/m)",
    },
    Spec {
        key: "machine.load_force",
        dim: Dim::Force,
        range: ANY,
        part: Part::Plant,
        advice: "",
    },
    Spec {
        key: "machine.coordinate_offset",
        dim: Dim::Length,
        range: ANY,
        part: Part::Plant,
        advice: "",
    },
    Spec {
        key: "cylinder.bore",
        dim: Dim::Length,
        range: range(0.0, true, 2.0, false),
        part: Part::Plant,
        advice: "the bore (piston diameter) must be positive, e.g. \"32 mm\" (at most 2 m)",
    },
    Spec {
        key: "cylinder.rod",
        dim: Dim::Length,
        range: NONNEG,
        part: Part::Plant,
        advice: "the rod diameter must be >= 0 (0 for a rodless cylinder) and smaller than the bore",
    },
    Spec {
        key: "cylinder.stroke",
        dim: Dim::Length,
        range: range(0.0, true, 20.0, false),
        part: Part::Plant,
        advice: "the stroke must be positive, e.g. \"500 mm\" (at most 20 m)",
    },
    Spec {
        key: "cylinder.dead_volume_work",
        dim: Dim::Volume,
        range: range(0.0, true, 1.0, false),
        part: Part::Plant,
        advice: DEAD_ADV,
    },
    Spec {
        key: "cylinder.dead_volume_exhaust",
        dim: Dim::Volume,
        range: range(0.0, true, 1.0, false),
        part: Part::Plant,
        advice: DEAD_ADV,
    },
    Spec {
        key: "cylinder.initial_pressure_exhaust",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Plant,
        advice: P_ADV,
    },
    Spec {
        key: "cylinder.rated_pressure",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Plant,
        advice: P_ADV,
    },
    Spec {
        key: "supply.pressure",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Plant,
        advice: P_ADV,
    },
    Spec {
        key: "supply.temperature",
        dim: Dim::Temperature,
        range: POS,
        part: Part::Plant,
        advice: T_ADV,
    },
    Spec {
        key: "ambient.pressure",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Plant,
        advice: "the ambient pressure is absolute, 101325 Pa at sea level",
    },
    Spec {
        key: "ambient.temperature",
        dim: Dim::Temperature,
        range: POS,
        part: Part::Plant,
        advice: T_ADV,
    },
    Spec {
        key: "recovery.volume",
        dim: Dim::Volume,
        range: range(0.0, true, 10.0, false),
        part: Part::Plant,
        advice: "the additional volume must be positive, e.g. \"42 cm3\"",
    },
    Spec {
        key: "recovery.precharge",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Plant,
        advice: P_ADV,
    },
    Spec {
        key: "recovery.switch_at",
        dim: Dim::Length,
        range: ANY,
        part: Part::Plant,
        advice: "",
    },
    Spec {
        key: "recovery.valve_delay",
        dim: Dim::Time,
        range: NONNEG,
        part: Part::Plant,
        advice: "a valve delay cannot be negative: use 0 for an ideal valve",
    },
    Spec {
        key: "gas.adiabatic_index",
        dim: Dim::Dimensionless,
        range: range(1.0, true, 2.0, true),
        part: Part::Plant,
        advice: "k is 1.4 for air; an ideal gas has 1 < k < 2",
    },
    Spec {
        key: "gas.gas_constant",
        dim: Dim::GasConstant,
        range: POS,
        part: Part::Plant,
        advice: "R is 287.05 J/(kg K) for air",
    },
    Spec {
        key: "heat.coefficient",
        dim: Dim::HeatTransfer,
        range: NONNEG,
        part: Part::Plant,
        advice: "a heat transfer coefficient cannot be negative: leave out [heat] for adiabatic chambers",
    },
    Spec {
        key: "heat.wall_temperature",
        dim: Dim::Temperature,
        range: POS,
        part: Part::Plant,
        advice: T_ADV,
    },
    Spec {
        key: "solver.rtol",
        dim: Dim::Dimensionless,
        range: range(0.0, true, 0.1, false),
        part: Part::Plant,
        advice: "the relative tolerance lies in (0, 0.1]; the default is 1e-6",
    },
    Spec {
        key: "solver.atol",
        dim: Dim::Dimensionless,
        range: POS,
        part: Part::Plant,
        advice: "the absolute tolerance must be positive; the default is 1e-9",
    },
    Spec {
        key: "solver.max_steps",
        dim: Dim::Dimensionless,
        range: range(1.0, false, INF, true),
        part: Part::Plant,
        advice: "the step budget is a whole number >= 1; the default is 100000",
    },
    Spec {
        key: "solver.linear_band",
        dim: Dim::Dimensionless,
        range: range(0.0, true, 0.1, true),
        part: Part::Plant,
        advice: "the linearised band below sigma = 1 lies in (0, 0.1); the default is 1e-3",
    },
    Spec {
        key: "solver.max_time",
        dim: Dim::Time,
        range: POS,
        part: Part::Plant,
        advice: "the longest simulated time of one stroke must be positive; the default is 10 s",
    },
    Spec {
        key: "design.target_x",
        dim: Dim::Length,
        range: ANY,
        part: Part::Design,
        advice: "",
    },
    Spec {
        key: "design.tolerance",
        dim: Dim::Length,
        range: POS,
        part: Part::Design,
        advice: "the tolerance on the stop coordinate must be positive, e.g. \"2 mm\"",
    },
    Spec {
        key: "design.limits.peak_pressure",
        dim: Dim::Pressure,
        range: POS,
        part: Part::Design,
        advice: P_ADV,
    },
    Spec {
        key: "design.limits.peak_deceleration",
        dim: Dim::Acceleration,
        range: POS,
        part: Part::Design,
        advice: "a deceleration limit is a positive magnitude, e.g. \"5 g\"",
    },
    Spec {
        key: "design.limits.stroke_time",
        dim: Dim::Time,
        range: POS,
        part: Part::Design,
        advice: "a stroke time limit must be positive",
    },
    Spec {
        key: "economics.cycles_per_hour",
        dim: Dim::Dimensionless,
        range: POS,
        part: Part::Economics,
        advice: "give the strokes per hour as a positive number",
    },
    Spec {
        key: "economics.specific_energy",
        dim: Dim::SpecificEnergy,
        range: POS,
        part: Part::Economics,
        advice: "a compressor needs roughly 0.1-0.15 kWh per normal m3 at 7 bar",
    },
    Spec {
        key: "economics.energy_price",
        dim: Dim::Dimensionless,
        range: NONNEG,
        part: Part::Economics,
        advice: "the price per kWh cannot be negative",
    },
    Spec {
        key: "economics.hours_per_year",
        dim: Dim::Dimensionless,
        range: range(0.0, true, 8784.0, false),
        part: Part::Economics,
        advice: "a year has at most 8784 hours",
    },
];

fn specs() -> impl Iterator<Item = &'static Spec> {
    SPECS.iter().chain(LINE_SPECS.iter())
}

fn spec(key: &str) -> Option<&'static Spec> {
    specs().find(|s| s.key == key)
}

/// The dimension of a numeric parameter key (`"recovery.volume"` -> `Dim::Volume`), for CSV
/// column headers and calibration bounds; None for keys that are not numeric parameters.
pub fn key_dim(key: &str) -> Option<Dim> {
    spec(key).map(|s| s.dim)
}

/// Every numeric parameter key that [`Params::get_si`] / [`Params::set_si`] know.
pub fn param_keys() -> Vec<&'static str> {
    specs().map(|s| s.key).collect()
}

fn unknown_param(key: &str) -> ConfigError {
    let last = key.rsplit('.').next().unwrap_or(key);
    let similar: Vec<&str> = specs()
        .map(|s| s.key)
        .filter(|k| k.rsplit('.').next() == Some(last))
        .collect();
    let advice = if similar.is_empty() {
        format!("the parameter keys are: {}", param_keys().join(", "))
    } else {
        format!("did you mean {}?", similar.join(" or "))
    };
    ConfigError::UnknownParam {
        key: key.to_string(),
        advice,
    }
}

fn out_of_range(key: &str, value: f64, allowed: String, advice: &str) -> ConfigError {
    let dim = key_dim(key).unwrap_or(Dim::Dimensionless);
    ConfigError::OutOfRange(Box::new(OutOfRange {
        key: key.to_string(),
        written: None,
        location: String::new(),
        value_si: value,
        dim,
        allowed,
        advice: advice.to_string(),
    }))
}

fn check_spec(s: &Spec, value: f64) -> Result<(), ConfigError> {
    if s.range.contains(value) {
        Ok(())
    } else {
        Err(out_of_range(s.key, value, s.range.show(s.dim), s.advice))
    }
}

fn not_applicable(key: &str, reason: impl Into<String>) -> ConfigError {
    ConfigError::NotApplicable {
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// `solver.max_steps` from an f64: a whole, non-negative number (`validate` checks >= 1).
fn to_steps(key: &str, value: f64) -> Result<usize, ConfigError> {
    if value.is_finite() && value >= 0.0 && value.fract() == 0.0 && value <= 1e15 {
        Ok(value as usize)
    } else {
        Err(out_of_range(
            key,
            value,
            "a whole number >= 1".to_string(),
            "the step budget counts integrator steps; the default is 100000",
        ))
    }
}

// Field access by key, generated once for `&` and `&mut`.
macro_rules! slot_fn {
    ($name:ident $(, $m:tt)?) => {
        fn $name<'a>(p: &'a $($m)? Params, key: &str) -> Result<&'a $($m)? f64, ConfigError> {
            if spec(key).is_none() || key == "solver.max_steps" {
                return Err(unknown_param(key));
            }
            if let Some(rest) = key.strip_prefix("lines.") {
                let (line, field) = rest.split_once('.').ok_or_else(|| unknown_param(key))?;
                let o = match line {
                    "supply" => &$($m)? p.lines.supply,
                    "exhaust" => &$($m)? p.lines.exhaust,
                    "recovery" => &$($m)? p.lines.recovery,
                    _ => return Err(unknown_param(key)),
                };
                return match (o, field) {
                    (Orifice::MuF { area_m2, .. }, "area") => Ok(area_m2),
                    (Orifice::MuF { flow_coefficient, .. }, "flow_coefficient") => Ok(flow_coefficient),
                    (Orifice::Iso6358 { sonic_conductance_m3_s_pa, .. }, "sonic_conductance") => {
                        Ok(sonic_conductance_m3_s_pa)
                    }
                    (Orifice::Iso6358 { critical_ratio, .. }, "critical_ratio") => Ok(critical_ratio),
                    (Orifice::Iso6358 { exponent, .. }, "exponent") => Ok(exponent),
                    (Orifice::MuF { .. }, _) => Err(not_applicable(
                        key,
                        format!("lines.{line} is given in the mu-f form (area, flow_coefficient)"),
                    )),
                    (Orifice::Iso6358 { .. }, _) => Err(not_applicable(
                        key,
                        format!(
                            "lines.{line} is given in the ISO 6358 form (sonic_conductance, critical_ratio, exponent)"
                        ),
                    )),
                };
            }
            Ok(match key {
                "machine.mass" => &$($m)? p.machine.mass_kg,
                "machine.dry_friction" => &$($m)? p.machine.dry_friction_n,
                "machine.viscous_friction" => &$($m)? p.machine.viscous_friction_n_s_m,
                "machine.load_force" => &$($m)? p.machine.load_force_n,
                "machine.coordinate_offset" => &$($m)? p.machine.coordinate_offset_m,
                "cylinder.bore" => &$($m)? p.cylinder.bore_m,
                "cylinder.rod" => &$($m)? p.cylinder.rod_m,
                "cylinder.stroke" => &$($m)? p.cylinder.stroke_m,
                "cylinder.dead_volume_work" => &$($m)? p.cylinder.dead_volume_work_m3,
                "cylinder.dead_volume_exhaust" => &$($m)? p.cylinder.dead_volume_exhaust_m3,
                "cylinder.initial_pressure_exhaust" => &$($m)? p.cylinder.initial_pressure_exhaust_pa,
                "cylinder.rated_pressure" => &$($m)? p.cylinder.rated_pressure_pa,
                "supply.pressure" => &$($m)? p.supply.pressure_pa,
                "supply.temperature" => &$($m)? p.supply.temperature_k,
                "ambient.pressure" => &$($m)? p.ambient.pressure_pa,
                "ambient.temperature" => &$($m)? p.ambient.temperature_k,
                "recovery.volume" => &$($m)? p.recovery.volume_m3,
                "recovery.precharge" => &$($m)? p.recovery.precharge_pa,
                "recovery.switch_at" => &$($m)? p.recovery.switch_at_m,
                "recovery.valve_delay" => &$($m)? p.recovery.valve_delay_s,
                "gas.adiabatic_index" => &$($m)? p.gas.adiabatic_index,
                "gas.gas_constant" => &$($m)? p.gas.gas_constant_j_kg_k,
                "solver.rtol" => &$($m)? p.solver.rtol,
                "solver.atol" => &$($m)? p.solver.atol,
                "solver.linear_band" => &$($m)? p.solver.linear_band,
                "solver.max_time" => &$($m)? p.solver.max_time_s,
                k if k.starts_with("heat.") => {
                    let h = match &$($m)? p.heat {
                        Some(h) => h,
                        None => return Err(not_applicable(k, "the config has no [heat] table (adiabatic chambers)")),
                    };
                    match k {
                        "heat.coefficient" => &$($m)? h.coefficient_w_m2_k,
                        _ => &$($m)? h.wall_temperature_k,
                    }
                }
                k if k.starts_with("design.") => {
                    let d = match &$($m)? p.design {
                        Some(d) => d,
                        None => return Err(not_applicable(k, "the config has no [design] table")),
                    };
                    let limit = match k {
                        "design.target_x" => return Ok(&$($m)? d.target_x_m),
                        "design.tolerance" => return Ok(&$($m)? d.tolerance_m),
                        "design.limits.peak_pressure" => &$($m)? d.limits.peak_pressure_pa,
                        "design.limits.peak_deceleration" => &$($m)? d.limits.peak_deceleration_m_s2,
                        _ => &$($m)? d.limits.stroke_time_s,
                    };
                    match limit {
                        Some(x) => x,
                        None => return Err(not_applicable(k, "[design.limits] does not set this limit")),
                    }
                }
                k if k.starts_with("economics.") => {
                    let e = match &$($m)? p.economics {
                        Some(e) => e,
                        None => return Err(not_applicable(k, "the config has no [economics] table")),
                    };
                    match k {
                        "economics.cycles_per_hour" => &$($m)? e.cycles_per_hour,
                        "economics.specific_energy" => &$($m)? e.specific_energy_kwh_nm3,
                        "economics.energy_price" => &$($m)? e.energy_price_per_kwh,
                        _ => &$($m)? e.hours_per_year,
                    }
                }
                _ => return Err(unknown_param(key)),
            })
        }
    };
}
slot_fn!(slot);
slot_fn!(slot_mut, mut);

impl Params {
    /// The value of a numeric parameter key, SI (pressures absolute). Errors name unknown keys
    /// and keys that do not apply (an ISO 6358 field of a mu-f line, `heat.*` without `[heat]`).
    pub fn get_si(&self, key: &str) -> Result<f64, ConfigError> {
        if key == "solver.max_steps" {
            return Ok(self.solver.max_steps as f64);
        }
        slot(self, key).copied()
    }

    /// Set a numeric parameter key to an SI value, then run [`Params::validate`]; on error the
    /// parameters are left as they were.
    ///
    /// Gauge pressures were resolved at load time: changing `ambient.pressure` moves no other
    /// pressure. While `lines.recovery` equals `lines.exhaust` (the default: the rod-side port
    /// serves both), setting a `lines.exhaust.*` key sets the recovery line too; set
    /// `lines.recovery.*` afterwards to make them differ.
    pub fn set_si(&mut self, key: &str, value: f64) -> Result<(), ConfigError> {
        let old = self.get_si(key)?;
        let old_recovery = self.lines.recovery;
        self.set_unchecked(key, value)?;
        if let Err(e) = self.validate() {
            // Restoring the value that was there a moment ago cannot fail.
            let _ = self.set_unchecked(key, old);
            self.lines.recovery = old_recovery;
            return Err(e);
        }
        Ok(())
    }

    fn set_unchecked(&mut self, key: &str, value: f64) -> Result<(), ConfigError> {
        if key == "solver.max_steps" {
            self.solver.max_steps = to_steps(key, value)?;
            return Ok(());
        }
        let couple = key.starts_with("lines.exhaust.") && self.lines.recovery == self.lines.exhaust;
        *slot_mut(self, key)? = value;
        if couple {
            self.lines.recovery = self.lines.exhaust;
        }
        Ok(())
    }

    /// The plant parts only (design, economics and calibration dropped): for checking a bound.
    fn plant_only(&self) -> Params {
        Params {
            machine: self.machine.clone(),
            cylinder: self.cylinder.clone(),
            supply: self.supply,
            ambient: self.ambient,
            lines: self.lines.clone(),
            recovery: self.recovery.clone(),
            gas: self.gas,
            heat: self.heat.clone(),
            solver: self.solver.clone(),
            design: None,
            economics: None,
            calibration: None,
        }
    }

    fn check_part(&self, part: Part) -> Result<(), ConfigError> {
        for s in specs().filter(|s| s.part == part) {
            match self.get_si(s.key) {
                Ok(v) => check_spec(s, v)?,
                Err(ConfigError::NotApplicable { .. }) => continue,
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// The plant's checks: every key's own range, then the checks that relate keys.
    fn validate_plant(&self) -> Result<(), ConfigError> {
        self.check_part(Part::Plant)?;
        let c = &self.cylinder;
        if c.rod_m >= c.bore_m {
            return Err(out_of_range(
                "cylinder.rod",
                c.rod_m,
                format!("[0, cylinder.bore = {})", format_value(c.bore_m, Dim::Length)),
                "the rod must be thinner than the bore: check that both are diameters in the same unit",
            ));
        }
        let rated = c.rated_pressure_pa;
        for (key, p) in [
            ("supply.pressure", self.supply.pressure_pa),
            ("recovery.precharge", self.recovery.precharge_pa),
            (
                "cylinder.initial_pressure_exhaust",
                c.initial_pressure_exhaust_pa,
            ),
        ] {
            if p > rated {
                return Err(out_of_range(
                    key,
                    p,
                    format!(
                        "<= cylinder.rated_pressure ({})",
                        format_value(rated, Dim::Pressure)
                    ),
                    "lower it, or raise cylinder.rated_pressure (default \"10 barg\") if the cylinder is rated for more",
                ));
            }
        }
        let (lo, hi) = self.stroke_span();
        let x = self.recovery.switch_at_m;
        if !(lo..=hi).contains(&x) {
            return Err(out_of_range(
                "recovery.switch_at",
                x,
                self.stroke_range_text(),
                "the valves must switch within the stroke; positions are machine coordinates (machine.coordinate_offset + piston travel)",
            ));
        }
        if self.recovery.precharge_source == PrechargeSource::Supply
            && self.recovery.precharge_pa > self.supply.pressure_pa
        {
            return Err(out_of_range(
                "recovery.precharge",
                self.recovery.precharge_pa,
                format!(
                    "<= supply.pressure ({}) with precharge_source = \"supply\"",
                    format_value(self.supply.pressure_pa, Dim::Pressure)
                ),
                "the supply cannot fill the volume above its own pressure: lower the precharge, or use precharge_source = \"recovered\"",
            ));
        }
        Ok(())
    }

    /// [offset, offset + stroke], machine coordinates.
    fn stroke_span(&self) -> (f64, f64) {
        let off = self.machine.coordinate_offset_m;
        (off, off + self.cylinder.stroke_m)
    }

    fn stroke_range_text(&self) -> String {
        let (lo, hi) = self.stroke_span();
        format!(
            "[{}, {}] m (machine.coordinate_offset to offset + cylinder.stroke)",
            units::format_number(lo),
            units::format_number(hi)
        )
    }

    /// Every check of a config, in one place: `parse_str`, `load` and `set_si` all run it.
    ///
    /// Ranges of single keys, then: rod < bore; supply, precharge and initial exhaust pressure
    /// <= rated pressure; switch_at within the stroke; precharge <= supply when filled from
    /// the supply; design target within the stroke, design bounds ordered and physically
    /// possible for the plant; calibration keys known, bounds ordered and within each key's
    /// own range (not checked against the other keys, which the calibration itself moves).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_plant()?;
        self.check_part(Part::Design)?;
        self.check_part(Part::Economics)?;
        if let Some(d) = &self.design {
            let (lo, hi) = self.stroke_span();
            if !(lo..=hi).contains(&d.target_x_m) {
                return Err(out_of_range(
                    "design.target_x",
                    d.target_x_m,
                    self.stroke_range_text(),
                    "the target stop coordinate must lie within the stroke (machine coordinates)",
                ));
            }
            for (name, b, target) in [
                ("design.precharge", d.precharge_pa, "recovery.precharge"),
                ("design.volume", d.volume_m3, "recovery.volume"),
                ("design.switch_at", d.switch_at_m, "recovery.switch_at"),
            ] {
                check_order(name, b, key_dim(target).unwrap_or(Dim::Dimensionless))?;
                for (which, v) in [("lower", b.lo), ("upper", b.hi)] {
                    let mut plant = self.plant_only();
                    let dim = key_dim(target).unwrap_or(Dim::Dimensionless);
                    plant
                        .set_unchecked(target, v)
                        .and_then(|_| plant.validate_plant())
                        .map_err(|e| ConfigError::Bound {
                            key: name.to_string(),
                            which,
                            value: format_value(v, dim),
                            location: String::new(),
                            inner: Box::new(e),
                        })?;
                }
            }
        }
        if let Some(cal) = &self.calibration {
            let mut seen: Vec<&str> = Vec::new();
            for (key, b) in &cal.bounds {
                let path = format!("calibration.{}", quote_segment(key));
                if seen.contains(&key.as_str()) {
                    return Err(ConfigError::Invalid {
                        key: path,
                        written: None,
                        location: String::new(),
                        advice: "this key has bounds twice: keep one".to_string(),
                    });
                }
                seen.push(key);
                let s = spec(key).ok_or_else(|| unknown_param(key))?;
                self.get_si(key)?;
                check_order(&path, *b, s.dim)?;
                for (which, v) in [("lower", b.lo), ("upper", b.hi)] {
                    let checked = if key == "solver.max_steps" {
                        to_steps(key, v).and_then(|_| check_spec(s, v))
                    } else {
                        check_spec(s, v)
                    };
                    checked.map_err(|e| ConfigError::Bound {
                        key: path.clone(),
                        which,
                        value: format_value(v, s.dim),
                        location: String::new(),
                        inner: Box::new(e),
                    })?;
                }
            }
        }
        Ok(())
    }
}

fn check_order(key: &str, b: Bounds, dim: Dim) -> Result<(), ConfigError> {
    if b.lo.is_finite() && b.hi.is_finite() && b.lo <= b.hi {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key.to_string(),
            written: Some(format!(
                "[{}, {}]",
                format_value(b.lo, dim),
                format_value(b.hi, dim)
            )),
            location: String::new(),
            advice: "bounds are [lo, hi] with lo <= hi, both finite".to_string(),
        })
    }
}

// ------------------------------------------------------------------------------------------
// Key paths and overrides
// ------------------------------------------------------------------------------------------

/// `a.b."c.d"` -> ["a", "b", "c.d"].
fn split_key(key: &str) -> Result<Vec<String>, String> {
    let mut segs = Vec::new();
    let mut chars = key.trim().chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        let mut seg = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            let mut closed = false;
            for c in chars.by_ref() {
                if c == '"' {
                    closed = true;
                    break;
                }
                seg.push(c);
            }
            if !closed {
                return Err("unclosed quote in the key".to_string());
            }
            while chars.peek().is_some_and(|c| c.is_whitespace()) {
                chars.next();
            }
        } else {
            while let Some(&c) = chars.peek() {
                if c == '.' {
                    break;
                }
                seg.push(c);
                chars.next();
            }
            seg = seg.trim().to_string();
            if seg.is_empty() {
                return Err("empty segment in the key (two dots, or a dot at an end)".to_string());
            }
        }
        segs.push(seg);
        match chars.next() {
            None => return Ok(segs),
            Some('.') => continue,
            Some(c) => return Err(format!("unexpected `{c}` after a quoted segment")),
        }
    }
}

fn quote_segment(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        s.to_string()
    } else {
        format!("\"{s}\"")
    }
}

fn join_key(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        quote_segment(name)
    } else {
        format!("{prefix}.{}", quote_segment(name))
    }
}

/// Split `KEY=VALUE` (at the first `=`) for `--set`.
pub fn parse_override(s: &str) -> Result<(String, String), ConfigError> {
    let bad = |reason: &str| ConfigError::BadOverride {
        text: s.to_string(),
        reason: reason.to_string(),
    };
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE, e.g. recovery.precharge=400kPa"))?;
    let k = k.trim();
    if k.is_empty() {
        return Err(bad("the key before `=` is empty"));
    }
    split_key(k).map_err(|r| bad(&r))?;
    Ok((k.to_string(), v.trim().to_string()))
}

/// A `--set` value: a TOML value if it parses as one (`400`, `0.35`, `true`, `"x"`,
/// `["0 N", "400 N"]`), else the plain string (`400kPa`, `recovered`).
fn override_value(text: &str) -> Value {
    text.trim()
        .parse::<Value>()
        .unwrap_or_else(|_| Value::String(text.trim().to_string()))
}

/// Put one override into the tree, creating missing tables; returns the key's segments.
fn apply_override(tree: &mut Table, key: &str, value: &str) -> Result<Vec<String>, ConfigError> {
    let text = format!("{key}={value}");
    let segs = split_key(key).map_err(|reason| ConfigError::BadOverride {
        text: text.clone(),
        reason,
    })?;
    #[allow(clippy::expect_used)] // invariant: split_key returns at least one segment
    let (last, parents) = segs.split_last().expect("split_key gives a segment");
    let mut t: &mut Table = tree;
    for (i, s) in parents.iter().enumerate() {
        t = match t
            .entry(s.clone())
            .or_insert_with(|| Value::Table(Table::new()))
        {
            Value::Table(inner) => inner,
            other => {
                return Err(ConfigError::BadOverride {
                    text,
                    reason: format!(
                        "`{}` is a {}, not a table: it has no key `{}`",
                        segs[..=i].join("."),
                        other.type_str(),
                        segs[i + 1]
                    ),
                })
            }
        };
    }
    t.insert(last.clone(), override_value(value));
    Ok(segs)
}

// ------------------------------------------------------------------------------------------
// Raw TOML structs: every physical field is a number or a unit string, converted later.
// ------------------------------------------------------------------------------------------

type V = Option<Value>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRoot {
    machine: V,
    cylinder: V,
    supply: V,
    ambient: V,
    lines: V,
    recovery: V,
    gas: V,
    heat: V,
    solver: V,
    design: V,
    economics: V,
    calibration: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    mass: V,
    dry_friction: V,
    viscous_friction: V,
    load_force: V,
    coordinate_offset: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCylinder {
    bore: V,
    rod: V,
    stroke: V,
    dead_volume_work: V,
    dead_volume_exhaust: V,
    initial_pressure_exhaust: V,
    rated_pressure: V,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawReservoir {
    pressure: V,
    temperature: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLines {
    supply: V,
    exhaust: V,
    recovery: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLine {
    area: V,
    flow_coefficient: V,
    sonic_conductance: V,
    critical_ratio: V,
    exponent: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecovery {
    volume: V,
    precharge: V,
    switch_at: V,
    precharge_source: V,
    connection: V,
    valve_delay: V,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawGas {
    adiabatic_index: V,
    gas_constant: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHeat {
    coefficient: V,
    wall_temperature: V,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSolver {
    rtol: V,
    atol: V,
    max_steps: V,
    linear_band: V,
    max_time: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDesign {
    target_x: V,
    tolerance: V,
    precharge: V,
    volume: V,
    switch_at: V,
    limits: V,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    peak_pressure: V,
    peak_deceleration: V,
    stroke_time: V,
    must_hold: V,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEconomics {
    cycles_per_hour: V,
    specific_energy: V,
    energy_price: V,
    currency: V,
    hours_per_year: V,
}

// ------------------------------------------------------------------------------------------
// Parsing
// ------------------------------------------------------------------------------------------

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
    let mut tree: Table = text
        .parse()
        .map_err(|e: toml::de::Error| ConfigError::Syntax {
            message: e.to_string().trim_end().to_string(),
        })?;
    let mut overridden = Vec::new();
    for (k, v) in overrides {
        overridden.push(apply_override(&mut tree, k, v)?);
    }
    let mut ctx = Ctx {
        tree: &tree,
        lines: line_index(text),
        overridden,
        ambient_pa: units::STANDARD_ATMOSPHERE_PA,
    };
    let params = ctx.build()?;
    params.validate().map_err(|e| ctx.enrich(e))?;
    Ok(params)
}

/// Line (1-based) of every key in the text, by key path.
fn line_index(text: &str) -> HashMap<Vec<String>, usize> {
    fn walk(
        t: &toml::de::DeTable<'_>,
        prefix: &mut Vec<String>,
        text: &str,
        out: &mut HashMap<Vec<String>, usize>,
    ) {
        for (k, v) in t.iter() {
            prefix.push(k.get_ref().to_string());
            let start = k.span().start.min(text.len());
            let line = text[..start].matches('\n').count() + 1;
            out.entry(prefix.clone()).or_insert(line);
            if let toml::de::DeValue::Table(inner) = v.get_ref() {
                walk(inner, prefix, text, out);
            }
            prefix.pop();
        }
    }
    let mut out = HashMap::new();
    if let Ok(doc) = toml::de::DeTable::parse(text) {
        walk(doc.get_ref(), &mut Vec::new(), text, &mut out);
    }
    out
}

struct Ctx<'a> {
    tree: &'a Table,
    lines: HashMap<Vec<String>, usize>,
    overridden: Vec<Vec<String>>,
    ambient_pa: f64,
}

fn article(dim: Dim) -> &'static str {
    match dim.name().chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

impl Ctx<'_> {
    /// " (line 12)", " (from --set)" or "".
    fn location(&self, key: &str) -> String {
        let Ok(segs) = split_key(key) else {
            return String::new();
        };
        if self
            .overridden
            .iter()
            .any(|o| segs.starts_with(o) || o.starts_with(&segs))
        {
            return " (from --set)".to_string();
        }
        match self.lines.get(&segs) {
            Some(l) => format!(" (line {l})"),
            None => String::new(),
        }
    }

    fn lookup(&self, key: &str) -> Option<&Value> {
        let segs = split_key(key).ok()?;
        let (last, parents) = segs.split_last()?;
        let mut t = self.tree;
        for s in parents {
            t = t.get(s)?.as_table()?;
        }
        t.get(last)
    }

    /// Add the value as written and its line to an error from `validate`.
    fn enrich(&self, e: ConfigError) -> ConfigError {
        match e {
            ConfigError::OutOfRange(mut o) => {
                match self.lookup(&o.key) {
                    Some(v) => {
                        o.written = Some(v.to_string());
                        o.location = self.location(&o.key);
                    }
                    None => o.location = " (the default)".to_string(),
                }
                ConfigError::OutOfRange(o)
            }
            ConfigError::Invalid {
                key,
                written,
                location,
                advice,
            } => {
                let (written, location) = match self.lookup(&key) {
                    Some(v) => (Some(v.to_string()), self.location(&key)),
                    None => (written, location),
                };
                ConfigError::Invalid {
                    key,
                    written,
                    location,
                    advice,
                }
            }
            ConfigError::Bound {
                key,
                which,
                value,
                inner,
                ..
            } => {
                let idx = if which == "lower" { 0 } else { 1 };
                let written = self
                    .lookup(&key)
                    .and_then(|v| v.as_array())
                    .and_then(|a| a.get(idx))
                    .map(|w| format!("{w} (= {value})"))
                    .unwrap_or(value);
                ConfigError::Bound {
                    location: self.location(&key),
                    key,
                    which,
                    value: written,
                    inner,
                }
            }
            e => e,
        }
    }

    /// Deserialise a table into its raw struct; a misspelt key becomes `UnknownKey`.
    fn section<T: DeserializeOwned>(&self, v: V, path: &str) -> Result<Option<T>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        if !v.is_table() {
            return Err(ConfigError::Invalid {
                key: path.to_string(),
                written: Some(v.to_string()),
                location: self.location(path),
                advice: format!(
                    "`{path}` must be a table: write a [{path}] header with its keys below it"
                ),
            });
        }
        T::deserialize(v).map(Some).map_err(|e| {
            let msg = e.message().to_string();
            if let Some((name, tail)) = msg
                .strip_prefix("unknown field `")
                .and_then(|r| r.split_once('`'))
            {
                let key = join_key(path, name);
                let allowed = tail
                    .trim_start_matches(',')
                    .trim()
                    .trim_start_matches("expected ")
                    .trim_start_matches("one of ");
                let advice = if path.is_empty() {
                    format!("a config has the tables {allowed}; check the spelling")
                } else {
                    format!("[{path}] takes the keys {allowed}; check the spelling")
                };
                ConfigError::UnknownKey {
                    location: self.location(&key),
                    key,
                    advice,
                }
            } else {
                ConfigError::Invalid {
                    key: path.to_string(),
                    written: None,
                    location: self.location(path),
                    advice: msg,
                }
            }
        })
    }

    fn required_table<T: DeserializeOwned>(
        &self,
        v: V,
        path: &str,
        needs: &str,
    ) -> Result<T, ConfigError> {
        self.section(v, path)?
            .ok_or_else(|| ConfigError::MissingKey {
                key: path.to_string(),
                advice: format!("add a [{path}] table with {needs}"),
            })
    }

    fn q(&self, v: &V, key: &str, dim: Dim) -> Result<Option<f64>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        units::from_toml(v, dim, self.ambient_pa)
            .map(Some)
            .map_err(|error| ConfigError::Unit {
                key: key.to_string(),
                written: v.to_string(),
                location: self.location(key),
                error,
            })
    }

    fn req(&self, v: &V, key: &str, dim: Dim) -> Result<f64, ConfigError> {
        self.q(v, key, dim)?.ok_or_else(|| {
            let last = key.rsplit('.').next().unwrap_or(key);
            ConfigError::MissingKey {
                key: key.to_string(),
                advice: format!(
                    "give {} {}, e.g. `{last} = {}`",
                    article(dim),
                    dim.name(),
                    dim.example()
                ),
            }
        })
    }

    fn or(&self, v: &V, key: &str, dim: Dim, default: f64) -> Result<f64, ConfigError> {
        Ok(self.q(v, key, dim)?.unwrap_or(default))
    }

    fn text(&self, v: &V, key: &str) -> Result<Option<String>, ConfigError> {
        match v {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => Err(ConfigError::Invalid {
                key: key.to_string(),
                written: Some(other.to_string()),
                location: self.location(key),
                advice: format!("expected a string, found a TOML {}", other.type_str()),
            }),
        }
    }

    fn choice<T: Copy>(
        &self,
        v: &V,
        key: &str,
        options: &[(&str, T)],
        default: T,
    ) -> Result<T, ConfigError> {
        let Some(s) = self.text(v, key)? else {
            return Ok(default);
        };
        options
            .iter()
            .find(|(name, _)| *name == s)
            .map(|(_, t)| *t)
            .ok_or_else(|| ConfigError::Invalid {
                key: key.to_string(),
                written: Some(format!("\"{s}\"")),
                location: self.location(key),
                advice: format!(
                    "allowed values are {}",
                    options
                        .iter()
                        .map(|(n, _)| format!("\"{n}\""))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
    }

    fn flag(&self, v: &V, key: &str) -> Result<Option<bool>, ConfigError> {
        match v {
            None => Ok(None),
            Some(Value::Boolean(b)) => Ok(Some(*b)),
            Some(other) => Err(ConfigError::Invalid {
                key: key.to_string(),
                written: Some(other.to_string()),
                location: self.location(key),
                advice: "expected true or false".to_string(),
            }),
        }
    }

    fn bounds(&self, v: &V, key: &str, dim: Dim) -> Result<Option<Bounds>, ConfigError> {
        let Some(v) = v else { return Ok(None) };
        let bad = || ConfigError::Invalid {
            key: key.to_string(),
            written: Some(v.to_string()),
            location: self.location(key),
            advice: format!(
                "write bounds as a two-element array [lo, hi] of {} values, e.g. [{}, {}]",
                dim.name(),
                dim.example().split(" or ").next().unwrap_or(""),
                dim.example().split(" or ").next().unwrap_or("")
            ),
        };
        let arr = v.as_array().ok_or_else(bad)?;
        if arr.len() != 2 {
            return Err(bad());
        }
        let conv = |w: &Value| {
            units::from_toml(w, dim, self.ambient_pa).map_err(|error| ConfigError::Unit {
                key: key.to_string(),
                written: w.to_string(),
                location: self.location(key),
                error,
            })
        };
        Ok(Some(Bounds {
            lo: conv(&arr[0])?,
            hi: conv(&arr[1])?,
        }))
    }

    fn orifice(
        &self,
        raw: Option<RawLine>,
        path: &str,
        default: Option<Orifice>,
    ) -> Result<Orifice, ConfigError> {
        let forms = "either area + flow_coefficient (the paper's mu-f form) or sonic_conductance + critical_ratio (+ exponent, ISO 6358)";
        let Some(raw) = raw else {
            return default.ok_or_else(|| ConfigError::MissingKey {
                key: path.to_string(),
                advice: format!("add a [{path}] table with {forms}"),
            });
        };
        let k = |f: &str| format!("{path}.{f}");
        let muf = raw.area.is_some() || raw.flow_coefficient.is_some();
        let iso = raw.sonic_conductance.is_some()
            || raw.critical_ratio.is_some()
            || raw.exponent.is_some();
        match (muf, iso) {
            (true, true) => Err(ConfigError::Invalid {
                key: path.to_string(),
                written: None,
                location: self.location(path),
                advice: format!("mixes the two flow laws: give {forms}, not both"),
            }),
            (false, false) => Err(ConfigError::MissingKey {
                key: path.to_string(),
                advice: format!("[{path}] is empty: give {forms}"),
            }),
            (true, false) => Ok(Orifice::MuF {
                area_m2: self.req(&raw.area, &k("area"), Dim::Area)?,
                flow_coefficient: self.req(
                    &raw.flow_coefficient,
                    &k("flow_coefficient"),
                    Dim::Dimensionless,
                )?,
            }),
            (false, true) => Ok(Orifice::Iso6358 {
                sonic_conductance_m3_s_pa: self.req(
                    &raw.sonic_conductance,
                    &k("sonic_conductance"),
                    Dim::SonicConductance,
                )?,
                critical_ratio: self.req(
                    &raw.critical_ratio,
                    &k("critical_ratio"),
                    Dim::Dimensionless,
                )?,
                exponent: self.or(&raw.exponent, &k("exponent"), Dim::Dimensionless, 0.5)?,
            }),
        }
    }

    fn build(&mut self) -> Result<Params, ConfigError> {
        #[allow(clippy::expect_used)] // invariant: a Some table in gives a Some section out
        let root: RawRoot = self
            .section(Some(Value::Table(self.tree.clone())), "")?
            .expect("the root is a table");

        // Ambient first: gauge pressures everywhere else are measured from it.
        let amb: RawReservoir = self.section(root.ambient, "ambient")?.unwrap_or_default();
        if let Some(Value::String(s)) = &amb.pressure {
            if let Ok((_, unit)) = units::parse_parts(s, Dim::Pressure) {
                if unit.gauge {
                    return Err(ConfigError::Invalid {
                        key: "ambient.pressure".to_string(),
                        written: Some(format!("\"{s}\"")),
                        location: self.location("ambient.pressure"),
                        advice: "the ambient pressure must be absolute (gauge pressures are measured from it): write e.g. \"101.325 kPa\"".to_string(),
                    });
                }
            }
        }
        let ambient = Reservoir {
            pressure_pa: self.or(
                &amb.pressure,
                "ambient.pressure",
                Dim::Pressure,
                units::STANDARD_ATMOSPHERE_PA,
            )?,
            temperature_k: self.or(
                &amb.temperature,
                "ambient.temperature",
                Dim::Temperature,
                293.15,
            )?,
        };
        self.ambient_pa = ambient.pressure_pa;

        let m: RawMachine = self.required_table(
            root.machine,
            "machine",
            "mass, dry_friction and viscous_friction",
        )?;
        let machine = Machine {
            mass_kg: self.req(&m.mass, "machine.mass", Dim::Mass)?,
            dry_friction_n: self.req(&m.dry_friction, "machine.dry_friction", Dim::Force)?,
            viscous_friction_n_s_m: self.req(
                &m.viscous_friction,
                "machine.viscous_friction",
                Dim::ViscousFriction,
            )?,
            load_force_n: self.or(&m.load_force, "machine.load_force", Dim::Force, 0.0)?,
            coordinate_offset_m: self.or(
                &m.coordinate_offset,
                "machine.coordinate_offset",
                Dim::Length,
                0.0,
            )?,
        };

        let c: RawCylinder = self.required_table(
            root.cylinder,
            "cylinder",
            "bore, rod, stroke, dead_volume_work and dead_volume_exhaust",
        )?;
        let cylinder = Cylinder {
            bore_m: self.req(&c.bore, "cylinder.bore", Dim::Length)?,
            rod_m: self.req(&c.rod, "cylinder.rod", Dim::Length)?,
            stroke_m: self.req(&c.stroke, "cylinder.stroke", Dim::Length)?,
            dead_volume_work_m3: self.req(
                &c.dead_volume_work,
                "cylinder.dead_volume_work",
                Dim::Volume,
            )?,
            dead_volume_exhaust_m3: self.req(
                &c.dead_volume_exhaust,
                "cylinder.dead_volume_exhaust",
                Dim::Volume,
            )?,
            initial_pressure_exhaust_pa: self.or(
                &c.initial_pressure_exhaust,
                "cylinder.initial_pressure_exhaust",
                Dim::Pressure,
                ambient.pressure_pa,
            )?,
            rated_pressure_pa: self.or(
                &c.rated_pressure,
                "cylinder.rated_pressure",
                Dim::Pressure,
                10e5 + ambient.pressure_pa,
            )?,
        };

        let s: RawReservoir = self.required_table(
            root.supply,
            "supply",
            "pressure (and temperature, default the ambient one)",
        )?;
        let supply = Reservoir {
            pressure_pa: self.req(&s.pressure, "supply.pressure", Dim::Pressure)?,
            temperature_k: self.or(
                &s.temperature,
                "supply.temperature",
                Dim::Temperature,
                ambient.temperature_k,
            )?,
        };

        let l: RawLines = self.required_table(
            root.lines,
            "lines",
            "[lines.supply] and [lines.exhaust] sub-tables",
        )?;
        let supply_line = self.orifice(
            self.section(l.supply, "lines.supply")?,
            "lines.supply",
            None,
        )?;
        let exhaust_line = self.orifice(
            self.section(l.exhaust, "lines.exhaust")?,
            "lines.exhaust",
            None,
        )?;
        let recovery_line = self.orifice(
            self.section(l.recovery, "lines.recovery")?,
            "lines.recovery",
            Some(exhaust_line),
        )?;
        let lines = Lines {
            supply: supply_line,
            exhaust: exhaust_line,
            recovery: recovery_line,
        };

        let r: RawRecovery =
            self.required_table(root.recovery, "recovery", "volume, precharge and switch_at")?;
        let recovery = Recovery {
            volume_m3: self.req(&r.volume, "recovery.volume", Dim::Volume)?,
            precharge_pa: self.req(&r.precharge, "recovery.precharge", Dim::Pressure)?,
            switch_at_m: self.req(&r.switch_at, "recovery.switch_at", Dim::Length)?,
            precharge_source: self.choice(
                &r.precharge_source,
                "recovery.precharge_source",
                &[
                    ("recovered", PrechargeSource::Recovered),
                    ("supply", PrechargeSource::Supply),
                ],
                PrechargeSource::Recovered,
            )?,
            connection: self.choice(
                &r.connection,
                "recovery.connection",
                &[
                    ("orifice", Connection::Orifice),
                    ("paper-eq8", Connection::PaperEq8),
                ],
                Connection::Orifice,
            )?,
            valve_delay_s: self.or(&r.valve_delay, "recovery.valve_delay", Dim::Time, 0.0)?,
        };

        let g: RawGas = self.section(root.gas, "gas")?.unwrap_or_default();
        let dg = Gas::default();
        let gas = Gas {
            adiabatic_index: self.or(
                &g.adiabatic_index,
                "gas.adiabatic_index",
                Dim::Dimensionless,
                dg.adiabatic_index,
            )?,
            gas_constant_j_kg_k: self.or(
                &g.gas_constant,
                "gas.gas_constant",
                Dim::GasConstant,
                dg.gas_constant_j_kg_k,
            )?,
        };

        let heat = match self.section::<RawHeat>(root.heat, "heat")? {
            None => None,
            Some(h) => Some(Heat {
                coefficient_w_m2_k: self.req(
                    &h.coefficient,
                    "heat.coefficient",
                    Dim::HeatTransfer,
                )?,
                wall_temperature_k: self.or(
                    &h.wall_temperature,
                    "heat.wall_temperature",
                    Dim::Temperature,
                    ambient.temperature_k,
                )?,
            }),
        };

        let sv: RawSolver = self.section(root.solver, "solver")?.unwrap_or_default();
        let ds = Solver::default();
        let solver = Solver {
            rtol: self.or(&sv.rtol, "solver.rtol", Dim::Dimensionless, ds.rtol)?,
            atol: self.or(&sv.atol, "solver.atol", Dim::Dimensionless, ds.atol)?,
            max_steps: match self.q(&sv.max_steps, "solver.max_steps", Dim::Dimensionless)? {
                None => ds.max_steps,
                Some(x) => to_steps("solver.max_steps", x).map_err(|e| self.enrich(e))?,
            },
            linear_band: self.or(
                &sv.linear_band,
                "solver.linear_band",
                Dim::Dimensionless,
                ds.linear_band,
            )?,
            max_time_s: self.or(&sv.max_time, "solver.max_time", Dim::Time, ds.max_time_s)?,
        };

        let design = match self.section::<RawDesign>(root.design, "design")? {
            None => None,
            Some(d) => {
                let lim: RawLimits = self.section(d.limits, "design.limits")?.unwrap_or_default();
                let need_bounds = |v: &V, key: &str, dim: Dim| {
                    self.bounds(v, key, dim)?
                        .ok_or_else(|| ConfigError::MissingKey {
                            key: key.to_string(),
                            advice: format!(
                                "give the search interval as [lo, hi], e.g. `{} = [{}, {}]`",
                                key.rsplit('.').next().unwrap_or(key),
                                dim.example().split(" or ").next().unwrap_or(""),
                                dim.example().split(" or ").next().unwrap_or("")
                            ),
                        })
                };
                Some(Design {
                    target_x_m: self.req(&d.target_x, "design.target_x", Dim::Length)?,
                    tolerance_m: self.req(&d.tolerance, "design.tolerance", Dim::Length)?,
                    precharge_pa: need_bounds(&d.precharge, "design.precharge", Dim::Pressure)?,
                    volume_m3: need_bounds(&d.volume, "design.volume", Dim::Volume)?,
                    switch_at_m: need_bounds(&d.switch_at, "design.switch_at", Dim::Length)?,
                    limits: Limits {
                        peak_pressure_pa: self.q(
                            &lim.peak_pressure,
                            "design.limits.peak_pressure",
                            Dim::Pressure,
                        )?,
                        peak_deceleration_m_s2: self.q(
                            &lim.peak_deceleration,
                            "design.limits.peak_deceleration",
                            Dim::Acceleration,
                        )?,
                        stroke_time_s: self.q(
                            &lim.stroke_time,
                            "design.limits.stroke_time",
                            Dim::Time,
                        )?,
                        must_hold: self
                            .flag(&lim.must_hold, "design.limits.must_hold")?
                            .unwrap_or(false),
                    },
                })
            }
        };

        let economics = match self.section::<RawEconomics>(root.economics, "economics")? {
            None => None,
            Some(e) => Some(Economics {
                cycles_per_hour: self.req(
                    &e.cycles_per_hour,
                    "economics.cycles_per_hour",
                    Dim::Dimensionless,
                )?,
                specific_energy_kwh_nm3: self.req(
                    &e.specific_energy,
                    "economics.specific_energy",
                    Dim::SpecificEnergy,
                )?,
                energy_price_per_kwh: self.req(
                    &e.energy_price,
                    "economics.energy_price",
                    Dim::Dimensionless,
                )?,
                currency: self
                    .text(&e.currency, "economics.currency")?
                    .unwrap_or_else(|| "EUR".to_string()),
                hours_per_year: self.or(
                    &e.hours_per_year,
                    "economics.hours_per_year",
                    Dim::Dimensionless,
                    6000.0,
                )?,
            }),
        };

        let calibration = match root.calibration {
            None => None,
            Some(Value::Table(t)) => {
                let mut flat = Vec::new();
                flatten(&t, "", &mut flat);
                let mut bounds = Vec::new();
                for (key, v) in flat {
                    let path = format!("calibration.{}", quote_segment(&key));
                    let dim = key_dim(&key).ok_or_else(|| ConfigError::UnknownKey {
                        location: self.location(&path),
                        key: path.clone(),
                        advice: match unknown_param(&key) {
                            ConfigError::UnknownParam { advice, .. } => {
                                format!("[calibration] maps a parameter key to [lo, hi]; {advice}")
                            }
                            _ => unreachable!(),
                        },
                    })?;
                    #[allow(clippy::expect_used)] // invariant: Some value in, Some bounds out
                    let b = self
                        .bounds(&Some(v), &path, dim)?
                        .expect("a value was given");
                    bounds.push((key, b));
                }
                Some(Calibration { bounds })
            }
            Some(other) => {
                return Err(ConfigError::Invalid {
                    key: "calibration".to_string(),
                    written: Some(other.to_string()),
                    location: self.location("calibration"),
                    advice: "`calibration` must be a table mapping keys to [lo, hi]".to_string(),
                })
            }
        };

        Ok(Params {
            machine,
            cylinder,
            supply,
            ambient,
            lines,
            recovery,
            gas,
            heat,
            solver,
            design,
            economics,
            calibration,
        })
    }
}

/// `[calibration]` entries in order: `"machine.mass" = [..]` and `machine.mass = [..]` (a
/// dotted key, i.e. nested tables) both give `machine.mass`.
fn flatten(t: &Table, prefix: &str, out: &mut Vec<(String, Value)>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Table(inner) => flatten(inner, &key, out),
            v => out.push((key, v.clone())),
        }
    }
}

// ------------------------------------------------------------------------------------------
// Writing a config back (SI numbers), e.g. after calibration
// ------------------------------------------------------------------------------------------

/// The parameters as a TOML config with bare SI numbers: `parse_str` of it gives `p` back.
pub fn to_toml_string(p: &Params) -> String {
    fn t(pairs: &[(&str, Value)]) -> Value {
        let mut m = Table::new();
        for (k, v) in pairs {
            m.insert(k.to_string(), v.clone());
        }
        Value::Table(m)
    }
    let f = Value::Float;
    let s = |x: &str| Value::String(x.to_string());
    let line = |o: &Orifice| match *o {
        Orifice::MuF {
            area_m2,
            flow_coefficient,
        } => t(&[
            ("area", f(area_m2)),
            ("flow_coefficient", f(flow_coefficient)),
        ]),
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa,
            critical_ratio,
            exponent,
        } => t(&[
            ("sonic_conductance", f(sonic_conductance_m3_s_pa)),
            ("critical_ratio", f(critical_ratio)),
            ("exponent", f(exponent)),
        ]),
    };
    let b = |b: &Bounds| Value::Array(vec![f(b.lo), f(b.hi)]);
    let mut root = Table::new();
    let mut put = |k: &str, v: Value| {
        root.insert(k.to_string(), v);
    };
    let m = &p.machine;
    put(
        "machine",
        t(&[
            ("mass", f(m.mass_kg)),
            ("dry_friction", f(m.dry_friction_n)),
            ("viscous_friction", f(m.viscous_friction_n_s_m)),
            ("load_force", f(m.load_force_n)),
            ("coordinate_offset", f(m.coordinate_offset_m)),
        ]),
    );
    let c = &p.cylinder;
    put(
        "cylinder",
        t(&[
            ("bore", f(c.bore_m)),
            ("rod", f(c.rod_m)),
            ("stroke", f(c.stroke_m)),
            ("dead_volume_work", f(c.dead_volume_work_m3)),
            ("dead_volume_exhaust", f(c.dead_volume_exhaust_m3)),
            ("initial_pressure_exhaust", f(c.initial_pressure_exhaust_pa)),
            ("rated_pressure", f(c.rated_pressure_pa)),
        ]),
    );
    put(
        "supply",
        t(&[
            ("pressure", f(p.supply.pressure_pa)),
            ("temperature", f(p.supply.temperature_k)),
        ]),
    );
    put(
        "ambient",
        t(&[
            ("pressure", f(p.ambient.pressure_pa)),
            ("temperature", f(p.ambient.temperature_k)),
        ]),
    );
    put(
        "lines",
        t(&[
            ("supply", line(&p.lines.supply)),
            ("exhaust", line(&p.lines.exhaust)),
            ("recovery", line(&p.lines.recovery)),
        ]),
    );
    let r = &p.recovery;
    put(
        "recovery",
        t(&[
            ("volume", f(r.volume_m3)),
            ("precharge", f(r.precharge_pa)),
            ("switch_at", f(r.switch_at_m)),
            (
                "precharge_source",
                s(match r.precharge_source {
                    PrechargeSource::Recovered => "recovered",
                    PrechargeSource::Supply => "supply",
                }),
            ),
            (
                "connection",
                s(match r.connection {
                    Connection::Orifice => "orifice",
                    Connection::PaperEq8 => "paper-eq8",
                }),
            ),
            ("valve_delay", f(r.valve_delay_s)),
        ]),
    );
    put(
        "gas",
        t(&[
            ("adiabatic_index", f(p.gas.adiabatic_index)),
            ("gas_constant", f(p.gas.gas_constant_j_kg_k)),
        ]),
    );
    if let Some(h) = &p.heat {
        put(
            "heat",
            t(&[
                ("coefficient", f(h.coefficient_w_m2_k)),
                ("wall_temperature", f(h.wall_temperature_k)),
            ]),
        );
    }
    put(
        "solver",
        t(&[
            ("rtol", f(p.solver.rtol)),
            ("atol", f(p.solver.atol)),
            ("max_steps", Value::Integer(p.solver.max_steps as i64)),
            ("linear_band", f(p.solver.linear_band)),
            ("max_time", f(p.solver.max_time_s)),
        ]),
    );
    if let Some(d) = &p.design {
        let mut lim = Table::new();
        if let Some(x) = d.limits.peak_pressure_pa {
            lim.insert("peak_pressure".into(), f(x));
        }
        if let Some(x) = d.limits.peak_deceleration_m_s2 {
            lim.insert("peak_deceleration".into(), f(x));
        }
        if let Some(x) = d.limits.stroke_time_s {
            lim.insert("stroke_time".into(), f(x));
        }
        lim.insert("must_hold".into(), Value::Boolean(d.limits.must_hold));
        put(
            "design",
            t(&[
                ("target_x", f(d.target_x_m)),
                ("tolerance", f(d.tolerance_m)),
                ("precharge", b(&d.precharge_pa)),
                ("volume", b(&d.volume_m3)),
                ("switch_at", b(&d.switch_at_m)),
                ("limits", Value::Table(lim)),
            ]),
        );
    }
    if let Some(e) = &p.economics {
        put(
            "economics",
            t(&[
                ("cycles_per_hour", f(e.cycles_per_hour)),
                ("specific_energy", f(e.specific_energy_kwh_nm3)),
                ("energy_price", f(e.energy_price_per_kwh)),
                ("currency", s(&e.currency)),
                ("hours_per_year", f(e.hours_per_year)),
            ]),
        );
    }
    if let Some(cal) = &p.calibration {
        let mut ct = Table::new();
        for (k, bd) in &cal.bounds {
            ct.insert(k.clone(), b(bd));
        }
        put("calibration", Value::Table(ct));
    }
    #[allow(clippy::expect_used)] // invariant: a table of finite numbers and strings serialises
    let text = toml::to_string(&root).expect("a table of numbers and strings serialises");
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small complete config; tests change it with `--set` overrides.
    const BASE: &str = r#"
[machine]
mass = "34 kg"
dry_friction = "60 N"
viscous_friction = "40 N s/m"

[cylinder]
bore = "32 mm"
rod = "12 mm"
stroke = "500 mm"
dead_volume_work = "1.71e-4 m3"
dead_volume_exhaust = "7.56e-5 m3"

[supply]
pressure = "630 kPa"
temperature = "293.15 K"

[lines.supply]
area = "7.85e-5 m2"
flow_coefficient = 0.24

[lines.exhaust]
area = "7.85e-5 m2"
flow_coefficient = 0.35

[recovery]
volume = "42 cm3"
precharge = "400 kPa"
switch_at = "0.20 m"
"#;

    fn sets(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    fn ok(pairs: &[(&str, &str)]) -> Params {
        parse_str(BASE, &sets(pairs)).unwrap_or_else(|e| panic!("{pairs:?}: {e}"))
    }

    fn err(pairs: &[(&str, &str)]) -> ConfigError {
        match parse_str(BASE, &sets(pairs)) {
            Ok(_) => panic!("{pairs:?} was accepted"),
            Err(e) => e,
        }
    }

    fn err_text(text: &str) -> ConfigError {
        match parse_str(text, &[]) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e,
        }
    }

    /// The message contains every fragment.
    fn says(e: &ConfigError, fragments: &[&str]) {
        let msg = e.to_string();
        for f in fragments {
            assert!(msg.contains(f), "message lacks `{f}`:\n{msg}");
        }
    }

    fn out_of_range_on(e: &ConfigError, key: &str) {
        match e {
            ConfigError::OutOfRange(o) => assert_eq!(o.key, key, "{e}"),
            other => panic!("expected OutOfRange on {key}, got: {other}"),
        }
        says(e, &[key, "allowed"]);
    }

    fn alur_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/alur-1500.toml")
    }

    #[test]
    fn base_parses_with_defaults() {
        let p = ok(&[]);
        assert_eq!(p.ambient.pressure_pa, 101_325.0);
        assert_eq!(p.ambient.temperature_k, 293.15);
        assert_eq!(p.cylinder.initial_pressure_exhaust_pa, 101_325.0);
        assert_eq!(p.cylinder.rated_pressure_pa, 1e6 + 101_325.0);
        assert_eq!(p.machine.load_force_n, 0.0);
        assert_eq!(p.machine.coordinate_offset_m, 0.0);
        assert_eq!(p.lines.recovery, p.lines.exhaust);
        assert_eq!(p.recovery.precharge_source, PrechargeSource::Recovered);
        assert_eq!(p.recovery.connection, Connection::Orifice);
        assert_eq!(p.recovery.valve_delay_s, 0.0);
        assert_eq!(p.gas, Gas::default());
        assert_eq!(p.solver, Solver::default());
        assert!(p.heat.is_none() && p.design.is_none());
        assert!(p.economics.is_none() && p.calibration.is_none());
    }

    #[test]
    fn alur_1500_reference_values() {
        let p = load(&alur_path(), &[]).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert_eq!(p.machine.mass_kg, 34.0);
        assert!(close(p.cylinder.bore_m, 0.032));
        assert!(close(p.cylinder.rod_m, 0.012));
        assert!(close(p.cylinder.stroke_m, 0.6558));
        assert!(close(p.cylinder.dead_volume_work_m3, 1.71e-4));
        assert!(close(p.cylinder.dead_volume_exhaust_m3, 7.56e-5));
        assert!(close(p.recovery.volume_m3, 4.2e-5));
        assert!(close(p.supply.pressure_pa, 630_000.0));
        assert!(close(p.recovery.precharge_pa, 400_000.0));
        assert_eq!(
            p.lines.supply,
            Orifice::MuF {
                area_m2: 7.85e-5,
                flow_coefficient: 0.24
            }
        );
        assert_eq!(
            p.lines.exhaust,
            Orifice::MuF {
                area_m2: 7.85e-5,
                flow_coefficient: 0.35
            }
        );
        assert_eq!(p.lines.recovery, p.lines.exhaust);
        // The Table 2 stops (0.37-0.46 m) lie within the stroke.
        let (lo, hi) = p.stroke_span();
        assert!(lo <= 0.37 && 0.4629 <= hi);
    }

    #[test]
    fn alur_1500_round_trip() {
        let p = load(&alur_path(), &[]).unwrap();
        let text = to_toml_string(&p);
        let q = parse_str(&text, &[]).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(p, q);
        // Every key reads back what it set, and set_si of the same value changes nothing.
        let mut r = p.clone();
        for key in param_keys() {
            match p.get_si(key) {
                Ok(v) => {
                    r.set_si(key, v).unwrap_or_else(|e| panic!("{key}: {e}"));
                    assert_eq!(r.get_si(key).unwrap(), v, "{key}");
                }
                Err(ConfigError::NotApplicable { .. }) => {}
                Err(e) => panic!("{key}: {e}"),
            }
        }
        assert_eq!(p, r);
    }

    #[test]
    fn full_round_trip_with_every_optional_table() {
        let text = format!(
            "{BASE}\n{}",
            r#"
[ambient]
pressure = "95 kPa"
temperature = "15 degC"

[lines.recovery]
sonic_conductance = "0.5 dm3/(s*bar)"
critical_ratio = 0.3

[heat]
coefficient = "20 W/(m2 K)"

[solver]
rtol = 1e-6
max_steps = 5000

[design]
target_x = "0.40 m"
tolerance = "2 mm"
precharge = ["1 barg", "6 barg"]
volume = ["20 cm3", "200 cm3"]
switch_at = ["0.1 m", "0.3 m"]

[design.limits]
peak_pressure = "12 bar"
peak_deceleration = "5 g"
must_hold = true

[economics]
cycles_per_hour = 600
specific_energy = "0.12 kWh/Nm3"
energy_price = 0.2

[calibration]
"recovery.switch_at" = ["0.1 m", "0.3 m"]
"machine.dry_friction" = ["0 N", "400 N"]
machine.viscous_friction = ["0 N s/m", "200 N s/m"]
"#
        );
        let p = parse_str(&text, &[]).unwrap();
        assert_eq!(p.ambient.temperature_k, 288.15);
        // Gauge pressures are measured from this file's ambient.
        let d = p.design.as_ref().unwrap();
        assert_eq!(d.precharge_pa.lo, 195_000.0);
        assert_eq!(
            d.limits.peak_deceleration_m_s2,
            Some(5.0 * units::STANDARD_GRAVITY)
        );
        assert!(d.limits.must_hold && d.limits.stroke_time_s.is_none());
        assert_eq!(p.cylinder.rated_pressure_pa, 1e6 + 95_000.0);
        assert_eq!(p.heat.as_ref().unwrap().wall_temperature_k, 288.15);
        assert_eq!(
            p.lines.recovery,
            Orifice::Iso6358 {
                sonic_conductance_m3_s_pa: 5e-9,
                critical_ratio: 0.3,
                exponent: 0.5
            }
        );
        let e = p.economics.as_ref().unwrap();
        assert_eq!((e.currency.as_str(), e.hours_per_year), ("EUR", 6000.0));
        assert_eq!(e.specific_energy_kwh_nm3, 0.12);
        // Calibration keeps the order as written (quoted and dotted keys alike).
        let keys: Vec<&str> = p
            .calibration
            .as_ref()
            .unwrap()
            .bounds
            .iter()
            .map(|(k, _)| k.as_str())
            .collect();
        assert_eq!(
            keys,
            [
                "recovery.switch_at",
                "machine.dry_friction",
                "machine.viscous_friction"
            ]
        );
        assert_eq!(parse_str(&to_toml_string(&p), &[]).unwrap(), p);
    }

    // ---- units and types ----

    #[test]
    fn wrong_unit_names_key_and_allowed_units() {
        let e = err(&[("recovery.precharge", "400 kPx")]);
        assert!(matches!(e, ConfigError::Unit { .. }), "{e}");
        says(&e, &["recovery.precharge", "400 kPx", "kPa", "barg"]);
        let e = err(&[("recovery.volume", "42 kg")]);
        says(&e, &["recovery.volume", "cm3"]);
    }

    #[test]
    fn missing_unit_in_a_string() {
        let e = err(&[("machine.mass", "\"34\"")]);
        says(&e, &["machine.mass", "no unit", "kg"]);
    }

    #[test]
    fn wrong_type() {
        let e = err(&[("machine.mass", "true")]);
        says(&e, &["machine.mass", "boolean"]);
        let e = err(&[("recovery.precharge_source", "3")]);
        says(&e, &["recovery.precharge_source", "string"]);
        let e = parse_str(BASE, &design(&[("design.limits.must_hold", "yes")])).unwrap_err();
        says(&e, &["design.limits.must_hold", "true or false"]);
    }

    #[test]
    fn nan_and_inf_rejected() {
        for v in ["nan", "inf", "-inf", "\"1e999 kg\""] {
            let e = err(&[("machine.mass", v)]);
            says(&e, &["machine.mass", "finite"]);
        }
        // Through set_si too.
        let mut p = ok(&[]);
        let e = p.set_si("machine.dry_friction", f64::NAN).unwrap_err();
        out_of_range_on(&e, "machine.dry_friction");
        assert_eq!(
            p,
            ok(&[]),
            "a refused set_si leaves the params as they were"
        );
    }

    // ---- missing keys ----

    #[test]
    fn missing_required_key() {
        let e = err_text(&BASE.replace("mass = \"34 kg\"\n", ""));
        assert!(matches!(e, ConfigError::MissingKey { .. }), "{e}");
        says(&e, &["machine.mass", "kg"]);
        let e = err_text(&BASE.replace("switch_at = \"0.20 m\"\n", ""));
        says(&e, &["recovery.switch_at"]);
        let e = err_text(&BASE.replace("dead_volume_exhaust = \"7.56e-5 m3\"\n", ""));
        says(&e, &["cylinder.dead_volume_exhaust"]);
    }

    #[test]
    fn missing_table() {
        let text = BASE.replace("[machine]", "[machinery]");
        let e = err_text(&text);
        // The misspelt table is the first complaint.
        says(&e, &["machinery", "line 2"]);
        let cut = BASE.find("[recovery]").unwrap();
        let e = err_text(&BASE[..cut]);
        assert!(matches!(e, ConfigError::MissingKey { .. }), "{e}");
        says(&e, &["recovery", "volume"]);
        let cut = BASE.find("[lines.exhaust]").unwrap();
        let end = BASE.find("[recovery]").unwrap();
        let e = err_text(&format!("{}{}", &BASE[..cut], &BASE[end..]));
        says(&e, &["lines.exhaust", "flow_coefficient"]);
    }

    // ---- unknown keys ----

    #[test]
    fn unknown_key_names_path_and_line() {
        let text = BASE.replace("precharge = \"400 kPa\"", "presharge = \"400 kPa\"");
        let e = err_text(&text);
        assert!(matches!(e, ConfigError::UnknownKey { .. }), "{e}");
        let line = text
            .lines()
            .position(|l| l.starts_with("presharge"))
            .unwrap()
            + 1;
        says(
            &e,
            &["recovery.presharge", &format!("line {line}"), "precharge"],
        );
    }

    #[test]
    fn unknown_key_in_nested_and_top_level_tables() {
        let text = BASE.replace("flow_coefficient = 0.24", "flow_coefficent = 0.24");
        says(&err_text(&text), &["lines.supply.flow_coefficent", "line"]);
        let e = err_text(&format!("{BASE}\n[lines.vent]\narea = 1e-5\n"));
        says(&e, &["lines.vent", "line"]);
        let e = err_text(&format!("{BASE}\n[extras]\nx = 1\n"));
        says(&e, &["`extras`", "machine", "check the spelling"]);
        let e = err_text(&format!("{BASE}\n[design.limits]\npeak = 1\n"));
        // [design] without its keys: either the unknown key or a missing key is reported,
        // and the unknown one comes first.
        says(&e, &["design.limits.peak"]);
    }

    #[test]
    fn unknown_key_via_override() {
        let e = err(&[("recovery.presharge", "400kPa")]);
        assert!(matches!(e, ConfigError::UnknownKey { .. }), "{e}");
        says(&e, &["recovery.presharge", "--set"]);
        let e = err(&[("nonsense.key", "1")]);
        says(&e, &["nonsense", "--set"]);
    }

    // ---- sizes, signs, ranges ----

    #[test]
    fn sizes_must_be_positive() {
        for (key, v) in [
            ("machine.mass", "0"),
            ("machine.mass", "-1 kg"),
            ("cylinder.bore", "0 mm"),
            ("cylinder.stroke", "-0.5 m"),
            ("recovery.volume", "0 cm3"),
            ("lines.supply.area", "0 mm2"),
            ("lines.exhaust.area", "-1 mm2"),
        ] {
            let e = err(&[(key, v)]);
            out_of_range_on(&e, key);
            // Positive, with a plausibility ceiling for some keys: "> 0" or "(0, ...".
            let msg = e.to_string();
            assert!(
                msg.contains(v) && (msg.contains("> 0") || msg.contains("(0, ")),
                "{msg}"
            );
        }
    }

    #[test]
    fn zero_dead_volume_is_refused_with_advice() {
        for key in ["cylinder.dead_volume_work", "cylinder.dead_volume_exhaust"] {
            let e = err(&[(key, "0 cm3")]);
            out_of_range_on(&e, key);
            says(&e, &["vanish", "cm3"]);
        }
    }

    /// Absurd sizes are refused, not simulated (found by the bad-input corpus: a 1e300 m
    /// stroke ran and "stopped").
    #[test]
    fn absurd_sizes_are_refused() {
        for (key, v) in [
            ("cylinder.stroke", "1e300"),
            ("cylinder.bore", "3 m"),
            ("machine.mass", "1e9 kg"),
            ("recovery.volume", "20 m3"),
            ("cylinder.dead_volume_work", "2 m3"),
            ("machine.dry_friction", "1e7 N"),
        ] {
            let e = err(&[(key, v)]);
            out_of_range_on(&e, key);
        }
    }

    #[test]
    fn friction_non_negative() {
        for key in ["machine.dry_friction", "machine.viscous_friction"] {
            let e = err(&[(key, "-1")]);
            out_of_range_on(&e, key);
            says(&e, &["[0, "]);
        }
        ok(&[
            ("machine.dry_friction", "0"),
            ("machine.viscous_friction", "0"),
        ]);
    }

    #[test]
    fn pressures_at_most_rated() {
        for key in [
            "supply.pressure",
            "recovery.precharge",
            "cylinder.initial_pressure_exhaust",
        ] {
            let e = err(&[(key, "12 barg")]);
            out_of_range_on(&e, key);
            says(&e, &["12 barg", "cylinder.rated_pressure", "1101325 Pa"]);
        }
        // Raising the rating lets them through.
        ok(&[
            ("cylinder.rated_pressure", "16 barg"),
            ("supply.pressure", "12 barg"),
        ]);
    }

    #[test]
    fn pressures_positive_absolute() {
        let e = err(&[("recovery.precharge", "-2 barg")]);
        out_of_range_on(&e, "recovery.precharge");
        says(&e, &["-2 barg", "> 0 Pa", "absolute"]);
        let e = err(&[("supply.pressure", "0")]);
        out_of_range_on(&e, "supply.pressure");
        let e = err(&[("ambient.pressure", "1 barg")]);
        says(&e, &["ambient.pressure", "absolute"]);
    }

    #[test]
    fn rod_smaller_than_bore() {
        let e = err(&[("cylinder.rod", "32 mm")]);
        out_of_range_on(&e, "cylinder.rod");
        says(&e, &["\"32 mm\"", "cylinder.bore = 0.032 m"]);
        let e = err(&[("cylinder.rod", "-1 mm")]);
        out_of_range_on(&e, "cylinder.rod");
        ok(&[("cylinder.rod", "0")]);
    }

    #[test]
    fn line_coefficients() {
        for v in ["0", "1.5", "-0.1"] {
            let e = err(&[("lines.supply.flow_coefficient", v)]);
            out_of_range_on(&e, "lines.supply.flow_coefficient");
            says(&e, &["(0, 1]"]);
        }
        ok(&[("lines.supply.flow_coefficient", "1")]);
        let iso = |b: &str, m: &str| {
            let text = format!(
                "{BASE}\n[lines.recovery]\nsonic_conductance = \"0.5 l/(s*bar)\"\ncritical_ratio = {b}\nexponent = {m}\n"
            );
            parse_str(&text, &[])
        };
        assert!(iso("0", "0.5").is_ok());
        let e = iso("1", "0.5").unwrap_err();
        out_of_range_on(&e, "lines.recovery.critical_ratio");
        says(&e, &["[0, 1)"]);
        let e = iso("0.3", "0").unwrap_err();
        out_of_range_on(&e, "lines.recovery.exponent");
        let e = err(&[
            ("lines.recovery.sonic_conductance", "0 dm3/(s*bar)"),
            ("lines.recovery.critical_ratio", "0.3"),
        ]);
        out_of_range_on(&e, "lines.recovery.sonic_conductance");
    }

    #[test]
    fn line_forms_exclusive_and_complete() {
        let e = err(&[("lines.supply.sonic_conductance", "0.5 l/(s*bar)")]);
        says(&e, &["lines.supply", "not both"]);
        let e = err(&[("lines.recovery.critical_ratio", "0.3")]);
        assert!(matches!(e, ConfigError::MissingKey { .. }), "{e}");
        says(&e, &["lines.recovery.sonic_conductance"]);
        let e = err_text(&BASE.replace("flow_coefficient = 0.24\n", ""));
        says(&e, &["lines.supply.flow_coefficient"]);
    }

    #[test]
    fn switch_at_within_stroke_in_machine_coordinates() {
        let e = err(&[("recovery.switch_at", "0.6 m")]);
        out_of_range_on(&e, "recovery.switch_at");
        says(&e, &["[0, 0.5] m"]);
        // With an offset the stroke spans [offset, offset + stroke].
        ok(&[
            ("machine.coordinate_offset", "0.3 m"),
            ("recovery.switch_at", "0.6 m"),
        ]);
        let e = err(&[("machine.coordinate_offset", "0.3 m")]);
        out_of_range_on(&e, "recovery.switch_at");
        says(&e, &["[0.3, 0.8] m"]);
    }

    #[test]
    fn supply_precharge_needs_supply_pressure() {
        let e = err(&[
            ("recovery.precharge_source", "supply"),
            ("recovery.precharge", "700 kPa"),
        ]);
        out_of_range_on(&e, "recovery.precharge");
        says(&e, &["supply.pressure", "recovered"]);
        ok(&[("recovery.precharge_source", "supply")]);
        ok(&[("recovery.precharge", "700 kPa")]);
    }

    #[test]
    fn bad_choice_strings() {
        let e = err(&[("recovery.precharge_source", "compressor")]);
        says(
            &e,
            &["recovery.precharge_source", "\"recovered\"", "\"supply\""],
        );
        let e = err(&[("recovery.connection", "eq8")]);
        says(&e, &["recovery.connection", "\"paper-eq8\""]);
        let p = ok(&[("recovery.connection", "paper-eq8")]);
        assert_eq!(p.recovery.connection, Connection::PaperEq8);
    }

    #[test]
    fn temperatures_positive() {
        for key in [
            "supply.temperature",
            "ambient.temperature",
            "heat.wall_temperature",
        ] {
            let mut pairs = vec![(key, "-300 degC")];
            if key.starts_with("heat") {
                pairs.push(("heat.coefficient", "10"));
            }
            let e = err(&pairs);
            out_of_range_on(&e, key);
            says(&e, &["-300 degC", "> 0 K"]);
        }
    }

    #[test]
    fn gas_constants() {
        for v in ["1", "2", "0.9"] {
            let e = err(&[("gas.adiabatic_index", v)]);
            out_of_range_on(&e, "gas.adiabatic_index");
            says(&e, &["(1, 2)"]);
        }
        out_of_range_on(&err(&[("gas.gas_constant", "0")]), "gas.gas_constant");
    }

    #[test]
    fn heat_table() {
        let e = err(&[("heat.wall_temperature", "300 K")]);
        says(&e, &["heat.coefficient"]);
        let p = ok(&[("heat.coefficient", "10 W/(m2*K)")]);
        assert_eq!(p.heat.unwrap().coefficient_w_m2_k, 10.0);
        let e = err(&[("heat.coefficient", "-1")]);
        out_of_range_on(&e, "heat.coefficient");
    }

    #[test]
    fn solver_settings() {
        for (key, v, range) in [
            ("solver.rtol", "0", "(0, 0.1]"),
            ("solver.rtol", "0.2", "(0, 0.1]"),
            ("solver.atol", "0", "> 0"),
            ("solver.linear_band", "0.1", "(0, 0.1)"),
            ("solver.linear_band", "0", "(0, 0.1)"),
            ("solver.max_steps", "0", ">= 1"),
            ("solver.max_steps", "1.5", "whole number"),
            ("solver.max_steps", "-3", "whole number"),
            ("solver.max_time", "0 s", "> 0"),
        ] {
            let e = err(&[(key, v)]);
            out_of_range_on(&e, key);
            says(&e, &[range]);
        }
        let p = ok(&[("solver.max_steps", "10"), ("solver.rtol", "0.1")]);
        assert_eq!(p.solver.max_steps, 10);
    }

    // ---- design ----

    fn design(extra: &[(&str, &str)]) -> Vec<(String, String)> {
        let mut v = sets(&[
            ("design.target_x", "0.40 m"),
            ("design.tolerance", "2 mm"),
            ("design.precharge", r#"["1 barg", "6 barg"]"#),
            ("design.volume", r#"["20 cm3", "200 cm3"]"#),
            ("design.switch_at", r#"["0.1 m", "0.3 m"]"#),
        ]);
        v.extend(sets(extra));
        v
    }

    #[test]
    fn design_checks() {
        let p = parse_str(BASE, &design(&[])).unwrap();
        assert_eq!(p.design.unwrap().precharge_pa.hi, 701_325.0);
        let e = parse_str(
            BASE,
            &design(&[("design.volume", r#"["200 cm3", "20 cm3"]"#)]),
        )
        .unwrap_err();
        says(&e, &["design.volume", "lo <= hi", "200 cm3"]);
        let e = parse_str(
            BASE,
            &design(&[("design.precharge", r#"["1 barg", "12 barg"]"#)]),
        )
        .unwrap_err();
        assert!(matches!(e, ConfigError::Bound { .. }), "{e}");
        says(
            &e,
            &[
                "design.precharge",
                "upper",
                "12 barg",
                "cylinder.rated_pressure",
            ],
        );
        let e = parse_str(
            BASE,
            &design(&[("design.volume", r#"["0 cm3", "20 cm3"]"#)]),
        )
        .unwrap_err();
        says(&e, &["design.volume", "lower", "(0, "]);
        let e = parse_str(
            BASE,
            &design(&[("design.switch_at", r#"["0.1 m", "0.7 m"]"#)]),
        )
        .unwrap_err();
        says(&e, &["design.switch_at", "upper", "0.7 m", "[0, 0.5] m"]);
        let e = parse_str(BASE, &design(&[("design.target_x", "0.6 m")])).unwrap_err();
        out_of_range_on(&e, "design.target_x");
        says(&e, &["[0, 0.5] m"]);
        let e = parse_str(BASE, &design(&[("design.tolerance", "0 mm")])).unwrap_err();
        out_of_range_on(&e, "design.tolerance");
        let e = parse_str(BASE, &design(&[("design.volume", r#"["20 cm3"]"#)])).unwrap_err();
        says(&e, &["design.volume", "[lo, hi]"]);
        let e = parse_str(BASE, &design(&[("design.limits.peak_pressure", "0 Pa")])).unwrap_err();
        out_of_range_on(&e, "design.limits.peak_pressure");
        let e = err(&[("design.target_x", "0.4 m")]);
        assert!(matches!(e, ConfigError::MissingKey { .. }), "{e}");
        says(&e, &["design.tolerance"]);
    }

    // ---- economics ----

    #[test]
    fn economics() {
        let base = [
            ("economics.cycles_per_hour", "600"),
            ("economics.specific_energy", "0.12 kWh/Nm3"),
            ("economics.energy_price", "0.2"),
        ];
        let p = ok(&base);
        assert_eq!(p.economics.unwrap().specific_energy_kwh_nm3, 0.12);
        let mut v = base.to_vec();
        v[1].1 = "0.12";
        assert_eq!(ok(&v).economics.unwrap().specific_energy_kwh_nm3, 0.12);
        v.push(("economics.hours_per_year", "9000"));
        out_of_range_on(&err(&v), "economics.hours_per_year");
        let e = err(&base[..2]);
        says(&e, &["economics.energy_price"]);
        let mut v = base.to_vec();
        v.push(("economics.currency", "\"USD\""));
        assert_eq!(ok(&v).economics.unwrap().currency, "USD");
    }

    // ---- calibration ----

    #[test]
    fn calibration_checks() {
        let p = ok(&[(
            "calibration.\"machine.dry_friction\"",
            r#"["0 N", "400 N"]"#,
        )]);
        assert_eq!(
            p.calibration.unwrap().bounds,
            vec![(
                "machine.dry_friction".to_string(),
                Bounds { lo: 0.0, hi: 400.0 }
            )]
        );
        let e = err(&[("calibration.\"machine.dry_frict\"", r#"["0 N", "400 N"]"#)]);
        assert!(matches!(e, ConfigError::UnknownKey { .. }), "{e}");
        says(&e, &["machine.dry_frict", "parameter key"]);
        let e = err(&[(
            "calibration.\"machine.dry_friction\"",
            r#"["400 N", "0 N"]"#,
        )]);
        says(&e, &["machine.dry_friction", "lo <= hi"]);
        let e = err(&[(
            "calibration.\"machine.dry_friction\"",
            r#"["-10 N", "400 N"]"#,
        )]);
        assert!(matches!(e, ConfigError::Bound { .. }), "{e}");
        says(&e, &["machine.dry_friction", "lower", "-10 N", "[0, "]);
        let e = err(&[("calibration.\"machine.mass\"", r#"["30 kg", "40 m"]"#)]);
        says(&e, &["machine.mass", "40 m"]);
        // A key that does not apply to this config (mu-f line, ISO field).
        let e = err(&[("calibration.\"lines.supply.critical_ratio\"", "[0.1, 0.5]")]);
        assert!(matches!(e, ConfigError::NotApplicable { .. }), "{e}");
        says(&e, &["lines.supply.critical_ratio", "mu-f"]);
    }

    #[test]
    fn calibration_bounds_not_checked_against_other_keys() {
        // Switch bounds reach past the current stroke: calibrating the stroke may move it.
        let mut p = ok(&[
            (
                "calibration.\"recovery.switch_at\"",
                r#"["0.1 m", "0.45 m"]"#,
            ),
            ("calibration.\"cylinder.stroke\"", r#"["0.4 m", "0.6 m"]"#),
        ]);
        p.set_si("cylinder.stroke", 0.42).unwrap();
        assert_eq!(p.cylinder.stroke_m, 0.42);
    }

    // ---- overrides ----

    #[test]
    fn parse_override_splits_at_first_equals() {
        assert_eq!(
            parse_override("recovery.precharge=400kPa").unwrap(),
            ("recovery.precharge".to_string(), "400kPa".to_string())
        );
        assert_eq!(
            parse_override(" a.b = x=y ").unwrap(),
            ("a.b".to_string(), "x=y".to_string())
        );
        says(&parse_override("novalue").unwrap_err(), &["KEY=VALUE"]);
        says(&parse_override("=3").unwrap_err(), &["empty"]);
        says(&parse_override("a..b=3").unwrap_err(), &["empty segment"]);
    }

    #[test]
    fn override_values() {
        // A unit string, a bare number (SI), a quoted TOML string.
        assert_eq!(
            ok(&[("recovery.precharge", "500kPa")])
                .recovery
                .precharge_pa,
            5e5
        );
        assert_eq!(
            ok(&[("recovery.precharge", "500000")])
                .recovery
                .precharge_pa,
            5e5
        );
        assert_eq!(
            ok(&[("recovery.precharge", "\"5 bar\"")])
                .recovery
                .precharge_pa,
            5e5
        );
        assert_eq!(ok(&[("machine.mass", "40.5")]).machine.mass_kg, 40.5);
        // A plain word for a choice.
        let p = ok(&[("recovery.precharge_source", "supply")]);
        assert_eq!(p.recovery.precharge_source, PrechargeSource::Supply);
        // A path into a missing table creates it.
        let p = ok(&[("heat.coefficient", "15")]);
        assert_eq!(p.heat.unwrap().coefficient_w_m2_k, 15.0);
        let p = ok(&[
            ("lines.recovery.area", "1e-5"),
            ("lines.recovery.flow_coefficient", "0.5"),
        ]);
        assert_ne!(p.lines.recovery, p.lines.exhaust);
        // Ambient set from the command line shifts gauge values in the file.
        let text = BASE.replace("\"400 kPa\"", "\"3 barg\"");
        let p = parse_str(&text, &sets(&[("ambient.pressure", "90 kPa")])).unwrap();
        assert_eq!(p.recovery.precharge_pa, 390_000.0);
        // Through a value that is not a table.
        let e = err(&[("machine.mass.unit", "kg")]);
        assert!(matches!(e, ConfigError::BadOverride { .. }), "{e}");
        says(&e, &["machine.mass", "not a table"]);
        // Errors on an overridden value say so.
        let e = err(&[("recovery.precharge", "2 MPa")]);
        says(&e, &["recovery.precharge", "from --set", "2 MPa"]);
    }

    #[test]
    fn syntax_error_has_a_line() {
        let e = err_text("[machine]\nmass = = 3\n");
        assert!(matches!(e, ConfigError::Syntax { .. }), "{e}");
        says(&e, &["line 2"]);
    }

    #[test]
    fn io_error_names_the_file() {
        let e = load(Path::new("/nonexistent/recovol.toml"), &[]).unwrap_err();
        assert!(matches!(e, ConfigError::Io { .. }), "{e}");
        says(&e, &["/nonexistent/recovol.toml"]);
    }

    #[test]
    fn a_section_that_is_not_a_table() {
        let e = err_text(&format!("gas = 3\n{BASE}"));
        says(&e, &["gas", "must be a table"]);
    }

    // ---- set_si / get_si / key_dim ----

    #[test]
    fn set_si_validates_and_restores() {
        let mut p = ok(&[]);
        p.set_si("recovery.precharge", 7e5).unwrap();
        assert_eq!(p.get_si("recovery.precharge").unwrap(), 7e5);
        let before = p.clone();
        let e = p.set_si("recovery.precharge", 2e6).unwrap_err();
        out_of_range_on(&e, "recovery.precharge");
        says(&e, &["2000000 Pa", "cylinder.rated_pressure"]);
        assert_eq!(p, before);
        let e = p.set_si("cylinder.bore", 0.01).unwrap_err();
        out_of_range_on(&e, "cylinder.rod");
        assert_eq!(p, before);
        let e = p.set_si("recovery.presharge", 1.0).unwrap_err();
        assert!(matches!(e, ConfigError::UnknownParam { .. }), "{e}");
        says(&e, &["recovery.presharge"]);
        let e = p.set_si("machine.precharge", 1.0).unwrap_err();
        says(&e, &["did you mean recovery.precharge"]);
        let e = p.set_si("heat.coefficient", 1.0).unwrap_err();
        assert!(matches!(e, ConfigError::NotApplicable { .. }), "{e}");
        let e = p.get_si("lines.supply.sonic_conductance").unwrap_err();
        says(&e, &["mu-f"]);
        p.set_si("solver.max_steps", 500.0).unwrap();
        assert_eq!(p.solver.max_steps, 500);
        assert!(p.set_si("solver.max_steps", 2.5).is_err());
        assert_eq!(p.solver.max_steps, 500);
    }

    #[test]
    fn set_si_exhaust_line_carries_the_default_recovery_line() {
        let mut p = ok(&[]);
        p.set_si("lines.exhaust.flow_coefficient", 0.4).unwrap();
        assert_eq!(p.get_si("lines.recovery.flow_coefficient").unwrap(), 0.4);
        p.set_si("lines.recovery.flow_coefficient", 0.5).unwrap();
        p.set_si("lines.exhaust.flow_coefficient", 0.3).unwrap();
        assert_eq!(p.get_si("lines.recovery.flow_coefficient").unwrap(), 0.5);
        // A refused exhaust value leaves the recovery line alone too.
        let mut q = ok(&[]);
        let before = q.clone();
        assert!(q.set_si("lines.exhaust.flow_coefficient", 2.0).is_err());
        assert_eq!(q, before);
    }

    #[test]
    fn key_dims() {
        assert_eq!(key_dim("recovery.volume"), Some(Dim::Volume));
        assert_eq!(key_dim("recovery.precharge"), Some(Dim::Pressure));
        assert_eq!(key_dim("machine.mass"), Some(Dim::Mass));
        assert_eq!(
            key_dim("machine.viscous_friction"),
            Some(Dim::ViscousFriction)
        );
        assert_eq!(
            key_dim("lines.recovery.sonic_conductance"),
            Some(Dim::SonicConductance)
        );
        assert_eq!(key_dim("recovery.precharge_source"), None);
        assert_eq!(key_dim("x_stop_1"), None);
        // Every key has a dimension and a unique name.
        let keys = param_keys();
        for (i, k) in keys.iter().enumerate() {
            assert!(key_dim(k).is_some());
            assert!(!keys[..i].contains(k), "{k} twice");
        }
    }
}
