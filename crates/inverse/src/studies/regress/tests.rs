//! The regression study's unit tests.

use super::*;

fn case() -> CaseResult {
    CaseResult {
        savings: 0.7,
        air_kg: 4e-3,
        x_stop_m: 0.4,
        precharge_pa: 2e5,
        volume_m3: 3e-4,
        switch_at_m: 0.005,
        simulations: 1000,
        steady_precharge_pa: Some(2.5e5),
        cycle_time_s: Some(1.8),
    }
}

#[test]
fn shard_parse_and_partition() {
    assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
    for bad in ["0/3", "4/3", "1/0", "x/2", "3", ""] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
    // Every name lands in exactly one shard.
    for name in ["a.toml", "alur-1500.toml", "zz.toml"] {
        let n = (1..=4)
            .filter(|&i| Shard { index: i, count: 4 }.holds(name))
            .count();
        assert_eq!(n, 1);
    }
    // FNV-1a of the empty string is the offset basis.
    assert_eq!(shard_of("", 7), (0xcbf2_9ce4_8422_2325u64 % 7) as usize + 1);
}

#[test]
fn compare_names_what_moved() {
    let t = Tolerances::default();
    assert!(compare(&case(), &case(), &t).is_empty());
    let mut c = case();
    c.savings -= 0.01;
    c.simulations = 1200;
    let m = compare(&c, &case(), &t);
    let names: Vec<_> = m
        .iter()
        .map(|m| (m.field.as_str(), m.verdict.as_str()))
        .collect();
    assert_eq!(
        names,
        vec![("savings", "regressed"), ("simulations", "regressed")]
    );
    let mut c = case();
    c.precharge_pa *= 1.005; // within 1 %
    c.switch_at_m += 0.001;
    let m = compare(&c, &case(), &t);
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].field, "switch_at_m");
    assert_eq!(m[0].verdict, "changed");
    let mut c = case();
    c.x_stop_m = f64::NAN;
    assert_eq!(compare(&c, &case(), &t)[0].field, "x_stop_m");
    // The cycle's figures: more air regresses; the steady precharge and the cycle time
    // change.
    let mut c = case();
    c.air_kg *= 1.01;
    c.steady_precharge_pa = Some(2.6e5);
    c.cycle_time_s = Some(1.82);
    let m = compare(&c, &case(), &t);
    let names: Vec<_> = m
        .iter()
        .map(|m| (m.field.as_str(), m.verdict.as_str()))
        .collect();
    assert_eq!(
        names,
        vec![
            ("air_kg", "regressed"),
            ("steady_precharge_pa", "changed"),
            ("cycle_time_s", "changed")
        ]
    );
    // Judged by one stroke: no cycle figures on either side, none compared.
    let stroke = CaseResult {
        steady_precharge_pa: None,
        cycle_time_s: None,
        ..case()
    };
    assert!(compare(&stroke, &stroke, &t).is_empty());
}

