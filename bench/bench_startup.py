"""Start-up time of the command line: ``epid --help`` and a usage error (``epid tune
--D2 0``, refused by its range before any numerical import), as a user's shell runs them.

Run: python bench/bench_startup.py [N] [SOURCE_TREE ...]   (target: under 150 ms on an idle
machine). CPU time (user + system) is printed beside the wall time: it is what a busy machine
disturbs least. With source trees (e.g. an older checkout unpacked with ``git archive``), each is
timed in turn, interleaved, through PYTHONPATH, so that load on the machine hits all alike.
"""

from __future__ import annotations

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CODE = "import sys; from epid.cli import main; main()"
CASES = (("epid --help", ["--help"]), ("epid tune --D2 0 (refused)", ["tune", "--D2", "0"]))


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
    trees = [str(Path(t).resolve()) for t in sys.argv[2:]] or [
        str(Path(__file__).resolve().parent.parent)
    ]
    neutral = tempfile.mkdtemp()  # not a source tree: 'python -c' puts the cwd first on sys.path
    for label, args in CASES:
        times: dict[str, list[float]] = {t: [] for t in trees}
        cpu: dict[str, list[float]] = {t: [] for t in trees}
        for _ in range(n):
            for tree in trees:
                env = dict(os.environ, PYTHONPATH=tree)
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-c", CODE, *args], env=env, capture_output=True, cwd=neutral
                )
                times[tree].append(time.perf_counter() - t0)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[tree].append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
        for tree, ts in times.items():
            print(
                f"{label:28s} {tree}: wall median {statistics.median(ts) * 1e3:5.0f} ms "
                f"(min {min(ts) * 1e3:4.0f}), CPU median {statistics.median(cpu[tree]) * 1e3:4.0f}"
                f" ms ({n} runs)"
            )


if __name__ == "__main__":
    main()
