//! Solid geometry shared by Rapier and the fluid: every solid becomes a set of convex polygons
//! (Rapier colliders and the containment test) and a list of fluid-facing edges (from which
//! the wall particles are sampled). Defining both from one shape keeps them consistent.

use super::{Shape, P2};

/// A boundary edge from `a` to `b` whose unit normal `n` points into the fluid.
#[derive(Clone, Copy, Debug)]
pub struct Edge {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub n: [f64; 2],
}

/// A solid as convex parts plus its fluid-facing edges.
#[derive(Clone, Debug, Default)]
pub struct SolidGeometry {
    /// Convex polygons, counter-clockwise.
    pub parts: Vec<Vec<[f64; 2]>>,
    pub edges: Vec<Edge>,
}

fn p(v: P2) -> [f64; 2] {
    [v.0, v.1]
}
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}
fn add(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] + b[0], a[1] + b[1]]
}
fn scale(a: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] * s, a[1] * s]
}
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}
fn norm(a: [f64; 2]) -> f64 {
    (a[0] * a[0] + a[1] * a[1]).sqrt()
}

/// Signed area (positive for counter-clockwise).
pub fn signed_area(pts: &[[f64; 2]]) -> f64 {
    let n = pts.len();
    (0..n).map(|i| cross(pts[i], pts[(i + 1) % n])).sum::<f64>() * 0.5
}

/// Returns the polygon counter-clockwise.
pub fn ccw(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    if signed_area(&pts) < 0.0 {
        pts.reverse();
    }
    pts
}

/// Whether a counter-clockwise polygon is convex (collinear vertices allowed).
pub fn is_convex(pts: &[[f64; 2]]) -> bool {
    let n = pts.len();
    n >= 3 && (0..n).all(|i| cross(sub(pts[(i + 1) % n], pts[i]), sub(pts[(i + 2) % n], pts[(i + 1) % n])) >= -1e-12)
}

/// Point in a counter-clockwise convex polygon, with a tolerance `eps` (m) inwards.
pub fn in_convex(pts: &[[f64; 2]], q: [f64; 2], eps: f64) -> bool {
    let n = pts.len();
    (0..n).all(|i| {
        let a = pts[i];
        let b = pts[(i + 1) % n];
        let e = sub(b, a);
        cross(e, sub(q, a)) / norm(e) > eps
    })
}

