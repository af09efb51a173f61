//! `tune`: bounded Nelder–Mead over the plan's parameters, each evaluation a full simulation
//! in its own folder.

use super::nelder_mead::{minimise, NmOptions};
use super::objective::Metric;
use super::plan::{ParamSpec, SweepPlan};
use super::run::{run_case_until, stopped, Stop};
use super::table::{self, CaseRow};
use anyhow::{bail, Context};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a tune did.
#[derive(Clone, Debug)]
pub struct TuneReport {
    /// Parameter paths (column order).
    pub params: Vec<String>,
    /// Every evaluation, in order (`case` = evaluation index).
    pub rows: Vec<CaseRow>,
    /// The best evaluation.
    pub best: CaseRow,
    pub metric: Metric,
    /// The metric's value at the best evaluation (the statistic itself, e.g. `r`, not `1 − r`).
    pub value: f64,
    /// Whether the simplex met the tolerances before `max_evals`.
    pub converged: bool,
    /// `out/best.json`.
    pub best_json: PathBuf,
    pub plots: Vec<PathBuf>,
}

/// Maps a parameter between its bounds and [0, 1] (geometrically for `log` params).
fn to_unit(p: &ParamSpec, v: f64) -> f64 {
    let (lo, hi) = p.bounds;
    if p.log {
        (v.ln() - lo.ln()) / (hi.ln() - lo.ln())
    } else {
        (v - lo) / (hi - lo)
    }
}

fn from_unit(p: &ParamSpec, u: f64) -> f64 {
    let (lo, hi) = p.bounds;
    if p.log {
        (lo.ln() + u * (hi.ln() - lo.ln())).exp()
    } else {
        lo + u * (hi - lo)
    }
}

/// The scene's current value at a dotted path, when it is a number.
fn scene_value(scene: &crate::scene::Scene, path: &str) -> Option<f64> {
    let mut v = serde_json::to_value(scene).ok()?;
    for part in path.split('.') {
        v = match v {
            serde_json::Value::Object(mut m) => m.remove(part)?,
            serde_json::Value::Array(mut a) => {
                let i: usize = part.parse().ok()?;
                (i < a.len()).then(|| a.swap_remove(i))?
            }
            _ => return None,
        };
    }
    v.as_f64()
}

/// Minimises the plan's objective over its parameters with bounded Nelder–Mead
/// ([`super::nelder_mead`]: Nelder & Mead 1965, coefficients of Lagarias et al. 1998),
/// parameters scaled to [0, 1] by their bounds (`bounds`, else `range`, else min/max of
/// `values`; log-scaled for `log: true`), starting at the plan's `start` (a missing entry: the
/// scene's value when inside the bounds, else the middle). For `r` and `nse` it minimises
/// `1 − r` / `1 − nse`. Stops after `max_evals` evaluations or when the simplex is within
/// `x_tol` (scaled units; and within `f_tol`, objective units, when the plan gives it). Every evaluation runs in
/// `out/eval_0007/` (old `eval_*` folders in `out` are removed first), `out/tune.csv` gets a
/// row per evaluation as it finishes, and the optimum goes to `out/best.json` (`params` keyed
/// by path, `r, mae, rmse, nse, nrmse`, `metric`, `value`, `eval`, `evals`, `converged`).
pub fn tune(plan_path: &Path, out: &Path, quiet: bool) -> anyhow::Result<TuneReport> {
    tune_until(plan_path, out, quiet, &None)
}

