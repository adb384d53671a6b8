"""What a chain run gives: its stages, their results, the exports' verdicts (typed).

A :class:`Stage` is found by its :class:`StageKind` (and its load), never by its display
name: the name (``breakaway --loaded``, ``export-c --law paper --check``) is what the
progress lines, ``--json`` and the report show. :class:`ChainResult` holds the stages in
order, the project as the chain left it and every export's :class:`~epid.codegen.verdict.
Verdict`; :mod:`epid.chain.run` fills it, :mod:`epid.chain.summary` reads it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, TypeAlias

from epid.chain.report import Comparison
from epid.chain.report import Verdict as Row
from epid.params import Project
from epid.sim.results import SquareResult

if TYPE_CHECKING:
    from epid.codegen.verdict import Tally, Verdict
    from epid.sim.compare import Comparison as LawComparison
    from epid.tuning.designs import Designs
    from epid.workflow import Run

__all__ = [
    "Case", "ChainResult", "ClosedLoop", "ControllerVerdict", "Stage", "StageKind",
    "StageResult", "controller_verdict",
]  # fmt: skip

#: What a stage gives (:attr:`Stage.result`); a string, so that naming it imports none of
#: them.
StageResult: TypeAlias = "Run | Designs | ClosedLoop | LawComparison | Verdict | None"


class StageKind(enum.Enum):
    """What a stage does; its value is the command it runs (``epid <value>``)."""

    CALIBRATE = "calibrate"
    HYSTERESIS = "hysteresis"
    FIT_STEP = "fit-step"
    BREAKAWAY = "breakaway"
    FRICTION = "friction"
    TUNE = "tune"
    SIMULATE = "simulate"
    COMPARE = "compare"
    EXPORT = "export-c"


@dataclass
class Stage:
    """One stage's outcome: ``status`` is "done", "skipped" or "failed".

    ``name`` is the stage as shown (progress, ``--json``, the report); ``kind``, ``loaded``
    and ``law`` say which it is (the load case of a breakaway, tune, simulate or export
    stage, False for the others; the law of a simulate or export stage, "" for the
    others). ``result``: an identification's
    :class:`~epid.workflow.Run`, a tune's :class:`~epid.tuning.designs.Designs` (None
    with ``--keep-gains``), a square wave's :class:`ClosedLoop`, the laws compared
    (:class:`epid.sim.compare.Comparison`), an export's checks
    (:class:`epid.codegen.verdict.Verdict`); None when the stage failed or was skipped.
    """

    name: str
    log: Path | None
    status: str
    note: str = ""
    seconds: float = 0.0
    figure: Path | None = None
    result: StageResult = None
    kind: StageKind = field(kw_only=True)
    loaded: bool = field(default=False, kw_only=True)
    law: str = field(default="", kw_only=True)


class Case(NamedTuple):
    """A law (a registry name) and a load case: the key of a closed loop and of an export
    in :class:`ChainResult`."""

    law: str
    loaded: bool

    @property
    def load(self) -> str:
        """``"loaded"`` or ``"unloaded"``."""
        return "loaded" if self.loaded else "unloaded"

    @property
    def label(self) -> str:
        """How ``--json`` and the report name its closed loop: ``"combined law, unloaded"``."""
        return f"{self.law} law, {self.load}"

    @property
    def recommended(self) -> bool:
        """The default law's: the controller to flash (another law's is for comparison)."""
        from epid.laws.registry import DEFAULT_LAW

        return self.law == DEFAULT_LAW

    @property
    def export(self) -> str:
        """The export's case, its folder ``c-<case>``: ``"unloaded"``, ``"loaded-paper"``
        (the load, then ``-<law>`` unless it is the default law)."""
        return self.load + ("" if self.recommended else f"-{self.law}")


@dataclass(frozen=True)
class ClosedLoop(SquareResult):
    """One law's Figure 8 square wave on the simulator, one load case (SI): the figures of
    ``epid simulate square`` (:class:`~epid.sim.results.SquareResult`: the law, each
    step's :class:`~epid.sim.results.StepResult` and their worst) and its load case.

    ``max_overshoot``, ``max_steady_state_error`` (the largest |x - x_ref| over a step's
    last 0.5 s) and ``max_steady_state_spread`` [m]; ``max_settling_time`` [s] (2 % band;
    None when a step never settles); ``min_quiet`` [1] the least share of a step's tail with
    both valves vented. ``to_dict`` is SquareResult's (``simulate square --json``).
    """

    loaded: bool = False

    @property
    def key(self) -> Case:
        """Its key in :attr:`ChainResult.closed_loop`."""
        return Case(self.law, self.loaded)

    @classmethod
    def of(cls, result: SquareResult, loaded: bool) -> ClosedLoop:
        """From the metrics of a ``square`` run (``SimLog.result``) of load ``loaded``.

        Parameters
        ----------
        result : SquareResult
            ``SimLog.result`` of :func:`epid.sim.closedloop.square`: the law, its steps
            and their maxima (SI).
        loaded : bool
            The load case it was run for.

        Returns
        -------
        ClosedLoop
            The same figures, with the load case.
        """
        return cls(**{f.name: getattr(result, f.name) for f in fields(SquareResult)},
                   loaded=loaded)  # fmt: skip


@dataclass
class ChainResult:
    """What the chain did. ``exports``: the C checks of each export (:class:`Case` ->
    Verdict, in the order of the exports); ``verdicts``: the same as report rows;
    ``closed_loop``: each law's and load's square wave on the simulator (:class:`Case` ->
    :class:`ClosedLoop`, in the order run); ``require_all``: a check not run fails."""

    out: Path
    project: Project
    stages: list[Stage] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    verdicts: list[Row] = field(default_factory=list)
    exports: dict[Case, Verdict] = field(default_factory=dict)
    closed_loop: dict[Case, ClosedLoop] = field(default_factory=dict)
    report: Path | None = None
    project_file: Path | None = None
    require_all: bool = False

    def done(self, kind: StageKind, loaded: bool = False, law: str = "") -> Stage | None:
        """The stage of ``kind`` (and load, and law) that is done, or None."""
        for s in self.stages:
            if (s.kind, s.loaded, s.law, s.status) == (kind, loaded, law, "done"):
                return s
        return None

    def closed_loop_dict(self) -> dict[str, dict[str, Any]]:
        """The closed loops as ``--json`` has them: label (``"combined law, unloaded"``)
        -> :meth:`ClosedLoop.to_dict` (SI)."""
        return {k.label: loop.to_dict() for k, loop in self.closed_loop.items()}

    def tally(self) -> Tally:
        """The :class:`epid.codegen.check.Tally` of every C check of every export."""
        from epid.codegen.check import tally

        return _sum_tallies(
            [tally(v.checks, f"{case.export}: ") for case, v in self.exports.items()]
        )

    def controllers(self) -> list[ControllerVerdict]:
        """Every export's verdict, the recommended (the default law's) first."""
        out = [controller_verdict(self.out, case, v, self.require_all)
               for case, v in self.exports.items()]  # fmt: skip
        return sorted(out, key=lambda c: not c.recommended)

    def verdict_line(self) -> str:
        """The run's answer in one line: which folders to flash, and whether they passed."""
        rec = [c for c in self.controllers() if c.recommended]
        if not rec:
            return "no controller was exported (see the failed stages)"
        names = " and ".join(f"{c.folder.name}/" for c in rec)  # c-loaded/: its load
        if all(c.passed for c in rec):
            return f"the recommended controllers pass their checks: flash {names}"
        bad = [c for c in rec if not c.passed]
        return "do not flash: " + "; ".join(
            f"{c.folder.name}/ failed ({', '.join(c.failed) or 'checks not run'})" for c in bad
        )

    def checks_line(self) -> str:
        """The C checks' verdict line, as ``epid export-c --check`` prints it."""
        return self.tally().line(self.require_all)

    @property
    def ok(self) -> bool:
        """No stage failed and every recommended controller passed its checks (a check not
        run fails only with ``require_all``); the comparison laws' failures are findings."""
        return all(s.status != "failed" for s in self.stages) and all(
            c.passed for c in self.controllers() if c.recommended
        )


