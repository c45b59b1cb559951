//! The sign-off report's numbers (`recovol report`): the design of `recovol optimize` and what
//! a reviewer needs around it.
//!
//! [`build`] calls [`Optimizer::optimize`] once, on the same problem `recovol optimize` builds
//! from the same inputs, and keeps its [`DesignResult`] untouched: every design number in the
//! report is that result, formatted. Around it, with the chosen settings:
//!
//! * traces: the stroke of the design with its trajectory, and the plain cylinder (no recovery:
//!   the switch moved beyond the stroke end, so the exhaust vents throughout) up to x_stop;
//! * a design map over the `[design]` box of (p_PB, V_A): x_stop at the chosen switching point
//!   (one stroke per point), and the air with the switching point solved per point for the
//!   target as the optimiser does ([`Optimizer::evaluate`]); all points in parallel;
//! * the trade-off: the optimisation re-run (in parallel) for a sweep of
//!   `design.limits.stroke_time` values between the fastest design seen on the map and the
//!   design that ignores the stroke time;
//! * robustness: x_stop over the payload range and under +/-20 % dry (and viscous) friction and
//!   +/-10 % flow coefficients;
//! * provenance: what the config's comments and `[calibration]` table say about where each
//!   plant value comes from and, for values written by `recovol calibrate`, the adequacy test
//!   of the config against the data it names.
//!
//! Everything is deterministic: the same inputs give the same numbers whatever the thread count.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;
use sha2::{Digest, Sha256};

use recovol_inverse::adequacy::{adequacy_test, AdequacyReport};
use recovol_inverse::design::{DesignProblem, DesignResult, Optimizer, Payload, StopCoordinates};
use recovol_inverse::measurements;
use recovol_inverse::InverseError;
use recovol_model::config::{key_comments, key_dim, param_keys, CalibrationNote, Comments};
use recovol_model::orifice::{anr_density, Orifice};
use recovol_model::{simulate, ModelError, Outcome, Params, Sample, SimOptions, SimResult};

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The optimisation (or setting up its problem) failed.
    #[error(transparent)]
    Inverse(Box<InverseError>),
    /// A simulation of the chosen design failed.
    #[error("simulating the chosen design: {0}")]
    Model(Box<ModelError>),
    /// Drawing a plot failed.
    #[error("drawing {what}: {message}")]
    Plot { what: String, message: String },
    /// Options out of range.
    #[error("{0}")]
    BadInput(String),
}

impl From<InverseError> for ReportError {
    fn from(e: InverseError) -> Self {
        ReportError::Inverse(Box::new(e))
    }
}

impl From<ModelError> for ReportError {
    fn from(e: ModelError) -> Self {
        ReportError::Model(Box::new(e))
    }
}

impl ReportError {
    /// Whether the user's input is at fault (exit 2).
    pub fn is_input_error(&self) -> bool {
        match self {
            ReportError::Inverse(e) => e.is_input_error(),
            ReportError::Model(e) if matches!(**e, ModelError::Config(_)) => true,
            ReportError::BadInput(_) => true,
            ReportError::Model(_) | ReportError::Plot { .. } => false,
        }
    }
}

/// How much the report computes beyond the design.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    /// Points per axis of the design map (default 21).
    pub map_points: usize,
    /// Points of the trade-off sweep, the chosen design included (default 6).
    pub pareto_points: usize,
    /// Significance level of the adequacy test (default 0.05).
    pub alpha: f64,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            map_points: 21,
            pareto_points: 6,
            alpha: 0.05,
        }
    }
}

/// Who made the report, from what.
#[derive(Clone, Debug, Serialize)]
pub struct Header {
    /// The machine, as the config's first comment line names it (else the file name).
    pub machine: String,
    pub config_path: String,
    /// SHA-256 of the config file's bytes, hex.
    pub config_sha256: String,
    pub recovol_version: String,
    /// UTC, `YYYY-MM-DD hh:mm:ss UTC`.
    pub date_utc: String,
    pub command_line: String,
    /// The `--set KEY=VALUE` overrides, as given.
    pub overrides: Vec<String>,
}

/// What `build` needs besides the parameters.
#[derive(Clone, Debug)]
pub struct Inputs<'a> {
    /// The config as loaded, `--set` overrides applied.
    pub params: &'a Params,
    pub payload: Payload,
    /// `--target-x`, machine coordinates, m.
    pub target_x_m: Option<f64>,
    /// The config file's text (for the provenance of each value).
    pub config_text: &'a str,
    /// Where the config lives (to find a calibration's data file named relative to it).
    pub config_dir: Option<PathBuf>,
    /// The keys set by `--set`.
    pub override_keys: Vec<String>,
    pub header: Header,
    /// The optimiser, as `recovol optimize` would set it up for the same flags.
    pub optimizer: Optimizer,
}

/// The report: the design exactly as `optimize` returns it, and the rest.
#[derive(Clone, Debug)]
pub struct SignOff {
    pub design: DesignResult,
    pub extras: Extras,
}

/// `report.json`: every field of `recovol optimize --json`, plus `report`.
#[derive(Serialize)]
pub struct ReportJson<'a> {
    #[serde(flatten)]
    pub design: &'a DesignResult,
    pub report: &'a Extras,
}

impl SignOff {
    pub fn json(&self) -> ReportJson<'_> {
        ReportJson {
            design: &self.design,
            report: &self.extras,
        }
    }
}

/// Everything in the report beyond the design result.
#[derive(Clone, Debug, Serialize)]
pub struct Extras {
    pub header: Header,
    pub geometry: Geometry,
    pub limits_configured: LimitsConfigured,
    pub air: Air,
    pub traces: Traces,
    pub map: DesignMap,
    pub pareto: Pareto,
    pub robustness: Robustness,
    pub provenance: Provenance,
    /// Wall time of each stage, s.
    pub timing: Timing,
}

