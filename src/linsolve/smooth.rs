//! AMG smoothers. Each is self-adjoint in the A inner product, which is what
//! makes a V-cycle with equal pre/post counts a symmetric preconditioner:
//!
//! * damped Jacobi `x ← x + ω D⁻¹(b − A x)`, ω = 4/(3ρ) with ρ ≥ ρ(D⁻¹A);
//! * Chebyshev polynomial in D⁻¹A over `[ρ/ratio, ρ]` (Adams, Brezina, Hu &
//!   Tuminaro, J. Comput. Phys. 188, 2003; recurrence of Saad Alg. 12.1),
//!   which damps the upper part of the spectrum far better than Jacobi for
//!   the same number of matrix products;
//! * symmetric *hybrid* Gauss–Seidel: a forward then a backward sweep, exact
//!   Gauss–Seidel inside fixed 2048-row chunks and Jacobi coupling between
//!   chunks (the "hybrid" smoother of hypre/BoomerAMG). The chunks make it
//!   parallel and independent of the thread count; for diagonally dominant
//!   M-matrices `M + Mᵀ − A` stays positive semi-definite, so it converges.
//!
//! All are fully parallel over fixed row chunks and deterministic.

use super::amg::LevelMats;
use super::csr::{CsrMatrix, ROW_CHUNK};
use super::ops;
use super::Smoother;
use rayon::prelude::*;

/// Lower end of the Chebyshev interval as a fraction of its upper end.
pub(crate) const CHEBYSHEV_RATIO: f64 = 30.0;

/// Runs `steps` smoothing steps on `A x = b`. When `x_zero`, the incoming
/// `x` is ignored and treated as 0 (saves one product on the first step).
/// `r` and `d` are scratch vectors of length n.
#[allow(clippy::too_many_arguments)]
pub(crate) fn smooth(
    kind: Smoother,
    a: &CsrMatrix,
    lm: &LevelMats,
    b: &[f64],
    x: &mut [f64],
    r: &mut [f64],
    d: &mut [f64],
    steps: usize,
    x_zero: bool,
) {
    if steps == 0 {
        if x_zero {
            ops::zero(x);
        }
        return;
    }
    let dinv = &lm.dinv[..];
    match kind {
        Smoother::Jacobi => {
            let omega = 4.0 / (3.0 * lm.rho);
            for k in 0..steps {
                if k == 0 && x_zero {
                    scaled(omega, dinv, b, x);
                } else {
                    a.residual(b, x, r);
                    add_scaled(omega, dinv, r, x);
                }
            }
        }
        Smoother::Chebyshev => {
            let lmax = lm.rho;
            let lmin = lmax / CHEBYSHEV_RATIO;
            let theta = 0.5 * (lmax + lmin);
            let delta = 0.5 * (lmax - lmin);
            let sigma = theta / delta;
            let mut rho = 1.0 / sigma;
            if x_zero {
                scaled(1.0 / theta, dinv, b, d);
                ops::zero(x);
            } else {
                a.residual(b, x, r);
                scaled(1.0 / theta, dinv, r, d);
            }
            for k in 0..steps {
                ops::axpy(1.0, d, x);
                if k + 1 == steps {
                    break;
                }
                a.residual(b, x, r);
                let rho_new = 1.0 / (2.0 * sigma - rho);
                let (c1, c2) = (rho_new * rho, 2.0 * rho_new / delta);
                let par = ops::par_len(dinv.len());
                ops::for_chunks(d, par, |s, dc| {
                    for (k, di) in dc.iter_mut().enumerate() {
                        *di = c1 * *di + c2 * dinv[s + k] * r[s + k];
                    }
                });
                rho = rho_new;
            }
        }
        Smoother::SymGaussSeidel => {
            if x_zero {
                ops::zero(x);
            }
            for _ in 0..steps {
                hybrid_gs(a, dinv, b, x, d, false);
                hybrid_gs(a, dinv, b, x, d, true);
            }
        }
    }
}

/// `x = ω D⁻¹ b`.
fn scaled(omega: f64, dinv: &[f64], b: &[f64], x: &mut [f64]) {
    let par = ops::par_len(dinv.len());
    ops::for_chunks(x, par, |s, xc| {
        for (k, xi) in xc.iter_mut().enumerate() {
            *xi = omega * dinv[s + k] * b[s + k];
        }
    });
}

/// `x += ω D⁻¹ r`.
fn add_scaled(omega: f64, dinv: &[f64], r: &[f64], x: &mut [f64]) {
    let par = ops::par_len(dinv.len());
    ops::for_chunks(x, par, |s, xc| {
        for (k, xi) in xc.iter_mut().enumerate() {
            *xi += omega * dinv[s + k] * r[s + k];
        }
    });
}

/// One hybrid Gauss–Seidel sweep (forward, or backward when `reverse`).
/// `old` receives a copy of x so that rows outside a chunk read frozen values.
fn hybrid_gs(a: &CsrMatrix, dinv: &[f64], b: &[f64], x: &mut [f64], old: &mut [f64], reverse: bool) {
    ops::copy(x, old);
    let old = &*old;
    let body = |c: usize, xc: &mut [f64]| {
        let s = c * ROW_CHUNK;
        let e = s + xc.len();
        let mut row = |k: usize| {
            let i = s + k;
            if dinv[i] == 0.0 {
                return;
            }
            let mut acc = b[i];
            for p in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col_idx[p] as usize;
                if j == i {
                    continue;
                }
                let xj = if j >= s && j < e { xc[j - s] } else { old[j] };
                acc -= a.values[p] * xj;
            }
            xc[k] = acc * dinv[i];
        };
        if reverse {
            (0..e - s).rev().for_each(&mut row);
        } else {
            (0..e - s).for_each(&mut row);
        }
    };
    // The chunks are part of the method (Jacobi coupling between them), so
    // they stay fixed; only the schedule depends on the size.
    if ops::par_nnz(a.nnz()) {
        x.par_chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, xc)| body(c, xc));
    } else {
        x.chunks_mut(ROW_CHUNK).enumerate().for_each(|(c, xc)| body(c, xc));
    }
}
