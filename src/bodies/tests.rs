use super::geometry::hide_internal_edges;
use super::*;

const G: f64 = 9.81;

fn rot(p: Vec2, th: f64) -> Vec2 {
    let (s, c) = th.sin_cos();
    [c * p[0] - s * p[1], s * p[0] + c * p[1]]
}
fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<Vec2> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}
fn block(name: &str, vertices: Vec<Vec2>, mass: f64, mu: f64, lock: bool) -> BlockDesc {
    BlockDesc {
        name: name.into(),
        vertices,
        mass,
        friction: mu,
        restitution: 0.0,
        lock_rotation: lock,
        motion: MotionDesc::Dynamic,
    }
}

/// Incline descending towards +x at angle θ, block (square of side b) resting on it.
fn incline_scene(theta: f64, mu: f64, b: f64) -> (Vec<SolidDesc>, Vec<BlockDesc>) {
    let th = -theta;
    let slab: Vec<Vec2> = rect(-5.0, -1.0, 5.0, 0.0).into_iter().map(|p| rot(p, th)).collect();
    let sq: Vec<Vec2> = rect(-b / 2.0, 0.0, b / 2.0, b).into_iter().map(|p| rot(p, th)).collect();
    (
        vec![SolidDesc { name: "slope".into(), parts: vec![slab], friction: 1.0 }],
        vec![block("block", sq, 2.0, mu, true)],
    )
}

fn run(bodies: &mut Bodies, t_end: f64, dt: f64, n: usize, loads: &[FluidLoad]) {
    let steps = (t_end / dt).round() as usize;
    for i in 0..steps {
        bodies.step(i as f64 * dt, dt, n, loads).unwrap();
    }
}

#[test]
fn mass_and_inertia_exact() {
    // Right triangle with legs 1 (x) and 2 (y): A = 1, I_C = m (b² + h²)/18 for a right
    // triangle about its centroid.
    let tri = vec![[1.0, 1.0], [2.0, 1.0], [1.0, 3.0]];
    let bodies = Bodies::new(&[], &[block("tri", tri, 3.7, 0.3, false)], [0.0, -G]).unwrap();
    assert!((bodies.mass(0) - 3.7).abs() <= 1e-12 * 3.7, "mass {}", bodies.mass(0));
    let i_exp = 3.7 * (1.0 + 4.0) / 18.0;
    assert!((bodies.inertia(0) - i_exp).abs() < 1e-12);
    let rb_i = bodies.rigid_bodies[bodies.blocks[0].handle].mass_properties().local_mprops.principal_inertia();
    assert!((rb_i - i_exp).abs() < 1e-12, "rapier inertia {rb_i} vs {i_exp}");
    let (c, ang) = bodies.pose(0);
    assert!((c[0] - 4.0 / 3.0).abs() < 1e-14 && (c[1] - 5.0 / 3.0).abs() < 1e-14 && ang == 0.0);
}

#[test]
fn dry_slide_matches_coulomb() {
    let theta = 30f64.to_radians();
    let mu = 0.2;
    let (solids, blocks) = incline_scene(theta, mu, 0.2);
    let d = [theta.cos(), -theta.sin()];
    let acc = G * (theta.sin() - mu * theta.cos());
    let dt = 1e-3;
    let loads = [FluidLoad::default()];
    for n in [1, 2, 8] {
        let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
        let c0 = bodies.state(0).com;
        run(&mut bodies, 1.0, dt, n, &loads);
        let c = bodies.state(0).com;
        let disp = (c[0] - c0[0]) * d[0] + (c[1] - c0[1]) * d[1];
        let rel = disp / (0.5 * acc) - 1.0;
        eprintln!("dry slide, {n} sub-steps: rel err {rel:.2e}");
        assert!(rel.abs() < 5e-3);
    }
    let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
    let c0 = bodies.state(0).com;
    run(&mut bodies, 1.0, dt, 4, &loads);
    let s = bodies.state(0);
    let disp = (s.com[0] - c0[0]) * d[0] + (s.com[1] - c0[1]) * d[1];
    let exact = 0.5 * acc * 1.0;
    let rel = (disp - exact) / exact;
    let normal_off = (s.com[0] - c0[0]) * -d[1] + (s.com[1] - c0[1]) * d[0];
    eprintln!(
        "dry slide: a = {acc:.5}, s = {disp:.6}, exact {exact:.6}, rel err {rel:.2e}, normal drift {normal_off:.2e}"
    );
    assert!(rel.abs() < 5e-3);
    assert!(normal_off.abs() < 1e-3);
    // Ledger: normal = m g cosθ, friction = μ·normal up the slope, and the ledger balances
    // the measured acceleration.
    let l = bodies.ledger(0);
    let m = 2.0;
    let n_mag = l.contact_normal[0].hypot(l.contact_normal[1]);
    let f_up = -(l.friction[0] * d[0] + l.friction[1] * d[1]);
    eprintln!(
        "ledger: N = {n_mag:.5} (exp {:.5}), F = {f_up:.5} (exp {:.5})",
        m * G * theta.cos(),
        mu * m * G * theta.cos()
    );
    assert!((n_mag - m * G * theta.cos()).abs() < 1e-3 * m * G);
    assert!((f_up - mu * m * G * theta.cos()).abs() < 1e-3 * m * G);
    for c in 0..2 {
        let sum = m * [0.0, -G][c] + l.contact_normal[c] + l.friction[c];
        assert!((sum - m * s.acc[c]).abs() < 1e-6 * m * G, "force balance {c}: {sum} vs {}", m * s.acc[c]);
    }
}

