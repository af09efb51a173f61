//! The plan file (RON): which scene, which fixed `--set` values, which parameters vary and
//! how, and which objective ranks the runs. [`Plan`] is the file's serde type (its field names
//! are a user-facing contract); [`SweepPlan`] is the plan resolved against the plan file's
//! directory and validated against the scene, so that nothing wrong in it is found only after
//! cases have run.

use super::objective::{Metric, ObjectiveSpec};
use super::params::resolve_param;
pub use super::params::{latin_hypercube, ParamSpec};
use crate::compare::CompareOptions;
use crate::scene::load::apply_overrides;
use crate::scene::{load_scene_with, Limits, LoadedScene};
use anyhow::{anyhow, bail, Context};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A plan file, as written. `Option` fields may be written bare (`range: (0.0, 0.3)`): the
/// file is read with RON's `implicit_some` extension.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// Scene file, relative to the plan file.
    pub scene: PathBuf,
    /// Fixed overrides: any `--set` path; `dx` and `end_time` act as those flags.
    #[serde(default)]
    pub set: BTreeMap<String, SetValue>,
    /// The varied parameters, in column order.
    pub params: Vec<Param>,
    /// One objective ...
    #[serde(default)]
    pub objective: Option<Objective>,
    /// ... or several, combined as the mean of their statistics.
    #[serde(default)]
    pub objectives: Vec<Objective>,
    /// Latin-hypercube sampling: this many cases inside the params' `range`s instead of a grid.
    #[serde(default)]
    pub samples: Option<usize>,
    /// Seed of the Latin-hypercube sampler (deterministic: same seed, same cases).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// `tune`: the starting point, keyed by parameter path (default: the scene's value when it
    /// lies inside the bounds, else the middle of the bounds).
    #[serde(default)]
    pub start: BTreeMap<String, f64>,
    /// `tune`: most objective evaluations (simulations).
    #[serde(default = "default_max_evals")]
    pub max_evals: usize,
    /// `tune`: converged when the simplex is smaller than this in scaled ([0, 1]) units ...
    #[serde(default = "default_x_tol")]
    pub x_tol: f64,
    /// ... and, when given, the objective's spread over the simplex is below this (objective
    /// units). Not used by default: objective scales differ from plan to plan.
    #[serde(default)]
    pub f_tol: Option<f64>,
    /// `tune`: edge of the initial simplex, in scaled ([0, 1]) units.
    #[serde(default = "default_initial_step")]
    pub initial_step: f64,
    /// Wall-clock limit of one case (s): a case still running then is stopped at the end of
    /// its current step and recorded with status `timeout`. `--case-timeout` overrides it.
    #[serde(default)]
    pub case_timeout: Option<f64>,
}

impl Plan {
    /// Parses a plan file (syntax and field names only; [`SweepPlan::load`] validates).
    pub fn read(plan_path: &Path) -> anyhow::Result<Plan> {
        let text = std::fs::read_to_string(plan_path)
            .with_context(|| format!("cannot read plan file {}", plan_path.display()))?;
        ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(&text)
            .map_err(|e| anyhow!("{}:{e}", plan_path.display()))
    }
}

fn default_seed() -> u64 {
    1
}
fn default_max_evals() -> usize {
    40
}
fn default_x_tol() -> f64 {
    1e-3
}
fn default_initial_step() -> f64 {
    0.2
}

/// A `set` value: written as a string (`"0.036"`), a number or a bool.
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum SetValue {
    Bool(bool),
    Number(f64),
    Text(String),
}

impl std::fmt::Display for SetValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetValue::Bool(b) => write!(f, "{b}"),
            SetValue::Number(x) => write!(f, "{x}"),
            SetValue::Text(s) => write!(f, "{s}"),
        }
    }
}

/// One varied parameter: explicit `values`, or a `range` with `steps` (linear, or geometric
/// with `log: true`); `bounds` (default: the range, or min/max of the values) limit `tune`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Param {
    /// Dotted scene path, as for `--set` (e.g. `block.mass`).
    pub path: String,
    #[serde(default)]
    pub values: Option<Vec<f64>>,
    #[serde(default)]
    pub range: Option<(f64, f64)>,
    #[serde(default)]
    pub steps: Option<usize>,
    #[serde(default)]
    pub log: bool,
    #[serde(default)]
    pub bounds: Option<(f64, f64)>,
}

