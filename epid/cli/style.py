"""Terminal conventions: colour only on a terminal (never with ``NO_COLOR``), ``-q`` / ``-v``.

Colour is plain ANSI through ``typer.style`` (no rich import, so ``epid --help`` stays
fast). It is used when the stream it goes to is a terminal, ``NO_COLOR`` is unset or empty
(https://no-color.org), the root option ``--no-color`` was not given and ``TERM`` is not
``dumb``; ``FORCE_COLOR`` turns it on anyway (not over ``--no-color``).

Verbosity is set once per run by the root options ``-q`` (only results and errors: no
``wrote ...`` / ``saved ...`` notes, no progress, no warnings) and ``-v`` (also what the
command read and from where). :func:`note` and :func:`detail` print on those levels.
"""

from __future__ import annotations

import os
import sys
from typing import TextIO

import typer

__all__ = [
    "colour",
    "detail",
    "error_line",
    "header",
    "note",
    "quiet",
    "set_no_color",
    "set_verbosity",
    "verbosity",
    "warning_line",
]

_state = {"verbosity": 0, "no_color": False}


def set_no_color(off: bool) -> None:
    """``--no-color``: no colour on any stream for the rest of the run."""
    _state["no_color"] = bool(off)


def set_verbosity(level: int) -> None:
    """-1 quiet, 0 normal, 1 verbose."""
    _state["verbosity"] = max(-1, min(1, int(level)))


def verbosity() -> int:
    return _state["verbosity"]


def quiet() -> bool:
    return _state["verbosity"] < 0


def colour(stream: TextIO | None = None) -> bool:
    """Whether to colour what goes to ``stream`` (stdout by default)."""
    if _state["no_color"] or os.environ.get("NO_COLOR"):
        return False
    if os.environ.get("FORCE_COLOR"):
        return True
    if os.environ.get("TERM") == "dumb":
        return False
    stream = sys.stdout if stream is None else stream
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def _paint(text: str, stream: TextIO, **style: object) -> str:
    return typer.style(text, **style) if colour(stream) else text  # type: ignore[arg-type]


def error_line(message: str) -> str:
    return _paint("epid: error:", sys.stderr, fg="red", bold=True) + f" {message}"


def warning_line(message: str) -> str:
    return _paint("epid: warning:", sys.stderr, fg="yellow", bold=True) + f" {message}"


def header(text: str) -> str:
    """A table header or title on stdout: bold on a terminal."""
    return _paint(text, sys.stdout, bold=True)


def short(text: str, width: int = 90) -> str:
    """``text`` cut to ``width`` characters at a word, with an ellipsis (the whole text is
    in ``--json`` and under ``-v``)."""
    if len(text) <= width:
        return text
    cut = text[: width - 3].rsplit(" ", 1)[0]
    return cut.rstrip(",;:") + " ..."


def status(text: str, stream: TextIO | None = None) -> str:
    """A check's verdict (``pass``, ``FAIL``, ``not run``) in colour on a terminal."""
    stream = sys.stdout if stream is None else stream
    fg = {"pass": "green", "FAIL": "red", "not run": "yellow"}.get(text)
    return _paint(text, stream, fg=fg, bold=text == "FAIL") if fg else text


def note(message: str, *, err: bool = False) -> None:
    """A line about what was done (``wrote x.png``); not shown under ``-q``."""
    if not quiet():
        typer.echo(message, err=err)


def detail(message: str) -> None:
    """A line about what was read and from where, on stderr; shown under ``-v`` only."""
    if _state["verbosity"] > 0:
        typer.echo(f"epid: {message}", err=True)