#[test]
fn no_slide_when_tan_below_mu() {
    let theta = 30f64.to_radians();
    let (solids, blocks) = incline_scene(theta, 0.7, 0.2);
    let mut bodies = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
    let c0 = bodies.state(0).com;
    run(&mut bodies, 1.0, 1e-3, 4, &[FluidLoad::default()]);
    let c = bodies.state(0).com;
    let disp = (c[0] - c0[0]).hypot(c[1] - c0[1]);
    eprintln!("static block: displacement {disp:.2e} m");
    assert!(disp < 1e-4);
}

fn stopper_scene(lock: bool) -> Bodies {
    let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 3.0, 0.0)], friction: 1.0 };
    let stop = SolidDesc { name: "stopper".into(), parts: vec![rect(0.6, 0.0, 0.7, 0.4)], friction: 1.0 };
    let blk = block("block", rect(0.0, 0.0, 0.2, 0.2), 2.0, 0.0, lock);
    let mut b = Bodies::new(&[floor, stop], &[blk], [0.0, -G]).unwrap();
    b.set_velocity(0, [3.0, 0.0], 0.0);
    b
}

#[test]
fn stopper_stops_block_dead() {
    for lock in [true, false] {
        let mut bodies = stopper_scene(lock);
        let dt = 1e-3;
        let loads = [FluidLoad::default()];
        let mut hit = None;
        let mut max_back = 0.0f64;
        let mut max_angle = 0.0f64;
        for i in 0..400 {
            bodies.step(i as f64 * dt, dt, 4, &loads).unwrap();
            let s = bodies.state(0);
            if hit.is_none() && s.vel[0] < 1.0 {
                hit = Some(i);
            }
            if let Some(h) = hit {
                if i >= h + 5 {
                    max_back = max_back.max(-s.vel[0]).max(s.vel[0].abs());
                }
            }
            max_angle = max_angle.max(s.angle.abs());
        }
        let s = bodies.state(0);
        let right = s.com[0] + 0.1;
        eprintln!(
            "stopper (lock {lock}): hit at step {hit:?}, max |vx| 5 steps after {max_back:.2e}, face at {right:.5}, |angle| ≤ {max_angle:.2e}, |v| end {:.2e}",
            s.vel[0].hypot(s.vel[1])
        );
        assert!(hit.is_some());
        assert!(max_back < 0.05, "bounce {max_back}");
        assert!((right - 0.6).abs() < 5e-3, "block face at {right}");
        assert!(s.vel[0].hypot(s.vel[1]) < 1e-2);
        assert!(max_angle < 1e-2, "tumbled: {max_angle}");
        if lock {
            assert_eq!(s.angle, 0.0);
        }
    }
}

