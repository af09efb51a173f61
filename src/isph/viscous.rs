//! Non-Newtonian viscosity: the shear rate from the SPH velocity gradient, the effective
//! viscosity per particle, the viscous time-step limit it sets, and a backward-Euler
//! (implicit) viscous step for yield-stress fluids whose capped viscosity would make the
//! explicit limit impractically small.

use super::predict::BETA_MAX;
use super::{Solver, StepError};
use crate::linsolve::{CsrMatrix, Method, Preconditioner, PressureSolver, SolveParams};
use crate::particles::Particles;
use crate::rheology::viscosity;
use crate::scene::{PairMean, Rheology, Scheme};
use rayon::prelude::*;

/// What the rheology did over a run, for `summary.json`.
#[derive(Clone, Debug, Default)]
pub struct RheologyStats {
    /// Per-particle shear-rate evaluations (0 for a Newtonian fluid: it never computes one).
    pub strain_rate_evaluations: u64,
    /// Smallest and largest effective viscosity (Pa·s) of any fluid particle at any step.
    pub mu_min: f64,
    pub mu_max: f64,
    /// Σ μ_i over particles and steps, and the number of terms (for the mean).
    pub mu_sum: f64,
    pub mu_samples: u64,
    /// Largest μ_i of the latest step: the viscous time-step limit uses it.
    pub mu_step_max: f64,
    pub implicit_solves: u64,
    pub implicit_iterations: u64,
}

/// Scratch of the implicit viscous step, kept between steps.
#[derive(Default)]
pub(crate) struct ViscousWork {
    pub matrix: CsrMatrix,
    pub b: Vec<f64>,
    pub x: Vec<f64>,
    pub solver: PressureSolver,
    /// γ̇_i of the last step (1/s).
    pub gamma: Vec<f64>,
}

/// μ_i + μ_j for Newtonian fluids (bit for bit the Morris form), 2 × the chosen mean otherwise.
#[inline]
pub(crate) fn pair_sum(mi: f64, mj: f64, harmonic: bool) -> f64 {
    if harmonic {
        let s = mi + mj;
        if s > 0.0 {
            4.0 * mi * mj / s
        } else {
            0.0
        }
    } else {
        mi + mj
    }
}

/// The no-slip image factor β = min(β_max, 1 + d_w/d_i) of Morris et al. (1997, §4): the
/// image velocity of fluid particle i at wall particle w is v_w − (d_w/d_i)(u_i − v_w), so
/// that u_i − u_w = β (u_i − v_w).
#[inline]
pub(crate) fn wall_beta(rx: f64, ry: f64, normal: [f64; 2], depth: f64, dx: f64, no_slip: bool) -> f64 {
    if no_slip {
        let di = (rx * normal[0] + ry * normal[1] - depth).max(0.25 * dx);
        (1.0 + depth / di).min(BETA_MAX)
    } else {
        1.0
    }
}

impl Solver {
    /// Whether the pair viscosity is the harmonic mean (non-Newtonian laws with
    /// `fluid.pair_mean: Harmonic`); Newtonian fluids keep μ_i + μ_j.
    pub(crate) fn harmonic_pairs(&self) -> bool {
        self.cfg.rheology != Rheology::Newtonian && self.cfg.pair_mean == PairMean::Harmonic
    }

