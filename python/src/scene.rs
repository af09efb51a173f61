//! A loaded scene: load with overrides, check, run.

use crate::errors::{error, scene_error};
use crate::supervise::{pool, supervise};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use slidewave::scene::LoadedScene;
use slidewave::sim::{self, RunOptions};
use std::path::PathBuf;

/// A scene file, parsed, overridden and validated (`slidewave.load` wraps it).
#[pyclass(module = "slidewave._native", frozen)]
pub struct Scene {
    pub loaded: LoadedScene,
}

/// Loads a scene as `slidewave run/check SCENE --set ... --dx --end-time` do: `set` holds
/// `key.path=value` strings, applied in order, then `dx` and `end_time`.
#[pyfunction]
#[pyo3(signature = (path, set = Vec::new(), dx = None, end_time = None))]
pub fn load_scene(
    py: Python<'_>,
    path: PathBuf,
    set: Vec<String>,
    dx: Option<f64>,
    end_time: Option<f64>,
) -> PyResult<Scene> {
    slidewave::scene::load_scene(&path, &set, dx, end_time)
        .map(|loaded| Scene { loaded })
        .map_err(|e| scene_error(py, &e, Some(&path)))
}

#[pymethods]
impl Scene {
    #[getter]
    fn name(&self) -> &str {
        &self.loaded.scene.name
    }
    #[getter]
    fn path(&self) -> String {
        self.loaded.path.display().to_string()
    }
    #[getter]
    fn dx(&self) -> f64 {
        self.loaded.scene.dx
    }
    #[getter]
    fn h(&self) -> f64 {
        self.loaded.scene.dx * self.loaded.scene.h_factor
    }
    #[getter]
    fn end_time(&self) -> f64 {
        self.loaded.scene.end_time
    }
    #[getter]
    fn hash(&self) -> &str {
        &self.loaded.hash
    }
    #[getter]
    fn overrides(&self) -> Vec<String> {
        self.loaded.overrides.clone()
    }
    #[getter]
    fn scheme(&self) -> String {
        format!("{:?}", self.loaded.scene.scheme)
    }
    #[getter]
    fn default_out_dir(&self) -> String {
        sim::default_out_dir(&self.loaded).display().to_string()
    }

    /// The whole scene, defaults included, as JSON text.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.loaded.scene)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("cannot serialise the scene: {e}")))
    }

    /// Builds the particles and bodies without running, as `slidewave check` does; returns
    /// the particle counts.
    fn check<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = py.detach(|| sim::build(&self.loaded)).map_err(|e| error(py, e.into()))?;
        let d = PyDict::new(py);
        d.set_item("fluid", b.counts.fluid)?;
        d.set_item("wall", b.counts.wall)?;
        d.set_item("body", b.counts.body)?;
        d.set_item("gap_filled", b.counts.gap_filled)?;
        Ok(d)
    }

    /// Runs the scene into `out` with `threads` rayon threads (default: `RAYON_NUM_THREADS`,
    /// else all CPUs), calling `progress(dict)` about every 0.25 s. Returns the summary's
    /// status: `ok`, `failed`, or `interrupted` (when stopped by an exception, which is then
    /// raised instead).
    #[pyo3(signature = (out, threads = None, quiet = true, progress = None))]
    fn run(
        &self,
        py: Python<'_>,
        out: PathBuf,
        threads: Option<usize>,
        quiet: bool,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<String> {
        let pool = pool(threads)?;
        let summary = supervise(py, Some(&pool), progress.as_ref(), |seam| {
            let opts = RunOptions {
                stop: Some(seam.stop.clone()),
                progress: Some(seam.progress_fn()),
                ..RunOptions::new(out.clone(), quiet)
            };
            sim::run(&self.loaded, &opts)
        })?;
        Ok(summary.map_err(|e| error(py, e))?.status)
    }
}
