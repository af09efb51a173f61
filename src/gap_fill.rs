//! Closing the gaps that the fluid lattice leaves at solid faces.
//!
//! `boundary::fill_fluid` keeps lattice points more than 0.45 dx from every solid. At a face
//! on a lattice line's half-way position the first fluid row sits dx/2 off the face, mirroring
//! the first wall row dx/2 inside it; at a face between lattice lines (an offset vertical face,
//! a 45° slope) the first row can be up to 1.45 dx off, and the strip in between holds no
//! water. Heinrich's block front at dx = 0.036 had its nearest fluid 1.33 dx away: that column
//! was flagged free surface, the block slid unloaded for 0.03 s, and the first 4 m crest came
//! out a fifth smaller than with the block shifted 6 mm to an aligned position (VALIDATION.md).
//! Since the offset changes with dx, so did the waves.
//!
//! Two stages, both deterministic:
//! 1. **Insert** a particle on the line dx/2 off each fluid-facing edge, at the edge's own
//!    spacing (the wall rows' spacing), wherever no fluid particle lies within
//!    [`INSERT_MIN`]·dx and the point may hold fluid.
//! 2. **Relax** the inserted particles and the fluid within [`REACH`]·dx of them: Jacobi
//!    iterations of the shifting displacement used as a packing (Lind et al. 2012; Colagrossi
//!    et al. 2012, "particle packing"), δr_i = −β h² ∇C_i with ∇C_i = Σ_j V_j ∇W_ij over fluid
//!    and wall particles, capped at [`STEP_CAP`]·dx an iteration, with the Wendland C2 kernel
//!    whatever the scene's (the cubic spline's repulsion fades below 2h/3 and left pairs
//!    0.69 dx apart). Walls and all other fluid stay where they are, as do particles near the
//!    free surface (within a support of one whose C is below [`SURFACE_C`] of a full lattice's),
//!    which the packing would push out of the water.
//!
//! A scene whose faces are all aligned with the lattice gets no insertion and is left exactly as
//! the lattice made it.

use crate::boundary::edge_rows;
use crate::kernel::{Kernel, KernelKind};
use crate::scene::geometry::SolidGeometry;
use rayon::prelude::*;
use std::collections::HashMap;

/// A candidate is inserted where no fluid particle is closer than this (in dx).
pub const INSERT_MIN: f64 = 0.7;
/// Fluid within this distance (in dx) of an inserted particle is relaxed with it.
pub const REACH: f64 = 2.5;
/// Relaxation iterations.
pub const ITERATIONS: usize = 60;
/// β of δr = −β h² ∇C.
pub const BETA: f64 = 0.25;
/// Largest move per iteration (in dx).
pub const STEP_CAP: f64 = 0.05;
/// Particles whose C is below this fraction of a full lattice's are held (free surface).
pub const SURFACE_C: f64 = 0.9;

/// What the fill did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GapFill {
    /// Particles added at faces.
    pub inserted: usize,
    /// Particles moved by the relaxation (inserted ones included).
    pub relaxed: usize,
    /// Largest distance from a fluid-facing edge point to its nearest fluid particle, before
    /// and after, in dx (sampled at the candidate points that may hold fluid).
    pub gap_before: f64,
    pub gap_after: f64,
}

/// Uniform hash grid over points, cell `cell`, indices in insertion order.
struct Grid {
    cell: f64,
    cells: HashMap<(i64, i64), Vec<u32>>,
}

impl Grid {
    fn new(cell: f64, pts: impl Iterator<Item = [f64; 2]>) -> Self {
        let mut g = Grid { cell, cells: HashMap::new() };
        for (i, p) in pts.enumerate() {
            g.insert(i as u32, p);
        }
        g
    }
    fn key(&self, p: [f64; 2]) -> (i64, i64) {
        ((p[0] / self.cell).floor() as i64, (p[1] / self.cell).floor() as i64)
    }
    fn insert(&mut self, i: u32, p: [f64; 2]) {
        let k = self.key(p);
        self.cells.entry(k).or_default().push(i);
    }
    /// Calls `f(j)` for every stored index in the 3×3 cells around `p`.
    fn around(&self, p: [f64; 2], mut f: impl FnMut(u32)) {
        let (cx, cy) = self.key(p);
        for dy in -1..=1 {
            for dx in -1..=1 {
                if let Some(v) = self.cells.get(&(cx + dx, cy + dy)) {
                    v.iter().for_each(|&j| f(j));
                }
            }
        }
    }
}

