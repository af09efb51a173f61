//! Assembly and solution of the pressure Poisson equation (PPE).
//!
//! Laplacian of Shao & Lo (2003): ∇·(∇P/ρ)_i = Σ_j m_j 8/(ρ_i+ρ_j)² P_ij (r_ij·∇W_ij)/(r_ij²+η²),
//! η = 0.1h. Written as Σ_j a_ij (P_i − P_j) = b_i with a_ij > 0, the fluid block is a
//! symmetric M-matrix (equal particle masses), so CG applies. Free-surface particles are
//! Dirichlet (P = 0) and eliminated. Walls enter only the right-hand side: a boundary particle
//! seen from fluid particle i carries P_w = P_i + ρ(g − a_w)·(r_w − r_i), the discrete
//! Neumann condition ∂P/∂n = ρ(g − a_w)·n, so a_iw (P_i − P_w) is a known term.

use super::Solver;
use crate::linsolve::{jacobi_relax, SolveInfo};
use crate::particles::{Particles, SurfaceFlag};
use crate::scene::Scheme;
use rayon::prelude::*;

/// The least share of a row's Laplacian weight Σ_j a_ij that its fluid neighbours must hold for
/// the row to have fluid support. A particle squeezed into a gap narrower than dx between a
/// body and a wall, with one or two fluid neighbours at the kernel's edge and twenty wall ones,
/// has a PPE row with almost no diagonal, and any source over it is a huge pressure:
/// - the walls' Neumann term ρ a_w·r_iw gave such a particle 4.9e6 Pa per m/s² of the block's
///   acceleration, an added mass of 2.1e5 kg/m for an 80 kg/m block, and the run blew up
///   (`python/tests/scenes/tiny_splash.ron` with the implicit coupling, t = 3.15 s; the
///   share was 5e-6 then, and below 0.1 for the 60 steps before);
/// - its divergence term gave 2e8 N on the block a step later (t = 4.56 s).
///
/// So an interior particle without support is held at P = 0 in the PPE, as a free-surface
/// particle is (it sits in a film), and the walls it sees carry no body acceleration (they are
/// still within the step for it, as the explicit coupling has every row). Such rows are rare
/// where the fluid is not squeezed: the Martin & Moyce dam break at dx 0.02 over 3 s has no
/// interior row below 0.1, the Heinrich submarine at dx 0.036 four row-steps in 3 s, Koshizuka &
/// Oka 15 (the distribution of the share over ordinary rows was not measured).
pub(crate) const ROW_SUPPORT: f64 = 0.1;

/// The walls' hydrostatic offset, ∂P/∂n = ρ(base − a_w)·n, taken once per loop.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WallOffset {
    base: [f64; 2],
    acc: bool,
}

impl WallOffset {
    /// base − a_w where the bodies' acceleration is on and the row carries it, else base.
    #[inline]
    pub(crate) fn at(&self, a_w: [f64; 2], row: bool) -> [f64; 2] {
        if self.acc && row {
            [self.base[0] - a_w[0], self.base[1] - a_w[1]]
        } else {
            self.base
        }
    }

    /// Whether a_w enters the offset at all.
    pub(crate) fn with_acceleration(&self) -> bool {
        self.acc
    }
}

impl Solver {
    /// Acceleration the walls' hydrostatic offset carries: g − a_w where gravity is handled
    /// outside the PPE, −a_w where it is in u*; zero when the option is off. a_w is the
    /// body's acceleration: with the implicit coupling the solve takes last step's and
    /// `added_mass` then brings pressure and walls to this step's solved one. With the
    /// explicit coupling (the default) it is left out unless `modified.wall_body_acceleration`
    /// asks for the lagged one: fed back explicitly it makes light bodies unstable (a
    /// floating box of half the water's density blows up within 0.2 s).
    ///
    /// This is the offset of the total pressure (for loads and sensors); the solve and the
    /// correction use [`Solver::solve_wall_offset`]. Hot loops take it once and evaluate it per
    /// pair with [`WallOffset::at`], which also leaves a_w out of the rows that cannot carry it
    /// (see [`Solver::supported_row`]).
    pub(crate) fn wall_offset(&self) -> WallOffset {
        let m = &self.cfg.modified;
        if self.cfg.scheme == Scheme::Paper || !m.wall_hydrostatic {
            return WallOffset { base: [0.0, 0.0], acc: false };
        }
        let g = if m.gravity_outside_ppe { self.cfg.gravity } else { [0.0, 0.0] };
        WallOffset { base: g, acc: m.wall_body_acceleration || self.implicit_coupling() }
    }

