"""One breakaway event: its offsets (u_co, u_static), its warnings and its run-away."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from epid.errors import EpidWarning
from epid.identify.breakaway.result import BreakawayEvent
from epid.identify.breakaway.settings import LAG_WARN
from epid.identify.runaway import coulomb_from_runaway

__all__ = ["make_event"]


def make_event(
    t, x, F, u_act, t0, sigma_t, k_on, valve, sgn, F_s, F_se, F_slope, F_noise, rate,
    x_rest, h, stop, rest, *, A, curve, T_p, slide, stroke, where,
) -> BreakawayEvent:  # fmt: skip
    """One event's offsets, warnings and run-away (the checks of
    :func:`~epid.identify.breakaway.find_breakaways`).

    Warns (:class:`~epid.errors.EpidWarning`) when the breakaway pressure is outside the
    valve's static curve, when the ramp is so fast that the logged command leads the
    pressure by more than :data:`LAG_WARN` (rate * T_p), and when the piston moves against
    the driving valve.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    x : numpy.ndarray, m
        Piston position.
    F : numpy.ndarray, N
        The force that drives the slider, + towards +x.
    u_act : numpy.ndarray | None, V
        The active valve's command; None: not logged (no u_co, u_static).
    t0 : float, s
        The motion onset (change-point fit).
    sigma_t : float, s
        Standard deviation of ``t0``.
    k_on : int
        First sample after the onset.
    valve : int
        +1: valve A drives (towards +x), -1: valve B.
    sgn : float
        The sign of the motion (+1 towards +x).
    F_s : float, N
        The breakaway force, in the valve's direction.
    F_se : float, N
        Standard error of the force line at the onset.
    F_slope : float, N/s
        Slope of the force line before the onset.
    F_noise : float, N
        Residual standard deviation of the force about its line at rest.
    rate : float | None, V/s
        The active command's ramp rate; None: no commands.
    x_rest : float, m
        The resting position before the onset.
    h : float, m
        Half-width of the resting band.
    stop : int
        Where the piston rests again (the run-away ends before it).
    rest : tuple[int, int]
        Samples where the piston rested before the onset (for the run-away's force noise).
    A : float, m^2
        Piston area.
    curve : Curve | None
        The valve's static curve, for ``u_static``; None: not computed.
    T_p : float | None, s
        The valve lag, for the lag warning; None: no warning.
    slide : Slide | None
        Mass, k_f and Stribeck terms for F_c from the run-away; None: not estimated.
    stroke : float | None, m
        The stroke, for the run-away's end-stop cut.
    where : str
        Names the data in messages (the file name).

    Returns
    -------
    BreakawayEvent
        The event (SI): F_s, u_co, u_static, their uncertainties, the lag and the run-away.
    """
    u_at = float(np.interp(t0, t, u_act)) if u_act is not None else None
    u_static = None
    if curve is not None and u_act is not None:
        u_static = _static_command(curve, F_s, A, where, t0)
    lag = max(rate or 0.0, 0.0) * (T_p or 0.0)
    _warn_lag_and_direction(where, t0, rate, T_p, lag, valve, sgn, u_act is not None)
    runaway = None
    if slide is not None:
        runaway = coulomb_from_runaway(
            t, F, x, direction=valve, index=k_on, x_rest=x_rest, F_s=F_s, m=slide.m,
            k_f=slide.k_f, v_s=slide.v_s, delta=slide.delta, v_s_range=slide.v_s_range,
            k_f_range=slide.k_f_range,
            stop=stop, stroke=stroke, rest=rest,
        )  # fmt: skip
    return BreakawayEvent(
        t_break=t0,
        direction=valve,
        F_s=float(F_s),
        u_co=u_at,
        u_static=u_static,
        rate=None if rate is None else float(rate),
        lag=float(lag),
        sigma_t=float(sigma_t),
        sigma_F=float(math.hypot(F_se, F_slope * sigma_t)),
        sigma_u=None if rate is None else float(abs(rate) * sigma_t),
        F_noise=float(F_noise),
        x_rest=float(x_rest),
        band=float(h),
        index=k_on,
        runaway=runaway,
    )


def _static_command(curve: Any, F_s: float, A: float, where: str, t0: float) -> float | None:
    """The static command of the breakaway pressure F_s / A on the rising branch, or None
    with a warning when it lies outside the curve."""
    try:
        return float(curve.inverse_rising(F_s / A))
    except ValueError:
        warnings.warn(
            f"{where}: the breakaway pressure {F_s / A * 1e-6:.3g} MPa at "
            f"t = {t0:.3g} s is outside the valve's static curve; no u_static",
            EpidWarning,
            stacklevel=5,  # the caller of find_breakaways (via its scan and make_event)
        )
        return None


def _warn_lag_and_direction(  # noqa: PLR0913
    where: str, t0: float, rate: float | None, T_p: float | None, lag: float, valve: int,
    sgn: int, logged: bool,
) -> None:  # fmt: skip
    """A ramp too fast for u_co (its command leads the pressure by rate T_p), and a
    position that moves against the valve that drives it."""
    if T_p is not None and lag > LAG_WARN:
        warnings.warn(
            f"{where}: the ramp at t = {t0:.3g} s rises at {rate:.3g} V/s, so the "
            f"logged command leads the pressure by about {lag:.3g} V (rate * T_p, "
            f"T_p = {T_p:g} s); ramp slower than {LAG_WARN / T_p:.2g} V/s for u_co "
            "or use u_static",
            EpidWarning,
            stacklevel=5,  # the caller of find_breakaways (via its scan and make_event)
        )
    if valve * sgn < 0:
        drives = f"valve {'A' if valve > 0 else 'B'}" if logged else "the force"
        warnings.warn(
            f"{where}: at t = {t0:.3g} s the position moves {'-' if sgn < 0 else '+'}x "
            f"while {drives} drives {'+' if valve > 0 else '-'}x; does x point the other "
            "way in this log?",
            EpidWarning,
            stacklevel=5,  # the caller of find_breakaways (via its scan and make_event)
        )
