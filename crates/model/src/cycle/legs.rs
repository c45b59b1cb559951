//! One cycle's legs after the forward stroke (docs/model.md "The cycle", 2-4, and "Where the
//! phases meet"), as methods of a [`Legs`] value that owns the stroke's `Run`.

use crate::error::ModelError;
use crate::ode::MAX_EVENTS;
use crate::orifice::anr_density;
use crate::params::{Params, PrechargeSource};
use crate::plant::*;
use crate::stroke::{
    balances, exhaust_of, mode_events, rest_motion, screen, Outcome, Run, SimOptions, SimResult,
    SupplyBasis, CREEP_SPEED_M_S,
};

use super::{
    Carried, Cycle, CycleAir, CycleOutcome, CycleResult, Leg, ReturnSwitch, SwitchReason,
    RETURN_CAP_S,
};

/// Simulate one cycle with the plant of `N` states.
pub(super) fn cycle<const N: usize>(
    params: &Params,
    start: &Carried,
    opts: &SimOptions,
) -> Result<Cycle, ModelError> {
    screen(params)?;
    let plant = Plant::<N>::new(params);
    let mut run = Run::start(params, opts, &plant, start.state::<N>())?;
    run.log.tag = true;
    let mut legs = Legs {
        run,
        start: *start,
        forward: None,
        forward_air: 0.0,
        x_stop: None,
        switch: None,
        home: None,
    };
    let outcome = legs.run_all()?;
    Ok(legs.finish(outcome))
}

/// A cycle in progress: the run and what its legs have seen.
struct Legs<'a, const N: usize> {
    run: Run<'a, N>,
    start: Carried,
    /// The forward stroke's result.
    forward: Option<SimResult>,
    /// Supply air of the forward stroke, kg.
    forward_air: f64,
    /// Forward stop: piston displacement, m.
    x_stop: Option<f64>,
    switch: Option<ReturnSwitch>,
    /// Home: time, s, and impact speed, m/s.
    home: Option<(f64, f64)>,
}

impl<'a, const N: usize> Legs<'a, N> {
    /// The legs in order; the first that fails ends the cycle with its outcome.
    fn run_all(&mut self) -> Result<CycleOutcome, ModelError> {
        let forward = self.forward()?;
        if forward == CycleOutcome::NoMotion {
            return Ok(forward);
        }
        self.dwell_stop()?;
        if !self.recovered()? || (self.home.is_none() && !self.supplied()?) {
            return Ok(CycleOutcome::NoReturn);
        }
        self.dwell_home()?;
        Ok(forward)
    }

    fn z(&self) -> State<N> {
        self.run.plant.unscale(&self.run.y)
    }

