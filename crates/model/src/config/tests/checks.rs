//! The config's checks of values and tables: sizes, signs and ranges, the cycle, the design,
//! the economics and the calibration bounds.

use super::*;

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

// ---- cycle ----

#[test]
fn cycle_defaults_and_units() {
    // Without [cycle]: the dwells' defaults, x_R at home, wherever home is.
    let p = ok(&[
        ("machine.coordinate_offset", "0.3 m"),
        ("recovery.switch_at", "0.5 m"),
    ]);
    assert_eq!((p.cycle.dwell_stop_s, p.cycle.dwell_home_s), (0.0, 0.5));
    assert_eq!(p.cycle.return_switch_at_m, 0.3);
    // Units, bare SI numbers, and x_R in machine coordinates like recovery.switch_at.
    let p = ok(&[
        ("cycle.dwell_stop", "250 ms"),
        ("cycle.dwell_home", "1 min"),
        ("cycle.return_switch_at", "15 cm"),
    ]);
    assert_eq!(p.cycle.dwell_stop_s, 0.25);
    assert_eq!(p.cycle.dwell_home_s, 60.0);
    assert!((p.cycle.return_switch_at_m - 0.15).abs() < 1e-15);
    let p = ok(&[("cycle.dwell_home", "2"), ("cycle.return_switch_at", "0.5")]);
    assert_eq!(
        (p.cycle.dwell_home_s, p.cycle.return_switch_at_m),
        (2.0, 0.5)
    );
    // A table of its own in the text, too.
    let p = parse_str(&format!("{BASE}\n[cycle]\ndwell_home = \"0 s\"\n"), &[]).unwrap();
    assert_eq!(p.cycle.dwell_home_s, 0.0);
    assert_eq!(p.cycle.return_switch_at_m, 0.0);
}

#[test]
fn cycle_wrong_units_and_types() {
    let e = err(&[("cycle.dwell_stop", "5 kg")]);
    assert!(matches!(e, ConfigError::Unit { .. }), "{e}");
    says(
        &e,
        &["cycle.dwell_stop", "5 kg", "time", "`ms`", "from --set"],
    );
    let e = err(&[("cycle.return_switch_at", "30 s")]);
    says(&e, &["cycle.return_switch_at", "length", "`mm`"]);
    let e = err(&[("cycle.dwell_home", "true")]);
    says(&e, &["cycle.dwell_home", "boolean"]);
    let e = err(&[("cycle.dwell_home", "\"0.5\"")]);
    says(&e, &["cycle.dwell_home", "no unit"]);
    let e = err_text(&format!("{BASE}\n[cycle]\ndwel_home = \"1 s\"\n"));
    assert!(matches!(e, ConfigError::UnknownKey { .. }), "{e}");
    says(
        &e,
        &[
            "cycle.dwel_home",
            "line 32",
            "did you mean `dwell_home`?",
            "`dwell_stop`, `dwell_home`, `return_switch_at`",
        ],
    );
    let e = err_text(&format!("cycle = 3\n{BASE}"));
    says(&e, &["cycle", "must be a table"]);
}

#[test]
fn dwells_in_range() {
    for key in ["cycle.dwell_stop", "cycle.dwell_home"] {
        let e = err(&[(key, "-1 s")]);
        out_of_range_on(&e, key);
        says(
            &e,
            &["\"-1 s\"", "(= -1 s)", "[0, 3600] s", "cannot be negative"],
        );
        let e = err(&[(key, "3601 s")]);
        out_of_range_on(&e, key);
        says(&e, &["3601 s", "[0, 3600] s", "at most 3600 s"]);
        let e = err(&[(key, "inf")]);
        says(&e, &[key, "finite"]);
        // Both ends are allowed.
        ok(&[(key, "0 s")]);
        ok(&[(key, "3600 s")]);
    }
    let e = err(&[("cycle.dwell_home", "-0.5")]);
    says(&e, &["the default is 0.5 s"]);
}

#[test]
fn return_switch_within_the_stroke() {
    let e = err(&[("cycle.return_switch_at", "0.6 m")]);
    out_of_range_on(&e, "cycle.return_switch_at");
    says(
        &e,
        &[
            "\"0.6 m\"",
            "from --set",
            "[0, 0.5] m",
            "machine.coordinate_offset",
            "home",
        ],
    );
    let e = err(&[("cycle.return_switch_at", "-1 mm")]);
    out_of_range_on(&e, "cycle.return_switch_at");
    // Machine coordinates: with an offset the stroke spans [offset, offset + stroke].
    let shifted = [
        ("machine.coordinate_offset", "0.3 m"),
        ("recovery.switch_at", "0.5 m"),
    ];
    let e = err(&[shifted[0], shifted[1], ("cycle.return_switch_at", "0.2 m")]);
    out_of_range_on(&e, "cycle.return_switch_at");
    says(&e, &["[0.3, 0.8] m"]);
    let p = ok(&[shifted[0], shifted[1], ("cycle.return_switch_at", "0.8 m")]);
    assert_eq!(p.cycle.return_switch_at_m, 0.8);
    // Both ends of the stroke are allowed.
    ok(&[("cycle.return_switch_at", "0 m")]);
    ok(&[("cycle.return_switch_at", "0.5 m")]);
    // From the file, the error names the line.
    let e = err_text(&format!("{BASE}\n[cycle]\nreturn_switch_at = \"0.7 m\"\n"));
    says(&e, &["cycle.return_switch_at", "(line 32)", "[0, 0.5] m"]);
}

