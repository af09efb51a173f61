//! Deterministic parallel vector kernels.
//!
//! Floating-point addition is not associative, so a rayon `sum()`/`reduce()`
//! (whose split tree depends on work stealing) could change the last bits of a
//! dot product from run to run, and with it the CG iterate. Every reduction
//! here instead sums fixed chunks in parallel into a stack array and adds the
//! chunk results sequentially. The chunk size depends only on the vector
//! length, so results are bit-identical for any thread count — and no heap
//! allocation happens per call.

use rayon::prelude::*;

const MAX_PARTS: usize = 256;
const MIN_CHUNK: usize = 2048;

/// Vectors shorter than this are processed sequentially on the calling
/// thread: a rayon fork-join (thread wake-up and hand-back, tens of µs on a
/// loaded machine) costs more than a whole pass over this many doubles.
pub(crate) const SEQ_LEN: usize = 32 * 1024;
/// Matrix kernels (spmv, residual, row builds) with fewer stored entries than
/// this run sequentially.
pub(crate) const SEQ_NNZ: usize = 96 * 1024;

/// Whether a vector kernel over `n` entries should fork. Only the *schedule*
/// depends on this; every reduction sums the same fixed chunks in the same
/// order either way, so results do not depend on it (nor on the thread count).
#[inline]
pub(crate) fn par_len(n: usize) -> bool {
    n >= SEQ_LEN && rayon::current_num_threads() > 1
}

/// Whether a matrix kernel touching `nnz` entries should fork.
#[inline]
pub(crate) fn par_nnz(nnz: usize) -> bool {
    nnz >= SEQ_NNZ && rayon::current_num_threads() > 1
}

#[inline]
fn chunk_size(n: usize) -> usize {
    MIN_CHUNK.max(n.div_ceil(MAX_PARTS))
}

/// Chunk length for element-wise (reduction-free) kernels run in parallel:
/// a few tasks per thread, results do not depend on it.
#[inline]
fn map_chunk(n: usize) -> usize {
    MIN_CHUNK.max(n.div_ceil(4 * rayon::current_num_threads()))
}

/// Calls `f(start, chunk)` on chunks of `y` covering it in order, in
/// parallel when `par`, else once on the whole slice. For element-wise
/// kernels only (no reduction), so the split does not affect results.
#[inline]
pub(crate) fn for_chunks<F>(y: &mut [f64], par: bool, f: F)
where
    F: Fn(usize, &mut [f64]) + Sync,
{
    if par {
        let cs = map_chunk(y.len());
        y.par_chunks_mut(cs).enumerate().for_each(|(c, yc)| f(c * cs, yc));
    } else {
        f(0, y);
    }
}

/// Calls `f(start, chunk)` on fixed chunks of `out` and returns the sum of
/// the returned values, added in chunk order; parallel when `par`.
pub(crate) fn chunked_sum_with<F>(par: bool, n: usize, out: &mut [f64], f: F) -> f64
where
    F: Fn(usize, &mut [f64]) -> f64 + Sync,
{
    debug_assert_eq!(out.len(), n);
    let cs = chunk_size(n);
    let nch = n.div_ceil(cs);
    let mut parts = [0.0f64; MAX_PARTS];
    if par {
        parts[..nch].par_iter_mut().zip(out.par_chunks_mut(cs)).enumerate().for_each(|(c, (p, oc))| *p = f(c * cs, oc));
    } else {
        parts[..nch].iter_mut().zip(out.chunks_mut(cs)).enumerate().for_each(|(c, (p, oc))| *p = f(c * cs, oc));
    }
    parts[..nch].iter().sum()
}

/// [`chunked_sum_with`], parallel for long vectors.
pub(crate) fn chunked_sum<F>(n: usize, out: &mut [f64], f: F) -> f64
where
    F: Fn(usize, &mut [f64]) -> f64 + Sync,
{
    chunked_sum_with(par_len(n), n, out, f)
}

/// Read-only variant: `f(start, end)` over fixed index ranges.
pub(crate) fn chunked_sum_ro<F>(n: usize, f: F) -> f64
where
    F: Fn(usize, usize) -> f64 + Sync,
{
    let cs = chunk_size(n);
    let nch = n.div_ceil(cs);
    let mut parts = [0.0f64; MAX_PARTS];
    if par_len(n) {
        parts[..nch].par_iter_mut().enumerate().for_each(|(c, p)| *p = f(c * cs, ((c + 1) * cs).min(n)));
    } else {
        parts[..nch].iter_mut().enumerate().for_each(|(c, p)| *p = f(c * cs, ((c + 1) * cs).min(n)));
    }
    parts[..nch].iter().sum()
}

/// Four independent accumulators: breaks the add dependency chain (≈3× faster
/// than a naive loop) while staying deterministic.
#[inline]
fn dot_seq(a: &[f64], b: &[f64]) -> f64 {
    let mut s = [0.0f64; 4];
    let (ca, ra) = a.split_at(a.len() / 4 * 4);
    let (cb, rb) = b.split_at(ca.len());
    for (x, y) in ca.chunks_exact(4).zip(cb.chunks_exact(4)) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[1]) + (s[2] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// Deterministic parallel dot product.
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    chunked_sum_ro(a.len(), |s, e| dot_seq(&a[s..e], &b[s..e]))
}

