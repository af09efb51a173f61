//! Prediction: the viscous (and, in the paper's scheme, gravity) update u* = uⁿ + dt·a_visc.

use super::viscous::{pair_sum, wall_beta};
use super::Solver;
use crate::particles::Particles;
use rayon::prelude::*;

/// Cap on the no-slip image factor β = 1 + d_w/d_i. Morris et al. (1997) cap it at 1.5 for
/// stability near corners; the exact linear extrapolation needs up to 1 + (k + ½)/½ for the
/// k-th layer. With fluid particles kept ≥ dx/4 from walls, the uncapped value stays bounded.
pub(crate) const BETA_MAX: f64 = 11.0;

impl Solver {
    /// u*_i = u_i + dt·(b + Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) · (r_ij·∇W_ij)/(r_ij² + η²) · u_ij),
    /// the viscous term of Morris, Fox & Zhu (1997, eq. 10), η = 0.1h; `b` is gravity in the
    /// paper's scheme and zero in the modified one. For non-Newtonian laws μ_i + μ_j becomes
    /// 2μ_ij, μ_ij the pair mean of `fluid.pair_mean` (harmonic by default; `isph::viscous`).
    ///
    /// At walls u_ij = β (u_i − v_w) with β = min(β_max, 1 + d_w/d_i), d the distances to the
    /// wall surface (Morris et al. 1997, §4; [`BETA_MAX`], `viscous::wall_beta`): the no-slip
    /// image velocity of a fluid particle.
    pub(crate) fn predict(&mut self, parts: &Particles, dt: f64, body: [f64; 2]) {
        let nf = parts.nf;
        let v = parts.volume();
        let rho = parts.rho0;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let no_slip = self.cfg.modified.no_slip;
        let dx = self.cfg.dx;
        let nl = &self.nl;
        let mu = &self.ws.mu;
        let harmonic = self.harmonic_pairs();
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
                    let beta = wall_beta(p.rx, p.ry, normal[w], depth[w], dx, no_slip);
                    ([beta * (ui[0] - vel[j][0]), beta * (ui[1] - vel[j][1])], mu[i])
                };
                let c = v * pair_sum(mu[i], muj, harmonic) / rho * f;
                a[0] += c * du[0];
                a[1] += c * du[1];
            }
            *us = [ui[0] + dt * (a[0] + body[0]), ui[1] + dt * (a[1] + body[1])];
        });
    }
}
