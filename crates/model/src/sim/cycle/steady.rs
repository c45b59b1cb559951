//! The periodic steady state (docs/model.md "The cycle"): the start state (W, E, A) that one
//! cycle returns to itself, found from the configured first state by Anderson-accelerated
//! iteration of the cycle map.
//!
//! Plain iteration converges only as fast as the slowest mode of the cycle map, A's
//! temperature, which the adiabatic model relaxes only by mixing (tens of cycles). Anderson
//! acceleration (type II: Walker & Ni, "Anderson acceleration for fixed-point iterations",
//! SIAM J. Numer. Anal. 49 (2011); depth m, here 3 by default) extrapolates from the last m
//! residuals, on the six carried values scaled to order one; the fixed point is the same,
//! only reached in fewer cycles. A step that leaves the physical range (a pressure or mass
//! <= 0) falls back to the plain step and restarts the history.

use nalgebra::{DMatrix, DVector};

use crate::error::ModelError;
use crate::params::Params;
use crate::plant::{Plant, CORE};
use crate::sim::SimOptions;

use super::{simulate_cycle, Carried, Cycle, CycleOutcome};

/// How the steady state is searched for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteadyOptions {
    /// Most cycles evaluated (docs/model.md: 100), and as many again by plain iteration when the
    /// accelerated one did not converge in them.
    pub max_cycles: usize,
    /// The steady cycle changes every carried pressure and mass by less than this, relative.
    pub tolerance: f64,
    /// Anderson depth (0: plain iteration).
    pub depth: usize,
}

impl Default for SteadyOptions {
    fn default() -> Self {
        SteadyOptions {
            max_cycles: 100,
            tolerance: 1e-8,
            depth: 3,
        }
    }
}

/// The periodic steady state of a design.
#[derive(Clone, Debug)]
pub struct Steady {
    /// Cycles evaluated, the first and the steady one included.
    pub cycles: usize,
    /// The steady cycle's largest relative change of a carried value (NaN when a cycle broke).
    pub residual: f64,
    /// The cycle from the configured (or given) first state.
    pub first: Cycle,
    /// The steady cycle (or the first that did not complete: its outcome says which).
    pub steady: Cycle,
    /// Its start: the steady state.
    pub start: Carried,
}

impl Steady {
    /// Whether every cycle completed (the steady one is a whole cycle).
    pub fn completed(&self) -> bool {
        self.steady.result.outcome == CycleOutcome::Stopped
    }
}

/// The steady state of `params` from `from` (default: the configured first state). With
/// `opts.trajectory` the steady cycle is run once more to record it (the iteration does not).
pub fn steady_state(
    params: &Params,
    opts: &SimOptions,
    steady: &SteadyOptions,
    from: Option<&Carried>,
) -> Result<Steady, ModelError> {
    let quiet = SimOptions {
        trajectory: false,
        ..*opts
    };
    let scale = scales(params);
    let x0 = from.copied().unwrap_or_else(|| Carried::configured(params));
    let mut acc = Anderson::new(steady.depth);
    let (mut x, mut cycles) = (x0, 0);
    let mut first = None;
    let mut budget = steady.max_cycles;
    // The accelerated iteration's last residual, when plain iteration took over from it.
    let mut accelerated = f64::INFINITY;
    loop {
        let c = simulate_cycle(params, &x, &quiet)?;
        cycles += 1;
        if first.is_none() {
            first = Some(c.clone());
        }
        if !c.result.outcome.hands_on() {
            let steady = match opts.trajectory {
                true => simulate_cycle(params, &x, opts)?,
                false => c,
            };
            return Ok(Steady {
                cycles,
                residual: f64::NAN,
                first: first.unwrap_or_else(|| steady.clone()),
                steady,
                start: x,
            });
        }
        let residual = x.relative_change(&c.end);
        if residual < steady.tolerance {
            let steady = match opts.trajectory {
                true => simulate_cycle(params, &x, opts)?,
                false => c,
            };
            return Ok(Steady {
                cycles,
                residual,
                first: first.unwrap_or_else(|| steady.clone()),
                steady,
                start: x,
            });
        }
        if cycles >= budget {
            if acc.depth == 0 || budget > steady.max_cycles {
                // The closer of the two attempts: a caller that accepts a looser tolerance
                // (the steady-cycle start's fallback) judges by it.
                let residual = residual.min(accelerated);
                return Err(ModelError::NoSteadyState { cycles, residual });
            }
            accelerated = residual;
            // The accelerated iteration did not converge. Seen where the steady state lies at
            // the edge of a jump of the cycle map (a return that just gets home on the
            // recovered air and stalls halfway with a little less precharge): the
            // extrapolated steps cross the edge and back. The machine's own sequence, plain
            // iteration from the first state, gets as many cycles again: it approaches from
            // one side.
            tracing::debug!(
                cycles,
                residual,
                "no convergence: plain iteration from the start"
            );
            acc = Anderson::new(0);
            x = x0;
            budget += steady.max_cycles;
            continue;
        }
        tracing::trace!(cycles, residual, "cycle map");
        x = acc.next(&x, &c.end, &scale);
    }
}

