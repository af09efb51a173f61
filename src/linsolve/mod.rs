//! Sparse linear solvers for the ISPH pressure Poisson equation (PPE).
//!
//! The PPE matrices are graph-Laplacian-like M-matrices: positive diagonal,
//! non-positive off-diagonals, row sums ≥ 0 (> 0 next to the free surface,
//! where Dirichlet neighbours were eliminated). They are symmetric positive
//! definite when at least one Dirichlet row exists in every connected
//! component, otherwise positive *semi*-definite with the constants as null
//! space (closed/periodic box).
//!
//! [`PressureSolver`] runs preconditioned CG (default) or BiCGSTAB with a
//! Jacobi or smoothed-aggregation AMG preconditioner and keeps every buffer
//! (Krylov vectors, AMG hierarchy) between calls, so the per-time-step
//! rebuild does not allocate once sizes have settled.
//!
//! Singular systems: CG on a *consistent* semi-definite system (b ⟂ 1)
//! converges to one of the solutions and the AMG preconditioner handles the
//! singular coarse matrix (semi-definite Cholesky), so nothing blows up. If b
//! is not consistent the residual cannot drop below the inconsistent part and
//! the solve ends in `NoConvergence` — the caller should pin one row (or
//! project b onto 1⊥) for a closed domain.
//!
//! Determinism: all kernels parallelise over fixed row chunks and reduce in
//! a fixed order, so results are bit-identical for any thread count.

pub mod amg;
#[cfg(test)]
mod bench;
pub mod cg;
mod coarsen;
pub mod csr;
pub mod dense;
pub mod ops;
mod smooth;
#[cfg(test)]
mod testmats;
#[cfg(test)]
mod tests;

pub use amg::AmgHierarchy;
pub use cg::{JacobiPrecond, Precond};
pub use csr::CsrMatrix;
pub use dense::dense_solve;

use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Preconditioner {
    Jacobi,
    Amg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Conjugate gradients: symmetric matrices only.
    Cg,
    /// BiCGSTAB: also for non-symmetric matrices; ~2× the work per iteration.
    BiCgStab,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Smoother {
    Jacobi,
    Chebyshev,
    SymGaussSeidel,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SolveParams {
    /// Stop when ‖b − A x‖₂ / ‖b‖₂ ≤ tol (true residual).
    pub tol: f64,
    pub max_iter: usize,
    pub method: Method,
    pub preconditioner: Preconditioner,
    pub amg: AmgParams,
}

impl Default for SolveParams {
    fn default() -> Self {
        SolveParams {
            tol: 1e-6,
            max_iter: 2000,
            method: Method::Cg,
            preconditioner: Preconditioner::Amg,
            amg: AmgParams::default(),
        }
    }
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct AmgParams {
    /// θ in the strength test |a_ij| ≥ θ √(a_ii a_jj).
    pub strength_threshold: f64,
    /// Levels with at most this many rows are solved densely.
    pub max_coarse: usize,
    pub max_levels: usize,
    /// Pre-smoothing steps; the V-cycle is symmetric only when equal to `post_smooth`.
    pub pre_smooth: usize,
    pub post_smooth: usize,
    /// Chebyshev by default: on PPE matrices of the bench and Heinrich scenes it needs
    /// 15–20 % fewer CG iterations than damped Jacobi for the same products per V-cycle.
    pub smoother: Smoother,
    /// Prolongator damping *relative* to the spectral radius: ω = this / ρ(D⁻¹A),
    /// ρ bounded by Gershgorin. 4/3 is the classical SA choice; 0 gives
    /// unsmoothed (plain) aggregation.
    pub prolongation_omega: f64,
    /// Time steps a hierarchy may be kept (retargeted at each new matrix) before it is
    /// rebuilt; 1 rebuilds it every step. The pressure solve decides; see `isph::pressure`.
    pub reuse_steps: usize,
    /// A kept hierarchy is rebuilt early once a solve takes more than this many times the
    /// iterations of the solve right after the last rebuild.
    pub reuse_growth: f64,
}

impl Default for AmgParams {
    fn default() -> Self {
        AmgParams {
            strength_threshold: 0.08,
            max_coarse: 200,
            max_levels: 20,
            pre_smooth: 1,
            post_smooth: 1,
            smoother: Smoother::Chebyshev,
            prolongation_omega: 4.0 / 3.0,
            reuse_steps: 10,
            reuse_growth: 1.3,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct SolveInfo {
    pub iterations: usize,
    /// True residual ‖b − A x‖₂ / ‖b‖₂, recomputed at the end.
    pub relative_residual: f64,
    pub converged: bool,
    /// Preconditioner construction (AMG hierarchy or D⁻¹), seconds.
    pub setup_s: f64,
    /// Krylov iterations, seconds.
    pub solve_s: f64,
    /// Whether the preconditioner was built anew (false: an AMG hierarchy was retargeted).
    pub rebuilt: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("linear solver did not converge in {iterations} iterations (relative residual {relative_residual:.3e})")]
    NoConvergence { iterations: usize, relative_residual: f64 },
    #[error("non-finite value (NaN/inf) in the linear solve after {iterations} iterations")]
    NotFinite { iterations: usize },
    #[error("dimension mismatch: matrix has {rows} rows (well-formed: {well_formed}), b has {b_len}, x has {x_len}")]
    DimensionMismatch { rows: usize, b_len: usize, x_len: usize, well_formed: bool },
    /// CG found pᵀAp ≤ 0 or rᵀz ≤ 0: matrix or preconditioner not positive definite.
    #[error(
        "Krylov breakdown after {iterations} iterations (relative residual {relative_residual:.3e}): matrix not SPD?"
    )]
    Breakdown { iterations: usize, relative_residual: f64 },
}

/// Reusable scratch + preconditioner hierarchy: allocate once, reuse every
/// time step. Buffers only grow, so once the system size has settled a solve
/// performs no heap allocation.
#[derive(Default, Debug, Clone)]
pub struct PressureSolver {
    work: cg::KrylovWork,
    inv_diag: Vec<f64>,
    amg: AmgHierarchy,
    relax: Vec<f64>,
    last: SolveInfo,
}

struct AmgPrecond<'a> {
    h: &'a mut AmgHierarchy,
    a: &'a CsrMatrix,
}

impl Precond for AmgPrecond<'_> {
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        self.h.vcycle(self.a, r, z);
    }
}

