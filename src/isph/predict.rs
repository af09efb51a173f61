//! Prediction: the viscous (and, in the paper's scheme, gravity) update u* = uⁿ + dt·a_visc.

use super::Solver;
use crate::particles::Particles;
use crate::rheology::viscosity;
use crate::scene::Rheology;
use rayon::prelude::*;

/// Cap on the no-slip image factor β = 1 + d_w/d_i. Morris et al. (1997) cap it at 1.5 for
/// stability near corners; the exact linear extrapolation needs up to 1 + (k + ½)/½ for the
/// k-th layer. With fluid particles kept ≥ dx/4 from walls, the uncapped value stays bounded.
pub(crate) const BETA_MAX: f64 = 11.0;

impl Solver {
    /// Shear-rate-dependent viscosity per particle, μ_i = μ(γ̇_i), γ̇ = sqrt(2 D:D) with
    /// D = (∇u + ∇uᵀ)/2 and ∇u_i = Σ_j V_j (u_j − u_i) ⊗ ∇W_ij. Newtonian fluids skip this.
    pub(crate) fn update_viscosity(&mut self, parts: &Particles) {
        let law = self.cfg.rheology.clone();
        let mu0 = self.cfg.mu;
        if law == Rheology::Newtonian {
            self.ws.mu.iter_mut().for_each(|m| *m = mu0);
            return;
        }
        let v = parts.volume();
        let nl = &self.nl;
        let vel = &parts.vel;
        self.ws.mu.par_iter_mut().enumerate().for_each(|(i, mu)| {
            let mut g = [0.0; 4];
            for p in nl.of(i) {
                let j = p.j as usize;
                let du = [vel[j][0] - vel[i][0], vel[j][1] - vel[i][1]];
                let gw = p.grad();
                g[0] += v * du[0] * gw[0];
                g[1] += v * du[0] * gw[1];
                g[2] += v * du[1] * gw[0];
                g[3] += v * du[1] * gw[1];
            }
            let dxy = 0.5 * (g[1] + g[2]);
            let gamma = (2.0 * (g[0] * g[0] + g[3] * g[3] + 2.0 * dxy * dxy)).sqrt();
            *mu = viscosity(&law, mu0, gamma);
        });
    }

    /// u*_i = u_i + dt·(b + Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) · (r_ij·∇W_ij)/(r_ij² + η²) · u_ij),
    /// the viscous term of Morris, Fox & Zhu (1997, eq. 10), η = 0.1h; `b` is gravity in the
    /// paper's scheme and zero in the modified one.
    ///
    /// At walls u_ij = β (u_i − v_w) with β = min(1.5, 1 + d_w/d_i), d the distances to the
    /// wall surface (Morris et al. 1997, §4): the no-slip image velocity of a fluid particle.
    pub(crate) fn predict(&mut self, parts: &Particles, dt: f64, body: [f64; 2]) {
        let nf = parts.nf;
        let v = parts.volume();
        let rho = parts.rho0;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let no_slip = self.cfg.modified.no_slip;
        let dx = self.cfg.dx;
        let nl = &self.nl;
        let mu = &self.ws.mu;
        let (vel, normal, depth) = (&parts.vel, &parts.wall_normal, &parts.wall_depth);
        self.ws.u_star.par_iter_mut().enumerate().for_each(|(i, us)| {
            let ui = vel[i];
            let mut a = [0.0, 0.0];
            for p in nl.of(i) {
                let j = p.j as usize;
                if j == i {
                    continue;
                }
                let r2 = p.r2();
                let f = (p.rx * p.rx + p.ry * p.ry) * p.fg / (r2 + eta2);
                let (du, muj) = if j < nf {
                    ([ui[0] - vel[j][0], ui[1] - vel[j][1]], mu[j])
                } else {
                    let w = j - nf;
                    let beta = if no_slip {
                        let n = normal[w];
                        let di = (p.rx * n[0] + p.ry * n[1] - depth[w]).max(0.25 * dx);
                        (1.0 + depth[w] / di).min(BETA_MAX)
                    } else {
                        1.0
                    };
                    ([beta * (ui[0] - vel[j][0]), beta * (ui[1] - vel[j][1])], mu[i])
                };
                let c = v * (mu[i] + muj) / rho * f;
                a[0] += c * du[0];
                a[1] += c * du[1];
            }
            *us = [ui[0] + dt * (a[0] + body[0]), ui[1] + dt * (a[1] + body[1])];
        });
    }
}
