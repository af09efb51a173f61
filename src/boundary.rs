//! Boundary particles sampled from the solids' shapes, and the fluid lattice.
//!
//! Walls are represented by `layers` rows of dummy particles parallel to each fluid-facing
//! edge, at depths (k + ½)·dx inside the solid, so that a fluid particle next to a wall finds a
//! full kernel support. Rows are extended past the edge ends and clipped to the solid, which
//! fills the corners; candidates closer than dx/2 to an accepted particle are dropped.

use crate::scene::geometry::{dist_segment, in_polygon, Edge, SolidGeometry};
use crate::scene::{Region, P2};
use std::collections::HashMap;

/// One sampled boundary particle.
#[derive(Clone, Copy, Debug)]
pub struct WallSample {
    pub pos: [f64; 2],
    /// Unit normal into the fluid.
    pub normal: [f64; 2],
    /// Depth below the wall surface (m).
    pub depth: f64,
}

/// Rejects points closer than `min_dist` to an accepted one (hash grid of cell `min_dist`).
#[derive(Default)]
pub struct Spacing {
    cells: HashMap<(i64, i64), Vec<[f64; 2]>>,
    min_dist: f64,
}

impl Spacing {
    pub fn new(min_dist: f64) -> Self {
        Spacing { cells: HashMap::new(), min_dist }
    }
    fn key(&self, p: [f64; 2]) -> (i64, i64) {
        ((p[0] / self.min_dist).floor() as i64, (p[1] / self.min_dist).floor() as i64)
    }
    /// Accepts `p` (and remembers it) unless an accepted point lies within `min_dist`.
    pub fn try_insert(&mut self, p: [f64; 2]) -> bool {
        let (cx, cy) = self.key(p);
        let d2 = self.min_dist * self.min_dist * (1.0 - 1e-9);
        for dy in -1..=1 {
            for dx in -1..=1 {
                if let Some(v) = self.cells.get(&(cx + dx, cy + dy)) {
                    if v.iter().any(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) < d2) {
                        return false;
                    }
                }
            }
        }
        self.cells.entry((cx, cy)).or_default().push(p);
        true
    }
}

/// An edge's unit tangent, and the number and length of the segments its rows of particles
/// take, about dx each and an exact fraction of the edge, so that edges meet cleanly. None for
/// an edge of zero length.
pub fn edge_rows(e: &Edge, dx: f64) -> Option<([f64; 2], i64, f64)> {
    let ex = [e.b[0] - e.a[0], e.b[1] - e.a[1]];
    let len = (ex[0] * ex[0] + ex[1] * ex[1]).sqrt();
    if len == 0.0 {
        return None;
    }
    let nseg = (len / dx).round().max(1.0) as i64;
    Some(([ex[0] / len, ex[1] / len], nseg, len / nseg as f64))
}

/// Samples `layers` rows of particles under each edge of a solid, clipped by `inside`.
pub fn sample_walls(
    edges: &[Edge],
    inside: impl Fn([f64; 2]) -> bool,
    dx: f64,
    layers: usize,
    spacing: &mut Spacing,
) -> Vec<WallSample> {
    let mut out = vec![];
    for e in edges {
        let Some((t, nseg, ds)) = edge_rows(e, dx) else { continue };
        let ext = layers as i64 + 1;
        for k in 0..layers {
            let depth = (k as f64 + 0.5) * dx;
            for m in -ext..nseg + ext {
                let s = (m as f64 + 0.5) * ds;
                let p = [e.a[0] + s * t[0] - depth * e.n[0], e.a[1] + s * t[1] - depth * e.n[1]];
                if inside(p) && spacing.try_insert(p) {
                    out.push(WallSample { pos: p, normal: e.n, depth });
                }
            }
        }
    }
    out
}

/// Whether `p` lies in `region` at least `inset` from its outline.
pub fn in_region(region: &Region, p: [f64; 2], inset: f64) -> bool {
    match region {
        Region::Rectangle { min, max } => {
            p[0] >= min.0 + inset && p[0] <= max.0 - inset && p[1] >= min.1 + inset && p[1] <= max.1 - inset
        }
        Region::Polygon { points } => {
            let poly: Vec<[f64; 2]> = points.iter().map(|q| [q.0, q.1]).collect();
            in_polygon(&poly, p)
                && (0..poly.len()).all(|k| dist_segment(poly[k], poly[(k + 1) % poly.len()], p) >= inset)
        }
        Region::Circle { center, radius } => (p[0] - center.0).hypot(p[1] - center.1) <= radius - inset,
    }
}

