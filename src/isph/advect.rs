//! Advection, particle shifting, periodic wrapping and keeping particles out of solids.

use super::Solver;
use crate::particles::{Particles, SurfaceFlag};
use rayon::prelude::*;

impl Solver {
    /// xⁿ⁺¹ = xⁿ + dt/2 (uⁿ + uⁿ⁺¹) + δr, with velocity-scaled Fickian shifting
    /// δr_i = −A h |u_i| dt ∇C_i (Skillen et al. 2013), capped at `shift_cap`·dx and made
    /// tangential, (I − n⊗n) δr, on and next to the free surface (Lind et al. 2012).
    pub(crate) fn advect(&mut self, parts: &mut Particles, dt: f64, shift: bool) {
        let nf = parts.nf;
        let a = if shift {
            self.cfg.modified.shifting
        } else {
            0.0
        };
        let h = self.cfg.kernel.h;
        let cap = self.cfg.modified.shift_cap * self.cfg.dx;
        let ws = &self.ws;
        let (vel, flag) = (&parts.vel, &parts.flag);
        parts.pos[..nf]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, x)| {
                let (u0, u1) = (ws.vel0[i], vel[i]);
                let mut p = [
                    ws.pos0[i][0] + 0.5 * dt * (u0[0] + u1[0]),
                    ws.pos0[i][1] + 0.5 * dt * (u0[1] + u1[1]),
                ];
                if a > 0.0 && flag[i] != SurfaceFlag::Isolated {
                    let speed = (u1[0] * u1[0] + u1[1] * u1[1]).sqrt();
                    let d = a * h * speed * dt;
                    let gc = ws.grad_c[i];
                    let mut s = [-d * gc[0], -d * gc[1]];
                    let n = if flag[i] == SurfaceFlag::Surface {
                        let l = (gc[0] * gc[0] + gc[1] * gc[1]).sqrt().max(1e-30);
                        Some([-gc[0] / l, -gc[1] / l])
                    } else if ws.near_surface[i] {
                        Some(ws.normal[i])
                    } else {
                        None
                    };
                    if let Some(n) = n {
                        let sn = s[0] * n[0] + s[1] * n[1];
                        s = [s[0] - sn * n[0], s[1] - sn * n[1]];
                    }
                    let l = (s[0] * s[0] + s[1] * s[1]).sqrt();
                    if l > cap {
                        s = [s[0] * cap / l, s[1] * cap / l];
                    }
                    p[0] += s[0];
                    p[1] += s[1];
                }
                *x = p;
            });
        self.wrap_periodic(parts);
    }

    /// Wraps fluid positions back into the periodic interval.
    pub(crate) fn wrap_periodic(&self, parts: &mut Particles) {
        let (px, py) = (self.cfg.periodic_x, self.cfg.periodic_y);
        if px.is_none() && py.is_none() {
            return;
        }
        let nf = parts.nf;
        parts.pos[..nf].par_iter_mut().for_each(|x| {
            if let Some(p) = px {
                x[0] = p.lo + (x[0] - p.lo).rem_euclid(p.hi - p.lo);
            }
            if let Some(p) = py {
                x[1] = p.lo + (x[1] - p.lo).rem_euclid(p.hi - p.lo);
            }
        });
    }

    /// Puts back out, to dx/4 from the wall, fluid particles that came within dx/10 of a wall
    /// surface (or went through it), and removes their velocity into the wall relative to the wall's motion.
    /// Each boundary particle knows its wall's normal n_w and its depth d_w below the surface,
    /// so a fluid particle's height above that wall is s = (r_i − r_w)·n_w − d_w.
    /// Returns the number of particles moved.
    pub(crate) fn keep_out_of_solids(&mut self, parts: &mut Particles) -> usize {
        let nf = parts.nf;
        let (trigger, min_gap) = (0.1 * self.cfg.dx, 0.25 * self.cfg.dx);
        let nl = &self.nl;
        let (normal, depth) = (&parts.wall_normal, &parts.wall_depth);
        let (pos_all, vel_all) = (&mut parts.pos, &mut parts.vel);
        let (fluid_pos, _) = pos_all.split_at_mut(nf);
        let (fluid_vel, wall_vel) = vel_all.split_at_mut(nf);
        fluid_pos
            .par_iter_mut()
            .zip(fluid_vel.par_iter_mut())
            .enumerate()
            .map(|(i, (x, u))| {
                // The nearest boundary particle decides which wall the particle is against.
                let mut best: Option<(f64, usize, f64)> = None;
                for q in nl.of(i) {
                    let j = q.j as usize;
                    if j < nf {
                        continue;
                    }
                    let w = j - nf;
                    let r2 = q.r2();
                    if best.is_none_or(|b| r2 < b.0) {
                        let s = q.rx * normal[w][0] + q.ry * normal[w][1] - depth[w];
                        best = Some((r2, w, s));
                    }
                }
                match best {
                    Some((_, w, s)) if s < trigger => {
                        let n = normal[w];
                        let push = min_gap - s;
                        x[0] += push * n[0];
                        x[1] += push * n[1];
                        let vw = wall_vel[w];
                        let un = (u[0] - vw[0]) * n[0] + (u[1] - vw[1]) * n[1];
                        if un < 0.0 {
                            u[0] -= un * n[0];
                            u[1] -= un * n[1];
                        }
                        1usize
                    }
                    _ => 0,
                }
            })
            .sum()
    }
}
