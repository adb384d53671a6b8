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
        help="Project file (TOML); it must exist. Default: $EPID_PROJECT, else ./epid.toml, "
        "else the nearest epid.toml in a parent folder, else the paper's values.",
    ),
]
KeepGainsOpt = Annotated[
    bool,
    typer.Option(
        "--keep-gains",
        help="Use the saved controller gains even when they were tuned for other values "
        "(default: retune them, and say so).",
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


# what the running command chose (reset by @command): --json carries it
_RUN: dict[str, Any] = {}


def use_project(option: Path | None) -> tuple[Any, Any]:
    """The project by the one lookup rule (:func:`epid.projectfile.find_project`).

    Says on stderr which file it is (``project: ./epid.toml``, or ``project: none, the
    paper's defaults``), and :func:`print_json` adds it as ``"project"``. Returns
    ``(Project, ProjectChoice)``; ``choice.save_path`` is where ``--save`` writes.
    """
    from epid.projectfile import open_project

    proj, choice = open_project(option)
    _RUN["project"] = choice
    typer.echo(choice.label(), err=True)
    return proj, choice


def save_result(
    proj: Any, choice: Any, updates: dict, source: str, *, command: str, run: Any = None
) -> Path:
    """``--save``: the updates (with the record of what ``run`` read) into the project in use."""
    from epid.params import save_project
    from epid.workflow import apply_updates

    read = run.info.get("read") if run is not None else None
    new = apply_updates(proj, updates, source, command=command, read=read)
    return save_project(new, choice.save_path)


def report_reads(proj: Any, run: Any, written: Iterable[str] = ()) -> None:
    """Say on stderr what ``run`` took from the project, and from where."""
    from epid.provenance import took_lines

    for line in took_lines(proj, run.info.get("read", {}), written):
        note(line)


def fit_gains(proj: Any, loaded: bool, keep_gains: bool, command: str) -> Any:
    """The project with controller gains that fit it (:func:`epid.provenance.gains_for`):
    stale or default gains on another plant are retuned (a line says which values changed),
    or kept with a warning under ``--keep-gains``."""
    from epid.provenance import gains_for

    new, notes, warns = gains_for(proj, loaded, keep_gains=keep_gains, command=command)
    for line in notes:
        note(line)
    for line in warns:
        warnings.warn(line, EpidWarning, stacklevel=2)
    return new


def note(message: str) -> None:
    """A line on stderr about what the command did besides its result."""
    typer.echo(f"epid: {message}", err=True)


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
        _RUN.clear()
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
    if "project" in _RUN and "project" not in payload:
        payload["project"] = _RUN["project"].to_dict()
    if units is not None:
        payload["units"] = units
    sys.stdout.write(json.dumps(_clean(payload), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()
