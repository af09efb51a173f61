//! Neighbour search on a uniform cell grid (cell size ≥ half the kernel support 2h).
//!
//! Particles are binned by a counting sort on their cell index, then every fluid particle
//! scans the 5×5 block of cells around its own. The result is a list of pairs per fluid
//! particle that carries, per pair, the offset r_ij = r_i − r_j (minimum image across periodic
//! sides), W_ij and the gradient factor, so that every later stage reads kernel values instead
//! of recomputing them. The list is rebuilt once per time step into reused buffers.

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
    store: PairStore,
    cell_of: Vec<u32>,
    cell_start: Vec<u32>,
    sorted: Vec<u32>,
    /// Positions in `sorted` order.
    spos: Vec<[f64; 2]>,
    cursor: Vec<u32>,
    grid: Grid,
}

/// The pair buffer and where each query's pairs lie in it.
#[derive(Default)]
struct PairStore {
    /// Pairs of all queries, chunk by chunk in slots that may leave gaps between chunks.
    pairs: Vec<Pair>,
    /// `pairs[range[i].0..range[i].1]` are the neighbours of query i.
    range: Vec<(u32, u32)>,
    /// Pairs per chunk of queries in the last build; they size the next build's slots.
    chunk_pairs: Vec<usize>,
    /// Start of each chunk's slot in `pairs` (one more entry than chunks).
    slot: Vec<usize>,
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

    /// All particles in the cell order of the last build (what [`fluid_cell_order`] reads):
    /// a checkpoint saves it, because the next renumbering of the fluid follows it.
    ///
    /// [`fluid_cell_order`]: Self::fluid_cell_order
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Sets the cell order a resumed run's next renumbering follows; the pairs stay empty
    /// until the next build.
    pub fn restore_cell_order(&mut self, order: &[u32]) {
        self.sorted.clear();
        self.sorted.extend_from_slice(order);
    }

    /// Number of particles the list was built for (0 before the first build).
    pub fn queries(&self) -> usize {
        self.store.range.len()
    }

    /// Neighbours of fluid particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[Pair] {
        let (s, e) = self.store.range[i];
        &self.store.pairs[s as usize..e as usize]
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
        self.grid = make_grid(pos, n_query, support, px, py);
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

        // Positions in cell order: the five cells of a row of the 5×5 block are contiguous
        // there, so a query reads five runs of memory instead of 25 scattered lookups. The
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
        self.store.fill(&scan, n_query, kernel);
    }
}

impl PairStore {
    /// Finds and stores every query's pairs in one pass. Queries go in fixed chunks of
    /// `CHUNK` (so the result does not depend on the thread count), and each chunk writes
    /// into its own slot of `pairs`, sized from the chunk's pair count in the previous build
    /// plus slack. A chunk that outgrows its slot is redone into a slot appended at the end;
    /// its count sizes the next layout. A pass that only counted would cost as much as the
    /// fill itself, since both scan the same candidates.
    fn fill(&mut self, scan: &Scan, n_query: usize, kernel: &Kernel) {
        let nchunk = n_query.div_ceil(CHUNK);
        self.chunk_pairs.resize(nchunk, 0);
        self.slot.clear();
        let mut base = 0usize;
        for &c in &self.chunk_pairs {
            self.slot.push(base);
            base += c + c / 8 + 64;
        }
        self.slot.push(base);
        self.pairs.resize(base, Pair::default());
        self.range.resize(n_query, (0, 0));
        if nchunk == 0 {
            return;
        }
        let overflow = fill_slots(scan, kernel, &self.slot, &mut self.pairs, &mut self.range, &mut self.chunk_pairs, 0);
        if overflow == 0 {
            return;
        }
        // Slots for the chunks that did not fit, after the regular ones, in chunk order. This
        // allocates, but only when counts grow past the slack (the first build, a sudden
        // compression), never in a steady run.
        let mut redo: Vec<(usize, usize)> = Vec::with_capacity(overflow);
        let mut end = base;
        for (c, &count) in self.chunk_pairs.iter().enumerate() {
            if count > self.slot[c + 1] - self.slot[c] {
                redo.push((c, end));
                end += count;
            }
        }
        self.pairs.resize(end, Pair::default());
        let (_, mut tail) = self.pairs.split_at_mut(base);
        let mut jobs = Vec::with_capacity(redo.len());
        let mut ranges: Vec<&mut [(u32, u32)]> = self.range.chunks_mut(CHUNK).collect();
        for &(c, start) in redo.iter().rev() {
            let (rest, out) = tail.split_at_mut(start - base);
            tail = rest;
            jobs.push((c, start, out, std::mem::take(&mut ranges[c])));
        }
        jobs.par_iter_mut().for_each(|(c, start, out, range)| {
            fill_chunk(scan, kernel, *c * CHUNK, *start, out, range);
        });
    }
}

