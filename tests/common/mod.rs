//! Helpers shared by the integration tests.
#![allow(dead_code)]

use slidewave::scene::{load_scene, parse_scene, LoadedScene};
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty output directory under target/.
pub fn out_dir(name: &str) -> PathBuf {
    let d = root().join("target").join("test-runs").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs a scene into a fresh `target/test-runs/<name>` and requires it to end ok.
pub fn run_ok(loaded: &LoadedScene, name: &str) -> PathBuf {
    let out = out_dir(name);
    let s = slidewave::sim::run(loaded, &slidewave::sim::RunOptions::new(out.clone(), true)).unwrap();
    assert_eq!(s.status, "ok", "{name}: {:?}", s.reason);
    out
}

/// Loads a scene file of the repo with overrides.
pub fn scene(file: &str, set: &[&str], dx: Option<f64>, end: Option<f64>) -> LoadedScene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    load_scene(&root().join("scenes").join(file), &set, dx, end).unwrap()
}

/// A scene from RON text (written to a temp file so paths and hashes work).
pub fn scene_text(name: &str, text: &str) -> LoadedScene {
    let dir = root().join("target").join("test-scenes");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{name}.ron"));
    std::fs::write(&p, text).unwrap();
    parse_scene(text, &p).unwrap();
    load_scene(&p, &[], None, None).unwrap()
}

/// The measured reference data (the repository's `data/`, or `SLIDEWAVE_DATA`). A test that
/// needs it fails when it is absent: it never skips.
pub fn data_dir() -> PathBuf {
    slidewave::data_dir().unwrap_or_else(|| {
        panic!(
            "reference data not found: {} has no dam_break/ (the repository ships it in data/; SLIDEWAVE_DATA overrides)",
            std::env::var("SLIDEWAVE_DATA").unwrap_or_else(|_| root().join("data").display().to_string())
        )
    })
}

/// Reads one numeric column of a CSV with a header (comment lines `#` skipped).
pub fn column(path: &Path, name: &str) -> Vec<f64> {
    let s = slidewave::compare::read_series(path, None, name).unwrap();
    s.v
}

pub fn times(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    let first = header.split(',').next().unwrap().to_string();
    slidewave::compare::read_series(path, None, &first).unwrap().t
}

pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}
