"""epid.chain.summary: the summary that leads report.html, on results made by hand (fast)."""

from epid.chain import Case, ChainResult, ClosedLoop, Stage, StageKind
from epid.chain.report import Report, render
from epid.chain.summary import ACCURACY, summary
from epid.codegen import check as chk
from epid.laws.registry import DEFAULT_LAW
from epid.params import Project
from epid.sim.closedloop import StepResult

#: the default law unloaded: the export in c-unloaded/
UNLOADED = Case(DEFAULT_LAW, False)


def _loop(overshoot, sse, settle):
    """(overshoot, sse, settle) of a square wave of 4 steps; its law and load: its label's."""
    return overshoot, sse, settle


def _result(tmp_path, loops, checks=None):
    res = ChainResult(tmp_path, Project())
    step = StepResult(0.0, 0.15, 0.35, 0.0, 0.5, 1.0, 0.0, 0.0, 1.0)
    for label, (overshoot, sse, settle) in loops.items():
        law, _, load = label.partition(" law, ")
        key = Case(law, load == "loaded")
        res.closed_loop[key] = ClosedLoop(
            law=law,
            steps=(step,) * 4,
            max_overshoot=overshoot,
            max_steady_state_error=sse,
            max_steady_state_spread=0.0,
            max_settling_time=settle,
            min_quiet=1.0,
            loaded=key.loaded,
        )
        assert key.label == label
    res.exports = {UNLOADED: chk.Verdict("unloaded", checks or [chk.Check("SIL", True, "")])}
    return res


def test_verdict_names_the_law_that_holds_the_paper_accuracy(tmp_path):
    res = _result(tmp_path, {
        "paper law, unloaded": _loop(7.67e-3, 7.18e-3, None),
        "paper law, loaded": _loop(8.15e-3, 4.05e-3, 3.61),
        "improved law, unloaded": _loop(0.1e-3, 0.63e-3, 1.12),
        "improved law, loaded": _loop(1.32e-3, 0.83e-3, 2.72),
    })  # fmt: skip
    sm = summary(res)
    # the answer first: which folder to flash and whether it passed (issue 18)
    assert sm.verdict.text == (
        "The recommended controllers pass their checks: flash c-unloaded/. "
        "The improved law holds the paper's +/-1 mm on the simulator, unloaded and loaded; "
        "the paper's law does not (error at rest up to 7.18 mm)."
    )
    assert [e.text for e in sm.exports] == ["c-unloaded/ (flash, unloaded) passes."]
    assert sm.verdict.ok is True
    texts = [c.text for c in sm.controllers]
    assert texts[0] == (
        "The paper's law, unloaded: overshoot 7.67 mm, error at rest 7.18 mm, never settles "
        "(it hunts) (worst of 4 steps): outside the paper's +/-1 mm."
    )
    assert texts[3].endswith("settles in 2.72 s (worst of 4 steps): within the paper's +/-1 mm.")
    assert [c.ok for c in sm.controllers] == [False, False, True, True, True]
    assert texts[4] == (  # epid.sim.reach on the paper's project (tests/test_reach.py)
        "Predicted reach (adaptive law): worst error unloaded 0.83 mm (smallest move 1.27 mm), "
        "loaded 0.26 mm (smallest move 0.25 mm); within the tolerance 1.00 mm."
    )
    assert sm.checks.text == "every export: 1 passed." and sm.checks.ok is True


def test_accuracy_is_at_most_1_mm_at_rest_and_settled(tmp_path):
    assert ACCURACY == 1e-3  # the paper: "within +/-1 mm"
    res = _result(tmp_path, {
        "improved law, unloaded": _loop(0.0, 1.0e-3, 1.0),  # exactly 1 mm: holds
        "improved law, loaded": _loop(0.0, 1.01e-3, 1.0),  # just beyond
    })  # fmt: skip
    sm = summary(res)
    assert (
        "No law holds the paper's +/-1 mm on the simulator (error at rest up to 1.01 mm)."
        in sm.verdict.text
    )
    # the Figure 8 sentences are figures; the verdict is the export's checks
    assert sm.verdict.ok is True and [c.ok for c in sm.controllers] == [True, False, True]


def test_failed_and_skipped_stages_and_checks_not_run_are_said(tmp_path):
    checks = [chk.Check("SIL", True, ""),
              chk.Check("PIL", None, "not run: x", missing=("qemu-system-arm",))]  # fmt: skip
    res = _result(tmp_path, {"improved law, unloaded": _loop(0.0, 0.5e-3, 1.0)}, checks)
    res.stages = [
        Stage("fit-step", None, "failed", "bad log", kind=StageKind.FIT_STEP),
        Stage("calibrate", None, "skipped", "no log", kind=StageKind.CALIBRATE),
    ]
    sm = summary(res)
    assert sm.verdict.text.startswith(
        "The recommended controllers pass their checks: flash c-unloaded/. "
        "Failed: fit-step. The improved law holds"
    )
    assert sm.verdict.text.endswith("Skipped (the project's values used): calibrate.")
    assert sm.verdict.ok is False  # a stage failed
    # not run: neither good nor bad news, with what to install
    assert sm.checks.ok is None
    assert sm.checks.text == (
        "every export: 1 passed, 1 not run (install: apt-get install qemu-system-arm)."
    )
    res.require_all = True
    assert summary(res).checks.ok is False


