"""The SIL check: the C closed loop (controller and C plant) against the Python closed loop."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from epid.codegen.toolchain import ToolError, guard, make, not_run, run
from epid.codegen.verdict import Check

if TYPE_CHECKING:
    from epid.params import Plant, Project
    from epid.sim.results import Trajectory

SIL_RMS = 0.5e-3  # m
SIL_REL = 0.05  # metrics


def read_sil_csv(text: str) -> dict[str, np.ndarray]:
    lines = text.strip().splitlines()
    header = lines[0].split(",")
    arr = np.asarray([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    return {h: arr[:, i] for i, h in enumerate(header)}


def sil_trajectory(c: dict[str, np.ndarray], x_ref: np.ndarray, plant: Plant,
                   what: str = "SIL") -> Trajectory:  # fmt: skip
    """The C closed loop's columns (:func:`read_sil_csv`) as a
    :class:`~epid.sim.closedloop.Trajectory`: x the ADC count in m (``plant``'s K_m K_AD),
    x_true the C plant's position, ``x_ref`` the float64 reference; the other columns zero.
    ToolError when the run printed another number of samples than ``x_ref`` has."""
    from epid.sim.closedloop import Trajectory

    n = len(x_ref)
    if len(c["t"]) != n:
        raise ToolError(f"{what} printed {len(c['t'])} samples, expected {n}")
    count = 1.0 / (plant.K_m * plant.K_AD)
    z = np.zeros(n)
    return Trajectory(
        t=c["t"], x_ref=np.asarray(x_ref, float), x=c["adc"] * count, x_true=c["x"],
        dac_a=c["dac_A"], dac_b=c["dac_B"], u_a=z, u_b=z, u_c=z, up_a=z, up_b=z, faults=z,
    )  # fmt: skip


def _close(a: float | None, b: float | None, floor: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return abs(a - b) <= max(SIL_REL * max(abs(a), abs(b)), floor)


def check_sil(work: Path, project: Project, traj: Trajectory) -> Check:
    from epid.sim.closedloop import step_results

    name = "SIL"
    if skipped := not_run(name, "make", "cc"):
        return skipped

    def go() -> Check:
        make("sil_host", work)
        c = read_sil_csv(run(["./sil_host"], work))
        pl = project.plant
        count = 1.0 / (pl.K_m * pl.K_AD)
        n = len(traj.t)
        c_tr = sil_trajectory(c, traj.x_ref, pl)
        rms = float(np.sqrt(np.mean((c["x"] - traj.x_true) ** 2)))
        s_c, s_p = step_results(c_tr), step_results(traj)
        tail = max(1, int(round(0.5 / pl.T)))
        changes = [int(i) for i in np.nonzero(np.diff(traj.x_ref) != 0)[0] + 1] + [n]
        settled = [
            abs(float(np.mean(c_tr.x[i1 - tail : i1]) - np.mean(traj.x[i1 - tail : i1]))) / count
            for i1 in changes[1:]  # the end of every step (the first interval is none)
        ]
        worst: dict[str, float] = {}
        ok_metrics = True
        for key, floor in (
            ("overshoot", 0.5 * count),
            ("settling_time", pl.T),
            ("steady_state_error", 0.5 * count),
        ):
            rel = 0.0
            for a, b in zip(s_c, s_p, strict=True):
                va, vb = getattr(a, key), getattr(b, key)
                ok_metrics &= _close(va, vb, floor)
                if va is not None and vb is not None and max(abs(va), abs(vb)) > 0:
                    rel = max(rel, abs(va - vb) / max(abs(va), abs(vb)))
            worst[f"{key}_rel_diff"] = rel
        identical = bool(
            np.array_equal(c["adc"], np.rint(traj.x / count))
            and np.array_equal(c["dac_A"], traj.dac_a)
            and np.array_equal(c["dac_B"], traj.dac_b)
        )
        v = {
            "rms_position_diff": rms,
            "max_settled_diff": max(settled),
            "steps": len(s_p),
            "identical_trajectory": identical,
            **worst,
        }
        ok = rms <= SIL_RMS and max(settled) <= 1.0 and ok_metrics
        fig = (
            f"RMS {rms * 1e3:.3g} mm, settled within {max(settled):.3g} count, metrics within "
            f"{100 * max(worst.values()):.2g} %" + (" (identical run)" if identical else "")
        )
        units = {"rms_position_diff": "m", "max_settled_diff": "count"}
        units.update({k: "1" for k in worst})
        return Check(name, ok, fig, v, units)

    return guard(name, go)
