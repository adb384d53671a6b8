"""The whole chain: logs -> identified project -> tuned gains -> closed loop -> C -> report.

``epid demo`` runs it on the shipped logs, ``epid run DIR`` on a folder of the user's logs
named by ``DIR/epid-run.toml`` (:mod:`epid.chain.manifest`). Every identification stage calls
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

The exports need only the tuned project: they start after 6, in worker threads (one a
core; their checks are mostly compilers and qemu), while this thread runs 7 and draws the
figures of 1-6; their stages follow 7's in the result, and their progress lines wait
for it.

The closed loop is simulated on the identified model (for a user's rig that is the only
model there is); on the shipped logs it is close to the simulator that made them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from epid.chain.manifest import Manifest
from epid.chain.report import Verdict, write_report
from epid.chain.result import Case, ChainResult, ClosedLoop, Stage, StageKind, StageResult
from epid.errors import EpidError
from epid.params import Project

if TYPE_CHECKING:
    from concurrent.futures import Executor, Future

    from epid.codegen.verdict import Verdict as Checks

__all__ = ["law_case", "run_chain", "step_count"]


Progress = Callable[[str], None]
#: A stage's figure, drawn when called: the file written (None: no figure).
Draw = Callable[[], Path | None]
#: The figures drawn after their stages: while the exports' C checks run (run_chain).
Later = list[tuple[Stage, Draw]]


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
    kind: StageKind,
    name: str,
    log: Path | None,
    progress: Progress,
    func: Callable[[], tuple[StageResult, str, Draw | None]],
    loaded: bool = False,
    law: str = "",
    later: Later | None = None,
) -> Stage:
    """Run ``func`` as a stage; an EpidError marks the stage failed (the chain goes on).

    ``func`` gives the stage's result, its note and how to draw its figure: drawn now, or
    put on ``later`` (the stage's ``figure`` is set when it is drawn)."""
    n = len(res.stages) + 1
    progress(f"[{n:2d}] {name}{f' ({log.name})' if log else ''} ...")
    t0 = time.perf_counter()
    try:
        result, note, draw = func()
        st = Stage(name, log, "done", note, 0.0, None, result, kind=kind, loaded=loaded,
                   law=law)  # fmt: skip
        if draw is not None and later is not None:
            later.append((st, draw))
        elif draw is not None:
            st.figure = draw()
        st.seconds = time.perf_counter() - t0
    except EpidError as exc:
        st = Stage(name, log, "failed", str(exc), time.perf_counter() - t0, kind=kind,
                   loaded=loaded, law=law)  # fmt: skip
    res.stages.append(st)
    _finished(
        progress, f"     {st.status} in {st.seconds:.1f} s{': ' + st.note if st.note else ''}"
    )
    return st


def _skip(
    res: ChainResult, kind: StageKind, name: str, what: str, progress: Progress, loaded: bool
) -> None:
    note = f"no {what} log in the manifest: the project's values are used"
    res.stages.append(Stage(name, None, "skipped", note, kind=kind, loaded=loaded))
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

    Parameters
    ----------
    manifest : Manifest
        The logs of each stage (:mod:`epid.chain.manifest`); a stage whose log it lacks is
        skipped and the project's values stand in for it.
    out : Path
        The output folder (created, with ``out/figures``); existing outputs are replaced.
    project : Project | None
        The values the chain starts from; None: the paper's defaults (``Project()``).
    pil : bool | None
        Run the PIL check: None when its tools are installed; False: never (``--no-pil``).
    progress : Callable[[str], None] | None
        Called with each progress line; None: silent.
    command : str
        The command named in every value's source and in the C's banner.
    require_all : bool
        A C check not run fails the chain (``--require-all``).
    keep_gains : bool
        Use the project's controller gains instead of tuning them (a stage note warns when
        they were tuned for other values than the identified ones).

    Returns
    -------
    ChainResult
        The stages in order (a failed stage's error is its note: the chain goes on), the
        project as the chain left it, every export's verdict and the written files.
    """
    say = progress or (lambda _msg: None)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    proj = project or Project()
    res = ChainResult(out, proj, require_all=require_all)
    fig = out / "figures"
    fig.mkdir(exist_ok=True)
    later: Later = []  # the figures of the stages before the exports

    _ident_stages(res, manifest, say, fig, command, later)
    _tune_stages(res, say, fig, command, keep_gains, later)
    # the exports need the tuned project; the closed loop and the figures do not feed them:
    # their C checks (compilers, qemu) run in worker threads while this thread simulates
    # the closed loop and draws the figures of the stages before
    exports = _start_exports(res, say, pil, command)
    try:
        _closed_loop_stages(res, say, fig)
        for st, draw in later:
            st.figure = draw()
    except BaseException:
        exports.abandon()
        raise
    _finish_exports(res, exports)
    from epid.chain.summary import build_report, comparisons
    from epid.projectfile import new_project_text, write_project_text

    # a new file of what the chain has (not an edit of an older run's output)
    res.project_file = write_project_text(  # in the output folder: a link there is replaced
        out / "epid.toml", new_project_text(res.project), force=True, follow=False
    )
    res.comparisons = comparisons(res)
    res.report = write_report(build_report(res), out / "report.html")
    return res


# ----------------------------------------------------------------- identification


def _ident_stages(res: ChainResult, manifest: Manifest, say: Progress, fig: Path, command: str,
                  later: Later) -> None:  # fmt: skip
    """The identification stages in order, each on its manifest's log (skipped without
    one); each stage's updates go into ``res.project``, its figure onto ``later``."""
    from epid import workflow as wf

    def ident(kind: StageKind, key: str, what: str, run: Callable, updates: Callable,
              plot: Callable, loaded: bool = False) -> Stage | None:  # fmt: skip
        name = kind.value + (" --loaded" if loaded else "")
        entry = manifest.get(key)
        if entry is None:
            _skip(res, kind, name, what, say, loaded)
            return None

        def go() -> tuple[StageResult, str, Draw]:
            r = run(entry)
            source = f"epid {name} {entry.file.name}, in {command}"
            res.project = wf.apply_updates(
                res.project, updates(r), source, command=kind.value, read=r.read
            )
            return r, "", lambda: plot(r, fig / f"{key}.png")

        return _stage(res, kind, name, entry.file, say, go, loaded, later=later)

    def opts(e):  # noqa: ANN001, ANN202
        return {"columns": e.columns or None, "units": e.units or None}

    from epid.plots.friction import plot_friction
    from epid.plots.identify import plot_calibration, plot_hysteresis

    ident(StageKind.CALIBRATE, "calibration", "calibration",
          lambda e: wf.calibrate_file(e.file, res.project, **opts(e)),
          wf.calibrate_updates, lambda r, p: plot_calibration(r.result, p))  # fmt: skip
    # the sweep first: fit-step leaves out steps beyond the linear range it identifies
    ident(StageKind.HYSTERESIS, "sweep", "sweep",
          lambda e: wf.hysteresis_file(e.file, res.project, valve=e.valve, **opts(e)),
          wf.hysteresis_updates, lambda r, p: plot_hysteresis(r.result, p))  # fmt: skip
    ident(StageKind.FIT_STEP, "step", "step",
          lambda e: wf.fit_step_file(e.file, res.project, **opts(e), require_pressure=True),
          wf.step_updates, wf.plot_fit_step)  # fmt: skip
    for key, loaded in (("ramp", False), ("ramp_loaded", True)):
        ident(StageKind.BREAKAWAY, key, "ramp",
              lambda e, loaded=loaded: wf.breakaway_file(e.file, res.project, loaded=loaded,
                                                         **opts(e)),
              lambda r, loaded=loaded: wf.breakaway_updates(r, loaded, project=res.project),
              wf.plot_breakaway, loaded)  # fmt: skip
    entry = manifest.get("friction")
    ident(StageKind.FRICTION, "friction", "friction",
          lambda e: wf.friction_file(e.file, res.project, **opts(e)),
          lambda r: wf.friction_updates(r, res.project, entry.loaded if entry else False),
          lambda r, p: plot_friction(r.result, p))  # fmt: skip


