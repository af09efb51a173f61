//! Polygon helpers for the rigid-body side: convexity, mass properties, containment, and the
//! collider shapes handed to Rapier.

use super::*;

pub(super) fn v(p: Vec2) -> Vector {
    Vector::new(p[0], p[1])
}
pub(super) fn a(p: Vector) -> Vec2 {
    [p.x, p.y]
}
pub(super) fn cross(u: Vec2, w: Vec2) -> f64 {
    u[0] * w[1] - u[1] * w[0]
}
pub(super) fn sub(u: Vec2, w: Vec2) -> Vec2 {
    [u[0] - w[0], u[1] - w[1]]
}
pub(super) fn finite2(p: Vec2) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Checks that `poly` is a finite, convex, counter-clockwise polygon of non-zero area.
/// Collinear vertices are accepted (parry drops them).
// `!(x > y)` on purpose throughout: a NaN must fail the check.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub(super) fn check_convex(poly: &[Vec2], what: &str) -> Result<(), BodyError> {
    let bad = |why: &str| Err(BodyError::Invalid { what: format!("{what}: {why}") });
    if poly.len() < 3 {
        return bad("polygon needs at least 3 vertices");
    }
    if !poly.iter().all(|p| finite2(*p)) {
        return bad("polygon has non-finite vertices");
    }
    let n = poly.len();
    let (area2, scale) = poly.iter().enumerate().fold((0.0, 0.0f64), |(s, m), (i, p)| {
        let q = poly[(i + 1) % n];
        (s + cross(*p, q), m.max(sub(q, *p)[0].abs()).max(sub(q, *p)[1].abs()))
    });
    if !(area2 > 1e-12 * scale * scale) {
        return bad("polygon is clockwise or degenerate (vertices must be counter-clockwise)");
    }
    for i in 0..n {
        let e1 = sub(poly[(i + 1) % n], poly[i]);
        let e2 = sub(poly[(i + 2) % n], poly[(i + 1) % n]);
        if cross(e1, e2) < -1e-12 * scale * scale {
            return bad("polygon is not convex");
        }
    }
    Ok(())
}

/// Area, centroid and polar second moment of area about the centroid of a CCW polygon
/// (Green's theorem, e.g. Bourke, "Calculating the area and centroid of a polygon", 1988):
/// A = ½Σ c_i, C = Σ (p_i + p_{i+1}) c_i / (6A), J_O = Σ c_i (p_i·p_i + p_i·p_{i+1} +
/// p_{i+1}·p_{i+1}) / 12, J_C = J_O − A|C|², with c_i = p_i × p_{i+1}.
pub(super) fn polygon_props(poly: &[Vec2]) -> (f64, Vec2, f64) {
    // Work relative to the vertex mean: keeps the sums well-conditioned far from the origin.
    let n = poly.len();
    let o = poly.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0] / n as f64, s[1] + p[1] / n as f64]);
    let (mut area2, mut cx, mut cy, mut j) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let p = sub(poly[i], o);
        let q = sub(poly[(i + 1) % n], o);
        let c = cross(p, q);
        area2 += c;
        cx += (p[0] + q[0]) * c;
        cy += (p[1] + q[1]) * c;
        j += c * (p[0] * p[0] + p[1] * p[1] + p[0] * q[0] + p[1] * q[1] + q[0] * q[0] + q[1] * q[1]);
    }
    let area = 0.5 * area2;
    let c = [cx / (3.0 * area2), cy / (3.0 * area2)];
    let j_c = j / 12.0 - area * (c[0] * c[0] + c[1] * c[1]);
    (area, [c[0] + o[0], c[1] + o[1]], j_c)
}

pub(super) fn is_convex_ccw(poly: &[Vec2]) -> bool {
    check_convex(poly, "").is_ok()
}

