//! Command-line flags. Doc comments here are the `--help` text.
//!
//! As ripgrep does, every flag is parsed into a typed value here (clap value parsers), so the
//! commands get lengths in metres, payloads, overrides and grid axes, never strings. A value
//! parser's error exits 2; clap names the flag and the value, the message the unit and the
//! allowed range.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use recovol_inverse::design::{Optimizer, Payload};
use recovol_inverse::request::{self, CalibrateRequest, DesignRequest, MapRequest};
use recovol_inverse::studies::GridAxis;
pub use recovol_service::values::{
    pairs, parse_alpha, parse_at_least_one, parse_confidence, parse_grid, parse_payload,
    parse_precharge_axis, parse_starts, parse_volume_axis, Fraction, Length, Override,
    ToleranceDuration, ToleranceLength,
};

/// `recovol --version`: the version and the git commit the binary was built from (`build.rs`:
/// 12 hex digits, `-dirty` when the work tree differed, `unknown` outside a git checkout).
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("RECOVOL_COMMIT"),
    ")"
);

/// Design back-pressure braking with energy recovery for pneumatic actuators.
///
/// recovol simulates a cylinder whose stroke is braked by sealing its exhaust and connecting a
/// precharged additional volume, and finds the precharge, volume and switching point that stop
/// the table at a target while drawing the least compressed air.
#[derive(Debug, Parser)]
#[command(name = "recovol", version = VERSION, about, long_about)]
pub struct Cli {
    /// More log output (-v info, -vv debug, -vvv trace); RUST_LOG overrides.
    #[arg(short, long, global = true, action = clap::ArgAction::Count, display_order = 900)]
    pub verbose: u8,
    /// Only errors.
    #[arg(
        short,
        long,
        global = true,
        conflicts_with = "verbose",
        display_order = 901
    )]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one stroke of a machine config.
    Simulate(SimulateArgs),
    /// Run cycles from the configured state to the periodic steady state and print the steady
    /// cycle beside the first.
    ///
    /// A cycle is the forward stroke, the dwell at the stop, the return on the recovered air,
    /// the return switch, the supplied return and the dwell at home. Each cycle starts from the
    /// state the previous one left in the work chamber, the exhaust chamber and the additional
    /// volume; the steady state is the start that one cycle returns to itself (every carried
    /// pressure and mass within 1e-8, relative; Anderson-accelerated, at most 100 cycles, then
    /// 100 more of plain iteration from the configured state).
    ///
    /// A cycle that does not complete (end_of_stroke, no_motion, no_return) ends the search: it
    /// is printed as the steady column with its outcome and why, and the exit code is 0, as
    /// for `simulate`. No steady state within those cycles is a failed run (exit 1).
    Cycle(CycleArgs),
    /// Find the precharge, volume and switching point that stop the table at the target with
    /// the least compressed air, within the config's [design] bounds and limits.
    Optimize(OptimizeArgs),
    /// Calibrate config keys on measured stop coordinates (least squares on the replicate
    /// means), with standard errors, correlations and the adequacy test.
    Calibrate(CalibrateArgs),
    /// The paper's adequacy test (Cochran's and Fisher's criteria) of a model column against
    /// replicated stop coordinates.
    Adequacy(AdequacyArgs),
    /// The design map: every point of a precharge x volume grid judged by its steady cycle
    /// (or one stroke: --stroke-only): outcome, x_stop, air, peaks, stroke and cycle time,
    /// feasibility, in parallel, as CSV or JSON.
    Map(MapArgs),
    /// Nightly regression: optimise every config of a folder and compare with a baseline;
    /// `regress merge` joins shard outputs.
    Regress(RegressArgs),
    /// Sign-off report: one self-contained HTML file (design, air and its cost, Figure 2 style
    /// plots, design map, air against stroke time, robustness, model provenance).
    Report(ReportArgs),
    /// Generated machine catalogues for the nightly regression: `catalogue generate`.
    Catalogue(CatalogueArgs),
    /// The design service: an HTTP API (JSON under /v1) that runs simulate, cycle, optimize,
    /// report, map and calibrate as jobs, keeps them in a SQLite file, and serves a page for
    /// engineers at /.
    ///
    /// Jobs survive a restart: a killed server finishes, on its next start, every job it had
    /// accepted. SIGTERM or Ctrl-C stops accepting requests, lets running jobs finish within
    /// --grace and puts the rest back in the queue.
    Serve(ServeArgs),
}

