//! x_stop's interval from the calibration, end to end: `simulate`, `cycle` and `optimize` of
//! the calibrated reference config and of configs made from it (no calibration; a fit of the
//! dry friction alone, well determined), `--confidence`, and the Monte Carlo check against the
//! linearised interval within the stated tolerance.

use serde_json::Value;

use crate::support::{f, json_of, recovol, run, REFERENCE};

/// The reference config's text without its `[calibration.fit]` (and the comment above it).
fn uncalibrated_text() -> String {
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let at = text
        .find("# CALIBRATED: the fit that gave")
        .expect("the reference config records its fit");
    text[..at].to_string()
}

/// The reference machine with a fit of its dry friction alone: its 34.23 N +- 1 N, 4 degrees
/// of freedom (a well-determined calibration).
pub fn friction_fit_text() -> String {
    format!(
        "{}[calibration.fit]\ndata = \"synthetic.csv\"\ndata_sha256 = \"{}\"\n\
         keys = [\"machine.dry_friction\"]\nvalues = [34.23053]\ndof = 4\ncovariance = [[1.0]]\n",
        uncalibrated_text(),
        "0".repeat(64)
    )
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// The interval and its detail: x̂ +- t sigma around the stop, the keys, the Monte Carlo check.
fn check_interval(interval_m: &Value, detail: &Value, x: f64) -> (f64, f64) {
    let (lo, hi) = (
        interval_m[0].as_f64().unwrap(),
        interval_m[1].as_f64().unwrap(),
    );
    assert!(lo < x && x < hi, "{lo} < {x} < {hi}");
    assert_eq!(detail["method"], "linearised");
    let half = f(detail, "t") * f(detail, "sigma_m");
    assert!((hi - x - half).abs() < 1e-12 && (x - lo - half).abs() < 1e-12);
    assert_eq!(detail["monte_carlo"]["samples"], 1000);
    (lo, hi)
}

#[test]
fn a_calibrated_config_gives_each_result_its_interval() {
    let s = json_of(&["simulate", REFERENCE, "--json"]);
    let x = f(&s, "x_stop_m");
    check_interval(&s["x_stop_interval_m"], &s["x_stop_interval"], x);
    let d = &s["x_stop_interval"];
    assert_eq!(d["keys"].as_array().unwrap().len(), 4);
    assert_eq!(d["dof"], 2);
    // Student's t with 2 degrees of freedom.
    assert!((f(d, "t") - 4.302653).abs() < 1e-5);
    let c = json_of(&["cycle", REFERENCE, "--json"]);
    let steady = &c["steady"];
    check_interval(
        &steady["x_stop_interval_m"],
        &steady["x_stop_interval"],
        f(steady, "x_stop_m"),
    );
    assert!(c["first"].get("x_stop_interval_m").is_none());
    // The terminal shows it beside the stop and says how it was computed.
    let out = String::from_utf8(run(&["simulate", REFERENCE]).stdout).unwrap();
    let line = out
        .lines()
        .find(|l| l.starts_with("stop coordinate"))
        .unwrap();
    assert!(line.contains("(95 %: ") && line.ends_with(" mm)"), "{line}");
    assert!(
        out.contains("95 % interval of the stop from [calibration.fit]"),
        "{out}"
    );
    assert!(out.contains("Monte Carlo check (1000 draws"), "{out}");
}

#[test]
fn an_uncalibrated_config_gives_null() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "plain.toml", &uncalibrated_text());
    let s = json_of(&["simulate", &cfg, "--json"]);
    assert!(
        s["x_stop_interval_m"].is_null() && s["x_stop_interval"].is_null(),
        "{s}"
    );
    let c = json_of(&["cycle", &cfg, "--json"]);
    assert!(c["steady"]["x_stop_interval_m"].is_null(), "{c}");
    let o = json_of(&["optimize", &cfg, "--json"]);
    for k in [
        "x_stop_interval_m",
        "x_stop_interval",
        "p_within_tolerance",
        "confidence",
    ] {
        assert!(o[k].is_null(), "{k}: {}", o[k]);
    }
    let out = String::from_utf8(run(&["simulate", &cfg]).stdout).unwrap();
    assert!(!out.contains("95 %"), "{out}");
}

#[test]
fn the_interval_does_not_depend_on_the_thread_count() {
    let out = |threads: &str| {
        recovol()
            .args(["simulate", REFERENCE, "--json"])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap()
            .stdout
    };
    assert_eq!(out("1"), out("2"));
}

/// A fitted key the run sets elsewhere is held; the others keep their marginal covariance.
#[test]
fn a_fitted_key_set_elsewhere_is_held() {
    let s = json_of(&[
        "simulate",
        REFERENCE,
        "--json",
        "--set",
        "recovery.switch_at=150mm",
    ]);
    let d = &s["x_stop_interval"];
    assert_eq!(d["held"], serde_json::json!(["recovery.switch_at"]));
    assert_eq!(d["keys"].as_array().unwrap().len(), 3);
    assert!(d["notes"][0].as_str().unwrap().contains("held"), "{d}");
}

