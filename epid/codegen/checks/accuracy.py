r"""The accuracy check: does the exported C hold the position on the project's drive?

Back-to-back, SIL and PIL show that the C does what the Python reference does; this check
shows whether the loop works. The exported controller (the same ``NAME_ctrl.c``) runs in
SIL against the C plant of the project (``NAME_plant.c``: the identified drive, with the
identified valve dead time ``[pressure] theta`` and the simulator's sensor noise) on
:func:`moves`: the paper's Figure 8 (150 -> 350 -> 150 mm) and then eight moves of 3-200 mm
spread evenly on a log scale in random directions (:func:`epid.sim.rigs.move_plan` of seed
:data:`SEED`, the rig-family bench's plan), each held 4 s unloaded and 8 s loaded
(:data:`epid.rigloop.HOLD`), for the load of the export.

Every move is judged as the rig-family bench judges it (:func:`epid.sim.closedloop.
step_results`, README "Definitions of the metrics"):

- **overshoot** beyond the target at most ``[target] tolerance`` (default the paper's 1 mm);
- **settled error**, the largest |x - x_ref| over the hold's last 0.5 s, at most the
  tolerance;
- **quiet at rest**: both valves vented over the hold's whole last 0.5 s, in at least
  :data:`QUIET_MIN` of the holds (a valve that keeps switching at rest wears the valves and
  is what a hunting loop does).

The check passes when every move is within the tolerance and the holds are quiet; its
figure gives the worst overshoot, the worst settled error (and on which move), the share
of quiet holds and the 2 % settling time of the largest move. On a stroke shorter than
400 mm the plan is scaled by stroke / 500 mm.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from epid.codegen.verdict import Check
    from epid.laws.registry import LawParams
    from epid.params import Project
    from epid.sim.plant import SimConfig
    from epid.sim.results import Trajectory

__all__ = ["QUIET_MIN", "SEED", "AccuracyExperiment", "Accuracy", "check_accuracy", "moves"]

#: The seed of the move plan and of the sensor noise (the rig family's design seed 0).
SEED = 0
#: The least share of holds with both valves vented at rest.
QUIET_MIN = 0.9


def moves(stroke: float) -> tuple[float, tuple[float, ...]]:
    """(start, targets) [m] of the check's moves on a cylinder of ``stroke`` [m].

    Parameters
    ----------
    stroke : float, m
        The cylinder's stroke; below 0.4 m the plan (made for 500 mm) is scaled by
        stroke / 0.5 m.

    Returns
    -------
    (float, tuple of float), m
        The start (0.15 m, scaled as the plan) and the targets in order: Figure 8, then the
        eight moves of :func:`epid.rigs.family.move_plan` (seed :data:`SEED`).
    """
    from epid.rigs.family import move_plan

    if stroke >= 0.4:
        return 0.15, move_plan(SEED, stroke)
    k = stroke / 0.5
    return 0.15 * k, tuple(k * t for t in move_plan(SEED))


@dataclass(frozen=True)
class AccuracyExperiment:
    """The check's moves as an ``export_c`` experiment: ``x0`` for one sample, then each
    target for ``hold`` s; the drive's valve dead time ``valve_delay`` [s]."""

    x0: float
    targets: tuple[float, ...]
    hold: float
    valve_delay: float
    seed: int = SEED
    noise: bool = True

    @classmethod
    def of(cls, project: Project, loaded: bool) -> AccuracyExperiment:
        from epid.rigs.loop import HOLD

        x0, targets = moves(project.plant.stroke)
        return cls(x0, targets, HOLD[loaded], float(project.pressure.theta))

    def reference(self, project: Project) -> np.ndarray:
        per = int(round(self.hold / project.plant.T))
        return np.concatenate([[self.x0], np.repeat(np.asarray(self.targets, float), per)])

    def config(self) -> SimConfig:
        from epid.sim.plant import SimConfig

        return SimConfig(seed=self.seed, noise=self.noise, valve_delay=self.valve_delay)


@dataclass(frozen=True)
class Accuracy:
    """The figures of one run (SI): per move its size, overshoot, settled error, settling
    time and quiet share; the judgement against ``tolerance``."""

    sizes: tuple[float, ...]
    overshoot: tuple[float, ...]
    settled_error: tuple[float, ...]
    settling_time: tuple[float | None, ...]
    quiet: tuple[float, ...]
    tolerance: float

    @property
    def within(self) -> tuple[bool, ...]:
        return tuple(o <= self.tolerance and abs(e) <= self.tolerance
                     for o, e in zip(self.overshoot, self.settled_error, strict=True))  # fmt: skip

    @property
    def quiet_share(self) -> float:
        return float(np.mean([q >= 1.0 for q in self.quiet]))

    @property
    def passed(self) -> bool:
        return all(self.within) and self.quiet_share >= QUIET_MIN

    def largest_move_settling(self) -> float | None:
        return self.settling_time[int(np.argmax(self.sizes))]


def evaluate(traj: Trajectory, x0: float, tolerance: float) -> Accuracy:
    """The :class:`Accuracy` of a closed-loop run (a Trajectory) that starts at ``x0``."""
    from epid.sim.closedloop import step_results

    steps = step_results(traj)
    before = [x0] + [s.x_ref for s in steps[:-1]]
    return Accuracy(
        sizes=tuple(abs(s.x_ref - b) for s, b in zip(steps, before, strict=True)),
        overshoot=tuple(s.overshoot for s in steps),
        settled_error=tuple(s.steady_state_error for s in steps),
        settling_time=tuple(s.settling_time for s in steps),
        quiet=tuple(s.quiet for s in steps),
        tolerance=float(tolerance),
    )


