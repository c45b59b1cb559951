//! The sign-off study (`recovol report`'s numbers): the design of `recovol optimize` and what
//! a reviewer needs around it; `recovol_report::signoff` formats what it returns.
//!
//! [`SignoffStudy::run`] calls [`Optimizer::optimize`] once, on the same problem `recovol optimize` builds
//! from the same inputs, and keeps its [`DesignResult`] untouched: every design number in the
//! report is that result, formatted. Around it, with the chosen settings:
//!
//! * what the design is judged by ([`Judge`]): its periodic steady cycle (the default) or, with
//!   `--stroke-only`, one stroke (the paper's view); every study below judges as the design was;
//! * traces: the design's steady cycle (or stroke) with its trajectory, and the plain cylinder's
//!   forward stroke (no recovery: the switch moved beyond the stroke end, so the exhaust vents
//!   throughout) up to x_stop;
//! * a design map over the `[design]` box of (p_PB, V_A): x_stop at the chosen switching point
//!   (one stroke per point), and the air with the switching point solved per point for the
//!   target as the optimiser does ([`Optimizer::evaluate`]); all points in parallel;
//! * the trade-off: the optimisation re-run (in parallel) for a sweep of
//!   `design.limits.stroke_time` values between the fastest design seen on the map and the
//!   design that ignores the stroke time;
//! * robustness: x_stop over the payload range and under +/-20 % dry (and viscous) friction and
//!   +/-10 % flow coefficients (under the cycle, each perturbed plant's steady cycle); for a
//!   calibrated config, x_stop's 95 % interval from the calibration (the design result's own,
//!   `recovol_inverse::uncertainty::interval`), its Monte Carlo check and the probability of stopping within
//!   the tolerance, as rows of the tornado and bands of the displacement plot;
//! * air: under the cycle, the air per steady cycle part by part (forward supply, return
//!   supply, regulator top-up) against the conventional cycle's, and the paper's single-stroke
//!   view of the same design beside it; `[economics]` prices the air per cycle;

use std::path::{Path, PathBuf};
use std::time::Instant;

use schemars::JsonSchema;
use serde::Serialize;
use sha2::{Digest, Sha256};

use recovol_model::air::{conventional_parts, free_air_nl};
use recovol_model::config::{key_comments, key_dim, param_keys, CalibrationNote, Comments};
use recovol_model::{Outcome, Params};

use crate::calibration as calibrate;
use crate::calibration::adequacy::AdequacyReport;
use crate::calibration::measurements::{self, Measurements};
use crate::design::{DesignProblem, DesignResult, Optimizer, Payload};
use crate::judge::Judge;
use crate::studies::map::{MapPoint as StudyPoint, MapStudy};
use crate::studies::robustness::{Robustness, RobustnessStudy};
use crate::studies::traces::{Traces, TracesStudy};
use crate::studies::tradeoff::{Pareto, TradeoffStudy};
use crate::studies::GridAxis;
use crate::InverseError;

/// How much the study computes beyond the design.
#[derive(Clone, Debug)]
pub struct SignoffOptions {
    /// Points per axis of the design map (default 21).
    pub map_points: usize,
    /// Points of the trade-off sweep, the chosen design included (default 6).
    pub pareto_points: usize,
    /// Significance level of the adequacy test (default 0.05).
    pub alpha: f64,
}

impl Default for SignoffOptions {
    fn default() -> Self {
        SignoffOptions {
            map_points: 21,
            pareto_points: 6,
            alpha: 0.05,
        }
    }
}

/// The measurements behind a calibrated config, for the provenance section's re-check.
#[derive(Clone, Debug)]
pub enum ProvenanceData {
    /// The CLI: the file the calibration notes name, as given (relative to where the command
    /// runs), else next to the config (this folder) or in a folder above it.
    Files { config_dir: Option<PathBuf> },
    /// The service: no path of the machine is read; the CSV text comes with the request, or
    /// the re-check says it was not given.
    Given(Option<String>),
}

