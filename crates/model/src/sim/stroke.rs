//! One stroke (docs/model.md "The stroke, as events"): stick until breakaway, drive, switch at
//! x_SP (optionally after a valve delay), brake, stop; from the configured state or from the
//! machine's steady cycle.

use crate::error::ModelError;
use crate::params::{InitialState, Params};
use crate::plant::{Plant, CORE, FULL};

use super::cycle::{steady_cycle_start, Carried};
use super::run::{screen, Run};
use super::{SimOptions, Stroke};

/// Simulate one stroke of `params`, from the configured state or (`cylinder.initial_state =
/// "steady-cycle"`) from what the machine's steady cycle leaves in W and E.
pub fn simulate(params: &Params, opts: &SimOptions) -> Result<Stroke, ModelError> {
    let start = match params.cylinder.initial_state {
        InitialState::Configured => None,
        InitialState::SteadyCycle => Some(steady_cycle_start(params, opts)?),
    };
    if opts.balances {
        stroke::<FULL>(params, opts, start.as_ref())
    } else {
        stroke::<CORE>(params, opts, start.as_ref())
    }
}

/// `simulate` with the plant of `N` states, from `start` (None: the configured state): mode
/// after mode until an outcome.
fn stroke<const N: usize>(
    params: &Params,
    opts: &SimOptions,
    start: Option<&Carried>,
) -> Result<Stroke, ModelError> {
    screen(params)?;
    let plant = Plant::<N>::new(params);
    let z0 = match start {
        Some(c) => c.state::<N>(),
        None => plant.initial_state(params),
    };
    let mut run = Run::start(params, opts, &plant, z0)?;
    run.forward()?;
    Ok(run.finish())
}
