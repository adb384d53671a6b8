"""Big logs: ``hysteresis``, ``friction`` and ``breakaway`` on 5,000,000-row logs against
``fit-step`` on one (issue 14, point 10: each within 5 times fit-step's time and memory).

Each command runs as a user runs it, ``epid CMD LOG --json`` in a process of its own; the
figures are that process's wall time and peak resident memory (``os.wait4``'s rusage,
ru_maxrss), interpreter start-up and CSV reading included.

The logs (written once into a temporary folder, CSV with a header, about 5M rows each):

- step: 10 kHz, 500 s, command steps every 50 s between 1.5 and 3.0 V, pressure through
  the first-order lag with a 20 ms dead time and the valve play, as transducer volts
  (Eq. 9) with 3 kPa noise (bench_fit_step_speed.py's log, five times longer);
- sweep: 1 kHz, 0 -> 5 -> 0 V in 0.01 V increments held 2.5 s each (2,001 levels), the
  pressure following each increment with the 0.15 s lag towards the valve's static curve,
  3 kPa noise;
- friction: 10 kHz, 500 s of constant-speed moves (5-300 mm/s, both ways) by an external
  drive through a load cell, valves vented; x quantised to 0.244 mm;
- ramp: the simulator's ramp experiment at a tenth of the usual rate (0.005 V/s, so the log
  is ten times longer, about 440 s), its 100 Hz samples interpolated to the rows asked for
  (about 11 kHz), x re-quantised to one count and noise added as the 100 Hz log has it.

Run: ``python bench/bench_big_logs.py [rows]`` (default 5,000,000).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GAIN, OFFSET = 0.248e6, -0.273e6  # Eq. 9
RNG = np.random.default_rng(0)


def _write(path: Path, cols: dict[str, np.ndarray], fmt: dict[str, str]) -> None:
    import pandas as pd

    df = pd.DataFrame(cols)
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        # column formats by hand: pandas' float_format is one for all
        for start in range(0, len(df), 500_000):
            block = df.iloc[start : start + 500_000]
            text = np.column_stack([block[c].to_numpy() for c in cols])
            np.savetxt(f, text, fmt=[fmt[c] for c in cols], delimiter=",")


def make_step(path: Path, n: int) -> None:
    from epid.identify.step import step_model

    fs = 1e4
    t = np.arange(n) / fs
    levels = [1.5, 2.5, 3.0, 2.0, 2.8, 1.6, 2.4, 2.9, 1.8, 2.6]
    span = t[-1] / len(levels)
    u = np.asarray(levels)[np.minimum((t / span).astype(int), len(levels) - 1)]
    p = step_model(t, u, 0.15, 0.22e6, 0.02, 0.08e6, 0.2)
    p += 3e3 * RNG.standard_normal(n)
    _write(path, {"t [s]": t, "u [V]": u, "u_p [V]": (p - OFFSET) / GAIN},
           {"t [s]": "%.5f", "u [V]": "%.3f", "u_p [V]": "%.6f"})  # fmt: skip


def make_sweep(path: Path, n: int) -> None:
    from epid.params import Project
    from epid.valve import Curve

    curve = Curve.from_valve(Project().valve)
    up = np.round(np.arange(0, 501) * 0.01, 2)
    levels = np.concatenate([up, up[-2::-1]])
    per = max(1, n // len(levels))
    fs = per / 2.5  # each level held 2.5 s
    static = curve.static(levels)
    k = np.arange(per * len(levels))
    i = k // per
    tau = (k % per) / fs
    prev = np.concatenate([[0.0], static[:-1]])
    p = static[i] + (prev[i] - static[i]) * np.exp(-tau / 0.15)
    p += 3e3 * RNG.standard_normal(len(k))
    _write(path, {"t [s]": k / fs, "u [V]": levels[i], "up [V]": (p - OFFSET) / GAIN},
           {"t [s]": "%.4f", "u [V]": "%.2f", "up [V]": "%.6f"})  # fmt: skip


def make_friction(path: Path, n: int) -> None:
    from epid.identify.friction import stribeck

    fs = 1e4
    dt = 1.0 / fs
    speeds = [0.005, 0.01, 0.02, 0.04, 0.08, 0.15, 0.3]
    v_parts = []
    while sum(len(p) for p in v_parts) < n:
        for s in speeds:
            dist = min(max(s * 4.0, 0.03), 0.3)
            for sgn in (1.0, -1.0):
                ramp = np.linspace(0.0, sgn * s, max(2, int(s / 1.0 * fs)))
                hold = np.full(int(dist / s * fs), sgn * s)
                v_parts += [np.zeros(int(0.5 * fs)), ramp, hold, ramp[::-1]]
    v = np.concatenate(v_parts)[:n]
    x = 0.1 + np.cumsum(v) * dt
    a = np.gradient(v, dt)
    F = 0.91 * a + stribeck(v, 24.5, 35.0, 0.02, 2.0, 65.0) + 0.2 * RNG.standard_normal(n)
    q = 1.0 / (20.0 * 204.8)
    xq = np.floor(x / q + 0.5) * q
    up0 = (0.0 - OFFSET) / GAIN + 1e-3 * RNG.standard_normal(n)
    up1 = (0.0 - OFFSET) / GAIN + 1e-3 * RNG.standard_normal(n)
    _write(path, {"t [s]": np.arange(n) * dt, "x [m]": xq, "F [N]": F, "up_A [V]": up0,
                  "up_B [V]": up1},
           {"t [s]": "%.5f", "x [m]": "%.7f", "F [N]": "%.3f", "up_A [V]": "%.5f",
            "up_B [V]": "%.5f"})  # fmt: skip


def make_ramp(path: Path, n: int) -> None:
    from epid.params import Project
    from epid.sim.experiments import run_experiment

    # the usual ramp (0.05 V/s) lasts about 44 s; slower (down to the simulator's lowest
    # rate, 0.005 V/s) so that it fills n rows at about 10 kHz
    rate = max(0.005, min(0.05, 0.05 * 44.0 / (n / 1e4)))
    sim = run_experiment("ramp", Project(), seed=4, rate=rate)
    c = sim.columns
    t100 = c["t [s]"]
    t = np.linspace(0.0, float(t100[-1]), n)
    m = n
    cols = {"t [s]": t}
    for k in ("u_A [V]", "u_B [V]"):
        cols[k] = np.interp(t, t100, c[k])
    for k in ("up_A [V]", "up_B [V]"):
        cols[k] = np.interp(t, t100, c[k]) + 1e-3 * RNG.standard_normal(m)
    q = 1.0 / (20.0 * 204.8)
    x = np.interp(t, t100, c["x [m]"]) + 5e-5 * RNG.standard_normal(m)
    cols["x [m]"] = np.floor(x / q + 0.5) * q
    fmt = {k: "%.6f" for k in cols}
    fmt["t [s]"], fmt["x [m]"] = "%.5f", "%.7f"
    _write(path, cols, fmt)


def run(args: list[str]) -> tuple[float, float, int]:
    """(wall s, peak RSS MB, exit code) of ``python -m epid ARGS`` in its own process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "epid", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)  # fmt: skip
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        print(f"  {' '.join(args[:2])}: exit {code}: {err.strip().splitlines()[-1:]}")
    return wall, usage.ru_maxrss / 1024.0, code