# -------------------------------------------------------------------------- tune


def _tune_stages(
    res: ChainResult,
    say: Progress,
    fig: Path,
    command: str,
    keep_gains: bool = False,
    later: Later | None = None,
) -> None:
    import warnings

    from epid.errors import EpidWarning
    from epid.plots.tune import plot_tuning
    from epid.tuning import tune_designs
    from epid.tuning.gains import check_gains, gains_for, tuned_project

    for loaded in (False, True):
        name = f"tune{' --loaded' if loaded else ''}"

        def go(loaded: bool = loaded, name: str = name) -> tuple[StageResult, str, Draw | None]:
            before = check_gains(res.project, loaded)
            if keep_gains:
                _, _, warns = gains_for(res.project, loaded, keep_gains=True)
                for w in warns:  # as export-c says it: a warning line, not only a note
                    warnings.warn(w, EpidWarning, stacklevel=2)
                c = res.project.controller(loaded)
                note = f"--keep-gains: K_R {c.K_R:.4g}, T_1 {c.T_1:.4g} s, T_D {c.T_D:.4g} s"
                return None, "; ".join([note, *warns]), None
            # as `epid tune --save`: the paper's design beside the exported (robust) one
            d = tune_designs(res.project, loaded)
            t = d.export
            source = f"epid {name}, {d.exported} design, in {command}"
            res.project = tuned_project(res.project, t, source=source)
            path = fig / f"tune_{'loaded' if loaded else 'unloaded'}.png"
            note = f"{d.exported} design: K_R {t.K_R:.4g}, T_1 {t.T_1:.4g} s, T_D {t.T_D:.4g} s"
            if d.warning:
                warnings.warn(d.warning, EpidWarning, stacklevel=2)
            if before.stale:
                note += f" (retuned: the project's gains were for other values: {before.what()})"
            return d, note, lambda: plot_tuning(t, path)

        _stage(res, StageKind.TUNE, name, None, say, go, loaded, later=later)


