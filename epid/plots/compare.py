"""Figure of ``epid compare --plot``: two or more controllers on the same experiment.

One column per load case of the comparison (unloaded, loaded), two panels against t [s]:

- the reference and each controller's measured position [mm], with the +/-1 mm band
  (the comparison's tolerance) around each reference once it is held;
- the error x - x_ref [mm] of each controller on the scale that shows the settled result
  (:func:`epid.plots.closedloop.error_limit`, the largest of the controllers'), with the
  +/-1 mm band and +/-1 ADC count; the moves run off the scale.

The controllers' legend sits above the panels, one colour a controller in every column;
the one with the larger settled error is drawn below the others (a hunting loop would
hide them).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.plots import figure, save
from epid.plots.closedloop import error_limit
from epid.units import show

if TYPE_CHECKING:
    from epid.sim.compare import Comparison

__all__ = ["draw_compare", "plot_compare"]

_TITLES = {"square": "the square wave of Figure 8", "moves": "the rig family's moves"}


def _holds(t: np.ndarray, r: np.ndarray) -> list[tuple[float, float, float]]:
    """(start, end, target) of each reference level after the first sample [s, s, m]."""
    starts = [*(np.nonzero(np.diff(r) != 0)[0] + 1)]
    ends = [*starts[1:], r.size - 1]
    T = float(t[1] - t[0]) if t.size > 1 else 0.0
    return [(float(t[i]), float(t[j]) + (T if j == r.size - 1 else 0.0), float(r[i]))
            for i, j in zip(starts, ends, strict=True)]  # fmt: skip


def _legend_above(ax: Any, ncol: int) -> None:
    ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=ncol, fontsize=8,
              frameon=False, borderaxespad=0.2)  # fmt: skip


def _stacking(cmp: Comparison, names: list[str]) -> dict[str, float]:
    """Each controller's zorder: the one with the larger settled error drawn below (a
    hunting one would hide the others)."""
    worst = {n: 0.0 for n in names}
    for r in cmp.runs:
        n_ = r.controller.name or r.controller.label
        worst[n_] = max(worst[n_], r.metrics.max_steady_state_error)
    return {n: 2.0 + i / len(names) for i, n in enumerate(sorted(names, key=lambda n: -worst[n]))}


def _bands(ax_x: Any, ax_e: Any, runs: list, tol: float, count: float) -> float:
    """The reference, its +/-tol bands and the error panel's bands and count lines; the
    error panel's limit [m]."""
    tr0 = runs[0].trajectory
    t, r = tr0.t, tr0.x_ref
    ax_x.step(t, 1e3 * r, where="post", color="0.35", lw=1.0, label="reference x_ref")
    for i, (t0, t1, target) in enumerate(_holds(t, r)):
        band = f"+/-{tol:g} mm" if i == 0 else None
        ax_x.fill_between([t0, t1], 1e3 * target - tol, 1e3 * target + tol, color="C2",
                          alpha=0.35, lw=0, label=band)  # fmt: skip
    lim = max(error_limit(run.trajectory.t, run.trajectory.x, run.trajectory.x_ref)
              for run in runs)  # fmt: skip
    ax_e.axhspan(-tol, tol, color="C2", alpha=0.15, lw=0, label=f"+/-{tol:g} mm")
    ax_e.axhline(
        count, color="0.35", lw=0.8, ls="--", label=f"+/-1 count ({show(count / 1e3, 'm')})"
    )
    ax_e.axhline(-count, color="0.35", lw=0.8, ls="--")
    ax_e.axhline(0.0, color="0.6", lw=0.6)
    return lim


def _legends(ax_x: Any, ax_e: Any, ncol: int) -> None:
    """The controllers' legend above the first column, the bands' above its error panel."""
    _legend_above(ax_x, 3 if ncol == 1 else 4)
    handles, labels = ax_e.get_legend_handles_labels()
    keep = [i for i, lb in enumerate(labels) if lb.startswith("+/-")]
    ax_e.legend([handles[i] for i in keep], [labels[i] for i in keep],
                loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, fontsize=8,
                frameon=False, borderaxespad=0.2)  # fmt: skip


def draw_compare(cmp: Comparison) -> Any:
    """The figure (matplotlib Figure) of a :class:`epid.sim.compare.Comparison`.

    Parameters
    ----------
    cmp : epid.sim.compare.Comparison
        Its runs (each controller's trajectory t [s], x and x_ref [m], and metrics), load
        cases, tolerance [m], ADC count [m], experiment, plant and noise seed.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved; :func:`epid.plots.save` writes and closes it.
    """
    loads = cmp.loads
    ncol = len(loads)
    n = len(cmp.runs)
    # one colour a controller, the same in every column (its name: the label without load)
    names = list(dict.fromkeys(r.controller.name or r.controller.label for r in cmp.runs))
    z = _stacking(cmp, names)
    rows_leg = -(-(len(names) + 2) // (3 if ncol == 1 else 4))  # legend rows above
    fig, axes = figure(2, ncol, sharex="col", squeeze=False, figsize=(8 if ncol == 1 else 11,
                       6.4 + 0.2 * rows_leg), height_ratios=[2.0, 1.5])  # fmt: skip
    tol = 1e3 * cmp.tolerance
    for k, loaded in enumerate(loads):
        ax_x, ax_e = axes[0, k], axes[1, k]
        runs = [r for r in cmp.runs if r.controller.loaded == loaded]
        lim = _bands(ax_x, ax_e, runs, tol, 1e3 * cmp.count)
        for run in runs:
            name = run.controller.name or run.controller.label
            color = f"C{names.index(name) % 10}"
            tr = run.trajectory
            ax_x.plot(tr.t, 1e3 * tr.x, color=color, lw=1.0, label=name, zorder=z[name])
            e = np.clip(1e3 * (tr.x - tr.x_ref), -1.2e3 * lim, 1.2e3 * lim)
            ax_e.plot(tr.t, e, color=color, lw=0.9, label=name, zorder=z[name])
        ax_e.set_ylim(-1e3 * lim, 1e3 * lim)
        which = "loaded" if loaded else "unloaded"
        ax_x.set_ylabel(f"x [mm], {which}" if ncol > 1 else "x [mm]")
        ax_e.set_ylabel("x - x_ref [mm]")
        ax_e.set_xlabel("t [s]")
        if k == 0:
            _legends(ax_x, ax_e, ncol)
    what = _TITLES.get(cmp.experiment, cmp.experiment)
    noise = f"noise seed {cmp.seed}" if cmp.noise else "no noise"
    fig.suptitle(f"{n} runs on {what}, one drive ({cmp.plant}), {noise}", fontsize=10)
    return fig


def plot_compare(cmp: Comparison, path: Path) -> Path:
    """Write :func:`draw_compare` to ``path`` (the format by its suffix, PNG without one).

    Parameters
    ----------
    cmp : epid.sim.compare.Comparison
        As :func:`draw_compare`.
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
    return save(draw_compare(cmp), path)
