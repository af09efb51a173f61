//! Coarsening kernels of the SA-AMG setup (Vaněk, Mandel & Brezina 1996):
//! strength of connection, greedy aggregation, the smoothed prolongator and
//! the Galerkin triple product. Everything that touches all nonzeros runs in
//! parallel over fixed row chunks and writes rows whose contents depend only
//! on the row index, so the hierarchy is identical for every thread count.

use super::csr::{CsrMatrix, ROW_CHUNK};
use super::ops::ensure_len;
use rayon::prelude::*;
use std::cell::RefCell;

pub(crate) const UNAGG: u32 = u32::MAX;
pub(crate) const ISOLATED: u32 = u32::MAX - 1;
const PHASE2: u32 = 1 << 31;
/// (|a_ij| / √(a_ii a_jj))² below which a row counts as decoupled.
const WEAKEST_LINK2: f64 = 1e-12;

/// Row-chunked sparse rows produced in parallel, kept between set-ups.
#[derive(Default, Debug, Clone)]
pub(crate) struct ChunkRows {
    cols: Vec<u32>,
    vals: Vec<f64>,
    offs: Vec<usize>,
}

thread_local! {
    /// Column → slot marker for sparse row accumulation; all entries are
    /// `u32::MAX` between rows. Thread-local so it persists across set-ups.
    static MARK: RefCell<Vec<u32>> = const { RefCell::new(Vec::new()) };
}

/// Strength of connection `a_ij² ≥ θ² a_ii a_jj` (j ≠ i, both diagonals
/// positive) for every stored entry, computed once in parallel and shared by
/// aggregation and prolongator filtering. Also leaves diag(A) in `diag`.
pub(crate) fn strength(a: &CsrMatrix, theta2: f64, diag: &mut Vec<f64>, flags: &mut Vec<bool>) {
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
            rayon::join(|| rec(a, diag, theta2, r0, mid, f0), || rec(a, diag, theta2, mid, r1, f1));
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
                let rel = if ok { v * v / (diag[i] * diag[j]) } else { 0.0 };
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
    rec(a, diag, theta2, 0, n, flags);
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
    agg.par_iter_mut().with_min_len(ROW_CHUNK).for_each(|c| {
        if *c != ISOLATED && *c & PHASE2 != 0 {
            *c &= !PHASE2;
        }
    });
    nc as usize
}

/// Fills `bufs` with rows `f(i, mark, cols, vals)` built in parallel over fixed
/// chunks (deterministic: each row depends only on its own index).
fn build_rows<F>(nrows: usize, ncols: usize, bufs: &mut Vec<ChunkRows>, f: F)
where
    F: Fn(usize, &mut [u32], &mut Vec<u32>, &mut Vec<f64>) + Sync,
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
        with_mark(ncols, |mark| {
            for i in c * ROW_CHUNK..((c + 1) * ROW_CHUNK).min(nrows) {
                let start = b.cols.len();
                f(i, mark, &mut b.cols, &mut b.vals);
                reset_mark(mark, &b.cols[start..]);
                b.offs.push(b.cols.len());
            }
        });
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
pub(crate) fn build_prolongator(
    a: &CsrMatrix,
    flags: &[bool],
    agg: &[u32],
    nc: usize,
    omega: f64,
    bufs: &mut Vec<ChunkRows>,
    p: &mut CsrMatrix,
) {
    build_rows(a.nrows, nc, bufs, |i, mark, cols, vals| {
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
            accumulate(mark, cols, vals, agg[i], 1.0);
        }
        if df > 0.0 && omega != 0.0 {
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
    build_rows(a.nrows, nc, ap, |i, mark, cols, vals| {
        for q in a.row_ptr[i]..a.row_ptr[i + 1] {
            let j = a.col_idx[q] as usize;
            let aij = a.values[q];
            for r in p.row_ptr[j]..p.row_ptr[j + 1] {
                accumulate(mark, cols, vals, p.col_idx[r], aij * p.values[r]);
            }
        }
    });
    let ap = &ap[..];
    build_rows(nc, nc, ac_bufs, |ci, mark, cols, vals| {
        for q in pt.row_ptr[ci]..pt.row_ptr[ci + 1] {
            let i = pt.col_idx[q] as usize;
            let w = pt.values[q];
            let ch = &ap[i / ROW_CHUNK];
            let k = i % ROW_CHUNK;
            for s in ch.offs[k]..ch.offs[k + 1] {
                accumulate(mark, cols, vals, ch.cols[s], w * ch.vals[s]);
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
