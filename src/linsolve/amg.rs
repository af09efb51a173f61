//! Smoothed-aggregation algebraic multigrid (SA-AMG), used as a one-V-cycle
//! preconditioner for CG/BiCGSTAB.
//!
//! Algorithm: Vaněk, Mandel & Brezina, "Algebraic multigrid by smoothed
//! aggregation for second and fourth order elliptic problems", Computing 56
//! (1996):
//! 1. strength of connection `|a_ij| ≥ θ √(a_ii a_jj)`;
//! 2. greedy three-phase aggregation over the strong graph (whole
//!    neighbourhoods first, then attach leftovers, then group the rest);
//! 3. tentative piecewise-constant prolongator T (the constant is the near
//!    null space of the PPE Laplacian), smoothed by one damped Jacobi step
//!    `P = (I − ω D⁻¹A) T`, ω = `prolongation_omega / ρ(D⁻¹A)`;
//! 4. Galerkin coarse operator `A_c = Pᵀ A P` (symmetric whenever A is);
//! 5. dense direct solve on the coarsest level.
//!
//! The V-cycle uses the same number of pre- and post-smoothing steps with a
//! self-adjoint smoother (damped Jacobi, Chebyshev in D⁻¹A, or a symmetric
//! forward+backward Gauss–Seidel sweep), so for symmetric A the preconditioner
//! is symmetric positive definite and CG stays valid.
//!
//! The hierarchy is rebuilt every time step, so setup avoids all steady-state
//! allocation (every level keeps its buffers) and replaces eigenvalue solves by
//! the Gershgorin bound `ρ(D⁻¹A) ≤ maxᵢ Σⱼ|a_ij|/a_ii` (≤ 2 for the PPE's
//! diagonally dominant rows). Strength is tested on the fly instead of being
//! stored as a graph.

use super::cg::inverse_diagonal;
use super::csr::{CsrMatrix, ROW_CHUNK};
use super::dense::DenseFactor;
use super::ops::ensure_len;
use super::smooth;
use super::{AmgParams, Smoother};
use rayon::prelude::*;
use std::cell::RefCell;

const UNAGG: u32 = u32::MAX;
const ISOLATED: u32 = u32::MAX - 1;
const PHASE2: u32 = 1 << 31;
/// Largest coarsest level factored densely when coarsening stalls early.
const MAX_DENSE: usize = 1500;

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

/// Row-chunked sparse rows produced in parallel, kept between set-ups.
#[derive(Default, Debug, Clone)]
struct ChunkRows {
    cols: Vec<u32>,
    vals: Vec<f64>,
    offs: Vec<usize>,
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
    /// Accumulated setup seconds: [diag+bounds, aggregation, P, Pᵀ, Galerkin, coarse factor].
    pub phase_s: [f64; 6],
}

thread_local! {
    /// Column → slot marker for sparse row accumulation; all entries are
    /// `u32::MAX` between rows. Thread-local so it persists across set-ups.
    static MARK: RefCell<Vec<u32>> = const { RefCell::new(Vec::new()) };
}

impl AmgHierarchy {
    pub fn new() -> Self {
        Self::default()
    }

    /// (rows, nnz) per level, finest first.
    pub fn level_sizes(&self) -> Vec<(usize, usize)> {
        (0..self.nlev)
            .map(|l| {
                (
                    self.mats[l].dinv.len(),
                    if l == 0 { 0 } else { self.mats[l].a.nnz() },
                )
            })
            .collect()
    }

    pub fn num_levels(&self) -> usize {
        self.nlev
    }

