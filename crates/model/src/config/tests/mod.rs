//! Unit tests of the config module: parsing, defaults, overrides and writing; the checks of
//! values and tables in `checks.rs`.

use std::path::PathBuf;

use super::*;
use crate::params::{Bounds, Connection, Cycle, Gas, Orifice, PrechargeSource, Solver};
use crate::units::Dim;

mod checks;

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

/// The overrides of a `[design]` table, and `extra`.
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
    assert_eq!(
        p.cycle,
        Cycle {
            dwell_stop_s: 0.0,
            dwell_home_s: 0.5,
            return_switch_at_m: 0.0
        }
    );
    assert_eq!(p.cycle, Cycle::default());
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
    assert!(close(p.cylinder.stroke_m, 1.06891));
    assert!(close(p.cylinder.initial_pressure_exhaust_pa, 630_000.0));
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
    // The [cycle] table writes the defaults out; x_R is at home.
    assert_eq!(p.cycle, Cycle::default());
    let d = p.design.as_ref().unwrap();
    assert!(d.return_switch_at_m.is_none());
    assert_eq!(d.limits.cycle_time_s, Some(2.4));
    assert!(d.limits.return_impact_velocity_m_s.is_none());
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

[cycle]
dwell_stop = "200 ms"
dwell_home = "1 s"
return_switch_at = "0.1 m"

[design]
target_x = "0.40 m"
tolerance = "2 mm"
precharge = ["1 barg", "6 barg"]
volume = ["20 cm3", "200 cm3"]
switch_at = ["0.1 m", "0.3 m"]
return_switch_at = ["0 m", "0.3 m"]

[design.limits]
peak_pressure = "12 bar"
peak_deceleration = "5 g"
must_hold = true
cycle_time = "2.4 s"
return_impact_velocity = "300 mm/s"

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
    assert_eq!(d.return_switch_at_m, Some(Bounds { lo: 0.0, hi: 0.3 }));
    assert_eq!(d.limits.cycle_time_s, Some(2.4));
    assert!((d.limits.return_impact_velocity_m_s.unwrap() - 0.3).abs() < 1e-15);
    assert_eq!(
        p.cycle,
        Cycle {
            dwell_stop_s: 0.2,
            dwell_home_s: 1.0,
            return_switch_at_m: 0.1
        }
    );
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

