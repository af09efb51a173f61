//! Coarsening kernels of the SA-AMG setup (Vaněk, Mandel & Brezina 1996):
//! strength of connection, greedy aggregation, the smoothed prolongator and
//! the Galerkin triple product. Everything that touches all nonzeros runs in
//! parallel over fixed row chunks and writes rows whose contents depend only
//! on the row index, so the hierarchy is identical for every thread count.

use super::csr::{CsrMatrix, ROW_CHUNK};
use super::ops::{ensure_len, par_len, par_nnz};
use rayon::prelude::*;
use std::cell::RefCell;

pub(crate) const UNAGG: u32 = u32::MAX;
pub(crate) const ISOLATED: u32 = u32::MAX - 1;
const PHASE2: u32 = 1 << 31;
/// (|a_ij| / √(a_ii a_jj))² below which a row counts as decoupled.
const WEAKEST_LINK2: f64 = 1e-12;
/// Rows per task of the row builders (P, AP, PᵀAP): small enough that the
/// coarse rows of a ~10k-row level still split over several threads. Row
/// contents depend only on the row index, so this does not affect results.
const BUILD_CHUNK: usize = 512;

/// Row-chunked sparse rows produced in parallel, kept between set-ups.
#[derive(Default, Debug, Clone)]
pub(crate) struct ChunkRows {
    cols: Vec<u32>,
    vals: Vec<f64>,
    offs: Vec<usize>,
}

thread_local! {
    /// Column → position marker for sparse row accumulation; all entries are
    /// `u32::MAX` between rows. Thread-local so it persists across set-ups.
    static MARK: RefCell<Vec<u32>> = const { RefCell::new(Vec::new()) };
}

/// Sparse accumulator for the row being built at the end of a chunk's
/// `cols`/`vals` (marker positions are chunk-buffer positions, far below 2³²).
pub(crate) struct RowAcc<'a> {
    mark: &'a mut [u32],
    cols: &'a mut Vec<u32>,
    vals: &'a mut Vec<f64>,
}

impl RowAcc<'_> {
    #[inline(always)]
    fn add(&mut self, c: u32, v: f64) {
        let m = &mut self.mark[c as usize];
        if *m == u32::MAX {
            *m = self.cols.len() as u32;
            self.cols.push(c);
            self.vals.push(v);
        } else {
            self.vals[*m as usize] += v;
        }
    }
}

/// Strength of connection `a_ij² ≥ θ² a_ii a_jj` (j ≠ i, both diagonals
/// positive) for every stored entry, computed once in parallel and shared by
/// aggregation and prolongator filtering. `diag` is scratch (left holding 1/a_ii).
pub(crate) fn strength(a: &CsrMatrix, theta2: f64, diag: &mut Vec<f64>, flags: &mut Vec<bool>) {
    let n = a.nrows;
    ensure_len(diag, n);
    diag.truncate(n);
    a.diagonal(diag);
    // Keep 1/a_ii (0 for non-positive or non-finite diagonals): no division
    // per entry below.
    diag.iter_mut().for_each(|d| *d = if *d > 0.0 && d.is_finite() { 1.0 / *d } else { 0.0 });
    flags.clear();
    flags.resize(a.nnz(), false);
    let diag = &diag[..];
    // Chunk boundaries follow rows, so split the flag array by row_ptr.
    fn rec(a: &CsrMatrix, diag: &[f64], theta2: f64, r0: usize, r1: usize, f: &mut [bool], par: bool) {
        if par && r1 - r0 > ROW_CHUNK {
            let mid = (r0 + r1) / 2;
            let (f0, f1) = f.split_at_mut(a.row_ptr[mid] - a.row_ptr[r0]);
            rayon::join(|| rec(a, diag, theta2, r0, mid, f0, par), || rec(a, diag, theta2, mid, r1, f1, par));
            return;
        }
        let base = a.row_ptr[r0];
        for i in r0..r1 {
            let mut any = false;
            let mut best = (0.0, usize::MAX);
            for q in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col_idx[q] as usize;
                let v = a.values[q];
                let ok = j != i && diag[i] > 0.0 && diag[j] > 0.0;
                let rel = if ok { v * v * (diag[i] * diag[j]) } else { 0.0 };
                let s = ok && rel >= theta2;
                f[q - base] = s;
                any |= s;
                if rel > best.0 {
                    best = (rel, q);
                }
            }
            // A node left without strong links would fall out of the coarse
            // space and be handled by the smoother alone; that is right for a
            // genuinely decoupled row but ruinous when θ merely exceeds a
            // spread-out stencil (coarse SA levels, wide SPH kernels). Keep the
            // strongest link unless the row is decoupled to round-off level.
            if !any && best.0 >= WEAKEST_LINK2 {
                f[best.1 - base] = true;
            }
        }
    }
    rec(a, diag, theta2, 0, n, flags, par_nnz(a.nnz()));
}

