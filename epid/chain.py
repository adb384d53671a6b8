"""The whole chain: logs -> identified project -> tuned gains -> closed loop -> C -> report.

``epid demo`` runs it on the shipped logs, ``epid run DIR`` on a folder of the user's logs
named by ``DIR/epid-run.toml`` (:mod:`epid.manifest`). Every identification stage calls
the same :mod:`epid.workflow` function as its command, so a log gives the same numbers
here as with ``epid fit-step`` and friends. A stage whose log is missing is skipped, one
whose log is bad is reported as failed; either way the chain goes on with the project's
values (the paper's defaults) for what that stage would have identified, and says so.

Stages, in order (each uses what the stages before it identified):

1. calibrate (transducer line)  -> [transducer]
2. hysteresis (valve curve)     -> [valve] (fit-step uses its linear range)
3. fit-step (pressure lag)      -> [pressure]
4. breakaway, unloaded / loaded -> [friction.unloaded] / [friction.loaded] F_s, u_co, F_c
5. friction (Stribeck curve)    -> F_c, v_s, delta and [plant] k_f
6. tune, unloaded / loaded      -> [controller.*]
7. the Figure 8 closed loop on the simulator, both loads, both laws
8. export-c for both loads and both laws, and its checks (SIL always, PIL when qemu is
   installed)

The closed loop is simulated on the identified model (for a user's rig that is the only
model there is); on the shipped logs it is close to the simulator that made them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from epid.errors import EpidError
from epid.manifest import Manifest
from epid.params import Project
from epid.report import Comparison, Verdict, write_report


@dataclass
class Stage:
    """One stage's outcome: ``status`` is "done", "skipped" or "failed"."""

    name: str
    log: Path | None
    status: str
    note: str = ""
    seconds: float = 0.0
    figure: Path | None = None
    result: Any = None


@dataclass
class ChainResult:
    """What the chain did. ``exports``: the C checks of each export (case -> Verdict);
    ``verdicts``: the same as report rows; ``require_all``: a check not run fails."""

    out: Path
    project: Project
    stages: list[Stage] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)
    exports: dict[str, Any] = field(default_factory=dict)
    closed_loop: dict[str, dict[str, Any]] = field(default_factory=dict)
    report: Path | None = None
    project_file: Path | None = None
    require_all: bool = False

    def tally(self) -> Any:
        """The :class:`epid.codegen.check.Tally` of every C check of every export."""
        from epid.codegen.check import tally

        return _sum_tallies([tally(v.checks, f"{case}: ") for case, v in self.exports.items()])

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
        names = " and ".join(f"{c.folder.name}/ ({c.load})" for c in rec)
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


def controller_verdict(out: Path, case: str, verdict: Any, require_all: bool) -> ControllerVerdict:
    """The :class:`ControllerVerdict` of the export ``case`` (``unloaded``, ``loaded-paper``)."""
    from epid.laws.registry import DEFAULT_LAW

    load, _, law = case.partition("-")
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
        case=case, folder=out / f"c-{case}", law=law or DEFAULT_LAW, loaded=load == "loaded",
        recommended=not law or law == DEFAULT_LAW, passed=verdict.ok(require_all),
        summary=verdict.summary(require_all),
        failed=tuple(c.name for c in verdict.checks if c.passed is False),
        accuracy=acc, cpu=cpu, footprint=fp,
    )  # fmt: skip


def _sum_tallies(parts: list[Any]) -> Any:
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


Progress = Callable[[str], None]


def _finished(progress: Progress, line: str) -> None:
    """The line of a stage or check that has finished: ``progress.finished(line)`` where
    the progress has it (:class:`epid.cli.progress.Progress` counts it on its bar)."""
    getattr(progress, "finished", progress)(line)


def step_count() -> int:
    """How many finished lines :func:`run_chain` gives its progress: the six
    identification stages (run or skipped), both tunes, the compare, a square wave and an
    export's checks per law and load."""
    return 6 + 2 + 1 + 2 * 2 * len(_laws())