/// Queries per chunk of the single-pass fill.
const CHUNK: usize = 128;

/// Fills chunks `c0..c0 + counts.len()` into their slots (`pairs` starts at slot `c0`),
/// splitting the chunk range in halves across threads; returns how many chunks overflowed.
fn fill_slots(
    scan: &Scan,
    kernel: &Kernel,
    slot: &[usize],
    pairs: &mut [Pair],
    range: &mut [(u32, u32)],
    counts: &mut [usize],
    c0: usize,
) -> usize {
    let nc = counts.len();
    if nc == 1 {
        counts[0] = fill_chunk(scan, kernel, c0 * CHUNK, slot[c0], pairs, range);
        return (counts[0] > pairs.len()) as usize;
    }
    let mid = nc / 2;
    let (pa, pb) = pairs.split_at_mut(slot[c0 + mid] - slot[c0]);
    let (ra, rb) = range.split_at_mut(mid * CHUNK);
    let (ca, cb) = counts.split_at_mut(mid);
    let (a, b) = rayon::join(
        || fill_slots(scan, kernel, slot, pa, ra, ca, c0),
        || fill_slots(scan, kernel, slot, pb, rb, cb, c0 + mid),
    );
    a + b
}

/// Fills the pairs of queries `first..first + range.len()` into `out` (which starts at
/// `start` in the pair buffer) and returns how many there are; past the end of `out` it
/// only counts, and the caller redoes the chunk in a larger slot.
fn fill_chunk(
    scan: &Scan,
    kernel: &Kernel,
    first: usize,
    start: usize,
    out: &mut [Pair],
    range: &mut [(u32, u32)],
) -> usize {
    let cap = out.len();
    let mut k = 0usize;
    for (q, rg) in range.iter_mut().enumerate() {
        let k0 = k;
        // Every candidate is written and the cursor moves only for those inside the support:
        // no branch on the distance test, which fails for about half the candidates. `w`
        // holds r² until the kernel pass below.
        scan.visit(first + q, &mut |j, rx, ry, r2, inside| {
            if k < cap {
                out[k] = Pair { j: j as u32, rx, ry, w: r2, fg: 0.0 };
            }
            k += inside as usize;
        });
        for p in &mut out[k0.min(cap)..k.min(cap)] {
            (p.w, p.fg) = kernel.w_and_grad_over_r(p.w.sqrt());
        }
        *rg = ((start + k0) as u32, (start + k) as u32);
    }
    k
}

/// What a query needs to scan the 5×5 block of cells around a particle. The visitor is a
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
    /// Calls `f(j, rx, ry, r², inside)` for every candidate j of particle i (the particles of
    /// the cell block around it), `inside` telling whether j is within the support.
    #[inline(always)]
    fn visit<F: FnMut(usize, f64, f64, f64, bool)>(&self, i: usize, f: &mut F) {
        let g = &self.g;
        let p = self.pos[i];
        let (cx, cy) = g.coords(&p);
        let m = CELLS_PER_SUPPORT;
        for dy in -m..=m {
            let Some(yy) = g.neighbour_index(cy as i64 + dy, g.ny, g.wrap_y) else {
                continue;
            };
            let row = yy * g.nx;
            let (lo, hi) = (cx as i64 - m, cx as i64 + m);
            if !g.wrap_x || (lo >= 0 && hi < g.nx as i64) {
                let (lo, hi) = (lo.max(0) as usize, (hi as usize).min(g.nx - 1));
                self.run(p, row + lo, row + hi, f);
            } else {
                for dx in -m..=m {
                    if let Some(xx) = g.neighbour_index(cx as i64 + dx, g.nx, true) {
                        self.run(p, row + xx, row + xx, f);
                    }
                }
            }
        }
    }

    /// The particles of cells c0..=c1, which are contiguous in cell order.
    #[inline(always)]
    fn run<F: FnMut(usize, f64, f64, f64, bool)>(&self, p: [f64; 2], c0: usize, c1: usize, f: &mut F) {
        let (k0, k1) = (self.cell_start[c0] as usize, self.cell_start[c1 + 1] as usize);
        for (&j, q) in self.sorted[k0..k1].iter().zip(&self.spos[k0..k1]) {
            let rx = min_image(p[0] - q[0], self.px);
            let ry = min_image(p[1] - q[1], self.py);
            let r2 = rx * rx + ry * ry;
            f(j as usize, rx, ry, r2, r2 < self.s2);
        }
    }
}

