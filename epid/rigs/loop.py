r"""The closed loop on a rig: the controller identified on it, the plant its truth.

The controller is the one ``epid export-c`` writes (:func:`epid.codegen.export.export_c`)
from the rig's IDENTIFIED project (:mod:`epid.rigs.identify`), a law of
:data:`epid.laws.registry.LAWS` chosen by name plus any parameter overrides; the plant is the
C build of the simulator (``NAME_plant.c``) with the rig's TRUE parameters and its valve
delay. ``sil_main.c`` runs the rig's moves (:func:`epid.rigs.family.move_plan`) as a
piecewise-constant reference: Figure 8's 150 -> 350 -> 150 mm, then moves of 3-200 mm both
ways, each held :data:`HOLD` s (4 s unloaded, 8 s loaded). :func:`run_c` compiles and runs
it (``make sil_host``, gcc/cc and make); :func:`run_python` runs the same loop with the
Python reference controller and :class:`epid.sim.plant.Drive`
(:func:`epid.sim.closedloop.run_loop`), for debugging; both give an
:class:`epid.sim.closedloop.Trajectory`, and the C and Python DAC sequences agree bit for bit
(tests/test_rigs.py), the standard of ``epid export-c``'s SIL check.

The per-move metrics are :func:`epid.sim.closedloop.step_results` (overshoot, the settled
error over the hold's last 0.5 s, 2 % settling time, valves quiet at rest), made into
:class:`epid.rigs.stats.MoveRecord` rows by :func:`moves_of`.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from epid.errors import EpidError
from epid.params import Project
from epid.procs import run_tool
from epid.rigs.family import Rig, move_plan, noise_seed
from epid.rigs.stats import MoveRecord
from epid.sim.closedloop import Trajectory, step_results
from epid.sim.plant import SimConfig

__all__ = [
    "HOLD", "LawSpec", "MoveExperiment", "ToolFailed", "experiment", "moves_of", "run_c",
    "run_python",
]  # fmt: skip

#: seconds each move is held, unloaded and loaded (issue 10)
HOLD = {False: 4.0, True: 8.0}
X0 = 0.15  # m, where every run starts (Figure 8's lower level)


@dataclass(frozen=True)
class LawSpec:
    """A law of :data:`epid.laws.registry.LAWS` by name, with parameter overrides.

    name : str         the law (its parameters' ``law``)
    overrides : tuple  (field, value) pairs passed to the law's ``from_project``
    label : str        how reports name it (default: the name, plus the overrides)
    """

    name: str
    overrides: tuple[tuple[str, Any], ...] = ()
    label: str = ""

    @classmethod
    def of(cls, law: str | LawSpec, **overrides: Any) -> LawSpec:
        if isinstance(law, LawSpec):
            return law
        return cls(law, tuple(sorted(overrides.items())))

    @property
    def title(self) -> str:
        if self.label:
            return self.label
        extra = ", ".join(f"{k}={v!r}" for k, v in self.overrides)
        return self.name + (f" ({extra})" if extra else "")

    def kwargs(self) -> dict[str, Any]:
        return {"law": self.name, **dict(self.overrides)}


@dataclass(frozen=True)
class MoveExperiment:
    """The rig's moves as an ``export_c`` experiment (see its docstring): the reference
    starts at ``x0`` for one sample, then each target of ``targets`` for ``hold`` s."""

    targets: tuple[float, ...]
    hold: float
    seed: int = 0
    noise: bool = True
    x0: float = X0

    def reference(self, project: Project) -> np.ndarray:
        per = int(round(self.hold / project.plant.T))
        return np.concatenate([[self.x0], np.repeat(np.asarray(self.targets, float), per)])

    def config(self) -> SimConfig:
        return SimConfig(seed=self.seed, noise=self.noise)


def experiment(rig: Rig, loaded: bool) -> tuple[MoveExperiment, SimConfig]:
    """The rig's move experiment and the simulator settings of its true plant.

    Parameters
    ----------
    rig : Rig
        The rig (its seed gives the moves and the noise seed).
    loaded : bool
        With the load: holds of ``HOLD[True]`` s.

    Returns
    -------
    MoveExperiment, SimConfig
        The reference schedule, and the true plant's settings (its valve delay, noise).
    """
    seed = noise_seed(rig.seed, "loop_loaded" if loaded else "loop")
    exp = MoveExperiment(move_plan(rig.seed), HOLD[loaded], seed=seed)
    return exp, rig.config(seed=seed)


def _spec(law: str | LawSpec, overrides: Mapping[str, Any] | None) -> LawSpec:
    return LawSpec.of(law, **(overrides or {}))


def run_python(
    rig: Rig,
    identified: Project,
    law: str | LawSpec,
    loaded: bool,
    overrides: Mapping[str, Any] | None = None,
) -> Trajectory:
    """The closed loop in Python: the reference controller from ``identified`` on the
    rig's true :class:`~epid.sim.plant.Drive` (for debugging a rig).

    Parameters
    ----------
    rig : Rig
        The rig: its truths are the plant.
    identified : Project
        The project the chain identified on it: the controller's.
    law : str or LawSpec
        A law of :data:`epid.laws.registry.LAWS`, or one with overrides.
    loaded : bool
        The load case.
    overrides : mapping, optional
        More overrides of the law's parameters (with a law given by name).

    Returns
    -------
    Trajectory
        The run, one row a sample (``epid.sim.closedloop.run_loop``).
    """
    from epid.sim.closedloop import run_loop

    spec = _spec(law, overrides)
    exp, cfg = experiment(rig, loaded)
    truth = rig.project()
    ref = exp.reference(truth)
    return run_loop(truth, loaded, ref, cfg, x0=exp.x0, tuned=identified, **spec.kwargs())


def run_c(
    rig: Rig,
    identified: Project,
    law: str | LawSpec,
    loaded: bool,
    overrides: Mapping[str, Any] | None = None,
    work: Path | None = None,
) -> Trajectory:
    """The closed loop in C: ``export_c`` of ``identified`` with the rig's truth as the
    plant, built with its Makefile (``make sil_host``) and run.

    Parameters
    ----------
    rig, identified, law, loaded, overrides
        As for :func:`run_python`.
    work : Path, optional
        The folder to export into (default: a temporary one, removed).

    Returns
    -------
    Trajectory
        The C run's t, x (the ADC count in m), x_true and the DACs; x_ref is the float64
        reference; the other columns are zero.

    Raises
    ------
    ToolFailed
        make or the SIL program failed (an :class:`~epid.errors.EpidError`).
    """
    from epid.codegen.export import export_c, write

    spec = _spec(law, overrides)
    exp, cfg = experiment(rig, loaded)
    truth = rig.project()
    ex, _ = export_c(
        identified, loaded, "epid", experiment=exp, plant=truth, plant_config=cfg,
        python_run=False, command=f"epid.rigs.loop rig {rig.seed}", project_name="identified",
        **spec.kwargs(),
    )  # fmt: skip
    ref = exp.reference(truth)
    with tempfile.TemporaryDirectory(prefix=f"epid-sil{rig.seed}-") as tmp:
        folder = Path(work) if work is not None else Path(tmp)
        write(ex, folder, force=True)
        text = _make_and_run(folder)
    return _trajectory(text, ref, truth)


class ToolFailed(EpidError):
    """The C build or run of the closed loop failed (the message has the tool's output)."""


def _make_and_run(folder: Path) -> str:
    for cmd in (["make", "-s", "sil_host"], ["./sil_host"]):
        res = run_tool(cmd, folder, 600)  # its own process group, killed on an interrupt
        if res.returncode != 0:
            tail = (res.stderr or res.stdout).strip().splitlines()[-5:]
            raise ToolFailed(f"{' '.join(cmd)} in {folder}: exit {res.returncode}: " +
                             " | ".join(tail))  # fmt: skip
    return res.stdout


def _trajectory(text: str, ref: np.ndarray, truth: Project) -> Trajectory:
    """The SIL's CSV (t,r,x,adc,dac_A,dac_B) as a Trajectory; x_ref is ``ref`` (float64)."""
    body = text.split("\n", 1)[1].strip().replace("\n", ",")
    arr = np.fromstring(body, sep=",").reshape(-1, 6)
    if len(arr) != len(ref):
        raise ToolFailed(f"the SIL printed {len(arr)} samples, expected {len(ref)}")
    pl = truth.plant
    z = np.zeros(len(ref))
    return Trajectory(
        t=arr[:, 0], x_ref=np.asarray(ref, float), x=arr[:, 3] / (pl.K_m * pl.K_AD),
        x_true=arr[:, 2], dac_a=arr[:, 4], dac_b=arr[:, 5], u_a=z, u_b=z, u_c=z, up_a=z,
        up_b=z, faults=z,
    )  # fmt: skip


def moves_of(rig: Rig, law: str, loaded: bool, traj: Trajectory) -> list[MoveRecord]:
    """The per-move records of a run (:func:`epid.sim.closedloop.step_results`).

    Parameters
    ----------
    rig : Rig
        The rig the run was on.
    law : str
        The law's title, kept in each record.
    loaded : bool
        The load case.
    traj : Trajectory
        The run (:func:`run_c` or :func:`run_python`).

    Returns
    -------
    list of MoveRecord
        One per reference step, with its nominal size.
    """
    steps = step_results(traj)
    truth = step_results(dataclasses.replace(traj, x=traj.x_true))  # the piston, not the ADC
    before = [float(traj.x_ref[0])] + [s.x_ref for s in steps[:-1]]
    return [MoveRecord.from_step(rig.seed, law, loaded, s, abs(s.x_ref - b), t)
            for s, b, t in zip(steps, before, truth, strict=True)]  # fmt: skip
