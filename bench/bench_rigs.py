"""The laws on a family of rigs, each identified by epid's own chain (issue 10, part 2).

Seeds (epid.rigs.family): DESIGN seeds 0-199 are the ones a law's constants may be chosen
on; VALIDATION seeds 1000-1099 are what this benchmark reports on by default (no law's
constant was chosen on them); CI seeds 5000-5009 are the fast test floor's
(tests/test_rigs.py). Keep the three disjoint.

Per rig: the sweep, step, ramp and loaded-ramp logs simulated on the rig's truth with
noise, ``hysteresis``, ``fit-step``, ``breakaway``, ``breakaway --loaded`` and both ``tune``
through the CLI's own functions on a user project that knows only m_p and m_L
(epid.rigs.identify; identified projects are cached), then the controller of
``export-c`` from the identified project against the C plant of the rig's truth
(epid.rigs.loop): Figure 8's 150 <-> 350 mm and 8 moves of 3-200 mm, held 4 s unloaded and
8 s loaded. Figures per law and load: epid.rigs.stats.

Run: ``python bench/bench_rigs.py [--rigs 100] [--seeds A-B] [--laws paper,improved]
[--loads unloaded,loaded] [--jobs 2] [--cache DIR | --no-cache] [--backend c|python]
[--json] [-q]``. A line per rig on stderr as it finishes, with a bar on a terminal.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

from epid.cli.progress import Progress
from epid.laws.registry import names
from epid.rigs.evaluate import FamilyResult, RigOutcome, evaluate
from epid.rigs.family import CI_SEEDS, DESIGN_SEEDS, VALIDATION_SEEDS
from epid.rigs.loop import HOLD
from epid.rigs.stats import ERROR_HEADER, ROW_HEADER, LawSummary

LAWS = names()
DEFAULT_CACHE = Path(__file__).resolve().parent / ".rigcache"


BACKENDS = {
    "c": "C (the export-c controller, the C plant of the rig's truth)",
    "python": "Python (the reference controller, epid.sim.plant.Drive)",
}


def _list(seeds: list[int]) -> str:
    return ": " + ", ".join(map(str, seeds)) if seeds else ""


def _range(r: range) -> str:
    return f"{r.start}-{r.stop - 1}"


def parse_seeds(text: str | None, n: int) -> list[int]:
    if text is None:
        if n > len(VALIDATION_SEEDS):
            sys.exit(f"--rigs {n}: the validation range {_range(VALIDATION_SEEDS)} has "
                     f"{len(VALIDATION_SEEDS)} rigs; give --seeds A-B for more")  # fmt: skip
        return list(VALIDATION_SEEDS[:n])
    try:
        a, _, b = text.partition("-")
        lo, hi = int(a), int(b or a)
    except ValueError:
        sys.exit(f"--seeds {text!r}: give a range A-B of whole numbers, e.g. 1000-1099")
    if hi < lo:
        sys.exit(f"--seeds {text!r}: the range is empty")
    return list(range(lo, hi + 1))


def seed_kind(seeds: list[int]) -> str:
    kinds = [
        (name, r)
        for name, r in (("validation", VALIDATION_SEEDS), ("DESIGN", DESIGN_SEEDS),
                        ("CI", CI_SEEDS))
        if any(s in r for s in seeds)
    ]  # fmt: skip
    if not kinds:
        return "other (neither design, validation nor CI)"
    text = " + ".join(name for name, _ in kinds)
    if any(name == "DESIGN" for name, _ in kinds):
        text += " (design seeds may have tuned a law: not a validation)"
    return text


def warning_kind(note: str) -> str:
    """A chain warning without its numbers: "warning (tune): with the valve's dead time
    theta = # ms the sampled loop is unstable ..." (the first 110 characters)."""
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", note)[:110]


def worst_lines(s: LawSummary) -> list[str]:
    out = [f"  five worst rigs, {s.law}, {s.load} (moves within 1 mm, worst error):"]
    for w in s.worst:
        out.append(f"    {100 * w.within_1mm:5.1f} % of {w.moves}, {1e3 * w.worst:6.2f} mm | "
                   f"{w.text}")  # fmt: skip
    return out


def rig_line(o: RigOutcome) -> str:
    """A rig's progress line: ``rig 1003: 40 moves, 2 beyond 1 mm in 12.3 s``."""
    if not o.identified.ok:
        what = f"identification failed at {o.identified.failed_step}"
    else:
        out = sum(1 for r in o.records if not r.within_1mm)
        what = f"{len(o.records)} moves, {out} beyond 1 mm"
        what += f", {len(o.failures)} closed loops failed" if o.failures else ""
    cached = " (identified: cached)" if o.identified.cached else ""
    return f"rig {o.rig.seed}: {what} in {o.seconds:.1f} s{cached}"


