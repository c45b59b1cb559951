//! `recovol catalogue generate` end to end: the files and their index, the same bytes for the
//! same seed, a catalogue `regress` runs on, bad flags (exit 2, the flag named), `--force`;
//! and the machines the catalogue found failing (`tests/catalogue/*.toml`), each optimising
//! now or refused with a clear message.

use std::fs;
use std::path::Path;

use crate::support::{recovol, text};

fn generate(count: &str, seed: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    recovol()
        .args([
            "catalogue",
            "generate",
            "--count",
            count,
            "--seed",
            seed,
            "--out",
        ])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Every file of a folder, sorted by name, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn writes_the_machines_and_their_index_the_same_for_the_same_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        tmp.path().join("a"),
        tmp.path().join("nested/b"),
        tmp.path().join("c"),
    );
    let out = generate("4", "11", &a, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("wrote 4 machines (seed 11)"));
    assert_eq!(generate("4", "11", &b, &[]).status.code(), Some(0));
    assert_eq!(generate("4", "12", &c, &[]).status.code(), Some(0));
    let fa = files(&a);
    let names: Vec<&str> = fa.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "catalogue.json",
            "machine-0001.toml",
            "machine-0002.toml",
            "machine-0003.toml",
            "machine-0004.toml"
        ]
    );
    assert_eq!(fa, files(&b), "the same seed must give the same bytes");
    let fc = files(&c);
    for ((n, x), (_, y)) in fa.iter().zip(&fc).skip(1) {
        assert_ne!(x, y, "{n} is the same for seeds 11 and 12");
    }
    // No temporary folder is left beside the catalogue.
    let left: Vec<String> = fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.iter().all(|n| !n.starts_with('.')), "{left:?}");
    let index: serde_json::Value = serde_json::from_slice(&fa[0].1).unwrap();
    assert_eq!(index["format"], "recovol-catalogue/1");
    assert_eq!(index["seed"], 11);
    assert_eq!(index["count"], 4);
    let machines = index["machines"].as_array().unwrap();
    assert_eq!(machines.len(), 4);
    for (i, m) in machines.iter().enumerate() {
        assert_eq!(m["file"], format!("machine-{:04}.toml", i + 1));
        let bore = m["bore_m"].as_f64().unwrap();
        assert!((0.016..=0.1).contains(&bore), "{m}");
        let target = m["target_x_m"].as_f64().unwrap();
        let stroke = m["stroke_m"].as_f64().unwrap();
        assert!(target > 0.0 && target < stroke, "{m}");
        // The index's figures are the file's.
        let cfg = fs::read_to_string(a.join(m["file"].as_str().unwrap())).unwrap();
        assert!(
            cfg.contains(&format!("target_x = \"{} mm\"", (target * 1e3).round())),
            "{m}"
        );
    }
}

