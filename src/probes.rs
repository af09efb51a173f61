//! What users measure: wave gauges, the dam-break front and column height, pressure probes,
//! free-surface profiles and run-up. Probes read the particles and never change them.

use crate::kernel::Kernel;
use crate::particles::{Particles, SurfaceFlag};
use crate::scene::FrontProbe;
use rayon::prelude::*;

/// Kernel-interpolated fluid fraction φ(x) = Σ_f V_f W(x − x_f) over fluid particles: ≈ 1
/// inside the fluid, ≈ ½ on its surface, 0 outside the support of every particle.
pub fn fluid_fraction(parts: &Particles, k: &Kernel, x: [f64; 2], candidates: &[u32]) -> f64 {
    let v = parts.volume();
    candidates
        .iter()
        .map(|&i| {
            let p = parts.pos[i as usize];
            let r = ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt();
            v * k.w(r)
        })
        .sum()
}

/// Free-surface height at `x`: the highest y where the fluid fraction crosses ½, found by
/// stepping down from above the highest fluid particle in the column |x_f − x| < 2h in
/// steps of h/4 and refining the crossing by bisection. `None` where no fluid is there (a
/// dry gauge), never a made-up number.
pub fn surface_height(parts: &Particles, k: &Kernel, x: f64, scratch: &mut Vec<u32>) -> Option<f64> {
    let s = k.support();
    scratch.clear();
    let mut top = f64::MIN;
    let mut bottom = f64::MAX;
    for i in 0..parts.nf {
        let p = parts.pos[i];
        if (p[0] - x).abs() < s && parts.flag[i] != SurfaceFlag::Isolated {
            scratch.push(i as u32);
            if (p[0] - x).abs() < 0.5 * s {
                top = top.max(p[1]);
                bottom = bottom.min(p[1]);
            }
        }
    }
    if top == f64::MIN {
        return None;
    }
    let phi = |y: f64| fluid_fraction(parts, k, [x, y], scratch);
    let step = 0.25 * k.h;
    let mut hi = top + s;
    let mut y = hi;
    while y > bottom - s {
        if phi(y) >= 0.5 {
            let mut lo = y;
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                if phi(mid) >= 0.5 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return Some(0.5 * (lo + hi));
        }
        hi = y;
        y -= step;
    }
    None
}

/// Dam-break front: the largest distance from the back wall reached by the fluid body
/// connected to it, plus half a particle spacing (a particle stands for a cell of width dx).
/// Returns (front, column height at the back wall), both measured from the wall and bed.
///
/// Connected means no gap wider than 2h in the sorted x positions of fluid particles, or,
/// where `wets` is given, wetting a solid: a fluid particle with a boundary particle within
/// 2h ahead of the connected body still belongs to the front. The tip of a dry-bed surge is
/// a film that thins to nothing (Ritter's depth (2c0 − x/t)²/9g); once it is thinner than
/// about dx/3 a Lagrangian discretisation can only show it as bed particles more than 2h
/// apart, moving with the flow (at Ritter's 2·sqrt(gH) in the paper's case), not as spray.
/// Fluid in the air ahead of the body (spray, droplets) touches no solid and is left out.
pub fn front_and_column(
    parts: &Particles,
    dx: f64,
    h: f64,
    probe: &FrontProbe,
    wets: Option<&dyn Fn(usize) -> bool>,
    scratch: &mut Vec<(f64, u32)>,
) -> (f64, f64) {
    let (wall_x, bed_y) = (probe.wall_x, probe.bed_y);
    let sign = if probe.positive { 1.0 } else { -1.0 };
    scratch.clear();
    scratch.extend(parts.pos[..parts.nf].iter().enumerate().map(|(i, p)| (sign * (p[0] - wall_x), i as u32)));
    scratch.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut front = scratch.first().map(|s| s.0).unwrap_or(0.0);
    let mut k = 1;
    while k < scratch.len() && scratch[k].0 - scratch[k - 1].0 <= 2.0 * h {
        front = scratch[k].0;
        k += 1;
    }
    if let Some(wets) = wets {
        if let Some(s) = scratch[k.min(scratch.len())..].iter().rev().find(|s| wets(s.1 as usize)) {
            front = front.max(s.0);
        }
    }
    let column = parts.pos[..parts.nf]
        .iter()
        .filter(|p| sign * (p[0] - wall_x) < 2.0 * dx)
        .map(|p| p[1] - bed_y)
        .fold(f64::NAN, f64::max);
    (front + 0.5 * dx, column + 0.5 * dx)
}

