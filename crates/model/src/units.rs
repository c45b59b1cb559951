//! Physical quantities as configs write them: a TOML number (taken as SI) or a string with a
//! unit (`"34 kg"`, `"6.3 bar"`, `"1e-5 m3"`, `"-5 degC"`), converted to SI.
//!
//! Pressures come out absolute: a gauge unit (`barg`, `kPag`, `MPag`, `Pag`, `psig`) adds the
//! ambient pressure, which the caller passes in. `bar`, `kPa`, `psi` and the like are absolute.
//! Units are case-sensitive (`mPa` is not `MPa`); a near miss in case gets a suggestion.

use std::fmt;

/// The dimension a quantity must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Dim {
    /// kg.
    Mass,
    /// N.
    Force,
    /// Viscous friction coefficient, N s/m.
    ViscousFriction,
    /// m.
    Length,
    /// m^2.
    Area,
    /// m^3.
    Volume,
    /// Pa, absolute.
    Pressure,
    /// K.
    Temperature,
    /// s.
    Time,
    /// m/s.
    Velocity,
    /// ISO 6358 sonic conductance C, m^3/(s Pa).
    SonicConductance,
    /// m/s^2.
    Acceleration,
    /// Heat transfer coefficient, W/(m^2 K).
    HeatTransfer,
    /// Specific gas constant, J/(kg K).
    GasConstant,
    /// Compressor specific energy, kWh per normal m^3 (the one non-SI base, as `Economics` keeps it).
    SpecificEnergy,
    /// A pure number.
    Dimensionless,
}

/// Every dimension, in the order `guess` tries them.
pub const ALL_DIMS: [Dim; 16] = [
    Dim::Mass,
    Dim::Force,
    Dim::ViscousFriction,
    Dim::Length,
    Dim::Area,
    Dim::Volume,
    Dim::Pressure,
    Dim::Temperature,
    Dim::Time,
    Dim::Velocity,
    Dim::SonicConductance,
    Dim::Acceleration,
    Dim::HeatTransfer,
    Dim::GasConstant,
    Dim::SpecificEnergy,
    Dim::Dimensionless,
];

