"""``epid params``: show the project's parameters, check them, or write a new project file."""

from __future__ import annotations

from typing import Annotated

import typer

from epid.cli.common import check_writable, command, open_project, print_json
from epid.cli.options import ForceOpt, JsonOpt, ProjectOpt
from epid.units import fmt, to_display

__all__ = ["commands"]

commands = typer.Typer()


@commands.command("params")
@command
def params_cmd(
    project: ProjectOpt = None,
    init: Annotated[
        bool,
        typer.Option(
            "--init", help="Write a new project file with every key and the paper's values."
        ),
    ] = False,
    check: Annotated[
        bool,
        typer.Option(
            "--check",
            help="List the values identified or tuned from inputs that changed since "
            "(exit 1 if there are any).",
        ),
    ] = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Show every parameter with its value, unit and source (or --init a project file).

    A value's source is the command that identified it (from [sources]), 'set in FILE'
    for a value the file holds without one, or 'default: ...' for a value the file does
    not hold. --init writes the paper's values for every key into --project (default
    ./epid.toml), whatever project is in use; --check lists what is stale: a value saved by
    a command from project values that have changed since (breakaway saved before
    hysteresis changed the valve curve), and controller gains tuned for another plant.

    Example: epid params --init --project rig.toml
    """
    if init:
        _init(project, force, json_out)
        return
    proj, _ = open_project(project)
    if check:
        _check(proj, json_out)
        return
    rows = proj.rows()
    if json_out:
        data: dict = {}
        units: dict = {}
        sources: dict = {}
        for sec, key, value, unit, _doc, src in rows:
            data.setdefault(sec, {})[key] = value
            units[f"{sec}.{key}"] = unit
            sources[f"{sec}.{key}"] = src
        data["sources"] = sources
        if proj.columns or proj.column_units:
            data["columns"] = {**proj.columns, "units": dict(proj.column_units)}
        print_json(data, units)
        return
    table = []
    for sec, key, value, unit, _doc, src in rows:
        shown, disp = to_display(value, unit, key)
        table.append((f"{sec}.{key}", fmt(shown), disp, src))
    widths = [max(len(r[i]) for r in table) for i in range(3)]
    typer.echo(
        f"{'parameter'.ljust(widths[0])}  {'value'.rjust(widths[1])}  "
        f"{'unit'.ljust(widths[2])}  source"
    )
    for name, val, unit, src in table:
        typer.echo(
            f"{name.ljust(widths[0])}  {val.rjust(widths[1])}  {unit.ljust(widths[2])}  {src}"
        )
    if proj.columns or proj.column_units:
        cols = ", ".join(f"{r} = {c!r}" for r, c in proj.columns.items())
        units_ = ", ".join(f"{r} = {u}" for r, u in proj.column_units.items())
        typer.echo(f"columns: {cols or 'none'}; units: {units_ or 'none'}")


def _init(project, force: bool, json_out: bool) -> None:  # noqa: ANN001 (a Path or None)
    from epid.params import Project
    from epid.projectfile import DEFAULT_PROJECT, dumps_project, write_project_text
    from epid.provenance import format_record
    from epid.tuning.gains import GAINS, tune_inputs

    path = project or DEFAULT_PROJECT
    check_writable(path, force)
    if path.is_dir():
        from epid.errors import UsageError

        raise UsageError(f"{path} is a folder; give a .toml file name")
    # the paper's values, whatever project is in use; the controller sections carry the
    # record of the values they were tuned from, so they count as stale on another plant
    paper = Project()
    records = {}
    for loaded in (False, True):
        section = "controller.loaded" if loaded else "controller.unloaded"
        ctl = paper.controller(loaded)
        gains = {k: getattr(ctl, k) for k in GAINS}
        records[f"{section}@tune"] = format_record(gains, tune_inputs(paper, loaded))
    write_project_text(path, dumps_project(paper.with_sources(records)), force=force)
    if json_out:
        print_json({"file": str(path), "written": True}, {})
        return
    typer.echo(f"wrote {path} (every key, the paper's values in SI units; edit it, then "
               "'epid params')")  # fmt: skip


def _check(proj, json_out: bool) -> None:  # noqa: ANN001 (a Project)
    from epid.provenance import stale_values
    from epid.tuning.gains import check_gains

    # the controller's records are the gains' check below (which also knows the paper's
    # default gains and the --loaded of the command): one line per stale section
    stale = [s.text() for s in stale_values(proj) if not s.section.startswith("controller.")]
    for loaded in (False, True):
        g = check_gains(proj, loaded)
        if g.stale:
            origin = "the paper's gains" if g.status == "paper-stale" else "tuned"
            stale.append(
                f"[{g.section}] K_R, T_1, T_D: {origin} for other values ({g.what()}); "
                f"run epid tune{' --loaded' if loaded else ''} --save"
            )
    if json_out:
        print_json({"stale": stale, "ok": not stale}, {})
    elif stale:
        typer.echo(f"{len(stale)} stale:")
        for line in stale:
            typer.echo(f"- {line}")
    else:
        typer.echo("no stale values: everything saved was computed from the current values")
    if stale:
        raise typer.Exit(1)