/// Pressure at a point: Shepard-normalised kernel interpolation over fluid particles,
/// P(x) = Σ_f V_f P_f W / Σ_f V_f W; `None` where no fluid particle is within 2h.
pub fn pressure_at(parts: &Particles, k: &Kernel, x: [f64; 2]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    let v = parts.volume();
    for i in 0..parts.nf {
        let p = parts.pos[i];
        let r = ((p[0] - x[0]).powi(2) + (p[1] - x[1]).powi(2)).sqrt();
        let w = k.w(r);
        if w > 0.0 {
            num += v * parts.p[i] * w;
            den += v * w;
        }
    }
    (den > 0.0).then(|| num / den)
}

/// The fluid's shape as an ellipse of the same second moments: centroid x_c, and the
/// semi-axes a ≥ b and the angle of a from the eigen-decomposition of the covariance
/// C = ⟨(x − x_c)(x − x_c)ᵀ⟩ over the fluid particles (equal masses). A uniform ellipse of
/// semi-axes a, b has eigenvalues a²/4 and b²/4, so a = 2√λ₁, b = 2√λ₂. The particles' own
/// cells add (dx·s)²/12 to each eigenvalue, s the cell's stretch: 2e-4 of a² at Monaghan's
/// drop's end (dx = R/40), left uncorrected. `half_span` is half the particles' extent in x
/// and y, which lags a semi-axis by about half a (stretched) spacing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluidEllipse {
    pub centre: [f64; 2],
    pub semi_major: f64,
    pub semi_minor: f64,
    /// Angle of the major axis from +x (rad), in (−π/2, π/2].
    pub angle: f64,
    pub half_span: [f64; 2],
}

pub fn fluid_ellipse(parts: &Particles) -> Option<FluidEllipse> {
    let nf = parts.nf;
    if nf == 0 {
        return None;
    }
    let n = nf as f64;
    let pos = &parts.pos[..nf];
    let c = pos.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let c = [c[0] / n, c[1] / n];
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in pos {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
        for d in 0..2 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let (sxx, syy, sxy) = (sxx / n, syy / n, sxy / n);
    let mean = 0.5 * (sxx + syy);
    let r = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some(FluidEllipse {
        centre: c,
        semi_major: 2.0 * (mean + r).sqrt(),
        semi_minor: 2.0 * (mean - r).max(0.0).sqrt(),
        angle,
        half_span: [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])],
    })
}

/// Share of the fluid particles a connected body of water must hold to count for
/// [`runup_of_water`]: the water of a reservoir or a dam break is one body; a splash, a droplet
/// or a particle skating up a wall is not.
pub const WATER_BODY_SHARE: f64 = 0.05;

/// Which fluid particles belong to a body of water: the connected sets of fluid particles,
/// linked where two lie within 2·dx of each other, that hold at least [`WATER_BODY_SHARE`]
/// of the fluid. Union–find over a grid of 2·dx cells (sorted, so deterministic). A run keeps
/// one of these and its buffers between probe samples ([`WaterBodies::find`]).
#[derive(Default)]
pub struct WaterBodies {
    order: Vec<((i64, i64), u32)>,
    parent: Vec<u32>,
    size: Vec<usize>,
    water: Vec<bool>,
}