    /// Builds the hierarchy for `a0` (which must be the matrix later passed to
    /// `precond`).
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
            build_prolongator(
                a,
                &self.strong,
                &self.agg,
                nc,
                omega,
                &mut self.p_rows,
                &mut lm.p,
            );
            lap(&mut self.phase_s, 2);
            lm.p.transpose_into(nc, &mut lm.pt);
            lap(&mut self.phase_s, 3);
            galerkin(
                a,
                &lm.p,
                &lm.pt,
                &mut self.ap_rows,
                &mut self.ac_rows,
                &mut rest[0].a,
            );
            lap(&mut self.phase_s, 4);
            l += 1;
        }
    }

    /// Applies one V-cycle: `z ≈ A⁻¹ r`.
    pub fn vcycle(&mut self, a0: &CsrMatrix, r: &[f64], z: &mut [f64]) {
        let ctx = Ctx {
            mats: &self.mats,
            coarse: &self.coarse,
            dense: self.coarse_dense,
            p: &self.params,
            nlev: self.nlev,
        };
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
    (0..a.nrows)
        .into_par_iter()
        .with_min_len(ROW_CHUNK)
        .map(|i| {
            let s: f64 = a.values[a.row_ptr[i]..a.row_ptr[i + 1]]
                .iter()
                .map(|v| v.abs())
                .sum();
            s * dinv[i]
        })
        .reduce(|| 0.0, f64::max)
        .max(1e-300)
}

/// Strength of connection `a_ij² ≥ θ² a_ii a_jj` (j ≠ i, both diagonals
/// positive) for every stored entry, computed once in parallel and shared by
/// aggregation and prolongator filtering. Also leaves diag(A) in `diag`.
fn strength(a: &CsrMatrix, theta2: f64, diag: &mut Vec<f64>, flags: &mut Vec<bool>) {
    let n = a.nrows;
    ensure_len(diag, n);
    diag.truncate(n);
    a.diagonal(diag);
    flags.clear();
    flags.resize(a.nnz(), false);
    let diag = &diag[..];
    // Chunk boundaries follow rows, so split the flag array by row_ptr.
    fn rec(a: &CsrMatrix, diag: &[f64], theta2: f64, r0: usize, r1: usize, f: &mut [bool]) {
        if r1 - r0 > ROW_CHUNK {
            let mid = (r0 + r1) / 2;
            let (f0, f1) = f.split_at_mut(a.row_ptr[mid] - a.row_ptr[r0]);
            rayon::join(
                || rec(a, diag, theta2, r0, mid, f0),
                || rec(a, diag, theta2, mid, r1, f1),
            );
            return;
        }
        let base = a.row_ptr[r0];
        for i in r0..r1 {
            for q in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col_idx[q] as usize;
                let v = a.values[q];
                f[q - base] =
                    j != i && diag[i] > 0.0 && diag[j] > 0.0 && v * v >= theta2 * diag[i] * diag[j];
            }
        }
    }
    rec(a, diag, theta2, 0, n, flags);
}

/// Greedy three-phase aggregation (Vaněk et al. 1996, §4). Writes the
/// aggregate of every node into `agg` (`ISOLATED` for nodes without strong
/// connections: they get a zero tentative row, the smoother handles them)
/// and returns the number of aggregates. Sequential: O(nnz) and inherently
/// order dependent, which also keeps it deterministic.
fn aggregate(a: &CsrMatrix, flags: &[bool], agg: &mut Vec<u32>) -> usize {
    let n = a.nrows;
    agg.clear();
    agg.resize(n, UNAGG);
    let strong = |_i: usize, p: usize| flags[p];
    let row = |i: usize| a.row_ptr[i]..a.row_ptr[i + 1];
    let mut nc: u32 = 0;
    // Phase 1: a node whose whole strong neighbourhood is free seeds an aggregate.
    for i in 0..n {
        if agg[i] != UNAGG {
            continue;
        }
        let mut any = false;
        let mut free = true;
        for p in row(i) {
            if strong(i, p) {
                any = true;
                if agg[a.col_idx[p] as usize] != UNAGG {
                    free = false;
                    break;
                }
            }
        }
        if !any {
            agg[i] = ISOLATED;
        } else if free {
            agg[i] = nc;
            for p in row(i) {
                if strong(i, p) {
                    agg[a.col_idx[p] as usize] = nc;
                }
            }
            nc += 1;
        }
    }
    // Phase 2: join the phase-1 aggregate of the strongest strong neighbour.
    for i in 0..n {
        if agg[i] != UNAGG {
            continue;
        }
        let mut best = (0.0, UNAGG);
        for p in row(i) {
            let c = agg[a.col_idx[p] as usize];
            if c < nc && strong(i, p) && a.values[p].abs() > best.0 {
                best = (a.values[p].abs(), c);
            }
        }
        if best.1 != UNAGG {
            agg[i] = best.1 | PHASE2;
        }
    }
    // Phase 3: what is left groups with its still-free strong neighbours.
    for i in 0..n {
        if agg[i] != UNAGG {
            continue;
        }
        agg[i] = nc;
        for p in row(i) {
            let j = a.col_idx[p] as usize;
            if agg[j] == UNAGG && strong(i, p) {
                agg[j] = nc;
            }
        }
        nc += 1;
    }
    agg.par_iter_mut().with_min_len(ROW_CHUNK).for_each(|c| {
        if *c != ISOLATED && *c & PHASE2 != 0 {
            *c &= !PHASE2;
        }
    });
    nc as usize
}