/// `recovol serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The address to listen on (port 0: any free port; the line `listening on ...` on stderr
    /// names it). A non-loopback address needs --token-file (or --insecure).
    #[arg(long, default_value = "127.0.0.1:8080", value_name = "ADDR:PORT")]
    pub listen: std::net::SocketAddr,
    /// The job store: a SQLite file, created when absent.
    #[arg(long, default_value = "recovol.sqlite", value_name = "FILE")]
    pub db: PathBuf,
    /// Jobs that run at once (1 to 64); each runs on its own pool of --threads threads.
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub workers: usize,
    /// Threads of each job (default: the machine's cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Queued jobs beyond which a submission is refused with 503 and Retry-After.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub queue: usize,
    /// A file whose first line is the bearer token every /v1 route then needs
    /// (`Authorization: Bearer <token>`).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Listen on a non-loopback address without a token.
    #[arg(long)]
    pub insecure: bool,
    /// A job running longer fails with a message that says so ("90s", "10min"; bare numbers
    /// are s).
    #[arg(long, default_value = "10min", value_name = "DURATION")]
    pub job_timeout: ToleranceDuration,
    /// On SIGTERM or Ctrl-C, how long running jobs may take to finish before they are put
    /// back in the queue.
    #[arg(long, default_value = "30s", value_name = "DURATION")]
    pub grace: ToleranceDuration,
}

/// `recovol simulate CONFIG`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The machine config (TOML).
    pub config: PathBuf,
    /// Override a config key: `--set recovery.precharge=400kPa` (dotted path, same units as
    /// the config). May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<Override>,
    /// Print the result as one JSON object (SI units; names carry the unit). For a calibrated
    /// config ([calibration.fit]) x_stop_interval_m, x_stop's 95 % interval, stands beside
    /// x_stop_m and x_stop_interval says how it was computed and checked (null otherwise).
    #[arg(long)]
    pub json: bool,
    /// Write the trajectory (t, x, v, a, pressures, temperatures, supply air) as CSV (SI
    /// units, 12 significant digits).
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// The data the config was calibrated on (the CSV its [calibration.fit] names, checked by
    /// its SHA-256): where x_stop's linearised interval is poor (its Monte Carlo check
    /// disagrees), the interval is then the profile likelihood's on these data, which refits the
    /// keys at each x_stop it tries (seconds for a stroke, longer for a steady cycle).
    #[arg(long = "data", value_name = "FILE.csv")]
    pub calibration_data: Option<PathBuf>,
}

/// `recovol cycle CONFIG`.
#[derive(Debug, Args)]
pub struct CycleArgs {
    /// The machine config (TOML).
    pub config: PathBuf,
    /// Override a config key: `--set machine.dry_friction=150N` (dotted path, same units as
    /// the config). May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<Override>,
    /// Print the result as one JSON object (SI units; names carry the unit): cycles, residual,
    /// completed, steady_state (the carried start), first and steady (each cycle's results;
    /// for a calibrated config the steady one with x_stop_interval_m and x_stop_interval).
    #[arg(long)]
    pub json: bool,
    /// Write the steady cycle's trajectory as CSV: a `phase` column (drive, brake, dwell_stop,
    /// recovered_return, supplied_return, dwell_home), then the columns of `simulate
    /// --trajectory` (SI units, 12 significant digits).
    #[arg(long, value_name = "FILE.csv")]
    pub trajectory: Option<PathBuf>,
    /// The data the config was calibrated on (the CSV its [calibration.fit] names, checked by
    /// its SHA-256): where x_stop's linearised interval is poor (its Monte Carlo check
    /// disagrees), the interval is then the profile likelihood's on these data, which refits the
    /// keys at each x_stop it tries (seconds for a stroke, longer for a steady cycle).
    #[arg(long = "data", value_name = "FILE.csv")]
    pub calibration_data: Option<PathBuf>,
}

