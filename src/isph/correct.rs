//! The PPE source, the pressure correction and the fluid forces on bodies.

use super::viscous::wall_beta;
use super::{BodyLoad, Solver};
use crate::particles::{Owner, Particles, SurfaceFlag};
use rayon::prelude::*;

/// The density term's coefficient for a step of `dt`: α·min(1, dt/dt_ref), or α when
/// dt_ref = 0; squared ratio, α·min(1, dt/dt_ref)², when the incoming divergence is relaxed
/// (`relaxed`, `modified.divergence_relaxation` > 0). The term α(ρ0 − ρ)/(ρ0 dt²) removes the
/// fraction α of the density error per step, so with a fixed α its pressure grows as 1/dt²
/// and the impulse it gives a body as 1/dt: halving dt doubles the kick. Scaled by dt/dt_ref
/// its impulse per step no longer grows, but its pressure still does (as 1/dt): the velocity
/// it gives was taken back by the next step's divergence, fed back at 1/dt. With that
/// feedback relaxed over a fixed time, the velocity stays, and the term must be a force: with
/// (dt/dt_ref)² its pressure, α(ρ0 − ρ)/(ρ0 dt_ref²), does not depend on the step, and the
/// density error is an oscillator of period ~2π dt_ref/√α damped by the divergence's
/// relaxation, whatever dt is. At dt ≥ dt_ref nothing changes.
pub(crate) fn density_coefficient(alpha: f64, dt_ref: f64, dt: f64, relaxed: bool) -> f64 {
    if dt_ref > 0.0 {
        let r = (dt / dt_ref).min(1.0);
        if relaxed {
            alpha * r * r
        } else {
            alpha * r
        }
    } else {
        alpha
    }
}

impl Solver {
    /// 1/m0 for the symmetric pressure gradient and the divergence of its PPE source, m0 the
    /// kernel's lattice moment ([`crate::kernel::Kernel::lattice_moment`]); 1 otherwise,
    /// so the other forms (and the paper's scheme) are unchanged.
    pub(crate) fn gradient_scale(&self) -> f64 {
        let m = &self.cfg.modified;
        if self.cfg.scheme == crate::scene::Scheme::Modified && m.gradient == crate::scene::PressureGradient::Symmetric
        {
            1.0 / self.cfg.kernel.lattice_moment(self.cfg.dx)
        } else {
            1.0
        }
    }

