"""What report.html says about a chain run: the paper's numbers beside epid's, the summary
that leads the page, the figures and the checks (:func:`build_report`).

The summary's verdict (one sentence): a law *holds the paper's accuracy* when, in both
load cases, every step of the Figure 8 square wave settles (2 % band) and its error at
rest is at most the paper's 1 mm (``max |error at rest|``, the largest |x - x_ref|
over the last 0.5 s of each step). Overshoot is reported beside it, not judged: the paper
says "no overshoot", which a quantised position cannot show below one count.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from epid.chain.report import Comparison, Report, Sentence, Summary, Verdict
from epid.chain.result import Case, ChainResult, ClosedLoop, Stage, StageKind

if TYPE_CHECKING:
    from epid.params import Project

__all__ = ["ACCURACY", "build_report", "comparisons", "summary"]

#: The paper's accuracy, "the steady-state error of within +/-1 mm" (m).
ACCURACY = 1e-3


def comparisons(res: ChainResult) -> list[Comparison]:
    """The paper's printed numbers beside the chain's (None where one side has none).

    Parameters
    ----------
    res : ChainResult
        A chain run; its ``project`` holds the identified and tuned values.

    Returns
    -------
    list[Comparison]
        One row per quantity: its name, SI unit, the paper's value, epid's and where epid's
        came from (for a project value, its source in the project).
    """
    rows: list[Comparison] = []
    p = res.project

    def add(quantity, unit, paper, value, section=None, key=None, source="", short="",  # noqa: ANN001
            **kw):  # fmt: skip
        """One row; ``short``: its name in the summary (the rig's identified values)."""
        if section is not None:
            source = p.source(section, key)
        rows.append(Comparison(quantity, unit, paper, value, source, summary=short, **kw))

    add("T_p, pressure time constant (Eq. 8)", "s", 0.15, p.pressure.T_p, "pressure", "T_p",
        short="T_p (Eq. 8)")  # fmt: skip
    add("K_p, pressure gain (Eq. 8)", "Pa/V", 0.22e6, p.pressure.K_p, "pressure", "K_p",
        short="K_p (Eq. 8)")  # fmt: skip
    tr = p.transducer
    add("transducer gain (Eq. 9)", "Pa/V", 0.248e6, tr.gain, "transducer", "gain",
        short="transducer gain (Eq. 9)")  # fmt: skip
    add("transducer offset (Eq. 9)", "Pa", -0.273e6, tr.offset, "transducer", "offset",
        short="transducer offset (Eq. 9)")  # fmt: skip
    v = p.valve
    add("valve slope (Figure 2b)", "Pa/V", 0.22e6, v.slope, "valve", "slope",
        short="valve slope (Fig. 2b)")  # fmt: skip
    add("valve linear range, lower end", "V", 1.1, v.u_lo, "valve", "u_lo",
        short="command limit u_lo")  # fmt: skip
    add("valve linear range, upper end", "V", 3.2, v.u_hi, "valve", "u_hi",
        short="command limit u_hi")  # fmt: skip
    add("valve saturation pressure", "Pa", None, v.p_sat, "valve", "p_sat",
        note="paper: saturation 'caused by limited supply pressure (0.52 MPa)'")  # fmt: skip
    for loaded, fs, uco in ((False, 35.0, 1.85), (True, 44.0, 2.25)):
        which = "loaded" if loaded else "unloaded"
        sec = f"friction.{which}"
        st = res.done(StageKind.BREAKAWAY, loaded)
        fr = p.friction(loaded)
        brk = st.result.result if st else None
        add(f"F_s, breakaway force, {which} (Figure 5)", "N", fs,
            brk.mean("F_s") if brk else fr.F_s, sec, "F_s", short=f"F_s, {which}")  # fmt: skip
        add(f"u_co, command at breakaway, {which}", "V", uco, brk.mean("u_co") if brk else None,
            source=_breakaway_command_source(p, sec, st),
            short=f"u_co at breakaway, {which}")  # fmt: skip
        note = "the steady command for F_s/A with the other chamber vented"
        add(f"u_co used by the controller (static equivalent), {which}", "V", None, fr.u_co,
            sec, "u_co", note=note)  # fmt: skip
    add("k_f, viscous friction (Table 1)", "N*s/m", 65.0, p.plant.k_f, "plant", "k_f",
        short="k_f (Table 1)")  # fmt: skip
    for loaded, gains in ((False, (10.45, 0.138, 0.043)), (True, (0.98, 0.525, 0.109))):
        which = "loaded" if loaded else "unloaded"
        c = p.controller(loaded)
        st = res.done(StageKind.TUNE, loaded)
        designs = st.result if st is not None else None  # None: --keep-gains, not tuned
        keys = (("K_R", "T_1", "T_D"), ("V/V", "s", "s"), gains)
        if designs is None:
            for key, unit, paper in zip(*keys, strict=True):
                add(f"{key}, {which} (Eq. 15)", unit, paper, getattr(c, key),
                    f"controller.{which}", key)  # fmt: skip
            continue
        # the paper's design is the oracle here; the exported one (robust to the dead time:
        # [controller.*], the C) is the gains sentence's (it has no printed value)
        for key, unit, paper in zip(*keys, strict=True):
            add(f"{key}, {which} (Eq. 15, the paper's design)", unit, paper,
                getattr(designs.paper, key), source="epid tune")  # fmt: skip
        add(f"D4 by Eq. 16, {which}", "1", 0.5, designs.paper.D4_eq16, source="epid tune",
            note="paper: 'around 0.5'")  # fmt: skip
    count = 1.0 / (p.plant.K_m * p.plant.K_AD)  # the measured position's ADC count [m]
    for key, r in res.closed_loop.items():
        cmd = f"epid simulate square --law {key.law}"
        # "combined, unloaded": the demo's table rows within 100 characters (issue 22)
        which = f"{key.law}, {key.load}"
        add(f"max overshoot, Figure 8 ({which})", "m", 0.0, r.max_overshoot, source=cmd,
            note="paper: 'no overshoot'", step=count)  # fmt: skip
        add(f"max |error at rest|, Figure 8 ({which})", "m", 1e-3,
            r.max_steady_state_error, source=cmd, bound=True,
            note="paper: 'within +/-1 mm' on average", step=count)  # fmt: skip
    return rows


def _breakaway_command_source(p: Project, section: str, st: Stage | None) -> str:
    """Where the "u_co, command at breakaway" row's number came from, told as its F_s row
    tells its own (issue 22: a project whose F_s a breakaway run saved said "not
    identified" for the u_co that the same run saved).

    The logged command at breakaway is the breakaway stage's result; a project keeps only
    the static equivalent ``u_co`` (the row below it). So: the stage ran: the source its
    save recorded (the F_s row's); it did not, and the project's F_s and u_co came from a
    breakaway run: the row has no number and says that run saved the controller's u_co
    (the static equivalent, or the logged command with ``--offset logged``); neither: not
    identified.
    """
    src_F = p.source(section, "F_s")
    if st is not None:
        mine = src_F.startswith("epid breakaway") and st.log.name in src_F
        return src_F if mine else f"epid {st.name} {st.log.name}"
    src_u = p.source(section, "u_co")
    if src_u.startswith("epid breakaway"):
        return f"not in the project (a log's command; {src_u} saved the controller's u_co below)"
    return "not identified"


def _law_word(law: str) -> str:
    return {"paper": "The paper's law"}.get(law, f"The {law} law")


def _closed_loop_sentence(key: Case, r: ClosedLoop) -> tuple[Sentence, bool]:
    """One controller's figures on the simulator in a sentence, and whether it holds the
    paper's accuracy (module docstring)."""
    ov, sse, settle = r.max_overshoot, r.max_steady_state_error, r.max_settling_time
    held = settle is not None and sse <= ACCURACY
    moves = f"settles in {settle:.2f} s" if settle is not None else "never settles (it hunts)"
    tail = "within the paper's +/-1 mm" if held else "outside the paper's +/-1 mm"
    text = (
        f"{_law_word(key.law)}, {key.load}: overshoot {1e3 * ov:.2f} mm, error at rest "
        f"{1e3 * sse:.2f} mm, {moves} (worst of {len(r.steps)} steps): {tail}."
    )
    return Sentence(text, held), held


def _gains_sentence(res: ChainResult, loaded: bool) -> Sentence | None:
    """The tuned gains of one load case and their sampled loop's margins."""
    st = res.done(StageKind.TUNE, loaded)
    if st is None or st.result is None:  # None: --keep-gains, not tuned
        return None
    t = st.result.export
    which = "loaded" if loaded else "unloaded"
    text = (f"I-PD gains ({st.result.exported} design), {which}: K_R {t.K_R:.4g} V/V, "
            f"T_1 {t.T_1:.3g} s, T_D {t.T_D:.3g} s")  # fmt: skip
    m = t.margins
    if m is None:
        return Sentence(text + ".")
    s = m.sampled
    theta = f"{1e3 * m.dead_time:.3g} ms"
    if s.stable:
        pm = "none" if s.phase_margin is None else f"{math.degrees(s.phase_margin):.1f} deg"
        gm = "infinite" if s.gain_margin_db is None else f"{s.gain_margin_db:.1f} dB"
        text += f"; with the {theta} dead time: phase margin {pm}, gain margin {gm}."
    else:
        pm = "" if s.phase_margin is None else f", PM {math.degrees(s.phase_margin):.1f} deg"
        text += f"; with the {theta} dead time: unstable as a linear loop{pm}."
    return Sentence(text, s.stable)


def _failed_checks(st: Stage) -> str:
    """`` (instructions)``: the checks that failed an export stage (none for other stages)."""
    checks = st.result.checks if st.kind is StageKind.EXPORT and st.result is not None else ()
    names = [c.name for c in checks if c.passed is False]
    return f" ({', '.join(names)})" if names else ""


def _laws_verdict(res: ChainResult) -> tuple[list[Sentence], str]:
    """Each closed loop's sentence, and which laws hold the paper's accuracy (module
    docstring), in one sentence."""
    controllers: list[Sentence] = []
    held: dict[str, bool] = {}
    worst: dict[str, float] = {}
    loads: dict[str, list[str]] = {}
    for key, r in res.closed_loop.items():
        sentence, ok = _closed_loop_sentence(key, r)
        controllers.append(sentence)
        law = key.law
        loads.setdefault(law, []).append(key.load)
        held[law] = held.get(law, True) and ok
        worst[law] = max(worst.get(law, 0.0), r.max_steady_state_error)
    from epid.sim.reach import summary_sentence  # what this rig can reach (issue 19)

    reach = summary_sentence(res.project)
    if reach is not None:
        controllers.append(Sentence(*reach))
    good = [law for law, ok in held.items() if ok]
    bad = [law for law, ok in held.items() if not ok]
    if not held:
        return controllers, "No closed loop was simulated."
    if not good:
        return controllers, (
            "No law holds the paper's +/-1 mm on the simulator (error at rest up to "
            f"{1e3 * max(worst.values()):.2f} mm)."
        )
    names = " and ".join(_law_word(x).lower().removeprefix("the ") for x in good)
    where = " and ".join(dict.fromkeys(x for law in good for x in loads[law]))
    verb = "holds" if len(good) == 1 else "hold"
    verdict = f"The {names} {verb} the paper's +/-1 mm on the simulator, {where}"
    if bad:
        verdict += "; " + "; ".join(
            f"{_law_word(x).lower()} does not (error at rest up to {1e3 * worst[x]:.2f} mm)"
            for x in bad
        )
    return controllers, verdict + "."


def _checks_sentence(res: ChainResult) -> Sentence:
    """The C checks' count: bad news when a recommended controller failed; neither good
    nor bad when only the comparison law's failed, or a check did not run."""
    tally = res.tally()
    rec_ok = all(c.passed for c in res.controllers() if c.recommended)
    if not rec_ok:
        checks_ok: bool | None = False
    elif not tally.ok(res.require_all):  # only the comparison law's: findings
        checks_ok = None
    else:
        checks_ok = None if tally.not_run or not tally.total else True
    return Sentence(f"every export: {res.checks_line()}.", checks_ok)


def _stages_said(res: ChainResult, laws: str) -> str:
    """The verdict sentence: the run's line, the failed stages, the laws', the skipped."""
    failed = [
        s.name + _failed_checks(s)
        for s in res.stages
        if s.status == "failed" and s.kind is not StageKind.EXPORT
    ]  # an export's failure is said by the line
    skipped = [s.name for s in res.stages if s.status == "skipped"]
    line = res.verdict_line()
    lead = f"{line[0].upper()}{line[1:]}."
    if failed:
        lead += f" Failed: {', '.join(failed)}."
    verdict = f"{lead} {laws}"
    if skipped:
        verdict += f" Skipped (the project's values used): {', '.join(skipped)}."
    return verdict


def _export_sentences(res: ChainResult) -> list[Sentence]:
    """One sentence an exported controller: flash it, or the comparison law's finding."""
    exports = []
    for c in res.controllers():
        word = "passes" if c.passed else f"FAILS ({', '.join(c.failed)})"
        role = "flash" if c.recommended else f"{c.law} law, for comparison"
        figs = c.figures() if c.recommended else c.accuracy  # a finding: what it got wrong
        text = f"{c.folder.name}/ ({role}, {c.load}) {word}" + (f": {figs}." if figs else ".")
        exports.append(Sentence(text, c.passed))
    return exports


def summary(res: ChainResult) -> Summary:
    """The report's first screen (module docstring for the verdict).

    Parameters
    ----------
    res : ChainResult
        A chain run with its ``comparisons`` filled (:func:`comparisons`).

    Returns
    -------
    Summary
        The verdict sentence, the rig's identified values, a sentence per load's gains and
        per law's closed loop, the C checks' sentence and one sentence per export.
    """
    gains = [g for g in (_gains_sentence(res, ld) for ld in (False, True)) if g is not None]
    loops, laws = _laws_verdict(res)
    return Summary(
        verdict=Sentence(_stages_said(res, laws), res.ok),
        identified=[c for c in res.comparisons if c.summary],
        controllers=gains + loops,
        checks=_checks_sentence(res),
        exports=_export_sentences(res),
    )


def _figure_order(st: Stage) -> int:
    """The answer first: the closed loop, then the tuning, then the identification."""
    return {StageKind.COMPARE: 0, StageKind.SIMULATE: 0, StageKind.TUNE: 1}.get(st.kind, 2)


def build_report(res: ChainResult) -> Report:
    """The :class:`Report` of a chain run, as ``report.html`` shows it.

    Parameters
    ----------
    res : ChainResult
        A chain run with its ``comparisons`` filled (:func:`comparisons`).

    Returns
    -------
    Report
        The summary first, then the paper's numbers beside epid's, a verdict row per stage
        not done and per export (and each export's C checks), the stages' figures (the
        closed loop first) and the notes (the skipped stages, what the rig cannot reach).
    """
    stages = sorted((s for s in res.stages if s.figure is not None),
                    key=_figure_order)  # fmt: skip
    figures = [(s.name + (f" ({s.log.name})" if s.log else ""), s.figure) for s in stages]

    def passed(s: Stage) -> bool | None:
        if s.status == "skipped":
            return None
        if s.kind is StageKind.EXPORT and s.result is not None:  # its checks' verdict
            return bool(s.result.ok(res.require_all))  # (a comparison law's: a finding)
        return s.status == "done"

    verdicts = [
        Verdict(
            f"stage: {s.name}", f"{s.status}: {s.note}" if s.status != "done" else s.note, passed(s)
        )  # fmt: skip
        for s in res.stages
        if s.status != "done" or s.kind is StageKind.EXPORT
    ]
    verdicts += res.verdicts
    notes = [
        "Values in the paper's engineering units; epid.toml beside this page holds them in SI "
        "with the source of each.",
        "The closed loop is simulated on the identified model with the tuned gains; the paper's "
        "figures are from the real rig. A law holds the paper's +/-1 mm when every step settles "
        "and its error at rest (the largest |x - x_ref| over the last 0.5 s of the step) is at "
        "most 1 mm, unloaded and loaded.",
        "Table 1 prints m_L = 3.98 kg; the experiments and the printed loaded gains fit the "
        "3.8 kg block, which epid uses. The printed loaded gains fit about 4.67 kg of moving mass.",
        "The paper's prefilter G_f(s) = 1/(1 + T_1 s + T_1 T_D s) has a typo: the last term is "
        "T_1 T_D s^2.",
        "Loop margins: the loop is broken at the valve command u; the sampled loop has the ZOH, "
        "the valve's dead time ([pressure] theta) and the derivative filter (epid tune).",
    ]
    notes += [f"{s.name}: {s.note}" for s in res.stages if s.status == "skipped"]
    from epid.sim.reach import warnings_of  # what this rig can reach (issue 19)

    notes += warnings_of(res.project)
    return Report(
        title="epid report",
        intro=f"The chain on the logs in {res.out}: identification, tuning, the closed loop "
        "and the C export with its checks.",
        comparisons=res.comparisons,
        verdicts=verdicts,
        figures=figures,
        notes=notes,
        summary=summary(res),
    )
