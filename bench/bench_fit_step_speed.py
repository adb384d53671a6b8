"""Speed of ``epid fit-step`` on a 1,000,000-row log (10 kHz for 100 s), as a user times it:
the whole process, start-up and imports included, paired with a user's naive script.

The naive script is what a user would write for one step (``python naive.py LOG``):
``pandas.read_csv``, cut out the first step, ``scipy.optimize.curve_fit`` of
y0 + K du (1 - exp(-(t - t_s - theta)/T)). epid does more in its time: it finds the 5
steps, fits all of them jointly with the exact ZOH model (and the valve's play, estimated
from the reversal steps), fits each step on its own window and computes the intervals.

Each repeat runs both processes back to back (in alternating order) and the ratio is
taken per pair, so that the load of the shared machine cancels; the figure is the median
of the paired ratios of wall time, and beside it that of CPU time (user + system), with
their spread (range and quartiles) and the machine's load average before and after.
The target (issue 11): epid at most 0.5 times the naive script.

epid's byte-code is compiled first (``compileall``, what ``pip install`` does; a user's
interpreter also writes it on the first run), as the naive script's pandas and scipy come
compiled: with PYTHONDONTWRITEBYTECODE=1 and an editable install, epid's modules would
otherwise be compiled from source at every start (0.045 s of CPU, measured).

Run: python bench/bench_fit_step_speed.py [repeats]
"""

from __future__ import annotations

import compileall
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

T, K, TH, Y0 = 0.15, 0.22e6, 0.02, 0.08e6
GAIN, OFFSET = 0.248e6, -0.273e6  # Eq. 9

NAIVE = textwrap.dedent(
    """
    import sys
    import numpy as np
    import pandas as pd
    from scipy.optimize import curve_fit

    df = pd.read_csv(sys.argv[1])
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
    print(*popt)
    """
)


def make_log(path: Path) -> None:
    from epid.identify.step import step_model

    fs, n = 1e4, 1_000_000
    t = np.arange(n) / fs
    u = np.full(n, 1.5)
    for ts, v in ((5, 2.5), (25, 3.0), (45, 2.0), (65, 2.8), (85, 1.6)):
        u[t >= ts] = v
    p = step_model(t, u, T, K, TH, Y0, play_width=0.2)
    p += 3e3 * np.random.default_rng(0).standard_normal(n)
    with open(path, "w") as f:
        f.write("t,u,u_p\n")
        np.savetxt(f, np.column_stack([t, u, (p - OFFSET) / GAIN]), fmt="%.7g", delimiter=",")


def timed(cmd: list[str], cwd: Path) -> tuple[float, str, float]:
    """(wall time, stdout, CPU time user + system) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd)
    dt = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if r.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed: {r.stderr[-2000:]}")
    return dt, r.stdout, cpu


def _spread(x: list[float]) -> str:
    """Range and, from 4 values on, the quartiles."""
    out = f"range {min(x):.2f} .. {max(x):.2f}"
    if len(x) >= 4:
        q1, _, q3 = statistics.quantiles(x, n=4)
        out += f", quartiles {q1:.2f} .. {q3:.2f}"
    return out


def main(repeats: int = 7) -> None:
    epid = [sys.executable, "-m", "epid", "fit-step"]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        log = d / "big.csv"
        make_log(log)
        naive = d / "naive.py"
        naive.write_text(NAIVE)
        size = log.stat().st_size / 1e6
        import epid as package

        compileall.compile_dir(Path(package.__file__).parent, quiet=1)  # as pip install does
        load0 = os.getloadavg()
        timed([*epid, str(log)], d)  # warm the file cache
        timed([sys.executable, str(naive), str(log)], d)
        te, tn, ratios, cpu = [], [], [], []
        for i in range(repeats):
            pair = [
                ("epid", [*epid, str(log), "--json"]),
                ("naive", [sys.executable, str(naive), str(log)]),
            ]
            if i % 2:
                pair.reverse()
            got = {name: timed(cmd, d) for name, cmd in pair}
            te.append(got["epid"][0])
            tn.append(got["naive"][0])
            ratios.append(te[-1] / tn[-1])
            cpu.append(got["epid"][2] / got["naive"][2])
        import json

        r = json.loads(got["epid"][1])
        popt = [float(x) for x in got["naive"][1].split()]
        load1 = os.getloadavg()
    print(f"1,000,000 rows (10 kHz, 100 s, 5 steps), CSV {size:.1f} MB, {repeats} paired runs; "
          f"load average {load0[0]:.2f} before, {load1[0]:.2f} after "
          f"({os.cpu_count()} cores)")  # fmt: skip
    print(f"epid fit-step LOG (whole process):        median {statistics.median(te):.3f} s "
          f"(min {min(te):.3f})")  # fmt: skip
    print(f"python naive.py LOG (pandas + curve_fit): median {statistics.median(tn):.3f} s "
          f"(min {min(tn):.3f})")  # fmt: skip
    print(f"ratio epid / naive, paired: median {statistics.median(ratios):.2f} "
          f"({_spread(ratios)}; target <= 0.5)")  # fmt: skip
    print(f"ratio of CPU time (user + system), paired: median {statistics.median(cpu):.2f} "
          f"({_spread(cpu)}; what a busy machine disturbs least)")  # fmt: skip
    print(
        f"epid: T_p = {r['T_p']:.5f} s, K_p = {r['K_p'] * 1e-6:.5f} MPa/V, theta = "
        f"{r['dead_time']:.5f} s, play {r['play_width']:.4f} V; naive: T_p = {popt[2]:.5f} s, "
        f"K_p = {popt[1] * 1e-6:.5f} MPa/V, theta = {popt[3]:.5f} s (truth 0.15, 0.22, 0.02, 0.2)"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 7)
