//! Stages that only the paper's scheme uses: the intermediate density ρ*, its PPE source,
//! the symmetric pressure gradient and XSPH.

use super::Solver;
use crate::particles::Particles;
use crate::scene::RhoStar;
use rayon::prelude::*;

impl Solver {
    /// ρ*_i, either ρ0 + dt Σ_j m_j (u_i − u_j)·∇W_ij (continuity, the paper's step 3) or
    /// Σ_j m_j W_ij (summation, Shao & Lo 2003), at the positions x**; then the PPE source
    /// b_i = (ρ*_i − ρ0)/(ρ0 dt²) of ∇·(∇P/ρ*) = (ρ0 − ρ*)/(ρ0 dt²).
    pub(crate) fn paper_density_and_source(&mut self, parts: &Particles, dt: f64) {
        let nf = parts.nf;
        let m = parts.mass;
        let rho0 = parts.rho0;
        let mode = self.cfg.paper.rho_star;
        let nl = &self.nl;
        let vel = &parts.vel;
        let us = &self.ws.u_star;
        self.ws.rho_star.par_iter_mut().zip(self.ws.rhs.par_iter_mut()).enumerate().for_each(|(i, (rho, b))| {
            let mut s = 0.0;
            for p in nl.of(i) {
                let j = p.j as usize;
                match mode {
                    RhoStar::Summation => s += m * p.w,
                    RhoStar::Continuity => {
                        let uj = if j < nf { us[j] } else { vel[j] };
                        let g = p.grad();
                        s += m * ((us[i][0] - uj[0]) * g[0] + (us[i][1] - uj[1]) * g[1]);
                    }
                }
            }
            *rho = match mode {
                RhoStar::Summation => s,
                RhoStar::Continuity => rho0 + dt * s,
            };
            *b = (*rho - rho0) / (rho0 * dt * dt);
        });
    }

    /// u''' = −dt Σ_j m_j (P_i/ρ_i² + P_j/ρ_j²) ∇W_ij (walls mirror the pressure, P_w = P_i,
    /// the paper's homogeneous Neumann condition), uⁿ⁺¹ = u** + u''', then XSPH
    /// u_i ← u_i + ε Σ_j m_j/ρ̄_ij (u_j − u_i) W_ij (Monaghan 1989).
    pub(crate) fn correct_paper(&mut self, parts: &mut Particles, dt: f64) -> f64 {
        let nf = parts.nf;
        let m = parts.mass;
        let eps = self.cfg.paper.xsph;
        let nl = &self.nl;
        let ws = &mut self.ws;
        let (p, rho) = (&parts.p, &ws.rho_star);
        let us = &ws.u_star;
        ws.acc.par_iter_mut().enumerate().for_each(|(i, u)| {
            let mut s = [0.0, 0.0];
            for q in nl.of(i) {
                let j = q.j as usize;
                if j == i {
                    continue;
                }
                let (pj, rj) = if j < nf { (p[j], rho[j]) } else { (p[i], rho[i]) };
                let c = m * (p[i] / (rho[i] * rho[i]) + pj / (rj * rj));
                let g = q.grad();
                s[0] += c * g[0];
                s[1] += c * g[1];
            }
            *u = [us[i][0] - dt * s[0], us[i][1] - dt * s[1]];
        });
        let acc = &ws.acc;
        let vel0 = &ws.vel0;
        parts.vel[..nf]
            .par_iter_mut()
            .enumerate()
            .map(|(i, u)| {
                let mut s = [0.0, 0.0];
                if eps > 0.0 {
                    for q in nl.of(i) {
                        let j = q.j as usize;
                        if j < nf && j != i {
                            let c = 2.0 * m / (rho[i] + rho[j]) * q.w;
                            s[0] += c * (acc[j][0] - acc[i][0]);
                            s[1] += c * (acc[j][1] - acc[i][1]);
                        }
                    }
                }
                *u = [acc[i][0] + eps * s[0], acc[i][1] + eps * s[1]];
                let du = [u[0] - vel0[i][0], u[1] - vel0[i][1]];
                (du[0] * du[0] + du[1] * du[1]).sqrt() / dt
            })
            .reduce(|| 0.0, f64::max)
    }
}
