"""--save under SIGKILL and under simultaneous runs, with the real CLI (issue 12).

    python bench/bench_project_save.py [--kills N] [--pairs N]

1. ``--kills``: starts ``epid calibrate data/calibration.csv --save`` on a hand-written
   project and SIGKILLs it at a random moment of its run (0 .. 1.2 times the time one run
   takes), N times; after each kill the file must parse and be either the old text or a
   complete save (never partial), with the user's comments.
2. ``--pairs``: starts ``epid calibrate --save`` and ``epid hysteresis --save`` at the same
   moment on the same project, N times; both updates must be in the file afterwards.

Prints the counts. tests/test_projectfile.py runs the same checks on the save function
itself, forked (240 kills, 120 pairs), in seconds; this runs the whole command.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
EPID = [sys.executable, "-m", "epid"]
HAND = """\
# my rig
[plant]
A = 1.767e-4   # 15 mm bore

[transducer]
gain = 250000.0   # the data sheet's
offset = -250000.0
"""


def _cmd(what: str, project: Path) -> list[str]:
    if what == "calibrate":
        return [*EPID, "calibrate", str(DATA / "calibration.csv"), "--save", "--project",
                str(project)]  # fmt: skip
    return [*EPID, "hysteresis", str(DATA / "sweep.csv"), "--valve", "A", "--save",
            "--project", str(project)]  # fmt: skip


def kills(n: int, folder: Path, rng: random.Random) -> tuple[int, int, int]:
    f = folder / "epid.toml"
    f.write_text(HAND)
    t0 = time.perf_counter()
    subprocess.run(_cmd("calibrate", f), capture_output=True, check=True)
    span = time.perf_counter() - t0
    intact = changed = 0
    for _ in range(n):
        f.write_text(HAND)
        p = subprocess.Popen(_cmd("calibrate", f), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)  # fmt: skip
        time.sleep(rng.uniform(0.0, 1.2 * span))
        p.send_signal(signal.SIGKILL)
        p.wait()
        text = f.read_text()
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError:
            continue
        whole = text == HAND or "transducer.gain" in data.get("sources", {})
        intact += whole and "# the data sheet's" in text
        changed += text != HAND
    return n, intact, changed


def pairs(n: int, folder: Path) -> tuple[int, int]:
    f = folder / "pairs.toml"
    lost = 0
    for _ in range(n):
        f.write_text(HAND)
        procs = [subprocess.Popen(_cmd(w, f), stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
                 for w in ("calibrate", "hysteresis")]  # fmt: skip
        for p in procs:
            p.wait()
        src = tomllib.loads(f.read_text()).get("sources", {})
        lost += ("transducer.gain" not in src) + ("valve.width" not in src)
    return n, lost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=40)
    ap.add_argument("--pairs", type=int, default=20)
    args = ap.parse_args()
    rng = random.Random(1)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        os.chdir(folder)
        n, intact, changed = kills(args.kills, folder, rng)
        print(f"SIGKILL during 'epid calibrate --save': {n} kills, file parses and is old or "
              f"new in {intact}, a complete save had landed in {changed}")  # fmt: skip
        n, lost = pairs(args.pairs, folder)
        print(
            f"simultaneous 'calibrate --save' + 'hysteresis --save': {n} pairs, {lost} updates lost"
        )


if __name__ == "__main__":
    main()
