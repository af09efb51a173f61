"""Loading, checking and running a scene."""

from __future__ import annotations

import json
import numbers
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Union

from . import _native
from .results import Run

#: What ``Scene.run(progress=...)`` accepts: False/None (nothing), True (a tqdm bar when tqdm
#: is installed, else a line on stderr), or a callable given a dict with ``t``,
#: ``end_time`` (s), ``steps``, ``particles``, ``wall_s`` (s since the loop started) and
#: ``dt`` (the last step's, s; 0 in the final report).
ProgressArg = Union[bool, None, Callable[[dict[str, Any]], Any]]


def format_value(v: Any) -> str:
    """A Python value as the text of a ``--set key=value`` (JSON literals; text as is)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, numbers.Integral):
        return str(int(v))
    if isinstance(v, numbers.Real):
        return repr(float(v))
    return str(v)


def load(
    path: str | Path,
    set: Mapping[str, Any] | None = None,
    *,
    dx: float | None = None,
    end_time: float | None = None,
) -> "Scene":
    """Loads a scene file as ``slidewave run SCENE --set k=v ... --dx DX --end-time T`` does.

    ``set`` maps dotted paths of scalar fields to values (``{"block.friction": 0.1,
    "output.gauges.0.x": 5}``), applied in order; ``dx`` rescales the particle spacing (h
    follows) and ``end_time`` sets the simulated end time, after them.

    Raises :class:`slidewave.SceneError` (with ``file``, ``line``, ``column``, ``field``) for a
    file that does not parse, an unknown path or a wrong type, or a value that fails the
    scene's checks.
    """
    overrides = [f"{k}={format_value(v)}" for k, v in (set or {}).items()]
    return Scene(_native.load_scene(str(path), overrides, dx, end_time))


class Scene:
    """A parsed, overridden and validated scene (made by :func:`load`)."""

    def __init__(self, native: Any) -> None:
        self._native = native

    @property
    def name(self) -> str:
        """The scene's name (the default run directory is ``runs/<name>``)."""
        return self._native.name

    @property
    def path(self) -> Path:
        """The scene file."""
        return Path(self._native.path)

    @property
    def dx(self) -> float:
        """Particle spacing (m)."""
        return self._native.dx

    @property
    def h(self) -> float:
        """Smoothing length (m), h_factor · dx."""
        return self._native.h

    @property
    def end_time(self) -> float:
        """Simulated end time (s)."""
        return self._native.end_time

    @property
    def scheme(self) -> str:
        """``Modified`` or ``Paper``."""
        return self._native.scheme

    @property
    def hash(self) -> str:
        """SHA-256 of the file text and the overrides (``scene_hash`` in summary.json)."""
        return self._native.hash

    @property
    def overrides(self) -> list[str]:
        """The ``key=value`` overrides applied, dx and end_time included, in order."""
        return list(self._native.overrides)

    def to_dict(self) -> dict[str, Any]:
        """The whole scene, defaults included, as nested dicts and lists."""
        return json.loads(self._native.to_json())

    def check(self) -> dict[str, int]:
        """Builds particles and bodies without running (``slidewave check``); returns the
        counts ``fluid``, ``wall``, ``body`` and ``gap_filled`` (the fluid particles, counted in
        ``fluid``, added in the lattice's gaps at solid faces). Raises SlidewaveError if the
        scene cannot be built."""
        return dict(self._native.check())

    def run(
        self,
        out: str | Path | None = None,
        *,
        progress: ProgressArg = None,
        threads: int | None = None,
        quiet: bool = True,
    ) -> Run:
        """Runs the scene to its end time, blocking, and returns the :class:`Run`.

        ``out`` is the run directory (default ``runs/<scene name>``, as the CLI). ``threads``
        sets the size of the thread pool (default ``RAYON_NUM_THREADS``, else all CPUs);
        ``quiet=False`` also draws the CLI's progress bar on stderr. The GIL is released
        while the run goes, so other Python threads keep running.

        Ctrl-C (KeyboardInterrupt) or an exception raised by the ``progress`` callback stops
        the run at the end of its current step: its files are complete up to there, its
        summary says ``status: "interrupted"``, and the exception is raised once it has
        stopped (``open_run(out)`` reads what was written). A run that fails physically is
        returned with ``status == "failed"``, as the CLI does.
        """
        out = Path(out) if out is not None else Path(self._native.default_out_dir)
        callback, close = _progress_callback(progress, self.name, self.end_time)
        try:
            self._native.run(str(out), threads, quiet, callback)
        finally:
            close()
        return Run(out)

    def __repr__(self) -> str:
        return f"<Scene {self.name!r} from {self.path}: dx {self.dx} m, end time {self.end_time} s>"


def _progress_callback(
    progress: ProgressArg, name: str, end_time: float
) -> tuple[Callable[[dict], Any] | None, Callable[[], None]]:
    """The native callback for ``progress``, and what closes its bar."""
    if progress is None or progress is False:
        return None, lambda: None
    if callable(progress) and progress is not True:
        return progress, lambda: None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        tqdm = None
    if tqdm is not None:
        bar = tqdm(
            total=end_time,
            desc=name,
            bar_format="{desc}: {percentage:3.0f}%|{bar}| t = {n:.3f}/{total} s [{elapsed}<{remaining}{postfix}]",
        )

        def update(p: dict[str, Any]) -> None:
            bar.n = min(p["t"], end_time)
            bar.set_postfix_str(f"{p['steps']} steps", refresh=True)

        return update, bar.close

    def line(p: dict[str, Any]) -> None:
        print(
            f"\rt = {p['t']:.3f}/{p['end_time']} s · {p['steps']} steps · {p['wall_s']:.1f} s",
            end="",
            file=sys.stderr,
            flush=True,
        )

    return line, lambda: print(file=sys.stderr)