/// Cells per kernel support: a query scans the (2m+1)² block around its cell. With m = 2 the
/// block covers 25h² against 36h² for m = 1, so a third fewer candidates are tested, for five
/// contiguous runs of memory per query instead of three.
const CELLS_PER_SUPPORT: i64 = 2;

/// The grid over the particles' bounding box, but no further than the walls' box widened by
/// its own size on every side: a droplet that leaves over a wall and falls for seconds (to
/// y = −500 m in the Python tests' splash scene run to 11 s) would otherwise stretch the grid
/// to millions of cells, cleared and scanned every step (560 s of a 570 s run). Particles
/// beyond it fall into the border cells ([`Grid::coords`] clamps), which keeps every pair:
/// clamping moves no two points further apart.
fn make_grid(pos: &[[f64; 2]], n_query: usize, support: f64, px: Option<Periodic>, py: Option<Periodic>) -> Grid {
    let cell = support / CELLS_PER_SUPPORT as f64;
    let bbox = |ps: &[[f64; 2]]| {
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in ps {
            xmin = xmin.min(p[0]);
            xmax = xmax.max(p[0]);
            ymin = ymin.min(p[1]);
            ymax = ymax.max(p[1]);
        }
        (xmin, xmax, ymin, ymax)
    };
    let (mut xmin, mut xmax, mut ymin, mut ymax) = bbox(pos);
    if pos.is_empty() {
        (xmin, xmax, ymin, ymax) = (0.0, 1.0, 0.0, 1.0);
    }
    if pos.len() > n_query {
        let (wx0, wx1, wy0, wy1) = bbox(&pos[n_query..]);
        let l = (wx1 - wx0).max(wy1 - wy0).max(support);
        xmin = xmin.max(wx0 - l);
        xmax = xmax.min(wx1 + l).max(xmin);
        ymin = ymin.max(wy0 - l);
        ymax = ymax.min(wy1 + l).max(ymin);
    }
    let axis = |lo: f64, hi: f64, p: Option<Periodic>| -> (f64, f64, usize, bool) {
        match p {
            // A periodic side needs at least 2m + 1 cells, else a wrapped neighbour cell would
            // be visited twice.
            Some(p) => {
                let l = p.hi - p.lo;
                assert!(l >= 3.0 * support, "periodic length {l} m must be at least 3 kernel supports");
                let n = ((l / cell).floor() as usize).max(1);
                (p.lo, l / n as f64, n, true)
            }
            None => {
                let n = (((hi - lo) / cell).floor() as usize + 1).max(1);
                (lo, cell, n, false)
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

    /// `n` points uniform in [0, 1) × [0, height) from a fixed linear congruential sequence.
    fn random_points(n: usize, mut seed: u64, height: f64) -> Vec<[f64; 2]> {
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| [rnd(), height * rnd()]).collect()
    }

    #[test]
    fn matches_brute_force_with_and_without_periodicity() {
        let pos = random_points(600, 12345, 0.5);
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

    /// Rebuilds into the slots of an earlier build: counts that grow past a slot's slack
    /// (a compressed cloud) take the redo path, counts that shrink leave gaps.
    #[test]
    fn rebuilds_match_brute_force_as_counts_grow_and_shrink() {
        let base = random_points(1500, 987, 1.0);
        let k = Kernel::new(KernelKind::WendlandC2, 0.02);
        let mut nl = NeighbourList::new();
        // The second cloud squeezes the left half of the queries only, so some chunks
        // overflow while others keep their slots.
        let squeeze = |f: f64| -> Vec<[f64; 2]> {
            base.iter().enumerate().map(|(i, p)| if i < 500 { [p[0] * f, p[1] * f] } else { *p }).collect()
        };
        nl.build(&base, 0, &k, None, None);
        assert_eq!(nl.queries(), 0);
        for pos in [squeeze(1.0), squeeze(0.5), squeeze(1.0), squeeze(0.3)] {
            nl.build(&pos, 1000, &k, None, None);
            assert_eq!(nl.queries(), 1000);
            for i in 0..1000 {
                let mut got: Vec<u32> = nl.of(i).iter().map(|p| p.j).collect();
                got.sort();
                assert_eq!(got, brute(&pos, i, k.support(), None), "particle {i}");
                for p in nl.of(i) {
                    let q = pos[p.j as usize];
                    assert!((pos[i][0] - q[0] - p.rx).abs() < 1e-15 && (pos[i][1] - q[1] - p.ry).abs() < 1e-15);
                    let r = p.r2().sqrt();
                    assert!((p.w - k.w(r)).abs() <= 1e-12 * k.w0());
                }
            }
        }
    }
}
