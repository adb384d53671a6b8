"""The instructions of every controller step (host callgrind, qemu single-step): a
benchmark's figure (``bench/bench_instructions.py``), not one of ``--check``'s.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from epid.codegen.toolchain import guard, have, not_run
from epid.codegen.verdict import Check
from epid.laws.registry import Law

if TYPE_CHECKING:
    from epid.codegen.cycles import InstructionLimit
    from epid.laws.registry import LawParams
    from epid.params import Project


def check_instructions(
    work: Path,
    law: Law,
    params: LawParams,
    ops: list[tuple],
    prefix: str,
    limit: InstructionLimit | None = None,
    project: Project | None = None,
    loaded: bool = False,
) -> Check:
    """The instructions of every ``NAME_ctrl_step`` call on ``ops`` (host gcc -O2 under
    callgrind, :mod:`epid.codegen.cycles`), and with ``project`` on the ladder of moves of
    :func:`~epid.codegen.cycles.worst_path_ops` after them: the worst at most ``limit`` (an
    :class:`~epid.codegen.cycles.InstructionLimit`, default the project's or ``law``'s,
    :func:`~epid.codegen.cycles.instruction_limit`), printed beside it
    with the median, the worst step's phase and its functions; the Cortex-M4F -Os count
    (qemu) beside it where arm-none-eabi-gcc and qemu-system-arm exist."""
    from epid.codegen import cycles

    name = "instructions"
    limit = limit or cycles.instruction_limit(law, project)
    if skipped := not_run(name, "gcc", "valgrind"):
        return skipped

    def go() -> Check:
        n_b2b = sum(op[0] == "S" for op in ops)
        seq = ops + (cycles.worst_path_ops(project, loaded, law, params) if project else [])
        (work / "cycles_main.c").write_text(cycles.driver_source(prefix, seq))
        n = sum(op[0] == "S" for op in seq)
        host = cycles.host_counts(work, prefix, n)
        phase = cycles.step_phases(law, params, seq)[host.worst_step]
        if host.worst_step >= n_b2b:
            phase += f"; ladder step {host.worst_step - n_b2b}"
        target, why = None, ""
        if lacking := [t for t in ("arm-none-eabi-gcc", "qemu-system-arm") if not have(t)]:
            why = f"{', '.join(lacking)} not installed"
        else:
            target = cycles.target_counts(work, prefix, n)
        v = {**host.to_dict(), "worst_phase": phase, "limit": limit.limit}
        units = {**host.units(), "limit": "instruction"}
        if target is not None:
            v["cortex_m4"] = target.to_dict()
            units.update({f"cortex_m4.{k}": u for k, u in target.units().items()})
        fig = cycles.instructions_figure(host, limit, phase, target, why)
        return Check(name, host.worst <= limit.limit, fig, v, units)

    return guard(name, go)
