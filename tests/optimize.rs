//! `recovol optimize` as a user runs it.

use predicates::prelude::*;

use crate::support::{json, recovol, stdout_of, REFERENCE};

fn optimize(args: &[&str], threads: Option<&str>) -> (serde_json::Value, Vec<u8>) {
    let mut cmd = recovol();
    cmd.args(["optimize", REFERENCE, "--json"]).args(args);
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n);
    }
    let stdout = stdout_of(&mut cmd);
    (json(&stdout), stdout)
}

/// The design's settings as `--set` arguments (x_R only where it was a design variable).
fn settings_args(v: &serde_json::Value, mass: &str) -> Vec<String> {
    let s = &v["settings"];
    let mut args = vec![
        format!("recovery.precharge={}", s["precharge_pa"]),
        format!("recovery.volume={}", s["volume_m3"]),
        format!("recovery.switch_at={}", s["switch_at_m"]),
        format!("machine.mass={mass}"),
    ];
    if let Some(x_r) = s["return_switch_at_m"].as_f64() {
        args.push(format!("cycle.return_switch_at={x_r}"));
    }
    args.into_iter()
        .flat_map(|a| ["--set".to_string(), a])
        .collect()
}

fn run_json(command: &str, args: &[String]) -> serde_json::Value {
    json(&stdout_of(
        recovol().args([command, REFERENCE, "--json"]).args(args),
    ))
}

/// The design's steady cycle, re-run independently through `recovol cycle` from the configured
/// first state.
fn cycle_at(v: &serde_json::Value, mass: &str) -> serde_json::Value {
    run_json("cycle", &settings_args(v, mass))["steady"].clone()
}

/// One stroke of the design through `recovol simulate` (the stroke-only judgement).
/// `recovol simulate` of the design: the stroke's own fields (without x_stop's interval,
/// which the command adds beside them; the design result's `simulate` is the stroke alone).
fn simulate_at(v: &serde_json::Value, mass: &str) -> serde_json::Value {
    let mut r = run_json("simulate", &settings_args(v, mass));
    let fields = r.as_object_mut().unwrap();
    for k in ["x_stop_interval_m", "x_stop_interval"] {
        assert!(fields.remove(k).is_some(), "{k} missing");
    }
    r
}

#[test]
fn the_main_job_answers_with_every_field() {
    let (v, _) = optimize(&["--target-x", "0.40", "--payload", "34kg"], None);
    for key in [
        "settings",
        "x_stop_m",
        "supply_air_kg",
        "precharge_air_kg",
        "free_air_nl",
        "baseline_air_kg",
        "savings",
        "binding",
        "simulations",
        "wall_time_s",
        "simulate",
        "judged_by",
        "steady",
    ] {
        assert!(v.get(key).is_some(), "{key} missing");
    }
    assert_eq!(v["judged_by"], "cycle");
    assert!(v["settings"]["steady_precharge_pa"].as_f64().unwrap() > 101_325.0);
    assert!(v["settings"]["return_switch_at_m"].is_null());
    // The design's steady cycle, re-run independently by `recovol cycle`, stops at the target
    // and keeps every limit of the reference config.
    let c = cycle_at(&v, "34kg");
    assert_eq!(c["outcome"], "stopped");
    let x = c["x_stop_m"].as_f64().unwrap();
    assert!((x - 0.40).abs() <= 1e-6, "x_stop {x}");
    assert!(c["t_stop_s"].as_f64().unwrap() <= 0.75);
    assert!(c["cycle_time_s"].as_f64().unwrap() <= 2.4);
    assert!(c["forward"]["peak_deceleration_m_s2"].as_f64().unwrap() <= 0.5 * 9.80665);
    assert!(c["peak_pressure_exhaust_pa"].as_f64().unwrap() <= 1_101_325.0);
    let steady = &v["steady"];
    let rel = |a: &serde_json::Value, b: &serde_json::Value| {
        (a.as_f64().unwrap() / b.as_f64().unwrap() - 1.0).abs()
    };
    assert!(rel(&c["precharge_pa"], &steady["precharge_pa"]) < 1e-8);
    assert!(rel(&c["air"]["total_kg"], &steady["air"]["total_kg"]) < 1e-8);
    assert!(v["simulations"].as_u64().unwrap() > 10);
}