    /// The wall offset of the pressure the PPE is solved for: [`Solver::wall_offset`], less
    /// g under the hydrostatic split (the hydrostatic part carries it exactly).
    pub(crate) fn solve_wall_offset(&self) -> WallOffset {
        let mut o = self.wall_offset();
        if self.split() {
            let g = self.cfg.gravity;
            o.base = [o.base[0] - g[0], o.base[1] - g[1]];
        }
        o
    }

    /// [`Solver::solve_wall_offset`] at wall acceleration a_w, for a row that carries it.
    pub(crate) fn solve_wall_offset_acc(&self, a_w: [f64; 2]) -> [f64; 2] {
        self.solve_wall_offset().at(a_w, true)
    }

    /// Whether fluid row i has fluid support ([`ROW_SUPPORT`]), so that its walls carry the
    /// bodies' acceleration: set by the modified scheme's PPE source each step; true before
    /// the first one and in the paper's scheme.
    #[inline]
    pub(crate) fn supported_row(&self, i: usize) -> bool {
        self.ws.supported.get(i).copied().unwrap_or(true)
    }

    /// Whether the PPE is solved for the dynamic pressure (`modified.hydrostatic_split`).
    pub(crate) fn split(&self) -> bool {
        let m = &self.cfg.modified;
        self.cfg.scheme == Scheme::Modified && m.hydrostatic_split && m.gravity_outside_ppe && m.wall_hydrostatic
    }

    /// Under the hydrostatic split, turns the fluid's total pressure into the dynamic one,
    /// p_d = P − P_h with P_h,i = ρ0 g·r_i (its reference point is the origin: a constant
    /// changes neither the PPE's Laplacian nor the difference-form gradient), or back.
    /// Isolated particles keep P = 0.
    pub(crate) fn exchange_hydrostatic(&self, parts: &mut Particles, to_dynamic: bool) {
        if !self.split() {
            return;
        }
        let nf = parts.nf;
        let (g, rho0) = (self.cfg.gravity, parts.rho0);
        let (pos, flag) = (&parts.pos, &parts.flag);
        parts.p[..nf].par_iter_mut().enumerate().for_each(|(i, p)| {
            let ph = rho0 * (g[0] * pos[i][0] + g[1] * pos[i][1]);
            *p = match (flag[i], to_dynamic) {
                (SurfaceFlag::Isolated, true) => -ph,
                (SurfaceFlag::Isolated, false) => 0.0,
                (_, true) => *p - ph,
                (_, false) => *p + ph,
            };
        });
    }

    /// Raises the solved pressure of interior particles to `modified.pressure_floor` (gauge,
    /// Pa) where it fell below, in a fluid with a free surface; a domain with no surface
    /// particle, or periodic both ways, whose pressure is defined up to a constant, is left
    /// alone. (Raising only particles within 2h of the surface made the corner of a still
    /// tank with a lattice gap at its wall climb at 0.15 m/s.) The void beyond a free surface is air at
    /// P = 0: water next to it cannot pull on it, and the tension the discrete projection
    /// produces there (where a wall fills the kernel of a particle at the surface–wall corner,
    /// so that it is not flagged as surface) sucks particles along the wall, a runaway that
    /// fed the standing wave +72 J/m in 3 s at dt = 1e-3 s (VALIDATION.md, "Energy").
    /// Works on the total pressure whether or not the split is on.
    pub(crate) fn apply_pressure_floor(&mut self, parts: &mut Particles) {
        let Some(floor) = self.cfg.modified.pressure_floor else { return };
        // A doubly periodic box has no free surface, only ∇·r's flags at stagnation points.
        let closed = self.cfg.periodic_x.is_some() && self.cfg.periodic_y.is_some();
        if self.cfg.scheme != Scheme::Modified || closed || parts.count_flag(SurfaceFlag::Surface) == 0 {
            return;
        }
        let nf = parts.nf;
        let split = self.split();
        let (g, rho0) = (self.cfg.gravity, parts.rho0);
        let (pos, flag) = (&parts.pos, &parts.flag);
        parts.p[..nf].par_iter_mut().enumerate().for_each(|(i, p)| {
            if flag[i] != SurfaceFlag::Interior {
                return;
            }
            let ph = if split { rho0 * (g[0] * pos[i][0] + g[1] * pos[i][1]) } else { 0.0 };
            *p = (*p + ph).max(floor) - ph;
        });
    }

