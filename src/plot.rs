//! Figures of simulation output and comparisons, written as PNG and SVG.
//!
//! Text is rendered with a DejaVu Sans font embedded in the binary (see
//! `assets/fonts/`), so plotting works on machines without system fonts
//! (CI containers, clusters).

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, bail, Context};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::compare::{read_table, sanitize, RawTable};

static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";
const SIZE: (u32, u32) = (1000, 620);

/// Register the embedded font once, under the family names plotters' defaults
/// ask for (mesh and legend labels use "sans-serif" unless told otherwise).
fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for name in ["sans-serif", "serif", "monospace"] {
            // The font is compiled in and known-good; failure would be a build
            // defect, reported when text is first drawn.
            let _ = plotters::style::register_font(name, FontStyle::Normal, FONT_BYTES);
        }
    });
}

/// Turn plotters' backend-generic errors into anyhow errors.
trait PlotResult<T> {
    fn pe(self) -> anyhow::Result<T>;
}
impl<T, E: std::fmt::Display> PlotResult<T> for Result<T, E> {
    fn pe(self) -> anyhow::Result<T> {
        self.map_err(|e| anyhow!("plotting failed: {e}"))
    }
}

/// Something that can be drawn onto any plotters backend, so that the PNG and
/// the SVG come from the same drawing code.
trait Figure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()>;
}

fn with_ext(stem: &Path, ext: &str) -> PathBuf {
    // Appending (not `with_extension`) keeps stems like "gauge_x1.5" intact.
    let mut s = stem.as_os_str().to_owned();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Write `<stem>.png` and `<stem>.svg`; returns both paths.
fn save<F: Figure>(stem: &Path, fig: &F) -> anyhow::Result<Vec<PathBuf>> {
    ensure_font();
    if let Some(parent) = stem.parent() {
        if !parent.as_os_str().is_empty() {
            fs::create_dir_all(parent).with_context(|| format!("cannot create directory {}", parent.display()))?;
        }
    }
    let png = with_ext(stem, "png");
    {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        fig.draw(&root).with_context(|| format!("drawing {}", png.display()))?;
        root.present().pe().with_context(|| format!("writing {}", png.display()))?;
    }
    let svg = with_ext(stem, "svg");
    {
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        fig.draw(&root).with_context(|| format!("drawing {}", svg.display()))?;
        root.present().pe().with_context(|| format!("writing {}", svg.display()))?;
    }
    Ok(vec![png, svg])
}

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Axis range of finite values with a 5 % margin; degenerate ranges are widened
/// so that plotters always gets a non-empty interval.
fn padded_range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) =
        vals.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(x), h.max(x)));
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    let span = hi - lo;
    if span > 0.0 {
        Some((lo - 0.05 * span, hi + 0.05 * span))
    } else {
        let d = if lo != 0.0 { 0.05 * lo.abs() } else { 1e-3 };
        Some((lo - d, hi + d))
    }
}

// ---------------------------------------------------------------------------
// Line plots
// ---------------------------------------------------------------------------

/// One data series of a [`line_plot`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// Abscissae.
    pub t: Vec<f64>,
    /// Ordinates; `NaN` leaves a gap.
    pub v: Vec<f64>,
    /// Draw markers instead of a line (e.g. for measured samples).
    pub points: bool,
}

struct LinePlot<'a> {
    title: &'a str,
    xlabel: &'a str,
    ylabel: &'a str,
    lines: &'a [Line],
}