/// What chooses a design: shared by `optimize` and `report`, so a report's design is the
/// optimisation of the same flags.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Target stop coordinate (machine coordinates): metres or a unit string ("400 mm").
    /// Default: design.target_x of the config.
    #[arg(long, value_name = "X", allow_hyphen_values = true)]
    pub target_x: Option<Length>,
    /// The moving mass: one value ("34kg") or a range ("30kg..38kg") the design must hold over
    /// (bare numbers are kg). Default: machine.mass of the config.
    #[arg(long, value_name = "MASS|LO..HI", allow_hyphen_values = true, value_parser = parse_payload)]
    pub payload: Option<Payload>,
    /// Override a config key: `--set design.limits.stroke_time=0.7s`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<Override>,
    /// Points per axis of the coarse grid over (precharge, volume) that seeds Nelder-Mead
    /// (2 to 100).
    #[arg(long, default_value_t = DesignRequest::DEFAULT_GRID, value_name = "N", value_parser = parse_grid)]
    pub grid: usize,
    /// Nelder-Mead starts from the best grid points (1 to 64).
    #[arg(long, default_value_t = DesignRequest::DEFAULT_STARTS, value_name = "N", value_parser = parse_starts)]
    pub starts: usize,
    /// Judge designs by one stroke from the configured state (the paper's view: the precharge
    /// is an input and the return stroke is not counted) instead of by the periodic steady
    /// cycle, where a "recovered" precharge is what the design's own brake leaves and the air
    /// is counted per cycle.
    #[arg(long)]
    pub stroke_only: bool,
    /// Require every design to stop within design.tolerance of the target with at least this
    /// probability (0 < P < 1, e.g. 0.95), by x_stop's linearised distribution from the
    /// config's calibration ([calibration.fit]); each candidate's sensitivities are judged,
    /// which makes the search several times slower. Needs a calibrated config.
    #[arg(long, value_name = "P", allow_hyphen_values = true, value_parser = parse_confidence)]
    pub confidence: Option<f64>,
    /// The data the config was calibrated on (the CSV its [calibration.fit] names, checked by
    /// its SHA-256): where x_stop's linearised interval is poor (its Monte Carlo check
    /// disagrees), the interval is then the profile likelihood's on these data, which refits the
    /// keys at each x_stop it tries (seconds for a stroke, longer for a steady cycle).
    #[arg(long = "data", value_name = "FILE.csv")]
    pub calibration_data: Option<PathBuf>,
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
        required_unless_present = "compare",
        conflicts_with = "compare"
    )]
    pub fit: Vec<String>,
    /// Also cross-validate the fit: leave each row out, fit the others, predict it (in
    /// parallel); print the leave-one-out RMS and each row's error beside the in-sample RMS,
    /// AICc and BIC on the replicates' likelihood.
    #[arg(long)]
    pub cross_validate: bool,
    /// Compare the candidate models of a TOML file (each a name, `set` overrides and `fit`
    /// keys; data/README.md describes it): one table sorted by leave-one-out RMS, with AICc,
    /// BIC, Cochran and Fisher with D = the keys fitted, and the identifiability of each.
    #[arg(
        long,
        value_name = "CANDIDATES.toml",
        conflicts_with_all = ["cross_validate", "write_config"]
    )]
    pub compare: Option<PathBuf>,
    /// Write the config with the fitted values (atomically); the original text is edited so
    /// its comments survive.
    #[arg(long, value_name = "OUT.toml")]
    pub write_config: Option<PathBuf>,
    /// Override a config key before calibrating: `--set cylinder.stroke=265mm`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<Override>,
    /// Starting points of the least-squares solver: the config's values, then the best of 32
    /// Halton points over the bounds (at least 1).
    #[arg(long, default_value_t = CalibrateRequest::DEFAULT_STARTS, value_name = "N", value_parser = parse_at_least_one)]
    pub starts: usize,
    /// Significance level of the adequacy test, between 0 and 1.
    #[arg(long, default_value_t = CalibrateRequest::DEFAULT_ALPHA, allow_hyphen_values = true, value_parser = parse_alpha)]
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
    /// Significance level of both tests, between 0 and 1.
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true, value_parser = parse_alpha)]
    pub alpha: f64,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `recovol map CONFIG --precharge LO..HI:N --volume LO..HI:N`.