impl Dim {
    /// What the quantity is, for messages ("pressure").
    pub fn name(self) -> &'static str {
        match self {
            Dim::Mass => "mass",
            Dim::Force => "force",
            Dim::ViscousFriction => "viscous friction coefficient",
            Dim::Length => "length",
            Dim::Area => "area",
            Dim::Volume => "volume",
            Dim::Pressure => "pressure",
            Dim::Temperature => "temperature",
            Dim::Time => "time",
            Dim::Velocity => "velocity",
            Dim::SonicConductance => "sonic conductance (ISO 6358)",
            Dim::Acceleration => "acceleration",
            Dim::HeatTransfer => "heat transfer coefficient",
            Dim::GasConstant => "specific gas constant",
            Dim::SpecificEnergy => "specific energy",
            Dim::Dimensionless => "dimensionless number",
        }
    }

    /// The unit that values of this dimension have once parsed ("Pa", "m", ...).
    pub fn si_unit(self) -> &'static str {
        match self {
            Dim::Mass => "kg",
            Dim::Force => "N",
            Dim::ViscousFriction => "N s/m",
            Dim::Length => "m",
            Dim::Area => "m2",
            Dim::Volume => "m3",
            Dim::Pressure => "Pa",
            Dim::Temperature => "K",
            Dim::Time => "s",
            Dim::Velocity => "m/s",
            Dim::SonicConductance => "m3/(s Pa)",
            Dim::Acceleration => "m/s2",
            Dim::HeatTransfer => "W/(m2 K)",
            Dim::GasConstant => "J/(kg K)",
            Dim::SpecificEnergy => "kWh/Nm3",
            Dim::Dimensionless => "",
        }
    }

    /// A value as a config would write it, for advice in messages.
    pub fn example(self) -> &'static str {
        match self {
            Dim::Mass => "\"34 kg\"",
            Dim::Force => "\"60 N\"",
            Dim::ViscousFriction => "\"40 N s/m\"",
            Dim::Length => "\"32 mm\"",
            Dim::Area => "\"78.5 mm2\"",
            Dim::Volume => "\"42 cm3\"",
            Dim::Pressure => "\"630 kPa\" (absolute) or \"5.3 barg\" (gauge)",
            Dim::Temperature => "\"293.15 K\" or \"20 degC\"",
            Dim::Time => "\"5 ms\"",
            Dim::Velocity => "\"0.3 m/s\"",
            Dim::SonicConductance => "\"0.5 dm3/(s*bar)\"",
            Dim::Acceleration => "\"50 m/s2\" or \"5 g\"",
            Dim::HeatTransfer => "\"20 W/(m2*K)\"",
            Dim::GasConstant => "\"287.05 J/(kg*K)\"",
            Dim::SpecificEnergy => "\"0.12 kWh/Nm3\"",
            Dim::Dimensionless => "0.35",
        }
    }

    /// The units this dimension accepts, as a sentence fragment for messages.
    pub fn allowed_units(self) -> String {
        let list = |gauge: bool| -> Vec<&'static str> {
            units_of(self)
                .iter()
                .filter(|u| u.listed && u.gauge == gauge)
                .map(|u| u.name)
                .collect()
        };
        let absolute = list(false);
        let gauge = list(true);
        let show = |v: &[&str]| {
            v.iter()
                .map(|n| {
                    if n.is_empty() {
                        "no unit".to_string()
                    } else {
                        format!("`{n}`")
                    }
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut s = show(&absolute);
        if self == Dim::Pressure {
            s.push_str(" (absolute); ");
            s.push_str(&show(&gauge));
            s.push_str(" (gauge: the ambient pressure is added)");
        }
        s.push_str("; a bare TOML number is taken as SI");
        if !self.si_unit().is_empty() {
            s.push_str(&format!(" ({})", self.si_unit()));
        }
        s
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The SI unit name of a dimension, for messages ("Pa", "m", ...).
pub fn format_si(dim: Dim) -> &'static str {
    dim.si_unit()
}

/// A value in SI with its unit, compactly: `630000 Pa`, `1.71e-4 m3`, `0.35`.
pub fn format_value(value_si: f64, dim: Dim) -> String {
    let n = format_number(value_si);
    match dim.si_unit() {
        "" => n,
        u => format!("{n} {u}"),
    }
}

/// A number, compactly, rounded to 12 significant digits (so a computed bound reads
/// `0.6558`, not `0.6557999999999999`): plain in [1e-3, 1e7), exponent form outside.
pub fn format_number(x: f64) -> String {
    let x = if x.is_finite() && x != 0.0 {
        format!("{x:.11e}").parse().unwrap_or(x)
    } else {
        x
    };
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-3..1e7).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `x` with `digits` significant digits (at least 1), trailing zeros kept: `0.6558`,
/// `200600`, `1.500e-9` (exponent form below 1e-4 and from 1e9 on).
pub fn sig(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    // The magnitude after rounding (9.9996 at 4 digits is 10.00).
    let rounded: f64 = format!("{:.*e}", digits - 1, x).parse().unwrap_or(x);
    let mag = rounded.abs().log10().floor() as i32;
    if !(-4..9).contains(&mag) {
        return format!("{:.*e}", digits - 1, x);
    }
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    format!("{rounded:.decimals$}")
}

/// The unit a person reads a value of `dim` in, chosen by its size: name and factor
/// (si = shown * factor). kPa for pressures, mm below 1 m, cm3 below 1 L, g below 1 kg, ...
pub fn display_unit(value_si: f64, dim: Dim) -> (&'static str, f64) {
    let a = value_si.abs();
    match dim {
        Dim::Pressure if a >= 1e7 => ("MPa", 1e6),
        Dim::Pressure if a >= 1e3 || a == 0.0 => ("kPa", 1e3),
        Dim::Length if a < 1.0 => ("mm", 1e-3),
        Dim::Area if a < 1e-2 => ("mm2", 1e-6),
        Dim::Volume if a < 1e-3 => ("cm3", 1e-6),
        Dim::Volume if a < 1.0 => ("L", 1e-3),
        Dim::Mass if a < 1.0 => ("g", 1e-3),
        Dim::Force if a >= 1e4 => ("kN", 1e3),
        Dim::Time if a < 0.1 && a > 0.0 => ("ms", 1e-3),
        Dim::ViscousFriction => ("N s/m", 1.0),
        Dim::SonicConductance => ("dm3/(s bar)", 1e-8),
        Dim::HeatTransfer => ("W/(m2 K)", 1.0),
        Dim::GasConstant => ("J/(kg K)", 1.0),
        d => (d.si_unit(), 1.0),
    }
}

/// `value_si` for a person: 4 significant digits in the unit [`display_unit`] picks
/// (`200.6 kPa`, `655.8 mm`, `30.83 cm3`, `1.616 g`); JSON and CSV keep SI instead.
pub fn readable(value_si: f64, dim: Dim) -> String {
    readable_as(value_si, value_si, dim, 4)
}

/// `value_si` in the unit picked for `scale_si` (so that a range or a value and its limit
/// share one unit), with `digits` significant digits.
pub fn readable_as(value_si: f64, scale_si: f64, dim: Dim, digits: usize) -> String {
    let (unit, factor) = display_unit(scale_si, dim);
    let n = sig(value_si / factor, digits);
    if unit.is_empty() {
        n
    } else {
        format!("{n} {unit}")
    }
}

/// Significant digits that show `value` to `resolution` (at least 4): a stop coordinate
/// near 0.4 m against a 2 mm tolerance needs its hundredths of a millimetre.
pub fn digits_for(value: f64, resolution: f64) -> usize {
    if !(value.is_finite() && resolution.is_finite() && value != 0.0 && resolution > 0.0) {
        return 4;
    }
    let d = value.abs().log10().floor() - resolution.log10().floor() + 1.0;
    (d.clamp(4.0, 15.0)) as usize
}

/// A CSV cell: the shortest text that reads back as `x` rounded to 12 significant digits
/// (`293.15`, not `293.15000000000003`), exponent form outside [1e-5, 1e15).
pub fn csv_number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return if x == 0.0 { "0".into() } else { format!("{x}") };
    }
    let r: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    if (1e-5..1e15).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

/// One unit: `si = value * factor + offset (+ ambient if gauge)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    /// The unit's spelling (normalised: `N*s/m`, `dm3/(s*bar)`).
    pub name: &'static str,
    pub factor: f64,
    pub offset: f64,
    /// A gauge pressure: the ambient pressure is added.
    pub gauge: bool,
    /// Shown in the list of allowed units (aliases are not).
    listed: bool,
}