#[test]
fn block_down_45_deg_slope_into_stopper() {
    // The landslide configuration: rotation free, triangle block on a 45° slope, stopper
    // perpendicular to the slope at its foot.
    let th = -45f64.to_radians();
    let slab: Vec<Vec2> = rect(-3.0, -0.5, 3.0, 0.0).into_iter().map(|p| rot(p, th)).collect();
    let stop: Vec<Vec2> = rect(1.0, 0.0, 1.1, 0.3).into_iter().map(|p| rot(p, th)).collect();
    let tri: Vec<Vec2> = vec![[0.0, 0.0], [0.5, 0.0], [0.0, 0.25]].into_iter().map(|p| rot(p, th)).collect();
    let solids = vec![
        SolidDesc { name: "slope".into(), parts: vec![slab], friction: 1.0 },
        SolidDesc { name: "stopper".into(), parts: vec![stop], friction: 1.0 },
    ];
    let mut bodies = Bodies::new(&solids, &[block("wedge", tri, 5.0, 0.1, false)], [0.0, -G]).unwrap();
    let loads = [FluidLoad::default()];
    run(&mut bodies, 1.5, 1e-3, 4, &loads);
    let s = bodies.state(0);
    let speed = s.vel[0].hypot(s.vel[1]);
    // Tip of the wedge, in the slope frame, must rest against the stopper face x = 1.
    let (tip, _, _) = bodies.point_kinematics(0, bodies.local_vertices(0)[1]);
    let tip_x = rot(tip, -th)[0];
    eprintln!("45° slide into stopper: |v| end {speed:.2e}, angle {:.2e}, tip at slope x = {tip_x:.5}", s.angle);
    assert!(speed < 1e-2 && s.angle.abs() < 1e-2);
    // Without `hide_internal_edges` the tip ends 2.3 mm inside the stopper, still creeping.
    assert!((tip_x - 1.0).abs() < 2e-4);
}

#[test]
fn internal_edges_are_hidden() {
    let slab = rect(-1.0, -0.5, 2.0, 0.0);
    let stop = rect(1.0, 0.0, 1.1, 0.3);
    let out = hide_internal_edges(&[slab.clone(), stop.clone()], 1e-4);
    assert_eq!(out[0], slab, "slab top is only partly covered: unchanged");
    // Stopper bottom edge (0 → 1) pushed down into the slab, the rest untouched.
    assert_eq!(out[1][2..], stop[2..]);
    assert!(out[1][0][1] < -0.05 && out[1][0][1] >= -0.5 && out[1][0][0] == 1.0);
    assert!(out[1][1][1] == out[1][0][1] && out[1][1][0] == 1.1);
    // A stopper hanging over the slab's end is left alone.
    let over = rect(1.95, 0.0, 2.05, 0.3);
    assert_eq!(hide_internal_edges(&[slab, over.clone()], 1e-4)[1], over);
}

#[test]
fn constant_fluid_load_gives_f_over_m() {
    let mut bodies = Bodies::new(&[], &[block("free", rect(0.0, 0.0, 1.0, 0.5), 2.0, 0.3, false)], [0.0, -G]).unwrap();
    let load = [FluidLoad { pressure: [4.0, 0.0], viscous: [1.0, 0.0], torque: 0.0 }];
    let dt = 1e-3;
    run(&mut bodies, 0.1, dt, 3, &load);
    let s = bodies.state(0);
    eprintln!("free block: acc = {:?}, alpha = {:.2e}", s.acc, s.alpha);
    assert!((s.acc[0] - 2.5).abs() < 1e-9 && (s.acc[1] + G).abs() < 1e-9);
    assert!((s.vel[0] - 0.25).abs() < 1e-9);
    assert!(s.alpha.abs() < 1e-12 && s.omega.abs() < 1e-12);
    let l = bodies.ledger(0);
    assert_eq!(l.pressure, [4.0, 0.0]);
    assert_eq!(l.viscous, [1.0, 0.0]);
    assert_eq!(l.contact_normal, [0.0, 0.0]);
    // Torque: α = T / I.
    let mut bodies = Bodies::new(&[], &[block("spin", rect(0.0, 0.0, 1.0, 0.5), 2.0, 0.3, false)], [0.0, 0.0]).unwrap();
    let load = [FluidLoad { torque: 0.3, ..Default::default() }];
    run(&mut bodies, 0.01, dt, 2, &load);
    let s = bodies.state(0);
    let alpha = 0.3 / bodies.inertia(0);
    assert!((s.alpha - alpha).abs() < 1e-9 * alpha, "{} vs {alpha}", s.alpha);
    // point kinematics: v = V + Ω × r
    let (p, vel, _) = bodies.point_kinematics(0, [0.5, 0.0]);
    let r = [p[0] - s.com[0], p[1] - s.com[1]];
    assert!((vel[0] + s.omega * r[1]).abs() < 1e-12 && (vel[1] - s.omega * r[0]).abs() < 1e-12);
    assert!((bodies.max_point_speed(0) - s.omega.abs() * 0.5f64.hypot(0.25)).abs() < 1e-12);
}

