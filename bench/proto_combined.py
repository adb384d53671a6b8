"""Scratch: the combined law (damping-optimum I-PD drives the move, the adaptive law's
jumps finish it) as a Python prototype, registered at run time, on the rig family.

Run: python bench/proto_combined.py --seeds 0-19 [--over k=v,...] [--laws adaptive,combined]
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from epid.laws import registry
from epid.laws.adaptive import (
    PH_BRK,
    AdaptiveController,
    AdaptiveParams,
)

f32 = np.float32
PH_MOVE = 4
PH_MBRK = 5


GAIN_CACHE = Path("/work/rigcache-combined19/gains.json")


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


@dataclass(frozen=True)
class CombinedParams(AdaptiveParams):
    K_R: float = 1.0
    T_1: float = 1.0
    T_D: float = 0.1
    N_d: float = 10.0
    K_p: float = 1e5
    d_move: float = 20e-3  # m: moves longer than this start with the I-PD
    d_hand: float = 4e-3  # m: the I-PD hands over at rest within this
    n_hand: int = 3  # samples at rest
    ff_c: float = 0.0  # fraction of F_c added in the I-PD's direction
    mv_safety: float = 2.0  # the brake guard's safety in MOVE (0: off)
    mv_allow: float = 0.0  # m
    D3: float = 0.0  # 0: the robust search (PM 45, GM 6 dB)
    D4: float = 0.0
    pre_u: float = 1.0  # the I-PD starts at this fraction of F_pre
    n_min_mv: int = 0
    law: str = "combined"

    @classmethod
    def from_project(cls, project, loaded, prior=None, **overrides):
        D3 = overrides.get("D3", 0.0)
        D4 = overrides.get("D4", 0.0)
        K_R, T_1, T_D = ipd_gains(project, loaded, D3, D4)
        gains = dict(K_R=K_R, T_1=T_1, T_D=T_D, K_p=project.pressure.K_p)
        gains.update(overrides)
        return super().from_project(project, loaded, prior=prior, **gains)

    def float32_constants(self):
        k = super().float32_constants()
        T = self.T
        Tf = self.T_D / self.N_d
        k["K_R"] = f32(self.K_R)
        k["c_i"] = f32(self.K_R * T / self.T_1)
        k["a_d"] = f32(Tf / (Tf + T))
        k["c_d"] = f32(self.K_R * self.T_D / (Tf + T))
        k["inv_K_AD"] = f32(1.0 / self.K_AD)
        k["K_m"] = f32(self.K_m)
        k["F_u"] = f32(self.A * self.K_p)  # N/V: Eq. 11's static force of a volt
        k["u_span"] = f32(self.F_max / (self.A * self.K_p))
        k["d_move"] = f32(self.d_move)
        k["d_hand"] = f32(self.d_hand)
        k["ff_c"] = f32(self.ff_c * self.F_c)
        k["mv_safety"] = f32(self.mv_safety)
        k["mv_allow"] = f32(self.mv_allow)
        k["u_pre"] = f32(
            self.pre_u * max(self.F_pre - self.ff_c * self.F_c, 0.0) / (self.A * self.K_p)
        )
        return k


class CombinedController(AdaptiveController):
    def _reset(self, adc):
        super()._reset(adc)
        self.I = f32(0.0)
        self.Dd = f32(0.0)
        self.y_prev = f32(0.0)
        self.moved = 0

    def _decide(self, adc, x, r):
        k = self.k
        rest = self._rest()
        e = r - rest * k["count"]
        if abs(e) > k["d_move"] and not self.moved:
            y = f32(adc) * k["inv_K_AD"]
            self.phase = PH_MOVE
            self.k_ph = 0
            self.dir = 1 if e > f32(0.0) else -1
            self.I = k["K_R"] * y + f32(self.dir) * k["u_pre"]  # starts at the preload
            self.rest0 = rest
            self.r_move = r
            self.Dd = f32(0.0)
            self.y_prev = y
            return self._move(adc, x, r)
        return super()._decide(adc, x, r)

    def _move(self, adc, x, r):
        k = self.k
        if self.k_ph < 255:
            self.k_ph += 1
        if self.still >= self.params.n_hand and (
            abs(r - x) <= k["d_hand"]
            or abs(f32(adc) - self.rest0) >= f32(2.0)
            and self.k_ph > self.params.n_min_mv
        ):
            self.phase = PH_BRK  # rest: decide now (no learning)
            self.nulls = 0
            self.moved = 1
            return AdaptiveController._decide(self, adc, x, r)
        s = f32(self.dir)
        dist = s * (r - x)
        v = s * self.vf
        brk = dist < -k["mv_allow"] or r != self.r_move
        if not brk and k["mv_safety"] > f32(0.0) and v > k["v_min"]:
            brk = (
                k["mv_safety"] * self._stop_distance(v, s * self._F_pred()) >= dist + k["mv_allow"]
            )
        if brk:
            self.phase = PH_MBRK
            self.k_ph = 0
            return self._force(-s * k["F_b"], True)
        y = f32(adc) * k["inv_K_AD"]
        e = r * k["K_m"] - y
        Dd = k["a_d"] * self.Dd - k["c_d"] * (y - self.y_prev)
        Ic = self.I + k["c_i"] * e
        u = (Ic - k["K_R"] * y) + Dd
        span = k["u_span"]
        if u > span and e > f32(0.0):
            Ic = max(self.I, Ic - (u - span))
            u = (Ic - k["K_R"] * y) + Dd
        elif u < -span and e < f32(0.0):
            Ic = min(self.I, Ic - (u + span))
            u = (Ic - k["K_R"] * y) + Dd
        self.I, self.Dd, self.y_prev = Ic, Dd, y
        F = u * k["F_u"]
        if F > f32(0.0):
            F = F + k["ff_c"]
        elif F < f32(0.0):
            F = F - k["ff_c"]
        if F > k["F_max"]:
            F = k["F_max"]
        elif F < -k["F_max"]:
            F = -k["F_max"]
        return self._force(F, False)

    def _phases(self, adc, r):
        if self.phase == PH_MBRK:
            x = self._bookkeeping(adc, r)
            self.k_ph = min(self.k_ph + 1, 255)
            if self.still >= self.params.n_rest and self.k_ph >= 3:
                self.nulls = 0
                self.moved = 1
                return self._decide(adc, x, r)
            return self._force(f32(-self.dir) * self.k["F_b"], True)
        if self.phase != PH_MOVE:
            if r != self.ref_last:
                self.moved = 0
            return super()._phases(adc, r)
        x = self._bookkeeping(adc, r)
        return self._move(adc, x, r)

    def _bookkeeping(self, adc, r):
        k = self.k
        x = f32(adc) * k["count"]
        if r != self.ref_last:
            self.moved = 0
            self.ref_last = r
            self.n_ref = 0
            self.nulls = 0
        if self.n_ref < 65535:
            self.n_ref += 1
        xp = f32(self.x_prev) * k["count"]
        if adc != self.x_prev:
            A, L, V0, p0 = k["A"], k["L"], k["V_dead"], k["p_0"]
            va, vb = self.va
            va.p = (va.p + p0) * ((V0 + A * xp) / (V0 + A * x)) - p0
            vb.p = (vb.p + p0) * ((V0 + A * (L - xp)) / (V0 + A * (L - x))) - p0
        self.vf = k["a_v"] * self.vf + k["b_v"] * ((x - xp) * k["inv_T"])
        self.x_prev = adc
        if abs(adc - self.anchor) <= 1:
            if self.still < 255:
                self.still += 1
            if self.rest_n < 16:
                self.rest_sum += adc
                self.rest_n += 1
        else:
            self.anchor = adc
            self.still = 0
            self.rest_sum = adc
            self.rest_n = 1
        return x


def phase_of(c):
    return {0: "HOLD", 1: "PRE", 2: "SUS", 3: "BRK", 4: "MOVE", 5: "MBRK"}[c.phase]


def register(name="combined"):
    base = registry.LAWS["adaptive"]
    registry.LAWS[name] = replace(
        base,
        name=name,
        params="proto_combined:CombinedParams",
        controller="proto_combined:CombinedController",
        phase_of="proto_combined:phase_of",
        gains=True,
    )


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
    sys.path.insert(0, str(Path(__file__).parent))
    register()
    from epid.rigeval import evaluate
    from epid.rigloop import LawSpec

    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-19")
    ap.add_argument("--laws", default="combined")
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
        if law == "combined" and a.over:
            for i, o in enumerate(a.over):
                ov = parse_over(o)
                specs.append(LawSpec(law, tuple(sorted(ov.items())), label=f"{law}[{o}]"))
        else:
            specs.append(LawSpec(law))
    loads = [x == "loaded" for x in a.loads.split(",")]
    t0 = time.perf_counter()
    res = evaluate(
        seeds, specs, loads, cache=Path("/work/rigcache-combined19"), jobs=a.jobs, backend=a.backend
    )
    from epid.rigstats import ROW_HEADER

    print(ROW_HEADER)
    for s in res.summaries():
        print(s.row())
    for s in res.summaries():
        print(
            f"  worst {s.law} {s.load}: "
            + "; ".join(
                f"{w.seed}:{100 * w.within_1mm:.0f}%/{1e3 * w.worst:.1f}mm" for w in s.worst
            )
        )
    print(f"wall {time.perf_counter() - t0:.0f} s")
    if a.dump:
        with open(a.dump, "wb") as fh:
            pickle.dump([r for r in res.records], fh)


if __name__ == "__main__":
    main()
