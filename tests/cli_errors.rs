//! Bad input gets a clear error naming the file, line and field, a non-zero exit, no panic.

mod common;
use std::process::Command;

fn slidewave(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_slidewave")).args(args).output().unwrap();
    let text = String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    assert!(!text.contains("panicked"), "panic: {text}");
    (out.status.code().unwrap_or(-1), text)
}

fn write(name: &str, text: &str) -> String {
    let dir = common::root().join("target").join("test-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn syntax_error_names_file_and_line() {
    let p = write("bad_syntax.ron", "Scene(\n  name: \"x\",\n  dx: 0.01\n  end_time: 1.0,\n)\n");
    let (code, text) = slidewave(&["check", &p]);
    assert_ne!(code, 0);
    assert!(text.contains("bad_syntax.ron:4:"), "{text}");
}

#[test]
fn wrong_type_names_the_field_and_line() {
    let p = write("bad_type.ron", "Scene(\n  name: \"x\",\n  fluid: (density: \"heavy\"),\n)\n");
    let (code, text) = slidewave(&["check", &p]);
    assert_ne!(code, 0);
    assert!(text.contains("bad_type.ron:3:") && text.contains("fluid.density"), "{text}");
}

#[test]
fn negative_dx_is_refused_with_its_line() {
    let p = write(
        "neg_dx.ron",
        "Scene(\n  name: \"x\",\n  dx: -0.01,\n  regions: [Rectangle(min: (0.0, 0.0), max: (1.0, 1.0))],\n)\n",
    );
    let (code, text) = slidewave(&["check", &p]);
    assert_ne!(code, 0);
    assert!(text.contains("neg_dx.ron:3") && text.contains("`dx`"), "{text}");
    let (code, text) = slidewave(&["check", "scenes/still_water.ron", "--dx=-1"]);
    assert_ne!(code, 0);
    assert!(text.contains("dx"), "{text}");
}

#[test]
fn unknown_set_path_is_refused() {
    let (code, text) = slidewave(&["check", "scenes/still_water.ron", "--set", "fluid.viscosty=1e-3"]);
    assert_ne!(code, 0);
    assert!(text.contains("viscosty") && text.contains("viscosity"), "{text}");
}

#[test]
fn missing_scene_file_and_bad_flag() {
    let (code, text) = slidewave(&["run", "scenes/nope.ron", "--quiet"]);
    assert_ne!(code, 0);
    assert!(text.contains("nope.ron"), "{text}");
    let (code, _) = slidewave(&["run", "scenes/still_water.ron", "--dxx", "1"]);
    assert_ne!(code, 0);
}

#[test]
fn block_with_negative_mass_or_friction_or_overlap_is_refused() {
    for (set, what) in [("block.mass=-1", "block.mass"), ("block.friction=-0.1", "block.friction")] {
        let (code, text) = slidewave(&["check", "scenes/heinrich_submarine.ron", "--set", set]);
        assert_ne!(code, 0, "{set}");
        assert!(text.contains(what), "{text}");
    }
    // Shift the block 0.1 m down into the slope.
    let text = std::fs::read_to_string(common::root().join("scenes/heinrich_submarine.ron")).unwrap();
    let text = text.replace(
        "points: [(0.01, 0.99), (0.51, 0.49), (0.51, 0.99)]",
        "points: [(0.01, 0.89), (0.51, 0.39), (0.51, 0.89)]",
    );
    let p = write("overlap.ron", &text);
    let (code, text) = slidewave(&["check", &p]);
    assert_ne!(code, 0);
    assert!(text.contains("overlaps"), "{text}");
}

#[test]
fn compare_reports_missing_data_and_column() {
    let (code, text) =
        slidewave(&["compare", "target", "--data", "no_such.csv", "--column", "Z", "--sim-column", "front"]);
    assert_ne!(code, 0);
    assert!(text.contains("no_such.csv"), "{text}");
}
