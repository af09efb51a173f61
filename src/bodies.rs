//! Rigid bodies of the landslide-wave problem, driven by the Rapier engine.
//!
//! Rapier (rapier2d-f64 0.36) owns the sliding blocks, the fixed solids (tank, slopes,
//! stopper), their contacts and Coulomb friction. The SPH solver hands in, every fluid step,
//! the pressure and viscous force and the torque about the centre of mass that the fluid
//! exerts on each block (per unit width); [`Bodies::step`] integrates the blocks through
//! `substeps` Rapier steps and exposes the new pose, velocities and accelerations, plus a
//! per-body force ledger.
//!
//! Conventions (all per unit width, SI units):
//! * every solid and block is a convex, counter-clockwise polygon in world coordinates, the
//!   same geometry that the fluid solver discretises into wall particles;
//! * the body frame of a block is its centre of mass at t = 0 with the world axes, so
//!   `world = R(angle)·local + translation` and `translation` is the centre of mass;
//! * gravity is applied by Rapier, the fluid load is a constant user force over the step.
//!
//! Material combination (documented choice): both friction and restitution use
//! [`CoefficientCombineRule::Min`] on every collider.
//! * Friction: μ_pair = min(μ_block, μ_solid). A solid that should not limit the block's
//!   friction gets a friction ≥ the block's (e.g. 1), then the block's Coulomb μ is used.
//! * Restitution: solids carry restitution 1, so e_pair = min(e_block, 1) = e_block: the
//!   block's `restitution` (0 for the landslide case) is the one used, and e = 0 makes the
//!   stopper stop the block dead. Between two blocks e = min(e₁, e₂).
//!
//! Geometry handed to Rapier differs from the given polygons in one way only: edges of a solid
//! part that are fully covered by another part (a stopper standing on a slope) are pushed into
//! that neighbour, see `hide_internal_edges` for why. Rapier's contacts are soft: a block
//! resting on a solid sits a few tens of µm inside it (30 µm for 2 kg/m on a 30° slope).

use rapier2d_f64::dynamics::{
    CCDSolver, CoefficientCombineRule, ImpulseJointSet, IntegrationParameters, IslandManager, LockedAxes,
    MultibodyJointSet, RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SoftBodySet,
};
use rapier2d_f64::geometry::{BroadPhaseBvh, ColliderBuilder, ColliderHandle, ColliderSet, NarrowPhase, SharedShape};
use rapier2d_f64::math::{Pose, Vector};
use rapier2d_f64::parry::mass_properties::MassProperties;
use rapier2d_f64::parry::shape::ConvexPolygon;
use rapier2d_f64::pipeline::PhysicsPipeline;

/// A 2D vector or point, `[x, y]`.
pub type Vec2 = [f64; 2];

/// A fixed solid (tank wall, slope, stopper): one or more convex CCW polygons.
#[derive(Clone, Debug)]
pub struct SolidDesc {
    pub name: String,
    /// Convex polygons, counter-clockwise, world coordinates.
    pub parts: Vec<Vec<Vec2>>,
    /// Coulomb friction coefficient of the solid's surface (combined with the block's by `Min`).
    pub friction: f64,
}

/// How a block moves.
#[derive(Clone, Debug)]
pub enum MotionDesc {
    /// Free rigid body: gravity, fluid load and contacts.
    Dynamic,
    /// Prescribed displacement s(t) along a unit direction `dir` from the start pose: body is
    /// kinematic (position-based), velocity = ds/dt·dir.
    Prescribed { dir: Vec2, law: SlideLaw },
}

/// Displacement law of a prescribed slide.
#[derive(Clone, Debug)]
pub enum SlideLaw {
    /// s(t) = s0·ln cosh(t/t0), s0 = u_t²/a0, t0 = u_t/a0, held at s = stop once it gets there
    /// (velocity 0 after).
    ///
    /// This is the solution of m·ds²/dt² = m·a0·(1 − (ṡ/u_t)²), a block starting from rest with
    /// initial acceleration a0 and terminal velocity u_t (Heinrich 1992's analytical slide law
    /// as used in the Grilli–Watts / Enet–Grilli landslide-tsunami benchmarks):
    /// ṡ = u_t·tanh(t/t0), s̈ = a0 / cosh²(t/t0).
    LnCosh { a0: f64, u_t: f64, stop: f64 },
    /// Piecewise-linear table of (t, s), velocity from the table's slope; constant after the last
    /// row (and before the first).
    Table { t: Vec<f64>, s: Vec<f64> },
}

impl SlideLaw {
    /// Displacement and velocity at time `t`: `(s(t), ds/dt)`.
    pub fn eval(&self, t: f64) -> (f64, f64) {
        match self {
            SlideLaw::LnCosh { a0, u_t, stop } => {
                if t <= 0.0 {
                    return (0.0, 0.0);
                }
                let s0 = u_t * u_t / a0;
                let t0 = u_t / a0;
                let x = t / t0;
                // ln cosh x = x + ln(1 + e^{-2x}) − ln 2, which does not overflow for large x.
                let s = s0 * (x + (-2.0 * x).exp().ln_1p() - std::f64::consts::LN_2);
                if s >= *stop {
                    (*stop, 0.0)
                } else {
                    (s, u_t * x.tanh())
                }
            }
            SlideLaw::Table { t: tt, s: ss } => {
                let n = tt.len();
                if t <= tt[0] {
                    return (ss[0], 0.0);
                }
                if t >= tt[n - 1] {
                    return (ss[n - 1], 0.0);
                }
                // First row with tt[i] > t; the segment [i-1, i] contains t.
                let i = tt.partition_point(|&ti| ti <= t);
                let slope = (ss[i] - ss[i - 1]) / (tt[i] - tt[i - 1]);
                (ss[i - 1] + slope * (t - tt[i - 1]), slope)
            }
        }
    }

    fn validate(&self, block: &str) -> Result<(), BodyError> {
        let bad = |what: String| Err(BodyError::Invalid { what });
        match self {
            SlideLaw::LnCosh { a0, u_t, stop } => {
                if !(a0.is_finite() && *a0 > 0.0 && u_t.is_finite() && *u_t > 0.0) {
                    return bad(format!(
                        "block '{block}': LnCosh law needs finite a0 > 0 and u_t > 0 (a0 = {a0}, u_t = {u_t})"
                    ));
                }
                if stop.is_nan() || *stop < 0.0 {
                    return bad(format!("block '{block}': LnCosh stop must be ≥ 0 (got {stop})"));
                }
            }
            SlideLaw::Table { t, s } => {
                if t.is_empty() || t.len() != s.len() {
                    return bad(format!(
                        "block '{block}': slide table needs equally long, non-empty t and s ({} vs {})",
                        t.len(),
                        s.len()
                    ));
                }
                if t.iter().chain(s.iter()).any(|v| !v.is_finite()) {
                    return bad(format!("block '{block}': slide table has non-finite entries"));
                }
                if t.windows(2).any(|w| w[1] <= w[0]) {
                    return bad(format!("block '{block}': slide table times must increase strictly"));
                }
                // The vertices give the pose at t = 0; a non-zero s(0) would teleport the block.
                if self.eval(0.0).0.abs() > 1e-12 {
                    return bad(format!("block '{block}': slide table must give s(0) = 0"));
                }
            }
        }
        Ok(())
    }
}

