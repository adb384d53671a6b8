"""The reach prediction against the bench (issue 19, part 4): predicted and measured, per rig.

For each rig of the rig family's VALIDATION seeds (1000-1099 by default; no constant of the
prediction or of the law was chosen on them), both loads, each rig identified from its own
noisy logs (epid.rigfamily, cached):

- predicted: :func:`epid.sim.reach.reach` on the identified project, the accuracy to expect
  (the worst settled error, from the law's smallest move from rest);
- measured: the default (adaptive) law's C controller from ``export-c`` on the C plant of the
  rig's truth (epid.rigeval, as bench/bench_rigs.py): the worst |settled error| over the
  rig's 10 moves, and the worst max(overshoot, |settled error|).

Prints the table (one row per rig and load), the Pearson and Spearman correlations of the
two, and how many rigs each says exceed the tolerance (1 mm) with the hits and misses; saves
the scatter figure (``--figure``, default docs/reach.png).

Run: ``nice python bench/bench_reach.py [--rigs 100] [--seeds A-B] [--jobs 2]
[--cache DIR] [--figure PATH] [--json]``
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_rigs import DEFAULT_CACHE, parse_seeds, seed_kind  # noqa: E402

from epid.rigs.evaluate import evaluate  # noqa: E402

TOL = 1e-3  # m, [target] tolerance's default (the paper's +/-1 mm)
ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Row:
    """One rig and load (SI)."""

    seed: int
    loaded: bool
    predicted: float  # m, accuracy to expect
    step: float  # m, the law's smallest move from rest
    slip: float  # m, the drive's smallest jump, any knob
    settled: float  # m, measured worst |settled error|
    worst: float  # m, measured worst max(overshoot, |settled error|)
    within_1mm: float  # 1, measured share of moves within 1 mm
    seconds: float  # s, the prediction's time


def _predict(args: tuple) -> tuple:
    from epid.sim.reach import reach

    project, loaded = args
    t0 = time.process_time()
    r = reach(project, loaded, levers=False)
    return r.accuracy, r.step, r.slip, time.process_time() - t0


def collect(seeds: list[int], cache: Path | None, jobs: int) -> tuple[list[Row], list[int]]:
    res = evaluate(seeds, ["adaptive"], (False, True), cache=cache, jobs=jobs)
    failed = [o.rig.seed for o in res.outcomes if not o.identified.ok]
    tasks, keys = [], []
    for o in res.outcomes:
        if o.identified.ok:
            for loaded in (False, True):
                tasks.append((o.identified.project, loaded))
                keys.append((o.rig.seed, loaded))
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(jobs) as pool:
            preds = pool.map(_predict, tasks, chunksize=4)
    else:
        preds = [_predict(t) for t in tasks]
    rows = []
    for (seed, loaded), (acc, step, slip, sec) in zip(keys, preds, strict=True):
        moves = [r for r in res.records if r.seed == seed and r.loaded == loaded]
        if not moves:
            continue
        rows.append(Row(seed, loaded, acc, step, slip,
                        max(abs(m.settled_error) for m in moves),
                        max(m.worst_error for m in moves),
                        sum(m.within_1mm for m in moves) / len(moves), sec))  # fmt: skip
    return rows, failed


def _lever_one(args: tuple) -> tuple:
    """One what-if on the bench: the rig's truth and its identified project changed alike
    (as if the rig were rebuilt and identified again), the adaptive law's worst settled
    error measured, beside the lever's prediction."""
    import dataclasses

    from epid.rigs.family import rig
    from epid.rigs.identify import identify_rig
    from epid.rigs.loop import moves_of, run_c
    from epid.sim.reach import SPEED_UP, reach

    seed, loaded, cache = args
    r = rig(seed)
    proj = identify_rig(r, cache).project
    pred = {lv.name: lv for lv in reach(proj, loaded, levers=True).levers}
    out = []
    k = 1.0 - SPEED_UP
    theta = math.floor(proj.pressure.theta * k * 1e3 + 0.5) * 1e-3
    fast = proj.updated("pressure", {"T_p": proj.pressure.T_p * k, "theta": theta}, "what-if")
    delay = math.floor(r.valve_delay * k * 1e3 + 0.5) * 1e-3
    cases = [("valve", dataclasses.replace(r, T_p=r.T_p * k, valve_delay=delay), fast)]
    if "supply" in pred:  # the lever's u_hi, the truth's saturation lowered with it
        lv = pred["supply"]
        u_hi = float(lv.change.split("-> ")[1].split(" V")[0])
        va = proj.valve
        drop = 1.0 - (u_hi - va.u_dz + va.knee_hi) * va.slope / va.p_sat
        low = proj.updated("valve", {"u_hi": u_hi, "p_sat": va.p_sat * (1 - drop)}, "what-if")
        cases.append(("supply", dataclasses.replace(r, p_sat=r.p_sat * (1 - drop)), low))
    for name, truth, ident in cases:
        moves = moves_of(truth, "adaptive", loaded, run_c(truth, ident, "adaptive", loaded))
        out.append((seed, loaded, name, pred[name].accuracy,
                    max(abs(m.settled_error) for m in moves)))  # fmt: skip
    return out


