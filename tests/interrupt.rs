//! Ctrl-C during a long run: the binary stops within a second, writes nothing, exits 130.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::process;

fn spawn(args: &[&str]) -> Child {
    process()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts")
}

/// SIGINT after `after`, then the exit code, the time from signal to exit and the output.
fn interrupt(mut child: Child, after: Duration) -> (Option<i32>, Duration, String, String) {
    std::thread::sleep(after);
    assert!(
        child.try_wait().unwrap().is_none(),
        "the run finished before the signal: make it longer"
    );
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
    let sent = Instant::now();
    let out = loop {
        if child.try_wait().unwrap().is_some() {
            break child.wait_with_output().unwrap();
        }
        if sent.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("still running 10 s after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (
        out.status.code(),
        sent.elapsed(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn ctrl_c_stops_a_long_optimize() {
    let child = spawn(&[
        "optimize",
        "configs/alur-1500.toml",
        // Under the cycle the recovered precharge is no axis: x_R makes the grid 60 x 60.
        "--set",
        "design.return_switch_at=[\"0 m\", \"0.35 m\"]",
        "--grid",
        "60",
        "--json",
    ]);
    let (code, took, stdout, stderr) = interrupt(child, Duration::from_millis(800));
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    assert!(stdout.is_empty(), "partial output: {stdout}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Ctrl-C during `recovol map ARGS --csv FILE`: exit 130 within a second, no CSV, no
/// temporary file.
fn ctrl_c_during_map(args: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("map.csv");
    let child = process()
        .arg("map")
        .args(args)
        .arg("--csv")
        .arg(&csv)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, took, _, stderr) = interrupt(child, Duration::from_millis(800));
    assert_eq!(code, Some(130), "{args:?}: {stderr}");
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    assert!(!Path::new(&csv).exists(), "a partial CSV was written");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

/// The default map (every point a steady cycle, here with the switch solved per point).
#[test]
fn ctrl_c_during_map_writes_no_csv() {
    ctrl_c_during_map(&[
        "configs/alur-1500.toml",
        "--precharge",
        "400kPa",
        "--volume",
        "10cm3..400cm3:1000",
        "--solve-switch",
    ]);
}

/// The stroke-only map over both axes.
#[test]
fn ctrl_c_during_a_stroke_only_map_writes_no_csv() {
    ctrl_c_during_map(&[
        "configs/alur-1500.toml",
        "--stroke-only",
        "--precharge",
        "101.325kPa..700kPa:200",
        "--volume",
        "10cm3..400cm3:200",
    ]);
}

#[test]
fn ctrl_c_during_regress_update_writes_no_baseline() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("configs/alur-1500.toml").unwrap();
    for i in 0..24 {
        std::fs::write(dir.path().join(format!("machine-{i:02}.toml")), &text).unwrap();
    }
    let baseline = dir.path().join("baseline.json");
    let child = process()
        .arg("regress")
        .arg(dir.path())
        .arg("--baseline")
        .arg(&baseline)
        .arg("--update")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, took, _, stderr) = interrupt(child, Duration::from_millis(600));
    assert_eq!(code, Some(130), "{stderr}");
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    assert!(!baseline.exists(), "a baseline was written");
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with(".toml"))
        .collect();
    assert!(names.is_empty(), "left behind: {names:?}");
}
