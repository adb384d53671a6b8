"""The tool runner of the checks and the rig family: compilers, make, qemu, valgrind.

Tools run through :func:`subprocess.run` with argument lists and timeouts (never a shell);
a tool that fails raises :class:`ToolError` with the tail of its output, and
:func:`guard` turns that into a failed :class:`~epid.codegen.verdict.Check`.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from epid.codegen.verdict import Check

__all__ = ["ARM_ARCH", "CPPCHECK", "TIMEOUT", "WARN", "ToolError", "guard", "have", "make",
           "not_run", "run"]  # fmt: skip

WARN = [
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wshadow",
    "-Werror",
]
ARM_ARCH = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
CPPCHECK = ["cppcheck", "--enable=warning,style,performance", "--error-exitcode=1", "-q"]
TIMEOUT = 300  # s, any single tool run


class ToolError(RuntimeError):
    """A tool failed; the message carries its output."""


def have(tool: str) -> bool:
    return shutil.which(tool) is not None


def not_run(name: str, *tools: str) -> Check | None:
    """A "not run" check when one of ``tools`` is missing, else None."""
    missing = tuple(t for t in tools if not have(t))
    if not missing:
        return None
    return Check(name, None, f"not run: {', '.join(missing)} not installed", missing=missing)


def run(cmd: Sequence[str], cwd: Path, timeout: float = TIMEOUT, **kw: Any) -> str:
    """Run a command (list, no shell) and return its stdout; ToolError on failure."""
    from epid.procs import run_tool  # its own process group, killed on an interrupt

    try:
        res = run_tool(cmd, cwd, timeout, **kw)
    except subprocess.TimeoutExpired:
        raise ToolError(f"{' '.join(cmd)}: timed out after {timeout:g} s") from None
    except OSError as exc:
        raise ToolError(f"{cmd[0]}: {exc}") from None
    if res.returncode != 0:
        tail = (res.stderr or res.stdout).strip().splitlines()[-12:]
        raise ToolError(f"{' '.join(cmd)}: exit {res.returncode}\n" + "\n".join(tail))
    return res.stdout


def make(target: str, cwd: Path, *extra: str) -> str:
    return run(["make", "-s", target, *extra], cwd)


def guard(name: str, func: Callable[[], Check]) -> Check:
    """A check whose tool failed is a failed check with the tool's message as figure."""
    try:
        return func()
    except ToolError as exc:
        return Check(name, False, "error: " + str(exc).splitlines()[0][:200], {"error": str(exc)})
