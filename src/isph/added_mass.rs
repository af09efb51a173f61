//! The pressure's response to the bodies' accelerations: their added mass, for the implicit
//! fluid–body coupling (`coupling.scheme: Implicit`).
//!
//! With the body's acceleration a_w in the walls' Neumann condition, P_w = P_i + ρ(g − a_w)·r_wi
//! (`pressure`), the PPE's right-hand side is affine in the bodies' accelerations
//! a = (A_x, A_y, α) per body, a_w = A + α × (r_w − c). So is the pressure, P = P₁ + Σ_d R_d
//! (a_d − a_prev,d), R_d solving the PPE with only the Neumann term of a unit acceleration d
//! (b_i = Σ_{w∈body} a_iw ρ e_d(w)·r_iw, Dirichlet rows 0), and so is the load on the body,
//! F(a) = F₁ + K (a − a_prev), K_cd the load of R_d (and of e_d's own wall offset) on body c:
//! K ≈ −M_added. The bodies are then stepped with a solved implicitly
//! (`bodies::Bodies::step_implicit`), and the pressure is brought to the solved a before the
//! correction: fluid and body see the same acceleration and the same load, as the continuous
//! problem has them (∂P/∂n = ρ(g − a)·n on a moving wall), without the explicit added-mass
//! instability.
//!
//! The responses change with the geometry only, slowly: they are solved with each new
//! preconditioner of the PPE (at most `solver.amg.reuse_steps` steps apart), with the PPE's
//! own matrix and preconditioner, and kept in between (renumbered with the fluid).

use super::{Coupling, Solver};
use crate::particles::{Owner, Particles, SurfaceFlag};
use rayon::prelude::*;

/// Response fields and the load response matrix.
#[derive(Default)]
pub(crate) struct AddedMass {
    /// R_d per fluid particle, d = 3·body + (x, y, rotation); empty where a degree of
    /// freedom is not solved (locked rotation).
    resp: Vec<Vec<f64>>,
    /// K, 3n × 3n row-major: ∂(F_x, F_y, T)_c / ∂a_d.
    pub k: Vec<f64>,
    /// Whether the fields have been solved at all.
    solved: bool,
    rhs: Vec<f64>,
    x: Vec<f64>,
    /// Accelerations before and after the body step, per body.
    pub a_prev: Vec<[f64; 3]>,
    pub a_new: Vec<[f64; 3]>,
    /// a − a_prev per degree of freedom (`apply_added_mass`).
    da: Vec<f64>,
    /// CG iterations of the last refresh (0 when it was not due).
    pub iterations: usize,
}

impl AddedMass {
    /// Follows a renumbering of the fluid (new index k takes old index `perm[k]`, as
    /// `Particles::permute_fluid`): the fields stay those of the particles they were solved
    /// for, and K, a sum over them, is unchanged. Solving them again at each renumbering
    /// (every 25 steps) cost a fifth of the refreshes.
    pub(crate) fn permute(&mut self, perm: &[u32], scratch: &mut Vec<f64>) {
        for r in self.resp.iter_mut().filter(|r| r.len() == perm.len()) {
            scratch.clear();
            scratch.extend(perm.iter().map(|&i| r[i as usize]));
            r.copy_from_slice(scratch);
        }
    }
}

/// e_d at wall point r of a body with centre c: the wall's acceleration for a unit
/// acceleration of degree of freedom d (0, 1: translation; 2: rotation).
fn unit_acc(d: usize, r: [f64; 2], c: [f64; 2]) -> [f64; 2] {
    match d {
        0 => [1.0, 0.0],
        1 => [0.0, 1.0],
        _ => [-(r[1] - c[1]), r[0] - c[0]],
    }
}

impl Solver {
    /// Whether the step solves the bodies' added mass with them: the implicit coupling is
    /// chosen and the walls carry the acceleration at all (modified scheme, hydrostatic
    /// walls). The exact projection has no wall-acceleration term and stays explicit.
    pub(crate) fn implicit_coupling(&self) -> bool {
        self.cfg.coupling.scheme == crate::scene::CouplingScheme::Implicit
            && self.cfg.scheme == crate::scene::Scheme::Modified
            && self.cfg.modified.wall_hydrostatic
            && !self.exact_projection_on()
    }