/// The nightly job's use: a baseline from the catalogue, then a run against it passes.
#[test]
fn regress_runs_on_a_generated_catalogue() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("catalogue");
    assert_eq!(generate("3", "5", &dir, &[]).status.code(), Some(0));
    let baseline = tmp.path().join("baseline.json");
    let run = |extra: &[&str]| {
        recovol()
            .arg("regress")
            .arg(&dir)
            .arg("--baseline")
            .arg(&baseline)
            .args(extra)
            .output()
            .unwrap()
    };
    let up = run(&["--update"]);
    assert_eq!(up.status.code(), Some(0), "{}", text(&up.stderr));
    let check = run(&[]);
    assert_eq!(
        check.status.code(),
        Some(0),
        "{}{}",
        text(&check.stdout),
        text(&check.stderr)
    );
    let b: serde_json::Value = serde_json::from_slice(&fs::read(&baseline).unwrap()).unwrap();
    let cases: Vec<&str> = b["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["config"].as_str().unwrap())
        .collect();
    assert_eq!(
        cases,
        [
            "machine-0001.toml",
            "machine-0002.toml",
            "machine-0003.toml"
        ]
    );
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cat");
    for (count, seed, flag) in [
        ("0", "1", "--count"),
        ("100001", "1", "--count"),
        ("ten", "1", "--count"),
        ("-3", "1", "--count"),
        ("2", "-1", "--seed"),
        ("2", "1.5", "--seed"),
    ] {
        let o = generate(count, seed, &out, &[]);
        assert_eq!(o.status.code(), Some(2), "--count {count} --seed {seed}");
        let err = text(&o.stderr);
        assert!(err.contains(flag), "--count {count} --seed {seed}: {err}");
        assert!(!out.exists(), "nothing is written on bad flags");
    }
    let o = recovol()
        .args(["catalogue", "generate", "--count", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--seed"));
    // --out a file.
    let file = tmp.path().join("file.toml");
    fs::write(&file, "x").unwrap();
    let o = generate("2", "1", &file, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("--out"), "{}", text(&o.stderr));
    assert_eq!(fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn a_folder_that_is_not_empty_needs_force_which_replaces_only_the_machines() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("cat");
    assert_eq!(generate("3", "9", &dir, &[]).status.code(), Some(0));
    fs::write(dir.join("notes.txt"), "kept").unwrap();
    let before = files(&dir);
    let o = generate("2", "10", &dir, &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = text(&o.stderr);
    assert!(err.contains("--out") && err.contains("--force"), "{err}");
    assert_eq!(files(&dir), before, "a refused run writes nothing");
    // An empty folder is fine without --force.
    let empty = tmp.path().join("empty");
    fs::create_dir(&empty).unwrap();
    assert_eq!(generate("2", "10", &empty, &[]).status.code(), Some(0));
    // --force: 2 machines of seed 10, machine-0003 of seed 9 removed, the notes kept.
    let o = generate("2", "10", &dir, &["--force"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let mut expected = files(&empty);
    expected.push(("notes.txt".into(), b"kept".to_vec()));
    expected.sort();
    assert_eq!(files(&dir), expected);
}

/// The machines the catalogue found failing, kept as regular configs (each file's header says
/// what failed and why).
#[test]
fn the_machines_found_failing_optimise_now() {
    for name in [
        "missed-stop-16mm-250.toml",
        "missed-stop-16mm-160.toml",
        "anderson-stall-32mm-400.toml",
        "anderson-stall-16mm-160.toml",
        "short-stroke-16mm-100-a.toml",
        "short-stroke-16mm-100-b.toml",
    ] {
        let path = Path::new("tests/catalogue").join(name);
        let o = recovol()
            .arg("optimize")
            .arg(&path)
            .arg("--json")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(0), "{name}: {}", text(&o.stderr));
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(r["within_tolerance"], true, "{name}");
        let x = r["x_stop_m"].as_f64().unwrap();
        let target = r["target_x_m"].as_f64().unwrap();
        assert!(
            (x - target).abs() <= r["tolerance_m"].as_f64().unwrap(),
            "{name}: {x}"
        );
        for l in r["limits"].as_array().unwrap() {
            assert!(l["margin"].as_f64().unwrap() >= -1e-9, "{name}: {l}");
        }
    }
}

/// The design whose steady state lies at the edge of a jump of the cycle map: Anderson does not
/// converge in its 100 cycles, plain iteration from the configured state does.
#[test]
fn a_steady_state_at_the_edge_of_a_jump_is_found() {
    let o = recovol()
        .arg("cycle")
        .arg("tests/catalogue/anderson-stall-32mm-400.toml")
        .args([
            "--set",
            "recovery.volume=323.3167528004467cm3",
            "--set",
            "recovery.switch_at=145.58293204248798mm",
            "--json",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["completed"], true);
    let cycles = r["cycles"].as_u64().unwrap();
    assert!((101..=200).contains(&cycles), "{cycles} cycles");
    let p = r["steady"]["precharge_pa"].as_f64().unwrap();
    assert!((p - 315_630.0).abs() < 50.0, "steady precharge {p} Pa");
    assert_eq!(r["steady"]["return_switch"]["reason"], "position");
}

/// A dwell at home shorter than the rod side's filling time: the best design alternates
/// between two cycles; optimize fails saying so and pointing at cycle.dwell_home.
#[test]
fn a_machine_that_never_settles_is_refused_with_a_clear_message() {
    let o = recovol()
        .arg("optimize")
        .arg("tests/catalogue/period-two-short-dwell.toml")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stdout));
    let err = text(&o.stderr);
    assert!(
        err.contains("no periodic steady state") && err.contains("cycle.dwell_home"),
        "{err}"
    );
    // With 0.5 s at home the cycle settles, and it optimises.
    let o = recovol()
        .arg("optimize")
        .arg("tests/catalogue/period-two-short-dwell.toml")
        .args(["--set", "cycle.dwell_home=0.5s"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
}
