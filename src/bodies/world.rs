//! The Rapier world: construction of solids and blocks, stepping, and reading back state and
//! contact forces.

use super::geometry::*;
use super::*;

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

    /// Kinetic and potential energy of block k per unit width (J/m):
    /// ½ M |V|² + ½ I ω² and −M g·x_com.
    pub fn energy(&self, k: usize) -> [f64; 2] {
        let (st, m, i) = (self.blocks[k].state, self.mass(k), self.inertia(k));
        let ke = 0.5 * m * (st.vel[0] * st.vel[0] + st.vel[1] * st.vel[1]) + 0.5 * i * st.omega * st.omega;
        [ke, -m * (self.gravity.x * st.com[0] + self.gravity.y * st.com[1])]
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
