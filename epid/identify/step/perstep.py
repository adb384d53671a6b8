"""Each step's own fit: its window, the joint model of every other jump subtracted, a
free level, the raw command step (the step's apparent gain)."""

from __future__ import annotations

import math

import numpy as np

from epid.identify.step import detection as det
from epid.identify.step import response as resp
from epid.identify.step.design import BLOCK_MAX_EVENTS
from epid.identify.step.detection import Step
from epid.identify.step.result import StepFit
from epid.identify.step.uncertainty import covariance, fit_stats, stderrs
from epid.identify.step.varpro import DataSet, Solver

__all__ = ["fit_each_step", "MIN_SETTLE_TP"]

#: Data wanted after the first step, in time constants (less gives a warning).
MIN_SETTLE_TP = 3.0


def _step_note(st: Step, T_own: float, T_hi: float, dur: float, T: float) -> str:
    """The note of a step's own fit: a reversal step (the valve's play), outside the
    linear range, a time constant at its upper bound, or a short window."""
    parts = []
    if st.outside:
        parts.append("outside the linear range: left out of the joint fit")
    if st.reversal and abs(st.du_effective) < 1e-12:
        parts.append("reversal step inside the valve's dead band: no response expected")
    elif st.reversal and abs(st.du_effective - st.size) > 1e-12:
        parts.append("reversal: apparent gain lowered by the valve's hysteresis")
    if T_own >= 0.999 * T_hi:
        parts.append("no settled response in the window")
    elif dur < MIN_SETTLE_TP * T:
        parts.append(f"window {dur / T:.1f} T_p < {MIN_SETTLE_TP:g} T_p: own fit uncertain")
    return "; ".join(parts)


def fit_each_step(t, y, steps, ev, J, T, th, c, dead_time, h, uni, n) -> list[StepFit]:
    """Each step on its own window, the joint model of the other jumps subtracted.

    Windows of at least 4000 samples are fitted on block means of T/20 (uniform logs:
    exact block means of the model).

    Parameters
    ----------
    t : numpy.ndarray, s
        Sample times.
    y : numpy.ndarray
        The output (output unit).
    steps : list[Step]
        The steps to fit, each on its window (:func:`~epid.identify.step.detection.windows`).
    ev : numpy.ndarray of int
        The samples where the joint model's input jumps.
    J : numpy.ndarray
        The joint model's output jump at each (output unit).
    T : float, s
        The joint fit's time constant (the start of each search).
    th : float, s
        The joint fit's dead time.
    c : float
        The joint fit's initial level (output unit).
    dead_time : bool
        Fit each step's dead time (else it is fixed at 0).
    h : float, s
        The sample time (uniform) or the median interval.
    uni : bool
        The sampling is uniform.
    n : int
        Samples in the log.

    Returns
    -------
    list[StepFit]
        Per step: T_p [s], K_p, dead time [s], the level before it (output unit), standard
        errors, fit %, residual RMS, window size and start [s], and a note.
    """
    out: list[StepFit] = []
    for i, (st, (a, b)) in enumerate(zip(steps, det.windows(steps, t), strict=True)):
        nxt = steps[i + 1].index if i + 1 < len(steps) else n
        own = (ev >= st.index) & (ev < nxt)
        tw, yw = t[a:b], y[a:b]
        # the joint model of every other jump (exact at the sample times)
        if uni and ev.size <= BLOCK_MAX_EVENTS:
            base = np.full(b - a, c)
            resp.add_x(base, 0, ev[~own] - a + th / h, J[~own], h / T, 1.0)
        else:
            base = c + resp.x_events(tw, t[ev[~own]] + th, J[~own], T)
        k0 = st.index - a
        if uni:

            def X(Tq, thq, k0=k0, m=b - a, size=st.size):
                x = np.zeros(m)
                resp.add_x(x, 0, np.array([k0 + thq / h]), np.array([size]), h / Tq, 1.0)
                return x[None, :]
        else:
            t_s = st.t

            def X(Tq, thq, tw=tw, t_s=t_s, size=st.size):
                return (size * -np.expm1(-np.clip(tw - t_s - thq, 0.0, None) / Tq))[None, :]

        dur = st.duration
        solver = Solver(
            (max(0.25 * h, 1e-3 * dur), 5.0 * dur), max(min(0.5 * dur, 4 * T), 2 * h),
            not dead_time, ("K",),
        )  # fmt: skip
        yr = yw - base
        if yw.size > 4000 and uni:
            mb = max(1, int(math.floor(T / 20.0 / h)))
            starts = resp.block_starts(b - a, mb, [k0])
            mm = np.diff(np.append(starts, b - a)).astype(float)
            yb = np.add.reduceat(yr, starts) / mm
            sa = starts.astype(float)
            sig0 = np.array([float(k0)])
            dv0 = np.array([st.size])

            def Xb(Tq, thq, sa=sa, mm=mm, sig0=sig0, dv0=dv0):
                return resp.x_blocks(sa, mm, sig0 + thq / h, dv0, h / Tq)[None, :]

            data = DataSet(yb, mm, Xb)
        else:
            data = DataSet(yr, None, X)
        sol = solver.polish(data, T, th)
        cov, _ = covariance(sol)
        se_all = stderrs(sol, cov)
        se = {
            "T_p": se_all["T"],
            "K_p": se_all["K"],
            "dead_time": se_all.get("theta", 0.0),
            "initial_level": se_all.get("c", 0.0),
        }
        Ti, Ki, thi, ci = sol.T, float(sol.b[0]), sol.theta, sol.c
        yhat = base + ci + Ki * X(Ti, thi)[0]
        fp, rms = fit_stats(yw, yw - yhat)
        level = float(base[k0] + ci) if k0 < base.size else float(ci)
        out.append(
            StepFit(
                step=st, T_p=Ti, K_p=Ki, dead_time=thi, initial_level=level, stderr=se,
                fit_percent=fp, rms=rms, n=int(b - a), t_start=float(t[a]),
                note=_step_note(st, Ti, solver.T_hi, dur, T),
            )
        )  # fmt: skip
    return out
