"""The options every command shares, declared once: ``--project``, ``--json``, ``--force``,
``--save``, ``--plot`` (the column options of a log are in :mod:`epid.cli.logopts`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["ForceOpt", "JsonOpt", "KeepGainsOpt", "PlotOpt", "ProjectOpt", "SaveOpt"]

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
