//! Comparison of simulated time series (wave gauges, dam-break fronts, …) with
//! laboratory measurements.
//!
//! The measured series is the reference: the simulated series is (optionally
//! rescaled and shifted, then) linearly interpolated at the measured sample
//! times, and goodness-of-fit statistics are computed over the common time
//! window. Missing values (`NaN`, written as empty CSV fields, e.g. by a gauge
//! that is dry) are skipped.

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A sampled time series. `v` may contain `NaN` for "no value" (dry gauge, missing
/// sample); such samples are skipped in comparisons.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Sample times.
    pub t: Vec<f64>,
    /// Sample values (`NaN` = no value).
    pub v: Vec<f64>,
}

/// Errors from reading and comparing series.
#[derive(Debug, Error)]
pub enum CompareError {
    /// The series file does not exist.
    #[error("series file not found: {}", path.display())]
    MissingFile {
        /// The path that was looked for.
        path: PathBuf,
    },
    /// Any other I/O failure while reading or writing a file.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The CSV structure itself is broken (e.g. an unterminated quote).
    #[error("malformed CSV in {} near line {line}: {source}", path.display())]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number in the file.
        line: usize,
        /// The underlying error.
        #[source]
        source: csv::Error,
    },
    /// The file has no header row (it is empty or only comments).
    #[error("{} has no header row (the file is empty or contains only comments)", path.display())]
    NoHeader {
        /// The file concerned.
        path: PathBuf,
    },
    /// A requested column is not in the header.
    #[error(
        "column '{column}' not found in {}; available columns: {}",
        path.display(),
        available.join(", ")
    )]
    UnknownColumn {
        /// The requested column name.
        column: String,
        /// The file concerned.
        path: PathBuf,
        /// The columns the header does have.
        available: Vec<String>,
    },
    /// A field could not be parsed as a number.
    #[error(
        "{}, line {line}, column '{column}': cannot parse '{value}' as a number",
        path.display()
    )]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number in the file.
        line: usize,
        /// The column name.
        column: String,
        /// The offending text.
        value: String,
    },
    /// The file has fewer than two data rows, too few to form a series.
    #[error("{} has {rows} data row(s); at least 2 are needed", path.display())]
    TooFewRows {
        /// The file concerned.
        path: PathBuf,
        /// The number of data rows found.
        rows: usize,
    },
    /// Fewer than two measured points fall inside the simulated time range with
    /// values on both sides.
    #[error(
        "measured and simulated series do not overlap: only {n} comparable point(s); \
         measured time range [{}, {}], simulated time range (after scaling/shift) [{}, {}]",
        obs_range.0, obs_range.1, sim_range.0, sim_range.1
    )]
    NoOverlap {
        /// Number of comparable points found.
        n: usize,
        /// (min, max) of the measured times.
        obs_range: (f64, f64),
        /// (min, max) of the transformed simulated times.
        sim_range: (f64, f64),
    },
    /// The comparison options are unusable (e.g. a non-positive time scale).
    #[error("invalid comparison options: {0}")]
    InvalidOptions(String),
    /// Writing `compare.json` failed.
    #[error("cannot serialise comparison results: {0}")]
    Json(#[from] serde_json::Error),
    /// Drawing a comparison plot failed.
    #[error("cannot draw plot {}: {message}", path.display())]
    Plot {
        /// The plot stem that was being drawn.
        path: PathBuf,
        /// The plotting error, as text.
        message: String,
    },
}

// ---------------------------------------------------------------------------
// CSV reading
// ---------------------------------------------------------------------------

/// A CSV file split into trimmed header names and raw (trimmed) data rows, with
/// the 1-based line number of each row in the original file.
#[derive(Debug, Clone)]
pub(crate) struct RawTable {
    pub path: PathBuf,
    pub header: Vec<String>,
    /// (line number, fields)
    pub rows: Vec<(usize, Vec<String>)>,
}

impl RawTable {
    /// Index of a column: exact match first, then a unique case-insensitive match
    /// (lab files often differ only in capitalisation from what users type).
    pub fn column_index(&self, name: &str) -> Result<usize, CompareError> {
        let name_t = name.trim();
        if let Some(i) = self.header.iter().position(|h| h == name_t) {
            return Ok(i);
        }
        let ci: Vec<usize> =
            self.header.iter().enumerate().filter(|(_, h)| h.eq_ignore_ascii_case(name_t)).map(|(i, _)| i).collect();
        if ci.len() == 1 {
            return Ok(ci[0]);
        }
        Err(CompareError::UnknownColumn {
            column: name.to_string(),
            path: self.path.clone(),
            available: self.header.clone(),
        })
    }

    /// The field of `row` in column `idx`; a missing trailing field reads as empty.
    pub fn field<'a>(&self, row: &'a [String], idx: usize) -> &'a str {
        row.get(idx).map(String::as_str).unwrap_or("")
    }

    /// Parse column `idx` as numbers; empty fields become NaN.
    pub fn numeric_column(&self, idx: usize) -> Result<Vec<f64>, CompareError> {
        self.rows
            .iter()
            .map(|(line, row)| {
                parse_value(self.field(row, idx)).ok_or_else(|| CompareError::Parse {
                    path: self.path.clone(),
                    line: *line,
                    column: self.header[idx].clone(),
                    value: self.field(row, idx).to_string(),
                })
            })
            .collect()
    }

    /// Like [`numeric_column`](Self::numeric_column) but unparsable fields become NaN
    /// (for plotting, where a partial figure beats no figure).
    pub fn numeric_column_lossy(&self, idx: usize) -> Vec<f64> {
        self.rows.iter().map(|(_, row)| parse_value(self.field(row, idx)).unwrap_or(f64::NAN)).collect()
    }
}

