//! RODAS: Hairer & Wanner's 6-stage Rosenbrock method of order 4(3), L-stable and stiffly
//! accurate (the last two stages are the solutions: y_new = Y_6 + k_6, embedded = Y_6, so the
//! error estimate is k_6 itself).
//!
//! Coefficients: METH = 1 of subroutine ROCOE in Hairer's rodas.f (E. Hairer & G. Wanner,
//! "Solving Ordinary Differential Equations II", 2nd ed. 1996, Sec. IV.7; rodas.f cites p. 452
//! for this set), transcribed from the copy of rodas.f shipped with KPP (the Kinetic
//! PreProcessor) and checked digit by digit against the C# port in wo80/mathnet-extensions
//! (`src/Numerics/OdeSolvers/Stiff/Rosenbrock4.cs`, "based on Fortran code RODAS").
//! The order tests below would catch a mistyped digit.
//!
//! Formulation (as in rodas.f, with an analytic df/dt): with E = I/(h γ) - J, J = f_y(t, y),
//! f_t = f_t(t, y),
//!
//!   E k_i = f(t + c_i h, y + Σ_j a_ij k_j) + Σ_j (c_ij / h) k_j + h d_i f_t,   i = 1..6,
//!
//! y_new = y + Σ a_6j k_j + k_6 (c_5 = c_6 = 1, d_5 = d_6 = 0). One LU of E per attempt; J
//! and f at the step's start are reused when a step is rejected.
//!
//! Dense output: RODAS' own 3rd-order continuous extension (rodas.f CONTRO; local error
//! O(h^4)), y(t + θh) = (1-θ) y + θ (y_new + (1-θ)(Σ d2_j k_j + θ Σ d3_j k_j)). Chosen over a
//! cubic Hermite from (y, f, y_new, f_new) because it is built from the stages, so it inherits
//! the method's behaviour on stiff components (a Hermite cubic uses f at the ends, which for a
//! stiff component is a large number times a small deviation from the slow manifold), and it
//! needs no f evaluation at the new point before an event is known to be there. Same accuracy
//! order otherwise, and its two extra vectors are formed only when an event fires.
//!
//! Step control as in rodas.f: safety 0.9, h_new/h in [1/5, 6], the predictive (Gustafsson)
//! controller, and no growth on the step right after a rejection.

// The coefficients keep every digit of rodas.f.
#![allow(clippy::excessive_precision)]

use nalgebra::{SMatrix, SVector};

use super::driver::{all_finite, check, error_norm, Bad, Stepper, Trial};
use super::lu::Lu;
use super::{Quantity, Stats, System};

// ROCOE, METH = 1.
const C2: f64 = 0.386;
const C3: f64 = 0.21;
const C4: f64 = 0.63;
const D1: f64 = 0.25;
const D2: f64 = -0.1043;
const D3: f64 = 0.1035;
const D4: f64 = -0.3620000000000023e-01;
const A21: f64 = 0.1544000000000000e+01;
const A31: f64 = 0.9466785280815826e+00;
const A32: f64 = 0.2557011698983284e+00;
const A41: f64 = 0.3314825187068521e+01;
const A42: f64 = 0.2896124015972201e+01;
const A43: f64 = 0.9986419139977817e+00;
const A51: f64 = 0.1221224509226641e+01;
const A52: f64 = 0.6019134481288629e+01;
const A53: f64 = 0.1253708332932087e+02;
const A54: f64 = -0.6878860361058950e+00;
const C21: f64 = -0.5668800000000000e+01;
const C31: f64 = -0.2430093356833875e+01;
const C32: f64 = -0.2063599157091915e+00;
const C41: f64 = -0.1073529058151375e+00;
const C42: f64 = -0.9594562251023355e+01;
const C43: f64 = -0.2047028614809616e+02;
const C51: f64 = 0.7496443313967647e+01;
const C52: f64 = -0.1024680431464352e+02;
const C53: f64 = -0.3399990352819905e+02;
const C54: f64 = 0.1170890893206160e+02;
const C61: f64 = 0.8083246795921522e+01;
const C62: f64 = -0.7981132988064893e+01;
const C63: f64 = -0.3152159432874371e+02;
const C64: f64 = 0.1631930543123136e+02;
const C65: f64 = -0.6058818238834054e+01;
const GAMMA: f64 = 0.25;
const D21: f64 = 0.1012623508344586e+02;
const D22: f64 = -0.7487995877610167e+01;
const D23: f64 = -0.3480091861555747e+02;
const D24: f64 = -0.7992771707568823e+01;
const D25: f64 = 0.1025137723295662e+01;
const D31: f64 = -0.6762803392801253e+00;
const D32: f64 = 0.6087714651680015e+01;
const D33: f64 = 0.1643084320892478e+02;
const D34: f64 = 0.2476722511418386e+02;
const D35: f64 = -0.6594389125716872e+01;

