//! Issue 6: tuning block mass and friction. Sweeps, shards, restarts, plan validation and the
//! Nelder–Mead `tune`, all on the dry slide (Rapier alone, ~0.1 s a run), so CI can afford
//! them on two cores.

use slidewave::scene::load_scene;
use slidewave::sim::{self, RunOptions};
use slidewave::sweep::{collect, run_sweep, table, tune, Metric};
use std::path::{Path, PathBuf};

fn dry_slide() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/dry_slide.ron")
}

/// A fresh scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sweep_{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The "measurement": a dry-slide run at μ = 0.25, in `dir/measured/`.
fn measure(dir: &Path) -> PathBuf {
    let loaded = load_scene(&dry_slide(), &["block.friction=0.25".into()], None, None).unwrap();
    let out = dir.join("measured");
    let s = sim::run(&loaded, &RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok");
    out.join("bodies.csv")
}

/// Writes a plan file into `dir` whose objective is the measured block x(t).
fn plan(dir: &Path, name: &str, params: &str, extra: &str) -> PathBuf {
    let text = format!(
        r#"Plan(
    scene: "{scene}",
    set: {{ "end_time": "1.0" }},
    params: [{params}],
    objective: Objective(data: "measured/bodies.csv", data_column: "x",
                         sim_file: "bodies.csv", sim_column: "x", metric: "rmse"),
    {extra}
)"#,
        scene = dry_slide().display()
    );
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const GRID: &str = r#"Param(path: "block.friction", values: [0.15, 0.25, 0.35]),
                      Param(path: "block.mass", range: (50.0, 100.0), steps: 2)"#;

fn case_dirs(out: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(out)
        .map(|r| r.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect())
        .unwrap_or_default();
    v.retain(|n| n.starts_with("case_") || n.starts_with("eval_"));
    v.sort();
    v
}

/// `tune` from μ = 0.1 recovers the measurement's μ = 0.25 within 2 %.
#[test]
fn tune_recovers_dry_slide_friction() {
    let dir = scratch("tune");
    measure(&dir);
    let p = plan(
        &dir,
        "tune_plan.ron",
        // Bounds chosen so that no simplex vertex lands on 0.25 by arithmetic luck.
        r#"Param(path: "block.friction", range: (0.02, 0.47))"#,
        r#"start: { "block.friction": 0.1 }, max_evals: 40,"#,
    );
    let out = dir.join("tune");
    let rep = tune(&p, &out, true).unwrap();
    let mu = rep.best.values[0];
    eprintln!(
        "tune: μ = {mu:.6} after {} evaluations (converged {}), rmse {:.3e} m",
        rep.rows.len(),
        rep.converged,
        rep.value
    );
    assert!((mu - 0.25).abs() / 0.25 < 0.02, "recovered μ = {mu}");
    assert!(rep.rows.len() <= 40);
    let best: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("best.json")).unwrap()).unwrap();
    assert_eq!(best["params"]["block.friction"].as_f64(), Some(mu));
    assert_eq!(best["metric"], "rmse");
    for k in ["r", "mae", "rmse", "nse", "nrmse", "value"] {
        assert!(best.get(k).is_some(), "best.json lacks {k}");
    }
    let (paths, rows) = table::read_csv(&out.join("tune.csv")).unwrap();
    assert_eq!(paths, ["block.friction"]);
    assert_eq!(rows.len(), rep.rows.len());
    assert!(out.join("eval_0000/summary.json").is_file());
    assert!(out.join("plots/best_x.png").is_file());
}

