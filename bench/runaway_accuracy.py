"""Accuracy of F_c from the run-away after breakaway (``epid breakaway``, issue 10 part 4).

On the rig family of tests/rigs.py (F_c/F_s 0.55-0.9, v_s 5-40 mm/s, k_f 30-120 N s/m,
m 0.6-7 kg, T_p 0.08-0.3 s, delay 0-25 ms; both loads, both directions), for the tuning
seeds (0-19, on which runaway.WINDOW, HALF_WINDOW and PLATEAU were chosen) and the
validation seeds (100-139), and for what the project knows:

- known: v_s and k_f identified (the truth; the interval covers v_s +-25 %, k_f +-10 %);
- default v_s: the project's v_s is 20 mm/s whatever the rig's (interval: 5-40 mm/s);
- default v_s, k_f: also k_f = 65 N s/m whatever the rig's (interval: 32.5-130 N s/m).

Each with friction that differs by direction (F_s and F_c +-10 %) as well. Prints the bias,
rms and worst error of F_c (N and %), the 95 % intervals' coverage and median width, and
the asymmetry's error and coverage.

Run: ``python bench/runaway_accuracy.py``.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from epid.identify.breakaway import find_breakaways  # noqa: E402
from epid.identify.runaway import Slide  # noqa: E402
from tests.rigs import TUNING, VALIDATION, ramp_arrays, rig, simulate  # noqa: E402


def one(seed: int, loaded: bool, vs_default: bool, kf_default: bool, asym: float):
    project, delay = rig(seed, asym)
    log = simulate("ramp", project, loaded, seed, delay, u_hold=0.0)
    a = ramp_arrays(project, log)
    fr, pl = project.friction(loaded), project.plant
    slide = Slide.for_values(
        project.moving_mass(loaded), 65.0 if kf_default else pl.k_f,
        0.02 if vs_default else fr.v_s, fr.delta, vs_known=not vs_default,
        kf_known=not kf_default,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = find_breakaways(
            a["t"], a["u_A"], a["u_B"], a["p_A"], a["p_B"], a["x"], A=pl.A,
            quantum=1 / (pl.K_AD * pl.K_m), stroke=pl.stroke, slide=slide,
        )  # fmt: skip
    rows = []
    for d in (1, -1):
        r, truth = res.coulomb(d), fr.coulomb(d)
        if r is None:
            rows.append(("none",))
            continue
        rows.append(("F_c", r.F_c - truth, r.F_c / truth - 1, r.ci[0] <= truth <= r.ci[1],
                     r.ci[1] - r.ci[0]))  # fmt: skip
    A = res.asymmetry()
    if A is not None:
        rows.append(("asym", A.asym - fr.F_c_asym, A.ci[0] <= fr.F_c_asym <= A.ci[1]))
    return rows


def main() -> None:
    print("F_c from the run-away: error (estimate - truth), 95 % coverage, interval width")
    head = ("seeds", "knows", "asym", "n", "none", "bias N", "rms N", "max N", "max %",
            "cover", "width N", "asym rms N", "asym cover")  # fmt: skip
    print("  ".join(f"{h:>10}" for h in head))
    cases = (("known", False, False), ("default v_s", True, False),
             ("default v_s,k_f", True, True))  # fmt: skip
    for label, seeds in (("0-19 tune", TUNING), ("100-139 val", VALIDATION)):
        for what, vs_d, kf_d in cases:
            for asym in (0.0, 0.1):
                fc, asy, none = [], [], 0
                for seed in seeds:
                    for loaded in (False, True):
                        for row in one(seed, loaded, vs_d, kf_d, asym):
                            if row[0] == "none":
                                none += 1
                            elif row[0] == "F_c":
                                fc.append(row[1:])
                            else:
                                asy.append(row[1:])
                e, a = np.array(fc, dtype=float), np.array(asy, dtype=float)
                rms, a_rms = np.sqrt(np.mean(e[:, 0] ** 2)), np.sqrt(np.mean(a[:, 0] ** 2))
                cells = (label, what, f"{asym:.0%}", len(e) + none, none,
                         f"{e[:, 0].mean():+.3f}", f"{rms:.3f}", f"{np.abs(e[:, 0]).max():.3f}",
                         f"{100 * np.abs(e[:, 1]).max():.2f}", f"{e[:, 2].mean():.3f}",
                         f"{np.median(e[:, 3]):.2f}", f"{a_rms:.3f}",
                         f"{a[:, 1].mean():.3f}")  # fmt: skip
                print("  ".join(f"{c!s:>10}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
