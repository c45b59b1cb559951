//! `recovol map` as a user runs it: the CSV and JSON have one row per grid point, in grid order,
//! with the documented columns; a point equals `simulate` there; bad input exits 2.

use std::path::Path;

use assert_cmd::Command;
use predicates::prelude::*;

const REFERENCE: &str = "configs/alur-1500.toml";

/// The columns `recovol map --help` documents, in order.
const COLUMNS: [&str; 20] = [
    "i_precharge",
    "i_volume",
    "precharge_pa",
    "volume_m3",
    "switch_at_m",
    "outcome",
    "holds",
    "x_stop_m",
    "stroke_time_s",
    "impact_velocity_m_s",
    "supply_air_kg",
    "precharge_air_kg",
    "air_kg",
    "free_air_nl",
    "savings",
    "peak_pressure_exhaust_pa",
    "peak_pressure_work_pa",
    "peak_deceleration_m_s2",
    "feasible",
    "error",
];

fn recovol() -> Command {
    Command::cargo_bin("recovol").expect("binary built")
}

fn map(args: &[&str], threads: Option<&str>) -> std::process::Output {
    let mut cmd = recovol();
    cmd.arg("map").args(args);
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n);
    }
    cmd.output().unwrap()
}

fn ok(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn csv_and_json_have_every_grid_point_in_grid_order() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("map.csv");
    let grid = [
        REFERENCE,
        "--precharge",
        "160kPa..700kPa:4",
        "--volume",
        "10cm3..200cm3:3",
        "--json",
        "--csv",
    ];
    let out = map(&[&grid[..], &[csv_path.to_str().unwrap()]].concat(), None);
    ok(&out);
    let (header, rows) = read_csv(&csv_path);
    assert_eq!(header, COLUMNS);
    assert_eq!(rows.len(), 12);
    let col = |name: &str| COLUMNS.iter().position(|c| *c == name).unwrap();
    let pre = [160e3, 340e3, 520e3, 700e3];
    let vol = [10e-6, 105e-6, 200e-6];
    for (k, row) in rows.iter().enumerate() {
        let (i, j) = (k / 3, k % 3);
        assert_eq!(row[col("i_precharge")], i.to_string());
        assert_eq!(row[col("i_volume")], j.to_string());
        let p: f64 = row[col("precharge_pa")].parse().unwrap();
        let v: f64 = row[col("volume_m3")].parse().unwrap();
        assert!((p - pre[i]).abs() < 1e-6 * pre[i], "{p}");
        assert!((v - vol[j]).abs() < 1e-9 * vol[j], "{v}");
        // The config's switching point everywhere.
        let sw: f64 = row[col("switch_at_m")].parse().unwrap();
        assert!((sw - 0.1855).abs() < 1e-12, "{sw}");
        let outcome = &row[col("outcome")];
        assert!(
            ["stopped", "end_of_stroke", "no_motion"].contains(&outcome.as_str()),
            "{outcome}"
        );
        if outcome == "stopped" {
            for c in ["x_stop_m", "stroke_time_s", "savings", "holds"] {
                assert!(!row[col(c)].is_empty(), "{c} empty in row {k}");
            }
        }
        for c in [
            "air_kg",
            "free_air_nl",
            "peak_pressure_exhaust_pa",
            "peak_deceleration_m_s2",
        ] {
            let x: f64 = row[col(c)].parse().unwrap();
            assert!(x.is_finite() && x >= 0.0, "{c} = {x}");
        }
        assert!(row[col("error")].is_empty());
    }
    // Some brake stops the table on this grid.
    assert!(rows.iter().any(|r| r[col("outcome")] == "stopped"));

    // The JSON has the same points.
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["switch_mode"], "config");
    assert_eq!(v["order"], "precharge-major");
    assert_eq!(v["precharge_pa"]["n"], 4);
    assert_eq!(v["volume_m3"]["n"], 3);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 12);
    for (p, row) in points.iter().zip(&rows) {
        for c in COLUMNS {
            assert!(p.get(c).is_some(), "JSON point lacks {c}");
        }
        assert_eq!(p["outcome"], row[col("outcome")].as_str());
        if let Some(x) = p["x_stop_m"].as_f64() {
            let xc: f64 = row[col("x_stop_m")].parse().unwrap();
            assert_eq!(x, xc);
        }
    }

    // A point is the stroke `simulate` gives with those settings.
    let k = rows
        .iter()
        .position(|r| r[col("outcome")] == "stopped")
        .unwrap();
    let s = recovol()
        .args(["simulate", REFERENCE, "--json"])
        .args([
            "--set",
            &format!("recovery.precharge={}", rows[k][col("precharge_pa")]),
        ])
        .args([
            "--set",
            &format!("recovery.volume={}", rows[k][col("volume_m3")]),
        ])
        .output()
        .unwrap();
    ok(&s);
    let s: serde_json::Value = serde_json::from_slice(&s.stdout).unwrap();
    assert_eq!(s["x_stop_m"], points[k]["x_stop_m"]);
    assert_eq!(
        s["peak_pressure_exhaust_pa"],
        points[k]["peak_pressure_exhaust_pa"]
    );
}

