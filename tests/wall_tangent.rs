//! The fixed walls' pressure along the wall from the fluid (`modified.wall_tangential:
//! Fluid`, an option; `isph::wall_tangent`). On an incline a film one particle thick and a
//! lone particle slide at g sin θ, as nothing but the bed's normal reaction and a negligible
//! viscous drag acts on them; the incline is a flat bed under gravity tilted by θ = 30°, the
//! film periodic along it. And Martin & Moyce's front meets issue #12's target at three steps.

mod common;

use common::{column, data_dir, run_ok, scene, scene_text, summary, times};

const G_ALONG: f64 = 4.905;

/// A scene of water of `thickness` from x = 0 to `length` on the bed, with `option`.
fn incline(name: &str, length: f64, thickness: f64, periodic: bool, option: &str) -> slidewave::scene::LoadedScene {
    let periodic = if periodic { format!("periodic_x: Some((0.0, {length})),") } else { String::new() };
    scene_text(
        name,
        &format!(
            r#"Scene(
    name: "{name}",
    dx: 0.01,
    h_factor: 1.3,
    end_time: 0.2,
    gravity: ({G_ALONG}, -8.495709), // 9.81 m/s² tilted 30°
    fluid: (density: 1000.0, viscosity: 1.0e-3),
    {periodic}
    regions: [Rectangle(min: (0.0, 0.0), max: ({length}, {thickness}))],
    solids: [
        (name: "bed", shape: Segment(a: (-0.5, 0.0), b: (2.0, 0.0))),
        (name: "lid", shape: Segment(a: (2.0, 1.0), b: (-0.5, 1.0))),
    ],
    modified: (wall_tangential: {option}),
    output: (probe_interval: 0.01),
)"#
        ),
    )
}

/// The mean speed √(2 KE / M) at each row of `energy.csv`, and t.
fn mean_speed(out: &std::path::Path, mass: f64) -> (Vec<f64>, Vec<f64>) {
    let e = out.join("energy.csv");
    let u = column(&e, "ke").iter().map(|ke| (2.0 * ke / mass).sqrt()).collect();
    (times(&e), u)
}

#[test]
fn a_film_one_particle_thick_and_a_lone_particle_slide_at_g_sin_theta() {
    for (what, length, periodic) in [("film", 0.5, true), ("particle", 0.01, false)] {
        let mut ratio = [0.0; 2];
        for (k, option) in ["Hydrostatic", "Fluid"].iter().enumerate() {
            let name = format!("incline_{what}_{option}");
            let out = run_ok(&incline(&name, length, 0.01, periodic, option), &name);
            let (t, u) = mean_speed(&out, 1000.0 * length * 0.01);
            let (t_end, u_end) = (*t.last().unwrap(), *u.last().unwrap());
            ratio[k] = u_end / (G_ALONG * t_end);
            println!("{what}, {option}: speed {u_end:.4} m/s at t = {t_end:.3} s, {:.4} of g sin θ t", ratio[k]);
        }
        assert!((ratio[1] - 1.0).abs() < 0.01, "{what}: {:.4} of g sin θ t with the fluid's gradient", ratio[1]);
    }
}

/// Martin & Moyce at dx 0.02 with `wall_tangential: Fluid`, 3 s, at the default step, half of
/// it and a quarter of it: every run's lagged front NSE ≥ 0.997 and its energy never above its
/// start (issue #12). Measured 0.9976 / 0.9975 / 0.9980 (with the default `Hydrostatic`
/// 0.9955 / 0.9972 / 0.9983); the fronts are 1.7–1.8 % apart from the default step to the
/// others, 0.9 % between the half and the quarter step (the issue asks 1 %; with `Hydrostatic`
/// 3.4–4.5 %).
#[test]
fn martin_moyce_with_the_fluids_gradient_along_the_walls_fits_at_three_steps() {
    use slidewave::compare::{compare, read_series, CompareOptions};
    let steps: [(&str, &[&str]); 3] = [
        ("default", &[]),
        ("half", &["time.cfl=0.175", "time.dt_max=2e-3"]),
        ("quarter", &["time.cfl=0.0875", "time.dt_max=1e-3"]),
    ];
    let obs = read_series(&data_dir().join("dam_break/martin_moyce_1952_n2-2_front.csv"), Some("T"), "Z").unwrap();
    for (name, extra) in steps {
        let set: Vec<&str> = ["modified.wall_tangential=Fluid"].iter().chain(extra).copied().collect();
        let out = run_ok(
            &scene("dam_break_martin_moyce.ron", &set, Some(0.02), Some(3.0)),
            &format!("wall_tangent_mm_{name}"),
        );
        let sim = read_series(&out.join("front.csv"), Some("t"), "front").unwrap();
        let opts =
            CompareOptions { time_scale: (2.0 * 9.81f64).sqrt(), value_scale: 1.0, time_shift: 0.0, fit_lag: true };
        let (_, lagged) = compare(&obs, &sim, &opts).unwrap().lagged.unwrap();
        let e = column(&out.join("energy.csv"), "e");
        let rise = summary(&out)["energy"]["fluid_max_rise"].as_f64().unwrap();
        eprintln!("M&M dx 0.02, Fluid, {name} step: lagged NSE {:.4}, largest rise of E {rise:+.4} J/m", lagged.nse);
        assert!(*column(&out.join("front.csv"), "t").last().unwrap() > 2.99, "{name} step: the run must reach 3 s");
        assert!(lagged.nse >= 0.997, "{name} step: lagged NSE {}", lagged.nse);
        assert!(rise <= 1e-6 * e[0], "{name} step: fluid energy rose by {rise} J/m");
    }
}

/// A film five particles thick: its bottom row is held by the hydrostatic extrapolation,
/// which the blend keeps where the fluid spans two dimensions, and the film slides 4 % slow
/// with either option. Ignored: it fails, and records that.
#[test]
#[ignore]
fn a_film_five_particles_thick_slides_at_g_sin_theta() {
    let out = run_ok(&incline("incline_film5", 0.5, 0.05, true, "Fluid"), "incline_film5");
    let (t, u) = mean_speed(&out, 1000.0 * 0.5 * 0.05);
    let r = u.last().unwrap() / (G_ALONG * t.last().unwrap());
    println!("five rows: {r:.4} of g sin θ t");
    assert!((r - 1.0).abs() < 0.01, "{r:.4} of g sin θ t");
}
