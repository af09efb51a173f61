//! The time loop: builds particles and bodies from a scene, steps the solver, samples the
//! probes and writes the output. This is the only module that knows all the others.

mod build;
pub mod checkpoint;
mod coupling;
mod recorder;

pub use build::{build, BuildError, Built};
pub use coupling::RapierCoupling;

use crate::isph::{Coupling, NoBodies};
use crate::output::Summary;
use crate::scene::LoadedScene;
use indicatif::{ProgressBar, ProgressStyle};
use recorder::Recorder;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a caller sees of a run in progress (the progress bar, or a Python callback).
#[derive(Clone, Copy, Debug, Default)]
pub struct Progress {
    /// Simulated time reached and the scene's end time (s).
    pub t: f64,
    pub end_time: f64,
    pub steps: usize,
    pub particles: usize,
    /// Wall-clock seconds since the time loop started.
    pub wall_s: f64,
    /// The last step's dt (s).
    pub dt: f64,
}

/// Called at most every 0.25 s of wall time, and once at the end.
pub type ProgressFn = std::sync::Arc<dyn Fn(&Progress) + Send + Sync>;

/// How to run a scene.
#[derive(Clone, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub quiet: bool,
    /// Set from outside (a signal handler, Python's KeyboardInterrupt, a sweep's time limit):
    /// the run stops at the end of the current step with `status: "interrupted"`.
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    pub progress: Option<ProgressFn>,
    /// Write a checkpoint every this many simulated seconds (`checkpoint`).
    pub checkpoint_every: Option<f64>,
    /// Continue from the latest checkpoint in `out_dir` instead of starting at t = 0.
    pub resume: bool,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("out_dir", &self.out_dir)
            .field("quiet", &self.quiet)
            .field("stop", &self.stop)
            .field("progress", &self.progress.as_ref().map(|_| "callback"))
            .field("checkpoint_every", &self.checkpoint_every)
            .field("resume", &self.resume)
            .finish()
    }
}

impl RunOptions {
    /// Options that write into `out_dir`, with or without the progress bar.
    pub fn new(out_dir: impl Into<PathBuf>, quiet: bool) -> Self {
        RunOptions { out_dir: out_dir.into(), quiet, ..Default::default() }
    }

    fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
    }
}