/// With a [design], x_R must not lie beyond the target stop: the return starts there.
#[test]
fn return_switch_not_beyond_the_target() {
    let e = parse_str(BASE, &design(&[("cycle.return_switch_at", "0.45 m")])).unwrap_err();
    out_of_range_on(&e, "cycle.return_switch_at");
    says(
        &e,
        &[
            "\"0.45 m\"",
            "[0, 0.4] m (machine.coordinate_offset to design.target_x)",
            "beyond the stop",
            "never get there on the way back",
        ],
    );
    let p = parse_str(BASE, &design(&[("cycle.return_switch_at", "0.40 m")])).unwrap();
    assert_eq!(p.cycle.return_switch_at_m, 0.4);
    // Without a [design] only the stroke bounds it.
    ok(&[("cycle.return_switch_at", "0.45 m")]);
}

#[test]
fn return_switch_design_bounds() {
    // Absent: x_R is not a design variable.
    let p = parse_str(BASE, &design(&[])).unwrap();
    assert_eq!(p.design.as_ref().unwrap().return_switch_at_m, None);
    let e = p.get_si("design.return_switch_at").unwrap_err();
    assert!(matches!(e, ConfigError::UnknownParam { .. }), "{e}");
    let b = |v: &str| parse_str(BASE, &design(&[("design.return_switch_at", v)]));
    let p = b(r#"["0 m", "250 mm"]"#).unwrap();
    assert_eq!(
        p.design.unwrap().return_switch_at_m,
        Some(Bounds { lo: 0.0, hi: 0.25 })
    );
    assert!(b(r#"["0.4 m", "0.4 m"]"#).is_ok());
    // lo <= hi.
    let e = b(r#"["0.3 m", "0.1 m"]"#).unwrap_err();
    assert!(matches!(e, ConfigError::Invalid { .. }), "{e}");
    says(&e, &["design.return_switch_at", "lo <= hi", "0.3 m"]);
    // lo at or after home (machine.coordinate_offset).
    let e = b(r#"["-10 mm", "0.3 m"]"#).unwrap_err();
    assert!(matches!(e, ConfigError::Bound { .. }), "{e}");
    says(
        &e,
        &[
            "design.return_switch_at",
            "lower",
            "-10 mm",
            "cycle.return_switch_at",
            "[0, 0.5] m",
        ],
    );
    // hi within the stroke, and not beyond the target stop.
    let e = b(r#"["0 m", "0.6 m"]"#).unwrap_err();
    says(
        &e,
        &["design.return_switch_at", "upper", "0.6 m", "[0, 0.5] m"],
    );
    let e = b(r#"["0 m", "0.45 m"]"#).unwrap_err();
    assert!(matches!(e, ConfigError::Bound { .. }), "{e}");
    says(
        &e,
        &[
            "design.return_switch_at",
            "upper",
            "\"0.45 m\" (= 0.45 m)",
            "design.target_x",
            "[0, 0.4] m",
            "beyond the stop",
        ],
    );
    // With an offset, home moves.
    let shifted = design(&[
        ("machine.coordinate_offset", "0.1 m"),
        ("recovery.switch_at", "0.3 m"),
        ("design.switch_at", r#"["0.2 m", "0.4 m"]"#),
        ("design.target_x", "0.5 m"),
        ("design.return_switch_at", r#"["0.05 m", "0.3 m"]"#),
    ]);
    let e = parse_str(BASE, &shifted).unwrap_err();
    says(&e, &["design.return_switch_at", "lower", "[0.1, 0.6] m"]);
    // Not a pair of lengths.
    let e = b(r#"["0.1 m"]"#).unwrap_err();
    says(&e, &["design.return_switch_at", "[lo, hi]"]);
    let e = b(r#"["0.1 m", "3 s"]"#).unwrap_err();
    assert!(matches!(e, ConfigError::Unit { .. }), "{e}");
    says(&e, &["design.return_switch_at", "3 s"]);
}

#[test]
fn cycle_limits() {
    let p = parse_str(BASE, &design(&[])).unwrap();
    let l = &p.design.as_ref().unwrap().limits;
    assert!(l.cycle_time_s.is_none() && l.return_impact_velocity_m_s.is_none());
    let p = parse_str(
        BASE,
        &design(&[
            ("design.limits.cycle_time", "2.4 s"),
            ("design.limits.return_impact_velocity", "0.3 m/s"),
        ]),
    )
    .unwrap();
    let l = &p.design.as_ref().unwrap().limits;
    assert_eq!(l.cycle_time_s, Some(2.4));
    assert_eq!(l.return_impact_velocity_m_s, Some(0.3));
    assert_eq!(p.get_si("design.limits.cycle_time").unwrap(), 2.4);
    for (key, v, range) in [
        ("design.limits.cycle_time", "0 s", "> 0 s"),
        ("design.limits.cycle_time", "-2 s", "> 0 s"),
        ("design.limits.return_impact_velocity", "0", "> 0 m/s"),
        (
            "design.limits.return_impact_velocity",
            "-0.1 m/s",
            "> 0 m/s",
        ),
    ] {
        let e = parse_str(BASE, &design(&[(key, v)])).unwrap_err();
        out_of_range_on(&e, key);
        says(&e, &[v, range, "positive"]);
    }
    for (key, v, unit) in [
        ("design.limits.return_impact_velocity", "0.3 m/s2", "`mm/s`"),
        ("design.limits.return_impact_velocity", "5 kg", "`m/s`"),
        ("design.limits.cycle_time", "2 m", "`ms`"),
    ] {
        let e = parse_str(BASE, &design(&[(key, v)])).unwrap_err();
        assert!(matches!(e, ConfigError::Unit { .. }), "{e}");
        says(&e, &[key, v, unit]);
    }
    // A limit without the rest of [design] is a missing design key.
    let e = err(&[("design.limits.cycle_time", "2 s")]);
    assert!(matches!(e, ConfigError::MissingKey { .. }), "{e}");
}

#[test]
fn cycle_overrides_and_set_si() {
    let p = ok(&[("cycle.dwell_home", "1s"), ("cycle.dwell_stop", "0.1")]);
    assert_eq!((p.cycle.dwell_stop_s, p.cycle.dwell_home_s), (0.1, 1.0));
    let mut p = ok(&[]);
    assert_eq!(p.get_si("cycle.dwell_home").unwrap(), 0.5);
    assert_eq!(p.get_si("cycle.return_switch_at").unwrap(), 0.0);
    p.set_si("cycle.dwell_home", 2.0).unwrap();
    p.set_si("cycle.return_switch_at", 0.1).unwrap();
    assert_eq!(p.cycle.dwell_home_s, 2.0);
    let before = p.clone();
    out_of_range_on(
        &p.set_si("cycle.dwell_stop", -1.0).unwrap_err(),
        "cycle.dwell_stop",
    );
    out_of_range_on(
        &p.set_si("cycle.return_switch_at", 0.6).unwrap_err(),
        "cycle.return_switch_at",
    );
    assert_eq!(p, before);
    // A limit the config sets can be moved; one it does not set does not apply.
    let mut d = parse_str(BASE, &design(&[("design.limits.cycle_time", "2 s")])).unwrap();
    d.set_si("design.limits.cycle_time", 3.0).unwrap();
    assert_eq!(d.design.as_ref().unwrap().limits.cycle_time_s, Some(3.0));
    out_of_range_on(
        &d.set_si("design.limits.cycle_time", 0.0).unwrap_err(),
        "design.limits.cycle_time",
    );
    assert_eq!(d.design.as_ref().unwrap().limits.cycle_time_s, Some(3.0));
    let e = d
        .set_si("design.limits.return_impact_velocity", 0.2)
        .unwrap_err();
    assert!(matches!(e, ConfigError::NotApplicable { .. }), "{e}");
    says(&e, &["does not set this limit"]);
    out_of_range_on(
        &d.set_si("cycle.return_switch_at", 0.45).unwrap_err(),
        "cycle.return_switch_at",
    );
    let e = ok(&[]).set_si("design.limits.cycle_time", 2.0).unwrap_err();
    assert!(matches!(e, ConfigError::NotApplicable { .. }), "{e}");
}

/// x_R at home (its default) moves with `machine.coordinate_offset` under set_si, like the
/// recovery line with the exhaust line; elsewhere it stays, and a refusal restores both.
#[test]
fn set_si_offset_carries_a_return_switch_at_home() {
    let mut p = ok(&[("recovery.switch_at", "0.3 m")]);
    p.set_si("machine.coordinate_offset", 0.1).unwrap();
    assert_eq!(p.cycle.return_switch_at_m, 0.1);
    p.set_si("cycle.return_switch_at", 0.2).unwrap();
    p.set_si("machine.coordinate_offset", 0.15).unwrap();
    assert_eq!(p.cycle.return_switch_at_m, 0.2);
    // Moving home past x_R is refused and changes nothing.
    let before = p.clone();
    let e = p.set_si("machine.coordinate_offset", 0.25).unwrap_err();
    out_of_range_on(&e, "cycle.return_switch_at");
    assert_eq!(p, before);
    // An offset that lands on x_R and is refused for another reason (the switch at 0.2 m
    // falls outside the stroke): x_R stays where it was.
    let mut q = ok(&[("cycle.return_switch_at", "0.25 m")]);
    let before = q.clone();
    let e = q.set_si("machine.coordinate_offset", 0.25).unwrap_err();
    out_of_range_on(&e, "recovery.switch_at");
    assert_eq!(q, before);
}

// ---- design ----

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
