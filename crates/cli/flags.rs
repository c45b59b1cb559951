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
    /// Find the precharge, volume and switching point that stop the table at the target with
    /// the least compressed air, within the config's [design] bounds and limits.
    Optimize(OptimizeArgs),
    /// Calibrate config keys on measured stop coordinates (least squares on the replicate
    /// means), with standard errors, correlations and the adequacy test.
    Calibrate(CalibrateArgs),
    /// The paper's adequacy test (Cochran's and Fisher's criteria) of a model column against
    /// replicated stop coordinates.
    Adequacy(AdequacyArgs),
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

/// `recovol optimize CONFIG`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// The machine config (TOML) with a [design] section.
    pub config: PathBuf,
    /// Target stop coordinate (machine coordinates): metres or a unit string ("400 mm").
    /// Default: design.target_x of the config.
    #[arg(long, value_name = "X")]
    pub target_x: Option<String>,
    /// The moving mass: one value ("34kg") or a range ("30kg..38kg") the design must hold over.
    /// Default: machine.mass of the config.
    #[arg(long, value_name = "MASS|LO..HI")]
    pub payload: Option<String>,
    /// Override a config key: `--set design.limits.stroke_time=0.7s`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the result as one JSON object (SI units; names carry the unit).
    #[arg(long)]
    pub json: bool,
}

/// `recovol calibrate CONFIG --data FILE.csv --fit KEY[,KEY...]`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The machine config (TOML); its [calibration] table may bound the fitted keys.
    pub config: PathBuf,
    /// Measurements (CSV): columns named by config keys with units in brackets
    /// (`recovery.volume [cm3]`) set each row, `x_stop_1 [m]`, `x_stop_2 [m]`, ... are the
    /// replicate stop coordinates; other columns (`x_theory [m]`) are carried along.
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// The keys to fit, comma separated: `--fit machine.dry_friction,recovery.switch_at`.
    /// Bounds come from the config's [calibration] table or physical defaults (friction >= 0,
    /// the switch within the stroke and before the first stop, ...).
    #[arg(long, value_name = "KEY[,KEY...]", value_delimiter = ',', required = true)]
    pub fit: Vec<String>,
    /// Write the config with the fitted values (atomically); the original text is edited so
    /// its comments survive.
    #[arg(long, value_name = "OUT.toml")]
    pub write_config: Option<PathBuf>,
    /// Override a config key before calibrating: `--set cylinder.stroke=265mm`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Starting points of the least-squares solver (the config's values, then a Halton
    /// sequence over the bounds).
    #[arg(long, default_value_t = 6, value_name = "N")]
    pub starts: usize,
    /// Significance level of the adequacy test.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Print the result as one JSON object (SI units).
    #[arg(long)]
    pub json: bool,
}

/// `recovol adequacy --data FILE.csv --model-column COL --params D`.
#[derive(Debug, Args)]
pub struct AdequacyArgs {
    /// Measurements (CSV) with replicate columns `x_stop_1 [m]`, `x_stop_2 [m]`, ... and a
    /// model column.
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// The column with the model's value per row, named without its unit (`x_theory`).
    #[arg(long, value_name = "COL")]
    pub model_column: String,
    /// D, the number of model parameters fitted to these same rows (0 for a model not tuned
    /// on them).
    #[arg(long = "params", value_name = "D")]
    pub params: usize,
    /// Significance level of both tests.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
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
