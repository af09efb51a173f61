"""Tables of a run: the CSV files as NumPy columns, pandas on request."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import _native


class Table(Mapping[str, np.ndarray]):
    """The columns of one CSV file, by name, in file order.

    Numeric columns are float64 arrays with NaN for empty fields (a dry gauge); a text column
    (``body`` in ``bodies.csv``) is an array of str. ``to_pandas()`` gives a DataFrame when
    pandas is installed; ``to_records()`` a NumPy structured array without it.
    """

    def __init__(self, columns: dict[str, np.ndarray], path: Path | None = None) -> None:
        self._columns = columns
        #: The file the table was read from.
        self.path = path

    @classmethod
    def read(cls, path: str | Path) -> "Table":
        """Reads a CSV file with a header row."""
        header, cols = _native.read_csv(str(path))
        columns: dict[str, np.ndarray] = {}
        for name, col in zip(header, cols):
            if isinstance(col, bytearray):
                columns[name] = np.frombuffer(col, dtype=np.float64)
            else:
                columns[name] = np.array(col, dtype=str)
        return cls(columns, Path(path))

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._columns[name]
        except KeyError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self._columns)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    @property
    def columns(self) -> list[str]:
        """Column names, in file order."""
        return list(self._columns)

    @property
    def n_rows(self) -> int:
        return len(next(iter(self._columns.values()))) if self._columns else 0

    def to_records(self) -> np.ndarray:
        """A NumPy structured array, one field per column."""
        return np.rec.fromarrays(list(self._columns.values()), names=list(self._columns))

    def to_pandas(self) -> Any:
        """A pandas DataFrame of the columns (needs pandas: ``pip install pandas``)."""
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError("Table.to_pandas() needs pandas: pip install pandas") from e
        return pd.DataFrame(dict(self._columns))

    def __repr__(self) -> str:
        name = self.path.name if self.path else "table"
        return f"<Table {name}: {self.n_rows} rows × {', '.join(self._columns)}>"
