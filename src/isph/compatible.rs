//! A pressure gradient whose negative adjoint is the PPE source's divergence in the bulk of the
//! fluid, and a Galilean-invariant one (`modified.gradient: Compatible`); or that divergence
//! alone, with the renormalised gradient kept (`modified.divergence: Compatible`), which keeps
//! hydrostatics exact and needs no split.
//!
//! On bulk rows B (interior particles with no free-surface particle and no body in their
//! support) the gradient takes pair weights
//!
//!   (G P)_i = Σ_j V_j q_ij (P_j − P_i) + Σ_w V_w L_i ∇W_iw (P_w − P_i),
//!   q_ij = A_ij ∇W_ij + W_ij (λ_j − λ_i),   A_ij = ½ (L_i + L_j) (j ∈ B), L_i (j ∉ B),
//!
//! with L the renormalisation of Bonet & Lok (1999), the walls' pressure extrapolated from P_i
//! as for the renormalised gradient, and λ = 0 off B; the other rows keep the renormalised
//! gradient L_i Σ_j V_j (P_j − P_i) ∇W_ij. Between two bulk rows q_ij = −q_ji. The field λ
//! (a vector per particle) makes the weights of the bulk rows without boundary particles sum to
//! zero, Σ_j q_ij = 0: it solves the graph Laplacian
//!
//!   Σ_j W_ij (λ_i − λ_j) = Σ_j A_ij ∇W_ij   on those rows (λ = 0 elsewhere)
//!
//! by Jacobi-preconditioned conjugate gradients to 1e-2 (about 13 iterations a step on the bench
//! dam break, warm-started from the last step's λ, which checkpoints carry). The divergence of
//! a bulk row is the exact negative adjoint of G in the volume-weighted inner product,
//!
//!   (D u)_i = Σ_j V_j w_ij·u_j + V (Σ_j q_ij)·u_i,   w_ij = q_ij (j ∈ B), L_j ∇W_ij (j ∉ B),
//!
//! (isolated particles, which have no gradient row, left out of the w sum), so that the
//! projection's work there, −dt Σ V u*·G P = dt Σ V P D u*, goes only through what the PPE
//! leaves of D u*, where the renormalised gradient with the plain divergence leaves a
//! first-order term −dt Σ V u*·(G + Dᵀ) P of either sign. Where the row sums vanish, D is a
//! difference form and Galilean invariant: a disordered lattice in uniform motion reads no
//! divergence, which the adjoint of the renormalised gradient alone (`divergence: Adjoint`)
//! does not give, and Taylor–Green then loses a fifth of its amplitude. Next to a wall the row
//! sum is the walls' flux, and D carries the mirrored normal velocity. Rows next to the free
//! surface or a body keep the plain divergence.
//!
//! G is exact for a constant pressure everywhere, for a linear one only where L is uniform:
//! ½ (L_i + L_j) and λ perturb the bulk rows near walls and the surface, so a free-surface scene
//! takes it with the hydrostatic split (the gradient then acts on the dynamic pressure only).
//! The structure (Q = V G with Q + Qᵀ nonzero only on boundary rows) is that of
//! summation-by-parts operators (Hicken, Del Rey Fernández & Zingg 2016, SIAM J. Sci. Comput.
//! 38, A1935); here it is built from the renormalised kernel gradient and a graph-Laplacian
//! correction of its row sums, not from exactness conditions solved for.

use super::Solver;
use crate::linsolve::ops;
use crate::particles::{Particles, SurfaceFlag};
use rayon::prelude::*;

/// Relative residual at which the λ solve stops: what is left of the row sums, as a fraction
/// of the uncorrected ones. 1e-2 takes 13 iterations a step on the bench dam break against 71
/// at 1e-4, and Taylor–Green's amplitude moves by 0.1 % (VALIDATION.md).
const TOL: f64 = 1e-2;
/// Iteration cap of the λ solve; an unconverged λ leaves a small row-sum error, nothing more.
const MAX_ITER: usize = 300;

impl Solver {
    /// Whether the step needs the compatible weights: `gradient: Compatible`, or `divergence:
    /// Compatible` with the renormalised gradient.
    pub(crate) fn compatible_weights_on(&self) -> bool {
        let m = &self.cfg.modified;
        m.gradient == crate::scene::PressureGradient::Compatible
            || (m.divergence == crate::scene::Divergence::Compatible
                && m.gradient == crate::scene::PressureGradient::Renormalised)
    }

    /// λ of the last step, for a checkpoint.
    pub fn lambda(&self) -> &[[f64; 2]] {
        &self.ws.lambda
    }

    /// Puts a checkpoint's λ back (the next solve's first guess).
    pub fn restore_lambda(&mut self, lambda: Vec<[f64; 2]>) {
        self.ws.lambda = lambda;
    }

