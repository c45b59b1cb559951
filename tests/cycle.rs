//! `recovol cycle` as a user runs it.

use std::sync::OnceLock;

use predicates::prelude::*;
use serde_json::Value;

use crate::support::{f as num, recovol, REFERENCE};

/// Enough dry friction that the supply drives the table forward on the piston area but cannot
/// push it back on the smaller rod-side area: the return never gets home.
const NO_RETURN: &str = "machine.dry_friction=400N";
const PHASES: [&str; 6] = [
    "drive",
    "brake",
    "dwell_stop",
    "recovered_return",
    "supplied_return",
    "dwell_home",
];

/// The reference config's `cycle --json --trajectory`: the JSON and the CSV, run once.
fn reference() -> &'static (Value, String) {
    static RUN: OnceLock<(Value, String)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("cycle.csv");
        let out = recovol()
            .args(["cycle", REFERENCE, "--json", "--trajectory"])
            .arg(&csv)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
        (json, std::fs::read_to_string(&csv).unwrap())
    })
}

/// The fields every cycle (`first`, `steady`) carries, with their types.
fn check_cycle(c: &Value, which: &str) {
    for key in [
        "precharge_pa",
        "precharge_temperature_k",
        "x_stop_m",
        "t_stop_s",
        "home_time_s",
        "return_impact_velocity_m_s",
        "cycle_time_s",
        "peak_pressure_exhaust_pa",
        "baseline_cycle_kg",
        "savings",
    ] {
        assert!(c[key].is_f64(), "{which}.{key}: {}", c[key]);
    }
    let sw = &c["return_switch"];
    assert!(sw["t_s"].is_f64() && sw["x_m"].is_f64(), "{which}: {sw}");
    let reason = sw["reason"].as_str().unwrap();
    assert!(
        ["position", "stick", "no_breakaway"].contains(&reason),
        "{which}.return_switch.reason: {reason}"
    );
    let air = &c["air"];
    for key in [
        "forward_supply_kg",
        "return_supply_kg",
        "topup_kg",
        "total_kg",
    ] {
        assert!(air[key].is_f64(), "{which}.air.{key}: {}", air[key]);
        assert!(num(air, key) >= 0.0, "{which}.air.{key}: {}", air[key]);
    }
    assert_eq!(c["outcome"], "stopped", "{which}");
    let total = num(air, "total_kg");
    let sum = num(air, "forward_supply_kg") + num(air, "return_supply_kg") + num(air, "topup_kg");
    assert!(
        (total - sum).abs() <= 1e-15 * total,
        "{which}: total {total} != {sum}"
    );
    let savings = 1.0 - total / num(c, "baseline_cycle_kg");
    assert!(
        (num(c, "savings") - savings).abs() < 1e-12,
        "{which}: savings {} != 1 - total/baseline = {savings}",
        c["savings"]
    );
    assert!(num(c, "return_impact_velocity_m_s") >= 0.0, "{which}");
    let (t_stop, home, cycle) = (
        num(c, "t_stop_s"),
        num(c, "home_time_s"),
        num(c, "cycle_time_s"),
    );
    assert!(
        0.0 < t_stop && t_stop <= num(sw, "t_s") && num(sw, "t_s") <= home && home <= cycle,
        "{which}: times out of order: {c}"
    );
    assert!(num(c, "precharge_pa") > 0.0 && num(c, "precharge_temperature_k") > 0.0);
}

#[test]
fn json_names_and_types_on_the_reference_config() {
    let v = &reference().0;
    let cycles = v["cycles"].as_u64().expect("cycles is a whole number");
    assert!(cycles >= 2, "{cycles}");
    let residual = num(v, "residual");
    assert!((0.0..1e-8).contains(&residual), "{residual}");
    assert_eq!(v["completed"], true);
    let start = &v["steady_state"];
    for key in ["p_w_pa", "m_w_kg", "p_e_pa", "m_e_kg", "p_a_pa", "m_a_kg"] {
        assert!(num(start, key) > 0.0, "steady_state.{key}: {}", start[key]);
    }
    check_cycle(&v["first"], "first");
    check_cycle(&v["steady"], "steady");
    // The first cycle starts from the configured precharge, the steady one from A's carried state.
    assert_eq!(num(&v["steady"], "precharge_pa"), num(start, "p_a_pa"));
}

