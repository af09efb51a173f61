//! Samples the probes at their own intervals and writes them, plus frames and profiles.

use super::Built;
use crate::isph::{EnergyStep, SensorPatch, StepReport};
use crate::output::{summary::FinalState, vtu, write_profile, Series, Summary};
use crate::particles::SurfaceFlag;
use crate::probes;
use crate::scene::LoadedScene;
use std::path::{Path, PathBuf};

/// Wall pressure sensors: the series, the patches, and scratch.
struct WallSensors {
    series: Series,
    patches: Vec<SensorPatch>,
    member: Vec<u16>,
    vals: Vec<f64>,
}

pub struct Recorder {
    dir: PathBuf,
    scene: crate::scene::Scene,
    gauges: Option<Series>,
    front: Option<Series>,
    pressure: Option<Series>,
    runup: Option<(Series, Vec<usize>)>,
    bodies: Option<Series>,
    shape: Option<Series>,
    wall: Option<WallSensors>,
    /// The energy ledger, a row per step (`isph::energy`).
    energy: Series,
    next_probe: f64,
    next_front: f64,
    next_frame: f64,
    frames: Vec<(f64, String)>,
    profiles_done: usize,
    scratch_u: Vec<u32>,
    scratch_front: Vec<(f64, u32)>,
    scratch_water: probes::WaterBodies,
    written: Vec<String>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> anyhow::Error + '_ {
    move |e| anyhow::anyhow!("cannot write {}: {e}", path.display())
}

/// What a checkpoint keeps of the recorder: when each probe samples next, what has been
/// written, and each series' length in bytes (by file name), to cut it back to on resume.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct RecorderState {
    pub next_probe: f64,
    pub next_front: f64,
    pub next_frame: f64,
    pub frames: Vec<(f64, String)>,
    pub profiles_done: usize,
    pub written: Vec<String>,
    pub series_len: std::collections::BTreeMap<String, u64>,
}

impl Recorder {
    pub fn new(dir: &Path, loaded: &LoadedScene, b: &Built) -> anyhow::Result<Self> {
        Self::open_all(dir, loaded, b, None)
    }

    /// The recorder of a resumed run: every series is cut back to its length at the
    /// checkpoint and appended to.
    pub fn resume(dir: &Path, loaded: &LoadedScene, b: &Built, st: &RecorderState) -> anyhow::Result<Self> {
        let mut r = Self::open_all(dir, loaded, b, Some(&st.series_len))?;
        r.next_probe = st.next_probe;
        r.next_front = st.next_front;
        r.next_frame = st.next_frame;
        r.frames = st.frames.clone();
        r.profiles_done = st.profiles_done;
        r.written = st.written.clone();
        Ok(r)
    }

    /// The series are the top-level files in `written` (profiles live in `profiles/`), so a
    /// new series is saved once it is listed there. Every row is flushed: a file's length on
    /// disk is what has been written.
    pub fn state(&self) -> anyhow::Result<RecorderState> {
        let mut series_len = std::collections::BTreeMap::new();
        for name in self.written.iter().filter(|n| !n.contains('/')) {
            let p = self.dir.join(name);
            let len = std::fs::metadata(&p).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", p.display()))?.len();
            series_len.insert(name.clone(), len);
        }
        Ok(RecorderState {
            next_probe: self.next_probe,
            next_front: self.next_front,
            next_frame: self.next_frame,
            frames: self.frames.clone(),
            profiles_done: self.profiles_done,
            written: self.written.clone(),
            series_len,
        })
    }

