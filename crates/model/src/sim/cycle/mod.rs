//! The cycle (docs/model.md "The cycle"): the forward stroke from the state the previous cycle
//! left, the dwell at the stop, the return stroke on the recovered air (R1), the return switch
//! that isolates the additional volume with the next cycle's precharge, the supplied return
//! (R2), home and the dwell at home; then the periodic steady state (`steady.rs`) that a
//! design is judged by.
//!
//! One cycle is one `Run` of `sim/run.rs` (the same modes, events, integrator and logging) that
//! goes on after the forward stop through the legs of `legs.rs`.

use schemars::JsonSchema;
use serde::Serialize;

pub use super::Leg;
use super::{Balances, Sample, SimOptions, SimResult};
use crate::error::ModelError;
use crate::params::Params;
use crate::plant::{Plant, State, CORE, FULL, MA, ME, MW, PA, PE, PW};

mod bench;
mod legs;
mod steady;

pub(crate) use bench::steady_cycle_start;

pub use steady::{steady_state, Steady, SteadyOptions};

/// Longest a return leg (R1 or R2) may take before the return counts as `no_return`, s.
pub const RETURN_CAP_S: f64 = 20.0;

/// How a cycle ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CycleOutcome {
    /// Stopped forward, returned home and dwelt there: a whole cycle.
    Stopped,
    /// The forward stroke reached the stroke end while still moving (the end cap stopped it;
    /// the cycle went on from there).
    EndOfStroke,
    /// The table never broke away forward.
    NoMotion,
    /// The return never got home (a stall under supply, or a return leg over 20 s).
    NoReturn,
}

impl CycleOutcome {
    /// Whether the cycle ends at home with a state the next cycle can start from (a forward
    /// stroke that hit the stroke end still returns).
    pub fn hands_on(self) -> bool {
        matches!(self, CycleOutcome::Stopped | CycleOutcome::EndOfStroke)
    }

    /// The outcome as the JSON writes it (`no_return`).
    pub fn as_str(self) -> &'static str {
        match self {
            CycleOutcome::Stopped => "stopped",
            CycleOutcome::EndOfStroke => "end_of_stroke",
            CycleOutcome::NoMotion => "no_motion",
            CycleOutcome::NoReturn => "no_return",
        }
    }
}

/// Why the return switch fired (docs/model.md "The cycle", 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SwitchReason {
    /// x fell to x_R (or the table was already there when R1 began).
    Position,
    /// The table stuck during R1: the recovered air could no longer move it.
    Stick,
    /// R1 could not break away at all.
    NoBreakaway,
}

/// The state a cycle hands to the next: W, E and A at the start of the forward stroke (the
/// table at home, at rest). Pressures Pa absolute, masses kg.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Carried {
    pub p_w_pa: f64,
    pub m_w_kg: f64,
    pub p_e_pa: f64,
    pub m_e_kg: f64,
    pub p_a_pa: f64,
    pub m_a_kg: f64,
}

impl Carried {
    /// The configured first state: W at p_B, E at p_E0, A at p_PB, all at T_B.
    pub fn configured(params: &Params) -> Carried {
        Carried::of(&Plant::<CORE>::new(params).initial_state(params))
    }

    /// The carried part of a physical plant state.
    pub(crate) fn of<const N: usize>(z: &State<N>) -> Carried {
        Carried {
            p_w_pa: z[PW],
            m_w_kg: z[MW],
            p_e_pa: z[PE],
            m_e_kg: z[ME],
            p_a_pa: z[PA],
            m_a_kg: z[MA],
        }
    }

    /// The physical plant state at home, at rest, holding this.
    pub(crate) fn state<const N: usize>(&self) -> State<N> {
        let mut z = State::<N>::zeros();
        z[PW] = self.p_w_pa;
        z[MW] = self.m_w_kg;
        z[PE] = self.p_e_pa;
        z[ME] = self.m_e_kg;
        z[PA] = self.p_a_pa;
        z[MA] = self.m_a_kg;
        z
    }

