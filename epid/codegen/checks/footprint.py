"""The footprint check: the controller object's flash and RAM on the Cortex-M4F against the
project's target memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from epid.codegen.toolchain import ARM_ARCH, ToolError, guard, make, not_run, run
from epid.codegen.verdict import Check

if TYPE_CHECKING:
    from epid.params import Project


def state_size(work: Path, prefix: str) -> int:
    """sizeof(NAME_ctrl_state) on the Cortex-M4F (the size of a probe object)."""
    probe = work / "state_probe.c"
    probe.write_text(f'#include "{prefix}_ctrl.h"\n{prefix}_ctrl_state state_probe;\n')
    run(["arm-none-eabi-gcc", *ARM_ARCH, "-std=c99", "-c", "state_probe.c", "-o", "probe.o"], work)
    out = run(["arm-none-eabi-nm", "-S", "probe.o"], work)
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[-1] == "state_probe":
            return int(parts[1], 16)
    raise ToolError("state_probe not found in arm-none-eabi-nm output")


def target_size(work: Path) -> dict[str, int]:
    """text/data/bss of the controller object for the Cortex-M4F (make target)."""
    out = make("target", work)
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0].isdigit():
            return {"text": int(parts[0]), "data": int(parts[1]), "bss": int(parts[2])}
    raise ToolError("no size line in 'make target' output")


#: The share of the part's flash and RAM the controller may take: the rest is the
#: application's (start-up, HAL, communication, the firmware's own state).
MEMORY_SHARE = 0.25


@dataclass(frozen=True)
class FootprintLimits:
    """The most the controller may take on the target, in bytes: ``text`` (flash: code and
    constants) and ``state`` (RAM: the state struct and any static data); ``source`` says
    where each came from. ``flash`` / ``ram`` are the part's memory the shares are of
    (0 when unknown)."""

    text: int
    state: int
    text_source: str = "default"
    state_source: str = "default"
    flash: int = 0
    ram: int = 0


def law_footprint(law: str) -> tuple[int, int]:
    """The (text, state) goals of ``law`` in bytes (its registry entry's ``footprint``,
    :mod:`epid.laws.registry`): ``bench/bench_instructions.py`` reports against them; a
    user's check is judged on the target's memory (:func:`footprint_limits`)."""
    from epid.laws.registry import get

    return get(law).footprint


def footprint_limits(law: str = "", project: Project | None = None) -> FootprintLimits:
    """The footprint limits on ``project``'s target (``[target]``, defaults when None):
    :data:`MEMORY_SHARE` of its ``flash`` and ``ram``, or ``text_max`` / ``state_max``
    where set (non-zero) and smaller. ``law`` is not used: a law's goals are a benchmark
    (:func:`law_footprint`), not a verdict."""
    from epid.params import Target

    target = getattr(project, "target", None) or Target()
    flash, ram = int(target.flash), int(target.ram)
    text, state = int(MEMORY_SHARE * flash), int(MEMORY_SHARE * ram)
    share = f"{MEMORY_SHARE:.0%} of [target]"
    t_src, s_src = f"{share} flash = {flash} B", f"{share} ram = {ram} B"
    if 0 < target.text_max < text:
        text, t_src = int(target.text_max), "project [target] text_max"
    if 0 < target.state_max < state:
        state, s_src = int(target.state_max), "project [target] state_max"
    return FootprintLimits(text, state, t_src, s_src, flash, ram)


def footprint_figure(sizes: dict[str, int], limits: FootprintLimits) -> str:
    """``flash 4065 B (6.2 % of 65536 B, max 16384 B), RAM 80 B (0.49 % of 16384 B, max
    4096 B); text 4065, data 0, bss 0, state 80``."""

    def of(n: int, total: int, most: int) -> str:
        share = f"{100 * n / total:.2g} % of {total} B, " if total else ""
        return f"{n} B ({share}max {most} B)"

    flash, ram = sizes["text"] + sizes["data"], sizes["state"] + sizes["data"] + sizes["bss"]
    return (
        f"flash {of(flash, limits.flash, limits.text)}, RAM {of(ram, limits.ram, limits.state)}"
        f"; Cortex-M4F text {sizes['text']}, data {sizes['data']}, bss {sizes['bss']}, "
        f"state {sizes['state']}"
    )


def check_footprint(work: Path, prefix: str, limits: FootprintLimits | None = None) -> Check:
    """The controller on the Cortex-M4F against ``limits`` (default: the default target's,
    :func:`footprint_limits`): flash (text + data) and RAM (the state + data + bss), each
    printed beside its limit and as a share of the part's memory."""
    name = "footprint"
    limits = limits or footprint_limits()
    if skipped := not_run(name, "make", "arm-none-eabi-gcc"):
        return skipped

    def go() -> Check:
        sz = target_size(work)
        v: dict[str, Any] = {**sz, "state": state_size(work, prefix)}
        flash, ram = v["text"] + v["data"], v["state"] + v["data"] + v["bss"]
        ok = flash <= limits.text and ram <= limits.state
        units = {k: "byte" for k in (*v, "flash_used", "ram_used", "flash_max", "ram_max",
                                     "flash", "ram")}  # fmt: skip
        v.update(flash_used=flash, ram_used=ram, flash_max=limits.text, ram_max=limits.state,
                 flash=limits.flash, ram=limits.ram)  # fmt: skip
        return Check(name, ok, footprint_figure(v, limits), v, units)

    return guard(name, go)