/// What the study needs: the inputs of `recovol optimize` and the config's text and data.
#[derive(Clone, Debug)]
pub struct SignoffStudy<'a> {
    /// The config as loaded, `--set` overrides applied.
    pub params: &'a Params,
    pub payload: Payload,
    /// `--target-x`, machine coordinates, m.
    pub target_x_m: Option<f64>,
    /// The config file's text (for the provenance of each value).
    pub config_text: &'a str,
    /// Where the data file named by the config's calibration notes comes from.
    pub data: ProvenanceData,
    /// The keys set by `--set`.
    pub override_keys: Vec<String>,
    /// The optimiser, as `recovol optimize` would set it up for the same flags.
    pub optimizer: Optimizer,
    /// What designs are judged by (`--stroke-only`: one stroke).
    pub judge: Judge,
}

/// The study's numbers: the design exactly as `optimize` returns it, and the rest.
#[derive(Clone, Debug)]
pub struct SignoffResult {
    pub design: DesignResult,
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

#[derive(Clone, Debug, Serialize, JsonSchema)]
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
    /// The cycle: the return switch x_R (machine coordinates, m; the design's when it chose
    /// one) and the dwells at the stop and at home, s.
    pub return_switch_at_m: f64,
    pub dwell_stop_s: f64,
    pub dwell_home_s: f64,
    /// The design box.
    pub precharge_bounds_pa: [f64; 2],
    pub volume_bounds_m3: [f64; 2],
    pub switch_at_bounds_m: [f64; 2],
}

/// The configured limits (for the trade-off and robustness checks).
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct LimitsConfigured {
    pub peak_pressure_pa: Option<f64>,
    pub peak_deceleration_m_s2: Option<f64>,
    pub stroke_time_s: Option<f64>,
    pub must_hold: bool,
    /// The cycle's limits (they apply only when the design is judged by the cycle).
    pub cycle_time_s: Option<f64>,
    pub return_impact_velocity_m_s: Option<f64>,
}

/// The design's air in normal litres and, with `[economics]`, per hour and per year.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Air {
    /// rho_ANR, kg/m3 (ISO 8778: 100 kPa, 293.15 K).
    pub anr_density_kg_m3: f64,
    /// What the design's air is counted over (what it was judged by): `cycle` (per steady
    /// cycle, against the conventional cycle) or `stroke` (per stroke, against the throttled
    /// stroke).
    pub basis: Judge,
    /// The steady cycle's air, part by part against the conventional cycle's (null under
    /// `--stroke-only`).
    pub cycle: Option<CycleAirParts>,
    /// The stroke view, the paper's: the design's stroke (under the cycle, the steady cycle's
    /// forward stroke) against the throttled stroke over the same travel. Supply, precharge,
    /// their sum (= `free_air_nl` of the design) and the baseline, NL.
    pub supply_nl: f64,
    pub precharge_nl: f64,
    pub total_nl: f64,
    pub baseline_nl: f64,
    /// Null when the config has no `[economics]`.
    pub economics: Option<Economics>,
}

/// The air per steady cycle against docs/model.md's conventional cycle over the same travel.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct CycleAirParts {
    /// `forward_supply`, `return_supply`, `topup` and `total`, in that order: the bars of the
    /// air plot, each the design's (the design result's `steady.air`) beside the conventional
    /// cycle's.
    pub parts: Vec<AirPart>,
    /// 1 - design / conventional, per cycle (the design result's `steady.savings`).
    pub savings: f64,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct AirPart {
    pub part: String,
    pub label: String,
    pub design_kg: f64,
    pub design_nl: f64,
    /// The conventional cycle's share (its forward fill of W, its return fill of E; it has
    /// no top-up: null), kg and NL.
    pub conventional_kg: Option<f64>,
    pub conventional_nl: Option<f64>,
}

/// Air, energy and cost per hour and per year at `cycles_per_hour` machine cycles.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Economics {
    pub cycles_per_hour: f64,
    pub hours_per_year: f64,
    pub specific_energy_kwh_nm3: f64,
    pub energy_price_per_kwh: f64,
    pub currency: String,
    /// What the figures below price: `cycle` (the air per steady cycle against the
    /// conventional cycle's) or `stroke` (one stroke per cycle against the throttled stroke's).
    pub basis: Judge,
    #[serde(flatten)]
    pub priced: Priced,
    /// Under the cycle, for comparison: the paper's single-stroke view of the same design (its
    /// forward stroke against the throttled stroke, one stroke per cycle). Null under
    /// `--stroke-only`, where the figures above are that view.
    pub single_stroke: Option<Priced>,
}

