//! `slidewave bench`: whole-process timings of a scene at several resolutions. Each run is a
//! child process, so wall time includes start-up and peak memory is the run's own.

use anyhow::{bail, Context};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

pub struct BenchArgs {
    pub scene: PathBuf,
    pub dx: Vec<f64>,
    pub repeat: usize,
    pub out: PathBuf,
    pub end_time: Option<f64>,
    pub max_particles: u64,
}

struct Row {
    dx: f64,
    particles: u64,
    steps: u64,
    iters: f64,
    wall: f64,
    mem: f64,
    stages: String,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("cannot find the slidewave executable")?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_else(|_| "all".into());
    let mut rows = vec![];
    for &dx in &a.dx {
        let dir = a.out.join(format!("dx_{dx}"));
        let mut walls = vec![];
        for _ in 0..a.repeat.max(1) {
            let mut cmd = Command::new(&exe);
            cmd.arg("run").arg(&a.scene).arg("--dx").arg(dx.to_string()).arg("--out").arg(&dir).arg("--quiet");
            cmd.arg("--max-particles").arg(a.max_particles.to_string());
            if let Some(t) = a.end_time {
                cmd.arg("--end-time").arg(t.to_string());
            }
            let t0 = Instant::now();
            let st = cmd.status().context("cannot start the run")?;
            walls.push(t0.elapsed().as_secs_f64());
            if !st.success() {
                bail!("run at dx = {dx} failed: see {}", dir.join("summary.json").display());
            }
        }
        rows.push(read_row(&dir, dx, median(walls))?);
        let r = rows.last().unwrap();
        eprintln!("dx {dx}: {} particles, {} steps, {:.2} s", r.particles, r.steps, r.wall);
    }
    let mut table = format!(
        "scene {} · threads {threads} · median of {} whole-process runs\n\n| dx (m) | particles | steps | PPE iterations/step | wall (s) | s/step | peak memory (MiB) |\n|---|---|---|---|---|---|---|\n",
        a.scene.display(),
        a.repeat.max(1)
    );
    let mut csv = String::from("dx,particles,steps,ppe_iterations_per_step,wall_s,s_per_step,peak_memory_mib,stages\n");
    for r in &rows {
        table.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.2} | {:.2e} | {:.0} |\n",
            r.dx,
            r.particles,
            r.steps,
            r.iters,
            r.wall,
            r.wall / r.steps as f64,
            r.mem
        ));
        csv.push_str(&format!(
            "{},{},{},{:.3},{:.3},{:.4e},{:.1},\"{}\"\n",
            r.dx,
            r.particles,
            r.steps,
            r.iters,
            r.wall,
            r.wall / r.steps as f64,
            r.mem,
            r.stages
        ));
    }
    print!("{table}");
    std::fs::write(a.out.join("bench.csv"), csv)?;
    std::fs::write(a.out.join("bench.md"), table)?;
    println!("\nwrote {}", a.out.join("bench.csv").display());
    Ok(())
}

fn read_row(dir: &Path, dx: f64, wall: f64) -> anyhow::Result<Row> {
    let p = dir.join("summary.json");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?)?;
    let c = &j["particles"];
    let stages = j["stages"]
        .as_object()
        .map(|m| m.iter().map(|(k, v)| format!("{k}={:.2}", v.as_f64().unwrap_or(0.0))).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    Ok(Row {
        dx,
        particles: c["fluid"].as_u64().unwrap_or(0) + c["wall"].as_u64().unwrap_or(0) + c["body"].as_u64().unwrap_or(0),
        steps: j["steps"].as_u64().unwrap_or(0),
        iters: j["ppe"]["iterations_mean"].as_f64().unwrap_or(0.0),
        wall,
        mem: j["peak_memory_mib"].as_f64().unwrap_or(f64::NAN),
        stages,
    })
}