    /// Solves R_d for every body degree of freedom, and K from them, where due: at the first
    /// step, when the fluid's count changed, and whenever the PPE's preconditioner was built
    /// anew (`rebuilt`; at most `solver.amg.reuse_steps` steps apart). Needs this step's PPE
    /// matrix and preconditioner (after `solve_ppe`).
    pub(crate) fn refresh_added_mass(
        &mut self,
        parts: &Particles,
        bodies: &dyn Coupling,
        centres: &[[f64; 2]],
        rebuilt: bool,
    ) -> Result<(), String> {
        let nb = bodies.bodies();
        let nf = parts.nf;
        let n3 = 3 * nb;
        let am = &mut self.ws.added;
        am.iterations = 0;
        let fits = am.resp.len() == n3 && am.resp.iter().all(|r| r.is_empty() || r.len() == nf);
        if am.solved && !rebuilt && fits {
            return Ok(());
        }
        if am.resp.len() != n3 {
            am.resp = vec![vec![]; n3];
        }
        am.solved = true;
        let rho0 = parts.rho0;
        let v = parts.volume();
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let nu = self.ws.unknown_of.len();
        for d in 0..n3 {
            let (b, dof) = (d / 3, d % 3);
            let mut field = std::mem::take(&mut self.ws.added.resp[d]);
            if dof == 2 && bodies.rotation_locked(b) {
                field.clear();
                self.ws.added.resp[d] = field;
                continue;
            }
            let c = centres[b];
            let (nl, unknown_of, pos, owner) = (&self.nl, &self.ws.unknown_of, &parts.pos, &parts.wall_owner);
            let am = &mut self.ws.added;
            am.rhs.resize(nu, 0.0);
            am.rhs.par_iter_mut().enumerate().for_each(|(r, out)| {
                let i = unknown_of[r] as usize;
                let mut s = 0.0;
                for q in nl.of(i) {
                    let j = q.j as usize;
                    if j < nf || owner[j - nf] != Owner::Body(b as u32) {
                        continue;
                    }
                    let e = unit_acc(dof, pos[j], c);
                    let aiw = -2.0 * v / rho0 * (q.r2() * q.fg) / (q.r2() + eta2);
                    s += aiw * rho0 * (e[0] * q.rx + e[1] * q.ry);
                }
                *out = s;
            });
            if nu == nf.saturating_sub(1) && nu > 0 && parts.count_flag(SurfaceFlag::Interior) == nf {
                // The pinned closed domain (see `assemble_ppe`): Σb = 0 makes it solvable.
                let mean = am.rhs.iter().sum::<f64>() / nu as f64;
                am.rhs.iter_mut().for_each(|b| *b -= mean);
            }
            // From zero, not from the last fields: a run resumed from a checkpoint (taken where
            // the preconditioner is fresh, so the fields are solved anew) gives the same bits.
            am.x.clear();
            am.x.resize(nu, 0.0);
            if nu > 0 {
                let params =
                    crate::linsolve::SolveParams { tol: self.cfg.coupling.response_tol, ..self.cfg.solve.clone() };
                let info = self
                    .psolver
                    .solve_same(&self.matrix, &am.rhs, &mut am.x, &params)
                    .map_err(|e| format!("added-mass response of body {b}, degree of freedom {dof}: {e}"))?;
                am.iterations += info.iterations;
            }
            field.clear();
            field.resize(nf, 0.0);
            for (r, &i) in unknown_of.iter().enumerate() {
                field[i as usize] = am.x[r];
            }
            self.ws.added.resp[d] = field;
        }
        // K from the fields.
        let mut k = std::mem::take(&mut self.ws.added.k);
        k.clear();
        k.resize(n3 * n3, 0.0);
        for d in 0..n3 {
            if self.ws.added.resp[d].is_empty() {
                continue;
            }
            let (mut partial, mut loads) =
                (std::mem::take(&mut self.ws.resp_partial), std::mem::take(&mut self.ws.resp_loads));
            self.response_loads(parts, centres, d, &mut partial, &mut loads);
            for (c, l) in loads.iter().enumerate() {
                k[(3 * c) * n3 + d] = l[0];
                k[(3 * c + 1) * n3 + d] = l[1];
                if !bodies.rotation_locked(c) {
                    k[(3 * c + 2) * n3 + d] = l[2];
                }
            }
            (self.ws.resp_partial, self.ws.resp_loads) = (partial, loads);
        }
        self.ws.added.k = k;
        Ok(())
    }

