//! The one key table: every config key with its unit kind, range, default, advice and the
//! `Params` field it reaches. Parsing, validation, `get_si`/`set_si` and writing all read it.

use crate::params::{Bounds, Connection, InitialState, Orifice, Params, PrechargeSource};
use crate::units::{self, Dim};

mod lookup;

pub(crate) use lookup::{allowed_names, closest, keys, keys_in, param, spec_of, unknown_param};
pub use lookup::{in_own_range, key_dim, param_keys};

/// An allowed interval of a numeric key (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Range {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

const INF: f64 = f64::INFINITY;
const ANY: Range = range(-INF, true, INF, true);
const POS: Range = range(0.0, true, INF, true);
const NONNEG: Range = range(0.0, false, INF, true);

const fn range(lo: f64, lo_open: bool, hi: f64, hi_open: bool) -> Range {
    Range {
        lo,
        lo_open,
        hi,
        hi_open,
    }
}

impl Range {
    pub(crate) fn contains(&self, x: f64) -> bool {
        let above = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        let below = if self.hi_open {
            x < self.hi
        } else {
            x <= self.hi
        };
        x.is_finite() && above && below
    }

    /// `(0, 1] m`, `>= 0 N`, `any finite value`.
    pub(crate) fn show(&self, dim: Dim) -> String {
        let n = units::format_number;
        let unit = match dim.si_unit() {
            "" => String::new(),
            u => format!(" {u}"),
        };
        let lo = if self.lo_open { ">" } else { ">=" };
        let hi = if self.hi_open { "<" } else { "<=" };
        match (self.lo.is_finite(), self.hi.is_finite()) {
            (false, false) => "any finite value".to_string(),
            (true, false) => format!("{lo} {}{unit}", n(self.lo)),
            (false, true) => format!("{hi} {}{unit}", n(self.hi)),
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

/// Which part of a config a key belongs to: `validate` checks the plant first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Part {
    Plant,
    Design,
    Economics,
}

/// Dimension, range and advice of a numeric key: what `validate` checks.
pub(crate) struct Spec {
    pub(crate) dim: Dim,
    pub(crate) range: Range,
    pub(crate) part: Part,
    pub(crate) advice: &'static str,
}

/// The value a numeric key takes when the config leaves it out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Fill {
    /// No default: the key must be given.
    Required,
    /// This SI value.
    Value(f64),
    /// `ambient.pressure`.
    AmbientPressure,
    /// `ambient.pressure` + this many Pa (a gauge default).
    AboveAmbient(f64),
    /// `ambient.temperature`.
    AmbientTemperature,
    /// `machine.coordinate_offset`: the home position (the piston's start).
    Home,
    /// Optional: absent means "not set" (a design limit).
    Unset,
}

/// Where a key's value lives in `Params`; Err (why not) when that part is absent or the
/// line is given in the other flow law. `get_mut` creates an unset optional value.
pub(crate) struct Access<T: 'static> {
    pub(crate) get: fn(&Params) -> Result<&T, &'static str>,
    pub(crate) get_mut: fn(&mut Params) -> Result<&mut T, &'static str>,
}

/// A fixed list of strings stored as an enum.
pub(crate) struct Choice {
    pub(crate) options: &'static [&'static str],
    pub(crate) default: usize,
    pub(crate) get: fn(&Params) -> usize,
    pub(crate) set: fn(&mut Params, usize),
}

/// What a key holds.
pub(crate) enum Kind {
    /// A physical quantity: a TOML number (SI) or a string with a unit.
    Num {
        spec: Spec,
        fill: Fill,
        at: Access<f64>,
    },
    /// `solver.max_steps`: a whole number.
    Steps {
        spec: Spec,
        default: usize,
        at: Access<usize>,
    },
    /// A search interval `[lo, hi]` of the plant key `target`: required, or when `optional`
    /// absent means `target` is not a design variable.
    Bounds {
        dim: Dim,
        target: &'static str,
        optional: bool,
        at: Access<Bounds>,
    },
    Choice(Choice),
    Flag {
        default: bool,
        at: Access<bool>,
    },
    Text {
        default: &'static str,
        at: Access<String>,
    },
    /// A string that must be given (`calibration.fit.data`, `calibration.fit.data_sha256`).
    Name {
        at: Access<String>,
    },
    /// A list of parameter keys that must be given (`calibration.fit.keys`).
    KeyList {
        at: Access<Vec<String>>,
    },
    /// A list of bare SI numbers that must be given (`calibration.fit.values`).
    Vector {
        at: Access<Vec<f64>>,
    },
    /// An array of rows of bare SI numbers that must be given (`calibration.fit.covariance`).
    Matrix {
        at: Access<Vec<Vec<f64>>>,
    },
    /// A whole number >= 1 that must be given and is no parameter (`calibration.fit.dof`).
    Count {
        at: Access<usize>,
    },
}

