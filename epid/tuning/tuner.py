"""One damping-optimum design and its checks: :func:`tune`.

:func:`tune` designs the I-PD by Eq. 15 (:mod:`epid.tuning.design`) for the given
characteristic ratios, and checks it: the poles of Eq. 12, the predicted step of the linear
loop (:mod:`epid.tuning.metrics`), the discrete law at T, the sampled loop without and with
the valve's dead time (:mod:`epid.tuning.sampled`) and the margins of both loops
(:mod:`epid.tuning.margins`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from epid.errors import EpidWarning, UsageError
from epid.params import Project
from epid.tuning.design import (
    PAPER_GAINS,
    PlantModel,
    closed_loop_polynomial,
    d4_by_eq16,
    damping_optimum_gains,
    plant_from_project,
)
from epid.tuning.margins import LoopMargins
from epid.tuning.metrics import StepMetrics, step_metrics
from epid.tuning.sampled import (
    DERIVATIVE_FILTER_N,
    DiscreteIPD,
    _continuous_step,
    _sampled_step,
    discrete_ipd,
    sampled_poles,
)
from epid.units import show

__all__ = ["MIN_TE_OVER_T", "Tuning", "linear_responses", "tune"]

#: Warn when T > T_e / MIN_TE_OVER_T (at least 10 samples per equivalent time constant).
MIN_TE_OVER_T = 10.0


@dataclass(frozen=True)
class Tuning:
    """The result of :func:`tune` (SI). ``poles`` are complex [1/s]; ``z_poles`` unitless.

    ``z_poles``, ``stable`` and ``sampled`` are the sampled loop without the dead time;
    ``sampled_dead_time`` its step with ``dead_time`` [s] (None if unstable) and
    ``margins`` the continuous and the sampled loop's (with it).
    """

    K_R: float
    T_1: float
    T_D: float
    T_e: float
    D2: float
    D3: float
    D4: float
    D4_eq16: float
    D4_eq16_paper: float | None
    plant: PlantModel
    loaded: bool
    poles: tuple[complex, ...]
    predicted: StepMetrics
    law: DiscreteIPD
    z_poles: tuple[complex, ...]
    sampled: StepMetrics | None
    paper_gains: tuple[float, float, float] | None
    dead_time: float = 0.0
    sampled_dead_time: StepMetrics | None = None
    margins: LoopMargins | None = None

    @property
    def stable(self) -> bool:
        """All poles of the sampled loop inside the unit circle."""
        return max(abs(p) for p in self.z_poles) < 1.0

    def to_dict(self) -> dict:
        return {
            "K_R": self.K_R,
            "T_1": self.T_1,
            "T_D": self.T_D,
            "T_e": self.T_e,
            "D2": self.D2,
            "D3": self.D3,
            "D4": self.D4,
            "b0": self.plant.b0,
            "a1": self.plant.a1,
            "a2": self.plant.a2,
            "poles": [[p.real, p.imag] for p in self.poles],
            "predicted": {
                **self.predicted.to_dict(),
                "definitions": (
                    "unit step of the linear loop of Eq. 12, x/x_ref; overshoot beyond the "
                    "final value in % of the step; t_100 first time at 100 %; rise_time 10 % "
                    "-> 90 % first crossings, interpolated; settling_time end of the last "
                    "excursion outside +/-2 % of the step, interpolated"
                ),
                "D4_eq16": self.D4_eq16,
                "D4_eq16_paper": self.D4_eq16_paper,
                "prefilter": "G_f(s) = 1/(1 + T_1 s + T_1 T_D s^2) (the paper's s is a typo)",
                "moving_mass": self.plant.m,
            },
            "discrete": {
                **self.law.to_dict(),
                "law": (
                    "e=r-y; I+=c_i*e; D=a_d*D-c_d*(y-y_prev); u=I-K_R*y+D "
                    "(y=K_m*x, r=K_m*x_ref, volts)"
                ),
                "z_poles": [[p.real, p.imag] for p in self.z_poles],
                "max_abs_z_pole": max(abs(p) for p in self.z_poles),
                "stable": self.stable,
                "sampled_step": None if self.sampled is None else self.sampled.to_dict(),
                "dead_time": self.dead_time,
                "sampled_step_dead_time": (
                    None if self.sampled_dead_time is None else self.sampled_dead_time.to_dict()
                ),
            },
            "margins": None if self.margins is None else self.margins.to_dict(),
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {
            "K_R": "V/V", "T_1": "s", "T_D": "s", "T_e": "s", "D2": "1", "D3": "1", "D4": "1",
            "b0": "m/(V*s)", "a1": "s", "a2": "s^2", "poles": "1/s",
        }  # fmt: skip
        u.update({f"predicted.{k}": v for k, v in StepMetrics.units().items()})
        u.update({"predicted.D4_eq16": "1", "predicted.D4_eq16_paper": "1"})
        u["predicted.moving_mass"] = "kg"
        u.update({f"discrete.{k}": v for k, v in DiscreteIPD.units().items()})
        u.update({"discrete.z_poles": "1", "discrete.max_abs_z_pole": "1"})
        u.update({f"discrete.sampled_step.{k}": v for k, v in StepMetrics.units().items()})
        u["discrete.dead_time"] = "s"
        u.update(
            {f"discrete.sampled_step_dead_time.{k}": v for k, v in StepMetrics.units().items()}
        )
        u.update({f"margins.{k}": v for k, v in LoopMargins.units().items()})
        return u


def linear_responses(tuning: Tuning, t_end: float | None = None):
    """Unit steps, (t, y) each: the continuous loop, the sampled loop, and the sampled loop
    with the dead time (which may diverge: see ``tuning.margins.sampled.stable``).

    Parameters
    ----------
    tuning : Tuning
        The design: its plant, gains, discrete law (T) and dead time [s].
    t_end : float | None, s
        Length of the steps; None: 15 T_e.

    Returns
    -------
    ((t, y), (t, y), (t, y)) : tuple of ndarray pairs
        Time [s] and the position per unit reference (dimensionless) of the continuous loop,
        the sampled loop without and with ``tuning.dead_time``.
    """
    t_end = t_end if t_end is not None else 15.0 * tuning.T_e
    tc, yc = _continuous_step(tuning.plant, tuning.K_R, tuning.T_1, tuning.T_D, t_end)
    n = int(round(t_end / tuning.law.T)) + 1
    td, yd = _sampled_step(tuning.plant, tuning.law, n)
    tt, yt = _sampled_step(tuning.plant, tuning.law, n, tuning.dead_time)
    return (tc, yc), (td, yd), (tt, yt)


def tune(
    project: Project,
    loaded: bool = False,
    load_mass: float | None = None,
    D2: float = 0.37,
    D3: float = 0.5,
    D4: float = 0.5,
    N: float = DERIVATIVE_FILTER_N,
    dead_time: float | None = None,
) -> Tuning:
    """The damping-optimum I-PD for the project's drive, its checks, its sampled loop and
    the margins of both loops.

    Parameters
    ----------
    project : Project
        Plant (A, k_f, K_m, T, masses) and pressure lag (T_p, K_p).
    loaded : bool
        Use m = m_p + m_L (else m = m_p).
    load_mass : float | None, kg
        Replaces m_L; implies ``loaded``.
    D2, D3, D4 : float
        Characteristic ratios of Eq. 13 (paper: 0.37, 0.5, 0.5).
    N : float
        Derivative filter ratio of the discrete law.
    dead_time : float | None, s
        The valve's dead time in the sampled loop; None: the project's ``[pressure] theta``.

    Returns
    -------
    Tuning

    Warns
    -----
    EpidWarning
        If T > T_e / 10, or the sampled loop is not stable without or with the dead time.
    """
    if load_mass is not None:
        loaded = True
    plant = plant_from_project(project, loaded, load_mass)
    K_R, T_1, T_D = damping_optimum_gains(plant, D2, D3, D4)
    T_e = T_1
    d4 = d4_by_eq16(plant, K_R, T_e, D2, D3)
    default_mass = load_mass is None or load_mass == project.plant.m_L
    paper = PAPER_GAINS[loaded] if (D2, D3, D4) == (0.37, 0.5, 0.5) and default_mass else None
    d4_paper = d4_by_eq16(plant, paper[0], paper[1], D2, D3) if paper else None
    poly = closed_loop_polynomial(plant, K_R, T_1, T_D)
    poles = tuple(complex(p) for p in sorted(np.roots(poly[::-1]), key=lambda p: -p.real))

    T = project.plant.T
    if T > T_e / MIN_TE_OVER_T:
        warnings.warn(
            f"sampling time T = {T:g} s is large for T_e = {T_e:.3g} s (T_e/T = {T_e / T:.1f} "
            f"< {MIN_TE_OVER_T:g}): the sampled loop departs from the design; reduce T or "
            "slow the design (smaller D ratios give a larger T_e)",
            EpidWarning,
            stacklevel=2,
        )
    law = discrete_ipd(K_R, T_1, T_D, T, N)
    z_poles = tuple(complex(p) for p in sampled_poles(plant, law))
    t_end = 15.0 * T_e
    tc, yc = _continuous_step(plant, K_R, T_1, T_D, t_end)
    predicted = step_metrics(tc, yc, 0.0, 1.0)
    result_sampled: StepMetrics | None = None
    if max(abs(p) for p in z_poles) < 1.0:
        td, yd = _sampled_step(plant, law, int(round(t_end / T)) + 1)
        result_sampled = step_metrics(td, yd, 0.0, 1.0)
    else:
        warnings.warn(
            f"the sampled loop at T = {T:g} s is unstable (largest |z| = "
            f"{max(abs(p) for p in z_poles):.4f}); reduce T or the derivative filter N",
            EpidWarning,
            stacklevel=2,
        )
    theta = project.pressure.theta if dead_time is None else float(dead_time)
    if not (math.isfinite(theta) and theta >= 0):
        raise UsageError(f"dead time {theta!r} s must be zero or positive")
    from epid.tuning.margins import loop_margins

    lm = loop_margins(plant, K_R, T_1, T_D, law, theta)
    sampled_theta: StepMetrics | None = None
    if lm.sampled.stable:
        td, yd = _sampled_step(plant, law, int(round(t_end / T)) + 1, theta)
        sampled_theta = step_metrics(td, yd, 0.0, 1.0)
    elif result_sampled is not None:
        _warn_unstable_with_dead_time(lm, theta)
    return Tuning(
        K_R=K_R,
        T_1=T_1,
        T_D=T_D,
        T_e=T_e,
        D2=D2,
        D3=D3,
        D4=D4,
        D4_eq16=d4,
        D4_eq16_paper=d4_paper,
        plant=plant,
        loaded=loaded,
        poles=poles,
        predicted=predicted,
        law=law,
        z_poles=z_poles,
        sampled=result_sampled,
        paper_gains=paper,
        dead_time=theta,
        sampled_dead_time=sampled_theta,
        margins=lm,
    )


def _warn_unstable_with_dead_time(lm: LoopMargins, theta: float) -> None:
    """The warning of :func:`tune` when the sampled loop is stable without the dead time
    ``theta`` [s] and unstable with it, with the gain factors that would stabilise it."""
    pm, gains = lm.sampled.phase_margin, lm.sampled.stable_gain_range
    fix = (
        f"; it would be stable with K_R scaled by {gains[0]:.2g} ... {gains[1]:.2g} "
        "(K_R grows with D3 D4^2: a smaller D4 or D3 lowers it)"
        if gains is not None and gains[1] < 1.0
        else ""
    )
    warnings.warn(
        f"with the valve's dead time theta = {show(theta, 's', 'theta')} the sampled loop is "
        "unstable as a linear loop"
        + ("" if pm is None else f" (phase margin {math.degrees(pm):.2g} deg)")
        + ": expect hunting near the set point"
        + fix,
        EpidWarning,
        stacklevel=3,
    )
