"""Figures of ``epid breakaway`` (the ramp, the driving force against each F_s, a zoom on
each onset) and ``epid friction`` (the Stribeck fit and its residuals)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.units import show

if TYPE_CHECKING:
    from epid.identify.breakaway import Breakaway
    from epid.identify.friction import StribeckFit

__all__ = ["draw_breakaway", "draw_friction", "plot_breakaway", "plot_friction"]

_ZOOM_BEFORE = 0.6  # s before the onset in each zoom
_ZOOM_AFTER = 0.15  # s after it
_MAX_ZOOMS = 4


def draw_breakaway(
    res: Breakaway, t: np.ndarray, u_A: np.ndarray, u_B: np.ndarray, p_A: np.ndarray,
    p_B: np.ndarray, x: np.ndarray, saved: tuple[float, str] | None = None,
    force: tuple[np.ndarray, str] | None = None,
) -> Any:  # fmt: skip
    """The figure (matplotlib Figure): the whole ramp log, then a zoom on each onset.

    Top three panels: commands [V] (the logged u_co at each onset, and the offset that is
    saved as a line); the driving force F [N] (``force``: the array, + towards +x, and what
    it is made of, e.g. "A (p_A - p_B)") with each detected F_s (+/- 1 sigma) marked at its
    onset, or without ``force`` the chamber pressures [MPa]; position [mm]; each onset
    dashed. Bottom
    row: each onset (up to four) on its own scale: the displacement from rest [mm] with
    the resting band the detector used and the onset's +/- 1 sigma, and the active valve's
    command [V] on the right axis with the logged u_co and the saved offset.
    ``saved`` is (value [V], what it is), e.g. (1.858, "static equivalent u_static").

    Parameters
    ----------
    res : epid.identify.breakaway.Breakaway
        The detected onsets (``events``: t_break [s], F_s [N], sigma_t [s], sigma_F [N],
        u_co [V], x_rest [m], resting band [m], direction).
    t : ndarray, s
        Sample times of the ramp log.
    u_A, u_B : ndarray, V
        The valve commands.
    p_A, p_B : ndarray, Pa
        The chamber pressures (drawn in MPa when ``force`` is None).
    x : ndarray, m
        The position.
    saved : (float, str) | None
        (value [V], what it is) of the valve offset ``--save`` writes (the mean u_static
        or u_co), drawn as a line; None: none.
    force : (ndarray, str) | None
        The driving force [N] (+ towards +x) and what it is made of, drawn instead of the
        pressures; None: the pressures.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    from epid.plots import pyplot

    events = list(res.events)[:_MAX_ZOOMS]
    ncol = max(1, len(events))
    fig = pyplot().figure(figsize=(8, 10.5), layout="constrained")
    gs = fig.add_gridspec(4, ncol, height_ratios=[1, 1, 1, 1.35])
    ax_u = fig.add_subplot(gs[0, :])
    ax_p = fig.add_subplot(gs[1, :], sharex=ax_u)
    ax_x = fig.add_subplot(gs[2, :], sharex=ax_u)
    ax_u.plot(t, u_A, label="u_A")
    ax_u.plot(t, u_B, label="u_B")
    ax_u.set_ylabel("command [V]")
    if force is None:
        ax_p.plot(t, p_A * 1e-6, lw=0.8, label="p_A")
        ax_p.plot(t, p_B * 1e-6, lw=0.8, label="p_B")
        ax_p.set_ylabel("pressure [MPa]")
    else:
        _draw_force(ax_p, res, t, *force)
    ax_x.plot(t, x * 1e3, color="k", lw=0.8, label="x")
    ax_x.set_ylabel("x [mm]")
    ax_x.set_xlabel("t [s]")
    for e in res.events:
        for ax in (ax_u, ax_p, ax_x):
            ax.axvline(e.t_break, color="r", lw=0.8, ls="--")
    ax_u.plot([e.t_break for e in res.events],
              [np.nan if e.u_co is None else e.u_co for e in res.events], "ro", ms=5,
              label="logged u_co at the onset")  # fmt: skip
    if saved is not None:
        ax_u.axhline(saved[0], color="C3", lw=1.0, ls=":",
                     label=f"saved offset {show(saved[0], 'V')} ({saved[1]})")  # fmt: skip
    for ax, n in ((ax_u, 2), (ax_p, 2 if force is None else 3), (ax_x, 1)):
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=n if ax is not ax_u else 4,
                  fontsize=7, frameon=False, borderaxespad=0.2)  # fmt: skip
    fig.suptitle("breakaway: the ramp, the motion onsets (dashed) and a zoom on each",
                 fontsize=10)  # fmt: skip

    for j, e in enumerate(events):
        ax = fig.add_subplot(gs[3, j])
        axc = ax.twinx()
        w = (t >= e.t_break - _ZOOM_BEFORE) & (t <= e.t_break + _ZOOM_AFTER)
        tz = t[w] - e.t_break
        d = (x[w] - e.x_rest) * 1e3 * e.direction  # towards the motion
        h = 1e3 * e.band
        ax.axhspan(-h, h, color="0.9", zorder=0, label="resting band")
        ax.axvspan(-e.sigma_t, e.sigma_t, color="r", alpha=0.15, lw=0, label="onset +/- 1 sigma")
        ax.axvline(0.0, color="r", lw=0.8, ls="--")
        ax.plot(tz, d, color="k", lw=1.0, label="displacement from rest")
        ax.set_ylim(-3.0 * h, 10.0 * h)
        ax.set_xlim(-_ZOOM_BEFORE, _ZOOM_AFTER)
        ax.set_xlabel("t - t_break [s]")
        ax.set_ylabel("x - x_rest [mm]" if e.direction > 0 else "x_rest - x [mm]")
        u = (u_A if e.direction > 0 else u_B)[w]
        side = "A" if e.direction > 0 else "B"
        if e.u_co is not None and np.isfinite(u).any():  # a log without commands has none
            axc.plot(tz, u, color="C0" if e.direction > 0 else "C1", lw=1.0, label="command")
            axc.plot([0.0], [e.u_co], "ro", ms=5, label="logged u_co")
            lo, hi = float(np.nanmin(u)), float(np.nanmax(u))
            if saved is not None:
                axc.axhline(saved[0], color="C3", lw=1.0, ls=":", label="saved offset")
                lo, hi = min(lo, saved[0]), max(hi, saved[0])
            pad = 0.08 * max(hi - lo, 0.01)
            axc.set_ylim(lo - pad, hi + pad)
            axc.set_ylabel(f"u_{side} [V]")
            ax.set_title(f"{side}: F_s = {show(e.F_s, 'N')}, u_co = {show(e.u_co, 'V')}",
                         fontsize=9)  # fmt: skip
        else:
            way = "+x" if e.direction > 0 else "-x"
            ax.set_title(f"{way}: F_s = {show(e.F_s, 'N')}", fontsize=9)
        if j == 0:
            handles = [*ax.get_legend_handles_labels()[0], *axc.get_legend_handles_labels()[0]]
            fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=7,
                       frameon=False)  # fmt: skip
    return fig


