"""The parsed raw table of a log (:class:`Table`): its cells, its dialect and what is
needed to point at a file line. :mod:`epid.logs.table` parses it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from epid.logs import dialect as dl
from epid.logs.source import Source

__all__ = ["Table"]


@dataclass
class Table:
    """The parsed raw table and what is needed to point at a file line."""

    path: Path
    source: Source
    dialect: dl.Dialect
    names: list[str]  # header name or "column k" per column
    cols: list[Any]  # per column: a float64 array, or a pandas Series (text cells)
    nrows: int
    complete: bool  # the dialect was sniffed on the whole text
    kept_lines: np.ndarray | None = None  # 1-based file line of every row (slow path only)
    handed: set[int] = field(default_factory=set)  # columns whose array a Log owns

    @property
    def has_header(self) -> bool:
        return self.dialect.has_header

    @property
    def ncol(self) -> int:
        return len(self.cols)

    @property
    def text(self) -> str:
        return self.source.text()[0]

    def label(self, k: int) -> str:
        return self.names[k]

    def quoted(self, k: int) -> str:
        """``column 'p [bar]'``, or ``column 3`` (0-based) in a file without a header."""
        return f"column '{self.names[k]}'" if self.has_header else self.names[k]

    def lines_of(self, rows: Sequence[int]) -> list[int]:
        """1-based file lines of the given 0-based data rows."""
        if self.kept_lines is not None:
            return [int(self.kept_lines[r]) for r in rows]
        text = self.text
        d = self.dialect
        start = d.body_start  # a head's offsets hold in the whole text (a UTF-8 prefix)
        wanted = sorted(set(int(r) for r in rows))
        found: dict[int, int] = {}
        row = -1
        lineno = d.body_line - 1
        j = 0
        for line, _, _ in dl.iter_lines(text, start):
            lineno += 1
            s = line.strip()
            if s[:1] in ("#", "%") and s:
                continue
            if not s and not (d.sep == "\t" and "\t" in line):
                continue  # a blank line (skipped; a line of tabs is a row)
            row += 1
            while j < len(wanted) and wanted[j] == row:
                found[row] = lineno
                j += 1
            if j == len(wanted):
                break
        return [found.get(int(r), lineno) for r in rows]

    def line_of(self, row: int) -> int:
        return self.lines_of([row])[0]

    def first_long_line(self, nfields: int) -> tuple[int, int] | None:
        """(line, fields) of the first data line with more than ``nfields`` fields."""
        d = self.dialect
        lineno = d.body_line - 1
        for line, _, _ in dl.iter_lines(self.text, d.body_start):
            lineno += 1
            if dl.is_skipped(line):
                continue
            n = len(dl.split(line, d.sep))
            trailing = d.sep != "ws" and n == nfields + 1 and not line.split(d.sep)[-1].strip()
            if n > nfields and not trailing:
                return lineno, n
        return None
