//! The scene's geometry checked before anything is sampled: every coordinate inside one sane
//! extent, the fluid, gauges and probes inside the tank, the block outside the walls, and an
//! estimate of the particle count and memory from areas, lengths and dx, refused past a
//! limit. All of it is O(number of vertices), so a scene is refused in microseconds however
//! large the numbers in it.

use super::geometry::{ccw, in_convex, signed_area, solid_geometry};
use super::{Region, Scene, Shape, P2};

/// Every coordinate (m) must satisfy |x| ≤ this: 10 km holds any laboratory flume and any
/// field-scale slide a 2D particle model can resolve, and keeps x/dx far from f64's limits.
pub const MAX_COORD: f64 = 1.0e4;

/// Default for `--max-particles`: 3 million particles. At [`BYTES_PER_PARTICLE`] that is an
/// estimated 11.4 GiB, which leaves half of a 24 GiB machine to the system (the measured
/// footprint, 2.4 KiB a particle, puts the real peak near 7 GiB).
pub const DEFAULT_MAX_PARTICLES: u64 = 3_000_000;

/// Peak memory per particle used by the estimate: 4 KiB. Measured (BENCHMARKS.md, bench
/// scene from dx = 0.03 to 0.0075): (99 − 13) MiB over 36 900 more particles, 2.4 KiB each
/// (positions, velocities, neighbour lists, the PPE matrix and its AMG hierarchy); 4 KiB
/// leaves room for denser neighbourhoods (h/dx up to 2.5) and the output buffers.
pub const BYTES_PER_PARTICLE: u64 = 4096;

/// Limits a scene is checked against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Most particles (fluid + wall + body) a scene may create.
    pub max_particles: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_particles: DEFAULT_MAX_PARTICLES }
    }
}

/// Particle counts estimated from the geometry before sampling: fluid = area/dx², walls and
/// body = length/dx · layers. An upper bound up to corners (the fluid count ignores what the
/// solids cut away).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    pub fluid: f64,
    pub wall: f64,
    pub body: f64,
    /// Lattice points the fluid fill visits: the regions' bounding boxes over dx².
    pub lattice: f64,
}

impl Estimate {
    pub fn total(&self) -> f64 {
        self.fluid + self.wall + self.body
    }
    /// Estimated peak memory (bytes).
    pub fn bytes(&self) -> f64 {
        self.total() * BYTES_PER_PARTICLE as f64
    }
}