/// Fills `bufs` with rows `f(i, cols, vals)` built in parallel over fixed
/// chunks (deterministic: each row depends only on its own index).
fn build_rows<F>(nrows: usize, bufs: &mut Vec<ChunkRows>, f: F)
where
    F: Fn(usize, &mut Vec<u32>, &mut Vec<f64>) + Sync,
{
    let nch = nrows.div_ceil(ROW_CHUNK);
    if bufs.len() < nch {
        bufs.resize_with(nch, ChunkRows::default);
    }
    bufs[..nch].par_iter_mut().enumerate().for_each(|(c, b)| {
        b.cols.clear();
        b.vals.clear();
        b.offs.clear();
        b.offs.push(0);
        for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(nrows) {
            f(i, &mut b.cols, &mut b.vals);
            b.offs.push(b.cols.len());
        }
    });
}

/// Concatenates chunked rows into a CSR matrix (parallel copy).
fn assemble(nrows: usize, bufs: &[ChunkRows], out: &mut CsrMatrix) {
    let nch = nrows.div_ceil(ROW_CHUNK);
    let bufs = &bufs[..nch];
    out.nrows = nrows;
    out.row_ptr.clear();
    out.row_ptr.push(0);
    let mut base = 0;
    for b in bufs {
        out.row_ptr.extend(b.offs[1..].iter().map(|o| base + o));
        base += b.cols.len();
    }
    out.col_idx.resize(base, 0);
    out.values.resize(base, 0.0);
    fn rec(bufs: &[ChunkRows], cols: &mut [u32], vals: &mut [f64]) {
        if bufs.len() == 1 {
            cols.copy_from_slice(&bufs[0].cols);
            vals.copy_from_slice(&bufs[0].vals);
            return;
        }
        let mid = bufs.len() / 2;
        let len: usize = bufs[..mid].iter().map(|b| b.cols.len()).sum();
        let (c0, c1) = cols.split_at_mut(len);
        let (v0, v1) = vals.split_at_mut(len);
        rayon::join(|| rec(&bufs[..mid], c0, v0), || rec(&bufs[mid..], c1, v1));
    }
    if !bufs.is_empty() {
        rec(bufs, &mut out.col_idx, &mut out.values);
    }
}

/// Accumulates `(col, val)` into the row being built at `cols[start..]`,
/// using the thread-local marker to find an existing slot in O(1).
#[inline(always)]
fn accumulate(mark: &mut [u32], cols: &mut Vec<u32>, vals: &mut Vec<f64>, c: u32, v: f64) {
    let m = &mut mark[c as usize];
    if *m == u32::MAX {
        *m = cols.len() as u32;
        cols.push(c);
        vals.push(v);
    } else {
        vals[*m as usize] += v;
    }
}

