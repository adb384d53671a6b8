r"""The real-time check: a bound on the cycles of the worst controller step on the target.

What is measured
----------------
The Cortex-M4F object as the firmware gets it (arm-none-eabi-gcc -Os) runs the sequence of
:func:`epid.codegen.cycles.worst_path_ops` (the back-to-back input, then a ladder of moves
from 2 counts to 200 mm) on qemu's mps2-an386, with the translation log and the execution
log (``-d in_asm,exec,nochain``): each translated block is printed once with its
instructions, each execution of a block once. Every call of ``NAME_ctrl_step`` is summed
on its own, from its entry to the first block back in ``main``: its instructions, and the
bound on its cycles.

The cycle bound
---------------
Each executed instruction is charged its *worst* cycle count on the Cortex-M4 (ARM
Cortex-M4 Technical Reference Manual r0p1, "Processor instruction timings" and the FPU's
"FPU instruction set" table), plus ``[target] wait_states`` for its fetch:

==================================  ==========================================================
every branch (B, BL, BX, CBZ, ...)  1 + P with P = 3, the longest pipeline refill, taken or not
TBB / TBH                           2 + P = 5
LDR*, STR*, VLDR, VSTR              2 (no pipelining of neighbouring loads assumed); LDRD /
                                    STRD and VLDR.64 3; a load into PC 2 + P
LDM, STM, PUSH, POP, VLDM, VSTM,    1 + N for N registers (a double register counts 2), + P
VPUSH, VPOP                         when PC is loaded
SDIV, UDIV                          12 (the TRM's 2-12, at its worst)
MLA, MLS, long multiplies           2
VDIV.F32, VSQRT.F32                 14
VMLA, VMLS, VNMLA, VNMLS, VFMA, ... 3
VMOV of two core registers          2
anything else                       1 (conditional instructions that fail still cost theirs)
==================================  ==========================================================

So the bound is at least the true count on the core whatever the branches did, the
divisions took or the loads overlapped: cycles <= sum(c_max(op) + W). What it does not
cover: interrupts that preempt the step, and a flash accelerator or cache that misses by
more than ``wait_states`` per instruction (give the part's full wait states, or run the
step from RAM). The share of the sample period is ``bound / (clock_hz * T)``; the check
passes when it is at most ``[target] cpu_share_max`` (default 10 %).

Why a bound and not the instruction count: on the paper's drive the adaptive law's worst
step is about 3200 instructions on the M4F, about 0.2 % of its 10 ms at 168 MHz; the
instruction budgets of ``bench/bench_instructions.py`` are efficiency goals, and a user's
verdict never fails on them (unless ``[target] instructions_max`` sets a budget).
"""

from __future__ import annotations

import re
import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from epid.codegen.verdict import Check
    from epid.laws.registry import Law, LawParams
    from epid.params import Project

__all__ = [
    "PIPELINE_REFILL",
    "StepCosts",
    "check_realtime",
    "instruction_cycles",
    "parse_trace",
    "realtime_figure",
    "target_costs",
]

#: P of the TRM: the most cycles a branch's pipeline refill takes on the Cortex-M4.
PIPELINE_REFILL = 3

_CONDS = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt",
          "gt", "le", "al")  # fmt: skip
_BRANCHES = {"b", "bl", "blx", "bx", "cbz", "cbnz"}
_MULTI = ("ldm", "stm", "push", "pop", "vldm", "vstm", "vpush", "vpop")
_FP_MAC = {"vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"}
_KNOWN = _BRANCHES | _FP_MAC | {"vdiv", "vsqrt", "vldr", "vstr", "vmov", "sdiv", "udiv",
                                "mla", "mls", "smull", "umull", "smlal", "umlal", "tbb", "tbh",
                                "ldrd", "strd"}  # fmt: skip


def _base(mnemonic: str) -> tuple[str, str]:
    """(the mnemonic without width, data type and condition, its data type)."""
    m = mnemonic.lower()
    for w in (".w", ".n"):
        m = m.removesuffix(w)
    m, _, dtype = m.partition(".")
    if m[-2:] in _CONDS and (m[:-2] in _KNOWN or m[:-2].startswith(("ldr", "str"))):
        m = m[:-2]
    return m, dtype


def _registers(operands: str) -> tuple[int, bool]:
    """(how many registers the list ``{...}`` of ``operands`` names, a double as 2; PC in it)."""
    inner = operands[operands.find("{") + 1 : operands.find("}")] if "{" in operands else ""
    n, pc = 0, False
    for part in (p.strip() for p in inner.split(",") if p.strip()):
        lo, _, hi = part.partition("-")
        width = 2 if lo.startswith("d") else 1
        if hi:
            n += width * (int(hi[1:]) - int(lo[1:]) + 1)
        else:
            n += width
        pc |= part == "pc"
    return n, pc