def lever_check(rows: list[Row], cache: Path | None, n: int, jobs: int) -> list[tuple]:
    """The valve and supply what-ifs on the ``n`` rig-loads predicted worst: (seed, loaded,
    lever, predicted accuracy, measured worst settled error)."""
    worst = sorted(rows, key=lambda r: -r.predicted)[:n]
    tasks = [(r.seed, r.loaded, cache) for r in worst]
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(jobs) as pool:
            res = pool.map(_lever_one, tasks, chunksize=1)
    else:
        res = [_lever_one(t) for t in tasks]
    return [x for part in res for x in part]


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    for v in np.unique(x):  # ties: the mean rank
        m = x == v
        r[m] = r[m].mean()
    return r


def stats(rows: list[Row], tol: float = TOL) -> dict:
    """Correlations (Pearson of the values and of their logs, Spearman) and the 2x2 table
    of predicted and measured worst settled error beyond ``tol``."""
    p = np.array([r.predicted for r in rows])
    m = np.array([r.settled for r in rows])
    ok = np.isfinite(p)
    p, m = p[ok], m[ok]
    lp, lm = np.log(p), np.log(np.maximum(m, 1e-5))
    out = {
        "rows": len(rows),
        "pearson": float(np.corrcoef(p, m)[0, 1]),
        "pearson_log": float(np.corrcoef(lp, lm)[0, 1]),
        "spearman": float(np.corrcoef(_ranks(p), _ranks(m))[0, 1]),
        "tolerance": tol,
        "not_predicted": int((~ok).sum()),
    }
    pred, meas = p > tol, m > tol
    out.update(
        predicted_over=int(pred.sum()),
        measured_over=int(meas.sum()),
        hits=int((pred & meas).sum()),
        false_alarms=int((pred & ~meas).sum()),
        misses=int((~pred & meas).sum()),
        correct_quiet=int((~pred & ~meas).sum()),
    )
    return out


