"""A bad scene raises SceneError with the file, line, column and field that the CLI prints."""

from __future__ import annotations

import re

import pytest
import slidewave
from conftest import run_cli

GOOD = """Scene(
    name: "bad",
    end_time: 0.1,
    dx: 0.05,
    regions: [Rectangle(min: (0.0, 0.0), max: (0.5, 0.5))],
    solids: [(name: "tank", shape: Polyline(points: [(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]))],
)
"""


def write(tmp_path, text: str):
    p = tmp_path / "bad.ron"
    p.write_text(text)
    return p


def cli_error(cli, *args) -> str:
    p = run_cli(cli, "check", *args, check=False)
    assert p.returncode == 2, p
    return p.stderr.strip()


def test_wrong_type_gives_line_column_and_field(tmp_path, cli):
    path = write(tmp_path, GOOD.replace("dx: 0.05", 'dx: "fine"'))
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(path)
    e = ei.value
    assert (e.file, e.line, e.field) == (str(path), 4, "dx")
    assert isinstance(e.column, int) and e.column > 0
    assert isinstance(e, ValueError)
    assert str(e) == cli_error(cli, path).removeprefix("error: ")
    assert str(e).startswith(f"{path}:4:{e.column}:")


def test_syntax_error_gives_line(tmp_path, cli):
    path = write(tmp_path, GOOD.replace("end_time: 0.1,", "end_time: 0.1"))
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(path)
    assert ei.value.line == 4 and ei.value.file == str(path)
    assert str(ei.value) == cli_error(cli, path).removeprefix("error: ")


def test_invalid_value_gives_line_and_field(tmp_path, cli):
    path = write(tmp_path, GOOD.replace("end_time: 0.1", "end_time: -1.0"))
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(path)
    e = ei.value
    assert (e.file, e.line, e.field) == (str(path), 3, "end_time")
    assert e.column is not None and e.column >= 1
    assert str(e) == cli_error(cli, path).removeprefix("error: ")


def test_bad_overrides_name_the_field(tmp_path, tiny, cli):
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(tiny, {"fluid.viscosty": 1e-3})
    e = ei.value
    assert e.field == "fluid.viscosty" and e.file == str(tiny) and e.line is None
    assert "viscosity" in str(e)  # the list of valid fields
    assert str(e) == cli_error(cli, tiny, "--set", "fluid.viscosty=0.001").removeprefix("error: ")
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(tiny, {"fluid.density": "heavy"})
    assert ei.value.field == "fluid.density"
    # An override that passes the types but not the checks: located like a file error.
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(tiny, {"block.friction": -0.5})
    assert ei.value.field == "block.friction" and ei.value.file == str(tiny)


def test_dx_and_end_time_act_as_the_flags(tiny):
    s = slidewave.load(tiny, {"dx": 0.02}, dx=0.05, end_time=0.7)
    assert (s.dx, s.end_time) == (0.05, 0.7)
    assert s.overrides == ["dx=0.02", "dx=0.05", "end_time=0.7"]
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(tiny, dx=-1.0)
    assert ei.value.field == "dx"


def test_missing_file(tmp_path):
    with pytest.raises(slidewave.SceneError) as ei:
        slidewave.load(tmp_path / "nope.ron")
    assert ei.value.file == str(tmp_path / "nope.ron") and ei.value.line is None


def test_check_counts_equal_the_cli(tiny, cli):
    counts = slidewave.load(tiny, dx=0.05).check()
    out = run_cli(cli, "check", tiny, "--dx", "0.05").stdout
    m = re.search(r"(\d+) fluid, (\d+) wall, (\d+) body particles", out)
    assert m, out
    assert (counts["fluid"], counts["wall"], counts["body"]) == tuple(map(int, m.groups()))
    added = re.search(r"(\d+) fluid particles added in gaps at faces", out)
    assert added and counts["gap_filled"] == int(added.group(1)), out