/// A number as a person reads it: plain when moderate, in exponent form when huge.
pub fn num(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn gib(bytes: f64) -> String {
    let g = bytes / (1u64 << 30) as f64;
    if g < 1e4 {
        format!("{g:.2} GiB")
    } else {
        format!("{g:.2e} GiB")
    }
}

/// A particle count: whole below a million, else in exponent form.
fn count(n: f64) -> String {
    if n < 1e6 {
        format!("{n:.0}")
    } else {
        format!("{n:.3e}")
    }
}

/// Signed distance of `q` from the line through a → b (positive on its left).
fn side(a: P2, b: P2, q: P2) -> f64 {
    let (ex, ey) = (b.0 - a.0, b.1 - a.1);
    let l = ex.hypot(ey);
    if l == 0.0 {
        return 0.0;
    }
    (ex * (q.1 - a.1) - ey * (q.0 - a.0)) / l
}

/// Whether segments a–b and c–d cross each other by more than `tol` on both sides: a block
/// edge lying along a wall (a block resting on its slope) does not count.
fn crosses(a: P2, b: P2, c: P2, d: P2, tol: f64) -> bool {
    let (s1, s2) = (side(a, b, c), side(a, b, d));
    let (s3, s4) = (side(c, d, a), side(c, d, b));
    let apart = |x: f64, y: f64| (x > tol && y < -tol) || (x < -tol && y > tol);
    apart(s1, s2) && apart(s3, s4)
}

/// A problem: the field path and what is wrong with it.
pub type Problem = (String, String);

fn finite_pt(p: P2) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

fn length(pts: &[P2], closed: bool) -> f64 {
    let seg = |a: P2, b: P2| ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
    let open: f64 = pts.windows(2).map(|w| seg(w[0], w[1])).sum();
    match (closed, pts.first(), pts.last()) {
        (true, Some(a), Some(b)) if pts.len() > 2 => open + seg(*b, *a),
        _ => open,
    }
}

fn bbox(pts: impl Iterator<Item = P2>) -> Option<([f64; 2], [f64; 2])> {
    let mut b: Option<([f64; 2], [f64; 2])> = None;
    for p in pts.filter(|p| finite_pt(*p)) {
        let (lo, hi) = b.get_or_insert(([p.0, p.1], [p.0, p.1]));
        *lo = [lo[0].min(p.0), lo[1].min(p.1)];
        *hi = [hi[0].max(p.0), hi[1].max(p.1)];
    }
    b
}

/// The vertices of a shape, with the field path of each (`HalfSpace` gives its two ends).
fn shape_points(shape: &Shape, base: &str) -> Vec<(String, P2)> {
    match shape {
        Shape::Polyline { points } | Shape::Polygon { points } => {
            points.iter().enumerate().map(|(k, p)| (format!("{base}.points.{k}"), *p)).collect()
        }
        Shape::Segment { a, b } => vec![(format!("{base}.a"), *a), (format!("{base}.b"), *b)],
        Shape::HalfSpace { point, normal, half_length } => {
            let n = (normal.0.hypot(normal.1)).max(f64::MIN_POSITIVE);
            let t = (normal.1 / n * half_length, -normal.0 / n * half_length);
            let f = format!("{base}.point");
            vec![(f.clone(), (point.0 - t.0, point.1 - t.1)), (f, (point.0 + t.0, point.1 + t.1))]
        }
    }
}

fn region_points(r: &Region) -> Vec<P2> {
    match r {
        Region::Rectangle { min, max } => vec![*min, (max.0, min.1), *max, (min.0, max.1)],
        Region::Polygon { points } => points.clone(),
        // The inscribed 64-gon: its area is within 0.2 % of the disc's.
        Region::Circle { center, radius } => (0..64)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 64.0;
                (center.0 + radius * t.cos(), center.1 + radius * t.sin())
            })
            .collect(),
    }
}

/// Checks the geometry of `s` and estimates its particle count. Problems are appended to
/// `out`; the estimate is `None` when the geometry is too broken to estimate.
pub fn check_domain(s: &Scene, limits: &Limits, out: &mut Vec<Problem>) -> Option<Estimate> {
    let before = out.len();
    let mut coords: Vec<(String, f64)> = Vec::new();
    let mut coord = |field: String, v: f64| coords.push((field, v));
    let point = |coord: &mut dyn FnMut(String, f64), field: String, p: P2| {
        coord(format!("{field}.0"), p.0);
        coord(format!("{field}.1"), p.1);
    };
    for (i, r) in s.regions.iter().enumerate() {
        match r {
            Region::Rectangle { min, max } => {
                point(&mut coord, format!("regions.{i}.min"), *min);
                point(&mut coord, format!("regions.{i}.max"), *max);
            }
            Region::Polygon { points } => {
                points.iter().enumerate().for_each(|(k, p)| point(&mut coord, format!("regions.{i}.points.{k}"), *p))
            }
            Region::Circle { center, radius } => {
                point(&mut coord, format!("regions.{i}.center"), *center);
                coord(format!("regions.{i}.radius"), *radius);
            }
        }
    }
    for (i, so) in s.solids.iter().enumerate() {
        let base = format!("solids.{i}.shape");
        match &so.shape {
            Shape::HalfSpace { point: c, half_length, .. } => {
                point(&mut coord, format!("{base}.point"), *c);
                coord(format!("{base}.half_length"), *half_length);
            }
            shape => shape_points(shape, &base).into_iter().for_each(|(f, p)| point(&mut coord, f, p)),
        }
    }
    if let Some(b) = &s.block {
        b.points.iter().enumerate().for_each(|(k, p)| point(&mut coord, format!("block.points.{k}"), *p));
    }
    for (i, g) in s.output.gauges.iter().enumerate() {
        coord(format!("output.gauges.{i}.x"), g.x + s.x_origin);
    }
    for (i, p) in s.output.pressure_probes.iter().enumerate() {
        point(&mut coord, format!("output.pressure_probes.{i}.at"), p.at);
    }
    for (i, p) in s.output.wall_sensors.iter().enumerate() {
        point(&mut coord, format!("output.wall_sensors.{i}.at"), p.at);
    }
    coord("x_origin".into(), s.x_origin);
    if let Some(w) = s.still_water_level {
        coord("still_water_level".into(), w);
    }
    for (name, p) in [("periodic_x", s.periodic_x), ("periodic_y", s.periodic_y)] {
        if let Some(p) = p {
            point(&mut coord, name.into(), p);
        }
    }
    if let Some(f) = &s.output.front {
        coord("output.front.wall_x".into(), f.wall_x);
        coord("output.front.bed_y".into(), f.bed_y);
    }
    for (field, v) in coords {
        // Non-finite values are reported once, by the finiteness check.
        if v.is_finite() && v.abs() > MAX_COORD {
            out.push((field, format!("{} m lies outside the scene extent |x|, |y| ≤ {MAX_COORD} m", num(v))));
        }
    }
    if out.len() > before {
        // Out-of-extent numbers make the containment tests and the estimate meaningless.
        return None;
    }
    containment(s, out);
    estimate(s, limits, out)
}