/// Greedy three-phase aggregation (Vaněk et al. 1996, §4). Writes the
/// aggregate of every node into `agg` (`ISOLATED` for nodes without strong
/// connections: they get a zero tentative row, the smoother handles them)
/// and returns the number of aggregates. Sequential: O(nnz) and inherently
/// order dependent, which also keeps it deterministic.
pub(crate) fn aggregate(a: &CsrMatrix, flags: &[bool], agg: &mut Vec<u32>) -> usize {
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
    for c in agg.iter_mut() {
        if *c != ISOLATED && *c & PHASE2 != 0 {
            *c &= !PHASE2;
        }
    }
    nc as usize
}

/// Fills `bufs` with rows `f(i, acc)` built over fixed chunks, in parallel
/// when `par` (deterministic: each row depends only on its own index).
fn build_rows<F>(nrows: usize, ncols: usize, par: bool, bufs: &mut Vec<ChunkRows>, f: F)
where
    F: Fn(usize, &mut RowAcc) + Sync,
{
    let nch = nrows.div_ceil(BUILD_CHUNK);
    if bufs.len() < nch {
        bufs.resize_with(nch, ChunkRows::default);
    }
    let chunk = |c: usize, b: &mut ChunkRows| {
        b.cols.clear();
        b.vals.clear();
        b.offs.clear();
        b.offs.push(0);
        MARK.with(|m| {
            let mark = &mut *m.borrow_mut();
            if mark.len() < ncols {
                mark.resize(ncols, u32::MAX);
            }
            for i in c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(nrows) {
                let start = b.cols.len();
                f(i, &mut RowAcc { mark, cols: &mut b.cols, vals: &mut b.vals });
                for &col in &b.cols[start..] {
                    mark[col as usize] = u32::MAX;
                }
                b.offs.push(b.cols.len());
            }
        });
    };
    if par {
        bufs[..nch].par_iter_mut().enumerate().for_each(|(c, b)| chunk(c, b));
    } else {
        bufs[..nch].iter_mut().enumerate().for_each(|(c, b)| chunk(c, b));
    }
}