    /// Marks the bulk rows (`ws.bulk`) and solves for λ (`ws.lambda`), after `detect_surface`
    /// (L_i, flags, `near_surface`, `touches_body`).
    pub(crate) fn compatible_weights(&mut self, parts: &Particles) {
        let nf = parts.nf;
        let nl = &self.nl;
        let ws = &mut self.ws;
        let (flag, near, body) = (&parts.flag, &ws.near_surface, &ws.touches_body);
        ws.bulk.par_iter_mut().zip(ws.bulk_walls.par_iter_mut()).enumerate().for_each(|(i, (b, w))| {
            *b = flag[i] == SurfaceFlag::Interior && !near[i] && !body[i];
            *w = nl.of(i).iter().any(|p| p.j as usize >= nf);
        });
        let (bulk, walls, lmat) = (&ws.bulk, &ws.bulk_walls, &ws.lmat);
        let on = |i: usize| bulk[i] && !walls[i];
        // The system's rows, once a step, in one walk over the pairs with b, the Jacobi diagonal
        // and (Σ_j |∇W_ij|)², the scale of the row sums: each iteration then reads 16 bytes an
        // entry instead of walking the 40-byte pairs (most of the solve's time on the submarine
        // scene).
        ws.lam_offset.resize(nf + 1, 0);
        ws.lam_offset[0] = 0;
        for i in 0..nf {
            ws.lam_offset[i + 1] = ws.lam_offset[i] + if on(i) { nl.of(i).len() } else { 0 };
        }
        ws.lam_entries.resize(ws.lam_offset[nf], (0, 0.0));
        ws.lam_rows.resize(nf, LamRow::default());
        super::pressure::par_rows(&mut ws.lam_entries, &mut ws.lam_rows, &ws.lam_offset, |i, out, row| {
            *row = LamRow { count: 0, b: [0.0; 2], diag: 1.0, gross2: 0.0 };
            if !on(i) {
                return;
            }
            let li = lmat[i];
            let (mut k, mut s, mut dg, mut gross) = (0, [0.0; 2], 0.0, 0.0);
            for p in nl.of(i) {
                let j = p.j as usize;
                if j == i || j >= nf {
                    continue;
                }
                let q = a_grad(li, lmat[j], bulk[j], p.grad());
                s[0] += q[0];
                s[1] += q[1];
                dg += p.w;
                gross += p.fg.abs() * p.r2().sqrt();
                if on(j) {
                    out[k] = (j as u32, p.w);
                    k += 1;
                }
            }
            *row = LamRow { count: k as u32, b: s, diag: if dg > 0.0 { dg } else { 1.0 }, gross2: gross * gross };
        });
        // Element-wise passes over a vector this short stay on the calling thread: a fork costs
        // more than the pass (`ops::par_len`), and the solve makes several an iteration.
        let ew = if ops::par_len(2 * nf) { 1024 } else { nf.max(1) };
        let rows = &ws.lam_rows;
        // b and the diagonal as flat vectors, for the solve's deterministic dot products.
        ws.pair_b.par_iter_mut().zip(ws.pair_diag.par_iter_mut()).enumerate().with_min_len(ew).for_each(
            |(i, (b, d))| {
                (*b, *d) = (rows[i].b, rows[i].diag);
            },
        );
        // Summed in fixed chunks: a rayon sum's split depends on work stealing, and the run
        // would not be deterministic.
        let scale2 = ops::chunked_sum_ro(nf, |a, e| rows[a..e].iter().map(|r| r.gross2).sum());
        let (entries, rows, offset) = (&ws.lam_entries, &ws.lam_rows, &ws.lam_offset);
        let (b, diag) = (&ws.pair_b, &ws.pair_diag);
        // y_i = Σ_j W_ij (x_i − x_j) over the fluid neighbours, x = 0 off the constrained rows.
        let apply = |x: &[[f64; 2]], y: &mut [[f64; 2]]| {
            y.par_iter_mut().enumerate().with_min_len(256).for_each(|(i, yi)| {
                *yi = [0.0; 2];
                if !on(i) {
                    return;
                }
                let d = diag[i];
                let mut s = [d * x[i][0], d * x[i][1]];
                for &(j, w) in &entries[offset[i]..offset[i] + rows[i].count as usize] {
                    let xj = x[j as usize];
                    s[0] -= w * xj[0];
                    s[1] -= w * xj[1];
                }
                *yi = s;
            });
        };
        let dot = |a: &[[f64; 2]], b: &[[f64; 2]]| -> f64 { ops::dot(a.as_flattened(), b.as_flattened()) };
        let (lam, r, z, pdir, ap) = (&mut ws.lambda, &mut ws.pair_r, &mut ws.pair_z, &mut ws.pair_p, &mut ws.pair_ap);
        // Row sums at round-off (a lattice; a doubly periodic box, whose system is singular)
        // leave λ = 0.
        let scale = scale2.sqrt();
        let bnorm = dot(b, b).sqrt();
        lam.par_iter_mut().enumerate().with_min_len(ew).for_each(|(i, l)| {
            if !on(i) || bnorm <= 1e-10 * scale {
                *l = [0.0; 2];
            }
        });
        ws.lambda_iterations = 0;
        if bnorm <= 1e-10 * scale {
            return;
        }
        apply(lam, ap);
        r.par_iter_mut().zip(z.par_iter_mut()).enumerate().with_min_len(ew).for_each(|(i, (ri, zi))| {
            *ri = [b[i][0] - ap[i][0], b[i][1] - ap[i][1]];
            *zi = [ri[0] / diag[i], ri[1] / diag[i]];
        });
        pdir.copy_from_slice(z);
        let mut rz = dot(r, z);
        let mut it = 0;
        while it < MAX_ITER && dot(r, r).sqrt() > TOL * bnorm {
            apply(pdir, ap);
            let pap = dot(pdir, ap);
            if pap <= 0.0 {
                break;
            }
            let a = rz / pap;
            // λ += a p, r −= a Ap and z = D⁻¹ r in one pass.
            lam.par_iter_mut().zip(r.par_iter_mut()).zip(z.par_iter_mut()).enumerate().with_min_len(ew).for_each(
                |(i, ((l, ri), zi))| {
                    let (p, q) = (pdir[i], ap[i]);
                    l[0] += a * p[0];
                    l[1] += a * p[1];
                    ri[0] -= a * q[0];
                    ri[1] -= a * q[1];
                    *zi = [ri[0] / diag[i], ri[1] / diag[i]];
                },
            );
            let rz_new = dot(r, z);
            let beta = rz_new / rz;
            rz = rz_new;
            pdir.par_iter_mut().zip(z.par_iter()).with_min_len(ew).for_each(|(p, zi)| {
                p[0] = zi[0] + beta * p[0];
                p[1] = zi[1] + beta * p[1];
            });
            it += 1;
        }
        ws.lambda_iterations = it;
    }
}

