"""Optional tools in the tests: they skip by name, unless CI requires them.

A test that needs an optional tool (clang, arm-none-eabi-gcc, qemu-system-arm, cppcheck,
valgrind, chromium) calls :func:`need` and is skipped, naming the tool and the Debian
package that brings it, when the tool is missing. With ``EPID_REQUIRE_TOOLCHAINS=1``
(`.ci/run` sets it) the same absence is a failure, so CI cannot go green by skipping.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable

import pytest

from epid.codegen.check import TOOL_PACKAGES

#: Tools the tests use beyond epid's own C checks.
EXTRA_PACKAGES = {"valgrind": ("valgrind",), "chromium": ("chromium",)}


def toolchains_required() -> bool:
    return os.environ.get("EPID_REQUIRE_TOOLCHAINS") == "1"


def absent(tools: Iterable[str]) -> None:
    """Skip (or, under EPID_REQUIRE_TOOLCHAINS=1, fail) for the missing ``tools``."""
    tools = list(dict.fromkeys(tools))
    if not tools:
        return
    packages = {**TOOL_PACKAGES, **EXTRA_PACKAGES}
    debs = " ".join(dict.fromkeys(p for t in tools for p in packages.get(t, (t,))))
    msg = f"needs {', '.join(tools)} (Debian: apt-get install {debs})"
    if toolchains_required():
        pytest.fail(f"{msg}; EPID_REQUIRE_TOOLCHAINS=1 requires every tool", pytrace=False)
    pytest.skip(msg)


def need(*tools: str) -> None:
    """Skip unless every tool is on PATH (fail instead under EPID_REQUIRE_TOOLCHAINS=1)."""
    absent(t for t in tools if shutil.which(t) is None)


def ran(checks: Iterable, names: Iterable[str] | None = None) -> None:
    """Skip (or fail) when a check, among ``names`` if given, was not run for a missing tool.

    ``checks`` are :class:`epid.codegen.check.Check` objects or the demo's JSON rows; call
    it after asserting what the checks that did run must show.
    """
    wanted = None if names is None else set(names)
    missing = []
    for c in checks:
        name = c["check"] if isinstance(c, dict) else c.name
        passed = c["passed"] if isinstance(c, dict) else c.passed
        tools = c.get("missing", ()) if isinstance(c, dict) else c.missing
        if passed is None and (wanted is None or name in wanted):
            missing += tools
    absent(missing)
