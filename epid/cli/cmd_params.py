"""``epid params``: show the project's parameters, or write a complete project file."""

from __future__ import annotations

from typing import Annotated

import typer

from epid.cli.common import check_writable, command, open_project, print_json
from epid.cli.options import ForceOpt, JsonOpt, ProjectOpt
from epid.units import to_display

__all__ = ["commands"]

commands = typer.Typer()


@commands.command("params")
@command
def params_cmd(
    project: ProjectOpt = None,
    init: Annotated[
        bool, typer.Option("--init", help="Write a complete project file with every key.")
    ] = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Show every parameter with its value, unit and source (or --init a project file).

    Example: epid params --init --project rig.toml
    """
    from epid.params import DEFAULT_PROJECT, load_project, save_project

    if init:
        path = project or DEFAULT_PROJECT
        check_writable(path, force)
        proj = load_project(None) if project is None or not path.exists() else load_project(path)
        save_project(proj, path)
        if json_out:
            print_json({"file": str(path), "written": True}, {})
        else:
            typer.echo(f"wrote {path} (every key, values in SI units; edit it, then 'epid params')")
        return
    proj, _ = open_project(project, must_exist=True)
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
        print_json(data, units)
        return
    table = []
    for sec, key, value, unit, _doc, src in rows:
        shown, disp = to_display(value, unit)
        table.append((f"{sec}.{key}", f"{shown:.6g}", disp, src))
    widths = [max(len(r[i]) for r in table) for i in range(3)]
    typer.echo(
        f"{'parameter'.ljust(widths[0])}  {'value'.rjust(widths[1])}  "
        f"{'unit'.ljust(widths[2])}  source"
    )
    for name, val, unit, src in table:
        typer.echo(
            f"{name.ljust(widths[0])}  {val.rjust(widths[1])}  {unit.ljust(widths[2])}  {src}"
        )