impl Figure for LinePlot<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        root.fill(&WHITE).pe()?;
        let finite_pairs =
            || self.lines.iter().flat_map(|l| l.t.iter().zip(&l.v).filter(|(t, v)| t.is_finite() && v.is_finite()));
        // Fall back to the time extent alone for all-NaN data (a gauge that
        // stayed dry) so the figure still shows the empty record.
        let xr = padded_range(finite_pairs().map(|p| *p.0))
            .or_else(|| padded_range(self.lines.iter().flat_map(|l| l.t.iter().copied())))
            .ok_or_else(|| anyhow!("no finite data to plot for '{}'", self.title))?;
        let yr = padded_range(finite_pairs().map(|p| *p.1)).unwrap_or((-1.0, 1.0));

        let mut chart = ChartBuilder::on(root)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .pe()?;
        chart
            .configure_mesh()
            .x_desc(self.xlabel)
            .y_desc(self.ylabel)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .pe()?;

        let mut any_label = false;
        for (i, line) in self.lines.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let mut labelled = false;
            let label = line.label.clone();
            if line.points {
                let pts: Vec<(f64, f64)> = line
                    .t
                    .iter()
                    .zip(&line.v)
                    .filter(|(t, v)| t.is_finite() && v.is_finite())
                    .map(|(&t, &v)| (t, v))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let ann = chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled()))).pe()?;
                if !label.is_empty() {
                    ann.label(label).legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
                    any_label = true;
                }
                continue;
            }
            // Split at non-finite samples so that gaps (dry periods) stay gaps.
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for (&t, &v) in line.t.iter().zip(&line.v) {
                if t.is_finite() && v.is_finite() {
                    segments.last_mut().unwrap().push((t, v));
                } else if !segments.last().unwrap().is_empty() {
                    segments.push(Vec::new());
                }
            }
            for seg in segments.into_iter().filter(|s| !s.is_empty()) {
                let style = color.stroke_width(2);
                let ann = if seg.len() == 1 {
                    // An isolated sample would be invisible as a line.
                    chart.draw_series(seg.into_iter().map(|p| Circle::new(p, 2, color.filled()))).pe()?
                } else {
                    chart.draw_series(LineSeries::new(seg, style)).pe()?
                };
                if !labelled && !label.is_empty() {
                    ann.label(label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                    labelled = true;
                    any_label = true;
                }
            }
        }
        if any_label {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 14))
                .draw()
                .pe()?;
        }
        Ok(())
    }
}

/// Draw `lines` into `<path_stem>.png` and `<path_stem>.svg`.
///
/// Axis ranges span the finite data with a 5 % margin; `NaN` values break a
/// line into separate segments; lines with `points` are drawn as markers; a
/// legend lists every non-empty label. Parent directories are created.
pub fn line_plot(path_stem: &Path, title: &str, xlabel: &str, ylabel: &str, lines: &[Line]) -> anyhow::Result<()> {
    save(path_stem, &LinePlot { title, xlabel, ylabel, lines }).map(|_| ())
}

// ---------------------------------------------------------------------------
// Heat map
// ---------------------------------------------------------------------------

/// Viridis colour map sampled at nine anchors, linearly interpolated.
fn viridis(x: f64) -> RGBColor {
    const A: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let x = if x.is_finite() { x.clamp(0.0, 1.0) } else { 0.0 };
    let f = x * (A.len() - 1) as f64;
    let i = (f.floor() as usize).min(A.len() - 2);
    let w = f - i as f64;
    let lerp = |a: u8, b: u8| (a as f64 + w * (b as f64 - a as f64)).round() as u8;
    RGBColor(lerp(A[i].0, A[i + 1].0), lerp(A[i].1, A[i + 1].1), lerp(A[i].2, A[i + 1].2))
}

/// Cell edges around (sorted or unsorted) cell centres: midpoints between
/// neighbours, extrapolated by half a spacing at the ends.
fn cell_edges(c: &[f64]) -> Vec<(f64, f64)> {
    let n = c.len();
    if n == 1 {
        let h = if c[0] != 0.0 { 0.5 * c[0].abs() } else { 0.5 };
        return vec![(c[0] - h, c[0] + h)];
    }
    (0..n)
        .map(|i| {
            let lo = if i == 0 { c[0] - 0.5 * (c[1] - c[0]) } else { 0.5 * (c[i - 1] + c[i]) };
            let hi = if i == n - 1 { c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]) } else { 0.5 * (c[i] + c[i + 1]) };
            (lo.min(hi), lo.max(hi))
        })
        .collect()
}

struct HeatMap<'a> {
    title: &'a str,
    xlabel: &'a str,
    ylabel: &'a str,
    xs: &'a [f64],
    ys: &'a [f64],
    values: &'a [Vec<f64>],
    colorbar_label: &'a str,
}

