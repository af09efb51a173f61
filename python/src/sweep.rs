//! Sweep and tune plans: the whole plan as `slidewave sweep/tune` runs it, or one case at a
//! time for a scheduler of the user's (Dask, Ray, a job array).

use crate::errors::error;
use crate::scene::Scene;
use crate::supervise::{pool, supervise};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use slidewave::sweep::{run, table, CaseRow, SweepPlan};
use std::path::{Path, PathBuf};

/// A plan file, read and validated against its scene (`slidewave.Plan` wraps it).
#[pyclass(module = "slidewave._native", frozen)]
pub struct Plan {
    plan: SweepPlan,
    /// The case list, or why there is none (a tune plan with ranges but no steps).
    cases: Result<Vec<Vec<f64>>, String>,
}

fn row_dict<'py>(py: Python<'py>, plan: &SweepPlan, r: &CaseRow) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("case", r.case)?;
    let params = PyDict::new(py);
    for (p, v) in plan.params.iter().zip(&r.values) {
        params.set_item(&p.path, v)?;
    }
    d.set_item("params", params)?;
    d.set_item("status", &r.status)?;
    d.set_item("reason", &r.reason)?;
    d.set_item("wall_time_s", r.wall_time_s)?;
    d.set_item("n", r.stats.n)?;
    d.set_item("r", r.stats.r)?;
    d.set_item("mae", r.stats.mae)?;
    d.set_item("rmse", r.stats.rmse)?;
    d.set_item("nse", r.stats.nse)?;
    d.set_item("nrmse", r.stats.nrmse)?;
    d.set_item("metric", plan.metric.name())?;
    d.set_item("value", plan.metric.value(&r.stats))?;
    Ok(d)
}

fn paths(v: &[PathBuf]) -> Vec<String> {
    v.iter().map(|p| p.display().to_string()).collect()
}

impl Plan {
    fn case_list(&self, py: Python<'_>) -> PyResult<&Vec<Vec<f64>>> {
        self.cases.as_ref().map_err(|e| error(py, anyhow::anyhow!("{e}")))
    }
}

#[pymethods]
impl Plan {
    /// Reads and validates a plan (`SweepPlan::load`): nothing is run or written.
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let plan = SweepPlan::load(&path).map_err(|e| error(py, e))?;
        let cases = plan.cases().map_err(|e| format!("{e:#}"));
        Ok(Plan { plan, cases })
    }

    #[getter]
    fn path(&self) -> String {
        self.plan.plan_path.display().to_string()
    }
    #[getter]
    fn scene_path(&self) -> String {
        self.plan.scene_path.display().to_string()
    }
    /// Parameter paths, in column order.
    #[getter]
    fn params(&self) -> Vec<String> {
        self.plan.paths()
    }
    #[getter]
    fn metric(&self) -> &'static str {
        self.plan.metric.name()
    }
    /// The full case list (grid or Latin hypercube), one list of values per case.
    #[getter]
    fn cases(&self, py: Python<'_>) -> PyResult<Vec<Vec<f64>>> {
        self.case_list(py).cloned()
    }

    /// The `--set` strings of a case with these parameter values.
    fn case_overrides(&self, values: Vec<f64>) -> Vec<String> {
        self.plan.case_overrides(&values)
    }

    /// The scene of a case with these parameter values.
    fn load_case(&self, py: Python<'_>, values: Vec<f64>) -> PyResult<Scene> {
        self.plan.load_case(&values).map(|loaded| Scene { loaded }).map_err(|e| error(py, e))
    }

    /// The folder `slidewave sweep --out OUT` runs case `case` in (`OUT/case_0003`).
    fn case_dir(&self, py: Python<'_>, out: PathBuf, case: usize) -> PyResult<String> {
        let n = self.case_list(py)?.len();
        Ok(out.join(table::case_dir_name("case", case, n)).display().to_string())
    }

    /// Runs case `case` of the plan from scratch in `dir` (emptied first), as one case of
    /// `slidewave sweep` does, and returns its row. A run that cannot start has status
    /// `error`.
    #[pyo3(signature = (case, dir, threads = None))]
    fn run_case<'py>(
        &self,
        py: Python<'py>,
        case: usize,
        dir: PathBuf,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let cases = self.case_list(py)?;
        let values = cases.get(case).ok_or_else(|| {
            pyo3::exceptions::PyIndexError::new_err(format!("case {case}: the plan has {} cases", cases.len()))
        })?;
        let pool = pool(threads)?;
        let row =
            supervise(py, Some(&pool), None, |seam| run::run_case_until(&self.plan, &dir, case, values, &seam.stop()))?;
        row_dict(py, &self.plan, &row)
    }

    /// Runs the sweep as `slidewave sweep PLAN --out OUT [--jobs N] [--shard K/N] [--fresh]`
    /// does (finished cases are reused unless `fresh`), writing `OUT/sweep.csv` and
    /// `OUT/plots/`. Returns `csv`, `plots`, `ran`, `reused`, `total_cases` and `best` (the
    /// best case's index, or None).
    #[pyo3(signature = (out, jobs = 1, shard = None, fresh = false, quiet = true))]
    fn sweep<'py>(
        &self,
        py: Python<'py>,
        out: PathBuf,
        jobs: usize,
        shard: Option<(usize, usize)>,
        fresh: bool,
        quiet: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let plan_path = self.plan.plan_path.clone();
        let rep = supervise(py, None, None, |seam| {
            run::run_sweep_until(&plan_path, &out, jobs.max(1), shard, quiet, fresh, &seam.stop())
        })?
        .map_err(|e| error(py, e))?;
        let d = PyDict::new(py);
        d.set_item("csv", rep.csv.display().to_string())?;
        d.set_item("plots", paths(&rep.plots))?;
        d.set_item("ran", rep.ran)?;
        d.set_item("reused", rep.reused)?;
        d.set_item("total_cases", rep.total_cases)?;
        d.set_item("best", rep.best.map(|i| rep.rows[i].case))?;
        Ok(d)
    }

    /// Runs `slidewave tune PLAN --out OUT`: bounded Nelder–Mead over the plan's parameters,
    /// each evaluation in `OUT/eval_NNNN/`, rows in `OUT/tune.csv`, the optimum in
    /// `OUT/best.json`. Returns `best` (its row), `value`, `converged`, `evals`, `best_json`.
    #[pyo3(signature = (out, threads = None, quiet = true))]
    fn tune<'py>(
        &self,
        py: Python<'py>,
        out: PathBuf,
        threads: Option<usize>,
        quiet: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let pool = pool(threads)?;
        let plan_path: &Path = &self.plan.plan_path;
        let rep = supervise(py, Some(&pool), None, |seam| {
            slidewave::sweep::tune_until(plan_path, &out, quiet, &seam.stop())
        })?
        .map_err(|e| error(py, e))?;
        let d = PyDict::new(py);
        d.set_item("best", row_dict(py, &self.plan, &rep.best)?)?;
        d.set_item("value", rep.value)?;
        d.set_item("converged", rep.converged)?;
        d.set_item("evals", rep.rows.len())?;
        d.set_item("best_json", rep.best_json.display().to_string())?;
        d.set_item("plots", paths(&rep.plots))?;
        Ok(d)
    }
}
