//! One stroke as a sequence of modes switched by events (MODEL.md "The stroke, as events"):
//! stick until breakaway, drive, switch at x_SP (optionally after a valve delay), brake, stop.
//! Also the air drawn, the throttled baseline and the savings (MODEL.md "Air drawn").

use serde::Serialize;

use crate::error::ModelError;
use crate::ode::{Method, OdeError, Problem, Segment, Settings, Solver, Stats, MAX_EVENTS};
use crate::orifice::anr_density;
use crate::params::{Connection, Params, PrechargeSource};
use crate::plant::*;

/// How a stroke ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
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
    /// Dormand-Prince in every mode until its stiffness test fires, Rodas4 from there (see the
    /// `ode` module's docs for the measurements behind it).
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
    /// the error norm), at about a third more time (reference stroke: 119 against 91 µs).
    pub balances: bool,
    pub method: MethodChoice,
}

/// The result of `recovol simulate --json`: SI units, names carry the unit; null where a
/// field does not apply.
#[derive(Clone, Debug, PartialEq, Serialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Sample {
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

/// Mass and energy balances over the stroke (MODEL.md "Chambers"; the first law over W + E + A).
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
}

/// A simulated stroke.
#[derive(Clone, Debug)]
pub struct Stroke {
    pub result: SimResult,
    pub diagnostics: Diagnostics,
    /// Empty unless `SimOptions::trajectory`.
    pub trajectory: Vec<Sample>,
}

/// Most segments (mode changes) one stroke may take before it is declared stuck in a
/// stick-slip loop.
const MAX_SEGMENTS: usize = 200;

/// Steps after which an auto-chosen DOPRI5 segment counts as stiff and is redone with Rodas4:
/// a backstop for the stiffness test (the reference stroke's longest DOPRI5 segment takes ~30).
const STIFF_STEPS: usize = 3000;

/// Below this speed a decelerating table counts as stopped, m/s. An overdamped table creeping
/// towards the point where the net force equals the dry friction (or to equilibrium, without
/// dry friction) only approaches rest asymptotically and would never cross v = 0; where it
/// does cross, this fires about 1e-7 s earlier, moving x_stop by ~v^2 / 2a, some 1e-13 m.
const CREEP_SPEED_M_S: f64 = 1e-6;

#[derive(Clone, Copy, Default)]
struct Peaks {
    v_max: f64,
    p_w: f64,
    p_e: f64,
    decel: f64,
}

impl Peaks {
    fn update(&mut self, d: &Derived, phase: Phase) {
        self.v_max = self.v_max.max(d.v_m_s);
        self.p_w = self.p_w.max(d.p_w_pa);
        self.p_e = self.p_e.max(d.p_e_pa);
        if phase == Phase::Brake {
            self.p_e = self.p_e.max(d.p_a_pa);
        }
        self.decel = self.decel.max(-d.a_m_s2);
    }
}

/// Simulate one stroke of `params`.
pub fn simulate(params: &Params, opts: &SimOptions) -> Result<Stroke, ModelError> {
    if opts.balances {
        stroke::<FULL>(params, opts)
    } else {
        stroke::<CORE>(params, opts)
    }
}

