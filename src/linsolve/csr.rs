//! Compressed sparse row (CSR) storage for square sparse matrices, plus the
//! parallel row-wise kernels every solver in this module is built on.
//!
//! Rows are independent in a CSR product, so `spmv` parallelises over fixed
//! row chunks without any reduction: its result is bit-identical for every
//! thread count.

use super::ops::{for_chunks, par_nnz};
use rayon::prelude::*;

/// Rows per parallel task. Fixed (not derived from the thread count) so that
/// every chunked kernel in the module is deterministic.
pub(crate) const ROW_CHUNK: usize = 2048;

/// Square sparse matrix in CSR form. Column indices are `u32` to halve the
/// index traffic of `spmv` (the PPE never exceeds 4·10⁹ unknowns).
///
/// Invariants expected by the solvers: `row_ptr.len() == nrows + 1`,
/// `row_ptr[0] == 0`, non-decreasing, and every column index `< nrows`.
/// Sorted columns are not required by the solvers (only by `is_symmetric`'s
/// fast path, which falls back to a linear scan).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CsrMatrix {
    pub nrows: usize,
    pub row_ptr: Vec<usize>,
    pub col_idx: Vec<u32>,
    pub values: Vec<f64>,
}

impl CsrMatrix {
    /// Empty 0×0 matrix, meant to be filled (and refilled) by the caller.
    pub fn new() -> Self {
        CsrMatrix { nrows: 0, row_ptr: vec![0], col_idx: Vec::new(), values: Vec::new() }
    }

    /// Back to 0×0 while keeping every buffer's capacity, so a matrix that is
    /// reassembled each time step stops allocating once it has grown.
    pub fn clear(&mut self) {
        self.nrows = 0;
        self.row_ptr.clear();
        self.row_ptr.push(0);
        self.col_idx.clear();
        self.values.clear();
    }