/// What a solve does with the preconditioner of the last one.
#[derive(Clone, Copy)]
enum Reuse<'a> {
    /// Retarget the AMG hierarchy at the new matrix (`Some(old)`) or rebuild it (`None`).
    Retarget(Option<&'a [u32]>),
    /// Same matrix: use it as it is.
    Same,
}

impl PressureSolver {
    pub fn new() -> Self {
        Self::default()
    }

    /// Info of the last `solve` call, including failed ones (timings, residual).
    pub fn last_info(&self) -> SolveInfo {
        self.last
    }

    /// One V-cycle of the hierarchy of the last AMG solve, z ≈ A⁻¹ r, `a` being the matrix
    /// of that solve: a preconditioner for an operator spectrally close to it.
    pub fn amg_vcycle(&mut self, a: &CsrMatrix, r: &[f64], z: &mut [f64]) {
        self.amg.vcycle(a, r, z);
    }

    /// The AMG hierarchy built by the last AMG solve (for diagnostics).
    pub fn amg(&self) -> &AmgHierarchy {
        &self.amg
    }

    /// Solve A x = b. x holds the initial guess (warm start) on entry and the
    /// solution on exit. b == 0 → x = 0, converged, 0 iterations. The
    /// reported residual is the true one, recomputed after the iteration.
    /// The preconditioner is rebuilt on every call (the matrix changes every
    /// time step).
    pub fn solve(&mut self, a: &CsrMatrix, b: &[f64], x: &mut [f64], p: &SolveParams) -> Result<SolveInfo, SolveError> {
        self.solve_reusing(a, b, x, p, None)
    }

    /// As [`solve`](Self::solve), but with `Some(old)` the AMG hierarchy of the previous
    /// solve is kept and retargeted at `a` instead of rebuilt ([`AmgHierarchy::retarget`]:
    /// unknown r of `a` was unknown `old[r]` of the previous matrix). Falls back to a
    /// rebuild where there is nothing to keep. `SolveInfo::rebuilt` says which happened.
    pub fn solve_reusing(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        p: &SolveParams,
        old: Option<&[u32]>,
    ) -> Result<SolveInfo, SolveError> {
        // A solve issues hundreds of small fork-joins; entered from outside
        // the pool, each would be a cross-thread hand-off with wake-ups.
        // Enter the pool once instead (when there is parallel work at all).
        if rayon::current_thread_index().is_none() && ops::par_nnz(a.nnz()) {
            return rayon::scope(|_| self.solve_in_pool(a, b, x, p, old));
        }
        self.solve_in_pool(a, b, x, p, old)
    }

    /// Solves another system with the matrix of the last solve, keeping its preconditioner
    /// as it is (neither rebuilt nor retargeted): a second right-hand side for the same A.
    /// `last_info` keeps the last [`solve_reusing`](Self::solve_reusing)'s figures, which
    /// decide when the hierarchy is rebuilt.
    pub fn solve_same(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        p: &SolveParams,
    ) -> Result<SolveInfo, SolveError> {
        let keep = self.last;
        let out = if rayon::current_thread_index().is_none() && ops::par_nnz(a.nnz()) {
            rayon::scope(|_| self.solve_with(a, b, x, p, Reuse::Same))
        } else {
            self.solve_with(a, b, x, p, Reuse::Same)
        };
        let info = self.last;
        self.last = keep;
        out.map(|_| info)
    }

    fn solve_in_pool(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        p: &SolveParams,
        old: Option<&[u32]>,
    ) -> Result<SolveInfo, SolveError> {
        self.solve_with(a, b, x, p, Reuse::Retarget(old))
    }