    /// Effective viscosity per particle, μ_i = μ(γ̇_i) with γ̇ = sqrt(2 D:D),
    /// D = (∇u + ∇uᵀ)/2, from the renormalised gradient (Bonet & Lok 1999)
    /// ∇u_i = [Σ_j V_j (u_j − u_i) ⊗ ∇W_ij] L_iᵀ, L_i = M_i^{−T}, M_i = Σ_j V_j (r_j − r_i) ⊗ ∇W_ij,
    /// computed here at this step's positions, walls included. A wall particle carries the
    /// no-slip image velocity of Morris et al. (1997), u_j − u_i = −β (u_i − v_w), so a shear
    /// flow next to a wall has its exact gradient there. Newtonian fluids skip all of this:
    /// μ_i = μ and no shear rate is evaluated.
    pub(crate) fn update_viscosity(&mut self, parts: &Particles) {
        let law = self.cfg.rheology.clone();
        let mu0 = self.cfg.mu;
        if law == Rheology::Newtonian {
            self.ws.mu.iter_mut().for_each(|m| *m = mu0);
            return;
        }
        let nf = parts.nf;
        let v = parts.volume();
        let (dx, no_slip) = (self.cfg.dx, self.cfg.modified.no_slip);
        let nl = &self.nl;
        let (vel, normal, depth) = (&parts.vel, &parts.wall_normal, &parts.wall_depth);
        self.ws.visc.gamma.resize(nf, 0.0);
        self.ws.mu.par_iter_mut().zip(self.ws.visc.gamma.par_iter_mut()).enumerate().for_each(|(i, (mu, gd))| {
            let (mut s, mut m) = ([0.0; 4], [0.0; 4]);
            for p in nl.of(i) {
                let j = p.j as usize;
                if j == i {
                    continue;
                }
                let du = if j < nf {
                    [vel[j][0] - vel[i][0], vel[j][1] - vel[i][1]]
                } else {
                    let w = j - nf;
                    let beta = wall_beta(p.rx, p.ry, normal[w], depth[w], dx, no_slip);
                    [-beta * (vel[i][0] - vel[j][0]), -beta * (vel[i][1] - vel[j][1])]
                };
                let g = p.grad();
                // s[2k + b] = Σ V (u_k,j − u_k,i) ∂_b W; r_j − r_i = −r_ij.
                s[0] += v * du[0] * g[0];
                s[1] += v * du[0] * g[1];
                s[2] += v * du[1] * g[0];
                s[3] += v * du[1] * g[1];
                m[0] -= v * p.rx * g[0];
                m[1] -= v * p.rx * g[1];
                m[2] -= v * p.ry * g[0];
                m[3] -= v * p.ry * g[1];
            }
            let det = m[0] * m[3] - m[1] * m[2];
            let l = if det > 0.1 { [m[3] / det, -m[2] / det, -m[1] / det, m[0] / det] } else { [1.0, 0.0, 0.0, 1.0] };
            // ∇u_k = L s_k.
            let gx = [l[0] * s[0] + l[1] * s[1], l[2] * s[0] + l[3] * s[1]];
            let gy = [l[0] * s[2] + l[1] * s[3], l[2] * s[2] + l[3] * s[3]];
            let dxy = 0.5 * (gx[1] + gy[0]);
            let gamma = (2.0 * (gx[0] * gx[0] + gy[1] * gy[1] + 2.0 * dxy * dxy)).sqrt();
            *mu = viscosity(&law, mu0, gamma);
            *gd = gamma;
        });
        // In order, so that the mean is the same whatever the thread schedule.
        let st = &mut self.rheology;
        let (mut lo, mut hi, mut sum) = (f64::INFINITY, 0.0f64, 0.0);
        for &m in &self.ws.mu[..nf] {
            lo = lo.min(m);
            hi = hi.max(m);
            sum += m;
        }
        if st.mu_samples == 0 {
            st.mu_min = lo;
        }
        st.mu_min = st.mu_min.min(lo);
        st.mu_max = st.mu_max.max(hi);
        st.mu_sum += sum;
        st.mu_samples += nf as u64;
        st.mu_step_max = hi;
        st.strain_rate_evaluations += nf as u64;
    }

    /// The viscous limit of this step for a non-Newtonian fluid solved explicitly:
    /// `time.viscous`·h²/ν with ν = max_i μ_i/ρ of this step's viscosity field (the one the
    /// explicit update uses, so the limit is exact, not lagged); the paper's 0.1·dx²/ν in its
    /// scheme. None for Newtonian fluids (`choose_dt` has their limit) and implicit steps.
    pub(crate) fn viscous_dt(&self) -> Option<f64> {
        let c = &self.cfg;
        if c.rheology == Rheology::Newtonian || c.implicit_viscosity {
            return None;
        }
        let nu = self.rheology.mu_step_max / c.rho0;
        let dt = match c.scheme {
            Scheme::Modified => c.time.viscous * c.kernel.h * c.kernel.h / nu,
            Scheme::Paper => 0.1 * c.dx * c.dx / nu,
        };
        (dt.is_finite() && dt > 0.0).then_some(dt)
    }

    /// The effective viscosity field of the last step (fluid particles, Pa·s), for frames;
    /// None for a Newtonian fluid.
    pub fn viscosity_field(&self) -> Option<&[f64]> {
        (self.cfg.rheology != Rheology::Newtonian).then_some(&self.ws.mu[..])
    }

    /// The shear rate γ̇_i (1/s) of the last step's fluid particles; None for a Newtonian
    /// fluid, which never computes it.
    pub fn shear_rate_field(&self) -> Option<&[f64]> {
        (self.cfg.rheology != Rheology::Newtonian).then_some(&self.ws.visc.gamma[..])
    }

    /// The predictor of an implicit step leaves viscosity out: u* = uⁿ + dt·b.
    pub(crate) fn predict_inviscid(&mut self, parts: &Particles, dt: f64, body: [f64; 2]) {
        let vel = &parts.vel;
        self.ws.u_star.par_iter_mut().enumerate().for_each(|(i, us)| {
            *us = [vel[i][0] + dt * body[0], vel[i][1] + dt * body[1]];
        });
    }