impl WaterBodies {
    /// One flag per fluid particle: whether it belongs to a body of water.
    pub fn find(&mut self, parts: &Particles, dx: f64) -> &[bool] {
        let nf = parts.nf;
        let link = 2.0 * dx;
        let pos = &parts.pos[..nf];
        let cell = |p: [f64; 2]| ((p[0] / link).floor() as i64, (p[1] / link).floor() as i64);
        let (order, parent) = (&mut self.order, &mut self.parent);
        order.clear();
        order.extend(pos.iter().enumerate().map(|(i, &p)| (cell(p), i as u32)));
        order.sort_unstable();
        parent.clear();
        parent.extend(0..nf as u32);
        fn root(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                parent[i as usize] = parent[parent[i as usize] as usize];
                i = parent[i as usize];
            }
            i
        }
        let l2 = link * link;
        for &(c, i) in order.iter() {
            // Each pair once: the cell itself (j > i) and the four cells after it in (y, x) order.
            for (ex, ey) in [(0, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                let key = (c.0 + ex, c.1 + ey);
                let start = order.partition_point(|o| o.0 < key);
                for &(_, j) in order[start..].iter().take_while(|o| o.0 == key) {
                    if (ex, ey) == (0, 0) && j <= i {
                        continue;
                    }
                    let (a, b) = (pos[i as usize], pos[j as usize]);
                    if (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) < l2 {
                        let (ri, rj) = (root(parent, i), root(parent, j));
                        if ri != rj {
                            parent[ri.max(rj) as usize] = ri.min(rj);
                        }
                    }
                }
            }
        }
        self.size.clear();
        self.size.resize(nf, 0);
        for i in 0..nf as u32 {
            let r = root(parent, i);
            self.size[r as usize] += 1;
        }
        let min = ((WATER_BODY_SHARE * nf as f64).ceil() as usize).max(1);
        self.water.clear();
        let size = &self.size;
        self.water.extend((0..nf as u32).map(|i| size[root(parent, i) as usize] >= min));
        &self.water
    }
}

/// [`WaterBodies::find`] with buffers of its own.
pub fn water_bodies(parts: &Particles, dx: f64) -> Vec<bool> {
    WaterBodies::default().find(parts, dx).to_vec()
}

/// Run-up on a boundary: the highest y of a fluid particle within 1.5·dx of any of the given
/// boundary particles (those of one solid), counting every fluid particle, a stray one
/// included. The solid's particles are binned in cells of 1.5·dx, so a fluid particle is
/// tested against the 3×3 cells around it, and particles outside the solid's bounding box
/// (grown by 1.5·dx) are not tested at all.
pub fn runup(parts: &Particles, dx: f64, walls: &[u32]) -> Option<f64> {
    runup_among(parts, dx, walls, None)
}

/// [`runup`] over the particles of a body of water only (`water` from [`water_bodies`]): a
/// particle or droplet cut off from the water, skating along the solid, does not count.
pub fn runup_of_water(parts: &Particles, dx: f64, walls: &[u32], water: &[bool]) -> Option<f64> {
    runup_among(parts, dx, walls, Some(water))
}

