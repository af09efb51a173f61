//! Dense direct solvers: the exact reference for tests and the AMG coarsest
//! level.
//!
//! * Symmetric input → Cholesky `A = L Lᵀ` (Golub & Van Loan, *Matrix
//!   Computations*, Alg. 4.2.1), made tolerant of positive *semi*-definite
//!   matrices: a pivot that collapses to round-off (relative to its original
//!   diagonal) marks a null direction, whose column of L is dropped and whose
//!   solution component is set to zero. On a consistent singular system (the
//!   closed-box PPE, null space = constants) this yields one particular
//!   solution, and the resulting operator `L̃⁻ᵀ Π L̃⁻¹` is still symmetric
//!   positive semi-definite, so an AMG V-cycle built on it stays a valid CG
//!   preconditioner.
//! * Otherwise → LU with partial (row) pivoting (G&VL Alg. 3.4.1), with the
//!   same treatment of vanishing pivots.
//!
//! Cost is O(n³/3) (Cholesky) — fine for the ≲ a few hundred unknowns the AMG
//! coarsest level is limited to; never call this on a fine PPE matrix.

use super::csr::CsrMatrix;

/// Pivots below this fraction of the row's scale are treated as exact zeros.
const PIVOT_REL_TOL: f64 = 1e-11;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Cholesky,
    Lu,
}

/// A factored dense matrix whose buffers are reused across refactorisations.
#[derive(Clone, Debug)]
pub(crate) struct DenseFactor {
    n: usize,
    kind: Kind,
    /// Row-major n×n factor storage (L for Cholesky, packed L\U for LU).
    f: Vec<f64>,
    perm: Vec<usize>,
    null: Vec<bool>,
    /// Number of pivots that vanished (0 for a nonsingular matrix).
    pub(crate) rank_deficiency: usize,
}

impl Default for DenseFactor {
    fn default() -> Self {
        DenseFactor {
            n: 0,
            kind: Kind::Cholesky,
            f: Vec::new(),
            perm: Vec::new(),
            null: Vec::new(),
            rank_deficiency: 0,
        }
    }
}

impl DenseFactor {
    /// Factors `a`, Cholesky when `symmetric` (falling back to LU if a
    /// clearly negative pivot shows the matrix is indefinite).
    pub(crate) fn factor(&mut self, a: &CsrMatrix, symmetric: bool) {
        let n = a.nrows;
        self.n = n;
        a.to_dense_into(&mut self.f);
        self.null.clear();
        self.null.resize(n, false);
        self.perm.clear();
        self.perm.extend(0..n);
        if symmetric && self.cholesky() {
            self.kind = Kind::Cholesky;
            return;
        }
        a.to_dense_into(&mut self.f);
        self.null.iter_mut().for_each(|v| *v = false);
        self.lu();
        self.kind = Kind::Lu;
    }

    /// In-place lower Cholesky; returns false on a clearly negative pivot.
    fn cholesky(&mut self) -> bool {
        let n = self.n;
        let f = &mut self.f;
        self.rank_deficiency = 0;
        for k in 0..n {
            let orig = f[k * n + k];
            let d = orig - dot4(&f[k * n..k * n + k], &f[k * n..k * n + k]);
            let scale = orig.abs().max(f64::MIN_POSITIVE);
            if d <= PIVOT_REL_TOL * scale {
                if d < -1e-8 * scale {
                    return false;
                }
                // Null direction: drop column k so it never feeds later rows.
                self.null[k] = true;
                self.rank_deficiency += 1;
                for i in k..n {
                    f[i * n + k] = 0.0;
                }
                continue;
            }
            let lkk = d.sqrt();
            f[k * n + k] = lkk;
            let (head, tail) = f.split_at_mut((k + 1) * n);
            let lk = &head[k * n..k * n + k];
            for row in tail.chunks_exact_mut(n) {
                let s = row[k] - dot4(&row[..k], lk);
                row[k] = s / lkk;
            }
        }
        true
    }

    /// In-place LU with partial pivoting (rows swapped physically, `perm`
    /// records the original row of each position).
    fn lu(&mut self) {
        let n = self.n;
        let f = &mut self.f;
        self.rank_deficiency = 0;
        let scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
        for k in 0..n {
            let mut piv = k;
            for i in (k + 1)..n {
                if f[i * n + k].abs() > f[piv * n + k].abs() {
                    piv = i;
                }
            }
            if piv != k {
                for j in 0..n {
                    f.swap(k * n + j, piv * n + j);
                }
                self.perm.swap(k, piv);
            }
            let d = f[k * n + k];
            if d.abs() <= PIVOT_REL_TOL * scale {
                self.null[k] = true;
                self.rank_deficiency += 1;
                for i in (k + 1)..n {
                    f[i * n + k] = 0.0;
                }
                continue;
            }
            for i in (k + 1)..n {
                let l = f[i * n + k] / d;
                f[i * n + k] = l;
                if l != 0.0 {
                    for j in (k + 1)..n {
                        f[i * n + j] -= l * f[k * n + j];
                    }
                }
            }
        }
    }