def _draw_force(ax: Any, res: Breakaway, t: np.ndarray, F: np.ndarray, what: str) -> None:
    """The driving force F [N] and, at each onset, the F_s detected (+/- 1 sigma_F),
    labelled beyond the peak (above it towards +x, below it towards -x)."""
    ax.plot(t, F, color="0.3", lw=0.7, label=f"F = {what}")
    ax.axhline(0.0, color="0.6", lw=0.6)
    events = list(res.events)
    tb = [e.t_break for e in events]
    Fs = [e.direction * e.F_s for e in events]
    ax.errorbar(tb, Fs, yerr=[e.sigma_F for e in events], fmt="o", color="r", ms=5,
                capsize=3, zorder=3, label="F_s at the onset (+/- 1 sigma)")  # fmt: skip
    for e, f in zip(events, Fs, strict=True):
        up = e.direction > 0
        ax.annotate(f"F_s = {show(e.F_s, 'N')}", (e.t_break, f), xytext=(-6, 4 if up else -4),
                    textcoords="offset points", ha="right", va="bottom" if up else "top",
                    fontsize=7, color="r")  # fmt: skip
    finite = F[np.isfinite(F)]
    lo = min(0.0, *Fs, float(finite.min()) if finite.size else 0.0)
    hi = max(0.0, *Fs, float(finite.max()) if finite.size else 0.0)
    pad = 0.22 * max(hi - lo, 1.0)  # room for the labels beyond the peaks
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel("F [N]")


