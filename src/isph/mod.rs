//! The incompressible SPH solver: a projection method in two schemes.
//!
//! `Modified` (DESIGN.md §2.2): predict with viscosity only, detect the free surface by ∇·r,
//! solve a pressure Poisson equation (PPE) whose walls carry the hydrostatic offset, correct
//! with a renormalised pressure gradient and gravity, advect and shift.
//! `Paper` (the source paper's three steps): body force, viscosity, continuity density,
//! density free-surface test, Jacobi relaxation of the PPE, symmetric pressure gradient, XSPH.
//!
//! The solver knows nothing of Rapier: moving solids reach it through [`Coupling`], which
//! places boundary particles before a step and receives the fluid forces after the pressure
//! correction.

mod added_mass;
mod advect;
mod compatible;
mod correct;
pub mod energy;
mod paper;
mod predict;
mod pressure;
mod projection;
mod sensor;
mod step;
mod surface;
mod viscous;
mod wall_tangent;

pub use energy::{EnergyStep, EnergyTotals};
pub use sensor::{wall_kernel_integral, SensorPatch};
pub use step::StepReport;
pub use viscous::RheologyStats;

use crate::kernel::Kernel;
use crate::linsolve::{CsrMatrix, PressureSolver, SolveParams};
use crate::neighbours::{NeighbourList, Periodic};
use crate::particles::Particles;
use crate::scene::{ModifiedOptions, PairMean, PaperOptions, Rheology, Scheme, TimeOptions};
use std::time::Instant;

/// Fluid force on one body for one step, per unit width.
#[derive(Clone, Copy, Debug, Default)]
pub struct BodyLoad {
    /// N/m.
    pub pressure: [f64; 2],
    pub viscous: [f64; 2],
    /// N·m/m about the body's centre of mass.
    pub torque: f64,
}

/// The seam between the fluid and the rigid bodies.
pub trait Coupling {
    /// Number of moving bodies; body particles carry `Owner::Body(k)` with k below this.
    fn bodies(&self) -> usize;
    /// Writes position, velocity and acceleration of every body particle at the bodies'
    /// current pose (v = V + Ω × r, a = A + Ω̇ × r − Ω² r).
    fn update_boundaries(&self, parts: &mut Particles);
    /// Centre of mass of body k (torques are taken about it).
    fn centre(&self, k: usize) -> [f64; 2];
    /// Largest speed of any point of any body (m/s), for the time-step limit.
    fn max_speed(&self) -> f64;
    /// Body k's shape at its current pose (world coordinates), for keeping fluid out of it.
    fn geometry(&self, k: usize) -> &crate::scene::geometry::SolidGeometry;
    /// Velocity of body k's centre (m/s); rotation is ignored when pushing fluid out.
    fn velocity(&self, k: usize) -> [f64; 2];
    /// Angular velocity of body k (rad/s).
    fn angular_velocity(&self, _k: usize) -> f64 {
        0.0
    }
    /// Kinetic and potential energy of all bodies together (J/m), for the energy ledger.
    fn energy(&self) -> [f64; 2] {
        [0.0, 0.0]
    }
    /// Hands the fluid loads over and advances the bodies from t to t + dt.
    fn transmit_forces(&mut self, t: f64, dt: f64, loads: &[BodyLoad]) -> Result<(), String>;
    /// Body k's acceleration over the last step, (A_x, A_y, α).
    fn acceleration(&self, _k: usize) -> [f64; 3] {
        [0.0; 3]
    }
    /// Whether body k's rotation is locked.
    fn rotation_locked(&self, _k: usize) -> bool {
        true
    }
    /// Advances the bodies from t to t + dt with the load F₁ + K (a − a_prev), the step's
    /// accelerations a solved with it (`bodies::Bodies::step_implicit`; `k` is 3n × 3n,
    /// row-major). Returns the Rapier steps tried and whether a converged. Without a body
    /// engine, the explicit step.
    #[allow(clippy::too_many_arguments)]
    fn step_implicit(
        &mut self,
        t: f64,
        dt: f64,
        f1: &[BodyLoad],
        _k: &[f64],
        _a_prev: &[[f64; 3]],
        _tol: f64,
        _max_iter: usize,
    ) -> Result<(usize, bool), String> {
        self.transmit_forces(t, dt, f1).map(|_| (1, true))
    }
}

/// A coupling with no moving bodies.
pub struct NoBodies;

impl Coupling for NoBodies {
    fn bodies(&self) -> usize {
        0
    }
    fn update_boundaries(&self, _: &mut Particles) {}
    fn centre(&self, _: usize) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn max_speed(&self) -> f64 {
        0.0
    }
    fn geometry(&self, _: usize) -> &crate::scene::geometry::SolidGeometry {
        unreachable!("no bodies")
    }
    fn velocity(&self, _: usize) -> [f64; 2] {
        [0.0, 0.0]
    }
    fn transmit_forces(&mut self, _: f64, _: f64, _: &[BodyLoad]) -> Result<(), String> {
        Ok(())
    }
}

