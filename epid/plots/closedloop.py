"""Figure of ``epid simulate square --plot``: the closed loop like the paper's Figure 8."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epid.plots import figure, save


def plot_square(log: Any, path: Path) -> Path:
    """Reference and position above [mm], both valve commands below [V], against t [s]."""
    c = log.columns
    t = np.asarray(c["t [s]"])
    fig, (ax1, ax2) = figure(2, 1, sharex=True)
    ax1.step(t, 1e3 * np.asarray(c["r [m]"]), where="post", color="0.4", lw=1.0,
             label="reference")  # fmt: skip
    ax1.plot(t, 1e3 * np.asarray(c["x [m]"]), label="position (ADC)")
    ax1.set_ylabel("x [mm]")
    res = log.result
    law = res.get("law", "paper")
    which = "loaded" if log.truth.get("loaded") else "unloaded"
    ax1.set_title(
        f"square wave, {law} law, {which}: max overshoot "
        f"{1e3 * res.get('max_overshoot', float('nan')):.2f} mm, max |sse| "
        f"{1e3 * res.get('max_steady_state_error', float('nan')):.2f} mm"
    )
    ax1.legend(loc="lower right")
    ax2.plot(t, c["u_A [V]"], label="u_A (valve A)")
    ax2.plot(t, c["u_B [V]"], label="u_B (valve B)")
    ax2.set_ylabel("command [V]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="upper right")
    return save(fig, path)