/// One design air and its baseline, priced.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct Priced {
    /// The air per machine cycle priced, NL: the design's and its baseline's.
    pub design_nl_per_cycle: f64,
    pub baseline_nl_per_cycle: f64,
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

/// The design map over the `[design]` box.
#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct DesignMap {
    /// Whether the solved map was computed at every p_PB; false where the cycle makes the
    /// precharge (`"recovered"`): then each V_A's solved point, computed once at the configured
    /// p_PB, holds for every p_PB.
    pub solved_per_precharge: bool,
    /// The switching point of the x_stop map (the chosen one), m.
    pub switch_at_m: f64,
    pub mass_kg: f64,
    pub precharge_pa: Vec<f64>,
    pub volume_m3: Vec<f64>,
    /// `points[i][j]` at `precharge_pa[i]`, `volume_m3[j]`.
    pub points: Vec<Vec<MapPoint>>,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct MapPoint {
    /// At the chosen switching point: the outcome and, if stopped, x_stop.
    pub outcome: Option<Outcome>,
    pub x_stop_m: Option<f64>,
    /// With the switching point solved for the target (None: out of reach).
    pub solved_switch_at_m: Option<f64>,
    /// Air per stroke there, kg (the optimiser's figure: at the nearest end of the switch
    /// bounds when out of reach; NaN, written null, when the evaluation failed).
    #[schemars(with = "Option<f64>")]
    pub solved_air_kg: f64,
    /// Every limit and the payload tolerance met there.
    pub solved_feasible: bool,
    /// The stroke at the solved switching point (nominal payload): its time and whether it
    /// meets every limit but the stroke time.
    pub solved_stroke_time_s: Option<f64>,
    pub solved_other_limits_met: bool,
}

/// Where the plant's values come from.
#[derive(Clone, Debug, Serialize, JsonSchema)]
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

#[derive(Clone, Debug, Serialize, JsonSchema)]
pub struct ValueSource {
    pub key: String,
    /// As the config writes it.
    pub text: String,
    /// `paper`, `estimate`, `calibrated`, `override` or `unmarked`.
    pub source: String,
    pub comment: String,
}

#[derive(Clone, Debug, Serialize, JsonSchema)]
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

pub use crate::calibration::RecheckRow as CalibrationRow;