/// `simulate` with the plant of `N` states.
fn stroke<const N: usize>(params: &Params, opts: &SimOptions) -> Result<Stroke, ModelError> {
    if crate::cancel::requested() {
        return Err(ModelError::Cancelled);
    }
    // Params built in code (not read from a config) get the same checks: a zero dead volume
    // or a NaN would otherwise become a numerical fault deep in the integrator. The full
    // validation allocates, so it runs only when this cheap screen fails.
    if !sizes_are_sane(params) {
        params.validate()?;
    }
    let plant = Plant::<N>::new(params);
    let settings = Settings::new(
        params.solver.rtol,
        params.solver.atol,
        params.solver.max_steps,
        params.solver.max_time_s,
    )?;
    let z0 = plant.initial_state(params);
    let offset = params.machine.coordinate_offset_m;
    let x_sp = params.recovery.switch_at_m - offset;
    let delay = params.recovery.valve_delay_s;

    let mut stats = Stats::default();
    let mut peaks = Peaks::default();
    let mut trajectory = Vec::new();
    let mut t = 0.0;
    let mut y = plant.rescale(&z0);
    let mut h: Option<f64> = None;
    let mut phase = Phase::Drive;
    let mut eq8: Option<Eq8> = None;
    let mut t_switch: Option<f64> = None;
    // The switch still to come: at x_SP, or at a time once x_SP is passed with a valve delay.
    let mut pending = if opts.plain_cylinder {
        None
    } else if x_sp > 0.0 {
        Some(EventKind::SwitchAt(x_sp))
    } else {
        Some(EventKind::SwitchTime(delay))
    };
    let mut motion = rest_motion(&plant, z0[PW], z0[PE], z0[X]);
    let mut segments = 0;
    // Whether DOPRI5 found the current mode stiff (Auto then runs it with Rodas4).
    let mut stiff = false;

    // The largest force the supply can ever produce: if it cannot beat static friction the
    // table never moves (and integrating towards that equilibrium would take forever).
    let max_force = (plant.supply_pressure_pa - plant.ambient_pressure_pa) * plant.piston_area_m2
        - plant.load_force_n;
    let mut outcome = None;
    if motion == Motion::Stick && max_force <= plant.dry_friction_n {
        outcome = Some(Outcome::NoMotion);
    }
    // Supply air drawn so far: W gains mass through line 1 only.
    let supply_air = |z: &State<N>| z[MW] - z0[MW];
    let record =
        |mode: &Mode<N>, t: f64, y: &State<N>, peaks: &mut Peaks, traj: &mut Vec<Sample>| {
            let z = plant.unscale(y);
            let d = mode.derived(&z);
            peaks.update(&d, mode.phase);
            if opts.trajectory {
                traj.push(sample(&d, t, supply_air(&z), offset));
            }
        };
    let mut impact = None;

    while outcome.is_none() {
        if matches!(pending, Some(EventKind::SwitchTime(ts)) if ts <= t) {
            // A switch due now (x_SP at the start, no delay).
            let z = plant.unscale(&y);
            eq8 = switch_state(&plant, &z);
            phase = Phase::Brake;
            t_switch = Some(t);
            pending = None;
        }
        if phase == Phase::Brake && motion == Motion::Stick {
            outcome = Some(Outcome::Stopped);
            break;
        }
        segments += 1;
        if segments > MAX_SEGMENTS {
            return Err(ModelError::StickSlip {
                segments: MAX_SEGMENTS,
                t_s: t,
                x_m: offset + plant.unscale(&y)[X],
            });
        }
        let at_start = plant.unscale(&y)[X] <= 0.0;
        let events = mode_events(phase, motion, pending, at_start);
        let mode = Mode {
            plant: &plant,
            phase,
            motion,
            eq8,
            events,
        };
        if segments == 1 {
            record(&mode, t, &y, &mut peaks, &mut trajectory);
        }
        let method = match opts.method {
            MethodChoice::Rodas4 => Method::Rodas4,
            MethodChoice::Dopri5 => Method::Dopri5,
            MethodChoice::Auto if stiff => Method::Rodas4,
            MethodChoice::Auto => Method::Dopri5,
        };
        // Auto starts every mode with DOPRI5, which ends the segment where its stiffness test
        // fires (the mode then goes on with Rodas4). As a backstop it also has a short leash:
        // a segment the test misses would crawl at the stability limit, so after
        // `STIFF_STEPS` steps it is run again from its start with Rodas4.
        let leash =
            (opts.method == MethodChoice::Auto && method == Method::Dopri5).then(|| Settings {
                max_steps: settings.max_steps.min(STIFF_STEPS),
                stop_if_stiff: true,
                ..settings
            });
        let (peaks0, samples0) = (peaks, trajectory.len());
        let mut run =
            |method: Method, settings: &Settings, peaks: &mut Peaks, traj: &mut Vec<Sample>| {
                let problem = Problem::new(&mode, t, y, params.solver.max_time_s)?;
                let problem = match h {
                    Some(h) => problem.with_h0(h)?,
                    None => problem,
                }
                .with_events(&mode);
                Solver::new(method, *settings)?.solve(&problem, &mut stats, |ts, ys| {
                    record(&mode, ts, ys, peaks, traj)
                })
            };
        tracing::trace!(t, ?phase, ?motion, ?method, "segment");
        let seg: Segment<N> = match leash {
            Some(short) => match run(Method::Dopri5, &short, &mut peaks, &mut trajectory) {
                Err(OdeError::StepBudget { .. }) => {
                    tracing::debug!(t, "stiff segment: switching from DOPRI5 to Rodas4");
                    peaks = peaks0;
                    trajectory.truncate(samples0);
                    run(Method::Rodas4, &settings, &mut peaks, &mut trajectory)?
                }
                other => other?,
            },
            None => run(method, &settings, &mut peaks, &mut trajectory)?,
        };
        t = seg.t;
        y = seg.y;
        h = Some(seg.h_next);
        if seg.stiff {
            tracing::trace!(t, "stiff: going on with Rodas4");
            stiff = true;
            // DOPRI5's last step was held by its stability limit, not by accuracy: Rodas4
            // picks its own first step (Hairer's heuristic, one evaluation of f).
            h = None;
            continue;
        }
        stiff = false;
        let Some(i) = seg.event else {
            return Err(ModelError::Timeout {
                max_time_s: params.solver.max_time_s,
                x_m: offset + plant.unscale(&y)[X],
                v_m_s: plant.unscale(&y)[V],
            });
        };
        let Some(kind) = events.get(i).copied().flatten() else {
            return Err(ModelError::Ode(OdeError::InvalidSetting {
                name: "event index",
                value: i as f64,
                requirement: "an event in use (internal error: please report)",
            }));
        };
        match kind {
            EventKind::SwitchAt(_) if delay > 0.0 => {
                pending = Some(EventKind::SwitchTime(t + delay));
            }
            EventKind::SwitchAt(_) | EventKind::SwitchTime(_) => {
                let z = plant.unscale(&y);
                record(&mode, t, &y, &mut peaks, &mut trajectory);
                eq8 = switch_state(&plant, &z);
                phase = Phase::Brake;
                t_switch = Some(t);
                pending = None;
                if motion == Motion::Stick {
                    // Valves switched while the table was at rest: it stops where it is.
                    let m = Mode {
                        plant: &plant,
                        phase,
                        motion,
                        eq8,
                        events,
                    };
                    record(&m, t, &y, &mut peaks, &mut trajectory);
                }
                continue;
            }
            EventKind::StopForward | EventKind::StopBackward | EventKind::Creep(_) => {
                y[V] = 0.0;
                let z = plant.unscale(&y);
                let (pe, _) = exhaust_of(&mode, &z);
                motion = rest_motion(&plant, z[PW], pe, z[X]);
                if phase == Phase::Brake {
                    motion = Motion::Stick;
                    outcome = Some(Outcome::Stopped);
                }
            }
            EventKind::EndOfStroke => {
                impact = Some(plant.unscale(&y)[V]);
                outcome = Some(Outcome::EndOfStroke);
            }
            EventKind::StartReached => {
                y[X] = 0.0;
                y[V] = 0.0;
                motion = Motion::Stick;
            }
            EventKind::BreakawayForward => motion = Motion::Forward,
            EventKind::BreakawayBackward => motion = Motion::Backward,
        }
        let m = Mode {
            plant: &plant,
            phase,
            motion,
            eq8,
            events,
        };
        record(&m, t, &y, &mut peaks, &mut trajectory);
    }

    let outcome = outcome.unwrap_or(Outcome::NoMotion);
    let z = plant.unscale(&y);
    let final_mode = Mode {
        plant: &plant,
        phase,
        motion,
        eq8,
        events: [None; MAX_EVENTS],
    };
    let d = final_mode.derived(&z);
    if outcome == Outcome::NoMotion && segments == 0 {
        record(&final_mode, t, &y, &mut peaks, &mut trajectory);
    }
    let holds =
        (outcome == Outcome::Stopped).then(|| d.net_pressure_force_n.abs() <= plant.dry_friction_n);

    let r = plant.gas_constant_j_kg_k;
    let supply_air_kg = supply_air(&z);
    let precharge_air_kg = match params.recovery.precharge_source {
        PrechargeSource::Supply if params.recovery.precharge_pa > plant.ambient_pressure_pa => {
            (params.recovery.precharge_pa - plant.ambient_pressure_pa) * plant.volume_a_m3
                / (r * plant.ambient_temperature_k)
        }
        _ => 0.0,
    };
    let drawn = supply_air_kg + precharge_air_kg;
    let stopped = outcome == Outcome::Stopped;
    let baseline = stopped.then(|| {
        (plant.supply_pressure_pa * plant.vol_w(z[X])
            - plant.ambient_pressure_pa * plant.vol_w(0.0))
            / (r * plant.ambient_temperature_k)
    });

    // Balances (MODEL.md "Chambers"; energy per the first law over W + E + A), from the
    // quadratures, which only the full plant carries.
    let balances = (N == FULL).then(|| {
        let ke = |z: &State<N>| 0.5 * plant.mass_kg * z[V] * z[V];
        let gas_mass = z[MW] + z[ME] + z[MA];
        let mass_residual = gas_mass - (z0[MW] + z0[ME] + z0[MA]) - (z[MSUP] - z[M2]);
        let energy_residual = if eq8.is_some() {
            f64::NAN
        } else {
            let de = ke(&z) + plant.internal_energy(&z) - ke(&z0) - plant.internal_energy(&z0);
            let boundary = z[H1]
                - z[H2]
                - z[WFR]
                - (plant.ambient_pressure_pa * (plant.piston_area_m2 - plant.rod_side_area_m2)
                    + plant.load_force_n)
                    * z[X]
                + z[QH];
            de - boundary
        };
        Balances {
            energy_residual_j: energy_residual,
            energy_in_j: z[H1],
            mass_residual_kg: mass_residual,
            gas_mass_kg: gas_mass,
        }
    });

    let result = SimResult {
        outcome,
        holds,
        x_stop_m: stopped.then_some(offset + z[X]),
        t_stop_s: stopped.then_some(t),
        t_switch_s: t_switch,
        v_max_m_s: peaks.v_max,
        impact_velocity_m_s: impact,
        peak_pressure_work_pa: peaks.p_w,
        peak_pressure_exhaust_pa: peaks.p_e,
        peak_deceleration_m_s2: peaks.decel,
        supply_air_kg,
        precharge_air_kg,
        free_air_nl: drawn / anr_density(&params.gas) * 1000.0,
        baseline_air_kg: baseline,
        savings: baseline.map(|b| 1.0 - drawn / b),
        steps: stats.steps,
        rhs_evaluations: stats.rhs_evals,
    };
    Ok(Stroke {
        result,
        diagnostics: Diagnostics {
            stats,
            x_end_m: z[X],
            t_end_s: t,
            segments,
            balances,
        },
        trajectory,
    })
}