def test_summary_is_rendered_first(tmp_path):
    res = _result(tmp_path, {"improved law, unloaded": _loop(0.0, 0.5e-3, 1.0)})
    html = render(Report("t", summary=summary(res), notes=["n"]))
    assert html.index("id='summary'") < html.index("<h2>Details") < html.index("<h3>Notes")
    assert "within the paper&#x27;s +/-1 mm" in html


def test_a_failed_export_names_the_checks_that_failed_it(tmp_path):
    # the verdict says which folder not to flash and which check failed it
    checks = [chk.Check("SIL", True, ""),
              chk.Check("real-time", False, "12 % of T (max 10 %)")]  # fmt: skip
    res = _result(tmp_path, {"adaptive law, unloaded": _loop(0.0, 0.2e-3, 1.0)}, checks)
    res.stages = [Stage("export-c --check", None, "failed", "1 failed (real-time), 1 passed",
                        result=res.exports[UNLOADED], kind=StageKind.EXPORT)]  # fmt: skip
    sm = summary(res)
    assert sm.verdict.text.startswith("Do not flash: c-unloaded/ failed (real-time). The adapt")
    assert sm.verdict.ok is False
    assert sm.checks.text == "every export: 1 failed (unloaded: real-time), 1 passed."
    assert sm.exports[0].text == "c-unloaded/ (flash, unloaded) FAILS (real-time)."


def test_the_comparison_laws_failure_is_a_finding_not_the_verdict(tmp_path):
    acc = {"within": 0, "moves": 10, "tolerance": 1e-3, "max_overshoot": 7.42e-3,
           "max_settled_error": 6.9e-3, "quiet_share": 0.0, "quiet_min": 0.9}  # fmt: skip
    res = _result(tmp_path, {})
    res.exports[Case("paper", False)] = chk.Verdict(
        "unloaded-paper",
        [chk.Check("accuracy", False, "0/10", acc), chk.Check("linear loop", False, "UNSTABLE")],
    )
    assert res.ok
    sm = summary(res)
    assert sm.verdict.ok is True and sm.verdict.text.startswith(
        "The recommended controllers pass their checks: flash c-unloaded/."
    )
    assert sm.exports[1].text == (
        "c-unloaded-paper/ (paper law, for comparison, unloaded) FAILS (accuracy, linear "
        "loop): 0/10 moves within 1 mm (worst 7.4 mm), hunting at rest; linear loop unstable "
        "with the dead time."
    )
    assert sm.exports[1].ok is False
    assert sm.checks.ok is None  # the comparison law's failures: neither good nor bad news


def _row(rows, start):
    return next(r for r in rows if r.quantity.startswith(start))


def test_breakaway_rows_credit_the_same_run(tmp_path):
    # issue 22: a project whose [friction.loaded] F_s and u_co one breakaway run saved
    # (epid breakaway ramp_loaded.csv --loaded --save), run on logs without ramp_loaded:
    # the u_co row said "not identified" while the F_s row credited ramp_loaded.csv
    from pathlib import Path

    from epid.chain.summary import comparisons

    src = "epid breakaway --loaded data/ramp_loaded.csv"
    proj = Project().updated("friction.loaded", {"F_s": 44.2, "u_co": 2.09}, source=src)
    rows = comparisons(ChainResult(tmp_path, proj))
    f_s = _row(rows, "F_s, breakaway force, loaded")
    u_co = _row(rows, "u_co, command at breakaway, loaded")
    assert f_s.source.startswith(src) and f_s.epid == 44.2
    # the logged command is not in a project: no number, and the same run named
    assert u_co.epid is None and "not identified" not in u_co.source
    assert src in u_co.source and "u_co below" in u_co.source
    # nothing identified (the unloaded case here): both rows say so
    assert _row(rows, "u_co, command at breakaway, unloaded").source == "not identified"
    assert _row(rows, "F_s, breakaway force, unloaded").source.startswith("default")

    # the stage ran in this chain: both rows carry the source its save recorded
    class Brk:
        def mean(self, key):
            return {"F_s": 44.25, "u_co": 2.257}[key]

    class Run:
        result = Brk()

    chain_src = "epid breakaway --loaded ramp_loaded.csv, in epid run"
    res = ChainResult(tmp_path, Project().updated("friction.loaded", {"F_s": 44.25}, chain_src))
    res.stages = [Stage("breakaway --loaded", Path("ramp_loaded.csv"), "done", result=Run(),
                        kind=StageKind.BREAKAWAY, loaded=True)]  # fmt: skip
    rows = comparisons(res)
    f_s = _row(rows, "F_s, breakaway force, loaded")
    u_co = _row(rows, "u_co, command at breakaway, loaded")
    assert u_co.source == f_s.source and f_s.source.startswith(chain_src)
    assert (f_s.epid, u_co.epid) == (44.25, 2.257)