    fn open_all(
        dir: &Path,
        loaded: &LoadedScene,
        b: &Built,
        resume: Option<&std::collections::BTreeMap<String, u64>>,
    ) -> anyhow::Result<Self> {
        let s = &loaded.scene;
        let o = &s.output;
        let open = |name: &str, header: Vec<String>| -> anyhow::Result<Series> {
            let p = dir.join(name);
            match resume {
                None => Series::create(&p, &header).map_err(io(&p)),
                Some(lens) => {
                    let len = lens.get(name).ok_or_else(|| {
                        anyhow::anyhow!("the checkpoint has no length for {}: it was not written then", p.display())
                    })?;
                    Series::reopen(&p, *len, &header).map_err(|e| anyhow::anyhow!("cannot resume {}: {e}", p.display()))
                }
            }
        };
        let mut written = vec![];
        let gauges = if o.gauges.is_empty() {
            None
        } else {
            written.push("gauges.csv".into());
            Some(open(
                "gauges.csv",
                std::iter::once("t".into()).chain(o.gauges.iter().map(|g| g.name.clone())).collect(),
            )?)
        };
        let front = match &o.front {
            Some(_) => {
                written.push("front.csv".into());
                Some(open("front.csv", vec!["t".into(), "front".into(), "column".into()])?)
            }
            None => None,
        };
        let pressure = if o.pressure_probes.is_empty() {
            None
        } else {
            written.push("pressure.csv".into());
            Some(open(
                "pressure.csv",
                std::iter::once("t".into()).chain(o.pressure_probes.iter().map(|g| g.name.clone())).collect(),
            )?)
        };
        let wall = if o.wall_sensors.is_empty() {
            None
        } else {
            let mut patches = vec![];
            for (k, ws) in o.wall_sensors.iter().enumerate() {
                let p = SensorPatch::new(&b.parts, [ws.at.0, ws.at.1], ws.diameter, s.dx, &b.solver.cfg.kernel)
                    .ok_or_else(|| {
                        anyhow::anyhow!(
                            "output.wall_sensors.{k} (`{}`): no fixed wall within its diameter of ({}, {})",
                            ws.name,
                            ws.at.0,
                            ws.at.1
                        )
                    })?;
                patches.push(p);
            }
            written.push("wall_pressure.csv".into());
            let n = patches.len();
            let header = std::iter::once("t".into()).chain(o.wall_sensors.iter().map(|g| g.name.clone())).collect();
            Some(WallSensors {
                series: open("wall_pressure.csv", header)?,
                patches,
                member: vec![],
                vals: vec![0.0; n],
            })
        };
        let runup = if o.runup.is_empty() {
            None
        } else {
            let mut idx = vec![];
            for name in &o.runup {
                let k = s.solids.iter().position(|so| &so.name == name).ok_or_else(|| {
                    anyhow::anyhow!("output.runup names solid `{name}`, which the scene does not have")
                })?;
                idx.push(k);
            }
            written.push("runup.csv".into());
            // Per solid the run-up of the water, then (`NAME_any`) that of any fluid particle.
            let header = std::iter::once("t".into())
                .chain(o.runup.iter().cloned())
                .chain(o.runup.iter().map(|n| format!("{n}_any")))
                .collect();
            Some((open("runup.csv", header)?, idx))
        };
        let bodies = if b.coupling.is_some() {
            written.push("bodies.csv".into());
            Some(open(
                "bodies.csv",
                "t,body,x,y,angle,vx,vy,omega,fp_x,fp_y,fv_x,fv_y,fc_x,fc_y,ff_x,ff_y,torque_fluid"
                    .split(',')
                    .map(String::from)
                    .collect(),
            )?)
        } else {
            None
        };
        let shape = if o.shape {
            written.push("shape.csv".into());
            let cols = "t,x_c,y_c,semi_major,semi_minor,angle,half_span_x,half_span_y";
            Some(open("shape.csv", cols.split(',').map(String::from).collect())?)
        } else {
            None
        };
        written.push("energy.csv".into());
        let energy = open(
            "energy.csv",
            std::iter::once("t".to_string()).chain(EnergyStep::COLUMNS.iter().map(|c| c.to_string())).collect(),
        )?;
        if !o.profiles.is_empty() {
            let p = dir.join("profiles");
            std::fs::create_dir_all(&p).map_err(io(&p))?;
        }
        if o.frames.is_some() {
            let p = dir.join("frames");
            std::fs::create_dir_all(&p).map_err(io(&p))?;
        }
        Ok(Recorder {
            dir: dir.to_path_buf(),
            scene: s.clone(),
            gauges,
            front,
            pressure,
            runup,
            wall,
            bodies,
            shape,
            energy,
            next_probe: 0.0,
            next_front: 0.0,
            next_frame: o.frames_start,
            frames: vec![],
            profiles_done: 0,
            scratch_u: vec![],
            scratch_front: vec![],
            scratch_water: Default::default(),
            written,
        })
    }

