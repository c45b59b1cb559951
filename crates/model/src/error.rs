//! The model crate's one error type.

use thiserror::Error;

use crate::config::ConfigError;
use crate::ode::OdeError;

/// What can go wrong reading a machine or simulating its stroke.
#[derive(Debug, Error)]
pub enum ModelError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("integrating the stroke failed")]
    Ode(#[from] OdeError),
    #[error("interrupted")]
    Cancelled,
    #[error(
        "the table was still moving after {max_time_s} s (at x = {x_m:.4} m, v = {v_m_s:.4} m/s): \
         raise solver.max_time or check the friction and the lines"
    )]
    Timeout {
        max_time_s: f64,
        x_m: f64,
        v_m_s: f64,
    },
    #[error(
        "the table kept sticking and slipping ({segments} mode changes by t = {t_s:.4} s, at x = {x_m:.4} m): \
         the dry friction is close to the driving force; lower machine.dry_friction or raise supply.pressure"
    )]
    StickSlip { segments: usize, t_s: f64, x_m: f64 },
    #[error(
        "no periodic steady state within {cycles} cycles: the last cycle of the closer iteration \
         (accelerated, then plain) still changed the carried state by {residual:.3e} (relative; 1e-8 needed); check cycle.dwell_home and the friction"
    )]
    NoSteadyState { cycles: usize, residual: f64 },
    #[error(
        "cylinder.initial_state = \"steady-cycle\": the machine's cycle ends `{outcome}` (it does \
         not get home), so there is no steady state for the stroke to start from; use \
         initial_state = \"configured\" or check the friction and the return"
    )]
    NoSteadyStart { outcome: String },
}
