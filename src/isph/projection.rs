//! The exact projection: the pressure whose renormalised gradient removes the most kinetic
//! energy from u*, so that the pressure step never does positive work.
//!
//! With G the correction's gradient, (G p)_i = L_i Σ_j V (p_j − p_i) ∇W_ij (fluid j, walls
//! homogeneous under the hydrostatic split), the new velocity is uⁿ⁺¹ = u* − (dt/ρ) G p. The
//! approximate projection takes p from Shao & Lo's compact Laplacian, which is not Gᵀ G; the
//! difference leaves most of the divergence in place and lets the pressure feed energy in
//! (VALIDATION.md, "Energy"). Here p minimises ½ Σ m |uⁿ⁺¹|² subject to the divergence target,
//! that is, it solves the normal equations (Cummins & Rudman 1999, "exact projection")
//!
//!   Gᵀ_U G_U p_U = (ρ/dt) (Gᵀ_U u* + t_U + d_U) − Gᵀ_U G_D p_D,
//!
//! U the unknown (interior) particles, D the Dirichlet ones (surface, isolated), d the density
//! term's divergence target (dt times its PPE source) and t the moving walls' flux. −Gᵀ is a
//! discrete divergence, (Gᵀv)_k = −Σ_i V (w_i + w_k)·∇W_ki with w = Lᵀ v; the no-penetration
//! condition at static walls is the natural boundary condition of the minimisation. With
//! d = t = 0 the step is an orthogonal projection: KE(uⁿ⁺¹) = KE(u*) − (dt/ρ)² m |G p|² less
//! the surface's share. Solved matrix-free by CG preconditioned with one AMG V-cycle of the
//! Shao & Lo matrix (spectrally close for smooth modes), from the Shao & Lo solution.

use super::Solver;
use crate::linsolve::{ops, SolveInfo};
use crate::neighbours::NeighbourList;
use crate::particles::{Owner, Particles, SurfaceFlag};
use rayon::prelude::*;

/// Scratch of the exact projection (sized once, reused).
#[derive(Default)]
pub(crate) struct ExactWork {
    pfull: Vec<f64>,
    g: Vec<[f64; 2]>,
    w: Vec<[f64; 2]>,
    gt: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    q: Vec<f64>,
    /// Per fluid particle: the divergence target plus the walls' flux, (t + d).
    pub extra: Vec<f64>,
    /// Per fluid particle: the affine part of the gradient (walls' hydrostatic offsets).
    pub affine: Vec<[f64; 2]>,
}

/// The operator's pieces: pairs, renormalisation and flags. `symmetric`: the sum-form
/// gradient (G p)_i = (1/m0) [Σ_j V (p_i + p_j) ∇W_ij + Σ_w 2 V p_i ∇W_iw] (walls mirror p_i;
/// their hydrostatic offset is the affine part, kept apart), no L; else the renormalised
/// difference form over fluid pairs (walls homogeneous).
struct Ops<'a> {
    nl: &'a NeighbourList,
    lmat: &'a [[f64; 4]],
    flag: &'a [SurfaceFlag],
    nf: usize,
    v: f64,
    symmetric: bool,
    inv_m0: f64,
}