    /// The six carried values in order (W, E, A; pressure then mass).
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.p_w_pa,
            self.m_w_kg,
            self.p_e_pa,
            self.m_e_kg,
            self.p_a_pa,
            self.m_a_kg,
        ]
    }

    pub fn from_array(a: [f64; 6]) -> Carried {
        Carried {
            p_w_pa: a[0],
            m_w_kg: a[1],
            p_e_pa: a[2],
            m_e_kg: a[3],
            p_a_pa: a[4],
            m_a_kg: a[5],
        }
    }

    /// Temperature of the additional volume's gas, K (V_A from `params`).
    pub fn precharge_temperature_k(&self, params: &Params) -> f64 {
        self.p_a_pa * params.recovery.volume_m3 / (self.m_a_kg * params.gas.gas_constant_j_kg_k)
    }

    /// Largest relative change of a carried value from `self` to `next`.
    pub fn relative_change(&self, next: &Carried) -> f64 {
        let (a, b) = (self.to_array(), next.to_array());
        a.iter()
            .zip(b.iter())
            .map(|(x, y)| ((y - x) / y).abs())
            .fold(0.0, f64::max)
    }
}

/// When and where the return switch fired.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct ReturnSwitch {
    pub t_s: f64,
    /// Machine coordinate.
    pub x_m: f64,
    pub reason: SwitchReason,
}

/// Air drawn in one cycle, kg (docs/model.md "The cycle", air per cycle).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct CycleAir {
    /// Through line 1 into W during the forward stroke.
    pub forward_supply_kg: f64,
    /// Through line 2 into E during R2 and the dwell at home.
    pub return_supply_kg: f64,
    /// The regulator's top-up of A (`precharge_source = "supply"` only).
    pub topup_kg: f64,
    pub total_kg: f64,
    /// The total in normal litres (ISO 8778).
    pub free_air_nl: f64,
}

/// One cycle, as `recovol cycle --json` prints it (SI; null where a field does not apply).
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct CycleResult {
    pub outcome: CycleOutcome,
    /// A at the start of the forward stroke: the precharge this cycle ran with.
    pub precharge_pa: f64,
    pub precharge_temperature_k: f64,
    pub x_stop_m: Option<f64>,
    pub t_stop_s: Option<f64>,
    pub return_switch: Option<ReturnSwitch>,
    pub home_time_s: Option<f64>,
    /// |v| when the return reaches home (the end cap), m/s.
    pub return_impact_velocity_m_s: Option<f64>,
    /// Home time + dwell at home.
    pub cycle_time_s: Option<f64>,
    /// Highest pressure in E (and A once connected) during the forward stroke and the dwell at
    /// the stop. In a cycle E starts the forward stroke at what the return left (about the
    /// supply pressure), so this is at least that; the brake's own peak is the next field.
    pub peak_pressure_exhaust_pa: f64,
    /// Highest pressure in E and A after the forward switch (the brake and the dwell at the
    /// stop).
    pub peak_pressure_brake_pa: f64,
    pub air: CycleAir,
    /// The conventional cycle over the same travel (stopped only).
    pub baseline_cycle_kg: Option<f64>,
    /// 1 - air per cycle / baseline (stopped only).
    pub savings: Option<f64>,
    pub steps: usize,
    pub rhs_evaluations: usize,
    /// The forward stroke as `simulate` reports a stroke (its air and savings the stroke's).
    pub forward: SimResult,
}

/// A simulated cycle.
#[derive(Clone, Debug)]
pub struct Cycle {
    pub result: CycleResult,
    /// What it hands to the next cycle.
    pub end: Carried,
    /// Balances over the cycle ([`SimOptions::balances`]; before the regulator's top-up).
    pub balances: Option<Balances>,
    /// Empty unless [`SimOptions::trajectory`]; every sample names its leg (`phase`).
    pub trajectory: Vec<Sample>,
}

/// Simulate one cycle of `params` from `start`.
pub fn simulate_cycle(
    params: &Params,
    start: &Carried,
    opts: &SimOptions,
) -> Result<Cycle, ModelError> {
    if opts.balances {
        legs::cycle::<FULL>(params, start, opts)
    } else {
        legs::cycle::<CORE>(params, start, opts)
    }
}
