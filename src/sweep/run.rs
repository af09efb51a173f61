//! Running a sweep: every case in its own folder, in parallel, restartable and shardable;
//! merging shards with [`collect`].

use super::objective::{evaluate_all, nan_stats, Metric, ObjectiveSpec};
use super::plan::SweepPlan;
use super::table::{self, CaseRow};
use crate::sim::{self, RunOptions};
use anyhow::{anyhow, bail, Context};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// Set from outside (Python's KeyboardInterrupt) to end a sweep or tune early: the running
/// cases stop at the end of their current step with `status: "interrupted"` (so a later
/// sweep reruns them) and no further case starts. See [`sim::RunOptions::stop`].
pub type Stop = Option<Arc<AtomicBool>>;

/// Whether `stop` has been set.
pub fn stopped(stop: &Stop) -> bool {
    stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed))
}

/// What a sweep did.
#[derive(Clone, Debug)]
pub struct SweepReport {
    /// Parameter paths (column order).
    pub params: Vec<String>,
    /// This shard's rows, by case index.
    pub rows: Vec<CaseRow>,
    /// Case indices run now (new, or unfinished by an earlier attempt).
    pub ran: Vec<usize>,
    /// Case indices whose finished folder was reused.
    pub reused: Vec<usize>,
    /// Size of the full, unsharded case list.
    pub total_cases: usize,
    pub metric: Metric,
    /// Best row (index into `rows`), if any row is `ok` with a finite metric.
    pub best: Option<usize>,
    /// `out/sweep.csv`.
    pub csv: PathBuf,
    pub plots: Vec<PathBuf>,
}

/// `out/plan.json`: what a sweep folder was made from, so restarts and [`collect`] can check
/// that folders belong together.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SweepMeta {
    pub plan: PathBuf,
    pub params: Vec<String>,
    /// Grid values per parameter when the cases are a full grid.
    pub grid: Option<Vec<Vec<f64>>>,
    pub metric: Metric,
    /// The full case list.
    pub cases: Vec<Vec<f64>>,
    pub objectives: Vec<ObjectiveSpec>,
}

impl SweepMeta {
    fn same_cases(&self, o: &SweepMeta) -> bool {
        self.params == o.params && self.cases == o.cases
    }
}

/// Parses `K/N` (1 ≤ K ≤ N) into `(K, N)`.
pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let e = || anyhow!("--shard `{s}`: expected K/N with 1 ≤ K ≤ N");
    let (k, n) = s.split_once('/').ok_or_else(e)?;
    let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| e())?, n.trim().parse().map_err(|_| e())?);
    if k == 0 || k > n {
        return Err(e());
    }
    Ok((k, n))
}

/// True when a run folder holds a `summary.json` whose status is finished (`ok`/`failed`),
/// written by this version of slidewave for a scene whose hash (file text and overrides) is
/// `scene_hash`. A case whose scene file or fixed `set` values changed since is not finished.
pub fn finished(dir: &Path, scene_hash: &str) -> bool {
    let Some(v) = summary_json(dir) else { return false };
    let field = |k: &str| v.get(k).and_then(|x| x.as_str());
    matches!(field("status"), Some("ok" | "failed"))
        && field("scene_hash") == Some(scene_hash)
        && field("code_version") == Some(crate::output::code_version().as_str())
}