    /// b_i of the modified scheme, for Σ_j a_ij (P_i − P_j) = b_i:
    /// b_i = −∇·u*_i/dt − α(ρ0 − ρ_sum,i)/(ρ0 dt²) + Σ_w a_iw ρ (g − a_w)·(r_w − r_i),
    /// with ∇·u*_i = Σ_j V_j (u*_j − u*_i)·∇W_ij, boundary particles at the ghost velocity
    /// u*_i − 2((u*_i − v_w)·n_w) n_w, the normal relative velocity mirrored
    /// (`modified.wall_divergence: Mirror`), or at v_w (`Body`), the
    /// optional density-invariance term of Hu & Adams (2007) / Khayyer et al. (α from
    /// [`density_coefficient`]), and the walls' Neumann term (see `pressure`).
    ///
    /// The density term needs an interior fluid neighbour. A particle whose fluid neighbours
    /// are all Dirichlet sits in a film one or two particles thick, and its deficit is the
    /// film's thinness, not a compression error: fed in, it pulled such particles (in a
    /// run-up film, or on a dam-break bed) with a force ∝ 1/dt², the force limit cut dt, the
    /// force grew again, and the run blew up at dt ≈ 6e-5 s with P ≈ −9 MPa.
    ///
    /// With `modified.divergence_relaxation` τ > 0, the divergence that uⁿ carries into the step
    /// is fed back over max(dt, τ_eff) instead of dt, τ_eff = min(τ, h/V) with V the step's
    /// speed scale: with c = min(1, dt/τ_eff), b_i += (1 − c)(∇·uⁿ_i/dt + ∇uⁿ_i:∇uⁿ_iᵀ). A flow
    /// left divergence-free at xⁿ⁻¹ reads ∇·u = −dt ∇u:∇uᵀ at xⁿ by moving
    /// (∂_t(∇·u) + u·∇(∇·u) = ∇·(Du/Dt) − ∇u:∇uᵀ): that part is the pressure of the flow (a
    /// vortex's, a wave's) and is kept in full through its explicit value, ∇u from the
    /// renormalised gradient of uⁿ (walls at their own velocity). What is left, the divergence
    /// the approximate projection did not remove (0.84–0.96 of it, in modes its gradient cannot
    /// reach) and what the particles' jitter adds to it as they move, gave a pressure ∝ 1/dt
    /// whose work per step did not shrink with dt; relaxed over τ_eff its pressure is
    /// independent of the step. (Relaxing only the divergence measured right after the last
    /// correction, and feeding back the change of the discrete divergence as the particles
    /// move in full, left the Heinrich gauges' dt-dependence as it was; feeding the walls'
    /// terms back in full made it worse: VALIDATION.md.)
    ///
    /// It also decides which rows have fluid support (`ws.supported`, [`super::pressure::ROW_SUPPORT`]):
    /// the walls of a row without it carry no body acceleration, here and in the correction,
    /// the loads and the sensors, and `assemble_ppe` holds the row at P = 0.
    pub(crate) fn ppe_source_modified(&mut self, parts: &Particles, dt: f64) {
        let nf = parts.nf;
        let v = parts.volume();
        let m = parts.mass;
        let rho0 = parts.rho0;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let films = self.cfg.modified.density_invariance_in_films;
        let tau = self.cfg.modified.divergence_relaxation;
        let alpha = density_coefficient(
            self.cfg.modified.density_invariance,
            self.cfg.modified.density_invariance_dt,
            dt,
            tau > 0.0,
        );
        // 1 − c of the incoming divergence is taken off the 1/dt feedback.
        // τ_eff = min(τ, h/V): never longer than the time the fastest particle takes to cross
        // a smoothing length, so that a fast flow (the elliptical drop's strain, 100/s) keeps
        // its divergence control, and τ_eff → 0 as h → 0.
        let tau = if self.ws.speed > 0.0 { tau.min(self.cfg.kernel.h / self.ws.speed) } else { tau };
        let relax = if tau > 0.0 { 1.0 - (dt / tau).min(1.0) } else { 0.0 };
        let inv_m0 = self.gradient_scale();
        let renormalised = self.cfg.modified.divergence == crate::scene::Divergence::Renormalised
            && self.cfg.modified.gradient == crate::scene::PressureGradient::Renormalised;
        let adjoint = self.cfg.modified.divergence == crate::scene::Divergence::Adjoint
            && self.cfg.modified.gradient == crate::scene::PressureGradient::Renormalised;
        let (near_surface, touches_body) = (&self.ws.near_surface, &self.ws.touches_body);
        // L_iᵀu_i, for the adjoint divergence.
        let lt_u = |i: usize, u: [f64; 2]| {
            let l = self.ws.lmat[i];
            [l[0] * u[0] + l[2] * u[1], l[1] * u[0] + l[3] * u[1]]
        };
        // The compatible divergence, with either the compatible or the renormalised gradient.
        let compatible = self.compatible_weights_on();
        let (lambda, bulk) = (&self.ws.lambda, &self.ws.bulk);
        let wd = self.cfg.modified.wall_divergence;
        let mirror_all = wd == crate::scene::WallDivergence::MirrorAll;
        let mirror_fixed = wd == crate::scene::WallDivergence::Mirror;
        let (wnormal, owner) = (&parts.wall_normal, &parts.wall_owner);
        let nl = &self.nl;
        let us = &self.ws.u_star;
        let lmat = &self.ws.lmat;
        let (vel, wacc, flag) = (&parts.vel, &parts.wall_acc, &parts.flag);
        let off = self.solve_wall_offset();
        let tangents = super::wall_tangent::WallTangents::new(
            &self.ws.wall_tan,
            self.ws.wall_tan_on,
            &parts.wall_owner,
            &parts.wall_normal,
        );
        let mut rhs = std::mem::take(&mut self.ws.rhs);
        let mut dens = std::mem::take(&mut self.ws.density_source);
        let mut support = std::mem::take(&mut self.ws.supported);
        support.resize(nf, true);
        rhs.par_iter_mut().zip(dens.par_iter_mut()).zip(support.par_iter_mut()).enumerate().for_each(
            |(i, ((b, ds), carry))| {
                let ui = us[i];
                let (mut div, mut rho_sum, mut interior) = (0.0, 0.0, false);
                // T_ab = Σ_j V_j (u_j − u_i)_a ∂_b W_ij, for the renormalised divergence.
                let mut t = [0.0; 4];
                // The same for uⁿ (all of it: ∇uⁿ for ∇u:∇uᵀ), with its divergence.
                let (mut tn, mut div_n) = ([0.0; 4], 0.0);
                let uni = vel[i];
                // The walls' term with and without the bodies' acceleration, and the row's
                // Laplacian weight from fluid and from walls, for `ROW_SUPPORT`.
                let (mut wall_a, mut wall_0, mut a_fluid, mut a_wall) = (0.0, 0.0, 0.0, 0.0);
                // The compatible rows' sums, in the same walk over the pairs:
                // (D u)_i = Σ_k V w_ik·u_k + V (Σ_j q_ij)·u_i (`isph::compatible`).
                let compatible_row = compatible && bulk[i];
                let (li, lam_i) = if compatible_row { (lmat[i], lambda[i]) } else { ([0.0; 4], [0.0; 2]) };
                let (mut sum_q, mut dc, mut dcn) = ([0.0; 2], 0.0, 0.0);
                for p in nl.of(i) {
                    let j = p.j as usize;
                    interior |= j < nf && j != i && flag[j] == SurfaceFlag::Interior;
                    let g0 = p.grad();
                    let g = [inv_m0 * g0[0], inv_m0 * g0[1]];
                    rho_sum += m * p.w;
                    // u_j − u_i for fluid, and for walls u_w − u_i with u_w = v_w, or the ghost
                    // u_w = u_i − 2((u_i − v_w)·n) n where the wall mirrors.
                    let rel = |u: &[[f64; 2]], ui: [f64; 2]| {
                        if j < nf {
                            [u[j][0] - ui[0], u[j][1] - ui[1]]
                        } else if mirror_all || (mirror_fixed && !matches!(owner[j - nf], Owner::Body(_))) {
                            let n = wnormal[j - nf];
                            let un = (ui[0] - vel[j][0]) * n[0] + (ui[1] - vel[j][1]) * n[1];
                            [-2.0 * un * n[0], -2.0 * un * n[1]]
                        } else {
                            [vel[j][0] - ui[0], vel[j][1] - ui[1]]
                        }
                    };
                    let du = rel(us, ui);
                    div += v * (du[0] * g[0] + du[1] * g[1]);
                    if relax > 0.0 {
                        let dn = rel(vel, uni);
                        div_n += v * (dn[0] * g[0] + dn[1] * g[1]);
                        tn[0] += v * dn[0] * g[0];
                        tn[1] += v * dn[0] * g[1];
                        tn[2] += v * dn[1] * g[0];
                        tn[3] += v * dn[1] * g[1];
                    }
                    if renormalised {
                        t[0] += v * du[0] * g[0];
                        t[1] += v * du[0] * g[1];
                        t[2] += v * du[1] * g[0];
                        t[3] += v * du[1] * g[1];
                    }
                    if j == i {
                        continue;
                    }
                    let aij = -2.0 * v / rho0 * (p.r2() * p.fg) / (p.r2() + eta2);
                    if j >= nf {
                        a_wall += aij;
                        // r_w − r_i = −r_iw.
                        let acc = off.at(wacc[j - nf], true);
                        wall_a -= aij * rho0 * tangents.dot(i, j - nf, acc, p.rx, p.ry);
                        if off.with_acceleration() {
                            let acc0 = off.at(wacc[j - nf], false);
                            wall_0 -= aij * rho0 * tangents.dot(i, j - nf, acc0, p.rx, p.ry);
                        }
                    } else {
                        a_fluid += aij;
                        if compatible_row {
                            let q = super::compatible::pair_weight(li, lmat[j], bulk[j], g0, p.w, lam_i, lambda[j]);
                            sum_q[0] += q[0];
                            sum_q[1] += q[1];
                            let w = if bulk[j] {
                                q
                            } else if flag[j] == SurfaceFlag::Isolated {
                                [0.0; 2]
                            } else {
                                super::compatible::l_grad(lmat[j], g0)
                            };
                            dc += w[0] * us[j][0] + w[1] * us[j][1];
                            if relax > 0.0 {
                                dcn += w[0] * vel[j][0] + w[1] * vel[j][1];
                            }
                        }
                    }
                }
                if renormalised {
                    // ∂u_a/∂x_b = Σ_c L_bc T_ac, so ∇·u = Σ_a Σ_c L_ac T_ac.
                    let l = lmat[i];
                    div = l[0] * t[0] + l[1] * t[1] + l[2] * t[2] + l[3] * t[3];
                }
                // uⁿ's divergence by the operator of the compatible or the adjoint rows, for the
                // relaxation's feedback.
                let mut div_n_bulk = None;
                if compatible_row {
                    div = v * (dc + sum_q[0] * ui[0] + sum_q[1] * ui[1]);
                    if relax > 0.0 {
                        div_n_bulk = Some(v * (dcn + sum_q[0] * uni[0] + sum_q[1] * uni[1]));
                    }
                }
                if adjoint && flag[i] == SurfaceFlag::Interior && !near_surface[i] && !touches_body[i] {
                    let (wi, wni) = (lt_u(i, ui), lt_u(i, uni));
                    div = 0.0;
                    let mut dn = 0.0;
                    for p in nl.of(i) {
                        let j = p.j as usize;
                        if j >= nf || j == i {
                            continue;
                        }
                        // An isolated particle has no gradient row, so no column of G holds it.
                        let isolated = flag[j] == SurfaceFlag::Isolated;
                        let wj = if isolated { [0.0, 0.0] } else { lt_u(j, us[j]) };
                        let g = p.grad();
                        div += v * ((wj[0] + wi[0]) * g[0] + (wj[1] + wi[1]) * g[1]);
                        if relax > 0.0 {
                            let wnj = if isolated { [0.0, 0.0] } else { lt_u(j, vel[j]) };
                            dn += v * ((wnj[0] + wni[0]) * g[0] + (wnj[1] + wni[1]) * g[1]);
                        }
                    }
                    if relax > 0.0 {
                        div_n_bulk = Some(dn);
                    }
                }
                *carry = a_fluid >= super::pressure::ROW_SUPPORT * (a_fluid + a_wall);
                let wall = if *carry || !off.with_acceleration() { wall_a } else { wall_0 };
                *b = -div / dt + wall;
                if relax > 0.0 {
                    // G_ab = ∂u_a/∂x_b = Σ_c T_ac L_bc; ∇u:∇uᵀ = Σ_ab G_ab G_ba.
                    let l = lmat[i];
                    let gab = |a: usize, b: usize| tn[2 * a] * l[2 * b] + tn[2 * a + 1] * l[2 * b + 1];
                    let (g00, g01, g10, g11) = (gab(0, 0), gab(0, 1), gab(1, 0), gab(1, 1));
                    let q = g00 * g00 + 2.0 * g01 * g10 + g11 * g11;
                    if renormalised {
                        div_n = g00 + g11;
                    }
                    if let Some(d) = div_n_bulk {
                        // The divergence the last projection answered is this operator's.
                        div_n = d;
                    }
                    *b += relax * (div_n / dt + q);
                }
                *ds = 0.0;
                if alpha != 0.0 && (interior || films) {
                    *ds = -alpha * (rho0 - rho_sum) / (rho0 * dt * dt);
                    *b += *ds;
                }
            },
        );
        self.ws.rhs = rhs;
        self.ws.density_source = dens;
        self.ws.supported = support;
    }