    pub fn outputs(&self) -> Vec<String> {
        let mut v = self.written.clone();
        if !self.frames.is_empty() {
            v.push("frames/frames.pvd".into());
        }
        v
    }

    /// Samples every probe whose interval has elapsed (all of them when `force`).
    pub fn sample(&mut self, t: f64, b: &Built, force: bool) -> anyhow::Result<()> {
        let s = &self.scene;
        let k = b.solver.cfg.kernel;
        let eps = 1e-9;
        if force || t + eps >= self.next_probe {
            self.next_probe =
                (t / s.output.probe_interval + eps).floor() * s.output.probe_interval + s.output.probe_interval;
            if let Some(g) = &mut self.gauges {
                let vals: Vec<Option<f64>> = s
                    .output
                    .gauges
                    .iter()
                    .map(|gg| {
                        probes::surface_height(&b.parts, &k, s.x_origin + gg.x, &mut self.scratch_u)
                            .map(|y| y - b.still_water)
                    })
                    .collect();
                g.row(t, &vals).map_err(io(&g.path.clone()))?;
            }
            if let Some(WallSensors { series, patches, member, vals }) = &mut self.wall {
                // Before the first step there is no neighbour list: the sensors read nothing yet.
                if b.solver.nl.queries() == b.parts.nf {
                    b.solver.sensor_pressures(&b.parts, patches, member, vals);
                    let row: Vec<Option<f64>> = vals.iter().map(|&v| Some(v)).collect();
                    series.row(t, &row).map_err(io(&series.path.clone()))?;
                } else {
                    let row = vec![None; vals.len()];
                    series.row(t, &row).map_err(io(&series.path.clone()))?;
                }
            }
            if let Some(p) = &mut self.pressure {
                let vals: Vec<Option<f64>> = s
                    .output
                    .pressure_probes
                    .iter()
                    .map(|pp| probes::pressure_at(&b.parts, &k, [pp.at.0, pp.at.1]))
                    .collect();
                p.row(t, &vals).map_err(io(&p.path.clone()))?;
            }
            if let Some((r, idx)) = &mut self.runup {
                let water = self.scratch_water.find(&b.parts, s.dx);
                let walls = |i: usize| &b.solid_walls[i][..];
                let vals: Vec<Option<f64>> = idx
                    .iter()
                    .map(|&i| probes::runup_of_water(&b.parts, s.dx, walls(i), water))
                    .chain(idx.iter().map(|&i| probes::runup(&b.parts, s.dx, walls(i))))
                    .collect();
                r.row(t, &vals).map_err(io(&r.path.clone()))?;
            }
            if let Some(f) = &mut self.shape {
                let row: Vec<Option<f64>> = match probes::fluid_ellipse(&b.parts) {
                    Some(e) => {
                        [e.centre[0], e.centre[1], e.semi_major, e.semi_minor, e.angle, e.half_span[0], e.half_span[1]]
                            .map(Some)
                            .to_vec()
                    }
                    None => vec![None; 7],
                };
                f.row(t, &row).map_err(io(&f.path.clone()))?;
            }
            if let (Some(f), Some(c)) = (&mut self.bodies, &b.coupling) {
                for kk in 0..c.bodies.len() {
                    let st = c.bodies.state(kk);
                    let l = c.bodies.ledger(kk);
                    let v = [
                        st.com[0],
                        st.com[1],
                        st.angle,
                        st.vel[0],
                        st.vel[1],
                        st.omega,
                        l.pressure[0],
                        l.pressure[1],
                        l.viscous[0],
                        l.viscous[1],
                        l.contact_normal[0],
                        l.contact_normal[1],
                        l.friction[0],
                        l.friction[1],
                        l.torque_fluid,
                    ];
                    f.row_named(t, c.bodies.name(kk), &v).map_err(io(&f.path.clone()))?;
                }
            }
        }
        if let (Some(f), Some(fp)) = (&mut self.front, &s.output.front) {
            if force || t + eps >= self.next_front {
                self.next_front = (t / fp.interval + eps).floor() * fp.interval + fp.interval;
                // Wetting a solid, from this step's neighbour list (none before the first step).
                let (nl, nf) = (&b.solver.nl, b.parts.nf);
                let wets = |i: usize| nl.of(i).iter().any(|p| p.j as usize >= nf);
                let film = fp.bed_film && nl.queries() == nf;
                let (front, col) = probes::front_and_column(
                    &b.parts,
                    s.dx,
                    k.h,
                    fp,
                    film.then_some(&wets as &dyn Fn(usize) -> bool),
                    &mut self.scratch_front,
                );
                f.row(t, &[Some(front), Some(col)]).map_err(io(&f.path.clone()))?;
            }
        }
        let frames = s.output.frames;
        while self.profiles_done < self.scene.output.profiles.len()
            && t + eps >= self.scene.output.profiles[self.profiles_done]
        {
            let tp = self.scene.output.profiles[self.profiles_done];
            self.write_profile(tp, b)?;
            self.profiles_done += 1;
        }
        if let Some(dtf) = frames {
            let started = t + eps >= self.scene.output.frames_start;
            let forced = force && started && self.frames.last().is_none_or(|f| f.0 < t - eps);
            if (started && t + eps >= self.next_frame) || forced {
                self.next_frame = ((t / dtf + eps).floor() * dtf + dtf).max(self.scene.output.frames_start);
                let name = format!("frame_{:05}.vtu", self.frames.len());
                let p = self.dir.join("frames").join(&name);
                vtu::write_frame(&p, &b.parts, &b.kinds, b.solver.viscosity_field()).map_err(io(&p))?;
                self.frames.push((t, name));
                let pvd = self.dir.join("frames").join("frames.pvd");
                vtu::write_pvd(&pvd, &self.frames).map_err(io(&pvd))?;
            }
        }
        Ok(())
    }