def figure(rows: list[Row], st: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 5.2), dpi=110)
    for loaded, marker, colour in ((False, "o", "tab:blue"), (True, "s", "tab:orange")):
        rs = [r for r in rows if r.loaded == loaded and math.isfinite(r.predicted)]
        ax.scatter([1e3 * r.predicted for r in rs], [1e3 * max(r.settled, 1e-5) for r in rs],
                   marker=marker, s=22, alpha=0.7, color=colour,
                   label=f"{'loaded' if loaded else 'unloaded'} ({len(rs)} rigs)")  # fmt: skip
    lo, hi = 0.05, 40.0
    ax.plot([lo, hi], [lo, hi], "k:", lw=1, label="measured = predicted")
    ax.axhline(1e3 * st["tolerance"], color="grey", lw=0.8)
    ax.axvline(1e3 * st["tolerance"], color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(0.15, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("predicted accuracy to expect [mm] (epid.sim.reach, identified project)")
    ax.set_ylabel("measured worst settled error [mm] (adaptive law, C, true rig)")
    ax.set_title(
        f"reach on {st['rows']} rig-loads: Spearman {st['spearman']:.2f}, Pearson (log) "
        f"{st['pearson_log']:.2f}\n> 1 mm: predicted {st['predicted_over']}, measured "
        f"{st['measured_over']}, both {st['hits']}",
        fontsize=9,
    )
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(True, which="both", alpha=0.2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def report(
    rows: list[Row], st: dict, failed: list[int], seeds: list[int], wall: float
) -> list[str]:
    lines = [
        f"# reach prediction vs the bench: {len(seeds)} rigs, seeds {seeds[0]}-{seeds[-1]}: "
        f"{seed_kind(seeds)}; both loads; identification failed on {len(failed)} rigs"
        + (f" ({', '.join(map(str, failed))})" if failed else ""),
        "predicted: epid.sim.reach on the identified project (accuracy to expect; the law's "
        "smallest move; the drive's smallest jump)",
        "measured: the adaptive law's C on the true rig, 10 moves: worst |settled error|, worst "
        "max(overshoot, |settled|), moves within 1 mm",
        "",
        f"{'rig':>5} {'load':8} {'predicted':>9} {'move':>7} {'slip':>7} {'settled':>8} "
        f"{'worst':>7} {'in 1mm':>6}  verdict",
    ]
    tol = st["tolerance"]
    for r in sorted(rows, key=lambda r: (r.loaded, -r.predicted)):
        p, m = r.predicted > tol, r.settled > tol
        word = {(True, True): "hit", (True, False): "false alarm", (False, True): "MISS",
                (False, False): ""}[(p, m)]  # fmt: skip
        lines.append(
            f"{r.seed:5d} {'loaded' if r.loaded else 'unloaded':8} {1e3 * r.predicted:9.2f} "
            f"{1e3 * r.step:7.2f} {1e3 * r.slip:7.2f} {1e3 * r.settled:8.2f} {1e3 * r.worst:7.2f} "
            f"{100 * r.within_1mm:5.0f}%  {word}"
        )
    secs = sorted(r.seconds for r in rows)
    lines += [
        "",
        f"correlation of predicted and measured worst settled error over {st['rows']} "
        f"rig-loads: Pearson {st['pearson']:.3f}, Pearson of the logs {st['pearson_log']:.3f}, "
        f"Spearman {st['spearman']:.3f}",
        f"beyond {1e3 * tol:g} mm: predicted {st['predicted_over']}, measured "
        f"{st['measured_over']}; hits {st['hits']}, false alarms {st['false_alarms']}, misses "
        f"{st['misses']}, both within {st['correct_quiet']}",
        f"prediction time (CPU, one load, no what-ifs): median {secs[len(secs) // 2]:.2f} s, "
        f"max {secs[-1]:.2f} s",
        f"wall time: {wall:.0f} s",
    ]
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", type=int, default=100, help="rigs from the validation range")
    ap.add_argument("--seeds", help="a seed range A-B instead (overrides --rigs)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="identified projects")
    ap.add_argument("--no-cache", action="store_true", help="identify every rig afresh")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "reach.png")
    ap.add_argument("--json", action="store_true", help="JSON (SI units) instead of text")
    ap.add_argument("--levers", type=int, default=0, metavar="N",
                    help="valve, supply what-ifs on the N rig-loads predicted worst")  # fmt: skip
    a = ap.parse_args(argv)
    seeds = parse_seeds(a.seeds, a.rigs)
    t0 = time.perf_counter()
    rows, failed = collect(seeds, None if a.no_cache else a.cache, a.jobs)
    st = stats(rows)
    figure(rows, st, a.figure)
    levers = (
        lever_check(rows, None if a.no_cache else a.cache, a.levers, a.jobs) if a.levers else []
    )
    wall = time.perf_counter() - t0
    if a.json:
        units = {k: "m" for k in ("predicted", "step", "slip", "settled", "worst", "tolerance")}
        units.update(within_1mm="1", seconds="s")
        print(json.dumps({"seeds": seeds, "seed_kind": seed_kind(seeds), "failed": failed,
                          "rows": [asdict(r) for r in rows], "stats": st, "figure": str(a.figure),
                          "levers": [dict(zip(("seed", "loaded", "lever", "predicted", "settled"),
                                              x, strict=True)) for x in levers],
                          "seconds": wall, "units": units}, indent=1))  # fmt: skip
        return
    print("\n".join(report(rows, st, failed, seeds, wall)))
    if levers:
        base = {(r.seed, r.loaded): r for r in rows}
        print("\nwhat-ifs on the bench (truth and identified project changed alike), mm:")
        print(
            f"{'rig':>5} {'load':8} {'lever':7} {'predicted':>9} {'measured':>8}  (as is: "
            "predicted, measured)"
        )
        for seed, loaded, name, p, m in levers:
            b = base[(seed, loaded)]
            print(
                f"{seed:5d} {'loaded' if loaded else 'unloaded':8} {name:7} {1e3 * p:9.2f} "
                f"{1e3 * m:8.2f}  ({1e3 * b.predicted:.2f}, {1e3 * b.settled:.2f})"
            )
    print(f"figure: {a.figure}")


if __name__ == "__main__":
    main()
