//! One time step as a list of named stages. The order matters where noted.

use super::{energy, timed, Coupling, Solver, StepError};
use crate::linsolve::SolveInfo;
use crate::particles::{Particles, SurfaceFlag};
use crate::scene::{Rheology, Scheme};
use rayon::prelude::*;

/// What one step did, for progress, `summary.json` and diagnostics.
#[derive(Clone, Debug, Default)]
pub struct StepReport {
    pub dt: f64,
    /// Which limit set dt.
    pub dt_limit: &'static str,
    pub ppe: SolveInfo,
    pub unknowns: usize,
    pub surface: usize,
    pub isolated: usize,
    /// Fluid particles put back out of a solid this step.
    pub reprojected: usize,
    pub max_speed: f64,
    /// Warnings of the paper's scheme (singular PPE, unconverged relaxation).
    pub diagnostic: Option<String>,
    /// Rapier steps the implicit coupling tried (0: explicit coupling or no body).
    pub body_iterations: usize,
    /// Whether the implicit coupling's acceleration converged.
    pub body_converged: bool,
    /// CG iterations of this step's added-mass solves (0 where none was due).
    pub added_mass_iterations: usize,
    /// The first body's added mass, −diag(K): kg/m along x and y, kg·m²/m in rotation (0 where
    /// not solved).
    pub added_mass: [f64; 3],
    /// Interior particles held at P = 0 in the PPE (rows without fluid support, and one per
    /// pocket; see `pressure::ROW_SUPPORT`, `pressure::find_pockets`), and the pockets.
    pub held: usize,
    pub pockets: usize,
    /// Whether the PPE failed with a carried-over AMG hierarchy and was solved with a new one.
    pub ppe_retried: bool,
    /// CG iterations of the compatible weights' λ solve (0 where it is not solved).
    pub lambda_iterations: usize,
}

impl Solver {
    /// dt = min(CFL·h/V_max, f·sqrt(h/|a|_max), v·h²/ν_max, dt_max, fraction·dx/V_body)
    /// (DESIGN.md §2.2 item 8); the paper's scheme uses 0.1·dx/V_max and 0.1·dx²/ν. The
    /// viscous limit is the Newtonian one here; a non-Newtonian fluid's is applied once its
    /// viscosity field of the step is known (`Solver::viscous_dt`), and an implicit viscous
    /// step has none.
    ///
    /// A droplet that has fallen out of the container takes no part in V_max: it is isolated
    /// (a ballistic particle without neighbours), beyond every boundary particle in the
    /// direction of gravity by more than a kernel support, and moving that way, so nothing can
    /// meet it again, while its speed grows without bound (one falling out of the Python
    /// tests' splash scene took dt to 1.8e-4 s).
    pub fn choose_dt(&self, parts: &Particles, body_speed: f64) -> (f64, &'static str) {
        self.choose_dt_for_speed(self.speed_scale(parts, body_speed), body_speed)
    }

    /// V = max(V_max, V_body), V_max the fluid's largest speed less the droplets that have
    /// fallen out (see [`Solver::choose_dt`]).
    pub fn speed_scale(&self, parts: &Particles, body_speed: f64) -> f64 {
        let nf = parts.nf;
        let c = &self.cfg;
        let gn = (c.gravity[0] * c.gravity[0] + c.gravity[1] * c.gravity[1]).sqrt();
        let down = if gn > 0.0 { [c.gravity[0] / gn, c.gravity[1] / gn] } else { [0.0, 0.0] };
        let lowest =
            parts.pos[nf..].par_iter().map(|r| r[0] * down[0] + r[1] * down[1]).reduce(|| f64::NEG_INFINITY, f64::max);
        let beyond = lowest + c.kernel.support();
        let (pos, flag) = (&parts.pos, &parts.flag);
        let vmax = parts.vel[..nf]
            .par_iter()
            .enumerate()
            .map(|(i, u)| {
                let fallen = gn > 0.0
                    && nf < pos.len()
                    && flag[i] == SurfaceFlag::Isolated
                    && pos[i][0] * down[0] + pos[i][1] * down[1] > beyond
                    && u[0] * down[0] + u[1] * down[1] >= 0.0;
                if fallen {
                    0.0
                } else {
                    u[0] * u[0] + u[1] * u[1]
                }
            })
            .reduce(|| 0.0, f64::max)
            .sqrt();
        vmax.max(body_speed)
    }

