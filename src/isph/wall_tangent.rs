//! The fixed walls' pressure along the wall from the fluid's own gradient
//! (`modified.wall_tangential: Fluid`).
//!
//! The walls' pressure is extrapolated from each fluid particle i,
//! P_w = P_i + ρ a·(r_w − r_i), a = g − a_w (Adami, Hu & Adams 2012, pair by pair), and the
//! renormalised gradient L_i Σ_j V_j (P_j − P_i) ∇W_ij then sees the walls' share of ρ a in
//! every direction. The wall's Neumann condition, ∂P/∂n = ρ a·n, fixes only the normal part.
//! Along the wall the pressure is the fluid's: hydrostatic for water at rest, where ρ a·t is
//! right, but nearly uniform in a film running up or down a slope, whose surface is parallel
//! to the bed. With ρ a·t there, the walls hold a film, or a lone particle, up against gravity
//! along the slope, and it keeps its speed (VALIDATION.md, "Run-up on the coast"). Here
//!
//!   P_w = P_i + ρ (a·n)(n·(r_w − r_i)) + ρ G_t (t·(r_w − r_i)),
//!
//! with n the wall particle's normal, t ⟂ n, and G_t blended by how far the fluid around i
//! spans two dimensions, through λ_min, the smaller eigenvalue of the fluid-only moment
//! M_i = −Σ_f V ∇W_if ⊗ r_if (a full support gives 1.01, a half-space 0.51, the corner of a
//! free surface and a wall 0.27, a film two particles thick 0.40, one particle thick 0):
//!
//!   G_t = φ a·t + (1 − φ) G_f,t,   φ = min(1, λ_min / [`FULL`]),
//!
//! G_f,t = t·S / (t·M_i t), S = Σ_f V (P_f − P_i) ∇W_if / ρ, the fluid's own derivative of P
//! along the wall in one dimension (exact for a linear P along a film), or 0 where
//! t·M_i t < [`ALONG`] (no fluid along the wall: a lone particle, which then gets normal
//! support only and slides). Where water continues above the particle (φ = 1) the
//! extrapolation stays hydrostatic: taking the fluid's gradient there too, from the pressure of
//! the step's start (an explicit feedback between the first row's pressure and the walls'),
//! set a tank at rest moving, its energy up 9.8 J/m in 10 s and rising (VALIDATION.md). So a film thicker than one
//! particle keeps the hydrostatic support on its bottom row.
//!
//! P is first the pressure at the start of the step (the last solve's inside the fluid, this
//! step's Dirichlet values on the surface), then the solved one
//! ([`Solver::refresh_wall_tangents`]). On the first step, before any pressure exists (every
//! P zero), the extrapolation is hydrostatic. Fixed solids only: a moving body's walls keep the
//! full extrapolation, on which the added mass and the loads are built.

use super::Solver;
use crate::particles::{Owner, Particles, SurfaceFlag};
use crate::scene::{Projection, Scheme, WallTangential};
use rayon::prelude::*;

/// λ_min of the fluid-only moment M_i from which the extrapolation is wholly hydrostatic
/// (module docs; the corner of a free surface and a wall gives 0.27).
pub const FULL: f64 = 0.2;
/// t·M_i t above which a one-dimensional derivative along the wall is taken.
pub const ALONG: f64 = 0.05;

/// The fluid's pressure data of one fluid particle next to a fixed wall.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct TangentRow {
    /// S = Σ_f V (P_f − P_i) ∇W_if / ρ, and M_i's entries (m00, m01, m11).
    s: [f64; 2],
    m: [f64; 3],
    /// φ = min(1, λ_min / FULL).
    phi: f64,
    /// Whether a fixed wall is in the particle's support (the row was filled).
    near: bool,
}

