//! `recovol calibrate --cross-validate` and `--compare` end to end: the folds are ordinary
//! calibrations of the reduced files, the comparison sorts and flags as its rule says, and a bad
//! candidates file is refused naming the candidate and the key.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::support::{f, json, run, stdout, REFERENCE};

const TABLE2: &str = "data/table2-calibration.csv";

fn json_of(args: &[&str]) -> Value {
    let out = stdout(args);
    crate::schema::validate(kind_of(args), &out);
    json(&out)
}

/// The kind of document a command line writes with `--json` (docs/schema/).
fn kind_of(args: &[&str]) -> &'static str {
    match args[0] {
        "calibrate" if args.contains(&"--compare") => "calibrate-compare",
        "calibrate" if args.contains(&"--cross-validate") => "calibrate-cross-validate",
        "calibrate" => "calibrate",
        "simulate" => "simulate",
        other => panic!("no document kind for {other}"),
    }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `--cross-validate --json`: the calibration's fields as without the flag, then the
/// information criteria and `cross_validation: {rms_m, rows: [{row, error_m, ...}]}` in the
/// file's row order; each fold is `recovol calibrate` of the calibrated values (given exactly,
/// with `--set`) on the file without that row, and predicts the row as `recovol simulate` of
/// that fit does: the same numbers.
#[test]
fn folds_are_calibrations_of_the_reduced_files() {
    let fit = "machine.dry_friction,recovery.switch_at";
    let args = [
        "calibrate",
        REFERENCE,
        "--data",
        TABLE2,
        "--fit",
        fit,
        "--starts",
        "2",
    ];
    let plain = json_of(&[&args[..], &["--json"]].concat());
    let j = json_of(&[&args[..], &["--cross-validate", "--json"]].concat());
    assert_eq!(j["fitted"], plain["fitted"]);
    assert_eq!(j["rms_m"], plain["rms_m"]);
    assert_eq!(j["information"]["observations"], 18);
    assert_eq!(j["information"]["parameters"], 2);
    let cv = &j["cross_validation"];
    let rows = cv["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let calibrated: Vec<String> = ["machine.dry_friction", "recovery.switch_at"]
        .iter()
        .map(|k| format!("{k}={}", f(&j["fitted"], k)))
        .collect();
    let csv = std::fs::read_to_string(TABLE2).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let dir = tempfile::tempdir().unwrap();
    let mut ss = 0.0;
    for (i, fold) in rows.iter().enumerate() {
        assert_eq!(fold["row"], i + 1);
        assert_eq!(fold["line"], i + 2);
        let reduced: Vec<&str> = lines
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != i + 1)
            .map(|(_, l)| *l)
            .collect();
        let file = write(
            dir.path(),
            &format!("without-{}.csv", i + 1),
            &reduced.join("\n"),
        );
        let mut a = vec![
            "calibrate",
            REFERENCE,
            "--data",
            file.to_str().unwrap(),
            "--fit",
            fit,
            "--starts",
            "2",
            "--json",
        ];
        for s in &calibrated {
            a.extend(["--set", s]);
        }
        let c = json_of(&a);
        assert_eq!(fold["fitted"], c["fitted"], "row {}", i + 1);
        assert_eq!(fold["fit_rms_m"], c["rms_m"], "row {}", i + 1);
        let cells: Vec<&str> = lines[i + 1].split(',').collect();
        let mut sim = vec![
            "simulate".to_string(),
            REFERENCE.to_string(),
            "--set".to_string(),
            format!("recovery.volume={}cm3", cells[0]),
            "--set".to_string(),
            format!("recovery.precharge={}Pa", cells[1]),
            "--json".to_string(),
        ];
        for k in ["machine.dry_friction", "recovery.switch_at"] {
            sim.extend(["--set".to_string(), format!("{k}={}", f(&c["fitted"], k))]);
        }
        let s = json_of(&sim.iter().map(String::as_str).collect::<Vec<_>>());
        assert_eq!(fold["x_predicted_m"], s["x_stop_m"], "row {}", i + 1);
        let e = f(fold, "error_m");
        assert_eq!(e, f(&s, "x_stop_m") - f(fold, "x_mean_m"));
        ss += e * e;
    }
    assert!((f(cv, "rms_m") - (ss / 6.0).sqrt()).abs() <= 1e-15);

    let out = run(&[&args[..], &["--cross-validate"]].concat());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    let rms = format!(
        "leave-one-out RMS {:.3} mm (in sample {:.3} mm)",
        f(cv, "rms_m") * 1e3,
        f(&j, "rms_m") * 1e3
    );
    assert!(text.contains(&rms), "`{rms}` not in:\n{text}");
    assert!(text.contains("AICc"), "{text}");
}

