"""What the export and the checks need of the adaptive law, beside its C (c_values.py).

Its registry entry (:mod:`epid.laws.registry`) names the functions here:

- :func:`readme_rows`: the generated README's table, each value with its source;
- :func:`sequences`: the back-to-back input after the closed-loop run, which drives every
  phase whatever the closed loop did: a piston held short of its target (:func:`held_ops`:
  HOLD, PRE, SUS to the knob's end, BRK, a jump of nothing learned, the HOLD window's
  growth, a re-init), one that runs while the law pushes (:func:`runaway_ops`: the brake
  guard ends SUS) and jumps on the identified drive (:func:`moving_ops`: a long move,
  short ones, a re-init and a move after it);
- :func:`coverage`: what a sequence covers, counted on the reference controller (the
  check fails unless every item of :data:`REQUIRED` occurs);
- :func:`fault_scenarios`: a NaN reference and an ADC at the rail in each phase (HOLD, PRE,
  SUS, BRK), latched, and a re-init after.

Only the law's interface is used: ``init``, ``step``, ``.phase``, ``.u`` (the knob),
``.table`` (the learned jump table, to tell that a jump was learned), and in
:func:`coverage` its ``_brake`` watched (to tell the brake guard's end of a SUS from its
knob's).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.codegen.checks.scenarios import Coverage, faults_in_phase, faults_when
from epid.laws.adaptive.params import COMBINED_PHASES, PHASES

if TYPE_CHECKING:
    from epid.laws.adaptive.law import AdaptiveController
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.params import Project

__all__ = [
    "PHASE_NAMES", "REQUIRED", "coverage", "fault_scenarios", "held_ops", "moving_ops",
    "phase_of", "readme_rows", "runaway_ops", "sequences", "step_note",
]  # fmt: skip

#: The law's phases by their number (``AdaptiveController.phase``); the combined law
#: (:mod:`epid.laws.adaptive.combined`) adds its I-PD's MOVE and its brake MBRK
#: (:data:`COMBINED_PHASES`).
PHASE_NAMES = PHASES
#: What the back-to-back input must cover: samples in each phase, a SUS ended by the brake
#: guard and one ended by its knob, a jump learned and a re-init after learning.
REQUIRED = ("HOLD", "PRE", "SUS", "BRK", "guard_brakes", "knob_ends", "jumps_learned",
            "reinits_after_learning")  # fmt: skip
#: The combined law's: the adaptive law's, samples in MOVE and MBRK, a MOVE ended by its
#: brake guard and one that came to rest (the jumps end it).
COMBINED_REQUIRED = (*REQUIRED, "MOVE", "MBRK", "move_brakes", "move_rests")


def _combined(params: AdaptiveParams) -> bool:
    return getattr(params, "law", "") == "combined"


def _moves(params: AdaptiveParams) -> bool:
    """The combined law on a stroke where the sequences' moves from mid-stroke (up to 40 %
    of the stroke) exceed d_move: a MOVE to cover (a 30 mm stroke has none of 20 mm)."""
    return _combined(params) and 0.4 * params.stroke > 1.2 * params.d_move


def phase_names(params: AdaptiveParams) -> tuple[str, ...]:
    """The phases of ``params``' law by their number."""
    return COMBINED_PHASES if _combined(params) else PHASE_NAMES


def _law_src() -> str:
    return "the law's default (epid/laws/adaptive.py, chosen on the rig family's design seeds)"