def _stage(
    res: ChainResult,
    name: str,
    log: Path | None,
    progress: Progress,
    func: Callable[[], tuple[Any, str, Path | None]],
    judge: Callable[[Any], bool] | None = None,
) -> Stage:
    """Run ``func`` as a stage; an EpidError marks the stage failed (the chain goes on),
    and so does a result that ``judge`` finds wanting (an export whose checks failed)."""
    n = len(res.stages) + 1
    progress(f"[{n:2d}] {name}{f' ({log.name})' if log else ''} ...")
    t0 = time.perf_counter()
    try:
        result, note, fig = func()
        status = "done" if judge is None or judge(result) else "failed"
        st = Stage(name, log, status, note, time.perf_counter() - t0, fig, result)
    except EpidError as exc:
        st = Stage(name, log, "failed", str(exc), time.perf_counter() - t0)
    res.stages.append(st)
    _finished(
        progress, f"     {st.status} in {st.seconds:.1f} s{': ' + st.note if st.note else ''}"
    )
    return st


def _skip(res: ChainResult, name: str, what: str, progress: Progress) -> None:
    note = f"no {what} log in the manifest: the project's values are used"
    res.stages.append(Stage(name, None, "skipped", note))
    _finished(progress, f"[{len(res.stages):2d}] {name}: skipped ({note})")


