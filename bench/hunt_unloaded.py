"""The combined law's unloaded misses on the rig family (issue 19): what ends a move that
misses 1 mm or a quiet hold, and variants of the law's end game, tried without changing it.

Per move (the Python reference, bit-identical to the C; each rig identified from its own
logs; bench_rigs.py's moves): the phases the law went through (MOVE, and the jumps as
PRE entries), the phase at the end of the hold, what launched the largest overshoot (os
phase: 4 MOVE, 1 a jump), and whether the last 0.5 s had a drive (HUNT) or the law rested
vented in HOLD (gave up). The figures are those of epid.rigs.stats, for the reading and for
the piston. The variants are subclasses of the reference controller (``--variant``, see
VARIANTS); ``--over k=v,...`` overrides the law's parameters.

Measured (unloaded / loaded, reading (piston), 1000 moves a load; docs/closed_loop.md, "The
unloaded misses", has the full table). Variants were chosen on DESIGN seeds 0-99, and
VALIDATION 1000-1099 was run once for those kept:

  design 0-99       none          within 1 mm 94.3 (95.4) / 94.6 (95.5), quiet 99.2 / 99.9
  design 0-99       moverelaunch  within 1 mm 95.0 (96.2) / 94.6 (95.5), quiet 98.6 / 99.9
  design 0-99       relT          within 1 mm 94.7 (95.9) / 94.6 (95.5), quiet 98.9 / 99.9
  design 0-99       smallnull     within 1 mm 94.2 (95.1) / 93.4 (94.4), quiet 99.9 / 99.9
  validation        none          within 1 mm 92.2 (93.9) / 94.9 (96.2), quiet 98.4 / 99.9
  validation        moverelaunch  within 1 mm 93.2 (95.0) / 95.1 (96.4), quiet 97.6 / 99.9
  validation        relT          within 1 mm 93.4 (95.0) / 95.1 (96.4), quiet 97.6 / 99.9
  validation        smallnull     within 1 mm 92.1 (93.6) / 93.7 (94.8), quiet 98.5 / 100.0

No variant meets both unloaded targets or helps clearly on the design seeds, so the law is
unchanged. The relaunches gain about 1 point within 1 mm on validation and lose 0.8 points
of quiet holds.

Run: python bench/hunt_unloaded.py --seeds 0-99 [--loads unloaded,loaded] [--variant none]
[--over k=v,...] [--cache DIR] [--jobs 2] [--detail]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from epid.laws.adaptive.law import AdaptiveController, f32
from epid.laws.adaptive.params import PH_HOLD, PH_MOVE, PH_PRE

COUNT = 1.0 / (20.0 * 204.8)


class Relaunch(AdaptiveController):
    """Where the law would give up (no jump worth making) with the rest's error above
    ``e_back`` [m], it first jumps AWAY from the target with the knob of the cliff's upper
    end (the smallest slip seen), at most ``n_back`` times a reference; the next decision
    then aims at e + that slip with the table, above its cliff."""

    e_back = 1e-3
    n_back = 2

    def _decide(self, adc, x, r):  # noqa: ANN001
        k = self.k
        if self.ref_last != getattr(self, "_r_back", None):
            self._r_back = self.ref_last
            self._backs = 0
        rest = self._rest()
        e = r - rest * k["count"]
        ae = abs(e)
        out = super()._decide(adc, x, r)
        if (
            self.phase == PH_HOLD
            and ae > self.e_back
            and self._backs < self.n_back
            and not ("move" in k and self.moved == 0 and ae > k["d_move"])
        ):
            if ae <= self._e_in() * k["count"]:
                return out
            u = self._u_back(ae)
            if u is None:
                return out
            self._backs += 1
            self.nulls = 0
            self.dir = -1 if e > f32(0.0) else 1
            self.rest0 = rest
            self.u = u
            self.phase = PH_PRE
            self.k_ph = 0
            self.ok = 0
            return self._jump(adc, x, r)
        return out

    def _u_back(self, ae):  # noqa: ANN001
        """The smallest knob whose table jump is at least a count (the cliff's top)."""
        from epid.laws.adaptive.params import decode_jump

        kn = self.params.knots
        for i, code in enumerate(self.table):
            if decode_jump(code) >= 2 * COUNT:
                return f32(kn[i])
        return None


class Relaunch05(Relaunch):
    e_back = 0.5e-3


class Relaunch1x(Relaunch):
    n_back = 1


class Relaunch4x(Relaunch):
    n_back = 4


class _Timed:
    """Mixin: back-off jumps only within ``t_back`` s of the reference change; and a cap of
    ``n_jmax`` jumps a reference, after which the law gives up vented (0: no cap)."""

    t_back = 2.0
    n_jmax = 0

    def _decide(self, adc, x, r):  # noqa: ANN001
        if self.ref_last != getattr(self, "_r_j", None):
            self._r_j = self.ref_last
            self._nj = 0
        late = f32(self.n_ref) * self.k["T"] > f32(self.t_back)
        if late:
            self._backs = 99 if hasattr(self, "_backs") else 0
            if not hasattr(self, "_r_back"):
                self._r_back = self.ref_last
        if self.n_jmax and self._nj >= self.n_jmax:
            self.phase = PH_HOLD
            return self._vent()
        out = super()._decide(adc, x, r)
        if self.phase == PH_PRE:
            self._nj += 1
        return out


class RelT(_Timed, Relaunch):
    pass


class RelT15(_Timed, Relaunch):
    t_back = 1.5


class RelT3(_Timed, Relaunch):
    t_back = 3.0


class Cap8(_Timed, AdaptiveController):
    n_jmax = 8


class Cap12(_Timed, AdaptiveController):
    n_jmax = 12


class RelTCap12(_Timed, Relaunch):
    n_jmax = 12


class Probe(AdaptiveController):
    """Where the law would give up at a cliff (its foot seen to move less than a count, the
    top too far), it jumps with the knob inside the cliff that the straight line between
    its ends gives for the aim: the cliff is probed instead of accepted."""

    def _u_for(self, d, limit, late):  # noqa: ANN001
        u = super()._u_for(d, limit, late)
        if u >= f32(0.0):
            return u
        kn = self.k["knots"]
        i = 0
        while self._jk(i + 1) < d:
            i += 1
        j0, j1 = self._jk(i), self._jk(i + 1)
        return kn[i] + (kn[i + 1] - kn[i]) * ((d - j0) / (j1 - j0))


class ProbeSmall(Probe):
    """Probe, and a jump that moved less than a quarter of the error counts as a null
    (a creep at the cliff's foot gives up, or probes, as a jump that did not move)."""

    def _learn(self, u, jo):  # noqa: ANN001
        super()._learn(u, jo)
        ae0 = abs(self.ref_last - self.rest0 * self.k["count"])
        if jo < f32(0.25) * ae0 and self.nulls == 0:
            self.nulls = getattr(self, "_nl", 0) + 1
        self._nl = self.nulls


class ProbeSafe(AdaptiveController):
    """Probe (above) only where the cliff's top would overshoot the target by at most
    ``over_max`` [m], at most ``n_probe`` times a reference."""

    over_max = 0.75e-3
    n_probe = 3

    def _u_for(self, d, limit, late):  # noqa: ANN001
        u = super()._u_for(d, limit, late)
        if u >= f32(0.0):
            return u
        if self.ref_last != getattr(self, "_r_p", None):
            self._r_p = self.ref_last
            self._np = 0
        kn = self.k["knots"]
        i = 0
        while self._jk(i + 1) < d:
            i += 1
        j0, j1 = self._jk(i), self._jk(i + 1)
        ae = limit - self.k["allow"]
        if self._np >= self.n_probe or j1 - ae > f32(self.over_max):
            return u
        self._np += 1
        return kn[i] + (kn[i + 1] - kn[i]) * ((d - j0) / (j1 - j0))


class ProbeSafe1(ProbeSafe):
    n_probe = 1


class ProbeSafeWide(ProbeSafe):
    over_max = 2e-3


class SmallNull(AdaptiveController):
    """A jump that moved less than ``f_null`` of the rest's error counts toward the give-up
    count as one that did not move (the creep at a cliff's foot: 0, 0, 2 counts, ...)."""

    f_null = 0.25

    def _learn(self, u, jo):  # noqa: ANN001
        super()._learn(u, jo)
        ae0 = abs(self.ref_last - self.rest0 * self.k["count"])
        prev = self._nl if getattr(self, "_nl_r", None) == self.ref_last else 0
        if self.nulls == 0 and jo < f32(self.f_null) * ae0:
            self.nulls = min(prev + 1, 255)
        self._nl, self._nl_r = self.nulls, self.ref_last


class SmallNullProbe(SmallNull, ProbeSafe):
    pass


class SmallNullLate(SmallNull):
    """SmallNull only from t_relax after the reference changed (when the HOLD window
    starts to grow: the law is past its time of trying)."""

    def _learn(self, u, jo):  # noqa: ANN001
        if f32(self.n_ref) * self.k["T"] > self.k["t_relax"]:
            return super()._learn(u, jo)
        AdaptiveController._learn(self, u, jo)
        self._nl, self._nl_r = self.nulls, self.ref_last


class CreepGive(SmallNull):
    """SmallNull, and the give-up's foot test is "moves less than ``f_null`` of the
    error" instead of "less than a count" (a foot that creeps 0, 0, 2 counts learns a
    jump above a count and was never given up: validation rig 1032)."""

    def _u_for(self, d, limit, late):  # noqa: ANN001
        k = self.k
        kn = k["knots"]
        n = self.nk
        if d >= self._jk(n - 1):
            return kn[n - 1]
        i = 0
        while self._jk(i + 1) < d:
            i += 1
        j0, j1 = self._jk(i), self._jk(i + 1)
        ae = limit - k["allow"]
        if j1 - j0 > k["cliff"] and j1 > limit and late and self.seen >> i & 1:
            if j0 < f32(self.f_null) * ae:
                near = abs(j1 - ae) < k["give_f"] * ae and j1 <= limit + k["allow"]
                return kn[i + 1] if near else f32(-1.0)
        return super()._u_for(d, limit, late)


class MoveRelaunch(AdaptiveController):
    """Where the law would give up with the rest's error above ``e_back`` [m] within
    ``t_back`` s of the reference change, it backs off ``d_back`` [m] with a MOVE (to a
    virtual target beyond the start, away from the target), then makes a second MOVE to
    the target from there: the I-PD drives it and the brake guard's predicted stop ends it,
    a landing from motion instead of a slip from rest. At most ``n_back`` a reference."""

    e_back = 1e-3
    t_back = 2.0
    d_back = 25e-3
    n_back = 1

    def _decide(self, adc, x, r):  # noqa: ANN001
        k = self.k
        r = self.ref_last  # the real target (a back-off MOVE passes its virtual one)
        if getattr(self, "_rl_r", None) != r:
            self._rl_r, self._nb, self._vr = r, 0, None
        if self._vr is not None:  # the back-off MOVE ended: the MOVE to the target
            self._vr = None
            self.moved = 0
            return super()._decide(adc, x, r)
        rest = self._rest()
        e = r - rest * k["count"]
        out = super()._decide(adc, x, r)
        late = f32(self.n_ref) * k["T"] > f32(self.t_back)
        if self.phase != PH_HOLD or abs(e) <= f32(self.e_back) or late:
            return out
        if self._nb >= self.n_back or abs(e) <= self._e_in() * k["count"]:
            return out
        vr = rest * k["count"] - (f32(self.d_back) if e > 0 else -f32(self.d_back))
        if not (f32(0.02) < vr < k["ref_max"] - f32(0.02)):
            return out
        self._nb += 1
        self._vr = f32(vr)
        self.moved = 1
        return self._start_move(adc, x, self._vr, self._vr - rest * k["count"], rest)

    def _move(self, adc, x, r):  # noqa: ANN001
        if getattr(self, "_vr", None) is not None:
            r = self._vr
        return super()._move(adc, x, r)


class MoveRelaunch2(MoveRelaunch):
    n_back = 2
    t_back = 2.5


class MoveRelaunchQ(MoveRelaunch, SmallNull):
    """MoveRelaunch, and after a relaunch a jump that moved less than ``f_null`` of the
    error counts as a null (a relaunched move gives up rather than creep at the foot)."""

    def _learn(self, u, jo):  # noqa: ANN001
        if getattr(self, "_nb", 0) > 0 and getattr(self, "_rl_r", None) == self.ref_last:
            return SmallNull._learn(self, u, jo)
        AdaptiveController._learn(self, u, jo)
        self._nl, self._nl_r = self.nulls, self.ref_last


class MoveRelaunchQ2(MoveRelaunchQ, CreepGive):
    """MoveRelaunchQ, and the give-up's foot test of CreepGive after a relaunch."""

    def _u_for(self, d, limit, late):  # noqa: ANN001
        if getattr(self, "_nb", 0) > 0 and getattr(self, "_rl_r", None) == self.ref_last:
            return CreepGive._u_for(self, d, limit, late)
        return AdaptiveController._u_for(self, d, limit, late)


class MoveRelaunch15(MoveRelaunch):
    t_back = 1.5


class MoveRelaunch175(MoveRelaunch):
    t_back = 1.75


class MonotoneFromSeen(AdaptiveController):
    """The table's learning keeps it non-decreasing AWAY from the knot just learned (b, the
    nearer of the two): those above b are lifted to it, those below lowered to it. The law
    starts the lifting at i + 1, which is b itself when the knob sits on the upper knot
    (w = 1): a foot that moved less than the knot below it is lifted back at once, and
    the foot can never learn that it does not move (validation rig 1032: knots 2.25 and
    2.5 read 0.7 mm while 2.5 moves 0 four jumps in five)."""

    def _learn(self, u, jo):  # noqa: ANN001
        from epid.laws.adaptive.params import encode_jump

        k = self.k
        n = self.nk
        i, w = self._segment(u)
        if w > f32(1.0):
            w = f32(1.0)
        j0 = self._jk(i)
        jp = j0 + (self._jk(i + 1) - j0) * w
        err = jo - jp
        eta = k["eta"] if (jo > k["small"] or jp > k["small"]) else k["eta_small"]
        self.table[i] = encode_jump(j0 + eta * err * (f32(1.0) - w))
        self.table[i + 1] = encode_jump(self._jk(i + 1) + eta * err * w)
        b = i if w < f32(0.5) else i + 1
        self.seen |= 1 << b
        f = k["J_floor"]
        g = (self._jk(b) + f) / (self._pk(b) + f)
        if self._jk(b) < k["count"] and self._pk(b) < k["count"]:
            g = f32(1.0)
        if g > k["g_max"]:
            g = k["g_max"]
        if g < k["g_min"]:
            g = k["g_min"]
        for step, end in ((1, n), (-1, -1)):
            e = b + step
            while e != end and not (self.seen >> e & 1):
                e += step
            j = b + step
            while j != e:
                c = encode_jump((self._pk(j) + f) * g - f)
                if e != end and ((c > self.table[e]) if step > 0 else (c < self.table[e])):
                    c = self.table[e]
                self.table[j] = c
                j += step
        for j in range(b + 1, n):  # above b: lifted to it
            if self.table[j] < self.table[j - 1]:
                self.table[j] = self.table[j - 1]
        for j in range(b - 1, -1, -1):  # below b: lowered to it
            if self.table[j] > self.table[j + 1]:
                self.table[j] = self.table[j + 1]


class SmallNull15(SmallNull):
    f_null = 0.15


class SmallNull50(SmallNull):
    f_null = 0.5


VARIANTS = {
    "none": AdaptiveController,
    "relaunch": Relaunch,
    "relaunch05": Relaunch05,
    "relaunch1": Relaunch1x,
    "relaunch4": Relaunch4x,
    "relT": RelT,
    "relT15": RelT15,
    "relT3": RelT3,
    "cap8": Cap8,
    "cap12": Cap12,
    "relTcap12": RelTCap12,
    "probe": Probe,
    "probesmall": ProbeSmall,
    "probesafe": ProbeSafe,
    "probesafe1": ProbeSafe1,
    "probewide": ProbeSafeWide,
    "smallnull": SmallNull,
    "monotone": MonotoneFromSeen,
    "moverelaunch": MoveRelaunch,
    "moverelaunch2": MoveRelaunch2,
    "mrq": MoveRelaunchQ,
    "moverelaunch15": MoveRelaunch15,
    "moverelaunch175": MoveRelaunch175,
    "mrq2": MoveRelaunchQ2,
    "creepgive": CreepGive,
    "smallnull15": SmallNull15,
    "smallnull50": SmallNull50,
    "smallnulllate": SmallNullLate,
    "smallnullprobe": SmallNullProbe,
}


def run_rig(args):
    seed, loaded, variant, cache, over = args
    from epid.laws.registry import get
    from epid.rigs.family import rig
    from epid.rigs.identify import identify_rig
    from epid.rigs.loop import experiment, moves_of
    from epid.sim.closedloop import Trajectory
    from epid.sim.plant import Drive

    rg = rig(seed)
    ident = identify_rig(rg, cache)
    if not ident.ok:
        return seed, loaded, [], []
    exp, cfg = experiment(rg, loaded)
    truth = rg.project()
    ref = exp.reference(truth)
    entry = get("combined")
    params = entry.make_params(ident.project, loaded, **over)
    ctl = VARIANTS[variant](params)
    drive = Drive(truth, loaded=loaded, config=cfg, x0=exp.x0)
    n = len(ref)
    cols = {k: np.zeros(n) for k in ("t", "x", "x_true", "dac_a", "dac_b", "u_a", "u_b",
                                     "u_c", "up_a", "up_b", "faults")}  # fmt: skip
    ph = np.zeros(n, int)
    pl = truth.plant
    scale = 1.0 / (pl.K_m * pl.K_AD)
    for i in range(n):
        adc, up_a, up_b = drive.measure()
        if i == 0:
            ctl.init(adc)
        a, b, f = ctl.step(adc, float(ref[i]))
        ph[i] = ctl.phase
        cols["t"][i] = drive.t
        cols["x"][i] = adc * scale
        cols["x_true"][i] = drive.x
        cols["dac_a"][i], cols["dac_b"][i] = a, b
        cols["faults"][i] = f
        drive.advance(a, b)
    tr = Trajectory(x_ref=np.asarray(ref, float), **cols)
    recs = moves_of(rg, variant, loaded, tr)
    changes = list(np.nonzero(np.diff(ref) != 0)[0] + 1) + [n]
    T = pl.T
    info = []
    for i0, i1 in zip(changes[:-1], changes[1:], strict=True):
        p = ph[i0:i1]
        starts = np.nonzero(p[1:] != p[:-1])[0] + 1
        seq = [p[0]] + [p[j] for j in starts]
        jumps = sum(1 for s in seq if s == PH_PRE)
        active = np.nonzero(p != PH_HOLD)[0]
        t_last = (active[-1] + 1) * T if len(active) else 0.0
        sgn = np.sign(ref[i0] - cols["x"][i0 - 1])
        j_os = int(np.argmax(sgn * (cols["x"][i0:i1] - ref[i0])))
        drv = [q for q in p[: j_os + 1] if q in (PH_MOVE, PH_PRE)]
        info.append(dict(os_phase=int(drv[-1]) if drv else -1, jumps=jumps,
                         move=PH_MOVE in seq, end=int(p[-1]), t_last=t_last,
                         hunt=bool(np.any(p[-int(0.5 / T):] != PH_HOLD))))  # fmt: skip
    return seed, loaded, recs, info


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="0-49")
    ap.add_argument("--loads", default="unloaded")
    ap.add_argument("--variant", default="none")
    ap.add_argument("--cache", default="/work/rigcache-hunt19")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--over", default="")
    ap.add_argument("--detail", action="store_true")
    a = ap.parse_args()
    lo, hi = map(int, a.seeds.split("-"))
    over = {}
    for kv in filter(None, a.over.split(",")):
        kk, v = kv.split("=")
        over[kk] = float(v)
    loads = [x == "loaded" for x in a.loads.split(",")]
    tasks = [(s, ld, a.variant, Path(a.cache), over) for s in range(lo, hi + 1) for ld in loads]
    t0 = time.perf_counter()
    import multiprocessing as mp

    with mp.get_context("fork").Pool(a.jobs) as pool:
        res = pool.map(run_rig, tasks, chunksize=1)
    for ld in loads:
        rows = [
            (s, r, i)
            for s, l2, recs, inf in res
            if l2 == ld
            for r, i in zip(recs, inf, strict=True)
        ]
        n = len(rows)
        w1 = sum(r.within_1mm for _, r, _ in rows)
        wc = sum(r.within_count for _, r, _ in rows)
        t1 = sum(bool(r.true_within_1mm) for _, r, _ in rows)
        tc = sum(bool(r.true_within_count) for _, r, _ in rows)
        q = sum(r.quiet_hold for _, r, _ in rows)
        st = [r.settling_time for _, r, _ in rows if abs(r.size - 0.2) < 5e-4]
        st = [x if x is not None else np.inf for x in st]
        name = "loaded" if ld else "unloaded"
        print(f"{a.variant} {a.over} {name}: n={n} within 1 mm {100 * w1 / n:.1f} % "
              f"(piston {100 * t1 / n:.1f}), within a count {100 * wc / n:.1f} % "
              f"(piston {100 * tc / n:.1f}), quiet {100 * q / n:.1f} %, median 200 mm "
              f"settling {np.median(st):.2f} s (n={len(st)})")  # fmt: skip
        miss = [(s, r, i) for s, r, i in rows if not r.within_1mm or not r.quiet_hold]
        kinds = Counter()
        for s, r, i in miss:
            what = []
            if not r.within_1mm:
                what.append("overshoot" if r.overshoot > 1e-3 else "settled")
            if not r.quiet_hold:
                what.append("not-quiet")
            what.append("hunt" if i["hunt"] else "gave-up")
            kinds[" ".join(what)] += 1
            if a.detail:
                print(
                    f"  seed {s} ref {r.x_ref * 1e3:.1f} size {r.size * 1e3:.1f} mm: "
                    f"os {r.overshoot * 1e3:.2f} err {r.settled_error * 1e3:+.2f} "
                    f"(piston {r.true_settled_error * 1e3:+.2f}) mm quiet {r.quiet:.2f}"
                    f" | move {int(i['move'])} jumps {i['jumps']} end phase {i['end']}"
                    f" last active {i['t_last']:.2f} s os phase {i['os_phase']}"
                    f" {'HUNT' if i['hunt'] else ''}"
                )
        print("  misses:", dict(kinds))
    print(f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
