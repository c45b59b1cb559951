//! One run of the plant between its events (docs/model.md "The stroke, as events"): the mode,
//! the integrator, the peaks and the trajectory, the air drawn, the throttled baseline and the
//! savings (docs/model.md "Air drawn"). A stroke is one run to the forward stop; a cycle's legs
//! go on with the same run.

use crate::air::{self, baseline_stroke, precharge_air};
use crate::error::ModelError;
use crate::ode::{Method, OdeError, Problem, Segment, Settings, Solver, Stats, MAX_EVENTS};
use crate::params::{Connection, Params};
use crate::plant::*;

use super::{
    Balances, Diagnostics, Leg, MethodChoice, Outcome, Sample, SimOptions, SimResult, Stroke,
};

/// Most segments (mode changes) one stroke may take before it is declared stuck in a
/// stick-slip loop, unless [`SimOptions::max_segments`] says otherwise.
const MAX_SEGMENTS: usize = 200;

/// Steps after which an auto-chosen DOPRI5 segment counts as stiff and is redone with Rodas4:
/// a backstop for the stiffness test (the reference stroke's longest DOPRI5 segment takes ~30).
const STIFF_STEPS: usize = 3000;

/// Below this speed a decelerating table counts as stopped, m/s. An overdamped table creeping
/// towards the point where the net force equals the dry friction (or to equilibrium, without
/// dry friction) only approaches rest asymptotically and would never cross v = 0; where it
/// does cross, this fires about 1e-7 s earlier, moving x_stop by ~v^2 / 2a, some 1e-13 m.
pub(crate) const CREEP_SPEED_M_S: f64 = 1e-6;

/// The forward stroke's peaks (drive and brake; a cycle's return legs do not count: they fill
/// E to at most the supply pressure, and their acceleration is the return's, not a braking).
#[derive(Clone, Copy, Default)]
pub(crate) struct Peaks {
    pub(crate) v_max: f64,
    pub(crate) p_w: f64,
    pub(crate) p_e: f64,
    /// Highest pressure in E and A while line 3 is open in the forward phases: the brake's.
    pub(crate) p_brake: f64,
    pub(crate) decel: f64,
}

impl Peaks {
    fn update(&mut self, d: &Derived, phase: Phase) {
        if !matches!(phase, Phase::Drive | Phase::Brake) {
            return;
        }
        self.v_max = self.v_max.max(d.v_m_s);
        self.p_w = self.p_w.max(d.p_w_pa);
        self.p_e = self.p_e.max(d.p_e_pa);
        if phase.line3() {
            self.p_e = self.p_e.max(d.p_a_pa);
            self.p_brake = self.p_brake.max(d.p_e_pa).max(d.p_a_pa);
        }
        self.decel = self.decel.max(-d.a_m_s2);
    }
}

/// How a sample's `supply_air_kg` follows from the state: the supply air drawn so far is what
/// the one chamber open to the supply gained since that line opened, plus what came before.
#[derive(Clone, Copy, Debug)]
pub(crate) enum SupplyBasis {
    /// Earlier air plus what W gained since it held this mass, kg (the forward drive).
    Work { before_kg: f64, m_w0_kg: f64 },
    /// Earlier air plus what E gained since it held this mass, kg (the supplied return).
    Exhaust { before_kg: f64, m_e0_kg: f64 },
}

impl SupplyBasis {
    #[inline]
    fn air<const N: usize>(&self, z: &State<N>) -> f64 {
        match *self {
            SupplyBasis::Work { before_kg, m_w0_kg } => before_kg + z[MW] - m_w0_kg,
            SupplyBasis::Exhaust { before_kg, m_e0_kg } => before_kg + z[ME] - m_e0_kg,
        }
    }
}

/// The peaks and the trajectory, updated at every accepted step and event.
pub(crate) struct Log<'a, const N: usize> {
    plant: &'a Plant<N>,
    /// Whether to keep the samples (`SimOptions::trajectory`).
    keep: bool,
    offset: f64,
    supply: SupplyBasis,
    peaks: Peaks,
    samples: Vec<Sample>,
    /// Whether samples name their leg (a cycle's trajectory).
    tag: bool,
    /// The cycle's leg after the forward stroke (`None`: drive or brake, by the phase).
    leg: Option<Leg>,
}

