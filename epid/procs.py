"""Running a tool (make, gcc, qemu, valgrind, cppcheck) so that nothing outlives epid.

:func:`run_tool` starts the command in a session of its own (its process group holds
everything it starts: make's qemu, valgrind's tool) and, when anything interrupts the
wait (Ctrl-C, SIGTERM or SIGHUP raised as Ctrl-C by :mod:`epid.cli.group`, a timeout),
kills that whole group by its id and reaps the child before the exception goes on, so
the caller's temporary folder can be removed with nothing still writing into it.

Tools that other threads run (the chain checks its exports side by side) are ended by
:func:`cancel_all`, which the CLI's signal handler calls: it kills every running tool's
group and makes any later :func:`run_tool` raise :class:`Cancelled`, so a worker thread
gets out of its checks at once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["Cancelled", "cancel_all", "kill_group", "reset", "run_tool"]

_BLOCK = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}
_live: set[subprocess.Popen] = set()  # the tools running now, in any thread
_lock = threading.RLock()  # re-entrant: cancel_all runs in a signal handler of the main thread
_cancelled = threading.Event()


class Cancelled(KeyboardInterrupt):
    """A tool asked for after :func:`cancel_all` (in a worker thread of the chain)."""


def cancel_all() -> None:
    """Kill every tool running now, in every thread, and refuse new ones (an interrupt:
    the checks the chain runs side by side in threads end with it)."""
    _cancelled.set()
    with _lock:
        running = list(_live)
    for proc in running:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)


def reset() -> None:
    """Tools may run again (a new command in the same process)."""
    _cancelled.clear()


def kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the process group of ``proc`` (started with ``start_new_session``), then
    reap ``proc`` and close its pipes.

    Parameters
    ----------
    proc : subprocess.Popen
        A process started in a session of its own (its pid is its group's id).
    """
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
    is re-raised) kills the whole group first (:func:`kill_group`).

    Parameters
    ----------
    cmd : Sequence[str]
        The command and its arguments (no shell).
    cwd : Path | str
        The folder it runs in.
    timeout : float, s
        The wall-clock limit of the run.
    **kw : Any
        More ``subprocess.Popen`` arguments (``env`` ...).

    Returns
    -------
    subprocess.CompletedProcess
        The command, its return code and its stdout and stderr as text.

    Raises
    ------
    subprocess.TimeoutExpired
        The run took longer than ``timeout`` (its group is killed first).
    Cancelled
        :func:`cancel_all` was called before or while it started.
    """
    # the signals wait while the child is started: one arriving in between is raised
    # inside the try below, with the child's id known, never with an orphan
    if _cancelled.is_set():
        raise Cancelled("interrupted")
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
    with _lock:
        _live.add(proc)
    try:
        if _cancelled.is_set():  # cancelled while it started
            raise Cancelled("interrupted")
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        kill_group(proc)
        raise
    finally:
        with _lock:
            _live.discard(proc)
    return subprocess.CompletedProcess(list(cmd), proc.returncode, out, err)