///
/// Every point is judged by its periodic steady cycle (forward stroke, dwell, return on the
/// recovered air, dwell at home), or by one stroke with --stroke-only, at the config's
/// recovery.switch_at (the switching point is not re-solved unless --solve-switch is given),
/// the config's mass and every other config value. Rows come in grid order, precharge-major:
/// row k = i_precharge * N_volume + i_volume.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// The machine config (TOML).
    pub config: PathBuf,
    /// The precharge axis p_PB: LO..HI:N is N evenly spaced values from LO to HI, both
    /// included ("0barg..6barg:50", "110kPa..700kPa:50"; absolute unless a gauge unit, bare
    /// numbers are Pa); one value is a single point. Judged by the cycle with
    /// precharge_source = "recovered", the cycle makes the precharge: give one value (the
    /// first cycle's; steady_precharge_pa is each point's).
    #[arg(long, value_name = "LO..HI:N", allow_hyphen_values = true, value_parser = parse_precharge_axis)]
    pub precharge: GridAxis,
    /// The additional volume axis V_A: LO..HI:N ("10cm3..200cm3:50"; bare numbers are m3).
    #[arg(long, value_name = "LO..HI:N", allow_hyphen_values = true, value_parser = parse_volume_axis)]
    pub volume: GridAxis,
    /// Solve the switching point at each point for the design target (as `optimize` does,
    /// within design.switch_at; needs [design]) instead of using recovery.switch_at. Points
    /// where no switching point reaches the target are `unreachable`. Much slower.
    #[arg(long)]
    pub solve_switch: bool,
    /// Target stop coordinate for --solve-switch (default: design.target_x).
    #[arg(
        long,
        value_name = "X",
        requires = "solve_switch",
        allow_hyphen_values = true
    )]
    pub target_x: Option<Length>,
    /// Override a config key: `--set recovery.switch_at=40mm`. May be repeated.
    #[arg(long = "set", value_name = "KEY=VALUE", allow_hyphen_values = true)]
    pub set: Vec<Override>,
    /// Write every point as CSV (atomically). Columns: i_precharge, i_volume, precharge_pa,
    /// volume_m3, switch_at_m; the stroke's (under the cycle: the steady forward stroke's)
    /// outcome, holds, x_stop_m, stroke_time_s, impact_velocity_m_s, supply_air_kg,
    /// precharge_air_kg, air_kg, free_air_nl, savings, peak_pressure_exhaust_pa,
    /// peak_pressure_work_pa, peak_deceleration_m_s2; the cycle's (empty under
    /// --stroke-only) cycle_outcome (stopped, end_of_stroke, no_motion, no_return), cycles,
    /// and of the steady cycle (empty when a cycle did not complete) steady_precharge_pa,
    /// air_per_cycle_kg, forward_supply_kg, return_supply_kg, topup_kg,
    /// free_air_per_cycle_nl, cycle_savings, cycle_time_s, return_impact_velocity_m_s; then
    /// feasible (stopped, returned home, every [design.limits] met), error (SI units; empty
    /// where a value does not apply).
    #[arg(long, value_name = "FILE.csv")]
    pub csv: Option<PathBuf>,
    /// Print the map as one JSON object (the axes, the switch mode, what it was judged by
    /// and every point).
    #[arg(long)]
    pub json: bool,
    /// Judge designs by one stroke from the configured state (the paper's view: the precharge
    /// is an input and the return stroke is not counted) instead of by the periodic steady
    /// cycle, where a "recovered" precharge is what the design's own brake leaves and the air
    /// is counted per cycle.
    #[arg(long)]
    pub stroke_only: bool,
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
    /// The baseline file (JSON) with the tolerances, what its designs were judged by (the
    /// steady cycle or one stroke) and one entry per config.
    #[arg(long, value_name = "FILE.json", required = true)]
    pub baseline: Option<PathBuf>,
    /// Rewrite the baseline (atomically) from this run's results, keeping its tolerances
    /// (or the --tol-* flags given); creates it when absent.
    #[arg(long, conflicts_with = "shard")]
    pub update: bool,
    /// Print the run (every case, its results, what moved) as JSON instead of the table: the
    /// same as --format json.
    #[arg(long, conflicts_with = "format")]
    pub json: bool,
    /// What to print: `table` (for a terminal), `json` (as --json) or `markdown`
    /// (GitHub-flavoured, for a CI job summary: the verdict, then one row per config with
    /// each field's value, the baseline's and the tolerance, moved fields marked in bold).
    /// The exit code is the same whatever is printed.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub format: Option<RegressFormat>,
    /// Process only shard I of N (1-based): the configs whose FNV-1a hash of the file name
    /// mod N is I - 1. Writes the shard's output (--out) for `regress merge`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Write the run as JSON (atomically): a shard's output with --shard.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Judge designs by one stroke from the configured state (the paper's view: the precharge
    /// is an input and the return stroke is not counted) instead of by the periodic steady
    /// cycle, where a "recovered" precharge is what the design's own brake leaves and the air
    /// is counted per cycle.
    #[arg(long)]
    pub stroke_only: bool,
    #[command(flatten)]
    pub tolerances: ToleranceArgs,
}

