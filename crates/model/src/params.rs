//! Validated plant parameters, SI units throughout (pressures absolute).
//!
//! `config/` turns a TOML file (with unit strings) into these values; the plant in
//! `plant.rs` reads only these. Field names carry their unit so a reader never guesses.

use serde::Serialize;

/// Air as an ideal gas (docs/model.md "Chambers").
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Gas {
    /// k, the ratio of specific heats (1.4 for air).
    pub adiabatic_index: f64,
    /// R in J/(kg K) (287.05 for air).
    pub gas_constant_j_kg_k: f64,
}

/// ISO 8778 reference ("ANR", standard reference atmosphere) pressure p_0, Pa.
pub const ANR_PRESSURE_PA: f64 = 100_000.0;
/// ISO 8778 reference temperature T_0, K.
pub const ANR_TEMPERATURE_K: f64 = 293.15;

impl Gas {
    /// Density at the ISO 8778 reference state, rho_0 = p_0 / (R T_0), kg/m^3 (docs/model.md
    /// "Air drawn"): the ISO 6358 law's rho_0, and the divisor that turns a mass into free air.
    pub fn anr_density(&self) -> f64 {
        ANR_PRESSURE_PA / (self.gas_constant_j_kg_k * ANR_TEMPERATURE_K)
    }
}

impl Default for Gas {
    fn default() -> Self {
        Gas {
            adiabatic_index: 1.4,
            gas_constant_j_kg_k: 287.05,
        }
    }
}

/// `[machine]`: the moving table as the cylinder sees it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Machine {
    /// Reduced moving mass m (the paper's 34 kg), kg.
    pub mass_kg: f64,
    /// Dry (Coulomb) friction P0, N; also the static friction.
    pub dry_friction_n: f64,
    /// Viscous friction coefficient k_v, N s/m.
    pub viscous_friction_n_s_m: f64,
    /// k_s, the pressure-dependent seal friction (docs/model.md "Motion"): the dry friction
    /// grows by k_s |p_W - p_E| F_p, a fraction of the pressure force across the piston
    /// (dimensionless, default 0: friction independent of the pressures).
    pub seal_friction: f64,
    /// Constant load force opposing the stroke, N (default 0).
    pub load_force_n: f64,
    /// Machine coordinate of the piston's start, m (default 0): every position in
    /// configs and results is `coordinate_offset_m + piston displacement`.
    pub coordinate_offset_m: f64,
}

/// `[cylinder]`: geometry and rating.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cylinder {
    pub bore_m: f64,
    pub rod_m: f64,
    pub stroke_m: f64,
    /// V01, the piston-side dead volume, m^3.
    pub dead_volume_work_m3: f64,
    /// V02, the rod-side dead volume, m^3.
    pub dead_volume_exhaust_m3: f64,
    /// p_E0, the exhaust cavity's pressure at the start, Pa (default: ambient).
    pub initial_pressure_exhaust_pa: f64,
    /// Highest pressure the cylinder is rated for, Pa absolute (default 10 barg).
    pub rated_pressure_pa: f64,
    /// What a single stroke starts from (default: the configured state).
    pub initial_state: InitialState,
}

/// The gas state a single stroke starts from (docs/model.md "The stroke, as events", Start).
/// A cycle carries its own state from cycle to cycle and does not read this.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialState {
    /// W at p_B, E at p_E0, A at p_PB, all at T_B (default).
    Configured,
    /// W and E as the machine's periodic steady cycle leaves them at the start of its forward
    /// stroke, with A set to (p_PB, T_B) before every stroke, as a test bench sets the
    /// precharge between the runs of a running machine.
    SteadyCycle,
}

impl Cylinder {
    /// Piston area F_p = pi D^2 / 4, m^2.
    pub fn piston_area_m2(&self) -> f64 {
        std::f64::consts::PI * self.bore_m * self.bore_m / 4.0
    }
    /// Annular rod-side area F_R = F_p - pi d^2 / 4, m^2.
    pub fn rod_side_area_m2(&self) -> f64 {
        self.piston_area_m2() - std::f64::consts::PI * self.rod_m * self.rod_m / 4.0
    }
}

/// A reservoir at fixed state: the supply line or the atmosphere.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Reservoir {
    pub pressure_pa: f64,
    pub temperature_k: f64,
}

