//! `recovol serve`: the API against the CLI, bad requests, the bounds, cancellation, the
//! token, and jobs that survive SIGKILL and SIGTERM. In-process servers (and, for the
//! signals, the real binary) on free loopback ports.

use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use recovol_service::client::{self, Response};
use recovol_service::{Running, ServeOptions, Server};
use serde_json::{json, Value};

use crate::golden::masked_json;
use crate::schema::{kind_of_golden, validate};
use crate::support::{process, root, text_of, REFERENCE};

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn golden(name: &str) -> String {
    read(&format!("tests/golden/{name}"))
}

fn reference() -> String {
    read(REFERENCE)
}

/// A server in this process with its store in `dir`.
fn server(dir: &Path, change: impl FnOnce(&mut ServeOptions)) -> Running {
    let mut opts = ServeOptions {
        listen: "127.0.0.1:0".parse().unwrap(),
        db: dir.join("jobs.sqlite"),
        threads: 2,
        grace: Duration::from_millis(100),
        ..Default::default()
    };
    change(&mut opts);
    Server::spawn(&opts).expect("server starts")
}

fn post(addr: SocketAddr, body: &Value) -> Response {
    client::post_json(addr, "/v1/jobs", body).expect("POST /v1/jobs")
}

fn get(addr: SocketAddr, path: &str) -> Response {
    client::get(addr, path).unwrap_or_else(|e| panic!("GET {path}: {e}"))
}

fn job(command: &str, args: Value) -> Value {
    json!({"command": command, "config": reference(), "args": args})
}

/// Submit and expect `202`; the job's id.
fn submit(addr: SocketAddr, body: &Value) -> String {
    let r = post(addr, body);
    assert_eq!(r.status, 202, "{}", r.text());
    r.json().unwrap()["id"].as_str().unwrap().to_string()
}