# -------------------------------------------------------------------- closed loop


def _laws() -> tuple[str, ...]:
    """The laws the chain shows side by side (:data:`epid.laws.registry.CHAIN_LAWS`)."""
    from epid.laws.registry import CHAIN_LAWS

    return CHAIN_LAWS


def law_case(law: str, loaded: bool) -> tuple[str, str]:
    """The C folder's case (``unloaded``, ``loaded-paper``: the default law has no suffix)
    and the ``epid export-c`` flags that write it.

    Parameters
    ----------
    law : str
        A law's registry name (``paper``, ``adaptive`` ...).
    loaded : bool
        The loaded case (m = m_p + m_L) rather than the unloaded one.

    Returns
    -------
    tuple[str, str]
        ``(case, flags)``: the folder's case (``out/c-<case>``) and the flags, each with its
        leading space ("" for the default law unloaded).
    """
    case = Case(law, loaded)
    flags = (" --loaded" if loaded else "") + ("" if case.recommended else f" --law {law}")
    return case.export, flags


def _closed_loop_stages(res: ChainResult, say: Progress, fig: Path) -> None:
    from epid.plots.closedloop import plot_square
    from epid.sim.experiments import run_experiment

    def compared() -> tuple[StageResult, str, Draw]:  # the report's first figure: epid compare
        from epid.plots.compare import plot_compare
        from epid.sim.compare import compare, controllers

        cases = controllers(_laws(), [("epid.toml", res.project)], loads=(False, True))
        cmp = compare(res.project, cases, "square", plant_name="the identified drive")
        note = ", ".join(f"{r.controller.label} {1e3 * r.metrics.max_steady_state_error:.2f} mm"
                         for r in cmp.runs)  # fmt: skip
        return cmp, f"max |sse|: {note}", lambda: plot_compare(cmp, fig / "compare.png")

    name = f"simulate compare ({' vs '.join(_laws())}, both loads)"
    _stage(res, StageKind.COMPARE, name, None, say, compared)
    for law in _laws():
        for loaded in (False, True):
            key = Case(law, loaded)

            def go(key: Case = key) -> tuple[ClosedLoop, str, Draw]:
                log = run_experiment("square", res.project, loaded=key.loaded, law=key.law)
                path = fig / f"square_{key.law}_{key.load}.png"
                r = ClosedLoop.of(log.result, key.loaded)
                res.closed_loop[key] = r
                note = (
                    f"max overshoot {1e3 * r.max_overshoot:.2f} mm, "
                    f"max |sse| {1e3 * r.max_steady_state_error:.2f} mm"
                )
                return r, note, lambda: plot_square(log, path)

            _stage(res, StageKind.SIMULATE, f"simulate square ({key.label})", None, say, go,
                   loaded, law)  # fmt: skip


# ------------------------------------------------------------------------- export


class _Held:
    """The progress of the exports' worker threads: their lines wait, in order, until
    :meth:`release` (the closed-loop stages print theirs meanwhile), then pass through.
    One lock orders every line of the workers."""

    def __init__(self, say: Progress) -> None:
        self._say = say
        self._held: list[tuple[bool, str]] | None = []
        self._lock = threading.Lock()

    def __call__(self, line: str) -> None:
        self._emit(False, line)

    def finished(self, line: str) -> None:
        self._emit(True, line)

    def _emit(self, finished: bool, line: str) -> None:
        with self._lock:
            if self._held is not None:
                self._held.append((finished, line))
            elif finished:
                _finished(self._say, line)
            else:
                self._say(line)

    def release(self, header: str) -> None:
        """Say ``header``, then every line held, and let later lines through."""
        with self._lock:
            held, self._held = self._held or [], None
            self._say(header)
            for finished, line in held:
                (_finished if finished else _plain)(self._say, line)


def _plain(say: Progress, line: str) -> None:
    say(line)


