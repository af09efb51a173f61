//! Advection, particle shifting, periodic wrapping and keeping particles out of solids.

use super::{Coupling, Solver};
use crate::particles::{Particles, SurfaceFlag};
use crate::scene::geometry::{dist_segment, SolidGeometry};
use rayon::prelude::*;

impl Solver {
    /// xⁿ⁺¹ = xⁿ + dt/2 (uⁿ + uⁿ⁺¹) + δr, with velocity-scaled Fickian shifting
    /// δr_i = −A h |u_i| dt ∇C_i (Skillen et al. 2013), capped at `shift_cap`·dx and made
    /// tangential, (I − n⊗n) δr, on and next to the free surface (Lind et al. 2012). ∇C_i here
    /// carries Lind et al.'s anti-pairing factor (`ws.grad_c_shift`, see `detect_surface`); the
    /// normal n is the plain −∇C/|∇C|.
    pub(crate) fn advect(&mut self, parts: &mut Particles, dt: f64, shift: bool) {
        let nf = parts.nf;
        let a = if shift { self.cfg.modified.shifting } else { 0.0 };
        let h = self.cfg.kernel.h;
        let cap = self.cfg.modified.shift_cap * self.cfg.dx;
        let symplectic = shift && self.cfg.modified.advection == crate::scene::Advection::Symplectic;
        let ws = &mut self.ws;
        let (vel, flag) = (&parts.vel, &parts.flag);
        let (pos0, vel0, grad_c, normal, near_surface) = (&ws.pos0, &ws.vel0, &ws.grad_c, &ws.normal, &ws.near_surface);
        // With the anti-pairing factor off, shifting's gradient is ∇C itself.
        let grad_cs = if self.cfg.modified.shift_anti_pairing > 0.0 { &ws.grad_c_shift } else { grad_c };
        parts.pos[..nf].par_iter_mut().zip(ws.shift.par_iter_mut()).enumerate().for_each(|(i, (x, shift))| {
            let (u0, u1) = (vel0[i], vel[i]);
            let ud = if symplectic { u1 } else { [0.5 * (u0[0] + u1[0]), 0.5 * (u0[1] + u1[1])] };
            let mut p = [pos0[i][0] + dt * ud[0], pos0[i][1] + dt * ud[1]];
            *shift = [0.0, 0.0];
            if a > 0.0 && flag[i] != SurfaceFlag::Isolated {
                let speed = (u1[0] * u1[0] + u1[1] * u1[1]).sqrt();
                let d = a * h * speed * dt;
                let gc = grad_c[i];
                let gs = grad_cs[i];
                let mut s = [-d * gs[0], -d * gs[1]];
                let n = if flag[i] == SurfaceFlag::Surface {
                    let l = (gc[0] * gc[0] + gc[1] * gc[1]).sqrt().max(1e-30);
                    Some([-gc[0] / l, -gc[1] / l])
                } else if near_surface[i] {
                    Some(normal[i])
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
                *shift = s;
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

    /// Puts back out fluid particles that entered a solid (or came within dx/10 of its
    /// surface): each is moved along the normal of the solid's nearest fluid-facing edge to
    /// dx/4 outside it, and its velocity into the solid (relative to the solid) is removed.
    /// The test uses the solids' own convex parts, so it is exact at corners, where the
    /// boundary particles' normals are ambiguous. With `modified.surface_wall_band` B > 0.1, a
    /// particle flagged free surface by the last detection that lies within B·dx of a solid
    /// also loses its velocity into it, without being moved. Returns the number of particles
    /// moved.
    pub(crate) fn keep_out_of_solids(&mut self, parts: &mut Particles, bodies: &dyn Coupling) -> usize {
        let nf = parts.nf;
        let mut moved = std::mem::take(&mut self.ws.moved);
        moved.clear();
        moved.resize(nf, false);
        let mut boxes = std::mem::take(&mut self.ws.part_boxes);
        // One pass per solid, in the solids' order: each particle meets them in the same order
        // as in a loop over the solids per particle, so the result is the same.
        for g in &self.cfg.solids {
            g.part_boxes_into(&mut boxes);
            self.keep_out_of(parts, g, &boxes, [0.0, 0.0], &mut moved);
        }
        for k in 0..bodies.bodies() {
            let g = bodies.geometry(k);
            g.part_boxes_into(&mut boxes);
            self.keep_out_of(parts, g, &boxes, bodies.velocity(k), &mut moved);
        }
        self.ws.part_boxes = boxes;
        let n = moved.par_iter().filter(|&&m| m).count();
        self.ws.moved = moved;
        n
    }

    /// One solid of [`Solver::keep_out_of_solids`], moving with velocity `vw`; marks in `moved`
    /// the particles it put back.
    fn keep_out_of(
        &self,
        parts: &mut Particles,
        g: &SolidGeometry,
        boxes: &[([f64; 2], [f64; 2])],
        vw: [f64; 2],
        moved: &mut [bool],
    ) {
        let nf = parts.nf;
        let (trigger, gap) = (0.1 * self.cfg.dx, 0.25 * self.cfg.dx);
        let band = self.cfg.modified.surface_wall_band * self.cfg.dx;
        let reach = trigger.max(band);
        let (pos, vel, flag) = (&mut parts.pos[..nf], &mut parts.vel[..nf], &parts.flag[..nf]);
        pos.par_iter_mut().zip(vel.par_iter_mut()).zip(moved.par_iter_mut()).enumerate().for_each(
            |(i, ((x, u), moved))| {
                if !g.contains_in(boxes, *x, -reach) {
                    return;
                }
                // Without a band wider than the trigger, every particle that got here is inside it.
                let inside = reach == trigger || g.contains_in(boxes, *x, -trigger);
                if !inside && flag[i] != SurfaceFlag::Surface {
                    return;
                }
                let Some(e) = nearest_edge(g, *x) else { return };
                let edge = g.edges[e];
                let n = edge.n;
                if inside {
                    let s = (x[0] - edge.a[0]) * n[0] + (x[1] - edge.a[1]) * n[1];
                    if s >= gap {
                        return;
                    }
                    x[0] += (gap - s) * n[0];
                    x[1] += (gap - s) * n[1];
                    *moved = true;
                }
                let un = (u[0] - vw[0]) * n[0] + (u[1] - vw[1]) * n[1];
                if un < 0.0 {
                    u[0] -= un * n[0];
                    u[1] -= un * n[1];
                }
            },
        );
    }
}

/// Index of the fluid-facing edge of `g` nearest to `x` (the first of equals).
fn nearest_edge(g: &SolidGeometry, x: [f64; 2]) -> Option<usize> {
    let mut best: Option<(f64, usize)> = None;
    for (e, edge) in g.edges.iter().enumerate() {
        let d = dist_segment(edge.a, edge.b, x);
        if best.is_none_or(|b| d < b.0) {
            best = Some((d, e));
        }
    }
    best.map(|b| b.1)
}
