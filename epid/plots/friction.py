"""Figures of ``epid breakaway`` (the ramp with the instants marked) and ``epid friction``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epid.plots import figure, save


def plot_breakaway(
    res: Any,
    t: np.ndarray,
    u_A: np.ndarray,
    u_B: np.ndarray,
    p_A: np.ndarray,
    p_B: np.ndarray,
    x: np.ndarray,
    path: Path,
) -> Path:
    """Commands, chamber pressures and position against time; each breakaway marked."""
    fig, (ax_u, ax_p, ax_x) = figure(3, 1, sharex=True)
    ax_u.plot(t, u_A, label="u_A")
    ax_u.plot(t, u_B, label="u_B")
    ax_u.set_ylabel("command [V]")
    ax_p.plot(t, p_A * 1e-6, lw=0.8, label="p_A")
    ax_p.plot(t, p_B * 1e-6, lw=0.8, label="p_B")
    ax_p.set_ylabel("pressure [MPa]")
    ax_x.plot(t, x * 1e3, color="k", lw=0.8, label="x")
    ax_x.set_ylabel("x [mm]")
    ax_x.set_xlabel("t [s]")
    for e in res.events:
        side = "A" if e.direction > 0 else "B"
        for ax in (ax_u, ax_p, ax_x):
            ax.axvline(e.t_break, color="r", lw=0.8, ls="--")
        ax_u.plot([e.t_break], [e.u_co], "ro")
        ax_u.annotate(
            f"{side}: u_co = {e.u_co:.3f} V",
            (e.t_break, e.u_co),
            textcoords="offset points",
            xytext=(-6, 6),
            ha="right",
            fontsize=8,
        )
        ax_x.annotate(
            f"F_s = {e.F_s:.1f} N",
            (e.t_break, e.x_rest * 1e3),
            textcoords="offset points",
            xytext=(-6, -12),
            ha="right",
            fontsize=8,
        )
    for ax in (ax_u, ax_p, ax_x):
        ax.legend(loc="upper left", fontsize=8)
    ax_u.set_title("breakaway: the ramp, and the motion onset (dashed)")
    return save(fig, path)


def plot_friction(fit: Any, path: Path) -> Path:
    """Friction force against velocity: the segments' means and the fitted Stribeck curve."""
    fig, ax = figure(1, 1)
    v = np.array([s.v for s in fit.segments])
    F = np.array([s.F_f for s in fit.segments])
    err = np.array([s.F_std for s in fit.segments])
    ax.errorbar(v * 1e3, F, yerr=err, fmt="o", ms=4, capsize=2, label="segments (mean, std)")
    vmax = float(np.max(np.abs(v))) * 1.1
    for sgn in (-1.0, 1.0):
        vv = sgn * np.geomspace(vmax * 1e-3, vmax, 300)
        ax.plot(vv * 1e3, fit.curve(vv), "r-", label="fit, Eq. 2" if sgn > 0 else None)
    ax.axhline(0.0, color="0.6", lw=0.6)
    ax.axvline(0.0, color="0.6", lw=0.6)
    parts = [f"F_c = {fit.F_c:.3g} N"]
    if fit.F_s is not None:
        parts.append(f"F_s = {fit.F_s:.3g} N")
    if fit.v_s is not None:
        parts.append(f"v_s = {fit.v_s * 1e3:.3g} mm/s")
    if fit.delta is not None:
        parts.append(f"delta = {fit.delta:.3g}")
    if fit.k_f is not None:
        parts.append(f"k_f = {fit.k_f:.3g} N s/m")
    if fit.bias is not None:
        parts.append(f"bias = {fit.bias:.3g} N")
    ax.set_title(f"friction ({fit.model}): " + ", ".join(parts), fontsize=9)
    ax.set_xlabel("v [mm/s]")
    ax.set_ylabel("F_f [N]")
    ax.legend(loc="upper left")
    return save(fig, path)
