"""Time of the robust damping-optimum search (epid.tuning.robust) and of the tunings around
it, in one process, warm (after a first call that imports scipy and warms the matrix
exponential): the search alone (target: under 0.3 s), ``default_design`` (the search and
one tuning: what ``export-c`` retunes with), ``tune_designs`` (the search and two tunings:
``epid tune``), and one ``tune`` (one design, as before issue 19) for scale.

Run: python bench/bench_tune.py [N]   (N repeats, default 5; median and worst printed, with
the CPU time beside the wall time: a busy machine disturbs it least). Cases: the paper's
project unloaded and loaded, and the first 8 validation rigs of tests/rigs.py (seeds 100-107)
with their own valve delays.
"""

from __future__ import annotations

import dataclasses
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from epid.errors import EpidWarning  # noqa: E402
from epid.params import Project  # noqa: E402
from epid.tuning import (  # noqa: E402
    default_design,
    plant_from_project,
    robust_ratios,
    tune,
    tune_designs,
)
from tests.rigs import VALIDATION, rig  # noqa: E402


def _timed(f, n: int) -> tuple[float, float, float]:  # noqa: ANN001
    wall, cpu = [], []
    for _ in range(n):
        c0, t0 = time.process_time(), time.perf_counter()
        f()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), max(wall), statistics.median(cpu)


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    warnings.simplefilter("ignore", EpidWarning)
    P = Project()
    cases = [("paper, unloaded", P, False), ("paper, loaded", P, True)]
    for seed in list(VALIDATION)[:8]:
        proj, delay = rig(seed)
        proj = dataclasses.replace(proj, pressure=dataclasses.replace(proj.pressure, theta=delay))
        cases.append((f"rig {seed} ({1e3 * delay:.0f} ms), unloaded", proj, False))
    t0 = time.perf_counter()
    robust_ratios(plant_from_project(P, False), P.plant.T, P.pressure.theta)
    print(f"first search (imports, warm-up): {time.perf_counter() - t0:.2f} s")
    print(f"{'case':32s} {'evals':>5s} {'search s (worst) cpu':>22s} {'default_design':>15s} "
          f"{'tune_designs':>13s} {'tune':>6s}")  # fmt: skip
    for label, proj, loaded in cases:
        plant = plant_from_project(proj, loaded)

        def search(proj=proj, plant=plant):  # noqa: ANN001, ANN202
            return robust_ratios(plant, proj.plant.T, proj.pressure.theta)

        s = search()
        med, worst, cpu = _timed(search, n)
        dd = _timed(lambda proj=proj, loaded=loaded: default_design(proj, loaded), n)[0]
        td = _timed(lambda proj=proj, loaded=loaded: tune_designs(proj, loaded), n)[0]
        t1 = _timed(lambda proj=proj, loaded=loaded: tune(proj, loaded), n)[0]
        print(f"{label:32s} {s.evaluations:5d} {med:8.3f} ({worst:.3f}) {cpu:6.3f} {dd:15.2f} "
              f"{td:13.2f} {t1:6.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
