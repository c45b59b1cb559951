//! The design map (`recovol map`): one simulated stroke at every point of a grid over the
//! precharge p_PB and the additional volume V_A, everything else as the config has it.
//!
//! * The switching point is the config's `recovery.switch_at` at every point
//!   ([`SwitchMode::Config`]), or, with [`SwitchMode::Solve`], the one that stops the table at
//!   the design target, solved per point as the optimiser does (`Optimizer::evaluate`); a
//!   point where no switching point within `design.switch_at` reaches the target is
//!   `unreachable`.
//! * Points run in parallel (rayon, on the current thread pool) and come back in grid order:
//!   precharge-major, row `k = i_precharge * n_volume + i_volume`, both axes ascending. Each
//!   point is independent and deterministic, so the map is the same whatever the thread count.
//! * A point whose simulation fails (a step budget exceeded, ...) is recorded with outcome
//!   `error` and the message; it does not abort the map.
//! * Progress: an optional callback gets `(done, total)` after each point (from any thread);
//!   the library prints nothing.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::Serialize;

use recovol_inverse::design::{DesignProblem, Optimizer, Payload};
use recovol_model::{simulate, Outcome, Params, SimOptions, SimResult};

/// Most points per axis (and so at most 1000 x 1000 strokes).
pub const MAX_POINTS_PER_AXIS: usize = 1000;

/// Why a map cannot be computed: always the caller's input.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("{0}")]
    BadInput(String),
}

/// One axis of the grid: `n` evenly spaced values from `lo` to `hi`, both ends included
/// (`n = 1` is the single value `lo`, which then must equal `hi`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GridAxis {
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl GridAxis {
    /// Validate: finite ends, `lo <= hi`, `1 <= n <= MAX_POINTS_PER_AXIS`, `lo == hi` only
    /// for `n = 1`. `name` and the SI `unit` go into the messages.
    pub fn new(name: &str, unit: &str, lo: f64, hi: f64, n: usize) -> Result<Self, MapError> {
        let bad = |why: String| Err(MapError::BadInput(format!("{name}: {why}")));
        if !(lo.is_finite() && hi.is_finite()) {
            return bad(format!("the ends must be finite, not {lo} and {hi}"));
        }
        if !(1..=MAX_POINTS_PER_AXIS).contains(&n) {
            return bad(format!(
                "the number of points must be 1 to {MAX_POINTS_PER_AXIS}, not {n}"
            ));
        }
        if lo > hi {
            return bad(format!(
                "LO {lo} {unit} is above HI {hi} {unit}: write LO..HI:N with LO <= HI \
                 (bare numbers are SI, {unit})"
            ));
        }
        if n == 1 && lo != hi {
            return bad(format!(
                "one point cannot span {lo} {unit}..{hi} {unit}: use N >= 2, or LO..LO:1"
            ));
        }
        if n > 1 && lo == hi {
            return bad(format!(
                "{n} points on the empty range {lo} {unit}..{hi} {unit}: use N = 1"
            ));
        }
        Ok(GridAxis { lo, hi, n })
    }

    /// The values, ascending; the last is exactly `hi`.
    pub fn values(&self) -> Vec<f64> {
        if self.n == 1 {
            return vec![self.lo];
        }
        (0..self.n)
            .map(|i| {
                if i + 1 == self.n {
                    self.hi
                } else {
                    self.lo + (self.hi - self.lo) * i as f64 / (self.n - 1) as f64
                }
            })
            .collect()
    }
}

/// Where the valves switch at each grid point.
#[derive(Clone, Debug)]
pub enum SwitchMode {
    /// The config's `recovery.switch_at` everywhere.
    Config,
    /// Solved per point for the design target (`Optimizer::evaluate`), at the config's mass.
    Solve {
        /// The target stop coordinate, m (None: `design.target_x` of the config).
        target_x_m: Option<f64>,
    },
}

/// The grid and how the switching point is chosen.
#[derive(Clone, Debug)]
pub struct MapSpec {
    pub precharge_pa: GridAxis,
    pub volume_m3: GridAxis,
    pub switch: SwitchMode,
}