impl Unit {
    /// Convert a number in this unit to SI (absolute for pressures).
    pub fn to_si(&self, value: f64, ambient_pa: f64) -> f64 {
        let si = value * self.factor + self.offset;
        if self.gauge {
            si + ambient_pa
        } else {
            si
        }
    }
}

const fn u(name: &'static str, factor: f64) -> Unit {
    Unit {
        name,
        factor,
        offset: 0.0,
        gauge: false,
        listed: true,
    }
}
/// An alias: accepted, not listed.
const fn a(name: &'static str, factor: f64) -> Unit {
    Unit {
        name,
        factor,
        offset: 0.0,
        gauge: false,
        listed: false,
    }
}
const fn g(name: &'static str, factor: f64, listed: bool) -> Unit {
    Unit {
        name,
        factor,
        offset: 0.0,
        gauge: true,
        listed,
    }
}

const PSI_PA: f64 = 6_894.757_293_168_361;
/// Standard gravity, m/s^2 (the unit `g` of acceleration).
pub const STANDARD_GRAVITY: f64 = 9.806_65;
/// Standard atmosphere, Pa (the default ambient pressure).
pub const STANDARD_ATMOSPHERE_PA: f64 = 101_325.0;

static MASS: [Unit; 2] = [u("kg", 1.0), u("g", 1e-3)];
static FORCE: [Unit; 3] = [u("N", 1.0), u("kN", 1e3), u("daN", 10.0)];
static VISCOUS: [Unit; 5] = [
    u("N*s/m", 1.0),
    a("Ns/m", 1.0),
    a("N/(m/s)", 1.0),
    u("kg/s", 1.0),
    a("N*s/mm", 1e3),
];
static LENGTH: [Unit; 3] = [u("m", 1.0), u("cm", 1e-2), u("mm", 1e-3)];
static AREA: [Unit; 3] = [u("m2", 1.0), u("cm2", 1e-4), u("mm2", 1e-6)];
static VOLUME: [Unit; 8] = [
    u("m3", 1.0),
    u("dm3", 1e-3),
    u("l", 1e-3),
    u("L", 1e-3),
    u("cm3", 1e-6),
    u("ml", 1e-6),
    a("mL", 1e-6),
    u("mm3", 1e-9),
];
static PRESSURE: [Unit; 19] = [
    u("Pa", 1.0),
    u("kPa", 1e3),
    u("MPa", 1e6),
    u("hPa", 1e2),
    u("mbar", 1e2),
    u("bar", 1e5),
    a("bara", 1e5),
    a("bar(a)", 1e5),
    a("kPa(a)", 1e3),
    u("psi", PSI_PA),
    a("psia", PSI_PA),
    g("Pag", 1.0, true),
    g("kPag", 1e3, true),
    g("kPa(g)", 1e3, false),
    g("MPag", 1e6, true),
    g("MPa(g)", 1e6, false),
    g("barg", 1e5, true),
    g("bar(g)", 1e5, false),
    g("psig", PSI_PA, true),
];
static TEMPERATURE: [Unit; 2] = [
    u("K", 1.0),
    Unit {
        name: "degC",
        factor: 1.0,
        offset: 273.15,
        gauge: false,
        listed: true,
    },
];
static TIME: [Unit; 4] = [u("s", 1.0), u("ms", 1e-3), a("us", 1e-6), u("min", 60.0)];
static VELOCITY: [Unit; 3] = [u("m/s", 1.0), u("mm/s", 1e-3), u("m/min", 1.0 / 60.0)];
static CONDUCTANCE: [Unit; 11] = [
    u("m3/(s*Pa)", 1.0),
    a("m3/s/Pa", 1.0),
    a("m3/(Pa*s)", 1.0),
    u("dm3/(s*bar)", 1e-8),
    a("dm3/s/bar", 1e-8),
    a("dm3/(bar*s)", 1e-8),
    u("l/(s*bar)", 1e-8),
    a("l/s/bar", 1e-8),
    a("l/(bar*s)", 1e-8),
    a("L/(s*bar)", 1e-8),
    a("L/s/bar", 1e-8),
];
static ACCELERATION: [Unit; 3] = [u("m/s2", 1.0), a("mm/s2", 1e-3), u("g", STANDARD_GRAVITY)];
static HEAT: [Unit; 4] = [
    u("W/(m2*K)", 1.0),
    a("W/m2/K", 1.0),
    a("W/(K*m2)", 1.0),
    a("W/(m2K)", 1.0),
];
static GAS_CONSTANT: [Unit; 3] = [u("J/(kg*K)", 1.0), a("J/kg/K", 1.0), a("J/(K*kg)", 1.0)];
static SPECIFIC_ENERGY: [Unit; 3] = [u("kWh/Nm3", 1.0), a("kWh/m3(ANR)", 1.0), u("Wh/Nl", 1.0)];
static DIMENSIONLESS: [Unit; 2] = [u("", 1.0), u("%", 1e-2)];