/// What `regress` and `regress merge` print (`--format`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RegressFormat {
    /// The plain-text table: one line per case that is ok, one per moved field.
    Table,
    /// The run as JSON (what --out writes).
    Json,
    /// GitHub-flavoured Markdown: the verdict, then one table row per config.
    Markdown,
}

impl RegressFormat {
    /// `--json` is `--format json`; neither is the table.
    fn of(json: bool, format: Option<RegressFormat>) -> RegressFormat {
        if json {
            RegressFormat::Json
        } else {
            format.unwrap_or(RegressFormat::Table)
        }
    }
}

impl RegressArgs {
    /// What to print: `--format`, or JSON with `--json`, or the table.
    pub fn format(&self) -> RegressFormat {
        RegressFormat::of(self.json, self.format)
    }

    /// What designs are judged by: the steady cycle, or one stroke with `--stroke-only`.
    pub fn judge(&self) -> recovol_inverse::judge::Judge {
        request::judge(self.stroke_only)
    }
}

/// Tolerances that override the baseline's for this run (and, with --update, are stored).
#[derive(Debug, Args)]
pub struct ToleranceArgs {
    /// Savings (per cycle, or per stroke with --stroke-only), absolute: a fraction of the
    /// conventional air (0.002) or percentage points (0.2%).
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_savings: Option<Fraction>,
    /// Air per cycle (per stroke with --stroke-only), relative: 0.005 or 0.5%.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_air: Option<Fraction>,
    /// Stop coordinate: a length ("0.2mm"; bare numbers are m).
    #[arg(long, value_name = "LENGTH", allow_hyphen_values = true)]
    pub tol_x_stop: Option<ToleranceLength>,
    /// Chosen precharge, relative: 0.01 or 1%.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_precharge: Option<Fraction>,
    /// Chosen additional volume, relative: 0.01 or 1%.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_volume: Option<Fraction>,
    /// Chosen switching point: a length ("0.5mm").
    #[arg(long, value_name = "LENGTH", allow_hyphen_values = true)]
    pub tol_switch_at: Option<ToleranceLength>,
    /// Simulation count, relative: 0.1 or 10%.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_simulations: Option<Fraction>,
    /// The steady cycle's precharge, relative: 0.01 or 1%.
    #[arg(long, value_name = "FRACTION", allow_hyphen_values = true)]
    pub tol_steady_precharge: Option<Fraction>,
    /// The steady cycle's time: a duration ("10ms"; bare numbers are s).
    #[arg(long, value_name = "DURATION", allow_hyphen_values = true)]
    pub tol_cycle_time: Option<ToleranceDuration>,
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
    /// Print the merged run as JSON instead of the table: the same as --format json.
    #[arg(long, conflicts_with = "format")]
    pub json: bool,
    /// What to print: `table` (for a terminal), `json` (as --json) or `markdown`
    /// (GitHub-flavoured, for a CI job summary: the verdict, then one row per config with
    /// each field's value, the baseline's and the tolerance, moved fields marked in bold).
    /// The exit code is the same whatever is printed.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub format: Option<RegressFormat>,
    /// Also write the baseline the merged results make (what `regress --update` writes).
    #[arg(long, value_name = "FILE.json")]
    pub update_baseline: Option<PathBuf>,
}

impl RegressMergeArgs {
    /// What to print: `--format`, or JSON with `--json`, or the table.
    pub fn format(&self) -> RegressFormat {
        RegressFormat::of(self.json, self.format)
    }
}

/// `recovol catalogue`.
#[derive(Debug, Args)]
pub struct CatalogueArgs {
    #[command(subcommand)]
    pub command: CatalogueCommand,
}