/// A rigid block.
#[derive(Clone, Debug)]
pub struct BlockDesc {
    pub name: String,
    /// Convex polygon, CCW, world coordinates at t = 0.
    pub vertices: Vec<Vec2>,
    /// Mass per unit width, kg/m.
    pub mass: f64,
    /// Coulomb μ between block and solids (combined by `Min` with the solid's).
    pub friction: f64,
    /// Restitution coefficient against solids (default 0).
    pub restitution: f64,
    pub lock_rotation: bool,
    pub motion: MotionDesc,
}

/// Kinematic state of a block at the end of the last step.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct BodyState {
    /// Centre of mass, world coordinates.
    pub com: Vec2,
    /// Rotation from the t = 0 orientation, unwrapped (continuous across ±π).
    pub angle: f64,
    pub vel: Vec2,
    pub omega: f64,
    /// Linear acceleration of the COM averaged over the last step, (V(t+dt) − V(t))/dt.
    pub acc: Vec2,
    /// Angular acceleration averaged over the last step.
    pub alpha: f64,
}

/// Per-body force ledger for the last step, N per unit width: what the fluid gave (pressure,
/// viscous, as handed in) and what the contacts gave (normal and friction parts, split using the
/// contact normal), averaged over the sub-steps.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct ForceLedger {
    pub pressure: Vec2,
    pub viscous: Vec2,
    pub contact_normal: Vec2,
    pub friction: Vec2,
    pub torque_fluid: f64,
}

/// Fluid load on one block for one step: forces in N/m, torque about the COM in N·m/m.
#[derive(Clone, Copy, Debug, Default)]
pub struct FluidLoad {
    pub pressure: Vec2,
    pub viscous: Vec2,
    pub torque: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    /// Initial overlap deeper than the tolerance.
    #[error("block '{block}' overlaps '{solid}' by {depth:.3e} m at start")]
    Overlap { block: String, solid: String, depth: f64 },
    /// Non-finite state, or Rapier quarantined the body.
    #[error("block '{block}' quarantined at t = {t}: non-finite state")]
    Quarantined { block: String, t: f64 },
    #[error("invalid rigid-body input: {what}")]
    Invalid { what: String },
}

/// Tuning knobs of [`Bodies::with_options`].
#[derive(Clone, Copy, Debug)]
pub struct BodyOptions {
    /// Deepest initial overlap (m) accepted between a block and a solid or another block.
    /// Rapier would push deeper overlaps apart violently on the first step.
    pub overlap_tolerance: f64,
    /// Rapier solver iterations per sub-step (Rapier's default is 4).
    pub solver_iterations: usize,
}

impl Default for BodyOptions {
    fn default() -> Self {
        Self { overlap_tolerance: 1e-4, solver_iterations: 4 }
    }
}

#[derive(Clone, Debug)]
enum Motion {
    Dynamic,
    Prescribed { dir: Vec2, law: SlideLaw },
}

struct Block {
    name: String,
    handle: RigidBodyHandle,
    collider: ColliderHandle,
    local: Vec<Vec2>,
    r_max: f64,
    inertia: f64,
    start_com: Vec2,
    motion: Motion,
    state: BodyState,
    ledger: ForceLedger,
}

/// The rigid-body world: Rapier's pipeline objects plus the block bookkeeping.
pub struct Bodies {
    gravity: Vector,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    rigid_bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    blocks: Vec<Block>,
    /// Set once a step failed: Rapier has rolled back/disabled bodies, the world is unusable.
    failed: Option<(String, f64)>,
}

fn v(p: Vec2) -> Vector {
    Vector::new(p[0], p[1])
}
fn a(p: Vector) -> Vec2 {
    [p.x, p.y]
}
fn cross(u: Vec2, w: Vec2) -> f64 {
    u[0] * w[1] - u[1] * w[0]
}
fn sub(u: Vec2, w: Vec2) -> Vec2 {
    [u[0] - w[0], u[1] - w[1]]
}
fn finite2(p: Vec2) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Checks that `poly` is a finite, convex, counter-clockwise polygon of non-zero area.
/// Collinear vertices are accepted (parry drops them).
// `!(x > y)` on purpose throughout: a NaN must fail the check.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn check_convex(poly: &[Vec2], what: &str) -> Result<(), BodyError> {
    let bad = |why: &str| Err(BodyError::Invalid { what: format!("{what}: {why}") });
    if poly.len() < 3 {
        return bad("polygon needs at least 3 vertices");
    }
    if !poly.iter().all(|p| finite2(*p)) {
        return bad("polygon has non-finite vertices");
    }
    let n = poly.len();
    let (area2, scale) = poly.iter().enumerate().fold((0.0, 0.0f64), |(s, m), (i, p)| {
        let q = poly[(i + 1) % n];
        (s + cross(*p, q), m.max(sub(q, *p)[0].abs()).max(sub(q, *p)[1].abs()))
    });
    if !(area2 > 1e-12 * scale * scale) {
        return bad("polygon is clockwise or degenerate (vertices must be counter-clockwise)");
    }
    for i in 0..n {
        let e1 = sub(poly[(i + 1) % n], poly[i]);
        let e2 = sub(poly[(i + 2) % n], poly[(i + 1) % n]);
        if cross(e1, e2) < -1e-12 * scale * scale {
            return bad("polygon is not convex");
        }
    }
    Ok(())
}

/// Area, centroid and polar second moment of area about the centroid of a CCW polygon
/// (Green's theorem, e.g. Bourke, "Calculating the area and centroid of a polygon", 1988):
/// A = ½Σ c_i, C = Σ (p_i + p_{i+1}) c_i / (6A), J_O = Σ c_i (p_i·p_i + p_i·p_{i+1} +
/// p_{i+1}·p_{i+1}) / 12, J_C = J_O − A|C|², with c_i = p_i × p_{i+1}.
fn polygon_props(poly: &[Vec2]) -> (f64, Vec2, f64) {
    // Work relative to the vertex mean: keeps the sums well-conditioned far from the origin.
    let n = poly.len();
    let o = poly.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0] / n as f64, s[1] + p[1] / n as f64]);
    let (mut area2, mut cx, mut cy, mut j) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let p = sub(poly[i], o);
        let q = sub(poly[(i + 1) % n], o);
        let c = cross(p, q);
        area2 += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
        j += c * (p[0] * p[0] + p[1] * p[1] + p[0] * q[0] + p[1] * q[1] + q[0] * q[0] + q[1] * q[1]);
    }
    let area = 0.5 * area2;
    let c = [cx / (3.0 * area2), cy / (3.0 * area2)];
    let j_c = j / 12.0 - area * (c[0] * c[0] + c[1] * c[1]);
    (area, [c[0] + o[0], c[1] + o[1]], j_c)
}

fn is_convex_ccw(poly: &[Vec2]) -> bool {
    check_convex(poly, "").is_ok()
}

/// Is `p` inside the convex CCW polygon (boundary included, up to `tol` outside)?
fn inside_convex(poly: &[Vec2], p: Vec2, tol: f64) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let e = sub(poly[(i + 1) % n], poly[i]);
        cross(e, sub(p, poly[i])) >= -tol * (e[0] * e[0] + e[1] * e[1]).sqrt()
    })
}

