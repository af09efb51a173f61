//! Issue 13: a sweep records a case that fails, runs past its time limit, or is refused by
//! validation in `sweep.csv` (status and reason) and goes on; the ranking ignores such cases.
//! All on the dry slide (Rapier alone, ~0.1 s a run).

use slidewave::sim::{self, RunOptions};
use slidewave::sweep::{run_sweep, run_sweep_with, table, SweepOptions};
use std::path::{Path, PathBuf};

fn dry_slide() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/dry_slide.ron")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep_robust_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A plan over `params`, scored against a dry-slide run at the scene's own values.
fn plan(dir: &Path, set: &str, params: &str, extra: &str) -> PathBuf {
    let loaded = slidewave::scene::load_scene(&dry_slide(), &[], None, Some(1.0)).unwrap();
    let s = sim::run(&loaded, &RunOptions::new(dir.join("measured"), true)).unwrap();
    assert_eq!(s.status, "ok");
    let text = format!(
        r#"Plan(
    scene: "{scene}",
    set: {{ {set} }},
    params: [{params}],
    objective: Objective(data: "measured/bodies.csv", data_column: "x",
                         sim_file: "bodies.csv", sim_column: "x", metric: "rmse"),
    {extra}
)"#,
        scene = dry_slide().display()
    );
    let p = dir.join("plan.ron");
    std::fs::write(&p, text).unwrap();
    p
}

fn rows(out: &Path) -> Vec<table::CaseRow> {
    table::read_csv(&out.join("sweep.csv")).unwrap().1
}

/// A grid value that makes the case's scene invalid is recorded as `refused`, with the
/// validation message, and the other cases run and are ranked.
#[test]
fn refused_case_is_recorded_and_the_sweep_goes_on() {
    let dir = scratch("refused");
    let p = plan(&dir, r#""end_time": "1.0""#, r#"Param(path: "block.mass", values: [-5.0, 50.0])"#, "");
    let rep = run_sweep(&p, &dir.join("out"), 1, None, true, false).unwrap();
    let r = rows(&dir.join("out"));
    assert_eq!(r.len(), 2);
    assert_eq!(r[0].status, "refused", "{:?}", r[0]);
    assert!(r[0].reason.contains("block.mass") && r[0].reason.contains("must be positive"), "{}", r[0].reason);
    assert!(r[0].stats.rmse.is_nan(), "a refused case is not scored");
    assert!(!dir.join("out/case_0000/summary.json").exists(), "nothing ran");
    assert_eq!(r[1].status, "ok");
    assert_eq!(rep.best.map(|i| rep.rows[i].case), Some(1));
}

/// A case that fails physically (dt_min above dt_max: "time step fell below dt_min") is
/// recorded as `failed` with the run's own reason.
#[test]
fn failed_case_is_recorded_with_its_reason() {
    let dir = scratch("failed");
    let p = plan(&dir, r#""end_time": "1.0""#, r#"Param(path: "time.dt_min", values: [0.0, 1.0])"#, "");
    let rep = run_sweep(&p, &dir.join("out"), 2, None, true, false).unwrap();
    let r = rows(&dir.join("out"));
    assert_eq!((r[0].status.as_str(), r[1].status.as_str()), ("ok", "failed"), "{r:?}");
    assert!(r[1].reason.contains("dt_min"), "{}", r[1].reason);
    assert!(r[0].reason.is_empty());
    assert_eq!(rep.best.map(|i| rep.rows[i].case), Some(0));
    // The ranking puts the failed case last whatever its statistics.
    let order = table::rank(&rep.rows, rep.metric);
    assert_eq!(rep.rows[order[1]].status, "failed");
}

/// A case still running at the plan's `case_timeout` is stopped (RunOptions.stop from a
/// timer) and recorded as `timeout`; `--case-timeout` (SweepOptions) overrides the plan. The
/// long case would need about a minute; the sweep ends in seconds.
#[test]
fn case_past_its_time_limit_is_stopped_as_timeout() {
    let dir = scratch("timeout");
    // No fixed end_time: the parameter sets it (a fixed one would act as the flag, last).
    let p = plan(&dir, "", r#"Param(path: "end_time", values: [1.0, 1000.0])"#, "case_timeout: 30.0,");
    let t0 = std::time::Instant::now();
    let opts = SweepOptions { jobs: 1, quiet: true, case_timeout: Some(1.0), ..Default::default() };
    let rep = run_sweep_with(&p, &dir.join("out"), &opts).unwrap();
    let took = t0.elapsed().as_secs_f64();
    let r = rows(&dir.join("out"));
    assert_eq!(r[0].status, "ok", "{:?}", r[0]);
    assert_eq!(r[1].status, "timeout", "{:?}", r[1]);
    assert!(r[1].reason.contains("time limit of 1 s"), "{}", r[1].reason);
    assert!(r[1].stats.rmse.is_nan(), "a stopped case is not scored");
    assert!(took < 20.0, "the sweep took {took} s: the timeout did not stop the case");
    // The stopped run's files are complete: its summary says interrupted, so a restart reruns it.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out/case_0001/summary.json")).unwrap()).unwrap();
    assert_eq!(s["status"], "interrupted");
    assert_eq!(rep.best.map(|i| rep.rows[i].case), Some(0));
}

/// The CLI: `--case-timeout` on `slidewave sweep`, a plan `case_timeout` that is not positive
/// is refused before anything runs.
#[test]
fn cli_case_timeout_flag_and_bad_plan_timeout() {
    let dir = scratch("cli");
    let p = plan(&dir, "", r#"Param(path: "end_time", values: [0.5, 1000.0])"#, "");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_slidewave"))
        .args(["sweep", p.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap(), "--quiet"])
        .args(["--case-timeout", "1"])
        .output()
        .unwrap();
    let msg = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{msg}");
    let r = rows(&dir.join("out"));
    assert_eq!((r[0].status.as_str(), r[1].status.as_str()), ("ok", "timeout"));
    let bad = plan(&dir, "", r#"Param(path: "end_time", values: [0.5])"#, "case_timeout: -1.0,");
    let e = slidewave::sweep::run_sweep(&bad, &dir.join("bad"), 1, None, true, false).unwrap_err().to_string();
    assert!(e.contains("case_timeout"), "{e}");
}