/// Empty → NaN; otherwise Rust float syntax (which also accepts `nan`, `inf`).
fn parse_value(s: &str) -> Option<f64> {
    let s = s.trim();
    if s.is_empty() {
        Some(f64::NAN)
    } else {
        s.parse::<f64>().ok()
    }
}

/// Read a CSV file with a header row. Lines whose first non-blank character is
/// `#` are comments wherever they are; blank lines are ignored.
pub(crate) fn read_table(path: &Path) -> Result<RawTable, CompareError> {
    let text = match fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            return Err(CompareError::MissingFile { path: path.to_path_buf() })
        }
        Err(e) => return Err(CompareError::Io { path: path.to_path_buf(), source: e }),
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);

    // Comments are removed before CSV parsing (rather than with the csv crate's
    // comment option) so that indented comments are recognised too; `line_of`
    // maps lines of the filtered text back to the file for error messages.
    let mut filtered = String::with_capacity(text.len());
    let mut line_of = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let tl = line.trim();
        if tl.is_empty() || tl.starts_with('#') {
            continue;
        }
        filtered.push_str(line.trim_end_matches('\r'));
        filtered.push('\n');
        line_of.push(i + 1);
    }
    let orig_line = |filtered_line: u64| -> usize {
        let k = (filtered_line.max(1) - 1) as usize;
        line_of.get(k).copied().unwrap_or(k + 1)
    };

    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(filtered.as_bytes());
    let mut header: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| orig_line(p.line())).unwrap_or(0);
            CompareError::Csv { path: path.to_path_buf(), line, source: e }
        })?;
        let line = rec.position().map(|p| orig_line(p.line())).unwrap_or(0);
        let fields: Vec<String> = rec.iter().map(|f| f.trim().to_string()).collect();
        if header.is_none() {
            header = Some(fields);
        } else {
            rows.push((line, fields));
        }
    }
    let header = header.ok_or_else(|| CompareError::NoHeader { path: path.to_path_buf() })?;
    Ok(RawTable { path: path.to_path_buf(), header, rows })
}

/// Read one series from a CSV file with a header row.
///
/// * `time_col`: the time column; `None` means the first column.
/// * `value_col`: the value column.
///
/// Lines starting with `#` are comments (before or after the header), empty
/// fields become `NaN`, whitespace around fields is ignored. Column names are
/// matched exactly, or case-insensitively when that is unambiguous.
pub fn read_series(path: &Path, time_col: Option<&str>, value_col: &str) -> Result<Series, CompareError> {
    let table = read_table(path)?;
    let ti = match time_col {
        Some(c) => table.column_index(c)?,
        None => 0,
    };
    let vi = table.column_index(value_col)?;
    if table.rows.len() < 2 {
        return Err(CompareError::TooFewRows { path: path.to_path_buf(), rows: table.rows.len() });
    }
    let t = table.numeric_column(ti)?;
    // A time-less sample cannot be placed on the axis: treat it as a parse error
    // rather than silently dropping it.
    if let Some(k) = t.iter().position(|x| x.is_nan()) {
        let (line, row) = &table.rows[k];
        return Err(CompareError::Parse {
            path: path.to_path_buf(),
            line: *line,
            column: table.header[ti].clone(),
            value: table.field(row, ti).to_string(),
        });
    }
    let v = table.numeric_column(vi)?;
    Ok(Series { t, v })
}

// ---------------------------------------------------------------------------
// Statistics
// ---------------------------------------------------------------------------

/// Goodness-of-fit statistics of a simulated series against a measured one.
///
/// Undefined values (e.g. `r` of a constant series) are `NaN`, which serialises
/// to JSON `null`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Number of (observed, simulated) pairs used.
    pub n: usize,
    /// Pearson correlation coefficient.
    pub r: f64,
    /// Mean absolute error, mean |s − o|.
    pub mae: f64,
    /// Root-mean-square error, sqrt(mean (s − o)²).
    pub rmse: f64,
    /// Nash–Sutcliffe efficiency, 1 − Σ(s − o)² / Σ(o − ō)².
    pub nse: f64,
    /// RMSE divided by the range of the measured values, max(o) − min(o).
    pub nrmse: f64,
}

