"""Speed of ``epid fit-step`` on a 1,000,000-row log (10 kHz for 100 s), CSV parsing included.

Compared with the script a user would write for one step: ``pandas.read_csv``, cut out
the first step, ``scipy.optimize.curve_fit`` of y0 + K du (1 - exp(-(t - t_s - theta)/T)).
epid does more in its time: it finds the 5 steps, fits all of them jointly with the exact
ZOH model (and the valve's play operator), fits each step on its own window, and computes
the intervals.

The epid side calls in-process exactly what the CLI command calls: load_project,
column_map and epid.workflow.fit_step_file (the sniffing CSV reader, then fit_step).

Run: python bench/bench_fit_step_speed.py [repeats]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

T, K, TH, Y0 = 0.15, 0.22e6, 0.02, 0.08e6
GAIN, OFFSET = 0.248e6, -0.273e6  # Eq. 9


def make_log(path: Path) -> None:
    import pandas as pd

    fs, n = 1e4, 1_000_000
    t = np.arange(n) / fs
    u = np.full(n, 1.5)
    for ts, v in ((5, 2.5), (25, 3.0), (45, 2.0), (65, 2.8), (85, 1.6)):
        u[t >= ts] = v
    from epid.identify.step import step_model

    p = step_model(t, u, T, K, TH, Y0, play_width=0.2)
    p += 3e3 * np.random.default_rng(0).standard_normal(n)
    pd.DataFrame({"t": t, "u": u, "u_p": (p - OFFSET) / GAIN}).to_csv(
        path, index=False, float_format="%.7g"
    )


def run_epid(path: Path):
    # exactly what `epid fit-step LOG` calls (epid.cli.cmd_identify.fit_step_cmd)
    from epid.cli.logopts import column_map
    from epid.params import load_project
    from epid.workflow import fit_step_file

    return fit_step_file(path, load_project(None), **column_map()).result


def run_naive(path: Path):
    import pandas as pd
    from scipy.optimize import curve_fit

    df = pd.read_csv(path)
    t = df["t"].to_numpy()
    u = df["u"].to_numpy()
    p = 0.248e6 * df["u_p"].to_numpy() - 0.273e6
    k = np.flatnonzero(np.diff(u))
    a, b = 0, k[1]  # the first step only: from the start to the second step
    ts, du = t[k[0] + 1], u[k[0] + 1] - u[k[0]]
    tt, pp = t[a:b], p[a:b]

    def model(t, y0, K, T, th):
        return y0 + K * du * (1 - np.exp(-np.clip(t - ts - th, 0, None) / T))

    popt, pcov = curve_fit(model, tt, pp, p0=[pp[0], 2e5, 0.1, 0.01])
    return popt


def main(repeats: int = 3) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "big.csv"
        make_log(path)
        size = path.stat().st_size / 1e6
        run_epid(path)  # warm the imports
        run_naive(path)
        te, tn = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = run_epid(path)
            te.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            popt = run_naive(path)
            tn.append(time.perf_counter() - t0)
    print(f"1,000,000 rows (10 kHz, 100 s, 5 steps), CSV {size:.1f} MB, {repeats} repeats")
    print(
        f"epid fit-step (read_log + joint and 5 per-step fits): "
        f"median {statistics.median(te):.3f} s (min {min(te):.3f})"
    )
    print(
        f"pandas.read_csv + curve_fit of the first step:        "
        f"median {statistics.median(tn):.3f} s (min {min(tn):.3f})"
    )
    print(
        f"epid: T_p = {r.T_p:.5f} s, K_p = {r.K_p * 1e-6:.5f} MPa/V, theta = {r.dead_time:.5f} s"
        f"; naive: T_p = {popt[2]:.5f} s, K_p = {popt[1] * 1e-6:.5f} MPa/V, "
        f"theta = {popt[3]:.5f} s (truth 0.15, 0.22, 0.02)"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
