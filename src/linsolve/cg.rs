//! Krylov solvers: preconditioned conjugate gradients and right-preconditioned
//! BiCGSTAB.
//!
//! * PCG follows Saad, *Iterative Methods for Sparse Linear Systems* (2nd ed.),
//!   Alg. 9.1. It needs A symmetric positive (semi-)definite and M symmetric
//!   positive definite. On a *consistent* singular system (b ⟂ null(A), e.g. a
//!   closed periodic box without a pinned row) every iterate stays in
//!   x₀ + range(A) and CG converges to a solution; on an inconsistent one the
//!   residual stalls and the iterate drifts along the null space — pin a row.
//! * BiCGSTAB follows Saad Alg. 7.7 (van der Vorst 1992) with right
//!   preconditioning, so the recursive residual is the true, unpreconditioned
//!   one and the same ‖r‖/‖b‖ stopping test applies to both methods.
//!
//! Both stop on the recursive residual, then recompute `b − A x` explicitly;
//! if round-off has made the two drift apart, they restart from the true
//! residual instead of declaring a convergence that did not happen.

use super::csr::CsrMatrix;
use super::ops::{self, chunked_sum, ensure_len, for_chunks, par_len};
use super::SolveError;

/// A preconditioner `z ≈ A⁻¹ r`. `&mut self` lets implementations use their
/// own scratch buffers (the AMG V-cycle) without interior mutability.
pub trait Precond {
    fn apply(&mut self, r: &[f64], z: &mut [f64]);
    /// `z = M⁻¹ r` and returns `rᵀz`; overridden where the two fuse.
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        self.apply(r, z);
        ops::dot(r, z)
    }
}

/// Diagonal (Jacobi) preconditioner `z = D⁻¹ r`, given `D⁻¹`.
pub struct JacobiPrecond<'a> {
    pub inv_diag: &'a [f64],
}

impl Precond for JacobiPrecond<'_> {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        ops::diag_scale_dot(self.inv_diag, r, z);
    }
    fn apply_dot(&mut self, r: &[f64], z: &mut [f64]) -> f64 {
        ops::diag_scale_dot(self.inv_diag, r, z)
    }
}

/// `D⁻¹` with non-positive / non-finite diagonals mapped to 0, so a broken
/// row degrades the preconditioner instead of poisoning it with inf/NaN.
pub(crate) fn inverse_diagonal(a: &CsrMatrix, out: &mut Vec<f64>) {
    ensure_len(out, a.nrows);
    a.diagonal(out);
    for_chunks(out, par_len(a.nrows), |_, c| {
        for d in c {
            *d = if *d > 0.0 && d.is_finite() { 1.0 / *d } else { 0.0 };
        }
    });
}

/// Scratch vectors for the Krylov methods (kept between solves).
#[derive(Default, Debug, Clone)]
pub(crate) struct KrylovWork {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    rhat: Vec<f64>,
    phat: Vec<f64>,
    shat: Vec<f64>,
    t: Vec<f64>,
}

/// What a Krylov run ended with; `rel` is always the *true* residual.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Outcome {
    pub iterations: usize,
    pub rel: f64,
    pub converged: bool,
}

fn true_rel(a: &CsrMatrix, b: &[f64], x: &[f64], r: &mut [f64], bnorm: f64) -> Result<f64, f64> {
    let rel = a.residual(b, x, r).sqrt() / bnorm;
    if rel.is_finite() {
        Ok(rel)
    } else {
        Err(rel)
    }
}

/// Preconditioned CG (Saad Alg. 9.1). `x` is the initial guess on entry.
pub(crate) fn pcg(
    a: &CsrMatrix,
    b: &[f64],
    x: &mut [f64],
    m: &mut dyn Precond,
    tol: f64,
    max_iter: usize,
    w: &mut KrylovWork,
) -> Result<Outcome, SolveError> {
    let n = a.nrows;
    for v in [&mut w.r, &mut w.z, &mut w.p, &mut w.q] {
        ensure_len(v, n);
    }
    let (r, z, p, q) = (&mut w.r[..n], &mut w.z[..n], &mut w.p[..n], &mut w.q[..n]);
    let bnorm = ops::norm2(b);
    let nf = |iterations| SolveError::NotFinite { iterations };
    let mut rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(0))?;
    if rel <= tol {
        return Ok(Outcome { iterations: 0, rel, converged: true });
    }
    let mut rz = m.apply_dot(r, z);
    ops::copy(z, p);
    for it in 1..=max_iter {
        let pq = a.spmv_dot(p, q);
        if !pq.is_finite() || !rz.is_finite() {
            return Err(nf(it));
        }
        if pq <= 0.0 || rz <= 0.0 {
            // p ∈ null(A) or M not SPD: no further progress is possible.
            rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(it))?;
            if rel <= tol {
                return Ok(Outcome { iterations: it - 1, rel, converged: true });
            }
            return Err(SolveError::Breakdown { iterations: it - 1, relative_residual: rel });
        }
        let alpha = rz / pq;
        let rr = ops::cg_update(alpha, p, q, x, r);
        if !rr.is_finite() {
            return Err(nf(it));
        }
        if rr.sqrt() / bnorm <= tol || it == max_iter {
            rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(it))?;
            if rel <= tol {
                return Ok(Outcome { iterations: it, rel, converged: true });
            }
            if it == max_iter {
                break;
            }
            // Recursive residual drifted from the true one: restart from it.
            rz = m.apply_dot(r, z);
            ops::copy(z, p);
            continue;
        }
        let rz_new = m.apply_dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        ops::xpby(z, beta, p);
    }
    Ok(Outcome { iterations: max_iter, rel, converged: false })
}