fn units_of(dim: Dim) -> &'static [Unit] {
    match dim {
        Dim::Mass => &MASS,
        Dim::Force => &FORCE,
        Dim::ViscousFriction => &VISCOUS,
        Dim::Length => &LENGTH,
        Dim::Area => &AREA,
        Dim::Volume => &VOLUME,
        Dim::Pressure => &PRESSURE,
        Dim::Temperature => &TEMPERATURE,
        Dim::Time => &TIME,
        Dim::Velocity => &VELOCITY,
        Dim::SonicConductance => &CONDUCTANCE,
        Dim::Acceleration => &ACCELERATION,
        Dim::HeatTransfer => &HEAT,
        Dim::GasConstant => &GAS_CONSTANT,
        Dim::SpecificEnergy => &SPECIFIC_ENERGY,
        Dim::Dimensionless => &DIMENSIONLESS,
    }
}

/// Why a quantity could not be read.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UnitError {
    #[error("empty value: write a {dim} such as {}", dim.example())]
    Empty { dim: Dim },
    #[error("cannot read a number in `{text}`: write a {dim} such as {}", dim.example())]
    NotANumber { text: String, dim: Dim },
    #[error("`{text}` is not a finite number: give a finite {dim} such as {}", dim.example())]
    NotFinite { text: String, dim: Dim },
    #[error(
        "`{text}` has no unit: write it with one, such as {}, or as a bare TOML number in SI ({})",
        dim.example(),
        dim.si_unit()
    )]
    MissingUnit { text: String, dim: Dim },
    #[error(
        "unknown unit `{unit}` for a {dim}{}; allowed: {}",
        suggestion.map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default(),
        dim.allowed_units()
    )]
    UnknownUnit {
        unit: String,
        dim: Dim,
        suggestion: Option<&'static str>,
    },
    #[error("expected a {dim} (a number, or a string with a unit such as {}), found a TOML {found}", dim.example())]
    WrongType { found: &'static str, dim: Dim },
}