    /// Dirichlet values of the surface particles. A surface particle stands dx/2 inside the
    /// free surface, so P = 0 belongs at r_s + (dx/2) n, not at r_s: linear extrapolation with
    /// ∇P = ρ(g − a) gives P_s = −(dx/2) ρ (g − a_s)·n (n the outward normal, a_s the particle's
    /// acceleration over the last step), clamped at 0 so the surface never pulls. Off (and in
    /// the paper's scheme) P_s = 0. Isolated particles are 0.
    pub(crate) fn surface_pressure(&mut self, parts: &mut Particles) {
        let on = self.cfg.scheme == Scheme::Modified && self.cfg.modified.surface_offset;
        let with_acc = self.cfg.modified.surface_offset_acceleration;
        let half = 0.5 * self.cfg.dx;
        let (g, rho0) = (self.cfg.gravity, parts.rho0);
        let gc = &self.ws.grad_c;
        let (flag, acc) = (&parts.flag, &parts.acc);
        parts.p.par_iter_mut().enumerate().for_each(|(i, p)| match flag[i] {
            SurfaceFlag::Interior => {}
            SurfaceFlag::Isolated => *p = 0.0,
            SurfaceFlag::Surface => {
                *p = 0.0;
                let l = (gc[i][0] * gc[i][0] + gc[i][1] * gc[i][1]).sqrt();
                if on && l > 0.0 {
                    let n = [-gc[i][0] / l, -gc[i][1] / l];
                    let a = if with_acc { acc[i] } else { [0.0, 0.0] };
                    let ga = [g[0] - a[0], g[1] - a[1]];
                    *p = (-half * rho0 * (ga[0] * n[0] + ga[1] * n[1])).max(0.0);
                }
            }
        });
    }