impl<const N: usize> Log<'_, N> {
    /// Note the (scaled) state `y` at `t` in `mode`.
    #[inline]
    pub(crate) fn record(&mut self, mode: &Mode<N>, t: f64, y: &State<N>) {
        let z = self.plant.unscale(y);
        let d = mode.derived(&z);
        self.peaks.update(&d, mode.phase);
        if self.keep {
            let air = self.supply.air(&z);
            let leg = self.leg.unwrap_or(match mode.phase {
                Phase::Drive => Leg::Drive,
                _ => Leg::Brake,
            });
            let mut s = sample(&d, t, air, self.offset);
            s.phase = self.tag.then_some(leg);
            self.samples.push(s);
        }
    }
}

/// One stroke between its events: the mode it is in and what it has seen so far. A cycle
/// (`cycle/legs.rs`) goes on with the same value after the stroke, through the methods below.
pub(crate) struct Run<'a, const N: usize> {
    params: &'a Params,
    opts: &'a SimOptions,
    plant: &'a Plant<N>,
    settings: Settings,
    z0: State<N>,
    offset: f64,
    /// Valve delay t_d, s.
    delay: f64,
    stats: Stats,
    log: Log<'a, N>,
    t: f64,
    /// The scaled state at `t`.
    y: State<N>,
    /// End of the time span the next segment may integrate to, s.
    t_end: f64,
    /// First step of the next segment (`None`: the integrator picks one).
    h: Option<f64>,
    phase: Phase,
    eq8: Option<Eq8>,
    t_switch: Option<f64>,
    /// The switch still to come: at x_SP, or at a time once x_SP is passed with a valve delay.
    pending: Option<EventKind>,
    motion: Motion,
    segments: usize,
    /// Whether DOPRI5 found the current mode stiff (Auto then runs it with Rodas4).
    stiff: bool,
    outcome: Option<Outcome>,
    impact: Option<f64>,
    /// Kinetic energy the end caps took when they stopped the table, J (the energy balance).
    impact_energy_j: f64,
}

impl<'a, const N: usize> Run<'a, N> {
    /// docs/model.md "The stroke, as events", step 1 (Start): the physical state `z0` (the
    /// configured one, or what the previous cycle left), stuck in phase drive; `no_motion` at
    /// once if the full supply force cannot beat static friction.
    pub(crate) fn start(
        params: &'a Params,
        opts: &'a SimOptions,
        plant: &'a Plant<N>,
        z0: State<N>,
    ) -> Result<Self, ModelError> {
        let s = &params.solver;
        let settings = Settings::new(s.rtol, s.atol, s.max_steps, s.max_time_s)?;
        let offset = params.machine.coordinate_offset_m;
        let delay = params.recovery.valve_delay_s;
        let motion = rest_motion(plant, z0[PW], z0[PE], z0[X]);
        // The largest force the supply can ever produce: if it cannot beat static friction the
        // table never moves (and integrating towards that equilibrium would take forever).
        let max_force = (plant.supply_pressure_pa - plant.ambient_pressure_pa)
            * plant.piston_area_m2
            - plant.load_force_n;
        // W at p_M, E vented to p_B: the largest force, and the friction it then meets.
        let friction = plant.dry_friction(plant.supply_pressure_pa, plant.ambient_pressure_pa);
        let stuck = motion == Motion::Stick && max_force <= friction;
        let keep = opts.trajectory;
        let (peaks, samples) = (Peaks::default(), Vec::new());
        let supply = SupplyBasis::Work {
            before_kg: 0.0,
            m_w0_kg: z0[MW],
        };
        let log = Log {
            plant,
            keep,
            offset,
            supply,
            peaks,
            samples,
            tag: false,
            leg: None,
        };
        Ok(Run {
            params,
            opts,
            plant,
            settings,
            z0,
            offset,
            delay,
            stats: Stats::default(),
            log,
            t: 0.0,
            y: plant.rescale(&z0),
            t_end: s.max_time_s,
            h: None,
            phase: Phase::Drive,
            eq8: None,
            t_switch: None,
            pending: first_switch(params, opts),
            motion,
            segments: 0,
            stiff: false,
            outcome: stuck.then_some(Outcome::NoMotion),
            impact: None,
            impact_energy_j: 0.0,
        })
    }

