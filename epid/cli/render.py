"""Rendering results: tables in the paper's engineering units, and one JSON object in SI.

Every table uses one vocabulary for its headers (:data:`HEADERS`): a value's standard error
is ``std. error``, its 95 % interval ``95% low`` / ``95% high``.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Iterable, Sequence
from typing import Any

import typer

from epid.cli.style import header as _bold
from epid.units import fmt, fmt_error, fmt_interval, fmt_step, quantity_of, to_display

__all__ = ["CI_HIGH", "CI_LOW", "HEADERS", "STD_ERROR", "print_json", "print_table"]

STD_ERROR = "std. error"
CI_LOW = "95% low"
CI_HIGH = "95% high"
HEADERS = ("quantity", "value", "unit")


def _fmt(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return fmt(value)
    return str(value)


def print_table(
    rows: Iterable[Sequence[Any]],
    header: Sequence[str] = HEADERS,
    title: str | None = None,
    *,
    step: dict[str, float] | None = None,
) -> None:
    """A compact table. Each row is (label, value in SI, SI unit, *extra columns).

    Values are converted to the paper's engineering units (MPa, mm, ...; the unit of the
    label's quantity where it has its own, :func:`epid.units.to_display`). An extra column
    that holds a float is converted with the row's unit too (an interval, say). One
    precision per quantity (:mod:`epid.units`): 4 significant digits, a standard error 2,
    and a value with its 95 % interval at the precision that shows the interval's width.
    ``step``: SI unit -> the quantisation of the values in it (``{"m": one ADC count}``:
    a measured position to its count, :func:`epid.units.fmt_step`).
    """
    header = tuple(header)
    lo_col = header.index(CI_LOW) if CI_LOW in header else None
    hi_col = header.index(CI_HIGH) if CI_HIGH in header else None
    se_col = header.index(STD_ERROR) if STD_ERROR in header else None
    out_rows = []
    for row in rows:
        label, value, unit, *extra = row
        quantity = quantity_of(str(label))
        numeric = isinstance(value, float | int) and not isinstance(value, bool)
        if numeric:
            shown, disp = to_display(float(value), unit, quantity)
            cells = [str(label), _fmt(shown), disp]
            if step and unit in step and math.isfinite(shown):
                cells[1] = fmt_step(shown, to_display(step[unit], unit, quantity)[0])
        else:
            cells = [str(label), _fmt(value), unit]
        for i, x in enumerate(extra, start=3):
            if isinstance(x, float) and not isinstance(x, bool):
                x = to_display(x, unit, quantity)[0]
                cells.append(fmt_error(x) if i == se_col and math.isfinite(x) else _fmt(x))
            else:
                cells.append(_fmt(x))
        if numeric and lo_col is not None and hi_col is not None and hi_col < len(row):
            lo, hi = row[lo_col], row[hi_col]
            if isinstance(lo, float | int) and isinstance(hi, float | int):
                v, lo_d, hi_d = (to_display(float(x), unit, quantity)[0] for x in (value, lo, hi))
                cells[1], cells[lo_col], cells[hi_col] = fmt_interval(v, lo_d, hi_d)
        out_rows.append(cells)
    print_cells(out_rows, header, title, rule=True)


def print_cells(
    rows: Sequence[Sequence[str]],
    header: Sequence[str],
    title: str | None = None,
    *,
    rule: bool = False,
) -> None:
    """Rows of text cells in left-aligned columns under ``header`` (a ``---`` rule below it
    with ``rule``); the title and the header in bold on a terminal."""
    rows = [list(r) for r in rows]
    ncol = max([len(header)] + [len(r) for r in rows])
    head = list(header) + [""] * (ncol - len(header))
    widths = [max([len(head[i])] + [_width(r[i]) for r in rows if i < len(r)])
              for i in range(ncol)]  # fmt: skip
    if title:
        typer.echo(_bold(title))
    typer.echo(_bold(_line(head, widths)))
    if rule:
        typer.echo("  ".join("-" * w for w in widths))
    for r in rows:
        typer.echo(_line(r + [""] * (ncol - len(r)), widths))


_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _width(cell: str) -> int:
    """The characters ``cell`` takes on the screen: a coloured verdict's escape codes take
    none (they made the column 9-13 characters too wide on a terminal)."""
    return len(_ANSI.sub("", cell))


def _line(cells: Sequence[str], widths: Sequence[int]) -> str:
    return "  ".join(c + " " * (w - _width(c)) for c, w in zip(cells, widths, strict=True)).rstrip()


def _clean(obj: Any) -> Any:
    """Make an object JSON-safe: non-finite floats become null, tuples become lists."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalar
        return _clean(obj.item())
    if hasattr(obj, "tolist"):  # numpy array
        return _clean(obj.tolist())
    return obj


# what the running command chose, set by epid.cli.common.open_project and reset by its
# @command wrapper: --json carries the project used as "project"
RUN: dict[str, Any] = {}


def print_json(data: dict[str, Any], units: dict[str, str] | None = None) -> None:
    """One JSON object on stdout; ``units`` names the SI unit of every numeric key.

    The project the command used is added as ``"project"`` (``{"path", "found_by"}``).
    """
    payload = dict(data)
    if "project" in RUN and "project" not in payload:
        payload["project"] = RUN["project"].to_dict()
    if units is not None:
        payload["units"] = units
    sys.stdout.write(json.dumps(_clean(payload), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()