#[test]
fn prescribed_ln_cosh() {
    let (a0, u_t) = (1.2, 2.5);
    let dir = [1.0 / 2f64.sqrt(), -1.0 / 2f64.sqrt()];
    let mut blk = block("slide", vec![[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]], 10.0, 0.3, true);
    blk.motion = MotionDesc::Prescribed { dir, law: SlideLaw::LnCosh { a0, u_t, stop: 1e9 } };
    let mut bodies = Bodies::new(&[], &[blk], [0.0, -G]).unwrap();
    let c0 = bodies.state(0).com;
    let (s0, t0) = (u_t * u_t / a0, u_t / a0);
    let dt = 1e-3;
    let mut err_s = 0.0f64;
    let mut err_v = 0.0f64;
    for i in 0..3000 {
        // Force on a kinematic body must be ignored.
        let load = [FluidLoad { pressure: [1e3, 1e3], ..Default::default() }];
        bodies.step(i as f64 * dt, dt, 3, &load).unwrap();
        let t = (i + 1) as f64 * dt;
        let s_exp = s0 * (t / t0).cosh().ln();
        let v_exp = u_t * (t / t0).tanh();
        let st = bodies.state(0);
        let s = (st.com[0] - c0[0]) * dir[0] + (st.com[1] - c0[1]) * dir[1];
        let off = (st.com[0] - c0[0]) * dir[1] - (st.com[1] - c0[1]) * dir[0];
        err_s = err_s.max((s - s_exp).abs()).max(off.abs());
        err_v = err_v.max((st.vel[0] - v_exp * dir[0]).abs()).max((st.vel[1] - v_exp * dir[1]).abs());
        assert_eq!(st.angle, 0.0);
    }
    eprintln!("LnCosh: max |s err| {err_s:.2e}, max |v err| {err_v:.2e}");
    assert!(err_s < 1e-9 && err_v < 1e-9);
    // Stop: held at `stop`, velocity 0.
    let law = SlideLaw::LnCosh { a0, u_t, stop: 1.0 };
    assert_eq!(law.eval(100.0), (1.0, 0.0));
    let table = SlideLaw::Table { t: vec![0.0, 1.0, 2.0], s: vec![0.0, 1.0, 1.5] };
    assert_eq!(table.eval(0.5), (0.5, 1.0));
    assert_eq!(table.eval(1.5), (1.25, 0.5));
    assert_eq!(table.eval(3.0), (1.5, 0.0));
}

#[test]
fn monotone_cubic_table_is_smooth_exact_on_lines_and_does_not_overshoot() {
    // A straight line is reproduced exactly, slope included.
    let t: Vec<f64> = (0..6).map(|k| 0.1 * k as f64).collect();
    let line = SlideLaw::monotone_cubic(t.clone(), t.iter().map(|x| 2.0 * x).collect());
    for k in 1..50 {
        let x = 0.0101 * k as f64;
        let (s, v) = line.eval(x);
        assert!((s - 2.0 * x).abs() < 1e-12 && (v - 2.0).abs() < 1e-12, "line at {x}: {s} {v}");
    }
    // A block from rest, s = ½at², that stops at a row and stays there: the velocity is
    // continuous at every row (a linear table jumps there), zero where the table rests, and
    // s never passes the rest position.
    let a = 3.0;
    let tt: Vec<f64> = (0..=20).map(|k| 0.05 * k as f64).collect();
    let ss: Vec<f64> = tt.iter().map(|&x| 0.5 * a * x.min(0.6).powi(2)).collect();
    let law = SlideLaw::monotone_cubic(tt.clone(), ss.clone());
    let rest = 0.5 * a * 0.36;
    let mut worst_jump: f64 = 0.0;
    for &tk in &tt[1..tt.len() - 1] {
        let (_, vm) = law.eval(tk - 1e-9);
        let (_, vp) = law.eval(tk + 1e-9);
        worst_jump = worst_jump.max((vp - vm).abs());
    }
    let lin = SlideLaw::Table { t: tt.clone(), s: ss.clone() };
    let lin_jump = (lin.eval(0.3 + 1e-9).1 - lin.eval(0.3 - 1e-9).1).abs();
    eprintln!("velocity jump at rows: cubic {worst_jump:.2e}, linear {lin_jump:.2e}");
    assert!(worst_jump < 1e-6 && lin_jump > 0.1);
    let mut v_err: f64 = 0.0;
    for k in 0..=1000 {
        let x = 1e-3 * k as f64;
        let (s, v) = law.eval(x);
        assert!(s <= rest + 1e-12 && v >= -1e-12, "overshoot at {x}: s {s}, v {v}");
        if x < 0.55 {
            v_err = v_err.max((v - a * x).abs());
        }
        if x >= 0.65 {
            assert!(v.abs() < 1e-12 && (s - rest).abs() < 1e-12);
        }
    }
    // Exact for a quadratic: the velocity up to the last rows before the stop is a·t.
    eprintln!("max |v − at| before the stop: {v_err:.2e}");
    assert!(v_err < 1e-9);
    assert_eq!(law.eval(2.0), (rest, 0.0));
}

