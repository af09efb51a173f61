//! Checkpoints: the whole state of a run, so that `slidewave run --resume RUN_DIR` continues it
//! and writes the same bytes an uninterrupted run would.
//!
//! A checkpoint holds the particles (every array), the Rapier world (`Bodies::snapshot`), the
//! solver's step count, its last acceleration maximum (the force limit of the next dt) and the
//! neighbour list's cell order (the next renumbering of the fluid follows it), the compatible
//! weights' λ (the next λ solve starts from it), the recorder's
//! schedule and each CSV series' length in bytes, the run statistics, and t.
//!
//! The AMG hierarchy is not saved: a checkpoint is taken only at the end of a step after
//! which the pressure solve builds a new hierarchy anyway (`Solver::at_fresh_preconditioner`;
//! it is kept for at most `solver.amg.reuse_steps` = 10 steps). A periodic checkpoint thus
//! waits up to 9 steps past its time, and so does a stop on request; the results do not depend
//! on whether, or how often, checkpoints are written.
//!
//! File: `RUN_DIR/checkpoint/latest.ckpt` (the one before: `previous.ckpt`), the bytes
//! `SLWCKPT\n`, the format version (u32, little endian), then the [`Checkpoint`] in postcard.
//! It is written to a temporary file, synced, and renamed, so a run killed at any moment
//! leaves a complete checkpoint. `checkpoint/log.csv` lists every checkpoint written.

use super::recorder::{Recorder, RecorderState};
use super::Built;
use crate::isph::StageTimes;
use crate::output::Summary;
use crate::particles::Particles;
use crate::scene::LoadedScene;
use anyhow::{anyhow, bail, Context};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Raised whenever the layout of [`Checkpoint`] changes.
pub const FORMAT_VERSION: u32 = 2;
const MAGIC: &[u8; 8] = b"SLWCKPT\n";

/// Everything a checkpoint file holds after its magic bytes and version.
#[derive(Serialize, Deserialize)]
pub struct Checkpoint {
    pub code_version: String,
    pub scene_hash: String,
    /// The scene file (absolute) and every override, `--dx` and `--end-time` included.
    pub scene_file: PathBuf,
    pub overrides: Vec<String>,
    pub checkpoint_every: Option<f64>,
    pub next_checkpoint: f64,
    pub t: f64,
    pub wall_time_s: f64,
    pub threads: usize,
    pub particles: Particles,
    pub solver_steps: usize,
    pub last_acc_max: f64,
    pub cell_order: Vec<u32>,
    /// The compatible weights' λ (`isph::compatible`), the next λ solve's first guess: its
    /// tolerance leaves a residual that depends on the guess (empty where it is not solved).
    pub lambda: Vec<[f64; 2]>,
    pub stage_times: StageTimes,
    pub bodies: Option<Vec<u8>>,
    pub recorder: RecorderState,
    /// `summary.json` as it stood (JSON, so that new summary fields need no new format).
    pub summary: String,
}

/// When the next periodic checkpoint is due.
#[derive(Clone, Copy, Debug)]
pub struct Schedule {
    pub every: Option<f64>,
    pub next: f64,
}

impl Schedule {
    pub fn new(every: Option<f64>) -> Self {
        Schedule { every, next: every.unwrap_or(f64::INFINITY) }
    }

    pub fn due(&self, t: f64) -> bool {
        self.every.is_some() && t + 1e-9 >= self.next
    }

    fn advance(&mut self, t: f64) {
        if let Some(s) = self.every {
            self.next = ((t / s + 1e-9).floor() + 1.0) * s;
        }
    }
}

pub fn dir_of(run_dir: &Path) -> PathBuf {
    run_dir.join("checkpoint")
}

/// What `write` reports, for the log.
pub struct Written {
    pub bytes: u64,
    pub seconds: f64,
}