    /// Builds an `n`×`n` matrix from `(row, col, value)` triplets, summing
    /// duplicates and sorting each row by column. Meant for tests and small
    /// set-ups, not the per-step assembly path.
    pub fn from_triplets(n: usize, triplets: &[(usize, usize, f64)]) -> Self {
        let mut counts = vec![0usize; n + 1];
        for &(i, j, _) in triplets {
            assert!(i < n && j < n, "triplet ({i},{j}) outside {n}x{n}");
            counts[i + 1] += 1;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut next = counts.clone();
        let mut tmp: Vec<(u32, f64)> = vec![(0, 0.0); triplets.len()];
        for &(i, j, v) in triplets {
            tmp[next[i]] = (j as u32, v);
            next[i] += 1;
        }
        let mut m = CsrMatrix::new();
        m.nrows = n;
        for i in 0..n {
            let row = &mut tmp[counts[i]..counts[i + 1]];
            row.sort_by_key(|e| e.0);
            let mut k = 0;
            while k < row.len() {
                let c = row[k].0;
                let mut s = 0.0;
                while k < row.len() && row[k].0 == c {
                    s += row[k].1;
                    k += 1;
                }
                m.col_idx.push(c);
                m.values.push(s);
            }
            m.row_ptr.push(m.col_idx.len());
        }
        m
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.col_idx.len()
    }

    /// Structural sanity of the CSR arrays (cheap checks only; column bounds
    /// are checked by `spmv`'s indexing).
    pub fn is_well_formed(&self) -> bool {
        self.row_ptr.len() == self.nrows + 1
            && self.row_ptr[0] == 0
            && *self.row_ptr.last().unwrap() == self.col_idx.len()
            && self.col_idx.len() == self.values.len()
    }

    /// `y = A x`, parallel over fixed row chunks (deterministic).
    pub fn spmv(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), self.nrows);
        self.spmv_rect(x, y);
    }

    /// `r = b − A x` in one pass; returns ‖r‖₂² (chunk sums added in fixed order).
    pub fn residual(&self, b: &[f64], x: &[f64], r: &mut [f64]) -> f64 {
        let n = self.nrows;
        assert!(b.len() == n && x.len() == n && r.len() == n);
        super::ops::chunked_sum_with(par_nnz(self.nnz()), n, r, |start, rc| {
            let mut s = 0.0;
            for (k, ri) in rc.iter_mut().enumerate() {
                let i = start + k;
                let v = b[i] - self.row_dot(i, x);
                *ri = v;
                s += v * v;
            }
            s
        })
    }

    /// `y = A x` and returns `xᵀ y` (the `pᵀAp` of CG) in the same pass.
    pub fn spmv_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        let n = self.nrows;
        assert!(x.len() == n && y.len() == n);
        super::ops::chunked_sum_with(par_nnz(self.nnz()), n, y, |start, yc| {
            let mut s = 0.0;
            for (k, yi) in yc.iter_mut().enumerate() {
                let i = start + k;
                let v = self.row_dot(i, x);
                *yi = v;
                s += v * x[i];
            }
            s
        })
    }

    /// `y += A x` (used for prolongation `x_f += P x_c`; P is not square, so
    /// the dimension is taken from `y`).
    pub(crate) fn spmv_add_rect(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(y.len(), self.nrows);
        for_chunks(y, par_nnz(self.nnz()), |r0, yc| {
            for (k, yi) in yc.iter_mut().enumerate() {
                *yi += self.row_dot(r0 + k, x);
            }
        });
    }

    /// `y = A x` for a rectangular matrix (restriction `b_c = Pᵀ r`).
    pub(crate) fn spmv_rect(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(y.len(), self.nrows);
        for_chunks(y, par_nnz(self.nnz()), |r0, yc| {
            for (k, yi) in yc.iter_mut().enumerate() {
                *yi = self.row_dot(r0 + k, x);
            }
        });
    }

    #[inline(always)]
    pub(crate) fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (s, e) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let cols = &self.col_idx[s..e];
        let vals = &self.values[s..e];
        // Four independent accumulators: a PPE row (~20 entries) would
        // otherwise be one long dependent chain of adds (latency bound).
        let mut acc = [0.0f64; 4];
        let (c4, v4) = (cols.chunks_exact(4), vals.chunks_exact(4));
        let (cr, vr) = (c4.remainder(), v4.remainder());
        for (c, v) in c4.zip(v4) {
            acc[0] += v[0] * x[c[0] as usize];
            acc[1] += v[1] * x[c[1] as usize];
            acc[2] += v[2] * x[c[2] as usize];
            acc[3] += v[3] * x[c[3] as usize];
        }
        for (c, v) in cr.iter().zip(vr) {
            acc[0] += v * x[*c as usize];
        }
        (acc[0] + acc[1]) + (acc[2] + acc[3])
    }

    /// Diagonal entries (0 where a row stores none; duplicates are summed).
    pub fn diagonal(&self, out: &mut [f64]) {
        assert_eq!(out.len(), self.nrows);
        for_chunks(out, par_nnz(self.nnz()), |r0, oc| {
            for (k, o) in oc.iter_mut().enumerate() {
                let i = r0 + k;
                let (s, e) = (self.row_ptr[i], self.row_ptr[i + 1]);
                let mut d = 0.0;
                // Branch-free: the diagonal's position in the row is irregular.
                for (c, v) in self.col_idx[s..e].iter().zip(&self.values[s..e]) {
                    d += if *c as usize == i { *v } else { 0.0 };
                }
                *o = d;
            }
        });
    }

    /// Value of entry (i, j), 0 if not stored. Binary search when the row is
    /// sorted, linear scan otherwise.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (s, e) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let cols = &self.col_idx[s..e];
        if cols.windows(2).all(|w| w[0] < w[1]) {
            match cols.binary_search(&(j as u32)) {
                Ok(k) => self.values[s + k],
                Err(_) => 0.0,
            }
        } else {
            cols.iter().zip(&self.values[s..e]).filter(|(c, _)| **c as usize == j).map(|(_, v)| *v).sum()
        }
    }

    /// True when |a_ij − a_ji| ≤ tol · max(|a_ij|, |a_ji|, tiny) for every
    /// stored entry, i.e. `tol` is relative. O(nnz log(row length)).
    pub fn is_symmetric(&self, tol: f64) -> bool {
        let row_ok = |i: usize| {
            (self.row_ptr[i]..self.row_ptr[i + 1]).all(|p| {
                let j = self.col_idx[p] as usize;
                if j == i {
                    return true;
                }
                let aij = self.get(i, j);
                let aji = self.get(j, i);
                (aij - aji).abs() <= tol * aij.abs().max(aji.abs()).max(f64::MIN_POSITIVE)
            })
        };
        if par_nnz(self.nnz()) {
            (0..self.nrows).into_par_iter().with_min_len(ROW_CHUNK).all(row_ok)
        } else {
            (0..self.nrows).all(row_ok)
        }
    }

    /// Dense row-major copy (tests and the coarsest AMG level).
    pub fn to_dense_into(&self, out: &mut Vec<f64>) {
        let n = self.nrows;
        out.clear();
        out.resize(n * n, 0.0);
        for i in 0..n {
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                out[i * n + self.col_idx[p] as usize] += self.values[p];
            }
        }
    }

    /// Transpose of an `nrows × ncols` matrix into `out` (counting sort,
    /// sequential: O(nnz) and only used on the small prolongators).
    pub(crate) fn transpose_into(&self, ncols: usize, out: &mut CsrMatrix) {
        out.nrows = ncols;
        out.row_ptr.clear();
        out.row_ptr.resize(ncols + 1, 0);
        for &c in &self.col_idx {
            out.row_ptr[c as usize + 1] += 1;
        }
        for j in 0..ncols {
            out.row_ptr[j + 1] += out.row_ptr[j];
        }
        let nnz = self.nnz();
        out.col_idx.clear();
        out.col_idx.resize(nnz, 0);
        out.values.clear();
        out.values.resize(nnz, 0.0);
        // Use row_ptr[j] as the insertion cursor, then shift back.
        for i in 0..self.nrows {
            for p in self.row_ptr[i]..self.row_ptr[i + 1] {
                let j = self.col_idx[p] as usize;
                let dst = out.row_ptr[j];
                out.col_idx[dst] = i as u32;
                out.values[dst] = self.values[p];
                out.row_ptr[j] += 1;
            }
        }
        for j in (1..=ncols).rev() {
            out.row_ptr[j] = out.row_ptr[j - 1];
        }
        out.row_ptr[0] = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_sum_duplicates_and_sort() {
        let a = CsrMatrix::from_triplets(3, &[(0, 2, 1.0), (0, 0, 2.0), (0, 2, 0.5), (2, 1, -1.0)]);
        assert_eq!(a.row_ptr, vec![0, 2, 2, 3]);
        assert_eq!(a.col_idx, vec![0, 2, 1]);
        assert_eq!(a.values, vec![2.0, 1.5, -1.0]);
        assert_eq!(a.nnz(), 3);
        assert!(a.is_well_formed());
        let mut y = vec![0.0; 3];
        a.spmv(&[1.0, 2.0, 3.0], &mut y);
        assert_eq!(y, vec![6.5, 0.0, -2.0]);
        let mut d = vec![0.0; 3];
        a.diagonal(&mut d);
        assert_eq!(d, vec![2.0, 0.0, 0.0]);
        assert!(!a.is_symmetric(1e-12));
        let s = CsrMatrix::from_triplets(2, &[(0, 1, -1.0), (1, 0, -1.0), (0, 0, 2.0)]);
        assert!(s.is_symmetric(1e-12));
    }

    #[test]
    fn transpose_roundtrip_and_clear_keeps_capacity() {
        let a = CsrMatrix::from_triplets(3, &[(0, 1, 1.0), (1, 0, 2.0), (2, 0, 3.0), (2, 2, 4.0)]);
        let mut t = CsrMatrix::new();
        a.transpose_into(3, &mut t);
        let mut tt = CsrMatrix::new();
        t.transpose_into(3, &mut tt);
        assert_eq!(tt, a);
        assert_eq!(t.get(0, 2), 3.0);
        let cap = tt.values.capacity();
        tt.clear();
        assert_eq!(tt.nrows, 0);
        assert_eq!(tt.values.capacity(), cap);
    }
}