    /// The forward stroke: mode after mode until an outcome.
    pub(crate) fn forward(&mut self) -> Result<(), ModelError> {
        while self.outcome.is_none() {
            self.next_mode()?;
        }
        Ok(())
    }

    /// The current mode, watching `events`.
    pub(crate) fn mode(&self, events: [Option<EventKind>; MAX_EVENTS]) -> Mode<'a, N> {
        let (plant, phase, motion, eq8) = (self.plant, self.phase, self.motion, self.eq8);
        Mode {
            plant,
            phase,
            motion,
            eq8,
            events,
        }
    }

    /// One mode (steps 1-3 of docs/model.md "The stroke, as events"): a due switch or a stop in
    /// the brake first, then integrate to the mode's first event and act on it.
    fn next_mode(&mut self) -> Result<(), ModelError> {
        if matches!(self.pending, Some(EventKind::SwitchTime(ts)) if ts <= self.t) {
            // A switch due now (x_SP at the start, no delay).
            self.switch();
        }
        if self.phase == Phase::Brake && self.motion == Motion::Stick {
            self.outcome = Some(Outcome::Stopped);
            return Ok(());
        }
        let at_start = self.plant.unscale(&self.y)[X] <= 0.0;
        let mode = self.mode(mode_events(self.phase, self.motion, self.pending, at_start));
        let Some(kind) = self.advance(&mode)? else {
            return Err(self.timeout());
        };
        self.on_event(kind, &mode);
        Ok(())
    }

    /// Integrate `mode` to its first event (`Some`) or to `t_end` (`None`), going on with
    /// Rodas4 where DOPRI5 finds the mode stiff.
    pub(crate) fn advance(&mut self, mode: &Mode<'a, N>) -> Result<Option<EventKind>, ModelError> {
        loop {
            self.count_segment()?;
            if self.segments == 1 {
                self.log.record(mode, self.t, &self.y);
            }
            let seg = self.integrate(mode)?;
            (self.t, self.y, self.h) = (seg.t, seg.y, Some(seg.h_next));
            if !seg.stiff {
                self.stiff = false;
                return self.fired(&seg, &mode.events);
            }
            tracing::trace!(t = self.t, "stiff: going on with Rodas4");
            self.stiff = true;
            // DOPRI5's last step was held by its stability limit, not by accuracy: Rodas4
            // picks its own first step (Hairer's heuristic, one evaluation of f).
            self.h = None;
        }
    }

    /// Step 4 (failures): more than `MAX_SEGMENTS` (or `SimOptions::max_segments`) modes is a
    /// stick-slip loop.
    pub(crate) fn count_segment(&mut self) -> Result<(), ModelError> {
        let limit = self.opts.max_segments.unwrap_or(MAX_SEGMENTS);
        self.segments += 1;
        if self.segments > limit {
            return Err(ModelError::StickSlip {
                segments: limit,
                t_s: self.t,
                x_m: self.offset + self.plant.unscale(&self.y)[X],
            });
        }
        Ok(())
    }

    /// Integrate `mode` to its first event. Auto starts every mode with DOPRI5, which ends the
    /// segment where its stiffness test fires (the mode then goes on with Rodas4). As a
    /// backstop it also has a short leash: a segment the test misses would crawl at the
    /// stability limit, so after `STIFF_STEPS` steps it is run again from its start with Rodas4.
    fn integrate(&mut self, mode: &Mode<'a, N>) -> Result<Segment<N>, ModelError> {
        let method = match self.opts.method {
            MethodChoice::Rodas4 => Method::Rodas4,
            MethodChoice::Dopri5 => Method::Dopri5,
            MethodChoice::Auto if self.stiff => Method::Rodas4,
            MethodChoice::Auto => Method::Dopri5,
        };
        let (phase, motion) = (self.phase, self.motion);
        tracing::trace!(t = self.t, ?phase, ?motion, ?method, "segment");
        if !(self.opts.method == MethodChoice::Auto && method == Method::Dopri5) {
            return Ok(self.solve(mode, method, self.settings)?);
        }
        let leash = Settings {
            max_steps: self.settings.max_steps.min(STIFF_STEPS),
            stop_if_stiff: true,
            ..self.settings
        };
        let (peaks0, samples0) = (self.log.peaks, self.log.samples.len());
        match self.solve(mode, Method::Dopri5, leash) {
            Err(OdeError::StepBudget { .. }) => {
                tracing::debug!(t = self.t, "stiff segment: switching from DOPRI5 to Rodas4");
                self.log.peaks = peaks0;
                self.log.samples.truncate(samples0);
                Ok(self.solve(mode, Method::Rodas4, self.settings)?)
            }
            other => Ok(other?),
        }
    }

    /// One segment of `mode` from the current state with `method` and `settings`, logged.
    fn solve(
        &mut self,
        mode: &Mode<'a, N>,
        method: Method,
        settings: Settings,
    ) -> Result<Segment<N>, OdeError> {
        let problem = Problem::new(mode, self.t, self.y, self.t_end)?;
        let problem = match self.h {
            Some(h) => problem.with_h0(h)?,
            None => problem,
        }
        .with_events(mode);
        let log = &mut self.log;
        Solver::new(method, settings)?
            .solve(&problem, &mut self.stats, |t, y| log.record(mode, t, y))
    }

    /// The event that ended `seg` (none: it reached `t_end`).
    fn fired(
        &self,
        seg: &Segment<N>,
        events: &[Option<EventKind>; MAX_EVENTS],
    ) -> Result<Option<EventKind>, ModelError> {
        let Some(i) = seg.event else {
            return Ok(None);
        };
        let kind = events.get(i).copied().flatten();
        kind.map(Some)
            .ok_or(ModelError::Ode(OdeError::InvalidSetting {
                name: "event index",
                value: i as f64,
                requirement: "an event in use (internal error: please report)",
            }))
    }

    /// Step 4 (failures): a stroke still moving at `solver.max_time`.
    fn timeout(&self) -> ModelError {
        let z = self.plant.unscale(&self.y);
        ModelError::Timeout {
            max_time_s: self.params.solver.max_time_s,
            x_m: self.offset + z[X],
            v_m_s: z[V],
        }
    }

    /// Act on the event `kind` that ended `mode`, and log the state in the mode that follows.
    fn on_event(&mut self, kind: EventKind, mode: &Mode<'a, N>) {
        match kind {
            EventKind::SwitchAt(_) if self.delay > 0.0 => {
                // Step 2 (Switch) with a valve delay: x_SP starts the timer.
                self.pending = Some(EventKind::SwitchTime(self.t + self.delay));
            }
            EventKind::SwitchAt(_) | EventKind::SwitchTime(_) => return self.switch_at_event(mode),
            EventKind::StopForward | EventKind::StopBackward | EventKind::Creep(_) => {
                self.stop(mode)
            }
            EventKind::EndOfStroke => self.end_of_stroke(),
            EventKind::StartReached => self.start_reached(),
            // Not watched in a stroke (a cycle's return legs only).
            EventKind::ReturnAt(_) | EventKind::CreepBack(_) => {}
            // Step 1 (Start), and after a stop in the drive: breakaway.
            EventKind::BreakawayForward => self.motion = Motion::Forward,
            EventKind::BreakawayBackward => self.motion = Motion::Backward,
        }
        let next = self.mode(mode.events);
        self.log.record(&next, self.t, &self.y);
    }

    /// Step 2 (Switch): lines 1 and 2 close, line 3 opens (with eq 8's constants if chosen).
    fn switch(&mut self) {
        let z = self.plant.unscale(&self.y);
        self.eq8 = switch_state(self.plant, &z);
        self.phase = Phase::Brake;
        self.t_switch = Some(self.t);
        self.pending = None;
    }

    /// Step 2 (Switch) at an event: logged before and, if the table is stuck (it then stops
    /// where it is), after.
    fn switch_at_event(&mut self, mode: &Mode<'a, N>) {
        self.log.record(mode, self.t, &self.y);
        self.switch();
        if self.motion == Motion::Stick {
            let stopped = self.mode(mode.events);
            self.log.record(&stopped, self.t, &self.y);
        }
    }

    /// Step 3 (Stop): v = 0. In the brake that ends the stroke; in the drive the table is
    /// re-examined: it sticks, or slides on either way.
    fn stop(&mut self, mode: &Mode<'a, N>) {
        self.rest(mode);
        if self.phase == Phase::Brake {
            self.motion = Motion::Stick;
            self.outcome = Some(Outcome::Stopped);
        }
    }

    /// v = 0, and the friction mode the forces then give.
    pub(crate) fn rest(&mut self, mode: &Mode<'a, N>) {
        self.y[V] = 0.0;
        let z = self.plant.unscale(&self.y);
        let (pe, _) = exhaust_of(mode, &z);
        self.motion = rest_motion(self.plant, z[PW], pe, z[X]);
    }

    /// Step 4 (`end_of_stroke`): x reaches the stroke end while still moving.
    fn end_of_stroke(&mut self) {
        self.impact = Some(self.plant.unscale(&self.y)[V]);
        self.outcome = Some(Outcome::EndOfStroke);
    }

    /// Step 3 (Stop), sliding back: the end cap at the start holds the piston.
    pub(crate) fn start_reached(&mut self) {
        let v = self.plant.unscale(&self.y)[V];
        self.impact_energy_j += 0.5 * self.plant.mass_kg * v * v;
        self.y[X] = 0.0;
        self.y[V] = 0.0;
        self.motion = Motion::Stick;
    }

    /// The physical state at `t`.
    pub(crate) fn z(&self) -> State<N> {
        self.plant.unscale(&self.y)
    }

    pub(crate) fn params(&self) -> &'a Params {
        self.params
    }

    pub(crate) fn plant(&self) -> &'a Plant<N> {
        self.plant
    }

    /// The machine coordinate of the piston's start, m.
    pub(crate) fn offset(&self) -> f64 {
        self.offset
    }

    /// The time reached, s.
    pub(crate) fn t(&self) -> f64 {
        self.t
    }

    pub(crate) fn motion(&self) -> Motion {
        self.motion
    }

    pub(crate) fn set_motion(&mut self, motion: Motion) {
        self.motion = motion;
    }

    pub(crate) fn stats(&self) -> Stats {
        self.stats
    }

    /// The forward stroke's peaks.
    pub(crate) fn peaks(&self) -> Peaks {
        self.log.peaks
    }

    /// How the samples' supply air follows from the state.
    pub(crate) fn supply(&self) -> SupplyBasis {
        self.log.supply
    }

    pub(crate) fn set_supply(&mut self, supply: SupplyBasis) {
        self.log.supply = supply;
    }

    /// Name every sample's leg (a cycle's trajectory).
    pub(crate) fn tag_legs(&mut self) {
        self.log.tag = true;
    }

    /// The trajectory recorded, the run ended.
    pub(crate) fn into_samples(self) -> Vec<Sample> {
        self.log.samples
    }

    /// The friction mode the forces give the table at rest at the current state.
    pub(crate) fn reexamine_rest(&mut self) {
        let z = self.z();
        let (p_e, _) = exhaust_of(&self.mode([None; MAX_EVENTS]), &z);
        self.motion = rest_motion(self.plant, z[PW], p_e, z[X]);
    }

    /// The cap at the stroke end stops a table pushed there: its kinetic energy is lost.
    pub(crate) fn absorb_impact_at_end(&mut self) {
        let v = self.z()[V];
        self.impact_energy_j += 0.5 * self.plant.mass_kg * v * v;
        self.hold_at_end();
    }

    /// The cap at the stroke end holds the table.
    pub(crate) fn hold_at_end(&mut self) {
        self.y[V] = 0.0;
        self.motion = Motion::Stick;
    }

    /// Start a cycle's leg: its lines, its end time, a fresh first step (the lines' flows
    /// jump). A table at rest is re-examined: a net force already beyond P0 moves it at once
    /// (a breakaway event only fires on a crossing).
    pub(crate) fn begin_leg(&mut self, leg: Leg, phase: Phase, t_end: f64) {
        if self.motion == Motion::Stick {
            self.reexamine_rest();
        }
        self.phase = phase;
        self.t_end = t_end;
        self.h = None;
        self.segments = 0;
        self.log.leg = Some(leg);
    }

    /// Integrate the current phase and motion to its first event (also watching `extra`, and
    /// a creep back: a return that stalls without ever reaching v = 0) or to the leg's end
    /// (`None`), acting on the motion's own events: breakaway, stop.
    pub(crate) fn slide(
        &mut self,
        extra: Option<EventKind>,
    ) -> Result<Option<EventKind>, ModelError> {
        let at_start = self.z()[X] <= 0.0;
        let mut events = mode_events(self.phase, self.motion, None, at_start);
        let creep =
            (self.motion == Motion::Backward).then_some(EventKind::CreepBack(CREEP_SPEED_M_S));
        let mut free = events.iter_mut().filter(|e| e.is_none());
        for e in [extra, creep].into_iter().flatten() {
            if let Some(slot) = free.next() {
                *slot = Some(e);
            }
        }
        let mode = self.mode(events);
        let kind = self.advance(&mode)?;
        match kind {
            Some(EventKind::BreakawayForward) => self.motion = Motion::Forward,
            Some(EventKind::BreakawayBackward) => self.motion = Motion::Backward,
            Some(
                EventKind::StopForward
                | EventKind::StopBackward
                | EventKind::Creep(_)
                | EventKind::CreepBack(_),
            ) => self.rest(&mode),
            _ => {}
        }
        let next = self.mode(events);
        self.log.record(&next, self.t, &self.y);
        Ok(kind)
    }

    /// Under eq 8 the brake has no E and A states of its own: R1 starts from the closed form's
    /// common pressure, with E and A at the temperature that keeps their mass and energy.
    pub(crate) fn materialise_eq8(&mut self) {
        let Some(_) = self.eq8 else { return };
        let mode = self.mode([None; MAX_EVENTS]);
        let mut z = self.z();
        let (p, _) = exhaust_of(&mode, &z);
        let pl = self.plant;
        let (ve, va, r) = (pl.vol_e(z[X]), pl.volume_a_m3, pl.gas_constant_j_kg_k);
        let t = p * (ve + va) / ((z[ME] + z[MA]) * r);
        (z[PE], z[ME], z[PA], z[MA]) = (p, p * ve / (r * t), p, p * va / (r * t));
        self.y = pl.rescale(&z);
        self.eq8 = None;
    }

    /// The balances from the run's start to now (`eq8`: no energy balance).
    pub(crate) fn balances_to_now(&self, eq8: bool) -> Balances {
        balances(self.plant, &self.z0, &self.z(), eq8, self.impact_energy_j)
    }

    /// The result (step 3: `holds`; step 4: `no_motion`) and the air drawn (docs/model.md "Air
    /// drawn").
    pub(crate) fn finish(mut self) -> Stroke {
        let result = self.result();
        let z = self.plant.unscale(&self.y);
        let diagnostics = Diagnostics {
            stats: self.stats,
            x_end_m: z[X],
            t_end_s: self.t,
            segments: self.segments,
            balances: (N == FULL).then(|| {
                balances(
                    self.plant,
                    &self.z0,
                    &z,
                    self.eq8.is_some(),
                    self.impact_energy_j,
                )
            }),
        };
        let trajectory = self.log.samples;
        Stroke {
            result,
            diagnostics,
            trajectory,
        }
    }

    /// The stroke's result where it ended (also a cycle's forward stroke, before it goes on).
    pub(crate) fn result(&mut self) -> SimResult {
        let outcome = self.outcome.unwrap_or(Outcome::NoMotion);
        let (plant, t, y) = (self.plant, self.t, self.y);
        let z = plant.unscale(&y);
        let final_mode = self.mode([None; MAX_EVENTS]);
        let d = final_mode.derived(&z);
        // A stroke that ran no mode (no motion; or x_SP at home with no delay, braked before it
        // moved) still has its one state: its trajectory and its peaks.
        if self.segments == 0 {
            self.log.record(&final_mode, t, &y);
        }
        let stopped = outcome == Outcome::Stopped;
        let holds =
            stopped.then(|| d.net_pressure_force_n.abs() <= plant.dry_friction(d.p_w_pa, d.p_e_pa));
        let supply_air_kg = z[MW] - self.z0[MW];
        let precharge_air_kg = precharge_air(self.params, plant);
        let drawn = supply_air_kg + precharge_air_kg;
        let baseline = stopped.then(|| baseline_stroke(plant, z[X]));
        let peaks = self.log.peaks;
        SimResult {
            outcome,
            holds,
            x_stop_m: stopped.then_some(self.offset + z[X]),
            t_stop_s: stopped.then_some(t),
            t_switch_s: self.t_switch,
            v_max_m_s: peaks.v_max,
            impact_velocity_m_s: self.impact,
            peak_pressure_work_pa: peaks.p_w,
            peak_pressure_exhaust_pa: peaks.p_e,
            peak_deceleration_m_s2: peaks.decel,
            supply_air_kg,
            precharge_air_kg,
            free_air_nl: air::free_air_nl(drawn, &self.params.gas),
            baseline_air_kg: baseline,
            savings: baseline.map(|b| 1.0 - drawn / b),
            steps: self.stats.steps,
            rhs_evaluations: self.stats.rhs_evals,
        }
    }
}

