"""Progress of long work on stderr: a line as each part finishes, and a bar where the count
is known (issue 22, part 1).

``epid demo`` / ``epid run`` (the chain's stages and C checks) and ``bench/bench_rigs.py``
(its rigs) know how many parts they run: :class:`Progress` with ``total`` draws a bar
``[#########-----------]  7/17  12 s`` on the last line of stderr, below the lines of the
finished parts, and clears it when done. The bar is drawn on a terminal only: never when
stderr is piped or a file, nor under ``-q`` (no progress at all then), nor with
``EPID_NO_PROGRESS`` set. Its colour follows :func:`epid.cli.style.colour` (``NO_COLOR``,
``--no-color``, none when piped), and so does that of the lines' verdicts (a stage
``done`` or ``failed``, a check tally's ``passed``, ``failed``, ``not run``, a check's
``pass``, ``FAIL``, ``not run``). ``epid export-c --check`` knows its count of checks
(:func:`epid.codegen.check.check_count`) and gives each check's line
(:func:`check_line`, its time first) as the check finishes.

A line is at most :data:`WIDTH` characters (a long note is cut at a word, with ``...``);
``-v`` shows it whole, and ``--json`` has every detail. Parts may finish in threads (the
chain's C checks run side by side): the lines and the bar are written under one lock.
No dependency: plain ANSI (``\\r`` and erase-line) on the terminal.
"""

from __future__ import annotations

import os
import re
import sys
import threading
import time
from typing import TYPE_CHECKING, TextIO

import typer

from epid.cli.style import colour, short, verbosity
from epid.cli.style import quiet as _quiet

if TYPE_CHECKING:
    from epid.codegen.verdict import Check

__all__ = ["WIDTH", "Progress", "bar_text", "check_line"]

#: the longest progress line (issue 22: result lines of at most about 100 characters)
WIDTH = 100
_BAR = 20  # characters of the bar itself


# a stage's status and a check tally's counts: pass green, FAIL red, not run yellow
_VERDICT = re.compile(r"(?<=^     )(done|failed)\b|\b\d+ (passed|failed|not run)\b")
# a check's line (check_line): its verdict after its time
_CHECK = re.compile(r"^(\s*\d+\.\d s  )(pass|FAIL|not run)\b")
_STYLE = {
    "done": {"fg": "green"},
    "pass": {"fg": "green"},
    "FAIL": {"fg": "red", "bold": True},
    "passed": {"fg": "green"},
    "failed": {"fg": "red", "bold": True},
    "not run": {"fg": "yellow"},
}


def bar_text(done: int, total: int, seconds: float, width: int = _BAR) -> str:
    """``[#########-----------]  7/17  12 s``: ``done`` of ``total`` parts after
    ``seconds``."""
    total = max(total, 1)
    done = max(0, min(done, total))
    filled = round(width * done / total)
    return f"[{'#' * filled}{'-' * (width - filled)}] {done:2d}/{total}  {seconds:.0f} s"


def check_line(case: str, check: Check, seconds: float) -> str:
    """The line of one finished check of ``epid export-c --check``, its time first:
    ``  4.1 s  pass     [unloaded] accuracy: 10/10 moves within 1 mm (worst ...``.

    ``check`` is an :class:`epid.codegen.verdict.Check` (its name, status and figure);
    :class:`Progress` cuts the line to :data:`WIDTH` characters (whole under ``-v``).
    """
    return f"{seconds:5.1f} s  {check.status:<7}  [{case}] {check.name}: {check.figure}"


def _tty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


class Progress:
    """A callable ``progress(line)`` for long work: each line on ``stream`` (stderr),
    :meth:`finished` for a line that ends a part (the bar counts it), :meth:`close` at the
    end (clears the bar). Silent under ``-q`` (or ``quiet=True``)."""

    def __init__(
        self, total: int | None = None, stream: TextIO | None = None, *, quiet: bool | None = None
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total = total
        self.done = 0
        self.quiet = _quiet() if quiet is None else quiet
        self.bar = (
            total is not None
            and not self.quiet
            and not os.environ.get("EPID_NO_PROGRESS")
            and _tty(self.stream)
        )
        self._shown = False
        self._t0 = time.perf_counter()
        self._lock = threading.Lock()

    def __call__(self, line: str) -> None:
        """A line (cut to :data:`WIDTH` characters unless ``-v``), above the bar."""
        if self.quiet:
            return
        text = line if verbosity() > 0 else short(line, WIDTH)
        if colour(self.stream):
            text = _VERDICT.sub(lambda m: typer.style(m[0], **_STYLE[m[1] or m[2]]), text)
            text = _CHECK.sub(lambda m: m[1] + typer.style(m[2], **_STYLE[m[2]]), text)
        with self._lock:
            self._clear()
            self.stream.write(text + "\n")
            self._draw()
            self.stream.flush()

    def finished(self, line: str) -> None:
        """The line of a part that has finished: the bar advances by one."""
        with self._lock:
            self.done += 1
        self(line)

    def close(self) -> None:
        """Clear the bar (the lines stay)."""
        with self._lock:
            self._clear()
            self.stream.flush()

    def _clear(self) -> None:
        if self._shown:
            self.stream.write("\r\x1b[K")
            self._shown = False

    def _draw(self) -> None:
        if not self.bar or self.total is None:
            return
        text = bar_text(self.done, self.total, time.perf_counter() - self._t0)
        if colour(self.stream):
            text = typer.style(text, fg="cyan")
        self.stream.write(text)
        self._shown = True

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
