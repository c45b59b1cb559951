//! Test problems with known solutions, shared by the tests of both methods and of the driver
//! (in the spirit of diffsol's test problems).

use nalgebra::{Matrix1, Matrix2, SMatrix, SVector, Vector1, Vector2};

use super::{Events, System, MAX_EVENTS};

/// A system with an initial value at t = 0 and its exact solution.
pub(crate) trait TestProblem<const N: usize>: System<N> {
    fn y0(&self) -> SVector<f64, N>;
    fn exact(&self, t: f64) -> SVector<f64, N>;
}

/// log2 of successive error ratios (the observed order when h halves).
pub(crate) fn observed_orders(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// y' = -λ y, y(0) = 1.
pub(crate) struct ExpDecay {
    pub lambda: f64,
}

impl System<1> for ExpDecay {
    fn rhs(&self, _t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        -y * self.lambda
    }
    fn jacobian(&self, _t: f64, _y: &Vector1<f64>) -> Matrix1<f64> {
        Matrix1::new(-self.lambda)
    }
}

impl TestProblem<1> for ExpDecay {
    fn y0(&self) -> Vector1<f64> {
        Vector1::new(1.0)
    }
    fn exact(&self, t: f64) -> Vector1<f64> {
        Vector1::new((-self.lambda * t).exp())
    }
}

/// x'' = -ω² x as (x, v), x(0) = 1, v(0) = 0.
pub(crate) struct Oscillator {
    pub omega: f64,
}

impl Oscillator {
    /// (v² + ω² x²) / 2, conserved.
    pub(crate) fn energy(&self, y: &Vector2<f64>) -> f64 {
        0.5 * (y[1] * y[1] + self.omega * self.omega * y[0] * y[0])
    }
}

impl System<2> for Oscillator {
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], -self.omega * self.omega * y[0])
    }
    fn jacobian(&self, _t: f64, _y: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, -self.omega * self.omega, 0.0)
    }
}

impl TestProblem<2> for Oscillator {
    fn y0(&self) -> Vector2<f64> {
        Vector2::new(1.0, 0.0)
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        let w = self.omega;
        Vector2::new((w * t).cos(), -w * (w * t).sin())
    }
}

/// Logistic growth y' = r y (1 - y/k) (nonlinear, autonomous).
pub(crate) struct Logistic {
    pub r: f64,
    pub k: f64,
    pub y0: f64,
}

impl System<1> for Logistic {
    fn rhs(&self, _t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        Vector1::new(self.r * y[0] * (1.0 - y[0] / self.k))
    }
    fn jacobian(&self, _t: f64, y: &Vector1<f64>) -> Matrix1<f64> {
        Matrix1::new(self.r * (1.0 - 2.0 * y[0] / self.k))
    }
}

impl TestProblem<1> for Logistic {
    fn y0(&self) -> Vector1<f64> {
        Vector1::new(self.y0)
    }
    fn exact(&self, t: f64) -> Vector1<f64> {
        let e = (self.r * t).exp();
        Vector1::new(self.k * self.y0 * e / (self.k + self.y0 * (e - 1.0)))
    }
}

/// x'' = 2 x³ as (x, v), x(0) = v(0) = 1: x = 1/(1 - t), v = x² (a nonlinear system whose
/// errors grow, so orders show cleanly).
pub(crate) struct Cubic;

impl System<2> for Cubic {
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], 2.0 * y[0].powi(3))
    }
    fn jacobian(&self, _t: f64, y: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, 6.0 * y[0] * y[0], 0.0)
    }
}

impl TestProblem<2> for Cubic {
    fn y0(&self) -> Vector2<f64> {
        Vector2::new(1.0, 1.0)
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        let x = 1.0 / (1.0 - t);
        Vector2::new(x, x * x)
    }
}

/// y' = -2 t y, y(0) = 1: y = exp(-t²) (non-autonomous: exercises df/dt).
pub(crate) struct Gaussian;

impl System<1> for Gaussian {
    fn rhs(&self, t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        -y * (2.0 * t)
    }
    fn jacobian(&self, t: f64, _y: &Vector1<f64>) -> Matrix1<f64> {
        Matrix1::new(-2.0 * t)
    }
    fn dfdt(&self, _t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        -y * 2.0
    }
}

impl TestProblem<1> for Gaussian {
    fn y0(&self) -> Vector1<f64> {
        Vector1::new(1.0)
    }
    fn exact(&self, t: f64) -> Vector1<f64> {
        Vector1::new((-t * t).exp())
    }
}

/// y' = A y with eigenvalues λ_s (eigenvector (1, 1)) and λ_f (eigenvector (1, -1)),
/// y(0) = (2, 0): y = e^{λ_s t} (1, 1) + e^{λ_f t} (1, -1).
pub(crate) struct StiffLinear {
    pub lambda_slow: f64,
    pub lambda_fast: f64,
}

impl StiffLinear {
    fn a(&self) -> Matrix2<f64> {
        let (s, f) = (self.lambda_slow, self.lambda_fast);
        Matrix2::new(s + f, s - f, s - f, s + f) * 0.5
    }
}

impl System<2> for StiffLinear {
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        self.a() * y
    }
    fn jacobian(&self, _t: f64, _y: &Vector2<f64>) -> Matrix2<f64> {
        self.a()
    }
}

impl TestProblem<2> for StiffLinear {
    fn y0(&self) -> Vector2<f64> {
        Vector2::new(2.0, 0.0)
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        let s = (self.lambda_slow * t).exp();
        let f = (self.lambda_fast * t).exp();
        Vector2::new(s + f, s - f)
    }
}

