//! `recovol regress` as the nightly job runs it, on copies of `configs/` in a temp dir: an
//! unchanged run passes, a perturbed config fails naming what moved (the steady cycle's
//! figures), `--update` is deterministic, shards merge into the unsharded run byte for byte,
//! a baseline judged otherwise or of an older format is refused, bad input exits 2.
//!
//! The configs are those of the catalogue that optimise under the cycle (alur-1500 and
//! transfer-table-50) and variants of them written here.

use std::fs;
use std::path::{Path, PathBuf};

use predicates::prelude::*;

use crate::schema::validate;

use crate::support::{code, recovol, text};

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

/// Replace one line of a config (the line must be there).
fn edit(path: &Path, from: &str, to: &str) {
    let s = fs::read_to_string(path).unwrap();
    assert!(s.contains(from), "{} has no {from:?}", path.display());
    fs::write(path, s.replacen(from, to, 1)).unwrap();
}

/// A copy of the reference config with one line replaced, as `dir/name`.
fn variant(dir: &Path, name: &str, from: &str, to: &str) {
    let path = dir.join(name);
    fs::copy("configs/alur-1500.toml", &path).unwrap();
    edit(&path, from, to);
}

const TWO: [&str; 2] = ["alur-1500.toml", "transfer-table-50.toml"];

/// 20 N more dry friction on the pallet carrier: a later switch, less savings per cycle, more
/// air, a lower steady precharge, a longer cycle.
fn perturb(dir: &Path) {
    edit(
        &dir.join("transfer-table-50.toml"),
        "dry_friction = \"80 N\"",
        "dry_friction = \"100 N\"",
    );
}

