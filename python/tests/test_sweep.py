"""A sweep through the package equals the CLI's sweep.csv; cases farmed out one at a time
give the same rows and are reused by a later sweep; tune equals the CLI's tune.csv. All on
the dry slide (Rapier alone, ~0.1 s a run)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import slidewave
from conftest import assert_table_equals_csv, read_csv_plain, run_cli


@pytest.fixture(scope="module")
def measured(tmp_path_factory, repo):
    """The "measurement": the dry slide at μ = 0.25."""
    d = tmp_path_factory.mktemp("measured")
    run = slidewave.load(repo / "scenes/dry_slide.ron", {"block.friction": 0.25}, end_time=0.8).run(d / "m")
    assert run.status == "ok"
    return d / "m" / "bodies.csv"


def write_plan(dir, repo, measured, params: str, extra: str = ""):
    p = dir / "plan.ron"
    p.write_text(
        f"""Plan(
    scene: "{repo / 'scenes/dry_slide.ron'}",
    set: {{ "end_time": "0.8" }},
    params: [{params}],
    objective: Objective(data: "{measured}", data_column: "x", sim_file: "bodies.csv", sim_column: "x", metric: "rmse"),
    {extra}
)"""
    )
    return p


def sweep_rows(path):
    """sweep.csv without the wall times (which differ from run to run)."""
    header, rows = read_csv_plain(path)
    keep = [k for k, h in enumerate(header) if h != "wall_time_s"]
    return [header[k] for k in keep], [[r[k] for k in keep] for r in rows]


def test_two_case_sweep_equals_cli(tmp_path, repo, measured, cli):
    plan_path = write_plan(tmp_path, repo, measured, 'Param(path: "block.friction", values: [0.15, 0.3])')
    plan = slidewave.Plan(plan_path)
    assert plan.params == ["block.friction"]
    assert plan.cases == [{"block.friction": 0.15}, {"block.friction": 0.3}]
    res = plan.sweep(tmp_path / "api")
    run_cli(cli, "sweep", plan_path, "--out", tmp_path / "cli", "--quiet")
    # The table the package returns is the CLI's sweep.csv (wall times aside) ...
    cli_csv = tmp_path / "cli" / "sweep.csv"
    header, rows = read_csv_plain(cli_csv)
    assert res.table.columns == header
    assert res.table["status"].tolist() == ["ok", "ok"]
    for k, name in enumerate(header):
        if name == "reason":
            # Both cases ran: no reason in either table (an all-empty column reads as NaN).
            assert all(r[k] == "" for r in rows)
            assert all(v != v or v == "" for v in res.table[name].tolist())
        elif name != "wall_time_s" and name != "status":
            np.testing.assert_array_equal(res.table[name], [float(r[k]) for r in rows], err_msg=name)
    # ... and so is the sweep.csv it wrote, to the digit.
    assert sweep_rows(res.table.path) == sweep_rows(cli_csv)
    # μ = 0.3 is the nearer to the measured 0.25: the best case is 1.
    assert res.best == 1 and res.ran == [0, 1] and res.reused == []
    assert res.table["rmse"][1] < res.table["rmse"][0]


def test_cases_farmed_out_equal_the_sweep(tmp_path, repo, measured):
    plan = slidewave.Plan(write_plan(tmp_path, repo, measured, 'Param(path: "block.friction", values: [0.15, 0.3])'))
    # As a Dask or Ray worker would: a pickled plan, one case each.
    worker_plan = pickle.loads(pickle.dumps(plan))
    rows = [worker_plan.run_case(i, tmp_path / "farm") for i in range(len(plan.cases))]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[1]["params"] == {"block.friction": 0.3}
    assert plan.case_dir(tmp_path / "farm", 1).is_dir()
    # A sweep into the same folder finds both cases finished and only tabulates them.
    res = plan.sweep(tmp_path / "farm")
    assert res.ran == [] and res.reused == [0, 1]
    for stat in ["r", "mae", "rmse", "nse", "nrmse"]:
        np.testing.assert_array_equal(res.table[stat], [r[stat] for r in rows], err_msg=stat)
    fresh = plan.sweep(tmp_path / "alone")
    np.testing.assert_array_equal(fresh.table["rmse"], res.table["rmse"])


def test_tune_equals_cli(tmp_path, repo, measured, cli):
    plan_path = write_plan(
        tmp_path,
        repo,
        measured,
        'Param(path: "block.friction", range: (0.02, 0.47))',
        'start: { "block.friction": 0.1 }, max_evals: 8,',
    )
    res = slidewave.Plan(plan_path).tune(tmp_path / "api")
    run_cli(cli, "tune", plan_path, "--out", tmp_path / "cli", "--quiet")
    assert 2 <= res.evals <= 8 and res.evals == res.table.n_rows
    assert res.best_params["block.friction"] == res.best_json["params"]["block.friction"]
    assert res.value == res.best_json["rmse"] == np.nanmin(res.table["rmse"])
    assert sweep_rows(tmp_path / "api" / "tune.csv") == sweep_rows(tmp_path / "cli" / "tune.csv")


def test_bad_plan_raises(tmp_path, repo, measured):
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.Plan(write_plan(tmp_path, repo, measured, 'Param(path: "block.frction", values: [0.1])'))
    assert ei.value.field == "block.frction"
    with pytest.raises(slidewave.SlidewaveError, match="metric"):
        p = write_plan(tmp_path, repo, measured, 'Param(path: "block.friction", values: [0.1])')
        p.write_text(p.read_text().replace('metric: "rmse"', 'metric: "rmsd"'))
        slidewave.Plan(p)


def test_keyboard_interrupt_stops_a_sweep(tmp_path, tiny):
    """Ctrl-C in a sweep: the running case stops (status interrupted, so a later sweep reruns
    it), no further case starts, and KeyboardInterrupt is raised."""
    import os
    import signal
    import threading
    import time

    data = tmp_path / "flat.csv"
    data.write_text("t,eta\n0,0\n0.1,0\n0.2,0\n")
    plan_path = tmp_path / "long.ron"
    plan_path.write_text(
        f"""Plan(
    scene: "{tiny}",
    set: {{ "end_time": "120" }},
    params: [Param(path: "block.friction", values: [0.1, 0.2])],
    objective: Objective(data: "{data}", data_column: "eta", sim_column: "near"),
)"""
    )
    plan = slidewave.Plan(plan_path)
    timer = threading.Timer(0.7, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        plan.sweep(tmp_path / "out")
    timer.cancel()
    assert time.perf_counter() - t0 < 20.0
    assert slidewave.open_run(plan.case_dir(tmp_path / "out", 0)).status == "interrupted"
    assert not plan.case_dir(tmp_path / "out", 1).exists()
