"""tests/toolchains.py itself (issue 13): a test needing a missing optional tool skips,
naming the tool and the Debian package that brings it, and fails instead under
EPID_REQUIRE_TOOLCHAINS=1, so that CI cannot go green by skipping.

The expected package names are epid.codegen.check.TOOL_PACKAGES' and
tests.toolchains.EXTRA_PACKAGES' (arm-none-eabi-gcc: gcc-arm-none-eabi and its C library).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests import toolchains

ROOT = Path(__file__).resolve().parent.parent
SKIPPED = pytest.skip.Exception
FAILED = pytest.fail.Exception


def _without(monkeypatch, *missing: str) -> None:
    """``shutil.which`` as toolchains sees it: the ``missing`` tools are not found, any
    other is (a fake path), whatever this machine has."""
    monkeypatch.setattr(
        toolchains.shutil, "which", lambda tool: None if tool in missing else f"/usr/bin/{tool}"
    )


def _outcome(fn, *args, **kw) -> BaseException | None:
    """What ``fn`` raised, a skip or a failure, caught here so that a skip where a
    failure is expected fails this test instead of skipping it."""
    try:
        fn(*args, **kw)
    except (SKIPPED, FAILED) as exc:
        return exc
    return None


def test_need_skips_naming_the_tool_and_the_debian_package(monkeypatch):
    monkeypatch.delenv("EPID_REQUIRE_TOOLCHAINS", raising=False)
    _without(monkeypatch, "arm-none-eabi-gcc")
    with pytest.raises(SKIPPED) as info:
        toolchains.need("clang", "arm-none-eabi-gcc")
    msg = str(info.value)
    assert msg == (
        "needs arm-none-eabi-gcc (Debian: apt-get install gcc-arm-none-eabi "
        "libnewlib-arm-none-eabi)"
    )
    assert "clang" not in msg  # only what is missing
    # two missing, one of them a test-only tool: both named, packages once each
    _without(monkeypatch, "chromium", "qemu-system-arm")
    with pytest.raises(SKIPPED, match=r"^needs qemu-system-arm, chromium \(Debian: apt-get "
                       r"install qemu-system-arm chromium\)$"):  # fmt: skip
        toolchains.need("qemu-system-arm", "chromium", "qemu-system-arm")


def test_need_returns_when_every_tool_is_there(monkeypatch):
    monkeypatch.setenv("EPID_REQUIRE_TOOLCHAINS", "1")
    _without(monkeypatch)
    assert toolchains.need("clang", "cppcheck", "valgrind") is None


def test_need_fails_instead_under_epid_require_toolchains(monkeypatch):
    monkeypatch.setenv("EPID_REQUIRE_TOOLCHAINS", "1")
    _without(monkeypatch, "cppcheck")
    exc = _outcome(toolchains.need, "cppcheck")
    assert isinstance(exc, FAILED), exc
    assert str(exc) == (
        "needs cppcheck (Debian: apt-get install cppcheck); "
        "EPID_REQUIRE_TOOLCHAINS=1 requires every tool"
    )
    # any other value is not "required": a skip
    monkeypatch.setenv("EPID_REQUIRE_TOOLCHAINS", "0")
    assert isinstance(_outcome(toolchains.need, "cppcheck"), SKIPPED)


def test_ran_skips_for_the_checks_not_run_and_only_those(monkeypatch):
    monkeypatch.delenv("EPID_REQUIRE_TOOLCHAINS", raising=False)
    rows = [
        {"check": "compile", "passed": True, "missing": []},
        {"check": "pil", "passed": None, "missing": ["qemu-system-arm"]},
        {"check": "strict clang", "passed": None, "missing": ["clang"]},
        {"check": "footprint", "passed": False, "missing": []},  # a failure is no skip
    ]
    with pytest.raises(SKIPPED, match=r"^needs qemu-system-arm, clang \(Debian"):
        toolchains.ran(rows)
    with pytest.raises(SKIPPED, match=r"^needs clang \(Debian: apt-get install clang\)$"):
        toolchains.ran(rows, names=["strict clang", "compile"])
    assert toolchains.ran(rows, names=["compile", "footprint"]) is None
    monkeypatch.setenv("EPID_REQUIRE_TOOLCHAINS", "1")
    exc = _outcome(toolchains.ran, rows, names=["pil"])
    assert isinstance(exc, FAILED) and "EPID_REQUIRE_TOOLCHAINS=1 requires every tool" in str(exc)


def test_a_run_on_a_path_without_the_tool_reports_the_skip_or_the_failure(tmp_path):
    # as a user's `pytest` shows it: a PATH without the tool (the real shutil.which)
    (tmp_path / "test_inner.py").write_text(
        "from tests.toolchains import need\n\n\ndef test_x():\n    need('clang')\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "EPID_REQUIRE_TOOLCHAINS"}
    env.update(PATH=str(tmp_path), PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "test_inner.py"]
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    assert "needs clang (Debian: apt-get install clang)" in r.stdout and "1 skipped" in r.stdout
    env["EPID_REQUIRE_TOOLCHAINS"] = "1"
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 1 and "1 failed" in r.stdout
    assert "needs clang (Debian: apt-get install clang); EPID_REQUIRE_TOOLCHAINS=1" in r.stdout