    /// Assembles the PPE in CSR. `rho` is the density used in the Laplacian weights (ρ0, or
    /// ρ* in the paper's scheme); the right-hand side b must already be in `ws.rhs` per fluid
    /// particle and is gathered onto the unknowns here. Returns the number of unknowns.
    pub(crate) fn assemble_ppe(&mut self, parts: &Particles) -> usize {
        let nf = parts.nf;
        let eta2 = 0.01 * self.cfg.kernel.h * self.cfg.kernel.h;
        let m = parts.mass;
        let ws = &mut self.ws;
        // Unknowns: fluid particles not on the surface. A domain with no Dirichlet row at all
        // (a closed or periodic box) has P defined up to a constant: pin the first particle.
        let mut k = 0u32;
        std::mem::swap(&mut ws.unknown, &mut ws.unknown_prev);
        ws.unknown.resize(nf, u32::MAX);
        ws.unknown_of.clear();
        let (flag, supported) = (&parts.flag, &ws.supported);
        let starved = |i: usize| flag[i] == SurfaceFlag::Interior && !supported.get(i).copied().unwrap_or(true);
        let unknown = |i: usize| flag[i] == SurfaceFlag::Interior && !starved(i);
        // Pockets are searched for only after a solve failed (`solve_ppe`): a breadth-first
        // pass over every pair each step cost 10 % of the bench's time.
        if ws.search_pockets {
            ws.pockets = find_pockets(&self.nl, unknown, nf, &mut ws.held, &mut ws.pocket_queue);
            let closed = nf > 0 && (0..nf).all(unknown);
            if ws.pockets == 1 && ws.held[0] && closed {
                // The whole fluid is one closed pocket: pinned below, its right-hand side centred.
                ws.held[0] = false;
                ws.pockets = 0;
            }
        } else {
            ws.pockets = 0;
            ws.held.clear();
            ws.held.resize(nf, false);
        }
        for (i, h) in ws.held.iter_mut().enumerate() {
            *h |= starved(i);
        }
        for i in 0..nf {
            ws.unknown[i] = if parts.flag[i] == SurfaceFlag::Interior && !ws.held[i] {
                ws.unknown_of.push(i as u32);
                k += 1;
                k - 1
            } else {
                u32::MAX
            };
        }
        let pinned = k as usize == nf && nf > 0;
        ws.pinned = pinned;
        if pinned {
            ws.unknown[0] = u32::MAX;
            ws.unknown_of.remove(0);
            for u in ws.unknown[1..].iter_mut() {
                *u -= 1;
            }
        }
        let n = ws.unknown_of.len();
        // Where each unknown was last step, so the AMG hierarchy can be kept (`solve_ppe`).
        // After a renumbering, particle i was particle perm[i] last step.
        let prev_ok = ws.unknown_prev.len() == nf && (!ws.reordered || ws.perm.len() == nf);
        ws.old_of_new.clear();
        let (prev, perm, reordered) = (&ws.unknown_prev, &ws.perm, ws.reordered);
        ws.old_of_new.extend(ws.unknown_of.iter().map(|&i| match (prev_ok, reordered) {
            (false, _) => u32::MAX,
            (true, false) => prev[i as usize],
            (true, true) => prev[perm[i as usize] as usize],
        }));
        let (unknown, unknown_of) = (&ws.unknown, &ws.unknown_of);
        let nl = &self.nl;
        let rho = &ws.rho_star;
        // One pass builds each row (diagonal, unknown neighbours, and the right-hand side
        // with the known Dirichlet neighbours moved over) into a scratch slot as long as the
        // particle's pair list, which bounds the row (the self pair hosts the diagonal).
        // A compaction then packs the rows into CSR.
        ws.slot_ptr.resize(n + 1, 0);
        ws.slot_ptr[0] = 0;
        for (r, &i) in unknown_of.iter().enumerate() {
            ws.slot_ptr[r + 1] = ws.slot_ptr[r] + nl.of(i as usize).len();
        }
        ws.row_entries.resize(ws.slot_ptr[n], (0, 0.0));
        ws.row_info.resize(n, (0, 0.0));
        ws.x.resize(n, 0.0);
        let (rhs_full, p_old) = (&ws.rhs, &parts.p);
        // Known surface pressures move to the right-hand side: a_ij P_j for Dirichlet j.
        let pin = &ws.held;
        let p_dir = |j: usize| if (pinned && j == 0) || pin[j] { 0.0 } else { p_old[j] };
        par_rows(&mut ws.row_entries, &mut ws.row_info, &ws.slot_ptr, |r, out, info| {
            let i = unknown_of[r] as usize;
            let (mut diag, mut b, mut k, mut at) = (0.0, rhs_full[i], 0, 0);
            for p in nl.of(i) {
                let j = p.j as usize;
                // The diagonal takes the self pair's place: the pairs come in cell order,
                // which the fluid's numbering follows, so the row is then nearly sorted.
                if j == i {
                    at = k;
                    k += 1;
                    continue;
                }
                // Walls are Neumann: they add to neither diagonal nor off-diagonal.
                if j >= nf {
                    continue;
                }
                let s = rho[i] + rho[j];
                let r2 = p.r2();
                let aij = -8.0 * m * r2 * p.fg / (s * s * (r2 + eta2));
                diag += aij;
                if unknown[j] != u32::MAX {
                    out[k] = (unknown[j], -aij);
                    k += 1;
                } else {
                    b += aij * p_dir(j);
                }
            }
            out[at] = (r as u32, diag);
            // Sorted columns: insertion sort, nearly linear here.
            let row = &mut out[..k];
            for a in 1..row.len() {
                let mut c = a;
                while c > 0 && row[c - 1].0 > row[c].0 {
                    row.swap(c - 1, c);
                    c -= 1;
                }
            }
            *info = (k as u32, b);
        });
        let a = &mut self.matrix;
        a.nrows = n;
        a.row_ptr.resize(n + 1, 0);
        a.row_ptr[0] = 0;
        for r in 0..n {
            a.row_ptr[r + 1] = a.row_ptr[r] + ws.row_info[r].0 as usize;
        }
        let nnz = a.row_ptr[n];
        a.col_idx.resize(nnz, 0);
        a.values.resize(nnz, 0.0);
        let (entries, slot_ptr) = (&ws.row_entries, &ws.slot_ptr);
        par_rows2(&mut a.col_idx, &mut a.values, &a.row_ptr, |r, cols, vals| {
            for (k, e) in entries[slot_ptr[r]..].iter().take(cols.len()).enumerate() {
                cols[k] = e.0;
                vals[k] = e.1;
            }
        });
        // Right-hand side on the unknowns; the warm start is the previous pressure.
        ws.rhs_u.clear();
        ws.rhs_u.extend(ws.row_info.iter().map(|t| t.1));
        ws.x.iter_mut().zip(unknown_of.iter()).for_each(|(x, &i)| *x = p_old[i as usize]);
        if pinned {
            // The pinned row's equation holds automatically once Σb = 0 (A·1 = 0).
            let mean = ws.rhs_u.iter().sum::<f64>() / n.max(1) as f64;
            ws.rhs_u.iter_mut().for_each(|b| *b -= mean);
        }
        n
    }

