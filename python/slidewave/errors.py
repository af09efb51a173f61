"""Exceptions raised by slidewave."""

from __future__ import annotations


class SlidewaveError(Exception):
    """A slidewave call failed: a run that could not start or write its files, a bad plan,
    a comparison without overlap. The message is the one the CLI prints."""

    def __init__(
        self,
        message: str,
        file: str | None = None,
        line: int | None = None,
        column: int | None = None,
        field: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        #: The file the error is in, where known.
        self.file = file
        #: 1-based line in ``file``, where known.
        self.line = line
        #: 1-based column in ``line``, where known (syntax and type errors).
        self.column = column
        #: Dotted path of the scene field concerned (``fluid.density``), where known.
        self.field = field


class SceneError(SlidewaveError, ValueError):
    """A scene file (or a ``set`` override) is wrong: the same errors as ``slidewave check``,
    with ``file``, ``line``, ``column`` and ``field`` as attributes (None where unknown: a bad
    override has no line; a failed consistency check has no column)."""
