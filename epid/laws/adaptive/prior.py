"""The adaptive law's prior: its own jumps on the identified drive, simulated at export.

The twin is the simulator (:mod:`epid.sim.plant`) with the project's identified values:
the valve curve, T_p, the dead time, F_s, F_c, the moving mass, and the project's k_f,
v_s and delta (defaults where not identified). For each knot u of
:data:`epid.laws.adaptive.params.KNOTS` the reference controller makes one jump with that knob from
rest, sensor noise off; the distance moved is the prior of the table, made
non-decreasing. On the rig the controller learns the table from there (the twin's k_f and
v_s are guesses), so the prior sets the first moves' size, not the final precision.

The prior is a step after the parameters (:func:`with_prior`, the registry entry's
``prior``): :meth:`~epid.laws.adaptive.params.AdaptiveParams.from_project` needs no
simulator, and the law's modules do not import this one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np

from epid.laws.adaptive.law import AdaptiveController
from epid.laws.adaptive.params import PH_PRE, AdaptiveParams

__all__ = ["jump", "jump_prior", "twin_project", "with_prior"]


def twin_project(p: AdaptiveParams):
    """The simulator's project of the identified drive the law was made for.

    Parameters
    ----------
    p : AdaptiveParams
        The law's parameters (SI), holding the identified drive's values.

    Returns
    -------
    Project
        The paper's project with the drive's plant, pressure lag, valve and unloaded
        friction (m_L 0, the moving mass ``p.m``).
    """
    from epid.params import Friction, Pressure, Project, Valve
    from epid.valve import Curve

    base = Project()
    valve = Valve(u_dz=p.u_dz, u_lo=p.u_lo, u_hi=p.u_hi, slope=p.slope, width=p.width,
                  p_sat=max(base.valve.p_sat, p.p_hi * 1.05), knee_lo=min(base.valve.knee_lo,
                  max(p.u_lo - p.u_dz, 0.0)), knee_hi=base.valve.knee_hi)  # fmt: skip
    Curve.from_valve(valve)
    fr = Friction(F_s=p.F_s, F_c=p.F_c, u_co=base.friction_unloaded.u_co)
    plant = dataclasses.replace(
        base.plant,
        A=p.A,
        p_0=p.p_0,
        m_p=p.m,
        m_L=0.0,
        k_f=p.k_f,
        K_m=p.K_m,
        K_AD=p.K_AD,
        K_DA=p.K_DA,
        T=p.T,
        stroke=p.stroke,
    )
    return dataclasses.replace(base, plant=plant, pressure=Pressure(T_p=p.T_p, K_p=p.slope,
                               theta=p.theta), valve=valve, friction_unloaded=fr)  # fmt: skip


def jump(p: AdaptiveParams, u: float, project=None, x0: float | None = None) -> float:
    """The distance [m] one jump with knob ``u`` moves the twin from rest (toward +x).

    Parameters
    ----------
    p : AdaptiveParams
        The law's parameters (SI).
    u : float
        The knob: samples of full drive (a knot of the table).
    project : Project | None
        The twin; None: :func:`twin_project` of ``p``.
    x0 : float | None, m
        Where the piston rests before the jump; None: 30 % of the stroke.

    Returns
    -------
    float
        The distance in m moved (toward +x) until the jump was learned, or in at most 8 s.
    """
    x0 = 0.3 * p.stroke if x0 is None else x0
    return jump_from(p, rest_drive(p, project, x0), x0, u)


def rest_drive(p: AdaptiveParams, project=None, x0: float | None = None):  # noqa: ANN001, ANN201
    """The twin's drive at rest at ``x0`` (None: 30 % of the stroke), noise off: what
    :func:`jump_from` moves (its set-up is most of a jump's cost: copy it to reuse it).

    Parameters
    ----------
    p : AdaptiveParams
        The law's parameters (SI).
    project : Project | None
        The twin; None: :func:`twin_project` of ``p``.
    x0 : float | None, m
        The piston's rest position.

    Returns
    -------
    epid.sim.plant.Drive
        The drive, not yet stepped.
    """
    from epid.sim.plant import Drive, SimConfig

    proj = project or twin_project(p)
    cfg = SimConfig(valve_delay=round(p.theta, 3), noise=False, seed=0, V_dead=p.V_dead)
    x0 = 0.3 * p.stroke if x0 is None else x0
    return Drive(proj, loaded=False, config=cfg, x0=x0)


def jump_from(p: AdaptiveParams, d, x0: float, u: float, consts=None) -> float:  # noqa: ANN001
    """The distance [m] one jump of knob ``u`` moves drive ``d`` (at rest at ``x0``) toward
    +x, the law's constants changed by ``consts`` (a dict of ``AdaptiveController.k``).

    Parameters
    ----------
    p : AdaptiveParams
        The law's parameters (SI).
    d : epid.sim.plant.Drive
        A drive at rest (:func:`rest_drive`); it is stepped.
    x0 : float, m
        Its rest position.
    u : float
        The knob: samples of full drive.
    consts : dict | None
        Law constants to override (:mod:`epid.sim.reach`'s what-ifs); None: none.

    Returns
    -------
    float
        The distance in m moved until the jump was learned, or in at most 8 s.
    """
    c = AdaptiveController(p)
    c.k.update(consts or {})
    adc, _, _ = d.measure()
    c.init(adc)
    target = float(np.float32(0.9 * p.stroke))
    c.step(adc, float(np.float32(x0)))
    d.advance(0, 0)
    start = d.x
    c.phase, c.k_ph, c.ok = PH_PRE, 0, 0
    c.dir, c.rest0, c.u = 1, np.float32(c.anchor), np.float32(u)
    learned: list[tuple] = []
    c._learn = lambda uu, jo: learned.append((uu, jo))  # type: ignore[method-assign]
    for _ in range(int(round(8.0 / p.T))):
        adc, _, _ = d.measure()
        a, b, _f = c.step(adc, target)
        d.advance(a, b)
        if learned:
            break
    return d.x - start


def jump_prior(p: AdaptiveParams) -> list[float]:
    """The twin's jump [m] at every knot of ``p``, made non-decreasing.

    Parameters
    ----------
    p : AdaptiveParams
        The law's parameters (SI), its ``knots`` in samples of full drive.

    Returns
    -------
    list[float]
        One jump per knot in m, at least 0, non-decreasing.
    """
    proj = twin_project(p)
    out = [max(jump(p, u, proj), 0.0) for u in p.knots]
    for i in range(1, len(out)):
        out[i] = max(out[i], out[i - 1])
    return out


def with_prior(p: AdaptiveParams) -> AdaptiveParams:
    """``p`` with the twin's jump prior (:func:`jump_prior`): the step after
    :meth:`~epid.laws.adaptive.params.AdaptiveParams.from_project` (the registry's
    ``prior``).

    Parameters
    ----------
    p : AdaptiveParams
        The parameters from ``from_project``.

    Returns
    -------
    AdaptiveParams
        ``p`` with ``prior`` the twin's jumps (m) at its knots.
    """
    return replace(p, prior=tuple(float(j) for j in jump_prior(p)))
