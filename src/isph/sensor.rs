//! Wall pressure sensors: the fluid's load on a patch of a fixed wall.

use super::Solver;
use crate::kernel::Kernel;
use crate::particles::{Owner, Particles};

/// The boundary particles a sensor reads, and the wall's unit normal into the fluid there.
#[derive(Clone, Debug, Default)]
pub struct SensorPatch {
    /// Indices of the patch's boundary particles, `w − nf`.
    pub walls: Vec<u32>,
    pub normal: [f64; 2],
    /// The patch's length along the wall: dx times the particles of one layer (m).
    pub length: f64,
    /// [`wall_kernel_integral`] for the patch's layers.
    pub c: f64,
}

/// c = Σ_{w} Σ_i V_w V_i ∇_i W_iw·(−n) per unit wall length on a lattice: fluid rows at
/// heights (m + ½) dx above a flat wall, the wall's layers at depths (k + ½) dx below it.
/// The continuum value is ½ (half the kernel's mass lies across the wall).
pub fn wall_kernel_integral(k: &Kernel, dx: f64, layers: usize) -> f64 {
    let n = (k.support() / dx).ceil() as i64 + 1;
    let layers = layers as i64;
    let mut c = 0.0;
    for kk in 0..layers {
        for m in 0..n {
            for l in -n..=n {
                // r_iw = r_i − r_w, n = +y into the fluid.
                let (x, y) = (l as f64 * dx, (m as f64 + 0.5) * dx + (kk as f64 + 0.5) * dx);
                let r = (x * x + y * y).sqrt();
                // ∇_i W·(−n) = −y f(r); per unit length: one wall column of width dx.
                c -= dx * dx * dx * dx * y * k.grad_over_r(r) / dx;
            }
        }
    }
    c
}

impl SensorPatch {
    /// The patch of a fixed solid's boundary particles centred on `at`: the nearest boundary
    /// particle gives the solid and its normal n; the patch is that solid's particles, of
    /// every layer, whose position along the tangent lies within `diameter`/2 of `at` and
    /// which lie behind the wall surface (on the solid's side of `at`, to within dx/2). The
    /// ends are inclusive (to round-off), so a patch on the lattice is centred on `at`.
    /// None if no fixed solid's particle lies within `diameter` of `at`.
    pub fn new(parts: &Particles, at: [f64; 2], diameter: f64, dx: f64, kernel: &Kernel) -> Option<Self> {
        let nf = parts.nf;
        let d2 = |w: usize| {
            let p = parts.pos[nf + w];
            (p[0] - at[0]).powi(2) + (p[1] - at[1]).powi(2)
        };
        let fixed = |w: usize| matches!(parts.wall_owner[w], Owner::Solid(_));
        let near = (0..parts.nw()).filter(|&w| fixed(w)).min_by(|&a, &b| d2(a).total_cmp(&d2(b)))?;
        if d2(near) > diameter * diameter + 4.0 * dx * dx {
            return None;
        }
        let (owner, n) = (parts.wall_owner[near], parts.wall_normal[near]);
        let t = [-n[1], n[0]];
        let walls = (0..parts.nw())
            .filter(|&w| {
                let r = parts.pos[nf + w];
                let rel = [r[0] - at[0], r[1] - at[1]];
                parts.wall_owner[w] == owner
                    && parts.wall_normal[w] == n
                    && (rel[0] * t[0] + rel[1] * t[1]).abs() <= 0.5 * diameter + 1e-6 * dx
                    && rel[0] * n[0] + rel[1] * n[1] <= 0.5 * dx
            })
            .map(|w| w as u32)
            .collect::<Vec<u32>>();
        let depth = |w: u32| (parts.wall_depth[w as usize] / dx).round() as i64;
        let mut layers: Vec<i64> = walls.iter().map(|&w| depth(w)).collect();
        layers.sort_unstable();
        layers.dedup();
        let length = dx * walls.len() as f64 / layers.len().max(1) as f64;
        let c = wall_kernel_integral(kernel, dx, layers.len());
        (length > 0.0).then_some(SensorPatch { walls, normal: n, length, c })
    }
}

impl Solver {
    /// Mean normal pressure on each patch over the last step (Pa):
    /// p = −Σ_{w∈patch} Σ_i V_i V_w 2 P_s,i ∇_i W_iw·n / (2 c L), the pairwise load of
    /// `body_loads` with the pair's pressure taken on the wall surface,
    /// P_s,i = P_i + ρ(g − a_w)·(r_s − r_i) (r_s the foot of i on the wall, the extrapolation
    /// the wall condition uses), L the patch length and c = [`wall_kernel_integral`],
    /// its lattice value of Σ_w Σ_i V_i V_w ∇W·(−n) per unit length (½ in the continuum).
    /// A uniform pressure on a flat wall of a lattice reads exactly. `member` is scratch: one
    /// flag per boundary particle.
    pub fn sensor_pressures(&self, parts: &Particles, patches: &[SensorPatch], member: &mut Vec<u16>, out: &mut [f64]) {
        let nf = parts.nf;
        member.clear();
        member.resize(parts.nw(), u16::MAX);
        for (k, patch) in patches.iter().enumerate() {
            for &w in &patch.walls {
                member[w as usize] = k as u16;
            }
        }
        out.iter_mut().for_each(|o| *o = 0.0);
        let v = parts.volume();
        let rho0 = parts.rho0;
        let off = self.wall_offset();
        for i in 0..nf {
            let carry = self.supported_row(i);
            for q in self.nl.of(i) {
                let j = q.j as usize;
                if j < nf || member[j - nf] == u16::MAX {
                    continue;
                }
                let w = j - nf;
                let (g, k) = (q.grad(), member[w] as usize);
                let (n, l, c) = (patches[k].normal, patches[k].length, patches[k].c);
                // Height of i above the wall surface: r_iw·n less the wall particle's depth.
                let hi = q.rx * n[0] + q.ry * n[1] - parts.wall_depth[w];
                let a = off.at(parts.wall_acc[w], carry);
                let ps = parts.p[i] - rho0 * hi * (a[0] * n[0] + a[1] * n[1]);
                out[k] -= v * v * 2.0 * ps * (g[0] * n[0] + g[1] * n[1]) / (2.0 * c * l);
            }
        }
    }
}
