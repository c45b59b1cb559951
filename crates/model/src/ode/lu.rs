//! Fixed-size LU factorisation with partial pivoting, on the stack.
//!
//! Ours rather than nalgebra's `SMatrix::lu()`: that one is stack-allocated for fixed sizes too,
//! but for a generic `const N: usize` it needs `Const<N>: DimMin<Const<N>, Output = Const<N>>`
//! (a typenum bound) which would leak into the signature of `Solver::solve` and of every caller.
//! This one is a plain Doolittle elimination on nalgebra's column-major storage (inner loops
//! run down contiguous columns, so they vectorise).

use nalgebra::{SMatrix, SVector};

/// P A = L U, with L unit lower triangular and U upper triangular, packed into one matrix.
/// (Why the inner loops are not padded to constant length: `docs/performance.md`.)
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lu<const N: usize> {
    lu: SMatrix<f64, N, N>,
    /// Row i of P A is row `perm[i]` of A (the row interchanges of the elimination composed,
    /// so that the solve gathers P b in one pass instead of a chain of dependent swaps).
    perm: [usize; N],
    /// 1 / U[k, k].
    inv_diag: [f64; N],
    /// Size of the leading block that is factorised; rows and columns from `m` on belong to
    /// quadratures (their columns of the matrix are zero but for the diagonal), which the
    /// solve finishes by substitution instead.
    m: usize,
}

impl<const N: usize> Lu<N> {
    /// An identity factorisation (a placeholder until the first `factor`).
    pub(crate) fn identity() -> Self {
        Lu {
            lu: SMatrix::identity(),
            perm: std::array::from_fn(|k| k),
            inv_diag: [1.0; N],
            m: N,
        }
    }

    /// Factor `a` into `self`. Returns false when `a` is singular (a zero pivot) or has
    /// non-finite entries; `self` is then unusable until the next successful `factor`.
    #[cfg(test)]
    #[inline]
    pub(crate) fn factor(&mut self, a: &SMatrix<f64, N, N>) -> bool {
        self.lu = *a;
        self.m = N;
        self.factor_in_place(N)
    }

    /// Factor `s I - a` (the Rosenbrock matrix with s = 1/(h γ)), built in place. Only the
    /// leading `m` x `m` block is eliminated: components `m..N` are quadratures, whose
    /// columns of `a` must be zero (nothing depends on them).
    #[inline(always)]
    pub(crate) fn factor_shifted(&mut self, a: &SMatrix<f64, N, N>, s: f64, m: usize) -> bool {
        debug_assert!(m <= N);
        // Only the leading m columns are read by the elimination and the solve; of the
        // quadrature columns only the diagonal (s - a[i, i]) matters. Slices, not nalgebra's
        // element iterators: those do not vectorise (`docs/performance.md`).
        let (d, v) = (self.lu.as_mut_slice(), a.as_slice());
        for (d, v) in d[..m * N].iter_mut().zip(&v[..m * N]) {
            *d = -v;
        }
        for i in 0..m {
            self.lu[(i, i)] += s;
        }
        self.m = m;
        for i in m..N {
            self.inv_diag[i] = 1.0 / (s - a[(i, i)]);
        }
        self.factor_in_place(m)
    }

    #[inline(always)]
    fn factor_in_place(&mut self, n: usize) -> bool {
        let m = self.lu.as_mut_slice(); // column-major: m[i + j * N] = a[(i, j)]
        self.perm = std::array::from_fn(|k| k);
        for k in 0..n {
            // Pivot: largest |a[i, k]| for k <= i < n (quadrature rows never pivot).
            let col_k = &m[k * N..k * N + n];
            let mut p = k;
            let mut best = col_k[k].abs();
            for (i, v) in col_k.iter().enumerate().skip(k + 1) {
                if v.abs() > best {
                    best = v.abs();
                    p = i;
                }
            }
            // `!(best > 0)` also catches NaN.
            if !(best > 0.0 && best.is_finite()) {
                return false;
            }
            if p != k {
                self.perm.swap(k, p);
                for j in 0..n {
                    m.swap(k + j * N, p + j * N);
                }
            }
            let inv = 1.0 / m[k + k * N];
            self.inv_diag[k] = inv;
            for v in &mut m[k * N + k + 1..k * N + n] {
                *v *= inv;
            }
            // Columns k < j < n: subtract a[k, j] times the multipliers below row k.
            let (left, right) = m.split_at_mut((k + 1) * N);
            let mult = &left[k * N + k + 1..k * N + n];
            for col_j in right.chunks_exact_mut(N).take(n - k - 1) {
                let akj = col_j[k];
                if akj != 0.0 {
                    for (c, l) in col_j[k + 1..n].iter_mut().zip(mult) {
                        *c -= akj * l;
                    }
                }
            }
        }
        true
    }

    /// Solve A x = b in place.
    #[cfg(test)]
    pub(crate) fn solve_mut(&self, b: &mut SVector<f64, N>) {
        self.solve_block(b, self.m)
    }

