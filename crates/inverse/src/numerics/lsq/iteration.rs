//! One run of the trust-region iteration: the Jacobian by finite differences, the step
//! (Gauss-Newton, Cauchy, or the conic subproblem solved by clarabel), the ratio test and the
//! termination tests.

use std::sync::atomic::{AtomicUsize, Ordering};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use crate::error::{BoxedError, LsqError};

use super::*;

pub(super) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One solve: the state shared by the iteration's helpers.
pub(super) struct Run<'a, F> {
    pub(super) settings: &'a TrustRegionSolver,
    pub(super) problem: &'a LeastSquares<F>,
    pub(super) n: usize,
    pub(super) m: usize,
    pub(super) typical: Vec<f64>,
    pub(super) fd_step: f64,
    pub(super) evaluations: AtomicUsize,
    pub(super) jacobian_evaluations: usize,
    pub(super) qp_solves: usize,
    pub(super) qp_fallbacks: usize,
    pub(super) x: Vec<f64>,
    pub(super) r: Vec<f64>,
    pub(super) cost: f64,
    /// Jacobian, m x n.
    pub(super) j: DMatrix<f64>,
    pub(super) g: Vec<f64>,
    pub(super) d: Vec<f64>,
}

/// A candidate step: the scaled step `u`, the trial point, and its
/// predicted reduction.
pub(super) struct Candidate {
    pub(super) u: Vec<f64>,
    pub(super) trial: Vec<f64>,
    pub(super) pred: f64,
}