    fn solve_with(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        p: &SolveParams,
        reuse: Reuse,
    ) -> Result<SolveInfo, SolveError> {
        let n = a.nrows;
        if !a.is_well_formed() || b.len() != n || x.len() != n {
            return Err(SolveError::DimensionMismatch {
                rows: n,
                b_len: b.len(),
                x_len: x.len(),
                well_formed: a.is_well_formed(),
            });
        }
        self.last = SolveInfo::default();
        if !ops::all_finite(b) {
            return Err(SolveError::NotFinite { iterations: 0 });
        }
        if ops::norm2(b) == 0.0 {
            ops::zero(x);
            self.last = SolveInfo { converged: true, ..SolveInfo::default() };
            return Ok(self.last);
        }
        let t0 = Instant::now();
        let rebuilt = match (p.preconditioner, reuse) {
            (_, Reuse::Same) => false,
            (Preconditioner::Jacobi, _) => {
                cg::inverse_diagonal(a, &mut self.inv_diag);
                true
            }
            (Preconditioner::Amg, Reuse::Retarget(old)) => {
                let kept = old.is_some_and(|o| self.amg.retarget(a, o));
                if !kept {
                    self.amg.setup(a, &p.amg);
                }
                !kept
            }
        };
        let setup_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let mut jac;
        let mut amg;
        let m: &mut dyn Precond = match p.preconditioner {
            Preconditioner::Jacobi => {
                jac = JacobiPrecond { inv_diag: &self.inv_diag };
                &mut jac
            }
            Preconditioner::Amg => {
                amg = AmgPrecond { h: &mut self.amg, a };
                &mut amg
            }
        };
        let out = match p.method {
            Method::Cg => cg::pcg(a, b, x, m, p.tol, p.max_iter, &mut self.work),
            Method::BiCgStab => cg::bicgstab(a, b, x, m, p.tol, p.max_iter, &mut self.work),
        };
        let solve_s = t1.elapsed().as_secs_f64();
        self.last.setup_s = setup_s;
        self.last.solve_s = solve_s;
        self.last.rebuilt = rebuilt;
        match out {
            Ok(o) => {
                self.last.iterations = o.iterations;
                self.last.relative_residual = o.rel;
                self.last.converged = o.converged;
                if o.converged {
                    Ok(self.last)
                } else {
                    Err(SolveError::NoConvergence { iterations: o.iterations, relative_residual: o.rel })
                }
            }
            Err(e) => {
                match e {
                    SolveError::NotFinite { iterations } => {
                        self.last.iterations = iterations;
                        self.last.relative_residual = f64::NAN;
                    }
                    SolveError::Breakdown { iterations, relative_residual }
                    | SolveError::NoConvergence { iterations, relative_residual } => {
                        self.last.iterations = iterations;
                        self.last.relative_residual = relative_residual;
                    }
                    SolveError::DimensionMismatch { .. } => {}
                }
                Err(e)
            }
        }
    }

    /// [`jacobi_relax`] using this solver's scratch buffers (no allocation).
    pub fn jacobi_relax(
        &mut self,
        a: &CsrMatrix,
        b: &[f64],
        x: &mut [f64],
        omega: f64,
        sweeps: usize,
        tol: f64,
    ) -> SolveInfo {
        let t0 = Instant::now();
        let n = a.nrows;
        assert!(b.len() == n && x.len() == n, "jacobi_relax: dimension mismatch");
        cg::inverse_diagonal(a, &mut self.inv_diag);
        ops::ensure_len(&mut self.relax, n);
        let r = &mut self.relax[..n];
        let bnorm = ops::norm2(b);
        let mut info = SolveInfo::default();
        if bnorm == 0.0 {
            ops::zero(x);
            info.converged = true;
            return info;
        }
        let setup_s = t0.elapsed().as_secs_f64();
        let dinv = &self.inv_diag[..n];
        let mut rel = a.residual(b, x, r).sqrt() / bnorm;
        let mut k = 0;
        while k < sweeps && rel > tol && rel.is_finite() {
            ops::axpy_diag(omega, dinv, r, x);
            rel = a.residual(b, x, r).sqrt() / bnorm;
            k += 1;
        }
        info.iterations = k;
        info.relative_residual = rel;
        info.converged = rel <= tol;
        info.setup_s = setup_s;
        info.solve_s = t0.elapsed().as_secs_f64() - setup_s;
        info
    }
}

/// Jacobi relaxation x ← x + ω D⁻¹ (b − A x), at most `sweeps` times, stopping
/// early once ‖b − A x‖/‖b‖ ≤ tol; returns the final true relative residual
/// (used by the "Paper" scheme, which relaxes instead of solving). Non-finite
/// input shows up as a NaN residual with `converged == false`. Allocates its
/// scratch; use [`PressureSolver::jacobi_relax`] in a time loop.
pub fn jacobi_relax(a: &CsrMatrix, b: &[f64], x: &mut [f64], omega: f64, sweeps: usize, tol: f64) -> SolveInfo {
    PressureSolver::new().jacobi_relax(a, b, x, omega, sweeps, tol)
}
