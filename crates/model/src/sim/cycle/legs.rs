//! One cycle's legs after the forward stroke (docs/model.md "The cycle", 2-4, and "Where the
//! phases meet"), as methods of a [`Legs`] value that owns the stroke's `Run`.

use crate::air;
use crate::error::ModelError;
use crate::ode::MAX_EVENTS;
use crate::params::{Params, PrechargeSource};
use crate::plant::*;
use crate::sim::run::{screen, Run, SupplyBasis};
use crate::sim::{Leg, Outcome, SimOptions, SimResult};

use super::{
    Carried, Cycle, CycleAir, CycleOutcome, CycleResult, ReturnSwitch, SwitchReason, RETURN_CAP_S,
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
    run.tag_legs();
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
        self.run.z()
    }

    fn params(&self) -> &'a Params {
        self.run.params()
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
                self.run.absorb_impact_at_end();
                CycleOutcome::EndOfStroke
            }
        };
        let z = self.z();
        self.x_stop = (outcome == CycleOutcome::Stopped).then_some(z[X]);
        self.run.reexamine_rest();
        self.run.set_supply(SupplyBasis::Work {
            before_kg: self.forward_air,
            m_w0_kg: z[MW],
        });
        Ok(outcome)
    }

    /// Phase 2, the dwell at the stop: lines as in the brake, the motion goes on (a rebound slides).
    fn dwell_stop(&mut self) -> Result<(), ModelError> {
        let until = self.run.t() + self.params().cycle.dwell_stop_s;
        self.run.begin_leg(Leg::DwellStop, Phase::Brake, until);
        while self.run.t() < until {
            match self.run.slide(None)? {
                None => break,
                Some(EventKind::EndOfStroke) => self.run.hold_at_end(),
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
        self.run.materialise_eq8();
        let cap = self.run.t() + RETURN_CAP_S;
        self.run
            .begin_leg(Leg::RecoveredReturn, Phase::Recovered, cap);
        let x_r = self.params().cycle.return_switch_at_m - self.run.offset();
        let x = self.z()[X];
        if x <= x_r {
            self.return_switch(SwitchReason::Position);
            if x <= 0.0 {
                self.arrive_home();
            }
            return Ok(true);
        }
        if self.run.motion() == Motion::Stick && !self.recovered_can_break_away() {
            self.return_switch(SwitchReason::NoBreakaway);
            return Ok(true);
        }
        loop {
            let watch = (x_r > 0.0 && self.run.motion() == Motion::Backward)
                .then_some(EventKind::ReturnAt(x_r));
            let reason = match self.run.slide(watch)? {
                None => return Ok(false),
                Some(EventKind::ReturnAt(_)) => SwitchReason::Position,
                Some(EventKind::StartReached) => {
                    // Home on the recovered air alone (x_R at home).
                    self.return_switch(SwitchReason::Position);
                    self.arrive_home();
                    return Ok(true);
                }
                Some(EventKind::EndOfStroke) => {
                    self.run.hold_at_end();
                    continue;
                }
                // A creep back is a stall: the recovered air can no longer move the table.
                Some(EventKind::CreepBack(_)) => SwitchReason::Stick,
                Some(_) if self.run.motion() == Motion::Stick => SwitchReason::Stick,
                Some(_) => continue,
            };
            self.return_switch(reason);
            return Ok(true);
        }
    }

    /// R2: supply into E, W vented, until home. `false`: `no_return`.
    fn supplied(&mut self) -> Result<bool, ModelError> {
        let cap = self.run.t() + RETURN_CAP_S;
        self.run
            .begin_leg(Leg::SuppliedReturn, Phase::Supplied, cap);
        if self.z()[X] <= 0.0 {
            self.arrive_home();
            return Ok(true);
        }
        loop {
            if self.run.motion() == Motion::Stick && !self.supply_can_return() {
                return Ok(false);
            }
            match self.run.slide(None)? {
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
        let until = self.run.t() + self.params().cycle.dwell_home_s;
        self.run.begin_leg(Leg::DwellHome, Phase::Supplied, until);
        self.run.set_motion(Motion::Stick);
        if until > self.run.t() {
            let mode = self.run.mode([None; MAX_EVENTS]);
            self.run.advance(&mode)?;
        }
        Ok(())
    }

    /// The return switch: line 3 closes (A keeps the next precharge), S -> E opens.
    fn return_switch(&mut self, reason: SwitchReason) {
        let z = self.z();
        // At home (x_R there) the position is 0 up to the event's round-off.
        self.switch = Some(ReturnSwitch {
            t_s: self.run.t(),
            x_m: self.run.offset() + z[X].max(0.0),
            reason,
        });
        self.run.set_supply(SupplyBasis::Exhaust {
            before_kg: self.forward_air,
            m_e0_kg: z[ME],
        });
    }

    /// Home: the cap stops the table; its speed there is the return's impact velocity.
    fn arrive_home(&mut self) {
        let v = self.z()[V].abs();
        self.run.start_reached();
        self.home = Some((self.run.t(), v));
    }

    /// Whether R1 can break away from rest: with W vented to p_B and E + A equalised to
    /// p_eq = (p_E V_E + p_A V_A) / (V_E + V_A), (p_eq - p_B) F_R + P_load > P0.
    fn recovered_can_break_away(&self) -> bool {
        let (pl, z) = (self.run.plant(), self.z());
        let (ve, va) = (pl.vol_e(z[X]), pl.volume_a_m3);
        let p_eq = (z[PE] * ve + z[PA] * va) / (ve + va);
        -pl.net_force(pl.ambient_pressure_pa, p_eq)
            > pl.dry_friction(pl.ambient_pressure_pa, p_eq) + pl.force_eps()
    }

    /// Whether the full supply in E (W at p_B) can move the table back.
    fn supply_can_return(&self) -> bool {
        let pl = self.run.plant();
        -pl.net_force(pl.ambient_pressure_pa, pl.supply_pressure_pa)
            > pl.dry_friction(pl.ambient_pressure_pa, pl.supply_pressure_pa) + pl.force_eps()
    }

    /// The result, the state handed on (A topped up by the regulator for the supply source).
    fn finish(mut self, outcome: CycleOutcome) -> Cycle {
        let params = self.params();
        let pl = self.run.plant();
        let z = self.z();
        let stopped = outcome == CycleOutcome::Stopped;
        // A cycle that got home (also after hitting the stroke end) has its return and dwell.
        let home = outcome.hands_on();
        let mut end = Carried::of(&z);
        let mut topup = 0.0;
        if home && params.recovery.precharge_source == PrechargeSource::Supply {
            let m_pb = pl.ambient_mass_kg(params.recovery.precharge_pa, pl.volume_a_m3);
            topup = (m_pb - z[MA]).max(0.0);
            (end.p_a_pa, end.m_a_kg) = (params.recovery.precharge_pa, m_pb);
        }
        // After the return switch the supply feeds E only: the return air is what E gained.
        let return_air = match (self.switch, self.run.supply()) {
            (Some(_), SupplyBasis::Exhaust { m_e0_kg, .. }) if home => z[ME] - m_e0_kg,
            _ => 0.0,
        };
        let total = self.forward_air + return_air + topup;
        let air = CycleAir {
            forward_supply_kg: self.forward_air,
            return_supply_kg: return_air,
            topup_kg: topup,
            total_kg: total,
            free_air_nl: air::free_air_nl(total, &params.gas),
        };
        let baseline = self
            .x_stop
            .filter(|_| stopped)
            .map(|x| air::baseline_cycle(pl, x));
        let peaks = self.run.peaks();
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
            cycle_time_s: stopped.then_some(self.run.t()),
            peak_pressure_exhaust_pa: peaks.p_e,
            peak_pressure_brake_pa: peaks.p_brake,
            air,
            baseline_cycle_kg: baseline,
            savings: baseline.map(|b| 1.0 - total / b),
            steps: self.run.stats().steps,
            rhs_evaluations: self.run.stats().rhs_evals,
            forward,
        };
        let balances = (N == FULL).then(|| {
            let eq8 = params.recovery.connection == crate::params::Connection::PaperEq8;
            self.run.balances_to_now(eq8)
        });
        let trajectory = self.run.into_samples();
        Cycle {
            result,
            end,
            balances,
            trajectory,
        }
    }
}