def instruction_cycles(mnemonic: str, operands: str = "") -> int:
    """The most cycles one instruction takes on the Cortex-M4 (module docstring's table),
    without wait states. ``mnemonic`` and ``operands`` as qemu's disassembler prints them
    (``ldr.w``, ``vdiv.f32``, ``pop {r4, pc}``).

    Parameters
    ----------
    mnemonic : str
        The instruction's mnemonic, with width, data type and condition suffixes.
    operands : str
        Its operands (the register list and a PC destination matter).

    Returns
    -------
    int, cycles
        The worst case, at least 1.
    """
    m, dtype = _base(mnemonic)
    first = operands.split(",", 1)[0].strip().lower()
    P = PIPELINE_REFILL
    if m in _BRANCHES:
        return 1 + P
    if m in ("tbb", "tbh"):
        return 2 + P
    if m.startswith(_MULTI):
        n, pc = _registers(operands)
        return 1 + n + (P if pc else 0)
    if m in ("ldrd", "strd") or (m == "vldr" and dtype == "64"):
        return 3
    if m.startswith(("ldr", "str")) or m in ("vldr", "vstr"):
        return 2 + (P if m.startswith("ldr") and first == "pc" else 0)
    if m in ("sdiv", "udiv"):
        return 12
    if m in ("vdiv", "vsqrt"):
        return 14
    if m in _FP_MAC:
        return 3
    if m in ("mla", "mls", "smull", "umull", "smlal", "umlal"):
        return 2
    if m == "vmov" and sum(o.strip().startswith("r") for o in operands.split(",")) >= 2:
        return 2
    if first == "pc":  # an instruction that writes PC is a branch
        return 1 + P
    return 1


@dataclass(frozen=True)
class StepCosts:
    """Every step call of the Cortex-M4F build: its instructions and its cycle bound (at
    ``wait_states``), the worst call (by the bound) and where its cycles went."""

    instructions: tuple[int, ...]
    cycles: tuple[int, ...]
    wait_states: int
    worst_step: int
    worst_functions: tuple[tuple[str, int], ...]
    build: str = "Cortex-M4F arm-none-eabi-gcc -Os, qemu"

    @property
    def worst_cycles(self) -> int:
        return self.cycles[self.worst_step]

    @property
    def worst_instructions(self) -> int:
        return max(self.instructions)

    @property
    def median_instructions(self) -> float:
        return float(statistics.median(self.instructions))


_BLOCK = re.compile(r"^0x([0-9a-f]+):\s+(?:[0-9a-f]{4}\s)+\s*(\S+)\s*(.*)$")


def parse_trace(lines: Any, entry: int, main: tuple[int, int], wait_states: int) -> StepCosts:
    """The step calls of a qemu log (``-d in_asm,exec,nochain``; ``lines`` iterates it).

    ``entry`` is the address of ``NAME_ctrl_step``, ``main`` (start, size) the harness's
    ``main``: a call runs from a block at ``entry`` to the first block back in ``main``.

    Parameters
    ----------
    lines : iterable of str
        The log's lines.
    entry : int
        The address of ``NAME_ctrl_step``.
    main : (int, int)
        Start address and size [bytes] of ``main``.
    wait_states : int, cycles
        Added to every instruction for its fetch (``[target] wait_states``).

    Returns
    -------
    StepCosts
        Instructions and cycle bound per call, the worst call (by the bound) and its cycles
        by symbol.

    Raises
    ------
    ValueError
        When the log executes a block it never showed, or holds no step call.
    """
    blocks: dict[tuple[int, str], tuple[int, int]] = {}  # (pc, flags) -> (insns, cycles)
    pending: dict[int, tuple[int, int]] = {}  # pc -> (insns, cycles) of a new translation
    cur: list[int] | None = None  # [instructions, cycles]
    where: Counter = Counter()
    per_insn: list[int] = []
    per_cyc: list[int] = []
    per_where: list[Counter] = []
    block_pc, n_ins, n_cyc = -1, 0, 0
    main_lo, main_hi = main[0], main[0] + main[1]
    # a Trace line's text from its "[" (pc, flags, symbol) -> (pc, cost, symbol): a block's
    # cost is fixed once it ran, and the log repeats a few hundred lines 10^5 times
    seen: dict[str, tuple[int, tuple[int, int], str]] = {}
    for line in lines:
        if line.startswith("Trace"):
            if block_pc >= 0:
                pending[block_pc] = (n_ins, n_cyc)
                block_pc = -1
            tail = line[line.find("[") :]
            hit = seen.get(tail)
            if hit is None:
                head, _, sym = tail.partition("] ")
                fields = head[1:].split("/")
                pc, flags = int(fields[1], 16), fields[2]
                cost = blocks.get((pc, flags))
                if cost is None:
                    cost = pending.pop(pc, None)
                    if cost is None:
                        raise ValueError(f"qemu's log executes a block at 0x{pc:x} it never showed")
                    blocks[(pc, flags)] = cost
                hit = seen[tail] = (pc, cost, sym.strip() or f"0x{pc:x}")
            pc, cost, name = hit
            if cur is None:
                if pc != entry:
                    continue
                cur, where = [0, 0], Counter()
            if main_lo <= pc < main_hi:  # back in the harness
                per_insn.append(cur[0])
                per_cyc.append(cur[1])
                per_where.append(where)
                cur = None
                continue
            cur[0] += cost[0]
            cur[1] += cost[1]
            where[name] += cost[1]
        elif line.startswith("IN:"):
            if block_pc >= 0:
                pending[block_pc] = (n_ins, n_cyc)
            block_pc, n_ins, n_cyc = -2, 0, 0
        elif block_pc != -1 and (m := _BLOCK.match(line)):
            if block_pc == -2:
                block_pc = int(m.group(1), 16)
            n_ins += 1
            n_cyc += instruction_cycles(m.group(2), m.group(3)) + wait_states
    if not per_cyc:
        raise ValueError("qemu's log holds no step call")
    worst = int(np.argmax(per_cyc))
    return StepCosts(tuple(per_insn), tuple(per_cyc), wait_states, worst,
                     tuple(per_where[worst].most_common()))  # fmt: skip