/// Rapier-side copies of the solid parts with their *internal* edges pushed into the
/// neighbouring solid.
///
/// Why: solids given as separate convex pieces (a stopper standing on a slope, a wall on a
/// floor) have edges that are covered by a neighbour. Parry picks the contact normal of a
/// polygon pair by least penetration, so a block corner driven into the inner corner between
/// the stopper and the slope gets, from the stopper, the normal of the stopper's *bottom* edge
/// (least penetration there) instead of its front face: the stopper then presses the block
/// into the slope rather than holding it, and the block creeps millimetres into the stopper.
/// Moving each fully covered edge outward by a depth d, while keeping it hidden inside the
/// other parts, removes those spurious normals; what a block can actually touch is unchanged,
/// so the SPH wall geometry (the original polygons) and the Rapier geometry agree on every
/// reachable surface.
fn hide_internal_edges(parts: &[Vec<Vec2>], eps: f64) -> Vec<Vec<Vec2>> {
    let covered = |i: usize, p: Vec2| parts.iter().enumerate().any(|(k, q)| k != i && inside_convex(q, p, 1e-12));
    const SAMPLES: [f64; 5] = [1e-3, 0.25, 0.5, 0.75, 1.0 - 1e-3];
    let mut out = Vec::with_capacity(parts.len());
    for (i, part) in parts.iter().enumerate() {
        let mut poly = part.clone();
        let diam = poly
            .iter()
            .flat_map(|p| poly.iter().map(move |q| sub(*p, *q)))
            .map(|d| d[0].hypot(d[1]))
            .fold(0.0, f64::max);
        let n_edges = poly.len();
        for j in 0..n_edges {
            let (a, b) = (poly[j], poly[(j + 1) % n_edges]);
            let e = sub(b, a);
            let len = e[0].hypot(e[1]);
            if len == 0.0 {
                continue;
            }
            let nrm = [e[1] / len, -e[0] / len]; // outward normal of a CCW polygon
            let at = |t: f64, d: f64| [a[0] + t * e[0] + d * nrm[0], a[1] + t * e[1] + d * nrm[1]];
            // Use the original edge for the test: shifting edge j must not change what is
            // considered covered for edge j+1.
            if !SAMPLES.iter().all(|&t| covered(i, at(t, eps))) {
                continue;
            }
            let mut d = 0.5 * diam;
            while d > 1e3 * eps {
                let mut cand = poly.clone();
                cand[j] = at(0.0, d);
                cand[(j + 1) % n_edges] = at(1.0, d);
                let hidden = [0.0, 0.5, 1.0].iter().all(|&t| covered(i, at(t, d)))
                    && SAMPLES.iter().all(|&t| covered(i, at(t, 0.5 * d)));
                if hidden && is_convex_ccw(&cand) {
                    poly = cand;
                    break;
                }
                d *= 0.5;
            }
        }
        out.push(poly);
    }
    out
}

fn convex_shape(poly: &[Vec2], what: &str) -> Result<ConvexPolygon, BodyError> {
    ConvexPolygon::from_convex_polyline(poly.iter().map(|p| v(*p)).collect())
        .ok_or_else(|| BodyError::Invalid { what: format!("{what}: parry rejected the polygon") })
}

/// Smallest signed distance between two convex shapes (negative = penetration depth).
fn signed_distance(p1: &Pose, s1: &ConvexPolygon, p2: &Pose, s2: &ConvexPolygon) -> f64 {
    match rapier2d_f64::parry::query::contact(p1, s1, p2, s2, 0.0) {
        Ok(Some(c)) => c.dist,
        _ => f64::INFINITY,
    }
}

impl Bodies {
    /// Builds the Rapier world with [`BodyOptions::default`].
    pub fn new(solids: &[SolidDesc], blocks: &[BlockDesc], gravity: Vec2) -> Result<Self, BodyError> {
        Self::with_options(solids, blocks, gravity, BodyOptions::default())
    }

