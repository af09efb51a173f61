//! Scene description: the serde types of a `.ron` scene file, with defaults, plus loading,
//! `--set` overrides, validation and the geometry the rest of the code builds from.
//!
//! Lengths in m, times in s, densities in kg/m³, dynamic viscosity in Pa·s, masses of lab
//! blocks in kg (converted to kg per unit width with `width`).

pub mod domain;
pub mod geometry;
pub mod load;
pub mod locate;
pub mod validate;

pub use domain::{Estimate, Limits, DEFAULT_MAX_PARTICLES};
pub use load::{load_scene, load_scene_text, load_scene_with, parse_scene, LoadedScene, SceneError};

use crate::kernel::KernelKind;
use crate::linsolve::SolveParams;
use serde::{Deserialize, Serialize};

pub type P2 = (f64, f64);

/// A whole scene. Every field has a default, so a scene file names only what it changes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    pub name: String,
    /// Particle spacing (m). `--dx` rescales it; the smoothing length follows.
    pub dx: f64,
    /// h = h_factor · dx.
    pub h_factor: f64,
    pub kernel: KernelKind,
    /// Body force per unit mass (m/s²).
    pub gravity: P2,
    pub end_time: f64,
    /// Out-of-plane width (m): a 3D lab mass M becomes M / width per unit width.
    pub width: f64,
    /// Still-water level (m) that gauges measure elevation from; default: the top of the fluid.
    pub still_water_level: Option<f64>,
    /// x of the gauge origin in scene coordinates (e.g. the initial shoreline).
    pub x_origin: f64,
    pub fluid: Fluid,
    pub regions: Vec<Region>,
    pub solids: Vec<Solid>,
    pub block: Option<Block>,
    /// Periodic interval in x (lo, hi), for Poiseuille and Taylor–Green flows.
    pub periodic_x: Option<P2>,
    pub periodic_y: Option<P2>,
    pub initial_velocity: InitialVelocity,
    pub scheme: Scheme,
    pub modified: ModifiedOptions,
    pub paper: PaperOptions,
    pub solver: SolveParams,
    pub time: TimeOptions,
    /// How the fluid and the moving block exchange loads and motion each step.
    pub coupling: CouplingOptions,
    pub output: OutputOptions,
    /// Layers of boundary particles; default: enough to fill the kernel support.
    pub wall_layers: Option<usize>,
    /// Close the gaps the fluid lattice leaves at solid faces that lie between its lines
    /// (`gap_fill`): particles are added dx/2 off such faces and relaxed with their
    /// neighbours. false: the bare lattice, as before.
    pub fill_gaps: bool,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            name: "scene".into(),
            dx: 0.01,
            h_factor: 1.3,
            kernel: KernelKind::CubicSpline,
            gravity: (0.0, -9.81),
            end_time: 1.0,
            width: 1.0,
            still_water_level: None,
            x_origin: 0.0,
            fluid: Fluid::default(),
            regions: vec![],
            solids: vec![],
            block: None,
            periodic_x: None,
            periodic_y: None,
            initial_velocity: InitialVelocity::Rest,
            scheme: Scheme::Modified,
            modified: ModifiedOptions::default(),
            paper: PaperOptions::default(),
            solver: SolveParams::default(),
            time: TimeOptions::default(),
            coupling: CouplingOptions::default(),
            output: OutputOptions::default(),
            wall_layers: None,
            fill_gaps: true,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Fluid {
    pub density: f64,
    /// Dynamic viscosity μ (Pa·s) for the Newtonian model; the base viscosity otherwise.
    pub viscosity: f64,
    pub rheology: Rheology,
    /// Solve the viscous term implicitly (backward Euler, `isph::viscous`): no viscous time
    /// step limit, for yield-stress fluids whose capped viscosity would make the explicit
    /// limit h²/ν impractically small. Modified scheme only.
    pub implicit_viscosity: bool,
    /// How a non-Newtonian pair's viscosity is formed from μ_i and μ_j in the viscous term.
    pub pair_mean: PairMean,
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid {
            density: 1000.0,
            viscosity: 1.0e-3,
            rheology: Rheology::Newtonian,
            implicit_viscosity: false,
            pair_mean: PairMean::Harmonic,
        }
    }
}

/// The pair viscosity μ_ij of the Morris viscous term for non-Newtonian laws (a Newtonian
/// fluid has μ_i = μ_j and keeps the sum μ_i + μ_j = 2μ_ij bit for bit).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum PairMean {
    /// μ_ij = 2 μ_i μ_j/(μ_i + μ_j): the shear stress is continuous across a pair, so the
    /// softer side sets the flux, as for diffusion with a discontinuous coefficient
    /// (Patankar 1980, §4.2-3). The default.
    Harmonic,
    /// μ_ij = (μ_i + μ_j)/2 (Morris et al. 1997's form): next to a plug it lets the capped
    /// plug viscosity leak into the yielded neighbour (VALIDATION.md, "Rheology").
    Arithmetic,
}