/// The switch to come at the start: none for the plain cylinder, at x_SP, or (x_SP at the
/// piston's start) at t = t_d.
fn first_switch(params: &Params, opts: &SimOptions) -> Option<EventKind> {
    let x_sp = params.recovery.switch_at_m - params.machine.coordinate_offset_m;
    if opts.plain_cylinder {
        None
    } else if x_sp > 0.0 {
        Some(EventKind::SwitchAt(x_sp))
    } else {
        Some(EventKind::SwitchTime(params.recovery.valve_delay_s))
    }
}

/// Balances (docs/model.md "Chambers"; energy per the first law over W + E + A) from `z0` to `z`,
/// from the quadratures, which only the full plant carries; no energy balance under eq 8.
/// `impact_j`: the kinetic energy the end caps took on the way.
pub(crate) fn balances<const N: usize>(
    plant: &Plant<N>,
    z0: &State<N>,
    z: &State<N>,
    eq8: bool,
    impact_j: f64,
) -> Balances {
    let ke = |z: &State<N>| 0.5 * plant.mass_kg * z[V] * z[V];
    let gas_mass = z[MW] + z[ME] + z[MA];
    let mass_residual = gas_mass - (z0[MW] + z0[ME] + z0[MA]) - (z[MSUP] - z[M2]);
    let energy_residual = if eq8 {
        f64::NAN
    } else {
        let de = ke(z) + plant.internal_energy(z) - ke(z0) - plant.internal_energy(z0);
        let boundary = z[H1]
            - z[H2]
            - z[WFR]
            - (plant.ambient_pressure_pa * (plant.piston_area_m2 - plant.rod_side_area_m2)
                + plant.load_force_n)
                * z[X]
            + z[QH];
        de - boundary + impact_j
    };
    Balances {
        energy_residual_j: energy_residual,
        energy_in_j: z[H1],
        mass_residual_kg: mass_residual,
        gas_mass_kg: gas_mass,
        supply_in_kg: z[MSUP],
        atmosphere_out_kg: z[M2],
    }
}

