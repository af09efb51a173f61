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
    /// row (and before the first). Its velocity jumps at every row, so the body's acceleration
    /// (the walls' Neumann condition) is a train of spikes whose height grows as 1/dt.
    Table { t: Vec<f64>, s: Vec<f64> },
    /// Cubic Hermite table: s(t) through the rows with slopes `ds` at them (from
    /// [`SlideLaw::monotone_cubic`]), so s and ṡ are continuous and s̈ is bounded; constant
    /// before the first row and after the last.
    Hermite { t: Vec<f64>, s: Vec<f64>, ds: Vec<f64> },
}

impl SlideLaw {
    /// The monotone piecewise-cubic interpolant of the rows (Fritsch & Carlson 1980). At an
    /// interior row the slope is the three-point one, exact for a quadratic,
    /// d_k = (h_k δ_{k−1} + h_{k−1} δ_k) / (h_{k−1} + h_k), with δ the secants and h the
    /// intervals; it is 0 where the secants differ in sign or one is 0 (a block that comes to
    /// rest at a row stops there with ṡ = 0), and limited to |d_k| ≤ 3 min(|δ_{k−1}|, |δ_k|),
    /// Fritsch & Carlson's sufficient condition for the cubic to stay monotone (no overshoot).
    /// At the ends the one-sided three-point slope, keeping the sign of δ and |d| ≤ 3|δ|, so a
    /// table that starts from rest as s ∝ t² starts with ṡ = 0.
    pub fn monotone_cubic(t: Vec<f64>, s: Vec<f64>) -> SlideLaw {
        let n = t.len().min(s.len());
        let mut ds = vec![0.0; t.len()];
        if n == 2 {
            let d = (s[1] - s[0]) / (t[1] - t[0]);
            ds[0] = d;
            ds[1] = d;
        } else if n > 2 {
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let del: Vec<f64> = (0..n - 1).map(|k| (s[k + 1] - s[k]) / h[k]).collect();
            for k in 1..n - 1 {
                let (a, b) = (del[k - 1], del[k]);
                if a * b > 0.0 {
                    let d = (h[k] * a + h[k - 1] * b) / (h[k - 1] + h[k]);
                    let cap = 3.0 * a.abs().min(b.abs());
                    ds[k] = d.signum() * d.abs().min(cap);
                }
            }
            let end = |h0: f64, h1: f64, d0: f64, d1: f64| {
                let d = ((2.0 * h0 + h1) * d0 - h0 * d1) / (h0 + h1);
                if d * d0 <= 0.0 {
                    0.0
                } else if d0 * d1 < 0.0 && d.abs() > 3.0 * d0.abs() {
                    3.0 * d0
                } else {
                    d
                }
            };
            ds[0] = end(h[0], h[1], del[0], del[1]);
            ds[n - 1] = end(h[n - 2], h[n - 3], del[n - 2], del[n - 3]);
        }
        SlideLaw::Hermite { t, s, ds }
    }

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
                let i = match table_segment(tt, ss, t) {
                    Ok(i) => i,
                    Err(held) => return held,
                };
                let slope = (ss[i] - ss[i - 1]) / (tt[i] - tt[i - 1]);
                (ss[i - 1] + slope * (t - tt[i - 1]), slope)
            }
            SlideLaw::Hermite { t: tt, s: ss, ds } => {
                let i = match table_segment(tt, ss, t) {
                    Ok(i) => i,
                    Err(held) => return held,
                };
                let h = tt[i] - tt[i - 1];
                let del = (ss[i] - ss[i - 1]) / h;
                let (d0, d1) = (ds[i - 1], ds[i]);
                // s = s₀ + d₀x + c₂x² + c₃x³ on the segment, x = t − t₀.
                let c2 = (3.0 * del - 2.0 * d0 - d1) / h;
                let c3 = (d0 + d1 - 2.0 * del) / (h * h);
                let x = t - tt[i - 1];
                (ss[i - 1] + x * (d0 + x * (c2 + x * c3)), d0 + x * (2.0 * c2 + 3.0 * x * c3))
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
            SlideLaw::Table { t, s } | SlideLaw::Hermite { t, s, .. } => {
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
                if let SlideLaw::Hermite { ds, .. } = self {
                    if ds.len() != t.len() || ds.iter().any(|v| !v.is_finite()) {
                        return bad(format!("block '{block}': slide table's slopes are not one finite value per row"));
                    }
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

/// The row i ≥ 1 of a slide table whose segment [t_{i−1}, t_i) holds `t`, or, before the first
/// row or from the last on, the table's held end `(s, 0)`.
fn table_segment(tt: &[f64], ss: &[f64], t: f64) -> Result<usize, (f64, f64)> {
    let n = tt.len();
    if t <= tt[0] {
        return Err((ss[0], 0.0));
    }
    if t >= tt[n - 1] {
        return Err((ss[n - 1], 0.0));
    }
    Ok(tt.partition_point(|&ti| ti <= t))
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
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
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

mod geometry;
mod implicit;
pub use implicit::ImplicitStep;
mod snapshot;
#[cfg(test)]
mod tests;
mod world;
