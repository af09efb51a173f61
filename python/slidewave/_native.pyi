"""Type stubs of the extension module (the Rust crate in python/src). Use the wrappers in
the package itself; these signatures are what they call."""

from typing import Any, Callable

def code_version() -> str: ...
def load_scene(path: str, set: list[str] = ..., dx: float | None = None, end_time: float | None = None) -> Scene: ...
def read_csv(path: str) -> tuple[list[str], list[bytearray | list[str]]]: ...
def compare(
    obs_t: list[float],
    obs_v: list[float],
    sim_t: list[float],
    sim_v: list[float],
    time_scale: float = 1.0,
    value_scale: float = 1.0,
    time_shift: float = 0.0,
    fit_lag: bool = False,
) -> dict[str, Any]: ...
def plot_run(run_dir: str) -> list[str]: ...

class Scene:
    name: str
    path: str
    dx: float
    h: float
    end_time: float
    hash: str
    overrides: list[str]
    scheme: str
    default_out_dir: str
    def to_json(self) -> str: ...
    def check(self) -> dict[str, int]: ...
    def run(
        self,
        out: str,
        threads: int | None = None,
        quiet: bool = True,
        progress: Callable[[dict[str, Any]], Any] | None = None,
    ) -> str: ...

class Plan:
    path: str
    scene_path: str
    params: list[str]
    metric: str
    cases: list[list[float]]
    def __init__(self, path: str) -> None: ...
    def case_overrides(self, values: list[float]) -> list[str]: ...
    def load_case(self, values: list[float]) -> Scene: ...
    def case_dir(self, out: str, case: int) -> str: ...
    def run_case(self, case: int, dir: str, threads: int | None = None) -> dict[str, Any]: ...
    def sweep(
        self, out: str, jobs: int = 1, shard: tuple[int, int] | None = None, fresh: bool = False, quiet: bool = True
    ) -> dict[str, Any]: ...
    def tune(self, out: str, threads: int | None = None, quiet: bool = True) -> dict[str, Any]: ...