    fn params(&self) -> &'a Params {
        self.run.params
    }

    /// Phase 1, the forward stroke; then the stop is re-examined: a net force beyond P0 rebounds.
    /// A stroke that reaches the stroke end is stopped there by the end cap (its kinetic energy
    /// lost) and the cycle goes on: the cycle is then `end_of_stroke`, but it hands a state on,
    /// so the steady-state iteration can continue from it.
    fn forward(&mut self) -> Result<CycleOutcome, ModelError> {
        self.run.forward()?;
        let forward = self.forward.insert(self.run.result());
        self.forward_air = forward.supply_air_kg;
        let outcome = match forward.outcome {
            Outcome::Stopped => CycleOutcome::Stopped,
            Outcome::NoMotion => return Ok(CycleOutcome::NoMotion),
            Outcome::EndOfStroke => {
                let v = self.z()[V];
                self.run.impact_energy_j += 0.5 * self.run.plant.mass_kg * v * v;
                self.hold_at_end();
                CycleOutcome::EndOfStroke
            }
        };
        let z = self.z();
        let mode = self.run.mode([None; MAX_EVENTS]);
        let (p_e, _) = exhaust_of(&mode, &z);
        self.x_stop = (outcome == CycleOutcome::Stopped).then_some(z[X]);
        self.run.motion = rest_motion(self.run.plant, z[PW], p_e, z[X]);
        self.run.log.supply = SupplyBasis::Work {
            before_kg: self.forward_air,
            m_w0_kg: z[MW],
        };
        Ok(outcome)
    }

    /// Phase 2, the dwell at the stop: lines as in the brake, the motion goes on (a rebound slides).
    fn dwell_stop(&mut self) -> Result<(), ModelError> {
        let until = self.run.t + self.params().cycle.dwell_stop_s;
        self.begin(Leg::DwellStop, Phase::Brake, until);
        while self.run.t < until {
            match self.slide(None)? {
                None => break,
                Some(EventKind::EndOfStroke) => self.hold_at_end(),
                // Slid all the way back during the dwell: the cap at home holds it.
                Some(EventKind::StartReached) => self.run.start_reached(),
                Some(_) => {}
            }
        }
        Ok(())
    }

    /// Phase 3, R1: W vented, E + A push the table back, until the return switch (or home).
    /// `false`: R1 ran past its time cap (`no_return`).
    fn recovered(&mut self) -> Result<bool, ModelError> {
        self.materialise_eq8();
        let cap = self.run.t + RETURN_CAP_S;
        self.begin(Leg::RecoveredReturn, Phase::Recovered, cap);
        let x_r = self.params().cycle.return_switch_at_m - self.run.offset;
        let x = self.z()[X];
        if x <= x_r {
            self.return_switch(SwitchReason::Position);
            if x <= 0.0 {
                self.arrive_home();
            }
            return Ok(true);
        }
        if self.run.motion == Motion::Stick && !self.recovered_can_break_away() {
            self.return_switch(SwitchReason::NoBreakaway);
            return Ok(true);
        }
        loop {
            let watch = (x_r > 0.0 && self.run.motion == Motion::Backward)
                .then_some(EventKind::ReturnAt(x_r));
            let reason = match self.slide(watch)? {
                None => return Ok(false),
                Some(EventKind::ReturnAt(_)) => SwitchReason::Position,
                Some(EventKind::StartReached) => {
                    // Home on the recovered air alone (x_R at home).
                    self.return_switch(SwitchReason::Position);
                    self.arrive_home();
                    return Ok(true);
                }
                Some(EventKind::EndOfStroke) => {
                    self.hold_at_end();
                    continue;
                }
                // A creep back is a stall: the recovered air can no longer move the table.
                Some(EventKind::CreepBack(_)) => SwitchReason::Stick,
                Some(_) if self.run.motion == Motion::Stick => SwitchReason::Stick,
                Some(_) => continue,
            };
            self.return_switch(reason);
            return Ok(true);
        }
    }

    /// The cap at the stroke end stops a table pushed there after the forward stop.
    fn hold_at_end(&mut self) {
        self.run.y[V] = 0.0;
        self.run.motion = Motion::Stick;
    }

    /// R2: supply into E, W vented, until home. `false`: `no_return`.
    fn supplied(&mut self) -> Result<bool, ModelError> {
        let cap = self.run.t + RETURN_CAP_S;
        self.begin(Leg::SuppliedReturn, Phase::Supplied, cap);
        if self.z()[X] <= 0.0 {
            self.arrive_home();
            return Ok(true);
        }
        loop {
            if self.run.motion == Motion::Stick && !self.supply_can_return() {
                return Ok(false);
            }
            match self.slide(None)? {
                None | Some(EventKind::EndOfStroke) => return Ok(false),
                Some(EventKind::StartReached) => {
                    self.arrive_home();
                    return Ok(true);
                }
                Some(_) => {}
            }
        }
    }

    /// Phase 4, the dwell at home: the cap holds the table, S -> E and W -> B stay open.
    fn dwell_home(&mut self) -> Result<(), ModelError> {
        let until = self.run.t + self.params().cycle.dwell_home_s;
        self.begin(Leg::DwellHome, Phase::Supplied, until);
        self.run.motion = Motion::Stick;
        if until > self.run.t {
            let mode = self.run.mode([None; MAX_EVENTS]);
            self.run.advance(&mode)?;
        }
        Ok(())
    }

    /// Start a leg: its lines, its end time, a fresh first step (the lines' flows jump). A
    /// table at rest is re-examined: a net force already beyond P0 moves it at once (a
    /// breakaway event only fires on a crossing).
    fn begin(&mut self, leg: Leg, phase: Phase, t_end: f64) {
        if self.run.motion == Motion::Stick {
            let z = self.z();
            let (p_e, _) = exhaust_of(&self.run.mode([None; MAX_EVENTS]), &z);
            self.run.motion = rest_motion(self.run.plant, z[PW], p_e, z[X]);
        }
        self.run.phase = phase;
        self.run.t_end = t_end;
        self.run.h = None;
        self.run.segments = 0;
        self.run.log.leg = Some(leg);
    }

    /// Integrate the current phase and motion to its first event (also watching `extra`, and
    /// a creep back: a return that stalls without ever reaching v = 0) or to the leg's end
    /// (`None`), acting on the motion's own events: breakaway, stop.
    fn slide(&mut self, extra: Option<EventKind>) -> Result<Option<EventKind>, ModelError> {
        let at_start = self.z()[X] <= 0.0;
        let mut events = mode_events(self.run.phase, self.run.motion, None, at_start);
        let creep =
            (self.run.motion == Motion::Backward).then_some(EventKind::CreepBack(CREEP_SPEED_M_S));
        let mut free = events.iter_mut().filter(|e| e.is_none());
        for e in [extra, creep].into_iter().flatten() {
            if let Some(slot) = free.next() {
                *slot = Some(e);
            }
        }
        let mode = self.run.mode(events);
        let kind = self.run.advance(&mode)?;
        match kind {
            Some(EventKind::BreakawayForward) => self.run.motion = Motion::Forward,
            Some(EventKind::BreakawayBackward) => self.run.motion = Motion::Backward,
            Some(
                EventKind::StopForward
                | EventKind::StopBackward
                | EventKind::Creep(_)
                | EventKind::CreepBack(_),
            ) => self.run.rest(&mode),
            _ => {}
        }
        let next = self.run.mode(events);
        self.run.log.record(&next, self.run.t, &self.run.y);
        Ok(kind)
    }

    /// The return switch: line 3 closes (A keeps the next precharge), S -> E opens.
    fn return_switch(&mut self, reason: SwitchReason) {
        let z = self.z();
        // At home (x_R there) the position is 0 up to the event's round-off.
        self.switch = Some(ReturnSwitch {
            t_s: self.run.t,
            x_m: self.run.offset + z[X].max(0.0),
            reason,
        });
        self.run.log.supply = SupplyBasis::Exhaust {
            before_kg: self.forward_air,
            m_e0_kg: z[ME],
        };
    }

    /// Home: the cap stops the table; its speed there is the return's impact velocity.
    fn arrive_home(&mut self) {
        let v = self.z()[V].abs();
        self.run.start_reached();
        self.home = Some((self.run.t, v));
    }

    /// Whether R1 can break away from rest: with W vented to p_B and E + A equalised to
    /// p_eq = (p_E V_E + p_A V_A) / (V_E + V_A), (p_eq - p_B) F_R + P_load > P0.
    fn recovered_can_break_away(&self) -> bool {
        let (pl, z) = (self.run.plant, self.z());
        let (ve, va) = (pl.vol_e(z[X]), pl.volume_a_m3);
        let p_eq = (z[PE] * ve + z[PA] * va) / (ve + va);
        -pl.net_force(pl.ambient_pressure_pa, p_eq)
            > pl.dry_friction(pl.ambient_pressure_pa, p_eq) + pl.force_eps()
    }

    /// Whether the full supply in E (W at p_B) can move the table back.
    fn supply_can_return(&self) -> bool {
        let pl = self.run.plant;
        -pl.net_force(pl.ambient_pressure_pa, pl.supply_pressure_pa)
            > pl.dry_friction(pl.ambient_pressure_pa, pl.supply_pressure_pa) + pl.force_eps()
    }

    /// Under eq 8 the brake has no E and A states of its own: R1 starts from the closed form's
    /// common pressure, with E and A at the temperature that keeps their mass and energy.
    fn materialise_eq8(&mut self) {
        let Some(_) = self.run.eq8 else { return };
        let mode = self.run.mode([None; MAX_EVENTS]);
        let mut z = self.z();
        let (p, _) = exhaust_of(&mode, &z);
        let pl = self.run.plant;
        let (ve, va, r) = (pl.vol_e(z[X]), pl.volume_a_m3, pl.gas_constant_j_kg_k);
        let t = p * (ve + va) / ((z[ME] + z[MA]) * r);
        (z[PE], z[ME], z[PA], z[MA]) = (p, p * ve / (r * t), p, p * va / (r * t));
        self.run.y = pl.rescale(&z);
        self.run.eq8 = None;
    }

    /// The result, the state handed on (A topped up by the regulator for the supply source).
    fn finish(mut self, outcome: CycleOutcome) -> Cycle {
        let params = self.params();
        let pl = self.run.plant;
        let z = self.z();
        let stopped = outcome == CycleOutcome::Stopped;
        // A cycle that got home (also after hitting the stroke end) has its return and dwell.
        let home = outcome.hands_on();
        let mut end = Carried::of(&z);
        let mut topup = 0.0;
        if home && params.recovery.precharge_source == PrechargeSource::Supply {
            let m_pb = params.recovery.precharge_pa * pl.volume_a_m3
                / (pl.gas_constant_j_kg_k * pl.ambient_temperature_k);
            topup = (m_pb - z[MA]).max(0.0);
            (end.p_a_pa, end.m_a_kg) = (params.recovery.precharge_pa, m_pb);
        }
        // After the return switch the supply feeds E only: the return air is what E gained.
        let return_air = match (self.switch, self.run.log.supply) {
            (Some(_), SupplyBasis::Exhaust { m_e0_kg, .. }) if home => z[ME] - m_e0_kg,
            _ => 0.0,
        };
        let total = self.forward_air + return_air + topup;
        let air = CycleAir {
            forward_supply_kg: self.forward_air,
            return_supply_kg: return_air,
            topup_kg: topup,
            total_kg: total,
            free_air_nl: total / anr_density(&params.gas) * 1000.0,
        };
        let baseline = self
            .x_stop
            .filter(|_| stopped)
            .map(|x| super::baseline_with(pl, x));
        let peaks = self.run.log.peaks;
        let forward = match self.forward.take() {
            Some(f) => f,
            None => self.run.result(),
        };
        let result = CycleResult {
            outcome,
            precharge_pa: self.start.p_a_pa,
            precharge_temperature_k: self.start.precharge_temperature_k(params),
            x_stop_m: forward.x_stop_m,
            t_stop_s: forward.t_stop_s,
            return_switch: self.switch,
            home_time_s: self.home.map(|h| h.0),
            return_impact_velocity_m_s: self.home.map(|h| h.1),
            cycle_time_s: stopped.then_some(self.run.t),
            peak_pressure_exhaust_pa: peaks.p_e,
            peak_pressure_brake_pa: peaks.p_brake,
            air,
            baseline_cycle_kg: baseline,
            savings: baseline.map(|b| 1.0 - total / b),
            steps: self.run.stats.steps,
            rhs_evaluations: self.run.stats.rhs_evals,
            forward,
        };
        let balances = (N == FULL).then(|| {
            let eq8 = params.recovery.connection == crate::params::Connection::PaperEq8;
            balances(pl, &self.run.z0, &z, eq8, self.run.impact_energy_j)
        });
        let trajectory = self.run.log.samples;
        Cycle {
            result,
            end,
            balances,
            trajectory,
        }
    }
}