/// The agreement verdict is the stated rule: each Monte Carlo end within 10 % of the linear
/// half-width plus two Monte Carlo standard errors of the linear end, 90 % of the draws
/// physically possible. A well-determined fit (the dry friction alone, +- 1 N) agrees; the
/// reference config is judged by the same rule (its four keys on six rows are not
/// determined: the verdict is printed with its numbers).
#[test]
fn linear_and_monte_carlo_compared_within_the_stated_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let well = write(&dir, "friction.toml", &friction_fit_text());
    for (cfg, must_agree) in [(well.as_str(), true), (REFERENCE, false)] {
        let s = json_of(&["simulate", cfg, "--json"]);
        let d = &s["x_stop_interval"];
        let lin = &d["interval_m"];
        let mc = &d["monte_carlo"];
        let a = &d["agreement"];
        let half = 0.5 * (lin[1].as_f64().unwrap() - lin[0].as_f64().unwrap());
        let mut within = f(a, "accepted") >= 0.9;
        for k in 0..2 {
            let diff = mc["interval_m"][k].as_f64().unwrap() - lin[k].as_f64().unwrap();
            let tol = 0.10 * half + 2.0 * mc["interval_se_m"][k].as_f64().unwrap();
            assert!((a["end_difference_m"][k].as_f64().unwrap() - diff).abs() < 1e-15);
            assert!((a["tolerance_m"][k].as_f64().unwrap() - tol).abs() < 1e-15);
            within &= diff.abs() <= tol;
        }
        println!(
            "{cfg}: linear {lin}, Monte Carlo {}, accepted {}, agrees {}",
            mc["interval_m"], a["accepted"], a["agrees"]
        );
        assert_eq!(a["agrees"].as_bool(), Some(within), "{d}");
        assert_eq!(d["linearisation_poor"].as_bool(), Some(!within));
        if must_agree {
            assert!(within, "a well-determined fit: {d}");
        }
    }
}

fn design(cfg: &str, extra: &[&str]) -> Value {
    let mut args = vec!["optimize", cfg, "--json", "--set", "design.tolerance=3.5mm"];
    args.extend_from_slice(extra);
    json_of(&args)
}

/// With the dry friction known to +- 1 N, the least-air design (400 cm3, volume.hi) stops
/// within +-3.5 mm with probability 0.943; `--confidence 0.95` makes the optimiser take another
/// volume, at the price of some air, whose probability is 0.95.
#[test]
fn confidence_changes_the_design_when_it_binds() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "friction.toml", &friction_fit_text());
    let free = design(&cfg, &[]);
    let sure = design(&cfg, &["--confidence", "0.95"]);
    let p = |v: &Value| f(v, "p_within_tolerance");
    let volume = |v: &Value| f(&v["settings"], "volume_m3");
    let air = |v: &Value| f(&v["steady"]["air"], "total_kg");
    println!(
        "free: V_A {} m3, P {}, air {} kg; --confidence 0.95: V_A {} m3, P {}, air {} kg",
        volume(&free),
        p(&free),
        air(&free),
        volume(&sure),
        p(&sure),
        air(&sure)
    );
    assert!(free["confidence"].is_null());
    assert_eq!(sure["confidence"], 0.95);
    assert!(
        p(&free) < 0.95,
        "the constraint does not bind: {}",
        p(&free)
    );
    assert!(p(&sure) >= 0.95 - 1e-6, "{}", p(&sure));
    assert!(
        (volume(&sure) - volume(&free)).abs() > 1e-6,
        "the design did not change"
    );
    assert!(
        air(&sure) >= air(&free),
        "a constrained design cannot draw less air"
    );
    let mc = f(&sure, "p_within_tolerance_monte_carlo");
    assert!((mc - p(&sure)).abs() < 0.03, "Monte Carlo {mc}");
}

