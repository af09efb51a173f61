//! The time loop: builds particles and bodies from a scene, steps the solver, samples the
//! probes and writes the output. This is the only module that knows all the others.

mod build;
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

/// How to run a scene.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub quiet: bool,
}

/// Runs a loaded scene to its end time, writing into `opts.out_dir`. A run that fails
/// physically still returns Ok with `status: "failed"` in its summary; Err means the run could
/// not start or its files could not be written.
pub fn run(loaded: &LoadedScene, opts: &RunOptions) -> anyhow::Result<Summary> {
    let scene = &loaded.scene;
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| anyhow::anyhow!("cannot create output directory {}: {e}", opts.out_dir.display()))?;
    let mut b = build(loaded)?;
    let mut summary = b.summary_header(loaded);
    let mut rec = Recorder::new(&opts.out_dir, loaded, &b)?;
    let start = Instant::now();
    let bar = progress_bar(opts.quiet);
    let mut t = 0.0;
    rec.sample(t, &b, true)?;
    let end = scene.end_time;
    let mut ppe_iters = 0usize;
    let mut last_msg = Instant::now();
    let result = loop {
        if t >= end - 1e-12 {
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
                t += rep.dt;
                ppe_iters += rep.ppe.iterations;
                summary.record_step(&rep, t);
                rec.sample(t, &b, false)?;
                if last_msg.elapsed().as_secs_f64() > 0.25 {
                    last_msg = Instant::now();
                    let wall = start.elapsed().as_secs_f64();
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
    rec.sample(t, &b, true)?;
    summary.finish(&b, t, start.elapsed().as_secs_f64(), result.as_ref().err().map(|e| e.to_string()));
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