def main(n: int = 5_000_000) -> None:
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        logs = {}
        for name, make in (("step", make_step), ("sweep", make_sweep),
                           ("friction", make_friction), ("ramp", make_ramp)):  # fmt: skip
            path = folder / f"{name}.csv"
            t0 = time.perf_counter()
            make(path, n)
            rows = sum(1 for _ in open(path)) - 1
            logs[name] = path
            print(f"{name}.csv: {rows:,} rows, {path.stat().st_size / 1e6:.0f} MB "
                  f"(written in {time.perf_counter() - t0:.0f} s)")  # fmt: skip
        cmds = {
            "fit-step": ["fit-step", str(logs["step"])],
            "hysteresis": ["hysteresis", str(logs["sweep"])],
            "friction": ["friction", str(logs["friction"])],
            "breakaway": ["breakaway", str(logs["ramp"])],
        }
        res = {name: run([*args, "--json"]) for name, args in cmds.items()}
    base_t, base_m, _ = res["fit-step"]
    print()
    print(f"{'command':12} {'wall s':>8} {'peak MB':>9} {'x fit-step time':>16} "
          f"{'x fit-step memory':>18}")  # fmt: skip
    for name, (wall, mem, code) in res.items():
        flag = "" if code == 0 else f"  (exit {code})"
        print(f"{name:12} {wall:8.1f} {mem:9.0f} {wall / base_t:16.2f} {mem / base_m:18.2f}"
              f"{flag}")  # fmt: skip
    worst = max(max(w / base_t, m / base_m) for w, m, _ in res.values())
    print(
        f"target: within 5 x fit-step's time and memory; worst ratio {worst:.2f}"
        f" ({'met' if worst <= 5.0 and all(c == 0 for *_, c in res.values()) else 'NOT met'})"
    )


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 5_000_000)