// rodas.f defaults.
const SAFE: f64 = 0.9;
/// h_new / h <= FAC_MAX.
const FAC_MAX: f64 = 6.0;
/// h_new / h >= FAC_MIN.
const FAC_MIN: f64 = 0.2;

pub(crate) struct Rodas4<const N: usize> {
    /// f, df/dy and df/dt at the step's start.
    f0: SVector<f64, N>,
    jac: SMatrix<f64, N, N>,
    ft: SVector<f64, N>,
    /// LU of I/(h γ) - J, and the h it was formed for (NaN: none valid).
    lu: Lu<N>,
    lu_h: f64,
    /// Stages of the last attempt (k6 is the error estimate; the dense output uses k1..k5).
    k: [SVector<f64, N>; 5],
    y_old: SVector<f64, N>,
    y_new: SVector<f64, N>,
    /// Gustafsson controller memory: last accepted h and error; accepted steps so far.
    h_acc: f64,
    err_acc: f64,
    n_acc: usize,
}

impl<const N: usize> Rodas4<N> {
    pub(crate) fn new() -> Self {
        Rodas4 {
            f0: SVector::zeros(),
            jac: SMatrix::zeros(),
            ft: SVector::zeros(),
            lu: Lu::identity(),
            lu_h: f64::NAN,
            k: [SVector::zeros(); 5],
            y_old: SVector::zeros(),
            y_new: SVector::zeros(),
            h_acc: 0.0,
            err_acc: 1e-2,
            n_acc: 0,
        }
    }

    /// f, J, df/dt at (t, y).
    #[inline]
    fn eval_point<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        stats: &mut Stats,
    ) -> Result<(), Bad> {
        self.f0 = sys.rhs_and_jacobian(t, y, &mut self.jac);
        stats.rhs_evals += 1;
        stats.jac_evals += 1;
        check(&self.f0, Quantity::Rhs)?;
        // Only the leading implicit_dim() columns are used (the others belong to quadratures
        // and must be zero), so only they are checked; a slice, so that the check vectorises.
        let m = sys.implicit_dim();
        let used = &self.jac.as_slice()[..m * N];
        if !all_finite(used) {
            let idx = used.iter().position(|x| !x.is_finite()).unwrap_or(0);
            return Err(Bad::Jacobian(idx % N, idx / N));
        }
        self.ft = sys.dfdt(t, y);
        check(&self.ft, Quantity::DfDt)?;
        self.lu_h = f64::NAN;
        Ok(())
    }
}

impl<const N: usize> Stepper<N> for Rodas4<N> {
    const ORDER: i32 = 4;