/// Poll the job until it has ended; its view.
fn wait(addr: SocketAddr, id: &str, limit: Duration) -> Value {
    let until = Instant::now() + limit;
    loop {
        let v = get(addr, &format!("/v1/jobs/{id}")).json().unwrap();
        let status = v["status"].as_str().unwrap().to_string();
        if ["succeeded", "failed", "cancelled"].contains(&status.as_str()) {
            return v;
        }
        assert!(
            Instant::now() < until,
            "job {id} still {status} after {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Wait for the job to be running.
fn wait_running(addr: SocketAddr, id: &str) {
    let until = Instant::now() + Duration::from_secs(30);
    while get(addr, &format!("/v1/jobs/{id}")).json().unwrap()["status"] != "running" {
        assert!(Instant::now() < until, "job {id} never started");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn result_of(addr: SocketAddr, id: &str) -> String {
    let r = get(addr, &format!("/v1/jobs/{id}/result.json"));
    assert_eq!(r.status, 200, "{}", r.text());
    r.text()
}

/// The result of job `id` once it succeeded.
fn succeeded_result(addr: SocketAddr, id: &str) -> String {
    let v = wait(addr, id, Duration::from_secs(60));
    assert_eq!(v["status"], "succeeded", "{v}");
    result_of(addr, id)
}

/// A job that keeps a worker busy for seconds (~7 s of CPU): a map of 800 points, each
/// point's switch solved for the target by its steady cycles.
fn slow_job(tag: usize) -> Value {
    job(
        "map",
        json!({"precharge": "400kPa", "volume": format!("10cm3..200cm3:{}", 800 + tag),
               "solve_switch": true, "target_x": "0.40"}),
    )
}

#[test]
fn every_command_answers_what_the_cli_prints() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let table2 = read("data/table2-calibration.csv");
    let cases: Vec<(Value, &str)> = vec![
        (job("simulate", json!({})), "simulate.json"),
        (job("cycle", json!({})), "cycle.json"),
        (
            job("optimize", json!({"target_x": "0.40", "payload": "34kg"})),
            "optimize.json",
        ),
        (
            job(
                "optimize",
                json!({"target_x": 0.40, "payload": "32kg..36kg"}),
            ),
            "optimize-range.json",
        ),
        (
            job(
                "map",
                json!({"precharge": "400kPa", "volume": "20cm3..100cm3:3"}),
            ),
            "map.json",
        ),
        (
            job(
                "map",
                json!({"stroke_only": true, "precharge": "101.325kPa..700kPa:4", "volume": "20cm3..100cm3:3"}),
            ),
            "map-stroke.json",
        ),
        (
            json!({"command": "calibrate", "config": reference(), "data": table2,
                   "args": {"fit": ["machine.dry_friction", "machine.viscous_friction"]}}),
            "calibrate.json",
        ),
        (
            json!({"command": "calibrate", "config": reference(), "data": table2,
                   "args": {"fit": ["machine.dry_friction", "machine.viscous_friction"],
                            "cross_validate": true}}),
            "calibrate-cross-validate.json",
        ),
    ];
    let ids: Vec<String> = cases.iter().map(|(b, _)| submit(s.addr, b)).collect();
    for ((_, name), id) in cases.iter().zip(&ids) {
        let v = wait(s.addr, id, Duration::from_secs(120));
        assert_eq!(v["status"], "succeeded", "{name}: {v}");
        assert_eq!(v["progress"], 1.0);
        assert!(v["simulations"].as_i64().unwrap() > 0, "{name}");
        // The golden file is the CLI's `--json` (tests/golden.rs checks it byte for byte).
        let served = result_of(s.addr, id);
        validate(kind_of_golden(name), served.as_bytes());
        assert_eq!(masked_json(served.as_bytes()), golden(name), "{name}");
        // The view embeds the same result.
        assert_eq!(
            masked_json(v["result"].to_string().as_bytes()),
            golden(name),
            "{name}"
        );
    }
    for (id, name) in [
        (&ids[0], "simulate-trajectory.csv"),
        (&ids[1], "cycle-trajectory.csv"),
    ] {
        let r = get(s.addr, &format!("/v1/jobs/{id}/trajectory.csv"));
        assert_eq!(
            (r.status, r.header("content-type")),
            (200, Some("text/csv"))
        );
        assert_eq!(r.text(), golden(name), "{name}");
    }
    // Other commands make no trajectory; the answer says which do.
    let r = get(s.addr, &format!("/v1/jobs/{}/trajectory.csv", ids[2]));
    assert_eq!(r.status, 404);
    assert!(r.text().contains("simulate, cycle"), "{}", r.text());
}

#[test]
fn optimize_equals_a_live_cli_run_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let args = [
        "--target-x",
        "380mm",
        "--payload",
        "30kg",
        "--set",
        "design.tolerance=1mm",
    ];
    let id = submit(
        s.addr,
        &job(
            "optimize",
            json!({"target_x": "380mm", "payload": "30kg", "set": ["design.tolerance=1mm"]}),
        ),
    );
    let cli = text_of(&[&["optimize", REFERENCE, "--json"][..], &args].concat());
    let wall = |t: &str| -> String {
        t.lines()
            .filter(|l| !l.contains("\"wall_time_s\""))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(wall(&succeeded_result(s.addr, &id)), wall(&cli));
}

/// `confidence` is the CLI's `--confidence`: the same parser, the same design.
#[test]
fn optimize_with_confidence_equals_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let text = crate::interval::friction_fit_text();
    let cfg = dir.path().join("friction.toml");
    std::fs::write(&cfg, &text).unwrap();
    let body = json!({"command": "optimize", "config": text,
                      "args": {"confidence": 0.95, "set": ["design.tolerance=3.5mm"]}});
    let id = submit(s.addr, &body);
    let cli = text_of(&[
        "optimize",
        cfg.to_str().unwrap(),
        "--json",
        "--confidence",
        "0.95",
        "--set",
        "design.tolerance=3.5mm",
    ]);
    let served = succeeded_result(s.addr, &id);
    assert_eq!(
        masked_json(served.as_bytes()),
        masked_json(cli.as_bytes()),
        "the service's design differs from the CLI's"
    );
    let v: Value = serde_json::from_str(&served).unwrap();
    assert_eq!(v["confidence"], 0.95);
}

/// The calibration's data with `simulate` (the CLI's `--data`): where the linearisation is poor
/// the interval is the profile likelihood's, and the result is the CLI's bytes.
#[test]
fn simulate_with_the_calibrations_data_equals_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let table2 = read("data/table2-calibration.csv");
    let body = json!({"command": "simulate", "config": reference(), "data": table2});
    let id = submit(s.addr, &body);
    let cli = text_of(&[
        "simulate",
        REFERENCE,
        "--json",
        "--data",
        "data/table2-calibration.csv",
    ]);
    let served = succeeded_result(s.addr, &id);
    assert_eq!(served, cli);
    let v: Value = serde_json::from_str(&served).unwrap();
    assert_eq!(v["x_stop_interval"]["method"], "profile");
}

#[test]
fn a_report_job_serves_the_report_and_reads_no_file_of_the_server() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let table2 = read("data/table2-calibration.csv");
    let with_data = json!({"command": "report", "config": reference(), "args": {}, "data": table2});
    let id = submit(s.addr, &with_data);
    let bare = submit(s.addr, &job("report", json!({})));
    let v = wait(s.addr, &id, Duration::from_secs(180));
    assert_eq!(v["status"], "succeeded", "{v}");
    // The CLI's report JSON (tests/golden/report.json), but for where the config and the data
    // came from: the request, not a path.
    let result = result_of(s.addr, &id);
    validate("report", result.as_bytes());
    let mut served: Value = serde_json::from_str(&result).unwrap();
    let header = &served["report"]["header"];
    assert_eq!(header["config_path"], "(the request's config)");
    let check = &served["report"]["provenance"]["calibration"];
    assert_eq!(check["data_path"], Value::Null);
    assert!(check["error"].is_null(), "{check}");
    served["report"]["header"]["config_path"] = json!(REFERENCE);
    served["report"]["provenance"]["calibration"]["data_path"] =
        json!("data/table2-calibration.csv");
    assert_eq!(
        masked_json(served.to_string().as_bytes()),
        golden("report.json")
    );
    let html = get(s.addr, &format!("/v1/jobs/{id}/report.html"));
    assert_eq!(html.status, 200);
    assert_eq!(
        html.header("content-type"),
        Some("text/html; charset=utf-8")
    );
    assert!(html.text().starts_with("<!DOCTYPE html>") && html.text().contains("<svg"));
    // Without the data the re-check says why, and no path was read.
    let v = wait(s.addr, &bare, Duration::from_secs(180));
    let served: Value = serde_json::from_str(&result_of(s.addr, &bare)).unwrap();
    let check = &served["report"]["provenance"]["calibration"];
    let error = check["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("reads no file") && error.contains("`data`") && check["rms_m"].is_null(),
        "{v}"
    );
}

/// Each bad request: its status, the words its message must hold, the key named.
#[test]
fn bad_requests_get_a_clear_4xx_and_leave_the_store_empty() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let cfg = reference();
    let bomb = format!("x = {}1{}", "[".repeat(200_000), "]".repeat(200_000));
    let cases: Vec<(Vec<u8>, u16, &str, Option<&str>)> = vec![
        (b"{\"command\": ".to_vec(), 400, "not valid JSON", None),
        (b"[1, 2]".to_vec(), 400, "must be a JSON object", None),
        (json!({"command": "fly", "config": cfg}).to_string().into_bytes(), 400, "allowed: simulate, cycle, optimize, report, map, calibrate", Some("command")),
        (json!({"command": 5, "config": cfg}).to_string().into_bytes(), 400, "a number, not a string", Some("command")),
        (json!({"config": cfg}).to_string().into_bytes(), 400, "missing", Some("command")),
        (json!({"command": "simulate", "config": cfg, "args": []}).to_string().into_bytes(), 400, "not an object", Some("args")),
        (json!({"command": "simulate", "config": cfg, "extra": 1}).to_string().into_bytes(), 400, "allowed: command, config, args, data", Some("extra")),
        (json!({"command": "simulate", "config": cfg, "args": {"set": 5}}).to_string().into_bytes(), 400, "array of strings", Some("set")),
        (json!({"command": "simulate", "config": cfg, "args": {"set": ["nokey"]}}).to_string().into_bytes(), 400, "KEY=VALUE", Some("set")),
        (json!({"command": "optimize", "config": cfg, "args": {"stroke_only": "yes"}}).to_string().into_bytes(), 400, "true or false", Some("stroke_only")),
        (json!({"command": "optimize", "config": cfg, "args": {"payload": "-34kg"}}).to_string().into_bytes(), 400, "a payload is a positive mass, not -34.00 kg", Some("payload")),
        (json!({"command": "optimize", "config": cfg, "args": {"target_x": "far"}}).to_string().into_bytes(), 400, "a finite length", Some("target_x")),
        (json!({"command": "optimize", "config": cfg, "args": {"grid": "1"}}).to_string().into_bytes(), 400, "grid", Some("grid")),
        (json!({"command": "optimize", "config": cfg, "args": {"confidence": "1.5"}}).to_string().into_bytes(), 400, "strictly between 0 and 1", Some("confidence")),
        (json!({"command": "optimize", "config": cfg, "args": {"colour": "red"}}).to_string().into_bytes(), 400, "not an argument of optimize", Some("colour")),
        (json!({"command": "simulate", "config": cfg, "args": {"set": ["recovery.volume=-3cm3"]}}).to_string().into_bytes(), 400, "(from args.set)", Some("recovery.volume")),
        (json!({"command": "simulate", "config": "[machine]\nmass = \"34 parsecs\""}).to_string().into_bytes(), 400, "machine.mass", Some("machine.mass")),
        (json!({"command": "simulate", "config": bomb}).to_string().into_bytes(), 400, "nest more than 32 deep", Some("config")),
        (json!({"command": "simulate", "config": "[machine"}).to_string().into_bytes(), 400, "not valid TOML", Some("config")),
        (json!({"command": "simulate", "config": format!("[machine]\nmass = \"{}\"\n", "9".repeat(900_000))}).to_string().into_bytes(), 400, "more characters]", Some("machine.mass")),
        (json!({"command": "simulate", "config": format!("{cfg}\n# {}", "x".repeat(1 << 20))}).to_string().into_bytes(), 413, "over 1048576 bytes", None),
        (json!({"command": "map", "config": cfg, "args": {"volume": "10cm3..20cm3:2"}}).to_string().into_bytes(), 400, "precharge axis", Some("precharge")),
        (json!({"command": "calibrate", "config": cfg, "args": {"fit": "machine.dry_friction"}}).to_string().into_bytes(), 400, "needs the measurements", Some("data")),
        (json!({"command": "calibrate", "config": cfg, "args": {"fit": "machine.dry_friction"}, "data": "a,b\n1,2\n"}).to_string().into_bytes(), 400, "", Some("data")),
        (json!({"command": "calibrate", "config": cfg, "args": {"fit": "machine.colour"}, "data": "x"}).to_string().into_bytes(), 400, "not a parameter key", Some("fit")),
        (json!({"command": "simulate", "config": cfg, "data": "x"}).to_string().into_bytes(), 400, "not the data the config was calibrated on", Some("data")),
        (json!({"command": "map", "config": cfg, "data": "x", "args": {"precharge": "400kPa", "volume": "20cm3..100cm3:3"}}).to_string().into_bytes(), 400, "map reads no data", Some("data")),
    ];
    for (body, status, words, key) in &cases {
        let r = client::request(
            s.addr,
            "POST",
            "/v1/jobs",
            &[("Content-Type", "application/json")],
            body,
        )
        .unwrap();
        let shown = String::from_utf8_lossy(&body[..body.len().min(80)]).into_owned();
        assert_eq!(r.status, *status, "{shown}: {}", r.text());
        assert_eq!(
            r.header("content-type"),
            Some("application/json"),
            "{shown}"
        );
        assert!(
            r.body.len() < 8_000,
            "{shown}: a {} byte answer",
            r.body.len()
        );
        let e = &r.json().unwrap()["error"];
        let message = e["message"].as_str().unwrap();
        assert!(
            message.contains(words),
            "{shown}: {message:?} lacks {words:?}"
        );
        assert_eq!(e["key"].as_str(), *key, "{shown}: {e}");
    }
    // The CLI's own words for the same payload (the message after clap's prefix).
    let cli = process()
        .args(["optimize", REFERENCE, "--payload=-34kg"])
        .output()
        .unwrap();
    assert_eq!(cli.status.code(), Some(2));
    let r = post(s.addr, &job("optimize", json!({"payload": "-34kg"})));
    let e = r.json().unwrap()["error"].clone();
    let why = e["message"]
        .as_str()
        .unwrap()
        .split_once(": ")
        .unwrap()
        .1
        .to_string();
    assert!(String::from_utf8_lossy(&cli.stderr).contains(&why), "{why}");
    assert_eq!(e["allowed"], "> 0 kg");
    // Ids, routes, queries.
    for (method, path, status, words) in [
        (
            "GET",
            "/v1/jobs/0123456789abcdef0123",
            404,
            "no job 0123456789abcdef0123",
        ),
        ("GET", "/v1/jobs/not-an-id", 400, "not a job id"),
        ("DELETE", "/v1/jobs/../../etc", 404, "no route"),
        (
            "GET",
            "/v1/jobs/0123456789abcdef0123/report.html",
            404,
            "no job",
        ),
        (
            "GET",
            "/v1/jobs?status=lost",
            400,
            "allowed: queued, running, succeeded, failed, cancelled",
        ),
        ("GET", "/v1/jobs?limit=0", 400, "1 to 500"),
        ("GET", "/v1/jobs?after=zzz", 400, "not a job id"),
        ("PUT", "/v1/jobs", 405, "PUT is not allowed"),
        ("GET", "/v2/jobs", 404, "the API is under /v1"),
    ] {
        let r = client::request(s.addr, method, path, &[], b"").unwrap();
        assert_eq!(r.status, status, "{method} {path}: {}", r.text());
        let m = r.json().unwrap()["error"]["message"]
            .as_str()
            .unwrap()
            .to_string();
        assert!(m.contains(words), "{method} {path}: {m}");
    }
    // Nothing was stored.
    let list = get(s.addr, "/v1/jobs").json().unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 0, "{list}");
    let metrics = get(s.addr, "/metrics").text();
    assert!(
        metrics.contains("recovol_jobs{status=\"queued\"} 0"),
        "{metrics}"
    );
}

