//! `recovol --version` names the version and the git commit the binary was built from
//! (`build.rs`): the commit of this checkout, or `unknown` where there is none.

use std::process::Command;

use crate::support::process;

/// A git command's output in this checkout, trimmed; None without git or a checkout.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Whether the package's folder is the top of a git checkout (what `build.rs` asks).
fn in_checkout() -> bool {
    git(&["rev-parse", "--show-toplevel"]).is_some_and(|top| {
        std::fs::canonicalize(top).ok() == std::fs::canonicalize(env!("CARGO_MANIFEST_DIR")).ok()
    })
}

#[test]
fn version_names_the_commit_it_was_built_from() {
    for flag in ["--version", "-V"] {
        let out = process().arg(flag).output().unwrap();
        assert!(out.status.success());
        let text = String::from_utf8(out.stdout).unwrap();
        let prefix = format!("recovol {} (commit ", env!("CARGO_PKG_VERSION"));
        let commit = text
            .strip_prefix(&prefix)
            .and_then(|t| t.strip_suffix(")\n"))
            .unwrap_or_else(|| panic!("{flag}: {text:?}"));
        if commit == "unknown" {
            assert!(!in_checkout(), "built in a git checkout, yet: {text:?}");
            continue;
        }
        let hash = commit.strip_suffix("-dirty").unwrap_or(commit);
        assert!(
            hash.len() >= 12 && hash.chars().all(|c| c.is_ascii_hexdigit()),
            "{text:?}"
        );
        // Built here: this checkout's HEAD (the build script reruns when HEAD moves).
        assert_eq!(
            Some(hash.to_string()),
            git(&["rev-parse", "--short=12", "HEAD"]),
            "{text:?}"
        );
    }
}
