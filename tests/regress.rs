//! `recovol regress` as the nightly job runs it, on copies of `configs/` in a temp dir: an
//! unchanged run passes, a perturbed config fails naming what moved, `--update` is
//! deterministic, shards merge into the unsharded run byte for byte, bad input exits 2.

use std::fs;
use std::path::{Path, PathBuf};

use assert_cmd::Command;
use predicates::prelude::*;

fn recovol() -> Command {
    Command::cargo_bin("recovol").expect("binary built")
}

/// A temp folder `configs/` with copies of the named configs of the repository.
fn configs(names: &[&str]) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("configs");
    fs::create_dir(&dir).unwrap();
    for n in names {
        fs::copy(Path::new("configs").join(n), dir.join(n)).unwrap();
    }
    (tmp, dir)
}

fn regress(dir: &Path, baseline: &Path, extra: &[&str]) -> std::process::Output {
    recovol()
        .arg("regress")
        .arg(dir)
        .arg("--baseline")
        .arg(baseline)
        .args(extra)
        .output()
        .unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn code(out: &std::process::Output) -> i32 {
    out.status.code().unwrap()
}

/// Replace one line of a config (the line must be there).
fn edit(path: &Path, from: &str, to: &str) {
    let s = fs::read_to_string(path).unwrap();
    assert!(s.contains(from), "{} has no {from:?}", path.display());
    fs::write(path, s.replacen(from, to, 1)).unwrap();
}

#[test]
fn update_then_regress_passes_and_the_baseline_is_deterministic() {
    let (tmp, dir) = configs(&["alur-1500.toml", "pick-place-25.toml"]);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("baseline updated"));
    let first = fs::read(&b).unwrap();

    // Unchanged: exit 0, every case ok.
    let out = regress(&dir, &b, &[]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("2 configs: 2 ok"));

    // The same inputs give the same bytes, on one thread too; sorted, no wall time.
    let b1 = tmp.path().join("baseline-1.json");
    let out = recovol()
        .env("RAYON_NUM_THREADS", "1")
        .arg("regress")
        .arg(&dir)
        .arg("--baseline")
        .arg(&b1)
        .arg("--update")
        .output()
        .unwrap();
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert_eq!(fs::read(&b1).unwrap(), first);
    let s = text(&first);
    assert!(!s.contains("wall_time"));
    let alur = s.find("alur-1500.toml").unwrap();
    let pick = s.find("pick-place-25.toml").unwrap();
    assert!(alur < pick);
    let v: serde_json::Value = serde_json::from_slice(&first).unwrap();
    for key in [
        "savings",
        "x_stop_m",
        "precharge_rel",
        "volume_rel",
        "switch_at_m",
        "simulations_rel",
    ] {
        assert!(v["tolerances"][key].is_number(), "tolerance {key}");
    }
    for key in [
        "savings",
        "x_stop_m",
        "precharge_pa",
        "volume_m3",
        "switch_at_m",
        "simulations",
    ] {
        assert!(v["cases"][0][key].is_number(), "baseline field {key}");
    }
}

#[test]
fn a_perturbed_config_fails_naming_the_moved_field() {
    let (tmp, dir) = configs(&["alur-1500.toml", "pick-place-25.toml"]);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));

    // 10 N more dry friction on the slide: a later switch, a bigger volume, less savings.
    edit(
        &dir.join("pick-place-25.toml"),
        "dry_friction = \"15 N\"",
        "dry_friction = \"25 N\"",
    );
    let out = regress(&dir, &b, &[]);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let table = text(&out.stdout);
    let line = table
        .lines()
        .find(|l| l.starts_with("pick-place-25.toml"))
        .unwrap();
    assert!(line.contains("moved"), "{table}");
    assert!(table.contains("savings (regressed)"), "{table}");
    assert!(table.contains("switch_at_m (changed)"), "{table}");
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("alur-1500.toml") && l.contains("ok")),
        "{table}"
    );
    assert!(text(&out.stderr).contains("--update"));

    // The JSON says the same.
    let out = regress(&dir, &b, &["--json"]);
    assert_eq!(code(&out), 1);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let case = &v["cases"][1];
    assert_eq!(case["config"], "pick-place-25.toml");
    assert_eq!(case["status"], "moved");
    let fields: Vec<&str> = case["moved"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["field"].as_str().unwrap())
        .collect();
    assert!(
        fields.contains(&"savings") && fields.contains(&"switch_at_m"),
        "{fields:?}"
    );

    // A tolerance wide enough (from the flags) lets it pass.
    let out = regress(
        &dir,
        &b,
        &[
            "--tol-savings",
            "5%",
            "--tol-volume",
            "50%",
            "--tol-switch-at",
            "10mm",
            "--tol-simulations",
            "50%",
            "--tol-precharge",
            "50%",
            "--tol-x-stop",
            "1mm",
        ],
    );
    assert_eq!(code(&out), 0, "{}{}", text(&out.stdout), text(&out.stderr));
}