#[test]
fn the_same_request_is_answered_from_the_store_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let body = job("optimize", json!({"target_x": "0.40", "payload": "34kg"}));
    let id = submit(s.addr, &body);
    // While it runs, the same request is the same job.
    let again = post(s.addr, &body).json().unwrap();
    assert_eq!(
        (again["id"].as_str(), again["cached"].as_bool()),
        (Some(id.as_str()), Some(true))
    );
    wait(s.addr, &id, Duration::from_secs(60));
    let started = Instant::now();
    let r = post(s.addr, &body);
    let elapsed = started.elapsed();
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json().unwrap();
    assert_eq!(
        (
            v["id"].as_str(),
            v["cached"].as_bool(),
            v["status"].as_str()
        ),
        (Some(id.as_str()), Some(true), Some("succeeded"))
    );
    assert_eq!(
        v["result"],
        get(s.addr, &format!("/v1/jobs/{id}")).json().unwrap()["result"]
    );
    assert!(elapsed < Duration::from_millis(500), "{elapsed:?}");
    // Other arguments (or another config text) are another job.
    let other = submit(
        s.addr,
        &job(
            "optimize",
            json!({"target_x": "0.40", "payload": "34kg", "stroke_only": true}),
        ),
    );
    assert_ne!(other, id);
}