    /// Appends the ledger of the step that ended at `t` (of the initial state at t = 0).
    pub fn energy(&mut self, t: f64, e: &EnergyStep, dt: f64) -> anyhow::Result<()> {
        let vals = e.row(dt).map(Some);
        self.energy.row(t, &vals).map_err(io(&self.energy.path.clone()))
    }

    fn write_profile(&mut self, tp: f64, b: &Built) -> anyhow::Result<()> {
        let k = b.solver.cfg.kernel;
        let dx = self.scene.dx;
        let nf = b.parts.nf;
        let (x0, x1) = b.parts.pos[..nf].iter().fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[0]), a.1.max(p[0])));
        let n = if nf == 0 { 0 } else { ((x1 - x0) / dx).ceil() as usize + 1 };
        let xs: Vec<f64> = (0..n).map(|i| x0 + i as f64 * dx).collect();
        let ys: Vec<Option<f64>> =
            xs.iter().map(|&x| probes::surface_height(&b.parts, &k, x, &mut self.scratch_u)).collect();
        let name = format!("profile_{tp:.3}.csv");
        let p = self.dir.join("profiles").join(&name);
        write_profile(&p, &xs, &ys).map_err(io(&p))?;
        self.written.push(format!("profiles/{name}"));
        Ok(())
    }
}

