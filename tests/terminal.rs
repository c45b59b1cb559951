//! The command line as a newcomer meets it: what reaches a pipe, how numbers read, what a
//! mistyped flag says, the help text and the exit codes.

use crate::support::{recovol, REFERENCE};

/// stdout and stderr of a run that must succeed.
fn ok(args: &[&str]) -> (String, String) {
    let out = recovol().args(args).output().unwrap();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    );
    assert!(out.status.success(), "{args:?}: {e}");
    (o, e)
}

/// The stderr of a run that must exit 2 with nothing on stdout, naming every fragment.
fn bad(args: &[&str], fragments: &[&str]) -> String {
    let out = recovol().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(out.stdout.is_empty(), "{args:?}: stdout {:?}", out.stdout);
    assert!(!err.contains("panicked"), "{err}");
    for f in fragments {
        assert!(err.contains(f), "{args:?}: `{f}` not in: {err}");
    }
    err
}

/// Significant digits of a number as printed (`200.6` has 4, `0.00845` has 3).
fn significant_digits(token: &str) -> usize {
    let mantissa = token.split(['e', 'E']).next().unwrap_or("");
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    digits.trim_start_matches('0').len()
}

/// Every number in terminal text has at most `max` significant digits.
fn assert_short_numbers(text: &str, max: usize) {
    for token in text.split(|c: char| c.is_whitespace() || "(),:=;[]".contains(c)) {
        let t = token.trim_end_matches(['.', '%']).trim_start_matches("+-");
        if t.parse::<f64>().is_ok() && t.chars().any(|c| c.is_ascii_digit()) {
            assert!(
                significant_digits(t) <= max,
                "`{t}` has more than {max} significant digits in:\n{text}"
            );
        }
    }
}

#[test]
fn simulate_prints_readable_units_and_short_numbers() {
    let (out, _) = ok(&["simulate", REFERENCE]);
    assert!(out.contains("stop coordinate           425.3 mm"), "{out}");
    assert!(out.contains("peak pressure, exhaust    630.0 kPa"), "{out}");
    assert!(out.contains("supply air                1.001 g"), "{out}");
    // Step and evaluation counts are whole numbers of any length; nothing else is long.
    let numbers: String = out.lines().filter(|l| !l.starts_with("steps")).collect();
    assert_short_numbers(&numbers, 4);
}

#[test]
fn cycle_prints_readable_units_and_short_numbers() {
    let (out, _) = ok(&["cycle", REFERENCE]);
    let row = |name: &str| {
        out.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no `{name}` row in:\n{out}"))
            .to_string()
    };
    assert!(row("precharge  ").matches(" kPa").count() == 2, "{out}");
    assert!(
        row("precharge temperature").matches(" K").count() == 2,
        "{out}"
    );
    assert!(row("stop coordinate").matches(" mm").count() == 2, "{out}");
    assert!(row("air, total").matches(" g").count() == 2, "{out}");
    assert!(row("free air").matches(" NL").count() == 2, "{out}");
    assert!(row("savings").matches(" %").count() == 2, "{out}");
    assert_short_numbers(&out, 4);
}

#[test]
fn trajectory_cells_are_rounded_to_12_digits() {
    let text = crate::simulate::reference_trajectory();
    assert!(!text.contains("293.15000000000003"), "unrounded cell");
    let mut rows = text.lines();
    assert!(rows.next().unwrap().starts_with("t_s,x_m,"));
    let first = rows.next().unwrap();
    assert!(first.contains(",293.15,"), "{first}");
    for cell in text.lines().skip(1).flat_map(|l| l.split(',')) {
        let x: f64 = cell.parse().unwrap_or_else(|_| panic!("cell {cell:?}"));
        assert!(x.is_finite());
        assert!(significant_digits(cell) <= 12, "{cell}");
    }
}

