"""The joint fit's estimates, their standard errors and 95 % intervals, from the solution."""

from __future__ import annotations

import math
from dataclasses import dataclass

from epid.identify.step.joint import Joint
from epid.identify.step.uncertainty import Z95, covariance, stderrs
from epid.identify.step.varpro import Solution

__all__ = ["Estimates", "estimates"]


@dataclass(frozen=True)
class Estimates:
    """The joint fit's numbers (units of :class:`epid.identify.step.StepFitResult`).

    ``c`` is the rest level (the output the initial state decays to) and ``offset0`` the
    initial state's offset, so that ``c + offset0`` is the output at t0; ``width`` is the
    play's (estimated or applied). ``se`` and ``ci`` are keyed ``T_p``, ``K_p``,
    ``dead_time``, ``initial_level`` (and ``play_width`` when estimated).
    """

    T: float
    K: float
    theta: float
    c: float
    offset0: float
    width: float
    se: dict[str, float]
    ci: dict[str, tuple[float, float]]
    method: str


def estimates(sol: Solution, joint: Joint) -> Estimates:
    """The estimates of ``sol`` (theta below 1e-9 T printed as 0: a bound reached).

    Parameters
    ----------
    sol : Solution
        The joint fit's optimum.
    joint : Joint
        Its design (whether the start is free and the play width estimated).

    Returns
    -------
    Estimates
        T_p [s], K_p (output unit per input unit), dead time [s], the rest level and the
        initial offset (output unit), the play width (input unit), with standard errors, 95 %
        intervals and the covariance's method.
    """
    T, th = sol.T, sol.theta
    if th < 1e-9 * T:
        th = 0.0  # a bound reached numerically: print 0, not 1e-23
    cov, method = covariance(sol)
    se_all = stderrs(sol, cov)
    K = float(sol.b[0])
    c = float(sol.c)
    offset0 = 0.0
    if joint.free_start:
        # the rest level is c + a (the output the initial state decays to); y(t0) = c
        i_c, i_a = sol.names.index("c"), sol.names.index("x0")
        a0 = float(sol.b[joint.col_names.index("x0")])
        var = cov[i_c, i_c] + cov[i_a, i_a] + 2 * cov[i_c, i_a]
        se_all["c"] = float(math.sqrt(max(var, 0.0)))
        c, offset0 = c + a0, -a0
    se = {
        "T_p": se_all["T"],
        "K_p": se_all["K"],
        "dead_time": se_all.get("theta", 0.0),
        "initial_level": se_all.get("c", 0.0),
    }
    width = joint.w_fixed
    if joint.estimating:
        i_k, i_w = sol.names.index("K"), sol.names.index("Kw")
        width = float(sol.b[1]) / K
        var = (cov[i_w, i_w] - 2 * width * cov[i_w, i_k] + width**2 * cov[i_k, i_k]) / K**2
        se["play_width"] = float(math.sqrt(max(var, 0.0)))
    est = {"T_p": T, "K_p": K, "dead_time": th, "initial_level": c}
    if joint.estimating:
        est["play_width"] = width
    return Estimates(T, K, th, c, offset0, width, se, _intervals(est, se), method)


def _intervals(est: dict[str, float], se: dict[str, float]) -> dict[str, tuple[float, float]]:
    ci = {}
    for k, v in est.items():
        lo, hi = v - Z95 * se[k], v + Z95 * se[k]
        if k == "dead_time":
            lo = max(lo, 0.0)
        ci[k] = (float(lo), float(hi))
    return ci
