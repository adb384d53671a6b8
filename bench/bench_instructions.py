"""Instructions and bytes of each law's controller against its efficiency goals.

Run: python bench/bench_instructions.py

For each law (adaptive, paper, improved) and load on the paper's drive: the sequence of the
real-time check (the closed-loop back-to-back run and the ladder of moves,
epid.codegen.cycles.worst_path_ops), every NAME_ctrl_step call counted on its own on the
host (gcc -O2, callgrind, where valgrind is installed) and on the Cortex-M4F (-Os, qemu's
translation log, epid.codegen.checks.realtime); the worst and the median, the cycle bound, and the
controller's text on the M4F.

The goals are the law's registry entry's (``instructions``, ``footprint``) and, for the
adaptive law, issue 18's: at most 1000 instructions in the worst step and 300 median on the
M4F, and 4 KiB of text. They are benchmarks: a user's ``export-c --check`` never fails on
them (its verdict is the real-time share of T and the target's memory). The script prints
each figure beside its goal and exits 0 either way.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from epid.codegen import cycles
from epid.codegen.check import target_size
from epid.codegen.checks import realtime
from epid.codegen.export import b2b_ops, export_c
from epid.laws.registry import LAWS, law_of
from epid.params import Project

#: The median goal of issue 18 for the adaptive law (the others have none).
MEDIAN_GOAL = {"adaptive": 300}


def measure(project: Project, law: str, loaded: bool) -> dict:
    ex, traj = export_c(project, loaded, "epid", date="2000-01-01", law=law)
    params = ex.params
    with tempfile.TemporaryDirectory(prefix="epid-bench-") as tmp:
        work = Path(tmp)
        for n, text in ex.files.items():
            (work / n).write_text(text)
        seq = b2b_ops(project, traj, params) + cycles.worst_path_ops(
            project, loaded, law_of(params), params
        )
        (work / "cycles_main.c").write_text(cycles.driver_source("epid", seq))
        n = sum(op[0] == "S" for op in seq)
        m4 = realtime.target_costs(work, "epid", n, wait_states=1)
        host = cycles.host_counts(work, "epid", n) if shutil.which("valgrind") else None
        text = target_size(work)["text"]
    return {"m4": m4, "host": host, "text": text}


def main() -> None:
    project = Project()
    print("| law, load | M4F worst / median [instructions] | goal | host worst / median | "
          "cycle bound (1 wait state) | text [B] | goal |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name, law in LAWS.items():
        for loaded in (False, True):
            r = measure(project, name, loaded)
            m4, host = r["m4"], r["host"]
            goal = f"{law.instructions}" + (
                f" / {MEDIAN_GOAL[name]}" if name in MEDIAN_GOAL else ""
            )  # fmt: skip
            met = m4.worst_instructions <= law.instructions and (
                m4.median_instructions <= MEDIAN_GOAL.get(name, 1e9)
            )
            h = "-" if host is None else f"{host.worst} / {host.median:g}"
            print(f"| {name}, {'loaded' if loaded else 'unloaded'} | {m4.worst_instructions} / "
                  f"{m4.median_instructions:g} | {goal} {'met' if met else 'NOT met'} | {h} | "
                  f"{m4.worst_cycles} | {r['text']} | {law.footprint[0]} "
                  f"{'met' if r['text'] <= law.footprint[0] else 'NOT met'} |")  # fmt: skip


if __name__ == "__main__":
    main()
