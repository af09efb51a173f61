//! Consistency checks run once at load, before any particle is made. Errors name the field
//! and, where the field is written in the file, its line.

use super::geometry::{ccw, is_convex, solid_geometry};
use super::{Motion, Region, Rheology, Scene, SceneError, Scheme};
use std::path::Path;

/// First line (1-based) where `key:` is written, searching for the last component of a path.
fn line_of(text: &str, path: &str) -> Option<usize> {
    let key = path.rsplit('.').next()?;
    text.lines()
        .position(|l| {
            let t = l.trim_start();
            t.starts_with(key) && t[key.len()..].trim_start().starts_with(':')
        })
        .map(|i| i + 1)
}

pub fn validate(s: &Scene, path: &Path, text: &str) -> Result<(), SceneError> {
    let bad = |field: &str, msg: String| SceneError::Invalid {
        path: path.to_path_buf(),
        line: line_of(text, field),
        field: field.to_string(),
        msg,
    };
    let positive = |field: &str, v: f64| -> Result<(), SceneError> {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(bad(field, format!("must be positive and finite (got {v})")))
        }
    };
    let non_negative = |field: &str, v: f64| -> Result<(), SceneError> {
        if v >= 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(bad(field, format!("must be zero or positive (got {v})")))
        }
    };
    positive("dx", s.dx)?;
    positive("end_time", s.end_time)?;
    positive("width", s.width)?;
    positive("fluid.density", s.fluid.density)?;
    non_negative("fluid.viscosity", s.fluid.viscosity)?;
    validate_rheology(s, &bad)?;
    if !(1.0..=2.5).contains(&s.h_factor) {
        return Err(bad("h_factor", format!("must lie in [1, 2.5] (got {})", s.h_factor)));
    }
    positive("time.cfl", s.time.cfl)?;
    positive("time.dt_max", s.time.dt_max)?;
    positive("output.probe_interval", s.output.probe_interval)?;
    positive("modified.surface_max_concentration", s.modified.surface_max_concentration)?;
    non_negative("modified.surface_min_concentration", s.modified.surface_min_concentration)?;
    non_negative("modified.density_invariance", s.modified.density_invariance)?;
    non_negative("modified.density_invariance_dt", s.modified.density_invariance_dt)?;
    positive("solver.amg.reuse_steps", s.solver.amg.reuse_steps as f64)?;
    if !(s.solver.amg.reuse_growth >= 1.0 && s.solver.amg.reuse_growth.is_finite()) {
        return Err(bad(
            "solver.amg.reuse_growth",
            format!("must be a finite factor ≥ 1 (got {})", s.solver.amg.reuse_growth),
        ));
    }
    if s.time.body_substeps == 0 {
        return Err(bad("body_substeps", "must be at least 1".into()));
    }
    if !(s.solver.tol > 0.0 && s.solver.tol < 1.0) {
        return Err(bad("solver.tol", format!("must lie in (0, 1) (got {})", s.solver.tol)));
    }
    if let Some(f) = s.output.frames {
        positive("output.frames", f)?;
    }
    if !(s.output.frames_start >= 0.0 && s.output.frames_start.is_finite()) {
        return Err(bad("output.frames_start", format!("must be a finite time ≥ 0 (got {})", s.output.frames_start)));
    }
    for (name, p) in [("periodic_x", s.periodic_x), ("periodic_y", s.periodic_y)] {
        if let Some((lo, hi)) = p {
            // Also refuses NaN bounds.
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
                return Err(bad(name, format!("needs lo < hi (got ({lo}, {hi}))")));
            }
        }
    }
    for (i, r) in s.regions.iter().enumerate() {
        let ok = match r {
            Region::Rectangle { min, max } => max.0 > min.0 && max.1 > min.1,
            Region::Polygon { points } => points.len() >= 3,
        };
        if !ok {
            return Err(bad(&format!("regions.{i}"), "empty region (max ≤ min, or fewer than 3 points)".into()));
        }
    }
    let thickness = 3.0 * s.dx;
    let solids: Vec<_> = s.solids.iter().map(|so| solid_geometry(&so.shape, thickness)).collect();
    for (i, so) in s.solids.iter().enumerate() {
        if let Some(f) = so.friction {
            non_negative(&format!("solids.{i}.friction"), f)?;
        }
        if solids[i].edges.is_empty() {
            return Err(bad(&format!("solids.{i}.shape"), format!("solid `{}` has no edges", so.name)));
        }
        if let super::Shape::Polygon { points } = &so.shape {
            let pts = ccw(points.iter().map(|p| [p.0, p.1]).collect());
            if !is_convex(&pts) {
                return Err(bad(&format!("solids.{i}.shape"), format!("polygon of `{}` is not convex", so.name)));
            }
        }
    }
    if let Some(b) = &s.block {
        if b.points.len() < 3 || !is_convex(&ccw(b.points.iter().map(|p| [p.0, p.1]).collect())) {
            return Err(bad("block.points", "the block must be a convex polygon of 3 or more points".into()));
        }
        match (b.mass, b.density) {
            (Some(m), _) => positive("block.mass", m)?,
            (None, Some(d)) => positive("block.density", d)?,
            (None, None) => return Err(bad("block.mass", "give the block a mass (kg) or a density".into())),
        }
        non_negative("block.friction", b.friction)?;
        non_negative("block.restitution", b.restitution)?;
        match &b.motion {
            Motion::LnCosh { a0, u_t, stop } => {
                positive("block.motion.a0", *a0)?;
                positive("block.motion.u_t", *u_t)?;
                non_negative("block.motion.stop", *stop)?;
            }
            Motion::Table { file } if file.is_empty() => {
                return Err(bad("block.motion.file", "empty file name".into()))
            }
            _ => {}
        }
        // A block that starts inside a solid would be shot out by the contact solver.
        let tol = 0.25 * s.dx;
        for (k, g) in solids.iter().enumerate() {
            for p in &b.points {
                if g.contains([p.0, p.1], tol) {
                    return Err(bad(
                        "block.points",
                        format!("block `{}` overlaps solid `{}` at ({}, {})", b.name, s.solids[k].name, p.0, p.1),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The law's parameters: K, n, μ_max and m positive, τ_y and μ_p zero or positive; the
/// implicit viscous step exists in the modified scheme only.
fn validate_rheology(s: &Scene, bad: &dyn Fn(&str, String) -> SceneError) -> Result<(), SceneError> {
    let check = |field: &str, v: f64, zero_ok: bool| -> Result<(), SceneError> {
        let ok = v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0));
        if ok {
            Ok(())
        } else {
            let what = if zero_ok { "zero or positive" } else { "positive" };
            Err(bad(&format!("fluid.rheology.{field}"), format!("must be {what} and finite (got {v})")))
        }
    };
    match s.fluid.rheology {
        Rheology::Newtonian => {}
        Rheology::PowerLaw { k, n, mu_max } => {
            check("k", k, false)?;
            check("n", n, false)?;
            check("mu_max", mu_max, false)?;
        }
        Rheology::BinghamPapanastasiou { mu_p, tau_y, m, mu_max } => {
            check("mu_p", mu_p, true)?;
            check("tau_y", tau_y, true)?;
            check("m", m, false)?;
            check("mu_max", mu_max, false)?;
        }
        Rheology::HerschelBulkley { k, n, tau_y, m, mu_max } => {
            check("k", k, false)?;
            check("n", n, false)?;
            check("tau_y", tau_y, true)?;
            check("m", m, false)?;
            check("mu_max", mu_max, false)?;
        }
    }
    if s.fluid.implicit_viscosity && s.scheme != Scheme::Modified {
        return Err(bad("fluid.implicit_viscosity", "the implicit viscous step needs `scheme: Modified`".into()));
    }
    Ok(())
}