/// Why a step could not be completed; the run stops with this as its diagnosis.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    #[error("blow-up at t = {t:.6} s: {what}")]
    BlowUp { t: f64, what: String },
    #[error("time step {dt:e} s fell below dt_min at t = {t:.6} s ({limit})")]
    TimeStepCollapse { t: f64, dt: f64, limit: &'static str },
    #[error("pressure solve failed at t = {t:.6} s: {what}")]
    Pressure { t: f64, what: String },
    #[error("rigid-body step failed at t = {t:.6} s: {what}")]
    Bodies { t: f64, what: String },
    #[error("implicit viscous solve failed at t = {t:.6} s: {what}")]
    Viscous { t: f64, what: String },
}

impl StepError {
    /// Stamps the time on errors raised by stages that do not know it.
    pub(crate) fn at(self, t: f64) -> Self {
        match self {
            StepError::Pressure { what, .. } => StepError::Pressure { t, what },
            StepError::Viscous { what, .. } => StepError::Viscous { t, what },
            e => e,
        }
    }
}

/// Everything the solver needs from the scene, resolved once.
#[derive(Clone, Debug)]
pub struct SolverConfig {
    pub scheme: Scheme,
    pub dx: f64,
    pub kernel: Kernel,
    pub gravity: [f64; 2],
    pub rho0: f64,
    pub mu: f64,
    pub rheology: Rheology,
    /// Backward-Euler viscous step (`fluid.implicit_viscosity`).
    pub implicit_viscosity: bool,
    pub pair_mean: PairMean,
    pub modified: ModifiedOptions,
    pub paper: PaperOptions,
    pub time: TimeOptions,
    pub coupling: crate::scene::CouplingOptions,
    pub solve: SolveParams,
    pub periodic_x: Option<Periodic>,
    pub periodic_y: Option<Periodic>,
    /// The fixed solids' shapes (fluid is kept out of them).
    pub solids: Vec<crate::scene::geometry::SolidGeometry>,
}

/// Wall-clock seconds spent in each stage, summed over the run.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StageTimes {
    pub boundaries: f64,
    pub neighbours: f64,
    pub predict: f64,
    pub surface: f64,
    pub pressure_assemble: f64,
    pub pressure_solve: f64,
    pub correct: f64,
    pub bodies: f64,
    pub advect: f64,
}

