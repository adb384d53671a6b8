"""The sanitizers check: the SIL built with AddressSanitizer and UndefinedBehaviorSanitizer
(float-cast-overflow named: gcc's ``undefined`` leaves it out).
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

from epid.codegen.toolchain import TIMEOUT, WARN, guard, make, not_run, run
from epid.codegen.verdict import Check

__all__ = ["SANITIZE", "check_sanitizers"]


# AddressSanitizer could not reserve its shadow memory (terabytes of address space) when
# the program started: no verdict on the controller
_NO_SHADOW = re.compile(
    r"AddressSanitizer failed to allocate 0x[0-9a-f]+ .*errno: 12|ReserveShadowMemoryRange failed"
)


def _address_space_limit() -> str:
    """Why the sanitizers could not start, and what to do."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft == resource.RLIM_INFINITY:
        return "AddressSanitizer cannot reserve its shadow memory on this machine"
    return (
        f"AddressSanitizer cannot reserve its shadow memory under the address-space limit "
        f"of {soft >> 20} MB (ulimit -v); lift it to run this check"
    )


#: The sanitizers of the SIL build: gcc's ``undefined`` leaves out ``float-cast-overflow``
#: (a float converted to an integer type that cannot hold it), which is named here.
SANITIZE = "address,undefined,float-cast-overflow"


def _sanitizers(work: Path) -> Check:
    """The SIL (controller and plant) built with the sanitizers of :data:`SANITIZE`: clean
    (no report, exit 0) and printing what the plain build prints."""
    name = "sanitizers"
    prefix = next(p.name[: -len("_ctrl.c")] for p in work.glob("*_ctrl.c"))
    srcs = ["sil_main.c", f"{prefix}_ctrl.c", f"{prefix}_plant.c"]
    flags = [f"-fsanitize={SANITIZE}", "-fno-sanitize-recover=all", "-g", "-O1"]
    run(["gcc", *WARN, "-ffp-contract=off", *flags, "-o", "sil_san", *srcs, "-lm"], work)
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="halt_on_error=1")
    res = subprocess.run(
        ["./sil_san"], cwd=work, capture_output=True, text=True, timeout=TIMEOUT, env=env,
        stdin=subprocess.DEVNULL, check=False,
    )  # fmt: skip
    if res.returncode != 0 and _NO_SHADOW.search(res.stderr):
        return Check(name, None, "not run: " + _address_space_limit())
    clean = res.returncode == 0 and not res.stderr.strip()
    make("sil_host", work)
    same = run(["./sil_host"], work) == res.stdout
    fig = (
        f"SIL clean under {SANITIZE}"
        if clean
        else "sanitizer report: "
        + (res.stderr.strip().splitlines() or [f"exit {res.returncode}"])[0][:160]
    )
    return Check(name, clean and same, fig + ("" if same else "; output differs"), {})


def check_sanitizers(work: Path) -> Check:
    """The sanitizers check on the export in ``work`` (:func:`_sanitizers`); not run
    without make and gcc.

    Parameters
    ----------
    work : Path
        The build folder holding the export's files, with ``sil_main.c`` and the plant.

    Returns
    -------
    Check
        Passed or failed with its figure; "not run" (``passed`` None, ``missing`` set) when
        a tool is missing; failed with the tool's message when a tool fails
        (:func:`epid.codegen.toolchain.guard`).
        Also "not run" when AddressSanitizer cannot reserve its shadow memory (an
        address-space limit).
    """
    return not_run("sanitizers", "make", "gcc") or guard("sanitizers", lambda: _sanitizers(work))