/// Shards 1/2 and 2/2, collected, equal the unsharded sweep case for case.
#[test]
fn shards_collected_equal_the_unsharded_sweep() {
    let dir = scratch("shards");
    measure(&dir);
    let p = plan(&dir, "grid_plan.ron", GRID, "");
    let all = run_sweep(&p, &dir.join("all"), 2, None, true, false).unwrap();
    assert_eq!(all.total_cases, 6);
    assert_eq!(all.rows.len(), 6);
    let s1 = run_sweep(&p, &dir.join("s1"), 1, Some((1, 2)), true, false).unwrap();
    let s2 = run_sweep(&p, &dir.join("s2"), 1, Some((2, 2)), true, false).unwrap();
    assert_eq!(case_dirs(&dir.join("s1")), ["case_0000", "case_0002", "case_0004"]);
    assert_eq!(s1.rows.len() + s2.rows.len(), 6);
    collect(&[dir.join("s1"), dir.join("s2")], &dir.join("merged")).unwrap();
    let (pa, ra) = table::read_csv(&dir.join("all/sweep.csv")).unwrap();
    let (pm, rm) = table::read_csv(&dir.join("merged/sweep.csv")).unwrap();
    assert_eq!(pa, ["block.friction", "block.mass"]);
    assert_eq!(pa, pm);
    assert_eq!(ra.len(), rm.len());
    for (a, m) in ra.iter().zip(&rm) {
        assert!(a.agrees_with(m), "{a:?}\n{m:?}");
        assert_eq!(a.status, "ok");
    }
    // The grid's best is the measured friction (mass does not change a dry slide).
    let best = &all.rows[all.best.unwrap()];
    assert_eq!(best.values[0], 0.25, "{best:?}");
    assert!(dir.join("all/plots/rmse_map.png").is_file());
    assert!(dir.join("merged/plots/rmse_map.png").is_file());
    // A duplicate that disagrees is refused.
    let bad = dir.join("bad");
    std::fs::create_dir_all(&bad).unwrap();
    let mut rows = rm.clone();
    rows[0].values[0] = 0.2;
    table::write_csv(&bad.join("sweep.csv"), &pm, &rows).unwrap();
    assert!(collect(&[dir.join("s1"), bad.clone()], &dir.join("m2")).is_err());
    // So are conflicting parameter columns.
    table::write_csv(&bad.join("sweep.csv"), &["block.density".into(), "block.mass".into()], &rm).unwrap();
    let e = collect(&[dir.join("s1"), bad], &dir.join("m3")).unwrap_err().to_string();
    assert!(e.contains("conflict"), "{e}");
}

/// A restarted sweep reruns only the cases without a finished summary.json.
#[test]
fn restart_reruns_only_unfinished_cases() {
    let dir = scratch("restart");
    measure(&dir);
    let p = plan(&dir, "grid_plan.ron", GRID, "");
    let out = dir.join("out");
    let first = run_sweep(&p, &out, 2, None, true, false).unwrap();
    assert_eq!(first.ran.len(), 6);
    let mtime =
        |i: usize| std::fs::metadata(out.join(format!("case_{i:04}/summary.json"))).unwrap().modified().unwrap();
    let before: Vec<_> = (0..6).map(mtime).collect();
    // Case 1 was "killed" before its summary; case 4's summary says it never finished.
    std::fs::remove_file(out.join("case_0001/summary.json")).unwrap();
    let s4 = out.join("case_0004/summary.json");
    let text = std::fs::read_to_string(&s4).unwrap().replace("\"status\": \"ok\"", "\"status\": \"running\"");
    std::fs::write(&s4, text).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    let again = run_sweep(&p, &out, 2, None, true, false).unwrap();
    let mut ran = again.ran.clone();
    ran.sort();
    assert_eq!(ran, [1, 4]);
    assert_eq!(again.reused, [0, 2, 3, 5]);
    for i in [0, 2, 3, 5] {
        assert_eq!(mtime(i), before[i], "case {i} was rerun");
    }
    for (a, b) in first.rows.iter().zip(&again.rows) {
        assert!(a.agrees_with(b), "{a:?}\n{b:?}");
    }
    // `fresh` reruns every case.
    let fresh = run_sweep(&p, &out, 2, None, true, true).unwrap();
    assert_eq!(fresh.ran.len(), 6);
    assert!(fresh.reused.is_empty());
}