/// ‖a‖₂ (deterministic).
pub fn norm2(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `y = x`.
pub(crate) fn copy(x: &[f64], y: &mut [f64]) {
    assert_eq!(x.len(), y.len());
    for_chunks(y, par_len(x.len()), |s, yc| yc.copy_from_slice(&x[s..s + yc.len()]));
}

/// `y = 0`.
pub(crate) fn zero(y: &mut [f64]) {
    let par = par_len(y.len());
    for_chunks(y, par, |_, yc| yc.fill(0.0));
}

/// `y = a ∘ x` (element-wise; the Jacobi preconditioner) and returns `xᵀy`.
pub(crate) fn diag_scale_dot(a: &[f64], x: &[f64], y: &mut [f64]) -> f64 {
    let n = x.len();
    chunked_sum(n, y, |s, yc| {
        let mut acc = 0.0;
        for (k, yi) in yc.iter_mut().enumerate() {
            let v = a[s + k] * x[s + k];
            *yi = v;
            acc += v * x[s + k];
        }
        acc
    })
}

/// `y += a x`.
pub(crate) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    assert_eq!(x.len(), y.len());
    for_chunks(y, par_len(x.len()), |s, yc| {
        for (yi, xi) in yc.iter_mut().zip(&x[s..]) {
            *yi += a * xi;
        }
    });
}

/// `x += ω d ∘ r` (a Jacobi correction).
pub(crate) fn axpy_diag(omega: f64, d: &[f64], r: &[f64], x: &mut [f64]) {
    assert!(d.len() == x.len() && r.len() == x.len());
    for_chunks(x, par_len(r.len()), |s, xc| {
        for ((xi, di), ri) in xc.iter_mut().zip(&d[s..]).zip(&r[s..]) {
            *xi += omega * di * ri;
        }
    });
}

/// `p = z + β p` (CG search-direction update).
pub(crate) fn xpby(z: &[f64], beta: f64, p: &mut [f64]) {
    assert_eq!(z.len(), p.len());
    for_chunks(p, par_len(z.len()), |s, pc| {
        for (pi, zi) in pc.iter_mut().zip(&z[s..]) {
            *pi = zi + beta * *pi;
        }
    });
}

/// CG update `x += α p`, `r −= α q` fused into one pass; returns ‖r‖₂².
pub(crate) fn cg_update(alpha: f64, p: &[f64], q: &[f64], x: &mut [f64], r: &mut [f64]) -> f64 {
    let n = x.len();
    let cs = chunk_size(n);
    let nch = n.div_ceil(cs);
    assert!(p.len() == n && q.len() == n && r.len() == n);
    let mut parts = [0.0f64; MAX_PARTS];
    let body = |c: usize, (part, (xc, rc)): (&mut f64, (&mut [f64], &mut [f64]))| {
        let s = c * cs;
        let mut acc = 0.0;
        for (((xi, ri), pi), qi) in xc.iter_mut().zip(rc.iter_mut()).zip(&p[s..]).zip(&q[s..]) {
            *xi += alpha * pi;
            let v = *ri - alpha * qi;
            *ri = v;
            acc += v * v;
        }
        *part = acc;
    };
    if par_len(n) {
        parts[..nch]
            .par_iter_mut()
            .zip(x.par_chunks_mut(cs).zip(r.par_chunks_mut(cs)))
            .enumerate()
            .for_each(|(c, t)| body(c, t));
    } else {
        parts[..nch].iter_mut().zip(x.chunks_mut(cs).zip(r.chunks_mut(cs))).enumerate().for_each(|(c, t)| body(c, t));
    }
    parts[..nch].iter().sum()
}

/// True when every entry is finite (parallel, short-circuiting).
pub(crate) fn all_finite(x: &[f64]) -> bool {
    if par_len(x.len()) {
        x.par_chunks(MIN_CHUNK).all(|c| c.iter().all(|v| v.is_finite()))
    } else {
        x.iter().all(|v| v.is_finite())
    }
}

/// Grows `v` to length `n` (zero-filled where new) without ever shrinking its
/// capacity; the steady-state no-allocation guarantee rests on this.
pub(crate) fn ensure_len(v: &mut Vec<f64>, n: usize) {
    v.resize(n, 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_is_deterministic_across_thread_counts() {
        let n = 300_001;
        let a: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 * 1e-3 - 0.37).collect();
        let b: Vec<f64> = (0..n).map(|i| ((i * 104729) % 997) as f64 * 1e-2 + 1e-9).collect();
        let d1 = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap().install(|| dot(&a, &b));
        let d3 = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap().install(|| dot(&a, &b));
        assert_eq!(d1.to_bits(), d3.to_bits());
        let exact: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((d1 - exact).abs() <= 1e-10 * exact.abs());
    }
}
