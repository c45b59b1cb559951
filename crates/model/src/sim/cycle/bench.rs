//! The start of a single stroke with `cylinder.initial_state = "steady-cycle"` (docs/model.md
//! "The stroke, as events", Start): a test bench on a running machine sets the precharge and
//! runs one stroke, so W and E hold what the machine's return and dwell at home leave, not the
//! configured state.
//!
//! That state is the periodic steady state of the bench cycle: the machine's cycle with A reset
//! to (p_PB, T_B) at the end of every dwell at home, which is what `precharge_source =
//! "supply"`'s regulator does (here without its bound p_PB <= p_M: a bench may precharge above
//! the supply by other means). The iteration starts from W at p_B and E at p_M, both at T_B,
//! the state a long dwell at home approaches, so it converges in a few cycles.
//!
//! Near a stop that only just holds, the integration's own scatter (rtol 1e-6) keeps the cycle
//! map from settling to the steady state's 1e-8: W's mass, vented through line 1's linear
//! band at home, wanders by some 1e-7 from cycle to cycle while the stop moves by 1e-10 m. When
//! the iteration ends there ([`ModelError::NoSteadyState`] with a residual below
//! [`FALLBACK_TOLERANCE`]), it is run again to that tolerance.

use crate::error::ModelError;
use crate::params::{InitialState, Params, PrechargeSource};
use crate::plant::{Plant, CORE, ME, PE};
use crate::sim::SimOptions;

use super::{steady_state, Carried, SteadyOptions};

/// The tolerance of the second attempt (module doc).
pub(crate) const FALLBACK_TOLERANCE: f64 = 1e-6;

/// The carried state (W, E, A at home, at rest) a `"steady-cycle"` stroke of `params` starts
/// from. A bench cycle that does not get home has no steady state: an error naming its outcome.
pub(crate) fn steady_cycle_start(
    params: &Params,
    opts: &SimOptions,
) -> Result<Carried, ModelError> {
    let mut bench = params.clone();
    bench.recovery.precharge_source = PrechargeSource::Supply;
    bench.cylinder.initial_state = InitialState::Configured;
    let quiet = SimOptions {
        trajectory: false,
        balances: false,
        ..*opts
    };
    let first = long_dwell_state(&bench);
    let s = match steady_state(&bench, &quiet, &SteadyOptions::default(), Some(&first)) {
        Err(ModelError::NoSteadyState { residual, .. }) if residual < FALLBACK_TOLERANCE => {
            let loose = SteadyOptions {
                tolerance: FALLBACK_TOLERANCE,
                ..SteadyOptions::default()
            };
            steady_state(&bench, &quiet, &loose, Some(&first))?
        }
        other => other?,
    };
    let outcome = s.steady.result.outcome;
    if outcome.hands_on() || outcome == super::CycleOutcome::NoMotion {
        // A table that never breaks away has no cycle: its stroke starts where it stands.
        return Ok(s.start);
    }
    Err(ModelError::NoSteadyStart {
        outcome: outcome.as_str().to_string(),
    })
}

/// W at p_B and E at p_M, both at T_B, A at the precharge: what a long dwell at home leaves.
fn long_dwell_state(params: &Params) -> Carried {
    let plant = Plant::<CORE>::new(params);
    let mut z = plant.initial_state(params);
    let p_m = plant.supply_pressure_pa;
    z[ME] *= p_m / z[PE];
    z[PE] = p_m;
    Carried::of(&z)
}
