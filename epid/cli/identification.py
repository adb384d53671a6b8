"""The one path every identification command takes: project, log, fit, plot, save, render.

An identification command (fit-step, calibrate, hysteresis, breakaway, friction) declares
only what differs: its own options (the parameters of its body after ``ctx``), which named
column options it offers (``columns=``), and what it does with the log (its body returns an
:class:`Outcome`). :func:`identification` adds the rest, the same for every command:

1. the options every command on a log has: the LOG argument, ``--col``, ``--unit``,
   ``--project``, ``--json``, ``--plot``, ``--save``, ``--force``;
2. the project, loaded in one place (:func:`epid.cli.common.open_project`);
3. every output checked before any work: the figure (format, overwrite, folder) and the
   project file ``--save`` writes (its folder must take a file);
4. the body: it reads and fits the log, with ``ctx.columns(...)`` as the one place where
   the named column options, ``--col`` and ``--unit`` are combined;
5. ``--plot``, ``--save`` (the :class:`Outcome`'s updates, recorded with their source),
   then JSON or the tables, then the ``saved ...`` and ``wrote ...`` notes.

Adding an option to a command is adding a parameter to its body::

    @identification(commands, "fit-step", columns=("time_col", "input_col", ...))
    def fit_step(ctx: Fit, no_dead_time: NoDeadTimeOpt = False) -> Outcome:
        run = fit_step_file(ctx.log, ctx.project, **ctx.columns(), dead_time=not no_dead_time)
        return Outcome(run, payload=..., units=..., render=..., plot=..., updates=...)
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import typer

from epid.cli.common import (
    check_plot,
    check_save,
    command,
    open_project,
    print_json,
    report_reads,
)
from epid.cli.logopts import COLUMN_OPTIONS, ColOpt, LogArg, UnitOpt
from epid.cli.options import ForceOpt, JsonOpt, PlotOpt, ProjectOpt, SaveOpt
from epid.cli.style import detail, note

if TYPE_CHECKING:
    from epid.params import Project

__all__ = ["Fit", "Outcome", "identification"]

Updates = dict[str, dict[str, float]]


# NamedTuple, not a dataclass: it is built when the CLI is imported, and a frozen dataclass
# costs 1-2 ms each there (``epid --help``), a NamedTuple a tenth of that.
class Fit(NamedTuple):
    """What the shared path hands an identification body: the log, the project, the
    column options as given, and the output flags (``save``: --save was given; ``force``:
    --force was given, which a body may take as leave to save a result it doubts)."""

    log: Path
    project: Project
    project_path: Path
    save: bool
    json: bool
    column_options: dict[str, str | None]
    col: list[str] | None = None
    unit: list[str] | None = None
    force: bool = False

    def columns(
        self, input_role: str = "u", output_role: str = "p", free_units: Sequence[str] = ()
    ) -> dict[str, dict]:
        """``read_log``'s ``columns`` and ``units`` from every column option given.

        The one place where the named options (``--input-col``, ...), ``--col`` and
        ``--unit`` are combined (:func:`epid.cli.logopts.column_map`).
        """
        from epid.cli.logopts import column_map

        return column_map(
            input_role=input_role,
            output_role=output_role,
            col=self.col,
            unit=self.unit,
            free_units=free_units,
            **self.column_options,
        )


class Outcome(NamedTuple):
    """What an identification body returns to the shared path.

    Parameters
    ----------
    payload, units
        The ``--json`` object (SI) and its units map.
    render
        Prints the human tables.
    plot
        Draws the figure to a path (``--plot``); None when the command has none.
    updates
        The project values ``--save`` writes, ``{section: {key: SI value}}``; called only
        under ``--save``, so it may refuse (a log that cannot give them).
    source
        The ``[sources]`` text of the saved values (default ``epid NAME LOG``).
    columns
        The log's columns used, role -> column name (shown under ``-v``).
    saved_note
        Appended to the ``saved ...`` line (what the saved values now mean).
    run
        The :class:`epid.workflow.Run`: what it read from the project (``read``)
        is said on stderr and recorded with the saved values (:mod:`epid.provenance`).
    writes
        The ``"section"`` or ``"section.key"`` names the command's result is (left out of
        what it says it took from the project).
    """

    payload: dict[str, Any]
    units: dict[str, str]
    render: Callable[[], None]
    plot: Callable[[Path], Any] | None = None
    updates: Callable[[], Updates] | None = None
    source: str | None = None
    saved_note: str = ""
    columns: dict[str, str] | None = None
    run: Any = None
    writes: tuple[str, ...] = ()


_P = inspect.Parameter


def _param(name: str, annotation: Any, default: Any = None) -> inspect.Parameter:
    return _P(name, _P.KEYWORD_ONLY, annotation=annotation, default=default)


_COMMON = (
    _param("col", ColOpt),
    _param("unit", UnitOpt),
    _param("project", ProjectOpt),
    _param("json_out", JsonOpt, False),
    _param("plot", PlotOpt),
    _param("save", SaveOpt, False),
    _param("force", ForceOpt, False),
)


def identification(
    app: typer.Typer,
    name: str,
    *,
    columns: Sequence[str] = (),
    short_help: str | None = None,
) -> Callable[[Callable[..., Outcome]], Callable[..., None]]:
    """Register ``body(ctx: Fit, **own options) -> Outcome`` as the command ``name``.

    ``columns``: the named column options it offers (keys of
    :data:`epid.cli.logopts.COLUMN_OPTIONS`). The command's help is the body's docstring.
    """
    unknown = set(columns) - set(COLUMN_OPTIONS)
    if unknown:
        raise ValueError(f"unknown column options: {sorted(unknown)}")

    def deco(body: Callable[..., Outcome]) -> Callable[..., None]:
        own = list(inspect.signature(body, eval_str=True).parameters.values())[1:]
        params = [
            _P("log", _P.POSITIONAL_OR_KEYWORD, annotation=LogArg),
            *(p.replace(kind=_P.KEYWORD_ONLY) for p in own),
            *(_param(c, COLUMN_OPTIONS[c]) for c in columns),
            *_COMMON,
        ]

        def run(log: Path, **kw: Any) -> None:
            common = {p.name: kw.pop(p.name) for p in _COMMON}
            col_opts = {c: kw.pop(c) for c in columns}
            _run(name, body, log, kw, col_opts, **common)

        run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
        run.__annotations__ = {p.name: p.annotation for p in params}
        run.__doc__ = body.__doc__
        run.__name__ = run.__qualname__ = f"{body.__name__}_cmd"
        run.__module__ = body.__module__
        app.command(name, short_help=short_help)(command(run))
        return run

    return deco


def _run(
    name: str,
    body: Callable[..., Outcome],
    log: Path,
    own: dict[str, Any],
    column_options: dict[str, str | None],
    *,
    col: list[str] | None,
    unit: list[str] | None,
    project: Path | None,
    json_out: bool,
    plot: Path | None,
    save: bool,
    force: bool,
) -> None:
    proj, path = open_project(project)
    check_plot(plot, force)
    if save:
        check_save(path, force)
    ctx = Fit(log, proj, path, save, json_out, column_options, col, unit, force)
    out = body(ctx, **own)
    if out.run is not None:
        report_reads(proj, out.run, out.writes)
    if out.columns:
        detail(f"{log}: " + ", ".join(f"{role} = column {c}" for role, c in out.columns.items()))
    if plot is not None and out.plot is not None:
        out.plot(plot)
    saved = None
    if save and out.updates is not None:
        from epid.projectfile import save_project
        from epid.workflow import apply_updates

        updates = out.updates()
        source = out.source or f"epid {name} {log}"
        read = out.run.read if out.run is not None else None
        save_project(apply_updates(proj, updates, source, command=name, read=read), path,
                     force=force)  # fmt: skip
        saved = "; ".join(f"[{sec}] {', '.join(vals)}" for sec, vals in updates.items())
    if json_out:
        print_json(out.payload, out.units)
        return
    out.render()
    if saved is not None:
        note(f"saved {saved} to {path}{out.saved_note}")
    if plot is not None and out.plot is not None:
        note(f"wrote {plot}")
