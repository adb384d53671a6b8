"""The command groups of ``epid``: every error is one line, and under ``--json`` also JSON.

:class:`EpidGroup` is the Typer group class of the app and of ``epid simulate``. It runs
click in non-standalone mode and reports every error the same way, whatever raised it
(a parse error of click, a range check of :mod:`epid.cli.bounds`, an
:class:`epid.errors.EpidError` from a command body, Ctrl-C):

- stderr: ``epid: error: <message>``, one line;
- stdout, when ``--json`` was given: exactly one object ``{"error": ..., "exit_code": ...}``;
- exit code: 2 for usage errors, 1 for data and fit errors, 128 + the signal for an
  interruption: 130 for Ctrl-C (SIGINT), 143 for SIGTERM, 129 for SIGHUP.

Typing habits: a mistyped command or option gets the closest known name (difflib):
``no command 'fit-stpe'; did you mean 'fit-step'?``, ``tune: no option '--loded'; did you
mean '--loaded'?``; and the root's ``-q`` / ``-v`` are taken after the command too
(``epid tune -q``), and so is ``--no-color``: :func:`lift_root_flags` moves them before
it.

SIGTERM and SIGHUP are Ctrl-C (:class:`Terminated`, a KeyboardInterrupt): the command
unwinds, so its child processes are ended (:func:`epid.codegen.check.run`) and its
temporary folders removed; a second signal while it unwinds is ignored.

stdout that cannot be written (``> /dev/full``, a full disk) is one line on stderr and
exit code 1, not a traceback (:class:`_Stdout`); a closed stdout (``>&-``) is refused
before any work (exit 2: redirect it to /dev/null to discard the output). A broken pipe
(``| head``) ends quietly with exit code 1, as click does.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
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

__all__ = [
    "CommandFailed",
    "EpidGroup",
    "ExperimentGroup",
    "StdoutFailed",
    "Terminated",
    "closest",
    "lift_root_flags",
    "report_error",
]

ClickException = click_exceptions.ClickException
UsageError = click_exceptions.UsageError
NoSuchOption = click_exceptions.NoSuchOption

#: the root's flags that are also taken after the command (the names of their parameters)
ROOT_FLAGS = ("quiet", "verbose", "no_color")


class Misspelt(UsageError):
    """An unknown name with the closest known one: the line needs no pointer to the help."""


def _printable(text: str) -> str:
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def closest(name: str, known: Sequence[str]) -> str | None:
    """The known name closest to ``name`` (difflib's ratio at least 0.6), or None."""
    from difflib import get_close_matches  # only on an error

    found = get_close_matches(name, list(known), n=1)
    return found[0] if found else None


def _no_such_option(exc: Any) -> tuple[str, bool]:
    """``no option '--loded'; did you mean '--loaded'?``, and whether it has a guess."""
    cmd = getattr(exc.ctx, "command", None)
    known = [o for p in getattr(cmd, "params", ()) for o in (*p.opts, *p.secondary_opts)]
    guess = closest(exc.option_name, [o for o in known if o.startswith("--")]) or closest(
        exc.option_name, known
    )
    name = _printable(exc.option_name)
    if guess is None:
        return f"no option '{name}'", False
    return f"no option '{name}'; did you mean '{guess}'?", True


def lift_root_flags(group: Any, args: Sequence[str]) -> list[str]:
    """``args`` with the root's ``-q`` / ``-v`` (:data:`ROOT_FLAGS`) that follow the
    command moved before it, as click reads ``args``: through the sub-commands named,
    skipping the values of options that take one, up to a ``--``; a command's own option
    of the same name stays where it is."""
    flags = {o for p in group.params if p.name in ROOT_FLAGS for o in p.opts}
    cmd, rest, kept, lifted = group, list(args), [], []
    while rest:
        tok = rest.pop(0)
        if tok == "--":
            kept += [tok, *rest]
            break
        own = next((p for p in getattr(cmd, "params", ()) if tok in p.opts), None)
        if cmd is not group and tok in flags and own is None:
            lifted.append(tok)
            continue
        kept.append(tok)
        if tok.startswith("-"):
            if own is not None and not getattr(own, "is_flag", False):
                n = max(own.nargs, 1)
                kept += rest[:n]
                del rest[:n]
        elif tok in (getattr(cmd, "commands", None) or {}):
            cmd = cmd.commands[tok]
    return lifted + kept


class CommandFailed(ClickException):
    """An :class:`epid.errors.EpidError` from a command body, carried to :class:`EpidGroup`."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised as Ctrl-C is (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StdoutFailed(OSError):
    """A write to stdout failed (a full disk, ``/dev/full``, a broken pipe)."""


_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))
_received: list[int] = []


def _on_signal(signum: int, frame: Any) -> None:
    if _received:
        return  # already unwinding: let the cleanup finish
    _received.append(signum)
    procs = sys.modules.get("epid.procs")
    if procs is not None:  # the tools of other threads (the chain's checks) end too
        procs.cancel_all()
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


@contextlib.contextmanager
def _signals_as_interrupts() -> Any:
    """SIGTERM and SIGHUP raise :class:`Terminated`, SIGINT KeyboardInterrupt, while the
    command runs, each after ending every tool epid runs (:func:`epid.procs.cancel_all`:
    the tools have sessions of their own, so a terminal's Ctrl-C no longer reaches them);
    main thread only; the previous handlers are restored after."""
    _received.clear()
    procs = sys.modules.get("epid.procs")
    if procs is not None:
        procs.reset()
    try:
        old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, *_SIGNALS)}
    except ValueError:  # not the main thread: leave the signals alone
        old = {}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


class _StdoutRaw(io.RawIOBase):
    """fd 1, whose failed writes are :class:`StdoutFailed` (told from any other OSError)."""

    def __init__(self, fd: int) -> None:
        super().__init__()
        self._fd = fd

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        return self._fd

    def isatty(self) -> bool:
        return os.isatty(self._fd)

    failed = False

    def write(self, b: Any) -> int:
        if self.failed:  # reported once; what follows is dropped (no second error at exit)
            return len(b)
        try:
            return os.write(self._fd, b)
        except OSError as exc:
            self.failed = True
            raise StdoutFailed(exc.errno, exc.strerror) from None

    def close(self) -> None:  # the fd stays open: it is the process's stdout
        super().close()


@contextlib.contextmanager
def _guarded_stdout() -> Any:
    """Replace the process's own stdout by one whose failures are :class:`StdoutFailed`
    (a stdout a test harness replaced is left alone)."""
    out = sys.stdout
    if out is None or out is not sys.__stdout__:
        yield
        return
    try:
        fd = out.fileno()
        out.flush()
    except (OSError, ValueError):
        yield
        return
    sys.stdout = io.TextIOWrapper(
        io.BufferedWriter(_StdoutRaw(fd)), encoding=out.encoding, errors=out.errors,
        line_buffering=out.line_buffering, write_through=False,
    )  # fmt: skip
    try:
        yield
        sys.stdout.flush()
    finally:
        guarded, sys.stdout = sys.stdout, out
        with contextlib.suppress(OSError):
            guarded.detach()


def _stdout_closed() -> bool:
    if sys.stdout is None:
        return True
    if sys.stdout is not sys.__stdout__:
        return False
    try:
        os.fstat(sys.stdout.fileno())
    except (OSError, ValueError):
        return True
    return False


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
    """The error's line: the sub-command's path (none for the root), the message, and
    where the help is (not after a "did you mean")."""
    ctx = getattr(exc, "ctx", None)
    text, guessed = exc.format_message(), isinstance(exc, Misspelt)
    if isinstance(exc, NoSuchOption):
        text, guessed = _no_such_option(exc)
    if isinstance(exc, UsageError) and ctx is not None:
        path = ctx.command_path
        sub = path.partition(" ")[2]
        if not guessed:
            text = f"{text} (see '{path} --help')"
        text = f"{sub}: {text}" if sub else text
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
                known = self.list_commands(ctx)
                shown = _printable(name)
                guess = closest(name, known)
                if guess is not None:
                    text = f"no {self.noun} '{shown}'; did you mean '{guess}'?"
                    raise Misspelt(text, ctx=ctx) from None
                text = f"no {self.noun} '{shown}'; choose one of: {', '.join(known)}"
                raise UsageError(text, ctx=ctx) from None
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
        args = lift_root_flags(self, list(sys.argv[1:] if args is None else args))
        if _stdout_closed():
            report_error("stdout is closed; redirect it to /dev/null to discard the output",
                         2, False)  # fmt: skip
            code = 2
        else:
            code = self._main(args, prog_name, complete_var, **extra)
        if standalone_mode:
            sys.exit(code)
        return code

    def _main(self, args: list[str], prog_name: Any, complete_var: Any, **extra: Any) -> int:
        try:
            with _signals_as_interrupts(), _guarded_stdout():
                try:
                    rv = super().main(args, prog_name, complete_var, standalone_mode=False,
                                      **extra)  # fmt: skip
                    code = rv if isinstance(rv, int) and not isinstance(rv, bool) else 0
                except ClickException as exc:
                    if type(exc).__name__ == "NoArgsIsHelpError":  # click >= 8.2: the help
                        exc.show()
                    else:
                        report_error(_message(exc), exc.exit_code, _json_wanted(self, args))
                    code = exc.exit_code
                except typer.Abort:
                    report_error("aborted", 1, _json_wanted(self, args))
                    code = 1
                if _received and code == 130:  # a signal: 128 + its number
                    code = 128 + _received[0]
        except KeyboardInterrupt as exc:  # outside the command (while its output is flushed)
            signum = getattr(exc, "signum", signal.SIGINT)
            what = "interrupted" if signum == signal.SIGINT else f"terminated by {exc}"
            report_error(what, 128 + signum, False)
            code = 128 + signum
        except StdoutFailed as exc:
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (nothing more reaches fd 1)
            report_error(f"cannot write to stdout ({exc.strerror}); the output is lost", 1,
                         False)  # fmt: skip
            code = 1
        return code


class ExperimentGroup(EpidGroup):
    """``epid simulate``: an unknown sub-command is an unknown experiment."""

    noun = "experiment"
