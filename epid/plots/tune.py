"""Figure of ``epid tune``: the step responses, and the Bode plot of the loop with its margins.

Top: the unit step of x/x_ref of the continuous loop (Eq. 12), of the sampled loop and of
the sampled loop with the valve's dead time. Below: magnitude and phase of the open loop
broken at the valve command (:mod:`epid.tuning.margins`), continuous and sampled with the valve's
dead time (to the Nyquist frequency); each margin is marked where it is read (gain margins
as bars on the magnitude at the phase crossovers, the phase margin as a bar on the phase
at the gain crossover, the delay margin PM / w_c with it), and an unstable loop is drawn
whole, inside the axes, and labelled "unstable".
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.units import show

if TYPE_CHECKING:
    from epid.tuning.tuner import Tuning

__all__ = ["draw_tuning", "plot_tuning"]

_LOOPS = (("continuous", "C0"), ("sampled", "C1"))


def _bode_lines(res: Tuning) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(w, |L| dB, phase deg) of the continuous and the sampled loop."""
    from epid.tuning.margins import bode, bode_of, continuous_loop, sampled_response

    lm, law = res.margins, res.law
    freqs = [
        f
        for m in (lm.continuous, lm.sampled)
        for f in (m.crossover_frequency, m.gain_margin_frequency, m.lower_gain_margin_frequency)
        if f
    ]
    lo = min(freqs) / 30.0
    nyq = math.pi / law.T
    hi = max(max(freqs) * 5.0, nyq)
    w = np.geomspace(lo, hi, 1500)
    ws = w[w < nyq * (1 - 1e-6)]
    c = continuous_loop(res.plant, res.K_R, res.T_1, res.T_D, law.N)
    # the sampled loop by its parts (as its margins): its polynomial in z loses its digits
    # near z = 1 when T is short; two integrators (the plant's and the law's)
    s = sampled_response(res.plant, law, lm.dead_time, ws)
    return {"continuous": (w, *bode(*c, w)), "sampled": (ws, *bode_of(s, 2))}


def _margin_label(m: Any) -> str:
    if not m.stable:
        pm = "" if m.phase_margin is None else f", PM {show(m.phase_margin, 'rad')}"
        rng = m.stable_gain_range
        fix = "" if rng is None else f"; stable with the gain x {rng[0]:.2g} ... {rng[1]:.2g}"
        return f"unstable{pm}{fix}"
    gm = "GM inf" if m.gain_margin_db is None else f"GM {show(m.gain_margin_db, 'dB')}"
    pm = show(m.phase_margin, "rad")
    return f"{gm}, PM {pm}, DM {show(m.delay_margin, 's', 'delay')}"


def _at(x: float, w: np.ndarray, y: np.ndarray) -> float:
    """``y`` at the frequency ``x``, interpolated on the log axis."""
    return float(np.interp(math.log(x), np.log(w), y))


