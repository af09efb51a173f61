//! The block: Rapier's dry slide, sticking, the stopper, buoyancy, the prescribed slide and
//! the coarse Heinrich scenes.

mod common;
use common::*;

fn displacement(out: &std::path::Path) -> (Vec<f64>, Vec<f64>) {
    let p = out.join("bodies.csv");
    let (t, x, y) = (times(&p), column(&p, "x"), column(&p, "y"));
    let s = x.iter().zip(&y).map(|(a, b)| ((a - x[0]).powi(2) + (b - y[0]).powi(2)).sqrt()).collect();
    (t, s)
}

#[test]
fn dry_slide_follows_coulomb_law_and_stopper_stops_it() {
    let out = run_ok(&scene("dry_slide.ron", &[], None, Some(1.2)), "dry_slide");
    let (t, s) = displacement(&out);
    let a = 9.81 * (30f64.to_radians().sin() - 0.2 * 30f64.to_radians().cos());
    assert!((a - 3.2059).abs() < 1e-3);
    for (ti, si) in t.iter().zip(&s).filter(|(t, _)| **t > 0.1) {
        let exact = 0.5 * a * ti * ti;
        assert!((si - exact).abs() / exact < 0.005, "t = {ti}: {si} vs {exact}");
    }
    // tan 30° = 0.577 ≤ μ = 0.7: it sticks.
    let out = run_ok(&scene("dry_slide.ron", &["block.friction=0.7"], None, Some(1.0)), "dry_slide_stick");
    let (_, s) = displacement(&out);
    assert!(s.iter().all(|v| *v < 1e-4), "moved {:?}", s.last());
    // Long enough to reach the stopper: it stops there without tumbling.
    let out = run_ok(&scene("dry_slide.ron", &[], None, Some(2.5)), "dry_slide_stop");
    let p = out.join("bodies.csv");
    let (vx, angle) = (column(&p, "vx"), column(&p, "angle"));
    assert!(vx.last().unwrap().abs() < 1e-2, "still moving: {:?}", vx.last());
    assert!(angle.iter().all(|a| a.abs() < 1e-6), "tumbled");
}

/// A fixed block (prescribed slide that never starts) fully submerged feels ρ g V.
#[test]
fn submerged_fixed_block_feels_buoyancy() {
    let text = "Scene(name: \"buoyancy\", dx: 0.02, end_time: 0.4,
        regions: [Rectangle(min: (0.0, 0.0), max: (2.0, 1.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 1.5), (0.0, 0.0), (2.0, 0.0), (2.0, 1.5)]))],
        block: Some((name: \"block\", points: [(0.9, 0.4), (1.1, 0.4), (1.1, 0.6), (0.9, 0.6)], density: Some(2000.0),
                     motion: LnCosh(a0: 1.0, u_t: 1.0, stop: 0.0))),
        output: (probe_interval: 0.02))";
    let out = run_ok(&scene_text("buoyancy", text), "buoyancy");
    let p = out.join("bodies.csv");
    let fy = column(&p, "fp_y");
    let t = times(&p);
    // Mean over the last 0.2 s (after the start-up transient).
    let v: Vec<f64> = t.iter().zip(&fy).filter(|(t, _)| **t >= 0.2).map(|(_, f)| *f).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let exact = 1000.0 * 9.81 * 0.04;
    eprintln!("buoyancy {mean:.2} N/m vs ρgV = {exact:.2} N/m");
    assert!((mean - exact).abs() / exact < 0.02, "{mean} vs {exact}");
}

/// The prescribed s = s0 ln cosh(t/t0) slide is followed exactly and the fluid load on it is
/// reported.
#[test]
fn prescribed_slide_is_followed_and_loaded() {
    let text = std::fs::read_to_string(root().join("scenes/heinrich_submarine.ron")).unwrap();
    let text = text
        .replace("lock_rotation: true,", "lock_rotation: true,\n        motion: LnCosh(a0: 2.0, u_t: 1.0, stop: 0.6),");
    let mut loaded = scene_text("prescribed", &text);
    loaded.scene =
        slidewave::scene::load::apply_overrides(&loaded.scene, &["dx=0.06".into(), "end_time=0.4".into()]).unwrap();
    let out = run_ok(&loaded, "prescribed_lncosh");
    let (t, s) = displacement(&out);
    let (s0, t0) = (1.0 / 2.0, 1.0 / 2.0);
    for (ti, si) in t.iter().zip(&s) {
        let exact = (s0 * (ti / t0).cosh().ln()).min(0.6);
        assert!((si - exact).abs() <= 1e-6 * exact.max(1e-3), "t = {ti}: {si} vs {exact}");
    }
    let fp = column(&out.join("bodies.csv"), "fp_x");
    assert!(fp.iter().skip(2).any(|f| f.abs() > 1.0), "no fluid load reported");
}