/// One line's flow law, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "law", rename_all = "kebab-case")]
pub enum Orifice {
    /// The paper's form (eqs 2-3): G = mu f p_u sqrt(2k/((k-1) R T_u)) sqrt(phi(sigma)).
    MuF {
        /// Effective area f, m^2.
        area_m2: f64,
        /// Flow coefficient mu in (0, 1].
        flow_coefficient: f64,
    },
    /// ISO 6358: G = C rho_0 p_u sqrt(T_0/T_u) psi(sigma).
    Iso6358 {
        /// Sonic conductance C, m^3/(s Pa).
        sonic_conductance_m3_s_pa: f64,
        /// Critical pressure ratio b in [0, 1).
        critical_ratio: f64,
        /// Subsonic exponent m (0.5 by default).
        exponent: f64,
    },
}

/// `[lines]`: the three pneumatic lines of docs/model.md.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Lines {
    /// Line 1, supply S -> working cavity W.
    pub supply: Orifice,
    /// Line 2, exhaust cavity E -> atmosphere B.
    pub exhaust: Orifice,
    /// Line 3, exhaust cavity E <-> additional volume A (defaults to the exhaust line).
    pub recovery: Orifice,
}

/// Where the additional volume's precharge comes from (docs/model.md "Air drawn").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PrechargeSource {
    /// Left by the previous deceleration: costs no supply air.
    Recovered,
    /// Filled from the supply before the stroke: needs p_PB <= p_M.
    Supply,
}

/// How line 3 connects E and A after the switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Connection {
    /// Line 3 is an orifice like the others (default).
    Orifice,
    /// The paper's closed form, eq 8 (for comparison with its theory column).
    PaperEq8,
}

/// `[recovery]`: the design settings of the back-pressure brake.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Recovery {
    /// V_A, m^3.
    pub volume_m3: f64,
    /// p_PB, Pa absolute.
    pub precharge_pa: f64,
    /// x_SP in machine coordinates (offset included), m.
    pub switch_at_m: f64,
    pub precharge_source: PrechargeSource,
    pub connection: Connection,
    /// Fixed delay between reaching x_SP and the valves switching, s.
    pub valve_delay_s: f64,
}

/// `[heat]`: optional wall heat exchange (off unless the table is present).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Heat {
    /// Heat transfer coefficient h, W/(m^2 K).
    pub coefficient_w_m2_k: f64,
    /// Wall temperature, K (default: ambient).
    pub wall_temperature_k: f64,
}

/// `[cycle]`: the return stroke on the recovered air and the two dwells (docs/model.md
/// "The cycle").
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cycle {
    /// Dwell at the stop before the main valve reverses, s (default 0).
    pub dwell_stop_s: f64,
    /// Dwell at home before the next forward stroke, s (default 0.5).
    pub dwell_home_s: f64,
    /// x_R, the return switch, machine coordinates like `recovery.switch_at_m`, m (default:
    /// the home position `machine.coordinate_offset_m`, so the recovered air drives the table
    /// all the way home). Line 3 closes there and A keeps the next cycle's precharge.
    pub return_switch_at_m: f64,
}

impl Default for Cycle {
    fn default() -> Self {
        Cycle {
            dwell_stop_s: 0.0,
            dwell_home_s: 0.5,
            return_switch_at_m: 0.0,
        }
    }
}

/// `[solver]`: integrator settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Solver {
    /// Relative tolerance (default 1e-6: x_stop then lies within 1e-7 m of a run at 1e-12).
    pub rtol: f64,
    /// Absolute tolerance on the scaled state (default 1e-9).
    pub atol: f64,
    /// Step budget of each integration segment of a stroke (each friction mode and phase
    /// between events; default 100_000): beyond it the run is an error.
    pub max_steps: usize,
    /// Width of the band below sigma = 1 where orifice laws are linearised (default 1e-3).
    pub linear_band: f64,
    /// Longest simulated time of one stroke, s (default 1000 s, beyond the slowest creeping
    /// actuator; the step budget is what bounds the work): a stroke still moving then is an error.
    pub max_time_s: f64,
}