/// Three candidates whose verdicts are known, each started where its verdict is (so the test
/// does not depend on the reference config's calibration): the rod side at the supply
/// pressure from its best fit (RMS 1.44 mm, F = 1.20 < 3.89: passes), the rod side vented from
/// its best fit (RMS 3.07 mm, F = 5.44: fails), and dry friction alone with the plant issue's
/// estimates for the rest (D = 1, fails). The JSON is sorted by leave-one-out RMS with the
/// ranks in order, each `passes` is Cochran and Fisher with D = its keys, exactly one candidate
/// is chosen and it is the first that passes; the human table lists them in the same order
/// with the chosen one starred.
#[test]
fn compare_sorts_and_flags() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        dir.path(),
        "candidates.toml",
        r#"
set = ["cylinder.initial_pressure_exhaust=101.325kPa"]

[[candidate]]
name = "dry-only"
set = ["machine.viscous_friction=40 N s/m", "recovery.switch_at=35mm", "cylinder.stroke=500mm"]
fit = ["machine.dry_friction"]

[[candidate]]
name = "ambient"
set = ["machine.dry_friction=134.5N", "machine.viscous_friction=210.2 N s/m",
       "recovery.switch_at=185.5mm", "cylinder.stroke=655.8mm"]
fit = ["machine.dry_friction", "machine.viscous_friction", "recovery.switch_at", "cylinder.stroke"]
intervals = "linearised"

[[candidate]]
name = "supply"
description = "the rod side at the supply, from its best fit"
set = ["cylinder.initial_pressure_exhaust=630kPa", "machine.dry_friction=34.2N",
       "machine.viscous_friction=55.1 N s/m", "recovery.switch_at=40mm", "cylinder.stroke=1.069m"]
fit = ["machine.dry_friction", "machine.viscous_friction", "recovery.switch_at", "cylinder.stroke"]
intervals = "linearised"
"#,
    );
    let args = [
        "calibrate",
        REFERENCE,
        "--data",
        TABLE2,
        "--compare",
        file.to_str().unwrap(),
        "--starts",
        "1",
    ];
    let j = json_of(&[&args[..], &["--json"]].concat());
    let c = j["candidates"].as_array().unwrap();
    assert_eq!(c.len(), 3);
    // Sorted by leave-one-out RMS; a candidate without one (a fold whose row does not stop)
    // comes after those with one.
    let loo: Vec<Option<f64>> = c
        .iter()
        .map(|r| r["cross_validation"]["rms_m"].as_f64())
        .collect();
    let sorted = loo.windows(2).all(|w| match (w[0], w[1]) {
        (Some(a), Some(b)) => a <= b,
        (Some(_), None) | (None, None) => true,
        (None, Some(_)) => false,
    });
    assert!(sorted, "not sorted: {loo:?}");
    assert!(loo[0].is_some());
    for (i, r) in c.iter().enumerate() {
        assert_eq!(r["rank"], i + 1);
        let a = &r["adequacy"];
        let keys = r["fit"].as_array().unwrap().len();
        assert_eq!(r["keys"], keys);
        assert_eq!(a["df_adequacy"], 6 - keys);
        let passes = a["homogeneous"] == true && a["adequate"] == true;
        assert_eq!(r["passes"], passes, "{}", r["name"]);
        assert_eq!(
            f(a, "fisher_f") <= f(a, "fisher_f_crit"),
            a["adequate"] == true
        );
    }
    let by = |name: &str| c.iter().find(|r| r["name"] == name).unwrap();
    assert_eq!(by("supply")["passes"], true);
    assert_eq!(by("ambient")["passes"], false);
    assert!((f(by("supply"), "rms_m") - 1.443e-3).abs() < 1e-6);
    assert!((f(by("ambient"), "rms_m") - 3.073e-3).abs() < 1e-6);
    let first_passing = c.iter().position(|r| r["passes"] == true).unwrap();
    assert_eq!(j["chosen"], c[first_passing]["name"]);
    assert_eq!(j["chosen"], "supply");
    let chosen: Vec<bool> = c.iter().map(|r| r["chosen"] == true).collect();
    assert_eq!(chosen.iter().filter(|b| **b).count(), 1);
    assert!(chosen[first_passing]);
    // The lowest AICc has dAICc 0; the others are above it.
    let d: Vec<f64> = c.iter().map(|r| f(r, "delta_aicc")).collect();
    assert_eq!(d.iter().cloned().fold(f64::INFINITY, f64::min), 0.0);
    assert!(d.iter().all(|x| *x >= 0.0));
    // The linearised intervals say so.
    for i in by("supply")["intervals"].as_array().unwrap() {
        assert_eq!(i["method"], "linearised");
    }

    let out = run(&args);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let table: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("rank"))
        .skip(1)
        .take(3)
        .collect();
    for (line, r) in table.iter().zip(c) {
        let name = r["name"].as_str().unwrap();
        let starred = line.split_whitespace().next().unwrap().ends_with('*');
        assert!(line.contains(name), "`{name}` not in `{line}`");
        assert_eq!(starred, r["chosen"] == true, "{line}");
    }
    assert!(
        text.contains("chosen: supply, the lowest leave-one-out RMS"),
        "{text}"
    );
}