def target_costs(work: Path, prefix: str, n_steps: int, wait_states: int) -> StepCosts:
    """Every step call of ``cycles_main.c`` on qemu's Cortex-M4F (arm-none-eabi-gcc -Os).

    Parameters
    ----------
    work : Path
        The build folder: the export's files and ``cycles_main.c``.
    prefix : str
        The C names' prefix (``PREFIX_ctrl_step``).
    n_steps : int
        The step calls the harness makes: the count expected.
    wait_states : int, cycles
        Flash wait states per instruction fetch.

    Returns
    -------
    StepCosts
        As :func:`parse_trace`.

    Raises
    ------
    ToolError
        When a tool fails, the log cannot be parsed, or it does not hold ``n_steps`` calls.
    """
    from epid.codegen.cycles import build_target
    from epid.codegen.toolchain import ToolError, run

    syms = build_target(work, prefix)
    log = work / "cycles_trace.log"
    run(["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none",
         "-semihosting-config", "enable=on,target=native", "-kernel", "cycles.elf",
         "-d", "in_asm,exec,nochain", "-D", log.name], work)  # fmt: skip
    try:
        with log.open() as f:
            costs = parse_trace(f, syms[f"{prefix}_ctrl_step"][0], syms["main"], wait_states)
    except ValueError as exc:
        raise ToolError(str(exc)) from None
    finally:
        log.unlink(missing_ok=True)
    if len(costs.cycles) != n_steps:
        raise ToolError(f"qemu's log holds {len(costs.cycles)} step calls, expected {n_steps}")
    return costs


def realtime_figure(costs: StepCosts, T: float, clock_hz: float, share_max: float,
                    phase: str = "") -> str:  # fmt: skip
    """``1.9 % of T (max 10 %): worst step <= 9301 cycles = 194 us at 48 MHz; 3230
    instructions (median 271) at step 6642 (BRK->PRE ...)``.

    Parameters
    ----------
    costs : StepCosts
        The step calls' costs (:func:`target_costs`).
    T : float, s
        Sampling time.
    clock_hz : float, Hz
        The core clock.
    share_max : float
        The most share of T allowed (0.1: 10 %).
    phase : str
        What the law did at the worst step; empty: not said.

    Returns
    -------
    str
        The check's one-line figure (%, cycles, us, MHz).
    """
    worst_s = costs.worst_cycles / clock_hz
    return (
        f"{100 * worst_s / T:.2g} % of T (max {100 * share_max:g} %): worst step <= "
        f"{costs.worst_cycles} cycles = {worst_s * 1e6:.3g} us at {clock_hz / 1e6:g} MHz; "
        f"{costs.worst_instructions} instructions (median {costs.median_instructions:g}) at "
        f"step {costs.worst_step} of {len(costs.cycles)}" + (f" ({phase})" if phase else "")
    )


