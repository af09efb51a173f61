//! Free-surface detection and the kernel-gradient renormalisation matrices.

use super::Solver;
use crate::particles::{Particles, SurfaceFlag};
use crate::scene::SurfaceDetection;
use rayon::prelude::*;

/// Fewer neighbours than this (self included) and a particle is a ballistic droplet.
const ISOLATED_BELOW: usize = 5;

impl Solver {
    /// Flags the free surface and computes, per fluid particle,
    /// - ∇·r_i = −Σ_j V_j r_ij·∇W_ij (≈ 2 inside the fluid in 2D, smaller near the surface;
    ///   Lee et al. 2008 use ∇·r < 1.5 as the surface test),
    /// - the renormalisation L_i = M_i^{−T}, M_i = Σ_j V_j (r_j − r_i) ⊗ ∇W_ij, so that
    ///   L_i Σ_j V_j (f_j − f_i)∇W_ij is exact for linear f (Bonet & Lok 1999); identity
    ///   where det M_i < 0.1,
    /// - ∇C_i = Σ_j V_j ∇W_ij, whose direction gives the surface normal n = −∇C/|∇C|,
    /// - the gradient that drives shifting, Σ_j V_j (1 + R (W_ij/W(dx))⁴) ∇W_ij with
    ///   R = `modified.shift_anti_pairing` (Lind et al. 2012, after Monaghan 2000's
    ///   anti-clumping term): ∇W vanishes as r → 0, so without the factor two particles that
    ///   come within a fraction of dx hardly push each other apart, and the water's particles
    ///   pair up (VALIDATION.md, "Standing wave over ten periods"),
    /// - C_i = Σ_j V_j W_ij: a particle away from walls with C_i ≥ `surface_max_concentration`
    ///   has a full support and is never a surface particle. Clustered particles inside the fluid have
    ///   ∇·r < 1.5 but C ≈ 1 (up to 1.3); flagged, they held P ≈ 0 inside water at 3–5 kPa,
    ///   were denied the normal part of shifting that would spread them, and grew in number
    ///   (Heinrich submarine above the stopped block: 18 flags at t = 1.6 s, 213 at 2.8 s,
    ///   kinetic energy up fivefold, a blow-up at 4.8 s). True surface particles have
    ///   C ≈ 0.72–0.79. Below `surface_min_concentration` a particle is a surface particle
    ///   whatever ∇·r says: a particle on the edge of a jet or film with ∇·r ≥ 1.5, solved as
    ///   interior with Dirichlet neighbours on one side only, gets a large negative pressure
    ///   whose one-sided gradient throws it outwards, which raises its divergence further
    ///   (a dam break blew up so at t = 2.6 s, after the far-wall impact).
    ///
    /// `density` (ρ*) is used instead of ∇·r by the paper's test ρ* < β ρ0.
    pub(crate) fn detect_surface(&mut self, parts: &mut Particles, density: Option<(&[f64], f64)>) {
        let v = parts.volume();
        let nl = &self.nl;
        let threshold = self.cfg.modified.div_r_threshold;
        let use_divr = density.is_none() && self.cfg.modified.surface == SurfaceDetection::DivR;
        let correct = self.cfg.modified.kernel_correction;
        let nf = parts.nf;
        let c_max = if use_divr { self.cfg.modified.surface_max_concentration } else { f64::INFINITY };
        let c_max_walls = if use_divr { self.cfg.modified.surface_max_concentration_at_walls } else { f64::INFINITY };
        // Half the neighbours a support holds on the square lattice: particles
        // piled onto each other in a film (three fluid neighbours, Σ_fluid V W = 1.04 on the
        // Heinrich block's top) reach the kernel-sum bound without a support full of fluid.
        let min_fluid_neighbours = 0.5 * lattice_neighbours(self.cfg.kernel.support() / self.cfg.dx) as f64;
        let c_min = self.cfg.modified.surface_min_concentration;
        let pair_r =
            if self.cfg.scheme == crate::scene::Scheme::Modified { self.cfg.modified.shift_anti_pairing } else { 0.0 };
        let inv_wdx = 1.0 / self.cfg.kernel.w(self.cfg.dx);
        let ws = &mut self.ws;
        ws.full_support.resize(parts.nf, false);
        ws.touches_body.resize(parts.nf, false);
        let owner = &parts.wall_owner;
        parts
            .flag
            .par_iter_mut()
            .zip(ws.touches_body.par_iter_mut())
            .zip(ws.full_support.par_iter_mut())
            .zip(ws.div_r.par_iter_mut())
            .zip(ws.lmat.par_iter_mut())
            .zip(ws.grad_c.par_iter_mut())
            .zip(ws.grad_c_shift.par_iter_mut())
            .enumerate()
            .for_each(|(i, ((((((flag, body), full), divr), lmat), gc), gcs))| {
                let mut cs_grad = [0.0; 2];
                let (mut d, mut m, mut c, mut cs, mut walls) = (0.0, [0.0; 4], [0.0; 2], 0.0, false);
                *body = false;
                let (mut cs_fluid, mut n_fluid) = (0.0, 0usize);
                let list = nl.of(i);
                for p in list {
                    let g = p.grad();
                    cs += v * p.w;
                    if (p.j as usize) < nf {
                        cs_fluid += v * p.w;
                        n_fluid += usize::from(p.j as usize != i);
                    } else {
                        walls = true;
                        *body |= matches!(owner[p.j as usize - nf], crate::particles::Owner::Body(_));
                    }
                    // r_j − r_i = −r_ij.
                    d -= v * (p.rx * g[0] + p.ry * g[1]);
                    m[0] -= v * p.rx * g[0];
                    m[1] -= v * p.rx * g[1];
                    m[2] -= v * p.ry * g[0];
                    m[3] -= v * p.ry * g[1];
                    c[0] += v * g[0];
                    c[1] += v * g[1];
                    if pair_r > 0.0 {
                        let f = 1.0 + pair_r * (p.w * inv_wdx).powi(4);
                        cs_grad[0] += f * v * g[0];
                        cs_grad[1] += f * v * g[1];
                    }
                }
                *divr = d;
                *gc = c;
                if pair_r > 0.0 {
                    *gcs = cs_grad;
                }
                let sparse = use_divr && cs < c_min;
                // Next to a wall the bound is on the fluid's own kernel sum: the sum with the
                // walls removed the surface flag where a free surface meets a wall across a
                // lattice gap, and the corner climbed the wall
                // (`still_water_with_wall_gap_does_not_climb`); fluid alone fills the support
                // only away from any free surface.
                *full =
                    if walls { cs_fluid >= c_max_walls && n_fluid as f64 >= min_fluid_neighbours } else { cs >= c_max };
                let det = m[0] * m[3] - m[1] * m[2];
                *lmat = if correct && det > 0.1 {
                    // M^{-1} = [m3 −m1; −m2 m0]/det; its transpose:
                    [m[3] / det, -m[2] / det, -m[1] / det, m[0] / det]
                } else {
                    [1.0, 0.0, 0.0, 1.0]
                };
                *flag = if list.len() < ISOLATED_BELOW {
                    SurfaceFlag::Isolated
                } else if match density {
                    Some((rho, beta_rho0)) => rho[i] < beta_rho0,
                    None => sparse || (use_divr && d < threshold && !*full),
                } {
                    SurfaceFlag::Surface
                } else {
                    SurfaceFlag::Interior
                };
            });
        // ∇·r alone misses surface particles whose support is filled by boundary particles
        // (where the surface meets a wall). For the band just above the threshold, Marrone et
        // al. (2010)'s umbrella test: with n = −∇C/|∇C| and T = r_i + h n, the particle is on
        // the surface if no neighbour (fluid or wall) lies in the cone-shaped region around T
        // that its support would fill inside the fluid. Known limit: ∇·r < 1.5 also flags
        // interior particles next to transient voids (Taylor–Green stagnation points, up to
        // 144 of 1600); making that test stricter, or letting only fluid fill the umbrella,
        // set off a wall-climbing instability where a free surface meets a wall with a gap.
        if use_divr {
            let h = self.cfg.kernel.h;
            let r_band = threshold + 0.35;
            let gc = &ws.grad_c;
            let (divr, full) = (&ws.div_r, &ws.full_support);
            parts.flag.par_iter_mut().enumerate().for_each(|(i, flag)| {
                if *flag != SurfaceFlag::Interior || divr[i] >= r_band || full[i] {
                    return;
                }
                let l = (gc[i][0] * gc[i][0] + gc[i][1] * gc[i][1]).sqrt();
                if l == 0.0 {
                    return;
                }
                let n = [-gc[i][0] / l, -gc[i][1] / l];
                let tgt = [h * n[0], h * n[1]];
                let occupied = nl.of(i).iter().any(|p| {
                    let d = [-p.rx, -p.ry]; // r_j − r_i
                    let r = p.r2().sqrt();
                    if r == 0.0 {
                        return false;
                    }
                    let dt = [d[0] - tgt[0], d[1] - tgt[1]];
                    if r >= std::f64::consts::SQRT_2 * h {
                        dt[0] * dt[0] + dt[1] * dt[1] < h * h
                    } else {
                        (n[1] * d[0] - n[0] * d[1]).abs() + (n[0] * dt[0] + n[1] * dt[1]).abs() < h
                    }
                });
                if !occupied {
                    *flag = SurfaceFlag::Surface;
                }
            });
        }
        // Surface normals, and which interior particles sit next to the surface: shifting
        // is made tangential there so it cannot pull particles off the surface.
        let flags = &parts.flag;
        let gc = &ws.grad_c;
        let nf = parts.nf;
        ws.normal.par_iter_mut().zip(ws.near_surface.par_iter_mut()).enumerate().for_each(|(i, (n, near))| {
            let mut acc = [0.0, 0.0];
            let mut any = false;
            for p in nl.of(i) {
                let j = p.j as usize;
                if j < nf && flags[j] == SurfaceFlag::Surface {
                    any = true;
                    let l = (gc[j][0] * gc[j][0] + gc[j][1] * gc[j][1]).sqrt().max(1e-30);
                    acc[0] -= p.w * gc[j][0] / l;
                    acc[1] -= p.w * gc[j][1] / l;
                }
            }
            let l = (acc[0] * acc[0] + acc[1] * acc[1]).sqrt();
            *near = any;
            *n = if l > 0.0 { [acc[0] / l, acc[1] / l] } else { [0.0, 0.0] };
        });
    }
}

/// The number of points of the unit square lattice, the origin left out, within `radius` of
/// the origin (radius in lattice spacings): the neighbours a full support holds.
fn lattice_neighbours(radius: f64) -> usize {
    let r = radius.ceil() as i64;
    let mut n = 0;
    for i in -r..=r {
        for j in -r..=r {
            if (i, j) != (0, 0) && ((i * i + j * j) as f64) < radius * radius {
                n += 1;
            }
        }
    }
    n
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_support_of_2_6_spacings_holds_20_lattice_neighbours() {
        assert_eq!(super::lattice_neighbours(2.6), 20);
        assert_eq!(super::lattice_neighbours(1.0), 0);
        assert_eq!(super::lattice_neighbours(1.01), 4);
    }
}