impl Figure for HeatMap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        root.fill(&WHITE).pe()?;
        let xe = cell_edges(self.xs);
        let ye = cell_edges(self.ys);
        let vals = || self.values.iter().flat_map(|r| r.iter().copied()).filter(|v| v.is_finite());
        let (vmin, vmax) = vals().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)));
        let (vmin, vmax) = if vmin <= vmax { (vmin, vmax) } else { (0.0, 1.0) };
        let vspan = if vmax > vmin { vmax - vmin } else { 1.0 };
        let xr = (
            xe.iter().map(|e| e.0).fold(f64::INFINITY, f64::min),
            xe.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max),
        );
        let yr = (
            ye.iter().map(|e| e.0).fold(f64::INFINITY, f64::min),
            ye.iter().map(|e| e.1).fold(f64::NEG_INFINITY, f64::max),
        );

        let (main, bar) = root.split_horizontally(SIZE.0 - 140);
        let mut chart = ChartBuilder::on(&main)
            .caption(self.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .pe()?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(self.xlabel)
            .y_desc(self.ylabel)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .pe()?;

        let mut min_cell: Option<(usize, usize, f64)> = None;
        let mut cells = Vec::new();
        for (iy, row) in self.values.iter().enumerate().take(ye.len()) {
            for (ix, &v) in row.iter().enumerate().take(xe.len()) {
                let color = if v.is_finite() {
                    if min_cell.is_none_or(|m| v < m.2) {
                        min_cell = Some((ix, iy, v));
                    }
                    viridis((v - vmin) / vspan)
                } else {
                    RGBColor(200, 200, 200)
                };
                cells.push(Rectangle::new([(xe[ix].0, ye[iy].0), (xe[ix].1, ye[iy].1)], color.filled()));
            }
        }
        chart.draw_series(cells).pe()?;
        if let Some((ix, iy, v)) = min_cell {
            let p = (self.xs[ix], self.ys[iy]);
            chart
                .draw_series(std::iter::once(Cross::new(p, 9, RED.stroke_width(3))))
                .pe()?
                .label(format!("minimum {v:.4} at ({:.4}, {:.4})", p.0, p.1))
                .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FONT, 14))
                .draw()
                .pe()?;
        }

        // Colour bar: a chart whose y axis is the value axis.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(50)
            .margin_bottom(62)
            .margin_right(12)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..1.0, vmin..(vmin + vspan))
            .pe()?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(self.colorbar_label)
            .label_style((FONT, 12))
            .axis_desc_style((FONT, 14))
            .draw()
            .pe()?;
        let nb = 100;
        cb.draw_series((0..nb).map(|i| {
            let a = vmin + vspan * i as f64 / nb as f64;
            let b = vmin + vspan * (i + 1) as f64 / nb as f64;
            Rectangle::new([(0.0, a), (1.0, b)], viridis((i as f64 + 0.5) / nb as f64).filled())
        }))
        .pe()?;
        Ok(())
    }
}

/// Draw a heat map of `values[iy][ix]` on cell centres `xs` × `ys` into
/// `<path_stem>.png` and `<path_stem>.svg`, with a colour bar and the minimum
/// marked by a red cross (useful for parameter sweeps of an error measure).
/// Non-finite cells are grey.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    path_stem: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    xs: &[f64],
    ys: &[f64],
    values: &[Vec<f64>],
    colorbar_label: &str,
) -> anyhow::Result<()> {
    if xs.is_empty() || ys.is_empty() {
        bail!("heat map '{title}': empty axis ({} x values, {} y values)", xs.len(), ys.len());
    }
    if values.len() != ys.len() || values.iter().any(|r| r.len() != xs.len()) {
        bail!("heat map '{title}': values must be {} rows of {} (values[iy][ix])", ys.len(), xs.len());
    }
    if xs.iter().chain(ys).any(|v| !v.is_finite()) {
        bail!("heat map '{title}': non-finite axis value");
    }
    save(path_stem, &HeatMap { title, xlabel, ylabel, xs, ys, values, colorbar_label }).map(|_| ())
}

// ---------------------------------------------------------------------------
// Run directory figures
// ---------------------------------------------------------------------------

fn table(path: &Path) -> anyhow::Result<RawTable> {
    read_table(path).map_err(|e| anyhow!("{e}"))
}

/// Lines for every named column of `tab` except `skip`, against the first column.
fn columns_vs_time(tab: &RawTable, skip: &[&str]) -> Vec<Line> {
    let t = tab.numeric_column_lossy(0);
    tab.header
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, h)| !h.is_empty() && !skip.contains(&h.as_str()))
        .map(|(i, h)| Line { label: h.clone(), t: t.clone(), v: tab.numeric_column_lossy(i), points: false })
        .collect()
}

fn plot_lines(
    out: &mut Vec<PathBuf>,
    stem: PathBuf,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    lines: &[Line],
) -> anyhow::Result<()> {
    if lines.is_empty() {
        return Ok(());
    }
    out.extend(save(&stem, &LinePlot { title, xlabel, ylabel, lines })?);
    Ok(())
}

