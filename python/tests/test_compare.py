"""compare() gives the statistics of `slidewave compare`, and they are the textbook ones."""

from __future__ import annotations

import json

import numpy as np
import pytest
import slidewave
from conftest import THREADS, run_cli


def reference(obs_t, obs_v, sim_t, sim_v):
    """r, MAE, RMSE, NSE, NRMSE by their definitions, with NumPy."""
    s = np.interp(obs_t, sim_t, sim_v)
    d = s - obs_v
    rmse = np.sqrt(np.mean(d**2))
    return {
        "n": len(obs_t),
        "r": np.corrcoef(obs_v, s)[0, 1],
        "mae": np.mean(np.abs(d)),
        "rmse": rmse,
        "nse": 1 - np.sum(d**2) / np.sum((obs_v - obs_v.mean()) ** 2),
        "nrmse": rmse / (obs_v.max() - obs_v.min()),
    }


def test_statistics_are_the_definitions():
    obs_t = np.linspace(0.1, 1.9, 37)
    obs_v = np.sin(3 * obs_t)
    sim_t = np.linspace(0.0, 2.0, 301)
    sim_v = 0.9 * np.sin(3 * sim_t - 0.1) + 0.02
    got = slidewave.compare(obs_t, obs_v, sim_t, sim_v)
    want = reference(obs_t, obs_v, sim_t, sim_v)
    assert got["n"] == want["n"]
    for k in ["r", "mae", "rmse", "nse", "nrmse"]:
        assert got[k] == pytest.approx(want[k], rel=1e-12), k
    # NaN (a dry gauge) is skipped; scales and shifts map the simulated series first.
    sim_nan = sim_v.copy()
    sim_nan[:40] = np.nan
    assert slidewave.compare(obs_t, obs_v, sim_t, sim_nan)["n"] < len(obs_t)
    scaled = slidewave.compare(obs_t, obs_v, sim_t / 2, sim_v * 4, time_scale=2.0, value_scale=0.25)
    assert scaled["rmse"] == pytest.approx(got["rmse"], rel=1e-12)
    lagged = slidewave.compare(obs_t, obs_v, sim_t, np.sin(3 * (sim_t - 0.05)), fit_lag=True)
    assert lagged["lag"] == pytest.approx(-0.05, abs=2e-3) and lagged["lagged"]["rmse"] < lagged["rmse"]
    with pytest.raises(ValueError, match="overlap"):
        slidewave.compare(obs_t + 10, obs_v, sim_t, sim_v)


def test_run_compare_equals_cli_compare(tmp_path, tiny, cli):
    run = slidewave.load(tiny, end_time=0.2).run(tmp_path / "r", threads=THREADS)
    t = np.linspace(0.0, 0.2, 15)
    meas = 0.02 * np.sin(20 * t)
    data = tmp_path / "measured.csv"
    np.savetxt(data, np.column_stack([t, meas]), delimiter=",", header="t,eta", comments="")
    got = run.compare(t, meas, "near", time_shift=0.01)
    run_cli(cli, "compare", run.path, "--data", data, "--column", "eta", "--sim-column", "near", "--time-shift", "0.01")
    cli_entry = json.loads((run.path / "compare.json").read_text())[0]
    for k in ["n", "r", "mae", "rmse", "nse", "nrmse"]:
        assert got[k] == pytest.approx(cli_entry[k], rel=1e-9), k