/// One config key: its full dotted path and what it holds.
pub(crate) struct Key {
    pub(crate) name: &'static str,
    pub(crate) kind: Kind,
}

impl Key {
    /// The range spec of a numeric key (None for choices, flags, text and bounds).
    pub(crate) fn spec(&self) -> Option<&Spec> {
        match &self.kind {
            Kind::Num { spec, .. } | Kind::Steps { spec, .. } => Some(spec),
            _ => None,
        }
    }

    /// The table the key sits in and its own name: `("lines.supply", "area")`.
    pub(crate) fn split(&self) -> (&'static str, &'static str) {
        self.name.rsplit_once('.').unwrap_or(("", self.name))
    }
}

/// A top-level table and, when it must be given, what it needs (for the error message).
pub(crate) struct Section {
    pub(crate) name: &'static str,
    pub(crate) needs: Option<&'static str>,
}

/// The top-level tables in the order a config is written back.
pub(crate) static SECTIONS: &[Section] = &[
    sect("machine", Some("mass, dry_friction and viscous_friction")),
    sect(
        "cylinder",
        Some("bore, rod, stroke, dead_volume_work and dead_volume_exhaust"),
    ),
    sect(
        "supply",
        Some("pressure (and temperature, default the ambient one)"),
    ),
    sect("ambient", None),
    sect(
        "lines",
        Some("[lines.supply] and [lines.exhaust] sub-tables"),
    ),
    sect("recovery", Some("volume, precharge and switch_at")),
    sect("gas", None),
    sect("heat", None),
    sect("solver", None),
    sect("cycle", None),
    sect("design", None),
    sect("economics", None),
    sect("calibration", None),
];

const fn sect(name: &'static str, needs: Option<&'static str>) -> Section {
    Section { name, needs }
}

/// The three lines, in order; `lines.recovery` defaults to `lines.exhaust`.
pub(crate) const LINES: [&str; 3] = ["supply", "exhaust", "recovery"];
/// The keys of the paper's mu-f form; the others of a line are ISO 6358.
pub(crate) const MUF_KEYS: [&str; 2] = ["area", "flow_coefficient"];

const P_ADV: &str = "pressures are absolute and must be positive; write a gauge pressure with a gauge unit such as \"5 barg\"";
const T_ADV: &str = "temperatures are absolute and must be positive: write Celsius as \"20 degC\"";
const DEAD_ADV: &str = "a zero dead volume makes the chamber vanish at the end of the stroke (its pressure rate becomes infinite): give the volume of the port and the tubing up to the valve, typically a few cm3";
const MU_ADV: &str =
    "the flow coefficient mu is a fraction of the area: 0.2-0.8 for a real line, at most 1";
const B_ADV: &str = "the ISO 6358 critical pressure ratio b lies in [0, 1) (0.528 for an ideal nozzle; catalogues give 0.2-0.5)";
const NO_HEAT: &str = "the config has no [heat] table (adiabatic chambers)";
const NO_DESIGN: &str = "the config has no [design] table";
const NO_LIMIT: &str = "[design.limits] does not set this limit";
const NO_BOUNDS: &str = "[design] does not bound this key (it is not a design variable)";
const NO_ECON: &str = "the config has no [economics] table";
const NO_FIT: &str = "the config has no [calibration.fit] table";