impl Summary {
    /// Folds one step's report into the run statistics.
    pub fn record_step(&mut self, rep: &StepReport, t: f64) {
        let n = self.steps as f64;
        self.steps += 1;
        let m = self.steps as f64;
        let p = &mut self.ppe;
        p.iterations_mean = (p.iterations_mean * n + rep.ppe.iterations as f64) / m;
        p.iterations_max = p.iterations_max.max(rep.ppe.iterations);
        p.residual_mean = (p.residual_mean * n + rep.ppe.relative_residual) / m;
        p.residual_max = p.residual_max.max(rep.ppe.relative_residual);
        p.unknowns_mean = (p.unknowns_mean * n + rep.unknowns as f64) / m;
        p.setup_s += rep.ppe.setup_s;
        p.preconditioner_builds += rep.ppe.rebuilt as usize;
        p.retried_solves += rep.ppe_retried as usize;
        p.held_max = p.held_max.max(rep.held);
        p.held_steps += (rep.held > 0) as usize;
        p.pockets_max = p.pockets_max.max(rep.pockets);
        p.lambda_iterations_mean = (p.lambda_iterations_mean * n + rep.lambda_iterations as f64) / m;
        p.iterate_s += rep.ppe.solve_s;
        if !rep.ppe.converged {
            p.unconverged_steps += 1;
        }
        if rep.body_iterations > 0 {
            let c = &mut self.coupling;
            c.scheme = "Implicit".into();
            let k = c.iterations_mean * n + rep.body_iterations as f64;
            c.iterations_mean = k / m;
            c.iterations_max = c.iterations_max.max(rep.body_iterations);
            c.unconverged_steps += (!rep.body_converged) as usize;
            c.added_mass_solves += (rep.added_mass_iterations > 0) as usize;
            c.added_mass_iterations += rep.added_mass_iterations;
            c.added_mass = rep.added_mass;
        } else if self.coupling.scheme.is_empty() {
            self.coupling.scheme = "Explicit".into();
        }
        self.dt_min_s = if n == 0.0 { rep.dt } else { self.dt_min_s.min(rep.dt) };
        self.dt_max_s = self.dt_max_s.max(rep.dt);
        *self.dt_limits.entry(rep.dt_limit.to_string()).or_default() += 1;
        self.reprojected_particles += rep.reprojected;
        if let Some(d) = &rep.diagnostic {
            let kind: String = d.chars().take(24).collect();
            if !self.diagnostics.iter().any(|x| x.contains(&kind)) {
                self.diagnostics.push(format!("t = {t:.5} s: {d} (first occurrence)"));
            }
        }
        self.simulated_time_s = t;
    }

    /// Final state, status and timings.
    pub fn finish(&mut self, b: &Built, t: f64, wall: f64, failure: Option<String>) {
        let parts = &b.parts;
        let nf = parts.nf;
        let (lo, hi) = b.bbox;
        let margin = 2.0 * b.solver.cfg.dx;
        let escaped = parts.pos[..nf]
            .iter()
            .filter(|p| p[0] < lo[0] - margin || p[0] > hi[0] + margin || p[1] < lo[1] - margin)
            .count();
        let (mut vmax, mut ke) = (0.0f64, 0.0);
        for u in &parts.vel[..nf] {
            let s2 = u[0] * u[0] + u[1] * u[1];
            vmax = vmax.max(s2.sqrt());
            ke += 0.5 * parts.mass * s2;
        }
        self.final_state = FinalState {
            max_speed: vmax,
            kinetic_energy: ke,
            volume: b.initial_volume,
            surface_particles: parts.flag.iter().filter(|&&f| f == SurfaceFlag::Surface).count(),
            escaped,
        };
        self.viscosity = viscosity_range(&b.solver);
        self.simulated_time_s = t;
        self.wall_time_s = wall;
        self.stages = b.solver.times.clone();
        match failure {
            None => self.status = "ok".into(),
            Some(r) => {
                self.status = "failed".into();
                self.reason = Some(r);
            }
        }
    }
}

/// The run's effective-viscosity range; a Newtonian fluid's is its μ.
fn viscosity_range(solver: &crate::isph::Solver) -> crate::output::summary::ViscosityRange {
    let c = &solver.cfg;
    let st = &solver.rheology;
    let law = format!("{:?}", c.rheology).split([' ', '{']).next().unwrap_or_default().to_string();
    let (min, max, mean) =
        if st.mu_samples == 0 { (c.mu, c.mu, c.mu) } else { (st.mu_min, st.mu_max, st.mu_sum / st.mu_samples as f64) };
    crate::output::summary::ViscosityRange {
        law,
        min,
        max,
        mean,
        strain_rate_evaluations: st.strain_rate_evaluations,
        implicit_solves: st.implicit_solves,
        implicit_iterations_mean: st.implicit_iterations as f64 / st.implicit_solves.max(1) as f64,
    }
}