    /// Solves with the stored factor; `x` and `b` have length n.
    pub(crate) fn solve(&self, b: &[f64], x: &mut [f64]) {
        let n = self.n;
        let f = &self.f;
        match self.kind {
            Kind::Cholesky => {
                for i in 0..n {
                    if self.null[i] {
                        x[i] = 0.0;
                        continue;
                    }
                    let s = b[i] - dot4(&f[i * n..i * n + i], &x[..i]);
                    x[i] = s / f[i * n + i];
                }
                for i in (0..n).rev() {
                    if self.null[i] {
                        x[i] = 0.0;
                        continue;
                    }
                    let mut s = x[i];
                    for k in (i + 1)..n {
                        s -= f[k * n + i] * x[k];
                    }
                    x[i] = s / f[i * n + i];
                }
            }
            Kind::Lu => {
                for i in 0..n {
                    let mut s = b[self.perm[i]];
                    for j in 0..i {
                        s -= f[i * n + j] * x[j];
                    }
                    x[i] = s;
                }
                for i in (0..n).rev() {
                    if self.null[i] {
                        x[i] = 0.0;
                        continue;
                    }
                    let mut s = x[i];
                    for j in (i + 1)..n {
                        s -= f[i * n + j] * x[j];
                    }
                    x[i] = s / f[i * n + i];
                }
            }
        }
    }
}

/// Dot product with four independent accumulators (the factor/solve loops
/// are otherwise latency bound on one dependent chain of adds).
#[inline]
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ar.iter().zip(br) {
        t += x * y;
    }
    t
}

/// Exact dense solve of `A x = b` by LU with partial pivoting. Returns `None`
/// when the matrix is singular to working precision or the sizes disagree.
/// O(n³): for tests and small systems only.
pub fn dense_solve(a: &CsrMatrix, b: &[f64]) -> Option<Vec<f64>> {
    if !a.is_well_formed() || b.len() != a.nrows {
        return None;
    }
    let mut fac = DenseFactor::default();
    fac.factor(a, false);
    if fac.rank_deficiency > 0 {
        return None;
    }
    let mut x = vec![0.0; a.nrows];
    fac.solve(b, &mut x);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lap1d(n: usize, dirichlet_end: bool) -> CsrMatrix {
        let mut t = Vec::new();
        for i in 0..n {
            if i > 0 {
                t.push((i, i - 1, -1.0));
                t.push((i, i, 1.0));
            }
            if i + 1 < n {
                t.push((i, i + 1, -1.0));
                t.push((i, i, 1.0));
            }
        }
        if dirichlet_end {
            t.push((n - 1, n - 1, 1.0));
        }
        CsrMatrix::from_triplets(n, &t)
    }

    #[test]
    fn lu_and_cholesky_agree_and_solve() {
        let a = lap1d(30, true);
        let b: Vec<f64> = (0..30).map(|i| (i as f64 * 0.3).sin()).collect();
        let x = dense_solve(&a, &b).unwrap();
        let mut r = vec![0.0; 30];
        let rr = a.residual(&b, &x, &mut r).sqrt();
        assert!(rr < 1e-12, "{rr}");
        let mut c = DenseFactor::default();
        c.factor(&a, true);
        assert_eq!(c.kind, Kind::Cholesky);
        let mut y = vec![0.0; 30];
        c.solve(&b, &mut y);
        for i in 0..30 {
            assert!((x[i] - y[i]).abs() < 1e-10 * (1.0 + x[i].abs()));
        }
    }

    #[test]
    fn singular_consistent_system_gets_a_particular_solution() {
        let a = lap1d(20, false);
        assert!(dense_solve(&a, &[1.0; 20]).is_none());
        let mut b: Vec<f64> = (0..20).map(|i| (i as f64).cos()).collect();
        let mean = b.iter().sum::<f64>() / 20.0;
        b.iter_mut().for_each(|v| *v -= mean);
        let mut c = DenseFactor::default();
        c.factor(&a, true);
        assert_eq!(c.rank_deficiency, 1);
        let mut x = vec![0.0; 20];
        c.solve(&b, &mut x);
        let mut r = vec![0.0; 20];
        assert!(a.residual(&b, &x, &mut r).sqrt() < 1e-10);
    }
}