/// Scratch arrays of the step, sized once and reused (no allocation in the time loop).
#[derive(Default)]
pub(crate) struct Workspace {
    /// This step's speed scale V ([`Solver::speed_scale`]), for the divergence's relaxation time.
    pub speed: f64,
    pub pos0: Vec<[f64; 2]>,
    pub vel0: Vec<[f64; 2]>,
    pub u_star: Vec<[f64; 2]>,
    /// The compatible gradient (`isph::compatible`): λ, the bulk rows and which of them see
    /// boundary particles, and the λ solve's right-hand side, Jacobi diagonal and CG vectors.
    pub lambda: Vec<[f64; 2]>,
    pub bulk: Vec<bool>,
    pub bulk_walls: Vec<bool>,
    pub pair_b: Vec<[f64; 2]>,
    pub pair_diag: Vec<f64>,
    /// The λ system's off-diagonal entries (column, W_ij) row by row, each row's count and
    /// right-hand side, and where each row's slot starts (a row's slot is as long as its pair
    /// list).
    pub lam_entries: Vec<(u32, f64)>,
    pub lam_rows: Vec<compatible::LamRow>,
    pub lam_offset: Vec<usize>,
    pub pair_r: Vec<[f64; 2]>,
    pub pair_z: Vec<[f64; 2]>,
    pub pair_p: Vec<[f64; 2]>,
    pub pair_ap: Vec<[f64; 2]>,
    pub div_r: Vec<f64>,
    /// Renormalisation matrix L_i = M_i^{-T}, row-major.
    pub lmat: Vec<[f64; 4]>,
    /// The fluid's own pressure gradient next to fixed walls (`modified.wall_tangential:
    /// Fluid`), and whether this step's wall terms take it (`wall_tangent`).
    pub(crate) wall_tan: Vec<wall_tangent::TangentRow>,
    pub(crate) wall_tan_on: bool,
    /// The fluid particles with a fixed wall in their support, and their rows and right-hand
    /// side changes from the solved pressure (`Solver::refresh_wall_tangents`).
    pub(crate) wall_tan_near: Vec<u32>,
    pub(crate) wall_tan_new: Vec<wall_tangent::TangentRow>,
    pub(crate) wall_tan_delta: Vec<f64>,
    /// Whether the last PPE was pinned at one particle (a closed box: `assemble_ppe`).
    pub(crate) pinned: bool,
    /// Σ_j V_j ∇W_ij (concentration gradient), for shifting and surface normals.
    pub grad_c: Vec<[f64; 2]>,
    /// The same with the anti-pairing factor, for shifting; written only where
    /// `modified.shift_anti_pairing` > 0.
    pub grad_c_shift: Vec<[f64; 2]>,
    pub normal: Vec<[f64; 2]>,
    pub near_surface: Vec<bool>,
    /// Away from walls, with a kernel sum C_i = Σ_j V_j W_ij at or above
    /// `surface_max_concentration`: never a surface particle.
    pub full_support: Vec<bool>,
    /// Whether a moving body's boundary particles are in the fluid particle's support (set
    /// by `detect_surface`): the loads on the bodies are summed over these particles only.
    pub touches_body: Vec<bool>,
    pub mu: Vec<f64>,
    pub rhs: Vec<f64>,
    /// Right-hand side gathered onto the unknowns.
    pub rhs_u: Vec<f64>,
    pub x: Vec<f64>,
    /// The PPE's warm start, kept for a second try with a new AMG hierarchy.
    pub x_start: Vec<f64>,
    /// The last PPE solve failed with a carried-over hierarchy and was retried with a new one.
    pub ppe_retried: bool,
    /// Unknown index of each fluid particle, u32::MAX for Dirichlet ones.
    pub unknown: Vec<u32>,
    /// Interior particles held at P = 0 in the PPE: the rows without fluid support
    /// (`pressure::ROW_SUPPORT`) and one particle per pocket ([`pressure::find_pockets`]);
    /// the number of pockets.
    pub held: Vec<bool>,
    pub pockets: usize,
    /// Set while the PPE is assembled again to search for pockets after a failed solve.
    pub search_pockets: bool,
    pub pocket_queue: Vec<u32>,
    /// `unknown` of the previous step, and per unknown its index then (u32::MAX if new).
    pub unknown_prev: Vec<u32>,
    pub old_of_new: Vec<u32>,
    /// The fluid was renumbered this step: unknowns are matched with the last step's through `perm`.
    pub reordered: bool,
    /// Steps the AMG hierarchy has been kept, and the iterations right after its build.
    pub amg_age: usize,
    pub amg_base_iterations: usize,
    pub unknown_of: Vec<u32>,
    /// Per unknown, where its row's scratch slot starts in `row_entries` (n + 1 entries).
    pub slot_ptr: Vec<usize>,
    /// PPE rows (column, value) before compaction into CSR.
    pub row_entries: Vec<(u32, f64)>,
    /// Per unknown: its row's length and right-hand side.
    pub row_info: Vec<(u32, f64)>,
    pub acc: Vec<[f64; 2]>,
    pub rho_star: Vec<f64>,
    pub scratch2: Vec<[f64; 2]>,
    pub perm: Vec<u32>,
    pub scratch1: Vec<f64>,
    pub scratch_flags: Vec<crate::particles::SurfaceFlag>,
    pub loads: Vec<BodyLoad>,
    /// The implicit coupling's response fields and matrix.
    pub added: added_mass::AddedMass,
    /// Per body, its centre of mass before the bodies' step.
    pub(crate) centres: Vec<[f64; 2]>,
    /// Per fluid particle: whether `keep_out_of_solids` put it back this step.
    pub(crate) moved: Vec<bool>,
    /// One solid's part boxes (`SolidGeometry::part_boxes_into`).
    pub(crate) part_boxes: Vec<([f64; 2], [f64; 2])>,
    /// Per fixed-size chunk of the fluid, its partial body loads (`body_loads`) and
    /// response loads (`response_loads`), summed in chunk order.
    pub(crate) load_partial: Vec<BodyLoad>,
    pub(crate) resp_partial: Vec<[f64; 3]>,
    pub(crate) resp_loads: Vec<[f64; 3]>,
    /// Per body, (V, ω) before the bodies' step, for the work the fluid does on them.
    pub twist0: Vec<([f64; 2], f64)>,
    /// uⁿ⁺¹ before the implicit viscous step, for the energy ledger.
    pub u_corr: Vec<[f64; 2]>,
    /// Each fluid particle's shift δr of this step (m).
    pub shift: Vec<[f64; 2]>,
    pub sums: energy::Sums,
    pub visc: viscous::ViscousWork,
    /// The density term's share of the PPE source, per fluid particle.
    pub density_source: Vec<f64>,
    /// Per fluid particle: whether its PPE row has fluid support (`pressure::ROW_SUPPORT`).
    pub supported: Vec<bool>,
    pub exact: projection::ExactWork,
    /// Iterations of this step's λ solve (`isph::compatible`).
    pub lambda_iterations: usize,
}