def report(res: FamilyResult, seeds: list[int], wall: float) -> list[str]:
    n_ok = sum(o.identified.ok for o in res.outcomes)
    cached = sum(o.identified.cached for o in res.outcomes)
    t_id = sum(o.identified.seconds for o in res.outcomes)
    lines = [
        f"# epid rig family: {len(seeds)} rigs, seeds {seeds[0]}-{seeds[-1]}: "
        f"{seed_kind(seeds)}",
        f"(design seeds {_range(DESIGN_SEEDS)}, validation {_range(VALIDATION_SEEDS)}, "
        f"CI {_range(CI_SEEDS)})",
        f"closed loop: {BACKENDS[res.backend]}; "
        f"10 moves per rig (Figure 8's 150 <-> 350 mm, 8 of 3-200 mm), held "
        f"{HOLD[False]:g} s unloaded, {HOLD[True]:g} s loaded",
        f"identification: {n_ok} of {len(seeds)} rigs identified ({cached} from the cache, "
        f"{t_id:.0f} s of chain time for the others)",
        "",
        ROW_HEADER,
    ]  # fmt: skip
    sums = res.summaries()
    lines += [s.row() for s in sums]
    lines.append("")
    for s in sums:
        lines += worst_lines(s)
    fails = {(f.seed, f.step, f.message) for s in sums for f in s.failures}
    lines.append("")
    lines.append(f"failures (identification, or a closed loop that could not run): {len(fails)}")
    lines += [f"  rig {seed}: {step}: {msg[:300]}" for seed, step, msg in sorted(fails)]
    adapted = res.adaptations()
    n_step = len({s for s, n in adapted if "step staircase" in n})
    ramps = sorted({s for s, n in adapted if "ramp" in n})
    lines.append(f"adapted experiments: step staircase on {n_step} rigs; ramp with the opposite "
                 f"valve vented on {len(ramps)} rigs" + _list(ramps))  # fmt: skip
    kinds: dict[str, set[int]] = {}
    for o in res.outcomes:
        for n in o.identified.notes:
            if n.startswith("warning ("):
                kinds.setdefault(warning_kind(n), set()).add(o.rig.seed)
    lines.append(f"warnings in the chain, by kind: {len(kinds)}")
    for kind, seeds_w in sorted(kinds.items(), key=lambda kv: -len(kv[1])):
        lines.append(f"  {len(seeds_w):3d} rigs: {kind}")
    lines += ["", "identification against the truths (epid.rigs.stats.identification_errors):",
              "", ERROR_HEADER] + [e.row() for e in res.identification()]  # fmt: skip
    lines.append("")
    lines.append(f"wall time: {wall:.1f} s")
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rigs", type=int, default=100, help="rigs from the validation range")
    ap.add_argument("--seeds", help="a seed range A-B instead (overrides --rigs)")
    ap.add_argument("--laws", default=",".join(LAWS), help="laws of epid.laws.registry")
    ap.add_argument("--loads", default="unloaded,loaded", help="unloaded, loaded or both")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="identified projects")
    ap.add_argument("--no-cache", action="store_true", help="identify every rig afresh")
    ap.add_argument("--backend", choices=("c", "python"), default="c")
    ap.add_argument("--json", action="store_true", help="JSON (SI units) instead of text")
    ap.add_argument("-q", "--quiet", action="store_true", help="no line per rig on stderr")
    a = ap.parse_args(argv)
    seeds = parse_seeds(a.seeds, a.rigs)
    laws = [x.strip() for x in a.laws.split(",") if x.strip()]
    bad = [x for x in laws if x not in LAWS]
    if bad:
        sys.exit(f"--laws: {', '.join(bad)} not in epid.laws.registry ({', '.join(LAWS)})")
    names = {"unloaded": False, "loaded": True}
    loads = [x.strip() for x in a.loads.split(",") if x.strip()]
    if not loads or any(x not in names for x in loads):
        sys.exit("--loads: give unloaded, loaded or unloaded,loaded")
    t0 = time.perf_counter()
    # a line per rig as it finishes on stderr, and a bar on a terminal (epid.cli.progress)
    with Progress(len(seeds), quiet=a.quiet) as bar:
        res = evaluate(seeds, laws, [names[x] for x in loads],
                       cache=None if a.no_cache else a.cache, jobs=a.jobs, backend=a.backend,
                       progress=lambda o: bar.finished(rig_line(o)))  # fmt: skip
    wall = time.perf_counter() - t0
    if a.json:
        data = {
            "seeds": seeds,
            "seed_kind": seed_kind(seeds),
            "backend": res.backend,
            "summaries": [s.to_dict() for s in res.summaries()],
            "identification": [o.identified.to_dict() for o in res.outcomes],
            "identification_errors": [e.to_dict() for e in res.identification()],
            "seconds": wall,
            "units": {**LawSummary.units(), "seconds": "s"},
        }
        print(json.dumps(data, indent=1))
        return
    print("\n".join(report(res, seeds, wall)))


if __name__ == "__main__":
    main()
