"""SIGTERM and SIGHUP are Ctrl-C (issue 23, the fault campaign: signals).

The finding: SIGTERM or SIGHUP during ``export-c --check`` left make, gcc, callgrind, qemu
and cppcheck running, an ``epid-check-*`` folder in the temporary folder, and exit code
-15. Now the signal unwinds the command as Ctrl-C does (epid/cli/group.py), the tool's
whole process group is killed by its id (epid/procs.py), the temporary folder is removed,
and the exit code is 128 + the signal, with one line on stderr. Ctrl-C (SIGINT by pid, as
a terminal's reaches only epid now that the tools have sessions of their own) the same.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _stat(pid: str) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2 :].split()  # state, ppid, pgrp, session, ...


def descendants(root: int) -> set[int]:
    """The live processes below ``root`` (by /proc's parent ids)."""
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit() and (st := _stat(d)) is not None and st[0] != "Z":
            kids.setdefault(int(st[1]), []).append(int(d))
    out, todo = set(), [root]
    while todo:
        for k in kids.get(todo.pop(), ()):
            out.add(k)
            todo.append(k)
    return out


def working_in(folder: Path) -> list[int]:
    """Live processes whose working folder is under ``folder`` (the tools run there)."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            cwd = os.readlink(f"/proc/{d}/cwd")
        except OSError:
            continue
        st = _stat(d)
        if cwd.startswith(str(folder)) and st is not None and st[0] != "Z":
            found.append(int(d))
    return found


CASES = {
    "export-TERM": (["export-c", "--check"], signal.SIGTERM),
    "export-HUP": (["export-c", "--check"], signal.SIGHUP),
    "export-INT": (["export-c", "--check"], signal.SIGINT),
}


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc")
@pytest.mark.parametrize("case", sorted(CASES))
def test_a_signal_during_the_checks_ends_their_tools_and_removes_the_temporary_folder(
    tmp_path, case
):
    args, sig = CASES[case]
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.Popen(
        [sys.executable, "-m", "epid", *args, "--out", str(tmp_path / "c")],
        cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 300
        seen: set[int] = set()
        while time.monotonic() < deadline and proc.poll() is None:
            seen = descendants(proc.pid)
            if seen and any(p.name.startswith("epid-check-") for p in tmp.iterdir()):
                break
            time.sleep(0.02)
        assert proc.poll() is None and seen, "export-c --check started no tool in time"
        time.sleep(0.3)  # let a tool start its own children (make's gcc, qemu)
        seen |= descendants(proc.pid)
        os.kill(proc.pid, sig)
        t0 = time.monotonic()
        out, err = proc.communicate(timeout=60)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + sig, err
    said = "interrupted" if sig == signal.SIGINT else f"terminated by {sig.name}"
    assert err.strip().splitlines()[-1] == f"epid: error: {said}", err
    assert took < 20, f"{took:.1f} s from the signal to the exit"
    assert "Traceback" not in err
    time.sleep(0.2)
    assert working_in(tmp) == []
    alive = [p for p in seen if (st := _stat(str(p))) is not None and st[0] != "Z"]
    assert alive == [], f"children left running: {alive}"
    assert [p.name for p in tmp.iterdir() if p.name.startswith("epid-check-")] == []


def test_cancel_all_ends_the_tools_of_other_threads_and_refuses_new_ones(tmp_path):
    # the chain (demo, run) checks its exports side by side in threads; the signal reaches
    # the main thread only, and the tools have sessions of their own: cancel_all (what
    # the handler calls) kills each thread's tool group, grandchildren included, and a
    # worker's next tool is refused, so demo ends at once (0.8 s by hand, with SIGTERM in
    # its checks), not when every check has run
    import threading

    from epid import procs

    mark = f"{os.getpid()}{time.time_ns() % 10**9:09d}"
    script = f"sleep 60.{mark} & sleep 60.{mark}; wait"
    results: list[object] = []

    def worker() -> None:
        try:
            results.append(procs.run_tool(["sh", "-c", script], tmp_path, 120).returncode)
            procs.run_tool(["true"], tmp_path, 10)
            results.append("ran after the cancel")
        except procs.Cancelled:
            results.append("cancelled")

    threads = [threading.Thread(target=worker) for _ in range(2)]
    procs.reset()
    try:
        for t in threads:
            t.start()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and len(_sleeping(mark)) < 4:
            time.sleep(0.02)
        assert len(_sleeping(mark)) == 4
        t0 = time.monotonic()
        procs.cancel_all()
        for t in threads:
            t.join(30)
        assert time.monotonic() - t0 < 10
    finally:
        procs.reset()
    assert sorted(map(str, results)) == ["-9", "-9", "cancelled", "cancelled"]
    assert _sleeping(mark) == []


def _sleeping(mark: str) -> list[str]:
    """Pids of the live processes ``sleep 60.MARK``."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{d}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        st = _stat(d)
        if cmd[:2] == [b"sleep", f"60.{mark}".encode()] and st is not None and st[0] != "Z":
            found.append(d)
    return found