/// Viscosity law μ(γ̇), γ̇ = sqrt(2 D:D). Non-Newtonian laws cap μ at `mu_max`: with the
/// explicit viscous term it bounds the time step (h²/ν), and it is the viscosity of an
/// unyielded region (the regularisation, with Papanastasiou's `m`, of a yield stress).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Rheology {
    Newtonian,
    /// μ = K γ̇^(n−1).
    PowerLaw {
        k: f64,
        n: f64,
        mu_max: f64,
    },
    /// Bingham–Papanastasiou: μ = μ_p + τ_y (1 − e^(−m γ̇))/γ̇.
    BinghamPapanastasiou {
        mu_p: f64,
        tau_y: f64,
        m: f64,
        mu_max: f64,
    },
    /// Herschel–Bulkley with Papanastasiou regularisation: μ = K γ̇^(n−1) + τ_y (1 − e^(−m γ̇))/γ̇.
    HerschelBulkley {
        k: f64,
        n: f64,
        tau_y: f64,
        m: f64,
        mu_max: f64,
    },
}

/// A region filled with fluid particles on a square lattice of spacing dx.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Region {
    Rectangle {
        min: P2,
        max: P2,
    },
    /// Any simple polygon (vertices in order).
    Polygon {
        points: Vec<P2>,
    },
    /// A disc: the lattice points within `radius` of `center`.
    Circle {
        center: P2,
        radius: f64,
    },
}

/// A fixed solid. Its shape feeds both Rapier colliders and the fluid's wall particles.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Solid {
    pub name: String,
    pub shape: Shape,
    /// Coulomb friction coefficient of this solid against blocks. Rapier combines the two by
    /// their minimum; unset, the block's `friction` is the one used.
    pub friction: Option<f64>,
}