    /// [`Solver::choose_dt`] for the speed scale V of [`Solver::speed_scale`] (which includes
    /// the bodies' speed, given again for the body limit).
    pub fn choose_dt_for_speed(&self, v: f64, body_speed: f64) -> (f64, &'static str) {
        let c = &self.cfg;
        let h = c.kernel.h;
        let nu = if c.rheology == Rheology::Newtonian && !c.implicit_viscosity { c.mu / c.rho0 } else { 0.0 };
        let mut best = (c.time.dt_max, "dt_max");
        let mut take = |dt: f64, why: &'static str| {
            if dt.is_finite() && dt > 0.0 && dt < best.0 {
                best = (dt, why);
            }
        };
        match c.scheme {
            Scheme::Modified => {
                take(c.time.cfl * h / v, "cfl");
                take(c.time.force * (h / self.last_acc_max).sqrt(), "force");
                take(c.time.viscous * h * h / nu, "viscous");
            }
            Scheme::Paper => {
                if c.paper.dt > 0.0 {
                    return (c.paper.dt, "paper.dt");
                }
                take(0.1 * c.dx / v, "cfl");
                take(0.1 * c.dx * c.dx / nu, "viscous");
            }
        }
        take(c.time.body_dx_fraction * c.dx / body_speed, "body");
        best
    }

    /// Advances fluid and bodies from t to t + dt.
    pub fn step(&mut self, parts: &mut Particles, bodies: &mut dyn Coupling, t: f64) -> Result<StepReport, StepError> {
        self.resize(parts);
        let body_speed = bodies.max_speed();
        self.ws.speed = self.speed_scale(parts, body_speed);
        let (mut dt, dt_limit) = self.choose_dt_for_speed(self.ws.speed, body_speed);
        if dt < self.cfg.time.dt_min {
            return Err(StepError::TimeStepCollapse { t, dt, limit: dt_limit });
        }
        let mut rep = StepReport { dt, dt_limit, ..Default::default() };
        let mut times = std::mem::take(&mut self.times);

        // Boundary particles must sit at the bodies' pose before the neighbour search.
        timed(&mut times.boundaries, || bodies.update_boundaries(parts));
        let (m, g) = (parts.mass, self.cfg.gravity);
        let mut e_before = [0.0; 2];
        timed(&mut times.neighbours, || {
            self.reorder_fluid(parts);
            let nf = parts.nf;
            e_before = self.ws.sums.energy(m, g, &parts.vel[..nf], &parts.pos[..nf]);
            // Put stray particles back before the search, so their pairs are exact.
            rep.reprojected = self.keep_out_of_solids(parts, &*bodies);
            self.build_neighbours(parts);
            let nf = parts.nf;
            self.ws.pos0.copy_from_slice(&parts.pos[..nf]);
            self.ws.vel0.copy_from_slice(&parts.vel[..nf]);
        });
        // μ_i from this step's velocities and neighbours, before dt is final: a non-Newtonian
        // fluid's viscous limit uses this step's largest μ_i, not the cap.
        timed(&mut times.predict, || self.update_viscosity(parts));
        if let Some(dtv) = self.viscous_dt().filter(|&d| d < dt) {
            dt = dtv;
            (rep.dt, rep.dt_limit) = (dt, "viscous");
            if dt < self.cfg.time.dt_min {
                self.times = times;
                return Err(StepError::TimeStepCollapse { t, dt, limit: "viscous" });
            }
        }
        let mut ledger = energy::EnergyStep::default();
        let e_start = self.ws.sums.energy(m, g, &self.ws.vel0, &self.ws.pos0);
        ledger.w.reproject = (e_start[0] + e_start[1]) - (e_before[0] + e_before[1]);
        let mut centres = std::mem::take(&mut self.ws.centres);
        centres.clear();
        centres.extend((0..bodies.bodies()).map(|k| bodies.centre(k)));
        self.ws.twist0.clear();
        self.ws.twist0.extend((0..bodies.bodies()).map(|k| (bodies.velocity(k), bodies.angular_velocity(k))));
        let implicit = self.implicit_coupling() && bodies.bodies() > 0;
        match self.cfg.scheme {
            Scheme::Modified => {
                self.stages_modified_pressure(parts, dt, &mut rep, &mut times).map_err(|e| e.at(t))?;
                if implicit {
                    // The bodies move here, between the solve and the correction, so that the
                    // correction and the walls see the step's solved acceleration.
                    let rebuilt = rep.ppe.rebuilt;
                    let (its, ok) =
                        timed(&mut times.bodies, || self.couple_implicit(parts, bodies, t, dt, &centres, rebuilt))
                            .map_err(|what| StepError::Bodies { t, what })?;
                    rep.body_iterations = its;
                    rep.body_converged = ok;
                    rep.added_mass_iterations = self.ws.added.iterations;
                    let (k, n3) = (&self.ws.added.k, 3 * bodies.bodies());
                    rep.added_mass = [-k[0], -k[n3 + 1], -k[2 * n3 + 2]];
                }
                self.stages_modified_correct(parts, dt, &mut times).map_err(|e| e.at(t))?;
            }
            Scheme::Paper => self.stages_paper(parts, dt, &mut rep, &mut times).map_err(|e| e.at(t))?,
        }
        self.book_velocity_stages(parts, dt, &mut ledger);
        if !implicit {
            // Forces use this step's pressure and the bodies' pre-step velocities; the bodies
            // then move over the same dt the fluid does.
            timed(&mut times.bodies, || {
                self.body_loads(parts, &centres);
                bodies.transmit_forces(t, dt, &self.ws.loads)
            })
            .map_err(|what| StepError::Bodies { t, what })?;
        }
        self.ws.centres = centres;
        let shifting = self.cfg.scheme == Scheme::Modified;
        timed(&mut times.advect, || self.advect(parts, dt, shifting));
        self.book_positions_and_bodies(parts, bodies, dt, e_start, &mut ledger);
        self.energy = ledger;
        self.times = times;
        self.steps += 1;
        rep.surface = parts.count_flag(SurfaceFlag::Surface);
        rep.isolated = parts.count_flag(SurfaceFlag::Isolated);
        self.check_finite(parts, t + dt, &mut rep)?;
        Ok(rep)
    }

    /// Books the prediction (viscous work, and gravity where it is applied there) and the
    /// correction (pressure work, and gravity where it is applied there) from the velocities
    /// uⁿ → u* → uⁿ⁺¹ (see [`energy`]).
    fn book_velocity_stages(&mut self, parts: &Particles, dt: f64, e: &mut energy::EnergyStep) {
        let nf = parts.nf;
        let (m, g) = (parts.mass, self.cfg.gravity);
        let outside = self.cfg.scheme == Scheme::Modified && self.cfg.modified.gravity_outside_ppe;
        let (g_predict, g_correct) = if outside { ([0.0, 0.0], g) } else { (g, [0.0, 0.0]) };
        let ws = &mut self.ws;
        let [wg1, wv] = ws.sums.split_work(m, &ws.vel0, &ws.u_star, g_predict, dt);
        let implicit = self.cfg.implicit_viscosity && self.cfg.scheme == Scheme::Modified;
        let corrected = if implicit { &ws.u_corr[..] } else { &parts.vel[..nf] };
        let [wg2, wp] = ws.sums.split_work(m, &ws.u_star, corrected, g_correct, dt);
        let wv_implicit =
            if implicit { ws.sums.split_work(m, &ws.u_corr, &parts.vel[..nf], [0.0; 2], dt)[1] } else { 0.0 };
        let flag = &parts.flag;
        e.w.pressure_surface =
            ws.sums.split_work_over(m, &ws.u_star, corrected, g_correct, dt, |i| flag[i] == SurfaceFlag::Surface)[1];
        e.w.viscous = wv + wv_implicit;
        e.w.pressure = wp;
        e.w.gravity = wg1 + wg2;
    }

    /// Books the drift and the shift of the particles, closes the fluid's budget against the
    /// energy at the start of the step, and books the bodies' energy and the fluid's work on
    /// them.
    fn book_positions_and_bodies(
        &mut self,
        parts: &Particles,
        bodies: &dyn Coupling,
        dt: f64,
        e_start: [f64; 2],
        e: &mut energy::EnergyStep,
    ) {
        let nf = parts.nf;
        let (m, g) = (parts.mass, self.cfg.gravity);
        let ws = &mut self.ws;
        let (pos, pos0, shift) = (&parts.pos, &ws.pos0, &ws.shift);
        let [drift, shifting] = ws.sums.sum2(nf, |i| {
            let (x, x0, s) = (pos[i], pos0[i], shift[i]);
            let d = [x[0] - s[0] - x0[0], x[1] - s[1] - x0[1]];
            [-m * (g[0] * d[0] + g[1] * d[1]), -m * (g[0] * s[0] + g[1] * s[1])]
        });
        e.w.drift = drift;
        e.w.shifting = shifting;
        let [ke, pe] = ws.sums.energy(m, g, &parts.vel[..nf], &parts.pos[..nf]);
        e.ke = ke;
        e.pe = pe;
        e.w.residual = (ke + pe) - (e_start[0] + e_start[1]) - (e.w.stages() - e.w.reproject);
        [e.body_ke, e.body_pe] = bodies.energy();
        e.w.to_bodies = 0.0;
        for (k, (l, (v0, w0))) in ws.loads.iter().zip(&ws.twist0).enumerate() {
            let (v1, w1) = (bodies.velocity(k), bodies.angular_velocity(k));
            let f = [l.pressure[0] + l.viscous[0], l.pressure[1] + l.viscous[1]];
            e.w.to_bodies +=
                dt * (0.5 * (f[0] * (v0[0] + v1[0]) + f[1] * (v0[1] + v1[1])) + 0.5 * l.torque * (w0 + w1));
        }
    }

    /// Every `REORDER_EVERY` steps the fluid particles are renumbered in the previous
    /// search's cell order, so that a particle's neighbours sit close to it in memory.
    fn reorder_fluid(&mut self, parts: &mut Particles) {
        const REORDER_EVERY: usize = 25;
        if !self.steps.is_multiple_of(REORDER_EVERY) || !self.nl.fluid_cell_order(parts.nf, &mut self.ws.perm) {
            return;
        }
        let ws = &mut self.ws;
        parts.permute_fluid(&ws.perm, &mut ws.scratch2, &mut ws.scratch1, &mut ws.scratch_flags);
        ws.reordered = true;
        ws.added.permute(&ws.perm, &mut ws.scratch1);
        // The compatible gradient's λ is the next solve's first guess.
        if ws.lambda.len() == ws.perm.len() {
            ws.scratch2.clear();
            ws.scratch2.extend(ws.perm.iter().map(|&i| ws.lambda[i as usize]));
            ws.lambda.copy_from_slice(&ws.scratch2);
        }
    }

    fn build_neighbours(&mut self, parts: &Particles) {
        let (k, px, py) = (self.cfg.kernel, self.cfg.periodic_x, self.cfg.periodic_y);
        self.nl.build(&parts.pos, parts.nf, &k, px, py);
    }

    /// The implicit coupling's stage: the added mass where due, the loads of the solved
    /// pressure, the bodies' step with their accelerations solved, and the pressure and walls
    /// brought to them (`added_mass`). Returns the Rapier steps tried and whether they
    /// converged.
    fn couple_implicit(
        &mut self,
        parts: &mut Particles,
        bodies: &mut dyn Coupling,
        t: f64,
        dt: f64,
        centres: &[[f64; 2]],
        rebuilt: bool,
    ) -> Result<(usize, bool), String> {
        self.refresh_added_mass(parts, bodies, centres, rebuilt)?;
        // The loads take the total pressure: under the hydrostatic split the solve left the
        // dynamic one, and a body loaded with it alone stayed where it stood (the Heinrich
        // block at rest from t = 0).
        self.exchange_hydrostatic(parts, false);
        self.body_loads(parts, centres);
        self.exchange_hydrostatic(parts, true);
        let nb = bodies.bodies();
        let am = &mut self.ws.added;
        am.a_prev.clear();
        am.a_prev.extend((0..nb).map(|k| bodies.acceleration(k)));
        let c = &self.cfg.coupling;
        let out = bodies.step_implicit(t, dt, &self.ws.loads, &am.k, &am.a_prev, c.tol, c.max_iter)?;
        let am = &mut self.ws.added;
        am.a_new.clear();
        am.a_new.extend((0..nb).map(|k| bodies.acceleration(k)));
        self.apply_added_mass(parts, centres);
        Ok(out)
    }

    /// The modified scheme up to the solved pressure: prediction, surface, PPE (and the exact
    /// projection).
    fn stages_modified_pressure(
        &mut self,
        parts: &mut Particles,
        dt: f64,
        rep: &mut StepReport,
        times: &mut super::StageTimes,
    ) -> Result<(), StepError> {
        let g = if self.cfg.modified.gravity_outside_ppe { [0.0, 0.0] } else { self.cfg.gravity };
        if self.cfg.implicit_viscosity {
            timed(&mut times.predict, || self.predict_inviscid(parts, dt, g));
        } else {
            timed(&mut times.predict, || self.predict(parts, dt, g));
        }
        timed(&mut times.surface, || {
            self.detect_surface(parts, None);
            if self.compatible_weights_on() {
                self.compatible_weights(parts);
                rep.lambda_iterations = self.ws.lambda_iterations;
            }
            self.surface_pressure(parts);
            self.exchange_hydrostatic(parts, true);
        });
        rep.unknowns = timed(&mut times.pressure_assemble, || {
            self.wall_tangents(parts);
            self.ppe_source_modified(parts, dt);
            self.assemble_ppe(parts)
        });
        rep.ppe = timed(&mut times.pressure_solve, || self.solve_ppe(parts))
            .map_err(|what| StepError::Pressure { t: 0.0, what })?;
        rep.ppe.iterations += timed(&mut times.pressure_solve, || self.refresh_wall_tangents(parts))
            .map_err(|what| StepError::Pressure { t: 0.0, what })?;
        rep.held = self.ws.held.iter().filter(|&&h| h).count();
        rep.pockets = self.ws.pockets;
        rep.ppe_retried = self.ws.ppe_retried;
        if self.exact_projection_on() {
            let exact = timed(&mut times.pressure_solve, || {
                let dens = std::mem::take(&mut self.ws.density_source);
                self.exact_extra(parts, &dens, dt);
                self.ws.density_source = dens;
                self.solve_exact(parts, dt)
            })
            .map_err(|what| StepError::Pressure { t: 0.0, what })?;
            rep.ppe.iterations += exact.iterations;
            rep.ppe.relative_residual = exact.relative_residual;
        }
        Ok(())
    }

    /// The modified scheme from the solved pressure on: the floor, the correction (and the
    /// implicit viscous step).
    fn stages_modified_correct(
        &mut self,
        parts: &mut Particles,
        dt: f64,
        times: &mut super::StageTimes,
    ) -> Result<(), StepError> {
        self.apply_pressure_floor(parts);
        self.last_acc_max = timed(&mut times.correct, || {
            let a = self.correct_modified(parts, dt);
            self.exchange_hydrostatic(parts, false);
            a
        });
        if self.cfg.implicit_viscosity {
            // The ledger books the correction up to here and the implicit viscous step apart.
            let nf = parts.nf;
            self.ws.u_corr.clear();
            self.ws.u_corr.extend_from_slice(&parts.vel[..nf]);
            self.last_acc_max = timed(&mut times.predict, || self.viscous_implicit(parts, dt))?;
        }
        Ok(())
    }

    fn stages_paper(
        &mut self,
        parts: &mut Particles,
        dt: f64,
        rep: &mut StepReport,
        times: &mut super::StageTimes,
    ) -> Result<(), StepError> {
        let nf = parts.nf;
        // Steps 1–2: u** = uⁿ + dt (g + viscous), x** = xⁿ + dt u**.
        let g = self.cfg.gravity;
        timed(&mut times.predict, || {
            self.predict(parts, dt, g);
            let (x0, us) = (&self.ws.pos0, &self.ws.u_star);
            parts.pos[..nf].par_iter_mut().enumerate().for_each(|(i, x)| {
                *x = [x0[i][0] + dt * us[i][0], x0[i][1] + dt * us[i][1]];
            });
        });
        // Step 3 happens at x**: a second neighbour search.
        timed(&mut times.neighbours, || self.build_neighbours(parts));
        timed(&mut times.surface, || {
            self.paper_density_and_source(parts, dt);
            let beta_rho0 = self.cfg.paper.beta * parts.rho0;
            let rho = std::mem::take(&mut self.ws.rho_star);
            self.detect_surface(parts, Some((&rho, beta_rho0)));
            self.ws.rho_star = rho;
        });
        self.surface_pressure(parts);
        rep.unknowns = timed(&mut times.pressure_assemble, || self.assemble_ppe(parts));
        if rep.unknowns == nf {
            rep.diagnostic = Some(
                "no free-surface particle (ρ* ≥ βρ0 everywhere): the PPE has no Dirichlet row and is singular".into(),
            );
        }
        rep.ppe = timed(&mut times.pressure_solve, || self.solve_ppe(parts))
            .map_err(|what| StepError::Pressure { t: 0.0, what })?;
        rep.held = self.ws.held.iter().filter(|&&h| h).count();
        rep.pockets = self.ws.pockets;
        rep.ppe_retried = self.ws.ppe_retried;
        if !rep.ppe.converged && rep.diagnostic.is_none() {
            rep.diagnostic = Some(format!(
                "Jacobi relaxation stopped at ‖r‖/‖b‖ = {:.2e} after {} sweeps",
                rep.ppe.relative_residual, rep.ppe.iterations
            ));
        }
        self.last_acc_max = timed(&mut times.correct, || self.correct_paper(parts, dt));
        // Back to xⁿ: the final position is xⁿ + dt/2 (uⁿ + uⁿ⁺¹).
        parts.pos[..nf].copy_from_slice(&self.ws.pos0);
        Ok(())
    }

    /// Stops the run at the first non-finite or runaway value, naming the particle.
    fn check_finite(&self, parts: &Particles, t: f64, rep: &mut StepReport) -> Result<(), StepError> {
        let nf = parts.nf;
        let limit = self.cfg.time.max_speed;
        let (imax, vmax2) = parts.vel[..nf]
            .par_iter()
            .enumerate()
            .map(|(i, u)| {
                let s = u[0] * u[0] + u[1] * u[1];
                (i, if s.is_finite() { s } else { f64::INFINITY })
            })
            .reduce(
                || (0, 0.0),
                |a, b| {
                    if b.1 > a.1 || (b.1 == a.1 && b.0 < a.0) {
                        b
                    } else {
                        a
                    }
                },
            );
        rep.max_speed = vmax2.sqrt();
        let bad_pos = parts.pos[..nf].par_iter().position_first(|x| !(x[0].is_finite() && x[1].is_finite()));
        if rep.max_speed > limit || bad_pos.is_some() {
            let i = bad_pos.unwrap_or(imax);
            // The particle's neighbourhood at the search of this step: what it saw decides
            // whether the cause is a lone particle, a wall gap or a bad pressure.
            let (mut nfl, mut nwall, mut pmax) = (0usize, 0usize, f64::NEG_INFINITY);
            for q in self.nl.of(i) {
                let j = q.j as usize;
                if j == i {
                    continue;
                }
                if j < nf {
                    nfl += 1;
                    pmax = pmax.max(parts.p[j]);
                } else {
                    nwall += 1;
                }
            }
            return Err(StepError::BlowUp {
                t,
                what: format!(
                    "particle {i} at ({:.4}, {:.4}) m has speed {:.3e} m/s (limit {limit} m/s); it was {:?} with p = {:.4e} Pa, {nfl} fluid neighbours (largest p {:.4e} Pa) and {nwall} wall neighbours; dt = {:.3e} s, PPE ‖r‖/‖b‖ = {:.2e} after {} iterations, {} surface particles",
                    parts.pos[i][0], parts.pos[i][1], rep.max_speed, parts.flag[i], parts.p[i], pmax, rep.dt, rep.ppe.relative_residual, rep.ppe.iterations, rep.surface
                ),
            });
        }
        Ok(())
    }
}
