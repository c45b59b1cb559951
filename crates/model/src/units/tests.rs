//! Unit tests of the units: parsing, gauge pressures, suggestions and number formatting.

use super::*;

const AMB: f64 = 101_325.0;

fn q(text: &str, dim: Dim) -> f64 {
    parse_quantity(text, dim, AMB).unwrap_or_else(|e| panic!("{text}: {e}"))
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
}

fn check(cases: &[(&str, f64)], dim: Dim) {
    for &(text, want) in cases {
        let got = q(text, dim);
        assert!(close(got, want), "{text}: got {got}, want {want}");
    }
}

#[test]
fn mass() {
    check(
        &[("34kg", 34.0), ("34 kg", 34.0), ("500 g", 0.5)],
        Dim::Mass,
    );
}

#[test]
fn force() {
    check(
        &[("60 N", 60.0), ("1.5 kN", 1500.0), ("2 daN", 20.0)],
        Dim::Force,
    );
}

#[test]
fn viscous() {
    check(
        &[
            ("40 N*s/m", 40.0),
            ("40 N s/m", 40.0),
            ("40 N·s/m", 40.0),
            ("40 Ns/m", 40.0),
            ("40 kg/s", 40.0),
            ("40N*s/m", 40.0),
        ],
        Dim::ViscousFriction,
    );
}

#[test]
fn length() {
    check(
        &[
            ("32 mm", 0.032),
            ("3.2 cm", 0.032),
            ("0.5 m", 0.5),
            ("0.5m", 0.5),
        ],
        Dim::Length,
    );
}

#[test]
fn area() {
    check(
        &[
            ("7.85e-5 m2", 7.85e-5),
            ("78.5 mm2", 7.85e-5),
            ("78.5 mm^2", 7.85e-5),
            ("78.5 mm²", 7.85e-5),
            ("0.785 cm2", 7.85e-5),
            ("1 m^2", 1.0),
        ],
        Dim::Area,
    );
}

#[test]
fn volume() {
    check(
        &[
            ("42 cm3", 4.2e-5),
            ("42cm3", 4.2e-5),
            ("42 ml", 4.2e-5),
            ("0.042 l", 4.2e-5),
            ("0.042 L", 4.2e-5),
            ("0.042 dm3", 4.2e-5),
            ("1e-5 m3", 1e-5),
            ("1 m^3", 1.0),
            ("42 cm³", 4.2e-5),
            ("1000 mm3", 1e-6),
        ],
        Dim::Volume,
    );
}

#[test]
fn pressure_absolute() {
    check(
        &[
            ("101325 Pa", 101_325.0),
            ("630 kPa", 630_000.0),
            ("0.63 MPa", 630_000.0),
            ("6.3 bar", 630_000.0),
            ("6.3bar", 630_000.0),
            ("1013.25 hPa", 101_325.0),
            ("1013.25 mbar", 101_325.0),
            ("14.5 psi", 14.5 * PSI_PA),
            ("14.5 psia", 14.5 * PSI_PA),
        ],
        Dim::Pressure,
    );
}

#[test]
fn pressure_gauge_adds_ambient() {
    check(
        &[
            ("5 barg", 500_000.0 + AMB),
            ("500 kPag", 500_000.0 + AMB),
            ("0.5 MPag", 500_000.0 + AMB),
            ("0 Pag", AMB),
            ("-0.5 barg", AMB - 50_000.0),
            ("10 psig", 10.0 * PSI_PA + AMB),
            ("5 bar(g)", 500_000.0 + AMB),
        ],
        Dim::Pressure,
    );
    // Another ambient shifts gauge values only.
    assert_eq!(
        parse_quantity("1 barg", Dim::Pressure, 90_000.0).unwrap(),
        190_000.0
    );
    assert_eq!(
        parse_quantity("1 bar", Dim::Pressure, 90_000.0).unwrap(),
        100_000.0
    );
}

#[test]
fn temperature() {
    check(
        &[
            ("293.15 K", 293.15),
            ("20 degC", 293.15),
            ("20 °C", 293.15),
            ("-5 degC", 268.15),
            ("-5degC", 268.15),
        ],
        Dim::Temperature,
    );
}

#[test]
fn time() {
    check(
        &[("5 ms", 0.005), ("0.2 s", 0.2), ("1 min", 60.0)],
        Dim::Time,
    );
}

#[test]
fn velocity() {
    check(
        &[("0.3 m/s", 0.3), ("300 mm/s", 0.3), ("18 m/min", 0.3)],
        Dim::Velocity,
    );
    // A velocity is not an acceleration, nor the other way round.
    assert!(parse_quantity("0.3 m/s2", Dim::Velocity, AMB).is_err());
    assert!(parse_quantity("0.3 m/s", Dim::Acceleration, AMB).is_err());
    assert_eq!(guess("mm/s").unwrap().0, Dim::Velocity);
}