/// One grid point: CSV row and JSON object. SI units; empty (CSV) or null (JSON) where a
/// field does not apply.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapPoint {
    /// Index along the precharge axis (0-based).
    pub i_precharge: usize,
    /// Index along the volume axis (0-based).
    pub i_volume: usize,
    pub precharge_pa: f64,
    pub volume_m3: f64,
    /// The switching point simulated (machine coordinates); empty when solving found none.
    pub switch_at_m: Option<f64>,
    /// `stopped`, `end_of_stroke`, `no_motion`, `unreachable` (no switching point reaches the
    /// target; solve mode only) or `error` (the simulation failed: see `error`).
    pub outcome: String,
    /// Whether static friction holds the table at the stop (stopped only).
    pub holds: Option<bool>,
    /// Stop coordinate, machine coordinates (stopped only).
    pub x_stop_m: Option<f64>,
    /// Time from the start to the stop, s (stopped only).
    pub stroke_time_s: Option<f64>,
    /// Velocity at the stroke end (end_of_stroke only).
    pub impact_velocity_m_s: Option<f64>,
    pub supply_air_kg: Option<f64>,
    pub precharge_air_kg: Option<f64>,
    /// Supply plus precharge air, kg.
    pub air_kg: Option<f64>,
    /// Supply plus precharge air in normal litres (ISO 8778).
    pub free_air_nl: Option<f64>,
    /// 1 - air / the throttled baseline's (stopped only).
    pub savings: Option<f64>,
    /// Highest pressure in the exhaust cavity and the additional volume, Pa absolute.
    pub peak_pressure_exhaust_pa: Option<f64>,
    /// Highest pressure in the working cavity, Pa absolute.
    pub peak_pressure_work_pa: Option<f64>,
    /// Highest deceleration magnitude, m/s^2.
    pub peak_deceleration_m_s2: Option<f64>,
    /// Solve mode: whether the point meets every `[design.limits]` at the solved switch.
    pub feasible: Option<bool>,
    /// The failure's message (outcome `error` only).
    pub error: Option<String>,
}

/// Column names of the CSV, in order (the fields of [`MapPoint`]).
pub const CSV_COLUMNS: [&str; 20] = [
    "i_precharge",
    "i_volume",
    "precharge_pa",
    "volume_m3",
    "switch_at_m",
    "outcome",
    "holds",
    "x_stop_m",
    "stroke_time_s",
    "impact_velocity_m_s",
    "supply_air_kg",
    "precharge_air_kg",
    "air_kg",
    "free_air_nl",
    "savings",
    "peak_pressure_exhaust_pa",
    "peak_pressure_work_pa",
    "peak_deceleration_m_s2",
    "feasible",
    "error",
];

/// The whole map (`recovol map --json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DesignMap {
    /// `config` (the config's recovery.switch_at everywhere) or `solved` (per point, for the target).
    pub switch_mode: &'static str,
    /// The config's recovery.switch_at (config mode: the switch simulated at every point), m.
    pub config_switch_at_m: f64,
    /// The target the switch was solved for (solved mode only), m.
    pub target_x_m: Option<f64>,
    /// The moving mass simulated, kg.
    pub mass_kg: f64,
    pub precharge_pa: GridAxis,
    pub volume_m3: GridAxis,
    /// `precharge-major`: row k = i_precharge * volume.n + i_volume.
    pub order: &'static str,
    pub points: Vec<MapPoint>,
}

impl DesignMap {
    /// The points as CSV (header row of [`CSV_COLUMNS`], one row per point in grid order).
    pub fn to_csv(&self) -> Result<Vec<u8>, csv::Error> {
        let mut w = csv::Writer::from_writer(Vec::new());
        if self.points.is_empty() {
            w.write_record(CSV_COLUMNS)?;
        }
        for p in &self.points {
            w.serialize(p)?;
        }
        w.into_inner().map_err(|e| e.into_error().into())
    }

