//! Consistency checks run once at load, before any particle is made. Every problem is
//! collected, not only the first, and each names the file, the line and column where its
//! field is written (or, for a field left at its default or set by `--set`, where the
//! nearest enclosing value is) and the field's path.

use super::domain::{check_domain, Estimate, Limits, Problem};
use super::geometry::{ccw, is_convex, solid_geometry};
use super::locate::locate;
use super::{InitialVelocity, Motion, Region, Rheology, Scene, SceneError, Scheme, Shape};
use std::path::Path;

/// One located problem of a scene.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Issue {
    pub line: usize,
    pub col: usize,
    /// Dotted field path (`regions.0.points.3.1`): list elements from 0, no variant names.
    pub field: String,
    pub msg: String,
}

/// Validates a parsed (and overridden) scene against its file `text`; `overrides` are the
/// `--set` strings applied, named in the message of a field they set. Returns the estimated
/// particle counts, or every problem found.
pub fn validate(
    s: &Scene,
    path: &Path,
    text: &str,
    overrides: &[String],
    limits: &Limits,
) -> Result<Estimate, SceneError> {
    let mut out: Vec<Problem> = Vec::new();
    non_finite(s, &mut out);
    options(s, &mut out);
    rheology(s, &mut out);
    shapes(s, &mut out);
    let estimate = check_domain(s, limits, &mut out);
    match estimate {
        Some(e) if out.is_empty() => return Ok(e),
        // Only a scene already found wrong may go without an estimate.
        None if out.is_empty() => out.push(("dx".into(), "the particle count cannot be estimated".into())),
        _ => {}
    }
    let locs = locate(text);
    let mut issues: Vec<Issue> = Vec::new();
    for (field, mut msg) in out {
        let set = overrides.iter().find(|o| {
            let key = o.split('=').next().unwrap_or("").trim();
            field == key || field.starts_with(&format!("{key}.")) || key.starts_with(&format!("{field}."))
        });
        if let Some(o) = set {
            msg.push_str(&format!(" (set by the override `{o}`)"));
        }
        let pos = locs.find(&field).unwrap_or(super::locate::Pos { line: 1, col: 1 });
        let issue = Issue { line: pos.line, col: pos.col, field, msg };
        if !issues.contains(&issue) {
            issues.push(issue);
        }
    }
    Err(SceneError::Invalid { path: path.to_path_buf(), issues })
}

/// Every number of the scene finite: the scene is written out again as RON (floats as
/// Rust's `{:?}`, so NaN and ±inf spell themselves) and every numeric leaf is read. This
/// covers every field, the defaults and the `--set` values included, with no list to keep.
fn non_finite(s: &Scene, out: &mut Vec<Problem>) {
    let Ok(text) = ron::to_string(s) else { return };
    for (field, tok) in locate(&text).leaves {
        let t = tok.trim_start_matches(['-', '+']);
        if t == "NaN" || t == "inf" {
            out.push((field, format!("must be a finite number (got {tok})")));
        }
    }
}