fn runup_among(parts: &Particles, dx: f64, walls: &[u32], keep: Option<&[bool]>) -> Option<f64> {
    if walls.is_empty() {
        return None;
    }
    let reach = 1.5 * dx;
    let r2 = reach * reach;
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for &w in walls {
        let q = parts.pos[w as usize];
        for d in 0..2 {
            lo[d] = lo[d].min(q[d]);
            hi[d] = hi[d].max(q[d]);
        }
    }
    let cell = |p: [f64; 2]| (((p[0] - lo[0]) / reach).floor() as i64, ((p[1] - lo[1]) / reach).floor() as i64);
    let mut bins: Vec<((i64, i64), [f64; 2])> =
        walls.iter().map(|&w| (cell(parts.pos[w as usize]), parts.pos[w as usize])).collect();
    bins.sort_unstable_by_key(|b| b.0);
    let near = |p: [f64; 2]| -> bool {
        if p[0] < lo[0] - reach || p[0] > hi[0] + reach || p[1] < lo[1] - reach || p[1] > hi[1] + reach {
            return false;
        }
        let (cx, cy) = cell(p);
        (-1..=1).any(|ey| {
            (-1..=1).any(|ex| {
                let c = (cx + ex, cy + ey);
                let start = bins.partition_point(|b| b.0 < c);
                bins[start..]
                    .iter()
                    .take_while(|b| b.0 == c)
                    .any(|b| (p[0] - b.1[0]).powi(2) + (p[1] - b.1[1]).powi(2) < r2)
            })
        })
    };
    // A maximum is exact in any order, so the parallel reduction is deterministic.
    parts.pos[..parts.nf]
        .par_iter()
        .enumerate()
        .filter(|&(i, &p)| keep.is_none_or(|k| k[i]) && near(p))
        .map(|(_, p)| p[1])
        .reduce_with(f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    /// The binned run-up equals the brute-force search: highest fluid particle within 1.5 dx
    /// of any particle of the solid.
    #[test]
    fn runup_matches_brute_force() {
        let dx = 0.02;
        let mut parts = column(dx, 1.0, 0.6);
        let nf = parts.nf;
        // A 15° slope of boundary particles from (0.6, 0.2) upwards, inside and above the water.
        let walls: Vec<u32> = (0..60)
            .map(|k| {
                let s = k as f64 * dx;
                parts.pos.push([0.6 + s * 15f64.to_radians().cos(), 0.2 + s * 15f64.to_radians().sin()]);
                (nf + k) as u32
            })
            .collect();
        let r2 = (1.5 * dx) * (1.5 * dx);
        let brute = (0..nf)
            .filter(|&i| {
                walls.iter().any(|&w| {
                    let (p, q) = (parts.pos[i], parts.pos[w as usize]);
                    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) < r2
                })
            })
            .map(|i| parts.pos[i][1])
            .fold(None, |m: Option<f64>, y| Some(m.map_or(y, |m| m.max(y))));
        assert!(brute.is_some());
        assert_eq!(runup(&parts, dx, &walls), brute);
        assert_eq!(runup(&parts, dx, &[]), None);
        // All of the column is one body of water: the same run-up.
        let water = water_bodies(&parts, dx);
        assert!(water.iter().all(|&w| w));
        assert_eq!(runup_of_water(&parts, dx, &walls, &water), brute);
    }

    /// A particle skating up the slope, 3 dx from the water, is run-up for [`runup`] and not
    /// for [`runup_of_water`]; a film reaching up the slope from the water, one particle thick
    /// and dx apart, is run-up for both.
    #[test]
    fn a_stray_particle_is_not_run_up() {
        let dx = 0.02;
        let mut parts = column(dx, 1.0, 0.2);
        let (c, sn) = (15f64.to_radians().cos(), 15f64.to_radians().sin());
        let slope = |s: f64| [1.0 + s * c, s * sn];
        // The film: from the water's corner up the slope, dx apart, 0.6 dx off the face.
        let off = |p: [f64; 2]| [p[0] - 0.6 * dx * sn, p[1] + 0.6 * dx * c];
        let film: Vec<[f64; 2]> = (0..20).map(|k| off(slope((0.5 + k as f64) * dx))).collect();
        let film_top = film.last().unwrap()[1];
        // 4 dx further up the slope than the film's tip: beyond the 2 dx link.
        let stray = off(slope((0.5 + 19.0 + 4.0) * dx));
        let nf0 = parts.nf;
        parts.pos.truncate(nf0);
        parts.pos.extend(film.iter().copied());
        parts.pos.push(stray);
        parts.nf = parts.pos.len();
        let nf = parts.nf;
        let walls: Vec<u32> = (0..200)
            .map(|k| {
                parts.pos.push(slope(k as f64 * 0.5 * dx));
                (nf + k) as u32
            })
            .collect();
        let water = water_bodies(&parts, dx);
        assert!(!water[nf - 1], "the stray particle joined the water");
        assert!(water[..nf - 1].iter().all(|&w| w), "the film left the water");
        assert_eq!(runup(&parts, dx, &walls), Some(stray[1]));
        let r = runup_of_water(&parts, dx, &walls, &water).unwrap();
        assert!((r - film_top).abs() < 1e-12, "run-up {r}, film top {film_top}");
    }

    fn column(dx: f64, w: f64, hgt: f64) -> Particles {
        let mut pos = vec![];
        let (nx, ny) = ((w / dx).round() as usize, (hgt / dx).round() as usize);
        for j in 0..ny {
            for i in 0..nx {
                pos.push([(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx]);
            }
        }
        let n = pos.len();
        Particles {
            nf: n,
            vel: vec![[0.0; 2]; n],
            p: vec![0.0; n],
            rho: vec![1000.0; n],
            flag: vec![SurfaceFlag::Interior; n],
            acc: vec![[0.0; 2]; n],
            pos,
            mass: 1000.0 * dx * dx,
            rho0: 1000.0,
            ..Default::default()
        }
    }

    #[test]
    fn gauge_reads_column_height() {
        let dx = 0.01;
        let parts = column(dx, 1.0, 0.3);
        let k = Kernel::new(KernelKind::CubicSpline, 1.3 * dx);
        let mut s = vec![];
        let y = surface_height(&parts, &k, 0.5, &mut s).unwrap();
        assert!((y - 0.3).abs() < 0.5 * dx, "surface at {y}");
        assert!(surface_height(&parts, &k, 2.0, &mut s).is_none(), "dry gauge");
    }

    #[test]
    fn front_of_column_is_its_width() {
        let dx = 0.01;
        let parts = column(dx, 0.2, 0.4);
        let mut s = vec![];
        let (f, c) = front_and_column(&parts, dx, 1.3 * dx, &FrontProbe::default(), None, &mut s);
        assert!((f - 0.2).abs() < 1e-9 && (c - 0.4).abs() < 1e-9, "{f} {c}");
    }

    /// A column with a sparse bed film ahead of it (particles 5h apart on the bed) and a
    /// droplet in the air further on: the film belongs to the front when wetting counts,
    /// the droplet never does.
    #[test]
    fn bed_film_counts_and_spray_does_not() {
        let dx = 0.01;
        let h = 1.3 * dx;
        let mut parts = column(dx, 0.2, 0.4);
        let film: Vec<[f64; 2]> = (1..=4).map(|k| [0.2 + k as f64 * 5.0 * h, 0.5 * dx]).collect();
        let tip = film[3][0];
        for p in film.iter().chain(std::iter::once(&[tip + 0.3, 0.2])) {
            parts.pos.push(*p);
            parts.vel.push([0.0; 2]);
            parts.p.push(0.0);
            parts.rho.push(1000.0);
            parts.flag.push(SurfaceFlag::Interior);
            parts.acc.push([0.0; 2]);
        }
        parts.nf = parts.pos.len();
        // "Wets a solid": within 2h of the bed y = 0.
        let pos = parts.pos.clone();
        let wets = move |i: usize| pos[i][1] < 2.0 * h;
        let mut s = vec![];
        let (f, _) = front_and_column(&parts, dx, h, &FrontProbe::default(), Some(&wets), &mut s);
        assert!((f - (tip + 0.5 * dx)).abs() < 1e-9, "front {f}, film tip {tip}");
        let (f, _) = front_and_column(&parts, dx, h, &FrontProbe::default(), None, &mut s);
        assert!((f - 0.2).abs() < 1e-9, "without wetting the front stops at the first gap: {f}");
    }

    /// A lattice cut to a rotated ellipse (a = 1.5, b = 0.6, 0.4 rad, dx = 0.01) reads back
    /// its semi-axes within 0.1 % and its angle within 1e-3 rad.
    #[test]
    fn ellipse_of_a_lattice_ellipse() {
        let (a, b, th, dx) = (1.5f64, 0.6, 0.4f64, 0.01);
        let mut pos = vec![];
        let n = (a / dx).ceil() as i64 + 1;
        for j in -n..=n {
            for i in -n..=n {
                let (x, y) = (i as f64 * dx, j as f64 * dx);
                let (u, v) = (x * th.cos() + y * th.sin(), -x * th.sin() + y * th.cos());
                if (u / a).powi(2) + (v / b).powi(2) <= 1.0 {
                    pos.push([x + 3.0, y - 1.0]);
                }
            }
        }
        let nf = pos.len();
        let parts = Particles { nf, pos, ..Default::default() };
        let e = fluid_ellipse(&parts).unwrap();
        assert!((e.semi_major / a - 1.0).abs() < 1e-3 && (e.semi_minor / b - 1.0).abs() < 1e-3, "{e:?}");
        assert!(
            (e.angle - th).abs() < 1e-3 && (e.centre[0] - 3.0).abs() < 1e-9 && (e.centre[1] + 1.0).abs() < 1e-9,
            "{e:?}"
        );
        assert!(fluid_ellipse(&Particles::default()).is_none());
    }
}