#[test]
fn the_map_is_the_same_on_one_and_two_threads() {
    let args = [
        REFERENCE,
        "--precharge",
        "150kPa..650kPa:5",
        "--volume",
        "20cm3..120cm3:5",
        "--json",
    ];
    let one = map(&args, Some("1"));
    let two = map(&args, Some("2"));
    ok(&one);
    ok(&two);
    assert_eq!(one.stdout, two.stdout);
}

#[test]
fn solve_switch_puts_every_reachable_point_on_the_target() {
    let out = map(
        &[
            REFERENCE,
            "--precharge",
            "200kPa..400kPa:2",
            "--volume",
            "40cm3..80cm3:2",
            "--solve-switch",
            "--target-x",
            "0.42m",
            "--json",
        ],
        None,
    );
    ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["switch_mode"], "solved");
    assert_eq!(v["target_x_m"], 0.42);
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 4);
    let mut stopped = 0;
    for p in points {
        if p["outcome"] == "stopped" {
            stopped += 1;
            // The switch solve's documented root tolerance: |x_stop - target| <= 1e-6 m.
            let x = p["x_stop_m"].as_f64().unwrap();
            assert!((x - 0.42).abs() <= 1e-6, "x_stop {x}");
            let sw = p["switch_at_m"].as_f64().unwrap();
            assert!((0.005..=0.25).contains(&sw), "switch {sw}");
            assert!(p["feasible"].is_boolean());
        } else {
            assert_eq!(p["outcome"], "unreachable");
        }
    }
    assert!(stopped > 0);
}

