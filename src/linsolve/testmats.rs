//! Test matrices: a 5-point grid Laplacian and an SPH-like kernel Laplacian.

use super::csr::CsrMatrix;

/// Minimal 64-bit LCG (Knuth MMIX constants): deterministic, no rand crate.
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// 5-point Laplacian on an n×n grid, Dirichlet (eliminated ghost) above the
/// top row only, homogeneous Neumann on the other three sides.
/// `dirichlet == false` gives the pure-Neumann singular matrix.
pub fn grid_laplacian(n: usize, dirichlet: bool) -> CsrMatrix {
    let id = |i: usize, j: usize| j * n + i;
    let mut t = Vec::with_capacity(5 * n * n);
    for j in 0..n {
        for i in 0..n {
            let k = id(i, j);
            let mut d = 0.0;
            let mut nb = |ii: usize, jj: usize, t: &mut Vec<(usize, usize, f64)>| {
                t.push((k, id(ii, jj), -1.0));
                d += 1.0;
            };
            if i > 0 {
                nb(i - 1, j, &mut t);
            }
            if i + 1 < n {
                nb(i + 1, j, &mut t);
            }
            if j > 0 {
                nb(i, j - 1, &mut t);
            }
            if j + 1 < n {
                nb(i, j + 1, &mut t);
            } else if dirichlet {
                d += 1.0;
            }
            t.push((k, k, d));
        }
    }
    CsrMatrix::from_triplets(n * n, &t)
}

/// Derivative of the 2D cubic spline kernel (support 2h), dW/dr.
fn dw_dr(r: f64, h: f64) -> f64 {
    let sigma = 10.0 / (7.0 * std::f64::consts::PI * h * h);
    let q = r / h;
    if q < 1.0 {
        sigma / h * (-3.0 * q + 2.25 * q * q)
    } else if q < 2.0 {
        -0.75 * sigma / h * (2.0 - q) * (2.0 - q)
    } else {
        0.0
    }
}

/// SPH-like PPE matrix: an `nx × (ny + 2)` lattice (dx = 1) jittered by
/// ±0.2 dx; the top two lattice rows are free-surface (Dirichlet) particles,
/// eliminated so that their weights stay on the diagonal. Shao & Lo weights
/// w_ij = −2 V (r_ij·∇W_ij) / (r_ij² + 0.01 h²), h = 1.3 dx, radius 2.6 dx.
/// Unknowns are numbered row by row (a cell-sorted particle order).
/// `dirichlet == false` keeps the top rows as unknowns → singular matrix.
pub fn sph_laplacian(nx: usize, ny: usize, seed: u64, dirichlet: bool) -> CsrMatrix {
    let (dx, h) = (1.0, 1.3);
    let rad = 2.0 * h;
    let nyt = ny + 2;
    let mut rng = Lcg(seed);
    let mut pos = Vec::with_capacity(nx * nyt);
    for j in 0..nyt {
        for i in 0..nx {
            let jx = (rng.next_f64() - 0.5) * 0.4 * dx;
            let jy = (rng.next_f64() - 0.5) * 0.4 * dx;
            pos.push((i as f64 * dx + jx, j as f64 * dx + jy));
        }
    }
    let np = pos.len();
    let unknown = |p: usize| !dirichlet || p < nx * ny;
    let nu = if dirichlet { nx * ny } else { np };
    // Cell list with cell size = radius.
    let (cx, cy) = ((nx as f64 / rad).ceil() as usize + 2, (nyt as f64 / rad).ceil() as usize + 2);
    let cell = |x: f64, y: f64| (((x + rad) / rad) as usize, ((y + rad) / rad) as usize);
    let mut cells: Vec<Vec<usize>> = vec![Vec::new(); cx * cy];
    for (p, &(x, y)) in pos.iter().enumerate() {
        let (a, b) = cell(x, y);
        cells[b * cx + a].push(p);
    }
    let vol = dx * dx;
    let mut t = Vec::with_capacity(nu * 30);
    for p in 0..np {
        if !unknown(p) {
            continue;
        }
        let (x, y) = pos[p];
        let (a, b) = cell(x, y);
        let mut diag = 0.0;
        for bb in b.saturating_sub(1)..=(b + 1).min(cy - 1) {
            for aa in a.saturating_sub(1)..=(a + 1).min(cx - 1) {
                for &q in &cells[bb * cx + aa] {
                    if q == p {
                        continue;
                    }
                    let (rx, ry) = (x - pos[q].0, y - pos[q].1);
                    let r2 = rx * rx + ry * ry;
                    let r = r2.sqrt();
                    if r >= rad {
                        continue;
                    }
                    let w = -2.0 * vol * r * dw_dr(r, h) / (r2 + 0.01 * h * h);
                    diag += w;
                    if unknown(q) {
                        t.push((p, q, -w));
                    }
                }
            }
        }
        t.push((p, p, diag));
    }
    CsrMatrix::from_triplets(nu, &t)
}

/// Non-symmetric M-matrix: 5-point Laplacian (Dirichlet top) plus first-order
/// upwind convection of strength `c` in +x.
pub fn convection_diffusion(n: usize, c: f64) -> CsrMatrix {
    let lap = grid_laplacian(n, true);
    let mut t = Vec::new();
    for i in 0..lap.nrows {
        for p in lap.row_ptr[i]..lap.row_ptr[i + 1] {
            t.push((i, lap.col_idx[p] as usize, lap.values[p]));
        }
        if i % n > 0 {
            t.push((i, i, c));
            t.push((i, i - 1, -c));
        }
    }
    CsrMatrix::from_triplets(lap.nrows, &t)
}

/// Smooth-ish deterministic right-hand side.
pub fn rhs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Lcg(seed);
    (0..n).map(|i| (i as f64 * 0.01).sin() + rng.next_f64() - 0.5).collect()
}
