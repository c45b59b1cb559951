//! Command-line flags. Doc comments here are the `--help` text.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Design back-pressure braking with energy recovery for pneumatic actuators.
///
/// recovol simulates a cylinder whose stroke is braked by sealing its exhaust and connecting a
/// precharged additional volume, and finds the precharge, volume and switching point that stop
/// the table at a target while drawing the least compressed air.
#[derive(Debug, Parser)]
#[command(name = "recovol", version, about, long_about)]
pub struct Cli {
    /// More log output (-v info, -vv debug, -vvv trace); RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    pub verbose: u8,
    /// Only errors.
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one stroke of a machine config.
    Simulate(SimulateArgs),
}

/// `recovol simulate CONFIG`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The machine config (TOML).
    pub config: PathBuf,
    /// Override a config key: `--set recovery.precharge=400kPa` (dotted path, same units as
    /// the config). May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the result as one JSON object (SI units; names carry the unit).
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (t, x, v, a, pressures, temperatures, supply air) as CSV.
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
}

/// Set up `tracing` on stderr: `-q` errors only, default warnings, `-v` info, `-vv` debug,
/// `-vvv` trace. `RUST_LOG` takes precedence when set.
pub fn init_tracing(verbose: u8, quiet: bool) {
    use tracing_subscriber::EnvFilter;
    let level = if quiet {
        "error"
    } else {
        match verbose {
            0 => "warn",
            1 => "info",
            2 => "debug",
            _ => "trace",
        }
    };
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .try_init();
}