impl Ops<'_> {
    /// out_i = (G p)_i (its linear part), zero for isolated particles.
    fn grad(&self, p: &[f64], out: &mut [[f64; 2]]) {
        let (nf, v) = (self.nf, self.v);
        out[..nf].par_iter_mut().enumerate().for_each(|(i, o)| {
            if self.flag[i] == SurfaceFlag::Isolated {
                *o = [0.0, 0.0];
                return;
            }
            let mut s = [0.0, 0.0];
            for q in self.nl.of(i) {
                let j = q.j as usize;
                if j == i || (j >= nf && !self.symmetric) {
                    continue;
                }
                let g = q.grad();
                let dp = match (self.symmetric, j < nf) {
                    (false, _) => v * (p[j] - p[i]),
                    (true, true) => v * (p[i] + p[j]),
                    (true, false) => 2.0 * v * p[i],
                };
                s[0] += dp * g[0];
                s[1] += dp * g[1];
            }
            *o = if self.symmetric {
                [self.inv_m0 * s[0], self.inv_m0 * s[1]]
            } else {
                let l = self.lmat[i];
                [l[0] * s[0] + l[1] * s[1], l[2] * s[0] + l[3] * s[1]]
            };
        });
    }

    /// out_k = (Gᵀ v)_k: for the renormalised form −Σ_i V (w_i + w_k)·∇W_ki with w = Lᵀ v,
    /// for the sum form (1/m0) [−Σ_i V (v_i − v_k)·∇W_ki + 2 v_k·Σ_w V ∇W_kw] (v, w zero on
    /// isolated particles).
    fn grad_t(&self, vin: &[[f64; 2]], w: &mut [[f64; 2]], out: &mut [f64]) {
        let (nf, v) = (self.nf, self.v);
        w[..nf].par_iter_mut().enumerate().for_each(|(i, wi)| {
            let (l, x) = (self.lmat[i], vin[i]);
            *wi = match (self.flag[i], self.symmetric) {
                (SurfaceFlag::Isolated, _) => [0.0, 0.0],
                (_, true) => x,
                (_, false) => [l[0] * x[0] + l[2] * x[1], l[1] * x[0] + l[3] * x[1]],
            };
        });
        let w = &*w;
        out[..nf].par_iter_mut().enumerate().for_each(|(k, o)| {
            let mut s = 0.0;
            let wk = w[k];
            for q in self.nl.of(k) {
                let i = q.j as usize;
                if i == k {
                    continue;
                }
                let g = q.grad();
                if self.symmetric {
                    s += if i < nf {
                        (w[i][0] - wk[0]) * g[0] + (w[i][1] - wk[1]) * g[1]
                    } else {
                        -2.0 * (wk[0] * g[0] + wk[1] * g[1])
                    };
                } else if i < nf {
                    s += (w[i][0] + wk[0]) * g[0] + (w[i][1] + wk[1]) * g[1];
                }
            }
            *o = if self.symmetric { -self.inv_m0 * v * s } else { -v * s };
        });
    }
}

impl Solver {
    /// Whether the pressure comes from the exact projection (`modified.projection: Exact`).
    pub(crate) fn exact_projection_on(&self) -> bool {
        let m = &self.cfg.modified;
        self.cfg.scheme == crate::scene::Scheme::Modified
            && m.projection == crate::scene::Projection::Exact
            && (self.split() || m.gradient == crate::scene::PressureGradient::Symmetric)
    }

    fn exact_ops<'a>(&'a self, parts: &'a Particles) -> Ops<'a> {
        Ops {
            nl: &self.nl,
            lmat: &self.ws.lmat,
            flag: &parts.flag,
            nf: parts.nf,
            v: parts.volume(),
            symmetric: self.cfg.modified.gradient == crate::scene::PressureGradient::Symmetric,
            inv_m0: self.gradient_scale(),
        }
    }

