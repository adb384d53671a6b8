"""The adaptive (and combined) law's back-to-back input: sequences of (adc, reference) steps
that drive every phase of the law whatever the closed loop did, sized from the project.

:func:`sequences` is the registry's entry (``"sequences"``): a piston held short of its
target (:func:`held_ops`: HOLD, PRE, SUS to the knob's end, BRK, a jump of nothing learned,
the HOLD window's growth, a re-init), one that runs while the law pushes
(:func:`runaway_ops`: the brake guard ends SUS), jumps on the identified drive
(:func:`moving_ops`), the combined law's MOVE that comes to rest (:func:`move_rest_ops`)
and, at a slow sampling, a guard brake after a MOVE (:func:`guard_after_move_ops`).
:mod:`epid.laws.adaptive.checks` counts what they cover on the reference controller
(:func:`controller_of`, :func:`watch_brakes`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from epid.laws.adaptive.law import AdaptiveController
    from epid.laws.adaptive.params import AdaptiveParams

__all__ = [
    "controller_of",
    "count_of",
    "guard_after_move_ops",
    "has_moves",
    "held_ops",
    "hold_samples",
    "is_combined",
    "jump_off",
    "jump_samples",
    "move_off",
    "move_rest_ops",
    "moving_ops",
    "ref_of",
    "run_speed",
    "runaway_ops",
    "sequences",
    "watch_brakes",
]


def is_combined(params: AdaptiveParams) -> bool:
    """Whether ``params`` are the combined law's (its I-PD's MOVE and MBRK to cover).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    bool
        ``params.law`` is ``"combined"``.
    """
    return getattr(params, "law", "") == "combined"


def has_moves(params: AdaptiveParams) -> bool:
    """The combined law on a stroke where the sequences' moves from mid-stroke (up to 40 %
    of the stroke) exceed d_move: a MOVE to cover (a 30 mm stroke has none of 20 mm).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    bool
        A MOVE of the sequences to cover.
    """
    return is_combined(params) and 0.4 * params.stroke > 1.2 * params.d_move


def count_of(params: AdaptiveParams) -> float:
    """One ADC count [m].

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    float, m
        1 / (K_m K_AD).
    """
    return 1.0 / (params.K_m * params.K_AD)


def ref_of(adc: float, params: AdaptiveParams) -> float:
    """The reference [m] of an ADC count, as float32 (what b2b_input.txt holds).

    Parameters
    ----------
    adc : float
        ADC counts.
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    float, m
        The reference, rounded to float32.
    """
    return float(np.float32(adc * count_of(params)))


def jump_samples(params: AdaptiveParams) -> int:
    """The most samples one jump of a held piston takes, decision to decision: PRE until
    the model settles (at most ``n_pre_max`` + 1), SUS to the largest knob's end (its
    whole samples + 1), BRK until the rest detector has ``n_rest`` samples (at least 3),
    and the decision (170 samples with the defaults: 1.7 s at T = 10 ms, 170 s at T = 1 s).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    int
        Samples of one whole jump.
    """
    return int(params.n_pre_max) + 1 + int(params.knots[-1]) + 1 + max(int(params.n_rest), 3) + 1


def hold_samples(params: AdaptiveParams, hold_s: float, jumps: int = 2) -> int:
    """The samples a sequence holds a reference: ``hold_s`` s, and at least ``jumps``
    whole jumps (:func:`jump_samples`). The phases of a jump are counted in samples, not
    in seconds: at T = 1 s, 4 s were 4 samples, and no jump ended (issue 23).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    hold_s : float, s
        The hold asked for.
    jumps : int
        Whole jumps the hold must hold at least.

    Returns
    -------
    int
        Samples.
    """
    return max(int(round(hold_s / params.T)), jumps * jump_samples(params))


def run_speed(params: AdaptiveParams, speed: int = 8) -> int:
    """The counts a sample a runaway piston moves: ``speed``, or more where that is too
    slow for the brake guard: at least 4 v_min T of motion a sample, so that the filtered
    speed the guard reads after the first sample (a_v = 0.5 of it) is 2 v_min (T = 1 s:
    328 counts a sample, 80 mm/s; 8 counts a sample, 0.2 m/s at T = 10 ms, are 2 mm/s
    there, below v_min).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    speed : int
        The counts a sample asked for.

    Returns
    -------
    int
        Counts a sample.
    """
    need = 4.0 * params.v_min * params.T / count_of(params)
    return max(int(speed), int(math.ceil(need)))


def move_off(params: AdaptiveParams, adc0: int) -> int:
    """The combined law's MOVE target from mid-stroke ``adc0`` [counts]: 1.5 d_move, and
    beyond the HOLD window it starts from (e_out, 2.5 counts: on a coarse sensor, a count
    of 16 mm, 1.5 d_move is 2 counts, which the law holds), inside the stroke (0.8 of
    mid-stroke's counts).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    adc0 : int
        Mid-stroke, in ADC counts.

    Returns
    -------
    int
        The target's distance from ``adc0`` in counts.
    """
    n = max(int(math.ceil(1.5 * params.d_move / count_of(params))), int(params.e_out) + 1)
    return min(n, int(0.8 * adc0))


def jump_off(params: AdaptiveParams, off: int) -> int:
    """A target ``off`` counts from mid-stroke, or nearer where the law would not jump
    there: inside the stroke (0.8 of mid-stroke's counts) and, for the combined law,
    within 0.8 d_move (beyond it, its I-PD's MOVE drives: 40 counts of a 1.2 mm count,
    K_m = 4 V/m, are 49 mm, and the faults' PRE, SUS and BRK were "not reached").

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    off : int
        The distance asked for, in counts.

    Returns
    -------
    int
        The distance used, in counts (at least 1 for the combined law).
    """
    n = min(off, int(0.8 * round(0.5 * params.stroke / count_of(params))))
    if is_combined(params):
        n = min(n, max(1, int(0.8 * params.d_move / count_of(params))))
    return n


def held_ops(params: AdaptiveParams, off: int = 40, hold_s: float = 4.0) -> list[tuple]:
    """The piston held at mid-stroke while the reference is ``off`` counts away, then 2
    counts away, each for ``hold_s`` s: HOLD (the reference on the piston), jumps whose SUS
    runs to its knob's end (no motion, so the guard never brakes) and BRK, each learned
    as a jump of nothing, until the HOLD window has grown to the 2 counts (the relaxed
    HOLD). Then a re-init (the table back to its prior) and 0.5 s on the target. Every
    tenth sample of the held parts reads one count toward the reference (a live sensor's
    flicker, under the half count that would make a jump's move or the rest's mean, and
    too slow for the brake guard): a piston held with an ADC that never changes is what
    the stuck-sensor fault must latch on.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI: m, s).
    off : int
        The first reference's distance from the piston, in ADC counts.
    hold_s : float, s
        How long each reference is held.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m (float32).
    """
    adc0 = int(round(0.5 * params.stroke / count_of(params)))
    n = hold_samples(params, hold_s)
    ops: list[tuple] = [("I", adc0)]
    ops += [("S", adc0, ref_of(adc0, params))] * 20
    for d in (jump_off(params, off), 2):
        r = ref_of(adc0 + d, params)
        ops += [("S", adc0 + (1 if k % 10 == 9 else 0), r) for k in range(n)]
    ops.append(("I", adc0))
    ops += [("S", adc0, ref_of(adc0, params))] * int(round(0.5 / params.T))
    return ops


def runaway_ops(
    params: AdaptiveParams, off: int = 200, speed: int = 8, hold_s: float = 3.0
) -> list[tuple]:
    """A piston that runs toward its target at ``speed`` counts a sample (0.2 m/s at the
    paper's 0.244 mm) while the law is in SUS, and rests otherwise, the target ``off``
    counts from mid-stroke, for ``hold_s`` s: the brake guard sees the speed and brakes
    before the knob ends, whatever the drive. Python runs the reference to know when it is
    in SUS.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI: m, s).
    off : int
        The target's distance from mid-stroke, in ADC counts (at most 0.8 of mid-stroke's).
    speed : int
        The piston's speed in SUS, in ADC counts a sample.
    hold_s : float, s
        The sequence's length.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m (float32).
    """
    adc0 = int(round(0.5 * params.stroke / count_of(params)))
    room = int(0.8 * adc0)
    off = min(off, room)  # inside a short stroke (issue 23: 30 mm)
    fast = run_speed(params, speed)
    if fast > speed:  # a slow sampling: the target whole samples of run away (two where
        speed = fast  # the stroke has room), so the piston is on it at full speed
        off = fast * max(1, min(max(2, round(off / fast)), room // fast))
    end = min(adc0 + off + 4 * speed, int(params.stroke / count_of(params)) - 1)
    ref = ref_of(adc0 + off, params)
    c = controller_of(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc = adc0
    for _ in range(hold_samples(params, hold_s, jumps=1)):
        if c.phase in (2, 4) and adc + speed <= end:  # SUS or MOVE, inside the stroke
            adc += speed
        ops.append(("S", adc, ref))
        c.step(adc, ref)
    return ops


def moving_ops(params: AdaptiveParams, hold_s: float = 2.0) -> list[tuple]:
    """Jumps on the identified drive (the twin of :mod:`epid.laws.adaptive.prior`, sensor
    noise off): from 30 % of the stroke a long move of 20 % of it (a large knob that the
    brake guard ends), back 2 mm, on 0.5 mm, then a re-init where the piston is and a move of 10 mm
    (the prior again), each held ``hold_s`` s. Python runs the reference on the twin to
    record the ADC counts.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI), for the reference and its twin.
    hold_s : float, s
        How long each target is held.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits at an ADC count, ``("S", adc, ref)`` steps
        with the reference in m (float32).
    """
    from epid.laws.adaptive.prior import twin_project
    from epid.sim.plant import Drive, SimConfig

    proj = twin_project(params)
    cfg = SimConfig(valve_delay=round(params.theta, 3), noise=False, seed=0, V_dead=params.V_dead)
    x0 = 0.3 * params.stroke
    drive = Drive(proj, loaded=False, config=cfg, x0=x0)
    c = controller_of(params)
    n = hold_samples(params, hold_s, jumps=1)
    targets = (x0, x0 + 0.2 * params.stroke, None, None, "init", None)
    steps = (0.0, 0.0, -2e-3, 0.5e-3, 0.0, 10e-3)
    ops: list[tuple] = []
    x_ref = x0
    for i, (target, step) in enumerate(zip(targets, steps, strict=True)):
        adc, _, _ = drive.measure()
        if i == 0 or target == "init":
            ops.append(("I", int(adc)))
            c.init(int(adc))
            if target == "init":
                x_ref = adc * count_of(params)
            continue
        x_ref = float(target) if target is not None else x_ref + step
        r = float(np.float32(x_ref))
        for _ in range(n):
            adc, _, _ = drive.measure()
            ops.append(("S", int(adc), r))
            a, b, _f = c.step(int(adc), r)
            drive.advance(a, b)
    return ops


def move_rest_ops(
    params: AdaptiveParams, speed: int = 1, n_run: int = 6, hold_s: float = 2.0
) -> list[tuple]:
    """The combined law's MOVE that comes to rest: the target 1.5 d_move from mid-stroke,
    the piston runs ``speed`` counts a sample for the first ``n_run`` samples of MOVE (too
    slow and too far for its brake guard), then rests: MOVE ends at rest and the jumps
    take over, for ``hold_s`` s. Where the guard brakes that run all the same (A = 0.1
    m^2: the model's force of the large bore predicts a long stop from the run's 24 mm/s,
    and MOVE never ended at rest, issue 23), the piston moves a count only where the
    law's filtered speed stays at its v_min (the guard looks only above it), at most to a
    count short of the target (:func:`_move_rest`).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    speed : int
        Counts a sample of the run.
    n_run : int
        Samples of MOVE the piston runs.
    hold_s : float, s
        How long the target is held.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits, ``("S", adc, ref)`` steps (ADC counts,
        reference in m).
    """
    ops, rested = _move_rest(params, speed, n_run, hold_s, slow=False)
    if not rested:
        ops, _ = _move_rest(params, speed, n_run, hold_s, slow=True)
    return ops


def _move_rest(params: AdaptiveParams, speed: int, n_run: int, hold_s: float,
               slow: bool) -> tuple[list[tuple], bool]:  # fmt: skip
    """:func:`move_rest_ops`'s sequence, and whether its MOVE ended at rest. ``slow``: a
    count only where the filtered speed after it, a_v vf + (1 - a_v) count / T, is at most
    v_min, and no nearer the target than a count."""
    adc0 = int(round(0.5 * params.stroke / count_of(params)))
    off = move_off(params, adc0)
    ref = ref_of(adc0 + off, params)
    c = controller_of(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc, k_run, rested = adc0, 0, False
    if slow:
        n_run = min(n_run, max(2, off - 1))
    v_count = (1.0 - params.a_v) * speed * count_of(params) / params.T
    for _ in range(hold_samples(params, hold_s, jumps=1)):
        if c.phase == 4 and k_run < n_run:
            if not slow or params.a_v * float(c.vf) + v_count <= params.v_min:
                adc += speed
                k_run += 1
        ops.append(("S", adc, ref))
        before = c.phase
        c.step(adc, ref)
        rested |= before == 4 and c.phase not in (4, 5)
    return ops, rested


def guard_after_move_ops(params: AdaptiveParams, hold_s: float = 3.0) -> list[tuple]:
    """The combined law's brake guard in a jump after a MOVE, where no runaway within
    d_move is fast enough for it (T = 1 s: the guard looks above v_min, 20 mm/s, and a
    run of 2 v_min T is 40 mm, twice d_move: "not covered: guard_brakes", issue 23). The
    target 0.8 of mid-stroke's counts away; MOVE moves the piston 2 counts (each count
    only where the filtered speed stays at v_min, so its own guard does not look) and ends
    at rest; the jump that follows (no second MOVE for the reference) has knob 0, a
    single SUS sample, in which the piston reads the target: the speed the law filters,
    (1 - a_v) of the run over T, is what its guard brakes on. Python runs the reference
    to know the phases.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).
    hold_s : float, s
        How long the target is held.

    Returns
    -------
    list[tuple]
        Back-to-back ops, as :func:`sequences`.
    """
    adc0 = int(round(0.5 * params.stroke / count_of(params)))
    off = int(0.8 * adc0)
    ref = ref_of(adc0 + off, params)
    c = controller_of(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc, k_run, ran = adc0, 0, False
    v_count = (1.0 - params.a_v) * count_of(params) / params.T
    for _ in range(hold_samples(params, hold_s, jumps=1)):
        slow = params.a_v * float(c.vf) + v_count <= params.v_min or v_count > params.v_min
        if c.phase == 4 and k_run < 2 and slow:
            adc += 1
            k_run += 1
        elif c.phase == 2 and not ran:  # the jump's SUS: the piston reads the target
            adc, ran = adc0 + off, True
        ops.append(("S", adc, ref))
        c.step(adc, ref)
    return ops


def _guard_brakes(params: AdaptiveParams, ops: list[tuple]) -> int:
    """How many SUS phases of ``ops`` the brake guard ended (:func:`coverage`'s count)."""
    c = controller_of(params)
    braked = watch_brakes(c)
    n = 0
    for op in ops:
        if op[0] == "I":
            c.init(op[1])
            continue
        before = c.phase
        braked.clear()
        c.step(op[1], float(np.float32(op[2])))
        n += int(before == 2 and c.phase == 3 and bool(braked))
    return n


def sequences(params: AdaptiveParams) -> list[tuple]:
    """The back-to-back input after the closed-loop run: :func:`held_ops`,
    :func:`runaway_ops`, then :func:`moving_ops` (the combined law: a runaway in a jump
    shorter than d_move, one in MOVE, and :func:`move_rest_ops`); :func:`coverage` of it has
    every item of :data:`epid.laws.adaptive.checks.REQUIRED` (``COMBINED_REQUIRED``).

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters.

    Returns
    -------
    list[tuple]
        Back-to-back ops: ``("I", adc)`` inits, ``("S", adc, ref)`` steps (ADC counts,
        reference in m).
    """
    if not has_moves(params):
        return held_ops(params) + runaway_ops(params) + moving_ops(params)
    # the combined law: a runaway in a jump (shorter than d_move) and one in MOVE
    short = max(8, int(0.8 * params.d_move / count_of(params)))
    runs = runaway_ops(params, off=min(200, short)) + runaway_ops(params)
    if not _guard_brakes(params, runs):  # a slow sampling: the guard after a MOVE
        runs += guard_after_move_ops(params)
    return held_ops(params) + runs + moving_ops(params) + move_rest_ops(params)


def controller_of(params: AdaptiveParams) -> AdaptiveController:
    """The law's reference controller (the one the C mirrors) for ``params``.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    AdaptiveController
        A new controller (call ``init`` first).
    """
    from epid.laws.adaptive.law import AdaptiveController

    return AdaptiveController(params)


def watch_brakes(c: AdaptiveController) -> list[bool]:
    """A list that the reference controller ``c`` appends to whenever it brakes
    (``_brake``: in a step that starts in SUS, only the brake guard does): the guard's end
    of a SUS told from its knob's end. Before, the knob was told by its value (the guard
    sets it to the samples issued), and a knob that is a whole number (a knot: 64 at T_p =
    100 s, where every jump of the twin is nil) was neither (issue 23).

    Parameters
    ----------
    c : AdaptiveController
        The reference controller; its ``_brake`` is wrapped.

    Returns
    -------
    list[bool]
        Grows by one entry at each brake call.
    """
    calls: list[bool] = []
    brake = c._brake

    def watched() -> Any:
        calls.append(True)
        return brake()

    c._brake = watched
    return calls