    /// Backward-Euler viscous step after the pressure correction (viscosity split last):
    /// (I − dt·A) uⁿ⁺¹ = u^p, u^p the projected velocity, A the Morris viscous operator of
    /// [`Solver::predict`] with this step's μ_i (one Picard linearisation: μ from uⁿ) and the
    /// no-slip wall images. Split last, the steady state is exact whatever dt: at steady
    /// state A u = −(g − ∇P/ρ), the balance of the exact equations; and fluid at rest stays at
    /// rest, since u^p = 0 there. (Solving before the projection, on uⁿ, would let the no-slip
    /// wall resist the dt·g that the correction adds afterwards: the steady channel profile
    /// is then wrong by O(dt ν/h²).) Returns the largest |uⁿ⁺¹ − uⁿ|/dt, for the force limit,
    /// and sets `parts.acc`.
    ///
    /// The system is symmetric positive definite (an M-matrix plus I): the x and y components
    /// share it, solved as one block-diagonal system by CG with the AMG preconditioner to
    /// ‖r‖/‖b‖ ≤ 1e-8.
    pub(crate) fn viscous_implicit(&mut self, parts: &mut Particles, dt: f64) -> Result<f64, StepError> {
        let nf = parts.nf;
        let v = parts.volume();
        let rho = parts.rho0;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let (dx, no_slip) = (self.cfg.dx, self.cfg.modified.no_slip);
        let harmonic = self.harmonic_pairs();
        let ws = &mut self.ws;
        let vw = &mut ws.visc;
        let (mu, nl) = (&ws.mu, &self.nl);
        let (vel, normal, depth) = (&parts.vel, &parts.wall_normal, &parts.wall_depth);
        let a = &mut vw.matrix;
        a.clear();
        a.nrows = 2 * nf;
        vw.b.clear();
        vw.b.resize(2 * nf, 0.0);
        // Rows of the x block; the y block repeats them shifted by nf.
        for i in 0..nf {
            let diag_at = a.values.len();
            a.col_idx.push(i as u32);
            a.values.push(1.0);
            let (mut diag, mut wall) = (1.0, [0.0, 0.0]);
            for p in nl.of(i) {
                let j = p.j as usize;
                if j == i {
                    continue;
                }
                let f = p.r2() * p.fg / (p.r2() + eta2);
                if j < nf {
                    let w = -dt * v * pair_sum(mu[i], mu[j], harmonic) / rho * f;
                    diag += w;
                    a.col_idx.push(j as u32);
                    a.values.push(-w);
                } else {
                    let k = j - nf;
                    let beta = wall_beta(p.rx, p.ry, normal[k], depth[k], dx, no_slip);
                    let w = -dt * v * pair_sum(mu[i], mu[i], harmonic) / rho * f * beta;
                    diag += w;
                    wall[0] += w * vel[j][0];
                    wall[1] += w * vel[j][1];
                }
            }
            a.values[diag_at] = diag;
            a.row_ptr.push(a.values.len());
            vw.b[i] = vel[i][0] + wall[0];
            vw.b[nf + i] = vel[i][1] + wall[1];
        }
        let half = a.values.len();
        for i in 0..nf {
            let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
            for k in s..e {
                a.col_idx.push(a.col_idx[k] + nf as u32);
                a.values.push(a.values[k]);
            }
            a.row_ptr.push(half + e);
        }
        vw.x.clear();
        vw.x.extend_from_slice(&vw.b);
        let params = SolveParams {
            tol: 1e-8,
            max_iter: 2000,
            method: Method::Cg,
            preconditioner: Preconditioner::Amg,
            ..self.cfg.solve.clone()
        };
        let info = vw
            .solver
            .solve(a, &vw.b, &mut vw.x, &params)
            .map_err(|e| StepError::Viscous { t: 0.0, what: e.to_string() })?;
        self.rheology.implicit_solves += 1;
        self.rheology.implicit_iterations += info.iterations as u64;
        let (x, vel0) = (&vw.x, &ws.vel0);
        let acc_max = parts.vel[..nf]
            .par_iter_mut()
            .zip(parts.acc.par_iter_mut())
            .enumerate()
            .map(|(i, (u, acc))| {
                *u = [x[i], x[nf + i]];
                let du = [u[0] - vel0[i][0], u[1] - vel0[i][1]];
                *acc = [du[0] / dt, du[1] / dt];
                (du[0] * du[0] + du[1] * du[1]).sqrt() / dt
            })
            .reduce(|| 0.0, f64::max);
        Ok(acc_max)
    }
}
