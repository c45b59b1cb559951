//! `recovol map` as a user runs it: the CSV and JSON have one row per grid point, in grid order,
//! with the documented columns; by default every point is judged by its periodic steady cycle
//! (a point equals the library's `steady_state` there), with `--stroke-only` by one stroke (a
//! point equals `simulate` there); feasible means every limit met; bad input exits 2.

use std::path::Path;

use predicates::prelude::*;
use serde_json::Value;

use recovol_model::cycle::{steady_state, SteadyOptions};
use recovol_model::params::Limits;
use recovol_model::{config, Params, SimOptions};

use crate::support::{assert_success, json, recovol, REFERENCE};

/// The reference machine: a "recovered" precharge (under the cycle, one precharge value).
/// A precharge filled from the supply: a precharge axis under the cycle too.
const SUPPLY: &str = "configs/pick-place-25.toml";

/// The columns `recovol map --help` documents, in order.
const COLUMNS: [&str; 31] = [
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
    "cycle_outcome",
    "cycles",
    "steady_precharge_pa",
    "air_per_cycle_kg",
    "forward_supply_kg",
    "return_supply_kg",
    "topup_kg",
    "free_air_per_cycle_nl",
    "cycle_savings",
    "cycle_time_s",
    "return_impact_velocity_m_s",
    "feasible",
    "error",
];

/// The cycle's columns (empty under --stroke-only): cycle_outcome to return_impact_velocity_m_s.
fn cycle_columns() -> &'static [&'static str] {
    let at = |name: &str| COLUMNS.iter().position(|c| *c == name).unwrap();
    &COLUMNS[at("cycle_outcome")..=at("return_impact_velocity_m_s")]
}

/// A stroke column and the `simulate --json` field it equals.
const STROKE_FIELDS: [(&str, &str); 12] = [
    ("outcome", "outcome"),
    ("holds", "holds"),
    ("x_stop_m", "x_stop_m"),
    ("stroke_time_s", "t_stop_s"),
    ("impact_velocity_m_s", "impact_velocity_m_s"),
    ("supply_air_kg", "supply_air_kg"),
    ("precharge_air_kg", "precharge_air_kg"),
    ("free_air_nl", "free_air_nl"),
    ("savings", "savings"),
    ("peak_pressure_exhaust_pa", "peak_pressure_exhaust_pa"),
    ("peak_pressure_work_pa", "peak_pressure_work_pa"),
    ("peak_deceleration_m_s2", "peak_deceleration_m_s2"),
];

fn map(args: &[&str], threads: Option<&str>) -> std::process::Output {
    let mut cmd = recovol();
    cmd.arg("map").args(args);
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n);
    }
    cmd.output().unwrap()
}

fn ok(out: &std::process::Output) {
    assert_success(out, &"map");
}

/// `recovol map ARGS --json`, parsed.
fn map_json(args: &[&str]) -> Value {
    let out = map(&[args, &["--json"]].concat(), None);
    ok(&out);
    json(&out.stdout)
}

