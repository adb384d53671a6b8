"""Speed of ``epid fit-step`` on logs of 1e5 to 1e7 rows, as a user times it: the whole
process, start-up and imports included, paired with a user's naive script (issue 21,
point 6: at most 0.5 times the naive script's wall time on each log).

The logs differ in length, sampling rate, column count and number format (``LOGS``): from
100,000 rows at 100 Hz to 10,000,000 rows at 10 kHz, 2 to 6 columns (2: no time column,
``--sample-time``), ``%.6g``, ``%.7g``, ``%.9f`` and ``%.6e`` (the time to its sampling
interval's decimals, as loggers write it); each has the 5 steps of
the lag (at 5, 25, 45, 65 and 85 % of its length) and 3 kPa noise. They are written once
into ``$TMPDIR/epid_bench_fit_step_speed`` (the big ones take a while) and kept there.

The naive script is what a user would write for one step (``python naive.py LOG [dt]``):
``pandas.read_csv``, cut out the first step, ``scipy.optimize.curve_fit`` of
y0 + K du (1 - exp(-(t - t_s - theta)/T)). epid does more in its time: it finds the 5
steps, fits all of them jointly with the exact ZOH model (and the valve's play, estimated
from the reversal steps), fits each step on its own window and computes the intervals.

Each repeat runs both processes back to back (in alternating order) and the ratio is
taken per pair, so that the load of the shared machine cancels; the figure per log is the
median of the paired ratios of wall time with their quartiles, and beside it that of CPU
time (user + system), with the parser epid takes for it (``plain``: epid.logs.plain,
numpy on the file's bytes; ``pandas``: pandas' C parser; ``loadtxt``), the machine's load
average after it, and the load average before and after all.

epid's byte-code is compiled first (``compileall``, what ``pip install`` does; a user's
interpreter also writes it on the first run), as the naive script's pandas and scipy come
compiled: with PYTHONDONTWRITEBYTECODE=1 and an editable install, epid's modules would
otherwise be compiled from source at every start (0.045 s of CPU, measured).

Run: python bench/bench_fit_step_speed.py [repeats] [log names...]
(default 7 pairs, 5 for the 1e7-row logs; names from ``LOGS``, default all)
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
    t = df["t"].to_numpy() if "t" in df else np.arange(len(df)) * float(sys.argv[2])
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


#: name -> (rows, sampling rate Hz, columns, number format); the columns beyond t, u, u_p
#: are a position and auxiliary channels a rig logs beside them.
LOGS = {
    "100k-100Hz-3col-g6": (100_000, 100.0, ("t", "u", "u_p"), "%.6g"),
    "100k-1kHz-2col-f9": (100_000, 1e3, ("u", "u_p"), "%.9f"),
    "1M-10kHz-3col-g7": (1_000_000, 1e4, ("t", "u", "u_p"), "%.7g"),
    "1M-10kHz-3col-g6": (1_000_000, 1e4, ("t", "u", "u_p"), "%.6g"),
    "1M-1kHz-6col-e6": (1_000_000, 1e3, ("t", "u", "u_p", "x", "aux1", "aux2"), "%.6e"),
    "10M-10kHz-3col-g6": (10_000_000, 1e4, ("t", "u", "u_p"), "%.6g"),
    "10M-2kHz-4col-f9": (10_000_000, 2e3, ("t", "u", "u_p", "x"), "%.9f"),
}
CACHE = Path(tempfile.gettempdir()) / "epid_bench_fit_step_speed"


def make_log(path: Path, n: int, fs: float, names: tuple[str, ...], fmt: str) -> None:
    """The 5-step log of the lag (truth T, K, TH, Y0, play 0.2 V), written once."""
    from epid.identify.step import step_model

    t = np.arange(n) / fs
    u = np.full(n, 1.5)
    for frac, v in ((0.05, 2.5), (0.25, 3.0), (0.45, 2.0), (0.65, 2.8), (0.85, 1.6)):
        u[t >= frac * n / fs] = v
    rng = np.random.default_rng(0)
    p = step_model(t, u, T, K, TH, Y0, play_width=0.2)
    p += 3e3 * rng.standard_normal(n)
    cols = {"t": t, "u": u, "u_p": (p - OFFSET) / GAIN}
    cols["x"] = np.round(0.1 + 0.05 * np.sin(2 * np.pi * t / 50), 4)
    for k in (1, 2):
        cols[f"aux{k}"] = 20 + rng.standard_normal(n)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w") as f:
        f.write(",".join(names) + "\n")
        # the time as a logger writes it, to its sampling interval's decimals (%.6g of
        # 10 kHz samples past 100 s would repeat time stamps); the format: the others
        dec = next(k for k in range(10) if round(1 / fs, k) == 1 / fs)
        fmts = [f"%.{dec}f" if c == "t" else fmt for c in names]
        for a in range(0, n, 1_000_000):  # in blocks: savetxt of 1e7 rows at once is big
            block = np.column_stack([cols[c][a : a + 1_000_000] for c in names])
            np.savetxt(f, block, fmt=fmts, delimiter=",")
    tmp.replace(path)


def log_path(name: str) -> Path:
    n, fs, names, fmt = LOGS[name]
    path = CACHE / f"{name}.csv"
    if not path.exists():
        CACHE.mkdir(exist_ok=True)
        make_log(path, n, fs, names, fmt)
    return path


#: The repository this script belongs to: the epid timed is its own (``PYTHONPATH``), not
#: whichever one is installed (an editable install of another worktree, say).
ROOT = Path(__file__).resolve().parents[1]
_PATHS = [str(ROOT), os.environ.get("PYTHONPATH", "")]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in _PATHS if p)}


def timed(cmd: list[str], cwd: Path) -> tuple[float, str, float]:
    """(wall time, stdout, CPU time user + system) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=ENV)
    dt = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if r.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed: {r.stderr[-2000:]}")
    return dt, r.stdout, cpu


