//! Dormand–Prince 5(4) with FSAL, Hairer's PI step control and Shampine's dense output.
//!
//! Coefficients: J. R. Dormand & P. J. Prince, "A family of embedded Runge-Kutta formulae",
//! J. Comput. Appl. Math. 6 (1980) 19–26; the error coefficients E_i = b_i - b̂_i and the dense
//! output coefficients D_i of L. F. Shampine, "Some practical Runge-Kutta formulas", Math. Comp.
//! 46 (1986) 135–150, as they appear in Hairer's DOPRI5 (dopri5.f, HNW I Sec. II.5/II.6;
//! transcribed from the C port in mrc-ide/dde `src/dopri_5.c`). The interpolant is Hairer's
//! CONTD5 form; the test `dense_output_matches_scipy_p_matrix` checks it against the
//! independent `P` matrix of scipy's `RK45` (scipy/integrate/_ivp/rk.py).
//!
//! Step control as in DOPRI5: safety 0.9, h_new/h in [0.2, 10], PI control with beta = 0.04,
//! and no growth on the step right after a rejection.

use nalgebra::SVector;

use super::driver::{check, error_norm, Bad, Stepper, Trial};
use super::{Quantity, Stats, System};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// The 5th-order weights (= row 7 of A: FSAL).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error estimate: y5 - y4 = h sum E_i k_i.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Shampine's dense output (the 5th CONTD5 coefficient).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Hairer's defaults, but for the safety factor: 0.8 (MATLAB's ode45) instead of 0.9. The
// stroke's step sequences shrink as a line nears its linear band, where 0.9 had every other
// step rejected (the counts: `docs/performance.md`).
const SAFE: f64 = 0.8;
/// h_new / h >= FAC_MIN.
const FAC_MIN: f64 = 0.2;
/// h_new / h <= FAC_MAX.
const FAC_MAX: f64 = 10.0;
/// PI control: exponent of the previous error.
const BETA: f64 = 0.04;
/// ln 1e-4: the previous error norm counts as at least 1e-4.
const LN_FACOLD_MIN: f64 = -9.210340371976182;
/// Exponent of the current error (1/5 - 0.75 beta).
const EXPO1: f64 = 0.2 - BETA * 0.75;

/// Hairer's stiffness test (dopri5.f): h λ is estimated as h |k7 - k6| / |y7 - y6| from the
/// last two stages, whose arguments y6 and y7 = y_new lie close together; past the real stability
/// boundary of DOPRI5 (3.25) on this many accepted steps (without `NONSTIFF_RESET` non-stiff
/// ones in between) the problem counts as stiff.
const STIFF_STEPS: u32 = 5;
const NONSTIFF_RESET: u32 = 6;
const STABILITY_BOUNDARY: f64 = 3.25;

pub(crate) struct Dopri5<const N: usize> {
    /// Stages k1..k7 of the last attempt (k1 = f at its start, k7 = f at its end).
    k: [SVector<f64, N>; 7],
    y_old: SVector<f64, N>,
    y_new: SVector<f64, N>,
    h: f64,
    /// ln of the previous accepted error norm, at least ln 1e-4 (PI control).
    ln_facold: f64,
    /// h λ estimate of the last attempt, and the stiffness test's counters.
    h_lambda: f64,
    stiff_count: u32,
    nonstiff_count: u32,
}

impl<const N: usize> Dopri5<N> {
    pub(crate) fn new() -> Self {
        Dopri5 {
            k: [SVector::zeros(); 7],
            y_old: SVector::zeros(),
            y_new: SVector::zeros(),
            h: 0.0,
            ln_facold: LN_FACOLD_MIN,
            h_lambda: 0.0,
            stiff_count: 0,
            nonstiff_count: 0,
        }
    }
}

impl<const N: usize> Stepper<N> for Dopri5<N> {
    const ORDER: i32 = 5;