#[test]
fn cancelling_a_queued_and_a_running_job() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |o| o.workers = 1);
    let running = submit(s.addr, &slow_job(0));
    let queued = submit(s.addr, &slow_job(1));
    wait_running(s.addr, &running);
    // A running map reports its points done as a fraction.
    let until = Instant::now() + Duration::from_secs(20);
    let progress = loop {
        let p = get(s.addr, &format!("/v1/jobs/{running}")).json().unwrap()["progress"]
            .as_f64()
            .unwrap();
        if p > 0.0 || Instant::now() > until {
            break p;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(progress > 0.0 && progress < 1.0, "{progress}");
    let r = client::request(s.addr, "DELETE", &format!("/v1/jobs/{queued}"), &[], b"").unwrap();
    assert_eq!(r.status, 202, "{}", r.text());
    assert_eq!(r.json().unwrap()["status"], "cancelled");
    let started = Instant::now();
    let r = client::request(s.addr, "DELETE", &format!("/v1/jobs/{running}"), &[], b"").unwrap();
    assert_eq!(r.status, 202, "{}", r.text());
    let v = wait(s.addr, &running, Duration::from_secs(10));
    assert_eq!(v["status"], "cancelled", "{v}");
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "{:?}",
        started.elapsed()
    );
    assert!(v["result"].is_null());
    // An ended job cannot be cancelled; the worker takes the next job.
    let r = client::request(s.addr, "DELETE", &format!("/v1/jobs/{running}"), &[], b"").unwrap();
    assert_eq!(r.status, 409, "{}", r.text());
    let next = submit(s.addr, &job("simulate", json!({})));
    assert_eq!(
        wait(s.addr, &next, Duration::from_secs(30))["status"],
        "succeeded"
    );
    // A cancelled request, asked again, runs again.
    let again = post(s.addr, &slow_job(1)).json().unwrap();
    assert_ne!(again["id"].as_str(), Some(queued.as_str()));
}

