"""The options every command shares, declared once: ``--project``, ``--json``, ``--force``,
``--save``, ``--plot`` (the column options of a log are in :mod:`epid.cli.logopts`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["ForceOpt", "JsonOpt", "PlotOpt", "ProjectOpt", "SaveOpt"]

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
    Path | None,
    typer.Option(
        "--plot",
        help="Write the figure to this path (PNG, or .pdf, .svg, ...: by its suffix).",
        dir_okay=False,
    ),
]


def loaded_option(help: str) -> object:
    """``--loaded`` (the load block on), with what it means for this command."""
    return Annotated[bool, typer.Option("--loaded", help=help)]
