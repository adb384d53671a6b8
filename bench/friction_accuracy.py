"""Accuracy of ``epid friction`` by direction on the simulator's friction experiment.

The paper's drive (F_c 24.5 N, F_s 35 N, v_s 20 mm/s, delta 2, k_f 65 N s/m), symmetric and
with friction that differs by direction (F_c 24.5 +- 3 N, F_s 35 +- 2 N), noise seeds
10-69: per parameter, the rms error and how often the 95 % interval covers the truth
(each direction's value, the mean and the asymmetry).

Run: ``python bench/friction_accuracy.py``.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from epid.identify.friction import friction_from_log
from epid.params import Project
from epid.sim.experiments import run_experiment

P = Project()
SEEDS = range(10, 70)


def main() -> None:
    for a_c, a_s in ((0.0, 0.0), (3.0, 2.0)):
        fr = dataclasses.replace(P.friction_unloaded, F_c_asym=a_c, F_s_asym=a_s)
        project = dataclasses.replace(P, friction_unloaded=fr)
        truth = {"F_c": 24.5, "F_s": 35.0, "v_s": 0.02, "delta": 2.0, "k_f": 65.0}
        side = {"F_c+": 24.5 + a_c, "F_c-": 24.5 - a_c, "F_s+": 35.0 + a_s, "F_s-": 35.0 - a_s}
        asym = {"F_c": a_c, "F_s": a_s, "v_s": 0.0}
        err: dict[str, list] = {}
        for seed in SEEDS:
            sim = run_experiment("friction", project, seed=seed)
            c, tr = sim.columns, project.transducer
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fit = friction_from_log(
                    c["t [s]"], c["x [m]"], c["F [N]"], tr.gain * c["up_A [V]"] + tr.offset,
                    tr.gain * c["up_B [V]"] + tr.offset, A=P.plant.A,
                )  # fmt: skip
            for k, v in truth.items():
                err.setdefault(k, []).append((fit.value(k) - v, fit.ci[k][0] <= v <= fit.ci[k][1]))
            for k, v in side.items():
                lo, hi = fit.side_ci[k]
                err.setdefault(k, []).append((fit.side(k[:-1], 1 if k[-1] == "+" else -1) - v,
                                              lo <= v <= hi))  # fmt: skip
            for k, v in asym.items():
                lo, hi = fit.asym_ci[k]
                err.setdefault(f"asym {k}", []).append((fit.asym[k] - v, lo <= v <= hi))
        print(f"asymmetry F_c {a_c:+g} N, F_s {a_s:+g} N; {len(SEEDS)} seeds")
        print(f"{'parameter':12} {'rms error':>12} {'95% coverage':>13}")
        for k, rows in err.items():
            e = np.array(rows, dtype=float)
            print(f"{k:12} {np.sqrt(np.mean(e[:, 0] ** 2)):12.4g} {e[:, 1].mean():13.3f}")
        print()


if __name__ == "__main__":
    main()