impl TangentRow {
    /// Adds fluid neighbour j's term: dp = (P_j − P_i)/ρ, g = ∇_i W_ij, r_ij = (rx, ry).
    #[inline]
    fn add(&mut self, v: f64, dp: f64, g: [f64; 2], rx: f64, ry: f64) {
        self.s[0] += v * dp * g[0];
        self.s[1] += v * dp * g[1];
        // M = −Σ V ∇W ⊗ r (∇W ∥ r, so symmetric).
        self.m[0] -= v * g[0] * rx;
        self.m[1] -= v * g[0] * ry;
        self.m[2] -= v * g[1] * ry;
    }

    /// φ from M's smaller eigenvalue.
    fn finish(mut self) -> Self {
        let m = self.m;
        let (tr, d) = (0.5 * (m[0] + m[2]), (0.25 * (m[0] - m[2]).powi(2) + m[1] * m[1]).sqrt());
        self.phi = ((tr - d) / FULL).clamp(0.0, 1.0);
        self
    }

    /// G_f,t, the fluid's derivative of P/ρ along the unit vector t, or 0 with no fluid along t.
    #[inline]
    fn fluid_along(&self, t: [f64; 2]) -> f64 {
        let tmt = self.m[0] * t[0] * t[0] + 2.0 * self.m[1] * t[0] * t[1] + self.m[2] * t[1] * t[1];
        if tmt >= ALONG {
            (self.s[0] * t[0] + self.s[1] * t[1]) / tmt
        } else {
            0.0
        }
    }

    /// G_t = φ a·t + (1 − φ) G_f,t.
    #[inline]
    fn along(&self, a: [f64; 2], t: [f64; 2]) -> f64 {
        let at = a[0] * t[0] + a[1] * t[1];
        if self.phi >= 1.0 {
            return at;
        }
        self.phi * at + (1.0 - self.phi) * self.fluid_along(t)
    }
}

/// What the wall terms need to take the tangential part from the fluid.
pub(crate) struct WallTangents<'a> {
    rows: &'a [TangentRow],
    owner: &'a [Owner],
    normal: &'a [[f64; 2]],
    on: bool,
}

/// The fluid's data of row i from the pressure in `parts.p` (module docs).
fn row_of(nl: &crate::neighbours::NeighbourList, parts: &Particles, i: usize) -> TangentRow {
    let (nf, v, rho0, p, flag) = (parts.nf, parts.volume(), parts.rho0, &parts.p, &parts.flag);
    let mut r = TangentRow { near: true, ..Default::default() };
    for q in nl.of(i) {
        let j = q.j as usize;
        if j < nf && j != i && flag[j] != SurfaceFlag::Isolated {
            r.add(v, (p[j] - p[i]) / rho0, q.grad(), q.rx, q.ry);
        }
    }
    r.finish()
}

/// a_eff·r_iw with `row`'s data, for a fixed wall of normal n (module docs).
#[inline]
fn offset_dot(row: &TangentRow, a: [f64; 2], n: [f64; 2], rx: f64, ry: f64) -> f64 {
    let t = [-n[1], n[0]];
    let (rn, rt) = (n[0] * rx + n[1] * ry, t[0] * rx + t[1] * ry);
    (a[0] * n[0] + a[1] * n[1]) * rn + row.along(a, t) * rt
}

impl<'a> WallTangents<'a> {
    /// The view the wall terms of a step take, from the workspace's rows and flag
    /// (`Workspace::wall_tan`, `wall_tan_on`): hydrostatic unless [`Solver::wall_tangents`]
    /// filled the rows this step.
    pub(crate) fn new(rows: &'a [TangentRow], on: bool, owner: &'a [Owner], normal: &'a [[f64; 2]]) -> Self {
        WallTangents { rows, owner, normal, on }
    }

    /// a_eff·r_iw for fluid particle i and boundary particle w (indexed from 0 among the
    /// boundary particles), r_iw = (rx, ry) = r_i − r_w: P_w − P_i = −ρ a_eff·r_iw, with
    /// a_eff = a (hydrostatic) or (a·n) n + G_t t (module docs).
    #[inline]
    pub(crate) fn dot(&self, i: usize, w: usize, a: [f64; 2], rx: f64, ry: f64) -> f64 {
        if !self.on || !matches!(self.owner[w], Owner::Solid(_)) {
            return a[0] * rx + a[1] * ry;
        }
        offset_dot(&self.rows[i], a, self.normal[w], rx, ry)
    }
}