#[test]
fn prescribed_block_pushes_dynamic_block() {
    // A kinematic pusher moving at constant speed along x pushes a free block on a
    // frictionless floor: the free block ends moving with it.
    let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-1.0, -0.5, 5.0, 0.0)], friction: 0.0 };
    let mut pusher = block("pusher", rect(0.0, 0.001, 0.2, 0.2), 1.0, 0.0, true);
    pusher.motion =
        MotionDesc::Prescribed { dir: [1.0, 0.0], law: SlideLaw::Table { t: vec![0.0, 10.0], s: vec![0.0, 10.0] } };
    let free = block("free", rect(0.3, 0.0, 0.5, 0.2), 1.0, 0.0, true);
    let mut bodies = Bodies::new(&[floor], &[pusher, free], [0.0, -G]).unwrap();
    run(&mut bodies, 0.5, 1e-3, 4, &[FluidLoad::default(); 2]);
    let s = bodies.state(1);
    eprintln!("pushed block: v = {:?}, ledger {:?}", s.vel, bodies.ledger(1));
    assert!((s.vel[0] - 1.0).abs() < 0.05);
    assert!(bodies.state(1).com[0] > 0.4 + 0.25);
}

#[test]
fn stacked_blocks_ledger() {
    // Two blocks stacked on a floor exercise both sides of Rapier's pair ordering
    // (a block as collider 1 and as collider 2): the ledger must give the net contact
    // force m·g upwards on each block.
    let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 2.0, 0.0)], friction: 1.0 };
    let lower = block("lower", rect(0.0, 0.0, 0.4, 0.2), 3.0, 0.5, false);
    let upper = block("upper", rect(0.1, 0.2, 0.3, 0.3), 1.0, 0.5, false);
    let mut bodies = Bodies::new(&[floor], &[lower, upper], [0.0, -G]).unwrap();
    run(&mut bodies, 0.3, 1e-3, 4, &[FluidLoad::default(); 2]);
    for (k, m) in [(0, 3.0), (1, 1.0)] {
        let l = bodies.ledger(k);
        eprintln!("stack {}: N = {:?}, F = {:?}", bodies.name(k), l.contact_normal, l.friction);
        let acc = bodies.state(k).acc;
        // Still settling a little on the soft contacts: check the balance N − m·g = m·a and
        // that N is m·g to 0.1 %.
        assert!((l.contact_normal[1] - m * G - m * acc[1]).abs() < 1e-9 * m * G);
        assert!((l.contact_normal[1] - m * G).abs() < 1e-3 * m * G && l.contact_normal[0].abs() < 1e-9);
        assert!(l.friction[0].abs() < 1e-9);
    }
}