#[test]
fn trajectory_is_the_steady_cycle_phase_by_phase() {
    let (v, csv) = reference();
    let mut rdr = csv::Reader::from_reader(csv.as_bytes());
    let header = rdr.headers().unwrap().clone();
    assert_eq!(&header[0], "phase", "{header:?}");
    let t_col = header.iter().position(|h| h == "t_s").expect("t_s column");
    let mut seen: Vec<String> = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    let mut rows = 0;
    for record in rdr.records() {
        let record = record.unwrap();
        let phase = &record[0];
        assert!(PHASES.contains(&phase), "row {rows}: phase {phase:?}");
        if seen.last().map(String::as_str) != Some(phase) {
            assert!(
                !seen.iter().any(|p| p == phase),
                "{phase} comes back after {seen:?}"
            );
            seen.push(phase.to_string());
        }
        let t: f64 = record[t_col].parse().unwrap();
        assert!(t >= last_t, "row {rows}: t_s {t} after {last_t}");
        last_t = t;
        rows += 1;
    }
    // In cycle order: every phase seen keeps the order of PHASES.
    let order: Vec<usize> = seen
        .iter()
        .map(|p| PHASES.iter().position(|q| q == p).unwrap())
        .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "{seen:?}");
    assert_eq!(seen.first().map(String::as_str), Some("drive"), "{seen:?}");
    assert_eq!(
        seen.last().map(String::as_str),
        Some("dwell_home"),
        "{seen:?}"
    );
    assert!(rows > 20, "{rows} rows");
    // The CSV keeps 12 significant digits: the last t_s is the cycle time rounded to them
    // (within half a unit of the 12th digit, 5e-12 relative, and no further).
    let cycle_time = num(&v["steady"], "cycle_time_s");
    let rounded: f64 = format!("{cycle_time:.11e}").parse().unwrap();
    assert_eq!(
        last_t, rounded,
        "last t_s {last_t} != steady.cycle_time_s {cycle_time} to 12 digits"
    );
    assert!((last_t - cycle_time).abs() <= 5e-12 * cycle_time);
}

#[test]
fn table_shows_first_beside_steady() {
    let out = recovol().args(["cycle", REFERENCE]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header.contains("first") && header.contains("steady"),
        "{text}"
    );
    for row in [
        "precharge ",
        "precharge temperature",
        "stop coordinate",
        "return switch position",
        "return impact velocity",
        "cycle time",
        "air, top-up",
        "free air",
        "conventional cycle air",
        "savings",
        "outcome",
    ] {
        assert!(text.contains(row), "{row} missing:\n{text}");
    }
    assert!(text.contains(" kPa") && text.contains(" K ") && text.contains(" mm"));
    assert!(text.contains(" g ") && text.contains(" NL") && text.contains(" %"));
    let cycles = reference().0["cycles"].as_u64().unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let end = lines
        .iter()
        .position(|l| l.starts_with("steady state after "))
        .unwrap_or_else(|| panic!("no iteration line:\n{text}"));
    assert!(
        lines[end].starts_with(&format!("steady state after {cycles} cycles (residual ")),
        "{}",
        lines[end]
    );
    // Then, for the calibrated reference, how the steady stop's interval was computed.
    assert!(
        lines[end + 1].starts_with("95 % interval of the stop from [calibration.fit]: "),
        "{text}"
    );
}

#[test]
fn a_return_that_never_gets_home_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("broken.csv");
    let out = recovol()
        .args([
            "cycle",
            REFERENCE,
            "--json",
            "--set",
            NO_RETURN,
            "--trajectory",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["steady"]["outcome"], "no_return", "{v}");
    assert_eq!(v["completed"], false);
    assert!(
        v["residual"].is_null(),
        "NaN residual as null: {}",
        v["residual"]
    );
    assert!(v["steady"]["cycle_time_s"].is_null());
    assert!(v["steady"]["x_stop_m"].is_f64(), "it stopped forward");
    assert!(err.contains("no return") && err.contains("home"), "{err}");
    // The broken cycle's trajectory: it went forward and never reached dwell_home.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("phase,"));
    assert!(text.contains("\ndrive,") && !text.contains("\ndwell_home,"));

    recovol()
        .args(["cycle", REFERENCE, "--set", NO_RETURN])
        .assert()
        .code(0)
        .stdout(predicate::str::contains("no return"))
        .stdout(predicate::str::contains("did not get back home"))
        .stdout(predicate::str::contains("steady state after").not());
}

#[test]
fn bad_input_exits_2_naming_the_key() {
    let out = recovol()
        .args([
            "cycle",
            REFERENCE,
            "--json",
            "--set",
            "machine.dry_fricton=60N",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("machine.dry_fricton"), "{err}");
    assert!(!err.contains("panicked") && out.stdout.is_empty(), "{err}");
    recovol()
        .args(["cycle", "no-such-config.toml"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("no-such-config.toml"));
    recovol().args(["cycle"]).assert().code(2);
}

#[test]
fn a_trajectory_into_a_missing_folder_fails_and_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-folder");
    let out = recovol()
        .args(["cycle", REFERENCE, "--json", "--trajectory"])
        .arg(missing.join("cycle.csv"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error:") && err.contains("no-such-folder"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "{:?}", out.stdout);
    assert!(!missing.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// A simulation that fails on good input (here the step budget) is a failed run: exit 1,
/// nothing on stdout, no trajectory.
#[test]
fn a_failed_cycle_exits_1_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("cycle.csv");
    let out = recovol()
        .args(["cycle", REFERENCE, "--json", "--set", "solver.max_steps=5"])
        .arg("--trajectory")
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("step budget") && !err.contains("panicked"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "{:?}", out.stdout);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// `--set` reaches the [cycle] keys: the cycle time is the home time plus the dwell at home.
#[test]
fn set_overrides_the_cycle_keys() {
    let out = recovol()
        .args(["cycle", REFERENCE, "--json", "--set", "cycle.dwell_home=1s"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for which in ["first", "steady"] {
        let c = &v[which];
        let dwell = num(c, "cycle_time_s") - num(c, "home_time_s");
        assert!(
            (dwell - 1.0).abs() < 1e-9,
            "{which}: dwell at home {dwell} s"
        );
    }
}