fn with_mark<R>(ncols: usize, f: impl FnOnce(&mut [u32]) -> R) -> R {
    MARK.with(|m| {
        let mut m = m.borrow_mut();
        if m.len() < ncols {
            m.resize(ncols, u32::MAX);
        }
        f(&mut m)
    })
}

/// Row marker slots are chunk-buffer positions, so a chunk's buffers must
/// stay below 2³² entries — true by a wide margin for ROW_CHUNK-row chunks.
fn reset_mark(mark: &mut [u32], cols: &[u32]) {
    for &c in cols {
        mark[c as usize] = u32::MAX;
    }
}

/// `P = (I − ω D_F⁻¹ A_F) T` with T the piecewise-constant aggregate
/// indicator and A_F the *filtered* matrix of Vaněk et al. (1996, eq. 3.3):
/// weak off-diagonals dropped and lumped into the diagonal, which preserves
/// row sums (hence the constant near-null space) while keeping P's support to
/// the strong neighbourhood — roughly halving nnz(P) and with it the cost of
/// the Galerkin product.
fn build_prolongator(
    a: &CsrMatrix,
    flags: &[bool],
    agg: &[u32],
    nc: usize,
    omega: f64,
    bufs: &mut Vec<ChunkRows>,
    p: &mut CsrMatrix,
) {
    build_rows(a.nrows, bufs, |i, cols, vals| {
        let range = a.row_ptr[i]..a.row_ptr[i + 1];
        let strong = |q: usize| flags[q];
        let mut df = 0.0;
        for q in range.clone() {
            let j = a.col_idx[q] as usize;
            if j == i || !strong(q) {
                df += a.values[q];
            }
        }
        with_mark(nc, |mark| {
            let start = cols.len();
            if agg[i] < ISOLATED {
                accumulate(mark, cols, vals, agg[i], 1.0);
            }
            if df > 0.0 {
                let s = -omega / df;
                if agg[i] < ISOLATED {
                    accumulate(mark, cols, vals, agg[i], s * df);
                }
                for q in range {
                    let c = agg[a.col_idx[q] as usize];
                    if c < ISOLATED && strong(q) {
                        accumulate(mark, cols, vals, c, s * a.values[q]);
                    }
                }
            }
            reset_mark(mark, &cols[start..]);
        })
    });
    assemble(a.nrows, bufs, p);
}

/// Galerkin product `A_c = Pᵀ (A P)`: AP row-wise (kept chunked, never
/// copied), then each coarse row I gathers `Σ_{i ∈ supp P(:,I)} P_iI (AP)_i`.
fn galerkin(
    a: &CsrMatrix,
    p: &CsrMatrix,
    pt: &CsrMatrix,
    ap: &mut Vec<ChunkRows>,
    ac_bufs: &mut Vec<ChunkRows>,
    ac: &mut CsrMatrix,
) {
    let nc = pt.nrows;
    build_rows(a.nrows, ap, |i, cols, vals| {
        with_mark(nc, |mark| {
            let start = cols.len();
            for q in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col_idx[q] as usize;
                let aij = a.values[q];
                for r in p.row_ptr[j]..p.row_ptr[j + 1] {
                    accumulate(mark, cols, vals, p.col_idx[r], aij * p.values[r]);
                }
            }
            reset_mark(mark, &cols[start..]);
        })
    });
    let ap = &ap[..];
    build_rows(nc, ac_bufs, |ci, cols, vals| {
        with_mark(nc, |mark| {
            let start = cols.len();
            for q in pt.row_ptr[ci]..pt.row_ptr[ci + 1] {
                let i = pt.col_idx[q] as usize;
                let w = pt.values[q];
                let ch = &ap[i / ROW_CHUNK];
                let k = i % ROW_CHUNK;
                for s in ch.offs[k]..ch.offs[k + 1] {
                    accumulate(mark, cols, vals, ch.cols[s], w * ch.vals[s]);
                }
            }
            reset_mark(mark, &cols[start..]);
        })
    });
    assemble(nc, ac_bufs, ac);
}