/// Concatenates chunked rows into a CSR matrix (parallel copy).
fn assemble(nrows: usize, bufs: &[ChunkRows], out: &mut CsrMatrix) {
    let nch = nrows.div_ceil(BUILD_CHUNK);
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
        if bufs.len() == 1 || !par_len(cols.len()) {
            let mut at = 0;
            for b in bufs {
                let e = at + b.cols.len();
                cols[at..e].copy_from_slice(&b.cols);
                vals[at..e].copy_from_slice(&b.vals);
                at = e;
            }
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

/// `P = (I − ω D_F⁻¹ A_F) T` with T the piecewise-constant aggregate
/// indicator and A_F the *filtered* matrix of Vaněk et al. (1996, eq. 3.3):
/// weak off-diagonals dropped and lumped into the diagonal, which preserves
/// row sums (hence the constant near-null space) while keeping P's support to
/// the strong neighbourhood — roughly halving nnz(P) and with it the cost of
/// the Galerkin product.
pub(crate) fn build_prolongator(
    a: &CsrMatrix,
    flags: &[bool],
    agg: &[u32],
    nc: usize,
    omega: f64,
    bufs: &mut Vec<ChunkRows>,
    p: &mut CsrMatrix,
) {
    build_rows(a.nrows, nc, par_nnz(a.nnz()), bufs, |i, acc| {
        let range = a.row_ptr[i]..a.row_ptr[i + 1];
        let strong = |q: usize| flags[q];
        let mut df = 0.0;
        for q in range.clone() {
            let j = a.col_idx[q] as usize;
            if j == i || !strong(q) {
                df += a.values[q];
            }
        }
        if agg[i] < ISOLATED {
            acc.add(agg[i], 1.0);
        }
        if df > 0.0 && omega != 0.0 {
            let s = -omega / df;
            if agg[i] < ISOLATED {
                acc.add(agg[i], s * df);
            }
            for q in range {
                let c = agg[a.col_idx[q] as usize];
                if c < ISOLATED && strong(q) {
                    acc.add(c, s * a.values[q]);
                }
            }
        }
    });
    assemble(a.nrows, bufs, p);
}

/// Galerkin product `A_c = Pᵀ (A P)`: AP row-wise (kept chunked, never
/// copied), then each coarse row I gathers `Σ_{i ∈ supp P(:,I)} P_iI (AP)_i`.
pub(crate) fn galerkin(
    a: &CsrMatrix,
    p: &CsrMatrix,
    pt: &CsrMatrix,
    ap: &mut Vec<ChunkRows>,
    ac_bufs: &mut Vec<ChunkRows>,
    ac: &mut CsrMatrix,
) {
    let nc = pt.nrows;
    let par = par_nnz(a.nnz());
    build_rows(a.nrows, nc, par, ap, |i, acc| {
        for q in a.row_ptr[i]..a.row_ptr[i + 1] {
            let j = a.col_idx[q] as usize;
            let aij = a.values[q];
            for r in p.row_ptr[j]..p.row_ptr[j + 1] {
                acc.add(p.col_idx[r], aij * p.values[r]);
            }
        }
    });
    let ap = &ap[..];
    build_rows(nc, nc, par, ac_bufs, |ci, acc| {
        for q in pt.row_ptr[ci]..pt.row_ptr[ci + 1] {
            let i = pt.col_idx[q] as usize;
            let w = pt.values[q];
            let ch = &ap[i / BUILD_CHUNK];
            let k = i % BUILD_CHUNK;
            for s in ch.offs[k]..ch.offs[k + 1] {
                acc.add(ch.cols[s], w * ch.vals[s]);
            }
        }
    });
    assemble(nc, ac_bufs, ac);
}

#[cfg(test)]
mod tests {
    use super::super::testmats::sph_laplacian;
    use super::*;

    #[test]
    fn aggregation_covers_every_coupled_node() {
        let a = sph_laplacian(50, 40, 5, true);
        let (mut diag, mut flags, mut agg) = (Vec::new(), Vec::new(), Vec::new());
        for theta in [0.08, 0.5] {
            strength(&a, theta * theta, &mut diag, &mut flags);
            let nc = aggregate(&a, &flags, &mut agg);
            assert!(agg.iter().all(|&c| (c as usize) < nc), "theta {theta}: unaggregated or isolated node");
            let mut size = vec![0usize; nc];
            agg.iter().for_each(|&c| size[c as usize] += 1);
            assert!(size.iter().all(|&s| s >= 1));
            // θ = 0.5 keeps only each row's strongest link: pairs/triples.
            let max_ratio = if theta < 0.1 { 0.25 } else { 0.5 };
            assert!((nc as f64) < max_ratio * a.nrows as f64, "theta {theta}: poor coarsening {nc}/{}", a.nrows);
        }
    }
}