/// One objective: a measured series against a simulated column of each run (options as for
/// `slidewave compare`: simulated time `t·time_scale + time_shift`, value `v·value_scale`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objective {
    /// Measured CSV (or another run's output file), relative to the plan file.
    pub data: PathBuf,
    pub data_column: String,
    #[serde(default)]
    pub data_time_column: Option<String>,
    /// File inside each run directory (default `gauges.csv`).
    #[serde(default = "default_sim_file")]
    pub sim_file: PathBuf,
    pub sim_column: String,
    #[serde(default)]
    pub sim_time_column: Option<String>,
    #[serde(default = "one")]
    pub time_scale: f64,
    #[serde(default = "one")]
    pub value_scale: f64,
    #[serde(default)]
    pub time_shift: f64,
    /// `r`, `mae`, `rmse`, `nse` or `nrmse` (default `rmse`).
    #[serde(default = "default_metric")]
    pub metric: String,
}

fn default_sim_file() -> PathBuf {
    PathBuf::from("gauges.csv")
}
fn one() -> f64 {
    1.0
}
fn default_metric() -> String {
    "rmse".into()
}

/// A plan resolved against its directory and checked against its scene.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    pub plan_path: PathBuf,
    pub scene_path: PathBuf,
    /// `set` entries other than `dx` / `end_time`, as `key=value`.
    pub overrides: Vec<String>,
    pub dx: Option<f64>,
    pub end_time: Option<f64>,
    pub params: Vec<ParamSpec>,
    pub objectives: Vec<ObjectiveSpec>,
    pub metric: Metric,
    pub samples: Option<usize>,
    pub seed: u64,
    /// Limits every case's scene is validated against (`--max-particles`).
    pub limits: Limits,
    /// Wall-clock limit of one case (s), from the plan or `--case-timeout`.
    pub case_timeout: Option<f64>,
    pub raw: Plan,
}

impl SweepPlan {
    /// Reads and validates a plan: RON syntax, every `set` key and parameter path applied to
    /// the scene with [`apply_overrides`] (an unknown path gives its error), non-empty ranges
    /// and value lists, one known metric, and every measured data file read (paths relative
    /// to the plan file's directory). Nothing is run or written.
    pub fn load(plan_path: &Path) -> anyhow::Result<SweepPlan> {
        Self::load_with_limits(plan_path, Limits::default())
    }

    /// [`SweepPlan::load`] with the limits every case is validated against.
    pub fn load_with_limits(plan_path: &Path, limits: Limits) -> anyhow::Result<SweepPlan> {
        let raw = Plan::read(plan_path)?;
        if let Some(t) = raw.case_timeout {
            if !(t.is_finite() && t > 0.0) {
                bail!("plan `case_timeout` must be a positive number of seconds (got {t})");
            }
        }
        let dir = plan_path.parent().unwrap_or(Path::new("."));
        let scene_path = dir.join(&raw.scene);
        let (mut overrides, mut dx, mut end_time) = (Vec::new(), None, None);
        for (k, v) in &raw.set {
            let num = || -> anyhow::Result<f64> {
                v.to_string().trim().parse().map_err(|_| anyhow!("plan `set`: `{k}` must be a number, got `{v}`"))
            };
            match k.as_str() {
                "dx" => dx = Some(num()?),
                "end_time" => end_time = Some(num()?),
                _ => overrides.push(format!("{k}={v}")),
            }
        }
        let params =
            raw.params.iter().map(|p| resolve_param(p, raw.samples.is_some())).collect::<anyhow::Result<Vec<_>>>()?;
        if params.is_empty() {
            bail!("plan has no params");
        }
        for (i, p) in params.iter().enumerate() {
            if params[..i].iter().any(|q| q.path == p.path) {
                bail!("plan param `{}` is listed twice", p.path);
            }
        }
        if raw.samples == Some(0) {
            bail!("plan `samples` must be at least 1");
        }
        let objs: Vec<&Objective> = raw.objective.iter().chain(&raw.objectives).collect();
        if objs.is_empty() {
            bail!("plan has no objective (give `objective: Objective(...)` or `objectives: [...]`)");
        }
        let metric = Metric::parse(&objs[0].metric)?;
        let mut objectives = Vec::new();
        for o in &objs {
            if Metric::parse(&o.metric)? != metric {
                bail!("all objectives must use the same metric (`{}` and `{}`)", objs[0].metric, o.metric);
            }
            objectives.push(resolve_objective(o, dir)?);
        }
        let plan = SweepPlan {
            plan_path: plan_path.to_path_buf(),
            scene_path,
            overrides,
            dx,
            end_time,
            params,
            objectives,
            metric,
            samples: raw.samples,
            seed: raw.seed,
            limits,
            case_timeout: raw.case_timeout,
            raw,
        };
        // The scene as the plan fixes it, then every parameter path applied to it.
        let base = plan.load_with(&plan.overrides)?;
        let probe: Vec<String> = plan.params.iter().map(|p| format!("{}={}", p.path, p.bounds.0)).collect();
        apply_overrides(&base.scene, &probe)?;
        for o in &plan.objectives {
            o.check_against_scene(&base.scene)?;
        }
        Ok(plan)
    }