fn force_label(name: &str) -> String {
    let kind = match name.split('_').next().unwrap_or("") {
        "fp" => Some("pressure"),
        "fv" => Some("viscous"),
        "fc" => Some("contact"),
        "ff" => Some("friction"),
        "fg" => Some("gravity"),
        _ => None,
    };
    match kind {
        Some(k) => format!("{name} ({k})"),
        None => name.to_string(),
    }
}

fn plot_bodies(path: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let tab = table(path)?;
    let col = |name: &str| tab.header.iter().position(|h| h == name);
    let ti = col("t").unwrap_or(0);
    let bi = col("body");
    // Group rows by body name, keeping first-appearance order.
    let mut names: Vec<String> = Vec::new();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (k, (_, row)) in tab.rows.iter().enumerate() {
        let name = bi.map(|i| tab.field(row, i).to_string()).unwrap_or_else(|| "body".into());
        match names.iter().position(|n| *n == name) {
            Some(g) => groups[g].push(k),
            None => {
                names.push(name);
                groups.push(vec![k]);
            }
        }
    }
    let all: Vec<Vec<f64>> = (0..tab.header.len()).map(|i| tab.numeric_column_lossy(i)).collect();
    const KNOWN: [&str; 8] = ["t", "body", "x", "y", "angle", "vx", "vy", "omega"];
    for (name, rows) in names.iter().zip(&groups) {
        let pick = |i: usize| -> Vec<f64> { rows.iter().map(|&k| all[i][k]).collect() };
        let t = pick(ti);
        let line = |label: &str, i: usize| Line { label: label.into(), t: t.clone(), v: pick(i), points: false };
        let base = format!("body_{}", sanitize(name));
        let stem = |what: &str| dir.join(format!("{base}_{what}"));

        let pos: Vec<Line> = ["x", "y"].iter().filter_map(|c| col(c).map(|i| line(c, i))).collect();
        plot_lines(out, stem("position"), &format!("body {name}: position"), "t (s)", "position (m)", &pos)?;

        let mut vel: Vec<Line> = Vec::new();
        if let (Some(ix), Some(iy)) = (col("vx"), col("vy")) {
            let (vx, vy) = (pick(ix), pick(iy));
            vel.push(Line {
                label: "|v|".into(),
                t: t.clone(),
                v: vx.iter().zip(&vy).map(|(a, b)| a.hypot(*b)).collect(),
                points: false,
            });
        }
        vel.extend(["vx", "vy"].iter().filter_map(|c| col(c).map(|i| line(c, i))));
        plot_lines(out, stem("speed"), &format!("body {name}: velocity"), "t (s)", "velocity (m/s)", &vel)?;

        let rot: Vec<Line> = [("angle", "angle (rad)"), ("omega", "ω (rad/s)")]
            .iter()
            .filter_map(|(c, l)| col(c).map(|i| line(l, i)))
            .collect();
        plot_lines(out, stem("rotation"), &format!("body {name}: rotation"), "t (s)", "angle (rad), ω (rad/s)", &rot)?;

        let extra: Vec<(usize, &String)> = tab
            .header
            .iter()
            .enumerate()
            .filter(|(i, h)| !h.is_empty() && *i != ti && !KNOWN.contains(&h.as_str()))
            .collect();
        let forces: Vec<Line> = extra
            .iter()
            .filter(|(_, h)| h.starts_with('f') || h.starts_with('F'))
            .map(|(i, h)| line(&force_label(h), *i))
            .collect();
        plot_lines(
            out,
            stem("forces"),
            &format!("body {name}: forces"),
            "t (s)",
            "force per unit width (N/m)",
            &forces,
        )?;
        let other: Vec<Line> = extra
            .iter()
            .filter(|(_, h)| !(h.starts_with('f') || h.starts_with('F')))
            .map(|(i, h)| line(h, *i))
            .collect();
        plot_lines(out, stem("other"), &format!("body {name}: other columns"), "t (s)", "value", &other)?;
    }
    Ok(())
}

/// At most this many profiles are drawn, evenly spread in time, so the legend stays legible.
const MAX_PROFILES: usize = PALETTE.len();

