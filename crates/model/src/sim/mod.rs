//! Simulation: one stroke (`stroke.rs`) and the cycle (`cycle/`), both one `Run` (`run.rs`) of
//! the plant's modes between events (docs/model.md "The stroke, as events", "The cycle"); here
//! the options and results they share. Arrows: `stroke` -> `cycle` -> `run`.

use schemars::JsonSchema;
use serde::Serialize;

use crate::ode::Stats;

pub mod cycle;
pub(crate) mod run;
mod stroke;

pub use stroke::simulate;

/// How a stroke ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// v returned to zero after the switch.
    Stopped,
    /// The piston reached the stroke end while still moving.
    EndOfStroke,
    /// The table never broke away.
    NoMotion,
}

/// Which integrator each mode uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum MethodChoice {
    /// Dormand-Prince in every mode until its stiffness test fires, Rodas4 from there (the
    /// measurements behind it: `docs/performance.md`).
    #[default]
    Auto,
    /// Rodas4 everywhere.
    Rodas4,
    /// Dormand-Prince everywhere.
    Dopri5,
}

/// Options of one simulation that are not part of the machine.
#[derive(Clone, Copy, Debug, Default)]
pub struct SimOptions {
    /// Record the trajectory at every accepted step and event.
    pub trajectory: bool,
    /// The plain cylinder: the valves never switch, so lines 1 and 2 stay open to the end
    /// (the conventional stroke that reports compare against).
    pub plain_cylinder: bool,
    /// Also integrate the energy and mass bookkeeping (friction work, enthalpy through the
    /// lines, heat, mass through lines 1 and 2) and report [`Diagnostics::balances`]: 14 states
    /// instead of 8, for the same steps and the same result (the bookkeeping is left out of
    /// the error norm), at about a third more time (`docs/performance.md`).
    pub balances: bool,
    pub method: MethodChoice,
    /// Most modes (segments) the stroke may take before it counts as a stick-slip loop
    /// ([`ModelError::StickSlip`]); `None`: 200. A smaller limit ends a stroke with that error
    /// at a chosen event (the tests reach it at the switch).
    pub max_segments: Option<usize>,
}

/// The result of `recovol simulate --json`: SI units, names carry the unit; null where a
/// field does not apply.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct SimResult {
    pub outcome: Outcome,
    /// Whether static friction holds the table at the stop (stopped only).
    pub holds: Option<bool>,
    /// Stop coordinate, machine coordinates (stopped only).
    pub x_stop_m: Option<f64>,
    pub t_stop_s: Option<f64>,
    /// When the valves switched (null if they never did).
    pub t_switch_s: Option<f64>,
    pub v_max_m_s: f64,
    /// Velocity at the stroke end (end_of_stroke only).
    pub impact_velocity_m_s: Option<f64>,
    pub peak_pressure_work_pa: f64,
    /// Highest pressure in the exhaust cavity (and the additional volume once connected).
    pub peak_pressure_exhaust_pa: f64,
    pub peak_deceleration_m_s2: f64,
    pub supply_air_kg: f64,
    pub precharge_air_kg: f64,
    /// Supply plus precharge air in normal litres (ISO 8778).
    pub free_air_nl: f64,
    /// The conventional throttled stroke over the same travel (stopped only).
    pub baseline_air_kg: Option<f64>,
    /// 1 - (supply + precharge) / baseline (stopped only).
    pub savings: Option<f64>,
    pub steps: usize,
    pub rhs_evaluations: usize,
}

/// One row of `--trajectory`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Sample {
    /// The cycle's leg (a cycle's trajectory only; no column for a stroke).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase: Option<Leg>,
    pub t_s: f64,
    /// Machine coordinate.
    pub x_m: f64,
    pub v_m_s: f64,
    pub a_m_s2: f64,
    pub p_w_pa: f64,
    pub p_e_pa: f64,
    pub p_a_pa: f64,
    pub t_w_k: f64,
    pub t_e_k: f64,
    pub t_a_k: f64,
    pub supply_air_kg: f64,
}

/// What the tests and benchmarks check beyond the result.
#[derive(Clone, Debug)]
pub struct Diagnostics {
    pub stats: Stats,
    /// Piston displacement at the end, m.
    pub x_end_m: f64,
    pub t_end_s: f64,
    /// Modes run (segments integrated).
    pub segments: usize,
    /// The balances, when [`SimOptions::balances`] asked for them.
    pub balances: Option<Balances>,
}

/// Mass and energy balances over the stroke (docs/model.md "Chambers"; the first law over W + E + A).
#[derive(Clone, Copy, Debug)]
pub struct Balances {
    /// Energy balance: change of kinetic + internal energy minus the work and heat that crossed
    /// the boundary, J (orifice connection only; NaN under eq 8).
    pub energy_residual_j: f64,
    /// Enthalpy that entered through line 1, J: the scale of the energy residual.
    pub energy_in_j: f64,
    /// Mass balance: change of the gas mass minus what the lines carried, kg.
    pub mass_residual_kg: f64,
    /// Total gas mass at the end, kg.
    pub gas_mass_kg: f64,
    /// Mass drawn from the supply, kg (the bookkeeping's integral of every flow from S).
    pub supply_in_kg: f64,
    /// Mass let out to the atmosphere, kg.
    pub atmosphere_out_kg: f64,
}

/// A simulated stroke.
#[derive(Clone, Debug)]
pub struct Stroke {
    pub result: SimResult,
    pub diagnostics: Diagnostics,
    /// Empty unless `SimOptions::trajectory`.
    pub trajectory: Vec<Sample>,
}

/// The parts of a cycle, as the trajectory's `phase` column names them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    Drive,
    Brake,
    DwellStop,
    RecoveredReturn,
    SuppliedReturn,
    DwellHome,
}