#[test]
fn a_job_over_its_time_limit_fails_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |o| o.job_timeout = Duration::from_millis(300));
    let id = submit(s.addr, &slow_job(0));
    let v = wait(s.addr, &id, Duration::from_secs(10));
    assert_eq!(v["status"], "failed", "{v}");
    let m = v["error"]["message"].as_str().unwrap();
    assert!(m.contains("time limit of 0.3 s"), "{m}");
}

#[test]
fn a_full_queue_answers_503_with_retry_after_and_health_stays_fast() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |o| {
        o.workers = 1;
        o.queue = 2;
    });
    let first = submit(s.addr, &slow_job(0));
    wait_running(s.addr, &first);
    submit(s.addr, &slow_job(1));
    submit(s.addr, &slow_job(2));
    let r = post(s.addr, &slow_job(3));
    assert_eq!(r.status, 503, "{}", r.text());
    assert!(r
        .header("retry-after")
        .and_then(|v| v.parse::<u64>().ok())
        .is_some_and(|s| s >= 1));
    assert!(r.json().unwrap()["error"]["message"]
        .as_str()
        .unwrap()
        .contains("queue is full"));
    // Every worker busy: /healthz still answers at once.
    let mut worst = Duration::ZERO;
    for _ in 0..20 {
        let t = Instant::now();
        let h = get(s.addr, "/healthz");
        worst = worst.max(t.elapsed());
        assert_eq!(h.status, 200);
        assert_eq!(h.json().unwrap()["busy"], 1);
    }
    assert!(worst < Duration::from_millis(50), "{worst:?}");
    let m = get(s.addr, "/metrics").text();
    for line in [
        "recovol_queue_depth 2",
        "recovol_workers_busy 1",
        "recovol_jobs{status=\"running\"} 1",
    ] {
        assert!(m.lines().any(|l| l == line), "{line} missing:\n{m}");
    }
}

