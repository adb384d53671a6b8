"""Running a tool (make, gcc, qemu, valgrind, cppcheck) so that nothing outlives epid.

:func:`run_tool` starts the command in a session of its own (its process group holds
everything it starts: make's qemu, valgrind's tool) and, when anything interrupts the
wait (Ctrl-C, SIGTERM or SIGHUP raised as Ctrl-C by :mod:`epid.cli.group`, a timeout),
kills that whole group by its id and reaps the child before the exception goes on, so
the caller's temporary folder can be removed with nothing still writing into it.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["kill_group", "run_tool"]

_BLOCK = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the process group of ``proc`` (started with ``start_new_session``), then
    reap ``proc`` and close its pipes."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(ProcessLookupError):
        proc.kill()
    with contextlib.suppress(Exception):
        proc.communicate(timeout=10)
    with contextlib.suppress(Exception):
        proc.wait(timeout=10)


def run_tool(
    cmd: Sequence[str], cwd: Path | str, timeout: float, **kw: Any
) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, capture_output=True, text=True, stdin=DEVNULL)`` in a new
    session; any exception while it runs (``subprocess.TimeoutExpired`` included, which
    is re-raised) kills the whole group first (:func:`kill_group`)."""
    # the signals wait while the child is started: one arriving in between is raised
    # inside the try below, with the child's id known, never with an orphan
    blocked = hasattr(signal, "pthread_sigmask")
    if blocked:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _BLOCK)
    try:
        proc = subprocess.Popen(
            list(cmd), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL, text=True, start_new_session=True, **kw,
        )  # fmt: skip
    finally:
        if blocked:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
    try:
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        kill_group(proc)
        raise
    return subprocess.CompletedProcess(list(cmd), proc.returncode, out, err)