/// [`tune`] that ends early once `stop` is set (see [`Stop`]): the running evaluation is
/// interrupted, no further one runs, and the best so far is reported.
pub fn tune_until(plan_path: &Path, out: &Path, quiet: bool, stop: &Stop) -> anyhow::Result<TuneReport> {
    let plan = SweepPlan::load(plan_path)?;
    let raw = &plan.raw;
    for p in &plan.params {
        if p.bounds.0 >= p.bounds.1 {
            bail!("param `{}`: tune needs bounds lo < hi, got {:?}", p.path, p.bounds);
        }
    }
    let paths = plan.paths();
    for k in raw.start.keys() {
        if !paths.contains(k) {
            bail!("plan `start`: `{k}` is not one of the params ({})", paths.join(", "));
        }
    }
    let base = plan.load_base()?;
    let start: Vec<f64> = plan
        .params
        .iter()
        .map(|p| {
            let inside = |v: f64| v >= p.bounds.0 && v <= p.bounds.1;
            match raw.start.get(&p.path) {
                Some(&v) if !inside(v) => {
                    bail!("plan `start`: `{}` = {v} is outside the bounds {:?}", p.path, p.bounds)
                }
                Some(&v) => Ok(v),
                None => {
                    Ok(scene_value(&base.scene, &p.path).filter(|v| inside(*v)).unwrap_or_else(|| from_unit(p, 0.5)))
                }
            }
        })
        .collect::<anyhow::Result<_>>()?;
    plan.load_case(&start).context("the start point")?;
    plan.load_case(&plan.params.iter().map(|p| p.bounds.0).collect::<Vec<_>>()).context("the lower bounds")?;
    plan.load_case(&plan.params.iter().map(|p| p.bounds.1).collect::<Vec<_>>()).context("the upper bounds")?;
    if raw.max_evals == 0 {
        bail!("plan `max_evals` must be at least 1");
    }

    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for e in std::fs::read_dir(out)?.flatten() {
        if e.file_name().to_string_lossy().starts_with("eval_") && e.path().is_dir() {
            std::fs::remove_dir_all(e.path())?;
        }
    }
    let csv = out.join("tune.csv");
    let mut rows: Vec<CaseRow> = Vec::new();
    let mut cache: BTreeMap<Vec<i64>, f64> = BTreeMap::new();
    let objective = |u: &[f64], rows: &mut Vec<CaseRow>| -> f64 {
        let values: Vec<f64> = plan.params.iter().zip(u).map(|(p, &u)| from_unit(p, u)).collect();
        // Points equal to 1e-12 of the range (round-off of the simplex arithmetic) run once.
        let key: Vec<i64> = u.iter().map(|u| (u * 1e12).round() as i64).collect();
        if let Some(&f) = cache.get(&key) {
            return f;
        }
        if stopped(stop) {
            return f64::INFINITY;
        }
        let k = rows.len();
        let dir = out.join(table::case_dir_name("eval", k, raw.max_evals));
        let row = run_case_until(&plan, &dir, k, &values, stop);
        let f = if row.status == "ok" { plan.metric.loss(&row.stats) } else { f64::INFINITY };
        if !quiet {
            eprintln!(
                "eval {k}: {} · {} · {} {:.6}",
                paths.iter().zip(&values).map(|(p, v)| format!("{p}={v:.6}")).collect::<Vec<_>>().join(" "),
                row.status,
                plan.metric.name(),
                plan.metric.value(&row.stats)
            );
        }
        rows.push(row);
        if let Err(e) = table::write_csv(&csv, &paths, rows) {
            eprintln!("{}: {e:#}", csv.display());
        }
        cache.insert(key, f);
        f
    };
    let opts = NmOptions {
        max_evals: raw.max_evals,
        x_tol: raw.x_tol,
        f_tol: raw.f_tol.unwrap_or(f64::INFINITY),
        initial_step: raw.initial_step,
    };
    let u0: Vec<f64> = plan.params.iter().zip(&start).map(|(p, &v)| to_unit(p, v)).collect();
    let mut obj = objective;
    let res = minimise(|u| obj(u, &mut rows), &u0, &opts);
    table::write_csv(&csv, &paths, &rows)?;

    let order = table::rank(&rows, plan.metric);
    let best = rows[order[0]].clone();
    if best.status != "ok" || !plan.metric.loss(&best.stats).is_finite() {
        bail!("tune: no evaluation succeeded (see {})", csv.display());
    }
    let value = plan.metric.value(&best.stats);
    let params: BTreeMap<&str, f64> = paths.iter().map(String::as_str).zip(best.values.iter().copied()).collect();
    let s = &best.stats;
    let json = serde_json::json!({
        "params": params, "r": s.r, "mae": s.mae, "rmse": s.rmse, "nse": s.nse, "nrmse": s.nrmse,
        "metric": plan.metric.name(), "value": value, "minimised": plan.metric.loss(s),
        "eval": best.case, "evals": rows.len(), "converged": res.converged,
    });
    let best_json = out.join("best.json");
    std::fs::write(&best_json, serde_json::to_string_pretty(&json)?)?;

    let best_dir = out.join(table::case_dir_name("eval", best.case, raw.max_evals));
    let mut plots = table::draw_plots(
        &out.join("plots"),
        &paths,
        None,
        &rows,
        plan.metric,
        &plan.objectives,
        Some((&best, best_dir)),
    )
    .unwrap_or_else(|e| {
        eprintln!("plots: {e:#}");
        vec![]
    });
    let history = crate::plot::Line {
        label: plan.metric.name().into(),
        t: rows.iter().map(|r| r.case as f64).collect(),
        v: rows.iter().map(|r| plan.metric.value(&r.stats)).collect(),
        points: true,
    };
    let stem = out.join("plots").join("tune_history");
    match crate::plot::line_plot(&stem, "tune: objective per evaluation", "evaluation", plan.metric.name(), &[history])
    {
        Ok(()) => plots.push(stem.with_extension("png")),
        Err(e) => eprintln!("plots: {e:#}"),
    }
    if !quiet {
        println!(
            "tune: best after {} evaluations{}: {} · {} {:.6} (eval {})",
            rows.len(),
            if res.converged { " (converged)" } else { " (max_evals reached)" },
            paths.iter().zip(&best.values).map(|(p, v)| format!("{p}={v:.6}")).collect::<Vec<_>>().join(" "),
            plan.metric.name(),
            value,
            best.case
        );
    }
    Ok(TuneReport { params: paths, rows, best, metric: plan.metric, value, converged: res.converged, best_json, plots })
}
