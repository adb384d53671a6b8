"""The cppcheck check: ``cppcheck --enable=warning,style,performance`` reports nothing on
the export's C files (:data:`~epid.codegen.toolchain.CPPCHECK`)."""

from __future__ import annotations

import re
from pathlib import Path

from epid.codegen.toolchain import CPPCHECK, ToolError, guard, not_run, run
from epid.codegen.verdict import Check

__all__ = ["check_cppcheck"]


def check_cppcheck(work: Path, files: list[str]) -> Check:
    """cppcheck on ``files`` in ``work``: passed when it reports nothing; the figure names
    its first finding (not the command).

    Parameters
    ----------
    work : Path
        The build folder holding the export's files (the checks' temporary copy).
    files : list of str
        The C files' names, relative to ``work``.

    Returns
    -------
    Check
        Passed or failed with its figure; "not run" (``passed`` None, ``missing`` set) when
        a tool is missing; failed with the tool's message when a tool fails
        (:func:`epid.codegen.toolchain.guard`).
        Its values: every finding (``findings``) when it fails.
    """
    name = "cppcheck"
    if skipped := not_run(name, "cppcheck"):
        return skipped

    def go() -> Check:
        try:
            run([*CPPCHECK, "--std=c99", *files], work)
        except ToolError as exc:
            found = [ln for ln in str(exc).splitlines() if re.match(r"\S+\.c:\d+:\d+: ", ln)]
            if not found:
                raise
            return Check(name, False, found[0][:200], {"findings": found})
        return Check(name, True, "nothing reported", {})

    return guard(name, go)