impl Default for Solid {
    fn default() -> Self {
        Solid { name: "solid".into(), shape: Shape::Polyline { points: vec![] }, friction: None }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Shape {
    /// Open wall: the fluid lies on the left of the path from the first point to the last,
    /// the solid (wall_layers · dx thick) on its right.
    Polyline { points: Vec<P2> },
    /// One straight wall, fluid on its left as for `Polyline`.
    Segment { a: P2, b: P2 },
    /// A half-space wall through `point` with the fluid on the side `normal` points to,
    /// sampled over `half_length` either side of `point`.
    HalfSpace { point: P2, normal: P2, half_length: f64 },
    /// A filled convex polygon (counter-clockwise or clockwise), fluid outside.
    Polygon { points: Vec<P2> },
}

/// The sliding block.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Block {
    pub name: String,
    /// Convex polygon, world coordinates at t = 0.
    pub points: Vec<P2>,
    /// Lab mass (kg) of the whole block; per unit width it is mass / scene.width.
    pub mass: Option<f64>,
    /// Alternative to `mass`: density (kg/m³), mass per width = density · area.
    pub density: Option<f64>,
    /// Coulomb friction coefficient on the solids.
    pub friction: f64,
    pub restitution: f64,
    /// The rollers guide the block: rotation locked unless this is false.
    pub lock_rotation: bool,
    pub motion: Motion,
    /// Unit direction of a prescribed slide (down the slope).
    pub direction: P2,
}

impl Default for Block {
    fn default() -> Self {
        Block {
            name: "block".into(),
            points: vec![],
            mass: None,
            density: None,
            friction: 0.0,
            restitution: 0.0,
            lock_rotation: true,
            motion: Motion::Dynamic,
            direction: (std::f64::consts::FRAC_1_SQRT_2, -std::f64::consts::FRAC_1_SQRT_2),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum Motion {
    /// Rapier integrates gravity, fluid forces, contacts and friction.
    Dynamic,
    /// s(t) = s0·ln cosh(t/t0), s0 = u_t²/a0, t0 = u_t/a0, stopping at `stop` (m along the slope).
    LnCosh { a0: f64, u_t: f64, stop: f64 },
    /// A CSV table with columns t,s (path relative to the scene file), interpolated between its
    /// rows as `interpolation` says.
    Table {
        file: String,
        #[serde(default)]
        interpolation: TableInterpolation,
    },
}

/// How a slide table is read between its rows.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
pub enum TableInterpolation {
    /// Monotone piecewise cubic (Fritsch & Carlson 1980): s and its velocity continuous, the
    /// acceleration bounded, no overshoot where the table comes to rest.
    #[default]
    MonotoneCubic,
    /// Straight lines between rows: the velocity jumps at every row.
    Linear,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub enum InitialVelocity {
    Rest,
    Uniform {
        u: P2,
    },
    /// u = −U cos(2πx/L) sin(2πy/L), v = U sin(2πx/L) cos(2πy/L).
    TaylorGreen {
        u0: f64,
        l: f64,
    },
    /// Pure strain about `center`: u = a0 (x − x_c), v = −a0 (y − y_c), the initial field of
    /// Monaghan's (1994) elliptical drop.
    Strain {
        a0: f64,
        center: P2,
    },
    /// A linear standing wave η = a cos(k(x − x0)) cos(ωt), k = 2π/`wavelength`, over a bed at
    /// y = `bed` under water `depth` deep, taken at ωt = π/2: the surface is flat (the lattice
    /// as at rest, so the rest state's potential energy is the initial one) and all of the wave's
    /// energy ¼ρga²L is kinetic, u = ∇φ with φ = (aω/(k sinh kd)) cosh(k(y − bed)) cos(k(x − x0)),
    ///
    ///   u = (aω/sinh kd) cosh(k(y − bed)) sin(k(x − x0)),
    ///   v = −(aω/sinh kd) sinh(k(y − bed)) cos(k(x − x0)),
    ///
    /// with ω² = g k tanh(kd) (Dean & Dalrymple 1991, §4.4). Started from rest instead, the
    /// wave's surface is the lattice cut by the cosine, a staircase one dx high.
    StandingWave {
        amplitude: f64,
        wavelength: f64,
        depth: f64,
        bed: f64,
        #[serde(default)]
        x0: f64,
    },
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Scheme {
    /// The source paper's three steps, literally.
    Paper,
    /// The corrected scheme of DESIGN.md §2.2.
    Modified,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum SurfaceDetection {
    /// ∇·r < threshold (Lee et al. 2008; Lind et al. 2012).
    DivR,
    /// Paper: ρ* < β ρ0.
    Density,
}

/// The pressure gradient of the correction step.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum PressureGradient {
    /// L_i Σ_j V_j (P_j − P_i) ∇W_ij: exact for linear P, but not the adjoint of the PPE's
    /// divergence, so the pressure's work is sign-indefinite and grows as dt shrinks.
    Renormalised,
    /// Σ_j V_j (P_i + P_j) ∇W_ij: the negative adjoint of the divergence Σ_j V_j (u_j − u_i)·∇W_ij
    /// of the PPE source, so the projection cannot create kinetic energy; momentum-conserving.
    /// Both are divided by the kernel's lattice moment, so that they are exact for linear
    /// fields on a square lattice. Off the lattice it is not exact for linear P: a still tank
    /// stirs itself up where the free surface meets the walls (0.14 m/s after 10 s,
    /// VALIDATION.md, "Energy").
    Symmetric,
    /// The renormalised gradient, with antisymmetric pair weights ½(L_i + L_j)∇W_ij +
    /// W_ij(λ_j − λ_i) in the bulk of the fluid, λ making those rows' weights sum to zero; the
    /// PPE source's divergence of the bulk rows is then its negative adjoint, whatever
    /// `divergence` says (`isph::compatible`).
    Compatible,
}

/// The velocity divergence of the PPE source.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Divergence {
    /// Σ_j V_j (u_j − u_i)·∇W_ij: exact for a linear u only where the particles' moment
    /// Σ_j V_j r_ji ⊗ ∇W_ij is the identity (a square lattice, up to the kernel's 1.0105).
    /// The default before the compatible divergence (with the relaxation); still water then
    /// stirs itself up next to the side walls (VALIDATION.md).
    Plain,
    /// tr(L_i Σ_j V_j (u_j − u_i) ⊗ ∇W_ij), with the gradient's renormalisation L_i (Bonet &
    /// Lok 1999): exact for a linear u on any particle arrangement.
    Renormalised,
    /// The negative adjoint of the renormalised pressure gradient G (with `gradient:
    /// Renormalised`): −(Gᵀu)_i = Σ_j V_j (L_jᵀu_j + L_iᵀu_i)·∇W_ij over the fluid neighbours j
    /// that have a gradient (isolated particles have none), on interior rows whose support holds
    /// no free-surface particle and no body; the plain divergence on the others. On those rows
    /// the projection's work −dt Σ V u*·G P is then dt Σ V P (−Gᵀu*), the pressure times the
    /// divergence the PPE answers, where the renormalised gradient with the plain divergence
    /// leaves a first-order term −dt Σ V u*·(G + Dᵀ) P of either sign with the hydrostatic P in
    /// it. Next to the free surface the adjoint reads the surface's motion as a divergence (its
    /// row sums there are the surface flux), so those rows keep the plain one. It is not
    /// Galilean invariant where the particles are disordered (Σ_j V (L_i + L_j)∇W_ij ≠ 0), which
    /// `gradient: Compatible` is (VALIDATION.md, "A standing wave started flat, the adjoint
    /// divergence and a compatible gradient").
    Adjoint,
    /// The divergence of `gradient: Compatible` (`isph::compatible`) on bulk rows, Σ_j V_j
    /// w_ij·u_j + V (Σ_j q_ij)·u_i with antisymmetric, λ-corrected pair weights, with the
    /// renormalised gradient kept: a difference form, Galilean invariant, and the negative
    /// adjoint of a gradient that differs from the renormalised one only by the averaging of L
    /// over each pair and λ. Hydrostatics stays exact, so no split is needed. The default, with
    /// `divergence_relaxation: 4e-3` (VALIDATION.md, "The compatible divergence as the default").
    Compatible,
}

/// How boundary particles enter the PPE source's divergence Σ_j V (u_j − u_i)·∇W_ij.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum WallDivergence {
    /// Fixed walls with the ghost velocity u_w = u_i − 2((u_i − v_w)·n_w) n_w, the fluid's
    /// velocity relative to the wall mirrored in the wall's normal n_w: the wall's term is
    /// −2 Σ_w V ((u_i − v_w)·n_w) n_w·∇W_iw, the velocity's counterpart of the mirrored pressure
    /// P_w = P_i + ρ(g − a_w)·(r_w − r_i) that the Laplacian and the gradient take (the kernel
    /// sees only the fluid's side of the jump in normal velocity at the wall, half of it, unless
    /// the ghost mirrors it); flow along the wall adds nothing. Moving bodies as `Body`.
    Mirror,
    /// `Mirror` at moving bodies too. It slows the Heinrich block from 0.80 to 0.56 m/s and
    /// makes a floating box heave ±2.4 cm (VALIDATION.md, "Energy"): not understood, an option.
    MirrorAll,
    /// With the wall's own velocity v_w (the default): the normal part of the wall's term is
    /// half as large, and flow along a wall whose particles do not surround the fluid particle
    /// evenly reads as a divergence. With the plain divergence a tank at rest then grew a
    /// zig-zag of the fluid column next to each side wall from 3.4 s on (0.76 m/s at 10 s),
    /// which `Mirror` held at 0.0024 m/s; the default compatible divergence holds it at 0.0029
    /// m/s with `Body` (VALIDATION.md, "Energy").
    Body,
}

/// What a fixed wall's pressure carries along the wall, in the extrapolation
/// P_w = P_i + ρ a_n (n·(r_w − r_i)) + ρ G_t (t·(r_w − r_i)) (n the wall's normal, t its tangent,
/// a = g − a_w). The wall's Neumann condition fixes only the normal part, a_n = a·n.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum WallTangential {
    /// G_t = a·t: the whole of ρ(g − a_w)·(r_w − r_i), hydrostatic along the wall too (the
    /// default). Exact for water at rest, but it holds up a film one particle thick, or a lone
    /// particle, against gravity along a slope: on a 30° incline a film slid at 0.69 g sin θ
    /// and a lone particle not at all, and on the Heinrich coast one particle skated up to
    /// 1.50 m (VALIDATION.md, "The walls' pressure along the wall").
    Hydrostatic,
    /// G_t = a·t where the fluid around the particle spans two dimensions, the fluid's own
    /// derivative of P/ρ along the wall where it lies along the wall only (a film one particle
    /// thick), blended in between, and 0 with no fluid along the wall, from the pressure the
    /// PPE solves with them (`isph::wall_tangent`). The film and the lone particle slide at
    /// 0.998 g sin θ, water at rest is as with `Hydrostatic`, and Martin & Moyce meets its
    /// front target at three steps; but the Heinrich 4 m trough at dx 0.036 moves 3.4 % / 7.1 %
    /// (prescribed / dynamic block) from the default step to a quarter of it, against 1.8 % /
    /// 3.4 %, which is why it is not the default. Fixed solids only: a moving body's walls keep
    /// `Hydrostatic`, as do all walls with `wall_hydrostatic: false` or `projection: Exact`.
    Fluid,
}

/// How positions advance over a step.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Advection {
    /// xⁿ⁺¹ = xⁿ + dt/2 (uⁿ + uⁿ⁺¹).
    Trapezoid,
    /// xⁿ⁺¹ = xⁿ + dt uⁿ⁺¹ (symplectic Euler: kick with the forces at xⁿ, then drift).
    Symplectic,
}

/// Which pressure the projection takes.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum Projection {
    /// From Shao & Lo's compact Laplacian (an approximate projection).
    Approximate,
    /// The pressure whose gradient removes the most kinetic energy (normal equations GᵀG,
    /// Cummins & Rudman 1999): the pressure step does no positive work. Needs the
    /// hydrostatic split.
    Exact,
}

/// Options of the modified scheme; each deviation from the paper can be switched alone.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModifiedOptions {
    /// Gravity added in the correction step, outside the PPE (with hydrostatic wall pressure).
    pub gravity_outside_ppe: bool,
    /// Walls carry P_w = P_f + ρ(g − a_w)·(r_w − r_f); off: P_w = P_f.
    pub wall_hydrostatic: bool,
    /// Include the moving body's (lagged) acceleration a_w in the wall condition. Off by
    /// default: it destabilises light bodies (explicit added-mass instability).
    pub wall_body_acceleration: bool,
    pub surface: SurfaceDetection,
    pub div_r_threshold: f64,
    /// A particle whose kernel sum C_i = Σ_j V_j W_ij (walls included) reaches this is not
    /// on the free surface whatever ∇·r says: its support is full. ∇·r also drops where
    /// particles cluster (C > 1), and such clusters, made Dirichlet, feed themselves.
    /// Surface particles have C ≈ 0.75; 1 or more switches the test off.
    pub surface_max_concentration: f64,
    /// The same bound for a particle with boundary particles in its support, on the fluid's
    /// own kernel sum Σ_fluid V_j W_ij, and only from at least half the neighbours a support
    /// holds on the lattice: the sum with the walls reaches 0.9–0.99 where a free surface meets
    /// a wall (bounding it made the corner climb the wall across a lattice gap), and particles
    /// piled onto each other in a film reach the bound with three fluid neighbours (on the
    /// Heinrich block's top they then took 1 MPa and threw the block off the slope). A particle
    /// on the bed of a collapsing column, clustered (C_i = 1.02–1.10, ∇·r 1.45–1.48, 1.4 m under
    /// the surface, 19 fluid and 2 wall neighbours), was flagged as free surface without it,
    /// held at P ≈ 0, and the water around it blew up (Martin & Moyce at dx 0.04 and a quarter
    /// step, VALIDATION.md). A value no particle reaches (10) leaves ∇·r to decide alone next to
    /// walls, as before.
    pub surface_max_concentration_at_walls: f64,
    /// A particle whose kernel sum C_i (walls included) is below this is on the free surface
    /// whatever ∇·r says: its support is mostly empty (the particle-number-density test of
    /// MPS, Koshizuka & Oka 1996). Inside the fluid C_i stays above about 0.7.
    pub surface_min_concentration: f64,
    /// Surface particles carry the pressure extrapolated from P = 0 at dx/2 outside them
    /// (the true free surface); off: P = 0 on the surface particles themselves.
    pub surface_offset: bool,
    /// The surface extrapolation uses the particle's own acceleration, ∇P = ρ(g − a_s);
    /// false: the hydrostatic ∇P = ρg.
    pub surface_offset_acceleration: bool,
    /// Kernel-gradient-corrected (renormalised) pressure gradient.
    pub kernel_correction: bool,
    /// Velocity-scaled Fickian shifting coefficient A (0 switches shifting off).
    pub shifting: f64,
    /// Cap on one step's shift, in units of dx.
    pub shift_cap: f64,
    /// R of the anti-pairing factor 1 + R (W_ij/W(dx))⁴ in the concentration gradient that
    /// drives shifting (see `isph::surface`); 0 leaves Σ_j V_j ∇W_ij. The default 0.2 is Lind
    /// et al. (2012)'s value. Without it a slow flow's particles pair up and the water expands.
    /// With the default divergence, R = 0.2 against 0 (VALIDATION.md, "Anti-pairing in
    /// shifting as the default"):
    /// - Taylor–Green 40² at the default / half step: −0.30 / −1.02 % against +4.90 / +5.76 %;
    /// - the elliptical drop's kinetic energy: 0.11 % off against 1.16 %;
    /// - the Heinrich run at dx 0.018: the fluid gains +53.8 J/m after the block stops, up to
    ///   6 s, against +132.5.
    ///
    /// The price: the dynamic Heinrich block's 4 m trough moves −3.4 % from the default step to
    /// a quarter of it (−2.6 % with R = 0).
    pub shift_anti_pairing: f64,
    /// Density-invariance term α·(ρ0 − ρ_sum)/(ρ0 dt²) added to the PPE source (0 = off):
    /// each step it removes about the fraction α of the density error that the
    /// divergence-free projection lets build up. With the former default 0.01 the water over
    /// the stopped Heinrich block thinned to 0.9 ρ0, the channel gained about 0.1 m² of water
    /// by 2 s, and the 8 and 12 m gauges rose by 5 cm before the first wave could reach
    /// them; the force limit, set by the resulting pressure noise, then cut dt. The default
    /// 0.05 removes most of that. 0.1 removes a little more but makes the corner of a free
    /// surface and a wall circulate at 0.18 m/s where the lattice leaves a gap at the wall
    /// (VALIDATION.md, "Density invariance"). Below `density_invariance_dt` the coefficient
    /// is scaled by dt/dt_ref.
    pub density_invariance: f64,
    /// Reference step dt_ref (s) of the density term: below it the coefficient is
    /// α·dt/dt_ref, so the density relaxes over the fixed time dt_ref/α (0.08 s by default)
    /// whatever the step, instead of over a fixed number of steps; 0 keeps α per step. With
    /// α per step the term's pressure grows as 1/dt²: with dt_max = 5e-4 s the Heinrich
    /// block jumped to 0.19 m/s in its first 0.01 s and then stalled (VALIDATION.md).
    pub density_invariance_dt: f64,
    /// Apply the density term also to particles with no interior fluid neighbour (in films
    /// one or two particles thick); see `isph::correct::ppe_source_modified`.
    pub density_invariance_in_films: bool,
    /// XSPH velocity smoothing ε (0 = off, the default here).
    pub xsph: f64,
    /// Morris et al. (1997) wall-distance ratio cap for the no-slip ghost velocity.
    pub no_slip: bool,
    pub gradient: PressureGradient,
    /// The PPE source's divergence. With `gradient: Symmetric` it is always the plain one
    /// (that gradient's adjoint).
    pub divergence: Divergence,
    pub wall_divergence: WallDivergence,
    /// The fixed walls' pressure along the wall: hydrostatic, or the fluid's own gradient.
    pub wall_tangential: WallTangential,
    pub advection: Advection,
    /// Solve for the dynamic pressure p_d = P − ρ g·r instead of the total pressure P. The
    /// hydrostatic part's gradient is ρg exactly, so gravity and it cancel analytically, the
    /// walls become homogeneous Neumann (∂p_d/∂n = −ρ a_w·n) and the surface Dirichlet value
    /// carries the elevation (p_d = P_s − ρ g·r_s). The discrete Laplacian's and gradient's
    /// errors then act on the small dynamic part only: a tank at rest has p_d ≡ 0 and stays
    /// at rest. Needs `gravity_outside_ppe`, `wall_hydrostatic` and the renormalised gradient.
    pub hydrostatic_split: bool,
    pub projection: Projection,
    /// Relative residual at which the exact projection's CG stops: the divergence it leaves,
    /// as a fraction of u*'s (the approximate projection leaves 0.84–0.96 of it).
    pub projection_tol: f64,
    /// Lowest gauge pressure (Pa) the solved pressure may take where the fluid has a free
    /// surface (None: no floor). See `isph::pressure::apply_pressure_floor`.
    pub pressure_floor: Option<f64>,
    /// Relaxation time τ (s) of the divergence the last projection left: the PPE source feeds
    /// the divergence of uⁿ back as ∇·uⁿ/max(dt, τ_eff) instead of ∇·uⁿ/dt, τ_eff = min(τ, h/V)
    /// (V the fastest particle's or body's speed), with the part a
    /// divergence-free flow acquires by moving, −dt ∇u:∇uᵀ, kept in full through its explicit
    /// value (see `isph::correct::ppe_source_modified`); with it the density term's
    /// coefficient scales as (dt/dt_ref)², so that its pressure does not depend on the step
    /// either (`isph::correct::density_coefficient`). 0: off, ∇·uⁿ/dt and dt/dt_ref. 4e-3 s
    /// (the default; the default `time.dt_max` and `density_invariance_dt`) leaves a run at
    /// dt_max as it was and, with the compatible divergence, holds the Heinrich block and its
    /// 4 m gauge within 3 % from the default step to a quarter of it (VALIDATION.md, "The
    /// compatible divergence as the default"). On the bulk rows of the compatible (or adjoint)
    /// divergence the incoming divergence is measured with that operator, the one the last
    /// projection answered.
    pub divergence_relaxation: f64,
    /// Band (in dx) next to a solid within which a free-surface particle loses its velocity
    /// into the solid (relative to it) at the start of a step, as an inelastic impact, without
    /// being moved; 0 (the default): off. A surface particle's pressure is the Dirichlet value,
    /// and the walls' pressure extrapolated from it holds a film's weight but cannot stop its
    /// fall, so without the band a film falling onto a wall goes into it until
    /// `keep_out_of_solids` puts it back (dx/10 inside, moved to dx/4 outside): a discrete
    /// event whose step a round-off change can move (VALIDATION.md, "A slide table read as a
    /// monotone cubic", "Where two runs perturbed at round-off part"). Booked with the wall
    /// re-projection in the ledger. At 0.45 (resting water stands dx/2 off a wall) four of five
    /// Heinrich runs perturbed at round-off give the 4 m trough within 0.4–0.7 % (1.5–3.8 %
    /// without it), one of five still lies 2–5 % off, the drift with the step stays (−8.90 /
    /// −8.68 / −8.48 / −8.25 cm from the default to an eighth of the step at dx 0.036), and two
    /// of the option tests of
    /// `tests/energy.rs` fail with it (the mirrored walls' block peak moves 5.5 % with the
    /// step): an option, off by default.
    pub surface_wall_band: f64,
}

