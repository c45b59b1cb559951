//! `recovol report` as a reviewer gets it: every section, every number equal to `recovol
//! optimize --json` for the same inputs, HTML that parses, self-contained, plots whose axes
//! carry units.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use scraper::{Html, Selector};
use serde_json::Value;
use sha2::{Digest, Sha256};

use crate::support::{recovol, REFERENCE};

fn optimize_json(config: &str, args: &[&str]) -> Value {
    let out = recovol()
        .args(["optimize", config, "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("optimize prints JSON")
}

struct Report {
    html: String,
    json: Value,
    /// `recovol optimize --json` for the same inputs.
    optimize: Value,
    _dir: tempfile::TempDir,
}

fn make_report(config: &str, args: &[&str]) -> Report {
    let dir = tempfile::tempdir().unwrap();
    let html = dir.path().join("report.html");
    let json = dir.path().join("report.json");
    let out = recovol()
        .args(["report", config])
        .args(args)
        .arg("--out")
        .arg(&html)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Report {
        html: std::fs::read_to_string(&html).unwrap(),
        json: serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap(),
        optimize: optimize_json(config, args),
        _dir: dir,
    }
}

/// The reference report, made once for the tests that only read it.
fn reference() -> &'static Report {
    static R: OnceLock<Report> = OnceLock::new();
    R.get_or_init(|| make_report(REFERENCE, &[]))
}

fn sel(s: &str) -> Selector {
    Selector::parse(s).unwrap()
}

fn number(v: &Value) -> f64 {
    match v {
        Value::Number(n) => n.as_f64().unwrap(),
        Value::Null => f64::NAN,
        other => panic!("not a number: {other}"),
    }
}

/// `report.json` carries every field of `optimize --json` unchanged (the wall time aside).
fn assert_design_equals_optimize(r: &Report) {
    let opt = r.optimize.as_object().unwrap();
    let rep = r.json.as_object().unwrap();
    for (k, v) in opt {
        if k == "wall_time_s" {
            continue;
        }
        assert_eq!(
            rep.get(k),
            Some(v),
            "report.json field {k} differs from optimize --json"
        );
    }
    assert!(rep.contains_key("report"));
}

/// Every tagged number of the page: its exact value is the JSON's at its pointer, and the
/// text shown is that value scaled and rounded. Returns the pointers seen.
fn assert_numbers_match(r: &Report) -> Vec<String> {
    let doc = Html::parse_document(&r.html);
    let mut keys = Vec::new();
    for el in doc.select(&sel("span.num")) {
        let key = el.value().attr("data-key").expect("data-key");
        let si: f64 = el.value().attr("data-si").unwrap().parse().unwrap();
        let scale: f64 = el.value().attr("data-scale").unwrap().parse().unwrap();
        let shown: String = el.text().collect();
        let json = r
            .json
            .pointer(key)
            .unwrap_or_else(|| panic!("{key} is not in report.json"));
        let want = number(json);
        if !key.starts_with("/report/") && key != "/wall_time_s" {
            let opt = r
                .optimize
                .pointer(key)
                .unwrap_or_else(|| panic!("{key} is not in optimize --json"));
            assert_eq!(
                si.to_bits(),
                number(opt).to_bits(),
                "{key}: the page says {si}, optimize --json {opt}"
            );
        }
        if want.is_nan() {
            assert!(si.is_nan(), "{key}");
            assert_eq!(shown, "\u{2014}", "{key}");
        } else {
            assert_eq!(
                si.to_bits(),
                want.to_bits(),
                "{key}: page {si}, JSON {want}"
            );
            // Fixed decimals, or a mantissa's decimals and an exponent (`2.14e-9`).
            let (mantissa, exp) = match shown.split_once('e') {
                Some((m, e)) => (m, e.parse::<i32>().expect("an exponent")),
                None => (shown.as_str(), 0),
            };
            let dec = mantissa.split('.').nth(1).map_or(0, str::len) as i32;
            let v: f64 = shown
                .parse()
                .unwrap_or_else(|_| panic!("{key}: {shown:?} is not a number"));
            let tol = 0.5 * 10f64.powi(exp - dec) * (1.0 + 1e-9) + 1e-12 * 10f64.powi(exp.min(0));
            assert!(
                (v - si * scale).abs() <= tol,
                "{key}: shows {shown}, value {si} x {scale}"
            );
        }
        keys.push(key.to_string());
    }
    keys
}

#[test]
fn every_design_number_equals_optimize_json() {
    let r = reference();
    assert_design_equals_optimize(r);
    let keys = assert_numbers_match(r);
    let o = &r.optimize;
    let mut required: Vec<String> = [
        "/settings/precharge_pa",
        "/settings/volume_m3",
        "/settings/switch_at_m",
        "/target_x_m",
        "/tolerance_m",
        "/x_stop_m",
        "/payloads_kg/0",
        "/supply_air_kg",
        "/precharge_air_kg",
        "/free_air_nl",
        "/baseline_air_kg",
        "/savings",
        "/simulate/t_stop_s",
        "/simulate/peak_deceleration_m_s2",
        "/simulate/peak_pressure_exhaust_pa",
        "/simulations",
        "/report/geometry/hh_m",
        "/report/air/supply_nl",
        "/report/air/precharge_nl",
        "/report/air/baseline_nl",
        "/report/air/economics/cycles_per_hour",
        "/report/air/economics/design_nm3_per_hour",
        "/report/air/economics/saved_kwh_per_year",
        "/report/air/economics/saved_cost_per_year",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for (i, _) in o["limits"].as_array().unwrap().iter().enumerate() {
        for f in ["value", "limit", "margin"] {
            required.push(format!("/limits/{i}/{f}"));
        }
    }
    let binding = o["binding"].as_array().unwrap();
    assert!(
        !binding.is_empty(),
        "the reference design has a binding bound"
    );
    for (i, b) in binding.iter().enumerate() {
        required.push(format!("/binding/{i}/value"));
        if !b["marginal_saving_kg"].is_null() {
            required.push(format!("/binding/{i}/marginal_saving_kg"));
        }
    }
    for k in &required {
        assert!(keys.contains(k), "the page does not show {k}");
    }

    // Derived numbers follow from the design and the config.
    let rep = &r.json["report"];
    let fr = std::f64::consts::PI / 4.0 * (0.032f64.powi(2) - 0.012f64.powi(2));
    let hh = number(&rep["geometry"]["hh_m"]);
    assert!((hh - number(&o["settings"]["volume_m3"]) / fr).abs() < 1e-12);
    let rho = 100e3 / (287.05 * 293.15);
    let baseline_nl = number(&o["baseline_air_kg"]) / rho * 1e3;
    assert!((number(&rep["air"]["baseline_nl"]) - baseline_nl).abs() < 1e-9);
    // The paper's single-stroke view, priced beside the cycle's (the_economics_are_per_cycle).
    let e = &rep["air"]["economics"]["single_stroke"];
    let ec = &rep["air"]["economics"];
    let saved_nm3_year = (baseline_nl - number(&o["free_air_nl"])) / 1e3
        * number(&ec["cycles_per_hour"])
        * number(&ec["hours_per_year"]);
    let kwh = saved_nm3_year * number(&ec["specific_energy_kwh_nm3"]);
    assert!((number(&e["saved_kwh_per_year"]) - kwh).abs() < 1e-6 * kwh);
    let price = number(&rep["air"]["economics"]["energy_price_per_kwh"]);
    assert!((number(&e["saved_cost_per_year"]) - kwh * price).abs() < 1e-6 * kwh);
    // The plots' cycle is the design's steady cycle, checked against `optimize --json`
    // itself: it starts and ends at home at the steady precharge, switches where and when the
    // design does, reaches the design's stop when the design stops (the plotted run is
    // integrated at a tighter tolerance and iterated to its own fixed point: within 1e-5 m)
    // and ends at the cycle time.
    let st = &o["steady"];
    let t = &rep["traces"];
    assert_eq!(t["judged_by"], "cycle");
    assert_eq!(t["design_matches_result"], true);
    let samples = t["design"].as_array().unwrap();
    let (first, last) = (&samples[0], samples.last().unwrap());
    assert_eq!(number(&first["t_s"]), 0.0);
    assert_eq!(number(&first["x_m"]), 0.0, "home");
    let p_a = number(&st["precharge_pa"]);
    assert!(
        (number(&first["p_a_pa"]) - p_a).abs() <= 1e-5 * p_a,
        "{first}"
    );
    assert!((number(&last["t_s"]) - number(&st["cycle_time_s"])).abs() <= 1e-5);
    assert!(number(&last["x_m"]).abs() <= 1e-9, "{last}");
    let x_stop = number(&o["x_stop_m"]);
    assert_eq!(number(&st["x_stop_m"]), x_stop);
    let reached = samples
        .iter()
        .map(|s| number(&s["x_m"]))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((reached - x_stop).abs() <= 1e-5, "{reached} vs {x_stop}");
    assert!((number(&t["x_stop_fine_m"]) - x_stop).abs() <= 1e-5);
    assert_eq!(t["t_switch_s"], o["simulate"]["t_switch_s"]);
    assert_eq!(t["x_switch_m"], o["settings"]["switch_at_m"]);
    assert_eq!(t["t_stop_s"], st["t_stop_s"]);
    assert_eq!(t["return_switch"], st["return_switch"]);
    assert_eq!(t["home_time_s"], st["home_time_s"]);
    assert_eq!(t["cycle_time_s"], st["cycle_time_s"]);
    // Every leg of the cycle, in order, each sample inside its leg's span.
    let legs = t["legs"].as_array().unwrap();
    let names: Vec<&str> = legs.iter().map(|l| l["leg"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "drive",
            "brake",
            "dwell_stop",
            "recovered_return",
            "supplied_return",
            "dwell_home"
        ]
    );
    for smp in samples {
        let leg = legs
            .iter()
            .find(|l| l["leg"] == smp["phase"])
            .unwrap_or_else(|| panic!("a sample without a leg: {smp}"));
        let ts = number(&smp["t_s"]);
        assert!(
            ts >= number(&leg["t_start_s"]) - 1e-4 && ts <= number(&leg["t_end_s"]) + 1e-4,
            "{smp} outside {leg}"
        );
    }
    // The brake's peak over the forward stroke and the dwell at the stop.
    let peak_e = samples
        .iter()
        .filter(|s| ["drive", "brake", "dwell_stop"].contains(&s["phase"].as_str().unwrap()))
        .map(|s| number(&s["p_e_pa"]).max(number(&s["p_a_pa"])))
        .fold(0.0, f64::max);
    let want = number(&st["peak_pressure_exhaust_pa"]);
    assert!((peak_e - want).abs() <= 2e-3 * want, "{peak_e} vs {want}");
    // Dense enough to draw smooth curves: hundreds of samples, no step moves the table by
    // more than 2 % of the stroke, and the polyline through them stays within 0.1 mm of the
    // curve (each sample within 0.1 mm of the chord of its neighbours).
    assert!(samples.len() >= 300, "{} samples", samples.len());
    for w in samples.windows(2) {
        assert!((number(&w[1]["x_m"]) - number(&w[0]["x_m"])).abs() <= 0.02 * 0.6558);
    }
    for w in samples.windows(3) {
        let (t0, t1, t2) = (
            number(&w[0]["t_s"]),
            number(&w[1]["t_s"]),
            number(&w[2]["t_s"]),
        );
        if t2 > t0 {
            let (x0, x1, x2) = (
                number(&w[0]["x_m"]),
                number(&w[1]["x_m"]),
                number(&w[2]["x_m"]),
            );
            let chord = x0 + (t1 - t0) / (t2 - t0) * (x2 - x0);
            assert!((x1 - chord).abs() <= 1e-4, "{} off the chord", w[1]);
        }
    }
    // The steady state found afresh from the configured first state is the same fixed point.
    let f = &t["from_configured"];
    assert!(f["error"].is_null(), "{f}");
    assert!(number(&f["state_difference"]) < 1e-6, "{f}");
    assert!((number(&f["x_stop_m"]) - x_stop).abs() <= 1e-6, "{f}");
}

/// The steady cycle's own numbers of `optimize --json` are on the page, and the design,
/// re-simulated by the library's `steady_state` for the design's settings from the
/// configured first state (what `recovol cycle` runs), stops at the target within tolerance
/// and keeps every limit.
#[test]
fn the_design_is_its_steady_cycle() {
    let r = reference();
    let o = &r.optimize;
    assert_eq!(o["judged_by"], "cycle");
    assert_eq!(r.json["judged_by"], "cycle");
    let keys = assert_numbers_match(r);
    for k in [
        "/settings/steady_precharge_pa",
        "/steady/cycles",
        "/steady/residual",
        "/steady/precharge_pa",
        "/steady/precharge_temperature_k",
        "/steady/x_stop_m",
        "/steady/t_stop_s",
        "/steady/return_switch/t_s",
        "/steady/return_switch/x_m",
        "/steady/home_time_s",
        "/steady/return_impact_velocity_m_s",
        "/steady/cycle_time_s",
        "/steady/peak_pressure_exhaust_pa",
        "/steady/air/forward_supply_kg",
        "/steady/air/return_supply_kg",
        "/steady/air/topup_kg",
        "/steady/air/total_kg",
        "/steady/air/free_air_nl",
        "/steady/baseline_cycle_kg",
        "/steady/savings",
        "/report/traces/from_configured/cycles",
        "/report/traces/from_configured/residual",
        "/report/air/economics/design_nm3_per_hour",
        "/report/air/economics/single_stroke/design_nm3_per_hour",
    ] {
        assert!(keys.contains(&k.to_string()), "the page does not show {k}");
    }
    let doc = Html::parse_document(&r.html);
    let judged = doc
        .select(&sel("#judged-by"))
        .next()
        .expect("what it is judged by");
    assert_eq!(judged.value().attr("data-judge"), Some("cycle"));
    let text: String = judged.text().collect();
    assert!(text.contains("steady cycle"), "{text}");
    // The cycle's limits are stated against the configured ones.
    let cycle_time = o["limits"]
        .as_array()
        .unwrap()
        .iter()
        .position(|l| l["name"] == "cycle_time")
        .expect("the reference config limits the cycle time");
    assert!(keys.contains(&format!("/limits/{cycle_time}/limit")));
    let steady: String = doc
        .select(&sel("section#design"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(steady.contains("return_impact_velocity"), "{steady}");

    // Re-simulated with the library.
    use recovol_model::cycle::{steady_state, CycleOutcome, SteadyOptions};
    let mut p = recovol_model::config::load(Path::new(REFERENCE), &[]).unwrap();
    p.machine.mass_kg = number(&o["payloads_kg"][0]);
    p.recovery.precharge_pa = number(&o["settings"]["precharge_pa"]);
    p.recovery.volume_m3 = number(&o["settings"]["volume_m3"]);
    p.recovery.switch_at_m = number(&o["settings"]["switch_at_m"]);
    let s = steady_state(
        &p,
        &recovol_model::SimOptions::default(),
        &SteadyOptions::default(),
        None,
    )
    .unwrap();
    let c = &s.steady.result;
    assert_eq!(c.outcome, CycleOutcome::Stopped);
    let x = c.x_stop_m.unwrap();
    let (target, tol) = (number(&o["target_x_m"]), number(&o["tolerance_m"]));
    assert!(
        (x - target).abs() <= tol,
        "x_stop {x} vs {target} +/- {tol}"
    );
    assert!(
        (x - number(&o["x_stop_m"])).abs() <= 1e-6,
        "the same fixed point"
    );
    assert!((s.start.p_a_pa - number(&o["settings"]["steady_precharge_pa"])).abs() < 1e-2);
    let l = &p.design.as_ref().unwrap().limits;
    let f = &c.forward;
    if let Some(lim) = l.peak_pressure_pa {
        assert!(f.peak_pressure_exhaust_pa <= lim);
    }
    if let Some(lim) = l.peak_deceleration_m_s2 {
        assert!(f.peak_deceleration_m_s2 <= lim);
    }
    if let Some(lim) = l.stroke_time_s {
        assert!(f.t_stop_s.unwrap() <= lim);
    }
    if let Some(lim) = l.cycle_time_s {
        assert!(c.cycle_time_s.unwrap() <= lim);
    }
    if let Some(lim) = l.return_impact_velocity_m_s {
        assert!(c.return_impact_velocity_m_s.unwrap() <= lim);
    }
    if l.must_hold {
        assert_eq!(f.holds, Some(true));
    }
}

/// Each plot of the cycle names the four events, and the legs are named.
#[test]
fn the_plots_name_the_four_events() {
    let r = reference();
    let doc = Html::parse_document(&r.html);
    let svgs: Vec<_> = doc.select(&sel("section#traces svg")).collect();
    assert_eq!(svgs.len(), 4);
    let st = &r.optimize["steady"];
    let x_stop = number(&st["x_stop_m"]);
    for svg in &svgs {
        let texts: Vec<String> = svg
            .select(&sel("text"))
            .map(|t| t.text().collect::<String>().trim().to_string())
            .collect();
        for (event, at) in [
            (
                "switch x_SP = ",
                Some(number(&r.optimize["settings"]["switch_at_m"])),
            ),
            ("stop x = ", Some(x_stop)),
            (
                "return switch x = ",
                Some(number(&st["return_switch"]["x_m"])),
            ),
            ("home", None),
        ] {
            let label = texts
                .iter()
                .find(|t| t.starts_with(event))
                .unwrap_or_else(|| panic!("no {event:?} in {texts:?}"));
            if let Some(x) = at {
                assert!(label.contains(&format!("{x:.3} m")), "{label}");
            }
        }
    }
    let legs: String = doc.select(&sel("#legs")).next().unwrap().text().collect();
    for leg in ["drive", "brake", "R2: supplied return", "dwell at home"] {
        assert!(legs.contains(leg), "{legs}");
    }
}

/// The air bars: one per part, design beside the conventional cycle, each bar's height on the
/// y axis the JSON's value.
#[test]
fn the_air_bars_are_the_air_parts() {
    let r = reference();
    let parts = r.json["report"]["air"]["cycle"]["parts"]
        .as_array()
        .unwrap();
    let names: Vec<&str> = parts.iter().map(|p| p["part"].as_str().unwrap()).collect();
    assert_eq!(names, ["forward_supply", "return_supply", "topup", "total"]);
    // The parts are the design's steady cycle's air, and its conventional cycle's.
    let air = &r.optimize["steady"]["air"];
    let rho = number(&r.json["report"]["air"]["anr_density_kg_m3"]);
    for (p, k) in parts.iter().zip([
        "forward_supply_kg",
        "return_supply_kg",
        "topup_kg",
        "total_kg",
    ]) {
        assert_eq!(p["design_kg"], air[k]);
        let nl = number(&air[k]) / rho * 1e3;
        assert!((number(&p["design_nl"]) - nl).abs() <= 1e-12 * nl.max(1.0));
    }
    let conv = |i: usize| number(&parts[i]["conventional_kg"]);
    assert!(
        parts[2]["conventional_kg"].is_null(),
        "no top-up in a conventional cycle"
    );
    assert_eq!(
        conv(3),
        number(&r.optimize["steady"]["baseline_cycle_kg"]),
        "the model's conventional cycle"
    );
    assert!((conv(0) + conv(1) - conv(3)).abs() <= 1e-15);
    assert_eq!(
        conv(0),
        number(&r.optimize["baseline_air_kg"]),
        "its forward fill"
    );

    let doc = Html::parse_document(&r.html);
    let fig = doc
        .select(&sel("figure#air-bars"))
        .next()
        .expect("the air bars");
    let svg = fig.select(&sel("svg")).next().unwrap();
    // The y axis from its tick labels: pixel row against value.
    let ticks: Vec<(f64, f64)> = svg
        .select(&sel("text"))
        .filter(|t| t.value().attr("text-anchor") == Some("end"))
        .filter_map(|t| {
            let v: f64 = t.text().collect::<String>().trim().parse().ok()?;
            let y: f64 = t.value().attr("y")?.parse().ok()?;
            Some((v, y))
        })
        .collect();
    assert!(ticks.len() >= 4, "{ticks:?}");
    let (a, b) = (ticks[0], ticks[ticks.len() - 1]);
    let px_per_nl = (a.1 - b.1) / (b.0 - a.0);
    let rect = |fill: &str| -> Vec<f64> {
        svg.select(&sel("rect"))
            .filter(|e| e.value().attr("fill") == Some(fill))
            .map(|e| e.value().attr("height").unwrap().parse().unwrap())
            .collect()
    };
    let design = rect("#1F4EB4");
    let conventional = rect("#808080");
    assert_eq!(design.len(), 4, "a design bar per part");
    assert_eq!(conventional.len(), 3, "a conventional bar per part it has");
    for (h, p) in design.iter().zip(parts) {
        let want = number(&p["design_nl"]) * px_per_nl;
        assert!(
            (h - want).abs() <= 1.5,
            "{}: {h} px, want {want}",
            p["part"]
        );
    }
    let conv_parts: Vec<&Value> = parts
        .iter()
        .filter(|p| !p["conventional_nl"].is_null())
        .collect();
    for (h, p) in conventional.iter().zip(conv_parts) {
        let want = number(&p["conventional_nl"]) * px_per_nl;
        assert!(
            (h - want).abs() <= 1.5,
            "{}: {h} px, want {want}",
            p["part"]
        );
    }
    // And each bar carries its value.
    let texts: Vec<String> = svg
        .select(&sel("text"))
        .map(|t| t.text().collect::<String>().trim().to_string())
        .collect();
    for p in parts {
        let v = format!("{:.3}", number(&p["design_nl"]));
        assert!(texts.contains(&v), "no {v} in {texts:?}");
    }
}

/// `[economics]` prices the air per cycle: cycles per hour times the air per cycle, times the
/// specific energy and the price, recomputed here; the paper's single-stroke view beside it.
#[test]
fn the_economics_are_per_cycle() {
    let r = reference();
    let o = &r.optimize;
    let e = &r.json["report"]["air"]["economics"];
    assert_eq!(e["basis"], "cycle");
    let rho = 100e3 / (287.05 * 293.15);
    let (cph, hours) = (number(&e["cycles_per_hour"]), number(&e["hours_per_year"]));
    let (kwh_nm3, price) = (
        number(&e["specific_energy_kwh_nm3"]),
        number(&e["energy_price_per_kwh"]),
    );
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-9);
    let check = |e: &Value, design_kg: f64, baseline_kg: f64| {
        let (d_nl, b_nl) = (design_kg / rho * 1e3, baseline_kg / rho * 1e3);
        assert!(close(number(&e["design_nl_per_cycle"]), d_nl));
        assert!(close(number(&e["baseline_nl_per_cycle"]), b_nl));
        for (who, nl) in [("design", d_nl), ("baseline", b_nl), ("saved", b_nl - d_nl)] {
            let nm3_h = cph * nl / 1e3;
            let nm3_y = nm3_h * hours;
            assert!(
                close(number(&e[format!("{who}_nm3_per_hour")]), nm3_h),
                "{who}"
            );
            assert!(
                close(number(&e[format!("{who}_nm3_per_year")]), nm3_y),
                "{who}"
            );
            let kwh = nm3_y * kwh_nm3;
            assert!(
                close(number(&e[format!("{who}_kwh_per_year")]), kwh),
                "{who}"
            );
            assert!(
                close(number(&e[format!("{who}_cost_per_year")]), kwh * price),
                "{who}"
            );
        }
    };
    let st = &o["steady"];
    check(
        e,
        number(&st["air"]["total_kg"]),
        number(&st["baseline_cycle_kg"]),
    );
    check(
        &e["single_stroke"],
        number(&o["supply_air_kg"]) + number(&o["precharge_air_kg"]),
        number(&o["baseline_air_kg"]),
    );
    let doc = Html::parse_document(&r.html);
    let table: String = doc
        .select(&sel("#economics-table"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(table.contains("steady cycle") && table.contains("conventional cycle"));
    assert!(table.contains("single-stroke view"), "{table}");
}

/// `--stroke-only`: the report is the stroke view it was, and says so.
#[test]
fn a_stroke_only_report_is_labelled_so() {
    let r = make_report(REFERENCE, &["--stroke-only"]);
    assert_design_equals_optimize(&r);
    let keys = assert_numbers_match(&r);
    let o = &r.optimize;
    assert_eq!(o["judged_by"], "stroke");
    assert!(o["steady"].is_null());
    assert!(keys.contains(&"/free_air_nl".to_string()));
    assert!(keys.iter().all(|k| !k.starts_with("/steady")));
    let doc = Html::parse_document(&r.html);
    let judged = doc.select(&sel("#judged-by")).next().unwrap();
    assert_eq!(judged.value().attr("data-judge"), Some("stroke"));
    let text: String = judged.text().collect();
    assert!(
        text.contains("--stroke-only") && text.contains("single-stroke"),
        "{text}"
    );
    let h2: String = doc
        .select(&sel("section#traces h2"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(h2.contains("--stroke-only"), "{h2}");
    let air: String = doc
        .select(&sel("section#air"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(air.contains("--stroke-only") && air.contains("per stroke"));
    assert!(doc.select(&sel("figure#air-bars")).next().is_none());
    let rep = &r.json["report"];
    assert_eq!(rep["air"]["basis"], "stroke");
    assert!(rep["air"]["cycle"].is_null());
    assert_eq!(rep["air"]["economics"]["basis"], "stroke");
    assert!(rep["air"]["economics"]["single_stroke"].is_null());
    assert_eq!(rep["pareto"]["judged_by"], "stroke");
    assert_eq!(rep["robustness"]["judged_by"], "stroke");
    // The plots' stroke is the design's: it switches where and when the design does and
    // ends at the design's stop (the plotted run is integrated at a tighter tolerance: within
    // 1e-6 m, the switch solve's root tolerance).
    let t = &rep["traces"];
    assert_eq!(t["judged_by"], "stroke");
    assert_eq!(t["design_matches_result"], true);
    let samples = t["design"].as_array().unwrap();
    assert!(samples.iter().all(|s| s.get("phase").is_none()));
    let last = samples.last().unwrap();
    let x_stop = number(&o["x_stop_m"]);
    assert!((number(&last["x_m"]) - x_stop).abs() <= 1e-6, "{last}");
    assert!((number(&last["t_s"]) - number(&o["simulate"]["t_stop_s"])).abs() <= 1e-4);
    assert_eq!(t["t_switch_s"], o["simulate"]["t_switch_s"]);
    assert!(t["legs"].as_array().unwrap().is_empty());
    let svgs = doc.select(&sel("svg")).count();
    assert_eq!(svgs, 4 + 2 + 1 + 1, "no air bars: the stroke view");
}

#[test]
fn the_report_has_every_section() {
    let r = reference();
    let doc = Html::parse_document(&r.html);
    assert!(doc.select(&sel("header#header h1")).next().is_some());
    for id in [
        "design",
        "air",
        "traces",
        "map",
        "tradeoff",
        "robustness",
        "provenance",
        "signoff",
    ] {
        let s = sel(&format!("section#{id} h2"));
        assert!(doc.select(&s).next().is_some(), "no section {id}");
    }
    // Header: machine, config and its hash, version, date, command line.
    let text = |css: &str| -> String {
        doc.select(&sel(css))
            .next()
            .unwrap_or_else(|| panic!("no {css}"))
            .text()
            .collect()
    };
    let bytes = std::fs::read(REFERENCE).unwrap();
    let sha: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(text("#sha256"), sha);
    let header = text("header#header");
    assert!(header.contains("Alur-1500"), "{header}");
    assert!(header.contains(REFERENCE));
    assert!(header.contains(env!("CARGO_PKG_VERSION")));
    let date = text("#date");
    let b = date.as_bytes();
    assert!(
        date.len() == 23 && date.ends_with(" UTC") && b[4] == b'-' && b[13] == b':',
        "{date}"
    );
    let command = text("#command");
    assert!(
        command.starts_with("recovol report ") && command.contains("--out"),
        "{command}"
    );
    // The sections' content.
    let air = text("section#air");
    assert!(air.contains("NL") && air.contains("kWh/year") && air.contains("EUR"));
    let traces = doc.select(&sel("section#traces svg")).count();
    assert_eq!(traces, 4, "x, v, p_W and p_E/p_A over time");
    assert_eq!(doc.select(&sel("section#map svg")).count(), 2);
    let tradeoff = text("section#tradeoff");
    assert!(tradeoff.contains("chosen design"));
    let robust = text("section#robustness");
    for f in ["dry friction", "flow coefficient", "payload"] {
        assert!(robust.contains(f), "robustness lacks {f}");
    }
    let prov = text("section#provenance");
    assert!(prov.contains("ENGINEERING ESTIMATE") && prov.contains("PAPER"));
    let status = text("#calibration-status");
    let cal = &r.json["report"]["provenance"]["calibration"];
    if r.json["report"]["provenance"]["status"] == "calibrated" {
        assert!(status.starts_with("Calibrated:"), "{status}");
        // The data the config names ships in the repository (data/table2-calibration.csv)
        // and is found from its root: the verdict of the paper's test is on the page. With
        // D = 4 fitted keys on N = 6 rows: Fisher F = 1.20 <= F_crit(2, 12) = 3.89, adequate.
        assert_eq!(cal["data_path"], "data/table2-calibration.csv");
        let a = &cal["adequacy"];
        assert_eq!(a["df_adequacy"], 2);
        assert_eq!(a["df_reproducibility"], 12);
        assert!((number(&a["fisher_f"]) - 1.200).abs() < 1e-3, "{a}");
        assert!((number(&a["fisher_f_crit"]) - 3.885).abs() < 1e-3, "{a}");
        assert_eq!(a["adequate"], Value::Bool(true));
        assert_eq!(text("#adequacy"), "adequate");
    } else {
        assert!(status.starts_with("Uncalibrated:"), "{status}");
    }
    // The trade-off: several stroke-time limits, re-optimised under the report's judgement,
    // the chosen design among the points (in the steady cycle the reference table needs
    // 0.73 s whatever the design, so the faster limits have no design: each says why).
    let pareto = &r.json["report"]["pareto"];
    assert_eq!(pareto["judged_by"], "cycle");
    let pts = pareto["points"].as_array().unwrap();
    assert!(pts.len() >= 4);
    let chosen = &r.optimize["settings"];
    assert!(pts.iter().any(|p| p["error"].is_null()
        && p["volume_m3"] == chosen["volume_m3"]
        && p["switch_at_m"] == chosen["switch_at_m"]
        && p["free_air_nl"] == r.optimize["steady"]["air"]["free_air_nl"]));
    for p in pts {
        assert!(p["error"].is_null() != p["free_air_nl"].is_null(), "{p}");
    }
}

#[test]
fn the_page_parses_and_fetches_nothing() {
    let r = reference();
    let doc = Html::parse_document(&r.html);
    assert!(doc.errors.is_empty(), "HTML parse errors: {:?}", doc.errors);
    for tag in ["script", "link", "img", "iframe", "object", "embed"] {
        assert!(
            doc.select(&sel(tag)).next().is_none(),
            "the page has a <{tag}>"
        );
    }
    for el in doc.select(&sel("*")) {
        for (name, value) in el.value().attrs() {
            if name == "xmlns" {
                continue;
            }
            assert!(
                !(value.contains("://") || value.starts_with("//")),
                "{name}={value} points outside the page"
            );
            assert!(!name.starts_with("on"), "event handler {name}");
        }
    }
    let css: String = doc.select(&sel("style")).flat_map(|s| s.text()).collect();
    assert!(css.contains("@page") && css.contains("@media print"));
    assert!(!css.contains("url(") && !css.contains("@import"));
}

#[test]
fn every_plot_has_axes_with_units() {
    let r = reference();
    let doc = Html::parse_document(&r.html);
    let svgs: Vec<_> = doc.select(&sel("svg")).collect();
    assert_eq!(
        svgs.len(),
        4 + 1 + 2 + 1 + 1,
        "traces, air bars, maps, trade-off, tornado"
    );
    let unit = |t: &str| {
        let t = t.trim();
        t.ends_with(']') && t.contains(" [") && t.find(" [").unwrap() + 3 < t.len()
    };
    let mut all = Vec::new();
    for svg in &svgs {
        let w: f64 = svg.value().attr("width").unwrap().parse().unwrap();
        let h: f64 = svg.value().attr("height").unwrap().parse().unwrap();
        let texts: Vec<String> = svg
            .select(&sel("text"))
            .map(|t| t.text().collect::<String>().trim().to_string())
            .collect();
        let labels: Vec<&String> = texts.iter().filter(|t| unit(t)).collect();
        assert!(
            !labels.is_empty(),
            "a plot without an axis label: {texts:?}"
        );
        let ticks = texts.iter().filter(|t| t.parse::<f64>().is_ok()).count();
        assert!(ticks >= 4, "a plot with {ticks} tick labels: {texts:?}");
        // Every label is anchored inside the drawing.
        for t in svg.select(&sel("text")) {
            let x: f64 = t.value().attr("x").unwrap().parse().unwrap();
            let y: f64 = t.value().attr("y").unwrap().parse().unwrap();
            assert!(
                (0.0..=w).contains(&x) && (0.0..=h).contains(&y),
                "text {:?} at ({x}, {y}) outside {w} x {h}",
                t.text().collect::<String>()
            );
        }
        all.extend(texts);
    }
    for label in [
        "t [s]",
        "x [m]",
        "v [m/s]",
        "p_W abs. [kPa]",
        "p abs. [kPa]",
        "precharge p_PB abs. [kPa]",
        "additional volume V_A [cm³]",
        "x_stop [m]",
        "air per cycle [NL]",
        "stroke time (start to stop) [s]",
        "x_stop - x_stop(nominal) [mm]",
    ] {
        assert!(all.iter().any(|t| t == label), "no axis {label:?}");
    }
    assert_eq!(all.iter().filter(|t| *t == "t [s]").count(), 4);
}

/// The reference config without its `[economics]` table.
fn without_economics(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let mut out = String::new();
    let mut skip = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            skip = t == "[economics]";
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(text.contains("[economics]") && !out.contains("[economics]"));
    let path = dir.join("no-economics.toml");
    std::fs::write(&path, out).unwrap();
    path
}

#[test]
fn without_economics_the_report_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let config = without_economics(dir.path());
    let r = make_report(config.to_str().unwrap(), &[]);
    assert_design_equals_optimize(&r);
    let keys = assert_numbers_match(&r);
    assert!(keys.iter().all(|k| !k.contains("economics")));
    assert!(keys.contains(&"/free_air_nl".to_string()));
    assert!(r.json["report"]["air"]["economics"].is_null());
    let doc = Html::parse_document(&r.html);
    let note: String = doc
        .select(&sel("#no-economics"))
        .next()
        .expect("a note that [economics] is absent")
        .text()
        .collect();
    assert!(note.contains("[economics]") && note.contains("per-cycle"));
}

#[test]
fn a_payload_range_lists_every_payload() {
    let args = [
        "--payload",
        "32kg..36kg",
        "--set",
        "design.limits.peak_deceleration=1g",
    ];
    let r = make_report(REFERENCE, &args);
    assert_design_equals_optimize(&r);
    let keys = assert_numbers_match(&r);
    let n = r.optimize["payloads_kg"].as_array().unwrap().len();
    assert!(n >= 3);
    for i in 0..n {
        assert!(
            keys.contains(&format!("/x_stop_m/{i}")),
            "x_stop at payload {i}"
        );
        assert!(keys.contains(&format!("/payloads_kg/{i}")));
    }
    assert!(r.html.contains("design.limits.peak_deceleration=1g"));
}

#[test]
fn a_calibrated_config_shows_its_data_fit_and_verdict() {
    let dir = tempfile::tempdir().unwrap();
    // The paper's Table 2 (volume, precharge, three replicate stops, its theory column).
    let data = "recovery.volume [cm3],recovery.precharge [Pa],x_stop_1 [m],x_stop_2 [m],x_stop_3 [m],x_theory [m]\n\
                42,700000,0.4036,0.3985,0.4012,0.3974\n\
                42,400000,0.4308,0.4213,0.4265,0.4225\n\
                42,100000,0.4485,0.4529,0.4495,0.4468\n\
                84,700000,0.3721,0.3785,0.3754,0.3715\n\
                84,400000,0.4245,0.4112,0.4192,0.4147\n\
                84,100000,0.4626,0.4587,0.4617,0.4567\n";
    std::fs::write(dir.path().join("table2.csv"), data).unwrap();
    // The note `recovol calibrate --write-config` puts on each fitted value.
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("dry_friction ="))
        .unwrap();
    let calibrated = text.replace(
        line,
        "dry_friction = \"60 N\"  # calibrated +- 4.1 N: recovol calibrate --data table2.csv \
         --fit machine.dry_friction (RMS 12.00 mm)",
    );
    let config = dir.path().join("calibrated.toml");
    std::fs::write(&config, calibrated).unwrap();
    // With 60 N of friction the recovered air drives the return slowly: no steady cycle of
    // the box fits the reference's 2.4 s cycle, so that limit is relaxed here (this test is
    // about the provenance).
    let r = make_report(
        config.to_str().unwrap(),
        &["--set", "design.limits.cycle_time=4 s"],
    );
    let doc = Html::parse_document(&r.html);
    let prov: String = doc
        .select(&sel("section#provenance"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(prov.contains("Calibrated:"), "{prov}");
    assert!(prov.contains("table2.csv") && prov.contains("machine.dry_friction"));
    let verdict: String = doc
        .select(&sel("#adequacy"))
        .next()
        .expect("an adequacy verdict")
        .text()
        .collect();
    let c = &r.json["report"]["provenance"]["calibration"];
    // The paper's F test recomputed here from the rows the report lists: the lack-of-fit
    // variance over N - D = 5 degrees of freedom against the replicates' over N (m - 1) = 12.
    let rows = c["rows"].as_array().unwrap();
    let (mut ss_fit, mut ss_rep) = (0.0, 0.0);
    for row in rows {
        let reps: Vec<f64> = row["replicates_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(number)
            .collect();
        let mean = reps.iter().sum::<f64>() / reps.len() as f64;
        ss_fit += reps.len() as f64 * (mean - number(&row["model_m"])).powi(2);
        ss_rep += reps.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
    }
    let f = (ss_fit / 5.0) / (ss_rep / 12.0);
    let a = &c["adequacy"];
    assert!((number(&a["fisher_f"]) - f).abs() <= 1e-9 * f, "{f} vs {a}");
    // F(0.95; 5, 12) = 3.106 (tables).
    assert!((number(&a["fisher_f_crit"]) - 3.106).abs() < 1e-3, "{a}");
    let want = if f <= 3.106 {
        "adequate"
    } else {
        "not adequate"
    };
    assert_eq!(verdict, want, "F = {f}");
    assert_eq!(c["rows"].as_array().unwrap().len(), 6);
    assert_eq!(c["adequacy"]["rows"], 6);
    assert_eq!(
        c["adequacy"]["df_adequacy"], 5,
        "N - D with D = 1 fitted key"
    );
    let sha: String = Sha256::digest(data.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(c["data_sha256"], Value::String(sha));
}

#[test]
fn bad_input_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report.html");
    let json = dir.path().join("report.json");
    // An existing report stays as it was.
    std::fs::write(&out, "old").unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--set".into(), "machine.mass=-1kg".into()],
            "machine.mass",
        ),
        (vec!["--target-x".into(), "2 m".into()], "cannot be reached"),
        (vec!["--payload".into(), "heavy".into()], "--payload"),
        (vec!["--grid".into(), "1".into()], "grid"),
    ];
    for (args, says) in cases {
        let o = recovol()
            .args(["report", REFERENCE])
            .args(&args)
            .arg("--out")
            .arg(&out)
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
        assert!(!json.exists());
    }
    let o = recovol()
        .args(["report", "configs/no-such.toml", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no-such.toml"));
    let o = recovol()
        .args(["report", REFERENCE, "--out"])
        .arg(&out)
        .arg("--json")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let o = recovol().args(["report", REFERENCE]).output().unwrap();
    assert_eq!(o.status.code(), Some(2), "--out is required");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    // Nothing but the old file in the folder: no temporary file left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("report.html")]);
}

#[test]
fn robustness_warns_when_a_perturbation_leaves_the_tolerance() {
    let r = reference();
    let rob = &r.json["report"]["robustness"];
    let target = number(&r.optimize["target_x_m"]);
    let tol = number(&r.optimize["tolerance_m"]);
    let mut beyond = 0;
    for f in rob["factors"].as_array().unwrap() {
        for end in ["low", "high"] {
            let p = &f[end];
            let out = p["x_stop_m"]
                .as_f64()
                .is_none_or(|x| (x - target).abs() > tol);
            assert_eq!(p["beyond_tolerance"], Value::Bool(out), "{f}");
            beyond += usize::from(out);
        }
    }
    // +/-20 % dry friction moves the reference stop by tens of mm against +/-2 mm.
    let friction = rob["factors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "machine.dry_friction")
        .unwrap();
    assert_eq!(friction["low"]["beyond_tolerance"], Value::Bool(true));
    let no_return = rob["factors"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|f| [&f["low"], &f["high"]])
        .filter(|p| p["cycle_outcome"] == "no_return")
        .count();
    assert_eq!(
        rob["warnings"].as_array().unwrap().len(),
        beyond + no_return
    );
    // Each perturbation is judged as the design is: its x_stop is the perturbed plant's own
    // steady cycle's (re-simulated here from the configured first state).
    assert_eq!(rob["judged_by"], "cycle");
    let o = &r.optimize;
    let mut p = recovol_model::config::load(Path::new(REFERENCE), &[]).unwrap();
    p.machine.mass_kg = number(&o["payloads_kg"][0]);
    p.recovery.precharge_pa = number(&o["settings"]["precharge_pa"]);
    p.recovery.volume_m3 = number(&o["settings"]["volume_m3"]);
    p.recovery.switch_at_m = number(&o["settings"]["switch_at_m"]);
    p.machine.dry_friction_n = number(&friction["low"]["value"]);
    let s = recovol_model::cycle::steady_state(
        &p,
        &recovol_model::SimOptions::default(),
        &recovol_model::cycle::SteadyOptions::default(),
        None,
    )
    .unwrap();
    let x = s.steady.result.x_stop_m.unwrap();
    assert!(
        (number(&friction["low"]["x_stop_m"]) - x).abs() <= 1e-6,
        "{x} vs {friction}"
    );
    assert_eq!(
        number(&friction["low"]["steady_precharge_pa"]).round(),
        s.start.p_a_pa.round()
    );
    // Not a stroke from the configured precharge.
    let stroke = recovol_model::simulate(&p, &recovol_model::SimOptions::default()).unwrap();
    assert!((stroke.result.x_stop_m.unwrap() - x).abs() > 1e-4);
    let doc = Html::parse_document(&r.html);
    let warning: String = doc
        .select(&sel("section#robustness #robustness-warning"))
        .next()
        .expect("a visible warning")
        .text()
        .collect();
    assert!(warning.contains("beyond the tolerance"), "{warning}");
    assert!(warning.contains("dry friction"), "{warning}");
    assert_eq!(
        doc.select(&sel("section#robustness tr.beyond")).count(),
        beyond
    );
}

/// For a calibrated config the robustness section gives x_stop's 95 % interval from the
/// calibration, its Monte Carlo check and the probability of stopping within the tolerance
/// (each number tagged with the design result's own field), and both plots show it: rows of
/// the tornado and error bars at the stop of the displacement panel.
#[test]
fn the_calibration_interval_is_in_the_robustness_section_and_on_the_plots() {
    let r = reference();
    let keys = assert_numbers_match(r);
    for k in [
        "/x_stop_interval/interval_m/0",
        "/x_stop_interval/interval_m/1",
        "/x_stop_interval/sigma_m",
        "/p_within_tolerance",
        "/x_stop_interval/monte_carlo/interval_m/0",
        "/p_within_tolerance_monte_carlo",
    ] {
        assert!(keys.iter().any(|s| s == k), "{k} not tagged in the page");
    }
    let doc = Html::parse_document(&r.html);
    let para: String = doc
        .select(&sel("section#robustness #robustness-calibration"))
        .next()
        .expect("the calibration paragraph")
        .text()
        .collect();
    assert!(
        para.contains("95 % confidence") && para.contains("Monte Carlo check"),
        "{para}"
    );
    // The reference's four keys on six rows: the check says the linearisation is poor.
    let poor = r.optimize["x_stop_interval"]["linearisation_poor"]
        .as_bool()
        .unwrap();
    assert_eq!(para.contains("the linearisation is poor"), poor, "{para}");
    let svgs: Vec<String> = doc
        .select(&sel("section#robustness svg"))
        .map(|e| e.html())
        .collect();
    assert!(
        svgs.iter()
            .any(|s| s.contains("calibration, 95 % (linearised)")
                && s.contains("calibration, 95 % (Monte Carlo)")),
        "the tornado lacks the interval rows"
    );
    assert!(
        r.html
            .contains("95 % interval of x_stop (calibration, linearised)"),
        "the displacement panel lacks the interval"
    );
}

/// An uncalibrated config's report says it has no interval, and plots none.
#[test]
fn an_uncalibrated_report_says_it_has_no_interval() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(REFERENCE).unwrap();
    let at = text.find("# CALIBRATED: the fit that gave").unwrap();
    let cfg = dir.path().join("plain.toml");
    std::fs::write(&cfg, &text[..at]).unwrap();
    let r = make_report(cfg.to_str().unwrap(), &[]);
    let doc = Html::parse_document(&r.html);
    let para: String = doc
        .select(&sel("#robustness-calibration"))
        .next()
        .unwrap()
        .text()
        .collect();
    assert!(para.contains("records no calibration"), "{para}");
    assert!(!r.html.contains("calibration, 95 %"));
    assert!(r.json["x_stop_interval_m"].is_null());
}
