"""Measured chamber pressures in the combined law (issue 19, part 5): a prototype and its
measurement. Result: NEGATIVE. Reading p_A and p_B does not raise the share of moves that
end within one ADC count (0.244 mm); not even perfect pressures do. No export option was
built (docs/closed_loop.md, "Measured pressures").

What the rig's transducers give. ``epid.sim.plant.Drive.measure`` returns each chamber's
pressure through the transducer line of Eq. 9 (p = gain u_p + offset, the identified
project's ``[transducer]``), with the valve's chatter (3 kPa rms, band 25 Hz) and 1 mV of
white noise, quantised by the 12-bit ADC (4.88 mV, 1.21 kPa, 0.21 N of force A dp). The
force A (p_A - p_B) measured so has 0.76 N rms of noise per sample (design seeds 0-19).

The law already has a pressure sensor: its valve model (epid/laws/adaptive/law.py, step
2). ``--force-check`` compares, at the end of every jump's preload (the sample PRE hands
over to SUS), the model's force with the simulator's TRUE force: on design seeds 0-19,
both loads, 1744 jumps, true - model = -0.37 N mean, 0.40 N sd, p95 of |.| 1.14 N, while
the preload stays below the true breakaway force by 2.66 N (median; at least 1.67 N). The
model is better than one sample of the transducers and close to what averaging them over
a preload would give.

Modes (``--modes``; each a :class:`PressureController`, the combined law's reference
controller with its model corrected each sample, after the model's volume change):

- ``none``: the combined law (the default export): DAC for DAC what
  ``epid.rigs.loop.run_python`` runs, so its rows equal ``bench_rigs.py --laws combined``'s
  (the C backend is bit-identical to it);
- ``oracle``: the model's chamber pressures set to the TRUE ones every sample: perfect
  transducers, an upper bound of every use of measured pressures in this law (a closed
  preload, a force-corrected table);
- ``obs:L``: the measured pressures, a Luenberger correction p += L (p_meas - p) of each
  chamber's model pressure (L = 0.2: about 50 ms; L = 0.05: about 200 ms, the bias alone);
- ``truth``, ``truth_oracle``: the controller made from the rig's TRUE project (valve
  curve, T_p, dead time, friction, k_f; the chain's gains) instead of the identified one,
  without and with the oracle: perfect identification on top of perfect pressures;
- ``creep``, ``creep_oracle``: a force loop to breakaway for errors up to ``cd`` counts
  (default 8): deadbeat to the preload, then a ramp of ``rate`` F_s per second (0.3)
  until the piston has moved ``det`` counts (1), then the brake: "bring the force to just
  under F_s, then add a defined increment".

Results (Python backend, each rig identified from its own noisy logs by the chain,
``bench_rigs.py``'s moves and holds; n = 10 moves a rig and load; "true" is the settled
error of the TRUE position, the rest of the rig's figures are of the measured one)::

  DESIGN seeds 0-49 (500 moves a row), unloaded / loaded:
  mode          within 1 mm   within a count  quiet holds   200 mm settling  true in a count
  none           93.8 / 93.8   52.0 / 52.2     98.4 / 100.0  1.15 / 1.59 s    79.6 / 81.8
  oracle         92.0 / 92.0   52.2 / 50.8     98.4 / 99.4   1.16 / 1.59 s    79.8 / 78.4
  obs:0.2        93.6 / 94.0   54.4 / 50.6     98.0 / 99.4   1.16 / 1.59 s    80.0 / 78.4
  obs:0.05       94.0 / 93.6   51.2 / 54.0     98.4 / 100.0  1.16 / 1.59 s    80.4 / 78.2
  truth          93.0 / 93.6   53.4 / 53.4     98.4 / 99.8   1.16 / 1.59 s    78.6 / 80.0
  truth_oracle   93.2 / 94.2   56.0 / 55.4     98.0 / 99.6   1.17 / 1.59 s    78.4 / 79.0

  DESIGN seeds 0-9 (100 moves a row):
  none           89.0 / 98.0   51.0 / 46.0     99.0 / 100.0  1.06 / 1.55 s    77.0 / 81.0
  creep          42.0 / 63.0   35.0 / 37.0     73.0 / 87.0   1.27 / 1.62 s    51.0 / 61.0
  creep_oracle   46.0 / 63.0   30.0 / 27.0     80.0 / 85.0   1.17 / 1.62 s    52.0 / 54.0
  creep det=2, rate=0.15: 47.0 / 58.0, 34.0 / 29.0 (creep_oracle 46.0 / 59.0, 30.0 / 26.0)

  VALIDATION seeds 1000-1099 (1000 moves a row; run once, after the design runs above):
  none           92.2 / 94.9   50.5 / 54.4     98.4 / 99.9   1.21 / 1.54 s    76.2 / 80.0
  oracle         92.6 / 94.8   54.6 / 51.9     98.0 / 99.7   1.21 / 1.54 s    77.3 / 79.0
  obs:0.2        92.4 / 94.9   51.3 / 53.0     98.0 / 99.9   1.21 / 1.54 s    76.0 / 81.8
  obs:0.05       92.9 / 94.2   52.8 / 52.1     98.3 / 99.6   1.21 / 1.54 s    75.3 / 80.2

The ``none`` validation row is the README's combined-law row (C backend) exactly. Every
pressure variant stays within about 4 points of it, up in one load and down in the other,
inside the noise of 100 rigs (about 3 points); the issue's 70 % within a count is out of
reach of every variant, even of perfect identification with perfect pressures (56.0 /
55.4 % on the design seeds). The force loop to breakaway is worse. A ramp of 13 N/s on
design rig 2 (F_s 44.4 N, F_c 33.8 N, 0.78 kg, 17 ms delay, T_p 0.09 s) slips 1.4-5.5 mm
(mostly about 5 mm) once it breaks loose. The jump table's pulses are already reversing
when the piston breaks loose, and on that rig they move 6-7 counts (1.5-1.7 mm) at knob 2.

Why the pressures cannot help. (1) What limits a move's last count is not the force the
law knows. It is the smallest slip from rest: after breakaway the friction falls from F_s
to F_c while the valve's dead time and lag hold the force, and that is the same with any
force sensor. The jump tables of design rigs 2 and 3 have a cliff. Knob 1.75 moves 0-1
counts on both. Knob 2 moves 6-7 counts on rig 2 and 12-13 on rig 3. Loaded, rig 3's
knob 3.5 moves 0 counts and knob 4 moves 7-8. (2) A breakaway cannot
be seen in the pressures. A slip of one count changes the force through the chambers' air
spring by 0.09 N (2 A^2 (p + p_0) / V at mid-stroke). That is less than the transducer's
quantum of 0.21 N and 8 times below its chatter. (3) The misses are half sensor: of the
240 / 239 design moves (unloaded / loaded) that miss a count, 138 / 149 rest within a
count in TRUE position. The criterion is the largest measured |x - x_ref| over the hold's
last 0.5 s, and the position's noise (0.2 count rms) and rounding read a piston that rests
0.3-1 count off, with the target between counts, as more than a count. The law's HOLD band
(``e_in0`` 0.5 count on the rest's mean ADC) accepts such rests. The levers for within a
count are therefore position-side: the HOLD band against the dither, and the cliffs (the
knob between their ends). None is a pressure input. A first look at the band (design
seeds 0-49 only, not validated; ``--modes none --over e_in0=0.25``): 55.0 / 55.8 %
within a count (52.0 / 52.2 % at 0.5), 93.8 / 93.8 % within 1 mm, 98.0 / 100.0 % quiet.

Run: python bench/proto_pressure.py --seeds 0-49 [--modes none,oracle,obs:0.2,...]
[--loads unloaded,loaded] [--cache DIR] [--jobs 2] [--over k=v,...] [--dump FILE]
[--force-check]. Design seeds take ``--cache /work/rigcache-force19`` (the chain
identifies a rig in about 5 s); the validation seeds take ``--cache bench/.rigcache``.
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from epid.laws.adaptive.law import AdaptiveController  # noqa: E402
from epid.laws.adaptive.params import PH_MBRK, PH_PRE, PH_SUS  # noqa: E402

f32 = np.float32
PH_CRP = 9  # the creep's phase (the prototype's own; the law's are 0-5)
CREEP_KEYS = ("cd", "rate", "det", "top")  # --over keys of the creep, not of the law


class PressureController(AdaptiveController):
    """The combined law (the registry's "combined" parameters) with its valve model
    corrected by measured (or true) chamber pressures, and an optional creep phase.

    mode : "none" | "oracle" | "obs"   see the module docstring
    gain, offset : Pa/V, Pa            the transducer line of Eq. 9 (``[transducer]``)
    L : float                          the observer's gain per sample ("obs")
    creep : dict or None               d [counts], rate [F_s/s], det [counts], top [F_s]
    """

    def __init__(self, params, mode="none", gain=0.248e6, offset=-0.273e6, L=0.2,
                 creep=None):  # fmt: skip
        super().__init__(params)
        self.mode, self.gain, self.offset, self.L = mode, gain, offset, L
        self.creep = creep

    # ------------------------------------------------------------- measured pressures
    def _volume_factors(self, adc):
        """Each chamber's (p + p_0) factor of the volume change x_prev -> adc, as
        AdaptiveController._phases applies it (1 when the ADC did not change)."""
        if adc == self.x_prev:
            return (1.0, 1.0)
        k = self.k
        x = f32(adc) * k["count"]
        xp = f32(self.x_prev) * k["count"]
        A, L, V0 = k["A"], k["L"], k["V_dead"]
        return (float((V0 + A * xp) / (V0 + A * x)),
                float((V0 + A * (L - xp)) / (V0 + A * (L - x))))  # fmt: skip

    def step_p(self, adc, ref, up, p_true):
        """One sample with the transducers' voltages ``up`` (V) and, for the oracle, the
        true pressures ``p_true`` (Pa): the model corrected, then the law's step."""
        if self.mode != "none" and self.initialised and self.faults == 0:
            p0 = float(self.k["p_0"])
            fac = self._volume_factors(int(adc))
            for i, v in enumerate(self.va):
                pv = (float(v.p) + p0) * fac[i] - p0  # the model after the volume change
                if self.mode == "oracle":
                    pc = p_true[i]
                else:
                    pc = pv + self.L * (self.gain * up[i] + self.offset - pv)
                v.p = f32((pc + p0) / fac[i] - p0)  # _phases' volume change then gives pc
        return self.step(adc, ref)

    # ------------------------------------------------------------- the creep
    def _decide(self, adc, x, r):
        c = self.creep
        if c is not None:
            k = self.k
            e = r - self._rest() * k["count"]
            ae = abs(e)
            big = self.moved == 0 and ae > k["d_move"]
            if not big and self._e_in() * k["count"] < ae <= f32(c["d"]) * k["count"]:
                self.dir = 1 if e > f32(0.0) else -1
                self.rest0 = self._rest()
                self.phase = PH_CRP
                self.k_ph = 0
                return self._jump(adc, x, r)
        return super()._decide(adc, x, r)

    def _jump(self, adc, x, r):
        if self.phase != PH_CRP:
            return super()._jump(adc, x, r)
        k, c = self.k, self.creep
        s = f32(self.dir)
        if self.k_ph < 255:
            self.k_ph += 1
        F = k["F_pre"] + f32(c["rate"] * self.params.F_s * self.params.T) * f32(self.k_ph)
        if s * (f32(adc) - self.rest0) >= f32(c["det"]) or F > f32(c["top"] * self.params.F_s):
            self.phase = PH_MBRK  # brake; at rest the law decides again (nothing learned)
            self.k_ph = 0
            return self._force(-s * k["F_b"], True)
        return self._force(s * F, True)


def _controller(r, ident, loaded, mode, over):
    """(controller, label) for a mode of the module docstring on rig ``r``."""
    from epid.laws.registry import get

    truth = r.project()
    project = ident.project
    if mode.startswith("truth"):  # perfect identification: the truths, the chain's gains
        project = dataclasses.replace(
            project, plant=dataclasses.replace(project.plant, k_f=truth.plant.k_f),
            pressure=truth.pressure, valve=truth.valve,
            friction_unloaded=truth.friction_unloaded, friction_loaded=truth.friction_loaded,
        )  # fmt: skip
        mode = mode.partition("_")[2] or "none"
    law_over = {k: v for k, v in over.items() if k not in ("L", *CREEP_KEYS)}
    p = get("combined").make_params(project, loaded, **law_over)
    creep = None
    if mode.startswith("creep"):
        creep = dict(d=over.get("cd", 8.0), rate=over.get("rate", 0.3),
                     det=over.get("det", 1.0), top=over.get("top", 1.15))  # fmt: skip
        mode = mode.partition("_")[2] or "none"
    name, _, L = mode.partition(":")
    tr = ident.project.transducer
    return PressureController(p, name, tr.gain, tr.offset, float(L or over.get("L", 0.2)),
                              creep)  # fmt: skip


def run(seed, loaded, mode, cache, over, force_check=False):
    """The rig's closed loop with one mode: [(MoveRecord, true settled error [m])], or
    with ``force_check`` the (true - model force [N] at each preload's end toward the
    target, transducer force - true force [N] each sample, true F_s - F_pre [N])."""
    from epid.rigs.family import rig
    from epid.rigs.identify import identify_rig
    from epid.rigs.loop import experiment, moves_of
    from epid.sim.closedloop import Trajectory
    from epid.sim.plant import Drive

    r = rig(seed)
    ident = identify_rig(r, cache)
    if not ident.ok:
        return []
    truth = r.project()
    exp, cfg = experiment(r, loaded)
    ref = exp.reference(truth)
    c = _controller(r, ident, loaded, mode, over)
    d = Drive(truth, loaded=loaded, config=cfg, x0=exp.x0)
    n = len(ref)
    cols = {k: np.zeros(n) for k in ("t", "x", "x_true", "dac_a", "dac_b")}
    scale = 1.0 / (truth.plant.K_m * truth.plant.K_AD)
    A, gain = truth.plant.A, ident.project.transducer.gain
    pre, noise = [], []
    for k in range(n):
        adc, ua, ub = d.measure()
        if k == 0:
            c.init(adc)
        ph = c.phase
        a, b, _f = c.step_p(adc, float(ref[k]), (ua, ub), (d.p_A, d.p_B))
        if force_check:
            F_true = A * (d.p_A - d.p_B)
            noise.append(A * gain * (ua - ub) - F_true)
            if ph == PH_PRE and c.phase == PH_SUS:
                pre.append((F_true - float(c.F_hat())) * c.dir)
        cols["t"][k] = d.t
        cols["x"][k] = adc * scale
        cols["x_true"][k] = d.x
        cols["dac_a"][k], cols["dac_b"][k] = a, b
        d.advance(a, b)
    if force_check:
        return pre, noise, truth.friction(loaded).F_s - c.params.F_pre
    z = np.zeros(n)
    traj = Trajectory(x_ref=np.asarray(ref, float), u_a=z, u_b=z, u_c=z, up_a=z, up_b=z,
                      faults=z, **cols)  # fmt: skip
    seen = moves_of(r, mode, loaded, traj)
    true = moves_of(r, mode, loaded, dataclasses.replace(traj, x=cols["x_true"]))
    return [(m, t.settled_error) for m, t in zip(seen, true, strict=True)]


def _task(args):
    return run(*args)


def _pool_map(tasks, jobs):
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(jobs) as pool:
            return pool.map(_task, tasks, chunksize=1)
    return [_task(t) for t in tasks]


def main():
    from epid.rigs.stats import COUNT, ROW_HEADER, summarise

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--modes", default="none,oracle,obs:0.2")
    ap.add_argument("--loads", default="unloaded,loaded")
    ap.add_argument("--cache", default="/work/rigcache-force19")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--over", default="", help="k=v,...: the law's fields, L, cd, rate, det, top")
    ap.add_argument("--dump", default="", help="pickle the (record, true error) pairs here")
    ap.add_argument("--force-check", action="store_true",
                    help="the model's force at each preload against the true force")  # fmt: skip
    a = ap.parse_args()
    lo, _, hi = a.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    over = {}
    for kv in filter(None, a.over.split(",")):
        key, val = kv.split("=")
        over[key.strip()] = float(val)
    loads = [x.strip() == "loaded" for x in a.loads.split(",")]
    modes = a.modes.split(",")
    t0 = time.perf_counter()
    if a.force_check:
        tasks = [(s, ld, "none", Path(a.cache), over, True) for s in seeds for ld in loads]
        out = [o for o in _pool_map(tasks, a.jobs) if o]
        pre = np.concatenate([o[0] for o in out])
        noise = np.concatenate([o[1] for o in out])
        gaps = [o[2] for o in out]
        print(f"seeds {a.seeds}: {len(pre)} preloads; true - model force at the preload's "
              f"end {pre.mean():+.2f} N mean, {pre.std():.2f} N sd, p95 of |.| "
              f"{np.percentile(np.abs(pre), 95):.2f} N; transducer force noise "
              f"{noise.std():.2f} N rms; true F_s - F_pre {np.median(gaps):.2f} N median, "
              f"{min(gaps):.2f} N least")  # fmt: skip
        return
    tasks = [(s, ld, m, Path(a.cache), over) for s in seeds for ld in loads for m in modes]
    out = _pool_map(tasks, a.jobs)
    pairs = [p for rs in out for p in rs]
    recs = [r for r, _ in pairs]
    print(f"seeds {a.seeds}, over {over or '-'}, {time.perf_counter() - t0:.0f} s")
    head, sep = ROW_HEADER.split("\n")
    print(head + " true position within a count [%] |")
    print(sep + "---|")
    for m in modes:
        for ld in loads:
            mine = [e for r, e in pairs if r.law == m and r.loaded == ld]
            tc = 100 * np.mean(np.abs(mine) <= COUNT)
            print(summarise(m, ld, recs).row() + f" {tc:.1f} |")
    if a.dump:
        with open(a.dump, "wb") as fh:
            pickle.dump(pairs, fh)


if __name__ == "__main__":
    main()
