//! The results table (`sweep.csv`, `tune.csv`): one row per case or evaluation, its ranking,
//! and the figures drawn from it.

use super::objective::{Metric, ObjectiveSpec};
use crate::compare::Stats;
use crate::plot::{heat_map, line_plot, Line};
use anyhow::{anyhow, bail, Context};
use std::path::{Path, PathBuf};

/// One row: case (or evaluation) index, parameter values in column order, the run's status,
/// wall time, the objective's statistics (mean over objectives; `NaN` where it could not be
/// scored) and, for any status but `ok`, the reason.
///
/// Statuses: `ok`; `failed` (the run stopped physically, see its `summary.json`); `timeout`
/// (stopped at the case time limit); `refused` (the case's scene failed validation, e.g. an
/// override out of range, and nothing ran); `error` (the run could not start or write its
/// files). Only `ok` rows are ranked.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseRow {
    pub case: usize,
    pub values: Vec<f64>,
    pub status: String,
    pub wall_time_s: f64,
    pub stats: Stats,
    /// Why a case is not `ok` (empty when it is); one line.
    pub reason: String,
}

impl CaseRow {
    /// Same case, parameters, status and statistics (wall time and pair count ignored);
    /// `NaN` equals `NaN`.
    pub fn agrees_with(&self, o: &CaseRow) -> bool {
        let eq = |a: f64, b: f64| a == b || (a.is_nan() && b.is_nan());
        let (s, t) = (&self.stats, &o.stats);
        self.case == o.case
            && self.values.len() == o.values.len()
            && self.values.iter().zip(&o.values).all(|(a, b)| eq(*a, *b))
            && self.status == o.status
            && eq(s.r, t.r)
            && eq(s.mae, t.mae)
            && eq(s.rmse, t.rmse)
            && eq(s.nse, t.nse)
            && eq(s.nrmse, t.nrmse)
    }
}

/// Folder name of case `i` (`case_0003`), padded to at least 4 digits or to the width of
/// the largest index of `total`.
pub fn case_dir_name(prefix: &str, i: usize, total: usize) -> String {
    let w = total.saturating_sub(1).to_string().len().max(4);
    format!("{prefix}_{i:0w$}")
}