    /// Solves the assembled PPE (or relaxes it, in the paper's scheme) and scatters the
    /// pressure back onto the fluid particles (0 on Dirichlet ones).
    pub(crate) fn solve_ppe(&mut self, parts: &mut Particles) -> Result<SolveInfo, String> {
        let n = self.ws.unknown_of.len();
        if let Some(dir) = &self.dump_ppe {
            if self.steps.is_multiple_of(50) {
                let ws = &self.ws;
                let _ = dump_system(&dir.join(format!("ppe_{:06}.txt", self.steps)), &self.matrix, &ws.rhs_u, &ws.x);
            }
        }
        let info = if n == 0 {
            SolveInfo { converged: true, ..Default::default() }
        } else if self.cfg.scheme == Scheme::Paper {
            let (p, ws) = (&self.cfg.paper, &mut self.ws);
            jacobi_relax(&self.matrix, &ws.rhs_u, &mut ws.x, p.jacobi_omega, p.jacobi_sweeps, self.cfg.solve.tol)
        } else {
            // The AMG hierarchy is rebuilt only every `reuse_steps` steps or once the
            // iterations have grown by `reuse_growth`; in between (across renumberings of the
            // fluid too) it is retargeted at the new matrix (`AmgHierarchy::retarget`).
            let ws = &mut self.ws;
            let keep = keeps_hierarchy(&self.cfg.solve.amg, ws, &self.psolver);
            let old = keep.then_some(&ws.old_of_new[..]);
            ws.ppe_retried = false;
            if keep {
                ws.x_start.clear();
                ws.x_start.extend_from_slice(&ws.x);
            }
            let mut out = self.psolver.solve_reusing(&self.matrix, &ws.rhs_u, &mut ws.x, &self.cfg.solve, old);
            if out.is_err() && keep {
                // A hierarchy carried over from an older matrix can stop being a positive
                // definite preconditioner for this one (a Krylov breakdown, or no convergence):
                // build it anew and solve again from the same start.
                ws.x.clear();
                ws.x.extend_from_slice(&ws.x_start);
                ws.ppe_retried = true;
                out = self.psolver.solve_reusing(&self.matrix, &ws.rhs_u, &mut ws.x, &self.cfg.solve, None);
            }
            if out.is_err() {
                // A pocket of water that no free surface reaches makes the matrix singular:
                // pin one particle in each (`find_pockets`) and solve the new system.
                self.ws.search_pockets = true;
                self.assemble_ppe(parts);
                self.ws.search_pockets = false;
                if self.ws.pockets > 0 {
                    let ws = &mut self.ws;
                    out = self.psolver.solve_reusing(&self.matrix, &ws.rhs_u, &mut ws.x, &self.cfg.solve, None);
                }
            }
            let info = out.map_err(|e| e.to_string())?;
            let ws = &mut self.ws;
            if info.rebuilt {
                ws.amg_age = 0;
                ws.amg_base_iterations = info.iterations.max(1);
            } else {
                ws.amg_age += 1;
            }
            info
        };
        self.ws.reordered = false;
        self.scatter_pressure(parts);
        Ok(info)
    }

    /// The solution onto the fluid particles' pressure.
    pub(crate) fn scatter_pressure(&self, parts: &mut Particles) {
        let ws = &self.ws;
        let (unknown, x, flag) = (&ws.unknown, &ws.x, &parts.flag);
        // Dirichlet particles keep the surface value set before assembly.
        parts.p.par_iter_mut().enumerate().for_each(|(i, p)| {
            if unknown[i] != u32::MAX {
                *p = x[unknown[i] as usize];
            } else if flag[i] == SurfaceFlag::Interior {
                // The pinned particle; Dirichlet and isolated ones keep what was set.
                *p = 0.0;
            }
        });
    }
}