def readme_rows(
    project: Project, loaded: bool, params: AdaptiveParams
) -> list[tuple[str, str, str]]:
    """The generated README's table: (quantity, value, source).

    Parameters
    ----------
    project : Project
        The project the parameters came from (each row's source).
    loaded : bool
        The load case (the masses and the ``friction.*`` section named).
    params : AdaptiveParams
        The law's parameters (SI).

    Returns
    -------
    list[tuple[str, str, str]]
        ``(quantity, value with its engineering unit, source)`` per row.
    """
    p = params
    fr = "friction.loaded" if loaded else "friction.unloaded"
    src = project.source
    from epid.provenance import sources_of
    from epid.units import show, show_many

    masses = [("m_p", "plant", "m_p")] + ([("m_L", "plant", "m_L")] if loaded else [])
    mass = sources_of(project, *masses)
    rows = [
        ("T (sample time)", show(p.T, "s", "T"), src("plant", "T")),
        ("valve slope", show(p.slope, "Pa/V"), src("valve", "slope")),
        ("valve dead-zone end u_dz / loop width", show_many((p.u_dz, p.width), "V"),
         sources_of(project, ("u_dz", "valve", "u_dz"), ("width", "valve", "width"))),
        ("u_lo .. u_hi", show_many((p.u_lo, p.u_hi), "V", " .. "),
         sources_of(project, ("u_lo", "valve", "u_lo"), ("u_hi", "valve", "u_hi"))),
        ("T_p (pressure lag)", show(p.T_p, "s", "T_p"), src("pressure", "T_p")),
        ("theta (valve dead time)", show(p.theta, "s", "theta"), src("pressure", "theta")),
        ("F_s / F_c", show_many((p.F_s, p.F_c), "N"),
         sources_of(project, ("F_s", fr, "F_s"), ("F_c", fr, "F_c"))),
        ("moving mass", show(p.m, "kg"), mass),
        ("k_f", show(p.k_f, "N*s/m"), src("plant", "k_f")),
        ("A (piston area)", show(p.A, "m^2"), src("plant", "A")),
        ("K_m", show(p.K_m, "V/m"), src("plant", "K_m")),
        ("K_AD", show(p.K_AD, "count/V"), src("plant", "K_AD")),
        ("K_DA", show(p.K_DA, "V/count"), src("plant", "K_DA")),
        ("stroke", show(p.stroke, "m"), src("plant", "stroke")),
        ("jump table", f"{len(p.knots)} knots, {p.knots[0]:g} .. {p.knots[-1]:g} samples of "
         "full drive", "its prior: the law's jumps on the identified drive, simulated at "
         "export (epid/laws/twin.py)"),
        ("preload gap / brake", f"{p.gap:g} F_s + {p.gap_abs:g} N / {p.brake:g} F_s",
         _law_src()),
        ("HOLD window", f"{p.e_in0:g} .. {p.e_in_max:g} counts (grows {p.relax:g} counts/s "
         f"from {p.t_relax:g} s), left beyond {p.e_out:g}", _law_src()),
        ("jump aim / allowance", f"{p.jump_aim:g} ({p.jump_aim_big:g} beyond "
         f"{p.D_big * 1e3:g} mm) / {p.allow * 1e3:g} mm", _law_src()),
        ("controller law", p.law, "epid export-c --law (epid.laws.registry)"),
    ]  # fmt: skip
    return rows


# ------------------------------------------------------------------------ sequences


def _count(params: AdaptiveParams) -> float:
    """One ADC count [m]."""
    return 1.0 / (params.K_m * params.K_AD)


def _ref(adc: float, params: AdaptiveParams) -> float:
    """The reference [m] of an ADC count, as float32 (what b2b_input.txt holds)."""
    return float(np.float32(adc * _count(params)))


def jump_samples(params: AdaptiveParams) -> int:
    """The most samples one jump of a held piston takes, decision to decision: PRE until
    the model settles (at most ``n_pre_max`` + 1), SUS to the largest knob's end (its
    whole samples + 1), BRK until the rest detector has ``n_rest`` samples (at least 3),
    and the decision (170 samples with the defaults: 1.7 s at T = 10 ms, 170 s at T = 1 s).
    """
    return int(params.n_pre_max) + 1 + int(params.knots[-1]) + 1 + max(int(params.n_rest), 3) + 1


def hold_samples(params: AdaptiveParams, hold_s: float, jumps: int = 2) -> int:
    """The samples a sequence holds a reference: ``hold_s`` s, and at least ``jumps``
    whole jumps (:func:`jump_samples`). The phases of a jump are counted in samples, not
    in seconds: at T = 1 s, 4 s were 4 samples, and no jump ended (issue 23)."""
    return max(int(round(hold_s / params.T)), jumps * jump_samples(params))


def run_speed(params: AdaptiveParams, speed: int = 8) -> int:
    """The counts a sample a runaway piston moves: ``speed``, or more where that is too
    slow for the brake guard: at least 4 v_min T of motion a sample, so that the filtered
    speed the guard reads after the first sample (a_v = 0.5 of it) is 2 v_min (T = 1 s:
    328 counts a sample, 80 mm/s; 8 counts a sample, 0.2 m/s at T = 10 ms, are 2 mm/s
    there, below v_min)."""
    need = 4.0 * params.v_min * params.T / _count(params)
    return max(int(speed), int(math.ceil(need)))