/// Statistics of simulated values `sim` against observed values `obs`
/// (same length, paired by index). Pairs where either value is not finite are
/// skipped. With no usable pair every statistic is `NaN` and `n` is 0.
pub fn stats(obs: &[f64], sim: &[f64]) -> Stats {
    assert_eq!(obs.len(), sim.len(), "stats: obs and sim must have the same length");
    let pairs: Vec<(f64, f64)> =
        obs.iter().zip(sim).filter(|(o, s)| o.is_finite() && s.is_finite()).map(|(&o, &s)| (o, s)).collect();
    let n = pairs.len();
    if n == 0 {
        let nan = f64::NAN;
        return Stats { n, r: nan, mae: nan, rmse: nan, nse: nan, nrmse: nan };
    }
    let nf = n as f64;
    // Two-pass sums: the measured signals are small oscillations around a
    // possibly large offset, where one-pass variance formulas lose digits.
    let o_mean = pairs.iter().map(|p| p.0).sum::<f64>() / nf;
    let s_mean = pairs.iter().map(|p| p.1).sum::<f64>() / nf;
    let (mut sae, mut sse, mut soo, mut sss, mut sos) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut omin, mut omax) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(o, s) in &pairs {
        let d = s - o;
        sae += d.abs();
        sse += d * d;
        let (do_, ds) = (o - o_mean, s - s_mean);
        soo += do_ * do_;
        sss += ds * ds;
        sos += do_ * ds;
        omin = omin.min(o);
        omax = omax.max(o);
    }
    let rmse = (sse / nf).sqrt();
    let r = if soo > 0.0 && sss > 0.0 { sos / (soo * sss).sqrt() } else { f64::NAN };
    let nse = if soo > 0.0 { 1.0 - sse / soo } else { f64::NAN };
    let range = omax - omin;
    let nrmse = if range > 0.0 { rmse / range } else { f64::NAN };
    Stats { n, r, mae: sae / nf, rmse, nse, nrmse }
}

// ---------------------------------------------------------------------------
// Interpolation and comparison
// ---------------------------------------------------------------------------

/// Linear interpolation of `sim` at time `t`.
///
/// `sim.t` must be sorted ascending (duplicate times are allowed: at an exact
/// duplicate time the first finite value is used). Returns `None` outside
/// `[t_first, t_last]`, for a `NaN` `t`, or when a bracketing value is `NaN`.
pub fn interpolate_onto(sim: &Series, t: f64) -> Option<f64> {
    let ts = &sim.t;
    let n = ts.len().min(sim.v.len());
    if n == 0 || !t.is_finite() || t < ts[0] || t > ts[n - 1] {
        return None;
    }
    // First index with ts[k] >= t; exists because t <= ts[n-1].
    let k = ts[..n].partition_point(|&x| x < t);
    if ts[k] == t {
        return ts[k..n].iter().zip(&sim.v[k..n]).take_while(|(&x, _)| x == t).map(|(_, &v)| v).find(|v| v.is_finite());
    }
    // Here k >= 1 and ts[k-1] < t < ts[k], so the denominator is positive.
    let (t0, t1, v0, v1) = (ts[k - 1], ts[k], sim.v[k - 1], sim.v[k]);
    if !v0.is_finite() || !v1.is_finite() {
        return None;
    }
    let w = (t - t0) / (t1 - t0);
    Some(v0 + w * (v1 - v0))
}

/// How the simulated series is mapped onto the measured one before comparing.
///
/// Simulated time and value are transformed as `t' = t·time_scale + time_shift`,
/// `v' = v·value_scale` (e.g. `time_scale = sqrt(2g/a)` for a dimensionless time
/// `T = t·sqrt(2g/a)` when the measured series is dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompareOptions {
    /// Factor applied to simulated times (must be positive).
    pub time_scale: f64,
    /// Factor applied to simulated values.
    pub value_scale: f64,
    /// Added to the scaled simulated times, in measured time units.
    pub time_shift: f64,
    /// Also search for the single time lag that minimises the RMSE.
    pub fit_lag: bool,
}

impl Default for CompareOptions {
    fn default() -> Self {
        CompareOptions { time_scale: 1.0, value_scale: 1.0, time_shift: 0.0, fit_lag: false }
    }
}

/// Result of comparing one simulated series with one measured series.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Statistics with the options' transform and no fitted lag.
    pub stats: Stats,
    /// With `fit_lag`: the fitted lag (added to the transformed simulated time,
    /// in measured time units) and the statistics at that lag.
    pub lagged: Option<(f64, Stats)>,
    /// Measured times inside the transformed simulated time range.
    pub obs_t: Vec<f64>,
    /// Measured values at `obs_t`.
    pub obs_v: Vec<f64>,
    /// Transformed simulated values interpolated at `obs_t` (`NaN` where none).
    pub sim_at_obs: Vec<f64>,
}

