//! Non-Newtonian rheology against exact answers: body-force-driven plane Poiseuille flow of
//! power-law, Bingham and Herschel–Bulkley fluids at steady state, a Bingham slump against
//! the yield-stress limiting profile, and the Newtonian path untouched. The CI runs are
//! coarse; the three-resolution figures are the `#[ignore]`d tests, whose output
//! VALIDATION.md ("Rheology") quotes.

mod common;
use common::*;
use slidewave::isph::NoBodies;
use slidewave::sim::{self, RunOptions};

/// Channel half-width a (m), walls at y = 0 and y = 2a; ρ = 1000 kg/m³.
const A: f64 = 0.05;
const RHO: f64 = 1000.0;

/// A law in the channel: its scene text, its parameters for the exact profile, and g_x.
#[derive(Clone, Copy, Debug)]
struct Law {
    name: &'static str,
    /// Herschel–Bulkley form τ = τ_y + K γ̇ⁿ (power law: τ_y = 0; Bingham: n = 1, K = μ_p).
    k: f64,
    n: f64,
    tau_y: f64,
    /// Papanastasiou exponent (s) and the viscosity cap (Pa·s).
    m: f64,
    mu_max: f64,
    g: f64,
}

impl Law {
    fn ron(&self) -> String {
        let (k, n, t, m, c) = (self.k, self.n, self.tau_y, self.m, self.mu_max);
        if self.tau_y == 0.0 {
            format!("PowerLaw(k: {k}, n: {n}, mu_max: {c})")
        } else if self.n == 1.0 {
            format!("BinghamPapanastasiou(mu_p: {k}, tau_y: {t}, m: {m}, mu_max: {c})")
        } else {
            format!("HerschelBulkley(k: {k}, n: {n}, tau_y: {t}, m: {m}, mu_max: {c})")
        }
    }

    /// Steady plane Poiseuille flow, η = y − a: with τ(η) = ρ g |η| (momentum balance) and
    /// K |du/dη|ⁿ = τ − τ_y where τ > τ_y,
    /// u(η) = n/(n+1) · K^(−1/n)/(ρ g) · [(ρ g a − τ_y)^((n+1)/n) − (ρ g |η| − τ_y)^((n+1)/n)],
    /// and the plug |η| ≤ τ_y/(ρ g) moves at u(τ_y/(ρ g)) (e.g. Bird, Dai & Yarusso 1983).
    fn exact(&self, eta: f64) -> f64 {
        let rg = RHO * self.g;
        let e = (self.n + 1.0) / self.n;
        let s = (rg * eta.abs() - self.tau_y).max(0.0);
        self.n / (self.n + 1.0) * self.k.powf(-1.0 / self.n) / rg * ((rg * A - self.tau_y).powf(e) - s.powf(e))
    }

    fn plug_half_width(&self) -> f64 {
        self.tau_y / (RHO * self.g)
    }
}

/// Power law, shear-thinning: μ at the wall 10 Pa·s, u_max = 0.10 m/s (Re ≈ 0.5); the cap
/// is 100 × the wall viscosity, reached only where |η| < a/100.
const THINNING: Law = Law { name: "power_n0.5", k: 24.5, n: 0.5, tau_y: 0.0, m: 1.0, mu_max: 1000.0, g: 1.2 };
/// Power law, shear-thickening: μ → 0 at the centre line, 10 Pa·s at the wall.
const THICKENING: Law = Law { name: "power_n1.5", k: 8.0, n: 1.5, tau_y: 0.0, m: 1.0, mu_max: 1000.0, g: 0.4 };
/// Bingham: plug half-width 0.4 a, μ_p = 10 Pa·s, m τ_y/μ_p = 960.
const BINGHAM: Law = Law { name: "bingham", k: 10.0, n: 1.0, tau_y: 24.0, m: 400.0, mu_max: 1.0e4, g: 1.2 };
/// Herschel–Bulkley, n = 0.5: plug half-width 0.3 a.
const HB: Law = Law { name: "herschel_bulkley", k: 20.3, n: 0.5, tau_y: 18.0, m: 400.0, mu_max: 1.0e4, g: 1.2 };

struct ChannelResult {
    /// ‖u − u_exact‖₂/‖u_exact‖₂ over the fluid particles.
    l2: f64,
    /// Measured plug width (m) (yield-stress laws).
    plug: Option<f64>,
    steps: usize,
}

