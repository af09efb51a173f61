//! Reading the CSV files of a run directory into columns for NumPy.

use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyList};
use std::path::PathBuf;

/// Empty → NaN (a dry gauge); otherwise Rust float syntax, as the library reads its CSVs.
fn number(s: &str) -> Option<f64> {
    if s.is_empty() {
        Some(f64::NAN)
    } else {
        s.parse().ok()
    }
}

/// Reads a CSV file with a header row. Returns the column names and, per column, either the
/// native-endian bytes of its f64 values (empty fields are NaN) when every field is a number,
/// or the list of its fields as text (the `body` column of bodies.csv).
#[pyfunction]
pub fn read_csv(py: Python<'_>, path: PathBuf) -> PyResult<(Vec<String>, Vec<Py<PyAny>>)> {
    let err = |e: &dyn std::fmt::Display| {
        pyo3::exceptions::PyOSError::new_err(format!("cannot read {}: {e}", path.display()))
    };
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_path(&path).map_err(|e| err(&e))?;
    let header: Vec<String> = rdr.headers().map_err(|e| err(&e))?.iter().map(String::from).collect();
    let mut text: Vec<Vec<String>> = vec![Vec::new(); header.len()];
    for rec in rdr.records() {
        let rec = rec.map_err(|e| err(&e))?;
        for (k, col) in text.iter_mut().enumerate() {
            col.push(rec.get(k).unwrap_or("").to_string());
        }
    }
    let mut cols = Vec::with_capacity(header.len());
    for col in text {
        let nums: Option<Vec<f64>> = col.iter().map(|s| number(s)).collect();
        cols.push(match nums {
            Some(v) => {
                let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
                PyByteArray::new(py, &bytes).into_any().unbind()
            }
            None => PyList::new(py, col)?.into_any().unbind(),
        });
    }
    Ok((header, cols))
}