    /// Renormalised pressure gradient in difference form,
    /// ∇P_i = L_i Σ_j V_j (P_j − P_i) ∇W_ij, walls at P_w = P_i + ρ(g − a_w)·(r_w − r_i),
    /// and the correction uⁿ⁺¹ = u* + dt (g − ∇P_i/ρ). Isolated particles are ballistic.
    /// Returns the largest |uⁿ⁺¹ − uⁿ|/dt, for the next step's force limit.
    pub(crate) fn correct_modified(&mut self, parts: &mut Particles, dt: f64) -> f64 {
        let nf = parts.nf;
        let v = parts.volume();
        let rho0 = parts.rho0;
        let g = self.cfg.gravity;
        let gravity_after = self.cfg.modified.gravity_outside_ppe;
        // Isolated particles fall freely; under the split the others' gravity is in P_h.
        let g_isolated = if gravity_after { g } else { [0.0, 0.0] };
        let gadd = if gravity_after && !self.split() { g } else { [0.0, 0.0] };
        let symmetric = self.cfg.modified.gradient == crate::scene::PressureGradient::Symmetric;
        let compatible = self.cfg.modified.gradient == crate::scene::PressureGradient::Compatible;
        let inv_m0 = self.gradient_scale();
        let off = self.solve_wall_offset();
        let this = &*self;
        let (nl, us, lmat, vel0) = (&this.nl, &this.ws.u_star, &this.ws.lmat, &this.ws.vel0);
        let (lambda, bulk) = (&this.ws.lambda, &this.ws.bulk);
        let (p, flag, wacc) = (&parts.p, &parts.flag, &parts.wall_acc);
        let tangents = super::wall_tangent::WallTangents::new(
            &this.ws.wall_tan,
            this.ws.wall_tan_on,
            &parts.wall_owner,
            &parts.wall_normal,
        );
        parts.vel[..nf]
            .par_iter_mut()
            .zip(parts.acc.par_iter_mut())
            .enumerate()
            .map(|(i, (u, acc))| {
                if flag[i] == SurfaceFlag::Isolated {
                    *u = [us[i][0] + dt * g_isolated[0], us[i][1] + dt * g_isolated[1]];
                } else {
                    // s: the pairs' terms to be multiplied by L_i (all of them, or only the walls'
                    // on a compatible bulk row); sf: a compatible row's fluid pairs with q_ij.
                    let (mut s, mut sf) = ([0.0, 0.0], [0.0, 0.0]);
                    // Symmetric: P_i + P_j = 2 P_i + (P_j − P_i).
                    let base = if symmetric { 2.0 * p[i] } else { 0.0 };
                    let carry = this.supported_row(i);
                    let pairs_q = compatible && bulk[i];
                    for q in nl.of(i) {
                        let j = q.j as usize;
                        if j == i {
                            continue;
                        }
                        if pairs_q && j < nf {
                            let w = super::compatible::pair_weight(
                                lmat[i],
                                lmat[j],
                                bulk[j],
                                q.grad(),
                                q.w,
                                lambda[i],
                                lambda[j],
                            );
                            let dp = p[j] - p[i];
                            sf[0] += v * dp * w[0];
                            sf[1] += v * dp * w[1];
                            continue;
                        }
                        let dp = if j < nf {
                            p[j] - p[i]
                        } else {
                            let a = off.at(wacc[j - nf], carry);
                            -rho0 * tangents.dot(i, j - nf, a, q.rx, q.ry)
                        };
                        let gw = q.grad();
                        s[0] += v * (base + dp) * gw[0];
                        s[1] += v * (base + dp) * gw[1];
                    }
                    let l = if symmetric { [inv_m0, 0.0, 0.0, inv_m0] } else { lmat[i] };
                    let gp = [l[0] * s[0] + l[1] * s[1] + sf[0], l[2] * s[0] + l[3] * s[1] + sf[1]];
                    *u = [us[i][0] + dt * (gadd[0] - gp[0] / rho0), us[i][1] + dt * (gadd[1] - gp[1] / rho0)];
                }
                let du = [u[0] - vel0[i][0], u[1] - vel0[i][1]];
                *acc = [du[0] / dt, du[1] / dt];
                (du[0] * du[0] + du[1] * du[1]).sqrt() / dt
            })
            .reduce(|| 0.0, f64::max)
    }

