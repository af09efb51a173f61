//! `slidewave.compare`: the statistics of `slidewave compare` on arrays.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use slidewave::compare::{CompareOptions, Series, Stats};

fn stats_dict<'py>(py: Python<'py>, s: &Stats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", s.n)?;
    d.set_item("r", s.r)?;
    d.set_item("mae", s.mae)?;
    d.set_item("rmse", s.rmse)?;
    d.set_item("nse", s.nse)?;
    d.set_item("nrmse", s.nrmse)?;
    Ok(d)
}

/// Compares a simulated series with a measured one ([`slidewave::compare::compare`]): the
/// simulated series, mapped by t' = t·time_scale + time_shift and v' = v·value_scale, is
/// interpolated linearly at the measured times inside its range (NaN values skipped), and
/// n, r, MAE, RMSE, NSE and NRMSE are computed; with `fit_lag` also the best lag and the
/// statistics at it (`lag`, `lagged`).
#[pyfunction]
#[pyo3(signature = (obs_t, obs_v, sim_t, sim_v, time_scale = 1.0, value_scale = 1.0, time_shift = 0.0, fit_lag = false))]
#[allow(clippy::too_many_arguments)]
pub fn compare<'py>(
    py: Python<'py>,
    obs_t: Vec<f64>,
    obs_v: Vec<f64>,
    sim_t: Vec<f64>,
    sim_v: Vec<f64>,
    time_scale: f64,
    value_scale: f64,
    time_shift: f64,
    fit_lag: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let value_err = pyo3::exceptions::PyValueError::new_err;
    if obs_t.len() != obs_v.len() || sim_t.len() != sim_v.len() {
        return Err(value_err(format!(
            "times and values differ in length (measured {} and {}, simulated {} and {})",
            obs_t.len(),
            obs_v.len(),
            sim_t.len(),
            sim_v.len()
        )));
    }
    let obs = Series { t: obs_t, v: obs_v };
    let sim = Series { t: sim_t, v: sim_v };
    let opts = CompareOptions { time_scale, value_scale, time_shift, fit_lag };
    let c = py.detach(|| slidewave::compare::compare(&obs, &sim, &opts)).map_err(|e| value_err(e.to_string()))?;
    let d = stats_dict(py, &c.stats)?;
    if let Some((lag, st)) = &c.lagged {
        d.set_item("lag", *lag)?;
        d.set_item("lagged", stats_dict(py, st)?)?;
    }
    Ok(d)
}
