"""Monte-Carlo spread of the fit-step estimates against the Cramer-Rao bound (white noise).

For white Gaussian noise of known sigma the Fisher information of theta = (y0, K, T, theta)
is F = J^T J / sigma^2, with J the model's Jacobian at the truth (computed here by
central differences of :func:`epid.identify.step.step_model`); the CRB of a parameter is
sqrt(F^-1_ii). An efficient estimator has std / CRB -> 1 (target <= 1.2).

Cases: the test staircase 1.5-2.5-3.0-2.0-1.5 V (2 s per level) with T_p = 0.15 s,
K_p = 0.22 MPa/V, white noise 5 kPa rms, at 100 Hz (theta = 0.0234 s, off the sample grid)
and at 1 kHz (theta = 0.02 s).

Run: python bench/bench_fit_step_crb.py [runs]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from epid.identify.step import fit_step, step_model

T, K, Y0, SIGMA = 0.15, 0.22e6, 0.08e6, 5e3


def staircase(fs: float) -> tuple[np.ndarray, np.ndarray]:
    levels, hold, t0 = (1.5, 2.5, 3.0, 2.0, 1.5), 2.0, 0.5
    t = np.arange(int(round((t0 + hold * (len(levels) - 1)) * fs))) / fs
    u = np.full(t.size, levels[0])
    for j, v in enumerate(levels[1:]):
        u[t >= t0 + j * hold - 1e-12] = v
    return t, u


def crb(t, u, th) -> np.ndarray:
    p0 = np.array([Y0, K, T, th])
    cols = []
    for i in range(4):
        d = np.zeros(4)
        d[i] = 1e-6 * max(abs(p0[i]), 1e-3)
        yp = step_model(t, u, p0[2] + d[2], p0[1] + d[1], p0[3] + d[3], p0[0] + d[0])
        ym = step_model(t, u, p0[2] - d[2], p0[1] - d[1], p0[3] - d[3], p0[0] - d[0])
        cols.append((yp - ym) / (2 * d[i]))
    J = np.column_stack(cols)
    F = J.T @ J / SIGMA**2
    return np.sqrt(np.diag(np.linalg.inv(F)))


def main(runs: int = 200) -> None:
    for fs, th in ((100.0, 0.0234), (1000.0, 0.02)):
        t, u = staircase(fs)
        y = step_model(t, u, T, K, th, Y0)
        bound = crb(t, u, th)
        rng = np.random.default_rng(1)
        est = []
        t0 = time.perf_counter()
        for _ in range(runs):
            r = fit_step(t, u, y + SIGMA * rng.standard_normal(t.size), per_step=False)
            est.append((r.initial_level, r.K_p, r.T_p, r.dead_time))
        dt = (time.perf_counter() - t0) / runs
        est = np.array(est)
        std = est.std(axis=0, ddof=1)
        bias = est.mean(axis=0) - np.array([Y0, K, T, th])
        print(
            f"{fs:g} Hz, {t.size} samples, {runs} runs, white {SIGMA / 1e3:g} kPa "
            f"({dt * 1e3:.0f} ms/fit)"
        )
        for i, (name, unit, sc) in enumerate(
            (("y0", "kPa", 1e-3), ("K_p", "MPa/V", 1e-6), ("T_p", "ms", 1e3), ("theta", "ms", 1e3))
        ):
            print(
                f"  {name:6s} std {std[i] * sc:9.4g} {unit:5s}  CRB {bound[i] * sc:9.4g}  "
                f"std/CRB {std[i] / bound[i]:5.2f}  bias/CRB {bias[i] / bound[i]:+5.2f}"
            )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
