"""``epid export-c --check``: does the controller work on the drive, and does the C do what
the Python reference does?

Every check returns a :class:`Check` (its figure, pass/fail or "not run" when a tool is
missing); :func:`run_checks` runs them all in a temporary copy of the folder (the user's
folder gets no build products) and returns a :class:`Verdict`. In order:

==============  =============================================================================
accuracy        the exported C in closed loop with the C plant of the project (its dead
                time, sensor noise) on Figure 8 and eight moves of 3-200 mm: overshoot and
                settled error at most ``[target] tolerance``, valves quiet at rest
                (:mod:`epid.codegen.checks.accuracy`)
linear loop     (laws with ``gains``) the sampled I-PD loop with the identified dead time is
                stable; its margins are the figure (:mod:`epid.codegen.checks.linear`)
back-to-back    the C controller (host gcc) and the law's Python reference (its registry
                entry, :mod:`epid.laws.registry`) fed the same sensor sequence (a closed-loop
                run that saturates and switches valves): identical DAC counts on >= 99.9 %
                of the samples, never > 1 count apart. The law's own sequences follow the
                closed-loop one, and the input must cover what its entry's ``coverage``
                requires (improved: MOVE, HOLD, the creep preload, pulse and brake;
                adaptive: HOLD, PRE, SUS ended by the brake guard and by the knob, BRK,
                learning, a re-init after it)
SIL             the C closed loop (controller + C plant) against ``epid.sim.closedloop``:
                position within 0.5 mm RMS, the same settled position (tail mean) to one ADC
                count per step, overshoot / settling time / steady-state error within 5 %
                (with a floor of half a count, 0.12 mm, and one sample T for times)
PIL             the back-to-back on qemu's mps2-an386 Cortex-M4F (arm-none-eabi-gcc -Os)
strict          no warning under -std=c99 -Wall -Wextra -Wpedantic -Wconversion
                -Wdouble-promotion -Wshadow -Werror with gcc, clang, arm-none-eabi-gcc;
                cppcheck --enable=warning,style,performance clean; the SIL clean under
                -fsanitize=address,undefined,float-cast-overflow (and its output unchanged)
faults          NaN/inf and out-of-stroke references, ADC stuck at 0 or 4095, a frozen
                mid-range ADC while the reference moves, ADC beyond the stroke, step before
                init: outputs in range, both valves vented and the right flag latched until
                init; C and Python agree on every output; the law's own (its registry
                entry's ``faults``) in every phase of the law; and every case again with the
                controller built with -Ofast (flags and the safe state); the scenarios
                sized from the project (the stuck window from T and n_stuck, a live
                sensor where a held piston would trip the stuck fault first, the span
                the ADC reads: :mod:`epid.codegen.checks.faults`)
footprint       the controller object for the Cortex-M4F: flash (text + data) and RAM (state
                + data + bss) at most a quarter of ``[target] flash`` / ``ram``, or the
                project's ``text_max`` / ``state_max`` (:func:`footprint_limits`)
real-time       a bound on the cycles of the worst step on the Cortex-M4F as a share of T at
                ``[target] clock_hz``, at most ``cpu_share_max``
                (:mod:`epid.codegen.checks.realtime`)
==============  =============================================================================

The instruction counts of :mod:`epid.codegen.cycles` (host callgrind, qemu single-step) and
the laws' goals are a benchmark (``bench/bench_instructions.py``), not a check.

A :class:`Verdict` says what ran: :meth:`Verdict.summary` is the one line every output
shows (``8 passed, 2 not run (install: apt-get install clang cppcheck)``), the same in
``epid export-c --check``, ``epid demo`` / ``epid run`` and report.html (:func:`tally` for
the checks of several exports). A check not run (its tool missing, ``--no-pil``) is not a
failure, unless ``require_all`` (``--require-all``) asks for every check.

Tools run through :func:`epid.codegen.toolchain.run` with argument lists and timeouts
(never a shell).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

# the front: the checks' public names, imported from here by the CLI, the chain and tests
from epid.codegen.checks.accuracy import check_accuracy
from epid.codegen.checks.b2b import (
    B2B_MATCH,
    B2B_MAX_DIFF,
    both_valves,
    check_b2b,
    check_pil,
    compare_dacs,
    outputs_in_range,
    parse_b2b,
    python_outputs,
    sequence_figures,
)
from epid.codegen.checks.faults import FAST_MATH, check_faults, fault_scenarios, stuck_scenarios
from epid.codegen.checks.footprint import (
    MEMORY_SHARE,
    FootprintLimits,
    check_footprint,
    footprint_figure,
    footprint_limits,
    law_footprint,
    state_size,
    target_size,
)
from epid.codegen.checks.instructions import check_instructions
from epid.codegen.checks.linear import check_linear
from epid.codegen.checks.realtime import check_realtime
from epid.codegen.checks.sanitizers import SANITIZE
from epid.codegen.checks.scenarios import Coverage, faults_in_phase, faults_when
from epid.codegen.checks.sil import SIL_REL, SIL_RMS, check_sil, read_sil_csv, sil_trajectory
from epid.codegen.checks.strict import check_strict
from epid.codegen.toolchain import ToolError, guard, have, make, not_run, run
from epid.codegen.verdict import TOOL_PACKAGES, Check, Tally, Verdict, install_hint, tally
from epid.laws.registry import Law, LawParams

if TYPE_CHECKING:
    from epid.params import Project
    from epid.sim.results import Trajectory

__all__ = [
    "B2B_MATCH", "B2B_MAX_DIFF", "FAST_MATH", "MEMORY_SHARE", "SANITIZE", "SIL_REL", "SIL_RMS",
    "TOOL_PACKAGES", "Check", "Coverage", "FootprintLimits", "Tally", "ToolError", "Verdict",
    "both_valves", "check_accuracy", "check_b2b", "check_faults", "check_footprint",
    "check_instructions", "check_linear", "check_pil", "check_realtime", "check_sil",
    "check_count", "check_strict", "compare_dacs",
    "fault_scenarios", "faults_in_phase", "faults_when", "footprint_figure", "footprint_limits",
    "guard", "have", "install_hint", "law_footprint", "make", "not_run", "outputs_in_range",
    "parse_b2b", "python_outputs", "read_sil_csv", "run", "run_checks", "sequence_figures",
    "sil_trajectory", "state_size", "stuck_scenarios", "tally", "target_size",
]  # fmt: skip


def check_count(law: Law) -> int:
    """How many :class:`Check` :func:`run_checks` returns for ``law`` (a progress bar's
    count): accuracy, the linear loop (a law with ``gains``), back-to-back, SIL, PIL (run
    or not), one strict check per compiler, cppcheck, sanitizers, faults, footprint and
    real-time."""
    from epid.codegen.checks.strict import COMPILERS

    return 4 + bool(law.gains) + len(COMPILERS) + 2 + 3


def run_checks(files: dict[str, str], project: Project, traj: Trajectory | None,
               params: LawParams, prefix: str, case: str, pil: bool = True,
               progress: Callable[[Check, float], None] | None = None,
               law: Law | None = None) -> Verdict:  # fmt: skip
    """All checks on the rendered ``files`` (name -> text), in a temporary folder.

    ``law`` is the registry entry the export was made with (the one of ``params.law``
    when None); every check is given it. ``pil`` False leaves PIL not run (``--no-pil``).
    ``progress``, if given, is called with each :class:`Check` as it finishes (and its
    seconds).

    Parameters
    ----------
    files : dict of str to str
        The exported files, name -> text (the C, the headers, the Makefile and the test
        drivers), written into the temporary folder.
    project : Project
        The drive (its plant, target and tolerances).
    traj : Trajectory | None
        The Python closed-loop trajectory of :func:`epid.codegen.export.export_c` (x, x_ref
        [m] at t [s]): the back-to-back's sensor sequence and the SIL's reference.
    params : LawParams
        The law's exported parameters (gains, limits, T).
    prefix : str
        The C names' prefix.
    case : str
        ``"unloaded"`` or ``"loaded"`` (with ``-<law>``): the load case, and the verdict's name.
    pil : bool
        Run PIL on qemu (False: ``--no-pil``, PIL not run).
    progress : callable | None
        Called as ``progress(check, seconds)`` as each check finishes; None: not called.
    law : Law | None
        The law's registry entry; None: that of ``params``.

    Returns
    -------
    Verdict
        One :class:`Check` per check in the module docstring's order; a missing tool makes
        its check "not run", a failing tool a failed check.
    """
    import time

    from epid.codegen.export import b2b_ops
    from epid.laws.registry import law_of

    law = law or law_of(params)
    loaded = case.startswith("loaded")  # the case: "loaded" or "unloaded" (and -law)
    ops = b2b_ops(project, traj, params)
    checks: list[Check] = []

    def add(*made: Check, t0: float) -> None:
        dt = time.monotonic() - t0
        for c in made:
            checks.append(c)
            if progress is not None:
                progress(c, dt / len(made))

    with tempfile.TemporaryDirectory(prefix="epid-check-") as tmp:
        work = Path(tmp)
        for n, text in files.items():
            (work / n).write_text(text, encoding="utf-8")
        steps: list[Callable[[], Check | list[Check]]] = [
            lambda: check_accuracy(work, project, params, prefix, loaded),
        ]
        if law.gains:
            steps.append(lambda: check_linear(project, params, loaded))
        steps += [
            lambda: check_b2b(work, law, params, ops),
            lambda: check_sil(work, project, traj),
            (lambda: check_pil(work, law, params, ops)) if pil
            else (lambda: Check("PIL", None, "not run: --no-pil")),
            lambda: check_strict(work),
            lambda: check_faults(work, law, params),
            lambda: check_footprint(work, prefix, footprint_limits(law.name, project)),
            lambda: check_realtime(work, law, params, ops, prefix, project, loaded),
        ]  # fmt: skip
        for step in steps:
            t0 = time.monotonic()
            made = step()
            add(*(made if isinstance(made, list) else [made]), t0=t0)
    return Verdict(case, checks)