/// Marks in `pin` one particle of every set of unknown (`interior`) particles that no Dirichlet
/// particle reaches through the PPE's couplings (a pocket), and returns their number. Such a
/// set has Neumann walls all round: its rows sum to zero, the matrix is singular there, and the
/// solve breaks down. It is seldom the whole fluid (a closed box, pinned by `assemble_ppe`
/// itself), more often a particle or two squeezed between a body and a wall with no fluid
/// neighbour that is not one of them (`python/tests/scenes/tiny_splash.ron`: one particle
/// 1.5 cm from the tank's wall behind the block, whose row had a zero diagonal, broke the run
/// at t = 4.45 s). A pocket's pressure is defined up to a constant: its first particle is held
/// at P = 0, the others are solved relative to it. Breadth-first from the rows that see a
/// Dirichlet particle, in index order, so the marks are deterministic. O(pairs).
pub(crate) fn find_pockets(
    nl: &crate::neighbours::NeighbourList,
    interior: impl Fn(usize) -> bool,
    nf: usize,
    pin: &mut Vec<bool>,
    queue: &mut Vec<u32>,
) -> usize {
    pin.clear();
    pin.resize(nf, false);
    queue.clear();
    let couples = |p: &crate::neighbours::Pair, i: usize| {
        let j = p.j as usize;
        j < nf && j != i && p.fg != 0.0
    };
    // `pin`'s buffer is the visited mask first, then the pin mask.
    let mut state = std::mem::take(pin);
    for (i, s) in state.iter_mut().enumerate() {
        if interior(i) && nl.of(i).iter().any(|p| couples(p, i) && !interior(p.j as usize)) {
            *s = true;
            queue.push(i as u32);
        }
    }
    let mut head = 0;
    let flood = |queue: &mut Vec<u32>, state: &mut Vec<bool>, mut head: usize| {
        while head < queue.len() {
            let i = queue[head] as usize;
            head += 1;
            for p in nl.of(i) {
                let j = p.j as usize;
                if couples(p, i) && interior(j) && !state[j] {
                    state[j] = true;
                    queue.push(j as u32);
                }
            }
        }
        head
    };
    head = flood(queue, &mut state, head);
    let mut pockets = Vec::new();
    for i in 0..nf {
        if interior(i) && !state[i] {
            pockets.push(i);
            state[i] = true;
            queue.push(i as u32);
            head = flood(queue, &mut state, head);
        }
    }
    state.iter_mut().for_each(|s| *s = false);
    for &i in &pockets {
        state[i] = true;
    }
    *pin = state;
    pockets.len()
}

/// Whether the next AMG solve keeps the hierarchy of the last one (else it builds a new one).
pub(crate) fn keeps_hierarchy(
    amg: &crate::linsolve::AmgParams,
    ws: &super::Workspace,
    psolver: &crate::linsolve::PressureSolver,
) -> bool {
    ws.amg_age + 1 < amg.reuse_steps
        && (psolver.last_info().iterations as f64) <= amg.reuse_growth * ws.amg_base_iterations as f64
}

/// Writes a linear system as text: `n nnz`, then row_ptr, col_idx, values, b and x0, one line each.
fn dump_system(path: &std::path::Path, a: &crate::linsolve::CsrMatrix, b: &[f64], x: &[f64]) -> std::io::Result<()> {
    use std::io::Write;
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(w, "{} {}", a.nrows, a.values.len())?;
    let line = |w: &mut std::io::BufWriter<std::fs::File>, v: Vec<String>| writeln!(w, "{}", v.join(" "));
    line(&mut w, a.row_ptr.iter().map(|v| v.to_string()).collect())?;
    line(&mut w, a.col_idx.iter().map(|v| v.to_string()).collect())?;
    line(&mut w, a.values.iter().map(|v| format!("{v:e}")).collect())?;
    line(&mut w, b.iter().map(|v| format!("{v:e}")).collect())?;
    line(&mut w, x.iter().map(|v| format!("{v:e}")).collect())
}

/// Rows per sequential leaf of `par_rows` and `par_rows2`.
const LEAF_ROWS: usize = 256;

