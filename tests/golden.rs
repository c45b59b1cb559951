//! Golden outputs: every command's JSON (and CSV) on the committed configs, byte for byte
//! against `tests/golden/`. A refactoring must leave them unchanged; an intended change of
//! behaviour rewrites them with `RECOVOL_BLESS=1 cargo test --release --test cli golden::` and the
//! diff is committed with the change that explains it.
//!
//! Only what cannot repeat is masked: wall times, the report's timings, date and command line.
//! Each output, as written, also validates against its schema in docs/schema/ (tests/schema.rs).

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::schema::validate;
use crate::support::{recovol, root, stdout_of, REFERENCE};

/// Runs recovol from the repository root, so that every path in the output is relative.
fn run(args: &[&str]) -> Vec<u8> {
    stdout_of(recovol().env("RAYON_NUM_THREADS", "2").args(args))
}

/// Replaces the values that differ from run to run by a fixed marker.
pub fn mask(v: &mut Value) {
    match v {
        Value::Object(map) => {
            for (k, x) in map.iter_mut() {
                let volatile = matches!(
                    k.as_str(),
                    "wall_time_s" | "timing" | "date_utc" | "command_line"
                );
                if volatile {
                    *x = Value::String("<masked>".into());
                } else {
                    mask(x);
                }
            }
        }
        Value::Array(items) => items.iter_mut().for_each(mask),
        _ => {}
    }
}

pub fn masked_json(bytes: &[u8]) -> String {
    let mut v: Value = serde_json::from_slice(bytes).expect("JSON");
    mask(&mut v);
    serde_json::to_string_pretty(&v).unwrap() + "\n"
}

/// Compares `actual` with `tests/golden/NAME`, or writes it there under RECOVOL_BLESS=1.
fn check(name: &str, actual: &str) {
    let path = root().join("tests/golden").join(name);
    if std::env::var_os("RECOVOL_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (bless with RECOVOL_BLESS=1)", path.display()));
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(expected.lines().count().min(actual.lines().count()));
        panic!(
            "{name} differs from {} at line {}:\n expected: {:?}\n   actual: {:?}",
            path.display(),
            line + 1,
            expected.lines().nth(line),
            actual.lines().nth(line)
        );
    }
}

fn tmp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    (dir, path)
}

#[test]
fn simulate_json_and_trajectory() {
    let (_dir, csv) = tmp("trajectory.csv");
    let out = run(&[
        "simulate",
        REFERENCE,
        "--json",
        "--trajectory",
        csv.to_str().unwrap(),
    ]);
    validate("simulate", &out);
    check("simulate.json", &masked_json(&out));
    check(
        "simulate-trajectory.csv",
        &std::fs::read_to_string(&csv).unwrap(),
    );
}

#[test]
fn cycle_json_and_trajectory() {
    let (_dir, csv) = tmp("cycle.csv");
    let out = run(&[
        "cycle",
        REFERENCE,
        "--json",
        "--trajectory",
        csv.to_str().unwrap(),
    ]);
    validate("cycle", &out);
    check("cycle.json", &masked_json(&out));
    check(
        "cycle-trajectory.csv",
        &std::fs::read_to_string(&csv).unwrap(),
    );
}

#[test]
fn optimize_one_payload_and_a_range() {
    let one = run(&[
        "optimize",
        REFERENCE,
        "--target-x",
        "0.40",
        "--payload",
        "34kg",
        "--json",
    ]);
    validate("optimize", &one);
    check("optimize.json", &masked_json(&one));
    let range = run(&[
        "optimize",
        REFERENCE,
        "--target-x",
        "0.40",
        "--payload",
        "32kg..36kg",
        "--json",
    ]);
    validate("optimize", &range);
    check("optimize-range.json", &masked_json(&range));
}

/// `recovol map ... --json`, its output validated.
fn map(args: &[&str]) -> Vec<u8> {
    let out = run(args);
    validate("map", &out);
    out
}

#[test]
fn map_fixed_and_solved_switch() {
    // Judged by the steady cycle (the default): the reference's "recovered" precharge is one
    // value, the first cycle's.
    let (_dir, csv) = tmp("map.csv");
    let grid = ["--precharge", "400kPa", "--volume", "20cm3..100cm3:3"];
    let mut args = vec!["map", REFERENCE];
    args.extend(grid);
    args.extend(["--json", "--csv", csv.to_str().unwrap()]);
    check("map.json", &masked_json(&map(&args)));
    check("map.csv", &std::fs::read_to_string(&csv).unwrap());
    let mut solved = vec!["map", REFERENCE, "--solve-switch", "--target-x", "0.40"];
    solved.extend(grid);
    solved.push("--json");
    check("map-solved.json", &masked_json(&map(&solved)));

    // By one stroke (--stroke-only): the precharge an axis.
    let (_dir, csv) = tmp("map-stroke.csv");
    let grid = [
        "--stroke-only",
        "--precharge",
        "101.325kPa..700kPa:4",
        "--volume",
        "20cm3..100cm3:3",
    ];
    let mut args = vec!["map", REFERENCE];
    args.extend(grid);
    args.extend(["--json", "--csv", csv.to_str().unwrap()]);
    check("map-stroke.json", &masked_json(&map(&args)));
    check("map-stroke.csv", &std::fs::read_to_string(&csv).unwrap());
    let mut solved = vec!["map", REFERENCE, "--solve-switch", "--target-x", "0.40"];
    solved.extend(grid);
    solved.push("--json");
    check("map-solved-stroke.json", &masked_json(&map(&solved)));
}

#[test]
fn calibrate_and_adequacy() {
    for (kind, extra) in [
        ("calibrate", &[][..]),
        ("calibrate-cross-validate", &["--cross-validate"][..]),
    ] {
        let fit = [
            "calibrate",
            REFERENCE,
            "--data",
            "data/table2-calibration.csv",
            "--fit",
            "machine.dry_friction,machine.viscous_friction",
            "--json",
        ];
        let out = run(&[&fit[..], extra].concat());
        validate(kind, &out);
        check(&format!("{kind}.json"), &masked_json(&out));
    }
    let out = run(&[
        "adequacy",
        "--data",
        "data/table2-calibration.csv",
        "--model-column",
        "x_theory",
        "--params",
        "0",
        "--json",
    ]);
    validate("adequacy", &out);
    check("adequacy.json", &masked_json(&out));
}

#[test]
fn regress_against_the_committed_baseline() {
    let (_dir, out) = tmp("regress.json");
    let status = recovol()
        .args(["regress", "configs", "--baseline", "configs/baseline.json"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(
        status.status.code(),
        Some(0),
        "the committed baseline no longer holds: {}",
        String::from_utf8_lossy(&status.stdout)
    );
    let written = std::fs::read(&out).unwrap();
    validate("regress", &written);
    check("regress.json", &masked_json(&written));
}

#[test]
fn report_json() {
    let (dir, html) = tmp("report.html");
    let json = dir.path().join("report.json");
    run(&[
        "report",
        REFERENCE,
        "--out",
        html.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
        "--data",
        "data/table2-calibration.csv",
    ]);
    let written = std::fs::read(&json).unwrap();
    validate("report", &written);
    check("report.json", &masked_json(&written));
    assert!(Path::new(&html).is_file());
}