/// Both accessors of a field path: `at!(p => p.machine.mass_kg)`, or of a field of an optional
/// part: `at!(p.heat, NO_HEAT, h => h.coefficient_w_m2_k)`.
macro_rules! at {
    ($p:ident => $path:expr) => {
        Access {
            get: |$p| Ok(&$path),
            get_mut: |$p| Ok(&mut $path),
        }
    };
    ($p:ident . $part:ident, $why:expr, $x:ident => $path:expr) => {
        Access {
            get: |$p| $p.$part.as_ref().map(|$x| &$path).ok_or($why),
            get_mut: |$p| $p.$part.as_mut().map(|$x| &mut $path).ok_or($why),
        }
    };
}

/// A field of `[calibration.fit]`.
macro_rules! fit_at {
    ($field:ident) => {
        Access {
            get: |p| {
                let c = p.calibration.as_ref().and_then(|c| c.fit.as_ref());
                c.map(|f| &f.$field).ok_or(NO_FIT)
            },
            get_mut: |p| {
                let c = p.calibration.as_mut().and_then(|c| c.fit.as_mut());
                c.map(|f| &mut f.$field).ok_or(NO_FIT)
            },
        }
    };
}

/// A design limit: an `Option<f64>` in `[design.limits]`.
macro_rules! limit {
    ($field:ident) => {
        Access {
            get: |p| {
                let d = p.design.as_ref().ok_or(NO_DESIGN)?;
                d.limits.$field.as_ref().ok_or(NO_LIMIT)
            },
            get_mut: |p| {
                let d = p.design.as_mut().ok_or(NO_DESIGN)?;
                Ok(d.limits.$field.get_or_insert(f64::NAN))
            },
        }
    };
}

/// Optional design bounds: an `Option<Bounds>` in `[design]`.
macro_rules! opt_bounds {
    ($field:ident) => {
        Access {
            get: |p| {
                let d = p.design.as_ref().ok_or(NO_DESIGN)?;
                d.$field.as_ref().ok_or(NO_BOUNDS)
            },
            get_mut: |p| {
                let d = p.design.as_mut().ok_or(NO_DESIGN)?;
                Ok(d.$field.get_or_insert(Bounds {
                    lo: f64::NAN,
                    hi: f64::NAN,
                }))
            },
        }
    };
}

/// A field of one flow-law form of a line; Err names the form the line is given in.
macro_rules! orifice_at {
    ($line:ident, $variant:ident, $field:ident, $other:expr) => {
        Access {
            get: |p| match &p.lines.$line {
                Orifice::$variant { $field, .. } => Ok($field),
                _ => Err(concat!("lines.", stringify!($line), $other)),
            },
            get_mut: |p| match &mut p.lines.$line {
                Orifice::$variant { $field, .. } => Ok($field),
                _ => Err(concat!("lines.", stringify!($line), $other)),
            },
        }
    };
}

const fn num(name: &'static str, spec: Spec, fill: Fill, at: Access<f64>) -> Key {
    Key {
        name,
        kind: Kind::Num { spec, fill, at },
    }
}

const fn spec(dim: Dim, range: Range, part: Part, advice: &'static str) -> Spec {
    Spec {
        dim,
        range,
        part,
        advice,
    }
}

const fn plant(dim: Dim, range: Range, advice: &'static str) -> Spec {
    spec(dim, range, Part::Plant, advice)
}

macro_rules! line_keys {
    ($($line:ident),*) => {
        [$(
            num(concat!("lines.", stringify!($line), ".area"),
                plant(Dim::Area, POS, "the line's effective area must be positive, e.g. \"78.5 mm2\""),
                Fill::Required, orifice_at!($line, MuF, area_m2, " is given in the ISO 6358 form (sonic_conductance, critical_ratio, exponent)")),
            num(concat!("lines.", stringify!($line), ".flow_coefficient"),
                plant(Dim::Dimensionless, range(0.0, true, 1.0, false), MU_ADV),
                Fill::Required, orifice_at!($line, MuF, flow_coefficient, " is given in the ISO 6358 form (sonic_conductance, critical_ratio, exponent)")),
            num(concat!("lines.", stringify!($line), ".sonic_conductance"),
                plant(Dim::SonicConductance, POS, "the sonic conductance C must be positive, e.g. \"0.5 dm3/(s*bar)\""),
                Fill::Required, orifice_at!($line, Iso6358, sonic_conductance_m3_s_pa, " is given in the mu-f form (area, flow_coefficient)")),
            num(concat!("lines.", stringify!($line), ".critical_ratio"),
                plant(Dim::Dimensionless, range(0.0, false, 1.0, true), B_ADV),
                Fill::Required, orifice_at!($line, Iso6358, critical_ratio, " is given in the mu-f form (area, flow_coefficient)")),
            num(concat!("lines.", stringify!($line), ".exponent"),
                plant(Dim::Dimensionless, POS, "the ISO 6358 subsonic exponent m must be positive (0.5 by default)"),
                Fill::Value(0.5), orifice_at!($line, Iso6358, exponent, " is given in the mu-f form (area, flow_coefficient)")),
        )*]
    };
}

