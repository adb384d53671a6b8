"""The input checks of a step fit: the samples, and the steps that are fitted.

:func:`samples` refuses what no fit can use (shapes, too few samples, non-finite values,
time not increasing) and finds the sample time; :func:`fitted_steps` finds the command's
steps, flags those left out of the joint fit (outside the valve's linear range, on a
plateau of the output) and refuses a saturated output.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from epid.errors import DataError
from epid.identify.step import detection as det
from epid.identify.step import response as resp
from epid.identify.step.detection import Step
from epid.identify.step.options import FitStepOptions
from epid.identify.step.order import median

__all__ = ["Samples", "samples", "fitted_steps"]


@dataclass(frozen=True, eq=False)
class Samples:
    """The checked samples: float64, 1-D, finite, time strictly increasing.

    Attributes
    ----------
    t, u, y : ndarray
        Time (s), command and output.
    h : float, s
        The sample time (uniform) or the median interval.
    uniform : bool
        The sampling is uniform (:func:`epid.identify.step.response.is_uniform`).
    nzi : ndarray of int
        The samples after which the command changes (``diff(u) != 0``).
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    h: float
    uniform: bool
    nzi: np.ndarray

    @property
    def n(self) -> int:
        return int(self.t.size)


def samples(t, u, y, names: dict[str, str]) -> Samples:
    """The arrays checked and the sample time found.

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    u : numpy.ndarray
        The command (input unit).
    y : numpy.ndarray
        The output (output unit).
    names : dict[str, str]
        The messages' names; ``"u"`` and ``"y"`` name the command and the output.

    Returns
    -------
    Samples
        Contiguous float64 copies, the sample time [s] (uniform, or the median interval) and
        whether the sampling is uniform; ``nzi`` left empty.

    Raises
    ------
    DataError
        Different shapes, fewer than 10 samples, a value not finite, time not increasing.
    """
    t = np.ascontiguousarray(t, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    if not (t.shape == u.shape == y.shape) or t.ndim != 1:
        raise DataError("time, command and output must be 1-D arrays of the same length")
    n = t.size
    if n < 10:
        raise DataError(f"only {n} samples; record at least a few time constants of data")
    for arr, nm in ((t, "time"), (u, names["u"]), (y, names["y"])):
        if not math.isfinite(float(arr.sum())) and not np.all(np.isfinite(arr)):
            k = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise DataError(f"{nm} is not finite at sample {k}; remove or fill that row")
    if not math.isfinite(float(t[-1] - t[0])):
        raise DataError("the time span is not finite; check the time column and its unit")
    uni, h = resp.is_uniform(t)
    if not uni:
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise DataError("time must be strictly increasing")
        h = median(dt)
        del dt
    return Samples(t, u, y, h, uni, np.empty(0, dtype=np.intp))


def fitted_steps(
    s: Samples, opts: FitStepOptions, names: dict[str, str]
) -> tuple[Samples, list[Step]]:
    """The command's steps (reversals marked, those left out flagged) and ``s`` with the
    command's change points.

    Parameters
    ----------
    s : Samples
        The checked samples (:func:`samples`).
    opts : FitStepOptions
        The fit's options (smallest step, command before the log, linear range, plateaus,
        sensor range).
    names : dict[str, str]
        The messages' names (``"u"``, ``"y"``, ``"y_unit"``).

    Returns
    -------
    tuple[Samples, list[Step]]
        ``s`` with ``nzi`` (the samples after which the command changes), and the steps.

    Raises
    ------
    DataError
        No step in the command; no step left in the linear range; a saturated output.
    """
    t, u, y = s.t, s.u, s.y
    d_u = np.diff(u)
    nzi = np.flatnonzero(d_u != 0)
    steps = det._find_steps(t, u, opts.min_step, d_u, nzi, opts.u_before)
    del d_u
    if not steps:
        raise DataError(
            f"no step in the {names['u']} (it varies by {np.ptp(u):.4g} at most); "
            "record a log in which the command jumps at least once and is then held, or, "
            "if the log starts at the step, give the command before it with --u-before"
        )
    flagged = _flag_outside(t, y, steps, opts.linear_range, opts.plateaus, names)
    steps = det.mark_reversals(flagged, 0.0)
    if not any(not st.outside for st in steps):
        raise DataError(_no_step_left(steps, opts.linear_range))
    sign = _gain_sign(t, y, steps)
    det.check_saturation(t, y, steps, names, sign, opts.sensor_range)
    return dataclasses.replace(s, nzi=nzi), steps


def _flag_outside(t, y, steps, linear_range, plateaus, names) -> list[Step]:
    why: dict[int, str] = {}
    if linear_range is not None:
        why.update(_outside_linear_range(steps, linear_range, names))
    if plateaus:
        for i, reason in _on_plateaus(t, y, steps, names).items():
            why.setdefault(i, reason)
    if not why:
        return steps
    return [dataclasses.replace(s, outside=why.get(i, "")) for i, s in enumerate(steps)]


def _outside_linear_range(steps, linear_range, names) -> dict[int, str]:
    lo, hi = linear_range
    why: dict[int, str] = {}
    for i, s in enumerate(steps):
        if s.u_after > hi + 1e-9:
            why[i] = (
                f"{names['u']} {s.u_after:.4g} above the valve's linear range (u_hi = {hi:.4g})"
            )
        elif s.u_after < lo - 1e-9:
            why[i] = (
                f"{names['u']} {s.u_after:.4g} below the valve's linear range (u_lo = {lo:.4g})"
            )
    return why


def _on_plateaus(t, y, steps, names) -> dict[int, str]:
    # per direction: a valve's play shifts the falling branch against the rising one
    why: dict[int, str] = {}
    ys = det.settled_levels(t, y, steps)
    ua = np.array([s.u_after for s in steps])
    for sign in (1.0, -1.0):
        idx = [i for i, s in enumerate(steps) if np.sign(s.size) == sign]
        found = det.plateau_levels(ua[idx], ys[idx])
        for j, reason in found.items():
            why.setdefault(
                idx[j], f"the settled {names['y']} shows a plateau ({reason} of the command)"
            )
    return why


def _no_step_left(steps: list[Step], linear_range) -> str:
    levels = ", ".join(f"{s.u_after:.3g}" for s in steps[:8])
    if linear_range is not None:
        lo, hi = linear_range
        return (
            f"no step is left inside the valve's linear range {lo:.3g} .. {hi:.3g} (the steps "
            f"go to {levels}); record steps between levels inside {lo:.3g} .. {hi:.3g}"
        )
    return (
        f"every step's level lies on a plateau of the output (the steps go to {levels}); "
        "record steps between levels where the output still follows the command"
    )


def _gain_sign(t, y, steps) -> float:
    """The sign of the gain from the settled output across each step (1 if unclear)."""
    ys = det.settled_levels(t, y, steps)
    prev = float(y[: max(steps[0].index, 1)].mean())
    acc = 0.0
    for s, v in zip(steps, ys.tolist(), strict=True):
        if math.isfinite(v):
            acc += (v - prev) * s.size
            prev = v
    return -1.0 if acc < 0 else 1.0