/// Constant deceleration x'' = -a from x = 0, v = v0 > 0 (a piece of a piecewise-constant
/// force): v = v0 - a t, x = v0 t - a t²/2; stops at t = v0/a, x = v0²/(2a).
pub(crate) struct ConstDecel {
    pub a: f64,
    pub v0: f64,
}

impl System<2> for ConstDecel {
    fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(y[1], -self.a)
    }
    fn jacobian(&self, _t: f64, _y: &Vector2<f64>) -> Matrix2<f64> {
        Matrix2::new(0.0, 1.0, 0.0, 0.0)
    }
}

impl TestProblem<2> for ConstDecel {
    fn y0(&self) -> Vector2<f64> {
        Vector2::new(0.0, self.v0)
    }
    fn exact(&self, t: f64) -> Vector2<f64> {
        Vector2::new(self.v0 * t - 0.5 * self.a * t * t, self.v0 - self.a * t)
    }
}

/// Events from one closure returning all slots; `n` of them in use.
pub(crate) struct FnEvents<F> {
    pub n: usize,
    pub f: F,
}

/// One event function.
pub(crate) fn event1<const N: usize>(
    g: impl Fn(&SVector<f64, N>) -> f64,
) -> FnEvents<impl Fn(f64, &SVector<f64, N>) -> [f64; MAX_EVENTS]> {
    FnEvents {
        n: 1,
        f: move |_t: f64, y: &SVector<f64, N>| [g(y), 0.0, 0.0, 0.0],
    }
}

impl<const N: usize, F: Fn(f64, &SVector<f64, N>) -> [f64; MAX_EVENTS]> Events<N> for FnEvents<F> {
    fn count(&self) -> usize {
        self.n
    }
    fn eval(&self, t: f64, y: &SVector<f64, N>, g: &mut [f64; MAX_EVENTS]) {
        *g = (self.f)(t, y);
    }
}

/// y' = -y, but the right-hand side turns NaN for t > `t_bad`.
pub(crate) struct NanAfter {
    pub t_bad: f64,
}

impl System<1> for NanAfter {
    fn rhs(&self, t: f64, y: &Vector1<f64>) -> Vector1<f64> {
        if t > self.t_bad {
            Vector1::new(f64::NAN)
        } else {
            -y
        }
    }
    fn jacobian(&self, _t: f64, _y: &Vector1<f64>) -> SMatrix<f64, 1, 1> {
        Matrix1::new(-1.0)
    }
}

/// A 13-state stiff nonlinear chain: y_i' = λ_i (y_{i-1} - y_i) - y_i² / 2, driven by
/// y_{-1} = sin 3t, with rates λ_i log-spaced from 1 to 1e4 (no closed-form solution).
pub(crate) struct Chain {
    pub lambda: [f64; CHAIN],
}

/// States of [`Chain`]: the size of the pneumatic model with its quadratures.
pub(crate) const CHAIN: usize = 13;

impl Chain {
    pub(crate) fn log_spaced() -> Self {
        let mut lambda = [0.0; CHAIN];
        for (i, l) in lambda.iter_mut().enumerate() {
            *l = 10f64.powf(4.0 * i as f64 / (CHAIN - 1) as f64);
        }
        Chain { lambda }
    }

    pub(crate) fn y0() -> SVector<f64, CHAIN> {
        SVector::repeat(0.5)
    }
}

impl System<CHAIN> for Chain {
    fn rhs(&self, t: f64, y: &SVector<f64, CHAIN>) -> SVector<f64, CHAIN> {
        let mut f = SVector::zeros();
        for i in 0..CHAIN {
            let prev = if i == 0 { (3.0 * t).sin() } else { y[i - 1] };
            f[i] = self.lambda[i] * (prev - y[i]) - 0.5 * y[i] * y[i];
        }
        f
    }
    fn jacobian(&self, _t: f64, y: &SVector<f64, CHAIN>) -> SMatrix<f64, CHAIN, CHAIN> {
        let mut j = SMatrix::zeros();
        for i in 0..CHAIN {
            j[(i, i)] = -self.lambda[i] - y[i];
            if i > 0 {
                j[(i, i - 1)] = self.lambda[i];
            }
        }
        j
    }
    fn dfdt(&self, t: f64, _y: &SVector<f64, CHAIN>) -> SVector<f64, CHAIN> {
        let mut d = SVector::zeros();
        d[0] = self.lambda[0] * 3.0 * (3.0 * t).cos();
        d
    }
}

/// The oscillator over 20 s at rtol 1e-9 with `method`: (steps, error at the end, largest
/// relative energy drift).
pub(crate) fn oscillator_run(method: super::Method) -> (usize, f64, f64) {
    use super::{Problem, Settings, Solver, Stats};
    let sys = Oscillator { omega: 2.0 };
    let s = Settings::new(1e-9, 1e-12, 100_000, f64::INFINITY).unwrap();
    let mut stats = Stats::default();
    let mut max_drift: f64 = 0.0;
    let e0 = sys.energy(&sys.y0());
    let t_end = 20.0;
    let problem = Problem::new(&sys, 0.0, sys.y0(), t_end).unwrap();
    let seg = Solver::new(method, s)
        .unwrap()
        .solve(&problem, &mut stats, |_, y| {
            max_drift = max_drift.max((sys.energy(y) - e0).abs() / e0)
        })
        .unwrap();
    ((stats.steps), (seg.y - sys.exact(t_end)).amax(), max_drift)
}
