"""The joint model's design: levels of the held command, their columns and events.

With levels ``v_i`` held from sample ``k_i`` (the rest level first), each column of the
linear part (``K``, ``K w`` when the play is estimated, ``K z_e`` per free level, the
initial state ``x0`` of a start not at rest) is a per-level coefficient sequence; its
jumps at the level changes are the events of :class:`epid.identify.step.design.Design`
(module docstring of :mod:`epid.identify.step.fit`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from epid.identify.step import detection as det
from epid.identify.step.design import Design
from epid.identify.step.detection import Step
from epid.identify.step.inputs import Samples
from epid.identify.step.options import FitStepOptions

__all__ = ["Joint", "joint_design"]


@dataclass(frozen=True, eq=False)
class Joint:
    """The design of the joint fit and what the result needs of its levels.

    Attributes
    ----------
    design : Design
        The columns' events and jumps.
    ev : ndarray of int
        The samples of the events (level changes; the first sample for a log that starts
        at its step or not at rest).
    col_names : list of str
        The linear columns: ``K``, ``Kw``, ``level@t``..., ``x0``.
    lev_val, direction : ndarray
        Each level's command and the direction of the last step into it.
    first_dir : float
        The first step's direction (+1 or -1).
    u_rest : float
        The command before the first level (``u_before`` when given).
    starts_at_step : bool
        The log starts at a step from ``u_rest``.
    estimating : bool
        The play's width is estimated (``Kw``).
    w_fixed : float
        The width applied when not estimated.
    drift : float or None
        How far the output moves before the first step when not at rest.
    free_start : bool
        The lag's initial state is estimated (``x0``).
    drop : ndarray of bool or None
        The samples not fitted (those of levels outside the linear range; None: none).
    keep_idx : ndarray of int or None
        The samples fitted (None: all).
    """

    design: Design
    ev: np.ndarray
    col_names: list[str]
    lev_val: np.ndarray
    direction: np.ndarray
    first_dir: float
    u_rest: float
    starts_at_step: bool
    estimating: bool
    w_fixed: float
    drift: float | None
    free_start: bool
    drop: np.ndarray | None
    keep_idx: np.ndarray | None


def joint_design(s: Samples, steps: list[Step], opts: FitStepOptions) -> Joint:
    """The joint fit's design for the steps of ``s`` (``steps`` from
    :func:`epid.identify.step.inputs.fitted_steps`).

    Parameters
    ----------
    s : Samples
        The checked samples, with the command's change points.
    steps : list[Step]
        The command's steps (reversals marked, those left out flagged).
    opts : FitStepOptions
        The fit's options (command before the log, play width or its estimate, fixed y0).

    Returns
    -------
    Joint
        The design (columns as jumps at the change instants), the levels and their
        directions, the play width applied or estimated, the drift before the first step
        and whether the start is free, and the samples left out.
    """
    lev_idx = np.concatenate([[0], s.nzi + 1])
    lev_val = s.u[lev_idx]
    first_dir = float(np.sign(steps[0].size))
    direction, excluded = _directions(lev_idx, steps, first_dir)
    u_rest = float(lev_val[0]) if opts.u_before is None else float(opts.u_before)
    starts_at_step = opts.u_before is not None and u_rest != lev_val[0]
    estimating = bool(opts.estimate_play and any(st.reversal for st in steps if not st.outside))
    w_fixed = 0.0 if estimating else float(opts.play_width)

    vals = np.concatenate([[u_rest], lev_val])
    dirs = np.concatenate([[first_dir], direction])
    excl = np.concatenate([[False], excluded])
    cols, col_names = _columns(vals, dirs, excl, w_fixed, estimating, lev_idx, steps, s.n)
    ev, jumps = _events(lev_idx, cols, starts_at_step)
    # a start not at rest: the lag's state at t0 is free (a unit jump at the first sample
    # whose coefficient is the initial state), unless the log starts at a step or y0 is fixed
    noise = det.noise_level(s.y[: steps[0].index]) if steps[0].index >= 40 else 0.0
    drift = None if starts_at_step else det.start_drift(s.t, s.y, steps, noise)
    free_start = drift is not None and opts.y0 is None
    if free_start:
        ev = np.concatenate([[0], ev])
        jumps = [np.concatenate([[0.0], j]) for j in jumps]
        unit0 = np.zeros(ev.size)
        unit0[0] = 1.0
        jumps.append(unit0)
        col_names.append("x0")
    design = Design(s.t, ev, jumps, col_names, s.h, s.uniform)
    drop = _dropped(steps, s.n)
    keep_idx = None if drop is None else np.flatnonzero(~drop)
    return Joint(
        design, ev, col_names, lev_val, direction, first_dir, u_rest, starts_at_step,
        estimating, w_fixed, drift, free_start, drop, keep_idx,
    )  # fmt: skip


def _directions(lev_idx: np.ndarray, steps: list[Step], first_dir: float):
    """Per level: the direction of the last step into it, and whether it is left out."""
    step_at = {s.index: s for s in steps}
    direction = np.empty(lev_idx.size)
    excluded = np.zeros(lev_idx.size, dtype=bool)
    cur, out_now = first_dir, False
    for i, k in enumerate(lev_idx.tolist()):
        s = step_at.get(k)
        if s is not None:
            cur, out_now = float(np.sign(s.size)), bool(s.outside)
        direction[i], excluded[i] = cur, out_now
    return direction, excluded


def _next_index(steps: list[Step], s: Step, n: int) -> int:
    return next((q.index for q in steps if q.index > s.index), n)


def _columns(vals, dirs, excl, w_fixed, estimating, lev_idx, steps, n):
    """Per-level coefficient sequences of the columns; the rest level comes first."""
    cols: list[np.ndarray] = [np.where(excl, 0.0, vals - dirs * 0.5 * w_fixed)]
    col_names = ["K"]
    if estimating:
        cols.append(np.where(excl, 0.0, -0.5 * dirs))
        col_names.append("Kw")
    for s in steps:
        if s.outside:
            nxt = _next_index(steps, s, n)
            seg = np.zeros(vals.size)
            seg[1:] = ((lev_idx >= s.index) & (lev_idx < nxt)).astype(float)
            cols.append(seg)
            col_names.append(f"level@{s.t:g}")
    return cols, col_names


def _events(lev_idx, cols, starts_at_step):
    """The events and each column's jumps at them (the level changes inside the log, and
    the first sample of a log that starts at its step)."""
    ev = lev_idx[1:]
    jumps = [np.diff(c)[1:] for c in cols]
    if starts_at_step:
        ev = np.concatenate([[0], ev])
        jumps = [np.concatenate([[c[1] - c[0]], np.diff(c)[1:]]) for c in cols]
    return ev, jumps


def _dropped(steps: list[Step], n: int) -> np.ndarray | None:
    """The samples not fitted: those of levels outside the linear range (None: none)."""
    if not any(s.outside for s in steps):
        return None
    drop = np.zeros(n, dtype=bool)
    for s in steps:
        if s.outside:
            drop[s.index : _next_index(steps, s, n)] = True
    return drop