/// Writes a checkpoint of the run at time t and advances the schedule.
#[allow(clippy::too_many_arguments)]
pub fn write(
    run_dir: &Path,
    loaded: &LoadedScene,
    b: &Built,
    rec: &Recorder,
    summary: &Summary,
    t: f64,
    wall_time_s: f64,
    sched: &mut Schedule,
) -> anyhow::Result<Written> {
    let t0 = std::time::Instant::now();
    sched.advance(t);
    let scene_file = std::fs::canonicalize(&loaded.path).unwrap_or_else(|_| loaded.path.clone());
    let ck = CheckpointRef {
        code_version: crate::output::code_version(),
        scene_hash: loaded.hash.clone(),
        scene_file,
        overrides: loaded.overrides.clone(),
        checkpoint_every: sched.every,
        next_checkpoint: sched.next,
        t,
        wall_time_s,
        threads: rayon::current_num_threads(),
        particles: &b.parts,
        solver_steps: b.solver.steps,
        last_acc_max: b.solver.last_acc_max,
        cell_order: b.solver.nl.cell_order(),
        lambda: b.solver.lambda(),
        stage_times: &b.solver.times,
        bodies: b.coupling.as_ref().map(|c| c.bodies.snapshot()),
        recorder: rec.state()?,
        summary: serde_json::to_string(summary).expect("summary serialises"),
    };
    let dir = dir_of(run_dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let (latest, previous, tmp) = (dir.join("latest.ckpt"), dir.join("previous.ckpt"), dir.join("latest.ckpt.tmp"));
    let err = |p: &Path| format!("cannot write checkpoint {}", p.display());
    {
        let f = std::fs::File::create(&tmp).with_context(|| err(&tmp))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        w.write_all(MAGIC).with_context(|| err(&tmp))?;
        w.write_all(&FORMAT_VERSION.to_le_bytes()).with_context(|| err(&tmp))?;
        postcard::to_io(&ck, &mut w).map_err(|e| anyhow!("{}: {e}", err(&tmp)))?;
        let f = w.into_inner().map_err(|e| anyhow!("{}: {e}", err(&tmp)))?;
        f.sync_all().with_context(|| err(&tmp))?;
    }
    if latest.exists() {
        std::fs::rename(&latest, &previous).with_context(|| err(&previous))?;
    }
    std::fs::rename(&tmp, &latest).with_context(|| err(&latest))?;
    // The renames are durable only once the directory is synced.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    let bytes = std::fs::metadata(&latest).map(|m| m.len()).unwrap_or(0);
    let seconds = t0.elapsed().as_secs_f64();
    let log = dir.join("log.csv");
    let new = !log.exists();
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(&log).with_context(|| err(&log))?;
    if new {
        writeln!(f, "t,steps,bytes,write_s").with_context(|| err(&log))?;
    }
    writeln!(f, "{t:.9},{},{bytes},{seconds:.4}", b.solver.steps).with_context(|| err(&log))?;
    Ok(Written { bytes, seconds })
}

/// [`Checkpoint`] by reference, so that writing copies nothing big.
#[derive(Serialize)]
struct CheckpointRef<'a> {
    code_version: String,
    scene_hash: String,
    scene_file: PathBuf,
    overrides: Vec<String>,
    checkpoint_every: Option<f64>,
    next_checkpoint: f64,
    t: f64,
    wall_time_s: f64,
    threads: usize,
    particles: &'a Particles,
    solver_steps: usize,
    last_acc_max: f64,
    cell_order: &'a [u32],
    lambda: &'a [[f64; 2]],
    stage_times: &'a StageTimes,
    bodies: Option<Vec<u8>>,
    recorder: RecorderState,
    summary: String,
}

/// Reads the latest checkpoint of a run directory (the one before, if the latest is missing
/// or unreadable), refusing another format version or slidewave version.
pub fn read(run_dir: &Path) -> anyhow::Result<Checkpoint> {
    let dir = dir_of(run_dir);
    let latest = dir.join("latest.ckpt");
    let previous = dir.join("previous.ckpt");
    if !latest.exists() && !previous.exists() {
        bail!(
            "{} has no checkpoint ({} not found): run with --checkpoint-every S first",
            run_dir.display(),
            latest.display()
        );
    }
    match read_file(&latest) {
        Ok(c) => Ok(c),
        Err(e) if previous.exists() => {
            eprintln!("warning: {e:#}; resuming from {}", previous.display());
            read_file(&previous)
        }
        Err(e) => Err(e),
    }
}

