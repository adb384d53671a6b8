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
import math

import numpy as np

from epid.errors import DataError, FitError
from epid.identify.step import detection as det
from epid.identify.step import response as resp
from epid.identify.step.design import (
    BLOCK_MAX_EVENTS,
    BLOCK_MIN_N,
    Design,
    block_data,
    mean_blocks,
    predict_events,
)  # fmt: skip
from epid.identify.step.detection import Step
from epid.identify.step.order import median
from epid.identify.step.perstep import MIN_SETTLE_TP, fit_each_step
from epid.identify.step.residuals import whiteness
from epid.identify.step.result import StepFit, StepFitResult
from epid.identify.step.uncertainty import Z95, covariance, fit_stats, stderrs
from epid.identify.step.varpro import DataSet, Solver

__all__ = ["fit_step", "MIN_SETTLE_TP"]


def fit_step(
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    *,
    dead_time: bool = True,
    play_width: float = 0.0,
    estimate_play: bool = False,
    play_reference: float | None = None,
    T_hint: float | None = None,
    per_step: bool | None = None,
    min_step: float | None = None,
    names: dict[str, str] | None = None,
    warn_reversals: bool = True,
    u_before: float | None = None,
    y0: float | None = None,
    sensor_range: tuple[float, float] | None = None,
    linear_range: tuple[float, float] | None = None,
    plateaus: bool = False,
) -> StepFitResult:
    """Fit K/(T s + 1) e^(-theta s) to a log with one step or many.

    Parameters
    ----------
    t : ndarray, s
        Sample times, strictly increasing (uneven sampling and gaps allowed).
    u : ndarray
        Command (V for a valve), held between samples.
    y : ndarray
        Output (Pa, or any unit for a raw log).
    dead_time : bool
        Estimate theta >= 0 (True) or fix it at 0.
    play_width : float, input unit
        Loop width of the play operator applied to the command when it is not estimated.
    estimate_play : bool
        Estimate the loop width from the reversal steps when the log has one (a valve).
    play_reference : float, input unit
        A width to compare the estimate with (the project's); a warning when they differ.
    T_hint : float, s
        A time constant known beforehand, only for the message when none is found.
    per_step : bool or None
        Fit each step on its own window; None: unless the input is PRBS-like.
    min_step : float, input unit
        Smallest command change counted as a step (default: automatic).
    names : dict
        ``{"u": ..., "y": ...}`` column names for messages, and ``"y_unit"``: the unit of
        ``y`` (SI, e.g. "Pa"; values in messages are shown in its engineering unit, MPa).
    warn_reversals : bool
        Warn when steps reverse and no play is applied (valve logs).
    u_before : float, input unit
        The command before the log: the log starts at a step from that level.
    y0 : float, output unit
        Fix the initial level (the output at rest) instead of estimating it.
    sensor_range : (float, float), output unit
        The sensor's range: an output at its limits is saturated.
    linear_range : (float, float), input unit
        The valve's linear range: steps to levels outside it are left out of the joint fit.
    plateaus : bool
        Also leave out levels where the settled output shows a plateau.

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
    names = {"u": "command", "y": "output", **(names or {})}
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

    d_u = np.diff(u)
    nzi = np.flatnonzero(d_u != 0)
    steps = det._find_steps(t, u, min_step, d_u, nzi, u_before)
    del d_u
    if not steps:
        raise DataError(
            f"no step in the {names['u']} (it varies by {np.ptp(u):.4g} at most); "
            "record a log in which the command jumps at least once and is then held, or, "
            "if the log starts at the step, give the command before it with --u-before"
        )
    steps = det.mark_reversals(_flag_outside(t, y, steps, linear_range, plateaus, names), 0.0)
    kept_steps = [s for s in steps if not s.outside]
    if not kept_steps:
        raise DataError(_no_step_left(steps, linear_range))
    sign = _gain_sign(t, y, steps)
    det.check_saturation(t, y, steps, names, sign, sensor_range)

    # the levels of the held command and the direction of the last step into each
    lev_idx = np.concatenate([[0], nzi + 1])
    lev_val = u[lev_idx]
    step_at = {s.index: s for s in steps}
    first_dir = float(np.sign(steps[0].size))
    direction = np.empty(lev_idx.size)
    excluded = np.zeros(lev_idx.size, dtype=bool)
    cur, out_now = first_dir, False
    for i, k in enumerate(lev_idx.tolist()):
        s = step_at.get(k)
        if s is not None:
            cur, out_now = float(np.sign(s.size)), bool(s.outside)
        direction[i], excluded[i] = cur, out_now
    u_rest = float(lev_val[0]) if u_before is None else float(u_before)
    starts_at_step = u_before is not None and u_rest != lev_val[0]
    reversals = [s for s in kept_steps if s.reversal]
    estimating = bool(estimate_play and reversals)
    w_fixed = 0.0 if estimating else float(play_width)

    # per-level coefficient sequences of the columns; the rest level comes first
    vals = np.concatenate([[u_rest], lev_val])
    dirs = np.concatenate([[first_dir], direction])
    excl = np.concatenate([[False], excluded])
    cols: list[np.ndarray] = [np.where(excl, 0.0, vals - dirs * 0.5 * w_fixed)]
    col_names = ["K"]
    if estimating:
        cols.append(np.where(excl, 0.0, -0.5 * dirs))
        col_names.append("Kw")
    seg_starts = [s.index for s in steps if s.outside]
    for s in steps:
        if s.outside:
            nxt = next((q.index for q in steps if q.index > s.index), n)
            seg = np.zeros(vals.size)
            seg[1:] = ((lev_idx >= s.index) & (lev_idx < nxt)).astype(float)
            cols.append(seg)
            col_names.append(f"level@{s.t:g}")
    ev = lev_idx[1:]
    jumps = [np.diff(c)[1:] for c in cols]  # jumps at the level changes inside the log
    if starts_at_step:
        ev = np.concatenate([[0], ev])
        jumps = [np.concatenate([[c[1] - c[0]], np.diff(c)[1:]]) for c in cols]
    # a start not at rest: the lag's state at t0 is free (a unit jump at the first sample
    # whose coefficient is the initial state), unless the log starts at a step or y0 is fixed
    noise = det.noise_level(y[: steps[0].index]) if steps[0].index >= 40 else 0.0
    drift = None if starts_at_step else det.start_drift(t, y, steps, noise)
    free_start = drift is not None and y0 is None
    if free_start:
        ev = np.concatenate([[0], ev])
        jumps = [np.concatenate([[0.0], j]) for j in jumps]
        unit0 = np.zeros(ev.size)
        unit0[0] = 1.0
        jumps.append(unit0)
        col_names.append("x0")
    design = Design(t, ev, jumps, col_names, h, uni)

    # the samples fitted: not those of levels outside the linear range
    drop = None
    if seg_starts:
        drop = np.zeros(n, dtype=bool)
        for s in steps:
            if s.outside:
                nxt = next((q.index for q in steps if q.index > s.index), n)
                drop[s.index : nxt] = True
    keep_idx = None if drop is None else np.flatnonzero(~drop)

    first_t = steps[0].t
    longest = max(s.duration for s in steps)
    T_lo = 0.25 * h
    T_hi = 5.0 * max(longest, h)
    theta_max = max(0.5 * (float(t[-1]) - first_t), 2 * h)
    solver = Solver((T_lo, T_hi), theta_max, not dead_time, tuple(col_names), c=y0)

    blocks = uni and n >= BLOCK_MIN_N and 0 < ev.size <= BLOCK_MAX_EVENTS
    if blocks:
        win = det.windows(steps, t)
        breaks = [*ev.tolist(), *[a for a, _ in win], *[b for _, b in win]]
        coarse, _ = block_data(design, y, resp.block_starts(n, max(1, n // 1000), breaks), drop)
        T0, th0 = solver.grid(coarse, h)
        s0 = solver.polish(coarse, T0, th0, iters=40, tol=1e-9)
        fine_starts = resp.block_starts(n, max(1, int(math.floor(s0.T / 20.0 / h))), breaks)
        fine, _ = block_data(design, y, fine_starts, drop)
        sol = solver.polish(fine, s0.T, s0.theta, iters=10, tol=1e-7)
    else:
        nk = n if keep_idx is None else keep_idx.size
        m1 = max(1, nk // 2000)
        coarse = mean_blocks(design, t, y, keep_idx, m1) if m1 > 1 else None
        full = DataSet(
            y if keep_idx is None else y[keep_idx], None,
            lambda T, th: design.X_samples(T, th, keep_idx),
        )  # fmt: skip
        first = coarse if coarse is not None else full
        T0, th0 = solver.grid(first, h)
        s0 = solver.polish(first, T0, th0, iters=40, tol=1e-9)
        T0, th0 = s0.T, s0.theta
        m2 = int(max(1, min(math.floor(T0 / 20.0 / h), nk // 2000)))
        if coarse is not None and m2 < m1:
            s0 = solver.polish(mean_blocks(design, t, y, keep_idx, m2), T0, th0, 10, 1e-6)
            T0, th0 = s0.T, s0.theta
        if nk > 200000:
            mf = max(1, int(math.floor(T0 / 100.0 / h)))
            last = mean_blocks(design, t, y, keep_idx, mf) if mf > 1 else full
            sol = solver.polish(last, T0, th0, iters=3, tol=1e-4)
        else:
            sol = solver.polish(full, T0, th0, iters=3 if nk > 40000 else 20, tol=1e-7)

    T, th = sol.T, sol.theta
    if T >= 0.999 * T_hi or T <= 1.001 * T_lo:
        what = "slower than the log" if T >= 0.999 * T_hi else "faster than the sampling"
        raise FitError(
            f"no first-order response found in the {names['y']} column (the time constant "
            f"would be {what}: {T:.4g} s against a sample time of {h:.4g} s and a longest "
            f"hold of {longest:.4g} s); record a log that holds each step for at least "
            f"{MIN_SETTLE_TP:g} time constants" + (f" (T_p = {T_hint:g} s)" if T_hint else "")
        )
    warn: list[str] = []
    if dead_time and th >= 0.999 * theta_max:
        warn.append(
            f"the dead time sits at its upper bound {theta_max:.4g} s (half the data after "
            "the first step): the response is not seen; record a longer log"
        )
    if th < 1e-9 * T:
        th = 0.0  # a bound reached numerically: print 0, not 1e-23
    cov, method = covariance(sol)
    se_all = stderrs(sol, cov)
    K = float(sol.b[0])
    c = float(sol.c)
    offset0 = 0.0
    if free_start:
        # the rest level is c + a (the output the initial state decays to); y(t0) = c
        i_c, i_a = sol.names.index("c"), sol.names.index("x0")
        a0 = float(sol.b[col_names.index("x0")])
        var = cov[i_c, i_c] + cov[i_a, i_a] + 2 * cov[i_c, i_a]
        se_all["c"] = float(math.sqrt(max(var, 0.0)))
        c, offset0 = c + a0, -a0
    se = {
        "T_p": se_all["T"],
        "K_p": se_all["K"],
        "dead_time": se_all.get("theta", 0.0),
        "initial_level": se_all.get("c", 0.0),
    }
    width = w_fixed
    if estimating:
        i_k, i_w = sol.names.index("K"), sol.names.index("Kw")
        B = float(sol.b[1])
        width = B / K
        var = (cov[i_w, i_w] - 2 * width * cov[i_w, i_k] + width**2 * cov[i_k, i_k]) / K**2
        se["play_width"] = float(math.sqrt(max(var, 0.0)))
    # the whole log's residual (the samples fitted) for fit % and RMS
    J = design.combined(sol.b)
    yhat = predict_events(t, ev, J, h, uni, T, th, c + offset0)  # c + offset0: y(t0)
    r = y - yhat
    rk = r if keep_idx is None else r[keep_idx]
    yk = y if keep_idx is None else y[keep_idx]
    if not abs(K) > 4.0 * se["K_p"]:
        raise FitError(
            f"the {names['y']} does not respond to the steps of the {names['u']} (gain "
            f"{K:.4g} +- {se['K_p']:.2g}, fit {fit_stats(yk, rk)[0]:.1f} %); check the "
            "columns, or record with larger command steps"
        )
    est = {"T_p": T, "K_p": K, "dead_time": th, "initial_level": c}
    if estimating:
        est["play_width"] = width
    ci = {}
    for k, v in est.items():
        lo, hi = v - Z95 * se[k], v + Z95 * se[k]
        if k == "dead_time":
            lo = max(lo, 0.0)
        ci[k] = (float(lo), float(hi))
    fit_pc, rms = fit_stats(yk, rk)
    white = whiteness(rk, h)

    after = float(t[-1]) - first_t
    if after < MIN_SETTLE_TP * T:
        warn.append(
            f"the step at t = {first_t:g} s has only {after:.4g} s of data after it, less than "
            f"{MIN_SETTLE_TP:g} T_p = {MIN_SETTLE_TP * T:.4g} s (T_p = {T:.4g} s from the fit): "
            f"the result is uncertain; hold the command for at least {MIN_SETTLE_TP * T:.3g} s "
            f"after the step (better {5 * T:.3g} s)"
        )
    if drift is not None:
        how = (
            "fitted with a free initial state of the lag"
            if free_start
            else "fitted through (the initial level is fixed)"
        )
        warn.append(
            f"the {names['y']} moves by {det.level_text(drift, names)} before the first step "
            f"(t = {first_t:g} s): "
            f"the plant was not at rest at the start ({how}); crop the log with --from once "
            "it settled, or record a longer rest before the first step"
        )
    if estimating:
        lo, hi = ci["play_width"]
        if (
            play_reference is not None
            and not lo <= play_reference <= hi
            and abs(width - play_reference) > 0.1 * max(abs(play_reference), abs(width))
        ):
            warn.append(
                f"the loop width from the reversal steps is {width:.3g} (95 % {lo:.3g} .. "
                f"{hi:.3g}), the project's [valve] width is {play_reference:.3g}: the valve's "
                "hysteresis differs from the project's; run 'epid hysteresis' on a sweep"
            )
    rev = [s for s in kept_steps if s.reversal]
    if rev and width == 0 and not estimating and warn_reversals:
        warn.append(
            f"{len(rev)} step(s) reverse the command's direction; with valve hysteresis "
            "their apparent gain is lower (see the per-step K_p), and no play operator was "
            "applied to the joint fit"
        )
    for s in steps:
        if s.outside:
            warn.append(
                f"the step at t = {s.t:g} s to {s.u_after:.4g} is left out of the joint fit: "
                f"{s.outside}"
            )
    steps = det.mark_reversals(steps, width)

    note = ""
    if per_step is None and det.prbs_like(steps, T):
        med = median([s.duration for s in steps])
        note = (
            f"per-step fits skipped: {len(steps)} steps held {med / T:.2g} T_p on median "
            "(a PRBS-like input, no step settles); pass --per-step to make them"
        )
        per_step = False
    fits: list[StepFit] = []
    if per_step is None or per_step:
        fits = fit_each_step(t, y, steps, ev, J, T, th, c + offset0, dead_time, h, uni, n)
    z_rest = u_rest - first_dir * 0.5 * width
    return StepFitResult(
        T_p=T,
        K_p=K,
        dead_time=th,
        initial_level=c,
        stderr=se,
        ci95=ci,
        fit_percent=fit_pc,
        rms=rms,
        n=n,
        steps=tuple(fits),
        all_steps=tuple(steps),
        play_width=float(width),
        play_estimated=estimating,
        dead_time_fixed=not dead_time,
        initial_level_fixed=y0 is not None,
        initial_offset=offset0,
        stderr_method=method,
        u_rest=u_rest,
        z_initial=float(lev_val[0] - direction[0] * 0.5 * width) if not starts_at_step else z_rest,
        sample_time=h,
        uniform=uni,
        per_step_note=note,
        warnings=tuple(warn),
        residuals=white,
    )


def predict(result: StepFitResult, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The joint model's output at ``t`` for the logged command ``u`` (free levels aside:
    a level left out of the linear range is drawn at its commanded value)."""
    y = resp.step_model(
        t, u, result.T_p, result.K_p, result.dead_time, result.initial_level,
        result.play_width, z0=result.z_initial, u_rest=result.u_rest,
    )  # fmt: skip
    if result.initial_offset:
        tau = np.clip(t - t[0] - result.dead_time, 0.0, None)
        y += result.initial_offset * np.exp(-tau / result.T_p)
    return y


def _flag_outside(t, y, steps, linear_range, plateaus, names) -> list[Step]:
    why: dict[int, str] = {}
    if linear_range is not None:
        lo, hi = linear_range
        for i, s in enumerate(steps):
            if s.u_after > hi + 1e-9:
                why[i] = (
                    f"{names['u']} {s.u_after:.4g} above the valve's linear range (u_hi = {hi:.4g})"
                )
            elif s.u_after < lo - 1e-9:
                why[i] = (
                    f"{names['u']} {s.u_after:.4g} below the valve's linear range (u_lo = {lo:.4g})"
                )
    if plateaus:
        # per direction: a valve's play shifts the falling branch against the rising one
        ys = det.settled_levels(t, y, steps)
        ua = np.array([s.u_after for s in steps])
        for sign in (1.0, -1.0):
            idx = [i for i, s in enumerate(steps) if np.sign(s.size) == sign]
            found = det.plateau_levels(ua[idx], ys[idx])
            for j, reason in found.items():
                why.setdefault(
                    idx[j], f"the settled {names['y']} shows a plateau ({reason} of the command)"
                )
    if not why:
        return steps
    return [dataclasses.replace(s, outside=why.get(i, "")) for i, s in enumerate(steps)]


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
