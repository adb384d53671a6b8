"""The combined law (epid/laws/adaptive/combined.py) on the rig family, with the gains of a
dead-time-robust damping optimum (a stand-in for tune19's `epid tune` default design).

Each identified rig project gets [controller.unloaded|loaded] from :func:`robust_gains`:
the damping optimum with D2 = 0.37, D3 = D4 = 0.5 s, the largest s (bisection) whose loop
with the identified dead time, the sample hold and the discrete law has a phase margin of
45 deg and a gain margin of 6 dB (:func:`fast_margins`, the frequency response; about 4 deg
more pessimistic than epid.tuning.margins' sampled loop on the paper's project; tune19's
epid.tuning.robust is the same family with the exact margins and is what the chain's
`epid tune` saves now). --paper-gains keeps the chain's own `epid tune` gains (the
validation table of README, "Controller laws", is bench_rigs.py with those).

Run: python bench/proto_combined.py --seeds 0-19 [--laws adaptive,combined] [--over k=v,...]
[--backend c|python] [--dump FILE]
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


def fast_margins(plant, g, T, theta, N=10.0):
    """(PM [deg], GM [1]) of the I-PD loop, continuous with the dead time and half a sample
    for the ZOH (a quick stand-in for epid.margins' sampled loop)."""
    K_R, T_1, T_D = g
    w = np.logspace(-1, math.log10(math.pi / T), 4000)
    s = 1j * w
    zi = np.exp(-s * T)  # z^-1
    Tf = T_D / N
    c_i, a_d, c_d = K_R * T / T_1, Tf / (Tf + T), K_R * T_D / (Tf + T)
    C = c_i / (1 - zi) + K_R + c_d * (1 - zi) / (1 - a_d * zi)
    G = plant.K_m * plant.b0 / (s * (1 + plant.a1 * s + plant.a2 * s * s))
    L = C * G * (1 - zi) / (s * T) * np.exp(-s * theta)
    mag = np.abs(L)
    ph = np.degrees(np.unwrap(np.angle(L)))
    ph -= 360.0 * np.round((ph[0] + 180.0) / 360.0)  # a double integrator: -180 at w -> 0
    i = np.nonzero((mag[:-1] >= 1) & (mag[1:] < 1))[0]
    if len(i) == 0:
        return -180.0, 0.0
    pm = 180 + ph[i[-1]]
    j = np.nonzero((ph[:-1] > -180) & (ph[1:] <= -180))[0]
    j = j[j >= i[-1]]
    gm = math.inf if len(j) == 0 else 1 / mag[j[0]]
    return pm, gm


def robust_gains(project: Any, loaded: bool, pm_min: float = 45.0, gm_min_db: float = 6.0):
    """The fastest damping-optimum I-PD (D2 = 0.37, D3 = D4 = 0.5 s) whose loop with the
    dead time has PM >= pm_min and GM >= gm_min_db: bisection on s (stand-in for tune19)."""
    from epid.tuning import damping_optimum_gains, plant_from_project

    plant = plant_from_project(project, loaded)
    T, th = project.plant.T, project.pressure.theta

    def ok(s):
        try:
            g = damping_optimum_gains(plant, 0.37, 0.5 * s, 0.5 * s)
        except Exception:
            return None
        pm, gm = fast_margins(plant, g, T, th)
        return g if pm >= pm_min and gm >= 10 ** (gm_min_db / 20) else None

    if ok(1.0):
        return ok(1.0)
    lo, hi = 0.15, 1.0
    g_lo = ok(lo)
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        g = ok(mid)
        if g:
            lo, g_lo = mid, g
        else:
            hi = mid
    return g_lo


def ipd_gains(project: Any, loaded: bool, D3: float = 0.3, D4: float = 0.35):
    """THE one call site of the gains (to become tune19's robust design / [controller])."""
    if D3 > 0:
        from epid.tuning import damping_optimum_gains, plant_from_project

        return damping_optimum_gains(plant_from_project(project, loaded), 0.37, D3, D4)
    return robust_gains(project, loaded)


def with_robust_gains(project: Any) -> Any:
    """The project with [controller.unloaded|loaded] replaced by the stand-in robust design
    (what tune19's `epid tune --save` will write), for the bench before it lands."""
    import dataclasses

    out = project
    for loaded, attr in ((False, "controller_unloaded"), (True, "controller_loaded")):
        K_R, T_1, T_D = robust_gains(project, loaded)
        c = dataclasses.replace(getattr(project, attr), K_R=K_R, T_1=T_1, T_D=T_D)
        out = dataclasses.replace(out, **{attr: c})
    return out


def patch_identify() -> None:
    """Every identified rig project carries the stand-in robust gains (epid.rigs.evaluate)."""
    import dataclasses

    import epid.rigs.evaluate as rigeval

    orig = rigeval.identify_rig

    def identify(rig, cache):
        i = orig(rig, cache)
        if i.ok:
            i = dataclasses.replace(i, project=with_robust_gains(i.project))
        return i

    rigeval.identify_rig = identify


def parse_over(text):
    out = {}
    if not text:
        return out
    for kv in text.split(","):
        k, v = kv.split("=")
        v = v.strip()
        try:
            out[k.strip()] = int(v)
        except ValueError:
            out[k.strip()] = float(v)
    return out


def main():
    paper = "--paper-gains" in sys.argv
    if paper:
        sys.argv.remove("--paper-gains")
    else:
        patch_identify()
    from epid.rigs.evaluate import evaluate
    from epid.rigs.loop import LawSpec

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--laws", default="adaptive,combined")
    ap.add_argument("--over", action="append", default=[])
    ap.add_argument("--loads", default="unloaded,loaded")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--backend", default="python")
    ap.add_argument("--dump", default="")
    a = ap.parse_args()
    lo, hi = a.seeds.split("-")
    seeds = list(range(int(lo), int(hi) + 1))
    specs = []
    for law in a.laws.split(","):
        if a.over:
            for o in a.over:
                ov = parse_over(o)
                specs.append(LawSpec(law, tuple(sorted(ov.items())), label=f"{law}[{o}]"))
        else:
            specs.append(LawSpec(law))
    loads = [x == "loaded" for x in a.loads.split(",")]
    t0 = time.perf_counter()
    res = evaluate(
        seeds, specs, loads, cache=Path("/work/rigcache-combined19"), jobs=a.jobs, backend=a.backend
    )
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_rigs import report

    print("\n".join(report(res, seeds, time.perf_counter() - t0)))
    print(
        "gains: "
        + ("the chain's `epid tune`" if paper else "the stand-in robust design (robust_gains)")
    )
    if a.dump:
        with open(a.dump, "wb") as fh:
            pickle.dump([r for r in res.records], fh)


if __name__ == "__main__":
    main()