#[test]
fn with_a_token_every_v1_route_needs_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |o| o.token = Some("s3cret-token".into()));
    for (headers, status) in [
        (vec![], 401),
        (vec![("Authorization", "Bearer wrong")], 401),
        (vec![("Authorization", "Basic s3cret-token")], 401),
        (vec![("Authorization", "Bearer s3cret-token")], 200),
    ] {
        for path in [
            "/v1/jobs",
            "/v1/openapi.json",
            "/v1/jobs/0123456789abcdef0123",
        ] {
            let r = client::request(s.addr, "GET", path, &headers, b"").unwrap();
            let want = if status == 200 && path.ends_with("0123") {
                404
            } else {
                status
            };
            assert_eq!(r.status, want, "{path} {headers:?}: {}", r.text());
            if want == 401 {
                assert_eq!(r.header("www-authenticate"), Some("Bearer"));
            }
        }
    }
    let r = client::request(
        s.addr,
        "POST",
        "/v1/jobs",
        &[],
        json!({"command": "simulate", "config": reference()})
            .to_string()
            .as_bytes(),
    )
    .unwrap();
    assert_eq!(r.status, 401);
    assert_eq!(get(s.addr, "/healthz").status, 200);
    assert_eq!(get(s.addr, "/").status, 200);
}