/// Apply the options' transform to the simulated series, sorting by time if
/// needed (interpolation relies on ascending times).
fn transform(sim: &Series, opts: &CompareOptions) -> Result<Series, CompareError> {
    if !(opts.time_scale.is_finite() && opts.time_scale > 0.0) {
        return Err(CompareError::InvalidOptions(format!(
            "time_scale must be a positive number, got {}",
            opts.time_scale
        )));
    }
    if !opts.value_scale.is_finite() || !opts.time_shift.is_finite() {
        return Err(CompareError::InvalidOptions(format!(
            "value_scale and time_shift must be finite, got {} and {}",
            opts.value_scale, opts.time_shift
        )));
    }
    let mut pts: Vec<(f64, f64)> = sim
        .t
        .iter()
        .zip(&sim.v)
        .filter(|(t, _)| t.is_finite())
        .map(|(&t, &v)| (t * opts.time_scale + opts.time_shift, v * opts.value_scale))
        .collect();
    if !pts.windows(2).all(|w| w[0].0 <= w[1].0) {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    Ok(Series { t: pts.iter().map(|p| p.0).collect(), v: pts.iter().map(|p| p.1).collect() })
}

fn finite_range(xs: &[f64]) -> (f64, f64) {
    xs.iter().filter(|x| x.is_finite()).fold((f64::NAN, f64::NAN), |(lo, hi), &x| (x.min(lo), x.max(hi)))
}

/// Statistics of the (transformed) simulated series shifted by `lag`
/// (sim'(t) = sim(t − lag)) against the measured points.
fn stats_at_lag(obs: &Series, sim: &Series, lag: f64) -> Stats {
    let mut o = Vec::with_capacity(obs.t.len());
    let mut s = Vec::with_capacity(obs.t.len());
    for (&t, &v) in obs.t.iter().zip(&obs.v) {
        if !v.is_finite() {
            continue;
        }
        if let Some(x) = interpolate_onto(sim, t - lag) {
            o.push(v);
            s.push(x);
        }
    }
    stats(&o, &s)
}

/// Find the lag minimising the RMSE: a coarse scan over ±25 % of the measured
/// duration, then golden-section refinement around the best scan point.
fn fit_lag(obs: &Series, sim: &Series, n0: usize) -> (f64, Stats) {
    let (t0, t1) = finite_range(&obs.t);
    let dur = t1 - t0;
    // A lag that slides most of the record out of the window can produce a
    // spuriously small RMSE over a handful of points, so such lags are rejected.
    let min_n = (n0 / 2).max(2);
    let cost = |lag: f64| -> f64 {
        let st = stats_at_lag(obs, sim, lag);
        if st.n >= min_n && st.rmse.is_finite() {
            st.rmse
        } else {
            f64::INFINITY
        }
    };
    if dur.is_nan() || dur <= 0.0 {
        return (0.0, stats_at_lag(obs, sim, 0.0));
    }
    let half = 0.25 * dur;
    // Keep the scan cost bounded (~2e7 interpolations) for long records while
    // resolving wave periods for typical ones.
    let n_obs = obs.t.len().max(1);
    let n_scan = (20_000_000 / n_obs).clamp(201, 2001);
    let step = 2.0 * half / (n_scan - 1) as f64;
    let mut best: (f64, f64) = (0.0, cost(0.0));
    for i in 0..n_scan {
        let lag = -half + step * i as f64;
        let c = cost(lag);
        // Prefer the smaller |lag| on ties so a perfect match stays at 0.
        if c < best.1 || (c == best.1 && lag.abs() < best.0.abs()) {
            best = (lag, c);
        }
    }
    if best.1.is_finite() {
        // Golden-section search on [best − step, best + step].
        let g = (5f64.sqrt() - 1.0) / 2.0;
        let (mut a, mut b) = (best.0 - step, best.0 + step);
        let mut c = b - g * (b - a);
        let mut d = a + g * (b - a);
        let (mut fc, mut fd) = (cost(c), cost(d));
        let tol = 1e-10 * dur.max(f64::MIN_POSITIVE);
        for _ in 0..200 {
            if (b - a).abs() <= tol {
                break;
            }
            if fc < fd {
                b = d;
                d = c;
                fd = fc;
                c = b - g * (b - a);
                fc = cost(c);
            } else {
                a = c;
                c = d;
                fc = fd;
                d = a + g * (b - a);
                fd = cost(d);
            }
        }
        let mid = 0.5 * (a + b);
        let fm = cost(mid);
        if fm < best.1 {
            best = (mid, fm);
        }
    }
    (best.0, stats_at_lag(obs, sim, best.0))
}

/// Compare a simulated series with a measured one.
///
/// The simulated series is transformed according to `opts`, interpolated at the
/// measured times inside its time range (measured points outside it are
/// dropped), and [`Stats`] are computed. With `opts.fit_lag`, the lag `L` that
/// minimises the RMSE of sim(t − L) against the measurements is searched in
/// ±25 % of the measured duration and reported in [`Comparison::lagged`].
///
/// Errors with [`CompareError::NoOverlap`] when fewer than two points with finite
/// values on both sides overlap.
pub fn compare(obs: &Series, sim: &Series, opts: &CompareOptions) -> Result<Comparison, CompareError> {
    let simt = transform(sim, opts)?;
    let mut obs_t = Vec::new();
    let mut obs_v = Vec::new();
    let mut sim_at_obs = Vec::new();
    if let (Some(&lo), Some(&hi)) = (simt.t.first(), simt.t.last()) {
        for (&t, &v) in obs.t.iter().zip(&obs.v) {
            if t >= lo && t <= hi {
                obs_t.push(t);
                obs_v.push(v);
                sim_at_obs.push(interpolate_onto(&simt, t).unwrap_or(f64::NAN));
            }
        }
    }
    let st = stats(&obs_v, &sim_at_obs);
    if st.n < 2 {
        return Err(CompareError::NoOverlap {
            n: st.n,
            obs_range: finite_range(&obs.t),
            sim_range: finite_range(&simt.t),
        });
    }
    let lagged = if opts.fit_lag { Some(fit_lag(obs, &simt, st.n)) } else { None };
    Ok(Comparison { stats: st, lagged, obs_t, obs_v, sim_at_obs })
}

// ---------------------------------------------------------------------------
// Run-directory level entry point
// ---------------------------------------------------------------------------

/// One requested comparison: a measured column against a simulated column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareRequest {
    /// Measured-data CSV file.
    pub data: PathBuf,
    /// Value column in the measured file.
    pub column: String,
    /// Time column in the measured file (`None`: first column).
    pub data_time_column: Option<String>,
    /// Simulated CSV file, relative to the run directory (conventionally `gauges.csv`).
    pub sim_file: PathBuf,
    /// Value column in the simulated file.
    pub sim_column: String,
    /// Time column in the simulated file (`None`: first column).
    pub sim_time_column: Option<String>,
}

