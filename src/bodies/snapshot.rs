//! The Rapier world as bytes, for checkpoints.
//!
//! Everything that carries state from one Rapier step to the next is saved: bodies,
//! colliders, joints, islands, the integration parameters, the CCD solver, the broad phase
//! (its BVH and pairs) and the narrow phase with its contact manifolds, whose impulses warm
//! start the next contact solve. The pipeline holds only per-step workspace and is made anew.
//! Block bookkeeping that Rapier does not know (the unwrapped angle, the averaged
//! accelerations, the force ledger) travels with it.

use super::*;
use rapier2d_f64::dynamics::{ImpulseJointSet, IslandManager, MultibodyJointSet, RigidBodySet, SoftBodySet};
use rapier2d_f64::geometry::{BroadPhaseBvh, ColliderSet, NarrowPhase};
use serde::{Deserialize, Serialize};

#[derive(Serialize)]
struct WorldRef<'a> {
    gravity: &'a Vector,
    params: &'a IntegrationParameters,
    islands: &'a IslandManager,
    broad_phase: &'a BroadPhaseBvh,
    narrow_phase: &'a NarrowPhase,
    rigid_bodies: &'a RigidBodySet,
    colliders: &'a ColliderSet,
    impulse_joints: &'a ImpulseJointSet,
    multibody_joints: &'a MultibodyJointSet,
    soft_bodies: &'a SoftBodySet,
    ccd: &'a CCDSolver,
    blocks: Vec<(BodyState, ForceLedger)>,
    failed: &'a Option<(String, f64)>,
}

#[derive(Deserialize)]
struct World {
    gravity: Vector,
    params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    rigid_bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    blocks: Vec<(BodyState, ForceLedger)>,
    failed: Option<(String, f64)>,
}

impl Bodies {
    /// The world's state as postcard bytes.
    pub fn snapshot(&self) -> Vec<u8> {
        let w = WorldRef {
            gravity: &self.gravity,
            params: &self.params,
            islands: &self.islands,
            broad_phase: &self.broad_phase,
            narrow_phase: &self.narrow_phase,
            rigid_bodies: &self.rigid_bodies,
            colliders: &self.colliders,
            impulse_joints: &self.impulse_joints,
            multibody_joints: &self.multibody_joints,
            soft_bodies: &self.soft_bodies,
            ccd: &self.ccd,
            blocks: self.blocks.iter().map(|b| (b.state, b.ledger)).collect(),
            failed: &self.failed,
        };
        postcard::to_stdvec(&w).expect("the Rapier world serialises")
    }

    /// Replaces the world's state by a [`snapshot`](Self::snapshot) of a world built from the
    /// same bodies (the same scene), with a new pipeline.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), BodyError> {
        let bad = |what: String| BodyError::Invalid { what: format!("checkpoint of the rigid bodies: {what}") };
        let w: World = postcard::from_bytes(bytes).map_err(|e| bad(e.to_string()))?;
        if w.blocks.len() != self.blocks.len() {
            return Err(bad(format!("{} blocks, the scene has {}", w.blocks.len(), self.blocks.len())));
        }
        for b in &self.blocks {
            if w.rigid_bodies.get(b.handle).is_none() || w.colliders.get(b.collider).is_none() {
                return Err(bad(format!("block '{}' is missing", b.name)));
            }
        }
        self.gravity = w.gravity;
        self.params = w.params;
        self.pipeline = PhysicsPipeline::new();
        self.islands = w.islands;
        self.broad_phase = w.broad_phase;
        self.narrow_phase = w.narrow_phase;
        self.rigid_bodies = w.rigid_bodies;
        self.colliders = w.colliders;
        self.impulse_joints = w.impulse_joints;
        self.multibody_joints = w.multibody_joints;
        self.soft_bodies = w.soft_bodies;
        self.ccd = w.ccd;
        for (b, (state, ledger)) in self.blocks.iter_mut().zip(w.blocks) {
            b.state = state;
            b.ledger = ledger;
        }
        self.failed = w.failed;
        Ok(())
    }
}
