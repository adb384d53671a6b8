"""Simulation speed: simulated seconds per wall-clock second (open-loop step and ramp).

Run: python bench/bench_sim.py   (target: at least 100x real time)
"""

from __future__ import annotations

import time

from epid.params import Project
from epid.sim.experiments import run_experiment


def main() -> None:
    project = Project()
    for name, kw in (("step", {}), ("ramp", {}), ("ramp", {"loaded": True}), ("sweep", {})):
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            log = run_experiment(name, project, **kw)
            best = min(best, time.perf_counter() - t0)
        t = log.columns["t [s]"]
        sim_s = float(t[-1] - t[0]) + project.plant.T
        label = name + (" loaded" if kw else "")
        print(
            f"{label:12s} {sim_s:7.1f} s simulated in {best:6.3f} s wall: "
            f"{sim_s / best:7.0f}x real time"
        )


if __name__ == "__main__":
    main()
