"""The fuzz harness's fork server: runs one ``epid`` command line per request in a child.

Started once per test session by :class:`tests.fuzzing.Sandbox` as ``python
tests/fuzz_server.py`` (a fresh interpreter, not the pytest process: no pytest warning
filters, no threads). It imports what the commands import (numpy, scipy, pandas,
matplotlib, the app) once, then for each request (one JSON line on stdin) forks a child
that

- starts a session of its own (so a time-out kills the tools it started too),
- sets the memory cap (``RLIMIT_AS``, soft and hard) and a CPU-time cap (``RLIMIT_CPU``),
- takes stdin from /dev/null and writes fd 1 and 2 to the request's files,
- runs ``epid.cli.main()`` with the request's arguments in the request's folder, exactly
  as the console script does (an exception that escapes prints its traceback, exit 1);
  a request with ``python`` runs that code instead (the tests of the guards themselves).

The server waits for the child at most ``timeout`` seconds of wall-clock time, kills its
process group after that, and answers one JSON line: the exit code (or the signal), whether
it timed out, the wall-clock and CPU seconds and the peak resident memory (``ru_maxrss``).

A forked child costs a few milliseconds where a fresh interpreter costs 1-3 s of imports;
a runaway (a hang in C, an allocation of terabytes) stays in the child.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import select
import signal
import sys
import time
import traceback


def _preload() -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import pkgutil

    import matplotlib.pyplot  # noqa: F401
    import numpy  # noqa: F401
    import pandas  # noqa: F401
    import scipy.integrate  # noqa: F401
    import scipy.linalg  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401
    import scipy.stats  # noqa: F401

    import epid

    # every epid module, so that a case does not import one again (rigfamily and the
    # benchmarks' helpers too: importing them has no effect)
    for mod in pkgutil.walk_packages(epid.__path__, "epid."):
        __import__(mod.name)


_ANSWERS: list[int] = []  # the server's answer pipe, closed in each child


def _child(req: dict) -> None:
    """In the forked child: limits, streams, folder; run epid; never return."""
    code = 1
    try:
        os.setsid()
        for fd in _ANSWERS:
            os.close(fd)
        mem = int(req["memory"])
        resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
        cpu = int(req["cpu"])
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        for fd, name in ((1, "stdout"), (2, "stderr")):
            f = os.open(req[name], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            os.dup2(f, fd)
            os.close(f)
        if req.get("sink") == "/dev/full":  # a stdout that cannot be written (issue 23)
            full = os.open("/dev/full", os.O_WRONLY)
            os.dup2(full, 1)
            os.close(full)
        enc, errors = sys.stdout.encoding, sys.stdout.errors
        sys.stdin = open(0, encoding=enc, closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", encoding=enc, errors=errors, closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", encoding=enc, errors="backslashreplace", closefd=False)  # noqa: SIM115
        # the process's own streams, as in a real epid process (epid guards its own stdout
        # only, not one a test harness put in its place)
        sys.__stdout__, sys.__stderr__ = sys.stdout, sys.stderr
        os.chdir(req["cwd"])
        os.environ.update(req.get("env", {}))
        sys.argv = ["epid", *req["argv"]]
        from epid.cli import main

        try:
            if "python" in req:  # the harness's own tests of its guards
                exec(req["python"], {})  # noqa: S102
            else:
                main()
            code = 0
        except SystemExit as exc:  # what the interpreter does with it
            if exc.code is None:
                code = 0
            elif isinstance(exc.code, int):
                code = exc.code
            else:
                print(exc.code, file=sys.stderr)
                code = 1
        except BaseException:  # noqa: BLE001 (an escaped exception: its traceback, exit 1)
            traceback.print_exc()
            code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001, S110 (a full disk must not hide the exit code)
                pass
        os._exit(code & 0xFF)


def _run(req: dict) -> dict:
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        _child(req)
    pidfd = os.pidfd_open(pid)
    timeout = float(req["timeout"])
    if req.get("signal"):  # SIGTERM / SIGHUP after a delay, by pid, as a service manager
        signum, delay = int(req["signal"][0]), float(req["signal"][1])
        ready, _, _ = select.select([pidfd], [], [], delay)
        if not ready:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signum)
        timeout = max(0.0, timeout - delay)
    ready, _, _ = select.select([pidfd], [], [], timeout)
    timed_out = not ready
    if timed_out:
        for kill in (os.killpg, os.kill):
            try:
                kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    _, status, usage = os.wait4(pid, 0)
    os.close(pidfd)
    seconds = time.monotonic() - t0
    try:  # what the child left running (a tool it started) goes with it
        os.killpg(pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    return {
        "exit_code": os.waitstatus_to_exitcode(status),
        "timed_out": timed_out,
        "seconds": seconds,
        "cpu_seconds": usage.ru_utime + usage.ru_stime,
        "peak_rss": usage.ru_maxrss * 1024,
    }


def main() -> None:
    answers = os.fdopen(os.dup(1), "w")
    _ANSWERS.append(answers.fileno())
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # stray prints of an import: not answers
    _preload()
    answers.write(json.dumps({"ready": True, "pid": os.getpid()}) + "\n")
    answers.flush()
    for line in sys.stdin:
        if not line.strip():
            continue
        answers.write(json.dumps(_run(json.loads(line))) + "\n")
        answers.flush()


if __name__ == "__main__":
    main()