def check_realtime(work: Path, law: Law, params: LawParams, ops: list[tuple], prefix: str,
                   project: Project, loaded: bool) -> Check:  # fmt: skip
    """The real-time check (module docstring): the worst step's cycle bound on the
    Cortex-M4F as a share of T at ``[target] clock_hz``, at most ``[target] cpu_share_max``;
    and, where ``[target] instructions_max`` is set, the worst instructions at most that.
    ``law`` is the registry entry of ``params``' law (:class:`epid.laws.registry.Law`).

    Parameters
    ----------
    work : Path
        The build folder holding the export's files (the checks' temporary copy).
    law : epid.laws.registry.Law
        The law's registry entry (its Python reference, for the ladder and the phases).
    params : LawParams
        The law's exported parameters (gains, T [s], limits).
    ops : list of tuple
        The back-to-back input, ``("I", adc)`` and ``("S", adc, ref)`` (ref in m); cut to fit
        :data:`epid.codegen.cycles.MAX_STEPS` with the ladder.
    prefix : str
        The C names' prefix (``PREFIX_ctrl.c``).
    project : Project
        The drive: its plant (T [s], stroke [m]), pressure lag (dead time theta [s]) and
        ``[target]`` settings.
    loaded : bool
        The load case of the export (the load mass on the simulated drive).

    Returns
    -------
    Check
        Passed or failed with its figure; "not run" (``passed`` None, ``missing`` set) when
        a tool is missing; failed with the tool's message when a tool fails
        (:func:`epid.codegen.toolchain.guard`).
        Its values: the worst cycles and time [s], the share of T, the clock [Hz], the
        instructions and where the worst step's cycles went.
    """
    from epid.codegen import cycles
    from epid.codegen.toolchain import guard, not_run
    from epid.codegen.verdict import Check
    from epid.params import Target

    name = "real-time"
    if skipped := not_run(name, "arm-none-eabi-gcc", "qemu-system-arm"):
        return skipped
    target = getattr(project, "target", None) or Target()

    def go() -> Check:
        # at most cycles.MAX_STEPS steps: half for the ladder, its holds shortened, the
        # rest for the back-to-back input, its holds cut (a fast sampling, issue 23)
        half = cycles.MAX_STEPS // 2
        ladder = cycles.worst_path_ops(project, loaded, law, params, max_steps=half)
        n_ladder = sum(op[0] == "S" for op in ladder)
        b2b, cut = cycles.capped(ops, cycles.MAX_STEPS - n_ladder)
        n_b2b = sum(op[0] == "S" for op in b2b)
        seq = b2b + ladder
        (work / "cycles_main.c").write_text(cycles.driver_source(prefix, seq))
        n = sum(op[0] == "S" for op in seq)
        costs = target_costs(work, prefix, n, int(target.wait_states))
        phase = cycles.step_phases(law, params, seq)[costs.worst_step]
        if costs.worst_step >= n_b2b:
            phase += f"; ladder step {costs.worst_step - n_b2b}"
        T = float(params.T)
        worst_s = costs.worst_cycles / target.clock_hz
        share = worst_s / T
        ok = share <= target.cpu_share_max
        fig = realtime_figure(costs, T, target.clock_hz, target.cpu_share_max, phase)
        full = int(round(cycles.LADDER_HOLD / T))
        ladder_hold = max(1, min(full, (cycles.MAX_STEPS // 2) // (2 * len(cycles.LADDER))))
        if cut is not None or ladder_hold < full:
            held = f"back-to-back holds cut to {cut} samples, " if cut is not None else ""
            fig += (
                f"; {held}ladder holds {ladder_hold} samples ({ladder_hold * T * 1e3:.3g} "
                f"ms): at most {cycles.MAX_STEPS} steps traced"
            )
        budget = int(target.instructions_max)
        if budget > 0:
            ok &= costs.worst_instructions <= budget
            fig += f"; instructions at most {budget} ([target] instructions_max)"
        v = {
            "worst_cycles": costs.worst_cycles,
            "worst_time": worst_s,
            "cpu_share": share,
            "cpu_share_max": float(target.cpu_share_max),
            "clock_hz": float(target.clock_hz),
            "wait_states": costs.wait_states,
            "T": T,
            "worst_step": costs.worst_step,
            "worst_phase": phase,
            "worst_instructions": costs.worst_instructions,
            "median_instructions": costs.median_instructions,
            "steps": len(costs.cycles),
            "instructions_max": budget or None,
            "worst_functions": dict(costs.worst_functions),
            "holds_cut": cut,
            "ladder_hold": ladder_hold,
        }
        units = {"worst_cycles": "cycle", "worst_time": "s", "cpu_share": "1",
                 "cpu_share_max": "1", "clock_hz": "Hz", "wait_states": "cycle", "T": "s",
                 "worst_step": "1", "worst_instructions": "instruction",
                 "median_instructions": "instruction", "steps": "1",
                 "instructions_max": "instruction", "worst_functions": "cycle",
                 "holds_cut": "sample", "ladder_hold": "sample"}  # fmt: skip
        return Check(name, ok, fig, v, units)

    return guard(name, go)