def _draw_bode(axm: Any, axp: Any, res: Tuning) -> None:
    """Magnitude and phase of both loops; each margin marked where it is read.

    The gain margins are bars on the magnitude at the phase crossovers (marked x on the
    phase curve, a dotted line joining the panels); the phase margin is a bar on the phase
    at the gain crossover (marked o on 0 dB), the delay margin PM / w_c is read there too.
    An unstable loop has a phase margin only (negative): it is labelled "unstable" there.
    The limits hold every curve, an unstable loop's too.
    """
    lines = _bode_lines(res)
    lm = res.margins
    theta = show(lm.dead_time, "s", "theta")
    mags = np.concatenate([lines[n][1] for n, _ in _LOOPS])
    phs = np.concatenate([lines[n][2] for n, _ in _LOOPS])
    lo, hi = float(mags.min()), float(mags.max())
    axm.set_ylim(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    lo, hi = min(float(phs.min()), -180.0), max(float(phs.max()), -180.0)
    plo, phi = lo - 0.06 * (hi - lo), hi + 0.06 * (hi - lo)
    axp.set_ylim(plo, phi)
    for k in range(math.ceil((lo + 180.0) / 360.0), math.floor((hi + 180.0) / 360.0) + 1):
        axp.axhline(-180.0 + 360.0 * k, color="0.5", lw=0.8)  # -180 deg (mod 360)
    axm.axhline(0.0, color="0.5", lw=0.8)
    # the phase margins' labels: left of their crossover, below the curves (the phase
    # leaves -180 deg downwards right of the crossover), one height per loop
    pm_height = {"continuous": 0.62, "sampled": 0.42}
    for (name, color), m in zip(_LOOPS, (lm.continuous, lm.sampled), strict=True):
        w, mag, ph = lines[name]
        bar = {"color": color, "lw": 2.5, "alpha": 0.6}
        text = {"fontsize": 7, "color": color}
        label = f"{name}" + (f", dead time {theta}" if name == "sampled" else "")
        axm.semilogx(w, mag, color=color, label=f"{label}: {_margin_label(m)}")
        axp.semilogx(w, ph, color=color, label=label)
        gms = ((m.gain_margin_frequency, m.gain_margin_db, "GM"),
               (m.lower_gain_margin_frequency, m.lower_gain_margin_db, "lower GM"))  # fmt: skip
        for f, db, what in gms:
            if f is None:
                continue
            axm.vlines(f, -db, 0.0, **bar)
            # at the bar's middle, on the side away from the curve (the magnitude falls
            # with frequency): right of it under 0 dB, left of it over 0 dB
            right = db > 0
            axm.annotate(f"{what} {show(db, 'dB')}", (f, -0.5 * db), xytext=(4 if right else -4, 0),
                         textcoords="offset points", ha="left" if right else "right",
                         va="center", **text)  # fmt: skip
            axp.plot([f], [_at(f, w, ph)], "x", color=color, ms=6, mew=1.5)
            for a in (axm, axp):
                a.axvline(f, color=color, lw=0.7, ls=":", alpha=0.7)
        if m.phase_margin is not None:
            f, pm = m.crossover_frequency, math.degrees(m.phase_margin)
            at = _at(f, w, ph)
            base = -180.0 - 360.0 * round((at + 180.0 - pm) / 360.0)
            axp.vlines(f, base, base + pm, **bar)
            axm.plot([f], [0.0], "o", color=color, ms=4)
            for a in (axm, axp):
                a.axvline(f, color=color, lw=0.7, ls=":", alpha=0.7)
            if m.stable:
                below = "" if m.delay_margin is None else f"DM {show(m.delay_margin, 's', 'delay')}"
            else:
                below = "unstable"
            x, y = f / 1.3, plo + pm_height[name] * (phi - plo)
            arrow = {"arrowstyle": "-", "color": color, "lw": 0.6, "alpha": 0.8}
            axp.annotate("", (f, base + 0.5 * pm), xytext=(x, y), arrowprops=arrow)
            axp.annotate(f"PM {show(m.phase_margin, 'rad')}", (x, y), xytext=(0, 1),
                         textcoords="offset points", ha="right", va="bottom",
                         **text)  # fmt: skip
            if below:
                axp.annotate(below, (x, y), xytext=(0, -1), textcoords="offset points",
                             ha="right", va="top", **text,
                             fontweight="normal" if m.stable else "bold")  # fmt: skip
    nyq = math.pi / res.law.T
    axm.axvline(nyq, color="0.7", lw=0.8, ls="--")
    axp.axvline(nyq, color="0.7", lw=0.8, ls="--", label="Nyquist pi/T")
    axm.set_ylabel("|L| [dB]")
    axm.set_title(f"open loop broken at the {lm.break_point}", fontsize=9)
    axm.legend(loc="lower left", fontsize=7)
    axp.yaxis.set_major_locator(_degrees_locator(hi - lo))
    axp.set_ylabel("phase of L [deg]")
    axp.set_xlabel("frequency [rad/s]")
    axp.legend(loc="lower left", fontsize=7)


def _degrees_locator(span: float) -> Any:
    from matplotlib.ticker import MultipleLocator

    return MultipleLocator(90.0 if span > 240.0 else 45.0)


def draw_tuning(res: Tuning) -> Any:
    """The figure (matplotlib Figure) for the :class:`epid.tuning.Tuning` ``res``.

    Parameters
    ----------
    res : epid.tuning.Tuning
        The design: gains, plant, discrete law (T [s]), dead time [s] and the margins of
        both loops.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    from epid.tuning import linear_responses

    fig, (ax, axm, axp) = figure(3, 1, figsize=(8, 9.2), height_ratios=[1.1, 1, 1])
    (tc, yc), (td, yd), (tt, yt) = linear_responses(res)
    theta = show(res.dead_time, "s", "theta")
    ax.plot(tc, yc, color="C0", label="linear loop, Eq. 12")
    ax.step(td, yd, where="post", color="C2", label=f"sampled, T = {res.law.T:g} s (ZOH)")
    stable = res.margins.sampled.stable
    ax.step(tt, yt, where="post", color="C1", lw=1.0 if stable else 0.7,
            alpha=1.0 if stable else 0.6,
            label=f"sampled, dead time {theta}" + ("" if stable else " (unstable)"))  # fmt: skip
    ax.axhspan(0.98, 1.02, color="0.9", zorder=0, label="+/-2 % band")
    top = max(1.15, 1.05 * float(max(np.max(yc), np.max(yd))))
    ax.set_ylim(-0.05, top)  # an unstable response leaves the frame
    which = "loaded" if res.loaded else "unloaded"
    ax.set_title(
        f"I-PD by the damping optimum ({which}): K_R = {show(res.K_R, 'V/V')}, "
        f"T_1 = {show(res.T_1, 's')}, T_D = {show(res.T_D, 's')}",
        fontsize=10,
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x / x_ref [1]")
    ax.legend(loc="lower right", fontsize=8)

    _draw_bode(axm, axp, res)
    axm.sharex(axp)
    return fig


def plot_tuning(res: Tuning, path: Path) -> Path:
    """Write :func:`draw_tuning` to ``path`` (the format by its suffix, PNG without one).

    Parameters
    ----------
    res : epid.tuning.Tuning
        As :func:`draw_tuning`.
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
    return save(draw_tuning(res), path)