#[derive(Clone, Debug, Default, Serialize, JsonSchema)]
pub struct Timing {
    pub optimize_s: f64,
    pub traces_s: f64,
    pub map_s: f64,
    pub pareto_s: f64,
    pub robustness_s: f64,
    pub provenance_s: f64,
    pub total_s: f64,
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

// ------------------------------------------------------------------------------------------

impl SignoffStudy<'_> {
    /// Make the report's numbers. Calls [`Optimizer::optimize`] once for the design.
    pub fn run(&self, opts: &SignoffOptions) -> Result<SignoffResult, InverseError> {
        if !(2..=200).contains(&opts.map_points) {
            return Err(InverseError::BadInput(format!(
                "the design map needs 2 to 200 points per axis, not {}",
                opts.map_points
            )));
        }
        if !(2..=50).contains(&opts.pareto_points) {
            return Err(InverseError::BadInput(format!(
                "the trade-off needs 2 to 50 stroke times, not {}",
                opts.pareto_points
            )));
        }
        let started = Instant::now();
        let mut timing = Timing::default();
        let params = self.params;
        let optimizer = self.optimizer.clone();
        let problem = make_problem(params, self.payload, self.target_x_m, self.judge)?;
        let design = optimizer.optimize(&problem)?;
        timing.optimize_s = started.elapsed().as_secs_f64();

        let lap = Instant::now();
        let nominal_mass = nominal_mass(&design, self.payload);
        let mut at_nominal = params.clone();
        at_nominal.machine.mass_kg = nominal_mass;
        let at_design = design.settings.applied_to(&at_nominal);
        let traces = TracesStudy::new(at_design.clone(), &design).run()?;
        timing.traces_s = lap.elapsed().as_secs_f64();

        let lap = Instant::now();
        let map = design_map(&optimizer, &problem, &at_nominal, &design, opts.map_points)?;
        timing.map_s = lap.elapsed().as_secs_f64();

        let lap = Instant::now();
        let pareto = TradeoffStudy::new(&optimizer, params, &problem, self.payload, &design)
            .with_points(opts.pareto_points)?
            .with_fastest_stroke(match self.judge {
                Judge::Stroke => map.fastest_stroke_s(),
                // The map's stroke times are single strokes from the configured precharge
                // (MapStudy), not the steady cycle's: the sweep starts at 0.8 of the free design's.
                Judge::Cycle => None,
            })
            .run();
        timing.pareto_s = lap.elapsed().as_secs_f64();

        let lap = Instant::now();
        let robustness = RobustnessStudy::new(&at_design, &design, self.payload).run();
        timing.robustness_s = lap.elapsed().as_secs_f64();

        let lap = Instant::now();
        let provenance = provenance(
            params,
            self.config_text,
            &self.data,
            &self.override_keys,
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
            return_switch_at_m: at_design.cycle.return_switch_at_m,
            dwell_stop_s: params.cycle.dwell_stop_s,
            dwell_home_s: params.cycle.dwell_home_s,
            precharge_bounds_pa: [d.precharge_pa.lo, d.precharge_pa.hi],
            volume_bounds_m3: [d.volume_m3.lo, d.volume_m3.hi],
            switch_at_bounds_m: [d.switch_at_m.lo, d.switch_at_m.hi],
        };
        let limits_configured = LimitsConfigured {
            peak_pressure_pa: d.limits.peak_pressure_pa,
            peak_deceleration_m_s2: d.limits.peak_deceleration_m_s2,
            stroke_time_s: d.limits.stroke_time_s,
            must_hold: d.limits.must_hold,
            cycle_time_s: d.limits.cycle_time_s,
            return_impact_velocity_m_s: d.limits.return_impact_velocity_m_s,
        };
        let air = air(&at_design, &design);
        timing.total_s = started.elapsed().as_secs_f64();
        Ok(SignoffResult {
            design,
            geometry,
            limits_configured,
            air,
            traces,
            map,
            pareto,
            robustness,
            provenance,
            timing,
        })
    }
}

/// The problem exactly as `recovol optimize` builds it.
fn make_problem(
    params: &Params,
    payload: Payload,
    target_x_m: Option<f64>,
    judge: Judge,
) -> Result<DesignProblem, InverseError> {
    let mut problem = DesignProblem::new(params.clone(), payload)?.with_judge(judge);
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

/// The report's two maps over the `[design]` box at the nominal payload, both by
/// [`MapStudy`]: x_stop at the design's switching point, and the switch solved per point for
/// the problem's target by the report's optimiser.
fn design_map(
    optimizer: &Optimizer,
    problem: &DesignProblem,
    at_nominal: &Params,
    design: &DesignResult,
    n: usize,
) -> Result<DesignMap, InverseError> {
    let d = problem.design();
    let pa = GridAxis::spanning(
        "design.precharge",
        "Pa",
        d.precharge_pa.lo,
        d.precharge_pa.hi,
        n,
    )?;
    let va = GridAxis::spanning("design.volume", "m3", d.volume_m3.lo, d.volume_m3.hi, n)?;
    let names = ("design.precharge", "design.volume");
    let at_switch = design.settings.applied_to(at_nominal);
    let fixed = MapStudy::new(at_switch, pa, va)
        .with_axis_names(names.0, names.1)
        .run(None)?;
    // Where the cycle makes the precharge ("recovered"), p_PB only starts the first cycle: the
    // steady state, so the solved point, is the same at every p_PB of a column (the fixed
    // point does not depend on the start). The solved map is then computed at the configured
    // precharge once per V_A (as the optimiser, whose precharge axis is that one value) and
    // shown across the p_PB axis, instead of the same steady cycles n times over.
    let per_precharge = problem.judge().precharge_is_variable(at_nominal);
    let solved_pa = if per_precharge {
        pa
    } else {
        let p0 = at_nominal.recovery.precharge_pa;
        GridAxis::new("design.precharge", "Pa", p0, p0, 1)?
    };
    let solved = MapStudy::new(at_nominal.clone(), solved_pa, va)
        .with_axis_names(names.0, names.1)
        .with_problem(problem.clone())
        .with_optimizer(optimizer.clone())
        .run(None)?;
    let solved_rows = solved.rows();
    let points = fixed
        .rows()
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let s = solved_rows[if per_precharge { i } else { 0 }];
            f.iter().zip(s).map(|(f, s)| map_point(f, s)).collect()
        })
        .collect();
    Ok(DesignMap {
        solved_per_precharge: per_precharge,
        switch_at_m: design.settings.switch_at_m,
        mass_kg: at_nominal.machine.mass_kg,
        precharge_pa: pa.values(),
        volume_m3: va.values(),
        points,
    })
}