impl CompareRequest {
    /// A request against `gauges.csv` with first-column times on both sides.
    pub fn new(data: impl Into<PathBuf>, column: &str, sim_column: &str) -> Self {
        CompareRequest {
            data: data.into(),
            column: column.to_string(),
            data_time_column: None,
            sim_file: PathBuf::from("gauges.csv"),
            sim_column: sim_column.to_string(),
            sim_time_column: None,
        }
    }
}

/// One entry of `compare.json`.
///
/// Serialises with keys `data`, `column`, `sim_file`, `sim_column`, `n`, `r`,
/// `mae`, `rmse`, `nse`, `nrmse`, `options`, and with `fit_lag` also `lag` and
/// `lagged`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CompareEntry {
    /// Measured-data file, as given.
    pub data: String,
    /// Measured column.
    pub column: String,
    /// Simulated file, as given (relative to the run directory).
    pub sim_file: String,
    /// Simulated column.
    pub sim_column: String,
    /// Statistics without fitted lag.
    #[serde(flatten)]
    pub stats: Stats,
    /// The options used.
    pub options: CompareOptions,
    /// Fitted lag (only with `fit_lag`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lag: Option<f64>,
    /// Statistics at the fitted lag (only with `fit_lag`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lagged: Option<Stats>,
    /// Plot files written for this comparison (not part of the JSON).
    #[serde(skip)]
    pub plots: Vec<PathBuf>,
}

/// Make a string safe as a file-name component.
pub(crate) fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' })
        .collect();
    if s.is_empty() {
        "_".to_string()
    } else {
        s
    }
}

/// Read, compare and plot every request, then write `run_dir/compare.json`.
///
/// Measured paths are used as given (relative to the current directory);
/// `sim_file` is relative to `run_dir`. Plots go to
/// `run_dir/plots/compare_<sim_column>_vs_<column>.{png,svg}` (names sanitised
/// to `[A-Za-z0-9._-]`). The first failing request aborts with its error and
/// nothing is written for it.
pub fn run_compare(
    run_dir: &Path,
    reqs: &[CompareRequest],
    opts: &CompareOptions,
) -> Result<Vec<CompareEntry>, CompareError> {
    let plots_dir = run_dir.join("plots");
    let mut entries = Vec::with_capacity(reqs.len());
    for req in reqs {
        let obs = read_series(&req.data, req.data_time_column.as_deref(), &req.column)?;
        let sim_path = run_dir.join(&req.sim_file);
        let sim = read_series(&sim_path, req.sim_time_column.as_deref(), &req.sim_column)?;
        let cmp = compare(&obs, &sim, opts)?;

        fs::create_dir_all(&plots_dir).map_err(|e| CompareError::Io { path: plots_dir.clone(), source: e })?;
        let stem = plots_dir.join(format!("compare_{}_vs_{}", sanitize(&req.sim_column), sanitize(&req.column)));
        let plots = plot_comparison(&stem, req, &obs, &sim, opts, &cmp)?;

        entries.push(CompareEntry {
            data: req.data.display().to_string(),
            column: req.column.clone(),
            sim_file: req.sim_file.display().to_string(),
            sim_column: req.sim_column.clone(),
            stats: cmp.stats,
            options: *opts,
            lag: cmp.lagged.map(|l| l.0),
            lagged: cmp.lagged.map(|l| l.1),
            plots,
        });
    }
    let json_path = run_dir.join("compare.json");
    let json = serde_json::to_string_pretty(&entries)?;
    fs::write(&json_path, json + "\n").map_err(|e| CompareError::Io { path: json_path.clone(), source: e })?;
    Ok(entries)
}

fn plot_comparison(
    stem: &Path,
    req: &CompareRequest,
    obs: &Series,
    sim: &Series,
    opts: &CompareOptions,
    cmp: &Comparison,
) -> Result<Vec<PathBuf>, CompareError> {
    use crate::plot::{line_plot, Line};
    let simt = transform(sim, opts)?;
    let mut lines = vec![
        Line { label: format!("measured: {}", req.column), t: obs.t.clone(), v: obs.v.clone(), points: true },
        Line { label: format!("simulated: {}", req.sim_column), t: simt.t.clone(), v: simt.v.clone(), points: false },
    ];
    if let Some((lag, _)) = cmp.lagged {
        lines.push(Line {
            label: format!("simulated, lag {lag:+.4}"),
            t: simt.t.iter().map(|t| t + lag).collect(),
            v: simt.v.clone(),
            points: false,
        });
    }
    let s = &cmp.stats;
    let title =
        format!("{} vs {}: r = {:.3}, NSE = {:.3}, RMSE = {:.3e}", req.sim_column, req.column, s.r, s.nse, s.rmse);
    let xlabel = if opts.time_scale != 1.0 || opts.time_shift != 0.0 {
        format!("time (t·{} + {})", fmt_num(opts.time_scale), fmt_num(opts.time_shift))
    } else {
        "time t".to_string()
    };
    let ylabel = if opts.value_scale != 1.0 {
        format!("{} (simulated ×{})", req.column, fmt_num(opts.value_scale))
    } else {
        req.column.clone()
    };
    line_plot(stem, &title, &xlabel, &ylabel, &lines)
        .map_err(|e| CompareError::Plot { path: stem.to_path_buf(), message: format!("{e:#}") })?;
    let mut png = stem.as_os_str().to_owned();
    png.push(".png");
    let mut svg = stem.as_os_str().to_owned();
    svg.push(".svg");
    Ok(vec![PathBuf::from(png), PathBuf::from(svg)])
}

