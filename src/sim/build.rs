//! Scene → particles, solver and bodies.

use super::coupling::RapierCoupling;
use crate::bodies::{BlockDesc, Bodies, MotionDesc, SlideLaw, SolidDesc};
use crate::boundary::{fill_fluid, in_region, lattice_top_offset, sample_walls, Spacing, WallSample};
use crate::gap_fill::{fill_gaps, GapFill};
use crate::isph::{Solver, SolverConfig};
use crate::kernel::Kernel;
use crate::neighbours::Periodic;
use crate::output::summary::{Counts, Summary};
use crate::particles::{Owner, Particles, SurfaceFlag};
use crate::scene::geometry::{ccw, in_convex, signed_area, solid_geometry, SolidGeometry};
use crate::scene::{InitialVelocity, LoadedScene, Motion, Scene, TableInterpolation};
use std::f64::consts::PI;

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Bodies(#[from] crate::bodies::BodyError),
    #[error("{path}: {msg}")]
    Table { path: String, msg: String },
    #[error("scene `{0}` has no fluid and no block: nothing to simulate")]
    Empty(String),
}

/// Everything a run owns.
pub struct Built {
    pub parts: Particles,
    pub solver: Solver,
    pub coupling: Option<RapierCoupling>,
    /// 0 fluid, 1 fixed wall, 2 body, per particle (for frames).
    pub kinds: Vec<u8>,
    /// Boundary particle indices of each fixed solid (for run-up).
    pub solid_walls: Vec<Vec<u32>>,
    pub counts: Counts,
    /// Bounding box of the boundary particles, (min, max).
    pub bbox: ([f64; 2], [f64; 2]),
    pub still_water: f64,
    pub initial_volume: f64,
}

/// The solver's configuration resolved from a scene.
pub fn solver_config(s: &Scene) -> SolverConfig {
    let h = s.h_factor * s.dx;
    let thickness = wall_layers(s) as f64 * s.dx;
    SolverConfig {
        scheme: s.scheme,
        dx: s.dx,
        kernel: Kernel::new(s.kernel, h),
        gravity: [s.gravity.0, s.gravity.1],
        rho0: s.fluid.density,
        mu: s.fluid.viscosity,
        rheology: s.fluid.rheology.clone(),
        implicit_viscosity: s.fluid.implicit_viscosity,
        pair_mean: s.fluid.pair_mean,
        modified: s.modified.clone(),
        paper: s.paper.clone(),
        time: s.time.clone(),
        coupling: s.coupling.clone(),
        solve: s.solver.clone(),
        periodic_x: s.periodic_x.map(|(lo, hi)| Periodic { lo, hi }),
        periodic_y: s.periodic_y.map(|(lo, hi)| Periodic { lo, hi }),
        solids: s.solids.iter().map(|so| solid_geometry(&so.shape, thickness)).collect(),
    }
}

/// Number of boundary layers that fill the kernel support 2h.
pub fn wall_layers(s: &Scene) -> usize {
    s.wall_layers.unwrap_or_else(|| (2.0 * s.h_factor - 1e-9).ceil() as usize)
}

fn read_table(path: &std::path::Path) -> Result<(Vec<f64>, Vec<f64>), BuildError> {
    let terr = |msg: String| BuildError::Table {
        path: path.display().to_string(),
        msg: format!("`block.motion.file`: {msg}"),
    };
    let series_t = crate::compare::read_series(path, Some("t"), "s").map_err(|e| terr(e.to_string()))?;
    // Named here, with the file and the row, rather than only by the slide law's own check.
    if let Some(k) = series_t.t.windows(2).position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater)) {
        let (a, b) = (series_t.t[k], series_t.t[k + 1]);
        return Err(terr(format!(
            "column `t`: times must increase strictly, but data row {} has t = {b} after t = {a}",
            k + 2
        )));
    }
    Ok((series_t.t, series_t.v))
}

