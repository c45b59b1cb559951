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
    /// The design map: one stroke at every point of a precharge x volume grid (outcome,
    /// x_stop, air, peaks, stroke time), in parallel, as CSV or JSON.
    Map(MapArgs),
    /// Nightly regression: optimise every config of a folder and compare with a baseline;
    /// `regress merge` joins shard outputs.
    Regress(RegressArgs),
    /// Sign-off report: one self-contained HTML file (design, air and its cost, Figure 2 style
    /// plots, design map, air against stroke time, robustness, model provenance).
    Report(ReportArgs),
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

/// What chooses a design: shared by `optimize` and `report`, so a report's design is the
/// optimisation of the same flags.
#[derive(Debug, Args)]
pub struct DesignArgs {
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
    /// Points per axis of the coarse grid over (precharge, volume) that seeds Nelder-Mead.
    #[arg(long, default_value_t = 6, value_name = "N")]
    pub grid: usize,
    /// Nelder-Mead starts from the best grid points.
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub starts: usize,
}

/// `recovol optimize CONFIG`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// The machine config (TOML) with a [design] section.
    pub config: PathBuf,
    #[command(flatten)]
    pub design: DesignArgs,
    /// Print the result as one JSON object (SI units; names carry the unit).
    #[arg(long)]
    pub json: bool,
}

/// `recovol report CONFIG --out report.html`.
///
/// The design is `recovol optimize`'s for the same inputs (one optimisation, formatted); the
/// rest is computed around it. Both files are written atomically, only once everything is done.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The machine config (TOML) with a [design] section; its [economics] table, if any, prices
    /// the air.
    pub config: PathBuf,
    /// The design inputs, exactly as `recovol optimize` takes them.
    #[command(flatten)]
    pub design: DesignArgs,
    /// The HTML report to write.
    #[arg(long, value_name = "REPORT.html")]
    pub out: PathBuf,
    /// Also write the numbers as JSON: every field of `recovol optimize --json`, plus `report`
    /// (header, air and economics, traces, map, trade-off, robustness, provenance).
    #[arg(long, value_name = "REPORT.json")]
    pub json: Option<PathBuf>,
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
    #[arg(
        long,
        value_name = "KEY[,KEY...]",
        value_delimiter = ',',
        required = true
    )]
    pub fit: Vec<String>,
    /// Write the config with the fitted values (atomically); the original text is edited so
    /// its comments survive.
    #[arg(long, value_name = "OUT.toml")]
    pub write_config: Option<PathBuf>,
    /// Override a config key before calibrating: `--set cylinder.stroke=265mm`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Starting points of the least-squares solver: the config's values, then the best of 32
    /// Halton points over the bounds.
    #[arg(long, default_value_t = 4, value_name = "N")]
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

/// `recovol map CONFIG --precharge LO..HI:N --volume LO..HI:N`.
///
/// Every point is simulated at the config's recovery.switch_at (the switching point is not
/// re-solved unless --solve-switch is given), the config's mass and every other config value.
/// Rows come in grid order, precharge-major: row k = i_precharge * N_volume + i_volume.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// The machine config (TOML).
    pub config: PathBuf,
    /// The precharge axis p_PB: LO..HI:N is N evenly spaced values from LO to HI, both
    /// included ("100kPa..700kPa:50"; absolute unless a gauge unit, bare numbers are Pa); one
    /// value is a single point.
    #[arg(long, value_name = "LO..HI:N")]
    pub precharge: String,
    /// The additional volume axis V_A: LO..HI:N ("10cm3..200cm3:50"; bare numbers are m3).
    #[arg(long, value_name = "LO..HI:N")]
    pub volume: String,
    /// Solve the switching point at each point for the design target (as `optimize` does,
    /// within design.switch_at; needs [design]) instead of using recovery.switch_at. Points
    /// where no switching point reaches the target are `unreachable`. Much slower.
    #[arg(long)]
    pub solve_switch: bool,
    /// Target stop coordinate for --solve-switch (default: design.target_x).
    #[arg(long, value_name = "X", requires = "solve_switch")]
    pub target_x: Option<String>,
    /// Override a config key: `--set recovery.switch_at=40mm`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write every point as CSV (atomically). Columns: i_precharge, i_volume, precharge_pa,
    /// volume_m3, switch_at_m, outcome, holds, x_stop_m, stroke_time_s, impact_velocity_m_s,
    /// supply_air_kg, precharge_air_kg, air_kg, free_air_nl, savings,
    /// peak_pressure_exhaust_pa, peak_pressure_work_pa, peak_deceleration_m_s2, feasible,
    /// error (SI units; empty where a value does not apply).
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
    /// Print the map as one JSON object (the axes, the switch mode and every point).
    #[arg(long)]
    pub json: bool,
}