def plot_breakaway(
    res: Breakaway, t: np.ndarray, u_A: np.ndarray, u_B: np.ndarray, p_A: np.ndarray,
    p_B: np.ndarray, x: np.ndarray, path: Path, saved: tuple[float, str] | None = None,
    force: tuple[np.ndarray, str] | None = None,
) -> Path:  # fmt: skip
    """Write :func:`draw_breakaway` to ``path`` (the format by its suffix, PNG without one).

    Parameters
    ----------
    res : epid.identify.breakaway.Breakaway
        The detected onsets (``events``: t_break [s], F_s [N], sigma_t [s], sigma_F [N],
        u_co [V], x_rest [m], resting band [m], direction).
    t : ndarray, s
        Sample times of the ramp log.
    u_A, u_B : ndarray, V
        The valve commands.
    p_A, p_B : ndarray, Pa
        The chamber pressures (drawn in MPa when ``force`` is None).
    x : ndarray, m
        The position.
    path : Path
        The file to write; the format is its suffix's (PNG without one,
        :func:`epid.plots.formats.plot_format`).
    saved : (float, str) | None
        (value [V], what it is) of the valve offset ``--save`` writes (the mean u_static
        or u_co), drawn as a line; None: none.
    force : (ndarray, str) | None
        The driving force [N] (+ towards +x) and what it is made of, drawn instead of the
        pressures; None: the pressures.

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
    return save(draw_breakaway(res, t, u_A, u_B, p_A, p_B, x, saved, force), path)


def plot_friction(fit: StribeckFit, path: Path) -> Path:
    """Friction force against velocity: the segments' means and the fitted Stribeck curve,
    and below it the residuals (:func:`draw_friction`).

    Parameters
    ----------
    fit : epid.identify.friction.StribeckFit
        The segments (v [m/s], F_f and F_std [N], n) and the fitted Stribeck curve
        (``curve(v)`` [N]; F_c, F_s [N], v_s [m/s], delta, k_f [N*s/m], bias [N]).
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
    return save(draw_friction(fit), path)


def draw_friction(fit: StribeckFit) -> Any:
    """The figure of :func:`plot_friction` (matplotlib Figure): F_f [N] against v [mm/s]
    (each segment's mean and standard deviation, the fitted curve of Eq. 2), and the
    residual panel, each segment's mean minus the fit [N] +/- its standard error, with the
    rms.

    Parameters
    ----------
    fit : epid.identify.friction.StribeckFit
        The segments (v [m/s], F_f and F_std [N], n) and the fitted Stribeck curve
        (``curve(v)`` [N]; F_c, F_s [N], v_s [m/s], delta, k_f [N*s/m], bias [N]).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    fig, (ax, axr) = figure(2, 1, sharex=True, figsize=(8, 4.6), height_ratios=[2.2, 1.0])
    v = np.array([s.v for s in fit.segments])
    F = np.array([s.F_f for s in fit.segments])
    err = np.array([s.F_std for s in fit.segments])
    ax.errorbar(v * 1e3, F, yerr=err, fmt="o", ms=4, capsize=2, label="segments (mean, std)")
    vmax = float(np.max(np.abs(v))) * 1.1
    for sgn in (-1.0, 1.0):
        vv = sgn * np.geomspace(vmax * 1e-3, vmax, 300)
        ax.plot(vv * 1e3, fit.curve(vv), "r-", label="fit, Eq. 2" if sgn > 0 else None)
    for a in (ax, axr):
        a.axhline(0.0, color="0.6", lw=0.6)
        a.axvline(0.0, color="0.6", lw=0.6)
    parts = [f"F_c = {show(fit.F_c, 'N')}"]
    if fit.F_s is not None:
        parts.append(f"F_s = {show(fit.F_s, 'N')}")
    if fit.v_s is not None:
        parts.append(f"v_s = {show(fit.v_s, 'm/s')}")
    if fit.delta is not None:
        parts.append(f"delta = {show(fit.delta, '1')}")
    if fit.k_f is not None:
        parts.append(f"k_f = {show(fit.k_f, 'N*s/m')}")
    if fit.bias is not None:
        parts.append(f"bias = {show(fit.bias, 'N')}")
    ax.set_title(f"friction ({fit.model}): " + ", ".join(parts), fontsize=9)
    ax.set_ylabel("F_f [N]")
    ax.legend(loc="upper left")

    # the residual of each segment's mean, +/- the standard error of that mean (its
    # scatter F_std over its n samples: what the fit weighs it by)
    r = F - fit.curve(v)
    se = np.array([s.F_std / np.sqrt(max(getattr(s, "n", 1), 1)) for s in fit.segments])
    rms = float(np.sqrt(np.mean(r * r)))
    rms_text = show(rms, "N", digits=3)  # as epid friction's "rms 0.0127 N"
    axr.errorbar(v * 1e3, r, yerr=se, fmt="o", ms=4, capsize=2, color="C0",
                 label=f"segment mean - fit, +/- its std. error (rms {rms_text})")  # fmt: skip
    lim = 1.25 * float(np.max(np.abs(r) + se)) if r.size else 1.0
    axr.set_ylim(-max(lim, 1e-3), max(lim, 1e-3))
    axr.set_ylabel("residual [N]")
    axr.set_xlabel("v [mm/s]")
    axr.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), fontsize=7, frameon=False,
               borderaxespad=0.2)  # fmt: skip
    return fig
