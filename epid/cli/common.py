"""What every command shares: options, error handling, tables and JSON.

The CLI is thin: a command parses its options, calls the numerical core or the I/O edge,
and renders the result with :func:`print_table` or :func:`print_json`. Only
:class:`epid.errors.EpidError` is caught (one line on stderr, exit code 1 or 2), so a bug
still shows its traceback.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from epid.errors import EpidError, EpidWarning, UsageError
from epid.units import to_display

ProjectOpt = Annotated[
    Path | None,
    typer.Option(
        "--project",
        help="Project file (TOML). Default: ./epid.toml, or the paper's values if absent.",
        dir_okay=False,
    ),
]
JsonOpt = Annotated[
    bool, typer.Option("--json", help="Print one JSON object in SI units, with a 'units' map.")
]
ForceOpt = Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")]
SaveOpt = Annotated[bool, typer.Option("--save", help="Write the result into the project file.")]
PlotOpt = Annotated[
    Path | None, typer.Option("--plot", help="Write a PNG figure to this path.", dir_okay=False)
]


def err(message: str) -> None:
    """One line on stderr, prefixed so it is recognisable in scripts."""
    typer.echo(f"epid: error: {message}", err=True)


def warn(message: str) -> None:
    typer.echo(f"epid: warning: {message}", err=True)


def command(func: Callable) -> Callable:
    """Wrap a command: EpidError becomes one line on stderr and its exit code.

    Warnings are recorded while the command runs and printed once it is done, each once,
    as ``epid: warning: ...`` lines. A warning that epid did not raise (numpy, pandas)
    gets its category and origin appended. They are printed after the recording context
    has closed: printing inside it would record them again, without end.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        caught: list[warnings.WarningMessage] = []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", EpidWarning)
                try:
                    return func(*args, **kwargs)
                except EpidError as exc:
                    err(str(exc))
                    raise typer.Exit(exc.exit_code) from None
        finally:
            for line in warning_lines(caught):
                warn(line)

    return wrapper


def warning_lines(caught: Iterable[warnings.WarningMessage]) -> list[str]:
    """One line per distinct warning; a foreign one names its category and module."""
    lines = []
    for w in caught:
        text = (str(w.message).strip().splitlines() or [""])[0]
        if not issubclass(w.category, EpidWarning):
            origin = Path(w.filename).stem if w.filename else "?"
            text = f"{text} ({w.category.__name__} in {origin}; please report it if it persists)"
        lines.append(text)
    return list(dict.fromkeys(lines))


def check_writable(path: Path, force: bool) -> None:
    """Refuse to overwrite a user's file unless ``--force`` was given."""
    if path.exists() and not force:
        raise UsageError(f"{path} exists; pass --force to overwrite it")
    if path.parent and not path.parent.exists():
        raise UsageError(f"{path}: folder {path.parent} does not exist")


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
    header: Sequence[str] = ("quantity", "value", "unit"),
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
    ncol = max([len(header)] + [len(r) for r in out_rows])
    head = list(header) + [""] * (ncol - len(header))
    widths = [
        max([len(head[i])] + [len(r[i]) for r in out_rows if i < len(r)]) for i in range(ncol)
    ]
    if title:
        typer.echo(title)
    typer.echo("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip())
    typer.echo("  ".join("-" * w for w in widths))
    for r in out_rows:
        r = r + [""] * (ncol - len(r))
        typer.echo("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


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


def print_json(data: dict[str, Any], units: dict[str, str] | None = None) -> None:
    """One JSON object on stdout; ``units`` names the SI unit of every numeric key."""
    payload = dict(data)
    if units is not None:
        payload["units"] = units
    sys.stdout.write(json.dumps(_clean(payload), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()
