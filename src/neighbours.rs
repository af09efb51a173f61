//! Neighbour search on a uniform cell grid (cell size ≥ the kernel support 2h).
//!
//! Particles are binned by a counting sort on their cell index, then every fluid particle
//! scans the 3×3 block of cells around its own. The result is a CSR list of pairs that
//! carries, per pair, the offset r_ij = r_i − r_j (minimum image across periodic sides), the
//! distance, W_ij and the gradient factor, so that every later stage reads kernel values
//! instead of recomputing them. The list is rebuilt once per time step into reused buffers.

use crate::kernel::Kernel;
use rayon::prelude::*;

/// A periodic direction: coordinates wrap into `[lo, hi)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    pub lo: f64,
    pub hi: f64,
}

/// One neighbour of a fluid particle.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pair {
    /// Index of the neighbour in the combined particle array (fluid first, then walls).
    pub j: u32,
    /// r_ij = r_i − r_j (m).
    pub rx: f64,
    pub ry: f64,
    /// W_ij.
    pub w: f64,
    /// ∇_i W_ij = r_ij · `fg`.
    pub fg: f64,
}

impl Pair {
    #[inline]
    pub fn r2(&self) -> f64 {
        self.rx * self.rx + self.ry * self.ry
    }
    /// ∇_i W_ij.
    #[inline]
    pub fn grad(&self) -> [f64; 2] {
        [self.rx * self.fg, self.ry * self.fg]
    }
}

/// Cell grid and the pair list, both reused across steps.
#[derive(Default)]
pub struct NeighbourList {
    pub offsets: Vec<usize>,
    pub pairs: Vec<Pair>,
    counts: Vec<usize>,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    /// Positions in `sorted` order.
    spos: Vec<[f64; 2]>,
    cursor: Vec<u32>,
    grid: Grid,
}

#[derive(Default, Clone, Copy, Debug)]
struct Grid {
    x0: f64,
    y0: f64,
    cs_x: f64,
    cs_y: f64,
    nx: usize,
    ny: usize,
    wrap_x: bool,
    wrap_y: bool,
}

/// Wraps a displacement into the minimum image.
#[inline]
fn min_image(d: f64, p: Option<Periodic>) -> f64 {
    match p {
        Some(p) => {
            let l = p.hi - p.lo;
            d - l * (d / l).round()
        }
        None => d,
    }
}

impl NeighbourList {
    pub fn new() -> Self {
        Self::default()
    }

    /// The first `nf` particles (the fluid) in the cell order of the last build: applying it
    /// as a permutation puts neighbours next to each other in memory.
    pub fn fluid_cell_order(&self, nf: usize, out: &mut Vec<u32>) -> bool {
        out.clear();
        out.extend(self.sorted.iter().copied().filter(|&i| (i as usize) < nf));
        out.len() == nf
    }