pub(crate) fn exhaust_of<const N: usize>(mode: &Mode<N>, z: &State<N>) -> (f64, f64) {
    let d = mode.derived(z);
    (d.p_e_pa, d.p_a_pa)
}

/// Params built in code (not read from a config) get the same checks: a zero dead volume or a
/// NaN would otherwise become a numerical fault deep in the integrator. The full validation
/// allocates, so it runs only when a cheap screen fails.
pub(crate) fn screen(params: &Params) -> Result<(), ModelError> {
    if crate::cancel::requested() {
        return Err(ModelError::Cancelled);
    }
    crate::cancel::count_simulation();
    if !sizes_are_sane(params) {
        params.validate()?;
    }
    Ok(())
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
        && p.machine.seal_friction >= 0.0
}

/// The friction mode of a table at rest under pressures `p_w`, `p_e`.
/// At the start (x <= 0) the cylinder's end cap holds the piston against a backward force.
pub(crate) fn rest_motion<const N: usize>(plant: &Plant<N>, p_w: f64, p_e: f64, x: f64) -> Motion {
    let f = plant.net_force(p_w, p_e);
    let hold = plant.dry_friction(p_w, p_e) + plant.force_eps();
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
        t_e_sp: plant.temperature(z[PE], ve, z[ME]),
        p_a_sp: z[PA],
        t_a_sp: plant.temperature(z[PA], plant.volume_a_m3, z[MA]),
    })
}

/// The events a mode watches (in a cycle's return legs, `phase` is not `Drive`: the motion's).
pub(crate) fn mode_events(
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
        phase: None,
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