fn summary_json(dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Status, wall time, simulated time reached and reason of a run folder's `summary.json`.
fn read_summary(dir: &Path) -> Option<(String, f64, f64, String)> {
    let v = summary_json(dir)?;
    let status = v.get("status")?.as_str()?.to_string();
    let num = |k: &str| v.get(k).and_then(|w| w.as_f64()).unwrap_or(f64::NAN);
    let reason = v.get("reason").and_then(|r| r.as_str()).unwrap_or("").to_string();
    Some((status, num("wall_time_s"), num("simulated_time_s"), reason))
}

/// Rebuilds a finished run's row from its files.
pub fn row_from_dir(dir: &Path, case: usize, values: &[f64], objs: &[ObjectiveSpec]) -> CaseRow {
    let (status, wall_time_s, _, reason) = read_summary(dir).unwrap_or((
        "error".into(),
        f64::NAN,
        f64::NAN,
        format!("no readable {}/summary.json", dir.display()),
    ));
    let stats = evaluate_all(objs, dir).unwrap_or_else(|_| nan_stats());
    CaseRow { case, values: values.to_vec(), status, wall_time_s, stats, reason }
}

/// A row for a case that did not run or did not finish: NaN statistics.
pub fn unscored_row(case: usize, values: &[f64], status: &str, reason: String) -> CaseRow {
    CaseRow {
        case,
        values: values.to_vec(),
        status: status.into(),
        wall_time_s: f64::NAN,
        stats: nan_stats(),
        reason: reason.replace(['\n', '\r'], " | "),
    }
}

/// Sets `stop` once `limit` seconds have passed, unless the returned guard is dropped first
/// (the case ended). The run sees the flag at the end of its current step.
struct Timer {
    done: Option<std::sync::mpsc::Sender<()>>,
    fired: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Timer {
    /// Sets `stop` after `limit` seconds (and `fired`), or at once when `external` is set.
    fn start(limit: f64, external: Stop, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) -> Timer {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let fired = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let f = fired.clone();
        let thread = std::thread::spawn(move || {
            let t0 = std::time::Instant::now();
            loop {
                let left = limit - t0.elapsed().as_secs_f64();
                if left <= 0.0 {
                    f.store(true, Ordering::SeqCst);
                    stop.store(true, Ordering::SeqCst);
                    return;
                }
                if stopped(&external) {
                    stop.store(true, Ordering::SeqCst);
                    return;
                }
                // A message or a hang-up (the guard dropped) means the case ended in time.
                match rx.recv_timeout(std::time::Duration::from_secs_f64(left.min(0.05))) {
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                    _ => return,
                }
            }
        });
        Timer { done: Some(tx), fired, thread: Some(thread) }
    }
}

impl Drop for Timer {
    fn drop(&mut self) {
        drop(self.done.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Runs one case from scratch in `dir` (the folder is emptied first) and returns its row.
/// A case whose scene fails validation is `refused` (nothing is written but `case.json`); a
/// run still going after the plan's `case_timeout` is stopped at the end of its step and
/// recorded as `timeout` (its `summary.json` says `interrupted`, so a restart reruns it); a
/// run that cannot start gets `error` and no `summary.json`, so it is rerun later.
pub fn run_case(plan: &SweepPlan, dir: &Path, case: usize, values: &[f64]) -> CaseRow {
    run_case_until(plan, dir, case, values, &None)
}

/// [`run_case`] that also ends early, with status `interrupted`, once `stop` is set.
pub fn run_case_until(plan: &SweepPlan, dir: &Path, case: usize, values: &[f64], stop: &Stop) -> CaseRow {
    let mut refused: Option<String> = None;
    let mut timed_out = false;
    let mut go = || -> anyhow::Result<()> {
        if dir.exists() {
            std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        std::fs::create_dir_all(dir)?;
        let params: BTreeMap<&str, f64> = plan.params.iter().zip(values).map(|(p, v)| (p.path.as_str(), *v)).collect();
        let info = serde_json::json!({ "case": case, "params": params, "overrides": plan.case_overrides(values) });
        std::fs::write(dir.join("case.json"), serde_json::to_string_pretty(&info)?)?;
        let loaded = match plan.load_case(values) {
            Ok(l) => l,
            Err(e) => {
                refused = Some(format!("{e:#}"));
                return Ok(());
            }
        };
        let mut opts = RunOptions { stop: stop.clone(), ..RunOptions::new(dir.to_path_buf(), true) };
        let timer = plan.case_timeout.map(|limit| {
            let own = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            opts.stop = Some(own.clone());
            Timer::start(limit, stop.clone(), own)
        });
        let result = sim::run(&loaded, &opts);
        timed_out = timer.as_ref().is_some_and(|t| t.fired.load(Ordering::SeqCst));
        drop(timer);
        result?;
        Ok(())
    };
    let outcome = go();
    if let Some(reason) = refused {
        return unscored_row(case, values, "refused", reason);
    }
    match outcome {
        Ok(()) => {
            let mut row = row_from_dir(dir, case, values, &plan.objectives);
            if timed_out && row.status == "interrupted" {
                let t = read_summary(dir).map_or(f64::NAN, |s| s.2);
                row.status = "timeout".into();
                row.reason = format!(
                    "stopped after the case time limit of {} s of wall time, at t = {t} s",
                    plan.case_timeout.unwrap_or(f64::NAN)
                );
                // A partial run is not scored: its series end early.
                row.stats = nan_stats();
            }
            row
        }
        Err(e) => {
            eprintln!("{}: {e:#}", dir.display());
            unscored_row(case, values, "error", format!("{e:#}"))
        }
    }
}

/// Runs the plan's cases (those of shard `K/N` when given: case index % N == K − 1) into
/// `out/case_XXXX/` with `jobs` worker threads, each giving its simulations a rayon pool of
/// max(1, ncpus / jobs) threads (ncpus: `RAYON_NUM_THREADS`, else the CPUs available).
/// Finished cases (see [`finished`]: status `ok` or `failed`, same scene hash and version)
/// are not rerun unless `fresh`: their rows are rebuilt from their files; the others are
/// rerun from scratch. Writes `out/plan.json`, `out/sweep.csv` (this shard's rows), prints
/// the ranking (unless `quiet`) and draws `out/plots/`. The whole plan is validated, and
/// every case's scene loaded, before anything is written.
pub fn run_sweep(
    plan_path: &Path,
    out: &Path,
    jobs: usize,
    shard: Option<(usize, usize)>,
    quiet: bool,
    fresh: bool,
) -> anyhow::Result<SweepReport> {
    run_sweep_until(plan_path, out, jobs, shard, quiet, fresh, &None)
}

/// [`run_sweep`] that ends early once `stop` is set (see [`Stop`]); `sweep.csv` then has the
/// rows of the cases that ran, the interrupted ones with status `interrupted`.
pub fn run_sweep_until(
    plan_path: &Path,
    out: &Path,
    jobs: usize,
    shard: Option<(usize, usize)>,
    quiet: bool,
    fresh: bool,
    stop: &Stop,
) -> anyhow::Result<SweepReport> {
    run_sweep_with(
        plan_path,
        out,
        &SweepOptions { jobs, shard, quiet, fresh, stop: stop.clone(), ..Default::default() },
    )
}

/// How to run a sweep (the flags of `slidewave sweep`).
#[derive(Clone, Debug, Default)]
pub struct SweepOptions {
    pub jobs: usize,
    pub shard: Option<(usize, usize)>,
    pub quiet: bool,
    pub fresh: bool,
    /// Overrides the plan's `case_timeout` (s).
    pub case_timeout: Option<f64>,
    pub limits: crate::scene::Limits,
    /// Set from outside (Python's KeyboardInterrupt): running cases end `interrupted`, and
    /// no new case starts.
    pub stop: Stop,
}

/// [`run_sweep`] with every option. A case whose scene is refused by validation is recorded
/// as `refused` (with the validation message as its reason) and the sweep goes on.
pub fn run_sweep_with(plan_path: &Path, out: &Path, o: &SweepOptions) -> anyhow::Result<SweepReport> {
    let (jobs, shard, quiet, fresh) = (o.jobs.max(1), o.shard, o.quiet, o.fresh);
    let mut plan = SweepPlan::load_with_limits(plan_path, o.limits)?;
    if let Some(t) = o.case_timeout {
        if !(t.is_finite() && t > 0.0) {
            bail!("--case-timeout must be a positive number of seconds (got {t})");
        }
        plan.case_timeout = Some(t);
    }
    let cases = plan.cases()?;
    // A refused case has no hash: it is never `finished`, and costs only its validation.
    let hashes: Vec<Option<String>> = cases.iter().map(|c| plan.load_case(c).ok().map(|l| l.hash)).collect();
    if let Some((k, n)) = shard {
        if k == 0 || k > n {
            bail!("shard {k}/{n}: need 1 ≤ K ≤ N");
        }
    }
    let meta = SweepMeta {
        plan: plan_path.to_path_buf(),
        params: plan.paths(),
        grid: (plan.samples.is_none()).then(|| plan.params.iter().filter_map(|p| p.grid.clone()).collect()),
        metric: plan.metric,
        cases: cases.clone(),
        objectives: plan.objectives.clone(),
    };
    let meta_path = out.join("plan.json");
    if let Ok(text) = std::fs::read_to_string(&meta_path) {
        let old: SweepMeta = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a sweep's plan.json", meta_path.display()))?;
        if !old.same_cases(&meta) {
            bail!("{} holds a sweep of another case list: use a fresh --out", out.display());
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    std::fs::write(&meta_path, serde_json::to_string_pretty(&meta)?)?;

    let mine: Vec<usize> = (0..cases.len()).filter(|i| shard.is_none_or(|(k, n)| i % n == k - 1)).collect();
    let dir_of = |i: usize| out.join(table::case_dir_name("case", i, cases.len()));
    let (reused, todo): (Vec<usize>, Vec<usize>) =
        mine.iter().partition(|&&i| !fresh && hashes[i].as_ref().is_some_and(|h| finished(&dir_of(i), h)));
    let mut rows: Vec<CaseRow> =
        reused.iter().map(|&i| row_from_dir(&dir_of(i), i, &cases[i], &plan.objectives)).collect();
    if !quiet {
        eprintln!(
            "sweep: {} cases{}; {} finished already, {} to run with {} job(s)",
            cases.len(),
            shard.map(|(k, n)| format!(", shard {k}/{n} has {}", mine.len())).unwrap_or_default(),
            reused.len(),
            todo.len(),
            jobs.max(1)
        );
    }
    rows.extend(run_parallel(&plan, &todo, &cases, jobs, quiet, &dir_of, &o.stop)?);
    rows.sort_by_key(|r| r.case);
    let csv = out.join("sweep.csv");
    table::write_csv(&csv, &meta.params, &rows)?;
    let (best, plots) = finish(out, &meta, &rows, quiet, |r| dir_of(r.case))?;
    Ok(SweepReport {
        params: meta.params,
        rows,
        ran: todo,
        reused,
        total_cases: cases.len(),
        metric: plan.metric,
        best,
        csv,
        plots,
    })
}

fn run_parallel(
    plan: &SweepPlan,
    todo: &[usize],
    cases: &[Vec<f64>],
    jobs: usize,
    quiet: bool,
    dir_of: &(dyn Fn(usize) -> PathBuf + Sync),
    stop: &Stop,
) -> anyhow::Result<Vec<CaseRow>> {
    let jobs = jobs.max(1).min(todo.len().max(1));
    let ncpu = std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let threads = (ncpu / jobs).max(1);
    let next = AtomicUsize::new(0);
    let done = Mutex::new(Vec::new());
    std::thread::scope(|s| -> anyhow::Result<()> {
        let mut handles = Vec::new();
        for _ in 0..jobs {
            handles.push(s.spawn(|| -> anyhow::Result<()> {
                // One pool per worker, reused by its cases: jobs × threads ≈ ncpus.
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
                loop {
                    if stopped(stop) {
                        return Ok(());
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = todo.get(k) else { return Ok(()) };
                    let row = pool.install(|| run_case_until(plan, &dir_of(i), i, &cases[i], stop));
                    if !quiet {
                        eprintln!(
                            "case {i}: {} · {} · {:.2} s · {} {:.5}",
                            plan.params
                                .iter()
                                .zip(&row.values)
                                .map(|(p, v)| format!("{}={v}", p.path))
                                .collect::<Vec<_>>()
                                .join(" "),
                            row.status,
                            row.wall_time_s,
                            plan.metric.name(),
                            plan.metric.value(&row.stats)
                        );
                    }
                    done.lock().unwrap().push(row);
                }
            }));
        }
        for h in handles {
            h.join().map_err(|_| anyhow!("a sweep worker panicked"))??;
        }
        Ok(())
    })?;
    Ok(done.into_inner().unwrap())
}

/// Ranking and plots shared by [`run_sweep`] and [`collect`].
fn finish(
    out: &Path,
    meta: &SweepMeta,
    rows: &[CaseRow],
    quiet: bool,
    dir_of: impl Fn(&CaseRow) -> PathBuf,
) -> anyhow::Result<(Option<usize>, Vec<PathBuf>)> {
    let order = table::rank(rows, meta.metric);
    let best =
        order.first().copied().filter(|&i| rows[i].status == "ok" && meta.metric.loss(&rows[i].stats).is_finite());
    if !quiet {
        print!("{}", table::format_ranking(&meta.params, rows, meta.metric, 20));
    }
    let mut objectives = meta.objectives.clone();
    for o in &mut objectives {
        if o.measured.t.is_empty() {
            let _ = o.load_data();
        }
    }
    let plots = table::draw_plots(
        &out.join("plots"),
        &meta.params,
        meta.grid.as_deref(),
        rows,
        meta.metric,
        &objectives,
        best.map(|i| (&rows[i], dir_of(&rows[i]))),
    )
    .unwrap_or_else(|e| {
        eprintln!("plots: {e:#}");
        vec![]
    });
    Ok((best, plots))
}

/// Merges shard folders (each made by [`run_sweep`] with `--shard`) into `out/sweep.csv`,
/// sorted by case index, then ranks and plots. The shards must have the same parameter
/// columns; a case present in several shards must agree (parameters, status, statistics).
/// Missing cases are reported, not an error.
pub fn collect(shard_dirs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    if shard_dirs.is_empty() {
        bail!("collect: no shard folders given");
    }
    let mut meta: Option<SweepMeta> = None;
    let mut paths: Option<Vec<String>> = None;
    let mut merged: BTreeMap<usize, (CaseRow, PathBuf)> = BTreeMap::new();
    for d in shard_dirs {
        let (p, rows) = table::read_csv(&d.join("sweep.csv"))?;
        match &paths {
            None => paths = Some(p),
            Some(first) => table::check_same_columns(first, &p, d)?,
        }
        if let Ok(text) = std::fs::read_to_string(d.join("plan.json")) {
            let m: SweepMeta = serde_json::from_str(&text).with_context(|| format!("{}/plan.json", d.display()))?;
            match &meta {
                Some(first) if !first.same_cases(&m) => {
                    bail!("{}: a sweep of another case list than the other shards", d.display())
                }
                Some(_) => {}
                None => meta = Some(m),
            }
        }
        for r in rows {
            let dir = d.join(table::case_dir_name("case", r.case, meta.as_ref().map_or(0, |m| m.cases.len())));
            if let Some((old, from)) = merged.get(&r.case) {
                if !old.agrees_with(&r) {
                    bail!("case {} differs between {} and {}", r.case, from.display(), d.display());
                }
                continue;
            }
            merged.insert(r.case, (r, dir));
        }
    }
    let paths = paths.unwrap_or_default();
    let meta = meta.unwrap_or(SweepMeta {
        plan: PathBuf::new(),
        params: paths.clone(),
        grid: None,
        metric: Metric::Rmse,
        cases: vec![],
        objectives: vec![],
    });
    std::fs::create_dir_all(out)?;
    let dirs: BTreeMap<usize, PathBuf> = merged.iter().map(|(k, (_, d))| (*k, d.clone())).collect();
    let rows: Vec<CaseRow> = merged.into_values().map(|(r, _)| r).collect();
    if rows.len() < meta.cases.len() {
        eprintln!("collect: {} of {} cases present", rows.len(), meta.cases.len());
    }
    table::write_csv(&out.join("sweep.csv"), &paths, &rows)?;
    std::fs::write(out.join("plan.json"), serde_json::to_string_pretty(&meta)?)?;
    finish(out, &meta, &rows, false, |r| dirs[&r.case].clone())?;
    Ok(())
}
