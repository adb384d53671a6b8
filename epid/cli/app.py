"""The Typer app, built explicitly from the command modules.

Each ``cmd_<topic>`` module holds its commands on a Typer of its own (``commands``); this
module adds them to the app, in the order of the tool chain (the order of ``epid --help``).
Importing a command module has no effect on the app, and no command module imports this
one. Keep imports at the top of those modules light: numpy, scipy, pandas and matplotlib
are imported inside the command functions so that ``epid --help`` starts fast.
"""

from __future__ import annotations

from typing import Annotated

import typer

from epid import __version__
from epid.cli import (
    cmd_demo,
    cmd_export,
    cmd_friction,
    cmd_identify,
    cmd_params,
    cmd_simulate,
    cmd_tune,
)
from epid.cli.group import EpidGroup
from epid.cli.style import set_verbosity

__all__ = ["COMMAND_MODULES", "app"]

app = typer.Typer(
    name="epid",
    cls=EpidGroup,
    no_args_is_help=True,
    add_completion=True,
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
    quiet: Annotated[
        bool,
        typer.Option(
            "-q", "--quiet", help="Only results and errors: no notes, progress or warnings."
        ),
    ] = False,
    verbose: Annotated[
        bool, typer.Option("-v", "--verbose", help="Also say what was read and from where.")
    ] = False,
) -> None:
    """Identify, tune, simulate and export a pneumatic drive with two E/P valves."""
    set_verbosity(-1 if quiet else (1 if verbose else 0))


# in the order of the tool chain: the demo, the project, the simulator, identification,
# tuning, export
COMMAND_MODULES = (
    cmd_demo,  # demo, run
    cmd_params,
    cmd_simulate,
    cmd_identify,  # fit-step, calibrate, hysteresis
    cmd_friction,  # breakaway, friction
    cmd_tune,
    cmd_export,  # export-c
)
for _module in COMMAND_MODULES:
    # the module's commands and groups join the app itself (typer's add_typer without a
    # name does this only from typer 0.15 on; pyproject allows 0.12)
    app.registered_commands.extend(_module.commands.registered_commands)
    app.registered_groups.extend(_module.commands.registered_groups)