/// `recovol regress CONFIGS_DIR --baseline FILE` or `recovol regress merge SHARD...`.
///
/// Each *.toml of the folder is optimised at its own machine.mass and [design]; savings,
/// x_stop, the chosen precharge, volume and switch_at and the simulation count are compared
/// with the baseline, each with a tolerance (the baseline's, or the --tol-* flags). Any field
/// beyond its tolerance fails, improvements included, so the baseline only changes through
/// --update. Exit 0 within tolerance, 1 when anything moved (or a config is new, missing or
/// failed to optimise), 2 on bad input.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct RegressArgs {
    #[command(subcommand)]
    pub command: Option<RegressCommand>,
    /// The folder of configs: every *.toml in it (not in subfolders), sorted by file name.
    #[arg(value_name = "CONFIGS_DIR", required = true)]
    pub configs_dir: Option<PathBuf>,
    /// The baseline file (JSON) with the tolerances and one entry per config.
    #[arg(long, value_name = "FILE.json", required = true)]
    pub baseline: Option<PathBuf>,
    /// Rewrite the baseline (atomically) from this run's results, keeping its tolerances
    /// (or the --tol-* flags given); creates it when absent.
    #[arg(long, conflicts_with = "shard")]
    pub update: bool,
    /// Print the run (every case, its results, what moved) as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Process only shard I of N (1-based): the configs whose FNV-1a hash of the file name
    /// mod N is I - 1. Writes the shard's output (--out) for `regress merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Write the run as JSON (atomically): a shard's output with --shard.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
}

/// Tolerances that override the baseline's for this run (and, with --update, are stored).
#[derive(Debug, Args)]
pub struct ToleranceArgs {
    /// Savings, absolute: a fraction of the baseline air (0.002) or percentage points (0.2%).
    #[arg(long, value_name = "FRACTION")]
    pub tol_savings: Option<String>,
    /// Stop coordinate: a length ("0.2mm"; bare numbers are m).
    #[arg(long, value_name = "LENGTH")]
    pub tol_x_stop: Option<String>,
    /// Chosen precharge, relative: 0.01 or 1%.
    #[arg(long, value_name = "FRACTION")]
    pub tol_precharge: Option<String>,
    /// Chosen additional volume, relative: 0.01 or 1%.
    #[arg(long, value_name = "FRACTION")]
    pub tol_volume: Option<String>,
    /// Chosen switching point: a length ("0.5mm").
    #[arg(long, value_name = "LENGTH")]
    pub tol_switch_at: Option<String>,
    /// Simulation count, relative: 0.1 or 10%.
    #[arg(long, value_name = "FRACTION")]
    pub tol_simulations: Option<String>,
}

#[derive(Debug, Subcommand)]
pub enum RegressCommand {
    /// Join shard outputs (`regress --shard I/N --out FILE`) into the unsharded run's output,
    /// byte for byte; prints the table and exits like `regress`.
    Merge(RegressMergeArgs),
}

/// `recovol regress merge SHARD.json... --out FILE`.
#[derive(Debug, Args)]
pub struct RegressMergeArgs {
    /// The shard outputs, one for each of shards 1..N, in any order.
    #[arg(value_name = "SHARD.json", required = true)]
    pub shards: Vec<PathBuf>,
    /// Write the merged run as JSON (atomically).
    #[arg(long, value_name = "FILE.json")]
    pub out: PathBuf,
    /// Print the merged run as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the baseline the merged results make (what `regress --update` writes).
    #[arg(long, value_name = "FILE.json")]
    pub update_baseline: Option<PathBuf>,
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
