"""slidewave: ISPH simulation of landslide-generated water waves, from Python.

The same library as the ``slidewave`` command, in process (no subprocess, no second solver)::

    import slidewave
    scene = slidewave.load("scenes/heinrich_submarine.ron", {"block.friction": 0.1}, dx=0.036, end_time=3)
    run = scene.run("runs/sub", progress=True)
    run.summary["status"], run.gauges["g4m"]          # dict, NumPy array
    run.gauges.to_pandas()                            # with pandas installed

:func:`load` (with :meth:`Scene.check` and :meth:`Scene.run`), :func:`open_run`,
:func:`compare` and :class:`Plan` (sweeps, tuning, or one case at a time) are the API.
Errors are :class:`SlidewaveError`, and :class:`SceneError` for a bad scene (with ``file``,
``line``, ``column`` and ``field``).
"""

from . import _native
from .compare import compare
from .errors import SceneError, SlidewaveError
from .plan import Plan, SweepResult, TuneResult
from .results import Run, open_run
from .scene import Scene, format_value, load
from .table import Table

#: The ``code_version`` runs of this build write into summary.json.
code_version: str = _native.code_version()
__version__ = "0.1.0"

__all__ = [
    "Plan",
    "Run",
    "Scene",
    "SceneError",
    "SlidewaveError",
    "SweepResult",
    "Table",
    "TuneResult",
    "code_version",
    "compare",
    "format_value",
    "load",
    "open_run",
]