/// One row of the λ system: its off-diagonal entries' count, b = Σ_j A_ij ∇W_ij, the Jacobi
/// diagonal Σ_j W_ij and (Σ_j |∇W_ij|)².
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct LamRow {
    pub count: u32,
    pub b: [f64; 2],
    pub diag: f64,
    pub gross2: f64,
}

/// A_ij ∇W_ij: ½ (L_i + L_j) g between two bulk rows, L_i g otherwise (L row-major).
#[inline]
pub(crate) fn a_grad(li: [f64; 4], lj: [f64; 4], j_bulk: bool, g: [f64; 2]) -> [f64; 2] {
    let l = if j_bulk {
        [0.5 * (li[0] + lj[0]), 0.5 * (li[1] + lj[1]), 0.5 * (li[2] + lj[2]), 0.5 * (li[3] + lj[3])]
    } else {
        li
    };
    [l[0] * g[0] + l[1] * g[1], l[2] * g[0] + l[3] * g[1]]
}

/// The weight q_ij of a bulk row i: A_ij ∇W_ij + W_ij (λ_j − λ_i).
#[inline]
pub(crate) fn pair_weight(
    li: [f64; 4],
    lj: [f64; 4],
    j_bulk: bool,
    g: [f64; 2],
    w: f64,
    lam_i: [f64; 2],
    lam_j: [f64; 2],
) -> [f64; 2] {
    let q = a_grad(li, lj, j_bulk, g);
    [q[0] + w * (lam_j[0] - lam_i[0]), q[1] + w * (lam_j[1] - lam_i[1])]
}

/// L g (row-major L).
#[inline]
pub(crate) fn l_grad(l: [f64; 4], g: [f64; 2]) -> [f64; 2] {
    [l[0] * g[0] + l[1] * g[1], l[2] * g[0] + l[3] * g[1]]
}

#[cfg(test)]
mod tests {
    use super::pair_weight;

    #[test]
    fn bulk_pair_weights_are_antisymmetric() {
        let (li, lj) = ([1.1, 0.2, -0.1, 0.9], [0.95, -0.05, 0.3, 1.2]);
        let g = [0.7, -1.3];
        let (a, b) = ([0.2, -0.4], [-0.6, 0.1]);
        let q = pair_weight(li, lj, true, g, 2.5, a, b);
        let r = pair_weight(lj, li, true, [-g[0], -g[1]], 2.5, b, a);
        assert!((q[0] + r[0]).abs() < 1e-15 && (q[1] + r[1]).abs() < 1e-15, "{q:?} {r:?}");
    }
}