#[test]
fn the_summary_says_where_the_switch_is() {
    recovol()
        .args([
            "map",
            REFERENCE,
            "--precharge",
            "400kPa",
            "--volume",
            "42cm3..84cm3:2",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("1 x 2 points"))
        .stdout(predicate::str::contains("recovery.switch_at = 0.1855 m"))
        .stdout(predicate::str::contains("outcomes:"));
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let cases: [(&[&str], &str); 7] = [
        (
            &[
                "--precharge",
                "100kPa-700kPa:5",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "write LO..HI:N",
        ),
        (
            &[
                "--precharge",
                "100kPa..700kPa",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "`:N` is missing",
        ),
        (
            &[
                "--precharge",
                "100kPa..700kPa:x",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "not a whole number",
        ),
        (
            &[
                "--precharge",
                "700kPa..100kPa:3",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "is above HI",
        ),
        (
            &[
                "--precharge",
                "100kPa..700kPa:3",
                "--volume",
                "10kg..20cm3:2",
            ],
            "unknown unit `kg`",
        ),
        (
            &[
                "--precharge",
                "100kPa..2000kPa:3",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "rated_pressure",
        ),
        (
            &[
                "--precharge",
                "100kPa..700kPa:0",
                "--volume",
                "10cm3..20cm3:2",
            ],
            "number of points",
        ),
    ];
    for (args, says) in cases {
        recovol()
            .arg("map")
            .arg(REFERENCE)
            .args(args)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(says));
    }
    // --target-x only with --solve-switch.
    recovol()
        .args([
            "map",
            REFERENCE,
            "--precharge",
            "400kPa",
            "--volume",
            "42cm3",
            "--target-x",
            "0.4m",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--solve-switch"));
}

/// The reference config's `[design.limits]`: 10 barg, 0.5 g, 0.7 s.
const PEAK_PRESSURE_PA: f64 = 10e5 + 101_325.0;
const PEAK_DECELERATION_M_S2: f64 = 0.5 * 9.80665;
const STROKE_TIME_S: f64 = 0.7;

#[test]
fn fixed_switch_points_are_feasible_only_when_they_stop_within_every_limit() {
    let out = map(
        &[
            REFERENCE,
            "--precharge",
            "101.325kPa..700kPa:4",
            "--volume",
            "20cm3..100cm3:3",
            "--json",
        ],
        None,
    );
    ok(&out);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points = v["points"].as_array().unwrap();
    let mut broken = [0usize; 3];
    let mut stopped_but_infeasible = 0;
    for p in points {
        let stopped = p["outcome"] == "stopped";
        let pressure = p["peak_pressure_exhaust_pa"].as_f64().unwrap() > PEAK_PRESSURE_PA;
        let decel = p["peak_deceleration_m_s2"].as_f64().unwrap() > PEAK_DECELERATION_M_S2;
        let slow = p["stroke_time_s"]
            .as_f64()
            .is_none_or(|t| t > STROKE_TIME_S);
        for (n, b) in broken.iter_mut().zip([pressure, decel, slow]) {
            *n += usize::from(b);
        }
        let want = stopped && !pressure && !decel && !slow;
        assert_eq!(p["feasible"], serde_json::Value::Bool(want), "{p}");
        stopped_but_infeasible += usize::from(stopped && !want);
    }
    assert!(
        stopped_but_infeasible > 0,
        "the grid has a stop that breaks a limit"
    );
    let counts: Vec<(String, u64)> = v["limits_broken"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["limit"].as_str().unwrap().to_string(),
                c["points"].as_u64().unwrap(),
            )
        })
        .collect();
    let want: Vec<(String, u64)> = ["peak_pressure", "peak_deceleration", "stroke_time"]
        .iter()
        .zip(broken)
        .map(|(l, n)| (l.to_string(), n as u64))
        .collect();
    assert_eq!(counts, want);
}

#[test]
fn the_summary_counts_the_points_that_break_each_limit() {
    recovol()
        .args([
            "map",
            REFERENCE,
            "--precharge",
            "101.325kPa",
            "--volume",
            "20cm3",
        ])
        .assert()
        .success()
        // 0.726 s at this point: it stops, slower than the 0.7 s limit.
        .stdout(predicate::str::contains(
            "feasible (stopped, every limit met): 0 of 1 points",
        ))
        .stdout(predicate::str::contains(
            "points breaking a limit: 0 peak_pressure, 0 peak_deceleration, 1 stroke_time",
        ));
}

#[test]
fn a_precharge_below_ambient_is_refused() {
    recovol()
        .args([
            "map",
            REFERENCE,
            "--precharge",
            "100kPa..700kPa:4",
            "--volume",
            "20cm3",
        ])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--precharge 100 kPa"))
        .stderr(predicate::str::contains("below the ambient pressure"))
        .stderr(predicate::str::contains(
            "allowed 101.325 kPa to 1101.325 kPa",
        ));
}