fn options(s: &Scene, out: &mut Vec<Problem>) {
    let mut bad = |field: &str, msg: String| out.push((field.to_string(), msg));
    macro_rules! positive {
        ($f:expr, $v:expr) => {
            let v: f64 = $v;
            // NaN and ±inf are reported by `non_finite`.
            if v.is_finite() && v <= 0.0 {
                bad($f, format!("must be positive (got {v})"));
            }
        };
    }
    macro_rules! non_negative {
        ($f:expr, $v:expr) => {
            let v: f64 = $v;
            if v.is_finite() && v < 0.0 {
                bad($f, format!("must be zero or positive (got {v})"));
            }
        };
    }
    positive!("dx", s.dx);
    for (i, w) in s.output.wall_sensors.iter().enumerate() {
        positive!(&format!("output.wall_sensors.{i}.diameter"), w.diameter);
    }
    positive!("end_time", s.end_time);
    if let InitialVelocity::StandingWave { amplitude, wavelength, depth, .. } = s.initial_velocity {
        non_negative!("initial_velocity.amplitude", amplitude);
        positive!("initial_velocity.wavelength", wavelength);
        positive!("initial_velocity.depth", depth);
    }
    positive!("width", s.width);
    positive!("fluid.density", s.fluid.density);
    non_negative!("fluid.viscosity", s.fluid.viscosity);
    if s.h_factor.is_finite() && !(1.0..=2.5).contains(&s.h_factor) {
        bad("h_factor", format!("must lie in [1, 2.5] (got {})", s.h_factor));
    }
    if let Some(n) = s.wall_layers {
        if !(1..=10).contains(&n) {
            bad("wall_layers", format!("must lie in 1..=10 (got {n})"));
        }
    }
    positive!("time.cfl", s.time.cfl);
    positive!("time.dt_max", s.time.dt_max);
    positive!("time.force", s.time.force);
    positive!("time.viscous", s.time.viscous);
    positive!("time.max_speed", s.time.max_speed);
    non_negative!("time.dt_min", s.time.dt_min);
    positive!("time.body_dx_fraction", s.time.body_dx_fraction);
    positive!("output.probe_interval", s.output.probe_interval);
    positive!("modified.surface_max_concentration", s.modified.surface_max_concentration);
    positive!("modified.surface_max_concentration_at_walls", s.modified.surface_max_concentration_at_walls);
    non_negative!("modified.surface_min_concentration", s.modified.surface_min_concentration);
    non_negative!("modified.density_invariance", s.modified.density_invariance);
    non_negative!("modified.density_invariance_dt", s.modified.density_invariance_dt);
    non_negative!("modified.shifting", s.modified.shifting);
    non_negative!("modified.shift_cap", s.modified.shift_cap);
    non_negative!("modified.shift_anti_pairing", s.modified.shift_anti_pairing);
    non_negative!("paper.dt", s.paper.dt);
    non_negative!("modified.divergence_relaxation", s.modified.divergence_relaxation);
    let m = &s.modified;
    if m.projection_tol.is_finite() && !(m.projection_tol > 0.0 && m.projection_tol < 1.0) {
        bad("modified.projection_tol", format!("must lie in (0, 1) (got {})", m.projection_tol));
    }
    if m.projection == crate::scene::Projection::Exact
        && !m.hydrostatic_split
        && m.gradient != crate::scene::PressureGradient::Symmetric
    {
        bad("modified.projection", "Exact needs hydrostatic_split: true or gradient: Symmetric".into());
    }
    if m.projection == crate::scene::Projection::Exact && m.gradient == crate::scene::PressureGradient::Compatible {
        // The exact projection's operators are the renormalised and the symmetric gradient.
        bad("modified.projection", "Exact does not take gradient: Compatible".into());
    }
    if m.projection == crate::scene::Projection::Exact && m.wall_body_acceleration {
        // Its gradient has no wall term for a body's acceleration (see `isph::projection`).
        bad("modified.projection", "Exact does not take wall_body_acceleration: true".into());
    }
    if m.hydrostatic_split {
        if !matches!(
            m.gradient,
            crate::scene::PressureGradient::Renormalised | crate::scene::PressureGradient::Compatible
        ) {
            bad(
                "modified.hydrostatic_split",
                "needs gradient: Renormalised or Compatible (the sum-form gradient of a nonzero surface pressure is not consistent)"
                    .into(),
            );
        }
        if !(m.gravity_outside_ppe && m.wall_hydrostatic) {
            bad("modified.hydrostatic_split", "needs gravity_outside_ppe and wall_hydrostatic".into());
        }
    }
    if s.solver.amg.reuse_steps == 0 {
        bad("solver.amg.reuse_steps", "must be at least 1".into());
    }
    if s.solver.amg.reuse_growth.is_finite() && s.solver.amg.reuse_growth < 1.0 {
        bad("solver.amg.reuse_growth", format!("must be a factor ≥ 1 (got {})", s.solver.amg.reuse_growth));
    }
    positive!("coupling.tol", s.coupling.tol);
    positive!("coupling.response_tol", s.coupling.response_tol);
    if s.coupling.max_iter == 0 {
        bad("coupling.max_iter", "must be at least 1".into());
    }
    if s.time.body_substeps == 0 {
        bad("time.body_substeps", "must be at least 1".into());
    }
    if s.solver.tol.is_finite() && !(s.solver.tol > 0.0 && s.solver.tol < 1.0) {
        bad("solver.tol", format!("must lie in (0, 1) (got {})", s.solver.tol));
    }
    if let Some(f) = s.output.frames {
        positive!("output.frames", f);
        // Each frame is a file: a typo such as 1e-6 for 1e-2 would write millions.
        if f > 0.0 && s.end_time.is_finite() && s.end_time / f > 1.0e5 {
            bad(
                "output.frames",
                format!(
                    "{} s gives {:.1e} frames over {} s (at most 1e5)",
                    super::domain::num(f),
                    s.end_time / f,
                    s.end_time
                ),
            );
        }
    }
    if let Some(f) = &s.output.front {
        positive!("output.front.interval", f.interval);
    }
    non_negative!("output.frames_start", s.output.frames_start);
    for (i, &t) in s.output.profiles.iter().enumerate() {
        non_negative!(&format!("output.profiles.{i}"), t);
    }
    for (name, p) in [("periodic_x", s.periodic_x), ("periodic_y", s.periodic_y)] {
        if let Some((lo, hi)) = p {
            if lo.is_finite() && hi.is_finite() && hi <= lo {
                bad(name, format!("needs lo < hi (got ({lo}, {hi}))"));
            }
        }
    }
    for (i, name) in s.output.runup.iter().enumerate() {
        if !s.solids.iter().any(|so| &so.name == name) {
            let names: Vec<&str> = s.solids.iter().map(|so| so.name.as_str()).collect();
            bad(&format!("output.runup.{i}"), format!("no solid is named `{name}` (solids: {})", names.join(", ")));
        }
    }
    let mut names: Vec<&str> = vec![];
    for (i, g) in s.output.gauges.iter().enumerate() {
        if names.contains(&g.name.as_str()) {
            bad(&format!("output.gauges.{i}.name"), format!("two gauges are named `{}`", g.name));
        }
        names.push(&g.name);
    }
}