/// Runs `f(r, buf_r, &mut per_row[r])` in parallel, buf_r being `buf[offsets[r]..offsets[r+1]]`.
pub(crate) fn par_rows<A: Send, E: Send, F: Fn(usize, &mut [A], &mut E) + Sync>(
    buf: &mut [A],
    per_row: &mut [E],
    offsets: &[usize],
    f: F,
) {
    fn rec<A: Send, E: Send, F: Fn(usize, &mut [A], &mut E) + Sync>(
        buf: &mut [A],
        per_row: &mut [E],
        offsets: &[usize],
        lo: usize,
        f: &F,
    ) {
        let n = per_row.len();
        if n <= LEAF_ROWS {
            let mut rest = buf;
            for (k, e) in per_row.iter_mut().enumerate() {
                let r = lo + k;
                let (head, tail) = rest.split_at_mut(offsets[r + 1] - offsets[r]);
                f(r, head, e);
                rest = tail;
            }
            return;
        }
        let mid = n / 2;
        let (ba, bb) = buf.split_at_mut(offsets[lo + mid] - offsets[lo]);
        let (ea, eb) = per_row.split_at_mut(mid);
        rayon::join(|| rec(ba, ea, offsets, lo, f), || rec(bb, eb, offsets, lo + mid, f));
    }
    rec(buf, per_row, offsets, 0, &f);
}

/// Runs `f(r, a_r, b_r)` in parallel, a_r and b_r being the slices `offsets[r]..offsets[r+1]`
/// of `a` and `b`.
fn par_rows2<A: Send, B: Send, F: Fn(usize, &mut [A], &mut [B]) + Sync>(
    a: &mut [A],
    b: &mut [B],
    offsets: &[usize],
    f: F,
) {
    fn rec<A: Send, B: Send, F: Fn(usize, &mut [A], &mut [B]) + Sync>(
        a: &mut [A],
        b: &mut [B],
        offsets: &[usize],
        lo: usize,
        hi: usize,
        f: &F,
    ) {
        if hi - lo <= LEAF_ROWS {
            let (mut ra, mut rb) = (a, b);
            for r in lo..hi {
                let len = offsets[r + 1] - offsets[r];
                let (ha, ta) = ra.split_at_mut(len);
                let (hb, tb) = rb.split_at_mut(len);
                f(r, ha, hb);
                (ra, rb) = (ta, tb);
            }
            return;
        }
        let mid = (lo + hi) / 2;
        let cut = offsets[mid] - offsets[lo];
        let (aa, ab) = a.split_at_mut(cut);
        let (ba, bb) = b.split_at_mut(cut);
        rayon::join(|| rec(aa, ba, offsets, lo, mid, f), || rec(ab, bb, offsets, mid, hi, f));
    }
    let n = offsets.len() - 1;
    rec(a, b, offsets, 0, n, &f);
}

#[cfg(test)]
mod tests {
    use super::find_pockets;
    use crate::kernel::{Kernel, KernelKind};
    use crate::neighbours::NeighbourList;
    use crate::particles::SurfaceFlag;

    /// Two blocks of interior particles, far apart: the one with a surface row is reached
    /// from it; the other (water sealed off) is a pocket, pinned at its first particle; a
    /// lone interior particle with no fluid neighbour is one too. Without a surface row
    /// anywhere every block is a pocket.
    #[test]
    fn sealed_water_is_a_pocket_pinned_at_its_first_particle() {
        let dx = 0.02;
        let kernel = Kernel::new(KernelKind::CubicSpline, 1.3 * dx);
        let mut pos = Vec::new();
        for (x0, n) in [(0.0, 6), (1.0, 5)] {
            for a in 0..n {
                for b in 0..n {
                    pos.push([x0 + a as f64 * dx, b as f64 * dx]);
                }
            }
        }
        let lone = pos.len();
        pos.push([2.0, 0.0]);
        let nf = pos.len();
        let mut nl = NeighbourList::new();
        nl.build(&pos, nf, &kernel, None, None);
        let mut flag = vec![SurfaceFlag::Interior; nf];
        flag[5] = SurfaceFlag::Surface; // top of the first block's first column
        let (mut pin, mut queue) = (Vec::new(), Vec::new());
        let n = find_pockets(&nl, |i| flag[i] == SurfaceFlag::Interior, nf, &mut pin, &mut queue);
        assert_eq!(n, 2);
        let pinned: Vec<usize> = (0..nf).filter(|&i| pin[i]).collect();
        assert_eq!(pinned, vec![36, lone]);
        let n = find_pockets(&nl, |_| true, nf, &mut pin, &mut queue);
        assert_eq!(n, 3);
        assert_eq!((0..nf).filter(|&i| pin[i]).collect::<Vec<_>>(), vec![0, 36, lone]);
    }
}
