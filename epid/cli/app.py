"""The Typer app, built explicitly from the command modules.

Each ``cmd_<topic>`` module holds its commands on a Typer of its own (``commands``);
:func:`make_app` adds them to the app, in the order of the tool chain (the order of
``epid --help``). Importing a command module has no effect on the app, and no command
module imports this one. Keep imports at the top of those modules light: numpy, scipy,
pandas and matplotlib are imported inside the command functions so that ``epid --help``
starts fast.

``app`` (every command) is built on first use. The command line (:func:`epid.cli.main`)
runs :func:`app_for` its arguments: for a known command only its module is imported and
only its commands are built (:data:`COMMANDS` names them), which saves 0.018 s of CPU at
every start (importing the six other modules and building their 150 options; issue 11's
speed target); ``--help``, completion, an unknown command or none get the whole app.
tests/test_cli_app.py holds :data:`COMMANDS` to what the modules register, and each
command's help and behaviour the same either way.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from importlib import import_module
from typing import Annotated, Any

import typer

from epid import __version__
from epid.cli.group import EpidGroup
from epid.cli.style import set_no_color, set_verbosity

__all__ = ["COMMANDS", "COMMAND_MODULES", "app", "app_for", "make_app"]  # noqa: F822 (see __getattr__)

#: The command modules, in the order of the tool chain (the demo, the project, the
#: simulator, identification, tuning, comparing controllers, export), and the commands or
#: groups each holds.
COMMANDS: dict[str, tuple[str, ...]] = {
    "cmd_demo": ("demo", "run"),
    "cmd_params": ("params",),
    "cmd_simulate": ("simulate",),
    "cmd_identify": ("fit-step", "calibrate", "hysteresis"),
    "cmd_friction": ("breakaway", "friction"),
    "cmd_tune": ("tune",),
    "cmd_compare": ("compare",),
    "cmd_export": ("export-c",),
}
_MODULE_OF = {name: module for module, names in COMMANDS.items() for name in names}


def make_app(modules: Sequence[str] = tuple(COMMANDS)) -> typer.Typer:
    """The app with the commands of ``modules`` (keys of :data:`COMMANDS`), in the order
    of :data:`COMMANDS`."""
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
    app.callback()(_root)
    for name in COMMANDS:
        if name in modules:
            module = import_module(f"epid.cli.{name}")
            # the module's commands and groups join the app itself (typer's add_typer
            # without a name does this only from typer 0.15 on; pyproject allows 0.12)
            app.registered_commands.extend(module.commands.registered_commands)
            app.registered_groups.extend(module.commands.registered_groups)
    return app


def app_for(args: Sequence[str]) -> typer.Typer:
    """The app to run ``epid ARGS`` with: only the module of the command named (the first
    argument that is not an option; the root's options take no value), else every one."""
    if any(k.startswith("_EPID_COMPLETE") for k in os.environ):
        return make_app()  # shell completion lists every command
    for arg in args:
        if arg in ("-h", "--help", "--install-completion", "--show-completion", "--"):
            break
        if not arg.startswith("-"):
            module = _MODULE_OF.get(arg)
            return make_app((module,)) if module else make_app()
    return make_app()


#: the shells typer writes completion for
COMPLETION_SHELLS = ("bash", "zsh", "fish", "powershell", "pwsh")


def completion_problem(args: Sequence[str]) -> str | None:
    """What stops ``--show-completion`` / ``--install-completion`` (None if nothing):
    typer writes the script for the shell it detects above epid and, where it finds
    none it knows (under a service, a sandbox, another shell), says only 'Shell  not
    supported.' and exits 1. The options take no shell name."""
    flag = next((a for a in args if a in ("--show-completion", "--install-completion")), None)
    if flag is None:
        return None
    try:
        import shellingham

        shell = str(shellingham.detect_shell()[0])
    except Exception:  # ShellDetectionFailure, or shellingham missing
        shell = ""
    if shell.lower() in COMPLETION_SHELLS:
        return None
    found = f"it runs under {shell}" if shell else "no shell was found above epid"
    shells = ", ".join(COMPLETION_SHELLS)
    return f"{flag}: completion is for {shells}; {found}: run it from one of them"


def _version(value: bool) -> None:
    if value:
        typer.echo(f"epid {__version__}")
        raise typer.Exit()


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
    no_color: Annotated[
        bool,
        typer.Option("--no-color", help="No colour, on a terminal too (as NO_COLOR=1 does)."),
    ] = False,
) -> None:
    """Identify, tune, simulate and export a pneumatic drive with two E/P valves."""
    set_verbosity(-1 if quiet else (1 if verbose else 0))
    set_no_color(no_color)


def __getattr__(name: str) -> Any:
    """``app`` and ``COMMAND_MODULES`` (every command module), built on first use."""
    if name == "app":
        globals()["app"] = make_app()
        return globals()["app"]
    if name == "COMMAND_MODULES":
        return tuple(import_module(f"epid.cli.{m}") for m in COMMANDS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