#[derive(Debug, Subcommand)]
pub enum CatalogueCommand {
    /// Write N plausible machines as commented configs, deterministic for a seed.
    ///
    /// Each machine is an ISO 6432 (16-25 mm) or ISO 15552 (32-100 mm) cylinder with its
    /// standard rod and a standard stroke, a mass, friction, valve lines (ISO 6358 C and b),
    /// dead volumes and a supply of 4-8 bar gauge from rules of thumb with seeded draws, and a
    /// [design] whose target is the stop of a reference design simulated to its steady cycle
    /// (so a design reaches it) with limits a margin above that design's. Every value's comment
    /// says where it comes from. Files: machine-0001.toml, ... and catalogue.json (the main
    /// figures of each). The same --count and --seed give the same bytes; machine k of a seed
    /// is the same in a catalogue of any size. Nothing is written until every machine is made.
    Generate(CatalogueGenerateArgs),
}

/// `recovol catalogue generate --count N --seed S --out DIR`.
#[derive(Debug, Args)]
pub struct CatalogueGenerateArgs {
    /// How many machines (1 to 100000).
    #[arg(long, value_name = "N", value_parser = parse_count)]
    pub count: usize,
    /// The seed of the generator (a whole number, 0 to 2^64 - 1).
    #[arg(long, value_name = "S")]
    pub seed: u64,
    /// The folder to write: created (with its parent) when absent; an existing folder must be
    /// empty, unless --force.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Write into an existing folder that is not empty: its machine-*.toml and catalogue.json
    /// are replaced (each file atomically) and machine files beyond --count removed; other
    /// files are left alone.
    #[arg(long)]
    pub force: bool,
}

/// `--count` of `catalogue generate`: 1 to 100000.
fn parse_count(text: &str) -> Result<usize, String> {
    let max = recovol_inverse::studies::catalogue::MAX_COUNT;
    match text.trim().parse::<usize>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!(
            "a catalogue holds 1 to {max} machines: give a whole number in that range"
        )),
    }
}

/// Set up `tracing` on stderr (plain text, coloured only on a terminal): `-q` errors only, default warnings, `-v` info, `-vv` debug,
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
    // Colour codes only for a terminal: a pipe or a log file gets plain text.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .without_time()
        .with_target(false)
        .try_init();
}

/// `--data FILE.csv` read: its errors (which name the line and the column) are input errors.
pub fn load_data(
    path: &std::path::Path,
    ambient_pa: f64,
) -> anyhow::Result<recovol_inverse::calibration::measurements::Measurements> {
    use recovol_inverse::calibration::measurements;
    measurements::load(path, ambient_pa).map_err(|e| {
        let msg = match &e {
            recovol_inverse::error::MeasurementError::Io { .. } => e.to_string(),
            _ => format!("{}: {e}", path.display()),
        };
        crate::InputError(anyhow::anyhow!(msg)).into()
    })
}

impl MapArgs {
    /// The map request of these flags (validated by their value parsers).
    pub fn request(&self) -> MapRequest {
        MapRequest {
            precharge: self.precharge,
            volume: self.volume,
            solve_switch: self.solve_switch,
            target_x_m: self.target_x.map(|x| x.m),
            stroke_only: self.stroke_only,
        }
    }
}

impl CalibrateArgs {
    /// The solver settings of these flags.
    pub fn request(&self) -> CalibrateRequest {
        CalibrateRequest {
            starts: self.starts,
            alpha: self.alpha,
        }
    }
}

impl DesignArgs {
    /// The design request of these flags (validated by their value parsers).
    pub fn request(&self) -> DesignRequest {
        DesignRequest {
            target_x: self.target_x.map(Into::into),
            payload: self.payload,
            grid: self.grid,
            starts: self.starts,
            stroke_only: self.stroke_only,
            confidence: self.confidence,
        }
    }

    /// The request's optimiser, with `--data` (checked against the config's
    /// [calibration.fit]) for x_stop's interval.
    pub fn optimizer(&self, params: &recovol_model::Params) -> anyhow::Result<Optimizer> {
        let interval = crate::interval::options(self.calibration_data.as_deref(), params)?;
        self.request()
            .optimizer(interval)
            .map_err(|e| crate::InputError(e.into()).into())
    }
}