/// Bring the spellings of a unit to one form: `N s/m`, `N·s/m` -> `N*s/m`; `m^2`, `m²` -> `m2`;
/// `°C` -> `degC`; `dm3/(s bar)` -> `dm3/(s*bar)`.
fn normalise(unit: &str) -> String {
    let mut s = String::with_capacity(unit.len());
    for c in unit.trim().chars() {
        match c {
            '·' | '⋅' | '×' | '.' => s.push('*'),
            '²' => s.push('2'),
            '³' => s.push('3'),
            '^' => {}
            'µ' | 'μ' => s.push('u'),
            c if c.is_whitespace() => {
                if !s.ends_with(' ') {
                    s.push(' ')
                }
            }
            c => s.push(c),
        }
    }
    let s = s.replace("°C", "degC").replace("deg C", "degC");
    // A space next to an operator is layout; elsewhere it is a product.
    let chars: Vec<char> = s.chars().collect();
    let mut out = String::with_capacity(chars.len());
    for (i, &c) in chars.iter().enumerate() {
        if c == ' ' {
            let prev = if i > 0 { chars[i - 1] } else { '*' };
            let next = chars.get(i + 1).copied().unwrap_or('*');
            if "*/()".contains(prev) || "*/()".contains(next) {
                continue;
            }
            out.push('*');
        } else {
            out.push(c);
        }
    }
    out
}

/// Look a unit up among those of `dim` (after normalising its spelling).
pub fn parse_unit(unit: &str, dim: Dim) -> Result<Unit, UnitError> {
    let n = normalise(unit);
    let table = units_of(dim);
    if let Some(found) = table.iter().find(|u| u.name == n) {
        return Ok(*found);
    }
    if n.is_empty() {
        return Err(UnitError::MissingUnit {
            text: unit.to_string(),
            dim,
        });
    }
    let suggestion = table
        .iter()
        .find(|u| !u.name.is_empty() && u.name.eq_ignore_ascii_case(&n))
        .map(|u| u.name);
    Err(UnitError::UnknownUnit {
        unit: unit.trim().to_string(),
        dim,
        suggestion,
    })
}