/// Regions, solids and the block: enough points, convex where they must be, mass given.
fn shapes(s: &Scene, out: &mut Vec<Problem>) {
    let mut bad = |field: String, msg: String| out.push((field, msg));
    let finite = |v: &[(f64, f64)]| v.iter().all(|p| p.0.is_finite() && p.1.is_finite());
    for (i, r) in s.regions.iter().enumerate() {
        match r {
            Region::Rectangle { min, max } => {
                if finite(&[*min, *max]) && !(max.0 > min.0 && max.1 > min.1) {
                    bad(format!("regions.{i}"), format!("empty rectangle: max {max:?} must exceed min {min:?}"));
                }
            }
            Region::Polygon { points } if points.len() < 3 => {
                bad(format!("regions.{i}.points"), format!("a polygon needs 3 or more points (got {})", points.len()))
            }
            Region::Polygon { .. } => {}
            Region::Circle { radius, .. } => {
                if radius.is_finite() && *radius <= 0.0 {
                    bad(format!("regions.{i}.radius"), format!("must be positive (got {radius})"))
                }
            }
        }
    }
    let thickness = 3.0 * s.dx;
    for (i, so) in s.solids.iter().enumerate() {
        let f = format!("solids.{i}");
        if let Some(fr) = so.friction {
            if fr.is_finite() && fr < 0.0 {
                bad(format!("{f}.friction"), format!("must be zero or positive (got {fr})"));
            }
        }
        let pts: Vec<(f64, f64)> = match &so.shape {
            Shape::Polyline { points } | Shape::Polygon { points } => points.clone(),
            Shape::Segment { a, b } => vec![*a, *b],
            Shape::HalfSpace { point, normal, half_length } => {
                if normal.0.is_finite() && normal.1.is_finite() && normal.0.hypot(normal.1) < 1e-12 {
                    bad(format!("{f}.shape.normal"), "the normal must not be zero".into());
                }
                if half_length.is_finite() && *half_length <= 0.0 {
                    bad(format!("{f}.shape.half_length"), format!("must be positive (got {half_length})"));
                }
                vec![*point]
            }
        };
        if !finite(&pts) || matches!(so.shape, Shape::HalfSpace { .. }) {
            continue;
        }
        if solid_geometry(&so.shape, thickness).edges.is_empty() {
            bad(format!("{f}.shape"), format!("solid `{}` has no edges (fewer than 2 distinct points)", so.name));
        } else if let Shape::Polygon { points } = &so.shape {
            if !is_convex(&ccw(points.iter().map(|p| [p.0, p.1]).collect())) {
                bad(format!("{f}.shape"), format!("polygon of `{}` is not convex", so.name));
            }
        }
    }
    let Some(b) = &s.block else { return };
    if finite(&b.points) && (b.points.len() < 3 || !is_convex(&ccw(b.points.iter().map(|p| [p.0, p.1]).collect()))) {
        bad("block.points".into(), "the block must be a convex polygon of 3 or more points".into());
    }
    match (b.mass, b.density) {
        (Some(m), _) if m.is_finite() && m <= 0.0 => bad("block.mass".into(), format!("must be positive (got {m})")),
        (None, Some(d)) if d.is_finite() && d <= 0.0 => {
            bad("block.density".into(), format!("must be positive (got {d})"))
        }
        (None, None) => bad("block.mass".into(), "give the block a mass (kg) or a density".into()),
        _ => {}
    }
    for (f, v) in [("block.friction", b.friction), ("block.restitution", b.restitution)] {
        if v.is_finite() && v < 0.0 {
            bad(f.into(), format!("must be zero or positive (got {v})"));
        }
    }
    match &b.motion {
        Motion::LnCosh { a0, u_t, stop } => {
            for (f, v) in [("block.motion.a0", a0), ("block.motion.u_t", u_t)] {
                if v.is_finite() && *v <= 0.0 {
                    bad(f.into(), format!("must be positive (got {v})"));
                }
            }
            if stop.is_finite() && *stop < 0.0 {
                bad("block.motion.stop".into(), format!("must be zero or positive (got {stop})"));
            }
        }
        Motion::Table { file, .. } if file.is_empty() => bad("block.motion.file".into(), "empty file name".into()),
        _ => {}
    }
    if !finite(&b.points) {
        return;
    }
    // A block that starts inside a solid would be shot out by the contact solver.
    let tol = 0.25 * s.dx;
    for so in &s.solids {
        let g = solid_geometry(&so.shape, thickness);
        if let Some(p) = b.points.iter().find(|p| g.contains([p.0, p.1], tol)) {
            bad(
                "block.points".into(),
                format!("block `{}` overlaps solid `{}` at ({}, {})", b.name, so.name, p.0, p.1),
            );
        }
    }
}