def figure(acc: Accuracy) -> str:
    """``10/10 moves within 1 mm (worst 0.59 mm), quiet 100 %, 200 mm move settles in 1.18 s``
    (failed: the worst move and the hunting first)."""
    worst = [max(o, abs(e)) for o, e in zip(acc.overshoot, acc.settled_error, strict=True)]
    i = int(np.argmax(worst))
    what = "overshoot" if acc.overshoot[i] >= abs(acc.settled_error[i]) else "settled error"
    settle = acc.largest_move_settling()
    quiet = f"quiet {100 * acc.quiet_share:.0f} %"
    if acc.quiet_share < QUIET_MIN:
        quiet += " (valves busy at rest: hunting)"
    return (
        f"{sum(acc.within)}/{len(acc.sizes)} moves within {acc.tolerance * 1e3:g} mm (worst "
        f"{worst[i] * 1e3:.3g} mm {what}, {acc.sizes[i] * 1e3:.3g} mm move), {quiet}, "
        f"{max(acc.sizes) * 1e3:.0f} mm move settles "
        + ("never" if settle is None else f"in {settle:.3g} s")
    )


def check_accuracy(work: Path, project: Project, params: LawParams, prefix: str,
                   loaded: bool) -> Check:  # fmt: skip
    """The accuracy check (module docstring) on the controller ``params`` of the export in
    ``work`` (its ``NAME_ctrl.c`` is the one compiled).

    Parameters
    ----------
    work : Path
        The build folder holding the export's files (the checks' temporary copy).
    project : Project
        The drive: its plant (T [s], stroke [m]), pressure lag (dead time theta [s]) and
        ``[target]`` settings.
    params : LawParams
        The law's exported parameters (gains, T [s], limits).
    prefix : str
        The C names' prefix (``PREFIX_ctrl.c``).
    loaded : bool
        The load case of the export (the load mass on the simulated drive).

    Returns
    -------
    Check
        Passed or failed with its figure; "not run" (``passed`` None, ``missing`` set) when
        a tool is missing; failed with the tool's message when a tool fails
        (:func:`epid.codegen.toolchain.guard`).
        Its values: per move size, overshoot, settled error [m], settling time [s] and
        quiet share, with the worst of each.
    """
    from epid.codegen.checks.sil import read_sil_csv, sil_trajectory
    from epid.codegen.export import render, sil_spec
    from epid.codegen.toolchain import guard, make, not_run, run
    from epid.codegen.verdict import Check
    from epid.params import Target

    name = "accuracy"
    if skipped := not_run(name, "make", "cc"):
        return skipped
    target = getattr(project, "target", None) or Target()

    def go() -> Check:
        exp = AccuracyExperiment.of(project, loaded)
        ref = exp.reference(project)
        config = exp.config()
        sil = replace(sil_spec(exp, ref), x0=exp.x0, noise=config.noise, seed=config.seed)
        files = render(project, loaded, prefix, params=params, config=config, sil=sil,
                       b2b_ops=[], command="epid export-c --check (accuracy)")  # fmt: skip
        folder = work / "accuracy"
        folder.mkdir(exist_ok=True)
        for n in (f"{prefix}_plant.h", f"{prefix}_plant.c", "sil_main.c"):
            (folder / n).write_text(files.files[n], encoding="utf-8")
        for n in (f"{prefix}_ctrl.h", f"{prefix}_ctrl.c", "Makefile"):
            (folder / n).write_text((work / n).read_text(encoding="utf-8"), encoding="utf-8")
        make("sil_host", folder)
        c = read_sil_csv(run(["./sil_host"], folder))
        traj = sil_trajectory(c, ref, project.plant, "the accuracy run")
        acc = evaluate(traj, exp.x0, target.tolerance)
        settle = acc.largest_move_settling()
        v = {
            "moves": len(acc.sizes),
            "within": int(sum(acc.within)),
            "tolerance": acc.tolerance,
            "max_overshoot": max(acc.overshoot),
            "max_settled_error": max(abs(e) for e in acc.settled_error),
            "quiet_share": acc.quiet_share,
            "quiet_min": QUIET_MIN,
            "largest_move": max(acc.sizes),
            "largest_move_settling_time": settle,
            "valve_delay": exp.valve_delay,
            "per_move": [
                {"size": s, "overshoot": o, "settled_error": e, "settling_time": t, "quiet": q}
                for s, o, e, t, q in zip(
                    acc.sizes,
                    acc.overshoot,
                    acc.settled_error,
                    acc.settling_time,
                    acc.quiet,
                    strict=True,
                )
            ],  # fmt: skip
        }
        units = {"moves": "1", "within": "1", "tolerance": "m", "max_overshoot": "m",
                 "max_settled_error": "m", "quiet_share": "1", "quiet_min": "1",
                 "largest_move": "m", "largest_move_settling_time": "s", "valve_delay": "s",
                 "per_move.size": "m", "per_move.overshoot": "m",
                 "per_move.settled_error": "m", "per_move.settling_time": "s",
                 "per_move.quiet": "1"}  # fmt: skip
        return Check(name, acc.passed, figure(acc), v, units)

    return guard(name, go)
