//! Wall pressure sensors (`output.wall_sensors`, wall_pressure.csv) at rest (issue #12).

mod common;
use common::*;
use slidewave::sim::{self, RunOptions};

/// A still tank 1 m deep: sensors on the left wall at half depth, on the bed, and (5 cm
/// across) on the right wall 0.2 m below the surface read ρ g × depth within 1 %, after
/// 1 s and through the last 0.5 s. Before the first step there is nothing to read: the first
/// row is empty.
#[test]
fn wall_sensors_read_hydrostatic_pressure_at_rest() {
    let text = "Scene(name: \"wall_sensors\", dx: 0.02, h_factor: 1.3, end_time: 1.0,
        fluid: (density: 1000.0, viscosity: 1.0e-3),
        regions: [Rectangle(min: (0.0, 0.0), max: (1.0, 1.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 1.5), (0.0, 0.0), (1.0, 0.0), (1.0, 1.5)]))],
        output: (probe_interval: 0.01, wall_sensors: [
            (name: \"left\", at: (0.0, 0.5), diameter: 0.1),
            (name: \"bed\", at: (0.5, 0.0), diameter: 0.1),
            (name: \"right\", at: (1.0, 0.8), diameter: 0.05)]))";
    let loaded = scene_text("wall_sensors", text);
    let out = out_dir("wall_sensors");
    let s = sim::run(&loaded, &RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok");
    let f = out.join("wall_pressure.csv");
    let first = std::fs::read_to_string(&f).unwrap().lines().nth(1).unwrap().to_string();
    assert_eq!(first, "0.000000000,,,");
    // The free surface is dx/2 above the top particles: at y = 1.
    for (name, depth) in [("left", 0.5), ("bed", 1.0), ("right", 0.2)] {
        let exact = 1000.0 * 9.81 * depth;
        let p = slidewave::compare::read_series(&f, Some("t"), name).unwrap();
        assert!(p.t.len() >= 100, "{name}: {} samples", p.t.len());
        for (ti, pi) in p.t.iter().zip(&p.v).filter(|(ti, _)| **ti >= 0.5) {
            assert!((pi - exact).abs() / exact < 0.01, "{name} at t = {ti}: {pi} Pa vs {exact}");
        }
    }
}

/// A sensor that is not on a fixed wall is refused with its field named.
#[test]
fn a_sensor_off_the_walls_is_refused() {
    let text = "Scene(name: \"sensor_off\", dx: 0.05, end_time: 0.1,
        regions: [Rectangle(min: (0.0, 0.0), max: (1.0, 1.0))],
        solids: [(name: \"tank\", shape: Polyline(points: [(0.0, 1.5), (0.0, 0.0), (1.0, 0.0), (1.0, 1.5)]))],
        output: (wall_sensors: [(name: \"mid\", at: (0.5, 0.5), diameter: 0.05)]))";
    let loaded = scene_text("sensor_off", text);
    let err = sim::run(&loaded, &RunOptions::new(out_dir("sensor_off"), true)).unwrap_err().to_string();
    assert!(err.contains("output.wall_sensors.0") && err.contains("no fixed wall"), "{err}");
}