#[test]
fn a_non_loopback_address_needs_a_token_or_insecure() {
    let out = process()
        .args(["serve", "--listen", "0.0.0.0:0", "--db"])
        .arg(tempfile::tempdir().unwrap().path().join("x.sqlite"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("without --token-file") && err.contains("--insecure"),
        "{err}"
    );
    let mut opts = ServeOptions {
        listen: "0.0.0.0:0".parse().unwrap(),
        ..Default::default()
    };
    opts.insecure = true;
    assert!(opts.validate().is_ok());
    opts.insecure = false;
    opts.token = Some("t".into());
    assert!(opts.validate().is_ok());
}

#[test]
fn the_job_list_pages_and_filters() {
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    let ids: Vec<String> = (0..3)
        .map(|i| {
            submit(
                s.addr,
                &job(
                    "simulate",
                    json!({"set": [format!("recovery.volume={}cm3", 40 + i)]}),
                ),
            )
        })
        .collect();
    for id in &ids {
        wait(s.addr, id, Duration::from_secs(30));
    }
    let page = get(s.addr, "/v1/jobs?limit=2").json().unwrap();
    let shown: Vec<&str> = page["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["id"].as_str().unwrap())
        .collect();
    assert_eq!(shown, [ids[2].as_str(), ids[1].as_str()]);
    assert!(
        page["jobs"][0]["result"].is_null(),
        "the list carries no results"
    );
    let next = page["next"].as_str().unwrap();
    let rest = get(s.addr, &format!("/v1/jobs?limit=2&after={next}"))
        .json()
        .unwrap();
    assert_eq!(rest["jobs"][0]["id"].as_str(), Some(ids[0].as_str()));
    assert!(rest["next"].is_null());
    let failed = get(s.addr, "/v1/jobs?status=failed").json().unwrap();
    assert_eq!(failed["jobs"].as_array().unwrap().len(), 0);
    let m = get(s.addr, "/metrics").text();
    assert!(m.contains("recovol_jobs{status=\"succeeded\"} 3"), "{m}");
    assert!(m.contains("recovol_job_duration_seconds_count 3"), "{m}");
    let sims: u64 = m
        .lines()
        .find_map(|l| l.strip_prefix("recovol_simulations_total "))
        .unwrap()
        .parse()
        .unwrap();
    // Each simulate job: its stroke, and the strokes of x_stop's interval (the calibrated
    // reference: its sensitivities and Monte Carlo draws).
    let expected: u64 = ids
        .iter()
        .map(|id| {
            let r: Value = serde_json::from_str(&result_of(s.addr, id)).unwrap();
            1 + r["x_stop_interval"]["evaluations"].as_u64().unwrap()
        })
        .sum();
    assert_eq!(
        sims, expected,
        "one stroke per simulate job, and its interval's"
    );
}

#[test]
fn the_openapi_document_lists_every_route_and_only_those() {
    let doc: Value = serde_json::from_str(recovol_service::http::OPENAPI).unwrap();
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    let mut documented = Vec::new();
    for (path, ops) in doc["paths"].as_object().unwrap() {
        for method in ops.as_object().unwrap().keys() {
            documented.push((method.to_uppercase(), path.clone()));
        }
    }
    let mut routes: Vec<(String, String)> = recovol_service::http::ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    documented.sort();
    routes.sort();
    assert_eq!(documented, routes);
    // Every route is served (not the fallback): a live request of each.
    let dir = tempfile::tempdir().unwrap();
    let s = server(dir.path(), |_| {});
    for (method, path) in recovol_service::http::ROUTES {
        let path = path.replace("{id}", "0123456789abcdef0123");
        let r = client::request(s.addr, method, &path, &[], b"{}").unwrap();
        let text = r.text();
        assert!(
            !text.contains("no route") && r.status != 405,
            "{method} {path}: {text}"
        );
    }
}

// --- the real process: SIGKILL and SIGTERM ---

/// A server process, killed if a test fails before it stops it (it would otherwise hold the
/// test binary's output open).
struct Process(Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// `recovol serve` as a process; the address it printed.
fn spawn_binary(db: &Path, extra: &[&str]) -> (Process, SocketAddr) {
    use std::io::{BufRead, BufReader};
    let mut child = process()
        .args(["serve", "--listen", "127.0.0.1:0", "--workers", "1", "--db"])
        .arg(db)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let addr = loop {
        let line = lines
            .next()
            .expect("the server printed its address")
            .unwrap();
        if let Some(a) = line.strip_prefix("listening on http://") {
            break a.parse().unwrap();
        }
    };
    // Keep draining stderr so the server never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    (Process(child), addr)
}

fn signal(child: &Process, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &child.0.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

#[test]
fn sigkill_loses_no_accepted_job_and_each_finishes_once() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("jobs.sqlite");
    let (mut child, addr) = spawn_binary(&db, &[]);
    let bodies: Vec<Value> = (0..3)
        .map(|i| {
            job(
                "optimize",
                json!({"target_x": format!("{}mm", 390 + 5 * i), "payload": "32kg..36kg"}),
            )
        })
        .collect();
    let ids: Vec<String> = bodies.iter().map(|b| submit(addr, b)).collect();
    wait_running(addr, &ids[0]);
    signal(&child, "-KILL");
    child.0.wait().unwrap();
    // Started again on the same store: every accepted job finishes, the killed one on its
    // second attempt, the others on their first.
    let (mut child, addr) = spawn_binary(&db, &[]);
    for (i, id) in ids.iter().enumerate() {
        let v = wait(addr, id, Duration::from_secs(120));
        assert_eq!(v["status"], "succeeded", "{v}");
        assert_eq!(v["attempts"], if i == 0 { 2 } else { 1 }, "{v}");
    }
    // Each once: the list holds the three jobs, no copy; the results are those of a server
    // that was never killed.
    let list = get(addr, "/v1/jobs").json().unwrap();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 3);
    let fresh = tempfile::tempdir().unwrap();
    let s = server(fresh.path(), |_| {});
    let again = submit(s.addr, &bodies[0]);
    wait(s.addr, &again, Duration::from_secs(120));
    let strip = |t: String| {
        t.lines()
            .filter(|l| !l.contains("wall_time_s"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(
        strip(result_of(addr, &ids[0])),
        strip(result_of(s.addr, &again))
    );
    signal(&child, "-TERM");
    assert!(child.0.wait().unwrap().success());
}

#[test]
fn sigterm_stops_accepting_and_queues_the_unfinished_job_again() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("jobs.sqlite");
    let (mut child, addr) = spawn_binary(&db, &["--grace", "0.2s"]);
    let slow = submit(addr, &slow_job(0));
    let waiting = submit(addr, &job("simulate", json!({})));
    wait_running(addr, &slow);
    let t = Instant::now();
    signal(&child, "-TERM");
    assert!(child.0.wait().unwrap().success());
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    assert!(
        client::get(addr, "/healthz").is_err(),
        "no longer accepting"
    );
    // Both are queued in the store; the next server runs them.
    let store = recovol_service::store::Store::open(&db).unwrap();
    for id in [&slow, &waiting] {
        assert_eq!(store.get(id).unwrap().unwrap().status, "queued");
    }
    drop(store);
    let (mut child, addr) = spawn_binary(&db, &[]);
    for id in [&waiting, &slow] {
        assert_eq!(
            wait(addr, id, Duration::from_secs(120))["status"],
            "succeeded"
        );
    }
    // Ctrl-C (SIGINT) stops it as SIGTERM does.
    signal(&child, "-INT");
    assert!(child.0.wait().unwrap().success());
}