    #[inline]
    fn start<S: System<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &SVector<f64, N>,
        stats: &mut Stats,
    ) -> Result<(), Bad> {
        self.k[0] = sys.rhs(t, y);
        stats.rhs_evals += 1;
        check(&self.k[0], Quantity::Rhs)
    }

    #[inline]
    fn f0(&self) -> &SVector<f64, N> {
        &self.k[0]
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
        macro_rules! stage {
            ($dt:expr, $y:expr) => {{
                let k = sys.rhs($dt, &$y);
                stats.rhs_evals += 1;
                if let Err(b) = check(&k, Quantity::Rhs) {
                    return Trial::NonFinite(b);
                }
                k
            }};
        }
        let k1 = self.k[0];
        let k2 = stage!(t + C2 * h, y + k1 * (h * A21));
        let k3 = stage!(t + C3 * h, y + (k1 * A31 + k2 * A32) * h);
        let k4 = stage!(t + C4 * h, y + (k1 * A41 + k2 * A42 + k3 * A43) * h);
        let k5 = stage!(
            t + C5 * h,
            y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h
        );
        let y6 = y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h;
        let k6 = stage!(t + h, y6);
        let y_new = y + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
        if let Err(b) = check(&y_new, Quantity::State) {
            return Trial::NonFinite(b);
        }
        let k7 = stage!(t + h, y_new);
        let m = sys.implicit_dim();
        let (num, den) = (0..m).fold((0.0, 0.0), |(n, d), i| {
            (n + (k7[i] - k6[i]).powi(2), d + (y_new[i] - y6[i]).powi(2))
        });
        self.h_lambda = if den > 0.0 {
            h * (num / den).sqrt()
        } else {
            0.0
        };
        let e = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
        self.k = [k1, k2, k3, k4, k5, k6, k7];
        self.y_old = *y;
        self.y_new = y_new;
        self.h = h;
        Trial::Done {
            err: error_norm(&e, y, &y_new, rtol, atol, m),
        }
    }

    #[inline]
    fn y_new(&self) -> &SVector<f64, N> {
        &self.y_new
    }

    /// Hairer's CONTD5: y0 + θ(Δ + (1-θ)(b + θ(Δ - h k7 - b + (1-θ) h Σ D_i k_i))),
    /// Δ = y1 - y0, b = h k1 - Δ. Exact at θ = 0 and (to rounding) at θ = 1.
    #[inline]
    fn dense(&self, theta: f64) -> SVector<f64, N> {
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let h = self.h;
        let th1 = 1.0 - theta;
        let ydiff = self.y_new - self.y_old;
        let bspl = k1 * h - ydiff;
        let r4 = ydiff - k7 * h - bspl;
        let r5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
        self.y_old + (ydiff + (bspl + (r4 + r5 * th1) * theta) * th1) * theta
    }

    #[inline]
    fn advance<S: System<N>>(
        &mut self,
        _sys: &S,
        _t_new: f64,
        _stats: &mut Stats,
    ) -> Result<(), Bad> {
        // FSAL: the last stage is f at the new point (already checked finite).
        self.k[0] = self.k[6];
        Ok(())
    }

    /// Hairer's PI controller, err^EXPO1 / facold^BETA written as one exponential of logs
    /// (two `powf` per step were a few percent of a stroke).
    #[inline]
    fn h_accepted(&mut self, h: f64, err: f64) -> f64 {
        let ln_err = err.ln();
        let fac = ((EXPO1 * ln_err - BETA * self.ln_facold).exp() / SAFE)
            .clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
        self.ln_facold = ln_err.max(LN_FACOLD_MIN);
        h / fac
    }

    fn accepted_is_stiff(&mut self) -> bool {
        if self.h_lambda > STABILITY_BOUNDARY {
            self.nonstiff_count = 0;
            self.stiff_count += 1;
        } else {
            self.nonstiff_count += 1;
            if self.nonstiff_count == NONSTIFF_RESET {
                self.stiff_count = 0;
            }
        }
        self.stiff_count >= STIFF_STEPS
    }

    #[inline]
    fn h_rejected(&mut self, h: f64, err: f64) -> f64 {
        let fac11 = (EXPO1 * err.ln()).exp();
        h / (fac11 / SAFE).min(1.0 / FAC_MIN)
    }
}