fn read_file(path: &Path) -> anyhow::Result<Checkpoint> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read checkpoint {}", path.display()))?;
    if bytes.len() < 12 || &bytes[..8] != MAGIC {
        bail!("{} is not a slidewave checkpoint", path.display());
    }
    let version = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    if version != FORMAT_VERSION {
        bail!(
            "{} has checkpoint format {version}; this slidewave reads format {FORMAT_VERSION}: rerun the scene",
            path.display()
        );
    }
    let ck: Checkpoint =
        postcard::from_bytes(&bytes[12..]).map_err(|e| anyhow!("{} is damaged: {e}", path.display()))?;
    let here = crate::output::code_version();
    if ck.code_version != here {
        bail!("{} was written by {}, this is {here}: rerun the scene", path.display(), ck.code_version);
    }
    Ok(ck)
}

/// The scene a checkpoint was written for, loaded again; refused if the scene file has
/// changed since.
pub fn scene_of(ck: &Checkpoint) -> anyhow::Result<LoadedScene> {
    let loaded = crate::scene::load_scene(&ck.scene_file, &ck.overrides, None, None)?;
    if loaded.hash != ck.scene_hash {
        bail!(
            "{}: the scene (or its overrides) differs from the one the checkpoint was written for (scene hash {} vs {}): a resumed run needs the same scene",
            ck.scene_file.display(),
            short(&loaded.hash),
            short(&ck.scene_hash)
        );
    }
    Ok(loaded)
}

fn short(h: &str) -> &str {
    &h[..h.len().min(12)]
}

/// What a resumed run starts from.
pub struct Resumed {
    pub rec: Recorder,
    pub summary: Summary,
    pub t: f64,
    pub wall_time_s: f64,
    pub schedule: Schedule,
}

/// Puts a checkpoint's state into a run built from its scene, and reopens the outputs.
pub fn restore(ck: Checkpoint, loaded: &LoadedScene, b: &mut Built, run_dir: &Path) -> anyhow::Result<Resumed> {
    if ck.scene_hash != loaded.hash {
        bail!(
            "the checkpoint in {} is of another scene (scene hash {} vs {})",
            run_dir.display(),
            short(&ck.scene_hash),
            short(&loaded.hash)
        );
    }
    let p = &ck.particles;
    if p.nf != b.parts.nf || p.n() != b.parts.n() || p.wall_owner != b.parts.wall_owner {
        bail!(
            "the checkpoint in {} has {} fluid and {} boundary particles, the scene builds {} and {}",
            run_dir.display(),
            p.nf,
            p.nw(),
            b.parts.nf,
            b.parts.nw()
        );
    }
    let threads = rayon::current_num_threads();
    if ck.threads != threads {
        eprintln!(
            "warning: the checkpoint was written with {} threads, this run has {threads}: the results may differ in the last bits",
            ck.threads
        );
    }
    b.parts = ck.particles;
    b.solver.steps = ck.solver_steps;
    b.solver.last_acc_max = ck.last_acc_max;
    b.solver.nl.restore_cell_order(&ck.cell_order);
    b.solver.restore_lambda(ck.lambda);
    b.solver.times = ck.stage_times;
    match (&mut b.coupling, &ck.bodies) {
        (Some(c), Some(bytes)) => c.restore(bytes).map_err(|e| anyhow!("{e}"))?,
        (None, None) => {}
        _ => bail!("the checkpoint in {} does not match the scene's bodies", run_dir.display()),
    }
    let summary: Summary = serde_json::from_str(&ck.summary).context("the checkpoint's run statistics")?;
    let rec = Recorder::resume(run_dir, loaded, b, &ck.recorder)?;
    Ok(Resumed {
        rec,
        summary,
        t: ck.t,
        wall_time_s: ck.wall_time_s,
        schedule: Schedule { every: ck.checkpoint_every, next: ck.next_checkpoint },
    })
}