    /// Number of particles the list was built for (0 before the first build).
    pub fn queries(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// Neighbours of fluid particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[Pair] {
        &self.pairs[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Rebuilds the list for the first `n_query` particles of `pos` (the fluid) against all of
    /// `pos` (fluid and walls). Pairs with r ≥ 2h are dropped; the particle itself is kept
    /// (r = 0), because SPH sums such as Σ V W include the self term.
    pub fn build(
        &mut self,
        pos: &[[f64; 2]],
        n_query: usize,
        kernel: &Kernel,
        px: Option<Periodic>,
        py: Option<Periodic>,
    ) {
        let support = kernel.support();
        self.grid = make_grid(pos, support, px, py);
        let g = self.grid;
        let n = pos.len();
        self.cell_of.resize(n, 0);
        self.cell_of.par_iter_mut().zip(pos.par_iter()).for_each(|(c, p)| *c = g.cell(p) as u32);

        // Counting sort by cell: stable, so the order inside a cell is by index (deterministic).
        let ncell = g.nx * g.ny;
        self.cell_start.clear();
        self.cell_start.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.cursor.clear();
        self.cursor.extend_from_slice(&self.cell_start[..ncell]);
        self.sorted.resize(n, 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            let k = &mut self.cursor[c as usize];
            self.sorted[*k as usize] = i as u32;
            *k += 1;
        }

        // Positions in cell order: the three cells of a row of the 3×3 block are contiguous
        // there, so a query reads three runs of memory instead of nine scattered lookups. The
        // visiting order (row by row, cell by cell, by index inside a cell) is unchanged.
        self.spos.resize(n, [0.0; 2]);
        self.spos.par_iter_mut().zip(self.sorted.par_iter()).for_each(|(q, &j)| *q = pos[j as usize]);
        let scan = Scan {
            g,
            pos,
            cell_start: &self.cell_start,
            sorted: &self.sorted,
            spos: &self.spos,
            s2: support * support,
            px,
            py,
        };
        self.counts.resize(n_query, 0);
        self.counts.par_iter_mut().enumerate().for_each(|(i, c)| {
            let mut k = 0;
            scan.visit(i, &mut |_, _, _, _| k += 1);
            *c = k;
        });
        self.offsets.resize(n_query + 1, 0);
        self.offsets[0] = 0;
        for i in 0..n_query {
            self.offsets[i + 1] = self.offsets[i] + self.counts[i];
        }
        self.pairs.resize(self.offsets[n_query], Pair::default());
        let offsets = &self.offsets;
        // Each particle fills its own disjoint slice of the pair buffer, so the fill is parallel.
        par_fill(&mut self.pairs, offsets, |i, out| {
            let mut k = 0;
            scan.visit(i, &mut |j, rx, ry, r2| {
                let r = r2.sqrt();
                out[k] = Pair { j: j as u32, rx, ry, w: kernel.w(r), fg: kernel.grad_over_r(r) };
                k += 1;
            });
        });
    }
}

/// What a query needs to scan the 3×3 block of cells around a particle. The visitor is a
/// generic parameter, so the per-candidate callback is inlined in both passes of `build`.
struct Scan<'a> {
    g: Grid,
    pos: &'a [[f64; 2]],
    cell_start: &'a [u32],
    sorted: &'a [u32],
    spos: &'a [[f64; 2]],
    s2: f64,
    px: Option<Periodic>,
    py: Option<Periodic>,
}

impl Scan<'_> {
    /// Calls `f(j, rx, ry, r²)` for every particle j within the support of particle i.
    #[inline(always)]
    fn visit<F: FnMut(usize, f64, f64, f64)>(&self, i: usize, f: &mut F) {
        let g = &self.g;
        let p = self.pos[i];
        let (cx, cy) = g.coords(&p);
        for dy in -1i64..=1 {
            let Some(yy) = g.neighbour_index(cy as i64 + dy, g.ny, g.wrap_y) else {
                continue;
            };
            let row = yy * g.nx;
            let (lo, hi) = (cx as i64 - 1, cx as i64 + 1);
            if !g.wrap_x || (lo >= 0 && hi < g.nx as i64) {
                let (lo, hi) = (lo.max(0) as usize, (hi as usize).min(g.nx - 1));
                self.run(p, row + lo, row + hi, f);
            } else {
                for dx in -1i64..=1 {
                    if let Some(xx) = g.neighbour_index(cx as i64 + dx, g.nx, true) {
                        self.run(p, row + xx, row + xx, f);
                    }
                }
            }
        }
    }

    /// The particles of cells c0..=c1, which are contiguous in cell order.
    #[inline(always)]
    fn run<F: FnMut(usize, f64, f64, f64)>(&self, p: [f64; 2], c0: usize, c1: usize, f: &mut F) {
        let (k0, k1) = (self.cell_start[c0] as usize, self.cell_start[c1 + 1] as usize);
        for (&j, q) in self.sorted[k0..k1].iter().zip(&self.spos[k0..k1]) {
            let rx = min_image(p[0] - q[0], self.px);
            let ry = min_image(p[1] - q[1], self.py);
            let r2 = rx * rx + ry * ry;
            if r2 < self.s2 {
                f(j as usize, rx, ry, r2);
            }
        }
    }
}

/// Runs `f(i, slice_i)` in parallel over the per-particle slices `offsets[i]..offsets[i+1]`.
pub(crate) fn par_fill<T: Send, F: Fn(usize, &mut [T]) + Sync>(buf: &mut [T], offsets: &[usize], f: F) {
    fn rec<T: Send, F: Fn(usize, &mut [T]) + Sync>(buf: &mut [T], offsets: &[usize], lo: usize, hi: usize, f: &F) {
        if hi - lo <= 256 {
            let mut rest = buf;
            for i in lo..hi {
                let len = offsets[i + 1] - offsets[i];
                let (head, tail) = rest.split_at_mut(len);
                f(i, head);
                rest = tail;
            }
            return;
        }
        let mid = (lo + hi) / 2;
        let (a, b) = buf.split_at_mut(offsets[mid] - offsets[lo]);
        rayon::join(|| rec(a, offsets, lo, mid, f), || rec(b, offsets, mid, hi, f));
    }
    let n = offsets.len() - 1;
    if n > 0 {
        rec(buf, offsets, 0, n, &f);
    }
}

