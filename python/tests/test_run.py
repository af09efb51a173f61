"""A run through the package equals the CLI's run of the same scene and overrides; a run
releases the GIL, reports progress, and stops on KeyboardInterrupt."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
import slidewave
from conftest import THREADS, assert_table_equals_csv, run_cli

SET = {"block.friction": 0.2, "fluid.viscosity": 2e-3}
FILES = ["gauges", "front", "bodies", "pressure", "runup"]


def test_run_arrays_equal_cli_csv(tmp_path, tiny, cli):
    scene = slidewave.load(tiny, SET, dx=0.045, end_time=0.25)
    assert scene.to_dict()["block"]["friction"] == 0.2
    run = scene.run(tmp_path / "api", threads=THREADS)
    assert run.status == "ok"
    cli_dir = tmp_path / "cli"
    run_cli(
        cli, "run", tiny, "--set", "block.friction=0.2", "--set", "fluid.viscosity=0.002",
        "--dx", "0.045", "--end-time", "0.25", "--out", cli_dir, "--quiet",
    )
    # The arrays the package returns are the CLI's numbers...
    for name in FILES:
        table = getattr(run, name)
        assert table is not None and table.n_rows > 10, name
        assert_table_equals_csv(table, cli_dir / f"{name}.csv")
    assert list(run.profiles) == [0.2]
    assert_table_equals_csv(run.profiles[0.2], cli_dir / "profiles" / "profile_0.200.csv")
    # ... from the same run: same scene hash (file and overrides), steps and end state.
    cli_run = slidewave.open_run(cli_dir)
    for key in ["scene_hash", "overrides", "steps", "simulated_time_s", "dx", "particles", "final"]:
        assert run.summary[key] == cli_run.summary[key], key
    assert run.summary["dx"] == 0.045 and run.summary["end_time_s"] == 0.25
    # A changed override changes the run: the comparison above could fail.
    other = slidewave.load(tiny, {"block.friction": 0.2, "fluid.viscosity": 5e-2}, dx=0.045, end_time=0.25)
    other_run = other.run(tmp_path / "other", threads=THREADS)
    assert not np.array_equal(other_run.gauges["near"], run.gauges["near"], equal_nan=True)


def test_open_run_and_pandas(tmp_path, tiny):
    run = slidewave.load(tiny, end_time=0.1).run(tmp_path / "r", threads=THREADS)
    again = slidewave.open_run(tmp_path / "r")
    np.testing.assert_array_equal(again.bodies["x"], run.bodies["x"])
    assert again.energy is None or again.energy.n_rows > 0
    rec = run.gauges.to_records()
    np.testing.assert_array_equal(rec["near"], run.gauges["near"])
    import pandas as pd  # in the test extra: pip install ./python[test]
    df = run.bodies.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == run.bodies.columns
    np.testing.assert_array_equal(df["vy"].to_numpy(), run.bodies["vy"])
    assert df["body"].iloc[0] == "block"


def test_progress_reports_end_at_the_final_time(tmp_path, tiny):
    reports = []
    run = slidewave.load(tiny).run(tmp_path / "p", threads=THREADS, progress=reports.append)
    assert run.status == "ok" and len(reports) >= 1
    assert [r["t"] for r in reports] == sorted(r["t"] for r in reports)
    assert reports[-1]["t"] == pytest.approx(run.summary["simulated_time_s"])
    assert reports[-1]["steps"] == run.summary["steps"]
    assert reports[-1]["end_time"] == 0.3


def test_gil_released_and_callback_exception_stops_the_run(tmp_path, tiny_long):
    """A run of about 1.2 s of wall time, ended by its progress callback: another Python
    thread runs all along, and the callback's exception comes out of run()."""

    class Enough(Exception):
        pass

    reports = []

    def progress(p):
        reports.append(p)
        if p["wall_s"] > 1.2:
            raise Enough()

    ticks = []
    done = threading.Event()

    def other_thread():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    th = threading.Thread(target=other_thread)
    th.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(Enough):
            slidewave.load(tiny_long, end_time=600.0).run(tmp_path / "g", threads=THREADS, progress=progress)
    finally:
        t1 = time.perf_counter()
        done.set()
        th.join()
    assert slidewave.open_run(tmp_path / "g").status == "interrupted"
    # Reports came during the run, about every 0.25 s, and none after the exception.
    assert len(reports) >= 4 and reports[-1]["wall_s"] > 1.2 and reports[-2]["wall_s"] <= 1.2
    # The other thread ticked through the whole run: the GIL was released.
    during = [t for t in ticks if t0 < t < t1]
    assert len(during) > 0.25 * (t1 - t0) / 0.002, (len(during), t1 - t0)


def test_keyboard_interrupt_stops_the_run(tmp_path, tiny_long):
    scene = slidewave.load(tiny_long, end_time=120.0)
    timer = threading.Timer(0.7, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        scene.run(tmp_path / "i", threads=THREADS)
    elapsed = time.perf_counter() - t0
    timer.cancel()
    assert elapsed < 20.0, elapsed
    run = slidewave.open_run(tmp_path / "i")
    assert run.status == "interrupted"
    assert 0.0 < run.summary["simulated_time_s"] < 120.0
    # What was written up to the stop is complete, up to the stop time: the last sample is the
    # last probe time (0.01 s apart) at or before the stop. An interrupted run writes no
    # extra sample at the stop, so that a resumed run's files equal an uninterrupted run's.
    t_stop = run.summary["simulated_time_s"]
    assert t_stop - 0.01 - 1e-6 <= run.gauges["t"][-1] <= t_stop + 1e-6


def test_shape_of_the_elliptical_drop_equals_the_cli(tmp_path, repo, cli):
    drop = repo / "scenes" / "elliptical_drop.ron"
    run = slidewave.load(drop, dx=0.1).run(tmp_path / "api", threads=THREADS)
    assert run.status == "ok"
    run_cli(cli, "run", drop, "--dx", "0.1", "--out", tmp_path / "cli", "--quiet")
    assert run.shape is not None and run.shape.n_rows > 15
    assert_table_equals_csv(run.shape, tmp_path / "cli" / "shape.csv")
    # The drop stretches along x and thins along y (exact: a = 1.94, b = 0.51 m at 0.0076 s).
    a, b = run.shape["semi_major"], run.shape["semi_minor"]
    assert a[-1] > 1.8 and b[-1] < 0.6 and np.all(np.diff(a) >= 0.0)
