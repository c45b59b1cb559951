//! The nightly workflow (`.github/workflows/nightly.yml`) run here as CI runs it: its jobs'
//! scripts (`.ci/nightly-plan`, `.ci/nightly-shard`, `.ci/nightly-merge`) on a catalogue of
//! three configs with a baseline of their own, with this build's binary (`RECOVOL`). The
//! shards merge into the unsharded run byte for byte, the Markdown summary names every config
//! and the verdict; a baseline value moved beyond its tolerance fails the merge (exit 1) and
//! is marked in the summary; a missing shard is bad input (exit 2), said in the summary.

use std::fs;
use std::path::{Path, PathBuf};

use assert_cmd::Command;

use crate::support::{code, recovol, text};

const CONFIGS: [&str; 3] = [
    "alur-1500.toml",
    "door-actuator-40.toml",
    "transfer-table-50.toml",
];

/// A script of `.ci/` with this build's binary.
fn script(name: &str) -> Command {
    let mut c = Command::new(Path::new(".ci").join(name));
    c.env("RECOVOL", env!("CARGO_BIN_EXE_recovol"));
    c
}

/// A temp folder with `catalogue/` (copies of the configs) and `baseline.json` made from them
/// by `regress --update`.
struct Catalogue {
    tmp: tempfile::TempDir,
    dir: PathBuf,
    baseline: PathBuf,
}

impl Catalogue {
    fn new() -> Catalogue {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("catalogue");
        fs::create_dir(&dir).unwrap();
        for n in CONFIGS {
            fs::copy(Path::new("configs").join(n), dir.join(n)).unwrap();
        }
        let baseline = tmp.path().join("baseline.json");
        let out = recovol()
            .arg("regress")
            .arg(&dir)
            .arg("--baseline")
            .arg(&baseline)
            .arg("--update")
            .output()
            .unwrap();
        assert_eq!(code(&out), 0, "{}", text(&out.stderr));
        Catalogue { tmp, dir, baseline }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.tmp.path().join(name)
    }

    /// The shard job for shard `i` of `n`, its output in `outdir`.
    fn shard(&self, i: usize, n: usize, outdir: &Path) -> std::process::Output {
        script("nightly-shard")
            .arg(i.to_string())
            .arg(n.to_string())
            .arg(&self.dir)
            .arg(&self.baseline)
            .arg(outdir.join(format!("shard-{i}.json")))
            .output()
            .unwrap()
    }

    /// Every shard job of `n`, each of which must pass (moved or not), then the merge job.
    fn nightly(&self, n: usize, outdir: &Path, summary: &Path) -> std::process::Output {
        for i in 1..=n {
            let out = self.shard(i, n, outdir);
            assert_eq!(code(&out), 0, "shard {i}/{n}: {}", text(&out.stderr));
        }
        script("nightly-merge")
            .arg(outdir)
            .arg(summary)
            .output()
            .unwrap()
    }

    /// The unsharded run's JSON (`regress --json`).
    fn unsharded(&self) -> Vec<u8> {
        recovol()
            .arg("regress")
            .arg(&self.dir)
            .arg("--baseline")
            .arg(&self.baseline)
            .arg("--json")
            .output()
            .unwrap()
            .stdout
    }

