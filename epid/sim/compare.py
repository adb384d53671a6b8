r"""Two or more controllers on the same simulated experiment (``epid compare``, issue 22).

A comparison runs each :class:`Controller` (a law of :mod:`epid.laws.registry`, made from a
project, with I-PD gains of its own or the project's, for a load case) on the SAME drive
(the plant project, with the controller's load) against the SAME reference with the SAME
simulator settings and noise seed, so that what differs between the rows is the
controller alone. The experiments (:data:`EXPERIMENTS`):

- ``square``: the paper's Figure 8, the square wave of ``epid simulate square``
  (:func:`epid.sim.closedloop.square_wave`; 150 <-> 350 mm, period 8 s, 16 s), with the
  simulator's default settings: a controller's figures here are exactly those of
  ``epid simulate square`` with its law, load and seed;
- ``moves``: the rig family's moves, as the accuracy check of ``epid export-c --check``
  runs them (:class:`epid.codegen.checks.accuracy.AccuracyExperiment`: Figure 8's 150 -> 350 ->
  150 mm, then the eight moves of 3-200 mm of :func:`epid.sim.rigs.move_plan`, held 4 s
  unloaded and 8 s loaded, with the project's valve dead time ``[pressure] theta``).

The figures of each run are those the rest of epid reports, computed by the same
functions (README, "Definitions of the metrics"): per step
:func:`epid.sim.closedloop.step_results`, their maxima :func:`epid.sim.closedloop.summary`
(``max_overshoot``, ``max_steady_state_error`` (the settled error), ``max_settling_time``
(2 %, None when a step never settles)), the accuracy check's judgement
:func:`epid.codegen.checks.accuracy.evaluate` (``quiet_share``, the share of holds with both
valves vented over their whole last 0.5 s; ``within``, the moves with overshoot and
settled error both within 1 mm), and the back-to-back check's count of valve switches
(:func:`epid.codegen.check.sequence_figures`: reversals between driving valve A and
driving valve B, samples with both vented skipped).

Pure: projects and arrays in, a frozen :class:`Comparison` out; no printing, no files.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from epid.errors import DataError, UsageError
from epid.params import Project
from epid.sim.closedloop import STEP_UNITS, StepResult, Trajectory, run_loop, summary
from epid.sim.plant import SimConfig
from epid.tuning.gains import GAINS

__all__ = [
    "EXPERIMENTS",
    "MAX_CONTROLLERS",
    "MAX_SIMULATED",
    "TOLERANCE",
    "Comparison",
    "Controller",
    "Gains",
    "Metrics",
    "Run",
    "compare",
    "controllers",
    "reference",
]

#: The experiments a comparison runs (module docstring).
EXPERIMENTS = ("square", "moves")
#: The most controllers of one comparison (a figure of more is unreadable).
MAX_CONTROLLERS = 8
#: s, the most simulated time of one comparison, summed over its runs, what one
#: ``epid simulate square --duration 3600`` may take: measured, the worst legal case (eight
#: adaptive runs of 450 s with --plot, the slowest law) took 19 s of CPU and 157 MB.
MAX_SIMULATED = 3600.0
#: m, the band a move must stay within (the paper's +/-1 mm; the accuracy check's default
#: ``[target] tolerance``).
TOLERANCE = 1e-3


@dataclass(frozen=True)
class Gains:
    """I-PD gains given for a comparison: numbers, or another project's ``[controller.*]``.

    label : str                  how the rows name them (``K_R 10.45, T_1 0.138 s, ...``)
    values : tuple or None       (K_R [V/V], T_1 [s], T_D [s]) for every load case
    project : Project or None    else the gains of this project, per load case
    """

    label: str
    values: tuple[float, float, float] | None = None
    project: Project | None = None

    @classmethod
    def of(cls, K_R: float, T_1: float, T_D: float) -> Gains:
        """Gains by their numbers, labelled by them."""
        return cls(f"K_R {K_R:.4g}, T_1 {T_1:.4g} s, T_D {T_D:.4g} s", (K_R, T_1, T_D))

    def values_for(self, loaded: bool) -> tuple[float, float, float]:
        """(K_R, T_1, T_D) for the load case (SI)."""
        if self.values is not None:
            return self.values
        assert self.project is not None
        c = self.project.controller(loaded)
        return c.K_R, c.T_1, c.T_D

    def apply(self, project: Project, loaded: bool) -> Project:
        """``project`` with these gains in its ``[controller.*]`` section of the load case
        (checked as a project file's values are; a bad one is a UsageError)."""
        section = "controller.loaded" if loaded else "controller.unloaded"
        values = dict(zip(GAINS, self.values_for(loaded), strict=True))
        try:
            return project.updated(section, values, source=f"epid compare --gains {self.label}")
        except DataError as exc:
            raise UsageError(str(exc)) from None


@dataclass(frozen=True)
class Controller:
    """One controller of a comparison.

    label : str         how the rows, the legend and ``--json`` name it (unique)
    law : str           a law of :data:`epid.laws.registry.LAWS`
    project : Project   what the law's parameters are made from (gains applied)
    loaded : bool       the load case: its parameters, and the drive with the load mass
    source : str        the project's name (its file, or the paper's defaults)
    gains : Gains       the gains given for it (None: the project's own)
    name : str          the label without the load case (the same controller under
                        both loads has one name)
    """

    label: str
    law: str
    project: Project
    loaded: bool
    source: str = ""
    gains: Gains | None = None
    name: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Its description (SI): label, law, load, project and the I-PD gains it runs
        (None for a law without them)."""
        from epid.laws.registry import get

        gains = None
        if get(self.law).gains:
            c = self.project.controller(self.loaded)
            gains = {"K_R": c.K_R, "T_1": c.T_1, "T_D": c.T_D}
        return {"label": self.label, "name": self.name, "law": self.law,
                "loaded": self.loaded, "project": self.source, "gains": gains}  # fmt: skip


def controllers(
    laws: Sequence[str],
    projects: Sequence[tuple[str, Project]],
    gains: Sequence[Gains] = (),
    loads: Sequence[bool] = (False,),
    prepare: Callable[[Project, bool], Project] | None = None,
) -> tuple[Controller, ...]:
    """Every combination of ``laws`` x ``gains`` x ``projects`` x ``loads``, labelled.

    ``gains`` apply to the laws that run I-PD gains (``Law.gains``); a law without them
    is one controller whatever the gains. ``projects`` are (name, project) pairs;
    ``prepare(project, loaded)`` makes a project's gains fit it before a law that runs
    them uses it (the CLI's retune of stale gains), once per project and load. A label names what
    varies between the controllers (the law, the gains, the project, the load), and
    ``#2``, ``#3`` tell equal ones apart.

    Parameters
    ----------
    laws : Sequence[str]
        Names of laws of :data:`epid.laws.registry.LAWS`.
    projects : Sequence[tuple[str, Project]]
        (name, project) pairs the controllers are made from.
    gains : Sequence[Gains]
        I-PD gains to apply to each project for the laws that run them; empty: the
        projects' own.
    loads : Sequence[bool]
        The load cases (False: unloaded, True: loaded).
    prepare : Callable[[Project, bool], Project] | None
        Fits a project's gains to it for a load case before a law that runs gains uses it;
        None: the projects as given.

    Returns
    -------
    tuple[Controller, ...]
        The controllers, uniquely labelled, in the order laws, gains, projects, loads.

    Raises
    ------
    UsageError
        Gains given but no law runs them; fewer than two controllers, or more than
        :data:`MAX_CONTROLLERS`.
    """
    from epid.laws.registry import LAWS, get

    entries = [get(law) for law in laws]
    if gains and not any(e.gains for e in entries):
        with_gains = " or ".join(n for n, e in LAWS.items() if e.gains)
        raise UsageError(f"--gains: {', '.join(laws)} runs no I-PD gains; add --law {with_gains}")
    prepared: dict[tuple[int, bool], Project] = {}

    def project_for(j: int, loaded: bool) -> Project:
        if (j, loaded) not in prepared:
            p = projects[j][1]
            prepared[j, loaded] = prepare(p, loaded) if prepare else p
        return prepared[j, loaded]

    cases = []
    for entry in entries:
        for g in (gains or [None]) if entry.gains else [None]:
            for j, (name, _) in enumerate(projects):
                for loaded in loads:
                    # only a law that runs the gains needs them fitted (the retune's note)
                    proj = project_for(j, loaded) if entry.gains else projects[j][1]
                    if g is not None:
                        proj = g.apply(proj, loaded)
                    cases.append(Controller("", entry.name, proj, loaded, name, g))
    n = len(cases)
    if n < 2:
        raise UsageError(
            f"compare needs two or more controllers, got {n}: give two laws (--law "
            "adaptive,paper), gains (--gains twice), projects (--project twice) or "
            "--both-loads"
        )
    if n > MAX_CONTROLLERS:
        raise UsageError(f"compare: {n} controllers; compare at most {MAX_CONTROLLERS} at once")
    return _labelled(cases)


def _labelled(cases: list[Controller]) -> tuple[Controller, ...]:
    def varies(key: Callable[[Controller], Any]) -> bool:
        return len({key(c) for c in cases}) > 1

    parts: list[Callable[[Controller], str]] = []
    if varies(lambda c: c.law):
        parts.append(lambda c: c.law)
    if any(c.gains is not None for c in cases):
        parts.append(lambda c: c.gains.label if c.gains else "")
    if varies(lambda c: c.source):
        parts.append(lambda c: c.source)
    by_load = varies(lambda c: c.loaded)
    out = []
    seen: dict[tuple[str, bool], int] = {}
    for c in cases:
        name = ", ".join(p for p in (f(c) for f in parts) if p) or c.law
        seen[name, c.loaded] = k = seen.get((name, c.loaded), 0) + 1
        if k > 1:
            name = f"{name} #{k}"
        load = ("loaded" if c.loaded else "unloaded") if by_load else ""
        out.append(replace(c, label=", ".join(x for x in (name, load) if x), name=name))
    return tuple(out)


def reference(
    experiment: str,
    project: Project,
    loaded: bool,
    *,
    duration: float | None = None,
    amplitude: float = 0.1,
    period: float = 8.0,
    seed: int = 0,
    noise: bool = True,
) -> tuple[np.ndarray, float, SimConfig]:
    """The reference [m] (one a sample T), the start x0 [m] and the simulator settings of
    ``experiment`` (module docstring) on ``project`` for the load case.

    Parameters
    ----------
    experiment : str
        ``"square"`` or ``"moves"`` (:data:`EXPERIMENTS`).
    project : Project
        The plant project (its sample time T, stroke, valve dead time).
    loaded : bool
        The load case (the ``moves`` plan holds longer loaded).
    duration : float | None, s
        The run's length; None: the square wave's 16 s, or the whole move plan.
    amplitude : float, m
        The square wave's amplitude (``square`` only).
    period : float, s
        The square wave's period (``square`` only).
    seed : int
        The simulator's noise seed.
    noise : bool
        Simulate sensor noise.

    Returns
    -------
    tuple[numpy.ndarray, float, SimConfig]
        The reference position per sample [m], the start position x0 [m], and the simulator
        settings (with ``seed`` and ``noise``).

    Raises
    ------
    UsageError
        An unknown experiment, or a ``duration`` shorter than two samples.
    """
    if experiment == "square":
        from epid.sim.closedloop import square_wave

        ref, x0 = square_wave(project, amplitude, period, 16.0 if duration is None else duration)
        config = SimConfig(seed=seed, noise=noise)
    elif experiment == "moves":
        from epid.codegen.checks.accuracy import AccuracyExperiment

        exp = AccuracyExperiment.of(project, loaded)
        ref, x0 = exp.reference(project), exp.x0
        if duration is not None:
            ref = ref[: int(round(duration / project.plant.T))]
        config = replace(exp.config(), seed=seed, noise=noise)
    else:
        raise UsageError(f"compare: unknown experiment {experiment!r}; choose "
                         f"{' or '.join(EXPERIMENTS)}")  # fmt: skip
    if ref.size < 2:
        T = project.plant.T
        raise UsageError(
            f"compare: {ref.size} sample(s) of T = {T:g} s has no step; give a --duration "
            f"of at least {2 * T:g} s"
        )
    return ref, x0, config


@dataclass(frozen=True)
class Metrics:
    """One run's figures (SI; module docstring for their definitions).

    max_overshoot : float, m            the largest overshoot of a step
    max_steady_state_error : float, m   the largest |settled error| of a step
    max_settling_time : float|None, s   the slowest 2 % settling (None: a step never settles)
    quiet_share : float, 1              holds with both valves vented over their last 0.5 s
    valve_switches : int                reversals between driving valve A and valve B
    moves : int                         reference steps
    within : int                        steps within the tolerance (overshoot and error)
    steps : tuple of StepResult         per step
    """

    max_overshoot: float
    max_steady_state_error: float
    max_settling_time: float | None
    quiet_share: float
    valve_switches: int
    moves: int
    within: int
    steps: tuple[StepResult, ...] = field(repr=False)

    @classmethod
    def of(cls, traj: Trajectory, x0: float, tolerance: float = TOLERANCE) -> Metrics:
        """The figures of a closed-loop run that starts at ``x0`` [m]."""
        from epid.codegen.checks.accuracy import evaluate
        from epid.codegen.checks.b2b import sequence_figures
        from epid.sim.closedloop import step_results

        steps = step_results(traj)
        s = summary(steps)
        acc = evaluate(traj, x0, tolerance)
        dac = np.column_stack([traj.dac_a, traj.dac_b])
        switches = sequence_figures(dac, 4095)["valve_switches"]  # (4095: its saturation)
        return cls(
            max_overshoot=s["max_overshoot"],
            max_steady_state_error=s["max_steady_state_error"],
            max_settling_time=s["max_settling_time"],
            quiet_share=acc.quiet_share,
            valve_switches=int(switches),
            moves=len(steps),
            within=int(sum(acc.within)),
            steps=tuple(steps),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_overshoot": self.max_overshoot,
            "max_steady_state_error": self.max_steady_state_error,
            "max_settling_time": self.max_settling_time,
            "quiet_share": self.quiet_share,
            "valve_switches": self.valve_switches,
            "moves": self.moves,
            "within": self.within,
            "steps": [s.to_dict() for s in self.steps],
        }

    @staticmethod
    def units() -> dict[str, str]:
        u = {"max_overshoot": "m", "max_steady_state_error": "m", "max_settling_time": "s",
             "quiet_share": "1", "valve_switches": "1", "moves": "1", "within": "1"}  # fmt: skip
        u.update({f"steps.{k}": v for k, v in STEP_UNITS.items()})
        return u


@dataclass(frozen=True)
class Run:
    """One controller on the experiment: its trajectory (one row a sample) and figures."""

    controller: Controller
    trajectory: Trajectory = field(repr=False)
    x0: float
    metrics: Metrics


@dataclass(frozen=True)
class Comparison:
    """The runs of one comparison, in the order of its controllers.

    experiment : str    ``square`` or ``moves``
    plant : str         the drive's project (its file, or the paper's defaults)
    seed : int          the noise seed of every run
    noise : bool        sensor noise on (quantisation always)
    tolerance : float, m  the band of ``within`` and of the figure
    count : float, m    one ADC count of the drive's position, 1 / (K_m K_AD)
    runs : tuple of Run
    """

    experiment: str
    plant: str
    seed: int
    noise: bool
    tolerance: float
    count: float
    runs: tuple[Run, ...]

    @property
    def loads(self) -> tuple[bool, ...]:
        """The load cases of the runs, unloaded first."""
        return tuple(sorted({r.controller.loaded for r in self.runs}))

    def to_dict(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "plant": self.plant,
            "seed": self.seed,
            "noise": self.noise,
            "tolerance": self.tolerance,
            "count": self.count,
            "controllers": [
                {
                    **r.controller.to_dict(),
                    "duration": float(r.trajectory.t[-1] - r.trajectory.t[0]),
                    **r.metrics.to_dict(),
                }
                for r in self.runs
            ],  # fmt: skip
        }

    @staticmethod
    def units() -> dict[str, str]:
        """The unit of every numeric key; a controller's keys as ``controllers.KEY``."""
        u = {"seed": "1", "tolerance": "m", "count": "m"}
        per = {"duration": "s", "gains.K_R": "V/V", "gains.T_1": "s", "gains.T_D": "s",
               **Metrics.units()}  # fmt: skip
        u.update({f"controllers.{k}": v for k, v in per.items()})
        return u


def compare(
    plant: Project,
    cases: Sequence[Controller],
    experiment: str = "square",
    *,
    plant_name: str = "",
    seed: int = 0,
    noise: bool = True,
    duration: float | None = None,
    amplitude: float = 0.1,
    period: float = 8.0,
    tolerance: float = TOLERANCE,
) -> Comparison:
    """Run every controller of ``cases`` on the drive ``plant`` (module docstring).

    Parameters
    ----------
    plant : Project
        The drive every controller runs on (SI), with each controller's load case.
    cases : sequence of Controller
        Two or more (:func:`controllers` makes and labels them).
    experiment : str
        ``square`` (Figure 8) or ``moves`` (the rig family's moves).
    plant_name : str
        How the result names the drive.
    seed, noise : int, bool
        The noise seed of every run; sensor noise on.
    duration : float, s, optional
        The length of each run (default: the experiment's own).
    amplitude, period : float, m and s
        The square wave's.
    tolerance : float, m
        The band of ``within``.

    Returns
    -------
    Comparison

    Raises
    ------
    UsageError
        Fewer than two controllers, an unknown experiment, a run without a step, or more
        than :data:`MAX_SIMULATED` s of simulated time in all.
    """
    if len(cases) < 2:
        raise UsageError(f"compare needs two or more controllers, got {len(cases)}")
    if not math.isfinite(tolerance) or tolerance <= 0:
        raise UsageError(f"compare: tolerance {tolerance!r} m must be positive")
    refs = {
        loaded: reference(experiment, plant, loaded, duration=duration, amplitude=amplitude,
                          period=period, seed=seed, noise=noise)
        for loaded in sorted({c.loaded for c in cases})
    }  # fmt: skip
    T = plant.plant.T
    total = sum(refs[c.loaded][0].size for c in cases) * T
    if total > MAX_SIMULATED:
        raise UsageError(
            f"compare: {len(cases)} runs of {experiment} are {total:.0f} s of simulated time "
            f"in all, more than {MAX_SIMULATED:.0f} s; give a shorter --duration or fewer "
            "controllers"
        )
    runs = []
    for c in cases:
        ref, x0, config = refs[c.loaded]
        tr = run_loop(plant, c.loaded, ref, config, x0=x0, tuned=c.project, law=c.law)
        runs.append(Run(c, tr, x0, Metrics.of(tr, x0, tolerance)))
    name = plant_name or plant.file_name or "the paper's defaults"
    count = 1.0 / (plant.plant.K_m * plant.plant.K_AD)
    return Comparison(experiment, name, seed, noise, tolerance, count, tuple(runs))
