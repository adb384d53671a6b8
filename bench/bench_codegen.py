"""epid export-c: cost of the generated controller and speed of the C closed loop.

Run: python bench/bench_codegen.py [--loaded] [--law paper|improved]

- instructions per controller step on the host (valgrind --tool=callgrind on a harness that
  runs N and 2N steps of a recorded closed-loop sensor sequence; the difference divided by
  N removes start-up and I/O), target < 300;
- flash and RAM of the controller alone for the Cortex-M4F (arm-none-eabi-size of the
  -Os object; sizeof the state struct), targets text < 1.5 KiB and state < 64 bytes;
- the C closed loop (sil_main.c, controller + C plant) against the Python closed loop
  (epid.sim.closedloop.run_loop) on the square wave, in simulated seconds per wall second.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from epid.codegen import check as chk
from epid.codegen.export import Experiment, export_c, sensor_ops
from epid.params import Project

HARNESS = r"""
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "%(prefix)s_ctrl.h"
#include "bench_seq.h"
volatile uint16_t sink;
int main(int argc, char **argv) {
    long n = (argc > 1) ? atol(argv[1]) : 1000, k;
    %(prefix)s_ctrl_state s;
    uint16_t a, b;
    memset(&s, 0, sizeof s);
    %(prefix)s_ctrl_init(&s, SEQ_ADC[0]);
    for (k = 0; k < n; k++) {
        long i = k %% SEQ_N;
        (void)%(prefix)s_ctrl_step(&s, SEQ_ADC[i], SEQ_REF[i], &a, &b);
        sink = (uint16_t)(a + b);
    }
    return 0;
}
"""


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600, check=True)


def instructions_per_step(work: Path, prefix: str, ops: list[tuple], n: int = 20000) -> float:
    steps = [op for op in ops if op[0] == "S"]
    adc = ", ".join(str(op[1]) for op in steps)
    ref = ", ".join(f"{float(op[2]):.9g}f" for op in steps)
    (work / "bench_seq.h").write_text(
        f"#define SEQ_N {len(steps)}\nstatic const uint16_t SEQ_ADC[SEQ_N] = {{{adc}}};\n"
        f"static const float SEQ_REF[SEQ_N] = {{{ref}}};\n"
    )
    (work / "bench_main.c").write_text(HARNESS % {"prefix": prefix})
    _run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-o", "bench_host", "bench_main.c",
          f"{prefix}_ctrl.c"], work)  # fmt: skip
    counts = []
    for steps_n in (n, 2 * n):
        res = _run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
                    "./bench_host", str(steps_n)], work)  # fmt: skip
        m = re.search(r"Collected\s*:\s*(\d+)", res.stderr)
        if not m:
            raise RuntimeError("no 'Collected' line in callgrind's output:\n" + res.stderr)
        counts.append(int(m.group(1)))
    return (counts[1] - counts[0]) / n


def main() -> None:
    loaded = "--loaded" in sys.argv
    law = sys.argv[sys.argv.index("--law") + 1] if "--law" in sys.argv else "paper"
    case = ("loaded" if loaded else "unloaded") + f", law {law}"
    project = Project()
    exp = Experiment(duration=64.0)
    ex, traj = export_c(project, loaded, "epid", experiment=exp, law=law)
    ops = sensor_ops(project, traj)
    with tempfile.TemporaryDirectory(prefix="epid-bench-") as tmp:
        work = Path(tmp)
        for name, text in ex.files.items():
            (work / name).write_text(text)
        ips = instructions_per_step(work, "epid", ops)
        size = chk.target_size(work)
        state = chk.state_size(work, "epid")
        chk.make("sil_host", work)
        best_c = min(_timed(["./sil_host"], work) for _ in range(3))
    from epid.sim.closedloop import run_loop

    ref = exp.reference(project)
    t0 = time.perf_counter()
    run_loop(project, loaded, ref, exp.config(), x0=float(ref[0]), law=law)
    t_py = time.perf_counter() - t0
    sim_s = len(ref) * project.plant.T
    print(f"epid export-c benchmarks ({case})")
    print(f"  instructions per controller step (host, callgrind): {ips:7.1f}   target < 300")
    print(
        f"  Cortex-M4F controller object: text {size['text']} B, data {size['data']} B, "
        f"bss {size['bss']} B   target text < 1536 B"
    )
    print(f"  sizeof(epid_ctrl_state) on the Cortex-M4F: {state} B   target < 64 B")
    print(
        f"  closed loop, {sim_s:g} s simulated: C {sim_s / best_c:9.0f} x real time "
        f"({best_c * 1e3:.1f} ms, CSV output included), Python {sim_s / t_py:6.0f} x real "
        f"time ({t_py:.2f} s); C/Python {t_py / best_c:.0f}x"
    )


def _timed(cmd: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, timeout=600, check=True)
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
