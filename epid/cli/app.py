"""The Typer app and the registration of every command.

Each command lives in its own module, which adds itself to ``app`` when imported.
Keep imports at the top of those modules light: numpy, scipy, pandas and matplotlib are
imported inside the command functions so that ``epid --help`` starts fast.
"""

from __future__ import annotations

import importlib
from typing import Annotated

import typer

from epid import __version__

app = typer.Typer(
    name="epid",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
    rich_markup_mode=None,
    help=(
        "Identify, tune, simulate and export a pneumatic positioning drive whose two "
        "cylinder chambers are fed by electronic pressure (E/P) valves.\n\n"
        "Start with 'epid demo', which runs the whole chain on the shipped logs."
    ),
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"epid {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Show the version."),
    ] = False,
) -> None:
    """Identify, tune, simulate and export a pneumatic drive with two E/P valves."""


# Command modules register themselves on import, in the order of the tool chain (the order
# of `epid --help`): the demo, the project, the simulator, identification, tuning, export.
COMMAND_MODULES = (
    "cmd_demo",  # demo, run
    "cmd_params",
    "cmd_simulate",
    "cmd_identify",  # fit-step, calibrate, hysteresis
    "cmd_friction",  # breakaway, friction
    "cmd_tune",
    "cmd_export",  # export-c
)
for _name in COMMAND_MODULES:
    importlib.import_module(f"epid.cli.{_name}")
