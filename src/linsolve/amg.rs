//! Smoothed-aggregation algebraic multigrid (SA-AMG), used as a one-V-cycle
//! preconditioner for CG/BiCGSTAB.
//!
//! Algorithm: Vaněk, Mandel & Brezina, "Algebraic multigrid by smoothed
//! aggregation for second and fourth order elliptic problems", Computing 56
//! (1996); kernels in `coarsen.rs`:
//! 1. strength of connection `|a_ij| ≥ θ √(a_ii a_jj)` (plus each row's
//!    strongest link, so no coupled node drops out of the coarse space);
//! 2. greedy three-phase aggregation over the strong graph (whole
//!    neighbourhoods first, then attach leftovers, then group the rest);
//! 3. tentative piecewise-constant prolongator T (the constant is the near
//!    null space of the PPE Laplacian), smoothed by one damped Jacobi step on
//!    the filtered matrix, `P = (I − ω D_F⁻¹A_F) T`,
//!    ω = `prolongation_omega / ρ`, ρ the Gershgorin bound of D⁻¹A;
//! 4. Galerkin coarse operator `A_c = Pᵀ A P` (symmetric whenever A is);
//! 5. dense direct solve on the coarsest level (semi-definite-safe Cholesky).
//!
//! The V-cycle uses the same number of pre- and post-smoothing steps with a
//! self-adjoint smoother (damped Jacobi, Chebyshev in D⁻¹A, or a symmetric
//! forward+backward Gauss–Seidel sweep), so for symmetric A the preconditioner
//! is symmetric positive definite and CG stays valid.
//!
//! The hierarchy is rebuilt every time step, so setup avoids all steady-state
//! allocation (every level keeps its buffers) and replaces eigenvalue solves by
//! the Gershgorin bound `ρ(D⁻¹A) ≤ maxᵢ Σⱼ|a_ij|/a_ii` (≤ 2 for the PPE's
//! diagonally dominant rows): a power-iteration estimate costs ~10 products
//! per level and, being a lower bound, made the Chebyshev smoother indefinite
//! on SPH matrices in testing.

use super::cg::inverse_diagonal;
use super::coarsen::{aggregate, build_prolongator, galerkin, strength, ChunkRows};
use super::csr::{CsrMatrix, ROW_CHUNK};
use super::dense::DenseFactor;
use super::ops::{ensure_len, par_nnz};
use super::smooth;
use super::{AmgParams, Smoother};
use rayon::prelude::*;

/// Largest coarsest level factored densely when coarsening stalls early.
const MAX_DENSE: usize = 500;

/// Matrices of one level (built in setup, read-only during the V-cycle).
#[derive(Default, Debug, Clone)]
pub(crate) struct LevelMats {
    /// Operator of this level; empty on level 0 (the caller's matrix is used).
    pub(crate) a: CsrMatrix,
    pub(crate) dinv: Vec<f64>,
    /// Upper bound of ρ(D⁻¹A) used by the smoother.
    pub(crate) rho: f64,
    p: CsrMatrix,
    pt: CsrMatrix,
}

/// Work vectors of one level (mutated during the V-cycle).
#[derive(Default, Debug, Clone)]
pub(crate) struct LevelWork {
    x: Vec<f64>,
    b: Vec<f64>,
    pub(crate) r: Vec<f64>,
    pub(crate) d: Vec<f64>,
}

/// An SA-AMG hierarchy whose storage is reused across rebuilds.
#[derive(Default, Debug, Clone)]
pub struct AmgHierarchy {
    mats: Vec<LevelMats>,
    work: Vec<LevelWork>,
    nlev: usize,
    coarse: DenseFactor,
    coarse_dense: bool,
    params: AmgParams,
    diag: Vec<f64>,
    /// Strength flag per stored entry of the current level's A.
    strong: Vec<bool>,
    agg: Vec<u32>,
    p_rows: Vec<ChunkRows>,
    ap_rows: Vec<ChunkRows>,
    ac_rows: Vec<ChunkRows>,
    /// Scratch prolongator for `retarget`.
    p_scratch: CsrMatrix,
    /// Accumulated setup seconds: [diag+bounds, aggregation, P, Pᵀ, Galerkin, coarse factor].
    pub phase_s: [f64; 6],
}

impl AmgHierarchy {
    pub fn new() -> Self {
        Self::default()
    }

    /// (rows, nnz) per level, finest first.
    pub fn level_sizes(&self) -> Vec<(usize, usize)> {
        (0..self.nlev).map(|l| (self.mats[l].dinv.len(), if l == 0 { 0 } else { self.mats[l].a.nnz() })).collect()
    }

    /// nnz of the prolongator below each level (diagnostics).
    pub fn prolongator_nnz(&self) -> Vec<usize> {
        (0..self.nlev.saturating_sub(1)).map(|l| self.mats[l].p.nnz()).collect()
    }

    pub fn num_levels(&self) -> usize {
        self.nlev
    }