pub fn build(loaded: &LoadedScene) -> Result<Built, BuildError> {
    let s = &loaded.scene;
    let dx = s.dx;
    let layers = wall_layers(s);
    let thickness = layers as f64 * dx;
    let geoms: Vec<SolidGeometry> = s.solids.iter().map(|so| solid_geometry(&so.shape, thickness)).collect();
    let block_poly: Option<Vec<[f64; 2]>> =
        s.block.as_ref().map(|b| ccw(b.points.iter().map(|p| [p.0, p.1]).collect()));
    let block_geom = block_poly.as_ref().map(|p| {
        solid_geometry(&crate::scene::Shape::Polygon { points: p.iter().map(|q| (q[0], q[1])).collect() }, thickness)
    });

    // Fluid first: the lattice minus everything solid.
    let mut obstacles: Vec<&SolidGeometry> = geoms.iter().collect();
    if let Some(g) = &block_geom {
        obstacles.push(g);
    }
    let mut fluid = fill_fluid(&s.regions, dx, &obstacles);
    if fluid.is_empty() && s.block.is_none() {
        return Err(BuildError::Empty(s.name.clone()));
    }
    let mut spacing = Spacing::new(0.5 * dx);
    let mut walls: Vec<(WallSample, Owner)> = vec![];
    let mut wall_ranges = vec![];
    for (k, g) in geoms.iter().enumerate() {
        let start = walls.len();
        let others: Vec<&SolidGeometry> = geoms.iter().collect();
        // A row particle is kept if it lies inside any solid, so walls that meet join up.
        let ws = sample_walls(&g.edges, |p| others.iter().any(|o| o.contains(p, 0.0)), dx, layers, &mut spacing);
        walls.extend(ws.into_iter().map(|w| (w, Owner::Solid(k as u32))));
        wall_ranges.push(start..walls.len());
    }
    // Along a periodic direction the rows must cover the period exactly once: images beyond it
    // would be counted twice through the minimum-image search.
    let in_period = |x: f64, p: Option<(f64, f64)>| p.is_none_or(|(lo, hi)| x >= lo && x < hi);
    let periodic = s.periodic_x.is_some() || s.periodic_y.is_some();
    walls.retain(|w| in_period(w.0.pos[0], s.periodic_x) && in_period(w.0.pos[1], s.periodic_y));
    let n_fixed = walls.len();
    // Body particles are sampled on their own: they move, so they never merge with walls.
    if let (Some(g), Some(poly)) = (&block_geom, &block_poly) {
        let mut sp = Spacing::new(0.5 * dx);
        let ws = sample_walls(&g.edges, |p| in_convex(poly, p, 0.0), dx, layers, &mut sp);
        walls.extend(ws.into_iter().map(|w| (w, Owner::Body(0))));
    }
    // A periodic scene's walls were trimmed to the period (their ranges below would shift),
    // and its lattice tiles the period exactly: no gap fill there.
    let gaps = if s.fill_gaps && !periodic && !fluid.is_empty() {
        let wall_pos: Vec<[f64; 2]> = walls.iter().map(|w| w.0.pos).collect();
        // Clear of the regions' outlines as the lattice is (its points are dx/2 inside), so
        // that nothing is added above the free surface.
        let may_hold = |p: [f64; 2]| {
            s.regions.iter().any(|r| in_region(r, p, 0.45 * dx)) && !obstacles.iter().any(|g| g.contains(p, -0.45 * dx))
        };
        fill_gaps(&mut fluid, &wall_pos, &obstacles, may_hold, dx, s.h_factor * dx)
    } else {
        GapFill::default()
    };
    let solid_walls: Vec<Vec<u32>> = if periodic {
        // Trimmed walls: find each solid's particles by owner.
        (0..geoms.len())
            .map(|k| {
                (0..n_fixed)
                    .filter(|&i| walls[i].1 == Owner::Solid(k as u32))
                    .map(|i| (i + fluid.len()) as u32)
                    .collect()
            })
            .collect()
    } else {
        wall_ranges.iter().map(|r| ((r.start + fluid.len()) as u32..(r.end + fluid.len()) as u32).collect()).collect()
    };

    let nf = fluid.len();
    let rho0 = s.fluid.density;
    let mut parts = Particles {
        nf,
        pos: fluid.iter().copied().chain(walls.iter().map(|w| w.0.pos)).collect(),
        vel: vec![[0.0; 2]; nf + walls.len()],
        p: vec![0.0; nf],
        rho: vec![rho0; nf],
        flag: vec![SurfaceFlag::Interior; nf],
        acc: vec![[0.0; 2]; nf],
        wall_acc: vec![[0.0; 2]; walls.len()],
        wall_normal: walls.iter().map(|w| w.0.normal).collect(),
        wall_depth: walls.iter().map(|w| w.0.depth).collect(),
        wall_owner: walls.iter().map(|w| w.1).collect(),
        wall_local: walls.iter().map(|w| w.0.pos).collect(),
        wall_local_normal: walls.iter().map(|w| w.0.normal).collect(),
        mass: rho0 * dx * dx,
        rho0,
    };
    for (i, x) in fluid.iter().enumerate() {
        parts.vel[i] = match &s.initial_velocity {
            InitialVelocity::Rest => [0.0, 0.0],
            InitialVelocity::Uniform { u } => [u.0, u.1],
            InitialVelocity::TaylorGreen { u0, l } => {
                let (a, b) = (2.0 * PI * x[0] / l, 2.0 * PI * x[1] / l);
                [-u0 * a.cos() * b.sin(), u0 * a.sin() * b.cos()]
            }
            InitialVelocity::Strain { a0, center } => [a0 * (x[0] - center.0), -a0 * (x[1] - center.1)],
            &InitialVelocity::StandingWave { amplitude, wavelength, depth, bed, x0 } => {
                let g = (s.gravity.0 * s.gravity.0 + s.gravity.1 * s.gravity.1).sqrt();
                standing_wave_velocity(amplitude, wavelength, depth, bed, x0, g, *x)
            }
        };
    }

    let coupling = match (&s.block, &block_poly) {
        (Some(b), Some(poly)) => {
            let mass = match (b.mass, b.density) {
                (Some(m), _) => m / s.width,
                (None, Some(d)) => d * signed_area(poly).abs(),
                _ => unreachable!("validated"),
            };
            let motion = match &b.motion {
                Motion::Dynamic => MotionDesc::Dynamic,
                Motion::LnCosh { a0, u_t, stop } => MotionDesc::Prescribed {
                    dir: [b.direction.0, b.direction.1],
                    law: SlideLaw::LnCosh { a0: *a0, u_t: *u_t, stop: *stop },
                },
                Motion::Table { file, interpolation } => {
                    let (t, sv) = read_table(&loaded.dir().join(file))?;
                    let law = match interpolation {
                        TableInterpolation::MonotoneCubic => SlideLaw::monotone_cubic(t, sv),
                        TableInterpolation::Linear => SlideLaw::Table { t, s: sv },
                    };
                    MotionDesc::Prescribed { dir: [b.direction.0, b.direction.1], law }
                }
            };
            let solids: Vec<SolidDesc> = s
                .solids
                .iter()
                .zip(&geoms)
                .map(|(so, g)| SolidDesc {
                    name: so.name.clone(),
                    parts: g.parts.clone(),
                    // Rapier takes the minimum of the two: an unset solid defers to the block.
                    friction: so.friction.unwrap_or(f64::MAX.sqrt()),
                })
                .collect();
            let block = BlockDesc {
                name: b.name.clone(),
                vertices: poly.clone(),
                mass,
                friction: b.friction,
                restitution: b.restitution,
                lock_rotation: b.lock_rotation,
                motion,
            };
            let g = [s.gravity.0, s.gravity.1];
            let bodies = Bodies::new(&solids, &[block], g)?;
            let c = RapierCoupling::new(bodies, &mut parts, s.time.body_substeps, block_geom.clone().expect("block"));
            Some(c)
        }
        _ => None,
    };

    let kinds: Vec<u8> = (0..parts.n())
        .map(|i| {
            if i < nf {
                0
            } else if matches!(parts.wall_owner[i - nf], Owner::Body(_)) {
                2
            } else {
                1
            }
        })
        .collect();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in parts.pos[nf..nf + n_fixed].iter().chain(if n_fixed == 0 { fluid.iter() } else { [].iter() }) {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    if let Some((a, b)) = s.periodic_x {
        (lo[0], hi[0]) = (a, b);
    }
    if let Some((a, b)) = s.periodic_y {
        (lo[1], hi[1]) = (a, b);
    }
    let still_water =
        s.still_water_level.unwrap_or_else(|| fluid.iter().map(|p| p[1]).fold(f64::MIN, f64::max) + 0.5 * dx);
    let counts = Counts {
        fluid: nf,
        wall: n_fixed,
        body: walls.len() - n_fixed,
        gap_filled: gaps.inserted,
        gap_relaxed: gaps.relaxed,
        lattice_top_offset_m: s.regions.iter().map(|r| lattice_top_offset(r, dx)).collect(),
    };
    let solver = Solver::new(solver_config(s));
    Ok(Built {
        parts,
        solver,
        coupling,
        kinds,
        solid_walls,
        counts,
        bbox: (lo, hi),
        still_water,
        initial_volume: nf as f64 * dx * dx,
    })
}

impl Built {
    pub fn summary_header(&self, loaded: &LoadedScene) -> Summary {
        let s = &loaded.scene;
        Summary {
            scene: s.name.clone(),
            scene_file: loaded.path.display().to_string(),
            scene_hash: loaded.hash.clone(),
            overrides: loaded.overrides.clone(),
            code_version: crate::output::code_version(),
            scheme: format!("{:?}", s.scheme),
            dx: s.dx,
            h: s.h_factor * s.dx,
            particles: self.counts.clone(),
            end_time_s: s.end_time,
            threads: rayon::current_num_threads(),
            status: "running".into(),
            ..Default::default()
        }
    }
}

/// The velocity of [`InitialVelocity::StandingWave`] at x: linear theory at the instant of a
/// flat surface (see there).
pub fn standing_wave_velocity(a: f64, wavelength: f64, d: f64, bed: f64, x0: f64, g: f64, x: [f64; 2]) -> [f64; 2] {
    let k = 2.0 * PI / wavelength;
    let omega = (g * k * (k * d).tanh()).sqrt();
    let c = a * omega / (k * d).sinh();
    let (z, s) = (k * (x[1] - bed), k * (x[0] - x0));
    [c * z.cosh() * s.sin(), -c * z.sinh() * s.cos()]
}

#[cfg(test)]
mod tests {
    use crate::isph::NoBodies;

    /// Linear theory's standing wave at the instant of a flat surface: divergence- and
    /// curl-free, no flow through the bed, the surface moving at −aω cos(k(x − x0)), and the
    /// particles of `standing_wave_flat.ron` carrying ¼ρga²L of kinetic energy (6.13 J/m), all
    /// the wave's energy.
    #[test]
    fn standing_wave_start_is_linear_theory() {
        let (a, lw, d, bed, x0, g) = (0.05, 2.0, 0.5, 0.1, 0.3, 9.81);
        let u = |x: f64, y: f64| super::standing_wave_velocity(a, lw, d, bed, x0, g, [x, y]);
        let k = 2.0 * std::f64::consts::PI / lw;
        let omega = (g * k * (k * d).tanh()).sqrt();
        let e = 1e-5;
        for &(x, y) in &[(0.1, 0.2), (0.45, 0.35), (0.9, 0.55), (1.3, 0.12)] {
            let div = (u(x + e, y)[0] - u(x - e, y)[0] + u(x, y + e)[1] - u(x, y - e)[1]) / (2.0 * e);
            let curl = (u(x + e, y)[1] - u(x - e, y)[1] - u(x, y + e)[0] + u(x, y - e)[0]) / (2.0 * e);
            assert!(div.abs() < 1e-6 && curl.abs() < 1e-6, "({x}, {y}): div {div}, curl {curl}");
            assert!(u(x, bed)[1].abs() < 1e-15, "flow through the bed at x = {x}");
            let vs = u(x, bed + d)[1];
            let exact = -a * omega * (k * (x - x0)).cos();
            assert!((vs - exact).abs() < 1e-12, "surface at x = {x}: {vs} vs {exact}");
        }
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/standing_wave_flat.ron");
        let loaded = crate::scene::load_scene(&path, &[], None, None).unwrap();
        let b = super::build(&loaded).unwrap();
        let ke: f64 = b.parts.vel[..b.parts.nf].iter().map(|v| 0.5 * b.parts.mass * (v[0] * v[0] + v[1] * v[1])).sum();
        let exact = 0.25 * 1000.0 * 9.81 * 0.05 * 0.05 * 1.0;
        assert!((ke / exact - 1.0).abs() < 0.005, "KE {ke} J/m vs ¼ρga²L {exact}");
    }

    /// The fluid is renumbered in cell order every 25 steps. The PPE must still match each
    /// unknown with the unknown the same particle was one step earlier, so that the AMG
    /// hierarchy can be kept across the renumbering (`isph::pressure`).
    #[test]
    fn unknowns_are_matched_across_a_renumbering() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/still_water.ron");
        let loaded = crate::scene::load_scene(&path, &["dx=0.05".into()], None, None).unwrap();
        let mut b = super::build(&loaded).unwrap();
        let mut t = 0.0;
        let mut checked = 0;
        for _ in 0..27 {
            let nf = b.parts.nf;
            let before = b.parts.pos[..nf].to_vec();
            let prev_of = b.solver.ws.unknown_of.clone();
            let renumbered = b.solver.steps == 25;
            t += b.solver.step(&mut b.parts, &mut NoBodies, t).unwrap().dt;
            let ws = &b.solver.ws;
            if renumbered {
                assert!(ws.perm.iter().enumerate().any(|(i, &p)| p as usize != i), "the renumbering moved nothing");
            }
            if prev_of.is_empty() {
                continue;
            }
            let mut matched = 0;
            for (r, &o) in ws.old_of_new.iter().enumerate() {
                if o != u32::MAX {
                    // pos0: this step's start, after the renumbering.
                    assert_eq!(ws.pos0[ws.unknown_of[r] as usize], before[prev_of[o as usize] as usize], "unknown {r}");
                    matched += 1;
                }
            }
            assert!(matched as f64 >= 0.95 * ws.unknown_of.len() as f64, "{matched} of {}", ws.unknown_of.len());
            checked += renumbered as usize;
        }
        assert_eq!(checked, 1);
    }
}