#[test]
fn sonic_conductance() {
    check(
        &[
            ("0.5 dm3/(s*bar)", 5e-9),
            ("0.5 dm3/(s bar)", 5e-9),
            ("0.5 l/(s*bar)", 5e-9),
            ("0.5 L/(s*bar)", 5e-9),
            ("0.5 dm3/(s·bar)", 5e-9),
            ("5e-9 m3/(s*Pa)", 5e-9),
            ("5e-9 m^3/(s Pa)", 5e-9),
        ],
        Dim::SonicConductance,
    );
}

#[test]
fn acceleration() {
    check(
        &[
            ("50 m/s2", 50.0),
            ("50 m/s^2", 50.0),
            ("50 m/s²", 50.0),
            ("5 g", 5.0 * STANDARD_GRAVITY),
            ("1g", STANDARD_GRAVITY),
        ],
        Dim::Acceleration,
    );
}

#[test]
fn heat_transfer_and_gas_constant() {
    check(
        &[
            ("20 W/(m2*K)", 20.0),
            ("20 W/(m2 K)", 20.0),
            ("20 W/(m^2*K)", 20.0),
        ],
        Dim::HeatTransfer,
    );
    check(
        &[("287.05 J/(kg*K)", 287.05), ("287.05 J/(kg K)", 287.05)],
        Dim::GasConstant,
    );
}

#[test]
fn specific_energy() {
    check(
        &[("0.12 kWh/Nm3", 0.12), ("0.12 kWh/Nm^3", 0.12)],
        Dim::SpecificEnergy,
    );
}

#[test]
fn dimensionless() {
    check(
        &[
            ("0.35", 0.35),
            ("35 %", 0.35),
            ("35%", 0.35),
            ("1e-3", 1e-3),
        ],
        Dim::Dimensionless,
    );
}

#[test]
fn toml_numbers_are_si() {
    let v: toml::Value = toml::Value::Integer(34);
    assert_eq!(from_toml(&v, Dim::Mass, AMB).unwrap(), 34.0);
    let v = toml::Value::Float(0.032);
    assert_eq!(from_toml(&v, Dim::Length, AMB).unwrap(), 0.032);
    let v = toml::Value::String("32 mm".into());
    assert_eq!(from_toml(&v, Dim::Length, AMB).unwrap(), 0.032);
}

#[test]
fn rejects_nan_and_inf() {
    for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = from_toml(&toml::Value::Float(v), Dim::Mass, AMB).unwrap_err();
        assert!(matches!(e, UnitError::NotFinite { .. }), "{e}");
    }
    for t in ["nan kg", "inf kg", "-inf kg", "1e999 kg", "NaN"] {
        let e = parse_quantity(t, Dim::Mass, AMB).unwrap_err();
        assert!(matches!(e, UnitError::NotFinite { .. }), "{t}: {e}");
    }
    // A gauge pressure against a non-finite ambient is not finite either.
    let e = parse_quantity("1 barg", Dim::Pressure, f64::NAN).unwrap_err();
    assert!(matches!(e, UnitError::NotFinite { .. }), "{e}");
}

#[test]
fn unknown_unit_lists_the_allowed_ones() {
    let e = parse_quantity("6.3 atm", Dim::Pressure, AMB).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, UnitError::UnknownUnit { .. }));
    for want in ["`atm`", "pressure", "`kPa`", "`barg`", "gauge", "absolute"] {
        assert!(msg.contains(want), "{msg} lacks {want}");
    }
    // A unit of another dimension is unknown here.
    let e = parse_quantity("34 kg", Dim::Length, AMB).unwrap_err();
    assert!(e.to_string().contains("`mm`"), "{e}");
    // `g` is grams for a mass but a length knows no `g`.
    assert!(parse_quantity("1 g", Dim::Length, AMB).is_err());
}

#[test]
fn case_near_miss_gets_a_suggestion() {
    let e = parse_quantity("400 kpa", Dim::Pressure, AMB).unwrap_err();
    assert!(e.to_string().contains("did you mean `kPa`"), "{e}");
    // mPa is not MPa: rejected rather than guessed.
    assert!(parse_quantity("1 mPa", Dim::Pressure, AMB).is_err());
}

#[test]
fn missing_unit_and_bad_numbers() {
    let e = parse_quantity("34", Dim::Mass, AMB).unwrap_err();
    assert!(matches!(e, UnitError::MissingUnit { .. }), "{e}");
    assert!(e.to_string().contains("kg"), "{e}");
    let e = parse_quantity("kg", Dim::Mass, AMB).unwrap_err();
    assert!(matches!(e, UnitError::NotANumber { .. }), "{e}");
    let e = parse_quantity("   ", Dim::Mass, AMB).unwrap_err();
    assert!(matches!(e, UnitError::Empty { .. }), "{e}");
    let e = parse_quantity("three kg", Dim::Mass, AMB).unwrap_err();
    assert!(matches!(e, UnitError::NotANumber { .. }), "{e}");
    let e = parse_quantity("1.2.3 kg", Dim::Mass, AMB).unwrap_err();
    assert!(matches!(e, UnitError::NotANumber { .. }), "{e}");
}

