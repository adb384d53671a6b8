"""What the export and the checks need of the adaptive law, beside its C (c_values.py).

Its registry entry (:mod:`epid.laws.registry`) names the functions here:

- :func:`readme_rows`: the generated README's table, each value with its source;
- the back-to-back input after the closed-loop run, which drives every phase whatever the
  closed loop did, is :mod:`epid.laws.adaptive.sequences` (``sequences``);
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

from typing import TYPE_CHECKING

import numpy as np

from epid.codegen.checks.scenarios import Coverage, faults_in_phase, faults_when
from epid.laws.adaptive.params import COMBINED_PHASES, PHASES
from epid.laws.adaptive.sequences import (
    controller_of,
    count_of,
    has_moves,
    is_combined,
    jump_off,
    move_off,
    ref_of,
    watch_brakes,
)

if TYPE_CHECKING:
    from epid.laws.adaptive.law import AdaptiveController
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.params import Project

__all__ = [
    "COMBINED_REQUIRED", "PHASE_NAMES", "REQUIRED", "coverage", "fault_scenarios", "phase_of",
    "phase_names", "readme_rows", "step_note",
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


def phase_names(params: AdaptiveParams) -> tuple[str, ...]:
    """The phases of ``params``' law by their number."""
    return COMBINED_PHASES if is_combined(params) else PHASE_NAMES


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


def coverage(params: AdaptiveParams, ops: list[tuple]) -> Coverage:
    """What ``ops`` covers of the adaptive law, counted on its reference controller:
    samples in each phase (after the step), the SUS phases the brake guard ended (a
    brake issued in SUS: :func:`watch_brakes`) and those that ran to the knob's end (n + 1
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
    c = controller_of(params)
    braked = watch_brakes(c)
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
    if is_combined(params):
        required = COMBINED_REQUIRED if has_moves(params) else REQUIRED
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
    adc0 = int(round(0.5 * params.stroke / count_of(params)))
    n = int(round(4.0 / params.T))
    out = []
    for ph, name in enumerate(PHASE_NAMES):
        ref = ref_of(adc0 + (0 if name == "HOLD" else jump_off(params, 40)), params)
        found = faults_when(controller_of(params), adc0, ref, n,
                            lambda c, ph=ph: c.phase == ph, name)  # fmt: skip
        if found[0][3] < 0 and is_combined(params) and name != "HOLD":
            found = _after_a_move(params, adc0, ph, name, n)
        out += found
    if has_moves(params):
        out += _move_faults(params, adc0, n)
    return out


def _after_a_move(params: AdaptiveParams, adc0: int, ph: int, where: str, n: int) -> list[tuple]:
    """The combined law's phase ``ph`` of a jump where no jump starts from rest: on a
    coarse sensor a target beyond its HOLD window (2.5 counts) is beyond d_move too (a 9.8
    mm count, 10 m at 0.5 V/m: 24 mm), so its I-PD's MOVE drives. Here the reference is
    :func:`move_off` away (4 counts there), the piston moves 2 counts in MOVE and rests: the
    jumps end the move, the piston held from there (faults in that phase, or one scenario
    that fails, ``WHERE: not reached after a MOVE``)."""
    ref = ref_of(adc0 + move_off(params, adc0), params)
    c = controller_of(params)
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
    ref = ref_of(adc0 + off, params)
    out = faults_when(controller_of(params), adc0, ref, n, lambda c: c.phase == 4, "MOVE")
    c = controller_of(params)
    c.init(adc0)
    ops: list[tuple] = [("I", adc0)]
    r = ref
    for _ in range(n):
        if c.phase == 4:  # in MOVE (at T = 1 s it starts later than sample 5): move r
            r = ref_of(adc0 + off + 1, params)
        ops.append(("S", adc0, r))
        c.step(adc0, r)
        if c.phase == 5:
            return out + faults_in_phase(ops, adc0, r, "MBRK")
    return [*out, ("MBRK: not reached", ops, len(ops) - 2, -1)]