    /// Solve A x = b in place, where `m` is the block size the matrix was factored with.
    /// Always inlined, so that a caller passing a constant `m` gets loops of constant length
    /// that the compiler unrolls (`docs/performance.md`).
    #[inline(always)]
    pub(crate) fn solve_block(&self, b: &mut SVector<f64, N>, m: usize) {
        debug_assert_eq!(m, self.m);
        let n = m;
        let m = self.lu.as_slice();
        // A local copy lets the compiler keep x out of the caller's memory.
        let bb: &[f64; N] = &b.data.0[0];
        let mut x: [f64; N] = std::array::from_fn(|i| if i < n { bb[self.perm[i]] } else { bb[i] });
        // Forward substitution with unit L, column by column (contiguous columns).
        for j in 0..n {
            let xj = x[j];
            let col = &m[j * N + j + 1..j * N + n];
            for (xi, c) in x[j + 1..n].iter_mut().zip(col) {
                *xi -= c * xj;
            }
        }
        // Back substitution with U.
        for j in (0..n).rev() {
            let xj = x[j] * self.inv_diag[j];
            x[j] = xj;
            let col = &m[j * N..j * N + j];
            for (xi, c) in x[..j].iter_mut().zip(col) {
                *xi -= c * xj;
            }
        }
        // Quadrature rows: s x_i + sum_j<n a'[i, j] x_j = b_i, unpermuted (rows >= n never moved).
        if n < N {
            let (xl, xq) = x.split_at_mut(n);
            for (j, xj) in xl.iter().enumerate() {
                let col = &m[j * N + n..(j + 1) * N];
                for (xi, c) in xq.iter_mut().zip(col) {
                    *xi -= c * xj;
                }
            }
            for (xi, d) in xq.iter_mut().zip(&self.inv_diag[n..]) {
                *xi *= d;
            }
        }
        b.data.0[0] = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Vector4};

    #[test]
    fn solves_a_pivoting_system() {
        // A zero on the diagonal forces a row swap.
        let a = Matrix4::new(
            0.0, 2.0, 1.0, -1.0, //
            3.0, -1.0, 0.5, 2.0, //
            1.0, 1.0, 4.0, 0.0, //
            -2.0, 0.0, 1.0, 5.0,
        );
        let x = Vector4::new(1.0, -2.0, 0.5, 3.0);
        let mut b = a * x;
        let mut lu = Lu::identity();
        assert!(lu.factor(&a));
        lu.solve_mut(&mut b);
        assert!((b - x).norm() < 1e-13, "{b} vs {x}");
    }

    /// The partitioned factorisation (quadrature rows solved by substitution) gives the same
    /// solution as the full one.
    #[test]
    fn partitioned_matches_full() {
        let mut j = SMatrix::<f64, 6, 6>::zeros();
        for r in 0..6 {
            for c in 0..4 {
                j[(r, c)] = ((r * 5 + c * 3) % 7) as f64 - 3.0;
            }
        }
        let b = SVector::<f64, 6>::from_fn(|i, _| 1.0 + i as f64);
        let s = 2.5;
        let (mut full, mut part) = (Lu::identity(), Lu::identity());
        assert!(full.factor_shifted(&j, s, 6));
        assert!(part.factor_shifted(&j, s, 4));
        let (mut xf, mut xp) = (b, b);
        full.solve_mut(&mut xf);
        part.solve_mut(&mut xp);
        assert!((xf - xp).norm() < 1e-13, "{xf} vs {xp}");
        let mut a = -j;
        for i in 0..6 {
            a[(i, i)] += s;
        }
        assert!((a * xp - b).norm() < 1e-12);
    }

    /// A 13 x 13 system (the size of the pneumatic model with its quadratures), diagonally
    /// dominant with entries of both signs: solved to a residual at round-off.
    #[test]
    fn solves_a_13_state_system() {
        let a = SMatrix::<f64, 13, 13>::from_fn(|i, j| {
            ((i * 7 + j * 3) % 11) as f64 - 5.0 + if i == j { 40.0 } else { 0.0 }
        });
        let x = SVector::<f64, 13>::from_fn(|i, _| 1.0 - 0.3 * i as f64);
        let mut b = a * x;
        let mut lu = Lu::identity();
        assert!(lu.factor(&a));
        lu.solve_mut(&mut b);
        assert!((b - x).amax() < 1e-13, "{b} vs {x}");
    }

    #[test]
    fn reports_singular_and_nan() {
        let mut lu = Lu::<2>::identity();
        assert!(!lu.factor(&SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 4.0)));
        assert!(!lu.factor(&SMatrix::<f64, 2, 2>::new(1.0, f64::NAN, 0.0, 1.0)));
        assert!(lu.factor(&SMatrix::<f64, 2, 2>::new(1.0, 2.0, 3.0, 4.0)));
    }
}
