"""A log cut off while it was written (a full disk, a killed logger): its last line.

A file that stops in the middle of a line ends in an incomplete row, which would otherwise
be read as a shorter log (issue 23: ``simulate --out`` on a full disk, then ``fit-step``
fitted the rest without a word). :func:`check_truncated` raises a
:class:`~epid.errors.DataError` naming the line when

- the last line has fewer fields than the table has columns (with or without a newline
  after it: no writer leaves a row short at the end on purpose), or
- the file does not end with a newline and the last field of its last line is written
  with fewer decimals (or without the exponent) than the same field on each of the
  lines before it, all alike (a fixed-format writer's number cut short).

Only the file's last 64 KB are read (a large log is not decoded twice); a UTF-16 file
is left to the other checks.
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from epid.errors import DataError
from epid.logs import dialect as dl

if TYPE_CHECKING:
    from epid.logs.table import Table

TAIL_BYTES = 64 * 1024
PREVIOUS = 10  # lines before the last whose last field sets the format
_EXP = re.compile(r"[eE][+-]?(\d*)$")


def _tail(table: Table) -> bytes:
    src = table.source
    if src.raw is not None:
        return src.raw[-TAIL_BYTES:]
    try:
        with open(src.path, "rb") as f:
            f.seek(max(0, src.size - TAIL_BYTES))
            return f.read()
    except OSError:
        return b""


def _shape(tok: str, decimal: str) -> tuple[int, int] | None:
    """(decimals, exponent digits or -1) of a number as written; None if not a number."""
    tok = tok.strip().strip("\"'")
    if not dl.is_number(tok, decimal):
        return None
    m = _EXP.search(tok)
    exp = len(m.group(1)) if m else -1
    mant = tok[: m.start()] if m else tok
    dot = mant.find(decimal)
    return (len(mant) - dot - 1 if dot >= 0 else 0), exp


def check_truncated(table: Table) -> None:
    """Raise a DataError if the log's last line looks cut off (module docstring)."""
    raw = _tail(table)
    if not raw or b"\x00" in raw:
        return
    ends_nl = raw.endswith((b"\n", b"\r"))
    lines = [s for s in raw.decode("utf-8", "replace").splitlines() if not dl.is_skipped(s)]
    if len(lines) < 2:
        return
    d = table.dialect
    last = dl.split(lines[-1], d.sep)
    if d.sep != "ws" and len(last) == table.ncol + 1 and not last[-1].strip():
        last = last[:-1]  # a trailing separator
    problem = None
    if len(last) < table.ncol:
        problem = f"has {len(last)} of the table's {table.ncol} fields"
    elif not ends_nl and len(last) == table.ncol:
        before = [dl.split(s, d.sep) for s in lines[-1 - PREVIOUS : -1]]
        shapes = {_shape(f[table.ncol - 1], d.decimal) for f in before if len(f) >= table.ncol}
        mine = _shape(last[-1], d.decimal)
        if len(before) >= 3 and len(shapes) == 1 and None not in shapes:
            (want,) = shapes
            if mine is None or mine[0] < want[0] or mine[1] < want[1]:
                problem = (
                    f"ends in '{last[-1].strip()}' without a newline, where the lines before "
                    f"write that column with {want[0]} decimals"
                    + (f" and a {want[1]}-digit exponent" if want[1] >= 0 else "")
                )
    if problem is None:
        return
    line = table.line_of(table.nrows - 1) if table.nrows else 1
    raise DataError(
        f"{table.path}: line {line} (the last) {problem}: the file looks truncated (cut off "
        "while it was written: a full disk, a logger stopped); write it again, or delete that "
        "line to use the rows before it"
    )