fn make_grid(pos: &[[f64; 2]], support: f64, px: Option<Periodic>, py: Option<Periodic>) -> Grid {
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in pos {
        xmin = xmin.min(p[0]);
        xmax = xmax.max(p[0]);
        ymin = ymin.min(p[1]);
        ymax = ymax.max(p[1]);
    }
    if pos.is_empty() {
        (xmin, xmax, ymin, ymax) = (0.0, 1.0, 0.0, 1.0);
    }
    let axis = |lo: f64, hi: f64, p: Option<Periodic>| -> (f64, f64, usize, bool) {
        match p {
            // A periodic side needs at least three cells, else a wrapped neighbour cell would
            // be visited twice.
            Some(p) => {
                let l = p.hi - p.lo;
                let n = ((l / support).floor() as usize).max(1);
                assert!(n >= 3, "periodic length {l} m must be at least 3 kernel supports");
                (p.lo, l / n as f64, n, true)
            }
            None => {
                let n = (((hi - lo) / support).floor() as usize + 1).max(1);
                (lo, support, n, false)
            }
        }
    };
    let (x0, cs_x, nx, wrap_x) = axis(xmin, xmax, px);
    let (y0, cs_y, ny, wrap_y) = axis(ymin, ymax, py);
    Grid { x0, y0, cs_x, cs_y, nx, ny, wrap_x, wrap_y }
}

impl Grid {
    #[inline]
    fn coords(&self, p: &[f64; 2]) -> (usize, usize) {
        let cx = ((p[0] - self.x0) / self.cs_x).floor();
        let cy = ((p[1] - self.y0) / self.cs_y).floor();
        let clamp = |c: f64, n: usize, wrap: bool| -> usize {
            if wrap {
                (c as i64).rem_euclid(n as i64) as usize
            } else {
                (c.max(0.0) as usize).min(n - 1)
            }
        };
        (clamp(cx, self.nx, self.wrap_x), clamp(cy, self.ny, self.wrap_y))
    }
    #[inline]
    fn cell(&self, p: &[f64; 2]) -> usize {
        let (cx, cy) = self.coords(p);
        cy * self.nx + cx
    }
    #[inline]
    fn neighbour_index(&self, c: i64, n: usize, wrap: bool) -> Option<usize> {
        if wrap {
            Some(c.rem_euclid(n as i64) as usize)
        } else if c < 0 || c >= n as i64 {
            None
        } else {
            Some(c as usize)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;

    fn brute(pos: &[[f64; 2]], i: usize, s: f64, px: Option<Periodic>) -> Vec<u32> {
        let mut v: Vec<u32> = (0..pos.len())
            .filter(|&j| {
                let dx = min_image(pos[i][0] - pos[j][0], px);
                let dy = pos[i][1] - pos[j][1];
                dx * dx + dy * dy < s * s
            })
            .map(|j| j as u32)
            .collect();
        v.sort();
        v
    }

    #[test]
    fn matches_brute_force_with_and_without_periodicity() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos: Vec<[f64; 2]> = (0..600).map(|_| [rnd(), 0.5 * rnd()]).collect();
        let k = Kernel::new(KernelKind::CubicSpline, 0.03);
        for px in [None, Some(Periodic { lo: 0.0, hi: 1.0 })] {
            let mut nl = NeighbourList::new();
            nl.build(&pos, 400, &k, px, None);
            for i in 0..400 {
                let mut got: Vec<u32> = nl.of(i).iter().map(|p| p.j).collect();
                got.sort();
                assert_eq!(got, brute(&pos, i, k.support(), px), "particle {i}");
                for p in nl.of(i) {
                    let q = pos[p.j as usize];
                    assert!((min_image(pos[i][0] - q[0], px) - p.rx).abs() < 1e-15);
                }
            }
        }
    }
}