/// Writes the table: `case`, one column per parameter path, `status`, `wall_time_s`,
/// `r,mae,rmse,nse,nrmse`, `reason`. Numbers are written in Rust's shortest round-trip form, so a
/// table read back is bit-identical. Written to a temporary file, then renamed.
pub fn write_csv(path: &Path, paths: &[String], rows: &[CaseRow]) -> anyhow::Result<()> {
    let tmp = path.with_extension("csv.tmp");
    {
        let mut w = csv::Writer::from_path(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
        let mut head = vec!["case".to_string()];
        head.extend(paths.iter().cloned());
        head.extend(["status", "wall_time_s"].map(String::from));
        head.extend(Metric::ALL.iter().map(|m| m.name().to_string()));
        head.push("reason".into());
        w.write_record(&head)?;
        for r in rows {
            let mut rec = vec![r.case.to_string()];
            rec.extend(r.values.iter().map(|v| v.to_string()));
            rec.push(r.status.clone());
            rec.push(r.wall_time_s.to_string());
            rec.extend(Metric::ALL.iter().map(|m| m.value(&r.stats).to_string()));
            rec.push(r.reason.replace(['\n', '\r'], " | "));
            w.write_record(&rec)?;
        }
        w.flush()?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// Reads a table written by [`write_csv`]: the parameter paths and the rows.
pub fn read_csv(path: &Path) -> anyhow::Result<(Vec<String>, Vec<CaseRow>)> {
    let mut r = csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let head: Vec<String> = r.headers()?.iter().map(String::from).collect();
    // Tables from before the `reason` column have 8 fixed columns.
    let has_reason = head.last().is_some_and(|h| h == "reason");
    let fixed = if has_reason { 9 } else { 8 };
    let np = head.len().checked_sub(fixed).filter(|_| head[0] == "case");
    let np = np.ok_or_else(|| anyhow!("{}: not a sweep table (header {head:?})", path.display()))?;
    let paths = head[1..1 + np].to_vec();
    let mut rows = Vec::new();
    for (line, rec) in r.records().enumerate() {
        let rec = rec?;
        let num = |i: usize| -> anyhow::Result<f64> {
            rec[i].trim().parse().map_err(|_| anyhow!("{}:{}: `{}` is not a number", path.display(), line + 2, &rec[i]))
        };
        let case = rec[0].trim().parse().map_err(|_| anyhow!("{}:{}: bad case index", path.display(), line + 2))?;
        let values = (0..np).map(|i| num(1 + i)).collect::<anyhow::Result<_>>()?;
        let b = 1 + np;
        rows.push(CaseRow {
            case,
            values,
            status: rec[b].to_string(),
            wall_time_s: num(b + 1)?,
            stats: Stats {
                n: 0,
                r: num(b + 2)?,
                mae: num(b + 3)?,
                rmse: num(b + 4)?,
                nse: num(b + 5)?,
                nrmse: num(b + 6)?,
            },
            reason: if has_reason { rec.get(b + 7).unwrap_or("").to_string() } else { String::new() },
        });
    }
    Ok((paths, rows))
}

/// Row indices, best first: finished `ok` rows with a finite loss by ascending loss
/// ([`Metric::loss`]), then the rest by case index.
pub fn rank(rows: &[CaseRow], metric: Metric) -> Vec<usize> {
    let key = |r: &CaseRow| {
        if r.status == "ok" {
            metric.loss(&r.stats)
        } else {
            f64::INFINITY
        }
    };
    let mut idx: Vec<usize> = (0..rows.len()).collect();
    idx.sort_by(|&a, &b| key(&rows[a]).total_cmp(&key(&rows[b])).then(rows[a].case.cmp(&rows[b].case)));
    idx
}

/// The ranking as a text table (at most `max` rows).
pub fn format_ranking(paths: &[String], rows: &[CaseRow], metric: Metric, max: usize) -> String {
    let mut s = format!(
        "ranking by {}{}:\n{:>4} {:>6}",
        metric.name(),
        if metric.larger_is_better() { " (larger is better)" } else { " (smaller is better)" },
        "rank",
        "case"
    );
    for p in paths {
        s += &format!(" {p:>16}");
    }
    s += &format!(" {:>7} {:>10}\n", "status", metric.name());
    for (k, &i) in rank(rows, metric).iter().take(max).enumerate() {
        let r = &rows[i];
        s += &format!("{:>4} {:>6}", k + 1, r.case);
        for v in &r.values {
            s += &format!(" {v:>16.6}");
        }
        s += &format!(" {:>7} {:>10.5}\n", r.status, metric.value(&r.stats));
    }
    s
}

/// Draws the sweep's figures into `plot_dir`: with two grid parameters a heat map of the
/// metric over them (`<metric>_map`); with one parameter the metric against it
/// (`<metric>_vs_param`); and for the best row the simulated series beside the measured one,
/// per objective (`best_<column>`). `best_dir` is the best row's run folder.
pub fn draw_plots(
    plot_dir: &Path,
    paths: &[String],
    grid: Option<&[Vec<f64>]>,
    rows: &[CaseRow],
    metric: Metric,
    objectives: &[ObjectiveSpec],
    best: Option<(&CaseRow, PathBuf)>,
) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let m = metric.name();
    if let (Some(g), 2) = (grid, paths.len()) {
        let (xs, ys) = (&g[0], &g[1]);
        let mut vals = vec![vec![f64::NAN; xs.len()]; ys.len()];
        for r in rows.iter().filter(|r| r.status == "ok") {
            let ix = xs.iter().position(|x| *x == r.values[0]);
            let iy = ys.iter().position(|y| *y == r.values[1]);
            if let (Some(ix), Some(iy)) = (ix, iy) {
                vals[iy][ix] = metric.value(&r.stats);
            }
        }
        if metric.larger_is_better() {
            // The heat map marks the minimum: show the loss 1 − metric.
            vals.iter_mut().flatten().for_each(|v| *v = 1.0 - *v);
        }
        let stem = plot_dir.join(format!("{m}_map"));
        let label = if metric.larger_is_better() { format!("1 - {m}") } else { m.to_string() };
        heat_map(&stem, &format!("{label} over the sweep"), &paths[0], &paths[1], xs, ys, &vals, &label)?;
        out.push(stem.with_extension("png"));
    }
    if paths.len() == 1 && rows.len() > 1 {
        let mut pts: Vec<(f64, f64)> =
            rows.iter().filter(|r| r.status == "ok").map(|r| (r.values[0], metric.value(&r.stats))).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let line = Line {
            label: m.into(),
            t: pts.iter().map(|p| p.0).collect(),
            v: pts.iter().map(|p| p.1).collect(),
            points: true,
        };
        let stem = plot_dir.join(format!("{m}_vs_param"));
        line_plot(&stem, &format!("{m} against {}", paths[0]), &paths[0], m, &[line])?;
        out.push(stem.with_extension("png"));
    }
    if let Some((row, dir)) = best {
        for o in objectives {
            let Ok(sim) = o.simulated(&dir) else { continue };
            let label: String =
                paths.iter().zip(&row.values).map(|(p, v)| format!("{p}={v:.4}")).collect::<Vec<_>>().join(", ");
            let lines = [
                Line {
                    label: format!("measured {}", o.data_column),
                    t: o.measured.t.clone(),
                    v: o.measured.v.clone(),
                    points: true,
                },
                Line {
                    label: format!("best (case {}): {label}", row.case),
                    t: sim.t.iter().map(|t| t * o.opts.time_scale + o.opts.time_shift).collect(),
                    v: sim.v.iter().map(|v| v * o.opts.value_scale).collect(),
                    points: false,
                },
            ];
            let name: String = o.sim_column.chars().map(|c| if c.is_alphanumeric() { c } else { '_' }).collect();
            let stem = plot_dir.join(format!("best_{name}"));
            line_plot(&stem, &format!("best run vs measured: {}", o.label()), "t", &o.sim_column, &lines)?;
            out.push(stem.with_extension("png"));
        }
    }
    Ok(out)
}

/// Checks that two tables have the same parameter columns.
pub fn check_same_columns(a: &[String], b: &[String], where_b: &Path) -> anyhow::Result<()> {
    if a != b {
        bail!("{}: parameter columns {b:?} conflict with {a:?} of the other shards", where_b.display());
    }
    Ok(())
}