    /// Add `by` to `field` of `config`'s baseline entry.
    fn shift_baseline(&self, config: &str, field: &str, by: f64) {
        let mut v: serde_json::Value =
            serde_json::from_slice(&fs::read(&self.baseline).unwrap()).unwrap();
        let case = v["cases"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|c| c["config"] == config)
            .unwrap();
        let was = case[field].as_f64().unwrap();
        case[field] = (was + by).into();
        fs::write(&self.baseline, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    }
}

/// The configs a shard output holds.
fn configs_of(shard: &Path) -> Vec<String> {
    let v: serde_json::Value = serde_json::from_slice(&fs::read(shard).unwrap()).unwrap();
    v["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["config"].as_str().unwrap().to_string())
        .collect()
}

/// The Markdown table's cell of `config` in the column whose header starts with `column`.
fn cell(summary: &str, config: &str, column: &str) -> String {
    let cells = |line: &str| -> Vec<String> {
        line.trim()
            .trim_matches('|')
            .split(" | ")
            .map(|c| c.trim().to_string())
            .collect()
    };
    let mut rows = summary.lines().filter(|l| l.starts_with('|'));
    let head = cells(rows.next().expect("a table"));
    let k = head
        .iter()
        .position(|h| h.starts_with(column))
        .unwrap_or_else(|| panic!("no column {column}: {head:?}"));
    let row = rows
        .map(cells)
        .find(|r| r[0] == config)
        .unwrap_or_else(|| panic!("no row for {config}: {summary}"));
    row[k].clone()
}

#[test]
fn the_nightly_jobs_pass_then_fail_on_a_moved_field() {
    let cat = Catalogue::new();
    let plan = script("nightly-plan").arg("2").output().unwrap();
    assert_eq!(code(&plan), 0, "{}", text(&plan.stderr));
    assert_eq!(text(&plan.stdout), "[1,2]\n");

    // Within tolerance: the merge passes and equals the unsharded run.
    let outdir = cat.path("out");
    let summary_path = cat.path("summary.md");
    let out = cat.nightly(2, &outdir, &summary_path);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    let shards: Vec<Vec<String>> = (1..=2)
        .map(|i| configs_of(&outdir.join(format!("shard-{i}.json"))))
        .collect();
    assert!(shards.iter().all(|s| !s.is_empty()), "{shards:?}");
    assert_eq!(shards.concat().len(), CONFIGS.len(), "{shards:?}");
    assert_eq!(
        text(&fs::read(outdir.join("regress.json")).unwrap()),
        text(&cat.unsharded()),
        "the merged shards differ from the unsharded run"
    );
    let summary = fs::read_to_string(&summary_path).unwrap();
    assert!(
        summary.starts_with("## ✅ recovol regress: all 3 configs within tolerance\n"),
        "{summary}"
    );
    assert!(summary.contains("regress merge of 2 shards"), "{summary}");
    for c in CONFIGS {
        assert_eq!(cell(&summary, c, "status"), "ok", "{summary}");
    }
    // The job's log has the summary too.
    assert_eq!(text(&out.stdout), summary);

    // One baseline value beyond its tolerance (savings, 0.2 percentage points): the shards
    // still pass, the merge fails and marks that field only.
    cat.shift_baseline("alur-1500.toml", "savings", 0.01);
    let moved_dir = cat.path("out-moved");
    let moved_path = cat.path("summary-moved.md");
    let out = cat.nightly(2, &moved_dir, &moved_path);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    assert_eq!(
        text(&fs::read(moved_dir.join("regress.json")).unwrap()),
        text(&cat.unsharded())
    );
    let summary = fs::read_to_string(&moved_path).unwrap();
    assert!(
        summary.starts_with("## ❌ recovol regress: 1 moved of 3 configs\n"),
        "{summary}"
    );
    assert_eq!(cell(&summary, "alur-1500.toml", "status"), "**moved**");
    let savings = cell(&summary, "alur-1500.toml", "savings");
    assert!(
        savings.starts_with("⚠ **") && savings.contains("-1.00 pp, regressed"),
        "{savings}"
    );
    assert!(!cell(&summary, "alur-1500.toml", "air").contains('⚠'));
    for c in &CONFIGS[1..] {
        assert_eq!(cell(&summary, c, "status"), "ok", "{summary}");
        assert!(!cell(&summary, c, "savings").contains('⚠'), "{summary}");
    }

    // The unsharded `regress --format markdown` prints the same table (its line saying what
    // ran aside), with the same exit code; --json and --format are one choice.
    let regress = |extra: &[&str]| {
        recovol()
            .arg("regress")
            .arg(&cat.dir)
            .arg("--baseline")
            .arg(&cat.baseline)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = regress(&["--format", "markdown"]);
    assert_eq!(code(&out), 1, "{}", text(&out.stderr));
    let rows = |md: &str| -> Vec<String> {
        md.lines()
            .filter(|l| l.starts_with('|') || l.starts_with("## "))
            .map(str::to_string)
            .collect()
    };
    assert_eq!(rows(&text(&out.stdout)), rows(&summary));
    let out = regress(&["--json", "--format", "markdown"]);
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("cannot be used with"));
}

#[test]
fn a_missing_shard_fails_the_merge_and_the_summary_says_why() {
    let cat = Catalogue::new();
    let outdir = cat.path("out");
    let summary_path = cat.path("summary.md");
    // No shard output at all.
    fs::create_dir(&outdir).unwrap();
    let out = script("nightly-merge")
        .arg(&outdir)
        .arg(&summary_path)
        .output()
        .unwrap();
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
    let summary = fs::read_to_string(&summary_path).unwrap();
    assert!(summary.contains("no shard outputs"), "{summary}");

    // One of two.
    let out = cat.shard(1, 2, &outdir);
    assert_eq!(code(&out), 0, "{}", text(&out.stderr));
    let out = script("nightly-merge")
        .arg(&outdir)
        .arg(&summary_path)
        .output()
        .unwrap();
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
    let summary = fs::read_to_string(&summary_path).unwrap();
    assert!(
        summary.contains("the merge failed") && summary.contains("shard output missing for 2/2"),
        "{summary}"
    );
    assert!(!outdir.join("regress.json").exists());
}

#[test]
fn the_scripts_refuse_bad_input_with_exit_2() {
    for bad in ["0", "257", "eight", ""] {
        let out = script("nightly-plan").arg(bad).output().unwrap();
        assert_eq!(code(&out), 2, "{bad:?}");
        assert!(text(&out.stderr).contains("number of shards"), "{bad:?}");
    }
    let out = script("nightly-plan").arg("3").output().unwrap();
    assert_eq!(text(&out.stdout), "[1,2,3]\n");
    // A baseline that is not there: recovol's exit 2 and message, no shard output.
    let tmp = tempfile::tempdir().unwrap();
    let shard = tmp.path().join("shard-1.json");
    let out = script("nightly-shard")
        .args(["1", "2", "configs"])
        .arg(tmp.path().join("no-baseline.json"))
        .arg(&shard)
        .output()
        .unwrap();
    assert_eq!(code(&out), 2, "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("cannot read the baseline"));
    assert!(!shard.exists());
    // No binary where RECOVOL says.
    let out = script("nightly-shard")
        .env("RECOVOL", tmp.path().join("no-recovol"))
        .args(["1", "2", "configs", "configs/baseline.json"])
        .arg(&shard)
        .output()
        .unwrap();
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("no recovol binary"));
    let out = script("nightly-shard").arg("1").output().unwrap();
    assert_eq!(code(&out), 2);
    assert!(text(&out.stderr).contains("usage"));
}

/// What this file runs is what the workflow's jobs run: the same scripts with the same
/// arguments, the shard artifacts named as the merge job downloads them.
#[test]
fn the_workflows_run_these_scripts() {
    let nightly = fs::read_to_string(".github/workflows/nightly.yml").unwrap();
    for line in [
        r#"run: echo "shards=$(.ci/nightly-plan "$SHARDS")" >>"$GITHUB_OUTPUT""#,
        r#"shard: ${{ fromJSON(needs.plan.outputs.shards) }}"#,
        r#"run: .ci/nightly-shard "$SHARD" "$SHARDS" "$CATALOGUE" "$BASELINE" "out/shard-$SHARD.json""#,
        "name: shard-${{ matrix.shard }}",
        "path: out/shard-${{ matrix.shard }}.json",
        "pattern: shard-*",
        "merge-multiple: true",
        r#"run: .ci/nightly-merge out "$GITHUB_STEP_SUMMARY""#,
    ] {
        assert!(
            nightly
                .lines()
                .any(|l| l.trim().trim_start_matches("- ") == line),
            "nightly.yml has no `{line}`"
        );
    }
    let ci = fs::read_to_string(".github/workflows/ci.yml").unwrap();
    assert!(ci.lines().any(|l| l.trim() == "- run: .ci/run"), "{ci}");
    let run = fs::read_to_string(".ci/run").unwrap();
    assert!(run.lines().any(|l| l == ".ci/actionlint"), "{run}");
}
