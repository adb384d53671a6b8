"""Rendering results: tables in the paper's engineering units, and one JSON object in SI.

Every table uses one vocabulary for its headers (:data:`HEADERS`): a value's standard error
is ``std. error``, its 95 % interval ``95% low`` / ``95% high``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Sequence
from typing import Any

import typer

from epid.cli.style import header as _bold
from epid.units import to_display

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
        if not math.isfinite(value):
            return str(value)
        a = abs(value)
        if a != 0 and (a < 1e-3 or a >= 1e6):
            return f"{value:.4g}"
        return f"{value:.4g}" if a < 1 else f"{value:.5g}"
    return str(value)


def print_table(
    rows: Iterable[Sequence[Any]],
    header: Sequence[str] = HEADERS,
    title: str | None = None,
) -> None:
    """A compact table. Each row is (label, value in SI, SI unit, *extra columns).

    Values are converted to the paper's engineering units (MPa, mm, ...). An extra
    column that holds a float is converted with the row's unit too (an interval, say).
    """
    out_rows = []
    for row in rows:
        label, value, unit, *extra = row
        if isinstance(value, float | int) and not isinstance(value, bool):
            shown, disp = to_display(float(value), unit)
            cells = [str(label), _fmt(shown), disp]
        else:
            cells = [str(label), _fmt(value), unit]
        for x in extra:
            if isinstance(x, float) and not isinstance(x, bool):
                cells.append(_fmt(to_display(x, unit)[0]))
            else:
                cells.append(_fmt(x))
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
    widths = [max([len(head[i])] + [len(r[i]) for r in rows if i < len(r)]) for i in range(ncol)]
    if title:
        typer.echo(_bold(title))
    typer.echo(_bold(_line(head, widths)))
    if rule:
        typer.echo("  ".join("-" * w for w in widths))
    for r in rows:
        typer.echo(_line(r + [""] * (ncol - len(r)), widths))


def _line(cells: Sequence[str], widths: Sequence[int]) -> str:
    return "  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True)).rstrip()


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
