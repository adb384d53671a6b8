"""Figure of ``epid tune``: the linear loop's step response beside the sampled loop's."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from epid.plots import figure, save


def plot_tuning(
    res: Any, continuous: tuple[np.ndarray, np.ndarray], sampled: tuple[np.ndarray, np.ndarray],
    path: Path,
) -> Path:  # fmt: skip
    """Unit step of x/x_ref: the continuous loop of Eq. 12 and the sampled loop at T."""
    fig, ax = figure(1, 1)
    tc, yc = continuous
    td, yd = sampled
    ax.plot(tc, yc, label="linear loop, Eq. 12")
    ax.step(td, yd, where="post", label=f"sampled loop, T = {res.law.T:g} s (ZOH)")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.axhspan(0.98, 1.02, color="0.9", zorder=0, label="+/-2 % band")
    which = "loaded" if res.loaded else "unloaded"
    ax.set_title(
        f"I-PD by the damping optimum ({which}): K_R = {res.K_R:.4g}, "
        f"T_1 = {res.T_1:.4g} s, T_D = {res.T_D:.4g} s"
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x / x_ref")
    ax.legend(loc="lower right")
    return save(fig, path)