    /// Parameter paths, in column order.
    pub fn paths(&self) -> Vec<String> {
        self.params.iter().map(|p| p.path.clone()).collect()
    }

    /// `--set` strings of one case: the plan's fixed ones, then `path=value` per parameter.
    pub fn case_overrides(&self, values: &[f64]) -> Vec<String> {
        let mut o = self.overrides.clone();
        o.extend(self.params.iter().zip(values).map(|(p, v)| format!("{}={v}", p.path)));
        o
    }

    /// Loads and validates the scene of one case.
    pub fn load_case(&self, values: &[f64]) -> anyhow::Result<LoadedScene> {
        self.load_with(&self.case_overrides(values))
    }

    /// Loads the scene with the plan's fixed `set` values only (no parameter applied).
    pub fn load_base(&self) -> anyhow::Result<LoadedScene> {
        self.load_with(&self.overrides)
    }

    fn load_with(&self, overrides: &[String]) -> anyhow::Result<LoadedScene> {
        Ok(load_scene_with(&self.scene_path, overrides, self.dx, self.end_time, &self.limits)?)
    }

    /// The full, unsharded case list: the Cartesian product of the grids (first parameter
    /// varying slowest), or with `samples` a Latin hypercube inside the bounds.
    pub fn cases(&self) -> anyhow::Result<Vec<Vec<f64>>> {
        if let Some(n) = self.samples {
            return Ok(latin_hypercube(&self.params, n, self.seed));
        }
        let mut cases = vec![vec![]];
        for p in &self.params {
            let g = p.grid.as_ref().ok_or_else(|| {
                anyhow!(
                    "param `{}`: a grid needs `values` or `range` with `steps` (or give the plan `samples`)",
                    p.path
                )
            })?;
            cases = cases
                .into_iter()
                .flat_map(|c| {
                    g.iter().map(move |&v| {
                        let mut c = c.clone();
                        c.push(v);
                        c
                    })
                })
                .collect();
        }
        Ok(cases)
    }
}

fn resolve_objective(o: &Objective, dir: &Path) -> anyhow::Result<ObjectiveSpec> {
    let opts = CompareOptions {
        time_scale: o.time_scale,
        value_scale: o.value_scale,
        time_shift: o.time_shift,
        fit_lag: false,
    };
    if !(o.time_scale.is_finite() && o.time_scale > 0.0) {
        bail!("objective on `{}`: time_scale must be positive", o.sim_column);
    }
    let mut spec = ObjectiveSpec {
        data: dir.join(&o.data),
        data_column: o.data_column.clone(),
        data_time_column: o.data_time_column.clone(),
        sim_file: o.sim_file.clone(),
        sim_column: o.sim_column.clone(),
        sim_time_column: o.sim_time_column.clone(),
        opts,
        measured: Default::default(),
    };
    spec.load_data()?;
    Ok(spec)
}
