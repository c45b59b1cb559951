//! `recovol simulate` as a user runs it.

use predicates::prelude::*;

use crate::support::{recovol, REFERENCE};

fn json(args: &[&str]) -> serde_json::Value {
    let out = recovol().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

#[test]
fn human_table_on_the_reference_config() {
    recovol()
        .args(["simulate", REFERENCE])
        .assert()
        .success()
        .stdout(predicate::str::contains("stop coordinate"))
        .stdout(predicate::str::contains("savings"));
}

#[test]
fn json_has_exactly_the_documented_fields() {
    let v = json(&["simulate", REFERENCE, "--json"]);
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(|k| k.as_str()).collect();
    keys.sort();
    let mut expect = vec![
        "schema_version",
        "recovol_version",
        "outcome",
        "holds",
        "x_stop_m",
        "t_stop_s",
        "t_switch_s",
        "v_max_m_s",
        "impact_velocity_m_s",
        "peak_pressure_work_pa",
        "peak_pressure_exhaust_pa",
        "peak_deceleration_m_s2",
        "supply_air_kg",
        "precharge_air_kg",
        "free_air_nl",
        "baseline_air_kg",
        "savings",
        "steps",
        "rhs_evaluations",
        "x_stop_interval_m",
        "x_stop_interval",
    ];
    expect.sort();
    assert_eq!(keys, expect);
    assert_eq!(v["outcome"], "stopped");
    assert!(v["x_stop_m"].as_f64().unwrap() > 0.0);
    assert!(v["impact_velocity_m_s"].is_null());
}

#[test]
fn set_overrides_a_key_with_units() {
    let base = json(&["simulate", REFERENCE, "--json"]);
    let hi = json(&[
        "simulate",
        REFERENCE,
        "--json",
        "--set",
        "recovery.precharge=6 bar",
    ]);
    let lo = json(&[
        "simulate",
        REFERENCE,
        "--json",
        "--set",
        "recovery.precharge=1.5bar",
    ]);
    let x = |v: &serde_json::Value| v["x_stop_m"].as_f64().unwrap();
    assert!(
        x(&hi) < x(&base) && x(&base) < x(&lo),
        "{} {} {}",
        x(&hi),
        x(&base),
        x(&lo)
    );
    let gauge = json(&[
        "simulate",
        REFERENCE,
        "--json",
        "--set",
        "recovery.precharge=4.98675barg",
    ]);
    let abs = json(&[
        "simulate",
        REFERENCE,
        "--json",
        "--set",
        "recovery.precharge=6 bar",
    ]);
    assert!(
        (x(&gauge) - x(&abs)).abs() < 1e-9,
        "gauge pressure is ambient + reading"
    );
}

/// The reference stroke's `--trajectory` CSV (shared with the terminal-format tests).
pub(crate) fn reference_trajectory() -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("traj.csv");
    recovol()
        .args(["simulate", REFERENCE, "--trajectory"])
        .arg(&path)
        .assert()
        .success();
    std::fs::read_to_string(&path).unwrap()
}

#[test]
fn trajectory_csv_has_a_header_and_rows() {
    let text = reference_trajectory();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    for col in [
        "t_s",
        "x_m",
        "v_m_s",
        "a_m_s2",
        "p_w_pa",
        "p_e_pa",
        "p_a_pa",
        "t_w_k",
        "t_e_k",
        "t_a_k",
        "supply_air_kg",
    ] {
        assert!(
            header.split(',').any(|h| h == col),
            "{col} missing from {header}"
        );
    }
    assert!(lines.count() > 20);
}

/// Each bad input exits 2, names the key, and panics nowhere.
#[test]
fn bad_settings_exit_2_naming_the_key() {
    let cases: &[(&str, &str)] = &[
        ("recovery.precharge=400 parsecs", "recovery.precharge"),
        ("recovery.precharge=20 bar", "recovery.precharge"),
        ("machine.mass=-3 kg", "machine.mass"),
        ("machine.mass=0", "machine.mass"),
        ("machine.mass=nan", "machine.mass"),
        ("cylinder.rod=32 mm", "cylinder.rod"),
        (
            "lines.supply.flow_coefficient=1.2",
            "lines.supply.flow_coefficient",
        ),
        ("recovery.switch_at=1.2 m", "recovery.switch_at"),
        ("recovery.volume=42 kg", "recovery.volume"),
        ("machine.colour=3", "machine.colour"),
        ("supply.pressure=", "supply.pressure"),
    ];
    for (set, key) in cases {
        let out = recovol()
            .args(["simulate", REFERENCE, "--json", "--set", set])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--set {set}: {err}");
        assert!(
            err.contains(key),
            "--set {set}: message does not name {key}: {err}"
        );
        assert!(!err.contains("panicked"), "--set {set}: {err}");
        assert!(
            out.stdout.is_empty(),
            "--set {set}: stdout {:?}",
            out.stdout
        );
    }
}

#[test]
fn missing_file_and_bad_flags_exit_2() {
    recovol()
        .args(["simulate", "no-such-config.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no-such-config.toml"));
    recovol()
        .args(["simulate", REFERENCE, "--set", "no-equals-sign"])
        .assert()
        .code(2);
    recovol().args(["simulate"]).assert().code(2);
}

#[test]
fn broken_toml_names_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[machine]\nmass = \"34 kg\"\nbore = [\n").unwrap();
    let out = recovol().arg("simulate").arg(&path).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line"), "{err}");
}