    /// Per fluid particle, into `ExactWork`: `extra` = t_k + d_k, the moving walls' flux
    /// t_k = −2 Σ_w V (L_kᵀ v_w)·∇W_kw (renormalised; (1/m0) and no L for the sum form), which
    /// makes a fluid moving rigidly with a wall pressure-free (near a wall Gᵀ of a uniform
    /// field is the flux through it; static walls add nothing), and the density term's target
    /// d_k = dt·(its PPE source); and `affine`, the walls' hydrostatic offsets in the sum-form
    /// gradient, (1/m0) Σ_w V (P_w − P_k) ∇W_kw (zero for the renormalised form).
    pub(crate) fn exact_extra(&mut self, parts: &Particles, density_source: &[f64], dt: f64) {
        let nf = parts.nf;
        let v = parts.volume();
        let rho0 = parts.rho0;
        let symmetric = self.cfg.modified.gradient == crate::scene::PressureGradient::Symmetric;
        let inv_m0 = self.gradient_scale();
        let mut ex = std::mem::take(&mut self.ws.exact);
        ex.extra.resize(nf, 0.0);
        ex.affine.resize(nf, [0.0; 2]);
        let this = &*self;
        let (nl, lmat) = (&this.nl, &this.ws.lmat);
        let (vel, owner, wacc) = (&parts.vel, &parts.wall_owner, &parts.wall_acc);
        ex.extra.par_iter_mut().zip(ex.affine.par_iter_mut()).enumerate().for_each(|(k, (e, af))| {
            let l = if symmetric { [1.0, 0.0, 0.0, 1.0] } else { lmat[k] };
            let (mut t, mut a) = (0.0, [0.0, 0.0]);
            for q in nl.of(k) {
                let j = q.j as usize;
                if j < nf {
                    continue;
                }
                let g = q.grad();
                if symmetric {
                    let acc = this.solve_wall_offset_acc(wacc[j - nf]);
                    let off = -rho0 * (acc[0] * q.rx + acc[1] * q.ry);
                    a[0] += v * off * g[0];
                    a[1] += v * off * g[1];
                }
                if !matches!(owner[j - nf], Owner::Body(_)) {
                    continue;
                }
                let u = vel[j];
                let w = [l[0] * u[0] + l[2] * u[1], l[1] * u[0] + l[3] * u[1]];
                t += w[0] * g[0] + w[1] * g[1];
            }
            let scale = if symmetric { inv_m0 } else { 1.0 };
            *e = -2.0 * scale * v * t + dt * density_source[k];
            *af = [scale * a[0], scale * a[1]];
        });
        self.ws.exact = ex;
    }

