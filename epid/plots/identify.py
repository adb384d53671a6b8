"""Figures of ``epid calibrate`` (Figure 1b and its residuals) and ``epid hysteresis`` (2a)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.units import fmt, show, show_many

if TYPE_CHECKING:
    from epid.identify.calibration import Calibration
    from epid.identify.hysteresis import Hysteresis

__all__ = ["draw_calibration", "draw_hysteresis", "plot_calibration", "plot_hysteresis"]


def plot_calibration(cal: Calibration, path: Path) -> Path:
    """The transducer line over the points (Figure 1b), and the residuals in % of full scale
    (:func:`draw_calibration`).

    Parameters
    ----------
    cal : epid.identify.calibration.Calibration
        The points (u_p [V], p_ref [Pa]), the line (gain [Pa/V], offset [Pa], R^2), its
        residuals [Pa] and full scale [Pa].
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
    return save(draw_calibration(cal), path)


def draw_calibration(cal: Calibration) -> Any:
    """The figure of :func:`plot_calibration` (matplotlib Figure).

    Parameters
    ----------
    cal : epid.identify.calibration.Calibration
        The points (u_p [V], p_ref [Pa]), the line (gain [Pa/V], offset [Pa], R^2), its
        residuals [Pa] and full scale [Pa].

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    fig, (ax, axr) = figure(2, 1, sharex=True)
    u = np.linspace(cal.u_p.min(), cal.u_p.max(), 50)
    ax.plot(cal.u_p, cal.p_ref * 1e-6, "o", ms=4, label="reference points")
    sign = "-" if cal.offset < 0 else "+"
    line = f"p = {fmt(cal.gain * 1e-6)} u_p {sign} {fmt(abs(cal.offset) * 1e-6)} (MPa, V)"
    ax.plot(u, cal.pressure(u) * 1e-6, label=line)
    ax.set_ylabel("p_ref [MPa]")
    ax.set_title(f"Pressure transducer (Eq. 9): R^2 = {cal.r2:.6f}")  # as its table: 6 decimals
    ax.legend(loc="upper left")
    res_fs = 100.0 * cal.residuals / cal.full_scale
    axr.axhline(0.0, color="0.6", lw=0.8)
    axr.plot(cal.u_p, res_fs, "o", ms=4)
    axr.set_ylabel("residual [% FS]")
    axr.set_xlabel("u_p [V]")
    axr.set_title(
        f"largest deviation {show(cal.max_error_fs_percent, '%')} of "
        f"{show(cal.full_scale, 'Pa')} full scale"
    )
    return fig


def plot_hysteresis(hy: Hysteresis, path: Path) -> Path:
    """Both branches of the sweep with the loop model (Figure 2a), and the model's residuals.

    The shaded range is the one ``--save`` writes as ``[valve] u_lo, u_hi``, the
    controller's command limits (the model's rising linear range,
    :meth:`Hysteresis.valve_values`).

    Parameters
    ----------
    hy : epid.identify.hysteresis.Hysteresis
        The sweep (u [V], p [Pa], the rising branch up to ``i_top``), the model's output
        p_model [Pa], its parameters and the command limits of ``valve_values()`` [V].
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
    return save(draw_hysteresis(hy), path)


def draw_hysteresis(hy: Hysteresis) -> Any:
    """The figure of :func:`plot_hysteresis` (matplotlib Figure).

    Parameters
    ----------
    hy : epid.identify.hysteresis.Hysteresis
        The sweep (u [V], p [Pa], the rising branch up to ``i_top``), the model's output
        p_model [Pa], its parameters and the command limits of ``valve_values()`` [V].

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    fig, (ax, axr) = figure(2, 1, sharex=True, height_ratios=(3, 1))
    k = hy.i_top + 1
    u, p, pm = hy.u, hy.p * 1e-6, hy.p_model * 1e-6
    ax.plot(u[:k], p[:k], ".", ms=2.5, color="C0", label="rising branch")
    ax.plot(u[k:], p[k:], ".", ms=2.5, color="C1", label="falling branch")
    ax.plot(
        u,
        pm,
        "-",
        color="k",
        lw=1.0,
        label=f"model (play + saturated line), fit {show(hy.fit_percent, '%')}",
    )
    saved = hy.valve_values()  # what --save writes: u_lo, u_hi are the command limits
    lo, hi = saved["u_lo"], saved["u_hi"]
    ax.axvspan(lo, hi, color="0.92", zorder=0,
               label=f"command limits u_lo-u_hi {show_many([lo, hi], 'V', '-')} (saved)",
               )  # fmt: skip
    m = hy.model
    ax.set_title(
        f"E/P valve static curve: K_p = {show(hy.rising.K_p, 'Pa/V')}, "
        f"p_sat = {show(m.p_sat, 'Pa')}, width {show(hy.width_u, 'V')}, "
        f"gap {show(hy.gap_p, 'Pa')}",
        fontsize=10,
    )
    ax.set_ylabel("p [MPa]")
    ax.legend(loc="lower right", fontsize="small")
    axr.axhline(0.0, color="0.6", lw=0.8)
    axr.plot(u[:k], (p - pm)[:k] * 1e3, ".", ms=2, color="C0")
    axr.plot(u[k:], (p - pm)[k:] * 1e3, ".", ms=2, color="C1")
    axr.set_ylabel("residual [kPa]")
    axr.set_xlabel("u [V]")
    return fig
