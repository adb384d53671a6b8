"""What the checks need to drive every phase of the improved law (epid 0.1's).

The back-to-back input after the closed-loop run (:func:`sequences`: a piston settling on
its target, then the preload learning driven to both limits, the relaunch brake and the
preload abort), what a sequence covers (:func:`coverage`: samples of each mode and creep
phase, decisions, learned preloads) and the faults that strike in every phase
(:func:`fault_scenarios`). Its registry entry (:mod:`epid.laws.registry`) names them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from epid.codegen.checks.scenarios import Coverage, faults_when
from epid.laws.improved.law import PHASES

if TYPE_CHECKING:
    from epid.laws.improved.law import ImprovedController, ImprovedParams

__all__ = [
    "B2B_PHASES", "FAULT_PHASES", "PHASES", "coverage", "creep_off", "fault_scenarios",
    "learning_ops", "mode_coverage", "phase_of", "relaunch_ops", "room", "sequences",
    "settle_ops",
]  # fmt: skip


def room(params: ImprovedParams) -> int:
    """The counts from mid-stroke (the sequences' target) to the nearer end of what the
    ADC reads inside the stroke: count 1 (0 is the rail fault) or the stroke's last count
    (1023 on the paper's 0.5 m stroke, 19 on a 10 mm one)."""
    per_count = params.K_m * params.K_AD
    mid = int(round(0.5 * params.stroke * per_count))
    return min(mid - 1, int(math.floor(params.stroke * per_count)) - mid)


def creep_off(params: ImprovedParams) -> int:
    """An error in the creep zone, in counts from mid-stroke: halfway from e_out to
    e_near, or to the :func:`room` where the stroke is shorter than e_near both ways
    (33 counts, 8 mm, on the paper's stroke; 12 counts, 2.9 mm, on a 10 mm stroke, where
    8 mm from mid-stroke is beyond the stroke's end: a reference there is a fault, and the
    law's CREEP was "not reached", issue 23)."""
    per_count = params.K_m * params.K_AD
    near = min(params.e_near, room(params) / per_count)
    return max(1, int(round(0.5 * (params.e_out + near) * per_count)))


def learning_ops(params: ImprovedParams, max_cycles: int = 200) -> list[tuple]:
    """A sensor sequence that drives the improved law's preload learning (rule I4) to both
    limits: a bumpless init (e_out + e_near) / 2 short of the target, then creep cycles in
    which the piston never moves (the preload rises by pre_up0, then pre_up_max per cycle,
    up to u_hi), then cycles in which every decision finds it past the target by as much
    (the move model pulls the preload down to u_lo), each continued two cycles into its
    limit; then the relaunch brake, the preload abort and a one-count move
    (:func:`relaunch_ops`). The ADC reads one count away from the target for one sample
    in the middle of each preload (a live sensor's flicker, which no rule of the law
    reacts to): a preload near u_hi for n_pre samples with an ADC that never changes is
    what the stuck-sensor fault must latch on. Python runs the reference
    controller to know where the decisions fall.

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters (SI: m, V; counts in samples).
    max_cycles : int
        The most creep cycles driven towards each limit.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m; :func:`relaunch_ops` last.
    """
    from epid.laws.improved.law import MODE_CREEP, ImprovedController

    k = params.float32_constants()
    per_count = params.K_m * params.K_AD
    ref = float(np.float32(0.5 * params.stroke))
    adc_ref = int(round(ref * per_count))
    off = creep_off(params)  # counts
    cycle = params.n_vent + params.n_pre + params.n_pulse + params.n_brake
    span = float(k["u_hi"] - k["u_lo"])
    step = float(k["pre_step"])
    cycles = min(max_cycles, (int(math.ceil(span / step)) if step > 0 else 0) + 3)
    c = ImprovedController(params)
    ops: list[tuple] = [("I", adc_ref - off)]
    c.init(adc_ref - off)
    for limit, past in ((k["u_hi"], False), (k["u_lo"], True)):
        extra, adc = 2, adc_ref - off
        for _ in range((cycles + 1) * cycle + params.n_still + 2):
            if past and c.mode == MODE_CREEP and c.phase_n == params.n_vent:
                adc = adc_ref + off * c.creep_dir  # the next decision finds it past
            decided = c.mode == MODE_CREEP and c.phase_n == params.n_vent
            mid = c.mode == MODE_CREEP and c.phase_n == params.n_vent + params.n_pre // 2
            a = adc - c.creep_dir if mid else adc  # the flicker (stuck-sensor fault)
            ops.append(("S", a, ref))
            c.step(a, ref)
            if decided and c.u_learn == limit:
                extra -= 1
                if extra < 0:
                    break
    return ops + relaunch_ops(params)


def relaunch_ops(params: ImprovedParams) -> list[tuple]:
    """A sensor sequence through the improved law's relaunch brake (rule I6) and preload
    abort (rule I7), which the closed loop visits only on some drives: a bumpless init
    halfway between e_near and e_far short of the target, ``n_still + 5`` samples at rest
    there (MOVE, the piston stuck), a jump to 0.9 e_coast short (I6 brakes), one count
    toward the target at each of the five decisions after the first (I4's one-count rule),
    then at rest until a creep preload has run ``n_abort_from`` samples, a move of
    ``n_abort`` counts toward the target (I7 brakes) and cycles at rest (nothing learned
    at the first decision after it). The target is at mid-stroke, or as high as the start
    needs on a short stroke (a 30 mm one); on a stroke that does not hold the start's
    error (the paper's windows: about 17.6 mm), where I6 cannot occur, there is none (an
    empty sequence: neither rule is among :data:`B2B_PHASES`). Python runs the reference
    controller to know where the preload and the decisions fall.

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters (SI: m, V; counts in samples).

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m.
    """
    from epid.laws.improved.law import MODE_CREEP, ImprovedController

    per_count = params.K_m * params.K_AD
    far = int(round(0.5 * (params.e_near + params.e_far) * per_count))
    # the target at mid-stroke, or higher where the start would read at or below 0
    adc_ref = max(int(round(0.5 * params.stroke * per_count)), far + 1)
    if adc_ref > math.floor(params.stroke * per_count):
        return []  # the stroke is shorter than the error I6 starts from
    ref = float(np.float32(adc_ref / per_count))
    coast = max(1, int(0.9 * params.e_coast * per_count))
    cycle = params.n_vent + params.n_pre + params.n_pulse + params.n_brake
    c = ImprovedController(params)
    adc = adc_ref - far
    ops: list[tuple] = [("I", adc)]
    c.init(adc)
    seq = [adc] * (params.n_still + 5) + [adc_ref - coast]
    for a in seq:
        ops.append(("S", a, ref))
        c.step(a, ref)
    adc, moved, decisions = adc_ref - coast, False, 0
    for _ in range(9 * cycle):
        creep = c.mode == MODE_CREEP
        if creep and c.phase_n == params.n_vent:  # this step decides
            decisions += 1
            if 2 <= decisions <= 6:
                adc += c.creep_dir  # one count toward the target
        at = params.n_vent + 1 + params.n_abort_from
        if creep and decisions >= 7 and not moved and c.phase_n == at:
            adc, moved = adc + c.creep_dir * params.n_abort, True  # I7
        ops.append(("S", adc, ref))
        c.step(adc, ref)
    return ops


def settle_ops(params: ImprovedParams, hold: int = 20) -> list[tuple]:
    """A piston resting on its target, so the improved law's in-position rule is compared
    whatever the closed-loop run did: a bumpless init on the target, ``n_still + hold``
    samples at rest there (the law must enter HOLD), a push one count beyond ``e_out`` for
    ``hold`` samples (it must leave HOLD), and back to rest.

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters (SI: m; counts in samples).
    hold : int
        Samples beyond ``n_still`` at rest, and of the push, in samples.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m.
    """
    per_count = params.K_m * params.K_AD
    adc_ref = int(round(0.5 * params.stroke * per_count))
    ref = float(np.float32(adc_ref / per_count))
    push = int(math.ceil(params.e_out * per_count)) + 1
    rest = [("S", adc_ref, ref)] * (params.n_still + hold)
    return [("I", adc_ref), *rest, *[("S", adc_ref + push, ref)] * hold, *rest]


def sequences(params: ImprovedParams) -> list[tuple]:
    """The back-to-back input after the closed-loop run: :func:`settle_ops`, then
    :func:`learning_ops` (which ends with :func:`relaunch_ops`).

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits, ``("S", adc, ref)`` steps (ADC counts,
        reference in m).
    """
    return settle_ops(params) + learning_ops(params)


#: The phases the back-to-back sequence must contain for the improved law.
B2B_PHASES = ("MOVE", "HOLD", "preload", "pulse", "brake")


def phase_of(c: ImprovedController) -> str:
    """The phase (:data:`PHASES`) the improved law's reference controller ``c`` is in.

    Parameters
    ----------
    c : ImprovedController
        The law's reference controller, after a step.

    Returns
    -------
    str
        ``"MOVE"``, ``"HOLD"``, or the creep cycle's ``"vent"``, ``"preload"``, ``"pulse"``
        or ``"brake"``.
    """
    from epid.laws.improved.law import MODE_HOLD, MODE_MOVE

    if c.mode == MODE_MOVE:
        return "MOVE"
    if c.mode == MODE_HOLD:
        return "HOLD"
    p = c.params
    j = c.phase_n - 1 - p.n_vent  # phase_n = k + 1 after the step; 1 after a cycle's end
    if j < 0:
        return "vent"
    if j < p.n_pre:
        return "preload"
    return "pulse" if j < p.n_pre + p.n_pulse else "brake"


def mode_coverage(params: ImprovedParams, ops: list[tuple]) -> dict[str, int]:
    """Samples of each phase (:data:`PHASES`) of the improved law in a sequence, its creep
    decisions and how many of them changed the learned preload (rule I4).

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters.
    ops : list[tuple]
        Back-to-back ops (``("I", adc)``, ``("S", adc, ref)``), run on a fresh reference.

    Returns
    -------
    dict[str, int]
        Samples per phase, ``creep_decisions`` and ``preload_learned`` (counts).
    """
    from epid.laws.improved.law import ImprovedController

    c = ImprovedController(params)
    counts = dict.fromkeys(PHASES, 0)
    decisions = learned = 0
    for op in ops:
        if op[0] == "I":
            c.init(op[1])
            continue
        before = c.u_learn
        c.step(op[1], float(np.float32(op[2])))
        ph = phase_of(c)
        counts[ph] += 1
        if ph == "preload" and c.phase_n == params.n_vent + 1:  # this step decided
            decisions += 1
            learned += int(c.u_learn != before)
    counts["creep_decisions"] = decisions
    counts["preload_learned"] = learned
    return counts


def coverage(params: ImprovedParams, ops: list[tuple]) -> Coverage:
    """What ``ops`` covers of the improved law: every phase of :data:`B2B_PHASES` needed.

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters.
    ops : list[tuple]
        The back-to-back ops compared (``("I", adc)``, ``("S", adc, ref)``).

    Returns
    -------
    Coverage
        The counts of :func:`mode_coverage` (samples), :data:`B2B_PHASES` required, the
        figure's text and the learning sequence's sample count.
    """
    cov = mode_coverage(params, ops)
    creep = cov["vent"] + cov["preload"] + cov["pulse"] + cov["brake"]
    learning = sum(op[0] == "S" for op in learning_ops(params))
    units = {key: "sample" for key in PHASES}
    units.update({"creep_decisions": "1", "preload_learned": "1"})
    text = (
        f"; MOVE {cov['MOVE']}, HOLD {cov['HOLD']}, CREEP {creep} (pulse {cov['pulse']}, "
        f"brake {cov['brake']}), {cov['creep_decisions']} creep cycles, preload learned "
        f"{cov['preload_learned']}x"
    )
    return Coverage(cov, B2B_PHASES, text, {"learning_samples": learning},
                    units, f" ({learning} preload learning)")  # fmt: skip


#: The improved law's phases in which a fault must vent both valves (faults check).
FAULT_PHASES = ("HOLD", "vent", "preload", "pulse", "brake")


def fault_scenarios(params: ImprovedParams) -> list[tuple[str, list[tuple], int, int]]:
    """Faults that strike in every phase of the improved law (HOLD and each part of a creep
    cycle; MOVE is the paper's scenarios above): a reference NaN and an ADC at 4095 at
    the step after the one in that phase, the same 5 steps later (latched), and a re-init
    after it. Python runs the reference to find the step (piston held, so the creep
    cycles repeat): the target is the measured position (HOLD) or :func:`creep_off`
    counts beyond it (8 mm on the paper's stroke; inside a shorter one).

    Parameters
    ----------
    params : ImprovedParams
        The law's parameters.

    Returns
    -------
    list[tuple[str, list[tuple], int, int]]
        ``(name, ops, step, flag)`` per scenario: the step index whose fault flags are
        compared and the flag expected there (0 none; -1 with a ``not reached`` name when
        the phase was not reached).
    """
    from epid.laws.improved.law import ImprovedController

    per_count = params.K_m * params.K_AD
    adc0 = int(round(0.5 * params.stroke * per_count))
    off = creep_off(params)
    n = params.n_still + 3 + params.n_vent + params.n_pre + params.n_pulse + params.n_brake
    out = []
    for phase in FAULT_PHASES:
        ref = float(np.float32((adc0 + (0 if phase == "HOLD" else off)) / per_count))

        def reached(c: ImprovedController, phase: str = phase) -> bool:
            return phase_of(c) == phase and (phase != "vent" or c.phase_n > 1)

        where = f"{'CREEP ' if phase != 'HOLD' else ''}{phase}"
        out += faults_when(ImprovedController(params), adc0, ref, n, reached, where)
    return out
