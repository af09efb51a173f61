"""Sweep and tune plans: the whole plan, or one case at a time for Dask, Ray or a job array."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import _native
from .scene import Scene
from .table import Table


@dataclass
class SweepResult:
    """What :meth:`Plan.sweep` did."""

    #: ``sweep.csv`` as a Table: ``case``, one column per parameter path, ``status``,
    #: ``wall_time_s``, ``r``, ``mae``, ``rmse``, ``nse``, ``nrmse``.
    table: Table
    #: Index of the best case by the plan's metric, or None.
    best: int | None
    #: Cases run now, and cases whose finished folders were reused.
    ran: list[int]
    reused: list[int]
    out: Path
    plots: list[Path]


@dataclass
class TuneResult:
    """What :meth:`Plan.tune` did."""

    #: ``tune.csv`` as a Table, one row per evaluation (same columns as ``sweep.csv``).
    table: Table
    #: The best evaluation's parameters by path.
    best_params: dict[str, float]
    #: The best evaluation's row (``case`` = evaluation index, ``params``, ``status``, stats).
    best: dict[str, Any]
    #: The metric's value there (the statistic itself, e.g. r, not 1 − r).
    value: float
    converged: bool
    evals: int
    #: ``best.json`` as a dict.
    best_json: dict[str, Any]
    out: Path


class Plan:
    """A sweep or tune plan file (see the README's "Sweeps and tuning"), read and validated
    against its scene: unknown paths, empty ranges, missing data files or an unknown metric
    raise here, before anything runs.

    The whole plan runs with :meth:`sweep` or :meth:`tune`, as the CLI does. To farm the
    cases out yourself, call :meth:`run_case` for each index of :attr:`cases` (a Plan pickles
    by its file path, so it can be sent to Dask or Ray workers), each in
    :meth:`case_dir`; a later :meth:`sweep` into the same ``out`` reuses those finished
    cases and writes ``sweep.csv``.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._native = _native.Plan(str(self.path))

    def __getstate__(self) -> dict[str, Any]:
        return {"path": str(self.path)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["path"])

    @property
    def params(self) -> list[str]:
        """Parameter paths, in column order."""
        return list(self._native.params)

    @property
    def metric(self) -> str:
        """The objective's metric: ``r``, ``mae``, ``rmse``, ``nse`` or ``nrmse``."""
        return self._native.metric

    @property
    def scene_path(self) -> Path:
        return Path(self._native.scene_path)

    @property
    def cases(self) -> list[dict[str, float]]:
        """Every case of the plan (grid, or Latin hypercube), as parameter values by path.
        Raises SlidewaveError for a plan with no case list (a tune plan of ranges only)."""
        return [dict(zip(self.params, c)) for c in self._native.cases]

    def scene(self, case: int) -> Scene:
        """The scene of case ``case``, loaded with the plan's fixed and varied values."""
        return Scene(self._native.load_case(self._native.cases[case]))

    def case_dir(self, out: str | Path, case: int) -> Path:
        """The folder the sweep runs case ``case`` in: ``out/case_0003``."""
        return Path(self._native.case_dir(str(out), case))

    def run_case(self, case: int, out: str | Path, *, threads: int | None = None) -> dict[str, Any]:
        """Runs case ``case`` from scratch in :meth:`case_dir` (``out/case_NNNN``, emptied
        first), exactly as a case of the sweep runs, and returns its row: ``case``,
        ``params``, ``status`` (``ok``, ``failed``, or ``error`` when it could not start),
        ``wall_time_s``, ``n``, ``r``, ``mae``, ``rmse``, ``nse``, ``nrmse``, ``metric`` and
        ``value`` (the metric's statistic). Safe to call from several processes at once."""
        return dict(self._native.run_case(case, str(self.case_dir(out, case)), threads))

    def sweep(
        self,
        out: str | Path,
        *,
        jobs: int = 1,
        shard: tuple[int, int] | None = None,
        fresh: bool = False,
        quiet: bool = True,
    ) -> SweepResult:
        """Runs the plan as ``slidewave sweep PLAN --out OUT --jobs N [--shard K/N]
        [--fresh]``: every case in ``out/case_NNNN/`` (finished ones reused unless
        ``fresh``), ``out/sweep.csv``, ``out/plots/``. ``quiet=False`` prints the ranking.
        The thread count is shared out as the CLI does (``RAYON_NUM_THREADS``, else the
        CPUs, divided among the jobs)."""
        rep = self._native.sweep(str(out), jobs, shard, fresh, quiet)
        return SweepResult(
            table=Table.read(rep["csv"]),
            best=rep["best"],
            ran=list(rep["ran"]),
            reused=list(rep["reused"]),
            out=Path(out),
            plots=[Path(p) for p in rep["plots"]],
        )

    def tune(self, out: str | Path, *, threads: int | None = None, quiet: bool = True) -> TuneResult:
        """Runs ``slidewave tune PLAN --out OUT``: bounded Nelder–Mead over the plan's
        parameters from its ``start``, each evaluation in ``out/eval_NNNN/``."""
        rep = self._native.tune(str(out), threads, quiet)
        with open(rep["best_json"], encoding="utf-8") as f:
            best_json = json.load(f)
        best = dict(rep["best"])
        return TuneResult(
            table=Table.read(Path(out) / "tune.csv"),
            best_params=dict(best["params"]),
            best=best,
            value=rep["value"],
            converged=rep["converged"],
            evals=rep["evals"],
            best_json=best_json,
            out=Path(out),
        )

    def __repr__(self) -> str:
        return f"<Plan {self.path}: {', '.join(self.params)} ({self.metric})>"
