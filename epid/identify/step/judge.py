"""The judgements of a joint step fit: bounds, significance, settling, drift, reversals.

The bound of T and the significance of the gain refuse the fit (:class:`FitError`);
the rest are warnings (one line each) returned in the order the result lists them.
"""

from __future__ import annotations

from epid.errors import FitError
from epid.identify.step import detection as det
from epid.identify.step.detection import Step
from epid.identify.step.estimates import Estimates
from epid.identify.step.joint import Joint
from epid.identify.step.options import FitStepOptions
from epid.identify.step.perstep import MIN_SETTLE_TP
from epid.identify.step.solve import Bounds
from epid.identify.step.uncertainty import fit_stats

__all__ = ["time_constant", "dead_time_bound", "significance", "warnings"]


def time_constant(T: float, b: Bounds, h: float, names: dict[str, str], T_hint) -> None:
    """A FitError when T sits at a bound of the search: no first-order response.

    Parameters
    ----------
    T : float, s
        The fitted time constant.
    b : Bounds
        The search's bounds (and the longest hold, for the message).
    h : float, s
        The sample time, for the message.
    names : dict[str, str]
        The messages' names (``"y"``: the output column).
    T_hint : float | None, s
        The expected T_p, named in the message when given.

    Raises
    ------
    FitError
        T is within 0.1 % of the search's lower or upper bound.
    """
    if T >= 0.999 * b.T_hi or T <= 1.001 * b.T_lo:
        what = "slower than the log" if T >= 0.999 * b.T_hi else "faster than the sampling"
        raise FitError(
            f"no first-order response found in the {names['y']} column (the time constant "
            f"would be {what}: {T:.4g} s against a sample time of {h:.4g} s and a longest "
            f"hold of {b.longest:.4g} s); record a log that holds each step for at least "
            f"{MIN_SETTLE_TP:g} time constants" + (f" (T_p = {T_hint:g} s)" if T_hint else "")
        )


def dead_time_bound(theta: float, b: Bounds, dead_time: bool) -> list[str]:
    """A warning when the dead time sits at its upper bound.

    Parameters
    ----------
    theta : float, s
        The fitted dead time.
    b : Bounds
        The search's bounds.
    dead_time : bool
        The dead time was fitted (else no warning).

    Returns
    -------
    list[str]
        One warning when theta is within 0.1 % of ``b.theta_max``; else empty.
    """
    if dead_time and theta >= 0.999 * b.theta_max:
        return [
            f"the dead time sits at its upper bound {b.theta_max:.4g} s (half the data after "
            "the first step): the response is not seen; record a longer log"
        ]
    return []


def significance(e: Estimates, names: dict[str, str], yk, rk) -> None:
    """A FitError when the gain is within 4 standard errors of 0: no response.

    Parameters
    ----------
    e : Estimates
        The joint fit's estimates (K and its standard error).
    names : dict[str, str]
        The messages' names (``"y"``, ``"u"``).
    yk : numpy.ndarray
        The fitted output samples (output unit), for the fit % in the message.
    rk : numpy.ndarray
        Their residuals (output unit).

    Raises
    ------
    FitError
        ``|K| <= 4 se(K)``.
    """
    if not abs(e.K) > 4.0 * e.se["K_p"]:
        raise FitError(
            f"the {names['y']} does not respond to the steps of the {names['u']} (gain "
            f"{e.K:.4g} +- {e.se['K_p']:.2g}, fit {fit_stats(yk, rk)[0]:.1f} %); check the "
            "columns, or record with larger command steps"
        )


def warnings(
    e: Estimates, joint: Joint, steps: list[Step], t_end: float, first_t: float,
    opts: FitStepOptions, names: dict[str, str],
) -> list[str]:  # fmt: skip
    """The warnings after the fit: settling, drift, the play's width, reversals, levels
    left out.

    Parameters
    ----------
    e : Estimates
        The joint fit's estimates.
    joint : Joint
        Its design (the drift before the first step, the play width).
    steps : list[Step]
        The command's steps.
    t_end : float, s
        The log's last time.
    first_t : float, s
        The first step's time.
    opts : FitStepOptions
        The fit's options (the play's reference width, whether to warn on reversals).
    names : dict[str, str]
        The messages' names.

    Returns
    -------
    list[str]
        The warnings, in that order; empty when there are none.
    """
    return [
        *_settling(e.T, t_end - first_t, first_t),
        *_drift(joint, names, first_t),
        *_play_reference(e, joint, opts.play_reference),
        *_reversals(e, joint, steps, opts.warn_reversals),
        *_left_out(steps),
    ]


def _settling(T: float, after: float, first_t: float) -> list[str]:
    if after < MIN_SETTLE_TP * T:
        return [
            f"the step at t = {first_t:g} s has only {after:.4g} s of data after it, less than "
            f"{MIN_SETTLE_TP:g} T_p = {MIN_SETTLE_TP * T:.4g} s (T_p = {T:.4g} s from the fit): "
            f"the result is uncertain; hold the command for at least {MIN_SETTLE_TP * T:.3g} s "
            f"after the step (better {5 * T:.3g} s)"
        ]
    return []


def _drift(joint: Joint, names: dict[str, str], first_t: float) -> list[str]:
    if joint.drift is None:
        return []
    how = (
        "fitted with a free initial state of the lag"
        if joint.free_start
        else "fitted through (the initial level is fixed)"
    )
    return [
        f"the {names['y']} moves by {det.level_text(joint.drift, names)} before the first step "
        f"(t = {first_t:g} s): "
        f"the plant was not at rest at the start ({how}); crop the log with --from once "
        "it settled, or record a longer rest before the first step"
    ]


def _play_reference(e: Estimates, joint: Joint, ref: float | None) -> list[str]:
    if not joint.estimating or ref is None:
        return []
    lo, hi = e.ci["play_width"]
    w = e.width
    if not lo <= ref <= hi and abs(w - ref) > 0.1 * max(abs(ref), abs(w)):
        return [
            f"the loop width from the reversal steps is {w:.3g} (95 % {lo:.3g} .. "
            f"{hi:.3g}), the project's [valve] width is {ref:.3g}: the valve's "
            "hysteresis differs from the project's; run 'epid hysteresis' on a sweep"
        ]
    return []


def _reversals(e: Estimates, joint: Joint, steps: list[Step], warn: bool) -> list[str]:
    rev = [s for s in steps if not s.outside and s.reversal]
    if rev and e.width == 0 and not joint.estimating and warn:
        return [
            f"{len(rev)} step(s) reverse the command's direction; with valve hysteresis "
            "their apparent gain is lower (see the per-step K_p), and no play operator was "
            "applied to the joint fit"
        ]
    return []


def _left_out(steps: list[Step]) -> list[str]:
    return [
        f"the step at t = {s.t:g} s to {s.u_after:.4g} is left out of the joint fit: {s.outside}"
        for s in steps
        if s.outside
    ]