def move_off(params: AdaptiveParams, adc0: int) -> int:
    """The combined law's MOVE target from mid-stroke ``adc0`` [counts]: 1.5 d_move, and
    beyond the HOLD window it starts from (e_out, 2.5 counts: on a coarse sensor, a count
    of 16 mm, 1.5 d_move is 2 counts, which the law holds), inside the stroke (0.8 of
    mid-stroke's counts)."""
    n = max(int(math.ceil(1.5 * params.d_move / _count(params))), int(params.e_out) + 1)
    return min(n, int(0.8 * adc0))


def jump_off(params: AdaptiveParams, off: int) -> int:
    """A target ``off`` counts from mid-stroke, or nearer where the law would not jump
    there: inside the stroke (0.8 of mid-stroke's counts) and, for the combined law,
    within 0.8 d_move (beyond it, its I-PD's MOVE drives: 40 counts of a 1.2 mm count,
    K_m = 4 V/m, are 49 mm, and the faults' PRE, SUS and BRK were "not reached")."""
    n = min(off, int(0.8 * round(0.5 * params.stroke / _count(params))))
    if _combined(params):
        n = min(n, max(1, int(0.8 * params.d_move / _count(params))))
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
    adc0 = int(round(0.5 * params.stroke / _count(params)))
    n = hold_samples(params, hold_s)
    ops: list[tuple] = [("I", adc0)]
    ops += [("S", adc0, _ref(adc0, params))] * 20
    for d in (jump_off(params, off), 2):
        r = _ref(adc0 + d, params)
        ops += [("S", adc0 + (1 if k % 10 == 9 else 0), r) for k in range(n)]
    ops.append(("I", adc0))
    ops += [("S", adc0, _ref(adc0, params))] * int(round(0.5 / params.T))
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
    adc0 = int(round(0.5 * params.stroke / _count(params)))
    room = int(0.8 * adc0)
    off = min(off, room)  # inside a short stroke (issue 23: 30 mm)
    fast = run_speed(params, speed)
    if fast > speed:  # a slow sampling: the target whole samples of run away (two where
        speed = fast  # the stroke has room), so the piston is on it at full speed
        off = fast * max(1, min(max(2, round(off / fast)), room // fast))
    end = min(adc0 + off + 4 * speed, int(params.stroke / _count(params)) - 1)
    ref = _ref(adc0 + off, params)
    c = _controller(params)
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
    c = _controller(params)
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
                x_ref = adc * _count(params)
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
    count short of the target (:func:`_move_rest`)."""
    ops, rested = _move_rest(params, speed, n_run, hold_s, slow=False)
    if not rested:
        ops, _ = _move_rest(params, speed, n_run, hold_s, slow=True)
    return ops


def _move_rest(params: AdaptiveParams, speed: int, n_run: int, hold_s: float,
               slow: bool) -> tuple[list[tuple], bool]:  # fmt: skip
    """:func:`move_rest_ops`'s sequence, and whether its MOVE ended at rest. ``slow``: a
    count only where the filtered speed after it, a_v vf + (1 - a_v) count / T, is at most
    v_min, and no nearer the target than a count."""
    adc0 = int(round(0.5 * params.stroke / _count(params)))
    off = move_off(params, adc0)
    ref = _ref(adc0 + off, params)
    c = _controller(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc, k_run, rested = adc0, 0, False
    if slow:
        n_run = min(n_run, max(2, off - 1))
    v_count = (1.0 - params.a_v) * speed * _count(params) / params.T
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
    to know the phases."""
    adc0 = int(round(0.5 * params.stroke / _count(params)))
    off = int(0.8 * adc0)
    ref = _ref(adc0 + off, params)
    c = _controller(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc, k_run, ran = adc0, 0, False
    v_count = (1.0 - params.a_v) * _count(params) / params.T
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
    c = _controller(params)
    braked = _watch_brakes(c)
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
    every item of :data:`REQUIRED` (:data:`COMBINED_REQUIRED`).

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
    if not _moves(params):
        return held_ops(params) + runaway_ops(params) + moving_ops(params)
    # the combined law: a runaway in a jump (shorter than d_move) and one in MOVE
    short = max(8, int(0.8 * params.d_move / _count(params)))
    runs = runaway_ops(params, off=min(200, short)) + runaway_ops(params)
    if not _guard_brakes(params, runs):  # a slow sampling: the guard after a MOVE
        runs += guard_after_move_ops(params)
    return held_ops(params) + runs + moving_ops(params) + move_rest_ops(params)


def _controller(params: AdaptiveParams) -> AdaptiveController:
    from epid.laws.adaptive.law import AdaptiveController

    return AdaptiveController(params)


def _watch_brakes(c: AdaptiveController) -> list[bool]:
    """A list that the reference controller ``c`` appends to whenever it brakes
    (``_brake``: in a step that starts in SUS, only the brake guard does): the guard's end
    of a SUS told from its knob's end. Before, the knob was told by its value (the guard
    sets it to the samples issued), and a knob that is a whole number (a knot: 64 at T_p =
    100 s, where every jump of the twin is nil) was neither (issue 23)."""
    calls: list[bool] = []
    brake = c._brake

    def watched() -> Any:
        calls.append(True)
        return brake()

    c._brake = watched
    return calls


def coverage(params: AdaptiveParams, ops: list[tuple]) -> Coverage:
    """What ``ops`` covers of the adaptive law, counted on its reference controller:
    samples in each phase (after the step), the SUS phases the brake guard ended (a
    brake issued in SUS: :func:`_watch_brakes`) and those that ran to the knob's end (n + 1
    samples for a knob n + a), jumps learned (the table changed when a BRK ended) and re-inits
    after a learned jump.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters.
    ops : list[tuple]
        The back-to-back ops compared (``("I", adc)``, ``("S", adc, ref)``), run on a fresh
        reference.

    Returns
    -------
    Coverage
        Samples per phase and the counts ``guard_brakes``, ``knob_ends``,
        ``jumps_learned``, ``reinits_after_learning``; :data:`REQUIRED` must be non-zero.
    """
    c = _controller(params)
    braked = _watch_brakes(c)
    names = phase_names(params)
    counts = dict.fromkeys(names, 0)
    guard = knob = learned = reinits = move_brakes = move_rests = 0
    seen_learning = False
    for op in ops:
        if op[0] == "I":
            reinits += int(seen_learning)
            c.init(op[1])
            continue
        before, table = c.phase, list(getattr(c, "table", ()))
        braked.clear()
        c.step(op[1], float(np.float32(op[2])))
        counts[names[c.phase]] += 1
        if before == 4 and c.phase != 4:  # a MOVE ended: by its brake, or at rest
            move_brakes += int(c.phase == 5)
            move_rests += int(c.phase != 5)
        if before == 2 and c.phase == 3:  # a SUS ended: the guard braked, or the knob
            guard += int(bool(braked))  # ran out (n + 1 samples for a knob n + a)
            knob += int(not braked)
        if before == 3 and c.phase != 3 and list(c.table) != table:
            learned += 1
            seen_learning = True
    counts.update(guard_brakes=guard, knob_ends=knob, jumps_learned=learned,
                  reinits_after_learning=reinits)  # fmt: skip
    required = REQUIRED
    units = {name: "sample" for name in names}
    units.update({k: "1" for k in REQUIRED[4:]})
    text = (
        f"; HOLD {counts['HOLD']}, PRE {counts['PRE']}, SUS {counts['SUS']}, BRK "
        f"{counts['BRK']}; SUS ended by the brake guard {guard}x, by the knob {knob}x; "
        f"{learned} jumps learned, {reinits} re-init after learning"
    )
    if _combined(params):
        required = COMBINED_REQUIRED if _moves(params) else REQUIRED
        counts.update(move_brakes=move_brakes, move_rests=move_rests)
        units.update(move_brakes="1", move_rests="1")
        text += (f"; MOVE {counts['MOVE']}, MBRK {counts['MBRK']}; MOVE ended by its brake "
                 f"guard {move_brakes}x, at rest {move_rests}x")  # fmt: skip
    return Coverage(counts, required, text, {}, units)


# ------------------------------------------------------------- what a step did


def phase_of(c: AdaptiveController) -> str:
    """The phase (:data:`COMBINED_PHASES`) the adaptive or combined law's reference
    controller ``c`` is in.

    Parameters
    ----------
    c : AdaptiveController
        The law's reference controller, after a step.

    Returns
    -------
    str
        The name of its phase ``c.phase`` (:data:`COMBINED_PHASES`).
    """
    return COMBINED_PHASES[c.phase]


def step_note(before: str, after: str, c: AdaptiveController) -> str:
    """What a step from phase ``before`` to ``after`` did beyond that: the end of a jump
    (its table learned and the next jump decided) or the brake guard (SUS while the
    filtered speed toward the target exceeds v_min).

    Parameters
    ----------
    before : str
        The phase before the step (:func:`phase_of`).
    after : str
        The phase after it.
    c : AdaptiveController
        The reference controller after the step (its filtered speed ``vf``, m/s).

    Returns
    -------
    str
        ``": jump ended, learned, next decided"``, ``": brake guard"`` or "".
    """
    if before == "BRK" and after != "BRK":
        return ": jump ended, learned, next decided"
    if before in ("SUS", "MOVE") and c.dir * float(c.vf) > float(c.k["v_min"]):
        return ": brake guard"
    return ""


# --------------------------------------------------------------------------- faults


def fault_scenarios(params: AdaptiveParams) -> list[tuple[str, list[tuple], int, int]]:
    """Faults in every phase of the adaptive law (HOLD, PRE, SUS, BRK): the piston held at
    mid-stroke, the reference on it (HOLD) or 40 counts away (the others; nearer where the
    law would not jump there: :func:`jump_off`); at the step after
    the one that left the law in that phase a NaN reference, or the ADC at 4095; the flag
    expected there and 5 steps later (latched), and none after a re-init. Python runs the
    reference to find the step; a phase never reached is a scenario that fails, by name.

    Parameters
    ----------
    params : AdaptiveParams
        The law's parameters.

    Returns
    -------
    list[tuple[str, list[tuple], int, int]]
        ``(name, ops, step, flag)`` per scenario: the step index whose fault flags are
        compared and the flag expected there (0 none; -1 with a ``not reached`` name when
        the phase was not reached).
    """
    adc0 = int(round(0.5 * params.stroke / _count(params)))
    n = int(round(4.0 / params.T))
    out = []
    for ph, name in enumerate(PHASE_NAMES):
        ref = _ref(adc0 + (0 if name == "HOLD" else jump_off(params, 40)), params)
        found = faults_when(_controller(params), adc0, ref, n,
                            lambda c, ph=ph: c.phase == ph, name)  # fmt: skip
        if found[0][3] < 0 and _combined(params) and name != "HOLD":
            found = _after_a_move(params, adc0, ph, name, n)
        out += found
    if _moves(params):
        out += _move_faults(params, adc0, n)
    return out


def _after_a_move(params: AdaptiveParams, adc0: int, ph: int, where: str, n: int) -> list[tuple]:
    """The combined law's phase ``ph`` of a jump where no jump starts from rest: on a
    coarse sensor a target beyond its HOLD window (2.5 counts) is beyond d_move too (a 9.8
    mm count, 10 m at 0.5 V/m: 24 mm), so its I-PD's MOVE drives. Here the reference is
    :func:`move_off` away (4 counts there), the piston moves 2 counts in MOVE and rests: the
    jumps end the move, the piston held from there (faults in that phase, or one scenario
    that fails, ``WHERE: not reached after a MOVE``)."""
    ref = _ref(adc0 + move_off(params, adc0), params)
    c = _controller(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    adc = adc0
    for _ in range(n):
        if c.phase == 4 and adc < adc0 + 2:  # in MOVE: a count a sample, twice
            adc += 1
        ops.append(("S", adc, ref))
        c.step(adc, ref)
        if c.phase == ph:
            return faults_in_phase(ops, adc, ref, where)
    return [(f"{where}: not reached after a MOVE", ops, len(ops) - 2, -1)]


def _move_faults(params: AdaptiveParams, adc0: int, n: int) -> list[tuple]:
    """The combined law's MOVE (the reference beyond d_move, the piston held) and MBRK
    (the reference moved by a count during MOVE: it brakes)."""
    off = move_off(params, adc0)
    ref = _ref(adc0 + off, params)
    out = faults_when(_controller(params), adc0, ref, n, lambda c: c.phase == 4, "MOVE")
    c = _controller(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    r = ref
    for _ in range(n):
        if c.phase == 4:  # in MOVE (at T = 1 s it starts later than sample 5): move r
            r = _ref(adc0 + off + 1, params)
        ops.append(("S", adc0, r))
        c.step(adc0, r)
        if c.phase == 5:
            return out + faults_in_phase(ops, adc0, r, "MBRK")
    return [*out, ("MBRK: not reached", ops, len(ops) - 2, -1)]
