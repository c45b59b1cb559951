//! `recovol`: design back-pressure braking with energy recovery for pneumatic actuators.
//!
//! A thin binary: parse the flags (`flags.rs`), run one command, print errors with `{:#}`.
//! Exit codes: 0 success, 1 a run that failed, 2 bad input (config, flags, data).

mod adequacy;
mod calibrate;
mod catalogue;
mod compare;
mod cycle;
mod flags;
mod interval;
mod keys;
mod map;
mod optimize;
mod output;
mod regress;
mod report;
mod serve;
mod simulate;

use std::process::ExitCode;

use clap::Parser;

use flags::{Cli, Command};

/// An error caused by what the user gave us: exit code 2.
#[derive(Debug)]
pub struct InputError(pub anyhow::Error);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for InputError {}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    flags::init_tracing(cli.verbose, cli.quiet);
    // Ctrl-C: the first asks every computation to stop (each simulation checks, nothing is
    // written, exit 130); a second one ends the process at once. The server handles its own
    // signals (it stops accepting and lets running jobs finish).
    if !matches!(cli.command, Command::Serve(_)) {
        let _ = ctrlc::set_handler(|| {
            if recovol_model::cancel::requested() {
                std::process::exit(130);
            }
            recovol_model::cancel::request();
        });
    }
    let result = match &cli.command {
        Command::Simulate(args) => simulate::run(args),
        Command::Cycle(args) => cycle::run(args),
        Command::Optimize(args) => optimize::run(args),
        Command::Calibrate(args) => match &args.compare {
            Some(candidates) => compare::run(args, candidates),
            None => calibrate::run(args),
        },
        Command::Adequacy(args) => adequacy::run(args),
        Command::Map(args) => map::run(args),
        Command::Regress(args) => regress::run(args),
        Command::Report(args) => report::run(args),
        Command::Catalogue(args) => catalogue::run(args),
        Command::Serve(args) => serve::run(args),
    };
    if recovol_model::cancel::requested() {
        eprintln!("interrupted: nothing was written");
        return ExitCode::from(130);
    }
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            if is_input_error(&err) {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// Whether the failure is the user's input (config, flags, data) rather than a failed run.
fn is_input_error(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.is::<InputError>()
            || e.is::<recovol_model::config::ConfigError>()
            || e.downcast_ref::<recovol_inverse::InverseError>()
                .is_some_and(|e| e.is_input_error())
            || matches!(
                e.downcast_ref::<recovol_model::ModelError>(),
                Some(recovol_model::ModelError::Config(_))
            )
    })
}
