"""Figure of ``epid fit-step``: the data, the fitted model, each step's gain, the residuals.

Top: the output (data and model) and the command on the right axis, the steps dashed
(red: a reversal). A strip below gives each step's own K_p, in the middle of its level.
Bottom: the residual in the output's unit (kPa for a pressure). The model assumes the
plant at rest at the log's first sample; a log that starts while the pressure is still
rising shows a start-up transient the model cannot follow. It is shaded, and the
residual axis is scaled to the rest of the log (the start-up runs off it, its extreme
value written beside it), so it does not hide the fit's residual.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.units import fmt, show

if TYPE_CHECKING:
    from epid.identify.step.result import StepFitResult

__all__ = ["StepAxes", "draw_step_fit", "plot_step_fit", "startup_end"]

_MAX_POINTS = 20000
_STARTUP_SIGMAS = 4.0  # a smoothed residual beyond this many robust sigmas at the start
_HORIZONTAL_LABELS = 16  # more steps than this: the per-step gains are written upright


def _thin(n: int) -> slice:
    """Every k-th sample so that a million-row log plots in a moment."""
    return slice(None, None, max(1, n // _MAX_POINTS))


def startup_end(t: np.ndarray, resid: np.ndarray, t_first_step: float, T_p: float) -> int:
    """Index just after the start-up transient, 0 if the log starts at rest.

    The residual is smoothed over half a time constant (the valve's chatter averages out);
    the start-up is the run of samples from the first one, before the first step, whose
    smoothed residual lies beyond 4 robust sigmas (1.4826 MAD of the smoothed residual
    after the first step). On the shipped step log: the first 0.3 s.

    Parameters
    ----------
    t : ndarray, s
        Sample times.
    resid : ndarray
        The fit's residual at ``t`` (any unit: only its scale against its own sigma counts).
    t_first_step : float, s
        Time of the first step.
    T_p : float, s
        The fitted time constant (the smoothing window is T_p / 2).

    Returns
    -------
    int
        The index of the first sample after the start-up; 0 when there is none (or the log
        is too short to tell).
    """
    h = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    w = max(3, int(round(0.5 * T_p / h)))
    if resid.size < 4 * w:
        return 0
    smooth = np.convolve(resid, np.ones(w) / w, mode="same")
    after = smooth[(t >= t_first_step + w * h) & (t < t[-1] - w * h)]
    if after.size < 10:
        return 0
    sigma = 1.4826 * float(np.median(np.abs(after - np.median(after))))
    before = int(np.searchsorted(t, t_first_step))
    out = np.abs(smooth[:before]) > _STARTUP_SIGMAS * sigma
    if sigma <= 0 or before == 0 or not out[:w].any():
        return 0
    calm = np.nonzero(~out[w:])[0]  # the first calm sample after the first half-window
    return int(calm[0] + w) if calm.size else before


@dataclass(frozen=True)
class StepAxes:
    """How the output is shown: its name and display unit, the factor from its SI (or raw)
    values, and the same for the residual; the command's name and unit."""

    y_name: str = "p"
    y_unit: str = "MPa"
    y_scale: float = 1e-6
    res_unit: str = "kPa"
    res_scale: float = 1e-3
    u_name: str = "u"
    u_unit: str = "V"

    @property
    def k_unit(self) -> str:
        return f"{self.y_unit}/{self.u_unit}"


def draw_step_fit(
    result: StepFitResult, t: np.ndarray, u: np.ndarray, y: np.ndarray, yhat: np.ndarray,
    axes: StepAxes = StepAxes(), title: str | None = None, t_label: str = "t [s]",
) -> Any:  # fmt: skip
    """The figure (matplotlib Figure).

    ``result`` is an :class:`epid.identify.step.StepFitResult`; ``yhat`` its model output
    at ``t`` (:func:`epid.identify.step.step_model`); values in SI (or raw) units,
    converted by ``axes``. The time axis is the log's own time (``t_label``). Steps left
    out of the joint fit (outside the valve's linear range) are marked grey.

    Parameters
    ----------
    result : epid.identify.step.StepFitResult
        The fit: T_p [s], K_p, dead time [s], fit %, its steps (and ``all_steps``, with the
        ones left out of the joint fit).
    t : ndarray, s
        The log's own time (not re-zeroed).
    u : ndarray
        The command at ``t`` (V, or as ``axes.u_unit`` says).
    y : ndarray
        The measured output at ``t``, in SI (Pa for a pressure) or raw units.
    yhat : ndarray
        The model's output at ``t`` (:func:`epid.identify.step.step_model`), as ``y``.
    axes : StepAxes
        Names, display units and the factors from ``y``'s units (default: a pressure in MPa,
        the residual in kPa, the command in V).
    title : str | None
        The figure's title; None: T_p, K_p, theta and the fit %.
    t_label : str
        The time axis' label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    steps = list(result.steps)
    marks = list(getattr(result, "all_steps", ())) or [s.step for s in steps]
    upright = len(steps) > _HORIZONTAL_LABELS
    fig, (ax, axk, axr) = figure(3, 1, sharex=True, figsize=(8, 6.6),
                                 height_ratios=[2.2, 0.55 if upright else 0.28, 1.1])  # fmt: skip
    k = _thin(t.size)
    t0 = 0.0  # the log's own time, not re-zeroed (issue 11, point 10)
    tt = t[k] - t0
    ax.plot(tt, y[k] * axes.y_scale, ".", ms=1.5, color="0.55", label="data")
    ax.plot(tt, yhat[k] * axes.y_scale, "-", lw=1.4, color="C0", label="model")
    ax.set_ylabel(f"{axes.y_name} [{axes.y_unit}]")
    axu = ax.twinx()
    axu.step(tt, u[k], where="post", color="C2", lw=0.9, alpha=0.7, label="command")
    axu.set_ylabel(f"command {axes.u_name} [{axes.u_unit}]", color="C2")

    resid = y - yhat
    i_end = startup_end(t, resid, marks[0].t, result.T_p) if marks else 0
    if i_end:
        t_end = t[i_end - 1] - t0
        t_start = t[0] - t0  # the log's first sample (not 0: a log may start at t = 100 s)
        for a in (ax, axr):
            a.axvspan(t_start, t_end, color="0.9", zorder=0)
        ax.axvspan(t_start, t_start, color="0.9", label="start-up (not at rest): not modelled")
    for a in (ax, axk, axr):
        for st in marks:
            color = "0.6" if getattr(st, "outside", "") else ("C3" if st.reversal else "C1")
            a.axvline(st.t - t0, color=color, lw=0.8, ls="--")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = axu.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=4,
              fontsize=8, frameon=False, borderaxespad=0.2)  # fmt: skip
    fig.suptitle(
        title
        or (
            f"T_p = {show(result.T_p, 's')}, K_p = {fmt(result.K_p * axes.y_scale)} "
            f"{axes.k_unit}, theta = {show(result.dead_time, 's', 'theta')}, "
            f"fit {show(result.fit_percent, '%')}"
        ),
        fontsize=10,
    )

    # the per-step gains, each in the middle of the level its step reached
    ends = [s.step.t for s in steps[1:]] + [t[-1]]
    every = max(1, int(np.ceil(len(steps) / 60)))
    for i, (s, t_next) in enumerate(zip(steps, ends, strict=True)):
        if i % every:
            continue
        mid = 0.5 * (s.step.t + t_next) - t0
        text = fmt(s.K_p * axes.y_scale) + (" rev." if s.step.reversal else "")
        axk.text(mid, 0.5, text, ha="center", va="center", fontsize=7,
                 rotation=90 if upright else 0, color="C3" if s.step.reversal else "k",
                 transform=axk.get_xaxis_transform())  # fmt: skip
    axk.set_yticks([])
    axk.set_ylabel(f"K_p\n[{axes.k_unit}]", fontsize=8, rotation=0, ha="right", va="center")
    for side in ("top", "right", "left"):
        axk.spines[side].set_visible(False)

    r = resid * axes.res_scale
    rest = r[i_end:]
    lim = 1.15 * float(np.max(np.abs(rest))) if rest.size else 1.0
    lim = lim if lim > 0 else 1.0
    axr.plot(tt, np.clip(r[k], -1.1 * lim, 1.1 * lim), ".", ms=1.5, color="0.35")
    axr.axhline(0.0, color="C0", lw=0.8)
    axr.set_ylim(-lim, lim)
    if i_end and np.max(np.abs(r[:i_end])) > lim:
        worst = r[:i_end][np.argmax(np.abs(r[:i_end]))]
        axr.text(t[i_end - 1] - t0, 0.95 if worst > 0 else 0.05,
                 f"  start-up: {fmt(worst, 3)} {axes.res_unit} (off the scale)", fontsize=7,
                 va="top" if worst > 0 else "bottom", transform=axr.get_xaxis_transform(),
                 )  # fmt: skip
    axr.set_ylabel(f"residual [{axes.res_unit}]")
    axr.set_xlabel(t_label)
    return fig


def plot_step_fit(
    result: StepFitResult, t: np.ndarray, u: np.ndarray, y: np.ndarray, yhat: np.ndarray,
    path: Path,
    axes: StepAxes = StepAxes(), title: str | None = None, t_label: str = "t [s]",
) -> Path:  # fmt: skip
    """Write :func:`draw_step_fit` to ``path`` (the format by its suffix, PNG without one).

    Parameters
    ----------
    result : epid.identify.step.StepFitResult
        The fit: T_p [s], K_p, dead time [s], fit %, its steps (and ``all_steps``, with the
        ones left out of the joint fit).
    t : ndarray, s
        The log's own time (not re-zeroed).
    u : ndarray
        The command at ``t`` (V, or as ``axes.u_unit`` says).
    y : ndarray
        The measured output at ``t``, in SI (Pa for a pressure) or raw units.
    yhat : ndarray
        The model's output at ``t`` (:func:`epid.identify.step.step_model`), as ``y``.
    path : Path
        The file to write; the format is its suffix's (PNG without one,
        :func:`epid.plots.formats.plot_format`).
    axes : StepAxes
        Names, display units and the factors from ``y``'s units (default: a pressure in MPa,
        the residual in kPa, the command in V).
    title : str | None
        The figure's title; None: T_p, K_p, theta and the fit %.
    t_label : str
        The time axis' label.

    Returns
    -------
    Path
        ``path``, written (atomically: a failed write leaves no partial file).

    Raises
    ------
    UsageError
        A suffix matplotlib cannot write, or ``path`` names a device, FIFO or socket.
    DataError
        The file cannot be written (no space, no permission).
    """
    return save(draw_step_fit(result, t, u, y, yhat, axes, title, t_label), path)