/// Fluid, block, gauges and probes inside the tank: the bounding box of the solids, in the
/// directions that are not periodic.
fn containment(s: &Scene, out: &mut Vec<Problem>) {
    let solid_pts: Vec<P2> = s.solids.iter().flat_map(|so| shape_points(&so.shape, "")).map(|(_, p)| p).collect();
    let Some((lo, hi)) = bbox(solid_pts.into_iter()) else { return };
    let (mut lo, mut hi) = (lo, hi);
    let periodic = [s.periodic_x, s.periodic_y];
    for d in 0..2 {
        if let Some((a, b)) = periodic[d] {
            (lo[d], hi[d]) = (a.min(lo[d]), b.max(hi[d]));
        }
    }
    // Half a spacing of slack: a region drawn to the wall's line is inside.
    let tol = 0.5 * s.dx.abs();
    let inside = |p: P2, d: usize| {
        let v = if d == 0 { p.0 } else { p.1 };
        periodic[d].is_some() || !v.is_finite() || (v >= lo[d] - tol && v <= hi[d] + tol)
    };
    let tank = format!("the solids' bounding box ({}, {}) – ({}, {})", lo[0], lo[1], hi[0], hi[1]);
    for (i, r) in s.regions.iter().enumerate() {
        let pts = region_points(r);
        if let Some(p) = pts.iter().find(|p| !(inside(**p, 0) && inside(**p, 1))) {
            out.push((format!("regions.{i}"), format!("fluid region reaches ({}, {}), outside {tank}", p.0, p.1)));
        }
    }
    for (i, g) in s.output.gauges.iter().enumerate() {
        let x = g.x + s.x_origin;
        if !inside((x, lo[1]), 0) {
            out.push((
                format!("output.gauges.{i}.x"),
                format!(
                    "gauge `{}` at x = {x} m (x_origin + x) lies outside the tank, x in [{}, {}]",
                    g.name, lo[0], hi[0]
                ),
            ));
        }
    }
    for (i, p) in s.output.pressure_probes.iter().enumerate() {
        if !(inside(p.at, 0) && inside(p.at, 1)) {
            out.push((
                format!("output.pressure_probes.{i}.at"),
                format!("probe `{}` at ({}, {}) lies outside {tank}", p.name, p.at.0, p.at.1),
            ));
        }
    }
    if let Some(b) = &s.block {
        let thickness = 3.0 * s.dx.abs();
        let poly = ccw(b.points.iter().map(|p| [p.0, p.1]).collect());
        let n = poly.len().max(1) as f64;
        let c = poly.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        for so in &s.solids {
            let g = solid_geometry(&so.shape, thickness);
            if g.contains(c, 0.0) {
                out.push(("block.points".into(), format!("block `{}` lies inside solid `{}`", b.name, so.name)));
            }
            // A block edge through a wall line: the block pierces a wall thinner than itself.
            let bp = &b.points;
            let sp: Vec<P2> = shape_points(&so.shape, "").into_iter().map(|(_, p)| p).collect();
            let closed = matches!(so.shape, Shape::Polygon { .. });
            let mut walls: Vec<(P2, P2)> = sp.windows(2).map(|w| (w[0], w[1])).collect();
            if closed && sp.len() > 2 {
                walls.push((sp[sp.len() - 1], sp[0]));
            }
            let hit = (0..bp.len()).find_map(|k| {
                let (a, c) = (bp[k], bp[(k + 1) % bp.len()]);
                walls.iter().find(|(p, q)| crosses(a, c, *p, *q, 0.25 * s.dx)).map(|_| a)
            });
            if let Some(a) = hit.filter(|_| bp.len() >= 3) {
                out.push((
                    "block.points".into(),
                    format!(
                        "block `{}` overlaps solid `{}`: its edge from ({}, {}) crosses the wall",
                        b.name, so.name, a.0, a.1
                    ),
                ));
            }
            // A solid's vertex strictly inside the block: the block straddles the wall.
            if poly.len() >= 3 {
                if let Some(v) =
                    shape_points(&so.shape, "").iter().find(|(_, v)| in_convex(&poly, [v.0, v.1], 0.25 * s.dx))
                {
                    out.push((
                        "block.points".into(),
                        format!(
                            "block `{}` overlaps solid `{}`, whose vertex ({}, {}) lies inside it",
                            b.name, so.name, v.1 .0, v.1 .1
                        ),
                    ));
                }
            }
        }
    }
}