/// The reference design: pressures in kPa, the precharge bound as the config writes it,
/// lengths in mm, x_stop to a hundredth of the 2 mm tolerance.
#[test]
fn optimize_prints_the_design_in_readable_units() {
    let (out, err) = ok(&[
        "optimize",
        REFERENCE,
        "--target-x",
        "0.40",
        "--payload",
        "34kg",
    ]);
    for want in [
        "design for x_stop = 400.00 mm (tolerance +-2.000 mm), payload 34.00 kg, judged by its steady cycle",
        "precharge (steady) 208.1 kPa at 244.3 K",
        "of 1101 kPa",
        "air per cycle: forward 0.9124 g + return 2.917 g + top-up 0 g = 3.830 g",
        "conventional cycle 8.932 g; savings 57.1 %",
        "stroke only (the paper's view of this design)",
        "bound volume.hi = 400.0 cm3",
        "per cycle",
    ] {
        assert!(out.contains(want), "`{want}` not in:\n{out}");
    }
    assert!(!out.contains("101325"), "{out}");
    let body: String = out.lines().filter(|l| !l.contains("simulations")).collect();
    assert_short_numbers(&body, 5);
    assert!(err.is_empty(), "stderr: {err}");
}

/// 32-36 kg cannot be held within +-2 mm: the warning comes once, without colour codes in a
/// pipe; the binding limits and bounds are still named, and the spread is given as such.
#[test]
fn a_payload_range_names_its_binding_limits_and_spread_once() {
    let args = [
        "optimize",
        REFERENCE,
        "--payload",
        "32kg..36kg",
        "--stroke-only",
    ];
    let (out, err) = ok(&args);
    let all = format!("{out}{err}");
    assert_eq!(all.matches("no design holds").count(), 1, "{all}");
    assert!(!all.contains('\u{1b}'), "colour codes in a pipe: {all:?}");
    assert!(!out.contains("binding: none"), "{out}");
    assert!(
        out.contains("limit peak_deceleration = 4.903 m/s2"),
        "{out}"
    );
    assert!(out.contains("bound volume.hi = 400.0 cm3"), "{out}");
    assert!(out.contains("narrows the spread by"), "{out}");
    let spread = out
        .lines()
        .find(|l| l.trim_start().starts_with("x_stop 3"))
        .unwrap_or_else(|| panic!("no spread line in:\n{out}"));
    assert!(
        spread.contains("over 32.00-36.00 kg: spread 13.46 mm (+-6.729 mm) against +-2.000 mm"),
        "{spread}"
    );
    // The JSON says it with numbers; the warning goes to stderr, once and plain.
    let json = recovol().args(args).arg("--json").output().unwrap();
    let err = String::from_utf8_lossy(&json.stderr);
    assert_eq!(err.matches("no design holds").count(), 1, "{err}");
    assert!(!err.contains('\u{1b}'), "{err:?}");
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    let xs: Vec<f64> = v["x_stop_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let spread = v["x_stop_spread_m"].as_f64().unwrap();
    let (lo, hi) = (xs[0], xs[xs.len() - 1]);
    assert!((spread - (hi - lo)).abs() < 1e-12, "{spread} vs {lo}..{hi}");
    let names: Vec<&str> = v["binding"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["name"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"peak_deceleration"), "{names:?}");
    assert!(!names.contains(&"tolerance"), "{names:?}");
}

#[test]
fn a_negative_payload_is_refused_not_taken_for_a_flag() {
    bad(
        &["optimize", REFERENCE, "--payload", "-34kg"],
        &["--payload", "-34kg", "positive mass", "-34.00 kg", "> 0 kg"],
    );
    bad(
        &["optimize", REFERENCE, "--payload", "36kg..32kg"],
        &["--payload", "36kg..32kg", "LO < HI"],
    );
}

#[test]
fn a_bare_target_beyond_the_stroke_suggests_millimetres() {
    let err = bad(
        &["optimize", REFERENCE, "--target-x", "400"],
        &["--target-x", "cannot be reached", "did you mean 400 mm?"],
    );
    assert!(err.contains("1.069 m"), "the stroke end, readable: {err}");
    // With a unit, or a number beyond the stroke read either way (2000 m, or 2 m as mm),
    // there is nothing to suggest.
    let err = bad(&["optimize", REFERENCE, "--target-x", "400 m"], &[]);
    assert!(!err.contains("did you mean"), "{err}");
    let err = bad(&["optimize", REFERENCE, "--target-x", "2000"], &[]);
    assert!(!err.contains("did you mean"), "{err}");
}

/// A value parser's error: the flag, the value, the unit or form, the allowed range.
#[test]
fn flag_values_are_checked_where_they_are_parsed() {
    bad(
        &["optimize", REFERENCE, "--target-x", "far"],
        &["--target-x", "far", "length", "allowed"],
    );
    bad(
        &["optimize", REFERENCE, "--grid", "1"],
        &["--grid", "'1'", "2 to 100"],
    );
    bad(
        &[
            "map",
            REFERENCE,
            "--precharge",
            "100kPa..700kPa",
            "--volume",
            "42cm3",
        ],
        &["--precharge", "100kPa..700kPa", "LO..HI:N"],
    );
    bad(
        &[
            "map",
            REFERENCE,
            "--precharge",
            "1 parsec",
            "--volume",
            "42cm3",
        ],
        &["--precharge", "parsec", "pressure", "kPa"],
    );
    bad(
        &[
            "regress",
            "configs",
            "--baseline",
            "b.json",
            "--tol-x-stop",
            "-1mm",
        ],
        &["--tol-x-stop", "-1mm", "-1.000 mm", ">= 0"],
    );
    bad(
        &[
            "regress",
            "configs",
            "--baseline",
            "b.json",
            "--tol-volume",
            "x",
        ],
        &["--tol-volume", "fraction", "percentage"],
    );
    bad(
        &[
            "adequacy",
            "--data",
            "d.csv",
            "--model-column",
            "x",
            "--params",
            "0",
            "--alpha",
            "-1",
        ],
        &["--alpha", "-1", "between 0 and 1"],
    );
    bad(
        &["simulate", REFERENCE, "--set", "no-equals-sign"],
        &["--set", "no-equals-sign", "KEY=VALUE"],
    );
}

#[test]
fn help_is_the_doc_comments() {
    let (out, _) = ok(&["--help"]);
    assert!(
        out.contains("Design back-pressure braking with energy recovery"),
        "{out}"
    );
    for cmd in [
        "simulate",
        "cycle",
        "optimize",
        "calibrate",
        "adequacy",
        "map",
        "regress",
        "report",
    ] {
        assert!(out.contains(cmd), "{cmd} not listed: {out}");
        let (help, _) = ok(&[cmd, "--help"]);
        assert!(help.contains("Usage: recovol"), "{cmd}: {help}");
    }
    let (help, _) = ok(&["optimize", "--help"]);
    assert!(help.contains("bare numbers are kg"), "{help}");
    // The command's own flags first, the global ones after them.
    let last_own = help.find("--json").unwrap();
    assert!(last_own < help.find("--verbose").unwrap(), "{help}");
}

/// A run that fails (here the step budget) exits 1 with a message and writes nothing.
#[test]
fn a_failed_run_exits_1_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("traj.csv");
    let out = recovol()
        .args([
            "simulate",
            REFERENCE,
            "--set",
            "solver.max_steps=5",
            "--trajectory",
        ])
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error:") && err.contains("step budget"),
        "{err}"
    );
    assert!(
        err.contains("solver.max_steps"),
        "names what to raise: {err}"
    );
    assert!(out.stdout.is_empty(), "{:?}", out.stdout);
    assert!(!path.exists(), "a failed run wrote {}", path.display());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// A misspelt `--fit` key names the key it probably is, and lists the keys by table instead
/// of fifty on one line.
#[test]
fn a_misspelt_fit_key_gets_a_did_you_mean() {
    let err = bad(
        &[
            "calibrate",
            REFERENCE,
            "--data",
            "data/table2-calibration.csv",
            "--fit",
            "machine.dry_fricton",
        ],
        &[
            "machine.dry_fricton",
            "did you mean machine.dry_friction?",
            "machine: mass, dry_friction,",
            "; recovery: volume,",
        ],
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}
