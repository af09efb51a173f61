//! `slidewave._native`: the extension module under the Python package `slidewave`.
//!
//! It is a thin layer over the `slidewave` library: no physics here, and no second reader of
//! scenes or plans. Each long call (a run, a sweep, a tune) runs with the GIL released on a
//! worker thread while the calling thread watches for signals and progress ([`supervise`]),
//! so Ctrl-C and other Python threads keep working. The pure-Python package beside this crate
//! turns what these functions return into NumPy arrays, result objects and exceptions with
//! attributes.

mod compare;
mod errors;
mod scene;
mod supervise;
mod sweep;
mod table;

use pyo3::prelude::*;

/// The `code_version` that runs write into `summary.json`.
#[pyfunction]
fn code_version() -> String {
    slidewave::output::code_version()
}

/// Draws a run directory's figures into `run_dir/plots/`, as `slidewave plot` does; returns
/// the files written.
#[pyfunction]
fn plot_run(py: Python<'_>, run_dir: std::path::PathBuf) -> PyResult<Vec<String>> {
    let files = py.detach(|| slidewave::plot::plot_run(&run_dir)).map_err(|e| errors::error(py, e))?;
    Ok(files.iter().map(|f| f.display().to_string()).collect())
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scene::Scene>()?;
    m.add_class::<sweep::Plan>()?;
    m.add_function(wrap_pyfunction!(scene::load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(table::read_csv, m)?)?;
    m.add_function(wrap_pyfunction!(compare::compare, m)?)?;
    m.add_function(wrap_pyfunction!(plot_run, m)?)?;
    m.add_function(wrap_pyfunction!(code_version, m)?)?;
    Ok(())
}
