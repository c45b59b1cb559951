//! What every test module of the CLI needs: the built `recovol`, run from the repository root,
//! its success asserted (the command line and its stderr in the message), its stdout as bytes,
//! text or JSON. One copy here instead of one per module.

use std::path::PathBuf;
use std::process::Output;

use assert_cmd::Command;
use serde_json::Value;

/// The reference machine (the paper's Alur-1500 rotary table).
pub const REFERENCE: &str = "configs/alur-1500.toml";

/// The repository root: relative paths in the arguments and the outputs are from here.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `recovol`, run from the repository root, for its arguments to be added.
pub fn recovol() -> Command {
    let mut cmd = Command::cargo_bin("recovol").expect("binary built");
    cmd.current_dir(root());
    cmd
}

/// `recovol ARGS`, whatever its exit code.
pub fn run(args: &[&str]) -> Output {
    recovol().args(args).output().expect("recovol runs")
}

/// Panics unless `out` is a success, with `what` (the command line) and its stderr.
pub fn assert_success(out: &Output, what: &dyn std::fmt::Debug) {
    assert!(
        out.status.success(),
        "recovol {what:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The stdout of `cmd`, which must succeed.
pub fn stdout_of(cmd: &mut Command) -> Vec<u8> {
    let out = cmd.output().expect("recovol runs");
    assert_success(&out, &cmd.get_args().collect::<Vec<_>>());
    out.stdout
}

/// The stdout of `recovol ARGS`, which must succeed.
pub fn stdout(args: &[&str]) -> Vec<u8> {
    stdout_of(recovol().args(args))
}

/// The stdout of `recovol ARGS` as text; it must succeed.
pub fn text_of(args: &[&str]) -> String {
    String::from_utf8(stdout(args)).expect("stdout is UTF-8")
}

/// Bytes as text, for messages and `contains` checks.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The JSON document on stdout.
pub fn json(stdout: &[u8]) -> Value {
    serde_json::from_slice(stdout).expect("stdout is JSON")
}

/// The JSON that `recovol ARGS` prints; it must succeed.
pub fn json_of(args: &[&str]) -> Value {
    json(&stdout(args))
}

/// The exit code (panics when killed by a signal).
pub fn code(out: &Output) -> i32 {
    out.status.code().expect("exited with a code")
}

/// A number of a JSON object, by key; panics naming the key when it is not one.
pub fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// `recovol` as a plain process (to spawn, signal or read as it runs), from the repository
/// root.
pub fn process() -> std::process::Command {
    let mut cmd = std::process::Command::new(assert_cmd::cargo::cargo_bin("recovol"));
    cmd.current_dir(root());
    cmd
}