#[test]
fn fast_block_does_not_tunnel() {
    // 20 m/s with dt = 2 ms and one sub-step: 4 cm per step against a 1 cm stopper.
    let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -0.5, 3.0, 0.0)], friction: 1.0 };
    let stop = SolidDesc { name: "stopper".into(), parts: vec![rect(0.6, 0.0, 0.61, 0.4)], friction: 1.0 };
    let mut bodies =
        Bodies::new(&[floor, stop], &[block("b", rect(0.0, 0.0, 0.2, 0.2), 2.0, 0.0, true)], [0.0, -G]).unwrap();
    bodies.set_velocity(0, [20.0, 0.0], 0.0);
    run(&mut bodies, 0.2, 2e-3, 1, &[FluidLoad::default()]);
    let s = bodies.state(0);
    eprintln!("fast block: right face at {:.5}, v = {:?}", s.com[0] + 0.1, s.vel);
    assert!(s.com[0] + 0.1 < 0.6 + 5e-3 && s.vel[0].abs() < 1e-2);
}

#[test]
fn non_finite_state_is_quarantined() {
    let mut bodies = Bodies::new(&[], &[block("b", rect(0.0, 0.0, 1.0, 1.0), 1.0, 0.2, false)], [0.0, -G]).unwrap();
    bodies.set_velocity(0, [f64::NAN, 0.0], 0.0);
    match bodies.step(0.5, 1e-3, 2, &[FluidLoad::default()]) {
        Err(BodyError::Quarantined { block, t }) => assert!(block == "b" && t > 0.5),
        other => panic!("expected Quarantined, got {other:?}"),
    }
    assert!(matches!(bodies.step(0.501, 1e-3, 2, &[FluidLoad::default()]), Err(BodyError::Quarantined { .. })));
}

#[test]
fn deterministic() {
    let go = || {
        let (solids, blocks) = incline_scene(30f64.to_radians(), 0.2, 0.2);
        let mut b = Bodies::new(&solids, &blocks, [0.0, -G]).unwrap();
        run(&mut b, 0.2, 1e-3, 4, &[FluidLoad { pressure: [0.3, 0.1], viscous: [0.0, 0.01], torque: 0.0 }]);
        (b.state(0).com, b.state(0).vel, b.ledger(0).friction)
    };
    assert_eq!(go(), go());
}

#[test]
fn bad_input() {
    let sq = rect(0.0, 0.0, 1.0, 1.0);
    match Bodies::new(&[], &[block("neg", sq.clone(), -1.0, 0.2, false)], [0.0, -G]) {
        Err(BodyError::Invalid { what }) => {
            assert!(what.contains("neg") && what.contains("mass"))
        }
        other => panic!("expected Invalid, got {:?}", other.err()),
    }
    // Clockwise and non-convex polygons.
    let cw: Vec<Vec2> = sq.iter().rev().cloned().collect();
    assert!(matches!(Bodies::new(&[], &[block("cw", cw, 1.0, 0.2, false)], [0.0, -G]), Err(BodyError::Invalid { .. })));
    let dart = vec![[0.0, 0.0], [2.0, 0.0], [1.0, 0.2], [1.0, 2.0]];
    assert!(matches!(
        Bodies::new(&[], &[block("dart", dart, 1.0, 0.2, false)], [0.0, -G]),
        Err(BodyError::Invalid { .. })
    ));
    // Overlap by 1 cm.
    let floor = SolidDesc { name: "floor".into(), parts: vec![rect(-2.0, -1.0, 2.0, 0.0)], friction: 1.0 };
    match Bodies::new(
        std::slice::from_ref(&floor),
        &[block("sunk", rect(0.0, -0.01, 0.2, 0.19), 1.0, 0.2, false)],
        [0.0, -G],
    ) {
        Err(BodyError::Overlap { block, solid, depth }) => {
            assert_eq!((block.as_str(), solid.as_str()), ("sunk", "floor"));
            assert!((depth - 0.01).abs() < 1e-9, "depth {depth}");
        }
        other => panic!("expected Overlap, got {:?}", other.err()),
    }
    // Touching within the tolerance is fine.
    assert!(Bodies::new(&[floor], &[block("ok", rect(0.0, -1e-6, 0.2, 0.2), 1.0, 0.2, false)], [0.0, -G]).is_ok());
    // Loads of the wrong length, non-finite loads.
    let mut b = Bodies::new(&[], &[block("b", sq, 1.0, 0.2, false)], [0.0, -G]).unwrap();
    assert!(matches!(b.step(0.0, 1e-3, 2, &[]), Err(BodyError::Invalid { .. })));
    let nan = [FluidLoad { pressure: [f64::NAN, 0.0], ..Default::default() }];
    assert!(matches!(b.step(0.0, 1e-3, 2, &nan), Err(BodyError::Invalid { .. })));
}