/// The ISPH solver: configuration, neighbour list, the PPE matrix and solver, scratch.
pub struct Solver {
    pub cfg: SolverConfig,
    pub nl: NeighbourList,
    pub matrix: CsrMatrix,
    pub psolver: PressureSolver,
    pub(crate) ws: Workspace,
    pub times: StageTimes,
    /// Largest fluid acceleration of the last step (m/s²), for the force time-step limit.
    pub last_acc_max: f64,
    pub steps: usize,
    /// The energy ledger of the last step (of the initial state before the first).
    pub energy: EnergyStep,
    /// Shear-rate evaluations and the effective-viscosity range over the run.
    pub rheology: RheologyStats,
    /// `SLIDEWAVE_DUMP_PPE=DIR`: write every 50th PPE (matrix, rhs, warm start) there, for
    /// tuning the linear solver on real matrices. Read once, at construction.
    dump_ppe: Option<std::path::PathBuf>,
}

impl Solver {
    pub fn new(cfg: SolverConfig) -> Self {
        Solver {
            cfg,
            nl: NeighbourList::new(),
            matrix: CsrMatrix::new(),
            psolver: PressureSolver::new(),
            ws: Workspace::default(),
            times: StageTimes::default(),
            last_acc_max: 0.0,
            steps: 0,
            energy: EnergyStep::default(),
            rheology: RheologyStats::default(),
            dump_ppe: std::env::var_os("SLIDEWAVE_DUMP_PPE").map(std::path::PathBuf::from),
        }
    }

    /// True where the next step depends on nothing of the solver's past but `steps`,
    /// `last_acc_max`, the neighbour list's cell order and the particles: its pressure solve
    /// builds a new preconditioner (the AMG hierarchy is kept for at most
    /// `solver.amg.reuse_steps` steps), so the hierarchy need not be saved. Checkpoints are
    /// taken only at such steps (`sim::checkpoint`).
    pub fn at_fresh_preconditioner(&self) -> bool {
        use crate::linsolve::Preconditioner;
        self.cfg.scheme == Scheme::Paper
            || self.cfg.solve.preconditioner == Preconditioner::Jacobi
            || !pressure::keeps_hierarchy(&self.cfg.solve.amg, &self.ws, &self.psolver)
            // A hierarchy with no coarse level (none built yet, no fluid, or a system so small
            // it is solved on one level) cannot be kept: the next solve builds one anyway.
            || self.psolver.amg().num_levels() < 2
    }

    pub(crate) fn resize(&mut self, parts: &Particles) {
        let nf = parts.nf;
        let compatible = self.compatible_weights_on();
        let ws = &mut self.ws;
        ws.pos0.resize(nf, [0.0; 2]);
        ws.vel0.resize(nf, [0.0; 2]);
        ws.u_star.resize(nf, [0.0; 2]);
        if compatible {
            for v in [&mut ws.lambda, &mut ws.pair_b, &mut ws.pair_r, &mut ws.pair_z, &mut ws.pair_p, &mut ws.pair_ap] {
                v.resize(nf, [0.0; 2]);
            }
            ws.pair_diag.resize(nf, 1.0);
            ws.bulk.resize(nf, false);
            ws.bulk_walls.resize(nf, false);
        }
        ws.div_r.resize(nf, 0.0);
        ws.lmat.resize(nf, [1.0, 0.0, 0.0, 1.0]);
        ws.grad_c.resize(nf, [0.0; 2]);
        ws.grad_c_shift.resize(nf, [0.0; 2]);
        ws.normal.resize(nf, [0.0; 2]);
        ws.near_surface.resize(nf, false);
        ws.mu.resize(nf, self.cfg.mu);
        ws.unknown.resize(nf, u32::MAX);
        ws.acc.resize(nf, [0.0; 2]);
        ws.rho_star.resize(nf, self.cfg.rho0);
        ws.rhs.resize(nf, 0.0);
        ws.shift.resize(nf, [0.0; 2]);
        ws.density_source.resize(nf, 0.0);
        ws.supported.resize(nf, true);
    }

    /// The ledger's state entries (KE, PE of fluid and bodies) for the current state, with
    /// every work zero: the row of t = 0.
    pub fn energy_state(&mut self, parts: &Particles, bodies: &dyn Coupling) -> EnergyStep {
        let nf = parts.nf;
        let [ke, pe] = self.ws.sums.energy(parts.mass, self.cfg.gravity, &parts.vel[..nf], &parts.pos[..nf]);
        let [body_ke, body_pe] = bodies.energy();
        EnergyStep { ke, pe, body_ke, body_pe, ..Default::default() }
    }
}

/// Times a closure into one of the stage counters.
#[inline]
pub(crate) fn timed<T>(slot: &mut f64, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let r = f();
    *slot += t0.elapsed().as_secs_f64();
    r
}