    /// How many points had each outcome, in a fixed order (outcomes with no point left out).
    pub fn outcome_counts(&self) -> Vec<(&'static str, usize)> {
        [
            "stopped",
            "end_of_stroke",
            "no_motion",
            "unreachable",
            "error",
        ]
        .into_iter()
        .map(|o| (o, self.points.iter().filter(|p| p.outcome == o).count()))
        .filter(|&(_, n)| n > 0)
        .collect()
    }
}

/// A progress callback: `(done, total)` after each point, from any worker thread.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Check that both ends of both axes are valid plant settings for `params` (the plant's
/// ranges are intervals, so every point between them is too).
fn check_corners(params: &Params, spec: &MapSpec) -> Result<(), MapError> {
    for (key, axis, unit, scale) in [
        ("recovery.precharge", spec.precharge_pa, "kPa", 1e-3),
        ("recovery.volume", spec.volume_m3, "cm3", 1e6),
    ] {
        for v in [axis.lo, axis.hi] {
            let mut p = params.clone();
            p.set_si(key, v).map_err(|e| {
                MapError::BadInput(format!(
                    "the grid point {key} = {} {unit} is not a valid setting: {e}",
                    v * scale
                ))
            })?;
        }
    }
    Ok(())
}

/// Compute the map of `params` over `spec`, in parallel, in grid order.
pub fn compute(
    params: &Params,
    spec: &MapSpec,
    progress: Option<Progress<'_>>,
) -> Result<DesignMap, MapError> {
    check_corners(params, spec)?;
    let solve = match &spec.switch {
        SwitchMode::Config => None,
        SwitchMode::Solve { target_x_m } => {
            let mut problem =
                DesignProblem::new(params.clone(), Payload::Single(params.machine.mass_kg))
                    .map_err(|e| MapError::BadInput(format!("--solve-switch: {e}")))?;
            if let Some(t) = target_x_m {
                problem = problem
                    .with_target(*t)
                    .map_err(|e| MapError::BadInput(e.to_string()))?;
            }
            Some(problem)
        }
    };
    let pre = spec.precharge_pa.values();
    let vol = spec.volume_m3.values();
    let total = pre.len() * vol.len();
    let done = AtomicUsize::new(0);
    let optimizer = Optimizer::default();
    let points: Vec<MapPoint> = (0..total)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k / vol.len(), k % vol.len());
            let point = match &solve {
                None => at(
                    params,
                    i,
                    j,
                    pre[i],
                    vol[j],
                    params.recovery.switch_at_m,
                    None,
                ),
                Some(problem) => {
                    let e = optimizer.evaluate(problem, pre[i], vol[j]);
                    match e.switch_at_m {
                        Some(x_sp) => at(params, i, j, pre[i], vol[j], x_sp, Some(e.feasible)),
                        None => MapPoint {
                            outcome: "unreachable".into(),
                            feasible: Some(false),
                            ..empty(i, j, pre[i], vol[j], None)
                        },
                    }
                }
            };
            let n = done.fetch_add(1, Ordering::Relaxed) + 1;
            if let Some(cb) = progress {
                cb(n, total);
            }
            point
        })
        .collect();
    Ok(DesignMap {
        switch_mode: if solve.is_some() { "solved" } else { "config" },
        config_switch_at_m: params.recovery.switch_at_m,
        target_x_m: solve.as_ref().map(|p| p.design().target_x_m),
        mass_kg: params.machine.mass_kg,
        precharge_pa: spec.precharge_pa,
        volume_m3: spec.volume_m3,
        order: "precharge-major",
        points,
    })
}

fn empty(i: usize, j: usize, pre: f64, vol: f64, switch_at_m: Option<f64>) -> MapPoint {
    MapPoint {
        i_precharge: i,
        i_volume: j,
        precharge_pa: pre,
        volume_m3: vol,
        switch_at_m,
        outcome: String::new(),
        holds: None,
        x_stop_m: None,
        stroke_time_s: None,
        impact_velocity_m_s: None,
        supply_air_kg: None,
        precharge_air_kg: None,
        air_kg: None,
        free_air_nl: None,
        savings: None,
        peak_pressure_exhaust_pa: None,
        peak_pressure_work_pa: None,
        peak_deceleration_m_s2: None,
        feasible: None,
        error: None,
    }
}