#[derive(Clone, Debug, Serialize)]
pub struct Geometry {
    pub piston_area_m2: f64,
    pub rod_side_area_m2: f64,
    /// The paper's hh: V_A / F_R, m.
    pub hh_m: f64,
    pub stroke_m: f64,
    pub coordinate_offset_m: f64,
    pub bore_m: f64,
    pub rod_m: f64,
    pub supply_pressure_pa: f64,
    pub ambient_pressure_pa: f64,
    pub precharge_source: String,
    pub connection: String,
    /// The design box.
    pub precharge_bounds_pa: [f64; 2],
    pub volume_bounds_m3: [f64; 2],
    pub switch_at_bounds_m: [f64; 2],
}

/// The configured limits (for the trade-off and robustness checks).
#[derive(Clone, Debug, Serialize)]
pub struct LimitsConfigured {
    pub peak_pressure_pa: Option<f64>,
    pub peak_deceleration_m_s2: Option<f64>,
    pub stroke_time_s: Option<f64>,
    pub must_hold: bool,
}

/// Air per stroke in normal litres and, with `[economics]`, per hour and per year.
#[derive(Clone, Debug, Serialize)]
pub struct Air {
    /// rho_ANR, kg/m3 (ISO 8778: 100 kPa, 293.15 K).
    pub anr_density_kg_m3: f64,
    pub supply_nl: f64,
    pub precharge_nl: f64,
    /// Supply plus precharge (= `free_air_nl` of the design).
    pub total_nl: f64,
    pub baseline_nl: f64,
    /// Null when the config has no `[economics]`.
    pub economics: Option<Economics>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Economics {
    pub cycles_per_hour: f64,
    pub hours_per_year: f64,
    pub specific_energy_kwh_nm3: f64,
    pub energy_price_per_kwh: f64,
    pub currency: String,
    pub design_nm3_per_hour: f64,
    pub baseline_nm3_per_hour: f64,
    pub saved_nm3_per_hour: f64,
    pub design_nm3_per_year: f64,
    pub baseline_nm3_per_year: f64,
    pub saved_nm3_per_year: f64,
    pub design_kwh_per_year: f64,
    pub baseline_kwh_per_year: f64,
    pub saved_kwh_per_year: f64,
    pub design_cost_per_year: f64,
    pub baseline_cost_per_year: f64,
    pub saved_cost_per_year: f64,
}

/// The strokes drawn in the Figure 2 style plots.
#[derive(Clone, Debug, Serialize)]
pub struct Traces {
    /// The payload the traces are at, kg (the nominal one).
    pub mass_kg: f64,
    pub design: Vec<Sample>,
    /// Whether re-simulating the design with its trajectory gave exactly `simulate` of the
    /// design result (it must: the same deterministic computation).
    pub design_matches_result: bool,
    /// The plain cylinder (no recovery) up to x_stop (or its end of stroke).
    pub baseline: Vec<Sample>,
    pub baseline_outcome: Outcome,
    /// When the plain cylinder reaches x_stop, s, and its velocity there, m/s.
    pub baseline_t_at_x_stop_s: Option<f64>,
    pub baseline_v_at_x_stop_m_s: Option<f64>,
    /// Supply air the plain cylinder has drawn by then, kg.
    pub baseline_air_at_x_stop_kg: Option<f64>,
    pub t_switch_s: Option<f64>,
    pub x_switch_m: f64,
    pub t_stop_s: Option<f64>,
    pub x_stop_m: Option<f64>,
}

/// The design map over the `[design]` box.
#[derive(Clone, Debug, Serialize)]
pub struct DesignMap {
    /// The switching point of the x_stop map (the chosen one), m.
    pub switch_at_m: f64,
    pub mass_kg: f64,
    pub precharge_pa: Vec<f64>,
    pub volume_m3: Vec<f64>,
    /// `points[i][j]` at `precharge_pa[i]`, `volume_m3[j]`.
    pub points: Vec<Vec<MapPoint>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct MapPoint {
    /// At the chosen switching point: the outcome and, if stopped, x_stop.
    pub outcome: Option<Outcome>,
    pub x_stop_m: Option<f64>,
    /// With the switching point solved for the target (None: out of reach).
    pub solved_switch_at_m: Option<f64>,
    /// Air per stroke there, kg (NaN when out of reach).
    pub solved_air_kg: f64,
    /// Every limit and the payload tolerance met there.
    pub solved_feasible: bool,
    /// The stroke at the solved switching point (nominal payload): its time and whether it
    /// meets every limit but the stroke time.
    pub solved_stroke_time_s: Option<f64>,
    pub solved_other_limits_met: bool,
}

/// The least air for each stroke time.
#[derive(Clone, Debug, Serialize)]
pub struct Pareto {
    /// The stroke-time limits swept, s, ascending, and the optimum under each; then the chosen
    /// design under the configured limit and, if that limit binds, the design without one.
    pub points: Vec<ParetoPoint>,
    /// The design without any stroke-time limit (the right end of the front).
    pub free_stroke_time_s: Option<f64>,
    /// The fastest stroke seen on the design map that meets the other limits, s.
    pub fastest_on_map_s: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ParetoPoint {
    /// The stroke-time limit the optimum was found under (null: none).
    pub stroke_time_limit_s: Option<f64>,
    /// Null when no design meets that limit (then `error` says why).
    pub stroke_time_s: Option<f64>,
    pub air_kg: Option<f64>,
    pub free_air_nl: Option<f64>,
    pub savings: Option<f64>,
    pub precharge_pa: Option<f64>,
    pub volume_m3: Option<f64>,
    pub switch_at_m: Option<f64>,
    pub error: Option<String>,
}

/// x_stop under the chosen settings when the plant differs from the config.
#[derive(Clone, Debug, Serialize)]
pub struct Robustness {
    pub x_stop_nominal_m: Option<f64>,
    pub target_x_m: f64,
    pub tolerance_m: f64,
    pub factors: Vec<Factor>,
    /// x_stop at each payload point of the design result (a range only).
    pub payload: Vec<PayloadStop>,
}

#[derive(Clone, Debug, Serialize)]
pub struct PayloadStop {
    pub mass_kg: f64,
    pub x_stop_m: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Factor {
    /// What varies (`machine.dry_friction`, ...).
    pub name: String,
    pub label: String,
    /// e.g. "-20 %", "+20 %".
    pub low_label: String,
    pub high_label: String,
    pub low: Perturbed,
    pub high: Perturbed,
}

#[derive(Clone, Debug, Serialize)]
pub struct Perturbed {
    /// The perturbed value (of the first key it changes), SI.
    pub value: f64,
    pub outcome: Option<Outcome>,
    pub x_stop_m: Option<f64>,
    pub t_stop_s: Option<f64>,
    pub peak_deceleration_m_s2: Option<f64>,
    pub holds: Option<bool>,
    pub error: Option<String>,
}

/// Where the plant's values come from.
#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    /// `calibrated` when any value was written by `recovol calibrate`, else `uncalibrated`.
    pub status: String,
    /// The config's opening comment.
    pub preamble: Vec<String>,
    pub entries: Vec<ValueSource>,
    /// `[calibration]` bounds, SI.
    pub calibration_bounds: Vec<(String, [f64; 2])>,
    /// The calibration's data, fit and test when the config names them.
    pub calibration: Option<CalibrationCheck>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ValueSource {
    pub key: String,
    /// As the config writes it.
    pub text: String,
    /// `paper`, `estimate`, `calibrated`, `override` or `unmarked`.
    pub source: String,
    pub comment: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct CalibrationCheck {
    /// The fitted keys and their values in the config (SI).
    pub fitted: Vec<(String, f64)>,
    /// The data file the config's notes name, as written.
    pub data_file: String,
    /// Where it was found (None: not found).
    pub data_path: Option<String>,
    pub data_sha256: Option<String>,
    /// The RMS the notes quote, m.
    pub quoted_rms_m: Option<f64>,
    /// Recomputed with the config as it is.
    pub rms_m: Option<f64>,
    pub rows: Vec<CalibrationRow>,
    pub adequacy: Option<AdequacyReport>,
    /// Why the check could not be done.
    pub error: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CalibrationRow {
    pub settings: Vec<(String, f64)>,
    pub replicates_m: Vec<f64>,
    pub mean_m: f64,
    pub model_m: Option<f64>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct Timing {
    pub optimize_s: f64,
    pub traces_s: f64,
    pub map_s: f64,
    pub pareto_s: f64,
    pub robustness_s: f64,
    pub provenance_s: f64,
    pub total_s: f64,
}

// ------------------------------------------------------------------------------------------

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// `YYYY-MM-DD hh:mm:ss UTC` of a time in seconds since the Unix epoch.
pub fn utc_date(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    // H. Hinnant's days-to-civil algorithm (proleptic Gregorian calendar).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        secs / 3600,
        secs % 3600 / 60,
        secs % 60
    )
}

/// The current time as [`utc_date`] formats it.
pub fn now_utc() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    utc_date(s)
}

/// The machine's name: the config's first comment line, else `fallback`.
pub fn machine_name(config_text: &str, fallback: &str) -> String {
    for line in config_text.lines() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if let Some(c) = t.strip_prefix('#') {
            let c = c.trim();
            if !c.is_empty() {
                return c.trim_end_matches(':').to_string();
            }
            continue;
        }
        break;
    }
    fallback.to_string()
}

// ------------------------------------------------------------------------------------------

/// Make the report's numbers. Calls [`Optimizer::optimize`] once for the design.
pub fn build(inputs: &Inputs, opts: &ReportOptions) -> Result<SignOff, ReportError> {
    if !(2..=200).contains(&opts.map_points) {
        return Err(ReportError::BadInput(format!(
            "the design map needs 2 to 200 points per axis, not {}",
            opts.map_points
        )));
    }
    if !(2..=50).contains(&opts.pareto_points) {
        return Err(ReportError::BadInput(format!(
            "the trade-off needs 2 to 50 stroke times, not {}",
            opts.pareto_points
        )));
    }
    let started = Instant::now();
    let mut timing = Timing::default();
    let params = inputs.params;
    let optimizer = inputs.optimizer.clone();
    let problem = make_problem(params, inputs.payload, inputs.target_x_m)?;
    let design = optimizer.optimize(&problem)?;
    timing.optimize_s = started.elapsed().as_secs_f64();

    let lap = Instant::now();
    let nominal_mass = nominal_mass(&design, inputs.payload);
    let at_design = with_settings(params, &design, nominal_mass);
    let traces = traces(&at_design, &design)?;
    timing.traces_s = lap.elapsed().as_secs_f64();

    let lap = Instant::now();
    let map = design_map(
        &optimizer,
        &problem,
        params,
        &design,
        nominal_mass,
        opts.map_points,
    );
    timing.map_s = lap.elapsed().as_secs_f64();

    let lap = Instant::now();
    let pareto = pareto(
        &optimizer,
        params,
        &problem,
        inputs.payload,
        &design,
        &map,
        opts,
    );
    timing.pareto_s = lap.elapsed().as_secs_f64();

    let lap = Instant::now();
    let robustness = robustness(&at_design, &design, inputs.payload);
    timing.robustness_s = lap.elapsed().as_secs_f64();

    let lap = Instant::now();
    let provenance = provenance(
        params,
        inputs.config_text,
        inputs.config_dir.as_deref(),
        &inputs.override_keys,
        opts.alpha,
    );
    timing.provenance_s = lap.elapsed().as_secs_f64();

    let d = problem.design();
    let cyl = &params.cylinder;
    let fr = cyl.rod_side_area_m2();
    let geometry = Geometry {
        piston_area_m2: cyl.piston_area_m2(),
        rod_side_area_m2: fr,
        hh_m: design.settings.volume_m3 / fr,
        stroke_m: cyl.stroke_m,
        coordinate_offset_m: params.machine.coordinate_offset_m,
        bore_m: cyl.bore_m,
        rod_m: cyl.rod_m,
        supply_pressure_pa: params.supply.pressure_pa,
        ambient_pressure_pa: params.ambient.pressure_pa,
        precharge_source: enum_name(&params.recovery.precharge_source),
        connection: enum_name(&params.recovery.connection),
        precharge_bounds_pa: [d.precharge_pa.lo, d.precharge_pa.hi],
        volume_bounds_m3: [d.volume_m3.lo, d.volume_m3.hi],
        switch_at_bounds_m: [d.switch_at_m.lo, d.switch_at_m.hi],
    };
    let limits_configured = LimitsConfigured {
        peak_pressure_pa: d.limits.peak_pressure_pa,
        peak_deceleration_m_s2: d.limits.peak_deceleration_m_s2,
        stroke_time_s: d.limits.stroke_time_s,
        must_hold: d.limits.must_hold,
    };
    let air = air(params, &design);
    timing.total_s = started.elapsed().as_secs_f64();
    Ok(SignOff {
        design,
        extras: Extras {
            header: inputs.header.clone(),
            geometry,
            limits_configured,
            air,
            traces,
            map,
            pareto,
            robustness,
            provenance,
            timing,
        },
    })
}

/// The problem exactly as `recovol optimize` builds it.
fn make_problem(
    params: &Params,
    payload: Payload,
    target_x_m: Option<f64>,
) -> Result<DesignProblem, ReportError> {
    let mut problem = DesignProblem::new(params.clone(), payload)?;
    if let Some(t) = target_x_m {
        problem = problem.with_target(t)?;
    }
    Ok(problem)
}

fn enum_name<T: Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// The payload point at which the design result reports air and `simulate` (the point
/// closest to the nominal payload, as the optimiser picks it).
fn nominal_mass(design: &DesignResult, payload: Payload) -> f64 {
    let nominal = payload.nominal();
    design
        .payloads_kg
        .iter()
        .copied()
        .min_by(|a, b| (a - nominal).abs().total_cmp(&(b - nominal).abs()))
        .unwrap_or(nominal)
}

fn with_settings(params: &Params, design: &DesignResult, mass_kg: f64) -> Params {
    let mut p = params.clone();
    p.recovery.precharge_pa = design.settings.precharge_pa;
    p.recovery.volume_m3 = design.settings.volume_m3;
    p.recovery.switch_at_m = design.settings.switch_at_m;
    p.machine.mass_kg = mass_kg;
    p
}

fn air(params: &Params, design: &DesignResult) -> Air {
    let rho = anr_density(&params.gas);
    let nl = |kg: f64| kg / rho * 1e3;
    let total_nl = design.free_air_nl;
    let baseline_nl = nl(design.baseline_air_kg);
    let economics = params.economics.as_ref().map(|e| {
        let per_hour = |nl: f64| nl * e.cycles_per_hour / 1e3;
        let (dh, bh) = (per_hour(total_nl), per_hour(baseline_nl));
        let (dy, by) = (dh * e.hours_per_year, bh * e.hours_per_year);
        let kwh = |nm3: f64| nm3 * e.specific_energy_kwh_nm3;
        let cost = |nm3: f64| kwh(nm3) * e.energy_price_per_kwh;
        Economics {
            cycles_per_hour: e.cycles_per_hour,
            hours_per_year: e.hours_per_year,
            specific_energy_kwh_nm3: e.specific_energy_kwh_nm3,
            energy_price_per_kwh: e.energy_price_per_kwh,
            currency: e.currency.clone(),
            design_nm3_per_hour: dh,
            baseline_nm3_per_hour: bh,
            saved_nm3_per_hour: bh - dh,
            design_nm3_per_year: dy,
            baseline_nm3_per_year: by,
            saved_nm3_per_year: by - dy,
            design_kwh_per_year: kwh(dy),
            baseline_kwh_per_year: kwh(by),
            saved_kwh_per_year: kwh(by - dy),
            design_cost_per_year: cost(dy),
            baseline_cost_per_year: cost(by),
            saved_cost_per_year: cost(by - dy),
        }
    });
    Air {
        anr_density_kg_m3: rho,
        supply_nl: nl(design.supply_air_kg),
        precharge_nl: nl(design.precharge_air_kg),
        total_nl,
        baseline_nl,
        economics,
    }
}

fn with_trajectory() -> SimOptions {
    SimOptions {
        trajectory: true,
        ..SimOptions::default()
    }
}

fn traces(at_design: &Params, design: &DesignResult) -> Result<Traces, ReportError> {
    let stroke = simulate(at_design, &with_trajectory())?;
    let matches = stroke.result == design.simulate;
    if !matches {
        tracing::warn!("the design re-simulated with its trajectory differs from the result");
    }
    // The plain cylinder: the valves never switch, so lines 1 and 2 stay open and the exhaust
    // vents throughout.
    let base = simulate(
        at_design,
        &SimOptions {
            plain_cylinder: true,
            ..with_trajectory()
        },
    )?;
    let x_stop = design.simulate.x_stop_m;
    let mut baseline = base.trajectory;
    let mut reach = (None, None, None);
    if let Some(xs) = x_stop {
        if let Some(k) = baseline.iter().position(|s| s.x_m >= xs) {
            if k > 0 {
                let (a, b) = (baseline[k - 1], baseline[k]);
                let f = if b.x_m > a.x_m {
                    (xs - a.x_m) / (b.x_m - a.x_m)
                } else {
                    1.0
                };
                let cut = lerp_sample(&a, &b, f);
                baseline.truncate(k);
                baseline.push(cut);
                reach = (Some(cut.t_s), Some(cut.v_m_s), Some(cut.supply_air_kg));
            }
        }
    }
    Ok(Traces {
        mass_kg: at_design.machine.mass_kg,
        design: stroke.trajectory,
        design_matches_result: matches,
        baseline,
        baseline_outcome: base.result.outcome,
        baseline_t_at_x_stop_s: reach.0,
        baseline_v_at_x_stop_m_s: reach.1,
        baseline_air_at_x_stop_kg: reach.2,
        t_switch_s: design.simulate.t_switch_s,
        x_switch_m: design.settings.switch_at_m,
        t_stop_s: design.simulate.t_stop_s,
        x_stop_m: x_stop,
    })
}

fn lerp_sample(a: &Sample, b: &Sample, f: f64) -> Sample {
    let l = |x: f64, y: f64| x + (y - x) * f;
    Sample {
        t_s: l(a.t_s, b.t_s),
        x_m: l(a.x_m, b.x_m),
        v_m_s: l(a.v_m_s, b.v_m_s),
        a_m_s2: l(a.a_m_s2, b.a_m_s2),
        p_w_pa: l(a.p_w_pa, b.p_w_pa),
        p_e_pa: l(a.p_e_pa, b.p_e_pa),
        p_a_pa: l(a.p_a_pa, b.p_a_pa),
        t_w_k: l(a.t_w_k, b.t_w_k),
        t_e_k: l(a.t_e_k, b.t_e_k),
        t_a_k: l(a.t_a_k, b.t_a_k),
        supply_air_kg: l(a.supply_air_kg, b.supply_air_kg),
    }
}

fn axis(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi <= lo {
        return vec![lo];
    }
    (0..n)
        .map(|i| {
            if i + 1 == n {
                hi
            } else {
                lo + (hi - lo) * i as f64 / (n - 1) as f64
            }
        })
        .collect()
}

/// Whether a stroke meets every configured limit except the stroke time.
fn other_limits_met(params: &Params, r: &SimResult) -> bool {
    let Some(d) = &params.design else {
        return true;
    };
    let l = &d.limits;
    r.outcome == Outcome::Stopped
        && l.peak_pressure_pa
            .is_none_or(|lim| r.peak_pressure_exhaust_pa <= lim)
        && l.peak_deceleration_m_s2
            .is_none_or(|lim| r.peak_deceleration_m_s2 <= lim)
        && (!l.must_hold || r.holds == Some(true))
}

fn design_map(
    optimizer: &Optimizer,
    problem: &DesignProblem,
    params: &Params,
    design: &DesignResult,
    mass_kg: f64,
    n: usize,
) -> DesignMap {
    let d = problem.design();
    let ps = axis(d.precharge_pa.lo, d.precharge_pa.hi, n);
    let vs = axis(d.volume_m3.lo, d.volume_m3.hi, n);
    let cells: Vec<(usize, usize)> = (0..ps.len())
        .flat_map(|i| (0..vs.len()).map(move |j| (i, j)))
        .collect();
    let at = |p: f64, v: f64, x: f64| {
        let mut q = params.clone();
        q.recovery.precharge_pa = p;
        q.recovery.volume_m3 = v;
        q.recovery.switch_at_m = x;
        q.machine.mass_kg = mass_kg;
        q
    };
    let computed: Vec<MapPoint> = cells
        .par_iter()
        .map(|&(i, j)| {
            let (p, v) = (ps[i], vs[j]);
            let fixed = simulate(
                &at(p, v, design.settings.switch_at_m),
                &SimOptions::default(),
            )
            .ok()
            .map(|s| s.result);
            let e = optimizer.evaluate(problem, p, v);
            let solved = e
                .switch_at_m
                .and_then(|x| simulate(&at(p, v, x), &SimOptions::default()).ok())
                .map(|s| s.result);
            MapPoint {
                outcome: fixed.as_ref().map(|r| r.outcome),
                x_stop_m: fixed.as_ref().and_then(|r| r.x_stop_m),
                solved_switch_at_m: e.switch_at_m,
                solved_air_kg: e.air_kg,
                solved_feasible: e.feasible,
                solved_stroke_time_s: solved.as_ref().and_then(|r| r.t_stop_s),
                solved_other_limits_met: solved
                    .as_ref()
                    .is_some_and(|r| other_limits_met(params, r)),
            }
        })
        .collect();
    let mut it = computed.into_iter();
    let points = (0..ps.len())
        .map(|_| it.by_ref().take(vs.len()).collect())
        .collect();
    DesignMap {
        switch_at_m: design.settings.switch_at_m,
        mass_kg,
        precharge_pa: ps,
        volume_m3: vs,
        points,
    }
}

/// The worst stroke time of a design result (over its payloads when the limit is set).
fn stroke_time_of(r: &DesignResult) -> Option<f64> {
    r.limits
        .iter()
        .find(|l| l.name == "stroke_time")
        .map(|l| l.value)
        .or(r.simulate.t_stop_s)
}

fn pareto(
    optimizer: &Optimizer,
    params: &Params,
    problem: &DesignProblem,
    payload: Payload,
    design: &DesignResult,
    map: &DesignMap,
    opts: &ReportOptions,
) -> Pareto {
    let base_design = problem.design().clone();
    let solve = |limit: Option<f64>| -> Result<DesignResult, ReportError> {
        let mut d = base_design.clone();
        d.limits.stroke_time_s = limit;
        let mut p = params.clone();
        p.design = Some(d);
        Ok(optimizer.optimize(&DesignProblem::new(p, payload)?)?)
    };
    // The right end: the design that ignores the stroke time (the chosen one, unless the
    // stroke-time limit binds).
    let binds = design.binding.iter().any(|b| b.name == "stroke_time");
    let mut free_result = None;
    let free = if base_design.limits.stroke_time_s.is_none() || !binds {
        stroke_time_of(design)
    } else {
        free_result = solve(None).ok();
        free_result.as_ref().and_then(stroke_time_of)
    };
    let fastest = map
        .points
        .iter()
        .flatten()
        .filter(|m| m.solved_other_limits_met)
        .filter_map(|m| m.solved_stroke_time_s)
        .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
    let Some(t_free) = free else {
        return Pareto {
            points: Vec::new(),
            free_stroke_time_s: None,
            fastest_on_map_s: fastest,
        };
    };
    // From the fastest stroke seen on the map to the free design's stroke time, which is not
    // re-solved: the chosen design (or, if the stroke-time limit binds, the free one) is that
    // end of the front.
    let t_lo = fastest.map_or(0.8 * t_free, |t| t).min(0.98 * t_free);
    let mut limits = axis(t_lo, t_free, opts.pareto_points);
    limits.pop();
    let solved: Vec<(f64, Result<DesignResult, ReportError>)> = limits
        .par_iter()
        .map(|&limit| (limit, solve(Some(limit))))
        .collect();
    let mut points: Vec<ParetoPoint> = solved
        .into_iter()
        .map(|(limit, r)| pareto_point(limit, r))
        .collect();
    let chosen_limit = base_design.limits.stroke_time_s.unwrap_or(f64::INFINITY);
    points.push(pareto_point(chosen_limit, Ok(design.clone())));
    if let Some(r) = free_result {
        points.push(pareto_point(f64::INFINITY, Ok(r)));
    }
    Pareto {
        points,
        free_stroke_time_s: Some(t_free),
        fastest_on_map_s: fastest,
    }
}

fn pareto_point(limit: f64, r: Result<DesignResult, ReportError>) -> ParetoPoint {
    match r {
        Ok(r) => ParetoPoint {
            stroke_time_limit_s: limit.is_finite().then_some(limit),
            stroke_time_s: stroke_time_of(&r),
            air_kg: Some(r.supply_air_kg + r.precharge_air_kg),
            free_air_nl: Some(r.free_air_nl),
            savings: Some(r.savings),
            precharge_pa: Some(r.settings.precharge_pa),
            volume_m3: Some(r.settings.volume_m3),
            switch_at_m: Some(r.settings.switch_at_m),
            error: None,
        },
        Err(e) => ParetoPoint {
            stroke_time_limit_s: limit.is_finite().then_some(limit),
            stroke_time_s: None,
            air_kg: None,
            free_air_nl: None,
            savings: None,
            precharge_pa: None,
            volume_m3: None,
            switch_at_m: None,
            error: Some(e.to_string()),
        },
    }
}

/// Scale the flow capacity of a line: mu (at most 1) or the sonic conductance.
fn scale_line(o: &mut Orifice, f: f64) {
    match o {
        Orifice::MuF {
            flow_coefficient, ..
        } => *flow_coefficient = (*flow_coefficient * f).min(1.0),
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa,
            ..
        } => *sonic_conductance_m3_s_pa *= f,
    }
}

fn line_capacity(o: &Orifice) -> f64 {
    match *o {
        Orifice::MuF {
            flow_coefficient, ..
        } => flow_coefficient,
        Orifice::Iso6358 {
            sonic_conductance_m3_s_pa,
            ..
        } => sonic_conductance_m3_s_pa,
    }
}

fn perturbed(p: &Params, value: f64) -> Perturbed {
    match simulate(p, &SimOptions::default()) {
        Ok(s) => Perturbed {
            value,
            outcome: Some(s.result.outcome),
            x_stop_m: s.result.x_stop_m,
            t_stop_s: s.result.t_stop_s,
            peak_deceleration_m_s2: Some(s.result.peak_deceleration_m_s2),
            holds: s.result.holds,
            error: None,
        },
        Err(e) => Perturbed {
            value,
            outcome: None,
            x_stop_m: None,
            t_stop_s: None,
            peak_deceleration_m_s2: None,
            holds: None,
            error: Some(e.to_string()),
        },
    }
}

type Change = Box<dyn Fn(&mut Params, f64) -> f64 + Sync>;

fn robustness(at_design: &Params, design: &DesignResult, payload: Payload) -> Robustness {
    let mut specs: Vec<(String, String, f64, Change)> = Vec::new();
    let (mass_lo, mass_hi, mass_label) = match payload {
        Payload::Range { lo, hi } => (
            lo,
            hi,
            format!("payload {lo} kg .. {hi} kg (the design range)"),
        ),
        Payload::Single(m) => (
            0.9 * m,
            1.1 * m,
            "payload +/-10 % (no range given)".to_string(),
        ),
    };
    specs.push((
        "machine.mass".into(),
        mass_label,
        f64::NAN,
        Box::new(move |p, s| {
            p.machine.mass_kg = if s < 0.0 { mass_lo } else { mass_hi };
            p.machine.mass_kg
        }),
    ));
    specs.push((
        "machine.dry_friction".into(),
        "dry friction P0 +/-20 %".into(),
        0.2,
        Box::new(|p, f| {
            p.machine.dry_friction_n *= f;
            p.machine.dry_friction_n
        }),
    ));
    specs.push((
        "machine.viscous_friction".into(),
        "viscous friction k_v +/-20 %".into(),
        0.2,
        Box::new(|p, f| {
            p.machine.viscous_friction_n_s_m *= f;
            p.machine.viscous_friction_n_s_m
        }),
    ));
    specs.push((
        "lines.supply".into(),
        "line 1 (supply) flow coefficient +/-10 %".into(),
        0.1,
        Box::new(|p, f| {
            scale_line(&mut p.lines.supply, f);
            line_capacity(&p.lines.supply)
        }),
    ));
    if at_design.lines.recovery == at_design.lines.exhaust {
        specs.push((
            "lines.exhaust+lines.recovery".into(),
            "rod-side port (lines 2 and 3) flow coefficient +/-10 %".into(),
            0.1,
            Box::new(|p, f| {
                scale_line(&mut p.lines.exhaust, f);
                scale_line(&mut p.lines.recovery, f);
                line_capacity(&p.lines.exhaust)
            }),
        ));
    } else {
        specs.push((
            "lines.exhaust".into(),
            "line 2 (exhaust) flow coefficient +/-10 %".into(),
            0.1,
            Box::new(|p, f| {
                scale_line(&mut p.lines.exhaust, f);
                line_capacity(&p.lines.exhaust)
            }),
        ));
        specs.push((
            "lines.recovery".into(),
            "line 3 (recovery) flow coefficient +/-10 %".into(),
            0.1,
            Box::new(|p, f| {
                scale_line(&mut p.lines.recovery, f);
                line_capacity(&p.lines.recovery)
            }),
        ));
    }
    specs.push((
        "lines.*".into(),
        "all flow coefficients together +/-10 %".into(),
        0.1,
        Box::new(|p, f| {
            scale_line(&mut p.lines.supply, f);
            scale_line(&mut p.lines.exhaust, f);
            scale_line(&mut p.lines.recovery, f);
            line_capacity(&p.lines.supply)
        }),
    ));
    let jobs: Vec<(usize, bool)> = (0..specs.len())
        .flat_map(|i| [(i, false), (i, true)])
        .collect();
    let results: Vec<Perturbed> = jobs
        .par_iter()
        .map(|&(i, high)| {
            let (_, _, rel, change) = &specs[i];
            let mut p = at_design.clone();
            let arg = if rel.is_nan() {
                if high {
                    1.0
                } else {
                    -1.0
                }
            } else if high {
                1.0 + rel
            } else {
                1.0 - rel
            };
            let value = change(&mut p, arg);
            perturbed(&p, value)
        })
        .collect();
    let mut it = results.into_iter();
    let factors = specs
        .iter()
        .map(|(name, label, rel, _)| {
            #[allow(clippy::expect_used)] // invariant: `results` holds two entries per spec
            let low = it.next().expect("two results per factor");
            #[allow(clippy::expect_used)] // invariant: as above
            let high = it.next().expect("two results per factor");
            let (low_label, high_label) = if rel.is_nan() {
                (format!("{mass_lo:.2} kg"), format!("{mass_hi:.2} kg"))
            } else {
                (
                    format!("-{:.0} %", rel * 100.0),
                    format!("+{:.0} %", rel * 100.0),
                )
            };
            Factor {
                name: name.clone(),
                label: label.clone(),
                low_label,
                high_label,
                low,
                high,
            }
        })
        .collect();
    let payload_stops = match &design.x_stop_m {
        StopCoordinates::Each(xs) => design
            .payloads_kg
            .iter()
            .zip(xs)
            .map(|(&m, &x)| PayloadStop {
                mass_kg: m,
                x_stop_m: x,
            })
            .collect(),
        StopCoordinates::One(_) => Vec::new(),
    };
    Robustness {
        x_stop_nominal_m: design.simulate.x_stop_m,
        target_x_m: design.target_x_m,
        tolerance_m: design.tolerance_m,
        factors,
        payload: payload_stops,
    }
}

// ------------------------------------------------------------------------------------------
// Provenance

const PLANT_TABLES: [&str; 9] = [
    "machine.",
    "cylinder.",
    "supply.",
    "ambient.",
    "lines.",
    "recovery.",
    "gas.",
    "heat.",
    "solver.",
];

fn provenance(
    params: &Params,
    text: &str,
    config_dir: Option<&Path>,
    override_keys: &[String],
    alpha: f64,
) -> Provenance {
    // The comments around each key, as `recovol calibrate --write-config` keeps them.
    let Comments {
        preamble,
        keys: lines,
    } = key_comments(text);
    let mut entries = Vec::new();
    let mut notes: Option<CalibrationNote> = None;
    let mut calibrated_keys = Vec::new();
    for l in &lines {
        if !PLANT_TABLES.iter().any(|t| l.key.starts_with(t)) {
            continue;
        }
        let both = format!("{} {}", l.above, l.trailing);
        // `recovol calibrate --write-config` notes each fitted value on its line
        // ("# calibrated +- SE: recovol calibrate --data ..."); a hand-edited config marks
        // them "CALIBRATED" in the comment above.
        let source = if l.trailing.starts_with("calibrated")
            || (!l.inherited && both.contains("CALIBRATED"))
        {
            calibrated_keys.push(l.key.clone());
            if notes.is_none() {
                notes = CalibrationNote::parse(&l.trailing);
            }
            "calibrated"
        } else if override_keys.iter().any(|k| k == &l.key) {
            "override"
        } else if both.contains("PAPER") {
            "paper"
        } else if both.contains("ENGINEERING ESTIMATE") {
            "estimate"
        } else {
            "unmarked"
        };
        let above = if l.inherited {
            format!("(with the key above) {}", l.above)
        } else {
            l.above.clone()
        };
        let comment = [above.as_str(), l.trailing.as_str()]
            .iter()
            .filter(|s| !s.is_empty())
            .copied()
            .collect::<Vec<_>>()
            .join(" ");
        entries.push(ValueSource {
            key: l.key.clone(),
            text: l.text.clone(),
            source: source.to_string(),
            comment,
        });
    }
    // Without per-line notes, the command may be quoted in the opening comment or above a key.
    if notes.is_none() && !calibrated_keys.is_empty() {
        let all = std::iter::once(preamble.join(" "))
            .chain(lines.iter().map(|l| format!("{} {}", l.above, l.trailing)));
        notes = all
            .filter(|c| c.contains("recovol calibrate"))
            .find_map(|c| CalibrationNote::parse(&c));
    }
    for k in override_keys {
        if !entries.iter().any(|e| &e.key == k) && PLANT_TABLES.iter().any(|t| k.starts_with(t)) {
            entries.push(ValueSource {
                key: k.clone(),
                text: params
                    .get_si(k)
                    .map(|v| format!("{v} (SI)"))
                    .unwrap_or_default(),
                source: "override".into(),
                comment: "set by --set on the command line".into(),
            });
        }
    }
    let calibration_bounds = params
        .calibration
        .as_ref()
        .map(|c| {
            c.bounds
                .iter()
                .map(|(k, b)| (k.clone(), [b.lo, b.hi]))
                .collect()
        })
        .unwrap_or_default();
    let calibration = notes.map(|n| {
        let fit = if n.fit.is_empty() {
            calibrated_keys.clone()
        } else {
            n.fit
        };
        calibration_check(params, &n.data_file, fit, n.rms_m, config_dir, alpha)
    });
    Provenance {
        status: if calibrated_keys.is_empty() {
            "uncalibrated".into()
        } else {
            "calibrated".into()
        },
        preamble,
        entries,
        calibration_bounds,
        calibration,
    }
}

fn calibration_check(
    params: &Params,
    data: &str,
    fit: Vec<String>,
    quoted_rms_m: Option<f64>,
    config_dir: Option<&Path>,
    alpha: f64,
) -> CalibrationCheck {
    let fitted: Vec<(String, f64)> = fit
        .iter()
        .filter(|k| key_dim(k).is_some() && param_keys().contains(&k.as_str()))
        .filter_map(|k| params.get_si(k).ok().map(|v| (k.clone(), v)))
        .collect();
    let mut check = CalibrationCheck {
        fitted,
        data_file: data.to_string(),
        data_path: None,
        data_sha256: None,
        quoted_rms_m,
        rms_m: None,
        rows: Vec::new(),
        adequacy: None,
        error: None,
    };
    let given = PathBuf::from(data);
    // As given (relative to where the command runs, as `recovol calibrate` took it), else
    // next to the config or in a folder above it.
    let mut candidates = vec![given.clone()];
    if given.is_relative() {
        if let Some(dir) = config_dir {
            candidates.extend(dir.ancestors().map(|a| a.join(&given)));
        }
    }
    let Some(path) = candidates.into_iter().find(|p| p.is_file()) else {
        check.error = Some(format!(
            "the data file {data} named by the calibration notes was not found (as given, or \
             next to the config or a folder above it): the fit cannot be re-checked here"
        ));
        return check;
    };
    check.data_path = Some(path.display().to_string());
    if let Ok(bytes) = std::fs::read(&path) {
        check.data_sha256 = Some(sha256_hex(&bytes));
    }
    let m = match measurements::load(&path, params.ambient.pressure_pa) {
        Ok(m) => m,
        Err(e) => {
            check.error = Some(format!("reading {}: {e}", path.display()));
            return check;
        }
    };
    let models: Vec<Option<f64>> = m
        .rows
        .par_iter()
        .map(|row| {
            let mut p = params.clone();
            for (k, v) in &row.settings {
                p.set_si(k, *v).ok()?;
            }
            let r = simulate(&p, &SimOptions::default()).ok()?.result;
            r.x_stop_m
        })
        .collect();
    check.rows = m
        .rows
        .iter()
        .zip(&models)
        .map(|(r, x)| CalibrationRow {
            settings: r.settings.clone(),
            replicates_m: r.replicates_m.clone(),
            mean_m: r.mean_m(),
            model_m: *x,
        })
        .collect();
    if models.iter().any(Option::is_none) {
        check.error = Some(
            "a measured row does not stop in the model with the config as it is: no adequacy \
             test"
                .into(),
        );
        return check;
    }
    let model: Vec<f64> = models.into_iter().flatten().collect();
    let n = model.len() as f64;
    check.rms_m = Some(
        (check
            .rows
            .iter()
            .zip(&model)
            .map(|(r, x)| (x - r.mean_m).powi(2))
            .sum::<f64>()
            / n)
            .sqrt(),
    );
    let reps: Vec<&[f64]> = m.rows.iter().map(|r| r.replicates_m.as_slice()).collect();
    match adequacy_test(&reps, &model, check.fitted.len(), alpha) {
        Ok(a) => check.adequacy = Some(a),
        Err(e) => check.error = Some(format!("adequacy test: {e}")),
    }
    check
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc_date(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc_date(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc_date(1_700_000_000), "2023-11-14 22:13:20 UTC");
        assert_eq!(utc_date(4_107_542_399), "2100-02-28 23:59:59 UTC");
    }

    #[test]
    fn sha256_of_abc() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn machine_name_is_the_opening_comment() {
        let text = "# Machine X: the test rig\n# second\n\n[machine]\nmass = \"34 kg\"\n";
        assert_eq!(machine_name(text, "f"), "Machine X: the test rig");
        assert_eq!(machine_name("[a]\n", "f"), "f");
    }

    #[test]
    fn axis_ends_exact() {
        let a = axis(0.1, 0.7, 4);
        assert_eq!(a.len(), 4);
        assert_eq!(a[0], 0.1);
        assert_eq!(a[3], 0.7);
        assert_eq!(axis(1.0, 1.0, 5), vec![1.0]);
    }
}