    /// Replaces the Shao & Lo pressure (the warm start, already on `parts.p`, with the AMG
    /// hierarchy of `self.matrix` set up by its solve) by the exact projection's.
    pub(crate) fn solve_exact(&mut self, parts: &mut Particles, dt: f64) -> Result<SolveInfo, String> {
        let nf = parts.nf;
        let n = self.ws.unknown_of.len();
        if n == 0 {
            return Ok(SolveInfo { converged: true, ..Default::default() });
        }
        let t0 = std::time::Instant::now();
        let rho_dt = parts.rho0 / dt;
        let tol = self.cfg.modified.projection_tol;
        let max_iter = self.cfg.solve.max_iter.max(1);
        // Gravity enters uⁿ⁺¹ here unless the split has it in the hydrostatic part.
        let gadd = if self.cfg.modified.gravity_outside_ppe && !self.split() { self.cfg.gravity } else { [0.0; 2] };
        let mut exw = std::mem::take(&mut self.ws.exact);
        // x0: the Shao & Lo pressure, as its solve left it.
        let mut x = std::mem::take(&mut self.ws.x);
        let mut psolver = std::mem::take(&mut self.psolver);
        let ops_ = self.exact_ops(parts);
        let ws = &self.ws;
        let ex = &mut exw;
        for v in [&mut ex.pfull, &mut ex.gt] {
            v.resize(nf, 0.0);
        }
        for v in [&mut ex.g, &mut ex.w] {
            v.resize(nf, [0.0; 2]);
        }
        for v in [&mut ex.b, &mut ex.r, &mut ex.z, &mut ex.d, &mut ex.q] {
            v.resize(n, 0.0);
        }
        let (unknown, unknown_of) = (&ws.unknown, &ws.unknown_of);
        // b = Gᵀ((ρ/dt) u* + ρ g − a − G p_D) + (ρ/dt)(t + d) on the unknowns, a the affine part.
        let p = &parts.p;
        ex.pfull.par_iter_mut().enumerate().for_each(|(i, x)| *x = if unknown[i] == u32::MAX { p[i] } else { 0.0 });
        ops_.grad(&ex.pfull, &mut ex.g);
        let (us, rho0, af) = (&ws.u_star, parts.rho0, &ex.affine);
        ex.g.par_iter_mut().enumerate().for_each(|(i, g)| {
            *g = [
                rho_dt * us[i][0] + rho0 * gadd[0] - af[i][0] - g[0],
                rho_dt * us[i][1] + rho0 * gadd[1] - af[i][1] - g[1],
            ]
        });
        ops_.grad_t(&ex.g, &mut ex.w, &mut ex.gt);
        let (gt, extra) = (&ex.gt, &ex.extra);
        ex.b.par_iter_mut().enumerate().for_each(|(r, b)| {
            let i = unknown_of[r] as usize;
            *b = gt[i] + rho_dt * extra[i];
        });
        let apply = |x: &[f64], y: &mut [f64], ex: &mut ExactWork| {
            let pf = &mut ex.pfull;
            pf.par_iter_mut().enumerate().for_each(|(i, v)| {
                *v = if unknown[i] == u32::MAX { 0.0 } else { x[unknown[i] as usize] };
            });
            ops_.grad(&ex.pfull, &mut ex.g);
            ops_.grad_t(&ex.g, &mut ex.w, &mut ex.gt);
            let gt = &ex.gt;
            y.par_iter_mut().enumerate().for_each(|(r, y)| *y = gt[unknown_of[r] as usize]);
        };
        let bnorm = ops::norm2(&ex.b);
        let mut info = SolveInfo { converged: true, ..Default::default() };
        if bnorm > 0.0 {
            let mut r = std::mem::take(&mut ex.r);
            let mut z = std::mem::take(&mut ex.z);
            let mut d = std::mem::take(&mut ex.d);
            let mut q = std::mem::take(&mut ex.q);
            apply(&x, &mut q, ex);
            r.iter_mut().zip(ex.b.iter().zip(&q)).for_each(|(r, (b, q))| *r = b - q);
            let mut rel = ops::norm2(&r) / bnorm;
            let mut it = 0;
            if rel > tol {
                psolver.amg_vcycle(&self.matrix, &r, &mut z);
                let mut rz = ops::dot(&r, &z);
                d.copy_from_slice(&z);
                while it < max_iter {
                    it += 1;
                    apply(&d, &mut q, ex);
                    let dq = ops::dot(&d, &q);
                    if !(dq > 0.0 && rz > 0.0 && dq.is_finite()) {
                        break;
                    }
                    let alpha = rz / dq;
                    x.iter_mut().zip(&d).for_each(|(x, d)| *x += alpha * d);
                    r.iter_mut().zip(&q).for_each(|(r, q)| *r -= alpha * q);
                    rel = ops::norm2(&r) / bnorm;
                    if rel <= tol {
                        break;
                    }
                    psolver.amg_vcycle(&self.matrix, &r, &mut z);
                    let rz_new = ops::dot(&r, &z);
                    let beta = rz_new / rz;
                    rz = rz_new;
                    d.iter_mut().zip(&z).for_each(|(d, z)| *d = z + beta * *d);
                }
            }
            info = SolveInfo { iterations: it, relative_residual: rel, converged: rel <= tol, ..Default::default() };
            (ex.r, ex.z, ex.d, ex.q) = (r, z, d, q);
        }
        info.solve_s = t0.elapsed().as_secs_f64();
        self.ws.exact = exw;
        self.psolver = psolver;
        if !x.iter().all(|v| v.is_finite()) {
            self.ws.x = x;
            return Err(format!("exact projection: non-finite pressure after {} iterations", info.iterations));
        }
        if !info.converged {
            self.ws.x = x;
            return Err(format!(
                "exact projection did not converge in {} iterations (‖r‖/‖b‖ = {:.3e})",
                info.iterations, info.relative_residual
            ));
        }
        let unknown_of = &self.ws.unknown_of;
        for (r, &i) in unknown_of.iter().enumerate() {
            parts.p[i as usize] = x[r];
        }
        self.ws.x = x;
        Ok(info)
    }
}

#[cfg(test)]
mod tests {
    use super::Ops;
    use crate::kernel::{Kernel, KernelKind};
    use crate::neighbours::NeighbourList;
    use crate::particles::SurfaceFlag;