/// The moved fields of a case of `regress --json`.
fn moved_fields(case: &serde_json::Value) -> Vec<String> {
    case["moved"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["field"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn update_then_regress_passes_and_the_baseline_is_deterministic() {
    let (tmp, dir) = configs(&TWO);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("baseline updated"));
    let first = fs::read(&b).unwrap();

    // Unchanged: exit 0, every case ok; the table says what the savings are.
    let out = regress(&dir, &b, &[]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("2 configs: 2 ok"));
    assert!(
        text(&out.stdout)
            .contains("judged by the steady cycle: savings and air_kg per steady cycle"),
        "{}",
        text(&out.stdout)
    );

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
    validate("regress-baseline", &first);
    let s = text(&first);
    assert!(!s.contains("wall_time"));
    let alur = s.find("alur-1500.toml").unwrap();
    let transfer = s.find("transfer-table-50.toml").unwrap();
    assert!(alur < transfer);
    let v: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(v["format"], "recovol-regress-baseline/2");
    assert_eq!(v["judged_by"], "cycle");
    for key in [
        "savings",
        "air_rel",
        "x_stop_m",
        "precharge_rel",
        "volume_rel",
        "switch_at_m",
        "simulations_rel",
        "steady_precharge_rel",
        "cycle_time_s",
    ] {
        assert!(v["tolerances"][key].is_number(), "tolerance {key}");
    }
    for case in v["cases"].as_array().unwrap() {
        for key in [
            "savings",
            "air_kg",
            "x_stop_m",
            "precharge_pa",
            "volume_m3",
            "switch_at_m",
            "simulations",
            "steady_precharge_pa",
            "cycle_time_s",
        ] {
            assert!(case[key].is_number(), "baseline field {key}: {case}");
        }
        // The cycle's figures, not the stroke's: the steady precharge is what the brake left
        // (above the ambient), the savings those of a cycle, below the stroke-only ones.
        assert!(
            case["steady_precharge_pa"].as_f64().unwrap() > 150e3,
            "{case}"
        );
        let savings = case["savings"].as_f64().unwrap();
        assert!((0.2..0.8).contains(&savings), "{case}");
    }

    // Judged by one stroke, the same configs save more (the return is not counted) and have
    // no cycle figures.
    let bs = tmp.path().join("baseline-stroke.json");
    let out = regress(&dir, &bs, &["--update", "--stroke-only"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("judged by one stroke (--stroke-only)"));
    let w: serde_json::Value = serde_json::from_slice(&fs::read(&bs).unwrap()).unwrap();
    assert_eq!(w["judged_by"], "stroke");
    for (c, s) in v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .zip(w["cases"].as_array().unwrap())
    {
        assert!(
            s["steady_precharge_pa"].is_null() && s["cycle_time_s"].is_null(),
            "{s}"
        );
        assert!(s["savings"].as_f64().unwrap() > c["savings"].as_f64().unwrap());
    }
    validate("regress-baseline", &fs::read(&bs).unwrap());
    let out = regress(&dir, &bs, &["--stroke-only", "--json"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    validate("regress", &out.stdout);
}

/// A baseline written before the JSON carried `schema_version` and `recovol_version` (the same
/// fields otherwise) is read as it is; one of a newer schema version is refused, naming the
/// recovol that wrote it.
#[test]
fn a_baseline_without_the_envelope_reads_and_a_newer_one_is_refused() {
    let (tmp, dir) = configs(&TWO[..1]);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    let written = text(&fs::read(&b).unwrap());
    let version = recovol_report::json::SCHEMA_VERSION;
    let head = format!(
        "{{\n  \"schema_version\": {version},\n  \"recovol_version\": \"{}\",\n",
        env!("CARGO_PKG_VERSION")
    );
    assert!(written.starts_with(&head), "{written}");
    let old = tmp.path().join("old.json");
    fs::write(&old, written.replacen(&head, "{\n", 1)).unwrap();
    let out = regress(&dir, &old, &[]);
    assert_eq!(code(&out), 0, "{}{}", text(&out.stdout), text(&out.stderr));
    assert!(
        text(&out.stdout).contains("1 configs: 1 ok"),
        "{}",
        text(&out.stdout)
    );
    // --update rewrites it with the envelope, the rest the same bytes.
    let out = regress(&dir, &old, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert_eq!(text(&fs::read(&old).unwrap()), written);

    let newer = tmp.path().join("newer.json");
    let future = written
        .replacen(
            &format!("\"schema_version\": {version},"),
            &format!("\"schema_version\": {},", version + 5),
            1,
        )
        .replacen(env!("CARGO_PKG_VERSION"), "9.9.9", 1);
    fs::write(&newer, future).unwrap();
    let out = regress(&dir, &newer, &[]);
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
    let e = text(&out.stderr);
    assert!(
        e.contains(&format!("schema_version {} is newer", version + 5))
            && e.contains("9.9.9")
            && e.contains("newer.json"),
        "{e}"
    );
    // Nor does --update overwrite it: a newer recovol's file is not this one's to replace.
    let out = regress(&dir, &newer, &["--update"]);
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
}

#[test]
fn a_perturbed_config_fails_naming_the_moved_field() {
    let (tmp, dir) = configs(&TWO);
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));

    perturb(&dir);
    let out = regress(&dir, &b, &[]);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let table = text(&out.stdout);
    let line = table
        .lines()
        .find(|l| l.starts_with("transfer-table-50.toml"))
        .unwrap();
    assert!(line.contains("moved"), "{table}");
    // The cycle's figures moved: its savings and air, its precharge and its time.
    for moved in [
        "savings (regressed)",
        "air_kg (regressed)",
        "steady_precharge_pa (changed)",
        "cycle_time_s (changed)",
        "switch_at_m (changed)",
    ] {
        assert!(table.contains(moved), "{moved}: {table}");
    }
    assert!(table.contains(" kPa") && table.contains(" g"), "{table}");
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
    assert_eq!(v["judged_by"], "cycle");
    let case = &v["cases"][1];
    assert_eq!(case["config"], "transfer-table-50.toml");
    assert_eq!(case["status"], "moved");
    let fields = moved_fields(case);
    for f in ["savings", "air_kg", "steady_precharge_pa", "cycle_time_s"] {
        assert!(fields.iter().any(|g| g == f), "{f}: {fields:?}");
    }
    // The compared savings are the steady cycle's.
    let savings = case["moved"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["field"] == "savings")
        .unwrap();
    assert_eq!(savings["baseline"], case["baseline"]["savings"]);
    assert!(savings["change"].as_f64().unwrap() < 0.0);

    // A tolerance wide enough (from the flags) lets it pass.
    let wide = [
        "--tol-savings",
        "5%",
        "--tol-air",
        "10%",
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
        "--tol-steady-precharge",
        "10%",
    ];
    // All but the cycle time's: that one still moved.
    let out = regress(
        &dir,
        &b,
        &["--json"].iter().chain(&wide).copied().collect::<Vec<_>>(),
    );
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(moved_fields(&v["cases"][1]), ["cycle_time_s"]);
    let out = regress(
        &dir,
        &b,
        &wide
            .iter()
            .chain(&["--tol-cycle-time", "0.2s"])
            .copied()
            .collect::<Vec<_>>(),
    );
    assert_eq!(code(&out), 0, "{}{}", text(&out.stdout), text(&out.stderr));
}

#[test]
fn shards_merge_into_the_unsharded_run_byte_for_byte() {
    let (tmp, dir) = configs(&TWO);
    variant(
        &dir,
        "alur-30kg.toml",
        "mass = \"34 kg\"",
        "mass = \"30 kg\"",
    );
    let b = tmp.path().join("baseline.json");
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    // One moved, one missing, one new: every status goes through the shards.
    perturb(&dir);
    fs::remove_file(dir.join("alur-30kg.toml")).unwrap();
    variant(
        &dir,
        "alur-380mm.toml",
        "target_x = \"0.40 m\"",
        "target_x = \"0.38 m\"",
    );

    let all = tmp.path().join("all.json");
    let out = regress(&dir, &b, &["--out", all.to_str().unwrap()]);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let table = text(&out.stdout);
    for (name, status) in [
        ("alur-1500.toml", "ok"),
        ("alur-30kg.toml", "missing"),
        ("transfer-table-50.toml", "moved"),
        ("alur-380mm.toml", "new"),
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
        validate("regress", &fs::read(&s).unwrap());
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
    validate("regress", &fs::read(&merged).unwrap());
    validate("regress-baseline", &fs::read(&rebased).unwrap());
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

    // Nor does it join shards judged otherwise than each other.
    let stroke = tmp.path().join("shard-1-stroke.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&shards[0]).unwrap()).unwrap();
    assert_eq!(v["judged_by"], "cycle");
    v["judged_by"] = "stroke".into();
    fs::write(&stroke, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    recovol()
        .args(["regress", "merge"])
        .arg(&stroke)
        .args(&shards[1..])
        .arg("--out")
        .arg(tmp.path().join("mixed.json"))
        .assert()
        .code(2)
        .stderr(predicate::str::contains("one stroke"))
        .stderr(predicate::str::contains("the steady cycle"));
}

#[test]
fn a_baseline_judged_otherwise_is_refused_naming_both() {
    let (tmp, dir) = configs(&TWO);
    let cycle = tmp.path().join("cycle.json");
    let stroke = tmp.path().join("stroke.json");
    assert_eq!(code(&regress(&dir, &cycle, &["--update"])), 0);
    assert_eq!(
        code(&regress(&dir, &stroke, &["--update", "--stroke-only"])),
        0
    );
    for (baseline, extra) in [(&cycle, &["--stroke-only"][..]), (&stroke, &[][..])] {
        let out = regress(&dir, baseline, extra);
        assert_eq!(code(&out), 2, "{extra:?}: {}", text(&out.stderr));
        let e = text(&out.stderr);
        assert!(
            e.contains("judged by the steady cycle") && e.contains("judged by one stroke"),
            "{e}"
        );
        assert!(e.contains("--stroke-only") && e.contains("--update"), "{e}");
        // A shard is refused alike, and writes nothing.
        let shard = tmp.path().join("shard.json");
        let out = regress(
            &dir,
            baseline,
            &extra
                .iter()
                .chain(&["--shard", "1/2", "--out", shard.to_str().unwrap()])
                .copied()
                .collect::<Vec<_>>(),
        );
        assert_eq!(code(&out), 2, "{}", text(&out.stderr));
        assert!(!shard.exists());
    }
    // --update replaces it, judged as asked, and says so.
    let out = regress(&dir, &cycle, &["--update", "--stroke-only"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("replaces it"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(fs::read(&cycle).unwrap(), fs::read(&stroke).unwrap());
}

/// The baseline of the stroke-only format (/1) as it was committed before the cycle.
const OLD_BASELINE: &str = r#"{
  "format": "recovol-regress-baseline/1",
  "tolerances": {
    "savings": 0.003,
    "x_stop_m": 0.0002,
    "precharge_rel": 0.01,
    "volume_rel": 0.01,
    "switch_at_m": 0.0005,
    "simulations_rel": 0.1
  },
  "cases": [
    {
      "config": "alur-1500.toml",
      "savings": 0.5359871060593886,
      "x_stop_m": 0.3999991502755416,
      "precharge_pa": 101325.99681428788,
      "volume_m3": 0.00003083123953609172,
      "switch_at_m": 0.14408888099476028,
      "simulations": 929
    }
  ]
}
"#;

#[test]
fn an_old_format_baseline_is_refused_with_the_words() {
    let (tmp, dir) = configs(&["alur-1500.toml"]);
    let b = tmp.path().join("baseline.json");
    fs::write(&b, OLD_BASELINE).unwrap();
    for extra in [&[][..], &["--stroke-only"][..]] {
        let out = regress(&dir, &b, extra);
        assert_eq!(code(&out), 2, "{}", text(&out.stderr));
        let e = text(&out.stderr);
        assert!(e.contains("recovol-regress-baseline/1"), "{e}");
        assert!(e.contains("older baseline format"), "{e}");
        assert!(e.contains("regress") && e.contains("--update"), "{e}");
        assert!(e.contains(b.to_str().unwrap()), "{e}");
    }
    assert_eq!(fs::read_to_string(&b).unwrap(), OLD_BASELINE);
    // --update rewrites it in the current format, keeping its tolerances.
    let out = regress(&dir, &b, &["--update"]);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("older format"),
        "{}",
        text(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&fs::read(&b).unwrap()).unwrap();
    assert_eq!(v["format"], "recovol-regress-baseline/2");
    assert_eq!(v["judged_by"], "cycle");
    assert_eq!(v["tolerances"]["savings"], 0.003);
    assert_eq!(code(&regress(&dir, &b, &[])), 0);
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
        (&["--tol-cycle-time", "-5ms"][..], "is negative"),
        (&["--tol-cycle-time", "3mm"][..], "a duration"),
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