#[test]
fn wrong_toml_type() {
    let e = from_toml(&toml::Value::Boolean(true), Dim::Mass, AMB).unwrap_err();
    assert!(
        matches!(
            e,
            UnitError::WrongType {
                found: "boolean",
                ..
            }
        ),
        "{e}"
    );
    let e = from_toml(&toml::Value::Array(vec![]), Dim::Mass, AMB).unwrap_err();
    assert!(e.to_string().contains("array"), "{e}");
}

#[test]
fn every_dimension_has_si_unit_name_and_parses_its_example() {
    for d in ALL_DIMS {
        assert_eq!(format_si(d), d.si_unit());
        // The first listed unit is the SI one (factor 1, no offset).
        let first = units_of(d)[0];
        assert_eq!((first.factor, first.offset, first.gauge), (1.0, 0.0, false));
        let ex = d.example().split(" or ").next().unwrap();
        let ex = ex.split(" (").next().unwrap().trim_matches('"');
        parse_quantity(ex, d, AMB).unwrap_or_else(|e| panic!("{d:?} example {ex}: {e}"));
    }
    assert_eq!(format_si(Dim::Pressure), "Pa");
    assert_eq!(format_si(Dim::Length), "m");
}

#[test]
fn guess_and_format() {
    assert_eq!(guess("m").unwrap().0, Dim::Length);
    assert_eq!(guess("cm3").unwrap().0, Dim::Volume);
    assert_eq!(guess("barg").unwrap().0, Dim::Pressure);
    assert!(guess("furlong").is_none());
    assert_eq!(format_value(630_000.0, Dim::Pressure), "630000 Pa");
    assert_eq!(format_value(1.71e-4, Dim::Volume), "1.71e-4 m3");
    assert_eq!(format_value(0.35, Dim::Dimensionless), "0.35");
}

#[test]
fn significant_digits() {
    assert_eq!(sig(0.6557999999999999, 4), "0.6558");
    assert_eq!(sig(200596.2663, 4), "200600");
    assert_eq!(sig(9.9996, 4), "10.00");
    assert_eq!(sig(-1.23456, 3), "-1.23");
    assert_eq!(sig(1.5e-9, 4), "1.500e-9");
    assert_eq!(sig(0.0, 4), "0");
}

#[test]
fn readable_units() {
    assert_eq!(readable(200596.2663, Dim::Pressure), "200.6 kPa");
    assert_eq!(readable(1101325.0, Dim::Pressure), "1101 kPa");
    assert_eq!(readable(101325.0, Dim::Pressure), "101.3 kPa");
    assert_eq!(readable(0.6557999999999999, Dim::Length), "655.8 mm");
    assert_eq!(readable(1.5, Dim::Length), "1.500 m");
    assert_eq!(readable(3.083e-5, Dim::Volume), "30.83 cm3");
    assert_eq!(readable(1.6161e-3, Dim::Mass), "1.616 g");
    assert_eq!(readable(34.0, Dim::Mass), "34.00 kg");
    assert_eq!(readable(0.7, Dim::Time), "0.7000 s");
    assert_eq!(readable(0.005, Dim::Time), "5.000 ms");
    assert_eq!(readable(0.35, Dim::Dimensionless), "0.3500");
    // A range in one unit: the scale picks it.
    assert_eq!(readable_as(0.9, 1.2, Dim::Length, 4), "0.9000 m");
    assert_eq!(digits_for(0.399999, 2e-5), 5);
    assert_eq!(digits_for(0.4, 1e-3), 4);
    // What is shown parses back to the value, to the digits shown.
    for (v, d) in [
        (200596.2663, Dim::Pressure),
        (3.083e-5, Dim::Volume),
        (0.1855, Dim::Length),
    ] {
        let back = parse_quantity(&readable(v, d), d, AMB).unwrap();
        assert!((back - v).abs() <= 5e-4 * v, "{v}: {back}");
    }
}

#[test]
fn csv_cells_are_short_and_round_trip_to_12_digits() {
    assert_eq!(csv_number(293.15000000000003), "293.15");
    assert_eq!(csv_number(101325.0), "101325");
    assert_eq!(csv_number(0.0), "0");
    assert_eq!(csv_number(1.515351002848654e-8), "1.51535100285e-8");
    assert_eq!(csv_number(-0.008456794434758495), "-0.00845679443476");
    for x in [0.1 + 0.2, 1.0 / 3.0, 6.02e23, -2.5e-7] {
        let back: f64 = csv_number(x).parse().unwrap();
        assert!((back - x).abs() <= 1e-11 * x.abs(), "{x}: {back}");
    }
}
