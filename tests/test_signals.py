"""SIGTERM and SIGHUP are Ctrl-C (issue 23, the fault campaign: signals).

The finding: SIGTERM or SIGHUP during ``export-c --check`` left make, gcc, callgrind, qemu
and cppcheck running, an ``epid-check-*`` folder in the temporary folder, and exit code
-15. Now the signal unwinds the command as Ctrl-C does (epid/cli/group.py), the tool's
whole process group is killed by its id (epid/procs.py), the temporary folder is removed,
and the exit code is 128 + the signal, with one line on stderr.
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


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux's /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP], ids=["TERM", "HUP"])
def test_a_signal_during_export_check_ends_its_tools_and_removes_the_temporary_folder(
    tmp_path, sig
):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))
    proc = subprocess.Popen(
        [sys.executable, "-m", "epid", "export-c", "--check", "--out", str(tmp_path / "c")],
        cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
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
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + sig, err
    assert err.strip().splitlines()[-1] == f"epid: error: terminated by {sig.name}", err
    assert "Traceback" not in err
    time.sleep(0.2)
    assert working_in(tmp) == []
    alive = [p for p in seen if (st := _stat(str(p))) is not None and st[0] != "Z"]
    assert alive == [], f"children left running: {alive}"
    assert [p.name for p in tmp.iterdir() if p.name.startswith("epid-check-")] == []
