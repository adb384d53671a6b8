"""The strict checks: every C file of the export compiled with no warning under
:data:`~epid.codegen.toolchain.WARN` by gcc, clang and arm-none-eabi-gcc (one check each),
then cppcheck (:mod:`.cppcheck`) and the sanitizers (:mod:`.sanitizers`).
"""

from __future__ import annotations

import os
from pathlib import Path

from epid.codegen.checks.cppcheck import check_cppcheck
from epid.codegen.checks.sanitizers import check_sanitizers
from epid.codegen.toolchain import ARM_ARCH, WARN, guard, not_run, run
from epid.codegen.verdict import Check

__all__ = ["c_files", "check_compiler", "check_strict"]

#: The compilers of the strict checks and their target flags.
COMPILERS: tuple[tuple[str, list[str]], ...] = (
    ("gcc", []),
    ("clang", []),
    ("arm-none-eabi-gcc", ARM_ARCH),
)


def c_files(work: Path) -> list[str]:
    """The C files in ``work``, sorted by name.

    Parameters
    ----------
    work : Path
        A folder.

    Returns
    -------
    list of str
        The names (not paths) of its ``*.c`` files.
    """
    return sorted(p.name for p in work.glob("*.c"))


def check_compiler(work: Path, cc: str, arch: list[str], files: list[str]) -> Check:
    """``strict CC``: every one of ``files`` compiles with no warning (``-Os`` for a target
    with ``arch`` flags, else ``-O2``).

    Parameters
    ----------
    work : Path
        The build folder holding the export's files (the checks' temporary copy).
    cc : str
        The compiler, e.g. ``"clang"``.
    arch : list of str
        Its target flags (:data:`~epid.codegen.toolchain.ARM_ARCH`); empty for the host.
    files : list of str
        The C files' names, relative to ``work``.

    Returns
    -------
    Check
        Passed or failed with its figure; "not run" (``passed`` None, ``missing`` set) when
        a tool is missing; failed with the tool's message when a tool fails
        (:func:`epid.codegen.toolchain.guard`).
    """
    name = f"strict {cc}"
    if skipped := not_run(name, cc):
        return skipped

    def go() -> Check:
        for f in files:
            opt = "-Os" if arch else "-O2"
            run([cc, *WARN, *arch, opt, "-ffp-contract=off", "-c", f, "-o", os.devnull], work)
        return Check(name, True, f"{len(files)} files, no warning", {"files": len(files)})

    return guard(name, go)


def check_strict(work: Path) -> list[Check]:
    """One check per compiler, one for cppcheck, one for the sanitizers.

    Parameters
    ----------
    work : Path
        The build folder holding the export's files (the checks' temporary copy).

    Returns
    -------
    list of Check
        ``strict gcc``, ``strict clang``, ``strict arm-none-eabi-gcc``, ``cppcheck`` and
        ``sanitizers``, in that order; each "not run" when its tool is missing and failed
        when the tool fails (:func:`check_compiler`, :func:`check_cppcheck`,
        :func:`check_sanitizers`).
    """
    files = c_files(work)
    out = [check_compiler(work, cc, arch, files) for cc, arch in COMPILERS]
    return [*out, check_cppcheck(work, files), check_sanitizers(work)]