#[cfg(test)]
mod tests {
    use super::super::driver::Stepper;
    use super::super::test_problems::*;
    use super::super::{Method, Problem, Segment, Settings, Solver, Stats};
    use super::*;

    #[test]
    fn coefficients_are_consistent() {
        // Row sums of A equal c; the weights sum to 1; the error weights to 0.
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        close(A21, C2);
        close(A31 + A32, C3);
        close(A41 + A42 + A43, C4);
        close(A51 + A52 + A53 + A54, C5);
        close(A61 + A62 + A63 + A64 + A65, 1.0);
        close(A71 + A73 + A74 + A75 + A76, 1.0);
        close(E1 + E3 + E4 + E5 + E6 + E7, 0.0);
    }

    /// scipy's RK45 writes the same interpolant as y0 + h Σ_j k_j Σ_m P[j][m] θ^(m+1).
    #[test]
    fn dense_output_matches_scipy_p_matrix() {
        #[rustfmt::skip]
        const P: [[f64; 4]; 7] = [
            [1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0,
             -12715105075.0 / 11282082432.0],
            [0.0, 0.0, 0.0, 0.0],
            [0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0,
             87487479700.0 / 32700410799.0],
            [0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0,
             -10690763975.0 / 1880347072.0],
            [0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0,
             701980252875.0 / 199316789632.0],
            [0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0,
             -1453857185.0 / 822651844.0],
            [0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0,
             69997945.0 / 29380423.0],
        ];
        let sys = Oscillator { omega: 1.3 };
        let mut st = Dopri5::<2>::new();
        let mut stats = Stats::default();
        let y0 = sys.y0();
        st.start(&sys, 0.0, &y0, &mut stats).unwrap();
        let h = 0.4;
        assert!(matches!(
            st.attempt(&sys, 0.0, &y0, h, 1e-6, 1e-9, &mut stats),
            Trial::Done { .. }
        ));
        for theta in [0.0f64, 0.1, 0.37, 0.5, 0.9, 1.0] {
            let mut y = y0;
            for (j, row) in P.iter().enumerate() {
                let w: f64 = (0..4).map(|m| row[m] * theta.powi(m as i32 + 1)).sum();
                y += st.k[j] * (h * w);
            }
            let d = st.dense(theta);
            assert!((d - y).amax() < 1e-14, "theta {theta}: {d} vs {y}");
        }
        assert!((st.dense(1.0) - st.y_new).amax() < 1e-15);
        assert_eq!(st.dense(0.0), y0);
    }

    /// Hairer's stiffness test ends a segment on a stiff linear system once the fast mode has
    /// decayed and the steps sit at the stability boundary, and never on non-stiff problems.
    #[test]
    fn stiffness_test_fires_on_stiff_problems_only() {
        fn run<S: System<2>>(sys: &S, y0: SVector<f64, 2>, t_end: f64) -> (Segment<2>, Stats) {
            let s = Settings {
                stop_if_stiff: true,
                ..Settings::new(1e-6, 1e-9, 100_000, f64::INFINITY).unwrap()
            };
            let mut stats = Stats::default();
            let problem = Problem::new(sys, 0.0, y0, t_end).unwrap();
            let seg = Solver::new(Method::Dopri5, s)
                .unwrap()
                .solve(&problem, &mut stats, |_, _| {})
                .unwrap();
            (seg, stats)
        }
        let stiff = StiffLinear {
            lambda_slow: -1.0,
            lambda_fast: -1e4,
        };
        let (seg, stats) = run(&stiff, stiff.y0(), 5.0);
        assert!(seg.stiff && seg.event.is_none(), "{seg:?}");
        // Early: a handful of steps once the fast transient (~1e-3) is gone, not the ~1e4
        // steps DOPRI5 would take to the end at its stability limit.
        assert!(
            seg.t < 0.01 && stats.steps < 60,
            "t {} after {stats:?}",
            seg.t
        );
        // The oscillator is not stiff: integrated to the end.
        let osc = Oscillator { omega: 2.0 };
        let (seg, _) = run(&osc, osc.y0(), 20.0);
        assert!(!seg.stiff && seg.t == 20.0, "{seg:?}");
    }
}