impl Default for ModifiedOptions {
    fn default() -> Self {
        ModifiedOptions {
            gravity_outside_ppe: true,
            wall_hydrostatic: true,
            wall_body_acceleration: false,
            surface: SurfaceDetection::DivR,
            div_r_threshold: 1.5,
            surface_max_concentration: 0.95,
            surface_max_concentration_at_walls: 0.95,
            surface_min_concentration: 0.6,
            surface_offset: true,
            surface_offset_acceleration: true,
            kernel_correction: true,
            shifting: 2.0,
            shift_cap: 0.1,
            shift_anti_pairing: 0.2,
            density_invariance: 0.05,
            density_invariance_dt: 4.0e-3,
            density_invariance_in_films: false,
            xsph: 0.0,
            no_slip: true,
            gradient: PressureGradient::Renormalised,
            divergence: Divergence::Compatible,
            wall_divergence: WallDivergence::Body,
            wall_tangential: WallTangential::Hydrostatic,
            advection: Advection::Trapezoid,
            hydrostatic_split: false,
            projection: Projection::Approximate,
            projection_tol: 1e-3,
            pressure_floor: Some(0.0),
            divergence_relaxation: 4.0e-3,
            surface_wall_band: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum RhoStar {
    /// ρ* = ρ0 + dt Σ m_j (u_i − u_j)·∇W_ij (the paper).
    Continuity,
    /// ρ* = Σ m_j W_ij at x** (Shao & Lo 2003).
    Summation,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperOptions {
    pub rho_star: RhoStar,
    /// Free surface where ρ* < β ρ0.
    pub beta: f64,
    /// Jacobi sweeps of the explicit PPE relaxation, per step.
    pub jacobi_sweeps: usize,
    pub jacobi_omega: f64,
    pub xsph: f64,
    /// Fixed dt (s); 0 = the paper's limits 0.1 dx/V_max and α dx²/ν.
    pub dt: f64,
}

impl Default for PaperOptions {
    fn default() -> Self {
        PaperOptions {
            rho_star: RhoStar::Continuity,
            beta: 0.95,
            jacobi_sweeps: 200,
            jacobi_omega: 1.0,
            xsph: 0.5,
            dt: 0.0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimeOptions {
    /// dt ≤ cfl · h / V_max (V_max includes the bodies). The default 0.35 is the largest
    /// value at which the Heinrich submarine's gauges no longer change with dt: its 4 m crest
    /// is 0.116, 0.109 and 0.115 m at 0.125, 0.25 and 0.35, and 0.139 m at 0.5 (VALIDATION.md).
    /// Dam-break fronts are the same up to 0.5.
    pub cfl: f64,
    /// dt ≤ force · sqrt(h / |a|_max).
    pub force: f64,
    /// dt ≤ viscous · h² / ν.
    pub viscous: f64,
    /// Upper bound on dt (s), which binds only while the flow is nearly at rest.
    pub dt_max: f64,
    /// Below this the run is declared unstable.
    pub dt_min: f64,
    /// A block moves at most this fraction of dx per fluid step.
    pub body_dx_fraction: f64,
    /// Rapier sub-steps per fluid step.
    pub body_substeps: usize,
    /// Velocity at which the run is declared blown up (m/s).
    pub max_speed: f64,
}

impl Default for TimeOptions {
    fn default() -> Self {
        TimeOptions {
            cfl: 0.35,
            force: 0.25,
            viscous: 0.125,
            dt_max: 4.0e-3,
            dt_min: 1.0e-8,
            body_dx_fraction: 0.1,
            body_substeps: 4,
            max_speed: 100.0,
        }
    }
}

/// How the body's motion enters the fluid's pressure and the fluid's load the body.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub enum CouplingScheme {
    /// The load from this step's pressure (walls without the body's acceleration) drives
    /// the body's step: first order in dt, and the block's slide moves with dt. The default
    /// until the implicit coupling could be relied on; most figures of VALIDATION.md's
    /// Heinrich and tuning sections were measured with it.
    Explicit,
    /// The body's acceleration over the step enters the walls' Neumann condition, and the
    /// added mass is solved with the body: the step's acceleration a satisfies
    /// M a = F_ext + F(a), F(a) = F(a_prev) + K (a − a_prev), K the pressure load's response
    /// to the body's acceleration (`isph::added_mass`). Stable for light bodies too. The
    /// default (since PPE rows without fluid support are held at P = 0: VALIDATION.md).
    Implicit,
}

/// Fluid–body coupling (`isph::added_mass`, `bodies::Bodies::step_implicit`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CouplingOptions {
    pub scheme: CouplingScheme,
    /// The body's acceleration is converged when the Rapier step's answer changes it by less
    /// than tol·(|g| + |a|).
    pub tol: f64,
    /// Rapier steps tried at most per fluid step.
    pub max_iter: usize,
    /// Relative residual of the solves of the pressure's response to the body's acceleration:
    /// it sets K and the small correction K (a − a_prev), which need no more.
    pub response_tol: f64,
}

impl Default for CouplingOptions {
    fn default() -> Self {
        CouplingOptions { scheme: CouplingScheme::Implicit, tol: 1.0e-7, max_iter: 30, response_tol: 1.0e-3 }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputOptions {
    /// VTU frame interval (s); none = no frames.
    pub frames: Option<f64>,
    /// Simulated time (s) of the first frame; frames before it are skipped, so a user can
    /// look closely at the end of a long run without writing the whole of it.
    pub frames_start: f64,
    /// Write front.csv (front and column height) at this interval.
    pub front: Option<FrontProbe>,
    pub gauges: Vec<Gauge>,
    /// Sampling interval of gauges, pressure probes, run-up and bodies (s).
    pub probe_interval: f64,
    pub pressure_probes: Vec<PressureProbe>,
    /// Wall pressure sensors: the fluid's normal load on a patch of a fixed wall, per unit
    /// area (wall_pressure.csv).
    pub wall_sensors: Vec<WallSensor>,
    /// Times (s) at which free-surface profiles y(x) are written.
    pub profiles: Vec<f64>,
    /// Names of solids whose run-up is recorded.
    pub runup: Vec<String>,
    /// Write shape.csv: the fluid's centroid and the ellipse of its second moments
    /// (`probes::fluid_ellipse`), for drops and sloshing masses.
    pub shape: bool,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions {
            frames: None,
            frames_start: 0.0,
            front: None,
            gauges: vec![],
            probe_interval: 0.01,
            pressure_probes: vec![],
            wall_sensors: vec![],
            profiles: vec![],
            runup: vec![],
            shape: false,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrontProbe {
    /// x of the back wall the front is measured from (m).
    pub wall_x: f64,
    /// y of the bed (m).
    pub bed_y: f64,
    /// Front travels to +x (false: to −x).
    pub positive: bool,
    pub interval: f64,
    /// Count fluid that wets a solid ahead of the connected body as part of the front: the
    /// tip film of a dry-bed surge, which thins to zero depth and which a particle method
    /// can only show as bed particles more than 2h apart. That is the front of Ritter's
    /// closed form (where h = 0). Off (the default) the front stops at the first gap wider
    /// than 2h: the leading edge of the connected surge, which is what the laboratory
    /// measurements (Martin & Moyce, Koshizuka & Oka) record.
    pub bed_film: bool,
}

impl Default for FrontProbe {
    fn default() -> Self {
        FrontProbe { wall_x: 0.0, bed_y: 0.0, positive: true, interval: 0.005, bed_film: false }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gauge {
    pub name: String,
    /// Position measured from `x_origin` (m).
    pub x: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureProbe {
    pub name: String,
    pub at: P2,
}

/// A pressure sensor flush with a fixed wall, as in impact experiments: it reads the mean
/// pressure the fluid exerts on the wall over a patch `diameter` long centred at `at` (a
/// point on the wall surface).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSensor {
    pub name: String,
    pub at: P2,
    /// Sensor diameter (m); in 2D the length of the wall patch it averages over.
    pub diameter: f64,
}