/// Runs a loaded scene to its end time, writing into `opts.out_dir`. A run that fails
/// physically still returns Ok with `status: "failed"` in its summary; Err means the run could
/// not start or its files could not be written.
pub fn run(loaded: &LoadedScene, opts: &RunOptions) -> anyhow::Result<Summary> {
    let scene = &loaded.scene;
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| anyhow::anyhow!("cannot create output directory {}: {e}", opts.out_dir.display()))?;
    let mut b = build(loaded)?;
    if !opts.quiet && !opts.resume {
        for note in crate::boundary::lattice_top_notes(&scene.regions, scene.dx) {
            eprintln!("note: {note}");
        }
    }
    let (mut summary, mut rec, mut t, wall0, mut sched) = if opts.resume {
        let ck = checkpoint::read(&opts.out_dir)?;
        let r = checkpoint::restore(ck, loaded, &mut b, &opts.out_dir)?;
        (r.summary, r.rec, r.t, r.wall_time_s, r.schedule)
    } else {
        let mut rec = Recorder::new(&opts.out_dir, loaded, &b)?;
        rec.sample(0.0, &b, true)?;
        let e0 = {
            let Built { parts, solver, coupling, .. } = &mut b;
            match coupling {
                Some(c) => solver.energy_state(parts, c as &dyn Coupling),
                None => solver.energy_state(parts, &NoBodies),
            }
        };
        rec.energy(0.0, &e0, 0.0)?;
        let mut summary = b.summary_header(loaded);
        summary.energy = crate::isph::EnergyTotals::start(&e0);
        (summary, rec, 0.0, 0.0, checkpoint::Schedule::new(opts.checkpoint_every))
    };
    let start = Instant::now();
    let floor = crate::isph::energy::potential_floor(&b.parts, &b.solver.cfg);
    let bar = progress_bar(opts.quiet);
    let end = scene.end_time;
    let mut ppe_iters = 0usize;
    let mut last_msg = Instant::now();
    let mut interrupted = false;
    let result = loop {
        if t >= end - 1e-12 {
            break Ok(());
        }
        // A stop waits for a step after which nothing unsaved carries over (`checkpoint`).
        if opts.stop_requested() && b.solver.at_fresh_preconditioner() {
            interrupted = true;
            break Ok(());
        }
        let step = {
            let Built { parts, solver, coupling, .. } = &mut b;
            match coupling {
                Some(c) => solver.step(parts, c as &mut dyn Coupling, t),
                None => solver.step(parts, &mut NoBodies, t),
            }
        };
        match step {
            Ok(rep) => {
                // A step whose state has come apart is failed like one that could not finish:
                // nothing of it is written.
                let g = b.solver.cfg.gravity;
                if let Some(what) = crate::isph::energy::runaway(&summary.energy, &b.solver.energy, &b.parts, g, floor)
                {
                    break Err(crate::isph::StepError::BlowUp { t: t + rep.dt, what });
                }
                t += rep.dt;
                ppe_iters += rep.ppe.iterations;
                summary.record_step(&rep, t);
                summary.energy.add(&b.solver.energy, t);
                rec.energy(t, &b.solver.energy, rep.dt)?;
                rec.sample(t, &b, false)?;
                if sched.due(t) && t < end - 1e-12 && b.solver.at_fresh_preconditioner() {
                    let wall = wall0 + start.elapsed().as_secs_f64();
                    checkpoint::write(&opts.out_dir, loaded, &b, &rec, &summary, t, wall, &mut sched)?;
                }
                if last_msg.elapsed().as_secs_f64() > 0.25 {
                    last_msg = Instant::now();
                    let wall = start.elapsed().as_secs_f64();
                    if let Some(cb) = &opts.progress {
                        cb(&Progress {
                            t,
                            end_time: end,
                            steps: b.solver.steps,
                            particles: b.parts.n(),
                            wall_s: wall,
                            dt: rep.dt,
                        });
                    }
                    bar.set_position((t / end * 1000.0) as u64);
                    bar.set_message(format!(
                        "t = {t:.3}/{end} s · {} particles · {:.0} steps/s · dt {:.2e} ({}) · PPE {:.0} it",
                        b.parts.n(),
                        b.solver.steps as f64 / wall,
                        rep.dt,
                        rep.dt_limit,
                        ppe_iters as f64 / b.solver.steps.max(1) as f64
                    ));
                }
            }
            Err(e) => break Err(e),
        }
    };
    bar.finish_and_clear();
    // Only a finished run samples its last state: a failed step has left it half done, and
    // an interrupted run goes on from here when resumed, writing the rows an uninterrupted
    // run writes.
    if result.is_ok() && !interrupted {
        rec.sample(t, &b, true)?;
    }
    if interrupted {
        let wall = wall0 + start.elapsed().as_secs_f64();
        checkpoint::write(&opts.out_dir, loaded, &b, &rec, &summary, t, wall, &mut sched)?;
    }
    summary.finish(&b, t, wall0 + start.elapsed().as_secs_f64(), result.as_ref().err().map(|e| e.to_string()));
    if interrupted {
        summary.status = "interrupted".into();
        summary.reason = Some(format!("stopped on request at t = {t:.6} s"));
    }
    if let Some(cb) = &opts.progress {
        let wall = start.elapsed().as_secs_f64();
        cb(&Progress { t, end_time: end, steps: b.solver.steps, particles: b.parts.n(), wall_s: wall, dt: 0.0 });
    }
    summary.outputs = rec.outputs();
    summary.peak_memory_mib = crate::output::summary::peak_memory_mib();
    summary.write(&opts.out_dir.join("summary.json"))?;
    if !opts.quiet {
        eprintln!(
            "{}: {} after {} steps, t = {:.4} s, wall {:.1} s{}",
            scene.name,
            summary.status,
            summary.steps,
            t,
            summary.wall_time_s,
            summary.reason.as_ref().map(|r| format!("\n  reason: {r}")).unwrap_or_default()
        );
    }
    Ok(summary)
}

fn progress_bar(quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {percent:>3}% ETA {eta} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Default output directory of a scene: `runs/<scene name>`.
pub fn default_out_dir(loaded: &LoadedScene) -> PathBuf {
    Path::new("runs").join(&loaded.scene.name)
}

pub use build::solver_config;
