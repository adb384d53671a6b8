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
    """The C files in ``work``, sorted by name."""
    return sorted(p.name for p in work.glob("*.c"))


def check_compiler(work: Path, cc: str, arch: list[str], files: list[str]) -> Check:
    """``strict CC``: every one of ``files`` compiles with no warning (``-Os`` for a target
    with ``arch`` flags, else ``-O2``)."""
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
    """One check per compiler, one for cppcheck, one for the sanitizers."""
    files = c_files(work)
    out = [check_compiler(work, cc, arch, files) for cc, arch in COMPILERS]
    return [*out, check_cppcheck(work, files), check_sanitizers(work)]