    /// Builds the Rapier world; validates all input and rejects initial overlaps deeper than
    /// `opts.overlap_tolerance` (parry contact query, before anything runs).
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // NaN inputs must be rejected
    pub fn with_options(
        solids: &[SolidDesc],
        blocks: &[BlockDesc],
        gravity: Vec2,
        opts: BodyOptions,
    ) -> Result<Self, BodyError> {
        let invalid = |what: String| BodyError::Invalid { what };
        if !finite2(gravity) {
            return Err(invalid("gravity must be finite".into()));
        }
        if !(opts.overlap_tolerance >= 0.0) || opts.solver_iterations == 0 {
            return Err(invalid("overlap tolerance must be ≥ 0 and solver iterations ≥ 1".into()));
        }

        // Validate and build parry shapes first so that overlap checks see exactly the
        // geometry Rapier will collide.
        let mut solid_parts: Vec<(usize, Vec<Vec2>)> = Vec::new();
        let mut solid_shapes: Vec<(usize, ConvexPolygon)> = Vec::new();
        for (i, s) in solids.iter().enumerate() {
            if !(s.friction.is_finite() && s.friction >= 0.0) {
                return Err(invalid(format!("solid '{}': friction must be finite and ≥ 0", s.name)));
            }
            if s.parts.is_empty() {
                return Err(invalid(format!("solid '{}' has no parts", s.name)));
            }
            for (j, part) in s.parts.iter().enumerate() {
                let what = format!("solid '{}' part {j}", s.name);
                check_convex(part, &what)?;
                solid_shapes.push((i, convex_shape(part, &what)?));
                solid_parts.push((i, part.clone()));
            }
        }
        struct Prep {
            local: Vec<Vec2>,
            shape: ConvexPolygon,
            com: Vec2,
            inertia: f64,
            motion: Motion,
        }
        let mut preps = Vec::with_capacity(blocks.len());
        for b in blocks {
            let what = format!("block '{}'", b.name);
            if !(b.mass.is_finite() && b.mass > 0.0) {
                return Err(invalid(format!("{what}: mass must be finite and > 0 (got {})", b.mass)));
            }
            if !(b.friction.is_finite() && b.friction >= 0.0) {
                return Err(invalid(format!("{what}: friction must be finite and ≥ 0")));
            }
            if !(b.restitution.is_finite() && (0.0..=1.0).contains(&b.restitution)) {
                return Err(invalid(format!("{what}: restitution must lie in [0, 1]")));
            }
            check_convex(&b.vertices, &what)?;
            let (area, com, j_c) = polygon_props(&b.vertices);
            let local: Vec<Vec2> = b.vertices.iter().map(|p| sub(*p, com)).collect();
            let shape = convex_shape(&local, &what)?;
            let motion = match &b.motion {
                MotionDesc::Dynamic => Motion::Dynamic,
                MotionDesc::Prescribed { dir, law } => {
                    let len = (dir[0] * dir[0] + dir[1] * dir[1]).sqrt();
                    if !(len.is_finite() && len > 0.0) {
                        return Err(invalid(format!("{what}: prescribed direction must be non-zero")));
                    }
                    law.validate(&b.name)?;
                    Motion::Prescribed { dir: [dir[0] / len, dir[1] / len], law: law.clone() }
                }
            };
            // Uniform density ρ = m/A, so I = ρ·J_C.
            preps.push(Prep { local, shape, com, inertia: b.mass / area * j_c, motion });
        }

        // Initial overlaps: block–solid and block–block.
        let tol = opts.overlap_tolerance;
        for (k, (b, p)) in blocks.iter().zip(&preps).enumerate() {
            let pose = Pose::from_translation(v(p.com));
            for (i, s) in &solid_shapes {
                let d = signed_distance(&pose, &p.shape, &Pose::identity(), s);
                if d < -tol {
                    return Err(BodyError::Overlap {
                        block: b.name.clone(),
                        solid: solids[*i].name.clone(),
                        depth: -d,
                    });
                }
            }
            for (b2, p2) in blocks.iter().zip(&preps).skip(k + 1) {
                let d = signed_distance(&pose, &p.shape, &Pose::from_translation(v(p2.com)), &p2.shape);
                if d < -tol {
                    return Err(BodyError::Overlap { block: b.name.clone(), solid: b2.name.clone(), depth: -d });
                }
            }
        }

        let polys: Vec<Vec<Vec2>> = solid_parts.iter().map(|(_, p)| p.clone()).collect();
        let rapier_parts: Vec<(usize, Vec<Vec2>)> =
            solid_parts.iter().map(|(i, _)| *i).zip(hide_internal_edges(&polys, tol.max(1e-9))).collect();

        let mut rigid_bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        for (i, s) in solids.iter().enumerate() {
            let h = rigid_bodies.insert(RigidBodyBuilder::fixed().build());
            for (_, poly) in rapier_parts.iter().filter(|(j, _)| *j == i) {
                let what = format!("solid '{}'", s.name);
                let co = ColliderBuilder::new(SharedShape::new(convex_shape(poly, &what)?))
                    .friction(s.friction)
                    .friction_combine_rule(CoefficientCombineRule::Min)
                    // With Min, restitution 1 on solids hands the choice to the block.
                    .restitution(1.0)
                    .restitution_combine_rule(CoefficientCombineRule::Min)
                    .build();
                colliders.insert_with_parent(co, h, &mut rigid_bodies);
            }
        }

        let mut out_blocks = Vec::with_capacity(blocks.len());
        for (b, p) in blocks.iter().zip(preps) {
            let builder = match p.motion {
                Motion::Dynamic => RigidBodyBuilder::dynamic(),
                Motion::Prescribed { .. } => RigidBodyBuilder::kinematic_position_based(),
            };
            let mut builder = builder
                .translation(v(p.com))
                // Density-0 collider: the mass comes only from here, so it is exactly `mass`.
                .additional_mass_properties(MassProperties::new(Vector::ZERO, b.mass, p.inertia))
                // The fluid load changes every step; a sleeping block would ignore it.
                .can_sleep(false)
                // A block reaching the stopper at several m/s must not tunnel into it.
                .ccd_enabled(true);
            if b.lock_rotation {
                builder = builder.locked_axes(LockedAxes::ROTATION_LOCKED);
            }
            let handle = rigid_bodies.insert(builder.build());
            let co = ColliderBuilder::new(SharedShape::new(p.shape))
                .density(0.0)
                .friction(b.friction)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(b.restitution)
                .restitution_combine_rule(CoefficientCombineRule::Min)
                .build();
            let collider = colliders.insert_with_parent(co, handle, &mut rigid_bodies);
            // Rapier would otherwise only fold the mass in at the first step; do it now so
            // that `mass()` is right from the start.
            rigid_bodies[handle].recompute_mass_properties_from_colliders(&colliders);
            let got = rigid_bodies[handle].mass();
            if (got - b.mass).abs() > 1e-12 * b.mass {
                return Err(invalid(format!("block '{}': Rapier mass {got} ≠ requested {}", b.name, b.mass)));
            }
            let r_max = p.local.iter().map(|q| (q[0] * q[0] + q[1] * q[1]).sqrt()).fold(0.0, f64::max);
            let vel0 = match &p.motion {
                Motion::Dynamic => [0.0, 0.0],
                Motion::Prescribed { dir, law } => {
                    let sv = law.eval(0.0).1;
                    [sv * dir[0], sv * dir[1]]
                }
            };
            out_blocks.push(Block {
                name: b.name.clone(),
                handle,
                collider,
                local: p.local,
                r_max,
                inertia: p.inertia,
                start_com: p.com,
                motion: p.motion,
                state: BodyState { com: p.com, vel: vel0, ..Default::default() },
                ledger: ForceLedger::default(),
            });
        }

        let params = IntegrationParameters { num_solver_iterations: opts.solver_iterations, ..Default::default() };
        Ok(Self {
            gravity: v(gravity),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            rigid_bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            blocks: out_blocks,
            failed: None,
        })
    }

