"""Shared fixtures: the repository, the CLI binary of the same source tree, and helpers that
read the CLI's CSV files with Python's own csv module (independently of the package)."""

from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SCENES = Path(__file__).resolve().parent / "scenes"
#: The thread count of every comparison: results are deterministic for a given count.
THREADS = 2


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def tiny() -> Path:
    return SCENES / "tiny_splash.ron"


@pytest.fixture(scope="session")
def tiny_long() -> Path:
    """A scene that runs as long as a wall-clock test needs (tiny_splash comes apart at 4 s)."""
    return SCENES / "tiny_slosh.ron"


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `slidewave` binary: $SLIDEWAVE_BIN, else built (or found up to date) by cargo
    from this source tree, so that it runs the same code as the extension module."""
    if "SLIDEWAVE_BIN" in os.environ:
        return Path(os.environ["SLIDEWAVE_BIN"])
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--bin", "slidewave"], cwd=REPO, check=True
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "slidewave"


def run_cli(cli: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    env = dict(os.environ, RAYON_NUM_THREADS=str(THREADS))
    p = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True, env=env)
    if check and p.returncode != 0:
        raise AssertionError(f"slidewave {' '.join(map(str, args))} exited {p.returncode}:\n{p.stderr}")
    return p


def read_csv_plain(path: Path) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a CSV file, as text."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def assert_table_equals_csv(table, path: Path) -> None:
    """Every column of `table` equals the CSV file's, value for value (NaN for empty)."""
    header, rows = read_csv_plain(path)
    assert table.columns == header, path
    assert table.n_rows == len(rows), path
    for k, name in enumerate(header):
        fields = [r[k] if k < len(r) else "" for r in rows]
        col = table[name]
        if col.dtype.kind == "U":
            assert col.tolist() == fields, f"{path}: column {name}"
        else:
            want = np.array([float(x) if x.strip() else np.nan for x in fields])
            np.testing.assert_array_equal(col, want, err_msg=f"{path}: column {name}")