    /// A deterministic pseudo-random sequence in [−0.5, 0.5).
    fn noise(k: usize) -> f64 {
        let x = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5851_F42D_4C95_7F2D;
        let x = x ^ (x >> 29);
        (x.wrapping_mul(0xBF58_476D_1CE4_E5B9) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    /// Gᵀ is the transpose of G, in both forms, on a jittered block with surface and isolated
    /// particles, any L and walls: ⟨v, G p⟩ = ⟨Gᵀ v, p⟩ to round-off. The projection's energy statement (the
    /// pressure step is orthogonal) rests on this identity.
    #[test]
    fn the_divergence_is_the_transpose_of_the_gradient() {
        let dx = 0.02;
        let kernel = Kernel::new(KernelKind::CubicSpline, 1.3 * dx);
        let (nx, ny) = (12, 9);
        let mut pos = Vec::new();
        for a in 0..nx {
            for b in 0..ny {
                let k = pos.len();
                pos.push([(a as f64 + 0.3 * noise(2 * k)) * dx, (b as f64 + 0.3 * noise(2 * k + 1)) * dx]);
            }
        }
        let nf = pos.len();
        // A wall row below: it must change nothing (walls are homogeneous here).
        for a in 0..nx {
            pos.push([a as f64 * dx, -dx]);
        }
        let mut nl = NeighbourList::new();
        nl.build(&pos, nf, &kernel, None, None);
        let flag: Vec<SurfaceFlag> = (0..nf)
            .map(|i| match i % 11 {
                0 => SurfaceFlag::Surface,
                5 => SurfaceFlag::Isolated,
                _ => SurfaceFlag::Interior,
            })
            .collect();
        let lmat: Vec<[f64; 4]> =
            (0..nf).map(|i| [1.0 + 0.2 * noise(7 * i), 0.1 * noise(7 * i + 1), 0.1 * noise(7 * i + 2), 1.0]).collect();
        for symmetric in [false, true] {
            let ops = Ops { nl: &nl, lmat: &lmat, flag: &flag, nf, v: dx * dx, symmetric, inv_m0: 0.99 };
            let p: Vec<f64> = (0..nf).map(|i| 1e3 * noise(1000 + i)).collect();
            let v: Vec<[f64; 2]> = (0..nf).map(|i| [noise(3000 + 2 * i), noise(3001 + 2 * i)]).collect();
            let mut gp = vec![[0.0; 2]; nf];
            let mut w = vec![[0.0; 2]; nf];
            let mut gtv = vec![0.0; nf];
            ops.grad(&p, &mut gp);
            ops.grad_t(&v, &mut w, &mut gtv);
            let lhs: f64 = v.iter().zip(&gp).map(|(a, b)| a[0] * b[0] + a[1] * b[1]).sum();
            let rhs: f64 = gtv.iter().zip(&p).map(|(a, b)| a * b).sum();
            let scale: f64 = v.iter().zip(&gp).map(|(a, b)| (a[0] * b[0]).abs() + (a[1] * b[1]).abs()).sum();
            assert!(
                scale > 0.0 && (lhs - rhs).abs() <= 1e-12 * scale,
                "symmetric {symmetric}: ⟨v, Gp⟩ = {lhs}, ⟨Gᵀv, p⟩ = {rhs}"
            );
            // The sum form's divergence is exact for a uniform velocity away from walls.
            if symmetric {
                ops.grad_t(&vec![[0.3, -0.7]; nf], &mut w, &mut gtv);
                let far = (0..nf).filter(|&i| pos[i][1] > 3.0 * dx && flag[i] == SurfaceFlag::Interior);
                for i in far {
                    let iso =
                        nl.of(i).iter().any(|q| (q.j as usize) < nf && flag[q.j as usize] == SurfaceFlag::Isolated);
                    assert!(iso || gtv[i].abs() < 1e-9, "particle {i}: divergence {} of a uniform flow", gtv[i]);
                }
            }
        }
        let mut gp = vec![[0.0; 2]; nf];
        let ops = Ops { nl: &nl, lmat: &lmat, flag: &flag, nf, v: dx * dx, symmetric: false, inv_m0: 1.0 };
        // G is exact for a linear pressure where L is the true renormalisation; here, with
        // L = I, a constant pressure has no gradient at all.
        let ops_i = Ops { lmat: &vec![[1.0, 0.0, 0.0, 1.0]; nf], ..ops };
        ops_i.grad(&vec![5.0; nf], &mut gp);
        assert!(gp.iter().all(|g| g[0].abs() < 1e-9 && g[1].abs() < 1e-9));
    }
}
