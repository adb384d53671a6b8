"""The pieces the laws' registry entries build their checks from: what a back-to-back
sequence covers (:class:`Coverage`) and the fault scenarios of one phase
(:func:`faults_in_phase`, :func:`faults_when`).

A leaf module (it imports nothing of epid), so a law's module can use it without an
import circle through the checks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from epid.laws.registry import LawController


@dataclass(frozen=True)
class Coverage:
    """What a back-to-back sequence covers of a law (its registry entry's ``coverage``).

    counts : dict     samples of each phase and counts of events (name -> int)
    required : tuple  the keys that must be non-zero for the check to pass
    text : str        the figure's part that tells it ("; HOLD 120, PRE 40, ...")
    extra : dict      further values for the check's JSON
    units : dict      the unit of each key of ``counts`` and ``extra``
    samples : str     a note after the sample count (" (431 preload learning)")
    """

    counts: dict[str, int]
    required: tuple[str, ...]
    text: str
    extra: dict[str, Any] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    samples: str = ""

    @property
    def missing(self) -> list[str]:
        """The required keys the sequence did not cover."""
        return [k for k in self.required if not self.counts.get(k)]


def faults_in_phase(ops: list[tuple], adc: int, ref: float, where: str) -> list[tuple]:
    """The fault scenarios of one phase of a law, after ``ops`` (an init and the steps that
    left the law in that phase, the piston held at ``adc``, reference ``ref`` [m]): a NaN
    reference and the ADC at 4095 at the next step (the flag expected there and 5 steps
    later, latched), and a re-init after a fault (no flag). The laws' ``faults`` use it."""
    i = len(ops) - 1  # the index of the next step (steps are ops minus the init)
    good = [("S", adc, ref)] * 5
    out = []
    for what, bad, flag in (
        ("ref NaN", ("S", adc, float("nan")), 1),  # epid.controller.FAULT_REF
        ("ADC at 4095", ("S", 4095, ref), 2),  # FAULT_ADC_RAIL
    ):
        seq = [*ops, bad, *good]
        out.append((f"{what} in {where}", seq, i, flag))
        out.append((f"{what} in {where}, latched", seq, i + 5, flag))
    seq = [*ops, ("S", adc, float("nan")), ("I", adc), *good]
    out.append((f"re-init after a fault in {where}", seq, i + 1, 0))
    return out


#: The live sensor of :func:`faults_when`'s second try: one sample one count off every
#: this many samples, fewer than the stuck-sensor fault's least window
#: (:data:`epid.controller.STUCK_N_MIN`, 20 samples), so a held piston on a sensor that
#: still reads its noise never looks frozen.
FLICKER_EVERY = 10
#: epid.controller.FAULT_ADC_STUCK (the laws share the fault bits)
FAULT_STUCK = 16


def _search(controller: LawController, adc: int, ref: float, n: int,
            reached: Callable[[LawController], bool],
            flicker: bool) -> tuple[list[tuple], bool, int]:  # fmt: skip
    """Step ``controller`` from an init at ``adc`` toward ``ref`` for at most ``n`` steps
    until ``reached``: (the ops, reached, the flags it raised on the way). With
    ``flicker`` the ADC reads one count less on every :data:`FLICKER_EVERY`-th step."""
    controller.init(adc)
    ops: list[tuple] = [("I", adc)]
    flags = 0
    for i in range(n):
        a = adc - 1 if flicker and i % FLICKER_EVERY == FLICKER_EVERY - 1 else adc
        ops.append(("S", a, ref))
        flags |= int(controller.step(a, ref)[2])
        if reached(controller):
            return ops, True, flags
    return ops, False, flags


def faults_when(controller: LawController, adc: int, ref: float, n: int,
                reached: Callable[[LawController], bool],
                where: str) -> list[tuple]:  # fmt: skip
    """The fault scenarios of the phase where ``reached(controller)`` holds: a fresh
    ``controller`` is started at ``adc`` and stepped, the piston held, toward ``ref`` [m]
    for at most ``n`` steps until it is there, then :func:`faults_in_phase`.

    A held piston whose ADC never changes is what the stuck-sensor fault
    (:data:`FAULT_STUCK`) is for: where a phase comes later than the fault's window (a
    slow drive: a large viscous friction, a weak valve), the law latches it first and the
    phase is never reached. Then the search is made again, as long, on a live sensor (one
    count of noise every :data:`FLICKER_EVERY` samples, the piston still held). A phase
    reached on neither is one scenario that fails, named ``WHERE: not reached`` (with the
    flags the law raised on the way)."""
    import copy

    fresh = copy.deepcopy(controller)
    ops, ok, flags = _search(controller, adc, ref, n, reached, flicker=False)
    if not ok and flags & FAULT_STUCK:
        ops, ok, flags = _search(fresh, adc, ref, n, reached, flicker=True)
    if ok:
        return faults_in_phase(ops, adc, ref, where)
    why = f" (flags {flags} on the way)" if flags else ""
    return [(f"{where}: not reached{why}", ops, len(ops) - 2, -1)]