/// `--write-config` (to_toml_string) writes [cycle] with its defaults made explicit, like
/// [solver]; the optional x_R bounds and limits only when set. Each reads back the same.
#[test]
fn write_config_round_trip_with_cycle() {
    let p = ok(&[
        ("machine.coordinate_offset", "0.3 m"),
        ("recovery.switch_at", "0.5 m"),
    ]);
    let text = to_toml_string(&p);
    assert!(
        text.contains("[cycle]\ndwell_stop = 0.0\ndwell_home = 0.5\nreturn_switch_at = 0.3\n"),
        "{text}"
    );
    assert!(text.find("[solver]") < text.find("[cycle]"), "{text}");
    assert_eq!(parse_str(&text, &[]).unwrap(), p);
    let p = parse_str(BASE, &design(&[])).unwrap();
    let text = to_toml_string(&p);
    for absent in [
        "return_switch_at = [",
        "cycle_time",
        "return_impact_velocity",
    ] {
        assert!(!text.contains(absent), "{absent} written:\n{text}");
    }
    assert_eq!(parse_str(&text, &[]).unwrap(), p);
    let p = parse_str(
        BASE,
        &design(&[
            ("cycle.dwell_stop", "0.2 s"),
            ("cycle.dwell_home", "3 s"),
            ("cycle.return_switch_at", "0.1 m"),
            ("design.return_switch_at", r#"["0.05 m", "0.35 m"]"#),
            ("design.limits.cycle_time", "2.4 s"),
            ("design.limits.return_impact_velocity", "0.3 m/s"),
        ]),
    )
    .unwrap();
    let text = to_toml_string(&p);
    for line in [
        "dwell_stop = 0.2\n",
        "dwell_home = 3.0\n",
        "return_switch_at = 0.1\n",
        "return_switch_at = [0.05, 0.35]\n",
        "cycle_time = 2.4\n",
        "return_impact_velocity = 0.3\n",
    ] {
        assert!(text.contains(line), "{line} not written:\n{text}");
    }
    assert_eq!(parse_str(&text, &[]).unwrap(), p);
}

/// The config editor (`calibrate --write-config`) adds a [cycle] key to a config without the
/// table, and keeps the unit of one already written.
#[test]
fn edit_values_in_the_cycle_table() {
    let note = |key: &str, si: f64| Edit {
        key: key.to_string(),
        value: NewValue::Si(si),
        note: "set".to_string(),
    };
    let out = edit_values(BASE, &[note("cycle.dwell_home", 1.0)], 101_325.0).unwrap();
    assert!(
        out.contains("[cycle]\ndwell_home = \"1.000000 s\"  # set"),
        "{out}"
    );
    assert_eq!(parse_str(&out, &[]).unwrap().cycle.dwell_home_s, 1.0);
    let text = format!("{BASE}\n[cycle]\ndwell_stop = \"200 ms\"\n");
    let out = edit_values(&text, &[note("cycle.dwell_stop", 0.3)], 101_325.0).unwrap();
    assert!(out.contains("dwell_stop = \"300.0000 ms\"  # set"), "{out}");
    assert_eq!(parse_str(&out, &[]).unwrap().cycle.dwell_stop_s, 0.3);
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

/// The allowed keys are listed from the key table, in the words serde used for them.
#[test]
fn unknown_key_lists_the_allowed_keys() {
    let e = err_text(&format!("{BASE}\n[ambient]\npressur = 1e5\n"));
    assert_eq!(
        e.to_string(),
        "unknown key `ambient.pressur` (line 32): did you mean `pressure`? [ambient] takes the \
         keys `pressure` or `temperature`; check the spelling"
    );
    let e = err_text(&BASE.replace("volume = \"42 cm3\"", "vol = \"42 cm3\""));
    assert_eq!(
        e.to_string(),
        "unknown key `recovery.vol` (line 27): [recovery] takes the keys `volume`, \
         `precharge`, `switch_at`, `precharge_source`, `connection`, `valve_delay`; check \
         the spelling"
    );
    let e = err_text(&format!("{BASE}\n[design]\nlimit = 1\n"));
    says(
        &e,
        &[
            "`target_x`, `tolerance`, `precharge`, `volume`, `switch_at`, `return_switch_at`, \
           `limits`;",
        ],
    );
    let e = err_text(&format!("{BASE}\n[extras]\n"));
    says(
        &e,
        &[
            "a config has the tables `machine`, `cylinder`, `supply`, `ambient`, `lines`, \
           `recovery`, `gas`, `heat`, `solver`, `cycle`, `design`, `economics`, `calibration`; \
           check",
        ],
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
    assert_eq!(key_dim("cycle.dwell_home"), Some(Dim::Time));
    assert_eq!(key_dim("cycle.return_switch_at"), Some(Dim::Length));
    assert_eq!(key_dim("design.limits.cycle_time"), Some(Dim::Time));
    assert_eq!(
        key_dim("design.limits.return_impact_velocity"),
        Some(Dim::Velocity)
    );
    // Bounds are not parameters.
    assert_eq!(key_dim("design.return_switch_at"), None);
    assert_eq!(key_dim("recovery.precharge_source"), None);
    assert_eq!(key_dim("x_stop_1"), None);
    // Every key has a dimension and a unique name.
    let keys = param_keys();
    for (i, k) in keys.iter().enumerate() {
        assert!(key_dim(k).is_some());
        assert!(!keys[..i].contains(k), "{k} twice");
    }
}

/// A misspelt key gets the nearest allowed one, and a misspelt parameter key (`--fit`,
/// `get_si`) the nearest parameter keys, with the whole list grouped by table.
#[test]
fn misspelt_keys_get_a_did_you_mean() {
    let text = BASE.replace("dry_friction = \"60 N\"", "dry_fricton = \"60 N\"");
    says(
        &err_text(&text),
        &["machine.dry_fricton", "did you mean `dry_friction`?"],
    );
    let p = parse_str(BASE, &[]).unwrap();
    let e = p.get_si("machine.dry_fricton").unwrap_err();
    says(
        &e,
        &[
            "did you mean machine.dry_friction?",
            "machine: mass, dry_friction, viscous_friction",
            "; cylinder: bore",
        ],
    );
    let e = p.get_si("recovery.volum").unwrap_err();
    says(&e, &["did you mean recovery.volume?"]);
    let e = p.get_si("zzz.qqq").unwrap_err();
    assert!(!e.to_string().contains("did you mean"), "{e}");
    says(&e, &["the parameter keys are: machine: mass"]);
}

#[test]
fn a_toml_bomb_is_refused_before_the_parser_recurses() {
    let bomb = format!("x = {}1{}", "[".repeat(100_000), "]".repeat(100_000));
    let e = super::parse_str(&bomb, &[]).unwrap_err().to_string();
    assert!(e.contains("more than 32 deep at line 1"), "{e}");
    let inline = format!("x = {}", "{a = ".repeat(40));
    assert!(super::check_nesting(&inline).is_err());
    // Brackets in strings and comments do not count; a real config passes.
    let quoted = format!(
        "s = \"{}\"\n# {}\nt = \'\'\'{}\'\'\'",
        "[".repeat(99),
        "{".repeat(99),
        "[".repeat(99)
    );
    super::check_nesting(&quoted).unwrap();
    let reference = include_str!("../../../../../configs/alur-1500.toml");
    super::check_nesting(reference).unwrap();
}