fn fmt_num(x: f64) -> String {
    format!("{}", (x * 1e6).round() / 1e6)
}

struct Num(f64);
impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let w = f.width().unwrap_or(0);
        let x = self.0;
        let s = if x.is_nan() {
            "-".to_string()
        } else if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
            format!("{x:.3e}")
        } else {
            format!("{x:.4}")
        };
        write!(f, "{s:>w$}")
    }
}

/// A plain-text table of the comparison results, one row per entry (plus a
/// "lagged" row per entry when a lag was fitted), for printing to a terminal.
pub fn format_table(entries: &[CompareEntry]) -> String {
    let names: Vec<String> = entries.iter().map(|e| format!("{} vs {}", e.sim_column, e.column)).collect();
    let wname = names.iter().map(|s| s.chars().count()).max().unwrap_or(0).max(6);
    let any_lag = entries.iter().any(|e| e.lag.is_some());
    let mut out = format!(
        "{:<wname$}  {:>6}  {:>10}  {:>10}  {:>10}  {:>10}  {:>10}",
        "series", "n", "r", "MAE", "RMSE", "NSE", "NRMSE"
    );
    if any_lag {
        out.push_str(&format!("  {:>10}", "lag"));
    }
    out.push('\n');
    let row = |out: &mut String, name: &str, s: &Stats, lag: Option<f64>| {
        out.push_str(&format!(
            "{:<wname$}  {:>6}  {:>10}  {:>10}  {:>10}  {:>10}  {:>10}",
            name,
            s.n,
            Num(s.r),
            Num(s.mae),
            Num(s.rmse),
            Num(s.nse),
            Num(s.nrmse)
        ));
        if let Some(l) = lag {
            out.push_str(&format!("  {:>10}", Num(l)));
        }
        out.push('\n');
    };
    for (e, name) in entries.iter().zip(&names) {
        row(&mut out, name, &e.stats, None);
        if let (Some(lag), Some(ls)) = (e.lag, &e.lagged) {
            row(&mut out, "  (lagged)", ls, Some(lag));
        }
    }
    out
}

