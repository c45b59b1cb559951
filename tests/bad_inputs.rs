//! Every file of `tests/bad-inputs/` through every command that reads it: exit 2, a message
//! naming the key or row (as `manifest.tsv` says), no panic, nothing on stdout.

use std::path::Path;

use assert_cmd::Command;

const REFERENCE: &str = "configs/alur-1500.toml";
const DATA: &str = "tests/bad-inputs/good.csv";

fn manifest() -> Vec<(String, String)> {
    let text = std::fs::read_to_string("tests/bad-inputs/manifest.tsv").expect("manifest");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let (f, e) = l.split_once('\t').unwrap_or((l, ""));
            (f.to_string(), e.to_string())
        })
        .collect()
}

fn check(args: &[&str], expect: &str, what: &str) {
    let out = Command::cargo_bin("recovol")
        .unwrap()
        .args(args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{what}: {args:?} exit {:?}: {err}",
        out.status.code()
    );
    assert!(!err.contains("panicked"), "{what}: panic: {err}");
    assert!(err.contains("error"), "{what}: no error message: {err}");
    assert!(
        err.to_lowercase().contains(&expect.to_lowercase()),
        "{what}: {args:?}: message does not name `{expect}`: {err}"
    );
    assert!(
        out.stdout.is_empty(),
        "{what}: stdout not empty: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn corpus_is_large_enough_and_listed() {
    let m = manifest();
    assert!(m.len() >= 40, "{} files", m.len());
    for (f, _) in &m {
        assert!(
            Path::new("tests/bad-inputs").join(f).exists(),
            "{f} listed but missing"
        );
    }
}

#[test]
fn bad_configs_exit_2_naming_the_key() {
    for (file, expect) in manifest().iter().filter(|(f, _)| f.starts_with("config/")) {
        let path = format!("tests/bad-inputs/{file}");
        check(&["simulate", &path, "--json"], expect, file);
        check(&["optimize", &path, "--json"], expect, file);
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
            expect,
            file,
        );
    }
}

#[test]
fn bad_measurements_exit_2_naming_the_row_or_column() {
    for (file, expect) in manifest().iter().filter(|(f, _)| f.starts_with("csv/")) {
        let path = format!("tests/bad-inputs/{file}");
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
            expect,
            file,
        );
    }
}
