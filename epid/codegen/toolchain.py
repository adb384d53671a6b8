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
    """Whether ``tool`` is on the PATH.

    Parameters
    ----------
    tool : str
        The executable's name, e.g. ``"arm-none-eabi-gcc"``.

    Returns
    -------
    bool
        True when :func:`shutil.which` finds it.
    """
    return shutil.which(tool) is not None


def not_run(name: str, *tools: str) -> Check | None:
    """A "not run" check when one of ``tools`` is missing, else None.

    Parameters
    ----------
    name : str
        The check's name.
    *tools : str
        The executables the check needs.

    Returns
    -------
    Check | None
        ``passed`` None, the figure ``not run: ... not installed`` and ``missing`` the tools
        not found; None when all are there.
    """
    missing = tuple(t for t in tools if not have(t))
    if not missing:
        return None
    return Check(name, None, f"not run: {', '.join(missing)} not installed", missing=missing)


def run(cmd: Sequence[str], cwd: Path, timeout: float = TIMEOUT, **kw: Any) -> str:
    """Run a command (list, no shell) and return its stdout; ToolError on failure.

    Parameters
    ----------
    cmd : sequence of str
        The program and its arguments.
    cwd : Path
        The working directory.
    timeout : float, s
        The longest the command may run (:data:`TIMEOUT` by default).
    **kw : Any
        Passed on to :func:`epid.procs.run_tool` and :func:`subprocess.run` (e.g. ``env``).

    Returns
    -------
    str
        The command's standard output.

    Raises
    ------
    ToolError
        When it times out, cannot start, or exits non-zero (with the last 12 lines of its
        output).
    """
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
    """``make -s target`` in ``cwd``, through :func:`run`.

    Parameters
    ----------
    target : str
        The Makefile target.
    cwd : Path
        The folder of the Makefile.
    *extra : str
        More arguments to make (e.g. ``CC=clang``).

    Returns
    -------
    str
        make's standard output.

    Raises
    ------
    ToolError
        As :func:`run`.
    """
    return run(["make", "-s", target, *extra], cwd)


def guard(name: str, func: Callable[[], Check]) -> Check:
    """A check whose tool failed is a failed check with the tool's message as figure.

    Parameters
    ----------
    name : str
        The check's name, used when the tool fails.
    func : callable
        Runs the check and returns its :class:`Check`; may raise :class:`ToolError`.

    Returns
    -------
    Check
        ``func()``'s, or on a ToolError a failed one: figure ``error: <first line>``
        (200 characters at most), the whole message in ``values["error"]``.
    """
    try:
        return func()
    except ToolError as exc:
        return Check(name, False, "error: " + str(exc).splitlines()[0][:200], {"error": str(exc)})
