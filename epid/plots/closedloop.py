"""Figure of ``epid simulate square --plot``: the closed loop like the paper's Figure 8.

Three panels against t [s]: the reference and the measured position [mm]; the error
x - x_ref [mm] on a scale that shows the settled result (the +/-1 mm band the paper
quotes, and +/-1 ADC count), where the moves run off the scale; the two valve commands
[V], valve A up and valve B drawn down (the tick labels are the commands' own values), each
as its sample-and-hold steps (thin) and its mean per 100 ms (bold): a law that switches a
valve every few samples reads as a duty, not as a solid block. The legends sit above their
panels, off the traces.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.units import fmt, fmt_step, show

if TYPE_CHECKING:
    from epid.sim.log import SimLog

__all__ = ["ERROR_BAND", "MEAN_WINDOW", "draw_square", "error_limit", "plot_square", "window_means"]

#: The paper's accuracy: "the steady-state error of within +/-1 mm" (m).
ERROR_BAND = 1e-3
_TAIL = 0.5  # s, the end of each step that the steady-state error is taken over
_MIN_LIMIT = 2.5e-3  # m, the error panel shows at least +/-2.5 mm
#: s, the window of the valve commands' means in the command panel
MEAN_WINDOW = 0.1


def error_limit(t: np.ndarray, x: np.ndarray, r: np.ndarray) -> float:
    """Half-height [m] of the error panel: 1.3 x the largest |x - x_ref| at rest (the last
    0.5 s of each step), at least 2.5 mm, so the settled error and the band are both seen.

    Parameters
    ----------
    t : ndarray, s
        Sample times, evenly spaced (the spacing is ``t[1] - t[0]``).
    x : ndarray, m
        The measured position at ``t``.
    r : ndarray, m
        The reference x_ref at ``t`` (piecewise constant: its steps delimit the steps).

    Returns
    -------
    float, m
        The limit, at least 2.5e-3 m.
    """
    T = float(t[1] - t[0]) if t.size > 1 else 1.0
    n = max(1, int(round(_TAIL / T)))
    ends = [*(np.nonzero(np.diff(r) != 0)[0] + 1), r.size]
    tails = [np.abs(x[max(0, i - n) : i] - r[max(0, i - n) : i]) for i in ends[1:]]
    worst = max((float(a.max()) for a in tails if a.size), default=0.0)
    return max(_MIN_LIMIT, 1.3 * worst)


def window_means(t: np.ndarray, u: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """(start of each window [s], mean of ``u`` over it) for windows of ``width`` [s] from
    t[0]; a last point at the end of the last window, for a step plot (where="post").

    Parameters
    ----------
    t : ndarray, s
        Sample times, increasing.
    u : ndarray
        The signal at ``t`` (a valve command [V] in the figure).
    width : float, s
        Window length.

    Returns
    -------
    (starts, means) : ndarray
        The start of each window that holds a sample [s] and the mean of ``u`` over it (in
        ``u``'s unit); one point more, the last window's end with its mean repeated.
    """
    k = np.floor((t - t[0]) / width + 1e-9).astype(int)
    counts = np.bincount(k)
    sums = np.bincount(k, weights=u)
    ok = counts > 0
    starts = t[0] + width * np.arange(counts.size)[ok]
    means = sums[ok] / counts[ok]
    return np.append(starts, starts[-1] + width), np.append(means, means[-1])


def _draw_commands(ax: Any, t: np.ndarray, u_A: np.ndarray, u_B: np.ndarray) -> None:
    """Valve A up, valve B down: the held commands (thin) and their 100 ms means (bold)."""
    from matplotlib.ticker import FuncFormatter

    T = float(np.median(np.diff(t))) if t.size > 1 else MEAN_WINDOW
    means = T < 0.5 * MEAN_WINDOW  # a window holds a few samples at least
    for u, sign, color, name in ((u_A, 1.0, "C0", "u_A (valve A, up)"),
                                 (u_B, -1.0, "C1", "u_B (valve B, down)")):  # fmt: skip
        ax.step(t, sign * u, where="post", color=color, lw=0.5, alpha=0.35 if means else 1.0,
                label=f"{name}, held" if means else name)  # fmt: skip
        if means:
            tw, uw = window_means(t, u, MEAN_WINDOW)
            ms = f"{1e3 * MEAN_WINDOW:.0f} ms"
            ax.step(tw, sign * uw, where="post", color=color, lw=1.6,
                    label=f"{name[:3]} mean per {ms}")  # fmt: skip
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{abs(y):g}"))
    top = max(float(np.nanmax(np.abs(u_A), initial=0.0)),
              float(np.nanmax(np.abs(u_B), initial=0.0)), 0.1)  # fmt: skip
    ax.set_ylim(-1.08 * top, 1.08 * top)


def _legend_above(ax: Any, ncol: int) -> None:
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol, fontsize=8,
              frameon=False, borderaxespad=0.2)  # fmt: skip


def draw_square(log: SimLog) -> Any:
    """The figure (matplotlib Figure) of a square-wave :class:`epid.sim.log.SimLog`.

    Parameters
    ----------
    log : epid.sim.log.SimLog
        Columns ``t [s]``, ``r [m]``, ``x [m]``, ``u_A [V]``, ``u_B [V]``; its ``result``
        (worst overshoot and steady-state error [m], settling time [s]) and ``truth`` (loaded,
        controller's K_m [V/m] and K_AD [count/V] for the ADC count) title the figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    c = log.columns
    t = np.asarray(c["t [s]"], dtype=float)
    r = np.asarray(c["r [m]"], dtype=float)
    x = np.asarray(c["x [m]"], dtype=float)
    fig, (ax1, ax_e, ax2) = figure(3, 1, sharex=True, figsize=(8, 8.6),
                                   height_ratios=[2.0, 1.5, 1.4])  # fmt: skip
    ax1.step(t, 1e3 * r, where="post", color="0.4", lw=1.0, label="reference x_ref")
    ax1.plot(t, 1e3 * x, color="C0", label="position x (ADC)")
    ax1.set_ylabel("x [mm]")
    _legend_above(ax1, 2)

    res = log.result
    if res is None:
        raise ValueError(f"draw_square: the {log.name} log has no closed-loop result")
    law = res.law
    which = "loaded" if log.truth.get("loaded") else "unloaded"
    settle = res.max_settling_time
    ctrl = log.truth.get("controller") or {}
    # one ADC count [m]: a measured position to the count, as the tables (epid.units)
    step = 1.0 / (ctrl["K_m"] * ctrl["K_AD"]) if ctrl.get("K_m") and ctrl.get("K_AD") else 0.0

    def mm(key: str) -> str:
        v = 1e3 * getattr(res, key)
        return f"{fmt_step(v, 1e3 * step) if step else fmt(v)} mm"

    fig.suptitle(
        f"square wave (Figure 8), {law} law, {which}\nworst step: overshoot "
        f"{mm('max_overshoot')}, error at rest {mm('max_steady_state_error')}, "
        + ("not settled (2 % band)" if settle is None else f"settles in {show(settle, 's')} (2 %)"),
        fontsize=10,
    )

    lim = error_limit(t, x, r)
    e = 1e3 * (x - r)
    ax_e.axhspan(-1e3 * ERROR_BAND, 1e3 * ERROR_BAND, color="C2", alpha=0.15, lw=0,
                 label="+/-1 mm (the paper)")  # fmt: skip
    if step:
        count = 1e3 * step
        ax_e.axhline(count, color="0.35", lw=0.8, ls="--",
                     label=f"+/-1 count ({show(step, 'm')})")  # fmt: skip
        ax_e.axhline(-count, color="0.35", lw=0.8, ls="--")
    ax_e.axhline(0.0, color="0.6", lw=0.6)
    ax_e.plot(t, np.clip(e, -1.2e3 * lim, 1.2e3 * lim), color="C0", lw=1.0,
              label="x - x_ref (moves run off the scale)")  # fmt: skip
    ax_e.set_ylim(-1e3 * lim, 1e3 * lim)
    ax_e.set_ylabel("x - x_ref [mm]")
    _legend_above(ax_e, 3)

    _draw_commands(ax2, t, np.asarray(c["u_A [V]"], float), np.asarray(c["u_B [V]"], float))
    ax2.set_ylabel("command [V]")
    ax2.set_xlabel("t [s]")
    _legend_above(ax2, 4)
    return fig


def plot_square(log: SimLog, path: Path) -> Path:
    """Write :func:`draw_square` to ``path`` (the format by its suffix, PNG without one).

    Parameters
    ----------
    log : epid.sim.log.SimLog
        As :func:`draw_square`.
    path : Path
        The file to write; the format is its suffix's (PNG without one,
        :func:`epid.plots.formats.plot_format`).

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
    return save(draw_square(log), path)