    /// Pressure and viscous force of the fluid on each body, summed pairwise so that it is
    /// equal and opposite to what the body's particles exert on the fluid:
    /// F_k = Σ_{i∈fluid} Σ_{w∈k} V_i V_w (P_i + P_w) ∇_i W_iw (pressure) and
    /// −Σ m_i (viscous acceleration of i due to w) (viscous), with the torque about the centre.
    pub(crate) fn body_loads(&mut self, parts: &Particles, centres: &[[f64; 2]]) {
        let nb = centres.len();
        self.ws.loads.clear();
        self.ws.loads.resize(nb, BodyLoad::default());
        if nb == 0 {
            return;
        }
        let nf = parts.nf;
        let v = parts.volume();
        let rho0 = parts.rho0;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let dx = self.cfg.dx;
        let no_slip = self.cfg.modified.no_slip;
        let inv_m0 = self.gradient_scale();
        let off = self.wall_offset();
        let mut partial = std::mem::take(&mut self.ws.load_partial);
        let this = &*self;
        let nl = &this.nl;
        let mu = &this.ws.mu;
        let touches = &this.ws.touches_body;
        let (pos, vel, p) = (&parts.pos, &parts.vel, &parts.p);
        let (owner, normal, depth, wacc) = (&parts.wall_owner, &parts.wall_normal, &parts.wall_depth, &parts.wall_acc);
        // Fixed-size chunks summed in order keep the result independent of scheduling.
        const CHUNK: usize = 1024;
        partial.clear();
        partial.resize(nf.div_ceil(CHUNK) * nb, BodyLoad::default());
        partial.par_chunks_mut(nb).enumerate().for_each(|(c, acc)| {
            for i in c * CHUNK..((c + 1) * CHUNK).min(nf) {
                // Only particles with a body's boundary particles in their support add to it.
                if !touches[i] {
                    continue;
                }
                let carry = this.supported_row(i);
                for q in nl.of(i) {
                    let j = q.j as usize;
                    if j < nf {
                        continue;
                    }
                    let w = j - nf;
                    let Owner::Body(k) = owner[w] else { continue };
                    let k = k as usize;
                    let a = off.at(wacc[w], carry);
                    let pw = p[i] - rho0 * (a[0] * q.rx + a[1] * q.ry);
                    let g0 = q.grad();
                    // The symmetric gradient's scale, so that the load is equal and opposite
                    // to what the fluid feels from the body's particles.
                    let gw = [inv_m0 * g0[0], inv_m0 * g0[1]];
                    let fp = [v * v * (p[i] + pw) * gw[0], v * v * (p[i] + pw) * gw[1]];
                    let beta = wall_beta(q.rx, q.ry, normal[w], depth[w], dx, no_slip);
                    let f = q.r2() * q.fg / (q.r2() + eta2);
                    let c = v * 2.0 * mu[i] / rho0 * f * beta;
                    // Acceleration of i is c (u_i − v_w); the body feels −m_i times it.
                    let m = v * rho0;
                    let fv = [-m * c * (vel[i][0] - vel[j][0]), -m * c * (vel[i][1] - vel[j][1])];
                    let r = [pos[j][0] - centres[k][0], pos[j][1] - centres[k][1]];
                    let l = &mut acc[k];
                    l.pressure[0] += fp[0];
                    l.pressure[1] += fp[1];
                    l.viscous[0] += fv[0];
                    l.viscous[1] += fv[1];
                    l.torque += r[0] * (fp[1] + fv[1]) - r[1] * (fp[0] + fv[0]);
                }
            }
        });
        let out = &mut self.ws.loads;
        for part in partial.chunks(nb) {
            for (o, l) in out.iter_mut().zip(part) {
                o.pressure[0] += l.pressure[0];
                o.pressure[1] += l.pressure[1];
                o.viscous[0] += l.viscous[0];
                o.viscous[1] += l.viscous[1];
                o.torque += l.torque;
            }
        }
        self.ws.load_partial = partial;
    }
}

