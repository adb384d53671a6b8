"""Figure of ``epid fit-step``: the data, the fitted model, the residuals, the steps marked."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epid.plots import figure, save

_MAX_POINTS = 20000


def _thin(n: int) -> slice:
    """Every k-th sample so that a million-row log plots in a moment."""
    return slice(None, None, max(1, n // _MAX_POINTS))


def plot_step_fit(
    result: Any,
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    yhat: np.ndarray,
    path: Path,
    y_label: str = "p [MPa]",
    y_scale: float = 1e-6,
    u_label: str = "u [V]",
    title: str | None = None,
    t_label: str = "t [s]",
) -> Path:
    """Data and model (top, command on the right axis), residuals (bottom); steps marked.

    ``result`` is an :class:`epid.identify.step.StepFitResult`; ``yhat`` its model output
    at ``t`` (:func:`epid.identify.step.step_model`); ``y_scale`` converts the output's
    unit to the plotted one (1e-6: Pa -> MPa). The time axis is the log's own time.
    Steps left out of the joint fit (outside the linear range) are drawn grey.
    """
    fig, (ax, axr) = figure(2, 1, sharex=True, height_ratios=[2.2, 1])
    k = _thin(t.size)
    tt = t[k]
    ax.plot(tt, y[k] * y_scale, ".", ms=1.5, color="0.55", label="data")
    ax.plot(tt, yhat[k] * y_scale, "-", lw=1.4, color="C0", label="model")
    ax.set_ylabel(y_label)
    axu = ax.twinx()
    axu.step(tt, u[k], where="post", color="C2", lw=0.9, alpha=0.7, label="command")
    axu.set_ylabel(u_label, color="C2")
    own = {s.step.index: s for s in result.steps}
    for st in result.all_steps or [s.step for s in result.steps]:
        color = "0.6" if st.outside else ("C3" if st.reversal else "C1")
        for a in (ax, axr):
            a.axvline(st.t, color=color, lw=0.8, ls="--")
        s = own.get(st.index)
        if s is None:
            continue
        ax.annotate(
            f"K={s.K_p * y_scale:.3g}"
            + (" (rev.)" if st.reversal else "")
            + (" (out)" if st.outside else ""),
            (st.t, 1.0),
            xycoords=("data", "axes fraction"),
            fontsize=7,
            va="top",
            rotation=90,
        )
    th = result.dead_time
    ax.set_title(
        title
        or (
            f"T_p = {result.T_p:.4g} s, K_p = {result.K_p * y_scale:.4g}, theta = {th:.3g} s, "
            f"fit {result.fit_percent:.1f} %"
        )
    )
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = axu.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="best", fontsize=8)
    axr.plot(tt, (y[k] - yhat[k]) * y_scale, ".", ms=1.5, color="0.35")
    axr.axhline(0.0, color="C0", lw=0.8)
    axr.set_ylabel("residual")
    axr.set_xlabel(t_label)
    return save(fig, path)