impl Solver {
    /// Whether the fixed walls take the fluid's tangential gradient at all: not without the
    /// hydrostatic walls, and not with the exact projection, whose gradient
    /// (`isph::projection`) keeps the whole extrapolation.
    pub(crate) fn wall_tangent_option(&self) -> bool {
        let m = &self.cfg.modified;
        self.cfg.scheme == Scheme::Modified
            && m.wall_tangential == WallTangential::Fluid
            && m.wall_hydrostatic
            && m.projection == Projection::Approximate
    }

    /// Fills the rows of the fluid particles with a fixed wall in their support from the
    /// pressure now in `parts.p` (module docs). Off, or while every P is zero, the view stays
    /// hydrostatic.
    pub(crate) fn wall_tangents(&mut self, parts: &Particles) {
        let nf = parts.nf;
        self.ws.wall_tan_on = self.wall_tangent_option() && parts.p[..nf].iter().any(|&p| p != 0.0);
        if !self.ws.wall_tan_on {
            return;
        }
        let (nl, owner) = (&self.nl, &parts.wall_owner);
        let ws = &mut self.ws;
        ws.wall_tan.resize(nf, TangentRow::default());
        ws.wall_tan.par_iter_mut().enumerate().for_each(|(i, row)| {
            let near =
                nl.of(i).iter().any(|q| q.j as usize >= nf && matches!(owner[q.j as usize - nf], Owner::Solid(_)));
            *row = if near { row_of(nl, parts, i) } else { TangentRow::default() };
        });
        ws.wall_tan_near.clear();
        let rows = &ws.wall_tan;
        ws.wall_tan_near.extend((0..nf as u32).filter(|&i| rows[i as usize].near));
    }

