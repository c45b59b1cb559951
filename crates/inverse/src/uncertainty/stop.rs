//! Where a run leaves the table ([`Stop`]), and the runs whose stop the intervals vary: a
//! stroke, a steady cycle, and a Monte Carlo draw's looser steady cycle.

use recovol_model::cycle::{steady_state, Carried, SteadyOptions};
use recovol_model::params::Params;
use recovol_model::{simulate, Outcome, SimOptions, SimResult};

use crate::error::InverseError;

/// The steady-state tolerance of a Monte Carlo draw judged by its cycle (the run's own and the
/// sensitivities' stay at 1e-8: a central difference needs it). A carried state within 1e-5
/// relative moves x_stop by micrometres, far below the Monte Carlo error of a quantile (0.2 mm
/// and more on the reference), and the draws settle in about half the cycles
/// (docs/performance.md).
pub const DRAW_TOLERANCE: f64 = 1e-5;

/// Where one evaluation left the table, machine coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stop {
    Stopped(f64),
    /// It reached the end of the stroke: the end's coordinate.
    EndOfStroke(f64),
    /// It never moved: the start's coordinate.
    NoMotion(f64),
}

impl Stop {
    /// A stroke's stop (the end or the start when it did not stop).
    pub fn of(params: &Params, r: &SimResult) -> Stop {
        let x0 = params.machine.coordinate_offset_m;
        match (r.outcome, r.x_stop_m) {
            (Outcome::Stopped, Some(x)) => Stop::Stopped(x),
            (Outcome::NoMotion, _) => Stop::NoMotion(x0),
            _ => Stop::EndOfStroke(x0 + params.cylinder.stroke_m),
        }
    }

    /// The coordinate the Monte Carlo quantiles count.
    pub fn x(self) -> f64 {
        match self {
            Stop::Stopped(x) | Stop::EndOfStroke(x) | Stop::NoMotion(x) => x,
        }
    }

    pub fn stopped(self) -> Option<f64> {
        match self {
            Stop::Stopped(x) => Some(x),
            _ => None,
        }
    }
}

/// A stroke's stop (`recovol simulate`).
pub fn stroke_stop(p: &Params) -> Result<Stop, InverseError> {
    let r = simulate(p, &SimOptions::default())?.result;
    Ok(Stop::of(p, &r))
}

/// The steady cycle's stop, warm-started from `warm` (`recovol cycle`): the forward stroke of
/// the steady cycle.
pub fn cycle_stop(warm: Carried) -> impl Fn(&Params) -> Result<Stop, InverseError> + Sync {
    move |p: &Params| {
        let s = steady_state(
            p,
            &SimOptions::default(),
            &SteadyOptions::default(),
            Some(&warm),
        )?;
        Ok(Stop::of(p, &s.steady.result.forward))
    }
}

/// A Monte Carlo draw's steady stop: as [`cycle_stop`], to [`DRAW_TOLERANCE`].
pub fn cycle_draw(warm: Carried) -> impl Fn(&Params) -> Result<Stop, InverseError> + Sync {
    move |p: &Params| {
        let s = steady_state(p, &SimOptions::default(), &draw_steady(), Some(&warm))?;
        Ok(Stop::of(p, &s.steady.result.forward))
    }
}

/// The steady-state options of a Monte Carlo draw ([`DRAW_TOLERANCE`]).
pub fn draw_steady() -> SteadyOptions {
    SteadyOptions {
        tolerance: DRAW_TOLERANCE,
        ..SteadyOptions::default()
    }
}