// ---------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("slidewave_compare_{}_{}", name, std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    #[test]
    fn stats_hand_computed() {
        // o = 1,2,3,4; s = 1.5,2,2.5,5 → d = 0.5,0,-0.5,1
        let o = [1.0, 2.0, 3.0, 4.0];
        let s = [1.5, 2.0, 2.5, 5.0];
        let st = stats(&o, &s);
        assert_eq!(st.n, 4);
        assert!(close(st.mae, 0.5));
        assert!(close(st.rmse, 0.375f64.sqrt()));
        // Σd² = 1.5, Σ(o-ō)² = 5
        assert!(close(st.nse, 0.7));
        assert!(close(st.nrmse, 0.375f64.sqrt() / 3.0));
        // cov sum 5.5, Σ(s-s̄)² = 7.25 → r = 5.5/sqrt(36.25) = 11/sqrt(145)
        assert!(close(st.r, 11.0 / 145f64.sqrt()));
    }

    #[test]
    fn stats_skip_nan() {
        let o = [1.0, f64::NAN, 2.0, 3.0, 4.0];
        let s = [1.5, 7.0, 2.0, 2.5, 5.0];
        let st = stats(&o, &s);
        assert_eq!(st.n, 4);
        assert!(close(st.nse, 0.7));
        let st0 = stats(&[f64::NAN], &[1.0]);
        assert_eq!(st0.n, 0);
        assert!(st0.rmse.is_nan());
    }

    #[test]
    fn identical_series_perfect() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let v: Vec<f64> = t.iter().map(|t| (t * 1.7).sin() + 0.2 * t).collect();
        let s = Series { t: t.clone(), v: v.clone() };
        let c = compare(&s, &s, &CompareOptions::default()).unwrap();
        assert_eq!(c.stats.n, 50);
        assert!(close(c.stats.r, 1.0));
        assert!(close(c.stats.nse, 1.0));
        assert_eq!(c.stats.mae, 0.0);
        assert_eq!(c.stats.rmse, 0.0);
        assert_eq!(c.stats.nrmse, 0.0);
        let st = stats(&v, &v);
        assert!(close(st.r, 1.0) && st.rmse == 0.0 && st.nse == 1.0);
    }

    #[test]
    fn interpolation_hand_calc() {
        let s = Series { t: vec![0.0, 1.0, 3.0], v: vec![0.0, 2.0, -2.0] };
        assert_eq!(interpolate_onto(&s, 0.0), Some(0.0));
        assert_eq!(interpolate_onto(&s, 0.25), Some(0.5));
        assert_eq!(interpolate_onto(&s, 1.0), Some(2.0));
        // between (1,2) and (3,-2): 2 + (1.5/2)(-4) = -1
        assert_eq!(interpolate_onto(&s, 2.5), Some(-1.0));
        assert_eq!(interpolate_onto(&s, 3.0), Some(-2.0));
        assert_eq!(interpolate_onto(&s, 3.0001), None);
        assert_eq!(interpolate_onto(&s, -1e-9), None);
        assert_eq!(interpolate_onto(&s, f64::NAN), None);
        let g = Series { t: vec![0.0, 1.0, 2.0, 2.0, 3.0], v: vec![0.0, f64::NAN, 5.0, 6.0, 7.0] };
        assert_eq!(interpolate_onto(&g, 0.5), None);
        assert_eq!(interpolate_onto(&g, 1.5), None);
        assert_eq!(interpolate_onto(&g, 0.0), Some(0.0));
        assert_eq!(interpolate_onto(&g, 2.0), Some(5.0));
        assert_eq!(interpolate_onto(&g, 2.5), Some(6.5));
    }

    #[test]
    fn transform_applied() {
        // sim in "seconds" and value half-size; scale onto obs.
        let obs = Series { t: vec![0.0, 2.0, 4.0, 6.0], v: vec![0.0, 2.0, 4.0, 6.0] };
        let sim = Series { t: vec![-1.0, 0.0, 1.0, 2.0, 3.0], v: vec![-1.0, 0.0, 1.0, 2.0, 3.0] };
        let opts = CompareOptions { time_scale: 2.0, value_scale: 2.0, time_shift: 0.0, fit_lag: false };
        let c = compare(&obs, &sim, &opts).unwrap();
        assert_eq!(c.stats.n, 4);
        assert_eq!(c.stats.rmse, 0.0);
        // shift pushes the sim beyond the last obs point: that point is dropped
        let opts = CompareOptions { time_shift: -1.0, ..opts };
        let c = compare(&obs, &sim, &opts).unwrap();
        assert_eq!(c.obs_t, vec![0.0, 2.0, 4.0]);
        // t' = 2t - 1: obs t = 0 ↔ sim t = 0.5 → v = 0.5 → v' = 1
        assert_eq!(c.sim_at_obs, vec![1.0, 3.0, 5.0]);
    }

    #[test]
    fn fit_lag_recovers_shift() {
        // A wave packet (non-periodic, so the best lag is unique), measured on a
        // 0.01 grid; the simulation arrives 0.3 early on a different 0.007 grid.
        let f = |t: f64| (-((t - 5.0) / 1.5).powi(2)).exp() * (2.0 * std::f64::consts::PI * t / 1.3).sin();
        let shift = 0.3;
        let ot: Vec<f64> = (0..=1000).map(|i| i as f64 * 0.01).collect();
        let obs = Series { v: ot.iter().map(|&t| f(t)).collect(), t: ot };
        let st: Vec<f64> = (0..=1500).map(|i| i as f64 * 0.007 - 0.5).collect();
        let sim = Series { v: st.iter().map(|&t| f(t + shift)).collect(), t: st };
        let opts = CompareOptions { fit_lag: true, ..Default::default() };
        let c = compare(&obs, &sim, &opts).unwrap();
        let (lag, ls) = c.lagged.unwrap();
        assert!((lag - shift).abs() < 1e-3, "lag = {lag}");
        assert!(ls.rmse < c.stats.rmse * 0.05, "lagged {} vs {}", ls.rmse, c.stats.rmse);
        assert!(ls.nse > 0.999);
        // And a plain sine, shifted.
        let ot: Vec<f64> = (0..=2000).map(|i| i as f64 * 0.005).collect();
        let g = |t: f64| (2.0 * std::f64::consts::PI * t / 7.0).sin();
        let obs = Series { v: ot.iter().map(|&t| g(t)).collect(), t: ot.clone() };
        let sim = Series { v: ot.iter().map(|&t| g(t - 0.42)).collect(), t: ot };
        let (lag, _) = compare(&obs, &sim, &opts).unwrap().lagged.unwrap();
        assert!((lag + 0.42).abs() < 1e-3, "lag = {lag}");
    }

    #[test]
    fn read_with_comments_and_empty_fields() {
        let d = tmpdir("read");
        let p = d.join("g.csv");
        fs::write(
            &p,
            "# lab gauge file\n  # indented comment\ntime , eta1, eta2\n# after header\n0.0, 0.1, \n\n0.5 ,,0.3\n1.0, 0.2, 0.4\r\n# trailing\n",
        )
        .unwrap();
        let s = read_series(&p, None, "eta1").unwrap();
        assert_eq!(s.t, vec![0.0, 0.5, 1.0]);
        assert_eq!(s.v[0], 0.1);
        assert!(s.v[1].is_nan());
        assert_eq!(s.v[2], 0.2);
        let s2 = read_series(&p, Some("time"), "ETA2").unwrap();
        assert!(s2.v[0].is_nan());
        assert_eq!(&s2.v[1..], &[0.3, 0.4]);
        fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn read_errors() {
        let d = tmpdir("err");
        let missing = d.join("nope.csv");
        let e = read_series(&missing, None, "x").unwrap_err();
        assert!(matches!(e, CompareError::MissingFile { .. }));
        assert!(e.to_string().contains("nope.csv"));

        let p = d.join("a.csv");
        fs::write(&p, "t,a,b\n0,1,2\n1,2,3\n").unwrap();
        let e = read_series(&p, None, "c").unwrap_err();
        assert!(matches!(e, CompareError::UnknownColumn { .. }));
        let m = e.to_string();
        assert!(m.contains("'c'") && m.contains("a.csv") && m.contains("t, a, b"), "{m}");
        let e = read_series(&p, Some("time"), "a").unwrap_err();
        assert!(matches!(e, CompareError::UnknownColumn { ref column, .. } if column == "time"));

        let p = d.join("bad.csv");
        fs::write(&p, "# c\nt,a\n0,1\n1,x1\n").unwrap();
        let e = read_series(&p, None, "a").unwrap_err();
        match &e {
            CompareError::Parse { line, column, value, .. } => {
                assert_eq!(*line, 4);
                assert_eq!(column, "a");
                assert_eq!(value, "x1");
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(e.to_string().contains("line 4"));

        let p = d.join("short.csv");
        fs::write(&p, "t,a\n# only one row\n0,1\n").unwrap();
        let e = read_series(&p, None, "a").unwrap_err();
        assert!(matches!(e, CompareError::TooFewRows { rows: 1, .. }));

        let p = d.join("empty.csv");
        fs::write(&p, "# nothing\n").unwrap();
        assert!(matches!(read_series(&p, None, "a").unwrap_err(), CompareError::NoHeader { .. }));

        let obs = Series { t: vec![0.0, 1.0, 2.0], v: vec![1.0, 2.0, 3.0] };
        let sim = Series { t: vec![5.0, 6.0], v: vec![1.0, 2.0] };
        let e = compare(&obs, &sim, &CompareOptions::default()).unwrap_err();
        assert!(matches!(e, CompareError::NoOverlap { n: 0, .. }));
        assert!(e.to_string().contains("[0, 2]") && e.to_string().contains("[5, 6]"), "{e}");
        let bad = CompareOptions { time_scale: 0.0, ..Default::default() };
        assert!(matches!(compare(&obs, &obs, &bad).unwrap_err(), CompareError::InvalidOptions(_)));
        fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn run_compare_writes_json_and_plots() {
        let d = tmpdir("run");
        let mut g = String::from("t,g1,g2\n");
        for i in 0..=200 {
            let t = i as f64 * 0.05;
            let dry = if (40..60).contains(&i) { String::new() } else { format!("{}", (t * 2.0).sin() * 0.01) };
            g.push_str(&format!("{t},{},{dry}\n", (t * 2.0).sin() * 0.01));
        }
        fs::write(d.join("gauges.csv"), g).unwrap();
        let mut m = String::from("# measured\ntime,WG1\n");
        for i in 0..=90 {
            let t = 0.5 + i as f64 * 0.1;
            m.push_str(&format!("{t},{}\n", ((t - 0.1) * 2.0).sin() * 0.01));
        }
        let data = d.join("lab.csv");
        fs::write(&data, m).unwrap();
        let reqs = vec![
            CompareRequest::new(&data, "WG1", "g1"),
            CompareRequest {
                sim_column: "g2".into(),
                data_time_column: Some("time".into()),
                ..CompareRequest::new(&data, "WG1", "g1")
            },
        ];
        let opts = CompareOptions { fit_lag: true, ..Default::default() };
        let entries = run_compare(&d, &reqs, &opts).unwrap();
        assert_eq!(entries.len(), 2);
        assert!((entries[0].lag.unwrap() - 0.1).abs() < 1e-3, "{:?}", entries[0].lag);
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(d.join("compare.json")).unwrap()).unwrap();
        let arr = json.as_array().unwrap();
        assert_eq!(arr.len(), 2);
        for key in [
            "data",
            "column",
            "sim_file",
            "sim_column",
            "n",
            "r",
            "mae",
            "rmse",
            "nse",
            "nrmse",
            "options",
            "lag",
            "lagged",
        ] {
            assert!(arr[0].get(key).is_some(), "missing key {key}");
        }
        assert_eq!(arr[0]["options"]["fit_lag"], serde_json::json!(true));
        assert_eq!(arr[0]["sim_file"], serde_json::json!("gauges.csv"));
        for ext in ["png", "svg"] {
            let p = d.join("plots").join(format!("compare_g2_vs_WG1.{ext}"));
            assert!(fs::metadata(&p).unwrap().len() > 0);
        }
        let table = format_table(&entries);
        assert!(table.contains("g1 vs WG1") && table.contains("(lagged)"), "{table}");
        // Without fit_lag the lag keys are absent.
        run_compare(&d, &reqs[..1], &CompareOptions::default()).unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(d.join("compare.json")).unwrap()).unwrap();
        assert!(json[0].get("lag").is_none() && json[0].get("lagged").is_none());
        fs::remove_dir_all(&d).ok();
    }
}