fn exhaust_of<const N: usize>(mode: &Mode<N>, z: &State<N>) -> (f64, f64) {
    let d = mode.derived(z);
    (d.p_e_pa, d.p_a_pa)
}

/// The sizes that, zero or non-finite, would make a chamber vanish or the motion undefined.
fn sizes_are_sane(p: &Params) -> bool {
    let c = &p.cylinder;
    let positive = [
        p.machine.mass_kg,
        c.bore_m,
        c.stroke_m,
        c.dead_volume_work_m3,
        c.dead_volume_exhaust_m3,
        p.recovery.volume_m3,
        p.supply.pressure_pa,
        p.ambient.pressure_pa,
        p.recovery.precharge_pa,
        c.initial_pressure_exhaust_pa,
        p.supply.temperature_k,
        p.ambient.temperature_k,
    ];
    positive.iter().all(|x| x.is_finite() && *x > 0.0)
        && c.rod_m >= 0.0
        && c.rod_m < c.bore_m
        && p.machine.dry_friction_n >= 0.0
        && p.machine.viscous_friction_n_s_m >= 0.0
}

/// The friction mode of a table at rest under pressures `p_w`, `p_e`.
/// At the start (x <= 0) the cylinder's end cap holds the piston against a backward force.
fn rest_motion<const N: usize>(plant: &Plant<N>, p_w: f64, p_e: f64, x: f64) -> Motion {
    let f = p_w * plant.piston_area_m2
        - p_e * plant.rod_side_area_m2
        - plant.ambient_pressure_pa * (plant.piston_area_m2 - plant.rod_side_area_m2)
        - plant.load_force_n;
    let hold = plant.dry_friction_n + plant.force_eps();
    if f > hold {
        Motion::Forward
    } else if f < -hold && x > 0.0 {
        Motion::Backward
    } else {
        Motion::Stick
    }
}