/// Exit 2 and a message naming the file, the candidate and the key, nothing on stdout, for
/// every way a candidates file (or the flags around it) can be wrong; nothing is computed.
#[test]
fn bad_candidate_files_exit_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let good_fit = r#"fit = ["machine.dry_friction"]"#;
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "unknown-field",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\nfitt = [\"x\"]\n"),
            vec!["fitt", "unknown field"],
        ),
        (
            "no-fit",
            "[[candidate]]\nname = \"a\"\n".to_string(),
            vec!["missing field `fit`"],
        ),
        (
            "empty-fit",
            "[[candidate]]\nname = \"a\"\nfit = []\n".to_string(),
            vec!["candidate `a`", "`fit` is empty"],
        ),
        (
            "no-candidates",
            "set = []\n".to_string(),
            vec!["no [[candidate]] tables"],
        ),
        (
            "duplicate",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\n[[candidate]]\nname = \"a\"\n{good_fit}\n"),
            vec!["candidate `a` is defined twice"],
        ),
        (
            "empty-name",
            format!("[[candidate]]\nname = \" \"\n{good_fit}\n"),
            vec!["candidate 1", "`name` is empty"],
        ),
        (
            "set-without-value",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\nset = [\"cylinder.stroke\"]\n"),
            vec!["candidate `a`", "`set` entry `cylinder.stroke`", "KEY=VALUE"],
        ),
        (
            "set-unknown-key",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\nset = [\"cylinder.strok=1m\"]\n"),
            vec!["candidate `a`", "cylinder.strok"],
        ),
        (
            "set-out-of-range",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\nset = [\"machine.seal_friction=0.9\"]\n"),
            vec!["candidate `a`", "machine.seal_friction", "at most 0.5"],
        ),
        (
            "common-set-bad",
            format!("set = [\"machine.mass=-1kg\"]\n[[candidate]]\nname = \"a\"\n{good_fit}\n"),
            vec!["candidate `a`", "machine.mass"],
        ),
        (
            "fit-unknown-key",
            "[[candidate]]\nname = \"a\"\nfit = [\"machine.dry_frict\"]\n".to_string(),
            vec!["candidate `a`", "machine.dry_frict", "machine.dry_friction"],
        ),
        (
            "fit-data-key",
            "[[candidate]]\nname = \"b\"\nfit = [\"recovery.volume\"]\n".to_string(),
            vec!["candidate `b`", "recovery.volume", "set by the data"],
        ),
        (
            "fit-too-many",
            "[[candidate]]\nname = \"c\"\nfit = [\"machine.dry_friction\", \"machine.viscous_friction\", \"recovery.switch_at\", \"cylinder.stroke\", \"machine.mass\", \"machine.load_force\"]\n".to_string(),
            vec!["candidate `c`", "fewer fitted keys than rows"],
        ),
        (
            "intervals-unknown",
            format!("[[candidate]]\nname = \"a\"\n{good_fit}\nintervals = \"exact\"\n"),
            vec!["intervals", "exact", "profile", "linearised"],
        ),
        (
            "syntax",
            "[[candidate]\nname = \"a\"\n".to_string(),
            vec!["not valid"],
        ),
    ];
    for (name, text, fragments) in cases {
        let file = write(dir.path(), &format!("{name}.toml"), &text);
        let path = file.to_str().unwrap();
        let out = run(&["calibrate", REFERENCE, "--data", TABLE2, "--compare", path]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(out.stdout.is_empty(), "{name}: stdout {:?}", out.stdout);
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert!(err.contains(path), "{name}: the file is not named: {err}");
        for f in fragments {
            assert!(err.contains(f), "{name}: `{f}` not in: {err}");
        }
    }
    let missing = dir.path().join("missing.toml");
    let flags: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--compare", missing.to_str().unwrap()], "cannot read"),
        (
            vec![
                "--compare",
                "data/candidates.toml",
                "--fit",
                "machine.dry_friction",
            ],
            "--fit",
        ),
        (
            vec!["--compare", "data/candidates.toml", "--cross-validate"],
            "--cross-validate",
        ),
        (vec![], "--fit"),
    ];
    for (extra, fragment) in flags {
        let mut a = vec!["calibrate", REFERENCE, "--data", TABLE2];
        a.extend(extra.iter());
        let out = run(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a:?}: {err}");
        assert!(err.contains(fragment), "{a:?}: `{fragment}` not in: {err}");
    }
}
