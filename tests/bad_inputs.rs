//! Every file of `tests/bad-inputs/` through every command that reads it: exit 2, a message
//! naming the key or row (as `manifest.tsv` says), no panic, nothing on stdout, nothing
//! written. The expected words are looked for in the message with the file's path taken out
//! (the path names the file, so `stroke` or `empty` would otherwise match the path itself).

use std::path::Path;

use crate::support::{recovol, REFERENCE};

const DATA: &str = "tests/bad-inputs/good.csv";

/// (file, expected word) for every line of the manifest. A line that is not a comment, blank
/// or `file<TAB>word` fails: a lost tab must not turn into "match anything".
fn manifest() -> Vec<(String, String)> {
    let text = std::fs::read_to_string("tests/bad-inputs/manifest.tsv").expect("manifest");
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .map(|(i, l)| {
            let (f, e) = l
                .split_once('\t')
                .unwrap_or_else(|| panic!("manifest line {}: no tab in {l:?}", i + 1));
            assert!(
                !f.is_empty() && !e.trim().is_empty() && !e.contains('\t'),
                "manifest line {}: want `file<TAB>word`, got {l:?}",
                i + 1
            );
            (f.to_string(), e.to_string())
        })
        .collect()
}

/// Runs `args`, expects a bad-input failure whose message (with every path in `paths` removed)
/// names `expect`; returns the message.
fn check(args: &[&str], paths: &[&str], expect: &str, what: &str) -> String {
    let out = recovol().args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{what}: {args:?} exit {:?}: {err}",
        out.status.code()
    );
    assert!(!err.contains("panicked"), "{what}: panic: {err}");
    let mut message = err.clone();
    for p in paths {
        let abs = std::fs::canonicalize(p).map(|a| a.display().to_string());
        if let Ok(abs) = abs {
            message = message.replace(&abs, "<path>");
        }
        message = message.replace(p, "<path>");
    }
    assert!(message.contains("error"), "{what}: no error message: {err}");
    assert!(
        message.to_lowercase().contains(&expect.to_lowercase()),
        "{what}: {args:?}: message (path removed) does not name `{expect}`: {message}"
    );
    assert!(
        out.stdout.is_empty(),
        "{what}: stdout not empty: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    message
}

#[test]
fn corpus_is_large_enough_and_listed() {
    let m = manifest();
    assert!(m.len() >= 40, "{} files", m.len());
    for (f, _) in &m {
        assert!(
            Path::new("tests/bad-inputs").join(f).is_file(),
            "{f} listed but missing"
        );
    }
    // And every file of the corpus is listed.
    for sub in ["config", "csv"] {
        for e in std::fs::read_dir(Path::new("tests/bad-inputs").join(sub)).unwrap() {
            let name = format!("{sub}/{}", e.unwrap().file_name().to_string_lossy());
            assert!(
                m.iter().any(|(f, _)| *f == name),
                "{name} not in the manifest"
            );
        }
    }
}

#[test]
fn bad_configs_exit_2_naming_the_key() {
    for (file, expect) in manifest().iter().filter(|(f, _)| f.starts_with("config/")) {
        let path = format!("tests/bad-inputs/{file}");
        let p = [path.as_str()];
        check(&["simulate", &path, "--json"], &p, expect, file);
        check(&["cycle", &path, "--json"], &p, expect, file);
        check(&["optimize", &path, "--json"], &p, expect, file);
        check(
            &[
                "calibrate",
                &path,
                "--data",
                DATA,
                "--fit",
                "machine.dry_friction",
                "--json",
            ],
            &p,
            expect,
            file,
        );
        check(
            &[
                "map",
                &path,
                "--precharge",
                "100kPa..700kPa:2",
                "--volume",
                "10cm3..200cm3:2",
                "--json",
            ],
            &p,
            expect,
            file,
        );
    }
}

/// `report` and `regress` on every bad config: exit 2 naming the key, and nothing written
/// (the report's output folder and the baseline's stay empty).
#[test]
fn bad_configs_write_no_report_and_no_baseline() {
    for (file, expect) in manifest().iter().filter(|(f, _)| f.starts_with("config/")) {
        let path = format!("tests/bad-inputs/{file}");
        let out = tempfile::tempdir().unwrap();
        let html = out.path().join("report.html");
        let json = out.path().join("report.json");
        check(
            &[
                "report",
                &path,
                "--out",
                html.to_str().unwrap(),
                "--json",
                json.to_str().unwrap(),
            ],
            &[path.as_str()],
            expect,
            file,
        );
        let left: Vec<_> = std::fs::read_dir(out.path()).unwrap().collect();
        assert!(left.is_empty(), "{file}: report wrote {left:?}");

        let dir = tempfile::tempdir().unwrap();
        let configs = dir.path().join("configs");
        std::fs::create_dir(&configs).unwrap();
        let name = Path::new(file).file_name().unwrap();
        let copy = configs.join(name);
        std::fs::copy(&path, &copy).unwrap();
        let baseline = dir.path().join("baseline.json");
        check(
            &[
                "regress",
                configs.to_str().unwrap(),
                "--baseline",
                baseline.to_str().unwrap(),
                "--update",
            ],
            &[copy.to_str().unwrap()],
            expect,
            file,
        );
        assert!(!baseline.exists(), "{file}: regress wrote a baseline");
    }
}

#[test]
fn bad_measurements_exit_2_naming_the_row_or_column() {
    for (file, expect) in manifest().iter().filter(|(f, _)| f.starts_with("csv/")) {
        let path = format!("tests/bad-inputs/{file}");
        let p = [path.as_str()];
        check(
            &[
                "calibrate",
                REFERENCE,
                "--data",
                &path,
                "--fit",
                "machine.dry_friction",
                "--json",
            ],
            &p,
            expect,
            file,
        );
        check(
            &[
                "adequacy",
                "--data",
                &path,
                "--model-column",
                "x_theory",
                "--params",
                "0",
                "--json",
            ],
            &p,
            expect,
            file,
        );
    }
}

/// Exit 1 is a run that failed on good input (README "Exit codes"): a step budget too small for
/// the stroke. The message says what ran out and what to change; stdout is empty and no
/// trajectory file is written.
#[test]
fn a_failed_run_exits_1_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("trajectory.csv");
    let out = recovol()
        .args([
            "simulate",
            REFERENCE,
            "--set",
            "solver.max_steps=5",
            "--json",
        ])
        .arg("--trajectory")
        .arg(&csv)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for word in ["step budget", "5 steps", "solver.max_steps"] {
        assert!(err.contains(word), "`{word}` not in: {err}");
    }
    assert!(out.stdout.is_empty(), "stdout: {:?}", out.stdout);
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "wrote {left:?}");
}