/// Over a payload range each payload has its own interval, around its own stop; the
/// probability is the worst payload's.
#[test]
fn a_payload_range_has_an_interval_per_payload() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "friction.toml", &friction_fit_text());
    let v = json_of(&["optimize", &cfg, "--json", "--payload", "32kg..36kg"]);
    let xs = v["x_stop_m"].as_array().unwrap();
    let intervals = v["x_stop_interval_m"].as_array().unwrap();
    assert_eq!(xs.len(), intervals.len());
    for (x, i) in xs.iter().zip(intervals) {
        let (x, lo, hi) = (
            x.as_f64().unwrap(),
            i[0].as_f64().unwrap(),
            i[1].as_f64().unwrap(),
        );
        assert!(
            (0.5 * (lo + hi) - x).abs() < 1e-12,
            "{x} not the centre of {i}"
        );
    }
    // The detail is the nominal payload's (the middle of the range).
    let nominal = &v["x_stop_interval"];
    assert_eq!(nominal["interval_m"], intervals[intervals.len() / 2]);
    assert!(nominal["monte_carlo"].is_object());
    let tol = f(&v, "tolerance_m");
    let target = f(&v, "target_x_m");
    let worst = xs
        .iter()
        .map(|x| (x.as_f64().unwrap() - target).abs())
        .fold(0.0, f64::max);
    assert!(worst > tol, "the range's ends lie beyond the tolerance");
    assert!(
        f(&v, "p_within_tolerance") < 0.5,
        "{}",
        v["p_within_tolerance"]
    );
}

#[test]
fn confidence_needs_a_probability_and_a_calibration() {
    for bad in ["1.5", "0", "1", "-0.2", "high"] {
        let out = run(&["optimize", REFERENCE, "--confidence", bad]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains("--confidence") && err.contains(bad), "{err}");
        assert!(err.contains("strictly between 0 and 1"), "{err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(&dir, "plain.toml", &uncalibrated_text());
    let out = run(&["optimize", &cfg, "--confidence", "0.9"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--confidence needs a calibrated config"),
        "{err}"
    );
    assert!(err.contains("[calibration.fit]"), "{err}");
    // The reference's calibration leaves every design's stop open by hundreds of mm: no design
    // keeps 0.95, and the message says how sure the best one is.
    let out = run(&["optimize", REFERENCE, "--confidence", "0.95"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no design meets --confidence") && err.contains("probability at most"),
        "{err}"
    );
}

const TABLE2: &str = "data/table2-calibration.csv";

/// With the calibration's data (`--data`), where the Monte Carlo check calls the linearisation
/// poor (the reference's four keys on six rows), the interval is the profile likelihood's: the
/// reported `x_stop_interval_m` is the profile's, encloses the stop, and the linearised one
/// stays beside it as it was without the data; the JSON says how, and so does the terminal.
/// The profile's own numbers are checked against its closed form in the inverse crate's tests.
#[test]
fn with_the_data_a_poor_linearisation_gives_the_profile() {
    let plain = json_of(&["simulate", REFERENCE, "--json"]);
    let s = json_of(&["simulate", REFERENCE, "--json", "--data", TABLE2]);
    let d = &s["x_stop_interval"];
    assert_eq!(d["method"], "profile", "{d}");
    assert_eq!(d["linearisation_poor"], true);
    assert_eq!(d["linearised_m"], plain["x_stop_interval"]["linearised_m"]);
    assert_eq!(d["linearised_m"], plain["x_stop_interval_m"]);
    assert_eq!(s["x_stop_interval_m"], d["profile"]["interval_m"]);
    assert_eq!(d["interval_m"], d["profile"]["interval_m"]);
    let x = f(&s, "x_stop_m");
    let (lo, hi) = (
        s["x_stop_interval_m"][0].as_f64().unwrap(),
        s["x_stop_interval_m"][1].as_f64().unwrap(),
    );
    assert!(lo < x && x < hi, "{lo} < {x} < {hi}");
    assert!(plain["x_stop_interval"]["profile"].is_null());
    let out = String::from_utf8(run(&["simulate", REFERENCE, "--data", TABLE2]).stdout).unwrap();
    assert!(
        out.contains("(profile likelihood on the calibration's data; linearised: "),
        "{out}"
    );
    assert!(
        out.contains("note: the interval is the profile likelihood's on"),
        "{out}"
    );
    // Without the data the note says what would give it.
    let out = String::from_utf8(run(&["simulate", REFERENCE]).stdout).unwrap();
    assert!(
        out.contains("needs the calibration's data: --data FILE"),
        "{out}"
    );
}

/// `--data` must be the file `[calibration.fit]` records: another file (one digit changed) and
/// a config without a fit are refused with exit 2, naming the flag and why.
#[test]
fn data_that_are_not_the_fits_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(TABLE2).unwrap();
    let changed = write(&dir, "changed.csv", &text.replacen("0.4036", "0.4037", 1));
    let out = run(&["simulate", REFERENCE, "--data", &changed]);
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("--data")
            && e.contains("not the data the config was calibrated on")
            && e.contains("SHA-256"),
        "{e}"
    );
    let bare = write(&dir, "bare.toml", &uncalibrated_text());
    for cmd in ["simulate", "cycle", "optimize"] {
        let out = run(&[cmd, &bare, "--data", TABLE2]);
        assert_eq!(out.status.code(), Some(2), "{cmd}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(
            e.contains("--data") && e.contains("no [calibration.fit]"),
            "{cmd}: {e}"
        );
    }
}