fn plot_profiles(pdir: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<bool> {
    let mut profiles: Vec<(f64, String, PathBuf)> = Vec::new();
    for entry in fs::read_dir(pdir).with_context(|| format!("cannot list {}", pdir.display()))? {
        let p = entry?.path();
        let fname = p.file_name().and_then(|s| s.to_str()).unwrap_or("");
        if let Some(tstr) = fname.strip_prefix("profile_").and_then(|s| s.strip_suffix(".csv")) {
            let t = tstr.parse::<f64>().unwrap_or(f64::NAN);
            profiles.push((t, tstr.to_string(), p));
        }
    }
    if profiles.is_empty() {
        return Ok(false);
    }
    profiles.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| a.1.cmp(&b.1)));
    let n = profiles.len();
    let chosen: Vec<usize> = if n <= MAX_PROFILES {
        (0..n).collect()
    } else {
        let mut v: Vec<usize> =
            (0..MAX_PROFILES).map(|k| (k * (n - 1) + (MAX_PROFILES - 1) / 2) / (MAX_PROFILES - 1)).collect();
        v.dedup();
        v
    };
    let mut lines = Vec::new();
    for &k in &chosen {
        let (t, tstr, path) = &profiles[k];
        let tab = table(path)?;
        let xi = tab.header.iter().position(|h| h == "x").unwrap_or(0);
        let yi = tab.header.iter().position(|h| h == "y").unwrap_or(1.min(tab.header.len() - 1));
        let label = if t.is_finite() { format!("t = {tstr} s") } else { tstr.clone() };
        lines.push(Line { label, t: tab.numeric_column_lossy(xi), v: tab.numeric_column_lossy(yi), points: false });
    }
    let title =
        if n > chosen.len() { format!("profiles ({} of {n} shown)", chosen.len()) } else { "profiles".to_string() };
    plot_lines(out, dir.join("profiles"), &title, "x (m)", "y (m)", &lines)?;
    Ok(true)
}