@dataclass(frozen=True)
class _Exported:
    """One export's outcome: its verdict (None: ``export_c`` failed, ``error`` says why),
    the seconds of the export and of its checks."""

    name: str
    case: str
    law: str
    loaded: bool
    verdict: Checks | None
    error: str
    t_export: float
    t_checks: float = 0.0


@dataclass
class _Exports:
    """The exports running in their threads (:func:`_start_exports`), one future each in
    the order of the exports."""

    pool: Executor
    futures: list[Future[_Exported]]
    held: _Held

    def abandon(self) -> None:
        """Drop what has not started and wait for the rest (an interrupt or a bug in the
        main thread: the CLI's handler has ended their tools, :func:`epid.procs.
        cancel_all`, so each worker leaves at its next tool and removes its folder)."""
        self.pool.shutdown(wait=True, cancel_futures=True)


def _export_stages(res: ChainResult, say: Progress, pil: bool | None, command: str) -> None:
    """Export every law and load and run their checks (:func:`_start_exports`, then
    :func:`_finish_exports`)."""
    _finish_exports(res, _start_exports(res, say, pil, command))


def _start_exports(res: ChainResult, say: Progress, pil: bool | None, command: str) -> _Exports:
    """Start exporting every law and load of ``res.project`` and checking its C side by
    side (one worker a core; the checks are mostly compilers and qemu, the main thread
    runs the closed-loop stages meanwhile). Each export's line waits until
    :func:`_finish_exports` says the stage's header."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    from epid.codegen.check import run_checks
    from epid.codegen.export import export_c, write
    from epid.codegen.record import write_checks
    from epid.laws.registry import get

    project, held = res.project, _Held(say)

    def job(law: str, loaded: bool) -> _Exported:
        case, flags = law_case(law, loaded)
        cmd = f"{command} (epid export-c{flags})"
        name = f"export-c{flags} --check"
        t0 = time.perf_counter()
        try:
            ex, traj = export_c(project, loaded, "epid", command=cmd, project_name="epid.toml",
                                law=law)  # fmt: skip
            write(ex, res.out / f"c-{case}", force=True)
        except EpidError as exc:
            held.finished(f"     {name}: failed: {exc}")
            return _Exported(name, case, law, loaded, None, str(exc), time.perf_counter() - t0)
        t1 = time.perf_counter()
        v = run_checks(ex.files, project, traj, ex.params, "epid", case,
                       pil=pil is not False, law=get(law))  # fmt: skip
        write_checks(res.out / f"c-{case}", v, cmd,
                     ex.readme(verdict=v, require_all=res.require_all),
                     res.require_all)  # fmt: skip
        dt = time.perf_counter() - t1
        # the time before the summary, as a stage's line has it (a long summary is cut)
        held.finished(f"     c-{case}/ in {dt:.1f} s: {v.summary(res.require_all)}")
        return _Exported(name, case, law, loaded, v, "", t1 - t0, dt)

    cases = [(law, loaded) for law in _laws() for loaded in (False, True)]
    pool = ThreadPoolExecutor(max_workers=max(1, min(len(cases), os.cpu_count() or 1)))
    futures = [pool.submit(job, law, loaded) for law, loaded in cases]
    return _Exports(pool, futures, held)


def _finish_exports(res: ChainResult, exports: _Exports) -> None:
    """Wait for the exports of :func:`_start_exports` and add their stages: the failed
    exports first, then each checked one in the order of the exports."""
    n0 = len(res.stages) + 1
    n = len(exports.futures)
    exports.held.release(f"[{n0:2d}] export-c --check: {n} exports, their checks side by side ...")
    try:
        done = [f.result() for f in exports.futures]
    finally:
        exports.abandon()
    for e in done:
        if e.verdict is None:
            res.stages.append(Stage(e.name, None, "failed", e.error, e.t_export,
                                    kind=StageKind.EXPORT, loaded=e.loaded,
                                    law=e.law))  # fmt: skip
    for e in done:
        v = e.verdict
        if v is None:
            continue
        res.exports[Case(e.law, e.loaded)] = v
        for c in v.checks:
            res.verdicts.append(
                Verdict(f"C export, {e.case}: {c.name}", c.figure, c.passed, missing=c.missing)
            )
        # the default law's exports are the recommended controllers: their failure fails
        # the run; another law's is a finding (shown, not failed)
        recommended = Case(e.law, e.loaded).recommended
        status = "done" if v.ok(res.require_all) or not recommended else "failed"
        res.stages.append(Stage(e.name, None, status, v.summary(res.require_all),
                                e.t_export + e.t_checks, None, v, kind=StageKind.EXPORT,
                                loaded=e.loaded, law=e.law))  # fmt: skip