/// Right-preconditioned BiCGSTAB (Saad Alg. 7.7). `x` is the initial guess.
/// One iteration costs two products with A and two preconditioner calls.
pub(crate) fn bicgstab(
    a: &CsrMatrix,
    b: &[f64],
    x: &mut [f64],
    m: &mut dyn Precond,
    tol: f64,
    max_iter: usize,
    w: &mut KrylovWork,
) -> Result<Outcome, SolveError> {
    let n = a.nrows;
    for v in [&mut w.r, &mut w.z, &mut w.p, &mut w.q, &mut w.rhat, &mut w.phat, &mut w.shat, &mut w.t] {
        ensure_len(v, n);
    }
    // z holds v = A p̂; q is unused here.
    let (r, v, p, rhat) = (&mut w.r[..n], &mut w.z[..n], &mut w.p[..n], &mut w.rhat[..n]);
    let (phat, shat, t) = (&mut w.phat[..n], &mut w.shat[..n], &mut w.t[..n]);
    let bnorm = ops::norm2(b);
    let nf = |iterations| SolveError::NotFinite { iterations };
    let mut rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(0))?;
    if rel <= tol {
        return Ok(Outcome { iterations: 0, rel, converged: true });
    }
    let mut restart = true;
    let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
    for it in 1..=max_iter {
        if restart {
            // Fresh shadow residual: also the cure for a (near-)breakdown.
            ops::copy(r, rhat);
            ops::zero(p);
            ops::zero(v);
            rho_old = 1.0;
            alpha = 1.0;
            omega = 1.0;
            restart = false;
        }
        let rho = ops::dot(rhat, r);
        if !rho.is_finite() {
            return Err(nf(it));
        }
        let beta = (rho / rho_old) * (alpha / omega);
        update_p(r, beta, omega, v, p);
        m.apply(p, phat);
        let rv = {
            a.spmv(phat, v);
            ops::dot(rhat, v)
        };
        if rv == 0.0 || !rv.is_finite() {
            if !rv.is_finite() {
                return Err(nf(it));
            }
            restart = true;
            continue;
        }
        alpha = rho / rv;
        // r ← s = r − α v
        let ss = axpy_norm(-alpha, v, r);
        if !ss.is_finite() {
            return Err(nf(it));
        }
        if ss.sqrt() / bnorm <= tol {
            ops::axpy(alpha, phat, x);
        } else {
            m.apply(r, shat);
            a.spmv(shat, t);
            let ts = ops::dot(t, r);
            let tt = ops::dot(t, t);
            omega = if tt > 0.0 { ts / tt } else { 0.0 };
            ops::axpy(alpha, phat, x);
            ops::axpy(omega, shat, x);
            let rr = axpy_norm(-omega, t, r);
            if !rr.is_finite() || !omega.is_finite() {
                return Err(nf(it));
            }
            if omega == 0.0 {
                restart = true;
            }
            rho_old = rho;
            if rr.sqrt() / bnorm > tol && it < max_iter {
                continue;
            }
        }
        rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(it))?;
        if rel <= tol {
            return Ok(Outcome { iterations: it, rel, converged: true });
        }
        restart = true;
    }
    rel = true_rel(a, b, x, r, bnorm).map_err(|_| nf(max_iter))?;
    Ok(Outcome { iterations: max_iter, rel, converged: rel <= tol })
}

/// `p = r + β (p − ω v)`.
fn update_p(r: &[f64], beta: f64, omega: f64, v: &[f64], p: &mut [f64]) {
    let par = par_len(p.len());
    for_chunks(p, par, |s, pc| {
        for (k, pi) in pc.iter_mut().enumerate() {
            *pi = r[s + k] + beta * (*pi - omega * v[s + k]);
        }
    });
}

/// `y += a x`, returns ‖y‖₂².
fn axpy_norm(a: f64, x: &[f64], y: &mut [f64]) -> f64 {
    chunked_sum(y.len(), y, |s, yc| {
        let mut acc = 0.0;
        for (k, yi) in yc.iter_mut().enumerate() {
            *yi += a * x[s + k];
            acc += *yi * *yi;
        }
        acc
    })
}