impl Default for Solver {
    fn default() -> Self {
        Solver {
            rtol: 1e-6,
            atol: 1e-9,
            max_steps: 100_000,
            linear_band: 1e-3,
            max_time_s: 1000.0,
        }
    }
}

/// A closed interval `[lo, hi]` in SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bounds {
    pub lo: f64,
    pub hi: f64,
}

/// `[design.limits]`: what the machine tolerates (all optional).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Limits {
    /// Highest allowed pressure in the exhaust cavity and the additional volume, Pa absolute.
    pub peak_pressure_pa: Option<f64>,
    /// Highest allowed deceleration magnitude, m/s^2.
    pub peak_deceleration_m_s2: Option<f64>,
    /// Longest allowed time from start to stop, s.
    pub stroke_time_s: Option<f64>,
    /// The table must hold at the stop (no rebound).
    pub must_hold: bool,
    /// Longest allowed cycle time (forward, dwells, return), s.
    pub cycle_time_s: Option<f64>,
    /// Highest allowed speed of the table when the return reaches home (the end cap), m/s.
    pub return_impact_velocity_m_s: Option<f64>,
}

/// `[design]`: the inverse problem's target and search box.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Design {
    /// Target stop coordinate (machine coordinates), m.
    pub target_x_m: f64,
    /// Allowed |x_stop - target|, m.
    pub tolerance_m: f64,
    pub precharge_pa: Bounds,
    pub volume_m3: Bounds,
    /// Switching coordinate bounds (machine coordinates), m.
    pub switch_at_m: Bounds,
    /// Return switch x_R bounds (machine coordinates), m: when given, the optimiser chooses
    /// x_R as well; otherwise `cycle.return_switch_at_m` is kept.
    pub return_switch_at_m: Option<Bounds>,
    pub limits: Limits,
}

/// `[economics]`: what a stroke's air costs (for reports).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Economics {
    pub cycles_per_hour: f64,
    /// Compressor specific energy, kWh per normal m^3 (ISO 8778).
    pub specific_energy_kwh_nm3: f64,
    /// Price of electrical energy, currency units per kWh.
    pub energy_price_per_kwh: f64,
    /// Currency label (e.g. "EUR").
    pub currency: String,
    /// Operating hours per year.
    pub hours_per_year: f64,
}

/// `[calibration]`: bounds for `recovol calibrate`, keyed by config key path, and the fit that
/// calibrated the config.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Calibration {
    /// (key path, bounds in SI) in the order the config lists them.
    pub bounds: Vec<(String, Bounds)>,
    /// `[calibration.fit]`: what `recovol calibrate --write-config` recorded (None for a config
    /// that was not calibrated that way).
    pub fit: Option<Fit>,
}

/// `[calibration.fit]`: a least-squares fit of config keys to measured stops, recorded with the
/// config so that x_stop's interval needs nothing but the config: the keys, their values, the
/// linearised covariance s² (JᵀJ)⁺ of the values and its degrees of freedom, and the data.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Fit {
    /// The data file, as given to `--data`.
    pub data: String,
    /// SHA-256 of the data file's bytes, 64 lowercase hex digits.
    pub data_sha256: String,
    /// The fitted parameter keys, in `--fit` order.
    pub keys: Vec<String>,
    /// The fitted values, SI, one per key.
    pub values: Vec<f64>,
    /// The covariance of the values, SI: entry (i, j) in the unit of key i times that of key j.
    pub covariance: Vec<Vec<f64>>,
    /// Residual degrees of freedom of the fit, N - D (rows minus keys): s² has them.
    pub dof: usize,
}

impl Fit {
    /// The standard error of key `i`: the square root of its variance.
    pub fn std_error(&self, i: usize) -> f64 {
        self.covariance[i][i].max(0.0).sqrt()
    }
}

/// Everything a stroke simulation (and the inverse problems on it) needs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Params {
    pub machine: Machine,
    pub cylinder: Cylinder,
    pub supply: Reservoir,
    pub ambient: Reservoir,
    pub lines: Lines,
    pub recovery: Recovery,
    pub gas: Gas,
    pub heat: Option<Heat>,
    pub solver: Solver,
    pub cycle: Cycle,
    pub design: Option<Design>,
    pub economics: Option<Economics>,
    pub calibration: Option<Calibration>,
}