/// A case folder finished for another scene (here: the plan's fixed `set` changed, which
/// changes the scene hash in summary.json) is stale and rerun, not reused.
#[test]
fn restart_reruns_cases_of_a_changed_scene() {
    let dir = scratch("restart_changed");
    measure(&dir);
    let out = dir.join("out");
    let p = plan(&dir, "grid_plan.ron", GRID, "");
    let first = run_sweep(&p, &out, 2, None, true, false).unwrap();
    assert_eq!(first.ran.len(), 6);
    let text = std::fs::read_to_string(&p).unwrap().replace(r#""end_time": "1.0""#, r#""end_time": "0.9""#);
    std::fs::write(&p, text).unwrap();
    let again = run_sweep(&p, &out, 2, None, true, false).unwrap();
    assert_eq!(again.ran.len(), 6, "reused: {:?}", again.reused);
}

/// Plans with an unknown path, an empty range, an empty value list, a missing data file or
/// an unknown metric are refused before any case runs.
#[test]
fn bad_plans_are_refused_before_any_case_runs() {
    let dir = scratch("refuse");
    measure(&dir);
    let ok = r#"Param(path: "block.friction", values: [0.1, 0.2])"#;
    let bad: [(&str, String, &str); 7] = [
        ("unknown path", r#"Param(path: "block.fricton", values: [0.1])"#.into(), "fricton"),
        ("unknown set key", ok.into(), "viscosty"),
        ("empty range", r#"Param(path: "block.friction", range: (0.3, 0.3), steps: 3)"#.into(), "empty range"),
        ("zero steps", r#"Param(path: "block.friction", range: (0.0, 0.3), steps: 0)"#.into(), "steps: 0"),
        ("empty values", r#"Param(path: "block.friction", values: [])"#.into(), "empty `values`"),
        ("missing data", ok.into(), "does not exist"),
        ("unknown metric", ok.into(), "unknown metric"),
    ];
    for (what, params, needle) in bad {
        let p = plan(&dir, "bad_plan.ron", &params, "");
        let mut text = std::fs::read_to_string(&p).unwrap();
        if what == "unknown set key" {
            text = text.replace(r#"{ "end_time": "1.0" }"#, r#"{ "end_time": "1.0", "fluid.viscosty": "1" }"#);
        }
        if what == "missing data" {
            text = text.replace("measured/bodies.csv", "measured/nothing.csv");
        }
        if what == "unknown metric" {
            text = text.replace("\"rmse\"", "\"chi2\"");
        }
        std::fs::write(&p, text).unwrap();
        let out = dir.join("out");
        let e = run_sweep(&p, &out, 1, None, true, false).expect_err(what).to_string();
        assert!(e.contains(needle), "{what}: {e}");
        assert!(case_dirs(&out).is_empty(), "{what}: a case folder was created");
        assert!(tune(&p, &dir.join("tune_out"), true).is_err(), "{what}: tune accepted it");
        assert!(case_dirs(&dir.join("tune_out")).is_empty());
    }
}

/// Latin-hypercube samples are deterministic, one per stratum; several objectives combine by
/// the mean of their statistics; `nse` ranks largest first.
#[test]
fn latin_hypercube_and_several_objectives() {
    let dir = scratch("lhs");
    measure(&dir);
    let text = format!(
        r#"Plan(
    scene: "{}",
    set: {{ "end_time": 0.8 }},
    params: [Param(path: "block.friction", range: (0.0, 0.4))],
    samples: 4, seed: 7,
    objectives: [
        Objective(data: "measured/bodies.csv", data_column: "x", sim_file: "bodies.csv", sim_column: "x", metric: "nse"),
        Objective(data: "measured/bodies.csv", data_column: "y", sim_file: "bodies.csv", sim_column: "y", metric: "nse"),
    ],
)"#,
        dry_slide().display()
    );
    let p = dir.join("lhs_plan.ron");
    std::fs::write(&p, text).unwrap();
    let rep = run_sweep(&p, &dir.join("out"), 2, None, true, false).unwrap();
    assert_eq!(rep.metric, Metric::Nse);
    let mut strata: Vec<usize> = rep.rows.iter().map(|r| (r.values[0] / 0.1) as usize).collect();
    strata.sort();
    assert_eq!(strata, [0, 1, 2, 3]);
    let again = slidewave::sweep::SweepPlan::load(&p).unwrap().cases().unwrap();
    assert_eq!(again, rep.rows.iter().map(|r| r.values.clone()).collect::<Vec<_>>());
    for r in &rep.rows {
        assert!(r.stats.nse <= 1.0 && r.stats.r > 0.9, "{r:?}");
    }
    // The best row has the largest NSE, and lies in the stratum holding μ = 0.25.
    let best = &rep.rows[rep.best.unwrap()];
    assert!(rep.rows.iter().all(|r| r.stats.nse <= best.stats.nse));
    assert_eq!((best.values[0] / 0.1) as usize, 2, "{best:?}");
}

/// The example plans in scenes/ parse, and their parameter paths exist in their scenes.
#[test]
fn example_plans_parse() {
    use slidewave::scene::load::apply_overrides;
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for name in ["dry_slide_tune_plan.ron", "heinrich_submarine_sweep_plan.ron"] {
        let p = scenes.join(name);
        let plan = slidewave::sweep::Plan::read(&p).unwrap_or_else(|e| panic!("{e:#}"));
        let scene = scenes.join(&plan.scene);
        if !scene.is_file() {
            continue;
        }
        let loaded = load_scene(&scene, &[], None, None).unwrap();
        let sets: Vec<String> = plan.params.iter().map(|q| format!("{}=0.1", q.path)).collect();
        apply_overrides(&loaded.scene, &sets).unwrap_or_else(|e| panic!("{name}: {e}"));
        // With the reference run present (runs/ is not in git), the whole plan validates.
        let data = scenes.join(&plan.objective.as_ref().unwrap().data);
        if data.is_file() {
            slidewave::sweep::SweepPlan::load(&p).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        }
    }
}

/// The Heinrich submarine slide, coarse (dx 0.072 m, 1 s, ~4 s a run): a 2 × 2 sweep over
/// block.mass × block.friction against a reference run at the scene's values (140 kg,
/// μ = 0.05) ranks that case first, through gauge g4m in gauges.csv. Ignored by default (a
/// minute on two cores): `cargo test --release --test sweep -- --ignored`.
#[test]
#[ignore]
fn heinrich_sweep_ranks_the_reference_first() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/heinrich_submarine.ron");
    if !scene.is_file() {
        return;
    }
    let dir = scratch("heinrich");
    let loaded = load_scene(&scene, &[], Some(0.072), Some(1.0)).unwrap();
    let reference = dir.join("reference");
    sim::run(&loaded, &RunOptions::new(reference.clone(), true)).unwrap();
    let text = format!(
        r#"Plan(
    scene: "{}",
    set: {{ "dx": "0.072", "end_time": "1" }},
    params: [
        Param(path: "block.mass", values: [112.0, 140.0]),
        Param(path: "block.friction", values: [0.0, 0.05]),
    ],
    objective: Objective(data: "reference/gauges.csv", data_column: "g4m",
                         sim_file: "gauges.csv", sim_column: "g4m", metric: "rmse"),
)"#,
        scene.display()
    );
    let p = dir.join("heinrich_plan.ron");
    std::fs::write(&p, text).unwrap();
    let rep = run_sweep(&p, &dir.join("out"), 2, None, false, false).unwrap();
    let best = &rep.rows[rep.best.unwrap()];
    assert_eq!(best.values, [140.0, 0.05], "{:?}", rep.rows);
    // A run that fails (coarse runs can blow up at the stopper) ranks after every ok run.
    let order = table::rank(&rep.rows, rep.metric);
    let first_bad = order.iter().position(|&i| rep.rows[i].status != "ok");
    assert!(first_bad.is_none_or(|k| order[k..].iter().all(|&i| rep.rows[i].status != "ok")));
    assert!(dir.join("out/plots/rmse_map.png").is_file());
    assert!(dir.join("out/plots/best_g4m.png").is_file());
}