/// The order-one scale of each carried value: the supply pressure, each chamber's mass at
/// supply pressure and ambient temperature at home.
fn scales(params: &Params) -> [f64; 6] {
    let pl = Plant::<CORE>::new(params);
    let m = |v: f64| pl.ambient_mass_kg(pl.supply_pressure_pa, v);
    let p = pl.supply_pressure_pa;
    [
        p,
        m(pl.vol_w(0.0)),
        p,
        m(pl.vol_e(0.0)),
        p,
        m(pl.volume_a_m3),
    ]
}

/// Anderson acceleration's history: the last iterates and residuals, scaled.
struct Anderson {
    depth: usize,
    /// (x_k, f_k = G(x_k) - x_k), oldest first.
    history: Vec<([f64; 6], [f64; 6])>,
}

impl Anderson {
    fn new(depth: usize) -> Anderson {
        Anderson {
            depth,
            history: Vec::with_capacity(depth + 1),
        }
    }

    /// The next iterate from `x` and its image `gx`.
    fn next(&mut self, x: &Carried, gx: &Carried, scale: &[f64; 6]) -> Carried {
        let (xa, ga) = (x.to_array(), gx.to_array());
        let u: [f64; 6] = std::array::from_fn(|i| xa[i] / scale[i]);
        let f: [f64; 6] = std::array::from_fn(|i| (ga[i] - xa[i]) / scale[i]);
        self.history.push((u, f));
        if self.history.len() > self.depth + 1 {
            self.history.remove(0);
        }
        let plain = *gx;
        let Some(step) = self.extrapolate() else {
            return plain;
        };
        let next: [f64; 6] = std::array::from_fn(|i| step[i] * scale[i]);
        if next.iter().all(|v| v.is_finite() && *v > 0.0) {
            Carried::from_array(next)
        } else {
            self.history.clear();
            plain
        }
    }

    /// x_k + f_k - (dX + dF) gamma, gamma = argmin |f_k - dF gamma| (None: no history yet, or
    /// a degenerate least-squares problem).
    fn extrapolate(&self) -> Option<[f64; 6]> {
        let m = self.history.len().checked_sub(1).filter(|&m| m > 0)?;
        let (uk, fk) = self.history[m];
        let mut df = DMatrix::<f64>::zeros(6, m);
        let mut dx = DMatrix::<f64>::zeros(6, m);
        for j in 0..m {
            let (u0, f0) = self.history[j];
            let (u1, f1) = self.history[j + 1];
            for i in 0..6 {
                df[(i, j)] = f1[i] - f0[i];
                dx[(i, j)] = u1[i] - u0[i];
            }
        }
        let gamma = df
            .clone()
            .svd(true, true)
            .solve(&DVector::from_column_slice(&fk), 1e-14)
            .ok()?;
        let corr = (dx + df) * gamma;
        let out: [f64; 6] = std::array::from_fn(|i| uk[i] + fk[i] - corr[i]);
        out.iter().all(|v| v.is_finite()).then_some(out)
    }
}