@dataclass(frozen=True)
class ControllerVerdict:
    """One exported controller's verdict, as the first lines of demo / run say it.

    ``recommended``: the default law's export, the one to flash; another law's is shown
    for comparison (its failure is a finding, not the run's). ``accuracy``, ``cpu`` and
    ``footprint`` are the figures of its accuracy, real-time and footprint checks.
    """

    case: str
    folder: Path
    law: str
    loaded: bool
    recommended: bool
    passed: bool
    summary: str
    failed: tuple[str, ...]
    accuracy: str
    cpu: str
    footprint: str

    @property
    def load(self) -> str:
        return "loaded" if self.loaded else "unloaded"

    def figures(self) -> str:
        return "; ".join(x for x in (self.accuracy, self.cpu, self.footprint) if x)

    def to_dict(self) -> dict[str, Any]:
        return {"case": self.case, "folder": str(self.folder), "law": self.law,
                "loaded": self.loaded, "recommended": self.recommended, "passed": self.passed,
                "summary": self.summary, "failed": list(self.failed),
                "accuracy": self.accuracy, "cpu": self.cpu,
                "footprint": self.footprint}  # fmt: skip


def controller_verdict(
    out: Path, case: Case, verdict: Verdict, require_all: bool
) -> ControllerVerdict:
    """The :class:`ControllerVerdict` of the export of ``case``.

    Parameters
    ----------
    out : Path
        The chain's output folder; the controller's folder is ``out/c-<case.export>``.
    case : Case
        The export's law and load.
    verdict : Verdict
        The export's C checks (:class:`epid.codegen.verdict.Verdict`).
    require_all : bool
        A check not run fails the export (``--require-all``).

    Returns
    -------
    ControllerVerdict
        Its law, load, whether it is the one to flash, pass or fail, the failed checks and
        the accuracy, CPU and footprint figures as text in engineering units (mm, %, MHz, B;
        "" for a check that did not run).
    """
    by = {c.name: c for c in verdict.checks}

    def values(name: str, *keys: str) -> dict[str, Any] | None:
        """The figures of check ``name`` when it ran and has all of ``keys``."""
        c = by.get(name)
        ran = c is not None and c.passed is not None and all(k in c.values for k in keys)
        return c.values if ran else None

    acc = ""
    if (a := values("accuracy", "max_overshoot", "max_settled_error", "within")) is not None:
        worst = max(a["max_overshoot"], a["max_settled_error"])
        acc = (f"{a['within']}/{a['moves']} moves within {a['tolerance'] * 1e3:g} mm "
               f"(worst {worst * 1e3:.2g} mm)")  # fmt: skip
        if a["quiet_share"] < a["quiet_min"]:
            acc += ", hunting at rest"
    cpu = ""
    if (r := values("real-time", "cpu_share", "clock_hz")) is not None:
        cpu = f"CPU {100 * r['cpu_share']:.2g} % of T at {r['clock_hz'] / 1e6:g} MHz"
    fp = ""
    if (f := values("footprint", "flash_used", "ram_used")) is not None:
        fp = f"flash {f['flash_used']} B, RAM {f['ram_used']} B"
    if (lin := by.get("linear loop")) is not None and lin.passed is False:
        acc += ("; " if acc else "") + "linear loop unstable with the dead time"
    return ControllerVerdict(
        case=case.export, folder=out / f"c-{case.export}", law=case.law, loaded=case.loaded,
        recommended=case.recommended, passed=verdict.ok(require_all),
        summary=verdict.summary(require_all),
        failed=tuple(c.name for c in verdict.checks if c.passed is False),
        accuracy=acc, cpu=cpu, footprint=fp,
    )  # fmt: skip


def _sum_tallies(parts: list[Tally]) -> Tally:
    from epid.codegen.check import Tally

    def cat(key: str) -> tuple[str, ...]:
        return tuple(dict.fromkeys(x for p in parts for x in getattr(p, key)))

    return Tally(
        passed=sum(p.passed for p in parts),
        failed=cat("failed"),
        not_run=cat("not_run"),
        missing=cat("missing"),
        reasons=cat("reasons"),
    )
