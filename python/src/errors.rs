//! Library errors as the Python exceptions of `slidewave.errors`: a scene error carries the
//! file, line, column and field that the CLI prints, as attributes.

use pyo3::prelude::*;
use slidewave::scene::SceneError;
use std::path::Path;

/// What a [`SceneError`] locates: (file, line, column, field), each where known.
type Place = (Option<String>, Option<usize>, Option<usize>, Option<String>);

fn place(e: &SceneError, scene_path: Option<&Path>) -> Place {
    let file = |p: &Path| Some(p.display().to_string());
    let nonempty = |f: &str| (!f.is_empty() && f != ".").then(|| f.to_string());
    match e {
        SceneError::Io { path, .. } => (file(path), None, None, None),
        SceneError::Parse { path, line, col, field, .. } => (file(path), Some(*line), Some(*col), nonempty(field)),
        // Every problem is in the message; the attributes locate the first.
        SceneError::Invalid { path, issues } => match issues.first() {
            Some(i) => (file(path), Some(i.line), Some(i.col), nonempty(&i.field)),
            None => (file(path), None, None, None),
        },
        SceneError::Override { assignment, msg } => {
            // A type error found after all overrides were applied names its field in the
            // message (`field `a.b`: ...`); otherwise the field is the assignment's key.
            let field = msg
                .strip_prefix("field `")
                .and_then(|m| m.split_once('`'))
                .map(|(f, _)| f.to_string())
                .or_else(|| assignment.split_once('=').map(|(k, _)| k.trim().to_string()));
            (scene_path.and_then(file), None, None, field)
        }
    }
}

fn raise(py: Python<'_>, class: &str, args: (String, Place)) -> PyErr {
    let (msg, (file, line, column, field)) = args;
    let made = py
        .import("slidewave.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((msg.clone(), file, line, column, field)));
    match made {
        Ok(exc) => PyErr::from_value(exc),
        // The package beside the module is missing (a bare `_native` import): still an error.
        Err(_) => pyo3::exceptions::PyRuntimeError::new_err(msg),
    }
}

/// A scene error as `slidewave.SceneError`; `scene_path` names the file for errors that do
/// not carry it (a bad `set` override).
pub fn scene_error(py: Python<'_>, e: &SceneError, scene_path: Option<&Path>) -> PyErr {
    raise(py, "SceneError", (e.to_string(), place(e, scene_path)))
}

/// Any library error as `slidewave.SlidewaveError`, or as `SceneError` when a scene error is
/// its cause (a plan whose case scene is bad, say). The message is the whole chain, as the
/// CLI prints it.
pub fn error(py: Python<'_>, e: anyhow::Error) -> PyErr {
    let msg = format!("{e:#}");
    match e.chain().find_map(|c| c.downcast_ref::<SceneError>()) {
        Some(se) => raise(py, "SceneError", (msg, place(se, None))),
        None => raise(py, "SlidewaveError", (msg, (None, None, None, None))),
    }
}