    #[inline]
    fn start<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        stats: &mut Stats,
    ) -> Result<(), Bad> {
        self.eval_point(sys, t, y, stats)
    }

    #[inline]
    fn f0(&self) -> &SVector<f64, N> {
        &self.f0
    }

    #[inline]
    fn attempt<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        h: f64,
        rtol: f64,
        atol: f64,
        stats: &mut Stats,
    ) -> Trial {
        // E = I/(h γ) - J, factorised once per distinct h.
        if self.lu_h != h {
            stats.lu_decomps += 1;
            if !self
                .lu
                .factor_shifted(&self.jac, 1.0 / (h * GAMMA), sys.implicit_dim())
            {
                self.lu_h = f64::NAN;
                return Trial::Singular;
            }
            self.lu_h = h;
        }
        let lu = &self.lu;
        let m = sys.implicit_dim();
        let inv_h = 1.0 / h;
        macro_rules! rhs {
            ($dt:expr, $y:expr) => {{
                let f = sys.rhs($dt, &$y);
                stats.rhs_evals += 1;
                if let Err(b) = check(&f, Quantity::Rhs) {
                    return Trial::NonFinite(b);
                }
                f
            }};
        }
        let solve = |mut b: SVector<f64, N>| {
            lu.solve_block(&mut b, m);
            b
        };
        let ft = &self.ft;

        let k1 = solve(self.f0 + ft * (h * D1));
        let f = rhs!(t + C2 * h, y + k1 * A21);
        let k2 = solve(f + ft * (h * D2) + k1 * (C21 * inv_h));
        let f = rhs!(t + C3 * h, y + k1 * A31 + k2 * A32);
        let k3 = solve(f + ft * (h * D3) + (k1 * C31 + k2 * C32) * inv_h);
        let f = rhs!(t + C4 * h, y + k1 * A41 + k2 * A42 + k3 * A43);
        let k4 = solve(f + ft * (h * D4) + (k1 * C41 + k2 * C42 + k3 * C43) * inv_h);
        let y5 = y + k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54;
        let f = rhs!(t + h, y5);
        let k5 = solve(f + (k1 * C51 + k2 * C52 + k3 * C53 + k4 * C54) * inv_h);
        // Embedded (3rd-order) solution, then the 4th-order one.
        let y6 = y5 + k5;
        let f = rhs!(t + h, y6);
        let k6 = solve(f + (k1 * C61 + k2 * C62 + k3 * C63 + k4 * C64 + k5 * C65) * inv_h);
        let y_new = y6 + k6;
        if let Err(b) = check(&y_new, Quantity::State) {
            // Finite stages but an overflowing sum: treat like a non-finite stage.
            return Trial::NonFinite(b);
        }
        self.k = [k1, k2, k3, k4, k5];
        self.y_old = *y;
        self.y_new = y_new;
        Trial::Done {
            err: error_norm(&k6, y, &y_new, rtol, atol, sys.implicit_dim()),
        }
    }

    #[inline]
    fn y_new(&self) -> &SVector<f64, N> {
        &self.y_new
    }

    #[inline]
    fn dense(&self, theta: f64) -> SVector<f64, N> {
        let [k1, k2, k3, k4, k5] = &self.k;
        let c2 = k1 * D21 + k2 * D22 + k3 * D23 + k4 * D24 + k5 * D25;
        let c3 = k1 * D31 + k2 * D32 + k3 * D33 + k4 * D34 + k5 * D35;
        let th1 = 1.0 - theta;
        self.y_old * th1 + (self.y_new + (c2 + c3 * theta) * th1) * theta
    }

    #[inline]
    fn advance<S: System<N>>(&mut self, sys: &S, t_new: f64, stats: &mut Stats) -> Result<(), Bad> {
        let y = self.y_new;
        self.eval_point(sys, t_new, &y, stats)
    }

    #[inline]
    fn h_accepted(&mut self, h: f64, err: f64) -> f64 {
        // rodas.f: FAC = max(FAC2, min(FAC1, err^(1/4) / SAFE)), h_new = h / FAC.
        // x^(1/4) as two square roots: `powf` twice per step was a few percent of a stroke.
        let mut fac = (err.sqrt().sqrt() / SAFE).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
        if self.n_acc > 0 {
            // Predictive controller of Gustafsson.
            let facgus = (self.h_acc / h) * (err * err / self.err_acc).sqrt().sqrt() / SAFE;
            fac = fac.max(facgus.clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN));
        }
        self.n_acc += 1;
        self.h_acc = h;
        self.err_acc = err.max(1e-2);
        h / fac
    }

    #[inline]
    fn h_rejected(&mut self, h: f64, err: f64) -> f64 {
        h / (err.sqrt().sqrt() / SAFE).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN)
    }
}