fn points(v: &Value) -> &Vec<Value> {
    v["points"].as_array().unwrap()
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

fn col(name: &str) -> usize {
    COLUMNS.iter().position(|c| *c == name).unwrap()
}

/// A CSV cell as the JSON has it (empty: null; numbers, booleans and words as they read).
fn cell(text: &str) -> Value {
    if text.is_empty() {
        return Value::Null;
    }
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

/// The config's `[design.limits]`.
fn limits(path: &str, set: &[(&str, &str)]) -> Limits {
    let set: Vec<(String, String)> = set
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    config::load(Path::new(path), &set)
        .unwrap()
        .design
        .unwrap()
        .limits
}

/// The limits a point breaks, from its own fields, in the order `limits_broken` lists them
/// (the cycle's limits only when it was judged by the cycle).
fn broken_by(l: &Limits, p: &Value, cycle: bool) -> Vec<&'static str> {
    let over = |field: &str, lim: Option<f64>| {
        lim.is_some_and(|lim| p[field].as_f64().is_none_or(|x| x > lim))
    };
    let mut out = Vec::new();
    if over("peak_pressure_exhaust_pa", l.peak_pressure_pa) {
        out.push("peak_pressure");
    }
    if over("peak_deceleration_m_s2", l.peak_deceleration_m_s2) {
        out.push("peak_deceleration");
    }
    if over("stroke_time_s", l.stroke_time_s) {
        out.push("stroke_time");
    }
    if l.must_hold && p["holds"] != Value::Bool(true) {
        out.push("must_hold");
    }
    if cycle && over("cycle_time_s", l.cycle_time_s) {
        out.push("cycle_time");
    }
    if cycle && over("return_impact_velocity_m_s", l.return_impact_velocity_m_s) {
        out.push("return_impact_velocity");
    }
    out
}

/// Every point's `feasible` is "stopped, returned home (cycle), no limit broken", and
/// `limits_broken` counts each configured limit's points. Returns (feasible, stopped but
/// infeasible) counts.
fn check_feasibility(v: &Value, l: &Limits) -> (usize, usize) {
    let cycle = v["judged_by"] == "cycle";
    let mut names = vec![];
    let configured = [
        ("peak_pressure", l.peak_pressure_pa.is_some()),
        ("peak_deceleration", l.peak_deceleration_m_s2.is_some()),
        ("stroke_time", l.stroke_time_s.is_some()),
        ("must_hold", l.must_hold),
        ("cycle_time", cycle && l.cycle_time_s.is_some()),
        (
            "return_impact_velocity",
            cycle && l.return_impact_velocity_m_s.is_some(),
        ),
    ];
    for (name, on) in configured {
        if on {
            names.push(name);
        }
    }
    let mut counts = vec![0u64; names.len()];
    let (mut feasible, mut stopped_but_infeasible) = (0, 0);
    for p in points(v) {
        let broken = broken_by(l, p, cycle);
        for b in &broken {
            counts[names.iter().position(|n| n == b).unwrap()] += 1;
        }
        let stopped = p["outcome"] == "stopped";
        let returned = !cycle || p["cycle_outcome"] == "stopped";
        let want = stopped && returned && broken.is_empty();
        assert_eq!(p["feasible"], Value::Bool(want), "{p}");
        feasible += usize::from(want);
        stopped_but_infeasible += usize::from(stopped && !want);
    }
    let got: Vec<(String, u64)> = v["limits_broken"]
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
    let want: Vec<(String, u64)> = names
        .iter()
        .zip(counts)
        .map(|(n, c)| (n.to_string(), c))
        .collect();
    assert_eq!(got, want);
    (feasible, stopped_but_infeasible)
}

/// |a - b| <= 1e-12 |b| for two JSON numbers (or both null).
fn close(a: &Value, b: Option<f64>, what: &str) {
    match (a.as_f64(), b) {
        (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-12 * b.abs(), "{what}: {a} vs {b}"),
        (None, None) => {}
        _ => panic!("{what}: {a} vs {b:?}"),
    }
}

/// The config with one point's precharge and volume.
fn params_at(path: &str, p: &Value) -> Params {
    let mut params = config::load(Path::new(path), &[]).unwrap();
    params.recovery.precharge_pa = p["precharge_pa"].as_f64().unwrap();
    params.recovery.volume_m3 = p["volume_m3"].as_f64().unwrap();
    params
}

#[test]
fn csv_and_json_have_every_grid_point_in_grid_order() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("map.csv");
    let grid = [
        SUPPLY,
        "--precharge",
        "160kPa..700kPa:4",
        "--volume",
        "10cm3..150cm3:3",
        "--json",
        "--csv",
    ];
    let out = map(&[&grid[..], &[csv_path.to_str().unwrap()]].concat(), None);
    ok(&out);
    let (header, rows) = read_csv(&csv_path);
    assert_eq!(header, COLUMNS);
    assert_eq!(rows.len(), 12);
    let pre = [160e3, 340e3, 520e3, 700e3];
    let vol = [10e-6, 80e-6, 150e-6];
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
        assert!((sw - 0.025).abs() < 1e-12, "{sw}");
        let outcome = &row[col("outcome")];
        assert!(
            ["stopped", "end_of_stroke", "no_motion"].contains(&outcome.as_str()),
            "{outcome}"
        );
        let cycle = &row[col("cycle_outcome")];
        assert!(
            ["stopped", "end_of_stroke", "no_motion", "no_return"].contains(&cycle.as_str()),
            "{cycle}"
        );
        if outcome == "stopped" {
            for c in ["x_stop_m", "stroke_time_s", "savings", "holds"] {
                assert!(!row[col(c)].is_empty(), "{c} empty in row {k}");
            }
        }
        // A whole steady cycle has every cycle figure; the supply's precharge is the grid's.
        if cycle == "stopped" {
            for c in cycle_columns() {
                assert!(!row[col(c)].is_empty(), "{c} empty in row {k}");
            }
            let steady: f64 = row[col("steady_precharge_pa")].parse().unwrap();
            assert!((steady - p).abs() <= 1e-6 * p, "{steady} vs {p}");
            let part = |c: &str| row[col(c)].parse::<f64>().unwrap();
            let sum = part("forward_supply_kg") + part("return_supply_kg") + part("topup_kg");
            let total = part("air_per_cycle_kg");
            assert!((sum - total).abs() <= 1e-12 * total, "{sum} vs {total}");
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
    // Some cycle completes on this grid.
    assert!(rows.iter().any(|r| r[col("cycle_outcome")] == "stopped"));
    // `--help` documents every column, in order.
    let help = recovol().args(["map", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    let mut at = help.find("--csv").unwrap();
    for c in COLUMNS {
        let found = help[at..]
            .find(c)
            .unwrap_or_else(|| panic!("{c} not in --help"));
        at += found + c.len();
    }

    // The JSON has the same points, every column with the CSV's value.
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["judged_by"], "cycle");
    assert_eq!(v["precharge_is_input"], true);
    assert_eq!(v["switch_mode"], "config");
    assert_eq!(v["order"], "precharge-major");
    assert_eq!(v["precharge_pa"]["n"], 4);
    assert_eq!(v["volume_m3"]["n"], 3);
    assert_eq!(points(&v).len(), 12);
    for (p, row) in points(&v).iter().zip(&rows) {
        for c in COLUMNS {
            assert_eq!(p[c], cell(&row[col(c)]), "{c}: JSON {p}");
        }
    }
}

/// By the stroke the map is the old one: the precharge an axis, every stroke column what
/// `simulate --json` gives with those settings, the cycle columns empty.
#[test]
fn stroke_only_points_are_the_strokes_simulate_gives() {
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("map.csv");
    let out = map(
        &[
            REFERENCE,
            "--stroke-only",
            "--precharge",
            "160kPa..700kPa:4",
            "--volume",
            "10cm3..200cm3:3",
            "--json",
            "--csv",
            csv_path.to_str().unwrap(),
        ],
        None,
    );
    ok(&out);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["judged_by"], "stroke");
    assert_eq!(v["precharge_is_input"], true);
    let (header, rows) = read_csv(&csv_path);
    assert_eq!(header, COLUMNS);
    assert_eq!(rows.len(), 12);
    for row in &rows {
        for c in cycle_columns() {
            assert!(row[col(c)].is_empty(), "{c} under --stroke-only: {row:?}");
        }
        let sw: f64 = row[col("switch_at_m")].parse().unwrap();
        assert!((sw - 0.03998634).abs() < 1e-12, "{sw}");
    }
    assert!(rows.iter().any(|r| r[col("outcome")] == "stopped"));
    for k in [0, 5, 11] {
        let p = &points(&v)[k];
        let s = recovol()
            .args(["simulate", REFERENCE, "--json"])
            .args([
                "--set",
                &format!("recovery.precharge={}", p["precharge_pa"]),
            ])
            .args(["--set", &format!("recovery.volume={}", p["volume_m3"])])
            .output()
            .unwrap();
        ok(&s);
        let s: Value = serde_json::from_slice(&s.stdout).unwrap();
        for (c, field) in STROKE_FIELDS {
            assert_eq!(p[c], s[field], "point {k}: {c} vs simulate's {field}");
        }
        let air = s["supply_air_kg"].as_f64().unwrap() + s["precharge_air_kg"].as_f64().unwrap();
        assert_eq!(p["air_kg"].as_f64(), Some(air));
    }
}

/// One point of the cycle map is the steady cycle the library finds for its settings (what
/// `recovol cycle` prints as `steady`), to 1e-12: the cycle's figures and its forward stroke.
#[test]
fn a_cycle_point_is_the_steady_state_of_its_settings() {
    for (config, args) in [
        (
            REFERENCE,
            ["--precharge", "400kPa", "--volume", "20cm3..120cm3:3"],
        ),
        (
            SUPPLY,
            ["--precharge", "300kPa..600kPa:2", "--volume", "40cm3"],
        ),
    ] {
        let v = map_json(&[&[config][..], &args].concat());
        for p in points(&v) {
            assert_eq!(p["cycle_outcome"], "stopped", "{p}");
            let s = steady_state(
                &params_at(config, p),
                &SimOptions::default(),
                &SteadyOptions::default(),
                None,
            )
            .unwrap();
            assert!(s.completed());
            let c = &s.steady.result;
            assert_eq!(p["cycles"].as_u64(), Some(s.cycles as u64));
            close(&p["steady_precharge_pa"], Some(c.precharge_pa), "precharge");
            close(&p["air_per_cycle_kg"], Some(c.air.total_kg), "air");
            close(
                &p["forward_supply_kg"],
                Some(c.air.forward_supply_kg),
                "fwd",
            );
            close(&p["return_supply_kg"], Some(c.air.return_supply_kg), "ret");
            close(&p["topup_kg"], Some(c.air.topup_kg), "topup");
            close(&p["free_air_per_cycle_nl"], Some(c.air.free_air_nl), "NL");
            close(&p["cycle_savings"], c.savings, "savings");
            close(&p["cycle_time_s"], c.cycle_time_s, "cycle time");
            close(
                &p["return_impact_velocity_m_s"],
                c.return_impact_velocity_m_s,
                "return impact",
            );
            // The stroke columns are the steady cycle's forward stroke.
            let f = &c.forward;
            close(&p["x_stop_m"], f.x_stop_m, "x_stop");
            close(&p["stroke_time_s"], f.t_stop_s, "stroke time");
            close(&p["supply_air_kg"], Some(f.supply_air_kg), "supply air");
            close(&p["savings"], f.savings, "stroke savings");
            close(
                &p["peak_pressure_exhaust_pa"],
                Some(f.peak_pressure_exhaust_pa),
                "peak pressure",
            );
            close(
                &p["peak_deceleration_m_s2"],
                Some(f.peak_deceleration_m_s2),
                "peak deceleration",
            );
            assert_eq!(p["holds"].as_bool(), f.holds);
        }
    }
}

#[test]
fn the_map_is_the_same_on_one_and_two_threads() {
    for args in [
        &[
            REFERENCE,
            "--precharge",
            "400kPa",
            "--volume",
            "20cm3..400cm3:8",
            "--json",
        ][..],
        &[
            SUPPLY,
            "--precharge",
            "150kPa..650kPa:5",
            "--volume",
            "20cm3..120cm3:5",
            "--json",
        ],
        &[
            REFERENCE,
            "--stroke-only",
            "--precharge",
            "150kPa..650kPa:5",
            "--volume",
            "20cm3..120cm3:5",
            "--json",
        ],
    ] {
        let one = map(args, Some("1"));
        let two = map(args, Some("2"));
        ok(&one);
        ok(&two);
        assert_eq!(one.stdout, two.stdout, "{args:?}");
    }
}

#[test]
fn solve_switch_puts_every_reachable_point_on_the_target() {
    for (judged_by, args) in [
        ("cycle", &["--precharge", "400kPa"][..]),
        (
            "stroke",
            &["--stroke-only", "--precharge", "200kPa..400kPa:2"],
        ),
    ] {
        let grid = [
            REFERENCE,
            "--volume",
            "40cm3..80cm3:2",
            "--solve-switch",
            "--target-x",
            "0.42m",
        ];
        let v = map_json(&[&grid[..], args].concat());
        assert_eq!(v["judged_by"], judged_by);
        assert_eq!(v["switch_mode"], "solved");
        assert_eq!(v["target_x_m"], 0.42);
        let mut stopped = 0;
        for p in points(&v) {
            if p["outcome"] == "stopped" {
                stopped += 1;
                // The switch solve's documented root tolerance: |x_stop - target| <= 1e-6 m;
                // under the cycle the point is re-judged from the configured first state, so
                // its steady state (to 1e-8) may move x_stop by a little more.
                let x = p["x_stop_m"].as_f64().unwrap();
                assert!((x - 0.42).abs() <= 1.1e-6, "{judged_by}: x_stop {x}");
                let sw = p["switch_at_m"].as_f64().unwrap();
                assert!((0.005..=0.25).contains(&sw), "switch {sw}");
                assert!(p["feasible"].is_boolean());
                assert_eq!(p["cycle_outcome"].is_null(), judged_by == "stroke");
            } else {
                assert_eq!(p["outcome"], "unreachable");
            }
        }
        assert!(stopped > 0, "{judged_by}");
    }
}

#[test]
fn the_summary_says_where_the_switch_is_and_what_judged_the_map() {
    let grid = [
        "map",
        REFERENCE,
        "--precharge",
        "400kPa",
        "--volume",
        "42cm3..84cm3:2",
    ];
    recovol()
        .args(grid)
        .assert()
        .success()
        .stdout(predicate::str::contains("1 x 2 points"))
        .stdout(predicate::str::contains("first precharge 400.0 kPa"))
        .stdout(predicate::str::contains(
            "judged by: the periodic steady cycle",
        ))
        .stdout(predicate::str::contains("recovery.switch_at = 0.0400 m"))
        .stdout(predicate::str::contains("outcomes:"))
        .stdout(predicate::str::contains(
            "steady precharge (completed cycles)",
        ))
        .stdout(predicate::str::contains("air per cycle (completed cycles)"))
        .stdout(predicate::str::contains("cycle time (completed cycles)"));
    recovol()
        .args(grid)
        .arg("--stroke-only")
        .assert()
        .success()
        .stdout(predicate::str::contains("precharge 400.0..400.0 kPa"))
        .stdout(predicate::str::contains("judged by: one stroke"))
        .stdout(predicate::str::contains("air per stroke (stopped points)"))
        .stdout(predicate::str::contains("cycle time").not());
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
            &["--precharge", "2000kPa", "--volume", "10cm3..20cm3:2"],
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
    // The same by the stroke, with a precharge axis.
    recovol()
        .args(["map", REFERENCE, "--stroke-only", "--volume", "10cm3"])
        .args(["--precharge", "110kPa..2000kPa:3"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("rated_pressure"));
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

/// Under the cycle with a "recovered" precharge the cycle makes the precharge: an axis of it
/// is refused (exit 2, nothing written) with why and what to do; one value, or
/// --stroke-only, is a map.
#[test]
fn a_recovered_precharge_axis_under_the_cycle_exits_2_saying_why() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("map.csv");
    let out = map(
        &[
            REFERENCE,
            "--precharge",
            "200kPa..400kPa:2",
            "--volume",
            "42cm3",
            "--csv",
            csv.to_str().unwrap(),
        ],
        None,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    assert!(!csv.exists(), "a CSV was written");
    let err = String::from_utf8_lossy(&out.stderr);
    for words in [
        "--precharge 200 kPa..400 kPa:2",
        "recovery.precharge_source = \"recovered\"",
        "the precharge is not an input",
        "what the brake itself leaves in the additional volume",
        "steady_precharge_pa",
        "Give one value (--precharge 400kPa: it only starts the iteration)",
        "or pass --stroke-only",
    ] {
        assert!(err.contains(words), "`{words}` not in: {err}");
    }
    for args in [
        &["--precharge", "200kPa"][..],
        &["--precharge", "200kPa..400kPa:2", "--stroke-only"],
    ] {
        ok(&map(
            &[&[REFERENCE, "--volume", "42cm3"][..], args].concat(),
            None,
        ));
    }
    // With the precharge filled from the supply it stays an axis under the cycle.
    ok(&map(
        &[
            SUPPLY,
            "--precharge",
            "200kPa..400kPa:2",
            "--volume",
            "42cm3",
        ],
        None,
    ));
}

/// Feasible is "stopped, returned home, every limit met", each limit counted, under the cycle
/// (its limits included; a return that never gets home is not feasible) and by the stroke.
#[test]
fn points_are_feasible_only_when_they_stop_return_and_meet_every_limit() {
    // The config's limits (cycle_time among them) with a stroke time of 0.66 s: at this switch
    // the stroke takes 0.629-0.695 s over the volumes, so some points are feasible and some
    // stop but break the limit.
    let set = ("recovery.switch_at", "40mm");
    let time = ("design.limits.stroke_time", "0.66s");
    let v = map_json(&[
        REFERENCE,
        "--set",
        "recovery.switch_at=40mm",
        "--set",
        "design.limits.stroke_time=0.66s",
        "--precharge",
        "400kPa",
        "--volume",
        "10cm3..400cm3:6",
    ]);
    assert_eq!(v["judged_by"], "cycle");
    let l = limits(REFERENCE, &[set, time]);
    assert!(l.cycle_time_s.is_some());
    let (feasible, stopped_but_infeasible) = check_feasibility(&v, &l);
    assert!(feasible > 0, "the grid has a feasible point");
    assert!(
        stopped_but_infeasible > 0,
        "the grid has a stop that breaks a limit"
    );
    let names: Vec<&str> = v["limits_broken"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["limit"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"cycle_time"), "{names:?}");
    // By the stroke: the stroke's limits only (a stroke time of 0.61 s: these strokes take
    // 0.57-0.65 s).
    let v = map_json(&[
        REFERENCE,
        "--stroke-only",
        "--set",
        "design.limits.stroke_time=0.61s",
        "--precharge",
        "101.325kPa..700kPa:4",
        "--volume",
        "20cm3..100cm3:3",
    ]);
    let stroke_time = ("design.limits.stroke_time", "0.61s");
    let (_, stopped_but_infeasible) = check_feasibility(&v, &limits(REFERENCE, &[stroke_time]));
    assert!(
        stopped_but_infeasible > 0,
        "the grid has a stop that breaks a limit"
    );
    assert!(!v.to_string().contains("\"cycle_time\""));
}

/// With cycle_time and return_impact_velocity limits set at the middle of the map's own
/// values, every feasible point keeps both, and each breaks some points.
#[test]
fn every_feasible_point_keeps_the_cycle_time_and_return_impact_limits() {
    let grid = [
        SUPPLY,
        "--precharge",
        "160kPa..700kPa:4",
        "--volume",
        "10cm3..150cm3:4",
    ];
    let free = map_json(&grid);
    let median = |field: &str| {
        let mut x: Vec<f64> = points(&free)
            .iter()
            .filter_map(|p| p[field].as_f64())
            .collect();
        x.sort_by(f64::total_cmp);
        x[x.len() / 2]
    };
    let (t, u) = (median("cycle_time_s"), median("return_impact_velocity_m_s"));
    let set_t = format!("design.limits.cycle_time={t}s");
    let set_u = format!("design.limits.return_impact_velocity={u}m/s");
    let v = map_json(&[&grid[..], &["--set", &set_t, "--set", &set_u]].concat());
    let l = limits(
        SUPPLY,
        &[
            ("design.limits.cycle_time", &format!("{t}s")),
            ("design.limits.return_impact_velocity", &format!("{u}m/s")),
        ],
    );
    assert_eq!(l.cycle_time_s, Some(t));
    assert_eq!(l.return_impact_velocity_m_s, Some(u));
    let (feasible, _) = check_feasibility(&v, &l);
    assert!(feasible > 0);
    for p in points(&v).iter().filter(|p| p["feasible"] == true) {
        assert!(p["cycle_time_s"].as_f64().unwrap() <= t, "{p}");
        assert!(
            p["return_impact_velocity_m_s"].as_f64().unwrap() <= u,
            "{p}"
        );
    }
    let count = |name: &str| {
        v["limits_broken"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["limit"] == name)
            .and_then(|c| c["points"].as_u64())
            .unwrap()
    };
    assert!(count("cycle_time") > 0);
    assert!(count("return_impact_velocity") > 0);
}

#[test]
fn the_summary_counts_the_points_that_break_each_limit() {
    for extra in [&[][..], &["--stroke-only"]] {
        let args = [
            &[REFERENCE, "--precharge", "101.325kPa", "--volume", "20cm3"][..],
            extra,
        ]
        .concat();
        let v = map_json(&args);
        let feasible = points(&v).iter().filter(|p| p["feasible"] == true).count();
        let counts: Vec<String> = v["limits_broken"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| format!("{} {}", c["points"], c["limit"].as_str().unwrap()))
            .collect();
        let done = if extra.is_empty() {
            "stopped, returned home"
        } else {
            "stopped"
        };
        let out = map(&args, None);
        ok(&out);
        let text = String::from_utf8_lossy(&out.stdout);
        let want = format!(
            "feasible ({done}, every limit met): {feasible} of 1 points; points breaking a \
             limit: {}\n",
            counts.join(", ")
        );
        assert!(text.contains(&want), "{want} not in:\n{text}");
        assert_eq!(text.contains("cycle_time"), extra.is_empty(), "{text}");
    }
}

#[test]
fn a_precharge_below_ambient_is_refused() {
    for args in [
        &["--precharge", "100kPa"][..],
        &["--stroke-only", "--precharge", "100kPa..700kPa:4"],
    ] {
        recovol()
            .args(["map", REFERENCE, "--volume", "20cm3"])
            .args(args)
            .assert()
            .code(2)
            .stderr(predicate::str::contains("--precharge 100 kPa"))
            .stderr(predicate::str::contains("below the ambient pressure"))
            .stderr(predicate::str::contains(
                "allowed 101.325 kPa to 1101.325 kPa",
            ));
    }
}
