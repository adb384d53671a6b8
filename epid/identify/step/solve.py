"""The solve of the joint fit: the search bounds and the staged search over (T, theta).

The search (module docstring of :mod:`epid.identify.step`): a profile grid and
Levenberg-Marquardt on coarse block means, then finer ones, then every sample (or block
means of T/100 on logs longer than 200,000 samples); long uniform logs with few events
are fitted on exact block means of the response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from epid.identify.step import detection as det
from epid.identify.step import response as resp
from epid.identify.step.design import (
    BLOCK_MAX_EVENTS,
    BLOCK_MIN_N,
    block_data,
    mean_blocks,
    predict_events,
)  # fmt: skip
from epid.identify.step.detection import Step
from epid.identify.step.inputs import Samples
from epid.identify.step.joint import Joint
from epid.identify.step.varpro import DataSet, Solution, Solver

__all__ = ["Bounds", "bounds", "solve", "residual"]


@dataclass(frozen=True)
class Bounds:
    """The search's bounds, s: ``T_lo .. T_hi`` for T, ``0 .. theta_max`` for theta;
    ``longest`` the longest hold and ``first_t`` the first step's time (for messages)."""

    T_lo: float
    T_hi: float
    theta_max: float
    longest: float
    first_t: float


def bounds(s: Samples, steps: list[Step]) -> Bounds:
    """T from a quarter sample to 5 longest holds; theta up to half the data after the
    first step (at least two samples).

    Parameters
    ----------
    s : Samples
        The checked samples (the sample time and the last time).
    steps : list[Step]
        The command's steps (at least one).

    Returns
    -------
    Bounds
        ``T_lo``, ``T_hi``, ``theta_max``, the longest hold and the first step's time, all
        in s.
    """
    first_t = steps[0].t
    longest = max(st.duration for st in steps)
    theta_max = max(0.5 * (float(s.t[-1]) - first_t), 2 * s.h)
    return Bounds(0.25 * s.h, 5.0 * max(longest, s.h), theta_max, longest, first_t)


def solve(
    s: Samples, steps: list[Step], joint: Joint, b: Bounds, dead_time: bool, y0: float | None
) -> Solution:
    """The least-squares solution of the joint fit.

    A long uniform log with few command changes is solved on exact block means, any
    other on its samples.

    Parameters
    ----------
    s : Samples
        The checked samples.
    steps : list[Step]
        The command's steps.
    joint : Joint
        The joint fit's design.
    b : Bounds
        The search's bounds for T and theta.
    dead_time : bool
        Fit the dead time (else it is fixed at 0).
    y0 : float | None
        The initial level, fixed (output unit); None: fitted.

    Returns
    -------
    Solution
        T [s], theta [s], the level, the linear coefficients, the residual and the
        Jacobian.
    """
    solver = Solver((b.T_lo, b.T_hi), b.theta_max, not dead_time, tuple(joint.col_names), c=y0)
    if s.uniform and s.n >= BLOCK_MIN_N and 0 < joint.ev.size <= BLOCK_MAX_EVENTS:
        return _on_blocks(s, steps, joint, solver)
    return _on_samples(s, joint, solver)


def _on_blocks(s: Samples, steps: list[Step], joint: Joint, solver: Solver) -> Solution:
    """Exact block means of the response: a coarse grid, then blocks of T/20."""
    n, h, design, drop = s.n, s.h, joint.design, joint.drop
    win = det.windows(steps, s.t)
    breaks = [*joint.ev.tolist(), *[a for a, _ in win], *[b for _, b in win]]
    coarse, _ = block_data(design, s.y, resp.block_starts(n, max(1, n // 1000), breaks), drop)
    T0, th0 = solver.grid(coarse, h)
    s0 = solver.polish(coarse, T0, th0, iters=40, tol=1e-9)
    fine_starts = resp.block_starts(n, max(1, int(math.floor(s0.T / 20.0 / h))), breaks)
    fine, _ = block_data(design, s.y, fine_starts, drop)
    return solver.polish(fine, s0.T, s0.theta, iters=10, tol=1e-7)


def _on_samples(s: Samples, joint: Joint, solver: Solver) -> Solution:
    """Block means of the samples (coarse, then T/20), then every sample (or T/100)."""
    t, y, h, design, keep_idx = s.t, s.y, s.h, joint.design, joint.keep_idx
    nk = s.n if keep_idx is None else keep_idx.size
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
        return solver.polish(last, T0, th0, iters=3, tol=1e-4)
    return solver.polish(full, T0, th0, iters=3 if nk > 40000 else 20, tol=1e-7)


def residual(s: Samples, joint: Joint, sol: Solution, theta: float, y_t0: float):
    """The combined jumps ``J`` and the residuals and data of the samples fitted.

    Parameters
    ----------
    s : Samples
        The checked samples.
    joint : Joint
        The joint fit's design (the samples kept).
    sol : Solution
        The joint fit's optimum (T, the linear coefficients).
    theta : float, s
        The dead time to predict with (the estimate's, 0 at a bound).
    y_t0 : float
        The output at the first sample (output unit).

    Returns
    -------
    tuple[numpy.ndarray, numpy.ndarray, numpy.ndarray]
        The output's jump at each change instant, and the residual and the output at the
        samples fitted (output unit).
    """
    J = joint.design.combined(sol.b)
    yhat = predict_events(s.t, joint.ev, J, s.h, s.uniform, sol.T, theta, y_t0)
    r = s.y - yhat
    keep = joint.keep_idx
    rk = r if keep is None else r[keep]
    yk = s.y if keep is None else s.y[keep]
    return J, rk, yk
