"""The linear-loop check, for a law that runs the I-PD gains (its registry entry's ``gains``).

The sampled loop that :func:`epid.tuning.margins.loop_margins` builds: the law's discrete I-PD
(K_R, T_1, T_D at T, the derivative filter N) around the zero-order hold of the project's
plant (Eq. 10) with the identified valve dead time ``[pressure] theta``, broken at the
plant input. It passes when that loop is stable; its figure is the phase margin, the gain
margin and the delay margin, the same numbers ``epid tune`` prints. Gains that ``tune``
calls unstable fail it: the paper's unloaded design with its 10 ms dead time has a phase
margin of about -7 deg and hunts on the simulator.

The check needs no tool (it is numerical); the accuracy check judges the nonlinear loop.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from epid.codegen.verdict import Check
    from epid.laws.registry import LawParams
    from epid.params import Project
    from epid.tuning.margins import Margins

__all__ = ["check_linear", "linear_figure"]


def linear_figure(m: Margins, dead_time: float) -> str:
    """``sampled loop with dead time 10 ms: stable, phase margin 34 deg at 12 rad/s, ...``.

    Parameters
    ----------
    m : epid.tuning.margins.Margins
        The sampled loop's margins (phase margin [rad], frequencies [rad/s], delay margin
        [s]).
    dead_time : float, s
        The valve's dead time in that loop.

    Returns
    -------
    str
        The check's figure, in deg, dB, rad/s and ms; an unstable loop's says so, with the
        gain factors that would stabilise it and the remedy.
    """
    theta = f"the {dead_time * 1e3:.3g} ms dead time"
    pm = "none" if m.phase_margin is None else f"{math.degrees(m.phase_margin):.3g} deg"
    wc = "" if m.crossover_frequency is None else f" at {m.crossover_frequency:.3g} rad/s"
    if not m.stable:
        fix = ""
        if m.stable_gain_range is not None:
            lo, hi = m.stable_gain_range
            fix = f"; stable with K_R scaled by {lo:.2g} ... {hi:.2g}"
        return f"UNSTABLE with {theta}: phase margin {pm}{wc}{fix}; retune (epid tune)"
    gm = "unbounded" if m.gain_margin_db is None else f"{m.gain_margin_db:.3g} dB"
    dm = "unbounded" if m.delay_margin is None else f"{m.delay_margin * 1e3:.3g} ms"
    return (
        f"stable: sampled loop with {theta}, phase margin {pm}{wc}, gain margin {gm}, "
        f"delay margin {dm}"
    )


def check_linear(project: Project, params: LawParams, loaded: bool) -> Check:
    """The linear-loop check (module docstring) of the gains in ``params``.

    Parameters
    ----------
    project : Project
        The drive: its plant (T [s], stroke [m]), pressure lag (dead time theta [s]) and
        ``[target]`` settings.
    params : LawParams
        The law's exported parameters: K_R [V/V], T_1, T_D, T [s] and N.
    loaded : bool
        The load case of the export (the load mass on the simulated drive).

    Returns
    -------
    Check
        Passed when the sampled loop with the dead time is stable; its values the sampled
        loop's margins (SI: rad, rad/s, s), the dead time [s] and the gains. Needs no tool.
    """
    from epid.codegen.verdict import Check
    from epid.tuning import discrete_ipd, plant_from_project
    from epid.tuning.margins import loop_margins

    name = "linear loop"
    plant = plant_from_project(project, loaded)
    law = discrete_ipd(params.K_R, params.T_1, params.T_D, params.T, params.N)
    theta = float(project.pressure.theta)
    m = loop_margins(plant, params.K_R, params.T_1, params.T_D, law, theta).sampled
    v = {**m.to_dict(), "dead_time": theta, "K_R": params.K_R, "T_1": params.T_1,
         "T_D": params.T_D}  # fmt: skip
    units = {**m.units(), "dead_time": "s", "K_R": "V/V", "T_1": "s", "T_D": "s"}
    return Check(name, bool(m.stable), linear_figure(m, theta), v, units)