/// Is `p` inside the convex CCW polygon (boundary included, up to `tol` outside)?
pub(super) fn inside_convex(poly: &[Vec2], p: Vec2, tol: f64) -> bool {
    let n = poly.len();
    (0..n).all(|i| {
        let e = sub(poly[(i + 1) % n], poly[i]);
        cross(e, sub(p, poly[i])) >= -tol * (e[0] * e[0] + e[1] * e[1]).sqrt()
    })
}

/// Rapier-side copies of the solid parts with their *internal* edges pushed into the
/// neighbouring solid.
///
/// Why: solids given as separate convex pieces (a stopper standing on a slope, a wall on a
/// floor) have edges that are covered by a neighbour. Parry picks the contact normal of a
/// polygon pair by least penetration, so a block corner driven into the inner corner between
/// the stopper and the slope gets, from the stopper, the normal of the stopper's *bottom* edge
/// (least penetration there) instead of its front face: the stopper then presses the block
/// into the slope rather than holding it, and the block creeps millimetres into the stopper.
/// Moving each fully covered edge outward by a depth d, while keeping it hidden inside the
/// other parts, removes those spurious normals; what a block can actually touch is unchanged,
/// so the SPH wall geometry (the original polygons) and the Rapier geometry agree on every
/// reachable surface.
pub(super) fn hide_internal_edges(parts: &[Vec<Vec2>], eps: f64) -> Vec<Vec<Vec2>> {
    let covered = |i: usize, p: Vec2| parts.iter().enumerate().any(|(k, q)| k != i && inside_convex(q, p, 1e-12));
    const SAMPLES: [f64; 5] = [1e-3, 0.25, 0.5, 0.75, 1.0 - 1e-3];
    let mut out = Vec::with_capacity(parts.len());
    for (i, part) in parts.iter().enumerate() {
        let mut poly = part.clone();
        let diam = poly
            .iter()
            .flat_map(|p| poly.iter().map(move |q| sub(*p, *q)))
            .map(|d| d[0].hypot(d[1]))
            .fold(0.0, f64::max);
        let n_edges = poly.len();
        for j in 0..n_edges {
            let (a, b) = (poly[j], poly[(j + 1) % n_edges]);
            let e = sub(b, a);
            let len = e[0].hypot(e[1]);
            if len == 0.0 {
                continue;
            }
            let nrm = [e[1] / len, -e[0] / len]; // outward normal of a CCW polygon
            let at = |t: f64, d: f64| [a[0] + t * e[0] + d * nrm[0], a[1] + t * e[1] + d * nrm[1]];
            // Use the original edge for the test: shifting edge j must not change what is
            // considered covered for edge j+1.
            if !SAMPLES.iter().all(|&t| covered(i, at(t, eps))) {
                continue;
            }
            let mut d = 0.5 * diam;
            while d > 1e3 * eps {
                let mut cand = poly.clone();
                cand[j] = at(0.0, d);
                cand[(j + 1) % n_edges] = at(1.0, d);
                let hidden = [0.0, 0.5, 1.0].iter().all(|&t| covered(i, at(t, d)))
                    && SAMPLES.iter().all(|&t| covered(i, at(t, 0.5 * d)));
                if hidden && is_convex_ccw(&cand) {
                    poly = cand;
                    break;
                }
                d *= 0.5;
            }
        }
        out.push(poly);
    }
    out
}

pub(super) fn convex_shape(poly: &[Vec2], what: &str) -> Result<ConvexPolygon, BodyError> {
    ConvexPolygon::from_convex_polyline(poly.iter().map(|p| v(*p)).collect())
        .ok_or_else(|| BodyError::Invalid { what: format!("{what}: parry rejected the polygon") })
}

/// Smallest signed distance between two convex shapes (negative = penetration depth).
pub(super) fn signed_distance(p1: &Pose, s1: &ConvexPolygon, p2: &Pose, s2: &ConvexPolygon) -> f64 {
    match rapier2d_f64::parry::query::contact(p1, s1, p2, s2, 0.0) {
        Ok(Some(c)) => c.dist,
        _ => f64::INFINITY,
    }
}