/// The first dimension (in `ALL_DIMS` order) that knows this unit, with the unit: for columns
/// whose dimension nobody declared. `g` reads as grams; the empty unit as dimensionless.
pub fn guess(unit: &str) -> Option<(Dim, Unit)> {
    ALL_DIMS
        .iter()
        .find_map(|&d| parse_unit(unit, d).ok().map(|u| (d, u)))
}

/// Split `"6.3 bar"` into the number and the rest (`6.3`, `"bar"`).
fn split_number(text: &str) -> Option<(f64, &str)> {
    let b = text.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        i += 1;
    }
    let digits_start = i;
    let mut seen_digit = false;
    while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.' || b[i] == b'_') {
        seen_digit |= b[i].is_ascii_digit();
        i += 1;
    }
    if !seen_digit || i == digits_start {
        return None;
    }
    // An exponent only when digits follow: "5e-3 m" is 0.005 m, "5 e" is not.
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        if j < b.len() && b[j].is_ascii_digit() {
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            i = j;
        }
    }
    let number: String = text[..i].chars().filter(|&c| c != '_').collect();
    let value: f64 = number.parse().ok()?;
    Some((value, &text[i..]))
}

/// Read `text` as a number and a unit of `dim`: the number in that unit, and the unit.
pub fn parse_parts(text: &str, dim: Dim) -> Result<(f64, Unit), UnitError> {
    let t = text.trim().replace('−', "-");
    if t.is_empty() {
        return Err(UnitError::Empty { dim });
    }
    let lower = t.to_ascii_lowercase();
    let bare = lower.trim_start_matches(['+', '-']);
    if bare.starts_with("nan") || bare.starts_with("inf") {
        return Err(UnitError::NotFinite {
            text: text.trim().to_string(),
            dim,
        });
    }
    let (value, rest) = split_number(&t).ok_or_else(|| UnitError::NotANumber {
        text: text.trim().to_string(),
        dim,
    })?;
    if !value.is_finite() {
        return Err(UnitError::NotFinite {
            text: text.trim().to_string(),
            dim,
        });
    }
    let unit = parse_unit(rest, dim).map_err(|e| match e {
        UnitError::MissingUnit { dim, .. } => UnitError::MissingUnit {
            text: text.trim().to_string(),
            dim,
        },
        e => e,
    })?;
    Ok((value, unit))
}

/// Parse `"34 kg"`, `"6.3 bar"`, `"-5 degC"`, ... into SI (pressures absolute: a gauge unit adds
/// `ambient_pa`). A string without a unit is accepted only for dimensionless numbers.
pub fn parse_quantity(text: &str, dim: Dim, ambient_pa: f64) -> Result<f64, UnitError> {
    let (value, unit) = parse_parts(text, dim)?;
    finite(unit.to_si(value, ambient_pa), text, dim)
}

/// A config value: a TOML number (SI as it stands) or a string with a unit.
pub fn from_toml(v: &toml::Value, dim: Dim, ambient_pa: f64) -> Result<f64, UnitError> {
    match v {
        toml::Value::Integer(i) => Ok(*i as f64),
        toml::Value::Float(x) => finite(*x, &x.to_string(), dim),
        toml::Value::String(s) => parse_quantity(s, dim, ambient_pa),
        other => Err(UnitError::WrongType {
            found: other.type_str(),
            dim,
        }),
    }
}

fn finite(x: f64, text: &str, dim: Dim) -> Result<f64, UnitError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(UnitError::NotFinite {
            text: text.trim().to_string(),
            dim,
        })
    }
}

#[cfg(test)]
mod tests;
