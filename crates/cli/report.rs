//! `recovol report`: the sign-off report, one self-contained HTML file (and its numbers as
//! JSON).
//!
//! The config file is read once: the bytes hashed for the header are the bytes parsed. The
//! design is one `Optimizer::optimize` on the problem `recovol optimize` builds from the same
//! flags; everything else is computed around it (`recovol_inverse::studies::signoff`) and
//! formatted by `recovol_report`. Nothing is written until the whole report is ready; then each
//! file is written atomically.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use recovol_inverse::judge::Judge;
use recovol_inverse::studies::signoff::{ProvenanceData, SignoffOptions, SignoffStudy};
use recovol_model::config;
use recovol_report::signoff::{self, Header, SignOff};

use crate::flags::{pairs, ReportArgs};
use crate::output::to_json;
use crate::InputError;

pub fn run(args: &ReportArgs) -> anyhow::Result<ExitCode> {
    if args.json.as_deref() == Some(args.out.as_path()) {
        return Err(InputError(anyhow::anyhow!(
            "--out and --json name the same file {}: give two different files",
            args.out.display()
        ))
        .into());
    }
    let bytes = std::fs::read(&args.config).map_err(|e| {
        InputError(anyhow::anyhow!(
            "cannot read the config {}: {e}",
            args.config.display()
        ))
    })?;
    let text = String::from_utf8(bytes.clone()).map_err(|_| {
        InputError(anyhow::anyhow!(
            "the config {} is not UTF-8 text",
            args.config.display()
        ))
    })?;
    let d = &args.design;
    let overrides = pairs(&d.set);
    let params = config::parse_str(&text, &overrides)
        .with_context(|| format!("reading {}", args.config.display()))?;
    let request = d.request();
    let optimizer = d.optimizer(&params)?;
    let stem = args
        .config
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "machine".into());
    let header = Header {
        machine: signoff::machine_name(&text, &stem),
        config_path: args.config.display().to_string(),
        config_sha256: signoff::sha256_hex(&bytes),
        recovol_version: env!("CARGO_PKG_VERSION").to_string(),
        date_utc: signoff::now_utc(),
        command_line: command_line(),
        overrides: d.set.iter().map(|o| o.text.clone()).collect(),
    };
    let study = SignoffStudy {
        params: &params,
        payload: request.payload(&params),
        target_x_m: request.target_x_m(),
        config_text: &text,
        data: ProvenanceData::Files {
            config_dir: args.config.parent().map(Path::to_path_buf),
        },
        override_keys: overrides.iter().map(|(k, _)| k.clone()).collect(),
        optimizer,
        judge: request.judge(),
    };
    let study = study.run(&SignoffOptions::default()).map_err(|e| {
        let input = e.is_input_error();
        let err = anyhow::Error::new(e).context(format!("reporting on {}", args.config.display()));
        if input {
            InputError(err).into()
        } else {
            err
        }
    })?;
    let report = SignOff::new(header, study);
    if recovol_model::cancel::requested() {
        anyhow::bail!("interrupted");
    }
    let html = recovol_report::html::render(&report)?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![(args.out.clone(), html.into_bytes())];
    if let Some(path) = &args.json {
        files.push((path.clone(), to_json(&report.json())?.into_bytes()));
    }
    write_all_atomic(&files)?;
    let d = &report.design;
    let written = format!(
        "wrote {}{}",
        args.out.display(),
        args.json
            .as_ref()
            .map(|p| format!(" and {}", p.display()))
            .unwrap_or_default()
    );
    let secs = report.extras.timing.total_s;
    match d.steady.as_ref().filter(|_| d.judged_by == Judge::Cycle) {
        Some(c) => eprintln!(
            "{written}: judged by the steady cycle: V_A {:.2} cm3, x_SP {:.4} m, steady precharge \
             {:.1} kPa, {:.3} NL per cycle, cycle savings {:.1} % (single-stroke view {:.3} NL, \
             {:.1} %) ({secs:.2} s)",
            d.settings.volume_m3 * 1e6,
            d.settings.switch_at_m,
            c.start.p_a_pa / 1e3,
            c.result.air.free_air_nl,
            c.result.savings.unwrap_or(f64::NAN) * 100.0,
            d.free_air_nl,
            d.savings * 100.0,
        ),
        None => eprintln!(
            "{written}: judged by one stroke (--stroke-only): p_PB {:.1} kPa, V_A {:.2} cm3, x_SP \
             {:.4} m, {:.3} NL per stroke, savings {:.1} % ({secs:.2} s)",
            d.settings.precharge_pa / 1e3,
            d.settings.volume_m3 * 1e6,
            d.settings.switch_at_m,
            d.free_air_nl,
            d.savings * 100.0,
        ),
    }
    Ok(ExitCode::SUCCESS)
}

/// Write every file to a temporary file beside its target first, then rename them all: a
/// failure before the renames leaves no file touched.
fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> anyhow::Result<()> {
    let mut staged = Vec::new();
    for (path, bytes) in files {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        let mut tmp = tempfile::NamedTempFile::new_in(dir)
            .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
        tmp.write_all(bytes)
            .and_then(|_| readable(tmp.as_file()))
            .and_then(|_| tmp.as_file().sync_all())
            .with_context(|| format!("cannot write {}", path.display()))?;
        staged.push((tmp, path));
    }
    for (tmp, path) in staged {
        tmp.persist(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// A report is for reading: rw-r--r-- (a temporary file starts private).
#[cfg(unix)]
fn readable(f: &std::fs::File) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    f.set_permissions(std::fs::Permissions::from_mode(0o644))
}

#[cfg(not(unix))]
fn readable(_: &std::fs::File) -> std::io::Result<()> {
    Ok(())
}

/// The command line as a shell would take it back: `recovol` and the arguments (not the
/// path the binary was started from, which is the machine's, not the report's).
fn command_line() -> String {
    command_text(
        std::env::args_os()
            .skip(1)
            .map(|a| a.to_string_lossy().into_owned()),
    )
}

fn command_text(args: impl Iterator<Item = String>) -> String {
    std::iter::once("recovol".to_string())
        .chain(args.map(|a| shell_quote(&a)))
        .collect::<Vec<_>>()
        .join(" ")
}

fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::{command_text, shell_quote};

    #[test]
    fn quoting() {
        assert_eq!(shell_quote("--out=a.html"), "--out=a.html");
        assert_eq!(shell_quote("34 kg"), "'34 kg'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }

    #[test]
    fn the_command_starts_with_recovol() {
        let args = ["report", "configs/a.toml", "--set", "machine.mass=34 kg"];
        assert_eq!(
            command_text(args.iter().map(|s| s.to_string())),
            "recovol report configs/a.toml --set 'machine.mass=34 kg'"
        );
    }
}