/// The rheology law's parameters (fluid.rheology.*), and the implicit viscous step's scheme.
fn rheology(s: &Scene, out: &mut Vec<Problem>) {
    let mut check = |field: &str, v: f64, zero_ok: bool| {
        // NaN and ±inf are reported by `non_finite`.
        if v.is_finite() && !(v > 0.0 || (zero_ok && v == 0.0)) {
            let what = if zero_ok { "zero or positive" } else { "positive" };
            out.push((format!("fluid.rheology.{field}"), format!("must be {what} (got {v})")));
        }
    };
    match s.fluid.rheology {
        Rheology::Newtonian => {}
        Rheology::PowerLaw { k, n, mu_max } => {
            check("k", k, false);
            check("n", n, false);
            check("mu_max", mu_max, false);
        }
        Rheology::BinghamPapanastasiou { mu_p, tau_y, m, mu_max } => {
            check("mu_p", mu_p, true);
            check("tau_y", tau_y, true);
            check("m", m, false);
            check("mu_max", mu_max, false);
        }
        Rheology::HerschelBulkley { k, n, tau_y, m, mu_max } => {
            check("k", k, false);
            check("n", n, false);
            check("tau_y", tau_y, true);
            check("m", m, false);
            check("mu_max", mu_max, false);
        }
    }
    if s.fluid.implicit_viscosity && s.scheme != Scheme::Modified {
        out.push(("fluid.implicit_viscosity".into(), "the implicit viscous step needs `scheme: Modified`".into()));
    }
}