    /// Builds the hierarchy for `a0` (which must be the matrix later passed to
    /// `vcycle`).
    pub fn setup(&mut self, a0: &CsrMatrix, params: &AmgParams) {
        self.params = params.clone();
        let theta2 = params.strength_threshold * params.strength_threshold;
        let mut l = 0;
        self.phase_s = [0.0; 6];
        let mut clock = std::time::Instant::now();
        let mut lap = |ph: &mut [f64; 6], k: usize| {
            let now = std::time::Instant::now();
            ph[k] += (now - clock).as_secs_f64();
            clock = now;
        };
        loop {
            // Level l and l+1 must exist (buffers of earlier rebuilds are reused).
            while self.mats.len() < l + 2 {
                self.mats.push(LevelMats::default());
                self.work.push(LevelWork::default());
            }
            let (done, rest) = self.mats.split_at_mut(l + 1);
            let lm = &mut done[l];
            let a = if l == 0 { a0 } else { &lm.a };
            let n = a.nrows;
            inverse_diagonal(a, &mut lm.dinv);
            lm.rho = gershgorin(a, &lm.dinv);
            let w = &mut self.work[l];
            for v in [&mut w.x, &mut w.b, &mut w.r, &mut w.d] {
                ensure_len(v, n);
                v.truncate(n);
            }
            lap(&mut self.phase_s, 0);
            let last = n <= params.max_coarse.max(1) || l + 1 >= params.max_levels.max(1);
            let nc = if last {
                0
            } else {
                strength(a, theta2, &mut self.diag, &mut self.strong);
                aggregate(a, &self.strong, &mut self.agg)
            };
            lap(&mut self.phase_s, 1);
            if last || nc == 0 || nc as f64 > 0.9 * n as f64 {
                self.nlev = l + 1;
                self.coarse_dense = n <= MAX_DENSE.max(params.max_coarse);
                if self.coarse_dense {
                    let sym = a.is_symmetric(1e-10);
                    self.coarse.factor(a, sym);
                }
                lap(&mut self.phase_s, 5);
                return;
            }
            let omega = params.prolongation_omega / lm.rho.max(f64::MIN_POSITIVE);
            build_prolongator(a, &self.strong, &self.agg, nc, omega, &mut self.p_rows, &mut lm.p);
            lap(&mut self.phase_s, 2);
            lm.p.transpose_into(nc, &mut lm.pt);
            lap(&mut self.phase_s, 3);
            galerkin(a, &lm.p, &lm.pt, &mut self.ap_rows, &mut self.ac_rows, &mut rest[0].a);
            lap(&mut self.phase_s, 4);
            l += 1;
        }
    }

    /// Points a hierarchy built for an earlier matrix at a new fine matrix `a0`, keeping
    /// every coarse level: unknown r of `a0` was unknown `old[r]` of the earlier matrix
    /// (`u32::MAX` for one that is new). The fine level's smoother data (D⁻¹, ρ bound) is
    /// recomputed from `a0`; the first prolongator keeps the rows of surviving unknowns and
    /// gives new ones an empty row (only the smoother acts on them).
    ///
    /// The V-cycle stays symmetric positive definite for symmetric `a0`, so it remains a
    /// valid CG preconditioner; it is only a worse approximation of A⁻¹ as the matrix drifts
    /// from the one the coarse levels were built for, which costs iterations, never accuracy
    /// (the tolerance is checked on the true residual). Returns false, doing nothing, where
    /// the hierarchy has no coarse level to keep.
    pub fn retarget(&mut self, a0: &CsrMatrix, old: &[u32]) -> bool {
        if self.nlev < 2 || old.len() != a0.nrows {
            return false;
        }
        let n = a0.nrows;
        let lm = &mut self.mats[0];
        let n_old = lm.p.nrows;
        let nc = lm.pt.nrows;
        if old.iter().any(|&o| o != u32::MAX && o as usize >= n_old) {
            return false;
        }
        inverse_diagonal(a0, &mut lm.dinv);
        lm.rho = gershgorin(a0, &lm.dinv);
        let w = &mut self.work[0];
        for v in [&mut w.x, &mut w.b, &mut w.r, &mut w.d] {
            ensure_len(v, n);
            v.truncate(n);
        }
        let q = &mut self.p_scratch;
        q.nrows = n;
        q.row_ptr.clear();
        q.row_ptr.push(0);
        q.col_idx.clear();
        q.values.clear();
        for &o in old {
            if o != u32::MAX {
                let (s, e) = (lm.p.row_ptr[o as usize], lm.p.row_ptr[o as usize + 1]);
                q.col_idx.extend_from_slice(&lm.p.col_idx[s..e]);
                q.values.extend_from_slice(&lm.p.values[s..e]);
            }
            q.row_ptr.push(q.col_idx.len());
        }
        std::mem::swap(&mut lm.p, q);
        lm.p.transpose_into(nc, &mut lm.pt);
        true
    }

    /// Applies one V-cycle: `z ≈ A⁻¹ r`.
    pub fn vcycle(&mut self, a0: &CsrMatrix, r: &[f64], z: &mut [f64]) {
        let ctx =
            Ctx { mats: &self.mats, coarse: &self.coarse, dense: self.coarse_dense, p: &self.params, nlev: self.nlev };
        ctx.cycle(&mut self.work, a0, 0, r, z);
    }
}