static LINE_KEYS: [Key; 15] = line_keys!(supply, exhaust, recovery);

/// Every key but the lines', in the order of the `Params` fields (the order of the error
/// messages' key lists and of a config written back).
static KEYS: &[Key] = &[
    num(
        "machine.mass",
        plant(
            Dim::Mass,
            range(0.0, true, 1e5, false),
            "give the reduced moving mass of the table, e.g. \"34 kg\" (at most 100 t)",
        ),
        Fill::Required,
        at!(p => p.machine.mass_kg),
    ),
    num(
        "machine.dry_friction",
        plant(
            Dim::Force,
            range(0.0, false, 1e6, false),
            "friction cannot be negative: use 0 for none (at most 1 MN)",
        ),
        Fill::Required,
        at!(p => p.machine.dry_friction_n),
    ),
    num(
        "machine.viscous_friction",
        plant(
            Dim::ViscousFriction,
            range(0.0, false, 1e6, false),
            "friction cannot be negative: use 0 for none (at most 1e6 N s/m)",
        ),
        Fill::Required,
        at!(p => p.machine.viscous_friction_n_s_m),
    ),
    num(
        "machine.seal_friction",
        plant(
            Dim::Dimensionless,
            range(0.0, false, 0.5, false),
            "the seal friction k_s is the fraction of the pressure force across the piston, k_s |p_W - p_E| F_p, that the seals add to the dry friction: 0 for none (the default), at most 0.5",
        ),
        Fill::Value(0.0),
        at!(p => p.machine.seal_friction),
    ),
    num(
        "machine.load_force",
        plant(Dim::Force, ANY, ""),
        Fill::Value(0.0),
        at!(p => p.machine.load_force_n),
    ),
    num(
        "machine.coordinate_offset",
        plant(Dim::Length, ANY, ""),
        Fill::Value(0.0),
        at!(p => p.machine.coordinate_offset_m),
    ),
    num(
        "cylinder.bore",
        plant(
            Dim::Length,
            range(0.0, true, 2.0, false),
            "the bore (piston diameter) must be positive, e.g. \"32 mm\" (at most 2 m)",
        ),
        Fill::Required,
        at!(p => p.cylinder.bore_m),
    ),
    num(
        "cylinder.rod",
        plant(
            Dim::Length,
            NONNEG,
            "the rod diameter must be >= 0 (0 for a rodless cylinder) and smaller than the bore",
        ),
        Fill::Required,
        at!(p => p.cylinder.rod_m),
    ),
    num(
        "cylinder.stroke",
        plant(
            Dim::Length,
            range(0.0, true, 20.0, false),
            "the stroke must be positive, e.g. \"500 mm\" (at most 20 m)",
        ),
        Fill::Required,
        at!(p => p.cylinder.stroke_m),
    ),
    num(
        "cylinder.dead_volume_work",
        plant(Dim::Volume, range(0.0, true, 1.0, false), DEAD_ADV),
        Fill::Required,
        at!(p => p.cylinder.dead_volume_work_m3),
    ),
    num(
        "cylinder.dead_volume_exhaust",
        plant(Dim::Volume, range(0.0, true, 1.0, false), DEAD_ADV),
        Fill::Required,
        at!(p => p.cylinder.dead_volume_exhaust_m3),
    ),
    num(
        "cylinder.initial_pressure_exhaust",
        plant(Dim::Pressure, POS, P_ADV),
        Fill::AmbientPressure,
        at!(p => p.cylinder.initial_pressure_exhaust_pa),
    ),
    num(
        "cylinder.rated_pressure",
        plant(Dim::Pressure, POS, P_ADV),
        Fill::AboveAmbient(10e5),
        at!(p => p.cylinder.rated_pressure_pa),
    ),
    Key {
        name: "cylinder.initial_state",
        kind: Kind::Choice(Choice {
            options: &["configured", "steady-cycle"],
            default: 0,
            get: |p| match p.cylinder.initial_state {
                InitialState::Configured => 0,
                InitialState::SteadyCycle => 1,
            },
            set: |p, i| {
                p.cylinder.initial_state = [InitialState::Configured, InitialState::SteadyCycle][i]
            },
        }),
    },
    num(
        "supply.pressure",
        plant(Dim::Pressure, POS, P_ADV),
        Fill::Required,
        at!(p => p.supply.pressure_pa),
    ),
    num(
        "supply.temperature",
        plant(Dim::Temperature, POS, T_ADV),
        Fill::AmbientTemperature,
        at!(p => p.supply.temperature_k),
    ),
    num(
        "ambient.pressure",
        plant(
            Dim::Pressure,
            POS,
            "the ambient pressure is absolute, 101325 Pa at sea level",
        ),
        Fill::Value(units::STANDARD_ATMOSPHERE_PA),
        at!(p => p.ambient.pressure_pa),
    ),
    num(
        "ambient.temperature",
        plant(Dim::Temperature, POS, T_ADV),
        Fill::Value(293.15),
        at!(p => p.ambient.temperature_k),
    ),
    num(
        "recovery.volume",
        plant(
            Dim::Volume,
            range(0.0, true, 10.0, false),
            "the additional volume must be positive, e.g. \"42 cm3\"",
        ),
        Fill::Required,
        at!(p => p.recovery.volume_m3),
    ),
    num(
        "recovery.precharge",
        plant(Dim::Pressure, POS, P_ADV),
        Fill::Required,
        at!(p => p.recovery.precharge_pa),
    ),
    num(
        "recovery.switch_at",
        plant(Dim::Length, ANY, ""),
        Fill::Required,
        at!(p => p.recovery.switch_at_m),
    ),
    Key {
        name: "recovery.precharge_source",
        kind: Kind::Choice(Choice {
            options: &["recovered", "supply"],
            default: 0,
            get: |p| match p.recovery.precharge_source {
                PrechargeSource::Recovered => 0,
                PrechargeSource::Supply => 1,
            },
            set: |p, i| {
                p.recovery.precharge_source = [PrechargeSource::Recovered, PrechargeSource::Supply][i]
            },
        }),
    },
    Key {
        name: "recovery.connection",
        kind: Kind::Choice(Choice {
            options: &["orifice", "paper-eq8"],
            default: 0,
            get: |p| match p.recovery.connection {
                Connection::Orifice => 0,
                Connection::PaperEq8 => 1,
            },
            set: |p, i| p.recovery.connection = [Connection::Orifice, Connection::PaperEq8][i],
        }),
    },
    num(
        "recovery.valve_delay",
        plant(
            Dim::Time,
            NONNEG,
            "a valve delay cannot be negative: use 0 for an ideal valve",
        ),
        Fill::Value(0.0),
        at!(p => p.recovery.valve_delay_s),
    ),
    num(
        "gas.adiabatic_index",
        plant(
            Dim::Dimensionless,
            range(1.0, true, 2.0, true),
            "k is 1.4 for air; an ideal gas has 1 < k < 2",
        ),
        Fill::Value(1.4),
        at!(p => p.gas.adiabatic_index),
    ),
    num(
        "gas.gas_constant",
        plant(Dim::GasConstant, POS, "R is 287.05 J/(kg K) for air"),
        Fill::Value(287.05),
        at!(p => p.gas.gas_constant_j_kg_k),
    ),
    num(
        "heat.coefficient",
        plant(
            Dim::HeatTransfer,
            NONNEG,
            "a heat transfer coefficient cannot be negative: leave out [heat] for adiabatic chambers",
        ),
        Fill::Required,
        at!(p.heat, NO_HEAT, h => h.coefficient_w_m2_k),
    ),
    num(
        "heat.wall_temperature",
        plant(Dim::Temperature, POS, T_ADV),
        Fill::AmbientTemperature,
        at!(p.heat, NO_HEAT, h => h.wall_temperature_k),
    ),
    num(
        "solver.rtol",
        plant(
            Dim::Dimensionless,
            range(0.0, true, 0.1, false),
            "the relative tolerance lies in (0, 0.1]; the default is 1e-6",
        ),
        Fill::Value(1e-6),
        at!(p => p.solver.rtol),
    ),
    num(
        "solver.atol",
        plant(
            Dim::Dimensionless,
            POS,
            "the absolute tolerance must be positive; the default is 1e-9",
        ),
        Fill::Value(1e-9),
        at!(p => p.solver.atol),
    ),
    Key {
        name: "solver.max_steps",
        kind: Kind::Steps {
            spec: plant(
                Dim::Dimensionless,
                range(1.0, false, INF, true),
                "the step budget is a whole number >= 1; the default is 100000",
            ),
            default: 100_000,
            at: at!(p => p.solver.max_steps),
        },
    },
    num(
        "solver.linear_band",
        plant(
            Dim::Dimensionless,
            range(0.0, true, 0.1, true),
            "the linearised band below sigma = 1 lies in (0, 0.1); the default is 1e-3",
        ),
        Fill::Value(1e-3),
        at!(p => p.solver.linear_band),
    ),
    num(
        "solver.max_time",
        plant(
            Dim::Time,
            POS,
            "the longest simulated time of one stroke must be positive; the default is 1000 s",
        ),
        Fill::Value(1000.0),
        at!(p => p.solver.max_time_s),
    ),
    num(
        "cycle.dwell_stop",
        plant(
            Dim::Time,
            range(0.0, false, 3600.0, false),
            "the dwell at the stop before the return cannot be negative: use 0 for none (the default), at most 3600 s",
        ),
        Fill::Value(0.0),
        at!(p => p.cycle.dwell_stop_s),
    ),
    num(
        "cycle.dwell_home",
        plant(
            Dim::Time,
            range(0.0, false, 3600.0, false),
            "the dwell at home before the next stroke cannot be negative: use 0 for none (the default is 0.5 s), at most 3600 s",
        ),
        Fill::Value(0.5),
        at!(p => p.cycle.dwell_home_s),
    ),
    num(
        "cycle.return_switch_at",
        plant(Dim::Length, ANY, ""),
        Fill::Home,
        at!(p => p.cycle.return_switch_at_m),
    ),
    num(
        "design.target_x",
        spec(Dim::Length, ANY, Part::Design, ""),
        Fill::Required,
        at!(p.design, NO_DESIGN, d => d.target_x_m),
    ),
    num(
        "design.tolerance",
        spec(
            Dim::Length,
            POS,
            Part::Design,
            "the tolerance on the stop coordinate must be positive, e.g. \"2 mm\"",
        ),
        Fill::Required,
        at!(p.design, NO_DESIGN, d => d.tolerance_m),
    ),
    bounds(
        "design.precharge",
        Dim::Pressure,
        "recovery.precharge",
        at!(p.design, NO_DESIGN, d => d.precharge_pa),
    ),
    bounds(
        "design.volume",
        Dim::Volume,
        "recovery.volume",
        at!(p.design, NO_DESIGN, d => d.volume_m3),
    ),
    bounds(
        "design.switch_at",
        Dim::Length,
        "recovery.switch_at",
        at!(p.design, NO_DESIGN, d => d.switch_at_m),
    ),
    optional_bounds(
        "design.return_switch_at",
        Dim::Length,
        "cycle.return_switch_at",
        opt_bounds!(return_switch_at_m),
    ),
    num(
        "design.limits.peak_pressure",
        spec(Dim::Pressure, POS, Part::Design, P_ADV),
        Fill::Unset,
        limit!(peak_pressure_pa),
    ),
    num(
        "design.limits.peak_deceleration",
        spec(
            Dim::Acceleration,
            POS,
            Part::Design,
            "a deceleration limit is a positive magnitude, e.g. \"5 g\"",
        ),
        Fill::Unset,
        limit!(peak_deceleration_m_s2),
    ),
    num(
        "design.limits.stroke_time",
        spec(
            Dim::Time,
            POS,
            Part::Design,
            "a stroke time limit must be positive",
        ),
        Fill::Unset,
        limit!(stroke_time_s),
    ),
    Key {
        name: "design.limits.must_hold",
        kind: Kind::Flag {
            default: false,
            at: at!(p.design, NO_DESIGN, d => d.limits.must_hold),
        },
    },
    num(
        "design.limits.cycle_time",
        spec(
            Dim::Time,
            POS,
            Part::Design,
            "a cycle time limit (forward stroke, dwells and return) must be positive, e.g. \"2.4 s\"",
        ),
        Fill::Unset,
        limit!(cycle_time_s),
    ),
    num(
        "design.limits.return_impact_velocity",
        spec(
            Dim::Velocity,
            POS,
            Part::Design,
            "the speed allowed when the return reaches home is a positive magnitude, e.g. \"0.3 m/s\"",
        ),
        Fill::Unset,
        limit!(return_impact_velocity_m_s),
    ),
    num(
        "economics.cycles_per_hour",
        econ(
            Dim::Dimensionless,
            POS,
            "give the strokes per hour as a positive number",
        ),
        Fill::Required,
        at!(p.economics, NO_ECON, e => e.cycles_per_hour),
    ),
    num(
        "economics.specific_energy",
        econ(
            Dim::SpecificEnergy,
            POS,
            "a compressor needs roughly 0.1-0.15 kWh per normal m3 at 7 bar",
        ),
        Fill::Required,
        at!(p.economics, NO_ECON, e => e.specific_energy_kwh_nm3),
    ),
    num(
        "economics.energy_price",
        econ(
            Dim::Dimensionless,
            NONNEG,
            "the price per kWh cannot be negative",
        ),
        Fill::Required,
        at!(p.economics, NO_ECON, e => e.energy_price_per_kwh),
    ),
    Key {
        name: "economics.currency",
        kind: Kind::Text {
            default: "EUR",
            at: at!(p.economics, NO_ECON, e => e.currency),
        },
    },
    num(
        "economics.hours_per_year",
        econ(
            Dim::Dimensionless,
            range(0.0, true, 8784.0, false),
            "a year has at most 8784 hours",
        ),
        Fill::Value(6000.0),
        at!(p.economics, NO_ECON, e => e.hours_per_year),
    ),
    Key {
        name: "calibration.fit.data",
        kind: Kind::Name { at: fit_at!(data) },
    },
    Key {
        name: "calibration.fit.data_sha256",
        kind: Kind::Name {
            at: fit_at!(data_sha256),
        },
    },
    Key {
        name: "calibration.fit.keys",
        kind: Kind::KeyList { at: fit_at!(keys) },
    },
    Key {
        name: "calibration.fit.values",
        kind: Kind::Vector {
            at: fit_at!(values),
        },
    },
    Key {
        name: "calibration.fit.dof",
        kind: Kind::Count { at: fit_at!(dof) },
    },
    Key {
        name: "calibration.fit.covariance",
        kind: Kind::Matrix {
            at: fit_at!(covariance),
        },
    },
];

const fn econ(dim: Dim, range: Range, advice: &'static str) -> Spec {
    spec(dim, range, Part::Economics, advice)
}

const fn bounds(name: &'static str, dim: Dim, target: &'static str, at: Access<Bounds>) -> Key {
    Key {
        name,
        kind: Kind::Bounds {
            dim,
            target,
            optional: false,
            at,
        },
    }
}

/// Bounds a `[design]` may leave out: then `target` keeps its value.
const fn optional_bounds(
    name: &'static str,
    dim: Dim,
    target: &'static str,
    at: Access<Bounds>,
) -> Key {
    Key {
        name,
        kind: Kind::Bounds {
            dim,
            target,
            optional: true,
            at,
        },
    }
}