    /// After the PPE: the rows once more from the solved pressure, the PPE's right-hand side
    /// moved by what they change in the fixed walls' Neumann terms, Σ_w a_iw ρ a_eff·r_iw
    /// (`ppe_source_modified`), and the PPE solved again with the same matrix and
    /// preconditioner, from the first solution. The tangential part then comes from this
    /// step's pressure, as the correction that follows takes it. With the rows of the step's
    /// start only it lags a step, an error of first order in dt: on the prescribed Heinrich
    /// block at dx 0.036 the 4 m trough moved 5.7 % from the default step to a quarter of it,
    /// 3.4 % with this pass (VALIDATION.md). The second solve takes one or two iterations.
    /// Returns them.
    pub(crate) fn refresh_wall_tangents(&mut self, parts: &mut Particles) -> Result<usize, String> {
        if !self.ws.wall_tan_on || self.ws.unknown_of.is_empty() {
            return Ok(0);
        }
        let (nf, v, rho0) = (parts.nf, parts.volume(), parts.rho0);
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let off = self.solve_wall_offset();
        let nl = &self.nl;
        let ws = &mut self.ws;
        let k = ws.wall_tan_near.len();
        ws.wall_tan_new.resize(k, TangentRow::default());
        ws.wall_tan_delta.resize(k, 0.0);
        let (near, rows) = (&ws.wall_tan_near, &ws.wall_tan);
        let (owner, normal, wacc) = (&parts.wall_owner, &parts.wall_normal, &parts.wall_acc);
        let parts_ref = &*parts;
        ws.wall_tan_new.par_iter_mut().zip(ws.wall_tan_delta.par_iter_mut()).zip(near.par_iter()).for_each(
            |((new, db), &i)| {
                let i = i as usize;
                *new = row_of(nl, parts_ref, i);
                let mut d = 0.0;
                for q in nl.of(i) {
                    let j = q.j as usize;
                    if j < nf || !matches!(owner[j - nf], Owner::Solid(_)) {
                        continue;
                    }
                    let w = j - nf;
                    let aij = -2.0 * v / rho0 * (q.r2() * q.fg) / (q.r2() + eta2);
                    let a = off.at(wacc[w], true);
                    let n = normal[w];
                    d -= aij * rho0 * (offset_dot(new, a, n, q.rx, q.ry) - offset_dot(&rows[i], a, n, q.rx, q.ry));
                }
                *db = d;
            },
        );
        for (m, &i) in ws.wall_tan_near.iter().enumerate() {
            let i = i as usize;
            ws.wall_tan[i] = ws.wall_tan_new[m];
            if ws.unknown[i] != u32::MAX {
                ws.rhs_u[ws.unknown[i] as usize] += ws.wall_tan_delta[m];
            }
        }
        if ws.pinned {
            // The pinned system's right-hand side sums to zero (`assemble_ppe`).
            let mean = ws.rhs_u.iter().sum::<f64>() / ws.rhs_u.len() as f64;
            ws.rhs_u.iter_mut().for_each(|b| *b -= mean);
        }
        let info =
            self.psolver.solve_same(&self.matrix, &ws.rhs_u, &mut ws.x, &self.cfg.solve).map_err(|e| e.to_string())?;
        self.scatter_pressure(parts);
        Ok(info.iterations)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row_from(pts: &[[f64; 2]], p: impl Fn([f64; 2]) -> f64, dx: f64) -> TangentRow {
        let k = crate::kernel::Kernel::new(crate::kernel::KernelKind::CubicSpline, 1.3 * dx);
        let mut row = TangentRow::default();
        for &q in pts {
            // i at the origin: r_ij = −r_j.
            let (rx, ry) = (-q[0], -q[1]);
            let r = (rx * rx + ry * ry).sqrt();
            if r > 0.0 && r < k.support() {
                let fg = k.grad_over_r(r);
                row.add(dx * dx, p(q) - p([0.0, 0.0]), [rx * fg, ry * fg], rx, ry);
            }
        }
        row.finish()
    }

    /// With a linear P: where water spans two dimensions (a quarter plane: the corner of a
    /// free surface and a wall; a film two particles thick) the extrapolation is the
    /// hydrostatic a·t; along a film one particle thick it is the film's own derivative,
    /// exactly, and across it, or for a lone particle, nothing.
    #[test]
    fn along_the_wall_hydrostatic_in_water_and_the_films_own_gradient_in_a_film() {
        let dx = 0.02;
        let lin = |q: [f64; 2]| 3.0 * q[0] - 7.0 * q[1];
        let lattice = |keep: &dyn Fn(i64, i64) -> bool| {
            let mut v = vec![];
            for a in -4..=4i64 {
                for b in -4..=4i64 {
                    if keep(a, b) {
                        v.push([a as f64 * dx, b as f64 * dx]);
                    }
                }
            }
            v
        };
        let (a, t) = ([1.5, -9.0], [0.6, 0.8]);
        for (name, pts) in [
            ("quarter", lattice(&|a, b| a >= 0 && b <= 0)),
            ("two rows", lattice(&|_, b| b == 0 || b == 1)),
            ("full", lattice(&|_, _| true)),
        ] {
            let row = row_from(&pts, lin, dx);
            assert_eq!(row.phi, 1.0, "{name}");
            assert_eq!(row.along(a, t), a[0] * t[0] + a[1] * t[1], "{name}");
        }
        let film = row_from(&lattice(&|_, b| b == 0), lin, dx);
        assert_eq!(film.phi, 0.0);
        assert!((film.along(a, [1.0, 0.0]) - 3.0).abs() < 1e-9, "film: {}", film.along(a, [1.0, 0.0]));
        assert_eq!(film.along(a, [0.0, 1.0]), 0.0);
        let lone = row_from(&[[0.0, 0.0]], lin, dx);
        assert_eq!(lone.along(a, t), 0.0);
    }
}