impl<'a, F, E> Run<'a, F>
where
    F: Fn(&[f64]) -> Result<Vec<f64>, E> + Sync,
    E: Into<BoxedError>,
{
    pub(super) fn new(
        settings: &'a TrustRegionSolver,
        problem: &'a LeastSquares<F>,
        x0: &[f64],
    ) -> Result<Self, LsqError> {
        let n = problem.n_params();
        if x0.len() != n {
            return Err(LsqError::StartLength {
                expected: n,
                found: x0.len(),
            });
        }
        for (index, &value) in x0.iter().enumerate() {
            let (lower, upper) = (problem.lower[index], problem.upper[index]);
            if !value.is_finite() || value < lower || value > upper {
                return Err(LsqError::StartOutsideBounds {
                    index,
                    value,
                    lower,
                    upper,
                });
            }
        }
        let typical = (0..n)
            .map(|i| {
                let width = problem.upper[i] - problem.lower[i];
                if x0[i] != 0.0 {
                    x0[i].abs()
                } else if width.is_finite() && width > 0.0 {
                    width
                } else {
                    1.0
                }
            })
            .collect();
        let mut run = Run {
            settings,
            problem,
            n,
            m: 0,
            typical,
            fd_step: settings
                .fd_step
                .unwrap_or_else(|| settings.fd_scheme.default_step()),
            evaluations: AtomicUsize::new(0),
            jacobian_evaluations: 0,
            qp_solves: 0,
            qp_fallbacks: 0,
            x: x0.to_vec(),
            r: Vec::new(),
            cost: 0.0,
            j: DMatrix::zeros(0, n),
            g: vec![0.0; n],
            d: vec![0.0; n],
        };
        let r = run.eval_raw(x0)?;
        if r.is_empty() {
            return Err(LsqError::NoResiduals);
        }
        run.m = r.len();
        check_finite(&r, x0)?;
        run.cost = 0.5 * dot(&r, &r);
        run.r = r;
        Ok(run)
    }

    /// Evaluate the residuals (counted), checking only the length.
    pub(super) fn eval_raw(&self, p: &[f64]) -> Result<Vec<f64>, LsqError> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let r = self.problem.residuals(p)?;
        if self.m != 0 && r.len() != self.m {
            return Err(LsqError::ResidualLength {
                expected: self.m,
                found: r.len(),
                point: p.to_vec(),
            });
        }
        Ok(r)
    }

    /// Evaluate at `p` with parameter `i` set to `value`, requiring finite
    /// residuals.
    pub(super) fn eval_shifted(&self, i: usize, value: f64) -> Result<Vec<f64>, LsqError> {
        let mut p = self.x.clone();
        p[i] = value;
        let r = self.eval_raw(&p)?;
        check_finite(&r, &p)?;
        Ok(r)
    }

    /// One Jacobian column by finite differences, stepping inward at bounds.
    pub(super) fn jacobian_column(&self, i: usize) -> Result<Vec<f64>, LsqError> {
        let (lo, hi) = (self.problem.lower[i], self.problem.upper[i]);
        let xi = self.x[i];
        let m = self.m;
        if lo == hi {
            return Ok(vec![0.0; m]);
        }
        let h = self.fd_step * xi.abs().max(self.typical[i]);
        let r0 = &self.r;
        let one_sided = |h: f64| -> Result<Vec<f64>, LsqError> {
            // Forward if it fits, else backward, else the larger room.
            let target = if xi + h <= hi {
                xi + h
            } else if xi - h >= lo {
                xi - h
            } else if hi - xi >= xi - lo {
                hi
            } else {
                lo
            };
            let step = target - xi;
            let r1 = self.eval_shifted(i, target)?;
            Ok(r1.iter().zip(r0).map(|(a, b)| (a - b) / step).collect())
        };
        match self.settings.fd_scheme {
            FdScheme::Forward => one_sided(h),
            FdScheme::Central => {
                if xi - h >= lo && xi + h <= hi {
                    let (xp, xm) = (xi + h, xi - h);
                    let rp = self.eval_shifted(i, xp)?;
                    let rm = self.eval_shifted(i, xm)?;
                    let step = xp - xm;
                    Ok(rp.iter().zip(&rm).map(|(a, b)| (a - b) / step).collect())
                } else if xi + 2.0 * h <= hi || xi - 2.0 * h >= lo {
                    // Second-order one-sided: (-3 r0 + 4 r1 - r2) / (2 h).
                    let sign = if xi + 2.0 * h <= hi { 1.0 } else { -1.0 };
                    let x1 = xi + sign * h;
                    let h_eff = x1 - xi;
                    let x2 = xi + 2.0 * h_eff;
                    let r1 = self.eval_shifted(i, x1)?;
                    let r2 = self.eval_shifted(i, x2)?;
                    Ok((0..m)
                        .map(|k| (-3.0 * r0[k] + 4.0 * r1[k] - r2[k]) / (2.0 * h_eff))
                        .collect())
                } else {
                    one_sided(h)
                }
            }
        }
    }

    /// Recompute the Jacobian (parallel over columns), gradient and scaling.
    pub(super) fn update_jacobian(&mut self) -> Result<(), LsqError> {
        let columns: Vec<Vec<f64>> = (0..self.n)
            .into_par_iter()
            .map(|i| self.jacobian_column(i))
            .collect::<Result<_, _>>()?;
        self.jacobian_evaluations += 1;
        let m = self.m;
        self.j = DMatrix::from_fn(m, self.n, |row, col| columns[col][row]);
        self.g = (0..self.n).map(|c| dot(&columns[c], &self.r)).collect();
        for (i, col) in columns.iter().enumerate() {
            let width = self.problem.upper[i] - self.problem.lower[i];
            self.d[i] = match self.settings.scaling {
                Scaling::ColumnNorms => {
                    let cn = norm(col);
                    let di = self.d[i].max(cn);
                    if di > 0.0 {
                        di
                    } else {
                        1.0 / self.typical[i]
                    }
                }
                Scaling::BoundWidth => {
                    if width.is_finite() && width > 0.0 {
                        1.0 / width
                    } else {
                        1.0 / self.typical[i]
                    }
                }
            };
        }
        Ok(())
    }

    pub(super) fn at_lower(&self, i: usize) -> bool {
        self.x[i] <= self.problem.lower[i]
    }

    pub(super) fn at_upper(&self, i: usize) -> bool {
        self.x[i] >= self.problem.upper[i]
    }

    /// Is parameter `i` held on a bound by the gradient (or fixed)?
    pub(super) fn blocked(&self, i: usize) -> bool {
        (self.at_lower(i) && self.g[i] >= 0.0) || (self.at_upper(i) && self.g[i] <= 0.0)
    }

    /// Largest cosine between the residual and a free Jacobian column.
    pub(super) fn gradient_cosine(&self) -> f64 {
        let rn = norm(&self.r);
        if rn == 0.0 {
            return 0.0;
        }
        (0..self.n)
            .filter(|&i| !self.blocked(i))
            .map(|i| {
                let cn = self.j.column(i).norm();
                if cn > 0.0 {
                    self.g[i].abs() / (cn * rn)
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    }

    /// Scaled box for `u = D s`.
    pub(super) fn scaled_box(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = (0..self.n)
            .map(|i| ((self.problem.lower[i] - self.x[i]) * self.d[i]).min(0.0))
            .collect();
        let hi = (0..self.n)
            .map(|i| ((self.problem.upper[i] - self.x[i]) * self.d[i]).max(0.0))
            .collect();
        (lo, hi)
    }

    /// Scaled Jacobian `J D⁻¹` and gradient `D⁻¹ g`.
    pub(super) fn scaled_model(&self) -> (DMatrix<f64>, Vec<f64>) {
        let mut ju = self.j.clone();
        for (c, mut col) in ju.column_iter_mut().enumerate() {
            col /= self.d[c];
        }
        let gu = (0..self.n).map(|i| self.g[i] / self.d[i]).collect();
        (ju, gu)
    }

    /// Clip `u` into the box and the trust region, build the trial point
    /// (snapping to a bound where `u` reached it) and the predicted
    /// reduction.
    pub(super) fn candidate(
        &self,
        mut u: Vec<f64>,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
    ) -> Candidate {
        for i in 0..self.n {
            if !u[i].is_finite() {
                u[i] = 0.0;
            }
            u[i] = u[i].clamp(ulo[i], uhi[i]);
        }
        let un = norm(&u);
        if un > radius {
            let f = radius / un;
            u.iter_mut().for_each(|v| *v *= f);
        }
        let trial: Vec<f64> = (0..self.n)
            .map(|i| {
                let (lo, hi) = (self.problem.lower[i], self.problem.upper[i]);
                if u[i] == uhi[i] && hi.is_finite() && uhi[i] > 0.0 {
                    hi
                } else if u[i] == ulo[i] && lo.is_finite() && ulo[i] < 0.0 {
                    lo
                } else {
                    (self.x[i] + u[i] / self.d[i]).clamp(lo, hi)
                }
            })
            .collect();
        // Predicted reduction of the step actually taken.
        let s_u: Vec<f64> = (0..self.n)
            .map(|i| (trial[i] - self.x[i]) * self.d[i])
            .collect();
        let ju_s = ju * DVector::from_column_slice(&s_u);
        let pred = -(dot(gu, &s_u) + 0.5 * ju_s.norm_squared());
        Candidate { u, trial, pred }
    }

    /// Minimum-norm Gauss-Newton step in the scaled space with the
    /// parameters in `fixed` held at the given scaled values.
    pub(super) fn gauss_newton(
        &self,
        ju: &DMatrix<f64>,
        fixed: &[Option<f64>],
    ) -> Option<Vec<f64>> {
        let free: Vec<usize> = (0..self.n).filter(|&i| fixed[i].is_none()).collect();
        let mut u = vec![0.0; self.n];
        let mut rhs = DVector::from_column_slice(&self.r);
        for i in 0..self.n {
            if let Some(v) = fixed[i] {
                u[i] = v;
                rhs += ju.column(i) * v;
            }
        }
        if !free.is_empty() {
            let jf = DMatrix::from_fn(self.m, free.len(), |r, c| ju[(r, free[c])]);
            let svd = jf.svd(true, true);
            let smax = svd.singular_values.max();
            if smax.is_nan() || smax <= 0.0 {
                return Some(u);
            }
            let sol = svd.solve(&(-rhs), 1e-12 * smax).ok()?;
            for (c, &i) in free.iter().enumerate() {
                u[i] = sol[c];
            }
        }
        u.iter().all(|v| v.is_finite()).then_some(u)
    }

    /// Projected steepest-descent (Cauchy) steps in the scaled space: the
    /// one stopped at the first bound and the projected one.
    pub(super) fn cauchy(
        &self,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
    ) -> [Vec<f64>; 2] {
        let dvec: Vec<f64> = (0..self.n)
            .map(|i| {
                let di = -gu[i];
                if (di < 0.0 && ulo[i] >= 0.0) || (di > 0.0 && uhi[i] <= 0.0) {
                    0.0
                } else {
                    di
                }
            })
            .collect();
        let dd = dot(&dvec, &dvec);
        if dd == 0.0 {
            return [vec![0.0; self.n], vec![0.0; self.n]];
        }
        let curv = (ju * DVector::from_column_slice(&dvec)).norm_squared();
        let t_quad = if curv > 0.0 { dd / curv } else { f64::INFINITY };
        let t_tr = radius / dd.sqrt();
        let t = t_quad.min(t_tr);
        let t_box = (0..self.n)
            .filter_map(|i| {
                if dvec[i] > 0.0 {
                    Some(uhi[i] / dvec[i])
                } else if dvec[i] < 0.0 {
                    Some(ulo[i] / dvec[i])
                } else {
                    None
                }
            })
            .fold(f64::INFINITY, f64::min);
        let stopped = dvec.iter().map(|v| v * t.min(t_box)).collect();
        let projected = dvec.iter().map(|v| v * t).collect();
        [stopped, projected]
    }

    /// clarabel's solution of the scaled subproblem, or `None` if it did not
    /// report Solved/AlmostSolved.
    pub(super) fn clarabel_step(
        &mut self,
        ju: &DMatrix<f64>,
        gu: &[f64],
        ulo: &[f64],
        uhi: &[f64],
        radius: f64,
        scale: f64,
    ) -> Result<Option<Vec<f64>>, LsqError> {
        let n = self.n;
        // Variables w = u / scale.
        let h = ju.transpose() * ju;
        let mut p_vals = vec![0.0; n * (n + 1) / 2];
        let mut q: Vec<f64> = gu.iter().map(|g| g * scale).collect();
        let mut k = 0;
        for col in 0..n {
            for row in 0..=col {
                p_vals[k] = h[(row, col)] * scale * scale;
                k += 1;
            }
        }
        let obj_scale = p_vals.iter().chain(&q).fold(0.0_f64, |a, v| a.max(v.abs()));
        if !(obj_scale > 0.0 && obj_scale.is_finite()) {
            return Ok(None);
        }
        p_vals.iter_mut().for_each(|v| *v /= obj_scale);
        q.iter_mut().for_each(|v| *v /= obj_scale);
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::with_capacity(p_vals.len());
        colptr.push(0);
        for col in 0..n {
            for row in 0..=col {
                rowval.push(row);
            }
            colptr.push(rowval.len());
        }
        let p_mat = CscMatrix::new(n, n, colptr, rowval, p_vals);

        // Constraints A w + slack = b, slack in cones.
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut cones = Vec::new();
        let mut row = 0;
        // Fixed parameters: w_i = 0 (zero cone).
        let fixed: Vec<usize> = (0..n)
            .filter(|&i| self.problem.lower[i] == self.problem.upper[i])
            .collect();
        for &i in &fixed {
            ai.push(row);
            aj.push(i);
            av.push(1.0);
            b.push(0.0);
            row += 1;
        }
        if !fixed.is_empty() {
            cones.push(SupportedConeT::ZeroConeT(fixed.len()));
        }
        let mut n_box = 0;
        for i in 0..n {
            if self.problem.lower[i] == self.problem.upper[i] {
                continue;
            }
            if uhi[i].is_finite() {
                ai.push(row);
                aj.push(i);
                av.push(1.0);
                b.push(uhi[i] / scale);
                row += 1;
                n_box += 1;
            }
            if ulo[i].is_finite() {
                ai.push(row);
                aj.push(i);
                av.push(-1.0);
                b.push(-ulo[i] / scale);
                row += 1;
                n_box += 1;
            }
        }
        if n_box > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_box));
        }
        // [radius; w] in the second-order cone: slack = b - A w.
        b.push(radius / scale);
        row += 1;
        for i in 0..n {
            ai.push(row);
            aj.push(i);
            av.push(-1.0);
            b.push(0.0);
            row += 1;
        }
        cones.push(SupportedConeT::SecondOrderConeT(n + 1));
        let a_mat = CscMatrix::new_from_triplets(row, n, ai, aj, av);
        self.qp_solves += 1;

        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings)
            .map_err(|e| LsqError::Qp(e.to_string()))?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let w = &solver.solution.x;
                if w.iter().all(|v| v.is_finite()) {
                    Ok(Some(w.iter().map(|v| v * scale).collect()))
                } else {
                    Ok(None)
                }
            }
            status => {
                tracing::debug!(
                    ?status,
                    "clarabel did not solve the trust-region subproblem"
                );
                Ok(None)
            }
        }
    }

    /// The best step for the current trust region.
    pub(super) fn step(&mut self, radius: f64) -> Result<Candidate, LsqError> {
        let (ju, gu) = self.scaled_model();
        let (ulo, uhi) = self.scaled_box();
        let n = self.n;
        let tol = |bound: f64| 1e-12 * bound.abs().max(1e-300);

        // 1. The unconstrained Gauss-Newton step: exact if feasible.
        let free = vec![None; n];
        let gn = self.gauss_newton(&ju, &free);
        let mut scale = radius;
        if let Some(u) = &gn {
            let inside =
                (0..n).all(|i| u[i] <= uhi[i] + tol(uhi[i]) && u[i] >= ulo[i] - tol(ulo[i]));
            let un = norm(u);
            if inside && un <= radius * (1.0 + 1e-12) {
                return Ok(self.candidate(u.clone(), &ju, &gu, &ulo, &uhi, radius));
            }
            if un > 0.0 {
                scale = radius.min(un);
            }
        }

        let mut candidates = Vec::new();
        if let Some(u) = gn {
            candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
        }
        for u in self.cauchy(&ju, &gu, &ulo, &uhi, radius) {
            candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
        }
        // 2. Gauss-Newton with the parameters held by the gradient fixed.
        let held: Vec<Option<f64>> = (0..n).map(|i| self.blocked(i).then_some(0.0)).collect();
        if held.iter().any(|h| h.is_some()) {
            if let Some(u) = self.gauss_newton(&ju, &held) {
                candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
            }
        }
        // 3. clarabel, and its polished version.
        match self.clarabel_step(&ju, &gu, &ulo, &uhi, radius, scale)? {
            Some(u) => {
                let active: Vec<Option<f64>> = (0..n)
                    .map(|i| {
                        let band = 1e-7 * scale;
                        if uhi[i].is_finite() && u[i] >= uhi[i] - band {
                            Some(uhi[i])
                        } else if ulo[i].is_finite() && u[i] <= ulo[i] + band {
                            Some(ulo[i])
                        } else {
                            None
                        }
                    })
                    .collect();
                if let Some(polished) = self.gauss_newton(&ju, &active) {
                    candidates.push(self.candidate(polished, &ju, &gu, &ulo, &uhi, radius));
                }
                // clarabel's point with the active bounds snapped.
                let snapped: Vec<f64> = (0..n).map(|i| active[i].unwrap_or(u[i])).collect();
                candidates.push(self.candidate(snapped, &ju, &gu, &ulo, &uhi, radius));
                candidates.push(self.candidate(u, &ju, &gu, &ulo, &uhi, radius));
            }
            None => self.qp_fallbacks += 1,
        }
        Ok(candidates
            .into_iter()
            .filter(|c| c.pred.is_finite())
            .max_by(|a, b| a.pred.total_cmp(&b.pred))
            .unwrap_or_else(|| self.candidate(vec![0.0; n], &ju, &gu, &ulo, &uhi, radius)))
    }

    pub(super) fn scaled_norm_x(&self) -> f64 {
        (0..self.n)
            .map(|i| (self.d[i] * self.x[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    pub(super) fn run(mut self) -> Result<Solution, LsqError> {
        let s = self.settings;
        self.update_jacobian()?;
        let mut radius = s.initial_radius.unwrap_or_else(|| {
            let dx = self.scaled_norm_x();
            if dx > 0.0 {
                100.0 * dx
            } else {
                100.0
            }
        });
        let mut iterations = 0;
        let termination = loop {
            if self.cost == 0.0 {
                break Termination::ZeroResidual;
            }
            if self.gradient_cosine() <= s.gtol {
                break Termination::GradientTolerance;
            }
            if iterations >= s.max_iterations {
                break Termination::MaxIterations;
            }
            let cand = self.step(radius)?;
            if cand.pred.is_nan() || cand.pred <= 0.0 {
                break Termination::NoDescent;
            }
            iterations += 1;
            let step_norm = norm(&cand.u);
            let r_trial = self.eval_raw(&cand.trial)?;
            let cost_trial = if r_trial.iter().all(|v| v.is_finite()) {
                0.5 * dot(&r_trial, &r_trial)
            } else {
                f64::INFINITY
            };
            let ared = self.cost - cost_trial;
            let rho = ared / cand.pred;
            if rho < 0.25 {
                radius = 0.25 * step_norm.min(radius);
            } else if rho > 0.75 && step_norm >= 0.9 * radius {
                radius *= 2.0;
            }
            let cost_small = cand.pred <= s.ftol * self.cost && ared.abs() <= s.ftol * self.cost;
            if rho > 1e-4 {
                self.x = cand.trial;
                self.r = r_trial;
                self.cost = cost_trial;
                self.update_jacobian()?;
                if cost_small && rho <= 2.0 {
                    break Termination::CostTolerance;
                }
                if step_norm <= s.xtol * (self.scaled_norm_x() + s.xtol) {
                    break Termination::StepTolerance;
                }
            } else {
                if cost_small {
                    break Termination::CostTolerance;
                }
                if radius <= s.xtol * self.scaled_norm_x() || radius <= f64::MIN_POSITIVE {
                    break Termination::StepTolerance;
                }
            }
        };
        let at_bound = (0..self.n)
            .map(|i| self.at_lower(i) || self.at_upper(i))
            .collect();
        let jacobian = (0..self.m)
            .map(|row| (0..self.n).map(|c| self.j[(row, c)]).collect())
            .collect();
        Ok(Solution {
            x: self.x,
            cost: self.cost,
            residuals: self.r,
            jacobian,
            gradient: self.g,
            at_bound,
            iterations,
            evaluations: self.evaluations.load(Ordering::Relaxed),
            jacobian_evaluations: self.jacobian_evaluations,
            qp_solves: self.qp_solves,
            qp_fallbacks: self.qp_fallbacks,
            termination,
        })
    }
}

pub(super) fn check_finite(r: &[f64], p: &[f64]) -> Result<(), LsqError> {
    match r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(LsqError::NonFiniteResidual {
            index,
            value,
            point: p.to_vec(),
        }),
        None => Ok(()),
    }
}