/// The stroke-only answer, re-simulated through `recovol simulate`, stops at the target.
#[test]
fn the_stroke_only_answer_stops_at_the_target() {
    let (v, _) = optimize(
        &["--target-x", "0.40", "--payload", "34kg", "--stroke-only"],
        None,
    );
    assert_eq!(v["judged_by"], "stroke");
    assert!(v["steady"].is_null() && v["settings"]["steady_precharge_pa"].is_null());
    let r = simulate_at(&v, "34kg");
    assert_eq!(r["outcome"], "stopped");
    let x = r["x_stop_m"].as_f64().unwrap();
    assert!((x - 0.40).abs() <= 1e-6, "x_stop {x}");
    assert!(r["t_stop_s"].as_f64().unwrap() <= 0.75);
    // `simulate --json` is a document (its envelope first); the design's `simulate` is its body.
    let mut body = r.clone();
    let fields = body.as_object_mut().unwrap();
    assert_eq!(
        fields.remove("schema_version"),
        v.get("schema_version").cloned()
    );
    assert_eq!(
        fields.remove("recovol_version"),
        v.get("recovol_version").cloned()
    );
    assert_eq!(body, v["simulate"]);
}

#[test]
fn a_target_beyond_the_stroke_is_an_error_with_the_reachable_range() {
    recovol()
        .args(["optimize", REFERENCE, "--target-x", "1.2 m"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("cannot be reached"))
        .stderr(predicate::str::contains("ranges over"))
        .stderr(predicate::str::contains("stroke end"));
}

#[test]
fn a_payload_range_holds_at_both_ends_and_the_middle() {
    // The calibrated table spreads x_stop by +/- 9.6 mm over 32-36 kg at best: a 12 mm funnel.
    let (v, _) = optimize(
        &["--payload", "32kg..36kg", "--set", "design.tolerance=12mm"],
        None,
    );
    assert_eq!(v["within_tolerance"], true);
    let tol = v["tolerance_m"].as_f64().unwrap();
    for mass in ["32kg", "34kg", "36kg"] {
        let r = cycle_at(&v, mass);
        let x = r["x_stop_m"].as_f64().unwrap();
        assert!((x - 0.40).abs() <= tol * (1.0 + 1e-9), "{mass}: x_stop {x}");
    }
    let xs = v["x_stop_m"].as_array().unwrap();
    assert!(xs.len() >= 5);
}

/// Half the spread of x_stop over the payload range's ends (x_stop is monotone in the mass) for
/// (p_PB, V_A) with x_SP solved by bisection to centre the range on the target, and whether
/// that design meets the config's limits at both ends. `None` when no x_SP in the box centres it.
fn centred_spread(
    base: &recovol_model::Params,
    pb: f64,
    va: f64,
    masses: [f64; 2],
) -> Option<(f64, bool)> {
    use recovol_model::{simulate, Outcome, SimOptions};
    let design = base.design.as_ref().expect("[design]");
    let at = |x_sp: f64| {
        let runs: Vec<_> = masses
            .iter()
            .map(|&m| {
                let mut p = base.clone();
                p.recovery.precharge_pa = pb;
                p.recovery.volume_m3 = va;
                p.recovery.switch_at_m = x_sp;
                p.machine.mass_kg = m;
                simulate(&p, &SimOptions::default())
                    .expect("simulates")
                    .result
            })
            .collect();
        let stopped = runs.iter().all(|r| r.outcome == Outcome::Stopped);
        let mid = if stopped {
            0.5 * (runs[0].x_stop_m.unwrap() + runs[1].x_stop_m.unwrap())
        } else {
            f64::INFINITY
        };
        (mid, runs)
    };
    let (mut lo, mut hi) = (design.switch_at_m.lo, design.switch_at_m.hi);
    if at(lo).0 > design.target_x_m || at(hi).0 < design.target_x_m {
        return None;
    }
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if at(mid).0 < design.target_x_m {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (_, runs) = at(0.5 * (lo + hi));
    let l = &design.limits;
    let feasible = runs.iter().all(|r| {
        l.peak_deceleration_m_s2
            .is_none_or(|d| r.peak_deceleration_m_s2 <= d)
            && l.peak_pressure_pa
                .is_none_or(|pp| r.peak_pressure_exhaust_pa <= pp)
            && l.stroke_time_s.is_none_or(|t| r.t_stop_s.unwrap() <= t)
            && (!l.must_hold || r.holds == Some(true))
    });
    Some((
        0.5 * (runs[1].x_stop_m.unwrap() - runs[0].x_stop_m.unwrap()).abs(),
        feasible,
    ))
}

/// When no design holds the range within tolerance the answer says so and is the design with
/// the smallest spread: its neighbours in (p_PB, V_A), each re-simulated with x_SP solved to
/// centre the range, spread x_stop more or break a limit.
#[test]
fn an_impossible_payload_range_returns_the_smallest_spread() {
    // Judged by one stroke: the spread search is the same under the cycle, and the check below
    // re-simulates single strokes.
    let (v, _) = optimize(&["--payload", "30kg..38kg", "--stroke-only"], None);
    assert_eq!(v["within_tolerance"], false);
    let tol = v["limits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == "tolerance")
        .unwrap();
    assert!(tol["margin"].as_f64().unwrap() < 0.0, "{tol}");
    let spread = tol["value"].as_f64().unwrap();
    let base = recovol_model::config::load(std::path::Path::new(REFERENCE), &[]).unwrap();
    let (pb, va) = (
        v["settings"]["precharge_pa"].as_f64().unwrap(),
        v["settings"]["volume_m3"].as_f64().unwrap(),
    );
    let (own, ok) = centred_spread(&base, pb, va, [30.0, 38.0]).expect("the answer centres");
    assert!(ok, "the answer breaks a limit");
    assert!(
        (own - spread).abs() < 1e-5,
        "re-simulated spread {own} vs reported {spread}"
    );
    let box_ = base.design.as_ref().unwrap();
    let mut compared = 0;
    for (fp, fv) in [
        (0.97, 1.0),
        (1.03, 1.0),
        (1.0, 0.95),
        (1.0, 1.05),
        (0.97, 0.95),
        (0.97, 1.05),
    ] {
        let (p2, v2) = (pb * fp, va * fv);
        if p2 > box_.precharge_pa.hi
            || p2 < box_.precharge_pa.lo
            || v2 > box_.volume_m3.hi
            || v2 < box_.volume_m3.lo
        {
            continue;
        }
        let Some((s2, feasible)) = centred_spread(&base, p2, v2, [30.0, 38.0]) else {
            continue;
        };
        println!("neighbour p_PB x{fp}, V_A x{fv}: spread {s2:.6} m, feasible {feasible} (answer {own:.6} m)");
        if feasible {
            compared += 1;
            assert!(
                s2 >= own * (1.0 - 1e-3),
                "neighbour p_PB x{fp}, V_A x{fv} spreads {s2} < {own}"
            );
        }
    }
    assert!(
        compared >= 2,
        "only {compared} feasible neighbours to compare with"
    );
    recovol()
        .args([
            "optimize",
            REFERENCE,
            "--payload",
            "30kg..38kg",
            "--stroke-only",
        ])
        .assert()
        .success()
        .stdout(predicate::str::contains("no design holds"));
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let strip = |bytes: &[u8]| {
        let mut v: serde_json::Value = serde_json::from_slice(bytes).unwrap();
        v.as_object_mut().unwrap().remove("wall_time_s");
        serde_json::to_string(&v).unwrap()
    };
    let (_, one) = optimize(&[], Some("1"));
    let (_, two) = optimize(&[], Some("2"));
    assert_eq!(strip(&one), strip(&two));
    // A payload range: each payload's steady state warm-starts from its neighbours', in the
    // same order on any number of threads.
    let range = ["--payload", "32kg..36kg"];
    let (_, one) = optimize(&range, Some("1"));
    let (_, two) = optimize(&range, Some("2"));
    assert_eq!(strip(&one), strip(&two));
}

#[test]
fn bad_payload_and_target_exit_2() {
    recovol()
        .args(["optimize", REFERENCE, "--payload", "34 parsecs"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--payload"));
    recovol()
        .args(["optimize", REFERENCE, "--payload", "38kg..30kg"])
        .assert()
        .code(2);
    recovol()
        .args(["optimize", REFERENCE, "--target-x", "far"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("--target-x"));
}