/// Fluid particles on a square lattice of spacing dx filling `regions`, dropping those within
/// 0.45·dx of (or inside) any of `solids` (the block among them). Each region's lattice starts
/// at its bounding box's lower-left corner: rows at y = y_min + (j + ½) dx.
pub fn fill_fluid(regions: &[Region], dx: f64, solids: &[&SolidGeometry]) -> Vec<[f64; 2]> {
    let mut out = vec![];
    let mut spacing = Spacing::new(0.5 * dx);
    let keep = |p: [f64; 2]| !solids.iter().any(|g| g.contains(p, -0.45 * dx));
    for r in regions {
        let (min, max) = region_bbox(r);
        let poly: Option<Vec<[f64; 2]>> = match r {
            Region::Polygon { points } => Some(points.iter().map(|p| [p.0, p.1]).collect()),
            _ => None,
        };
        let nx = ((max.0 - min.0) / dx).round() as i64;
        let ny = ((max.1 - min.1) / dx).round() as i64;
        for j in 0..ny {
            for i in 0..nx {
                let p = [min.0 + (i as f64 + 0.5) * dx, min.1 + (j as f64 + 0.5) * dx];
                if let Some(poly) = &poly {
                    if !in_polygon(poly, p) {
                        continue;
                    }
                }
                if matches!(r, Region::Circle { .. }) && !in_region(r, p, 0.0) {
                    continue;
                }
                if keep(p) && spacing.try_insert(p) {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// A region's bounding box: the lattice of [`fill_fluid`] starts at its lower-left corner.
pub fn region_bbox(r: &Region) -> (P2, P2) {
    match r {
        Region::Rectangle { min, max } => (*min, *max),
        Region::Polygon { points } => {
            let xs = points.iter().map(|p| p.0);
            let ys = points.iter().map(|p| p.1);
            (
                (xs.clone().fold(f64::MAX, f64::min), ys.clone().fold(f64::MAX, f64::min)),
                (xs.fold(f64::MIN, f64::max), ys.fold(f64::MIN, f64::max)),
            )
        }
        Region::Circle { center, radius } => {
            ((center.0 - radius, center.1 - radius), (center.0 + radius, center.1 + radius))
        }
    }
}

/// How far the top of [`fill_fluid`]'s lattice lies above a region's top, δ = n dx − H, with
/// H the height of its bounding box and n = round(H/dx) its rows of cells (|δ| ≤ dx/2); `None`
/// for a disc. The lattice starts at the bed, so where the region's top is a flat free surface
/// the water stands δ higher than the scene says, and a layer thinner than dx/2 between a solid
/// and that surface (the water over the submarine block) is there at some dx and not at others.
/// dx = H/n makes δ = 0.
pub fn lattice_top_offset(r: &Region, dx: f64) -> Option<f64> {
    let h = lattice_height(r)?;
    Some((h / dx).round() * dx - h)
}

/// The spacing nearest dx that divides a region's height, H/round(H/dx), with its top y, for
/// [`lattice_top_offset`]'s message; `None` for a disc.
pub fn fitting_dx(r: &Region, dx: f64) -> Option<(f64, f64)> {
    let h = lattice_height(r)?;
    Some((h / (h / dx).round().max(1.0), region_bbox(r).1 .1))
}

/// The height H of a region's bounding box, over which [`fill_fluid`] lays its rows; `None`
/// for a disc, whose lattice is cut by the circle, not by a top.
fn lattice_height(r: &Region) -> Option<f64> {
    if matches!(r, Region::Circle { .. }) {
        return None;
    }
    let (min, max) = region_bbox(r);
    Some(max.1 - min.1)
}

/// One line per region whose lattice top is off its top by more than dx/1000
/// ([`lattice_top_offset`]), for `slidewave check` and the start of a run.
pub fn lattice_top_notes(regions: &[Region], dx: f64) -> Vec<String> {
    regions
        .iter()
        .enumerate()
        .filter_map(|(k, r)| {
            let (off, (fit, top)) = (lattice_top_offset(r, dx)?, fitting_dx(r, dx)?);
            (off.abs() > 1e-3 * dx).then(|| {
                format!(
                    "regions.{k}: the lattice's top lies {off:+.4} m off the region's top (y = {top} m): a flat free surface there stands that much off, and layers thinner than dx/2 under it come and go with dx; dx = {fit:.6} m divides the region's height"
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::geometry::solid_geometry;
    use crate::scene::Shape;

    #[test]
    fn lattice_top_offset_is_the_misfit_of_the_rows() {
        let r = Region::Polygon { points: vec![(0.0, 1.0), (1.0, 0.0), (18.134, 0.0), (18.134, 1.0)] };
        // 1.0/0.036 = 27.8: 28 rows reach 1.008; 1.0/0.012 = 83.3: 83 rows reach 0.996.
        assert!((lattice_top_offset(&r, 0.036).unwrap() - 0.008).abs() < 1e-12);
        assert!((lattice_top_offset(&r, 0.012).unwrap() + 0.004).abs() < 1e-12);
        let (fit, top) = fitting_dx(&r, 0.036).unwrap();
        assert!((fit - 1.0 / 28.0).abs() < 1e-15 && top == 1.0);
        assert!(lattice_top_offset(&r, fit).unwrap().abs() < 1e-12);
        // The lattice's top row and the offset agree: the highest particle sits dx/2 under it.
        let f = fill_fluid(std::slice::from_ref(&r), 0.036, &[]);
        let top_row = f.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        assert!((top_row + 0.018 - 1.008).abs() < 1e-12, "{top_row}");
        assert!(lattice_top_offset(&Region::Circle { center: (0.0, 0.0), radius: 1.0 }, 0.1).is_none());
    }

    #[test]
    fn tank_walls_have_layers_and_no_duplicates() {
        let dx = 0.1;
        let g =
            solid_geometry(&Shape::Polyline { points: vec![(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0)] }, 3.0 * dx);
        let mut sp = Spacing::new(0.5 * dx);
        let w = sample_walls(&g.edges, |p| g.contains(p, 0.0), dx, 3, &mut sp);
        // 3 walls of 10 particles × 3 layers, plus the two 3×3 corner blocks.
        assert_eq!(w.len(), 3 * 10 * 3 + 2 * 9, "{}", w.len());
        for a in 0..w.len() {
            for b in a + 1..w.len() {
                let d = ((w[a].pos[0] - w[b].pos[0]).powi(2) + (w[a].pos[1] - w[b].pos[1]).powi(2)).sqrt();
                assert!(d > 0.49 * dx);
            }
        }
        let f = fill_fluid(&[Region::Rectangle { min: (0.0, 0.0), max: (1.0, 0.5) }], dx, &[&g]);
        assert_eq!(f.len(), 50);
    }
}
