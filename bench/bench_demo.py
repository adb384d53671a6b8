"""Wall time of ``epid demo``, the first thing a new user runs (issue 18: at most 30 s on a
2-core machine with every tool installed).

Run: python bench/bench_demo.py [RUNS]

Runs ``epid demo`` RUNS times (default 3) into fresh temporary folders as a user would (a
new process each time, so the imports count), and prints each wall time, the median, the
exit code and the demo's first line (its verdict). The figure goes into the README.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET = 30.0  # s


def once(folder: Path) -> tuple[float, int, str]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "epid", "demo", "--out", str(folder / "demo")],
                       capture_output=True, text=True, env={**os.environ, "NO_COLOR": "1"},
                       check=False)  # fmt: skip
    dt = time.perf_counter() - t0
    first = r.stdout.splitlines()[0] if r.stdout else r.stderr.strip().splitlines()[-1]
    return dt, r.returncode, first


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    times = []
    for k in range(runs):
        with tempfile.TemporaryDirectory(prefix="epid-bench-demo-") as tmp:
            dt, rc, first = once(Path(tmp))
        times.append(dt)
        print(f"run {k + 1}: {dt:.1f} s, exit {rc}: {first}")
    med = statistics.median(times)
    print(f"epid demo: median {med:.1f} s of {runs} runs on {os.cpu_count()} cores "
          f"(target {TARGET:g} s: {'met' if med <= TARGET else 'NOT met'})")  # fmt: skip


if __name__ == "__main__":
    main()
