"""Figure of ``epid tune``: the step responses, and the Bode plot of the loop with its margins.

Top: the unit step of x/x_ref of the continuous loop (Eq. 12), of the sampled loop and of
the sampled loop with the valve's dead time. Below: magnitude and phase of the open loop
broken at the valve command (:mod:`epid.margins`), continuous and sampled (to the Nyquist
frequency), with the gain and phase margins drawn as bars at their frequencies.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from epid.plots import figure, save

__all__ = ["draw_tuning", "plot_tuning"]

_LOOPS = (("continuous", "C0"), ("sampled", "C1"))


def _bode_lines(res: Any) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(w, |L| dB, phase deg) of the continuous and the sampled loop."""
    from epid.margins import bode, bode_of, continuous_loop, sampled_response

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
        pm = "" if m.phase_margin is None else f", PM {math.degrees(m.phase_margin):.1f} deg"
        return f"unstable{pm}"
    gm = "GM inf" if m.gain_margin_db is None else f"GM {m.gain_margin_db:.1f} dB"
    return f"{gm}, PM {math.degrees(m.phase_margin):.1f} deg, DM {1e3 * m.delay_margin:.3g} ms"


def draw_tuning(res: Any) -> Any:
    """The figure (matplotlib Figure) for the :class:`epid.tuning.Tuning` ``res``."""
    from epid.tuning import linear_responses

    fig, (ax, axm, axp) = figure(3, 1, figsize=(8, 9.2), height_ratios=[1.1, 1, 1])
    (tc, yc), (td, yd), (tt, yt) = linear_responses(res)
    theta = f"{1e3 * res.dead_time:.3g} ms"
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
        f"I-PD by the damping optimum ({which}): K_R = {res.K_R:.4g} V/V, "
        f"T_1 = {res.T_1:.4g} s, T_D = {res.T_D:.4g} s",
        fontsize=10,
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x / x_ref [1]")
    ax.legend(loc="lower right", fontsize=8)

    lines = _bode_lines(res)
    lm = res.margins
    for (name, color), m in zip(_LOOPS, (lm.continuous, lm.sampled), strict=True):
        w, mag, ph = lines[name]
        # continuous marks labelled right of their bar, sampled ones left (they may coincide)
        side = {"xytext": (4, 0) if name == "continuous" else (-4, 0),
                "ha": "left" if name == "continuous" else "right"}  # fmt: skip
        label = f"{name}" + (f", dead time {theta}" if name == "sampled" else "")
        axm.semilogx(w, mag, color=color, label=f"{label}: {_margin_label(m)}")
        axp.semilogx(w, ph, color=color, label=label)
        if m.gain_margin is not None:
            f = m.gain_margin_frequency
            axm.vlines(f, -m.gain_margin_db, 0.0, color=color, lw=2.5, alpha=0.6)
            axm.annotate(f"GM {m.gain_margin_db:.1f} dB", (f, -0.5 * m.gain_margin_db),
                         textcoords="offset points", fontsize=7, color=color, va="center",
                         **side)  # fmt: skip
        if m.lower_gain_margin is not None:
            f, db = m.lower_gain_margin_frequency, m.lower_gain_margin_db
            axm.vlines(f, 0.0, -db, color=color, lw=2.5, alpha=0.6)
            axm.annotate(f"lower GM {db:.1f} dB", (f, -0.5 * db), textcoords="offset points",
                         fontsize=7, color=color, va="center", **side)  # fmt: skip
        if m.phase_margin is not None:
            f, pm = m.crossover_frequency, math.degrees(m.phase_margin)
            base = -180.0 - 360.0 * round((float(np.interp(f, w, ph)) + 180.0 - pm) / 360.0)
            axp.vlines(f, base, base + pm, color=color, lw=2.5, alpha=0.6)
            axp.annotate(f"PM {pm:.1f} deg", (f, base + 0.5 * pm), textcoords="offset points",
                         fontsize=7, color=color, va="center", **side)  # fmt: skip
    axm.axhline(0.0, color="0.5", lw=0.8)
    axp.axhline(-180.0, color="0.5", lw=0.8)
    axm.axvline(math.pi / res.law.T, color="0.7", lw=0.8, ls=":")
    axp.axvline(math.pi / res.law.T, color="0.7", lw=0.8, ls=":", label="Nyquist pi/T")
    axm.set_ylabel("|L| [dB]")
    axm.set_title(f"open loop broken at the {lm.break_point}", fontsize=9)
    axm.legend(loc="lower left", fontsize=7)
    mags = np.concatenate([lines[n][1] for n, _ in _LOOPS])
    axm.set_ylim(max(-80.0, float(mags.min())), min(80.0, float(mags.max())) + 5.0)
    axp.set_ylabel("phase of L [deg]")
    axp.set_xlabel("frequency [rad/s]")
    axp.set_ylim(-300.0, -90.0)
    axp.legend(loc="lower left", fontsize=7)
    axm.sharex(axp)
    return fig


def plot_tuning(res: Any, path: Path) -> Path:
    """Write :func:`draw_tuning` as PNG."""
    return save(draw_tuning(res), path)
