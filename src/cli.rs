//! Command-line interface (clap). Parses, calls the library, reports; no physics here.

use anyhow::{bail, Context};
use clap::{Args, Parser, Subcommand};
use slidewave::compare::{format_table, run_compare, CompareOptions, CompareRequest};
use slidewave::scene::{load_scene_with, Limits, DEFAULT_MAX_PARTICLES};
use slidewave::sim::{self, RunOptions};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "slidewave", version, about = "ISPH simulator of landslide-generated water waves")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Args, Clone)]
struct SceneArgs {
    /// Scene file (.ron).
    scene: PathBuf,
    /// Particle spacing (m): rescales the whole scene's resolution; h follows.
    #[arg(long)]
    dx: Option<f64>,
    /// Simulated end time (s).
    #[arg(long = "end-time")]
    end_time: Option<f64>,
    /// Override any scalar scene field by its dotted path, e.g. fluid.viscosity=1e-3 (null clears an optional field, e.g. modified.pressure_floor=null).
    #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
    set: Vec<String>,
    /// Refuse a scene whose estimated particle count (from its areas, lengths and dx, before
    /// sampling) exceeds N.
    #[arg(long = "max-particles", value_name = "N", default_value_t = slidewave::scene::DEFAULT_MAX_PARTICLES)]
    max_particles: u64,
}

impl SceneArgs {
    fn load(&self) -> Result<slidewave::scene::LoadedScene, slidewave::scene::SceneError> {
        let limits = slidewave::scene::Limits { max_particles: self.max_particles };
        load_scene_with(&self.scene, &self.set, self.dx, self.end_time, &limits)
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scene (or, with --resume, continue a run from its latest checkpoint).
    Run {
        /// Scene file (.ron).
        #[arg(required_unless_present = "resume")]
        scene: Option<PathBuf>,
        /// Particle spacing (m): rescales the whole scene's resolution; h follows.
        #[arg(long)]
        dx: Option<f64>,
        /// Simulated end time (s).
        #[arg(long = "end-time")]
        end_time: Option<f64>,
        /// Override any scalar scene field by its dotted path, e.g. fluid.viscosity=1e-3 (null clears an optional field, e.g. modified.pressure_floor=null).
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
        /// Output directory (default runs/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// No progress display.
        #[arg(long)]
        quiet: bool,
        /// Write a checkpoint into OUT/checkpoint/ every S simulated seconds.
        #[arg(long = "checkpoint-every", value_name = "S")]
        checkpoint_every: Option<f64>,
        /// Refuse a scene whose estimated particle count (from its areas, lengths and dx, before
        /// sampling) exceeds N.
        #[arg(long = "max-particles", value_name = "N", default_value_t = slidewave::scene::DEFAULT_MAX_PARTICLES)]
        max_particles: u64,
        /// Continue the run in RUN_DIR from its latest checkpoint (same scene, overrides and
        /// checkpoint interval as the run that wrote it).
        #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["scene", "dx", "end_time", "set", "out", "checkpoint_every"])]
        resume: Option<PathBuf>,
    },
    /// Validate a scene without running it; print the particle counts it would create.
    Check {
        #[command(flatten)]
        s: SceneArgs,
    },
    /// Compare simulated series with measured ones (r, MAE, RMSE, NSE, NRMSE).
    Compare {
        run_dir: PathBuf,
        /// Measured CSV file (repeat for several series).
        #[arg(long, required = true)]
        data: Vec<PathBuf>,
        /// Column of the measured file (one per --data).
        #[arg(long, required = true)]
        column: Vec<String>,
        /// Time column of the measured file (default: its first column).
        #[arg(long = "data-time-column")]
        data_time_column: Option<String>,
        /// Simulated file inside RUN_DIR (default gauges.csv).
        #[arg(long = "sim-file", default_value = "gauges.csv")]
        sim_file: PathBuf,
        /// Simulated column (one per --data).
        #[arg(long = "sim-column", required = true)]
        sim_column: Vec<String>,
        /// Multiply simulated time by K (dimensionless comparisons).
        #[arg(long = "time-scale", default_value_t = 1.0)]
        time_scale: f64,
        /// Multiply simulated values by K.
        #[arg(long = "value-scale", default_value_t = 1.0)]
        value_scale: f64,
        /// Add S to the (scaled) simulated time.
        #[arg(long = "time-shift", default_value_t = 0.0)]
        time_shift: f64,
        /// Also fit the best single time lag.
        #[arg(long = "fit-lag")]
        fit_lag: bool,
    },
    /// Draw the run's gauges, front, bodies and profiles into RUN_DIR/plots.
    Plot { run_dir: PathBuf },
    /// Run a parameter grid (or Latin-hypercube samples) of a plan; `sweep collect` merges shards.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        collect: Option<SweepCmd>,
        /// Plan file (.ron).
        plan: Option<PathBuf>,
        #[arg(long)]
        out: Option<PathBuf>,
        /// Cases run in parallel.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Run only shard K of N (e.g. 2/4), for cluster job arrays.
        #[arg(long)]
        shard: Option<String>,
        #[arg(long)]
        quiet: bool,
        /// Rerun every case, even those finished in OUT with the same scene and version
        /// (after rebuilding slidewave with other physics, say).
        #[arg(long)]
        fresh: bool,
        /// Stop a case after S seconds of wall time (status `timeout`); overrides the plan's
        /// `case_timeout`.
        #[arg(long = "case-timeout", value_name = "S")]
        case_timeout: Option<f64>,
        /// Refuse a case whose estimated particle count exceeds N (status `refused`).
        #[arg(long = "max-particles", value_name = "N", default_value_t = DEFAULT_MAX_PARTICLES)]
        max_particles: u64,
    },
    /// Time a scene at several resolutions (each run a child process); writes bench.csv/bench.md.
    Bench {
        /// Scene to time.
        #[arg(default_value = "scenes/bench_dam_break.ron")]
        scene: PathBuf,
        /// Particle spacings (m), comma-separated; default: the scene's own.
        #[arg(long, value_delimiter = ',')]
        dx: Vec<f64>,
        /// Runs per resolution; the median wall time is reported.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        #[arg(long = "end-time")]
        end_time: Option<f64>,
        #[arg(long, default_value = "runs/bench")]
        out: PathBuf,
        /// Refuse a resolution whose estimated particle count exceeds N.
        #[arg(long = "max-particles", value_name = "N", default_value_t = DEFAULT_MAX_PARTICLES)]
        max_particles: u64,
    },
    /// Calibrate a plan's parameters with bounded Nelder–Mead.
    Tune {
        plan: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        quiet: bool,
    },
}