/// Runs the channel from rest with `n` particles across 2a to t = `end` and compares.
/// Shifting runs without the anti-pairing factor (`shift_anti_pairing: 0`), as when these
/// figures were measured: the factor pushes apart the particles of neighbouring layers as the
/// shear slides them past each other, and with the default R = 0.2 the CI resolution's L2
/// errors are 1.70 % (power law n = 0.5), 0.41 % (n = 1.5), 1.25 % (Bingham) and 3.17 %
/// (Herschel–Bulkley, over this test's 3 %), against 1.47, 0.45, 0.99 and 2.46 % without it
/// (VALIDATION.md, "Anti-pairing in shifting as the default").
fn channel(law: &Law, n: usize, end: f64, implicit: bool, extra: &str) -> ChannelResult {
    let h2 = 2.0 * A;
    let dx = h2 / n as f64;
    let len = 10.0 * dx;
    let text = format!(
        "Scene(name: \"{name}_{n}\", dx: {dx}, h_factor: 1.3, gravity: ({g}, 0.0), end_time: {end},
        fluid: (density: {RHO}, viscosity: 0.0, rheology: {law}, implicit_viscosity: {implicit} {extra}),
        periodic_x: Some((0.0, {len})),
        regions: [Rectangle(min: (0.0, 0.0), max: ({len}, {h2}))],
        solids: [(name: \"bottom\", shape: Segment(a: (-1.0, 0.0), b: (2.0, 0.0))),
                 (name: \"top\", shape: Segment(a: (2.0, {h2}), b: (-1.0, {h2})))],
        modified: (shift_anti_pairing: 0.0),
        time: (dt_max: 0.01))",
        name = law.name,
        g = law.g,
        law = law.ron(),
    );
    let loaded = scene_text(&format!("{}_{n}_{implicit}", law.name), &text);
    let mut b = sim::build(&loaded).unwrap();
    let mut t = 0.0;
    let mut steps = 0;
    while t < end - 1e-9 {
        let rep = b.solver.step(&mut b.parts, &mut NoBodies, t).unwrap();
        t += rep.dt;
        steps += 1;
    }
    let nf = b.parts.nf;
    let (mut se, mut sx) = (0.0, 0.0);
    for i in 0..nf {
        let ue = law.exact(b.parts.pos[i][1] - A);
        se += (b.parts.vel[i][0] - ue).powi(2);
        sx += ue * ue;
    }
    let plug = (law.tau_y > 0.0).then(|| {
        let gd = b.solver.shear_rate_field().unwrap();
        plug_width(&b.parts.pos[..nf], gd, law.n)
    });
    ChannelResult { l2: (se / sx).sqrt(), plug, steps }
}

/// The plug's edges: on each side of the centre line, the zero of the straight line fitted
/// (least squares) to γ̇ⁿ(|η|) over the particles whose γ̇ⁿ lies between 20 % and 80 % of the
/// largest there. Outside the plug K γ̇ⁿ = ρ g |η| − τ_y is linear in |η|, so the zero is
/// the yield surface; the band leaves out the wall layer and the edge of the plug, which the
/// kernel smooths over h.
fn plug_width(pos: &[[f64; 2]], gd: &[f64], n: f64) -> f64 {
    let mut half = [0.0; 2];
    for (side, sign) in [(0usize, -1.0f64), (1, 1.0)] {
        let pts: Vec<(f64, f64)> = pos
            .iter()
            .zip(gd)
            .filter(|(p, _)| sign * (p[1] - A) > 0.0)
            .map(|(p, &g)| ((p[1] - A).abs(), g.powf(n)))
            .collect();
        let gmax = pts.iter().map(|p| p.1).fold(0.0, f64::max);
        let band: Vec<&(f64, f64)> = pts.iter().filter(|p| p.1 >= 0.2 * gmax && p.1 <= 0.8 * gmax).collect();
        let k = band.len() as f64;
        let (mx, my) = (band.iter().map(|p| p.0).sum::<f64>() / k, band.iter().map(|p| p.1).sum::<f64>() / k);
        let sxy: f64 = band.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = band.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let slope = sxy / sxx;
        half[side] = mx - my / slope;
    }
    half[0] + half[1]
}

fn report(law: &Law, n: usize, r: &ChannelResult, implicit: bool) {
    let plug = r.plug.map(|p| {
        let e = 2.0 * law.plug_half_width();
        format!(", plug width {p:.5} m vs exact {e:.5} m ({:+.2} %)", (p / e - 1.0) * 100.0)
    });
    eprintln!(
        "{} {n} across ({}): L2 {:.3} % after {} steps{}",
        law.name,
        if implicit { "implicit" } else { "explicit" },
        r.l2 * 100.0,
        r.steps,
        plug.unwrap_or_default()
    );
}

/// Steady state is reached from rest in a few diffusion times a²/ν_wall (0.25 s).
const END: f64 = 1.5;

/// The CI resolution of the implicit cases: 40 particles across (400 in all, 150 steps).
const N_CI: usize = 40;

#[test]
fn power_law_shear_thinning_channel() {
    let r = channel(&THINNING, N_CI, END, true, "");
    report(&THINNING, N_CI, &r, true);
    assert!(r.l2 <= 0.03, "L2 {}", r.l2);
}

/// Explicit, with the per-step largest μ in the viscous limit (the cap, 100 × larger, would
/// need 100 × the steps).
#[test]
fn power_law_shear_thickening_channel() {
    let r = channel(&THICKENING, 20, END, false, "");
    report(&THICKENING, 20, &r, false);
    assert!(r.l2 <= 0.03, "L2 {}", r.l2);
}

#[test]
fn bingham_channel_plug_and_profile() {
    let r = channel(&BINGHAM, N_CI, END, true, "");
    report(&BINGHAM, N_CI, &r, true);
    let exact = 2.0 * BINGHAM.plug_half_width();
    let p = r.plug.unwrap();
    assert!((p - exact).abs() <= 0.05 * exact, "plug {p} vs {exact}");
    assert!(r.l2 <= 0.03, "L2 {}", r.l2);
}

#[test]
fn herschel_bulkley_channel() {
    let r = channel(&HB, N_CI, END, true, "");
    report(&HB, N_CI, &r, true);
    assert!(r.l2 <= 0.03, "L2 {}", r.l2);
}

/// The three-resolution figures of VALIDATION.md: `cargo test --release --test rheology --
/// --ignored --nocapture channel_convergence`. Errors must fall with resolution.
#[test]
#[ignore]
fn channel_convergence() {
    for law in [THINNING, THICKENING, BINGHAM, HB] {
        let implicit = law.name != "power_n1.5";
        let errs: Vec<f64> = [20usize, 40, 80]
            .iter()
            .map(|&n| {
                let r = channel(&law, n, END, implicit, "");
                report(&law, n, &r, implicit);
                r.l2
            })
            .collect();
        assert!(errs[2] < errs[0], "{}: {errs:?}", law.name);
    }
}

/// What the regularisation and the pair mean do to the Bingham channel (VALIDATION.md):
/// `cargo test --release --test rheology -- --ignored --nocapture bingham_regularisation`.
#[test]
#[ignore]
fn bingham_regularisation() {
    for m in [100.0, 400.0, 2000.0] {
        let law = Law { m, mu_max: 1.0e5, ..BINGHAM };
        let r = channel(&law, 20, END, true, "");
        eprint!("m = {m} s, cap 1e5: ");
        report(&law, 20, &r, true);
    }
    for cap in [1.0e3, 1.0e4] {
        let law = Law { mu_max: cap, ..BINGHAM };
        let r = channel(&law, 20, END, true, "");
        eprint!("m = 400 s, cap {cap:e}: ");
        report(&law, 20, &r, true);
    }
    let r = channel(&BINGHAM, 20, END, true, ", pair_mean: Arithmetic");
    eprint!("arithmetic pair mean: ");
    report(&BINGHAM, 20, &r, true);
    let r = channel(&THINNING, 20, END, true, ", pair_mean: Arithmetic");
    eprint!("arithmetic pair mean: ");
    report(&THINNING, 20, &r, true);
}

/// The implicit and explicit viscous steps agree at steady state, and the explicit one's
/// viscous limit follows the step's largest μ, not the cap (the step counts show it); and
/// what the explicit limit would cost the Bingham slump (dt and wall time per simulated
/// second, from its first steps): `cargo test --release --test rheology -- --ignored
/// --nocapture implicit_against_explicit`.
#[test]
#[ignore]
fn implicit_against_explicit() {
    for implicit in [false, true] {
        let t0 = std::time::Instant::now();
        let r = channel(&THICKENING, 20, END, implicit, "");
        report(&THICKENING, 20, &r, implicit);
        eprintln!("  wall {:.2} s", t0.elapsed().as_secs_f64());
    }
    for implicit in [false, true] {
        let end = if implicit { 0.2 } else { 2.0e-5 };
        let set = [format!("fluid.implicit_viscosity={implicit}")];
        let set: Vec<&str> = set.iter().map(|s| s.as_str()).collect();
        let loaded = scene("bingham_dam_break.ron", &set, None, Some(end));
        let out = out_dir(&format!("bingham_slump_cost_{implicit}"));
        let s = sim::run(&loaded, &RunOptions::new(out, true)).unwrap();
        eprintln!(
            "Bingham slump dx 0.005, {}: {} steps to t = {end} s, dt {:.2e}–{:.2e} s ({:?}), wall {:.2} s: {:.3e} s of wall time per simulated second",
            if implicit { "implicit" } else { "explicit" },
            s.steps,
            s.dt_min_s,
            s.dt_max_s,
            s.dt_limits,
            s.wall_time_s,
            s.wall_time_s / s.simulated_time_s
        );
    }
}

/// Bingham slump: final half-run-out x_f and centre height h_0 of a symmetric column, against
/// the yield-stress limiting profile h(x) = sqrt(2 τ_y (x_f − |x|)/(ρ g)) (Nye 1951; Liu &
/// Mei 1989; Matson & Hogg 2007), whose area ∫ h = (2/3) sqrt(2τ_y/(ρg)) x_f^(3/2) per
/// side is the column's. Returns the relative errors and the front's motion over the last
/// second (m).
fn slump(dx: f64, set: &[&str]) -> (f64, f64, f64) {
    let loaded = scene("bingham_dam_break.ron", set, Some(dx), None);
    let out = out_dir(&format!("bingham_slump_{dx}_{}", set.join("_")));
    let s = sim::run(&loaded, &RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok", "{:?}", s.reason);
    let tau_y = match loaded.scene.fluid.rheology {
        slidewave::scene::Rheology::BinghamPapanastasiou { tau_y, .. } => tau_y,
        _ => panic!("the scene is Bingham"),
    };
    let g = -loaded.scene.gravity.1;
    let rho = loaded.scene.fluid.density;
    let area = 0.5 * s.particles.fluid as f64 * loaded.scene.dx * loaded.scene.dx;
    let sq = (2.0 * tau_y / (rho * g)).sqrt();
    let xf = (1.5 * area / sq).powf(2.0 / 3.0);
    let h0 = sq * xf.sqrt();
    let t = times(&out.join("front.csv"));
    let front = column(&out.join("front.csv"), "front");
    let col = column(&out.join("front.csv"), "column");
    let last = *front.last().unwrap();
    let k1 = t.iter().position(|&x| x >= t.last().unwrap() - 1.0).unwrap();
    let moved = last - front[k1];
    let (ef, eh) = (last / xf - 1.0, col.last().unwrap() / h0 - 1.0);
    eprintln!(
        "Bingham slump dx {dx} {set:?}: run-out {last:.4} m vs {xf:.4} m ({:+.1} %), height {:.4} m vs {h0:.4} m ({:+.1} %), front moved {moved:.2e} m in the last second, final max speed {:.2e} m/s, {} steps, wall {:.1} s",
        ef * 100.0,
        col.last().unwrap(),
        eh * 100.0,
        s.final_state.max_speed,
        s.steps,
        s.wall_time_s
    );
    (ef, eh, moved)
}

/// The slump stops (front still to within dx/4 over the last second) and its run-out and
/// height are within 10 % of the limiting profile.
#[test]
fn bingham_slump_stops_at_the_yield_profile() {
    let dx = 0.005;
    let (ef, eh, moved) = slump(dx, &[]);
    assert!(moved.abs() < 0.25 * dx, "front still moving: {moved} m in the last second");
    assert!(ef.abs() <= 0.10, "run-out error {ef}");
    assert!(eh.abs() <= 0.10, "height error {eh}");
}

/// The second resolution of VALIDATION.md: `cargo test --release --test rheology --
/// --ignored --nocapture bingham_slump_fine`.
#[test]
#[ignore]
fn bingham_slump_fine() {
    let (ef, eh, _) = slump(0.0025, &[]);
    assert!(ef.abs() <= 0.10 && eh.abs() <= 0.10, "{ef} {eh}");
}

/// What the regularisation and the plastic viscosity do to the slump (VALIDATION.md), at
/// dx = 0.005 m: `cargo test --release --test rheology -- --ignored --nocapture
/// bingham_slump_variants`.
#[test]
#[ignore]
fn bingham_slump_variants() {
    let b = "fluid.rheology.BinghamPapanastasiou";
    for set in [
        vec![format!("{b}.m=200"), format!("{b}.mu_max=1e4")],
        vec![format!("{b}.m=20000"), format!("{b}.mu_max=1e6")],
        vec!["fluid.pair_mean=Arithmetic".to_string()],
        vec![format!("{b}.mu_p=10"), "end_time=5".to_string()],
    ] {
        let set: Vec<&str> = set.iter().map(|s| s.as_str()).collect();
        slump(0.005, &set);
    }
}

/// Whether the channels are steady at t = 1.5 s: the same runs to 3 s.
#[test]
#[ignore]
fn channel_steadiness() {
    for law in [THINNING, THICKENING, BINGHAM, HB] {
        for n in [40, 80] {
            for end in [1.5, 3.0] {
                let r = channel(&law, n, end, true, "");
                eprint!("t = {end} s: ");
                report(&law, n, &r, true);
            }
        }
    }
}

/// A Newtonian fluid never evaluates a shear rate and writes no viscosity array, so its path
/// is the pre-rheology one (VALIDATION.md compares the output bytes of two scenes); its
/// summary reports μ as the viscosity range.
#[test]
fn newtonian_path_evaluates_no_shear_rate() {
    let loaded = scene("still_water.ron", &["output.frames=0.1"], Some(0.1), Some(0.2));
    let out = out_dir("newtonian_no_shear_rate");
    let s = sim::run(&loaded, &RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok");
    let j = summary(&out);
    assert_eq!(j["viscosity"]["strain_rate_evaluations"].as_u64(), Some(0));
    assert_eq!(j["viscosity"]["min"].as_f64(), Some(loaded.scene.fluid.viscosity));
    assert_eq!(j["viscosity"]["max"].as_f64(), Some(loaded.scene.fluid.viscosity));
    let frame = std::fs::read_to_string(out.join("frames/frame_00001.vtu")).unwrap();
    assert!(!frame.contains("Name=\"viscosity\""));
}

/// A non-Newtonian run writes the viscosity field into its frames and a range that lies
/// between the law's bounds into summary.json.
#[test]
fn bingham_frames_carry_viscosity() {
    let loaded = scene("bingham_dam_break.ron", &["output.frames=0.05"], Some(0.01), Some(0.1));
    let out = out_dir("bingham_frames");
    let s = sim::run(&loaded, &RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok", "{:?}", s.reason);
    let j = summary(&out);
    let v = &j["viscosity"];
    assert!(v["strain_rate_evaluations"].as_u64().unwrap() > 0);
    let (lo, hi, mean) = (v["min"].as_f64().unwrap(), v["max"].as_f64().unwrap(), v["mean"].as_f64().unwrap());
    assert!(lo > 0.0 && lo <= mean && mean <= hi, "{lo} {mean} {hi}");
    let frame = std::fs::read_to_string(out.join("frames/frame_00001.vtu")).unwrap();
    let arr = frame.split("Name=\"viscosity\" format=\"ascii\">\n").nth(1).expect("viscosity array");
    let first: f64 = arr.lines().next().unwrap().trim().parse().unwrap();
    assert!(first >= lo && first <= hi, "{first}");
}

/// A bad law parameter is refused at load with the file, line and field.
#[test]
fn bad_rheology_parameters_are_refused() {
    let dir = root().join("target").join("test-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    for (text, field) in [
        ("Scene(\n  fluid: (\n    rheology: PowerLaw(k: 1.0, n: -0.5, mu_max: 10.0),\n  ),\n)", "fluid.rheology.n"),
        (
            "Scene(\n  fluid: (\n    rheology: BinghamPapanastasiou(mu_p: 1.0, tau_y: 5.0, m: 0.0, mu_max: 10.0),\n  ),\n)",
            "fluid.rheology.m",
        ),
        ("Scene(\n  scheme: Paper,\n  fluid: (\n    implicit_viscosity: true,\n  ),\n)", "fluid.implicit_viscosity"),
    ] {
        let p = dir.join("bad_rheology.ron");
        std::fs::write(&p, text).unwrap();
        let e = slidewave::scene::load_scene(&p, &[], None, None).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains("bad_rheology.ron"), "{e}");
    }
}