/// Points dx/2 off every fluid-facing edge of `faces`, at the spacing of its wall rows.
fn face_points(faces: &[&SolidGeometry], dx: f64) -> Vec<[f64; 2]> {
    let mut out = vec![];
    for g in faces {
        for e in &g.edges {
            let Some((t, nseg, ds)) = edge_rows(e, dx) else { continue };
            for m in 0..nseg {
                let s = (m as f64 + 0.5) * ds;
                out.push([e.a[0] + s * t[0] + 0.5 * dx * e.n[0], e.a[1] + s * t[1] + 0.5 * dx * e.n[1]]);
            }
        }
    }
    out
}

/// Distance from `p` to the nearest point of `pts` found in `grid` (cell ≥ the search radius).
fn nearest(grid: &Grid, pts: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    grid.around(p, |j| {
        let q = pts[j as usize];
        best = best.min(((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt());
    });
    best
}

/// C = Σ_j V W(|r_j|) of a full square lattice of spacing dx, the particle itself included.
fn full_concentration(kernel: &Kernel, dx: f64) -> f64 {
    let n = (kernel.support() / dx).ceil() as i64 + 1;
    let mut c = 0.0;
    for i in -n..=n {
        for j in -n..=n {
            c += dx * dx * kernel.w(dx * ((i * i + j * j) as f64).sqrt());
        }
    }
    c
}

/// Inserts fluid particles into the gaps at the faces of `faces` and relaxes them with their
/// neighbours (module docs). `may_hold(p)` says whether `p` may hold fluid (inside a fluid
/// region and clear of every solid); `walls` are the boundary particles, fixed.
pub fn fill_gaps(
    fluid: &mut Vec<[f64; 2]>,
    walls: &[[f64; 2]],
    faces: &[&SolidGeometry],
    may_hold: impl Fn([f64; 2]) -> bool,
    dx: f64,
    h: f64,
) -> GapFill {
    let kernel = &Kernel::new(KernelKind::WendlandC2, h);
    let mut report = GapFill::default();
    let candidates: Vec<[f64; 2]> = face_points(faces, dx).into_iter().filter(|&p| may_hold(p)).collect();
    if candidates.is_empty() || fluid.is_empty() {
        return report;
    }
    // Grid cells of 2 dx reach every point within 2 dx; gaps beyond that read as 2 dx.
    let gap_of = |fluid: &[[f64; 2]]| {
        let grid = Grid::new(2.0 * dx, fluid.iter().copied());
        candidates.iter().map(|&p| nearest(&grid, fluid, p).min(2.0 * dx)).fold(0.0, f64::max) / dx
    };
    report.gap_before = gap_of(fluid);

    let n0 = fluid.len();
    let mut grid = Grid::new(dx, fluid.iter().copied());
    for &p in &candidates {
        if nearest(&grid, fluid, p) >= INSERT_MIN * dx {
            grid.insert(fluid.len() as u32, p);
            fluid.push(p);
        }
    }
    report.inserted = fluid.len() - n0;
    if report.inserted == 0 {
        report.gap_after = report.gap_before;
        return report;
    }

    // Who moves: the inserted particles and the fluid within REACH of them, unless near the
    // free surface.
    let support = kernel.support();
    let v = dx * dx;
    let all = |fluid: &[[f64; 2]]| fluid.iter().chain(walls).copied().collect::<Vec<_>>();
    let c_full = full_concentration(kernel, dx);
    let pts = all(fluid);
    let near = Grid::new(REACH * dx, fluid[n0..].iter().copied());
    let sgrid = Grid::new(support, pts.iter().copied());
    let conc = |p: [f64; 2]| {
        let mut c = 0.0;
        sgrid.around(p, |j| {
            let q = pts[j as usize];
            c += v * kernel.w(((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt());
        });
        c
    };
    // Near the free surface: a short support, or a neighbour with one.
    let short: Vec<bool> = fluid.par_iter().map(|&p| conc(p) < SURFACE_C * c_full).collect();
    let movable: Vec<u32> = (0..fluid.len())
        .into_par_iter()
        .filter(|&i| {
            let p = fluid[i];
            if i < n0 {
                let mut close = false;
                near.around(p, |j| {
                    let q = fluid[n0 + j as usize];
                    close |= (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < (REACH * dx).powi(2);
                });
                if !close {
                    return false;
                }
            }
            let mut surface = false;
            sgrid.around(p, |j| {
                let j = j as usize;
                let q = pts[j];
                surface |=
                    j < short.len() && short[j] && (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < support * support;
            });
            !surface
        })
        .map(|i| i as u32)
        .collect();
    report.relaxed = movable.len();

    let (beta_h2, cap) = (BETA * kernel.h * kernel.h, STEP_CAP * dx);
    // Only the particles a movable one can reach over all iterations take part: those
    // within a support plus the longest walk of the movable ones.
    let reach = support + ITERATIONS as f64 * cap;
    let mut local = vec![false; pts.len()];
    let rgrid = Grid::new(reach, pts.iter().copied());
    for &i in &movable {
        let p = pts[i as usize];
        rgrid.around(p, |j| {
            let q = pts[j as usize];
            if (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < reach * reach {
                local[j as usize] = true;
            }
        });
    }
    let local: Vec<u32> = (0..pts.len() as u32).filter(|&j| local[j as usize]).collect();
    let mut pts = pts;
    for _ in 0..ITERATIONS {
        let grid = Grid::new(support, local.iter().map(|&j| pts[j as usize]));
        let moves: Vec<[f64; 2]> = movable
            .par_iter()
            .map(|&i| {
                let p = pts[i as usize];
                let mut g = [0.0, 0.0];
                grid.around(p, |k| {
                    let q = pts[local[k as usize] as usize];
                    let r = [p[0] - q[0], p[1] - q[1]];
                    let d = (r[0] * r[0] + r[1] * r[1]).sqrt();
                    if d > 0.0 && d < support {
                        let f = v * kernel.grad_over_r(d);
                        g[0] += f * r[0];
                        g[1] += f * r[1];
                    }
                });
                let mut s = [-beta_h2 * g[0], -beta_h2 * g[1]];
                let l = (s[0] * s[0] + s[1] * s[1]).sqrt();
                if l > cap {
                    s = [s[0] * cap / l, s[1] * cap / l];
                }
                s
            })
            .collect();
        for (&i, s) in movable.iter().zip(&moves) {
            let p = &mut pts[i as usize];
            let q = [p[0] + s[0], p[1] + s[1]];
            // The packing never carries a particle where fluid may not be.
            if may_hold(q) {
                *p = q;
            }
        }
    }
    let nf = fluid.len();
    fluid.copy_from_slice(&pts[..nf]);
    report.gap_after = gap_of(fluid);
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boundary::{fill_fluid, sample_walls, Spacing};
    use crate::scene::geometry::solid_geometry;
    use crate::scene::{Region, Shape};

    /// A tank whose right wall sits `offset`·dx off the lattice, and a 45° wedge in its corner.
    fn tank(dx: f64, offset: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<SolidGeometry>) {
        let x1 = 1.0 + offset * dx;
        // The wedge's first lattice row is 1.15 dx off its face (the one before, 0.44 dx off,
        // is dropped): its worst placement.
        let c = 0.4 - 0.62 * dx;
        let solids = vec![
            solid_geometry(&Shape::Polyline { points: vec![(0.0, 1.0), (0.0, 0.0), (x1, 0.0), (x1, 1.0)] }, 3.0 * dx),
            solid_geometry(&Shape::Polygon { points: vec![(0.0, 0.0), (c, 0.0), (0.0, c)] }, 3.0 * dx),
        ];
        let refs: Vec<&SolidGeometry> = solids.iter().collect();
        let region = Region::Rectangle { min: (0.0, 0.0), max: (x1, 0.5) };
        let fluid = fill_fluid(std::slice::from_ref(&region), dx, &refs);
        let mut sp = Spacing::new(0.5 * dx);
        let walls = solids
            .iter()
            .flat_map(|g| sample_walls(&g.edges, |p| refs.iter().any(|o| o.contains(p, 0.0)), dx, 3, &mut sp))
            .map(|w| w.pos)
            .collect();
        (fluid, walls, solids)
    }

    fn run(dx: f64, offset: f64) -> (GapFill, Vec<[f64; 2]>, usize) {
        let (mut fluid, walls, solids) = tank(dx, offset);
        let n0 = fluid.len();
        let refs: Vec<&SolidGeometry> = solids.iter().collect();
        let x1 = 1.0 + offset * dx;
        let may_hold = |p: [f64; 2]| {
            p[0] > 0.0 && p[0] < x1 && p[1] > 0.0 && p[1] < 0.5 && !refs.iter().any(|g| g.contains(p, -0.45 * dx))
        };
        let r = fill_gaps(&mut fluid, &walls, &refs, may_hold, dx, 1.3 * dx);
        (r, fluid, n0)
    }

    #[test]
    fn offset_and_slanted_faces_get_their_first_row_and_no_crowding() {
        let dx = 0.02;
        let (r, fluid, n0) = run(dx, 0.9);
        let c = 0.4 - 0.62 * dx;
        let ideal = ((1.0 + 0.9 * dx) * 0.5 - 0.5 * c * c) / (dx * dx);
        eprintln!("{r:?}: {n0} → {} particles, the area holds {ideal:.1}", fluid.len());
        // Before: the offset wall's first column 1.4 dx off it (0.9 dx off the ideal dx/2),
        // the wedge's 1.15 dx.
        assert!(r.gap_before > 0.85, "{r:?}");
        assert!(r.inserted > 0 && r.gap_after < 0.75, "{r:?}");
        // The water the lattice left out (4 % here) is put back to within a quarter.
        let missing = ideal - n0 as f64;
        assert!(missing > 40.0 && (fluid.len() as f64 - ideal).abs() < 0.25 * missing, "{} of {ideal}", fluid.len());
        // No two particles closer than 0.7 dx.
        let grid = Grid::new(dx, fluid.iter().copied());
        for (i, &p) in fluid.iter().enumerate() {
            grid.around(p, |j| {
                if j as usize != i {
                    let q = fluid[j as usize];
                    let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
                    assert!(d > 0.7 * dx, "{p:?} {q:?}: {}", d / dx);
                }
            });
        }
    }

    #[test]
    fn an_aligned_tank_is_left_as_the_lattice_made_it() {
        let dx = 0.02;
        let g = solid_geometry(&Shape::Polyline { points: vec![(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0)] }, 0.06);
        let before = fill_fluid(&[Region::Rectangle { min: (0.0, 0.0), max: (1.0, 0.5) }], dx, &[&g]);
        let walls: Vec<[f64; 2]> = sample_walls(&g.edges, |p| g.contains(p, 0.0), dx, 3, &mut Spacing::new(0.5 * dx))
            .iter()
            .map(|w| w.pos)
            .collect();
        let mut fluid = before.clone();
        let may_hold = |p: [f64; 2]| p[0] > 0.0 && p[0] < 1.0 && p[1] > 0.0 && p[1] < 0.5;
        let r = fill_gaps(&mut fluid, &walls, &[&g], may_hold, dx, 1.3 * dx);
        assert_eq!(r.inserted, 0, "{r:?}");
        assert_eq!(fluid, before);
        assert!(r.gap_before < 1e-9, "{r:?}");
    }
}
