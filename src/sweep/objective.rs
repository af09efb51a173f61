//! What a run is scored on: a measured series against one column of the run's output,
//! compared with [`crate::compare::compare`], and the metric that ranks runs.

use crate::compare::{compare, read_series, CompareOptions, Series, Stats};
use crate::scene::Scene;
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The statistic that ranks runs (the source paper's five, as [`Stats`] computes them).
///
/// Every metric is *minimised*: `mae`, `rmse`, `nrmse` as they are; for `r` and `nse`, where
/// larger is better, the loss is `1 − r` and `1 − nse`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Metric {
    R,
    Mae,
    Rmse,
    Nse,
    Nrmse,
}

impl Metric {
    /// All metrics, in the column order of `sweep.csv`.
    pub const ALL: [Metric; 5] = [Metric::R, Metric::Mae, Metric::Rmse, Metric::Nse, Metric::Nrmse];

    /// Parses a metric name (case-insensitive).
    pub fn parse(s: &str) -> anyhow::Result<Metric> {
        Ok(match s.trim().to_ascii_lowercase().as_str() {
            "r" => Metric::R,
            "mae" => Metric::Mae,
            "rmse" => Metric::Rmse,
            "nse" => Metric::Nse,
            "nrmse" => Metric::Nrmse,
            _ => bail!("unknown metric `{s}` (known: r, mae, rmse, nse, nrmse)"),
        })
    }

    /// Lower-case name, as in the CSV header.
    pub fn name(self) -> &'static str {
        match self {
            Metric::R => "r",
            Metric::Mae => "mae",
            Metric::Rmse => "rmse",
            Metric::Nse => "nse",
            Metric::Nrmse => "nrmse",
        }
    }

    /// True for `r` and `nse`.
    pub fn larger_is_better(self) -> bool {
        matches!(self, Metric::R | Metric::Nse)
    }

    /// The statistic itself.
    pub fn value(self, s: &Stats) -> f64 {
        match self {
            Metric::R => s.r,
            Metric::Mae => s.mae,
            Metric::Rmse => s.rmse,
            Metric::Nse => s.nse,
            Metric::Nrmse => s.nrmse,
        }
    }

    /// The minimised loss: the value, or `1 − value` for `r` and `nse`; `+∞` when undefined.
    pub fn loss(self, s: &Stats) -> f64 {
        let v = self.value(s);
        let l = if self.larger_is_better() { 1.0 - v } else { v };
        if l.is_finite() {
            l
        } else {
            f64::INFINITY
        }
    }
}

/// Statistics with every field `NaN` (a run that could not be scored).
pub fn nan_stats() -> Stats {
    let nan = f64::NAN;
    Stats { n: 0, r: nan, mae: nan, rmse: nan, nse: nan, nrmse: nan }
}

/// One objective, resolved: the measured series is read once, at plan load.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ObjectiveSpec {
    /// Measured file (resolved against the plan file's directory).
    pub data: PathBuf,
    pub data_column: String,
    pub data_time_column: Option<String>,
    /// File inside the run directory.
    pub sim_file: PathBuf,
    pub sim_column: String,
    pub sim_time_column: Option<String>,
    pub opts: CompareOptions,
    #[serde(skip)]
    pub measured: Series,
}

impl ObjectiveSpec {
    /// Reads the measured series (an error names a missing file or column).
    pub fn load_data(&mut self) -> anyhow::Result<()> {
        if !self.data.is_file() {
            bail!("objective data file {} does not exist", self.data.display());
        }
        self.measured = read_series(&self.data, self.data_time_column.as_deref(), &self.data_column)
            .with_context(|| format!("reading objective data {}", self.data.display()))?;
        Ok(())
    }

    /// Where the scene says which columns a run's `gauges.csv` will have, check the column.
    pub fn check_against_scene(&self, scene: &Scene) -> anyhow::Result<()> {
        if self.sim_file == Path::new("gauges.csv") {
            let names: Vec<&str> = scene.output.gauges.iter().map(|g| g.name.as_str()).collect();
            if !names.contains(&self.sim_column.as_str()) {
                bail!(
                    "objective sim_column `{}`: the scene has no such gauge (gauges: {})",
                    self.sim_column,
                    names.join(", ")
                );
            }
        }
        Ok(())
    }

    /// The run's simulated series (untransformed).
    pub fn simulated(&self, run_dir: &Path) -> anyhow::Result<Series> {
        let p = run_dir.join(&self.sim_file);
        read_series(&p, self.sim_time_column.as_deref(), &self.sim_column)
            .with_context(|| format!("reading {}", p.display()))
    }

    /// Statistics of the run in `run_dir` against the measured series.
    pub fn evaluate(&self, run_dir: &Path) -> anyhow::Result<Stats> {
        let sim = self.simulated(run_dir)?;
        let c = compare(&self.measured, &sim, &self.opts).with_context(|| {
            format!("comparing {} `{}` with {}", self.sim_file.display(), self.sim_column, self.data.display())
        })?;
        Ok(c.stats)
    }

    /// Short label, e.g. `gauges.csv:g4m`.
    pub fn label(&self) -> String {
        format!("{}:{}", self.sim_file.display(), self.sim_column)
    }
}

/// Mean statistics over several objectives (`n` is the total number of pairs). A failed
/// comparison is an error naming it.
pub fn evaluate_all(objs: &[ObjectiveSpec], run_dir: &Path) -> anyhow::Result<Stats> {
    let all = objs.iter().map(|o| o.evaluate(run_dir)).collect::<anyhow::Result<Vec<_>>>()?;
    Ok(mean_stats(&all))
}

/// Field-wise mean of statistics.
pub fn mean_stats(all: &[Stats]) -> Stats {
    if all.is_empty() {
        return nan_stats();
    }
    let k = all.len() as f64;
    let m = |f: fn(&Stats) -> f64| all.iter().map(f).sum::<f64>() / k;
    Stats {
        n: all.iter().map(|s| s.n).sum(),
        r: m(|s| s.r),
        mae: m(|s| s.mae),
        rmse: m(|s| s.rmse),
        nse: m(|s| s.nse),
        nrmse: m(|s| s.nrmse),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_are_minimised() {
        let s = Stats { n: 3, r: 0.9, mae: 0.1, rmse: 0.2, nse: 0.8, nrmse: 0.05 };
        assert!((Metric::R.loss(&s) - 0.1).abs() < 1e-12);
        assert!((Metric::Nse.loss(&s) - 0.2).abs() < 1e-12);
        assert_eq!(Metric::Rmse.loss(&s), 0.2);
        assert_eq!(Metric::Rmse.loss(&nan_stats()), f64::INFINITY);
        assert!(Metric::parse("RMSE").is_ok() && Metric::parse("chi2").is_err());
    }
}