#[derive(Subcommand)]
enum SweepCmd {
    /// Merge shard folders into OUT/sweep.csv.
    Collect {
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
}

/// Exit code of a run stopped by Ctrl-C or SIGTERM after writing its checkpoint (128 + SIGINT,
/// as shells report an interrupted command).
const EXIT_INTERRUPTED: i32 = 130;
/// Exit code when a second signal ends the run at once, without a checkpoint.
const EXIT_ABORTED: i32 = 131;

/// The first SIGINT or SIGTERM sets the flag (the run stops at the end of a step); a second one
/// exits at once.
fn stop_on_signals() -> anyhow::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGINT, SIGTERM] {
        // Registered first, so it sees the flag as the previous signal left it.
        signal_hook::flag::register_conditional_shutdown(sig, EXIT_ABORTED, std::sync::Arc::clone(&stop))
            .context("cannot install the signal handler")?;
        signal_hook::flag::register(sig, std::sync::Arc::clone(&stop)).context("cannot install the signal handler")?;
    }
    Ok(stop)
}

pub fn main() -> anyhow::Result<i32> {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return Ok(code);
        }
    };
    match cli.cmd {
        Cmd::Run { scene, dx, end_time, set, out, quiet, checkpoint_every, resume, max_particles } => {
            let (loaded, out_dir) = match (&resume, &scene) {
                (Some(dir), _) => {
                    let ck = sim::checkpoint::read(dir)?;
                    (sim::checkpoint::scene_of(&ck)?, dir.clone())
                }
                (None, Some(scene)) => {
                    let limits = slidewave::scene::Limits { max_particles };
                    let loaded = load_scene_with(scene, &set, dx, end_time, &limits)?;
                    let out_dir = out.unwrap_or_else(|| sim::default_out_dir(&loaded));
                    (loaded, out_dir)
                }
                (None, None) => bail!("slidewave run needs a SCENE file or --resume RUN_DIR"),
            };
            if let Some(s) = checkpoint_every {
                if !(s.is_finite() && s > 0.0) {
                    bail!("--checkpoint-every must be a positive number of seconds (got {s})");
                }
            }
            let mut opts = RunOptions::new(out_dir.clone(), quiet);
            opts.checkpoint_every = checkpoint_every;
            opts.resume = resume.is_some();
            opts.stop = Some(stop_on_signals()?);
            let summary = sim::run(&loaded, &opts)?;
            if !quiet {
                println!("wrote {}", out_dir.display());
            }
            Ok(match summary.status.as_str() {
                "ok" => 0,
                "interrupted" => EXIT_INTERRUPTED,
                _ => 1,
            })
        }
        Cmd::Check { s } => {
            let loaded = s.load()?;
            let b = sim::build(&loaded).with_context(|| format!("building {}", s.scene.display()))?;
            let sc = &loaded.scene;
            let e = &loaded.estimate;
            println!(
                "{}: ok · scheme {:?} · dx {} m · h {:.6} m · {} fluid, {} wall, {} body particles (estimated {:.0} before sampling, limit {}) · {} fluid particles added in gaps at faces · end time {} s",
                s.scene.display(),
                sc.scheme,
                sc.dx,
                sc.dx * sc.h_factor,
                b.counts.fluid,
                b.counts.wall,
                b.counts.body,
                e.total(),
                s.max_particles,
                b.counts.gap_filled,
                sc.end_time
            );
            for note in slidewave::boundary::lattice_top_notes(&sc.regions, sc.dx) {
                println!("  {note}");
            }
            Ok(0)
        }
        Cmd::Compare {
            run_dir,
            data,
            column,
            data_time_column,
            sim_file,
            sim_column,
            time_scale,
            value_scale,
            time_shift,
            fit_lag,
        } => {
            if column.len() != data.len() || sim_column.len() != data.len() {
                bail!(
                    "give one --column and one --sim-column per --data ({} --data, {} --column, {} --sim-column)",
                    data.len(),
                    column.len(),
                    sim_column.len()
                );
            }
            let reqs: Vec<CompareRequest> = data
                .iter()
                .zip(&column)
                .zip(&sim_column)
                .map(|((d, c), sc)| CompareRequest {
                    data: d.clone(),
                    column: c.clone(),
                    data_time_column: data_time_column.clone(),
                    sim_file: sim_file.clone(),
                    sim_column: sc.clone(),
                    sim_time_column: None,
                })
                .collect();
            let opts = CompareOptions { time_scale, value_scale, time_shift, fit_lag };
            let entries = run_compare(&run_dir, &reqs, &opts)?;
            print!("{}", format_table(&entries));
            println!("wrote {}", run_dir.join("compare.json").display());
            Ok(0)
        }
        Cmd::Sweep { collect: Some(SweepCmd::Collect { shards, out }), .. } => {
            slidewave::sweep::collect(&shards, &out)?;
            println!("wrote {}", out.join("sweep.csv").display());
            Ok(0)
        }
        Cmd::Sweep { collect: None, plan, out, jobs, shard, quiet, fresh, case_timeout, max_particles } => {
            let Some(plan) = plan else { bail!("slidewave sweep needs a PLAN file (or `sweep collect`)") };
            let Some(out) = out else { bail!("slidewave sweep needs --out DIR") };
            let shard = shard.as_deref().map(slidewave::sweep::parse_shard).transpose()?;
            let opts = slidewave::sweep::SweepOptions {
                jobs: jobs.max(1),
                shard,
                quiet,
                fresh,
                case_timeout,
                limits: Limits { max_particles },
                // Ctrl-C ends the running cases as `interrupted` and starts no new one.
                stop: Some(stop_on_signals()?),
            };
            let rep = slidewave::sweep::run_sweep_with(&plan, &out, &opts)?;
            Ok(if rep.rows.iter().any(|r| r.status == "error") { 1 } else { 0 })
        }
        Cmd::Bench { scene, dx, repeat, end_time, out, max_particles } => {
            let limits = Limits { max_particles };
            let dx = if dx.is_empty() { vec![load_scene_with(&scene, &[], None, None, &limits)?.scene.dx] } else { dx };
            // Every resolution is checked before the first is timed.
            for &d in &dx {
                load_scene_with(&scene, &[], Some(d), end_time, &limits)?;
            }
            crate::bench::run(&crate::bench::BenchArgs { scene, dx, repeat, out, end_time, max_particles })?;
            Ok(0)
        }
        Cmd::Tune { plan, out, quiet } => {
            slidewave::sweep::tune(&plan, &out, quiet)?;
            println!("wrote {}", out.join("best.json").display());
            Ok(0)
        }
        Cmd::Plot { run_dir } => {
            let files = slidewave::plot::plot_run(&run_dir)?;
            for f in &files {
                println!("{}", f.display());
            }
            Ok(0)
        }
    }
}