/// Even–odd point-in-polygon test for any simple polygon.
pub fn in_polygon(pts: &[[f64; 2]], q: [f64; 2]) -> bool {
    let n = pts.len();
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (pts[i], pts[j]);
        if (a[1] > q[1]) != (b[1] > q[1]) && q[0] < (b[0] - a[0]) * (q[1] - a[1]) / (b[1] - a[1]) + a[0] {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Distance from `q` to the segment a–b.
pub fn dist_segment(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    let e = sub(b, a);
    let l2 = e[0] * e[0] + e[1] * e[1];
    let t = if l2 > 0.0 { ((q[0] - a[0]) * e[0] + (q[1] - a[1]) * e[1]) / l2 } else { 0.0 };
    let t = t.clamp(0.0, 1.0);
    norm(sub(q, add(a, scale(e, t))))
}

/// Builds the convex parts and fluid-facing edges of a shape, with walls `thickness` thick.
pub fn solid_geometry(shape: &Shape, thickness: f64) -> SolidGeometry {
    match shape {
        Shape::Polyline { points } => polyline(&points.iter().map(|&v| p(v)).collect::<Vec<_>>(), thickness),
        Shape::Segment { a, b } => polyline(&[p(*a), p(*b)], thickness),
        Shape::HalfSpace { point, normal, half_length } => {
            let n = [normal.0 / norm(p(*normal)), normal.1 / norm(p(*normal))];
            // Fluid on the left of a → b means the path runs along −n⊥.
            let t = [n[1], -n[0]];
            let c = p(*point);
            polyline(&[sub(c, scale(t, *half_length)), add(c, scale(t, *half_length))], thickness)
        }
        Shape::Polygon { points } => {
            let pts = ccw(points.iter().map(|&v| p(v)).collect());
            let n = pts.len();
            let edges = (0..n)
                .map(|i| {
                    let (a, b) = (pts[i], pts[(i + 1) % n]);
                    let e = sub(b, a);
                    let l = norm(e);
                    // Outward normal of a counter-clockwise polygon: the right of the edge.
                    Edge { a, b, n: [e[1] / l, -e[0] / l] }
                })
                .collect();
            SolidGeometry { parts: vec![pts], edges }
        }
    }
}

/// An open wall: one quad per segment on its right, plus a joint piece where the path turns
/// left (the outer corner of a tank), so the solid and its particles have no gap there.
fn polyline(pts: &[[f64; 2]], t: f64) -> SolidGeometry {
    let mut g = SolidGeometry::default();
    let mut normals = vec![];
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let e = sub(b, a);
        let l = norm(e);
        if l == 0.0 {
            continue;
        }
        let nf = [-e[1] / l, e[0] / l]; // into the fluid (left)
        let ns = scale(nf, -t);
        g.parts.push(ccw(vec![a, b, add(b, ns), add(a, ns)]));
        g.edges.push(Edge { a, b, n: nf });
        normals.push((b, nf, e));
    }
    for k in 1..normals.len() {
        let (v, n1, e1) = normals[k - 1];
        let (_, n2, e2) = normals[k];
        if cross(e1, e2) > 1e-12 {
            let a = add(v, scale(n1, -t));
            let b = add(v, scale(n2, -t));
            let c = add(v, scale(add(n1, n2), -t));
            g.parts.push(ccw(vec![v, a, c, b]));
        }
    }
    g
}

impl SolidGeometry {
    /// Whether `q` is inside the solid, more than `eps` from its surface.
    pub fn contains(&self, q: [f64; 2], eps: f64) -> bool {
        self.contains_in(&self.part_boxes(), q, eps)
    }

    /// Bounding box (lower, upper corner) of each convex part, for `contains_in`.
    pub fn part_boxes(&self) -> Vec<([f64; 2], [f64; 2])> {
        let mut out = Vec::new();
        self.part_boxes_into(&mut out);
        out
    }

    /// `part_boxes` into a buffer the caller keeps (no allocation once it is large enough).
    pub fn part_boxes_into(&self, out: &mut Vec<([f64; 2], [f64; 2])>) {
        out.clear();
        out.extend(self.parts.iter().map(|part| {
            let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
            for p in part {
                lo = [lo[0].min(p[0]), lo[1].min(p[1])];
                hi = [hi[0].max(p[0]), hi[1].max(p[1])];
            }
            (lo, hi)
        }));
    }

    /// `contains` with the parts' bounding boxes (`part_boxes`) computed once by the caller:
    /// most queries are far from most parts, and the box test rejects them.
    pub fn contains_in(&self, boxes: &[([f64; 2], [f64; 2])], q: [f64; 2], eps: f64) -> bool {
        let m = (-eps).max(0.0);
        self.parts.iter().zip(boxes).any(|(part, (lo, hi))| {
            q[0] >= lo[0] - m && q[0] <= hi[0] + m && q[1] >= lo[1] - m && q[1] <= hi[1] + m && in_convex(part, q, eps)
        })
    }

    /// Distance from `q` to the nearest fluid-facing edge.
    pub fn edge_distance(&self, q: [f64; 2]) -> f64 {
        self.edges.iter().map(|e| dist_segment(e.a, e.b, q)).fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tank_polyline_has_filled_corners() {
        let g = solid_geometry(&Shape::Polyline { points: vec![(0.0, 1.0), (0.0, 0.0), (2.0, 0.0), (2.0, 1.0)] }, 0.03);
        assert_eq!(g.edges.len(), 3);
        assert!(g.contains([-0.01, -0.01], 0.0), "outer corner filled");
        assert!(g.contains([1.0, -0.01], 0.0));
        assert!(!g.contains([1.0, 0.01], 0.0), "fluid side is free");
        assert!((g.edges[1].n[1] - 1.0).abs() < 1e-12, "bottom normal points up");
        for part in &g.parts {
            assert!(is_convex(part));
        }
    }

    #[test]
    fn polygon_normals_point_outwards() {
        let g = solid_geometry(&Shape::Polygon { points: vec![(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (1.0, 0.0)] }, 0.0);
        for e in &g.edges {
            let mid = scale(add(e.a, e.b), 0.5);
            assert!(!g.contains(add(mid, scale(e.n, 0.01)), 0.0));
            assert!(g.contains(add(mid, scale(e.n, -0.01)), 0.0));
        }
    }
}
