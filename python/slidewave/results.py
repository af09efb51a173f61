"""A run directory as a Python object: the summary as a dict, the series as Tables."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path
from typing import Any


from . import _native
from .compare import compare
from .errors import SlidewaveError
from .table import Table


class Run:
    """The output of one run, read from its directory (lazily: each file on first use).

    ``summary`` is ``summary.json`` as a dict; ``gauges``, ``front``, ``bodies``,
    ``pressure``, ``runup``, ``shape`` and ``energy`` are the CSV files of the same names as
    :class:`Table` objects, or None where the scene did not write that file. ``profiles``
    maps each profile time to its ``x, y`` table.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise SlidewaveError(f"{self.path} is not a run directory (it does not exist)", file=str(self.path))

    @cached_property
    def summary(self) -> dict[str, Any]:
        """``summary.json`` (empty if the run never wrote it, e.g. it could not start)."""
        p = self.path / "summary.json"
        if not p.exists():
            return {}
        with open(p, encoding="utf-8") as f:
            return json.load(f)

    @property
    def status(self) -> str | None:
        """``ok``, ``failed`` or ``interrupted`` (None without a summary)."""
        return self.summary.get("status")

    def table(self, name: str) -> Table | None:
        """The run's ``<name>.csv`` as a Table, or None if the run has no such file."""
        p = self.path / f"{name}.csv"
        return Table.read(p) if p.exists() else None

    @cached_property
    def gauges(self) -> Table | None:
        """``gauges.csv``: ``t`` (s) and one column per gauge, the free-surface elevation (m)."""
        return self.table("gauges")

    @cached_property
    def front(self) -> Table | None:
        """``front.csv``: ``t``, ``front`` and ``column`` (m)."""
        return self.table("front")

    @cached_property
    def bodies(self) -> Table | None:
        """``bodies.csv``: ``t``, ``body``, pose, velocity and the force ledger (N/m)."""
        return self.table("bodies")

    @cached_property
    def pressure(self) -> Table | None:
        """``pressure.csv``: ``t`` and one column per pressure probe (Pa)."""
        return self.table("pressure")

    @cached_property
    def runup(self) -> Table | None:
        """``runup.csv``: ``t``, the highest y (m) the water wets per named solid, then ``NAME_any``: the same over every fluid particle, a stray one included."""
        return self.table("runup")

    @cached_property
    def shape(self) -> Table | None:
        """``shape.csv`` (with ``output.shape: true``): ``t``, the fluid's centroid ``x_c, y_c``
        and its second-moment ellipse ``semi_major, semi_minor`` (m), ``angle`` (rad), and
        ``half_span_x, half_span_y`` (m)."""
        return self.table("shape")

    @cached_property
    def energy(self) -> Table | None:
        """``energy.csv`` (the energy ledger), where this version of slidewave writes it."""
        return self.table("energy")

    @cached_property
    def profiles(self) -> dict[float, Table]:
        """Free-surface profiles ``x, y`` (m) by time (s), from ``profiles/profile_<t>.csv``."""
        out: dict[float, Table] = {}
        for p in sorted((self.path / "profiles").glob("profile_*.csv")):
            try:
                t = float(p.stem.removeprefix("profile_"))
            except ValueError:
                continue
            out[t] = Table.read(p)
        return dict(sorted(out.items()))

    def compare(
        self,
        t: Any,
        values: Any,
        column: str,
        file: str = "gauges",
        *,
        time_scale: float = 1.0,
        value_scale: float = 1.0,
        time_shift: float = 0.0,
        fit_lag: bool = False,
    ) -> dict[str, Any]:
        """Compares the measured series (``t``, ``values``) with this run's ``column`` of
        ``<file>.csv``, as ``slidewave compare`` does; see :func:`slidewave.compare`."""
        tab = self.table(file)
        if tab is None:
            raise SlidewaveError(f"{self.path} has no {file}.csv")
        time = tab.columns[0]
        return compare(
            t,
            values,
            tab[time],
            tab[column],
            time_scale=time_scale,
            value_scale=value_scale,
            time_shift=time_shift,
            fit_lag=fit_lag,
        )

    def plot(self) -> list[Path]:
        """Draws the run's figures into ``<run>/plots/`` (as ``slidewave plot``); returns the files."""
        return [Path(p) for p in _native.plot_run(str(self.path))]

    def __repr__(self) -> str:
        s = self.summary
        if not s:
            return f"<Run {self.path} (no summary)>"
        return f"<Run {self.path}: {s.get('status')}, t = {s.get('simulated_time_s', float('nan')):.4g} s, {s.get('steps')} steps>"


def open_run(path: str | Path) -> Run:
    """Opens an existing run directory (written by ``slidewave run`` or :meth:`Scene.run`)."""
    return Run(path)
