"""fit_step: the joint fit of a step log, each step's own fit, and the checks around them.

The joint model (module docstring of :mod:`epid.identify.step`) is written per level of
the held command: with levels ``v_i`` held from sample ``k_i``, the play state is
``z_i = v_i - d_i w/2`` (``d_i`` the direction of the last step into level i; the first
step is a full step), and ``x = sum_i (z_i - z_(i-1)) r_i(T, theta)`` with ``r_i`` the
unit response to the jump at ``k_i``. So the output ``y = c + K x`` is linear in ``c``,
``K``, ``K w`` (the play, when estimated from reversal steps) and ``K z_e`` for every level
``e`` left out of the linear range (a free level: its samples are not fitted, its jumps
in and out are). Only T and theta are searched (:mod:`epid.identify.step.varpro`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from epid.identify.step import detection as det
from epid.identify.step import judge
from epid.identify.step import response as resp
from epid.identify.step.estimates import Estimates, estimates
from epid.identify.step.inputs import Samples, fitted_steps, samples
from epid.identify.step.joint import Joint, joint_design
from epid.identify.step.options import FitStepOptions
from epid.identify.step.order import median
from epid.identify.step.perstep import MIN_SETTLE_TP, fit_each_step
from epid.identify.step.residuals import whiteness
from epid.identify.step.result import StepFit, StepFitResult
from epid.identify.step.solve import bounds, residual, solve
from epid.identify.step.uncertainty import fit_stats

__all__ = ["fit_step", "predict", "FitStepOptions", "MIN_SETTLE_TP"]


def fit_step(
    t: np.ndarray, u: np.ndarray, y: np.ndarray, options: FitStepOptions | None = None,
    **kwargs: Any,
) -> StepFitResult:  # fmt: skip
    """Fit K/(T s + 1) e^(-theta s) to a log with one step or many.

    Parameters
    ----------
    t : ndarray, s
        Sample times, strictly increasing (uneven sampling and gaps allowed).
    u : ndarray
        Command (V for a valve), held between samples.
    y : ndarray
        Output (Pa, or any unit for a raw log).
    options : FitStepOptions
        What the fit may assume and estimate (:class:`FitStepOptions`, defaults: a raw log).
    **kwargs
        Fields of :class:`FitStepOptions` (``dead_time=False``, ``u_before=1.2``, ...),
        replacing those of ``options``.

    Returns
    -------
    StepFitResult

    Raises
    ------
    DataError
        No step in the command; no step left in the linear range; a saturated output;
        non-finite values; time not increasing.
    FitError
        The time constant sits at a bound (no first-order response), or no response.
    """
    opts = dataclasses.replace(options or FitStepOptions(), **kwargs)
    names = opts.labels()
    s, steps = fitted_steps(samples(t, u, y, names), opts, names)
    joint = joint_design(s, steps, opts)
    b = bounds(s, steps)
    sol = solve(s, steps, joint, b, opts.dead_time, opts.y0)
    judge.time_constant(sol.T, b, s.h, names, opts.T_hint)
    warn = judge.dead_time_bound(sol.theta, b, opts.dead_time)
    e = estimates(sol, joint)
    # the whole log's residual (the samples fitted) for fit % and RMS
    J, rk, yk = residual(s, joint, sol, e.theta, e.c + e.offset0)  # c + offset0: y(t0)
    judge.significance(e, names, yk, rk)
    warn += judge.warnings(e, joint, steps, float(s.t[-1]), b.first_t, opts, names)
    steps = det.mark_reversals(steps, e.width)
    per_step, note = _per_step(opts.per_step, steps, e.T)
    fits: list[StepFit] = []
    if per_step is None or per_step:
        fits = fit_each_step(
            s.t, s.y, steps, joint.ev, J, e.T, e.theta, e.c + e.offset0, opts.dead_time,
            s.h, s.uniform, s.n,
        )  # fmt: skip
    return _result(s, joint, e, steps, fits, fit_stats(yk, rk), whiteness(rk, s.h),
                   opts, note, warn)  # fmt: skip


def _per_step(per_step: bool | None, steps: list, T: float) -> tuple[bool | None, str]:
    """Whether each step gets its own fit, and the note when a PRBS-like input skips them."""
    if per_step is None and det.prbs_like(steps, T):
        med = median([s.duration for s in steps])
        return False, (
            f"per-step fits skipped: {len(steps)} steps held {med / T:.2g} T_p on median "
            "(a PRBS-like input, no step settles); pass --per-step to make them"
        )
    return per_step, ""


def _result(
    s: Samples, joint: Joint, e: Estimates, steps: list, fits: list[StepFit],
    stats: tuple[float, float], white, opts: FitStepOptions, note: str, warn: list[str],
) -> StepFitResult:  # fmt: skip
    width = e.width
    if joint.starts_at_step:
        z_initial = joint.u_rest - joint.first_dir * 0.5 * width
    else:
        z_initial = float(joint.lev_val[0] - joint.direction[0] * 0.5 * width)
    return StepFitResult(
        T_p=e.T,
        K_p=e.K,
        dead_time=e.theta,
        initial_level=e.c,
        stderr=e.se,
        ci95=e.ci,
        fit_percent=stats[0],
        rms=stats[1],
        n=s.n,
        steps=tuple(fits),
        all_steps=tuple(steps),
        play_width=float(width),
        play_estimated=joint.estimating,
        dead_time_fixed=not opts.dead_time,
        initial_level_fixed=opts.y0 is not None,
        initial_offset=e.offset0,
        stderr_method=e.method,
        u_rest=joint.u_rest,
        z_initial=z_initial,
        sample_time=s.h,
        uniform=s.uniform,
        per_step_note=note,
        warnings=tuple(warn),
        residuals=white,
    )


def predict(result: StepFitResult, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The joint model's output at ``t`` for the logged command ``u`` (free levels aside:
    a level left out of the linear range is drawn at its commanded value).

    Parameters
    ----------
    result : StepFitResult
        The fit (T_p [s], K_p, dead time [s], initial level and offset, play width).
    t : numpy.ndarray, s
        Sample times.
    u : numpy.ndarray
        The logged command (input unit).

    Returns
    -------
    numpy.ndarray
        The model's output at each ``t`` (output unit).
    """
    y = resp.step_model(
        t, u, result.T_p, result.K_p, result.dead_time, result.initial_level,
        result.play_width, z0=result.z_initial, u_rest=result.u_rest,
    )  # fmt: skip
    if result.initial_offset:
        tau = np.clip(t - t[0] - result.dead_time, 0.0, None)
        y += result.initial_offset * np.exp(-tau / result.T_p)
    return y