    /// Number of blocks.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    pub fn name(&self, k: usize) -> &str {
        &self.blocks[k].name
    }

    /// Index of the block called `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.blocks.iter().position(|b| b.name == name)
    }

    /// Mass per unit width as Rapier holds it (equals the requested mass).
    pub fn mass(&self, k: usize) -> f64 {
        self.rigid_bodies[self.blocks[k].handle].mass()
    }

    /// Moment of inertia about the COM per unit width, kg·m²/m, of the uniform polygon.
    pub fn inertia(&self, k: usize) -> f64 {
        self.blocks[k].inertia
    }

    pub fn state(&self, k: usize) -> BodyState {
        self.blocks[k].state
    }

    pub fn ledger(&self, k: usize) -> ForceLedger {
        self.blocks[k].ledger
    }

    /// Translation of the body frame (= COM) and rotation angle: world = R(angle)·local + translation.
    pub fn pose(&self, k: usize) -> (Vec2, f64) {
        let s = &self.blocks[k].state;
        (s.com, s.angle)
    }

    /// The block's polygon in the body frame (origin at the COM, axes = world axes at t = 0).
    pub fn local_vertices(&self, k: usize) -> &[Vec2] {
        &self.blocks[k].local
    }

    /// World point of a body-frame point, and velocity and acceleration of that body-fixed
    /// point (rigid-body kinematics): v = V + Ω × r, a = A + α × r − Ω² r, with r = p − COM
    /// and, in 2D, Ω × r = Ω·(−r_y, r_x).
    pub fn point_kinematics(&self, k: usize, local: Vec2) -> (Vec2, Vec2, Vec2) {
        let s = &self.blocks[k].state;
        let (sn, cs) = s.angle.sin_cos();
        let r = [cs * local[0] - sn * local[1], sn * local[0] + cs * local[1]];
        let pos = [s.com[0] + r[0], s.com[1] + r[1]];
        let vel = [s.vel[0] - s.omega * r[1], s.vel[1] + s.omega * r[0]];
        let w2 = s.omega * s.omega;
        let acc = [s.acc[0] - s.alpha * r[1] - w2 * r[0], s.acc[1] + s.alpha * r[0] - w2 * r[1]];
        (pos, vel, acc)
    }

    /// Largest speed of any point of block k at the current velocities, |V| + |Ω|·R_max, so
    /// that a point moves at most `max_point_speed(k)·dt` in dt (fluid time-step limit).
    pub fn max_point_speed(&self, k: usize) -> f64 {
        let b = &self.blocks[k];
        (b.state.vel[0].hypot(b.state.vel[1])) + b.state.omega.abs() * b.r_max
    }

    /// Largest distance any point of block k moves in `dt` at the current velocities:
    /// (|V| + |Ω|·R_max)·dt.
    pub fn max_point_displacement(&self, k: usize, dt: f64) -> f64 {
        self.max_point_speed(k) * dt
    }

    /// Overrides the velocity of a dynamic block (e.g. an initial push). Ignored for
    /// prescribed blocks, whose velocity is the law's.
    pub fn set_velocity(&mut self, k: usize, vel: Vec2, omega: f64) {
        let b = &mut self.blocks[k];
        if let Motion::Dynamic = b.motion {
            let rb = &mut self.rigid_bodies[b.handle];
            rb.set_linvel(v(vel), true);
            rb.set_angvel(if rb.is_rotation_locked() { 0.0 } else { omega }, true);
            b.state.vel = a(rb.linvel());
            b.state.omega = rb.angvel();
        }
    }

    /// Advances from t to t + dt with `substeps` Rapier steps of dt/substeps. `loads[k]` acts
    /// on block k as a constant force (pressure + viscous) and torque over the whole step.
    ///
    /// Rapier integrates each sub-step with its soft-constraint TGS solver and symplectic
    /// Euler (v ← v + h·(g + F/m + contacts/m), x ← x + h·v). Contact forces for the ledger are
    /// the solver's accumulated contact impulses of every sub-step, summed and divided by dt,
    /// i.e. the sub-step average. After an error the world is left unusable: every later call
    /// returns the same error.
    pub fn step(&mut self, t: f64, dt: f64, substeps: usize, loads: &[FluidLoad]) -> Result<(), BodyError> {
        if let Some((block, t)) = &self.failed {
            return Err(BodyError::Quarantined { block: block.clone(), t: *t });
        }
        if !(dt.is_finite() && dt > 0.0 && t.is_finite()) || substeps == 0 {
            return Err(BodyError::Invalid {
                what: format!("step needs finite t, dt > 0, substeps ≥ 1 (t = {t}, dt = {dt}, substeps = {substeps})"),
            });
        }
        if loads.len() != self.blocks.len() {
            return Err(BodyError::Invalid {
                what: format!("{} fluid loads for {} blocks", loads.len(), self.blocks.len()),
            });
        }
        for (b, l) in self.blocks.iter().zip(loads) {
            if !(finite2(l.pressure) && finite2(l.viscous) && l.torque.is_finite()) {
                return Err(BodyError::Invalid {
                    what: format!("non-finite fluid load on block '{}' at t = {t}", b.name),
                });
            }
        }

        let mut old = Vec::with_capacity(self.blocks.len());
        for (b, l) in self.blocks.iter().zip(loads) {
            old.push((b.state.vel, b.state.omega));
            let rb = &mut self.rigid_bodies[b.handle];
            // Rapier keeps user forces across steps: replace, don't accumulate.
            rb.reset_forces(true);
            rb.reset_torques(true);
            if let Motion::Dynamic = b.motion {
                rb.add_force(Vector::new(l.pressure[0] + l.viscous[0], l.pressure[1] + l.viscous[1]), true);
                rb.add_torque(l.torque, true);
            }
        }

        let h = dt / substeps as f64;
        self.params.dt = h;
        let mut normal_imp = vec![Vector::ZERO; self.blocks.len()];
        let mut friction_imp = vec![Vector::ZERO; self.blocks.len()];
        for i in 0..substeps {
            // Hit t + dt exactly on the last sub-step so prescribed positions do not drift.
            let t_next = if i + 1 == substeps { t + dt } else { t + (i + 1) as f64 * h };
            for b in &self.blocks {
                if let Motion::Prescribed { dir, law } = &b.motion {
                    let s = law.eval(t_next).0;
                    self.rigid_bodies[b.handle].set_next_kinematic_translation(Vector::new(
                        b.start_com[0] + s * dir[0],
                        b.start_com[1] + s * dir[1],
                    ));
                }
            }
            self.pipeline.step(
                self.gravity,
                &self.params,
                &mut self.islands,
                &mut self.broad_phase,
                &mut self.narrow_phase,
                &mut self.rigid_bodies,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                &mut self.soft_bodies,
                &mut self.ccd,
                &(),
                &(),
            );
            let t_sub = t + (i + 1) as f64 * h;
            self.check_health(t_sub)?;
            self.accumulate_contacts(&mut normal_imp, &mut friction_imp);
        }

        for (k, (b, l)) in self.blocks.iter_mut().zip(loads).enumerate() {
            let rb = &self.rigid_bodies[b.handle];
            let com = a(rb.center_of_mass());
            let (vel, omega) = match &b.motion {
                Motion::Dynamic => (a(rb.linvel()), rb.angvel()),
                Motion::Prescribed { dir, law } => {
                    let sv = law.eval(t + dt).1;
                    ([sv * dir[0], sv * dir[1]], 0.0)
                }
            };
            // Unwrap: Rapier's angle lives in (−π, π]; the increment per step is small.
            let raw = rb.rotation().angle();
            let mut d = raw - b.state.angle.rem_euclid(std::f64::consts::TAU);
            d = (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            let angle = b.state.angle + d;
            let (v0, w0) = old[k];
            b.state = BodyState {
                com,
                angle,
                vel,
                omega,
                acc: [(vel[0] - v0[0]) / dt, (vel[1] - v0[1]) / dt],
                alpha: (omega - w0) / dt,
            };
            b.ledger = ForceLedger {
                pressure: l.pressure,
                viscous: l.viscous,
                contact_normal: a(normal_imp[k] / dt),
                friction: a(friction_imp[k] / dt),
                torque_fluid: l.torque,
            };
        }
        Ok(())
    }

    /// Rapier 0.36 quarantines bodies/colliders whose state went non-finite (it disables and
    /// rolls them back); we also check the state ourselves.
    fn check_health(&mut self, t: f64) -> Result<(), BodyError> {
        let q = self.pipeline.quarantine();
        for b in &self.blocks {
            let rb = &self.rigid_bodies[b.handle];
            let bad = q.bodies().contains(&b.handle)
                || q.colliders().contains(&b.collider)
                || !rb.is_enabled()
                || !rb.position().is_finite()
                || !rb.linvel().is_finite()
                || !rb.angvel().is_finite();
            if bad {
                self.failed = Some((b.name.clone(), t));
                return Err(BodyError::Quarantined { block: b.name.clone(), t });
            }
        }
        Ok(())
    }

    /// Adds the contact impulses of the last Rapier step on every block.
    ///
    /// Rapier's contact constraint acts along dir1 = −n (n = manifold normal, pointing out of
    /// collider 1) with friction along t = (−dir1_y, dir1_x); the solver writes the total
    /// impulse of the step into each active manifold point: body 1 receives
    /// λ_n·dir1 + λ_t·t, body 2 the opposite.
    fn accumulate_contacts(&self, normal: &mut [Vector], friction: &mut [Vector]) {
        const ID_MASK: u64 = (1 << 31) - 1; // low bits of contact_id; bit 31 is the is-new flag
        for (k, b) in self.blocks.iter().enumerate() {
            for pair in self.narrow_phase.contact_pairs_with(b.collider) {
                for m in pair.solver_manifolds() {
                    let sign = if m.data.rigid_body1 == Some(b.handle) {
                        1.0
                    } else if m.data.rigid_body2 == Some(b.handle) {
                        -1.0
                    } else {
                        continue;
                    };
                    let dir1 = -m.data.normal;
                    let tan = Vector::new(-dir1.y, dir1.x);
                    for sc in &m.data.solver_contacts {
                        let id = (sc.contact_id[0] & ID_MASK) as usize;
                        if let Some(pt) = m.points.get(id) {
                            normal[k] += dir1 * (sign * pt.data.impulse);
                            friction[k] += tan * (sign * pt.data.tangent_impulse[0]);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn rot(p: Vec2, th: f64) -> Vec2 {
        let (s, c) = th.sin_cos();
        [c * p[0] - s * p[1], s * p[0] + c * p[1]]
    }
    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Vec2> {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }
    fn block(name: &str, vertices: Vec<Vec2>, mass: f64, mu: f64, lock: bool) -> BlockDesc {
        BlockDesc {
            name: name.into(),
            vertices,
            mass,
            friction: mu,
            restitution: 0.0,
            lock_rotation: lock,
            motion: MotionDesc::Dynamic,
        }
    }

    /// Incline descending towards +x at angle θ, block (square of side b) resting on it.
    fn incline_scene(theta: f64, mu: f64, b: f64) -> (Vec<SolidDesc>, Vec<BlockDesc>) {
        let th = -theta;
        let slab: Vec<Vec2> = rect(-5.0, -1.0, 5.0, 0.0).into_iter().map(|p| rot(p, th)).collect();
        let sq: Vec<Vec2> = rect(-b / 2.0, 0.0, b / 2.0, b).into_iter().map(|p| rot(p, th)).collect();
        (
            vec![SolidDesc { name: "slope".into(), parts: vec![slab], friction: 1.0 }],
            vec![block("block", sq, 2.0, mu, true)],
        )
    }

    fn run(bodies: &mut Bodies, t_end: f64, dt: f64, n: usize, loads: &[FluidLoad]) {
        let steps = (t_end / dt).round() as usize;
        for i in 0..steps {
            bodies.step(i as f64 * dt, dt, n, loads).unwrap();
        }
    }

    #[test]
    fn mass_and_inertia_exact() {
        // Right triangle with legs 1 (x) and 2 (y): A = 1, I_C = m (b² + h²)/18 for a right
        // triangle about its centroid.
        let tri = vec![[1.0, 1.0], [2.0, 1.0], [1.0, 3.0]];
        let bodies = Bodies::new(&[], &[block("tri", tri, 3.7, 0.3, false)], [0.0, -G]).unwrap();
        assert!((bodies.mass(0) - 3.7).abs() <= 1e-12 * 3.7, "mass {}", bodies.mass(0));
        let i_exp = 3.7 * (1.0 + 4.0) / 18.0;
        assert!((bodies.inertia(0) - i_exp).abs() < 1e-12);
        let rb_i = bodies.rigid_bodies[bodies.blocks[0].handle].mass_properties().local_mprops.principal_inertia();
        assert!((rb_i - i_exp).abs() < 1e-12, "rapier inertia {rb_i} vs {i_exp}");
        let (c, ang) = bodies.pose(0);
        assert!((c[0] - 4.0 / 3.0).abs() < 1e-14 && (c[1] - 5.0 / 3.0).abs() < 1e-14 && ang == 0.0);
    }

    #[test]
    fn dry_slide_matches_coulomb() {
        let theta = 30f64.to_radians();
        let mu = 0.2;
        let (solids, blocks) = incline_scene(theta, mu, 0.2);
        let d = [theta.cos(), -theta.sin()];
        let acc = G * (theta.sin() - mu * theta.cos());
        let dt = 1e-3;
        let loads = [FluidLoad::default()];
        for n in [1, 2, 8] {
            let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
            let c0 = bodies.state(0).com;
            run(&mut bodies, 1.0, dt, n, &loads);
            let c = bodies.state(0).com;
            let disp = (c[0] - c0[0]) * d[0] + (c[1] - c0[1]) * d[1];
            let rel = disp / (0.5 * acc) - 1.0;
            eprintln!("dry slide, {n} sub-steps: rel err {rel:.2e}");
            assert!(rel.abs() < 5e-3);
        }
        let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
        let c0 = bodies.state(0).com;
        run(&mut bodies, 1.0, dt, 4, &loads);
        let s = bodies.state(0);
        let disp = (s.com[0] - c0[0]) * d[0] + (s.com[1] - c0[1]) * d[1];
        let exact = 0.5 * acc * 1.0;
        let rel = (disp - exact) / exact;
        let normal_off = (s.com[0] - c0[0]) * -d[1] + (s.com[1] - c0[1]) * d[0];
        eprintln!("dry slide: a = {acc:.5}, s = {disp:.6}, exact {exact:.6}, rel err {rel:.2e}, normal drift {normal_off:.2e}");
        assert!(rel.abs() < 5e-3);
        assert!(normal_off.abs() < 1e-3);
        // Ledger: normal = m g cosθ, friction = μ·normal up the slope, and the ledger balances
        // the measured acceleration.
        let l = bodies.ledger(0);
        let m = 2.0;
        let n_mag = l.contact_normal[0].hypot(l.contact_normal[1]);
        let f_up = -(l.friction[0] * d[0] + l.friction[1] * d[1]);
        eprintln!(
            "ledger: N = {n_mag:.5} (exp {:.5}), F = {f_up:.5} (exp {:.5})",
            m * G * theta.cos(),
            mu * m * G * theta.cos()
        );
        assert!((n_mag - m * G * theta.cos()).abs() < 1e-3 * m * G);
        assert!((f_up - mu * m * G * theta.cos()).abs() < 1e-3 * m * G);
        for c in 0..2 {
            let sum = m * [0.0, -G][c] + l.contact_normal[c] + l.friction[c];
            assert!((sum - m * s.acc[c]).abs() < 1e-6 * m * G, "force balance {c}: {sum} vs {}", m * s.acc[c]);
        }
    }

    #[test]
    fn no_slide_when_tan_below_mu() {
        let theta = 30f64.to_radians();
        let (solids, blocks) = incline_scene(theta, 0.7, 0.2);
        let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
        let c0 = bodies.state(0).com;
        run(&mut bodies, 1.0, 1e-3, 4, &[FluidLoad::default()]);
        let c = bodies.state(0).com;
        let disp = (c[0] - c0[0]).hypot(c[1] - c0[1]);
        eprintln!("static block: displacement {disp:.2e} m");
        assert!(disp < 1e-4);
    }

    fn stopper_scene(lock: bool) -> Bodies {
        let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 3.0, 0.0)], friction: 1.0 };
        let stop = SolidDesc { name: "stopper".into(), parts: vec![rect(0.6, 0.0, 0.7, 0.4)], friction: 1.0 };
        let blk = block("block", rect(0.0, 0.0, 0.2, 0.2), 2.0, 0.0, lock);
        let mut b = Bodies::new(&[floor, stop], &[blk], [0.0, -G]).unwrap();
        b.set_velocity(0, [3.0, 0.0], 0.0);
        b
    }

    #[test]
    fn stopper_stops_block_dead() {
        for lock in [true, false] {
            let mut bodies = stopper_scene(lock);
            let dt = 1e-3;
            let loads = [FluidLoad::default()];
            let mut hit = None;
            let mut max_back = 0.0f64;
            let mut max_angle = 0.0f64;
            for i in 0..400 {
                bodies.step(i as f64 * dt, dt, 4, &loads).unwrap();
                let s = bodies.state(0);
                if hit.is_none() && s.vel[0] < 1.0 {
                    hit = Some(i);
                }
                if let Some(h) = hit {
                    if i >= h + 5 {
                        max_back = max_back.max(-s.vel[0]).max(s.vel[0].abs());
                    }
                }
                max_angle = max_angle.max(s.angle.abs());
            }
            let s = bodies.state(0);
            let right = s.com[0] + 0.1;
            eprintln!(
                "stopper (lock {lock}): hit at step {hit:?}, max |vx| 5 steps after {max_back:.2e}, face at {right:.5}, |angle| ≤ {max_angle:.2e}, |v| end {:.2e}",
                s.vel[0].hypot(s.vel[1])
            );
            assert!(hit.is_some());
            assert!(max_back < 0.05, "bounce {max_back}");
            assert!((right - 0.6).abs() < 5e-3, "block face at {right}");
            assert!(s.vel[0].hypot(s.vel[1]) < 1e-2);
            assert!(max_angle < 1e-2, "tumbled: {max_angle}");
            if lock {
                assert_eq!(s.angle, 0.0);
            }
        }
    }

    #[test]
    fn block_down_45_deg_slope_into_stopper() {
        // The landslide configuration: rotation free, triangle block on a 45° slope, stopper
        // perpendicular to the slope at its foot.
        let th = -45f64.to_radians();
        let slab: Vec<Vec2> = rect(-3.0, -0.5, 3.0, 0.0).into_iter().map(|p| rot(p, th)).collect();
        let stop: Vec<Vec2> = rect(1.0, 0.0, 1.1, 0.3).into_iter().map(|p| rot(p, th)).collect();
        let tri: Vec<Vec2> = vec![[0.0, 0.0], [0.5, 0.0], [0.0, 0.25]].into_iter().map(|p| rot(p, th)).collect();
        let solids = vec![
            SolidDesc { name: "slope".into(), parts: vec![slab], friction: 1.0 },
            SolidDesc { name: "stopper".into(), parts: vec![stop], friction: 1.0 },
        ];
        let mut bodies = Bodies::new(&solids, &[block("wedge", tri, 5.0, 0.1, false)], [0.0, -G]).unwrap();
        let loads = [FluidLoad::default()];
        run(&mut bodies, 1.5, 1e-3, 4, &loads);
        let s = bodies.state(0);
        let speed = s.vel[0].hypot(s.vel[1]);
        // Tip of the wedge, in the slope frame, must rest against the stopper face x = 1.
        let (tip, _, _) = bodies.point_kinematics(0, bodies.local_vertices(0)[1]);
        let tip_x = rot(tip, -th)[0];
        eprintln!("45° slide into stopper: |v| end {speed:.2e}, angle {:.2e}, tip at slope x = {tip_x:.5}", s.angle);
        assert!(speed < 1e-2 && s.angle.abs() < 1e-2);
        // Without `hide_internal_edges` the tip ends 2.3 mm inside the stopper, still creeping.
        assert!((tip_x - 1.0).abs() < 2e-4);
    }

    #[test]
    fn internal_edges_are_hidden() {
        let slab = rect(-1.0, -0.5, 2.0, 0.0);
        let stop = rect(1.0, 0.0, 1.1, 0.3);
        let out = hide_internal_edges(&[slab.clone(), stop.clone()], 1e-4);
        assert_eq!(out[0], slab, "slab top is only partly covered: unchanged");
        // Stopper bottom edge (0 → 1) pushed down into the slab, the rest untouched.
        assert_eq!(out[1][2..], stop[2..]);
        assert!(out[1][0][1] < -0.05 && out[1][0][1] >= -0.5 && out[1][0][0] == 1.0);
        assert!(out[1][1][1] == out[1][0][1] && out[1][1][0] == 1.1);
        // A stopper hanging over the slab's end is left alone.
        let over = rect(1.95, 0.0, 2.05, 0.3);
        assert_eq!(hide_internal_edges(&[slab, over.clone()], 1e-4)[1], over);
    }

    #[test]
    fn constant_fluid_load_gives_f_over_m() {
        let mut bodies =
            Bodies::new(&[], &[block("free", rect(0.0, 0.0, 1.0, 0.5), 2.0, 0.3, false)], [0.0, -G]).unwrap();
        let load = [FluidLoad { pressure: [4.0, 0.0], viscous: [1.0, 0.0], torque: 0.0 }];
        let dt = 1e-3;
        run(&mut bodies, 0.1, dt, 3, &load);
        let s = bodies.state(0);
        eprintln!("free block: acc = {:?}, alpha = {:.2e}", s.acc, s.alpha);
        assert!((s.acc[0] - 2.5).abs() < 1e-9 && (s.acc[1] + G).abs() < 1e-9);
        assert!((s.vel[0] - 0.25).abs() < 1e-9);
        assert!(s.alpha.abs() < 1e-12 && s.omega.abs() < 1e-12);
        let l = bodies.ledger(0);
        assert_eq!(l.pressure, [4.0, 0.0]);
        assert_eq!(l.viscous, [1.0, 0.0]);
        assert_eq!(l.contact_normal, [0.0, 0.0]);
        // Torque: α = T / I.
        let mut bodies =
            Bodies::new(&[], &[block("spin", rect(0.0, 0.0, 1.0, 0.5), 2.0, 0.3, false)], [0.0, 0.0]).unwrap();
        let load = [FluidLoad { torque: 0.3, ..Default::default() }];
        run(&mut bodies, 0.01, dt, 2, &load);
        let s = bodies.state(0);
        let alpha = 0.3 / bodies.inertia(0);
        assert!((s.alpha - alpha).abs() < 1e-9 * alpha, "{} vs {alpha}", s.alpha);
        // point kinematics: v = V + Ω × r
        let (p, vel, _) = bodies.point_kinematics(0, [0.5, 0.0]);
        let r = [p[0] - s.com[0], p[1] - s.com[1]];
        assert!((vel[0] + s.omega * r[1]).abs() < 1e-12 && (vel[1] - s.omega * r[0]).abs() < 1e-12);
        assert!((bodies.max_point_speed(0) - s.omega.abs() * 0.5f64.hypot(0.25)).abs() < 1e-12);
    }

    #[test]
    fn prescribed_ln_cosh() {
        let (a0, u_t) = (1.2, 2.5);
        let dir = [1.0 / 2f64.sqrt(), -1.0 / 2f64.sqrt()];
        let mut blk = block("slide", vec![[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]], 10.0, 0.3, true);
        blk.motion = MotionDesc::Prescribed { dir, law: SlideLaw::LnCosh { a0, u_t, stop: 1e9 } };
        let mut bodies = Bodies::new(&[], &[blk], [0.0, -G]).unwrap();
        let c0 = bodies.state(0).com;
        let (s0, t0) = (u_t * u_t / a0, u_t / a0);
        let dt = 1e-3;
        let mut err_s = 0.0f64;
        let mut err_v = 0.0f64;
        for i in 0..3000 {
            // Force on a kinematic body must be ignored.
            let load = [FluidLoad { pressure: [1e3, 1e3], ..Default::default() }];
            bodies.step(i as f64 * dt, dt, 3, &load).unwrap();
            let t = (i + 1) as f64 * dt;
            let s_exp = s0 * (t / t0).cosh().ln();
            let v_exp = u_t * (t / t0).tanh();
            let st = bodies.state(0);
            let s = (st.com[0] - c0[0]) * dir[0] + (st.com[1] - c0[1]) * dir[1];
            let off = (st.com[0] - c0[0]) * dir[1] - (st.com[1] - c0[1]) * dir[0];
            err_s = err_s.max((s - s_exp).abs()).max(off.abs());
            err_v = err_v.max((st.vel[0] - v_exp * dir[0]).abs()).max((st.vel[1] - v_exp * dir[1]).abs());
            assert_eq!(st.angle, 0.0);
        }
        eprintln!("LnCosh: max |s err| {err_s:.2e}, max |v err| {err_v:.2e}");
        assert!(err_s < 1e-9 && err_v < 1e-9);
        // Stop: held at `stop`, velocity 0.
        let law = SlideLaw::LnCosh { a0, u_t, stop: 1.0 };
        assert_eq!(law.eval(100.0), (1.0, 0.0));
        let table = SlideLaw::Table { t: vec![0.0, 1.0, 2.0], s: vec![0.0, 1.0, 1.5] };
        assert_eq!(table.eval(0.5), (0.5, 1.0));
        assert_eq!(table.eval(1.5), (1.25, 0.5));
        assert_eq!(table.eval(3.0), (1.5, 0.0));
    }

    #[test]
    fn prescribed_block_pushes_dynamic_block() {
        // A kinematic pusher moving at constant speed along x pushes a free block on a
        // frictionless floor: the free block ends moving with it.
        let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-1.0, -0.5, 5.0, 0.0)], friction: 0.0 };
        let mut pusher = block("pusher", rect(0.0, 0.001, 0.2, 0.2), 1.0, 0.0, true);
        pusher.motion =
            MotionDesc::Prescribed { dir: [1.0, 0.0], law: SlideLaw::Table { t: vec![0.0, 10.0], s: vec![0.0, 10.0] } };
        let free = block("free", rect(0.3, 0.0, 0.5, 0.2), 1.0, 0.0, true);
        let mut bodies = Bodies::new(&[floor], &[pusher, free], [0.0, -G]).unwrap();
        run(&mut bodies, 0.5, 1e-3, 4, &[FluidLoad::default(); 2]);
        let s = bodies.state(1);
        eprintln!("pushed block: v = {:?}, ledger {:?}", s.vel, bodies.ledger(1));
        assert!((s.vel[0] - 1.0).abs() < 0.05);
        assert!(bodies.state(1).com[0] > 0.4 + 0.25);
    }

    #[test]
    fn stacked_blocks_ledger() {
        // Two blocks stacked on a floor exercise both sides of Rapier's pair ordering
        // (a block as collider 1 and as collider 2): the ledger must give the net contact
        // force m·g upwards on each block.
        let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 2.0, 0.0)], friction: 1.0 };
        let lower = block("lower", rect(0.0, 0.0, 0.4, 0.2), 3.0, 0.5, false);
        let upper = block("upper", rect(0.1, 0.2, 0.3, 0.3), 1.0, 0.5, false);
        let mut bodies = Bodies::new(&[floor], &[lower, upper], [0.0, -G]).unwrap();
        run(&mut bodies, 0.3, 1e-3, 4, &[FluidLoad::default(); 2]);
        for (k, m) in [(0, 3.0), (1, 1.0)] {
            let l = bodies.ledger(k);
            eprintln!("stack {}: N = {:?}, F = {:?}", bodies.name(k), l.contact_normal, l.friction);
            let acc = bodies.state(k).acc;
            // Still settling a little on the soft contacts: check the balance N − m·g = m·a and
            // that N is m·g to 0.1 %.
            assert!((l.contact_normal[1] - m * G - m * acc[1]).abs() < 1e-9 * m * G);
            assert!((l.contact_normal[1] - m * G).abs() < 1e-3 * m * G && l.contact_normal[0].abs() < 1e-9);
            assert!(l.friction[0].abs() < 1e-9);
        }
    }

    #[test]
    fn fast_block_does_not_tunnel() {
        // 20 m/s with dt = 2 ms and one sub-step: 4 cm per step against a 1 cm stopper.
        let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 3.0, 0.0)], friction: 1.0 };
        let stop = SolidDesc { name: "stopper".into(), parts: vec![rect(0.6, 0.0, 0.61, 0.4)], friction: 1.0 };
        let mut bodies =
            Bodies::new(&[floor, stop], &[block("b", rect(0.0, 0.0, 0.2, 0.2), 2.0, 0.0, true)], [0.0, -G]).unwrap();
        bodies.set_velocity(0, [20.0, 0.0], 0.0);
        run(&mut bodies, 0.2, 2e-3, 1, &[FluidLoad::default()]);
        let s = bodies.state(0);
        eprintln!("fast block: right face at {:.5}, v = {:?}", s.com[0] + 0.1, s.vel);
        assert!(s.com[0] + 0.1 < 0.6 + 5e-3 && s.vel[0].abs() < 1e-2);
    }

    #[test]
    fn non_finite_state_is_quarantined() {
        let mut bodies = Bodies::new(&[], &[block("b", rect(0.0, 0.0, 1.0, 1.0), 1.0, 0.2, false)], [0.0, -G]).unwrap();
        bodies.set_velocity(0, [f64::NAN, 0.0], 0.0);
        match bodies.step(0.5, 1e-3, 2, &[FluidLoad::default()]) {
            Err(BodyError::Quarantined { block, t }) => assert!(block == "b" && t > 0.5),
            other => panic!("expected Quarantined, got {other:?}"),
        }
        assert!(matches!(bodies.step(0.501, 1e-3, 2, &[FluidLoad::default()]), Err(BodyError::Quarantined { .. })));
    }

    #[test]
    fn deterministic() {
        let go = || {
            let (solids, blocks) = incline_scene(30f64.to_radians(), 0.2, 0.2);
            let mut b = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
            run(&mut b, 0.2, 1e-3, 4, &[FluidLoad { pressure: [0.3, 0.1], viscous: [0.0, 0.01], torque: 0.0 }]);
            (b.state(0).com, b.state(0).vel, b.ledger(0).friction)
        };
        assert_eq!(go(), go());
    }

    #[test]
    fn bad_input() {
        let sq = rect(0.0, 0.0, 1.0, 1.0);
        match Bodies::new(&[], &[block("neg", sq.clone(), -1.0, 0.2, false)], [0.0, -G]) {
            Err(BodyError::Invalid { what }) => {
                assert!(what.contains("neg") && what.contains("mass"))
            }
            other => panic!("expected Invalid, got {:?}", other.err()),
        }
        // Clockwise and non-convex polygons.
        let cw: Vec<Vec2> = sq.iter().rev().cloned().collect();
        assert!(matches!(
            Bodies::new(&[], &[block("cw", cw, 1.0, 0.2, false)], [0.0, -G]),
            Err(BodyError::Invalid { .. })
        ));
        let dart = vec![[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [1.0, 2.0]];
        assert!(matches!(
            Bodies::new(&[], &[block("dart", dart, 1.0, 0.2, false)], [0.0, -G]),
            Err(BodyError::Invalid { .. })
        ));
        // Overlap by 1 cm.
        let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -1.0, 2.0, 0.0)], friction: 1.0 };
        match Bodies::new(
            std::slice::from_ref(&floor),
            &[block("sunk", rect(0.0, -0.01, 0.2, 0.19), 1.0, 0.2, false)],
            [0.0, -G],
        ) {
            Err(BodyError::Overlap { block, solid, depth }) => {
                assert_eq!((block.as_str(), solid.as_str()), ("sunk", "floor"));
                assert!((depth - 0.01).abs() < 1e-9, "depth {depth}");
            }
            other => panic!("expected Overlap, got {:?}", other.err()),
        }
        // Touching within the tolerance is fine.
        assert!(Bodies::new(&[floor], &[block("ok", rect(0.0, -1e-6, 0.2, 0.2), 1.0, 0.2, false)], [0.0, -G]).is_ok());
        // Loads of the wrong length, non-finite loads.
        let mut b = Bodies::new(&[], &[block("b", sq, 1.0, 0.2, false)], [0.0, -G]).unwrap();
        assert!(matches!(b.step(0.0, 1e-3, 2, &[]), Err(BodyError::Invalid { .. })));
        let nan = [FluidLoad { pressure: [f64::NAN, 0.0], ..Default::default() }];
        assert!(matches!(b.step(0.0, 1e-3, 2, &nan), Err(BodyError::Invalid { .. })));
    }
}