    /// The pressure load (F_x, F_y, T about the centre) on every body of the response R_d:
    /// the part of [`Solver::body_loads`]'s F_k = Σ V_i V_w (P_i + P_w) ∇_i W_iw that is linear
    /// in a_d, P_i → R_d,i and P_w → R_d,i + ρ e_d(w)·r_iw on the accelerated body's walls.
    fn response_loads(
        &self,
        parts: &Particles,
        centres: &[[f64; 2]],
        d: usize,
        partial: &mut Vec<[f64; 3]>,
        out: &mut Vec<[f64; 3]>,
    ) {
        let nb = centres.len();
        let (b, dof) = (d / 3, d % 3);
        let nf = parts.nf;
        let v = parts.volume();
        let rho0 = parts.rho0;
        let inv_m0 = self.gradient_scale();
        let nl = &self.nl;
        let resp = &self.ws.added.resp[d];
        let touches = &self.ws.touches_body;
        let (pos, owner) = (&parts.pos, &parts.wall_owner);
        // Fixed-size chunks summed in order keep the result independent of scheduling.
        const CHUNK: usize = 1024;
        out.clear();
        out.resize(nb, [0.0; 3]);
        if nb == 0 {
            return;
        }
        partial.clear();
        partial.resize(nf.div_ceil(CHUNK) * nb, [0.0; 3]);
        partial.par_chunks_mut(nb).enumerate().for_each(|(ch, acc)| {
            let lo = ch * CHUNK;
            for (i, &ri) in resp.iter().enumerate().take((lo + CHUNK).min(nf)).skip(lo) {
                if !touches[i] {
                    continue;
                }
                let carry = self.supported_row(i);
                for q in nl.of(i) {
                    let j = q.j as usize;
                    if j < nf {
                        continue;
                    }
                    let Owner::Body(kc) = owner[j - nf] else { continue };
                    let kc = kc as usize;
                    let own = if kc == b && carry {
                        let e = unit_acc(dof, pos[j], centres[b]);
                        rho0 * (e[0] * q.rx + e[1] * q.ry)
                    } else {
                        0.0
                    };
                    let s = v * v * (2.0 * ri + own) * inv_m0;
                    let g0 = q.grad();
                    let f = [s * g0[0], s * g0[1]];
                    let r = [pos[j][0] - centres[kc][0], pos[j][1] - centres[kc][1]];
                    let l = &mut acc[kc];
                    l[0] += f[0];
                    l[1] += f[1];
                    l[2] += r[0] * f[1] - r[1] * f[0];
                }
            }
        });
        for p in partial.chunks(nb) {
            for (o, l) in out.iter_mut().zip(p) {
                o[0] += l[0];
                o[1] += l[1];
                o[2] += l[2];
            }
        }
    }

    /// Brings the pressure and the walls' accelerations from a_prev to the solved a:
    /// P_i += Σ_d R_d,i (a_d − a_prev,d) on interior particles, a_w += ΔA + Δα × (r_w − c).
    /// Returns the loads that drove the bodies, F₁ + K (a − a_prev), into `ws.loads`.
    pub(crate) fn apply_added_mass(&mut self, parts: &mut Particles, centres: &[[f64; 2]]) {
        let nf = parts.nf;
        let am = &self.ws.added;
        let nb = am.a_new.len();
        let n3 = 3 * nb;
        let mut da = std::mem::take(&mut self.ws.added.da);
        let am = &self.ws.added;
        da.clear();
        da.extend((0..n3).map(|d| am.a_new[d / 3][d % 3] - am.a_prev[d / 3][d % 3]));
        let flag = &parts.flag;
        let resp = &am.resp;
        parts.p[..nf].par_iter_mut().enumerate().for_each(|(i, p)| {
            if flag[i] != SurfaceFlag::Interior {
                return;
            }
            for (d, r) in resp.iter().enumerate() {
                if !r.is_empty() && i < r.len() {
                    *p += da[d] * r[i];
                }
            }
        });
        for w in 0..parts.nw() {
            if let Owner::Body(b) = parts.wall_owner[w] {
                let b = b as usize;
                let r = parts.pos[nf + w];
                let c = centres[b];
                let dal = da[3 * b + 2];
                let a = &mut parts.wall_acc[w];
                a[0] += da[3 * b] - dal * (r[1] - c[1]);
                a[1] += da[3 * b + 1] + dal * (r[0] - c[0]);
            }
        }
        let k = &am.k;
        for (c, l) in self.ws.loads.iter_mut().enumerate() {
            let row = |r: usize| (0..n3).map(|d| k[r * n3 + d] * da[d]).sum::<f64>();
            l.pressure[0] += row(3 * c);
            l.pressure[1] += row(3 * c + 1);
            l.torque += row(3 * c + 2);
        }
        self.ws.added.da = da;
    }
}
