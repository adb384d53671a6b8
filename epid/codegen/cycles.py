"""Instructions per controller step, call by call: what the ``instructions`` check measures.

Every call of ``NAME_ctrl_step`` on a long sensor sequence is counted on its own, from the
entry of the function to its return (not a total divided by the calls), and the check
judges the worst one. Two builds are counted, from one harness (``cycles_main.c``: the
sequence in constant arrays, no stdio):

host    x86-64 gcc -O2 (the Makefile's host flags, ``-g`` added: it does not change the code)
        under valgrind's callgrind: ``--toggle-collect=NAME_ctrl_step`` counts only inside
        the call and ``--dump-after=NAME_ctrl_step`` writes one profile per call (a few
        thousand calls take about a second). The limit applies to this figure: callgrind is
        the tool issue 10 names, it runs wherever valgrind does, and it is exact.
target  the Cortex-M4F object as the firmware gets it (arm-none-eabi-gcc -Os), run on qemu's
        mps2-an386 with one instruction per translation block (``-singlestep``) and the
        execution log (``-d exec,nochain``): one log line per executed instruction, from the
        call's entry to the first instruction back in ``main``. Shown beside the host's
        figure where the tools exist. Instructions, not cycles: a float division or a taken
        branch costs the M4 more than one cycle.

Where the worst call's instructions went: on the host each of its source lines is put into
the C function whose body holds it (``-O2`` inlines the small ones into their callers, but
the line table keeps their lines); on the target, the symbol qemu names for each
instruction. Which part of the law the worst step was in comes from the Python reference
run on the same sequence (:func:`step_phases`).

The sequence (:func:`worst_path_ops`) is the back-to-back one (the closed-loop run and the
law's own mode sequences) followed by a ladder of moves from 2 counts to 200 mm, each rung
after a re-init, so that the first jump of every size and the first learning of the law's
table (the longest path of the adaptive law) are counted too.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.codegen.callgrind import function_spans, parse_callgrind
from epid.laws.registry import Law, LawParams

if TYPE_CHECKING:
    from epid.params import Project
    from epid.sim.plant import SimConfig

__all__ = [
    "Counts",
    "InstructionLimit",
    "MAX_STEPS",
    "capped",
    "driver_source",
    "function_spans",
    "host_counts",
    "instruction_limit",
    "instructions_figure",
    "parse_callgrind",
    "step_phases",
    "target_counts",
    "worst_path_ops",
]

#: The ladder of moves of :func:`worst_path_ops` [m]; 0 stands for two ADC counts.
LADDER = (0.0, 1e-3, 3e-3, 10e-3, 30e-3, 100e-3, 200e-3)
LADDER_HOLD = 2.5  # s, each reference of the ladder
#: The most steps the target's cycle count traces (:func:`capped`): qemu logs every
#: translation block of every step (~3000 steps/s here) and the driver's sequence must
#: fit the board's 4 MiB of flash (issue 23: at T = 0.1 ms the 705 000 steps of the
#: back-to-back input and the ladder overflowed it by 0.7 MB, after ~130 s).
MAX_STEPS = 40_000


@dataclass(frozen=True)
class InstructionLimit:
    """The most instructions one step may take (worst case, host gcc -O2, callgrind) and
    where that number came from."""

    limit: int
    source: str = "default"


def instruction_limit(law: Law, project: Project | None = None) -> InstructionLimit:
    """The project's ``[target] instructions_max`` where set (non-zero), else ``law``'s
    goal for ``bench/bench_instructions.py``: its registry entry's ``instructions``
    (:mod:`epid.laws.registry`: paper 150 and improved 250, their worst measured, 101 and
    177 on the paper's drive, README, with a margin of about 40 %; adaptive 1000, issue 18).
    A benchmark's limit: a user's check is the real-time one
    (:mod:`epid.codegen.checks.realtime`).

    Parameters
    ----------
    law : Law
        The law's registry entry (:mod:`epid.laws.registry`).
    project : Project | None
        Its ``[target] instructions_max``, if any; None: the law's goal.

    Returns
    -------
    InstructionLimit
        The most instructions per step and where the number came from.
    """
    target = getattr(project, "target", None)
    if target is not None and getattr(target, "instructions_max", 0) > 0:
        return InstructionLimit(int(target.instructions_max), "project [target] instructions_max")
    return InstructionLimit(law.instructions, f"goal of the {law.name} law")


@dataclass(frozen=True)
class Counts:
    """Instructions of every step call of one build: ``per_call`` (in the order of the
    steps), the worst call's index and where its instructions went (function, count),
    most first. ``build`` says what was counted."""

    build: str
    per_call: tuple[int, ...]
    worst_step: int
    worst_functions: tuple[tuple[str, int], ...]

    @property
    def worst(self) -> int:
        return self.per_call[self.worst_step]

    @property
    def median(self) -> float:
        return float(statistics.median(self.per_call))

    def to_dict(self) -> dict[str, Any]:
        return {
            "build": self.build,
            "steps": len(self.per_call),
            "worst": self.worst,
            "median": self.median,
            "mean": float(np.mean(self.per_call)),
            "worst_step": self.worst_step,
            "worst_functions": dict(self.worst_functions),
        }

    def units(self) -> dict[str, str]:
        return {"steps": "1", "worst": "instruction", "median": "instruction",
                "mean": "instruction", "worst_step": "1",
                "worst_functions": "instruction"}  # fmt: skip


# ------------------------------------------------------------------------- the harness


def _rows(values: list[str], per: int) -> str:
    return ",\n    ".join(", ".join(values[i : i + per]) for i in range(0, len(values), per))


def driver_source(prefix: str, ops: list[tuple], version: str = "") -> str:
    """``cycles_main.c`` for ``ops`` (``("I", adc)`` and ``("S", adc, ref)``, as the b2b).

    Parameters
    ----------
    prefix : str
        The C names' prefix (``PREFIX_ctrl.c``, ``PREFIX_ctrl_step``).
    ops : list of tuple
        The sensor sequence, as the back-to-back's: ``("I", adc)`` an init with the ADC
        count, ``("S", adc, ref)`` a step with the count and the reference [m].
    version : str
        The epid version written into the file; empty: this epid's.

    Returns
    -------
    str
        The C source: the sequence in constant arrays (counts as uint16_t, references as the
        bits of their float32), no stdio.
    """
    from epid import __version__
    from epid.codegen.export import fill

    op = ["0" if o[0] == "I" else "1" for o in ops]
    # the C takes the count as uint16_t: as b2b_main.c's (uint16_t) cast (a closed loop's
    # count beyond 65535, a sensor spanning more than the ADC, was a -Werror overflow here)
    adc = [f"{int(o[1]) & 0xFFFF}u" for o in ops]
    ref = [
        "0x00000000u" if o[0] == "I" else f"0x{int(np.float32(o[2]).view(np.uint32)):08x}u"
        for o in ops
    ]
    return fill("cycles_main.c", {
        "prefix": prefix, "version": version or __version__, "n_ops": str(len(ops)),
        "op": _rows(op, 30), "adc": _rows(adc, 14), "ref": _rows(ref, 8),
    })  # fmt: skip


def host_counts(work: Path, prefix: str, n_steps: int) -> Counts:
    """Every step call of ``cycles_main.c`` in ``work``, host gcc -O2, under callgrind.

    Parameters
    ----------
    work : Path
        The build folder: the export's files and ``cycles_main.c`` (:func:`driver_source`).
    prefix : str
        The C names' prefix (``PREFIX_ctrl.c``, ``PREFIX_ctrl_step``).
    n_steps : int
        The step calls the harness makes (the ``S`` ops): the count expected.

    Returns
    -------
    Counts
        Instructions per call, the worst call and its instructions by C function.

    Raises
    ------
    ToolError
        When a tool fails or the profiles do not hold ``n_steps`` calls.
    """
    from epid.codegen.toolchain import WARN, ToolError, run

    src = f"{prefix}_ctrl.c"
    warn = [w for w in WARN if w != "-Werror"]
    run(["gcc", *warn, "-O2", "-g", "-ffp-contract=off", "-Wl,-z,now", "-o", "cycles_host",
         "cycles_main.c", src, "-lm"], work)  # fmt: skip
    out = work / "callgrind"
    out.mkdir(exist_ok=True)
    for old in out.glob("cg.out*"):
        old.unlink()
    step = f"{prefix}_ctrl_step"
    run(["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--toggle-collect={step}",
         f"--dump-after={step}", "--compress-strings=no", "--compress-pos=no",
         f"--callgrind-out-file={out / 'cg.out'}", "./cycles_host"], work)  # fmt: skip
    dumps = sorted(
        (p for p in out.glob("cg.out.*") if p.suffix[1:].isdigit()),
        key=lambda p: int(p.suffix[1:]),
    )
    if len(dumps) != n_steps:
        raise ToolError(f"callgrind wrote {len(dumps)} profiles for {n_steps} steps")
    totals = []
    for p in dumps:
        with p.open() as f:
            totals.append(next(int(ln.split()[1]) for ln in f if ln.startswith("summary:")))
    worst = int(np.argmax(totals))
    spans = function_spans((work / src).read_text())
    _, by = parse_callgrind(dumps[worst].read_text(), src, spans)
    return Counts("host x86-64 gcc -O2, callgrind", tuple(totals), worst,
                  tuple(by.most_common()))  # fmt: skip


# ----------------------------------------------------------------------- target count


def _symbols(elf: Path, work: Path) -> dict[str, tuple[int, int]]:
    from epid.codegen.toolchain import run

    out = {}
    for line in run(["arm-none-eabi-nm", "-S", elf.name], work).splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = (int(parts[0], 16), int(parts[1], 16))
    return out


def _qemu_trace(work: Path, elf: str, log: str) -> None:
    """Run ``elf`` on mps2-an386 with one instruction per block and the execution log
    (``-singlestep`` on qemu before 8.1, ``-accel tcg,one-insn-per-tb=on`` after)."""
    from epid.codegen.toolchain import ToolError, run

    base = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none",
            "-semihosting-config", "enable=on,target=native", "-kernel", elf,
            "-d", "exec,nochain", "-D", log]  # fmt: skip
    try:
        run([*base, "-singlestep"], work)
    except ToolError:
        run([*base, "-accel", "tcg,one-insn-per-tb=on"], work)


def build_target(work: Path, prefix: str) -> dict[str, tuple[int, int]]:
    """``cycles.elf``: ``cycles_main.c`` and the controller for qemu's Cortex-M4F as the
    firmware gets it (arm-none-eabi-gcc -Os); its symbols (name -> address, size)."""
    from epid.codegen.toolchain import ARM_ARCH, WARN, run

    run(["arm-none-eabi-gcc", *WARN, *ARM_ARCH, "-Os", "-ffp-contract=off", "-nostartfiles",
         "--specs=nosys.specs", "-T", "mps2_an386.ld", "-o", "cycles.elf", "startup_mps2.s",
         "cycles_main.c", f"{prefix}_ctrl.c"], work)  # fmt: skip
    return _symbols(work / "cycles.elf", work)


def target_counts(work: Path, prefix: str, n_steps: int) -> Counts:
    """Every step call of ``cycles_main.c`` on qemu's Cortex-M4F (arm-none-eabi-gcc -Os).

    Parameters
    ----------
    work : Path
        The build folder: the export's files (with the mps2 startup and linker script) and
        ``cycles_main.c``.
    prefix : str
        The C names' prefix (``PREFIX_ctrl.c``, ``PREFIX_ctrl_step``).
    n_steps : int
        The step calls the harness makes (the ``S`` ops): the count expected.

    Returns
    -------
    Counts
        Instructions per call, the worst call and its instructions by symbol.

    Raises
    ------
    ToolError
        When a tool fails or qemu's trace does not hold ``n_steps`` calls.
    """
    from epid.codegen.toolchain import ToolError

    syms = build_target(work, prefix)
    entry = syms[f"{prefix}_ctrl_step"][0]
    main_lo, main_n = syms["main"]
    log = work / "cycles_trace.log"
    _qemu_trace(work, "cycles.elf", log.name)
    per_call: list[int] = []
    where: list[Counter] = []
    cur: Counter | None = None
    with log.open() as f:
        for line in f:
            if not line.startswith("Trace"):
                continue
            head, _, sym = line.partition("] ")
            pc = int(head.split("[", 1)[1].split("/")[1], 16)
            if cur is None:
                if pc != entry:
                    continue
                cur = Counter()
            if main_lo <= pc < main_lo + main_n:  # back in the harness
                per_call.append(sum(cur.values()))
                where.append(cur)
                cur = None
                continue
            cur[sym.strip() or f"0x{pc:x}"] += 1
    log.unlink()
    if len(per_call) != n_steps:
        raise ToolError(f"qemu's trace holds {len(per_call)} step calls, expected {n_steps}")
    worst = int(np.argmax(per_call))
    return Counts("Cortex-M4F arm-none-eabi-gcc -Os, qemu", tuple(per_call), worst,
                  tuple(where[worst].most_common()))  # fmt: skip


# ----------------------------------------------------------------- what the law was doing


def step_phases(law: Law, params: LawParams, ops: list[tuple]) -> list[str]:
    """What ``law`` did at each step of ``ops``, from its Python reference: ``BEFORE->AFTER``
    (the phase or mode), with what the adaptive law's step did beyond that (``jump ended:
    learned, next decided``, ``brake guard``) and ``fault`` where the step flagged one.

    Parameters
    ----------
    law : Law
        The law's registry entry (:mod:`epid.laws.registry`).
    params : LawParams
        The law's parameters, as exported.
    ops : list of tuple
        The sensor sequence, as the back-to-back's: ``("I", adc)`` an init with the ADC
        count, ``("S", adc, ref)`` a step with the count and the reference [m].

    Returns
    -------
    list of str
        One label per ``S`` op (inits give none), in order.
    """
    c = law.make_controller(params)
    out = []
    for op in ops:
        if op[0] == "I":
            c.init(op[1])
            continue
        before = law.phase_name(c)
        flags = c.step(op[1], float(np.float32(op[2])))[2]
        after = law.phase_name(c)
        label = f"{before}->{after}" if before != after else before
        if flags:
            label += ", fault"
        elif law.step_note:
            label += law.call("step_note", before, after, c)
        out.append(label)
    return out


# ------------------------------------------------------------------- the input sequence


def worst_path_ops(project: Project, loaded: bool, law: Law, params: LawParams,
                   config: SimConfig | None = None,
                   max_steps: int | None = None) -> list[tuple]:  # fmt: skip
    """A ladder of moves (:data:`LADDER`: 2 counts, 1 mm ... 200 mm, each up and back down
    about mid-stroke, every reference held :data:`LADDER_HOLD` s) in closed loop with the
    Python reference of ``law`` on the simulated drive; a re-init (``I``) before each rung, so
    that every rung's first jump decides on, and learns into, a fresh table. ``config``: the
    simulator's settings (default :class:`~epid.sim.plant.SimConfig`). ``max_steps``: the
    holds are shortened (in samples) so the ladder has at most that many steps.

    Parameters
    ----------
    project : Project
        The drive (its plant: T [s], stroke [m], K_m [V/m], K_AD [count/V]).
    loaded : bool
        Simulate with the load mass.
    law : Law
        The law's registry entry (:mod:`epid.laws.registry`).
    params : LawParams
        The law's parameters, as exported.
    config : SimConfig | None
        The simulator's settings; None: the default.
    max_steps : int | None
        The most ``S`` steps of the ladder; None: each hold :data:`LADDER_HOLD` s.

    Returns
    -------
    list of tuple
        The ops, ``("I", adc)`` and ``("S", adc, ref)`` (ref in m), as the back-to-back's.
    """
    from epid.sim.plant import Drive, SimConfig

    pl = project.plant
    count = 1.0 / (pl.K_m * pl.K_AD)
    mid = 0.5 * pl.stroke
    hold = max(1, int(round(LADDER_HOLD / pl.T)))
    if max_steps is not None:
        hold = max(1, min(hold, max_steps // (2 * len(LADDER))))
    c = law.make_controller(params)
    drive = Drive(project, loaded=loaded, config=config or SimConfig(), x0=mid)
    ops: list[tuple] = []
    for d in LADDER:
        d = d or 2 * count
        adc = drive.measure()[0]
        ops.append(("I", adc))
        c.init(adc)
        for ref in (mid + d, mid):
            for _ in range(hold):
                adc = drive.measure()[0]
                ops.append(("S", adc, ref))
                a, b, _ = c.step(adc, ref)
                drive.advance(a, b)
    return ops


def capped(ops: list[tuple], max_steps: int) -> tuple[list[tuple], int | None]:
    """``ops`` with every hold (a run of steps with the same reference, between inits) cut
    to its first ``h`` steps, the largest ``h`` that leaves at most ``max_steps`` steps;
    ``(ops, None)`` when they fit as they are. Inits are kept, and so is each hold's start
    (the jump and what follows it).

    Parameters
    ----------
    ops : list of tuple
        The sensor sequence, as the back-to-back's: ``("I", adc)`` an init with the ADC
        count, ``("S", adc, ref)`` a step with the count and the reference [m].
    max_steps : int
        The most ``S`` ops to keep (:data:`MAX_STEPS` for the target count).

    Returns
    -------
    (list of tuple, int | None)
        The ops and the hold length ``h`` they were cut to; ``ops`` itself and None when
        they fit.
    """
    holds: list[list[tuple]] = []
    for op in ops:
        if op[0] == "S" and holds and holds[-1][0][0] == "S" and holds[-1][0][2] == op[2]:
            holds[-1].append(op)
        else:
            holds.append([op])
    lengths = [len(h) for h in holds if h[0][0] == "S"]
    if sum(lengths) <= max_steps:
        return ops, None
    lo, hi = 1, max(lengths)  # the largest h with sum(min(n, h)) <= max_steps
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if sum(min(n, mid) for n in lengths) <= max_steps:
            lo = mid
        else:
            hi = mid - 1
    out: list[tuple] = []
    for h in holds:
        out += h if h[0][0] == "I" else h[:lo]
    return out, lo


def instructions_figure(host: Counts, limit: InstructionLimit, phase: str = "",
                        target: Counts | None = None, why_no_target: str = "") -> str:  # fmt: skip
    """``worst 101 of 150 max (host x86-64 gcc -O2, callgrind) at step 92 (I-PD), median 91,
    1600 steps; in ...; Cortex-M4F -Os (qemu): worst 125, median 109 (limit: ...)``.

    Parameters
    ----------
    host : Counts
        The host's counts (:func:`host_counts`).
    limit : InstructionLimit
        The limit and its source.
    phase : str
        What the law did at the worst step (:func:`step_phases`); empty: not said.
    target : Counts | None
        The Cortex-M4F's counts (:func:`target_counts`); None: not counted.
    why_no_target : str
        Why the target was not counted, said when ``target`` is None; empty: not said.

    Returns
    -------
    str
        The check's one-line figure.
    """
    top = ", ".join(f"{n} {c}" for n, c in host.worst_functions[:4])
    fig = (
        f"worst {host.worst} of {limit.limit} max ({host.build}) at step {host.worst_step}"
        + (f" ({phase})" if phase else "")
        + f", median {host.median:g}, {len(host.per_call)} steps; in {top}"
    )
    if target is not None:
        fig += f"; Cortex-M4F -Os (qemu): worst {target.worst} at step {target.worst_step}, "
        fig += f"median {target.median:g}"
    elif why_no_target:
        fig += f"; Cortex-M4F not counted ({why_no_target})"
    return fig + f" (limit: {limit.source})"