struct Ctx<'a> {
    mats: &'a [LevelMats],
    coarse: &'a DenseFactor,
    dense: bool,
    p: &'a AmgParams,
    nlev: usize,
}

impl Ctx<'_> {
    fn cycle(&self, work: &mut [LevelWork], a0: &CsrMatrix, l: usize, b: &[f64], x: &mut [f64]) {
        let lm = &self.mats[l];
        let a = if l == 0 { a0 } else { &lm.a };
        let w = &mut work[l];
        if l + 1 == self.nlev {
            if self.dense {
                self.coarse.solve(b, x);
            } else {
                // Coarsening stalled on a large level: relax instead (still a
                // symmetric polynomial in D⁻¹A, so CG remains valid).
                let s = 2 * (self.p.pre_smooth + self.p.post_smooth).max(1);
                smooth::smooth(Smoother::Jacobi, a, lm, b, x, &mut w.r, &mut w.d, s, true);
            }
            return;
        }
        let (sm, pre, post) = (self.p.smoother, self.p.pre_smooth, self.p.post_smooth);
        smooth::smooth(sm, a, lm, b, x, &mut w.r, &mut w.d, pre, true);
        a.residual(b, x, &mut w.r);
        let (wb, wx) = {
            let nx = &mut work[l + 1];
            (std::mem::take(&mut nx.b), std::mem::take(&mut nx.x))
        };
        let (mut bc, mut xc) = (wb, wx);
        lm.pt.spmv_rect(&work[l].r, &mut bc);
        self.cycle(work, a0, l + 1, &bc, &mut xc);
        lm.p.spmv_add_rect(&xc, x);
        work[l + 1].b = bc;
        work[l + 1].x = xc;
        let w = &mut work[l];
        smooth::smooth(sm, a, lm, b, x, &mut w.r, &mut w.d, post, false);
    }
}

/// Gershgorin bound of ρ(D⁻¹A): maxᵢ Σⱼ |a_ij| / a_ii.
pub(crate) fn gershgorin(a: &CsrMatrix, dinv: &[f64]) -> f64 {
    let row = |i: usize| {
        let s: f64 = a.values[a.row_ptr[i]..a.row_ptr[i + 1]].iter().map(|v| v.abs()).sum();
        s * dinv[i]
    };
    let m = if par_nnz(a.nnz()) {
        (0..a.nrows).into_par_iter().with_min_len(ROW_CHUNK).map(row).reduce(|| 0.0, f64::max)
    } else {
        (0..a.nrows).map(row).fold(0.0, f64::max)
    };
    m.max(1e-300)
}

#[cfg(test)]
mod tests {
    use super::super::testmats::{rhs, sph_laplacian};
    use super::super::{ops, AmgParams, Smoother};
    use super::AmgHierarchy;

    #[test]
    fn vcycle_is_symmetric_positive_definite() {
        let a = sph_laplacian(70, 70, 17, true);
        let (u, v) = (rhs(a.nrows, 1), rhs(a.nrows, 2));
        for smoother in [Smoother::Jacobi, Smoother::Chebyshev, Smoother::SymGaussSeidel] {
            for nu in [1, 2] {
                let p = AmgParams { smoother, pre_smooth: nu, post_smooth: nu, max_coarse: 50, ..AmgParams::default() };
                let mut h = AmgHierarchy::new();
                h.setup(&a, &p);
                assert!(h.num_levels() >= 3);
                let (mut mu, mut mv) = (vec![0.0; a.nrows], vec![0.0; a.nrows]);
                h.vcycle(&a, &u, &mut mu);
                h.vcycle(&a, &v, &mut mv);
                let (vmu, umv) = (ops::dot(&v, &mu), ops::dot(&u, &mv));
                assert!((vmu - umv).abs() <= 1e-10 * vmu.abs().max(umv.abs()), "{smoother:?}/{nu}: {vmu} vs {umv}");
                assert!(ops::dot(&u, &mu) > 0.0 && ops::dot(&v, &mv) > 0.0);
            }
        }
    }

    #[test]
    fn rebuild_reuses_buffers() {
        let a = sph_laplacian(90, 90, 3, true);
        let mut h = AmgHierarchy::new();
        h.setup(&a, &AmgParams::default());
        let sizes = h.level_sizes();
        let ptrs: Vec<*const f64> = h.mats.iter().map(|m| m.a.values.as_ptr()).collect();
        let caps: Vec<usize> = h.mats.iter().map(|m| m.p.values.capacity()).collect();
        h.setup(&a, &AmgParams::default());
        assert_eq!(sizes, h.level_sizes());
        assert_eq!(ptrs, h.mats.iter().map(|m| m.a.values.as_ptr()).collect::<Vec<_>>());
        assert_eq!(caps, h.mats.iter().map(|m| m.p.values.capacity()).collect::<Vec<_>>());
    }
}