/// Simulate one point.
fn at(
    params: &Params,
    i: usize,
    j: usize,
    pre: f64,
    vol: f64,
    x_sp: f64,
    feasible: Option<bool>,
) -> MapPoint {
    let mut p = params.clone();
    p.recovery.precharge_pa = pre;
    p.recovery.volume_m3 = vol;
    p.recovery.switch_at_m = x_sp;
    let base = MapPoint {
        feasible,
        ..empty(i, j, pre, vol, Some(x_sp))
    };
    match simulate(&p, &SimOptions::default()) {
        Ok(s) => from_result(base, &s.result),
        Err(e) => MapPoint {
            outcome: "error".into(),
            error: Some(e.to_string()),
            ..base
        },
    }
}

fn from_result(base: MapPoint, r: &SimResult) -> MapPoint {
    let outcome = match r.outcome {
        Outcome::Stopped => "stopped",
        Outcome::EndOfStroke => "end_of_stroke",
        Outcome::NoMotion => "no_motion",
    };
    MapPoint {
        outcome: outcome.into(),
        holds: r.holds,
        x_stop_m: r.x_stop_m,
        stroke_time_s: if r.outcome == Outcome::Stopped {
            r.t_stop_s
        } else {
            None
        },
        impact_velocity_m_s: r.impact_velocity_m_s,
        supply_air_kg: Some(r.supply_air_kg),
        precharge_air_kg: Some(r.precharge_air_kg),
        air_kg: Some(r.supply_air_kg + r.precharge_air_kg),
        free_air_nl: Some(r.free_air_nl),
        savings: r.savings,
        peak_pressure_exhaust_pa: Some(r.peak_pressure_exhaust_pa),
        peak_pressure_work_pa: Some(r.peak_pressure_work_pa),
        peak_deceleration_m_s2: Some(r.peak_deceleration_m_s2),
        ..base
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_values_include_both_ends() {
        let a = GridAxis::new("a", "m", 1.0, 2.0, 5).unwrap();
        assert_eq!(a.values(), vec![1.0, 1.25, 1.5, 1.75, 2.0]);
        assert_eq!(
            GridAxis::new("a", "m", 3.0, 3.0, 1).unwrap().values(),
            vec![3.0]
        );
        let b = GridAxis::new("b", "m", 0.1, 0.7, 7).unwrap().values();
        assert_eq!(*b.last().unwrap(), 0.7);
    }

    #[test]
    fn axis_rejects_bad_ranges() {
        assert!(GridAxis::new("a", "m", 2.0, 1.0, 5).is_err());
        assert!(GridAxis::new("a", "m", 1.0, 2.0, 0).is_err());
        assert!(GridAxis::new("a", "m", 1.0, 2.0, 1).is_err());
        assert!(GridAxis::new("a", "m", 1.0, 1.0, 3).is_err());
        assert!(GridAxis::new("a", "m", f64::NAN, 1.0, 3).is_err());
        assert!(GridAxis::new("a", "m", 1.0, 2.0, MAX_POINTS_PER_AXIS + 1).is_err());
    }

    #[test]
    fn csv_header_matches_the_documented_columns() {
        let m = DesignMap {
            switch_mode: "config",
            config_switch_at_m: 0.035,
            target_x_m: None,
            mass_kg: 34.0,
            precharge_pa: GridAxis::new("p", "Pa", 1e5, 1e5, 1).unwrap(),
            volume_m3: GridAxis::new("v", "m3", 1e-5, 1e-5, 1).unwrap(),
            order: "precharge-major",
            points: vec![empty(0, 0, 1e5, 1e-5, Some(0.035))],
        };
        let text = String::from_utf8(m.to_csv().unwrap()).unwrap();
        let header = text.lines().next().unwrap();
        assert_eq!(header, CSV_COLUMNS.join(","));
    }
}