/// One cell of the report's maps from the fixed-switch and the solved-switch point.
fn map_point(fixed: &StudyPoint, solved: &StudyPoint) -> MapPoint {
    let outcome = match fixed.outcome.as_str() {
        "stopped" => Some(Outcome::Stopped),
        "end_of_stroke" => Some(Outcome::EndOfStroke),
        "no_motion" => Some(Outcome::NoMotion),
        _ => None,
    };
    let e = solved.evaluated.as_ref();
    let stopped = solved.outcome == "stopped";
    MapPoint {
        outcome,
        x_stop_m: fixed.x_stop_m,
        solved_switch_at_m: e.and_then(|e| e.switch_at_m),
        solved_air_kg: e.map_or(f64::NAN, |e| e.air_kg),
        solved_feasible: e.is_some_and(|e| e.feasible),
        solved_stroke_time_s: solved.stroke_time_s,
        solved_other_limits_met: stopped && solved.broken.iter().all(|&l| l == "stroke_time"),
    }
}

impl DesignMap {
    /// The fastest stroke on the solved map that meets every limit but the stroke time, s.
    pub fn fastest_stroke_s(&self) -> Option<f64> {
        self.points
            .iter()
            .flatten()
            .filter(|m| m.solved_other_limits_met)
            .filter_map(|m| m.solved_stroke_time_s)
            .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))))
    }
}