/// The eq 8 closed form's constants at the switch, when that connection is chosen.
fn switch_state<const N: usize>(plant: &Plant<N>, z: &State<N>) -> Option<Eq8> {
    if plant.connection != Connection::PaperEq8 {
        return None;
    }
    let inv_k = 1.0 / plant.adiabatic_index;
    let ve = plant.vol_e(z[X]);
    Some(Eq8 {
        c: ve * z[PE].powf(inv_k) + plant.volume_a_m3 * z[PA].powf(inv_k),
        p_e_sp: z[PE],
        t_e_sp: z[PE] * ve / (z[ME] * plant.gas_constant_j_kg_k),
        p_a_sp: z[PA],
        t_a_sp: z[PA] * plant.volume_a_m3 / (z[MA] * plant.gas_constant_j_kg_k),
    })
}

/// The events a mode watches.
fn mode_events(
    phase: Phase,
    motion: Motion,
    pending: Option<EventKind>,
    at_start: bool,
) -> [Option<EventKind>; MAX_EVENTS] {
    let mut ev = [None; MAX_EVENTS];
    let mut n = 0;
    let mut push = |e: EventKind| {
        ev[n] = Some(e);
        n += 1;
    };
    match motion {
        Motion::Stick => {
            push(EventKind::BreakawayForward);
            if !at_start {
                push(EventKind::BreakawayBackward);
            }
        }
        Motion::Forward => {
            push(EventKind::StopForward);
            push(EventKind::EndOfStroke);
            push(EventKind::Creep(CREEP_SPEED_M_S));
        }
        Motion::Backward => {
            push(EventKind::StopBackward);
            push(EventKind::StartReached);
        }
    }
    if phase == Phase::Drive {
        match (pending, motion) {
            (Some(EventKind::SwitchAt(x)), Motion::Forward) => push(EventKind::SwitchAt(x)),
            (Some(EventKind::SwitchTime(ts)), _) => push(EventKind::SwitchTime(ts)),
            _ => {}
        }
    }
    ev
}

fn sample(d: &Derived, t: f64, supply: f64, offset: f64) -> Sample {
    Sample {
        t_s: t,
        x_m: offset + d.x_m,
        v_m_s: d.v_m_s,
        a_m_s2: d.a_m_s2,
        p_w_pa: d.p_w_pa,
        p_e_pa: d.p_e_pa,
        p_a_pa: d.p_a_pa,
        t_w_k: d.t_w_k,
        t_e_k: d.t_e_k,
        t_a_k: d.t_a_k,
        supply_air_kg: supply,
    }
}
