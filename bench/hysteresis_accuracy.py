"""Accuracy of ``epid hysteresis`` and ``epid calibrate`` on simulated logs with known truth.

Run: python bench/hysteresis_accuracy.py [n_seeds]   (about 3 s per seed)

The simulator's ``sweep`` (valve A 0 -> 5 -> 0 V, 0.01 V steps held 0.4 s, 3 kPa chatter,
12-bit transducer) is fitted for several seeds; each estimate is printed as its error in %
of the truth (the project's [valve] defaults): mean, standard deviation and the largest.
A noise-free sweep shows the bias of the 0.4 s hold alone (2.7 T_p: the pressure trails the
command by about 0.0008 V on each branch), and one held 2 s shows the estimator's own.
The ``calibration`` experiment (100 readings per level) is fitted for 100 seeds.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from epid.identify.calibration import fit_calibration
from epid.identify.hysteresis import fit_hysteresis
from epid.params import Project
from epid.sim.experiments import run_experiment
from epid.valve import Curve

KEYS = ("u_dz", "slope", "p_sat", "width", "knee_lo", "knee_hi", "u_lo", "u_hi")


def errors(project: Project, **kw) -> dict[str, float]:
    """Errors [%] of one simulated sweep's estimates against the project's valve."""
    log = run_experiment("sweep", project, **kw)
    tr = project.transducer
    p = tr.gain * log.columns["up_A [V]"] + tr.offset
    h = fit_hysteresis(log.columns["u_A [V]"], p)
    truth = Curve.from_valve(project.valve)
    lo, hi = truth.linear_range
    est = {k: getattr(h.model, k) for k in KEYS[:6]}
    est["u_lo"], est["u_hi"] = h.model.linear_range
    ref = {k: getattr(truth, k) for k in KEYS[:6]} | {"u_lo": lo, "u_hi": hi}
    out = {k: 100 * (est[k] / ref[k] - 1) for k in KEYS}
    out["rising K_p"] = 100 * (h.rising.K_p / truth.slope - 1)
    out["rising u_lo"] = 100 * (h.rising.u_lo / lo - 1)
    out["rising u_hi"] = 100 * (h.rising.u_hi / hi - 1)
    out["width_u"] = 100 * (h.width_u / truth.width - 1)
    out["gap_p"] = 100 * (h.gap_p / (truth.slope * truth.width) - 1)
    return out


def table(rows: list[dict[str, float]], title: str) -> None:
    print(title)
    for k in rows[0]:
        e = np.array([r[k] for r in rows])
        print(
            f"  {k:12s} mean {e.mean():+7.2f} %  sd {e.std():6.2f} %  "
            f"max |err| {np.abs(e).max():6.2f} %"
        )


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    project = Project()
    t0 = time.perf_counter()
    table([errors(project, noise=False)], "noise-free sweep, 0.4 s hold (the hold's bias):")
    table([errors(project, noise=False, hold=2.0)], "noise-free sweep, 2 s hold (the estimator):")
    table([errors(project, seed=s) for s in range(1, n + 1)], f"{n} noisy sweeps, 0.4 s hold:")
    gains, offsets = [], []
    tr = project.transducer
    for s in range(100):
        c = run_experiment("calibration", project, seed=s).columns
        cal = fit_calibration(c["u_p [V]"], c["p_ref [MPa]"] * 1e6)
        gains.append(100 * (cal.gain / tr.gain - 1))
        offsets.append(100 * (cal.offset / tr.offset - 1))
    table(
        [{"gain": g, "offset": o} for g, o in zip(gains, offsets, strict=True)],
        "calibration, 100 seeds:",
    )
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