/// `at_design`: the plant at the design's settings and the nominal payload.
fn air(at_design: &Params, design: &DesignResult) -> Air {
    let rho = at_design.gas.anr_density();
    let nl = |kg: f64| free_air_nl(kg, &at_design.gas);
    let cycle = match (&design.steady, design.judged_by) {
        (Some(s), Judge::Cycle) => {
            let r = &s.result;
            let a = &r.air;
            let base = r.baseline_cycle_kg.unwrap_or(f64::NAN);
            // The forward share from its closed form; the return share the rest of the
            // model's conventional cycle, so that the two add up to it exactly.
            let travel = r.x_stop_m.unwrap_or(f64::NAN) - at_design.machine.coordinate_offset_m;
            let (fwd, _) = conventional_parts(at_design, travel);
            let part = |part: &str, label: &str, kg: f64, conv: Option<f64>| AirPart {
                part: part.to_string(),
                label: label.to_string(),
                design_kg: kg,
                design_nl: nl(kg),
                conventional_kg: conv,
                conventional_nl: conv.map(nl),
            };
            Some(CycleAirParts {
                parts: vec![
                    part(
                        "forward_supply",
                        "forward supply",
                        a.forward_supply_kg,
                        Some(fwd),
                    ),
                    part(
                        "return_supply",
                        "return supply",
                        a.return_supply_kg,
                        Some(base - fwd),
                    ),
                    part("topup", "regulator top-up", a.topup_kg, None),
                    part("total", "per cycle", a.total_kg, Some(base)),
                ],
                savings: r.savings.unwrap_or(f64::NAN),
            })
        }
        _ => None,
    };
    let stroke_total_nl = design.free_air_nl;
    let stroke_baseline_nl = nl(design.baseline_air_kg);
    let economics = at_design.economics.as_ref().map(|e| {
        let price = |design_nl: f64, baseline_nl: f64| {
            let per_hour = |nl: f64| nl * e.cycles_per_hour / 1e3;
            let (dh, bh) = (per_hour(design_nl), per_hour(baseline_nl));
            let (dy, by) = (dh * e.hours_per_year, bh * e.hours_per_year);
            let kwh = |nm3: f64| nm3 * e.specific_energy_kwh_nm3;
            let cost = |nm3: f64| kwh(nm3) * e.energy_price_per_kwh;
            Priced {
                design_nl_per_cycle: design_nl,
                baseline_nl_per_cycle: baseline_nl,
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
        };
        let stroke = price(stroke_total_nl, stroke_baseline_nl);
        let (basis, priced, single_stroke) = match (&cycle, design.steady.as_ref()) {
            (Some(c), Some(s)) => {
                let conv = c.parts.last().and_then(|p| p.conventional_nl);
                (
                    Judge::Cycle,
                    price(s.result.air.free_air_nl, conv.unwrap_or(f64::NAN)),
                    Some(stroke),
                )
            }
            _ => (Judge::Stroke, stroke, None),
        };
        Economics {
            cycles_per_hour: e.cycles_per_hour,
            hours_per_year: e.hours_per_year,
            specific_energy_kwh_nm3: e.specific_energy_kwh_nm3,
            energy_price_per_kwh: e.energy_price_per_kwh,
            currency: e.currency.clone(),
            basis,
            priced,
            single_stroke,
        }
    });
    Air {
        anr_density_kg_m3: rho,
        basis: if cycle.is_some() {
            Judge::Cycle
        } else {
            Judge::Stroke
        },
        cycle,
        supply_nl: nl(design.supply_air_kg),
        precharge_nl: nl(design.precharge_air_kg),
        total_nl: stroke_total_nl,
        baseline_nl: stroke_baseline_nl,
        economics,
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
    data: &ProvenanceData,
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
        calibration_check(params, &n.data_file, fit, n.rms_m, data, alpha)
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
    source: &ProvenanceData,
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
    let m = match source {
        ProvenanceData::Files { config_dir } => read_data_file(
            &mut check,
            config_dir.as_deref(),
            params.ambient.pressure_pa,
        ),
        ProvenanceData::Given(Some(text)) => {
            check.data_sha256 = Some(sha256_hex(text.as_bytes()));
            measurements::parse_measurements(text, params.ambient.pressure_pa)
                .map_err(|e| format!("reading the request's data: {e}"))
        }
        ProvenanceData::Given(None) => Err(format!(
            "the calibration notes name the data file {data}; the service reads no file of its \
             machine: send the CSV as the request's `data` to re-check the fit"
        )),
    };
    let m = match m {
        Ok(m) => m,
        Err(e) => {
            check.error = Some(e);
            return check;
        }
    };
    let recheck = calibrate::recheck(params, &m, check.fitted.len(), alpha);
    check.rows = recheck.rows;
    check.rms_m = recheck.rms_m;
    check.adequacy = recheck.adequacy;
    check.error = recheck.error;
    check
}

/// The CLI's data file: as given (relative to where the command runs, as `recovol calibrate`
/// took it), else next to the config or in a folder above it.
fn read_data_file(
    check: &mut CalibrationCheck,
    config_dir: Option<&Path>,
    ambient_pa: f64,
) -> Result<Measurements, String> {
    let data = check.data_file.clone();
    let given = PathBuf::from(&data);
    let mut candidates = vec![given.clone()];
    if given.is_relative() {
        if let Some(dir) = config_dir {
            candidates.extend(dir.ancestors().map(|a| a.join(&given)));
        }
    }
    let Some(path) = candidates.into_iter().find(|p| p.is_file()) else {
        return Err(format!(
            "the data file {data} named by the calibration notes was not found (as given, or \
             next to the config or a folder above it): the fit cannot be re-checked here"
        ));
    };
    check.data_path = Some(path.display().to_string());
    let bytes = std::fs::read(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    check.data_sha256 = Some(sha256_hex(&bytes));
    let text =
        String::from_utf8(bytes).map_err(|_| format!("{} is not UTF-8 text", path.display()))?;
    measurements::parse_measurements(&text, ambient_pa)
        .map_err(|e| format!("reading {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_abc() {
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