def run_chain(
    manifest: Manifest,
    out: Path,
    *,
    project: Project | None = None,
    pil: bool | None = None,
    progress: Progress | None = None,
    command: str = "epid run",
    require_all: bool = False,
    keep_gains: bool = False,
) -> ChainResult:
    """Run every stage on the logs of ``manifest`` and write the results into ``out``.

    Writes ``out/epid.toml`` (every identified value with its source), one PNG per stage,
    the C in ``out/c-unloaded``, ``out/c-loaded`` (the default, adaptive law) and
    ``out/c-unloaded-paper``, ``out/c-loaded-paper`` (the paper's), and ``out/report.html``.
    ``pil``: run the PIL check (None: when its tools are installed; False: --no-pil).
    ``require_all``: a C check not run fails the chain (``--require-all``).
    ``keep_gains``: use the project's controller gains instead of tuning them (a stage note
    warns when they were tuned for other values than the identified ones).
    """
    from epid import workflow as wf

    say = progress or (lambda _msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    proj = project or Project()
    res = ChainResult(out, proj, require_all=require_all)
    fig = out / "figures"
    fig.mkdir(exist_ok=True)

    def ident(name: str, key: str, what: str, run: Callable, updates: Callable, plot: Callable):
        entry = manifest.get(key)
        if entry is None:
            _skip(res, name, what, say)
            return None

        def go() -> tuple[Any, str, Path | None]:
            r = run(entry)
            p = plot(r, fig / f"{key}.png")
            source = f"epid {name} {entry.file.name}, in {command}"
            res.project = wf.apply_updates(
                res.project, updates(r), source, command=name.split()[0], read=r.info.get("read")
            )
            return r, "", p

        return _stage(res, name, entry.file, say, go)

    def opts(e):  # noqa: ANN001, ANN202
        return {"columns": e.columns or None, "units": e.units or None}

    from epid.plots.friction import plot_friction
    from epid.plots.identify import plot_calibration, plot_hysteresis

    ident("calibrate", "calibration", "calibration",
          lambda e: wf.calibrate_file(e.file, res.project, **opts(e)),
          wf.calibrate_updates, lambda r, p: plot_calibration(r.result, p))  # fmt: skip
    # the sweep first: fit-step leaves out steps beyond the linear range it identifies
    ident("hysteresis", "sweep", "sweep",
          lambda e: wf.hysteresis_file(e.file, res.project, valve=e.valve, **opts(e)),
          wf.hysteresis_updates, lambda r, p: plot_hysteresis(r.result, p))  # fmt: skip
    ident("fit-step", "step", "step",
          lambda e: wf.fit_step_file(e.file, res.project, **opts(e), require_pressure=True),
          wf.step_updates, wf.plot_fit_step)  # fmt: skip
    for key, loaded in (("ramp", False), ("ramp_loaded", True)):
        ident(f"breakaway{' --loaded' if loaded else ''}", key, "ramp",
              lambda e, loaded=loaded: wf.breakaway_file(e.file, res.project, loaded=loaded,
                                                         **opts(e)),
              lambda r, loaded=loaded: wf.breakaway_updates(r, loaded, project=res.project),
              wf.plot_breakaway)  # fmt: skip
    entry = manifest.get("friction")
    ident("friction", "friction", "friction",
          lambda e: wf.friction_file(e.file, res.project, **opts(e)),
          lambda r: wf.friction_updates(r, res.project, entry.loaded if entry else False),
          lambda r, p: plot_friction(r.result, p))  # fmt: skip

    _tune_stages(res, say, fig, command, keep_gains)
    _closed_loop_stages(res, say, fig)
    _export_stages(res, say, pil, command)
    from epid.chain_report import build_report, comparisons
    from epid.projectfile import new_project_text, write_project_text

    # a new file of what the chain has (not an edit of an older run's output)
    res.project_file = write_project_text(  # in the output folder: a link there is replaced
        out / "epid.toml", new_project_text(res.project), force=True, follow=False
    )
    res.comparisons = comparisons(res)
    res.report = write_report(build_report(res), out / "report.html")
    return res


# -------------------------------------------------------------------------- tune


def _tune_stages(
    res: ChainResult, say: Progress, fig: Path, command: str, keep_gains: bool = False
) -> None:
    import warnings

    from epid.errors import EpidWarning
    from epid.plots.tune import plot_tuning
    from epid.provenance import check_gains, gains_for, tuned_project
    from epid.tuning import tune

    for loaded in (False, True):
        name = f"tune{' --loaded' if loaded else ''}"

        def go(loaded: bool = loaded, name: str = name) -> tuple[Any, str, Path | None]:
            before = check_gains(res.project, loaded)
            if keep_gains:
                _, _, warns = gains_for(res.project, loaded, keep_gains=True)
                for w in warns:  # as export-c says it: a warning line, not only a note
                    warnings.warn(w, EpidWarning, stacklevel=2)
                c = res.project.controller(loaded)
                note = f"--keep-gains: K_R {c.K_R:.4g}, T_1 {c.T_1:.4g} s, T_D {c.T_D:.4g} s"
                return None, "; ".join([note, *warns]), None
            c = res.project.controller(loaded)
            t = tune(res.project, loaded, D2=c.D2, D3=c.D3, D4=c.D4)
            res.project = tuned_project(res.project, t, source=f"epid {name}, in {command}")
            p = plot_tuning(t, fig / f"tune_{'loaded' if loaded else 'unloaded'}.png")
            note = f"K_R {t.K_R:.4g}, T_1 {t.T_1:.4g} s, T_D {t.T_D:.4g} s"
            if before.stale:
                note += f" (retuned: the project's gains were for other values: {before.what()})"
            return t, note, p

        _stage(res, name, None, say, go)


# -------------------------------------------------------------------- closed loop


def _laws() -> tuple[str, ...]:
    """The laws the chain shows side by side (:data:`epid.laws.registry.CHAIN_LAWS`)."""
    from epid.laws.registry import CHAIN_LAWS

    return CHAIN_LAWS


def law_case(law: str, loaded: bool) -> tuple[str, str]:
    """The C folder's case (``unloaded``, ``loaded-paper``: the default law has no suffix)
    and the ``epid export-c`` flags that write it."""
    from epid.laws.registry import DEFAULT_LAW

    other = law != DEFAULT_LAW
    case = ("loaded" if loaded else "unloaded") + (f"-{law}" if other else "")
    flags = (" --loaded" if loaded else "") + (f" --law {law}" if other else "")
    return case, flags


def _closed_loop_stages(res: ChainResult, say: Progress, fig: Path) -> None:
    from epid.plots.closedloop import plot_square
    from epid.sim.experiments import run_experiment

    def compared() -> tuple[Any, str, Path | None]:  # the report's first figure: epid compare
        from epid.plots.compare import plot_compare
        from epid.sim.compare import compare, controllers

        cases = controllers(_laws(), [("epid.toml", res.project)], loads=(False, True))
        cmp = compare(res.project, cases, "square", plant_name="the identified drive")
        note = ", ".join(f"{r.controller.label} {1e3 * r.metrics.max_steady_state_error:.2f} mm"
                         for r in cmp.runs)  # fmt: skip
        return cmp, f"max |sse|: {note}", plot_compare(cmp, fig / "compare.png")

    _stage(res, f"simulate compare ({' vs '.join(_laws())}, both loads)", None, say, compared)
    for law in _laws():
        for loaded in (False, True):
            case = f"{law} law, {'loaded' if loaded else 'unloaded'}"

            def go(
                loaded: bool = loaded, law: str = law, case: str = case
            ) -> tuple[Any, str, Path | None]:
                log = run_experiment("square", res.project, loaded=loaded, law=law)
                tag = f"square_{law}_{'loaded' if loaded else 'unloaded'}"
                p = plot_square(log, fig / f"{tag}.png")
                r = log.result
                res.closed_loop[case] = r
                note = (
                    f"max overshoot {1e3 * r['max_overshoot']:.2f} mm, "
                    f"max |sse| {1e3 * r['max_steady_state_error']:.2f} mm"
                )
                return r, note, p

            _stage(res, f"simulate square ({case})", None, say, go)


# ------------------------------------------------------------------------- export


def _export_stages(res: ChainResult, say: Progress, pil: bool | None, command: str) -> None:
    """Export every law and load, then run their checks side by side (one worker a core):
    each export's line as it finishes; the stages in the order of the exports."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    from epid.codegen.check import run_checks
    from epid.codegen.export import export_c, write
    from epid.codegen.record import write_checks
    from epid.laws.registry import DEFAULT_LAW

    jobs = []
    for law in _laws():
        for loaded in (False, True):
            case, flags = law_case(law, loaded)
            cmd = f"{command} (epid export-c{flags})"
            name = f"export-c{flags} --check"
            t0 = time.perf_counter()
            try:
                ex, traj = export_c(res.project, loaded, "epid", command=cmd,
                                    project_name="epid.toml", law=law)  # fmt: skip
                write(ex, res.out / f"c-{case}", force=True)
            except EpidError as exc:
                res.stages.append(Stage(name, None, "failed", str(exc),
                                        time.perf_counter() - t0))  # fmt: skip
                _finished(say, f"     {name}: failed: {exc}")
                continue
            jobs.append((name, case, law, cmd, ex, traj, time.perf_counter() - t0))
    n0 = len(res.stages) + 1
    say(f"[{n0:2d}] export-c --check: {len(jobs)} exports, their checks side by side ...")

    def check(job: tuple) -> tuple[Any, float]:
        name, case, law, cmd, ex, traj, _ = job
        t0 = time.perf_counter()
        v = run_checks(ex.files, res.project, traj, ex.info["params"], "epid", case,
                       pil=pil is not False)  # fmt: skip
        write_checks(res.out / f"c-{case}", v, cmd,
                     ex.info["readme"](verdict=v, require_all=res.require_all),
                     res.require_all)  # fmt: skip
        dt = time.perf_counter() - t0
        # the time before the summary, as a stage's line has it (a long summary is cut)
        _finished(say, f"     c-{case}/ in {dt:.1f} s: {v.summary(res.require_all)}")
        return v, dt

    with ThreadPoolExecutor(max_workers=max(1, min(len(jobs), os.cpu_count() or 1))) as pool:
        done = list(pool.map(check, jobs))
    for (name, case, law, _cmd, _ex, _traj, t_export), (v, dt) in zip(jobs, done, strict=True):
        res.exports[case] = v
        for c in v.checks:
            res.verdicts.append(
                Verdict(f"C export, {case}: {c.name}", c.figure, c.passed, missing=c.missing)
            )
        # the default law's exports are the recommended controllers: their failure fails
        # the run; another law's is a finding (shown, not failed)
        recommended = law == DEFAULT_LAW
        status = "done" if v.ok(res.require_all) or not recommended else "failed"
        res.stages.append(Stage(name, None, status, v.summary(res.require_all),
                                t_export + dt, None, v))  # fmt: skip