#[test]
fn shards_merge_into_the_unsharded_run_byte_for_byte() {
    let (tmp, dir) = configs(&[
        "alur-1500.toml",
        "pick-place-25.toml",
        "door-actuator-40.toml",
    ]);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    // One moved, one missing, one new: every status goes through the shards.
    edit(
        &dir.join("pick-place-25.toml"),
        "dry_friction = \"15 N\"",
        "dry_friction = \"25 N\"",
    );
    fs::remove_file(dir.join("door-actuator-40.toml")).unwrap();
    fs::copy(
        Path::new("configs/transfer-table-50.toml"),
        dir.join("transfer-table-50.toml"),
    )
    .unwrap();

    let all = tmp.path().join("all.json");
    let out = regress(&dir, &b, &["--out", all.to_str().unwrap()]);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let table = text(&out.stdout);
    for (name, status) in [
        ("alur-1500.toml", "ok"),
        ("door-actuator-40.toml", "missing"),
        ("pick-place-25.toml", "moved"),
        ("transfer-table-50.toml", "new"),
    ] {
        assert!(
            table
                .lines()
                .any(|l| l.starts_with(name) && l.contains(status)),
            "{name} {status}: {table}"
        );
    }

    let n = 3;
    let mut shards = Vec::new();
    for i in 1..=n {
        let s = tmp.path().join(format!("shard-{i}.json"));
        let out = regress(
            &dir,
            &b,
            &["--shard", &format!("{i}/{n}"), "--out", s.to_str().unwrap()],
        );
        assert!([0, 1].contains(&code(&out)), "{}", text(&out.stderr));
        shards.push(s);
    }
    let merged = tmp.path().join("merged.json");
    let rebased = tmp.path().join("rebased.json");
    let out = recovol()
        .args(["regress", "merge"])
        .args(shards.iter().rev())
        .arg("--out")
        .arg(&merged)
        .arg("--update-baseline")
        .arg(&rebased)
        .output()
        .unwrap();
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert_eq!(
        fs::read(&merged).unwrap(),
        fs::read(&all).unwrap(),
        "merged shards differ from the unsharded run"
    );
    // The baseline from the merged shards is the one `--update` writes.
    let updated = tmp.path().join("updated.json");
    fs::copy(&b, &updated).unwrap();
    let out = regress(&dir, &updated, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert_eq!(fs::read(&rebased).unwrap(), fs::read(&updated).unwrap());

    // Without every shard, merge refuses.
    recovol()
        .args(["regress", "merge"])
        .arg(&shards[0])
        .arg("--out")
        .arg(tmp.path().join("partial.json"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("merge needs every shard"));
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let (tmp, dir) = configs(&["alur-1500.toml"]);
    let missing = tmp.path().join("no-such-baseline.json");

    // No baseline (and no --update).
    let out = regress(&dir, &missing, &[]);
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("cannot read the baseline"));
    assert!(text(&out.stderr).contains("--update"));

    // An empty folder.
    let empty = tmp.path().join("empty");
    fs::create_dir(&empty).unwrap();
    let out = regress(&empty, &missing, &["--update"]);
    assert_eq!(code(&out), 2);
    assert!(
        text(&out.stderr).contains("has no *.toml configs"),
        "{}",
        text(&out.stderr)
    );

    // A folder that is not there.
    let out = regress(&tmp.path().join("nope"), &missing, &["--update"]);
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("cannot read the configs folder"));

    // A baseline that is not one.
    let junk = tmp.path().join("junk.json");
    fs::write(&junk, "{\"cases\": 3}").unwrap();
    let out = regress(&dir, &junk, &[]);
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("not a valid baseline file"));

    // A config without [design].
    let nodesign = tmp.path().join("nodesign");
    fs::create_dir(&nodesign).unwrap();
    let s = fs::read_to_string(dir.join("alur-1500.toml")).unwrap();
    let cut = s.find("[design]").unwrap();
    fs::write(nodesign.join("plain.toml"), &s[..cut]).unwrap();
    let out = regress(&nodesign, &missing, &["--update"]);
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("plain.toml"));
    assert!(text(&out.stderr).contains("[design]"));

    // Bad shards and tolerances.
    for (extra, says) in [
        (&["--shard", "0/2", "--out", "x.json"][..], "1 <= I <= N"),
        (&["--shard", "1/2"][..], "--out"),
        (&["--tol-savings=-1"][..], "a tolerance"),
        (&["--tol-x-stop", "2kg"][..], "--tol-x-stop"),
    ] {
        let out = regress(&dir, &missing, extra);
        assert_eq!(code(&out), 2, "{extra:?}");
        assert!(
            text(&out.stderr).contains(says),
            "{extra:?}: {}",
            text(&out.stderr)
        );
    }

    // merge of something that is not a shard output.
    let out = recovol()
        .args(["regress", "merge"])
        .arg(&junk)
        .arg("--out")
        .arg(tmp.path().join("m.json"))
        .output()
        .unwrap();
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("not a recovol regress output"));
}