#[cfg(test)]
mod tests {
    use super::density_coefficient;

    /// Below dt_ref the coefficient falls in proportion to dt, so α/dt² · dt (the pressure
    /// impulse per unit density error) stays at its dt_ref value instead of growing as 1/dt;
    /// at and above dt_ref, and with dt_ref = 0, it is α.
    #[test]
    fn density_coefficient_keeps_the_impulse_independent_of_dt() {
        let (alpha, dt_ref) = (0.05, 4e-3);
        let impulse = |dt: f64| density_coefficient(alpha, dt_ref, dt, false) / dt;
        for dt in [5e-4, 1e-3, 2e-3, 4e-3] {
            assert!((impulse(dt) - alpha / dt_ref).abs() <= 1e-12 * alpha / dt_ref, "dt {dt}");
        }
        assert_eq!(density_coefficient(alpha, dt_ref, 8e-3, false), alpha);
        assert_eq!(density_coefficient(alpha, 0.0, 5e-4, false), alpha);
    }

    /// Relaxed, the coefficient falls as dt², so the density term's pressure α/dt² · (dt/dt_ref)²
    /// is the same at every step below dt_ref.
    #[test]
    fn relaxed_density_coefficient_keeps_the_pressure_independent_of_dt() {
        let (alpha, dt_ref) = (0.05, 4e-3);
        let pressure = |dt: f64| density_coefficient(alpha, dt_ref, dt, true) / (dt * dt);
        for dt in [5e-4, 1e-3, 2e-3, 4e-3] {
            assert!((pressure(dt) - alpha / (dt_ref * dt_ref)).abs() <= 1e-12 * alpha / (dt_ref * dt_ref), "dt {dt}");
        }
        assert_eq!(density_coefficient(alpha, dt_ref, 8e-3, true), alpha);
        assert_eq!(density_coefficient(alpha, 0.0, 5e-4, true), alpha);
    }
}