fn estimate(s: &Scene, limits: &Limits, out: &mut Vec<Problem>) -> Option<Estimate> {
    let dx = s.dx;
    if !(dx.is_finite() && dx > 0.0) {
        return None;
    }
    let layers = s.wall_layers.unwrap_or_else(|| (2.0 * s.h_factor - 1e-9).ceil().max(1.0) as usize) as f64;
    let mut e = Estimate::default();
    for r in &s.regions {
        let pts = region_points(r);
        let a: Vec<[f64; 2]> = pts.iter().map(|p| [p.0, p.1]).collect();
        e.fluid += signed_area(&a).abs() / (dx * dx);
        if let Some((lo, hi)) = bbox(pts.into_iter()) {
            e.lattice += ((hi[0] - lo[0]) / dx).round().max(0.0) * ((hi[1] - lo[1]) / dx).round().max(0.0);
        }
    }
    for so in &s.solids {
        let len = match &so.shape {
            Shape::Polyline { points } => length(points, false),
            Shape::Polygon { points } => length(points, true),
            Shape::Segment { a, b } => length(&[*a, *b], false),
            Shape::HalfSpace { half_length, .. } => 2.0 * half_length.abs(),
        };
        e.wall += (len / dx + 1.0) * layers;
    }
    if let Some(b) = &s.block {
        e.body += (length(&b.points, true) / dx + 1.0) * layers;
    }
    if e.total().is_nan() || e.lattice.is_nan() {
        // A NaN coordinate, reported as such already. (An infinite estimate, from a dx
        // near zero, is refused below like any other over the limit.)
        return None;
    }
    let max = limits.max_particles as f64;
    if e.total() > max {
        out.push((
            "dx".into(),
            format!(
                "dx = {} m gives an estimated {} particles ({} fluid, {} wall, {} body; about {} at {} B each), over the limit of {} (--max-particles {}, about {}): coarsen dx or raise --max-particles",
                num(dx),
                count(e.total()),
                count(e.fluid),
                count(e.wall),
                count(e.body),
                gib(e.bytes()),
                BYTES_PER_PARTICLE,
                limits.max_particles,
                limits.max_particles,
                gib(max * BYTES_PER_PARTICLE as f64)
            ),
        ));
    } else if e.lattice > 4.0 * max {
        out.push((
            "regions".into(),
            format!(
                "the fluid regions' bounding boxes hold {} lattice points at dx = {} m, more than 4 × --max-particles ({}): the fill would scan them all",
                count(e.lattice), num(dx), limits.max_particles
            ),
        ));
    }
    Some(e)
}