#[test]
fn baseline_round_trips_and_refuses_bad_files() {
    let b = Baseline {
        format: BASELINE_FORMAT.into(),
        judged_by: Judge::Cycle,
        tolerances: Tolerances::default(),
        cases: vec![BaselineCase {
            config: "a.toml".into(),
            result: case(),
        }],
    };
    let text = serde_json::to_string_pretty(&b).unwrap();
    assert_eq!(Baseline::parse(&text).unwrap(), b);
    // As recovol writes it, in the envelope; a newer schema version is refused.
    let enveloped = serde_json::to_string_pretty(&document::Versioned::new(&b)).unwrap();
    assert!(enveloped.contains("schema_version"), "{enveloped}");
    assert_eq!(Baseline::parse(&enveloped).unwrap(), b);
    let newer = enveloped.replacen(
        &format!("\"schema_version\": {}", document::SCHEMA_VERSION),
        &format!("\"schema_version\": {}", document::SCHEMA_VERSION + 1),
        1,
    );
    let e = Baseline::parse(&newer).unwrap_err().to_string();
    assert!(e.contains("newer"), "{e}");
    assert!(Baseline::parse("{}").is_err());
    assert!(text.contains(r#""judged_by": "cycle""#), "{text}");
    let stroke = text.replace(r#""judged_by": "cycle""#, r#""judged_by": "stroke""#);
    assert_eq!(Baseline::parse(&stroke).unwrap().judged_by, Judge::Stroke);
    let newer = Baseline::parse(&text.replace("baseline/2", "baseline/9")).unwrap_err();
    assert!(newer.to_string().contains("newer"), "{newer}");
    let other = Baseline::parse(&text.replace("regress-baseline/2", "map/2")).unwrap_err();
    assert!(other.to_string().contains("is not"), "{other}");
    let partial = r#"{"format": "recovol-regress-baseline/2", "judged_by": "cycle", "tolerances": {"savings": 0.01}, "cases": []}"#;
    let p = Baseline::parse(partial).unwrap();
    assert_eq!(p.tolerances.savings, 0.01);
    assert_eq!(p.tolerances.x_stop_m, Tolerances::default().x_stop_m);
    let negative = partial.replace("0.01", "-1");
    assert!(Baseline::parse(&negative).is_err());
    // No judgement: not a baseline of this format.
    assert!(Baseline::parse(&partial.replace(r#""judged_by": "cycle", "#, "")).is_err());
}

/// The format before the cycle: refused with the instruction to rewrite it, and read by
/// `--update` for its tolerances only.
#[test]
fn an_older_baseline_is_refused_and_updated() {
    let old = r#"{"format": "recovol-regress-baseline/1",
        "tolerances": {"savings": 0.003, "x_stop_m": 0.0002, "precharge_rel": 0.01,
                       "volume_rel": 0.01, "switch_at_m": 0.0005, "simulations_rel": 0.1},
        "cases": [{"config": "a.toml", "savings": 0.5, "x_stop_m": 0.4,
                   "precharge_pa": 101325.0, "volume_m3": 3e-5, "switch_at_m": 0.14,
                   "simulations": 929}]}"#;
    let e = Baseline::parse(old).unwrap_err().to_string();
    assert!(e.contains("older baseline format"), "{e}");
    assert!(e.contains("recovol-regress-baseline/1"), "{e}");
    let dir = std::env::temp_dir().join(format!("recovol-regress-old-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("baseline.json");
    std::fs::write(&path, old).unwrap();
    let e = Baseline::read(&path).unwrap_err().to_string();
    assert!(e.contains("--update"), "{e}");
    match Baseline::read_previous(&path).unwrap() {
        Previous::Older { format, tolerances } => {
            assert_eq!(format, "recovol-regress-baseline/1");
            assert_eq!(tolerances.savings, 0.003);
            // What /1 lacks: the defaults.
            assert_eq!(tolerances.cycle_time_s, Tolerances::default().cycle_time_s);
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn merge_needs_every_shard_once() {
    let t = Tolerances::default();
    let names = ["a.toml", "b.toml", "c.toml", "d.toml", "e.toml"];
    let shard_run = |i: usize| {
        let s = Shard { index: i, count: 2 };
        let cases = names
            .iter()
            .filter(|n| s.holds(n))
            .map(|n| report(n.to_string(), Ok(case()), Some(case()), &t))
            .collect();
        Run::new(Some(s), Judge::Cycle, t, cases)
    };
    let all = Run::new(
        None,
        Judge::Cycle,
        t,
        names
            .iter()
            .map(|n| report(n.to_string(), Ok(case()), Some(case()), &t))
            .collect(),
    );
    let merged = merge(&[("2".into(), shard_run(2)), ("1".into(), shard_run(1))]).unwrap();
    assert_eq!(merged, all);
    assert!(merge(&[("1".into(), shard_run(1))]).is_err());
    assert!(merge(&[("1".into(), shard_run(1)), ("1b".into(), shard_run(1))]).is_err());
    assert!(merge(&[("all".into(), all.clone())]).is_err());
    // Shards judged otherwise than each other are refused.
    let mut stroke = shard_run(1);
    stroke.judged_by = Judge::Stroke;
    let e = merge(&[("2".into(), shard_run(2)), ("1".into(), stroke)]).unwrap_err();
    assert!(e.to_string().contains("judged by"), "{e}");
    // A run round-trips through its JSON (the shard files).
    let text = serde_json::to_string(&shard_run(1)).unwrap();
    assert_eq!(Run::parse(&text).unwrap(), shard_run(1));
    let run = shard_run(1);
    let text = serde_json::to_string(&document::Versioned::new(&run)).unwrap();
    assert_eq!(Run::parse(&text).unwrap(), shard_run(1));
    // A field of neither the envelope nor the run is refused.
    let extra = text.replacen("{", "{\"spare\":1,", 1);
    let e = Run::parse(&extra).unwrap_err().to_string();
    assert!(e.contains("spare"), "{e}");
}