def _q(x: list[float]) -> str:
    """median (quartiles)"""
    if len(x) < 4:
        return f"{statistics.median(x):.2f} ({min(x):.2f}-{max(x):.2f})"
    q1, q2, q3 = statistics.quantiles(x, n=4)
    return f"{statistics.median(x):.2f} ({q1:.2f}-{q3:.2f})"


def bench_log(name: str, repeats: int, d: Path, naive: Path) -> dict:
    n, fs, names, fmt = LOGS[name]
    log = log_path(name)
    extra = [] if "t" in names else [f"{1 / fs:.17g}"]
    epid = [sys.executable, "-m", "epid", "fit-step", str(log), "--json"]
    if extra:
        epid += ["--sample-time", extra[0]]
    nv = [sys.executable, str(naive), str(log), *extra]
    timed(epid, d)  # warm the file cache
    timed(nv, d)
    te, tn, wall, cpu = [], [], [], []
    for i in range(repeats):
        pair = [("epid", epid), ("naive", nv)]
        if i % 2:
            pair.reverse()
        got = {who: timed(cmd, d) for who, cmd in pair}
        te.append(got["epid"][0])
        tn.append(got["naive"][0])
        wall.append(te[-1] / tn[-1])
        cpu.append(got["epid"][2] / got["naive"][2])
    import json

    r = json.loads(got["epid"][1])
    return dict(name=name, mb=log.stat().st_size / 1e6, te=te, tn=tn, wall=wall, cpu=cpu, r=r)


def route(size: float) -> str:
    """The parser epid takes for a plain log of ``size`` bytes (epid.logs.table)."""
    import epid.logs.table as tb

    if size < tb.PLAIN_BYTES:
        return "loadtxt"
    return "plain" if size < tb.BIG_BYTES else "pandas"


def main(repeats: int | None = None, names: list[str] | None = None) -> None:
    sys.path.insert(0, str(ROOT))
    import epid as package

    assert Path(package.__file__).parent == ROOT / "epid", package.__file__
    compileall.compile_dir(ROOT / "epid", quiet=1)  # as pip install does
    print(f"epid from {ROOT / 'epid'}", flush=True)
    names = names or list(LOGS)
    for name in names:
        log_path(name)  # written before any timing
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        naive = d / "naive.py"
        naive.write_text(NAIVE)
        load0 = os.getloadavg()
        rows = []
        for name in names:
            reps = repeats or (5 if LOGS[name][0] >= 10_000_000 else 7)
            rows.append(bench_log(name, reps, d, naive))
            x = rows[-1]
            print(f"{name:20s} {x['mb']:6.0f} MB {route(x['mb'] * 1e6):7s} {len(x['wall'])} pairs"
                  f"  epid {statistics.median(x['te']):6.2f} s  naive "
                  f"{statistics.median(x['tn']):6.2f} s  ratio wall {_q(x['wall'])}  CPU "
                  f"{_q(x['cpu'])}  load {os.getloadavg()[0]:.1f}  T_p {x['r']['T_p']:.4f} s"
                  f" K_p {x['r']['K_p'] * 1e-6:.4f} MPa/V", flush=True)  # fmt: skip
        load1 = os.getloadavg()
    print(f"paired ratios epid / naive: median (quartiles), target wall <= 0.5; load average "
          f"{load0[0]:.2f} before, {load1[0]:.2f} after ({os.cpu_count()} cores); truth "
          f"T_p {T} s, K_p {K * 1e-6} MPa/V")  # fmt: skip


if __name__ == "__main__":
    args = sys.argv[1:]
    reps = int(args.pop(0)) if args and args[0].isdigit() else None
    main(reps, args or None)