/// A slide table read as a monotone cubic replays a smooth law: the same LnCosh slide given as
/// rows 0.02 s apart moves the block and loads it as the law itself does. Read as straight
/// lines the table's velocity jumps at every row, and the fluid answers each jump.
#[test]
fn a_slide_table_replays_a_smooth_law_and_its_loads() {
    let law = "LnCosh(a0: 2.0, u_t: 1.0, stop: 0.6)";
    let (s0, t0) = (1.0 / 2.0, 1.0 / 2.0);
    let dir = root().join("target").join("test-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let mut rows = String::from("# LnCosh(a0 2, u_t 1) sampled every 0.02 s (tests/blocks.rs)\nt,s\n");
    for k in 0..=40 {
        let t = 0.02 * k as f64;
        rows += &format!("{t},{:.15e}\n", s0 * (t / t0).cosh().ln());
    }
    std::fs::write(dir.join("lncosh_rows.csv"), rows).unwrap();
    let text = std::fs::read_to_string(root().join("scenes/heinrich_submarine.ron")).unwrap();
    let run = |motion: &str, name: &str| {
        let t = text.replace("lock_rotation: true,", &format!("lock_rotation: true,\n        motion: {motion},"));
        let mut loaded = scene_text(name, &t);
        loaded.scene =
            slidewave::scene::load::apply_overrides(&loaded.scene, &["dx=0.06".into(), "end_time=0.4".into()]).unwrap();
        let out = run_ok(&loaded, name);
        let p = out.join("bodies.csv");
        let speed: Vec<f64> = column(&p, "vx").iter().zip(column(&p, "vy")).map(|(a, b)| a.hypot(b)).collect();
        let load: Vec<f64> = column(&p, "fp_x").iter().zip(column(&p, "fp_y")).map(|(a, b)| a.hypot(b)).collect();
        (times(&p), speed, load)
    };
    let (t, v_law, f_law) = run(law, "table_law");
    let (t_c, v_c, f_c) = run("Table(file: \"lncosh_rows.csv\")", "table_cubic");
    let (t_l, v_l, f_l) = run("Table(file: \"lncosh_rows.csv\", interpolation: Linear)", "table_linear");
    assert!(t == t_c && t == t_l, "the runs sample different times");
    let worst = |a: &[f64], b: &[f64]| a.iter().zip(b).skip(1).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let peak = f_law.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    let (dv_c, dv_l) = (worst(&v_c, &v_law), worst(&v_l, &v_law));
    let (df_c, df_l) = (worst(&f_c, &f_law) / peak, worst(&f_l, &f_law) / peak);
    eprintln!(
        "table against the law: speed {dv_c:.2e} (cubic) / {dv_l:.2e} m/s (linear); pressure load {:.2} / {:.2} % of its peak {peak:.0} N/m",
        100.0 * df_c,
        100.0 * df_l
    );
    for (ti, v) in t.iter().zip(&v_law) {
        let exact = (1.0 / t0 * s0) * (ti / t0).tanh();
        assert!((v - exact).abs() < 1e-9, "the law's own speed at {ti}: {v} vs {exact}");
    }
    // The cubic's error is third order in the rows' spacing: 2e-4 m/s against 0.66 m/s.
    assert!(dv_c < 1e-3, "cubic table speed off the law by {dv_c}");
    assert!(df_c < 0.02, "cubic table's pressure load off the law's by {:.2} % of its peak", 100.0 * df_c);
    // The control: this comparison sees the linear table's jumps (32 % of the peak load when
    // this test was written), so the cubic's agreement is not the comparison's blindness.
    assert!(df_l > 5.0 * df_c && dv_l > 10.0 * dv_c, "linear {df_l} / {dv_l} against cubic {df_c} / {dv_c}");
}

/// Coarse Heinrich runs: the block reaches the stopper along the 45° slope and a wave of more
/// than 5 mm reaches the 4 m gauge.
#[test]
fn heinrich_coarse_submarine_and_aerial() {
    for file in ["heinrich_submarine.ron", "heinrich_aerial.ron"] {
        let out = run_ok(&scene(file, &[], Some(0.036), Some(3.0)), file);
        let p = out.join("bodies.csv");
        let (x, y, vx) = (column(&p, "x"), column(&p, "y"), column(&p, "vx"));
        let (dxs, dys) = (x.last().unwrap() - x[0], y.last().unwrap() - y[0]);
        assert!(dxs > 0.3, "{file}: block moved only {dxs} m");
        assert!((dys / dxs + 1.0).abs() < 0.02, "{file}: not along the 45° slope ({dxs}, {dys})");
        assert!(vx.last().unwrap().abs() < 0.05, "{file}: block not stopped");
        let g = column(&out.join("gauges.csv"), "g4m");
        let amp = g.iter().filter(|v| v.is_finite()).fold(0.0f64, |a, b| a.max(b.abs()));
        eprintln!("{file}: block travelled {:.3} m, |η| max at 4 m = {amp:.4} m", (dxs * dxs + dys * dys).sqrt());
        assert!(amp > 0.005, "{file}: wave at 4 m only {amp} m");
        let gs = std::fs::read_to_string(out.join("gauges.csv")).unwrap();
        assert!(gs.lines().next().unwrap() == "t,g4m,g8m,g12m");
    }
}

/// The draft of a box 0.2 m tall in a tank filled to 1 m, per sample: the water level beside
/// it (gauges `left` and `right`) less its bottom (centre y − 0.1).
fn box_drafts(out: &std::path::Path) -> Vec<f64> {
    let (b, g) = (out.join("bodies.csv"), out.join("gauges.csv"));
    let (y, left, right) = (column(&b, "y"), column(&g, "left"), column(&g, "right"));
    let n = y.len().min(left.len());
    (0..n).map(|k| 1.0 + 0.5 * (left[k] + right[k]) - (y[k] - 0.1)).collect()
}

/// A free body of half the water's density floats with half its height submerged: started at
/// that draft it stays there (mean and every sample within 5 %), measured against the water
/// level next to it.
#[test]
fn half_density_body_floats_at_half_height() {
    let text = "Scene(name: \"floating\", dx: 0.02, end_time: 2.0,
        regions: [Rectangle(min: (0.0, 0.0), max: (2.0, 1.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 1.6), (0.0, 0.0), (2.0, 0.0), (2.0, 1.6)]))],
        block: Some((name: \"box\", points: [(0.9, 0.9), (1.1, 0.9), (1.1, 1.1), (0.9, 1.1)], density: Some(500.0))),
        output: (probe_interval: 0.02, gauges: [(name: \"left\", x: 0.86), (name: \"right\", x: 1.14)]))";
    let out = run_ok(&scene_text("floating", text), "floating");
    let drafts = box_drafts(&out);
    let n = drafts.len();
    let mean = drafts.iter().sum::<f64>() / n as f64;
    eprintln!("floating box: mean draft {mean:.4} m (expected 0.1)");
    assert!((mean - 0.1).abs() < 0.005, "mean draft {mean}");
    assert!(drafts.iter().all(|d| (d - 0.1).abs() < 0.005), "draft left ±5 %");
}

/// A box of a fifth of the water's density, whose added mass is several times its own mass,
/// floats still at its draft (0.04 m) with the implicit coupling: every sample
/// within 2.5 %. The same box with the explicit coupling and the lagged body acceleration in the
/// wall condition (the explicit added-mass instability) leaves its draft by more than half of
/// it, which shows what the test guards against.
#[test]
fn light_box_floats_still_with_the_implicit_coupling() {
    let text = "Scene(name: \"light\", dx: 0.02, end_time: 1.5, coupling: (scheme: Implicit),
        regions: [Rectangle(min: (0.0, 0.0), max: (2.0, 1.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 1.6), (0.0, 0.0), (2.0, 0.0), (2.0, 1.6)]))],
        block: Some((name: \"box\", points: [(0.9, 0.96), (1.1, 0.96), (1.1, 1.16), (0.9, 1.16)], density: Some(200.0))),
        output: (probe_interval: 0.02, gauges: [(name: \"left\", x: 0.86), (name: \"right\", x: 1.14)]))";
    let out = run_ok(&scene_text("light_implicit", text), "light_implicit");
    let d = box_drafts(&out);
    let worst = d.iter().map(|v| (v - 0.04).abs() / 0.04).fold(0.0, f64::max);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    eprintln!("light box, implicit: largest draft error {:.2} %", 100.0 * worst);
    assert!(worst < 0.025, "draft left by {:.1} %", 100.0 * worst);
    assert!(summary.contains("\"scheme\": \"Implicit\""), "the coupling was not implicit");
    let explicit = scene_text(
        "light_explicit",
        &text.replace(
            "coupling: (scheme: Implicit),",
            "coupling: (scheme: Explicit), modified: (wall_body_acceleration: true),",
        ),
    );
    let out = run_ok(&explicit, "light_explicit");
    let worst = box_drafts(&out).iter().map(|v| (v - 0.04).abs() / 0.04).fold(0.0, f64::max);
    eprintln!("light box, explicit with the lagged acceleration: largest draft error {:.0} %", 100.0 * worst);
    assert!(worst > 0.5, "the explicit feedback stayed stable ({:.1} %)", 100.0 * worst);
}

/// The implicit coupling's added mass (`summary.json`, `coupling.added_mass`) of a square of
/// side 2a = 0.2 m, free to rotate, in the middle of a 3 m × 2 m tank, against potential flow's
/// 4.754 ρ a² for a square in unbounded fluid (Newman 1977, Marine Hydrodynamics, table 4.2):
/// within 15 % at dx = 0.02 and closer at dx = 0.01, along x and y alike; the rotational one
/// (0.725 ρ a⁴ unbounded) falls towards it too.
#[test]
fn added_mass_of_a_submerged_square_approaches_potential_flow() {
    let text = "Scene(name: \"added_mass\", dx: 0.02, end_time: 0.02, coupling: (scheme: Implicit),
        regions: [Rectangle(min: (0.0, 0.0), max: (3.0, 2.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 2.6), (0.0, 0.0), (3.0, 0.0), (3.0, 2.6)]))],
        block: Some((name: \"box\", points: [(1.4, 0.9), (1.6, 0.9), (1.6, 1.1), (1.4, 1.1)], density: Some(1000.0),
                     lock_rotation: false)),
        output: (probe_interval: 0.01))";
    let exact = 4.754 * 1000.0 * 0.1 * 0.1;
    let exact_rot = 0.725 * 1000.0 * 1e-4;
    let mut err = vec![];
    for dx in [0.02, 0.01] {
        let name = format!("added_mass_{dx}");
        let loaded = scene_text(&name, &text.replace("dx: 0.02,", &format!("dx: {dx},")));
        let out = run_ok(&loaded, &name);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let m: Vec<f64> = s["coupling"]["added_mass"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        eprintln!("dx = {dx}: added mass x {:.2}, y {:.2} kg/m (exact unbounded {exact:.2}); rotation {:.4} kg·m²/m ({exact_rot:.4})", m[0], m[1], m[2]);
        assert!((m[0] - m[1]).abs() / m[0] < 0.02, "x and y differ: {m:?}");
        err.push(((m[0] - exact) / exact, (m[2] - exact_rot) / exact_rot));
    }
    assert!(err[0].0.abs() < 0.15, "dx = 0.02: {:.1} % off", 100.0 * err[0].0);
    assert!(err[1].0.abs() < err[0].0.abs(), "no convergence: {err:?}");
    assert!(err[1].1.abs() < err[0].1.abs(), "rotation: no convergence: {err:?}");
}

/// The implicit coupling where the block is squeezed against the tank's wall: the Python
/// tests' splash scene (a dam break that drives a block on a dry bed into the far wall, a
/// particle or two caught in the gap) runs 4 s. Before the rows without fluid support were
/// held at P = 0 (`pressure::ROW_SUPPORT`), a gap particle's PPE row with almost no diagonal
/// gave the block an added mass of 2.1e5 kg/m (it weighs 80 kg/m) and the run blew up at
/// 3.15 s. (Past about 4.2 s this coarse splash has created more energy than it was given,
/// with either coupling, and the run is stopped as come apart: `energy::runaway`.) The option
/// `modified.surface_wall_band` keeps the particles out of the gap, so that the guard is not
/// exercised; with it the run must survive too.
#[test]
fn implicit_coupling_survives_a_block_squeezed_against_a_wall() {
    let banded = scene(
        "../python/tests/scenes/tiny_splash.ron",
        &["coupling.scheme=Implicit", "modified.surface_wall_band=0.45"],
        None,
        Some(4.0),
    );
    let put_back_banded = summary(&run_ok(&banded, "squeezed_block_implicit_band"))["reprojected_particles"].clone();
    let loaded = scene("../python/tests/scenes/tiny_splash.ron", &["coupling.scheme=Implicit"], None, Some(4.0));
    let out = run_ok(&loaded, "squeezed_block_implicit");
    let s = summary(&out);
    // The band stops the splash's films at the walls before they enter them.
    let (pb, p0) = (put_back_banded.as_u64().unwrap(), s["reprojected_particles"].as_u64().unwrap());
    eprintln!("particles put back out of solids: {pb} with the band, {p0} without");
    assert!(pb < p0, "the band put back {pb} particles, {p0} without it");
    let held = s["ppe"]["held_steps"].as_u64().unwrap();
    let am = s["coupling"]["added_mass"][0].as_f64().unwrap();
    eprintln!("squeezed block: {held} steps held rows, last added mass {am:.2} kg/m");
    assert!(held > 0, "the gap rows were never held: the guard is not what this run tests");
    assert!(am.abs() < 80.0, "added mass {am} kg/m");
}

/// The submarine block's vertical front (x = 0.51 m) lies 1.33 dx from the lattice's nearest
/// column at dx = 0.036; left that way, the column reads as free surface and the block slides
/// unloaded for its first 0.03 s. With the gap filled (the default) the water presses on the
/// front from the first step: about the hydrostatic ρg(0.51² − 0.01²)/2 = 1.28 kN/m on the
/// front face, less what the block's start takes off.
#[test]
fn submarine_block_is_loaded_from_its_first_step() {
    let front = |set: &[&str]| {
        let out =
            run_ok(&scene("heinrich_submarine.ron", set, Some(0.036), Some(0.02)), &format!("loaded{}", set.len()));
        let s = summary(&out);
        let filled = s["particles"]["gap_filled"].as_u64().unwrap();
        let fp = column(&out.join("bodies.csv"), "fp_x");
        (filled, fp[1])
    };
    let hydrostatic = 1000.0 * 9.81 * (0.51f64.powi(2) - 0.01f64.powi(2)) / 2.0;
    let (filled, fp) = front(&[]);
    let (bare, fp_bare) = front(&["fill_gaps=false"]);
    eprintln!("first load on the block: fp_x {fp:.1} N/m with {filled} particles added, {fp_bare:.1} N/m on the bare lattice ({bare}); hydrostatic on the front {hydrostatic:.0}");
    assert_eq!(bare, 0);
    assert!(filled > 0);
    assert!(fp < -0.6 * hydrostatic, "fp_x {fp} N/m against −{hydrostatic:.0}");
}

/// The submarine block's peak speed and stop time (speed below 0.02 m/s after 0.3 s) at two
/// resolutions that put the free surface on the lattice's top (dx = 1/28 and 1/37 m: the
/// depth, 1 m, is a whole number of rows): within 2 % of each other. Measured (6 s runs):
/// 0.738 / 0.737 m/s, 1.112 / 1.104 s; at dx 0.036 and 0.027, whose water stands 8 mm and 1 mm
/// off, the peak was 0.789 / 0.763 m/s (README, "Choose dx to divide the water's depth").
#[test]
fn submarine_block_agrees_at_two_resolutions_that_divide_the_depth() {
    let mut res = vec![];
    for n in [28.0, 37.0] {
        let dx = 1.0 / n;
        let out = run_ok(&scene("heinrich_submarine.ron", &[], Some(dx), Some(1.3)), &format!("blocks_depth_fit_{n}"));
        let off = summary(&out)["particles"]["lattice_top_offset_m"][0].as_f64().expect("offset");
        assert!(off.abs() < 1e-9, "dx = 1/{n}: the lattice's top is {off} m off the surface");
        let p = out.join("bodies.csv");
        let (t, vx, vy) = (times(&p), column(&p, "vx"), column(&p, "vy"));
        let speed: Vec<f64> = vx.iter().zip(&vy).map(|(a, b)| a.hypot(*b)).collect();
        let peak = speed.iter().copied().fold(0.0, f64::max);
        let stop = t.iter().zip(&speed).find(|(t, v)| **t > 0.3 && **v < 0.02).map(|(t, _)| *t).unwrap_or(f64::NAN);
        eprintln!("Heinrich submarine dx 1/{n}: peak {peak:.4} m/s, stops at {stop:.3} s");
        res.push((peak, stop));
    }
    let (a, b) = (res[0], res[1]);
    assert!(a.0 > 0.5, "the block hardly moved: {} m/s", a.0);
    assert!((b.0 / a.0 - 1.0).abs() <= 0.02, "peak speeds {} and {} m/s", a.0, b.0);
    assert!((b.1 / a.1 - 1.0).abs() <= 0.02, "stop times {} and {} s", a.1, b.1);
}
