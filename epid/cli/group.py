"""The command groups of ``epid``: every error is one line, and under ``--json`` also JSON.

:class:`EpidGroup` is the Typer group class of the app and of ``epid simulate``. It runs
click in non-standalone mode and reports every error the same way, whatever raised it
(a parse error of click, a range check of :mod:`epid.cli.bounds`, an
:class:`epid.errors.EpidError` from a command body, Ctrl-C):

- stderr: ``epid: error: <message>``, one line;
- stdout, when ``--json`` was given: exactly one object ``{"error": ..., "exit_code": ...}``;
- exit code: 2 for usage errors, 1 for data and fit errors, 130 for Ctrl-C.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

import typer
from typer.core import TyperGroup

from epid.cli.coerce import install

try:  # typer >= 0.20 carries its own click
    from typer._click import exceptions as click_exceptions
except ImportError:  # pragma: no cover - typer on click
    from click import exceptions as click_exceptions  # type: ignore[no-redef]

__all__ = ["CommandFailed", "EpidGroup", "ExperimentGroup", "report_error"]

ClickException = click_exceptions.ClickException
UsageError = click_exceptions.UsageError


class CommandFailed(ClickException):
    """An :class:`epid.errors.EpidError` from a command body, carried to :class:`EpidGroup`."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def _json_wanted(group: Any, args: Sequence[str]) -> bool:
    """Whether ``--json`` is among the options as click reads ``args``: through the
    sub-commands named, skipping the values of options that take one (``--col --json``,
    ``--period --``), up to a ``--`` that ends the options."""
    cmd, rest = group, list(args)
    while rest:
        tok = rest.pop(0)
        if tok == "--":
            return False
        if tok == "--json":
            return True
        if tok.startswith("-"):
            opt = next((p for p in getattr(cmd, "params", ()) if tok in p.opts), None)
            if opt is not None and not getattr(opt, "is_flag", False):
                del rest[: max(opt.nargs, 1)]
        elif tok in (getattr(cmd, "commands", None) or {}):
            cmd = cmd.commands[tok]
    return False


def report_error(message: str, exit_code: int, json_out: bool) -> None:
    """One line on stderr; with ``json_out`` also one JSON object on stdout."""
    from epid.cli.style import error_line

    line = " ".join(message.split())  # one line, whatever the message held
    if json_out:
        sys.stdout.write(json.dumps({"error": line, "exit_code": exit_code}) + "\n")
        sys.stdout.flush()
    sys.stderr.write(error_line(line) + "\n")
    sys.stderr.flush()


def _message(exc: ClickException) -> str:
    text = exc.format_message()
    ctx = getattr(exc, "ctx", None)
    if isinstance(exc, UsageError) and ctx is not None:
        path = ctx.command_path
        text = f"{path.partition(' ')[2] or path}: {text} (see '{path} --help')"
    return text


class EpidGroup(TyperGroup):
    """A Typer group whose errors are one line (and JSON under ``--json``); see the module."""

    noun = "command"

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        install(self, ctx)  # the group's own options (epid.cli.coerce)
        return super().parse_args(ctx, args)

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        try:
            name, cmd, rest = super().resolve_command(ctx, args)
        except UsageError:
            name = args[0] if args else ""
            if name and not name.startswith("-") and self.get_command(ctx, name) is None:
                known = ", ".join(self.list_commands(ctx))
                raise UsageError(
                    f"unknown {self.noun} '{name}'; choose one of: {known}", ctx=ctx
                ) from None
            raise
        install(cmd, ctx)  # its plain option values coerced without pydantic (epid.cli.coerce)
        return name, cmd, rest

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        args = list(sys.argv[1:] if args is None else args)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
        except ClickException as exc:
            if type(exc).__name__ == "NoArgsIsHelpError":  # click >= 8.2: the help, as is
                exc.show()
            else:
                report_error(_message(exc), exc.exit_code, _json_wanted(self, args))
            code = exc.exit_code
        except typer.Abort:
            report_error("aborted", 1, _json_wanted(self, args))
            code = 1
        if standalone_mode:
            sys.exit(code)
        return code


class ExperimentGroup(EpidGroup):
    """``epid simulate``: an unknown sub-command is an unknown experiment."""

    noun = "experiment"
