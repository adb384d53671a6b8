"""Accuracy of ``epid breakaway`` and ``epid friction`` on simulated logs with known truth.

Run: ``python bench/breakaway_accuracy.py``. Prints, per load, ramp rate, noise and
direction, the worst F_s error (%) and u_co error (V) over seeds, and the onset delay;
then the Stribeck parameters recovered from the friction experiment against the truth.
"""

from __future__ import annotations

import warnings

import numpy as np

from epid.identify.breakaway import find_breakaways
from epid.identify.friction import friction_from_log
from epid.params import Project
from epid.sim.experiments import run_experiment
from epid.valve import Curve

P = Project()
TR = P.transducer


def _p(c: dict, k: str) -> np.ndarray:
    return TR.gain * c[k] + TR.offset


def main() -> None:
    print("breakaway: worst over seeds 0..4 (F_s error %, u_co error V, onset delay ms)")
    print("load     rate V/s noise dir   F_s %  u_co V  delay")
    for loaded in (False, True):
        for rate in (0.02, 0.05, 0.1, 0.2, 0.5):
            for noise in (True, False):
                worst: dict[int, list[float]] = {1: [0, 0, 0], -1: [0, 0, 0]}
                for seed in range(5 if noise else 1):
                    sim = run_experiment(
                        "ramp", P, loaded=loaded, seed=seed, noise=noise, rate=rate
                    )
                    c = sim.columns
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        res = find_breakaways(
                            c["t [s]"], c["u_A [V]"], c["u_B [V]"], _p(c, "up_A [V]"),
                            _p(c, "up_B [V]"), c["x [m]"], A=P.plant.A,
                            curve=Curve.from_valve(P.valve), T_p=P.pressure.T_p,
                            quantum=1 / (P.plant.K_AD * P.plant.K_m), stroke=P.plant.stroke,
                        )  # fmt: skip
                    for e, tr in zip(res.events, sim.truth["events"], strict=True):
                        w = worst[e.direction]
                        w[0] = max(w[0], abs(e.F_s / tr["F_s"] - 1) * 100)
                        w[1] = max(w[1], abs(e.u_co - tr["u_co"]))
                        w[2] = max(w[2], (e.t_break - tr["t_break"]) * 1e3)
                for d, (f, u, dl) in worst.items():
                    name = "loaded" if loaded else "unloaded"
                    print(
                        f"{name:8} {rate:8.2f} {str(noise):>5} {d:+3d} {f:7.2f} {u:7.4f} {dl:6.0f}"
                    )
    print()
    print("friction: Stribeck parameters (recovered / truth)")
    for loaded in (False, True):
        sim = run_experiment("friction", P, loaded=loaded, seed=6)
        c = sim.columns
        fit = friction_from_log(
            c["t [s]"], c["x [m]"], c["F [N]"], _p(c, "up_A [V]"), _p(c, "up_B [V]"), A=P.plant.A
        )
        parts = []
        for k in ("F_c", "F_s", "v_s", "delta", "k_f"):
            val, tru = getattr(fit, k), sim.truth[k]
            parts.append(f"{k} {val:.4g}/{tru:.4g} ({(val / tru - 1) * 100:+.2f} %)")
        print(("loaded   " if loaded else "unloaded ") + ", ".join(parts))


if __name__ == "__main__":
    main()