/// Draw every recognised output file of a run directory into `run_dir/plots/`.
///
/// Recognised (each optional): `gauges.csv` (one figure per gauge,
/// `gauge_<name>`, plus `gauges` with all of them), `front.csv` (`front`),
/// `bodies.csv` (per body: `body_<name>_position`, `_speed`, `_rotation`,
/// `_forces`, `_other` as present), `pressure.csv` (`pressure`), `runup.csv`
/// (`runup`), `profiles/profile_<t>.csv` (`profiles`, at most 10 shown).
/// Every figure is written as PNG and SVG. Returns the files written; errors
/// if none of the inputs exists.
pub fn plot_run(run_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let dir = run_dir.join("plots");
    let mut out = Vec::new();
    let mut found = false;

    let gauges = run_dir.join("gauges.csv");
    if gauges.is_file() {
        found = true;
        let tab = table(&gauges)?;
        let lines = columns_vs_time(&tab, &[]);
        for l in &lines {
            plot_lines(
                &mut out,
                dir.join(format!("gauge_{}", sanitize(&l.label))),
                &format!("wave gauge {}", l.label),
                "t (s)",
                "surface elevation η (m)",
                std::slice::from_ref(l),
            )?;
        }
        if lines.len() > 1 {
            plot_lines(&mut out, dir.join("gauges"), "wave gauges", "t (s)", "surface elevation η (m)", &lines)?;
        }
    }

    let front = run_dir.join("front.csv");
    if front.is_file() {
        found = true;
        let tab = table(&front)?;
        let mut lines = columns_vs_time(&tab, &[]);
        for l in &mut lines {
            l.label = match l.label.as_str() {
                "front" => "front position (m)".into(),
                "column" => "column height (m)".into(),
                other => other.into(),
            };
        }
        plot_lines(&mut out, dir.join("front"), "dam-break front and column height", "t (s)", "length (m)", &lines)?;
    }

    let bodies = run_dir.join("bodies.csv");
    if bodies.is_file() {
        found = true;
        plot_bodies(&bodies, &dir, &mut out)?;
    }

    for (file, stem, title, ylabel) in [
        ("pressure.csv", "pressure", "pressure probes", "pressure (Pa)"),
        ("runup.csv", "runup", "run-up", "run-up (m)"),
    ] {
        let p = run_dir.join(file);
        if p.is_file() {
            found = true;
            let tab = table(&p)?;
            plot_lines(&mut out, dir.join(stem), title, "t (s)", ylabel, &columns_vs_time(&tab, &[]))?;
        }
    }

    let pdir = run_dir.join("profiles");
    if pdir.is_dir() && plot_profiles(&pdir, &dir, &mut out)? {
        found = true;
    }

    if !found {
        bail!(
            "nothing to plot in {}: none of gauges.csv, front.csv, bodies.csv, pressure.csv, \
             runup.csv, profiles/profile_<t>.csv exists",
            run_dir.display()
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("slidewave_plot_{}_{}", name, std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn check_png_svg(p: &Path) {
        let bytes = fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(!bytes.is_empty(), "{} is empty", p.display());
        match p.extension().and_then(|e| e.to_str()) {
            Some("png") => assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", p.display()),
            Some("svg") => assert!(String::from_utf8_lossy(&bytes).contains("<svg")),
            other => panic!("unexpected extension {other:?}"),
        }
    }

    #[test]
    fn plot_run_synthetic() {
        let d = tmpdir("run");
        let mut g = String::from("t,g1,g2\n");
        let mut f = String::from("t,front,column\n");
        let mut b = String::from("t,body,x,y,angle,vx,vy,omega,fp_x,fp_y,fc_x,extra\n");
        let mut pr = String::from("# probes\nt,p1\n");
        let mut ru = String::from("t,left\n");
        for i in 0..50 {
            let t = i as f64 * 0.02;
            let dry = if (10..20).contains(&i) { String::new() } else { format!("{:.5}", 0.01 * (t * 6.0).sin()) };
            g.push_str(&format!("{t},{:.5},{dry}\n", 0.02 * (t * 5.0).cos()));
            f.push_str(&format!("{t},{},{}\n", 0.6 + t, 0.3 - 0.1 * t));
            for name in ["block", "wedge"] {
                b.push_str(&format!(
                    "{t},{name},{},{},0.1,{},0.0,0.01,{},{},0,1\n",
                    t * t,
                    -t,
                    2.0 * t,
                    10.0 * t,
                    -5.0
                ));
            }
            pr.push_str(&format!("{t},{}\n", 1000.0 + 50.0 * t));
            ru.push_str(&format!("{t},{}\n", 0.1 * t));
        }
        fs::write(d.join("gauges.csv"), g).unwrap();
        fs::write(d.join("front.csv"), f).unwrap();
        fs::write(d.join("bodies.csv"), b).unwrap();
        fs::write(d.join("pressure.csv"), pr).unwrap();
        fs::write(d.join("runup.csv"), ru).unwrap();
        fs::create_dir_all(d.join("profiles")).unwrap();
        for t in ["0.000", "0.500", "1.000"] {
            let mut p = String::from("x,y\n");
            for k in 0..20 {
                p.push_str(&format!(
                    "{},{}\n",
                    k as f64 * 0.1,
                    0.3 + 0.01 * (k as f64 + t.parse::<f64>().unwrap()).sin()
                ));
            }
            fs::write(d.join("profiles").join(format!("profile_{t}.csv")), p).unwrap();
        }
        let files = plot_run(&d).unwrap();
        for stem in [
            "gauge_g1",
            "gauge_g2",
            "gauges",
            "front",
            "pressure",
            "runup",
            "profiles",
            "body_block_position",
            "body_block_speed",
            "body_block_rotation",
            "body_block_forces",
            "body_block_other",
            "body_wedge_forces",
        ] {
            for ext in ["png", "svg"] {
                let p = d.join("plots").join(format!("{stem}.{ext}"));
                assert!(files.contains(&p), "{} not reported", p.display());
            }
        }
        for p in &files {
            check_png_svg(p);
        }
        fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn plot_run_empty_dir_errors() {
        let d = tmpdir("empty");
        let e = plot_run(&d).unwrap_err().to_string();
        assert!(e.contains(&d.display().to_string()), "{e}");
        fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn line_plot_and_heat_map() {
        let d = tmpdir("lh");
        let stem = d.join("lp");
        let lines = [
            Line { label: "all dry".into(), t: vec![0.0, 1.0], v: vec![f64::NAN, f64::NAN], points: false },
            Line { label: "pts".into(), t: vec![0.0, 0.5, 1.0], v: vec![1.0, f64::NAN, 1.0], points: true },
        ];
        line_plot(&stem, "t", "x (s)", "y (m)", &lines).unwrap();
        check_png_svg(&d.join("lp.png"));
        check_png_svg(&d.join("lp.svg"));
        let xs = [0.1, 0.2, 0.4];
        let ys = [1.0, 2.0];
        let vals = vec![vec![3.0, 2.0, f64::NAN], vec![1.5, 0.5, 4.0]];
        heat_map(&d.join("hm"), "sweep", "a (m)", "b (-)", &xs, &ys, &vals, "RMSE (m)").unwrap();
        check_png_svg(&d.join("hm.png"));
        check_png_svg(&d.join("hm.svg"));
        assert!(heat_map(&d.join("bad"), "s", "a", "b", &xs, &ys, &vals[..1], "c").is_err());
        fs::remove_dir_all(&d).ok();
    }
}
