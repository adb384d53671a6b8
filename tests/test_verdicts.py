"""The verdicts of ``export-c --check`` that judge what a user needs (issue 18): the accuracy
of the closed loop on the project's drive, the linear loop with the dead time, real time on
the target's clock, the verdict kept with the code (checks.json, the README).

Each check has a test that makes it fail on the condition it guards.
"""

from __future__ import annotations

import datetime
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

import epid
from epid.cli.app import app
from epid.codegen.checks import realtime
from epid.codegen.checks.accuracy import AccuracyExperiment, check_accuracy, moves
from epid.codegen.checks.linear import check_linear
from epid.codegen.export import export_c
from epid.laws.registry import law_of
from epid.params import Project
from tests.toolchains import need

runner = CliRunner()
P = Project()


def _folder(tmp_path, law="adaptive", loaded=False, project=P):
    ex, _ = export_c(project, loaded, "epid", date="2000-01-01", law=law, python_run=False)
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    return ex.params


# ------------------------------------------------------------------------ accuracy


def test_the_moves_are_figure_8_then_eight_of_3_to_200_mm():
    x0, targets = moves(0.5)
    assert x0 == 0.15 and targets[:2] == (0.35, 0.15)  # Figure 8: 150 -> 350 -> 150 mm
    sizes = np.abs(np.diff(targets[1:]))  # the eight moves after Figure 8
    assert len(sizes) == 8 and sizes.min() >= 3e-3 - 1e-4 and sizes.max() <= 0.2 + 1e-4
    # a short cylinder: the plan scaled by stroke / 500 mm, inside the stroke
    x0, short = moves(0.2)
    assert x0 == pytest.approx(0.06) and 0 < min(short) and max(short) < 0.2
    exp = AccuracyExperiment.of(P, True)
    assert exp.hold == 8.0 and exp.valve_delay == P.pressure.theta  # loaded: 8 s a move


def test_the_default_law_passes_and_a_tenth_of_a_mm_fails_it(tmp_path):
    need("make", "cc")
    params = _folder(tmp_path)
    ok = check_accuracy(tmp_path, P, params, "epid", False)
    assert ok.passed, ok.figure
    v = ok.values
    assert v["moves"] == v["within"] == 10 and v["quiet_share"] == 1.0
    assert v["max_overshoot"] <= 1e-3 and v["max_settled_error"] <= 1e-3
    assert 0.5 < v["largest_move_settling_time"] < 2.5 and ok.units["max_overshoot"] == "m"
    assert ok.figure.startswith("10/10 moves within 1 mm (worst ")
    tight = P.updated("target", {"tolerance": 0.1e-3}, source="test")
    bad = check_accuracy(tmp_path, tight, params, "epid", False)
    assert bad.passed is False and bad.values["within"] < 10
    assert "moves within 0.1 mm (worst" in bad.figure


def test_the_papers_law_fails_it_and_says_by_how_many_mm(tmp_path):
    need("make", "cc")
    r = runner.invoke(app, ["-v", "export-c", "--law", "paper", "--out", str(tmp_path / "c"),
                            "--check"])  # fmt: skip
    assert r.exit_code == 1, r.output
    row = next(ln for ln in r.stdout.splitlines() if ln.startswith("accuracy"))
    # the paper's law hunts about 7 mm around the set point on the simulator (issue 18)
    assert "FAIL" in row and "0/10 moves within 1 mm (worst 7." in row and "hunting" in row
    assert "accuracy" in r.stdout.strip().splitlines()[-1]


# ----------------------------------------------------------------------- linear loop


def test_the_linear_loop_fails_for_the_papers_unstable_gains_and_passes_for_stable_ones():
    from epid.laws.paper.law import IPDParams

    params = IPDParams.from_project(P, False)
    bad = check_linear(P, params, False)
    # the paper's unloaded gains with the 10 ms dead time: phase margin about -7.7 deg
    assert bad.passed is False and bad.figure.startswith("UNSTABLE with the 10 ms dead time")
    assert math.degrees(bad.values["phase_margin"]) == pytest.approx(-7.65, abs=0.2)
    # no dead time: the same gains are stable (34 deg continuous, issue 13)
    calm = P.updated("pressure", {"theta": 0.0}, source="test")
    ok = check_linear(calm, params, False)
    assert ok.passed and "phase margin" in ok.figure and "gain margin" in ok.figure
    # the loaded gains are stable with the dead time
    assert check_linear(P, IPDParams.from_project(P, True), True).passed


# ------------------------------------------------------------------------- real time


@pytest.mark.parametrize(("mnemonic", "operands", "cycles"), [
    ("movs", "r0, #1", 1), ("add.w", "r0, r1, r2", 1), ("b", "#0x10", 4), ("bne.w", "#0", 4),
    ("bl", "#0x100", 4), ("bx", "lr", 4), ("cbz", "r0, #4", 4), ("tbb", "[pc, r0]", 5),
    ("ldr", "r0, [r1]", 2), ("ldrb.w", "r3, [r0, #0x4f]", 2), ("strhne", "r0, [r1]", 2),
    ("ldrd", "r0, r1, [r2]", 3), ("ldr", "pc, [sp], #4", 5),
    ("push", "{r4, lr}", 3), ("pop", "{r4, r5, r6, pc}", 8), ("pop.w", "{r4, lr}", 3),
    ("vpush", "{d8, d9}", 5), ("vldmia", "r3!, {s15}", 2), ("vpop", "{s16-s21}", 7),
    ("vldr", "s15, [r3]", 2), ("vldrpl", "s0, [r0]", 2), ("vstr", "s0, [sp, #4]", 2),
    ("vdiv.f32", "s0, s1, s2", 14), ("vsqrt.f32", "s0, s1", 14), ("sdiv", "r0, r1, r2", 12),
    ("vmla.f32", "s0, s1, s2", 3), ("vnmls.f32", "s0, s1, s2", 3), ("mla", "r0, r1, r2, r3", 2),
    ("vmov.f32", "s1, s0", 1), ("vmovmi.f32", "s0, s1", 1), ("vmov", "r0, r1, d0", 2),
    ("vcvt.f32.u32", "s0, s0", 1), ("it", "ne", 1), ("bic", "r0, r0, #1", 1),
    ("mov", "pc, lr", 4),
])  # fmt: skip
def test_each_instruction_costs_its_worst_on_the_cortex_m4(mnemonic, operands, cycles):
    # ARM Cortex-M4 TRM r0p1, instruction timings: P = 3 (the longest refill)
    assert realtime.instruction_cycles(mnemonic, operands) == cycles


def _log(*blocks_and_execs):
    """A qemu log (-d in_asm,exec,nochain) of ``("IN", pc, [(mnemonic, operands), ...])``
    and ``("X", pc)`` entries."""
    lines = []
    for entry in blocks_and_execs:
        if entry[0] == "IN":
            _, pc, insns = entry
            lines.append("----------------\nIN: f")
            for k, (m, o) in enumerate(insns):
                lines.append(f"0x{pc + 2 * k:08x}:  2000       {m:<8} {o}")
            lines.append("")
        else:
            lines.append(f"Trace 0: 0x7f0000000000 [00800400/{entry[1]:08x}/00000010/ff000200] f")
    return "\n".join(lines).splitlines(keepends=True)


def test_the_trace_sums_each_call_from_its_entry_to_main():
    main, step = (0x100, 0x40), 0x200
    log = _log(
        ("IN", 0x100, [("bl", "#0x200")]), ("X", 0x100),  # main calls step
        ("IN", 0x200, [("push", "{r4, lr}"), ("vdiv.f32", "s0, s0, s1"), ("b", "#0x300")]),
        ("X", 0x200),
        ("IN", 0x300, [("pop", "{r4, pc}")]), ("X", 0x300),
        ("IN", 0x104, [("bl", "#0x200")]), ("X", 0x104),  # back in main: call 1 ends
        ("X", 0x200), ("X", 0x300), ("X", 0x104),  # call 2: the same blocks, shown once
    )  # fmt: skip
    c = realtime.parse_trace(log, step, main, wait_states=1)
    # call: push 3 + vdiv 14 + b 4 + pop {r4, pc} 6, plus one wait state each (4 instructions)
    assert c.instructions == (4, 4) and c.cycles == (27 + 4, 27 + 4)
    assert c.worst_cycles == 31 and c.worst_functions == (("f", 31),)
    c0 = realtime.parse_trace(log, step, main, wait_states=0)
    assert c0.cycles == (27, 27)


def test_the_translation_log_counts_what_single_stepping_counts(tmp_path):
    # the same instructions per call as qemu's one-instruction-per-block trace
    # (epid.codegen.cycles.target_counts), much faster
    need("arm-none-eabi-gcc", "qemu-system-arm")
    from epid.codegen import cycles
    from epid.codegen.export import b2b_ops

    params = _folder(tmp_path, law="paper")
    ops = b2b_ops(P, None, params)[:1] + [("I", 2048)] + [
        ("S", 2048 + k, 0.25 + 1e-3 * (k % 7)) for k in range(300)]  # fmt: skip
    (tmp_path / "cycles_main.c").write_text(cycles.driver_source("epid", ops))
    n = sum(op[0] == "S" for op in ops)
    single = cycles.target_counts(tmp_path, "epid", n)
    costs = realtime.target_costs(tmp_path, "epid", n, wait_states=0)
    assert costs.instructions == single.per_call
    assert all(c >= i for c, i in zip(costs.cycles, costs.instructions, strict=True))


def test_a_slow_clock_fails_the_real_time_check(tmp_path):
    need("arm-none-eabi-gcc", "qemu-system-arm")
    from epid.codegen.export import b2b_ops

    params = _folder(tmp_path, law="paper")
    ops = b2b_ops(P, None, params)
    ok = realtime.check_realtime(tmp_path, law_of(params), params, ops, "epid", P, False)
    v = ok.values
    # the paper's law: about 125 instructions at worst on the M4F, a few hundred cycles:
    # well under 1 % of 10 ms at 48 MHz
    assert ok.passed and v["clock_hz"] == 48e6 and v["cpu_share"] < 0.01
    assert v["worst_cycles"] >= v["worst_instructions"] >= 100
    assert v["cpu_share"] == pytest.approx(v["worst_cycles"] / 48e6 / 0.01)
    slow = P.updated("target", {"clock_hz": 1e6, "cpu_share_max": 0.02}, source="test")
    bad = realtime.check_realtime(tmp_path, law_of(params), params, ops, "epid", slow, False)
    assert bad.passed is False and "% of T (max 2 %)" in bad.figure and "at 1 MHz" in bad.figure


# ------------------------------------------------------------ the verdict with the code


def test_an_export_without_check_says_so_at_the_top_of_its_readme(tmp_path):
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c")])
    assert r.exit_code == 0, r.output
    head = (tmp_path / "c" / "README.md").read_text().splitlines()[:4]
    assert head[2].startswith("> **Not checked.** No check has run on these files.")
    assert "epid export-c --prefix epid --check --require-all" in head[3]
    assert not (tmp_path / "c" / "checks.json").exists()
    assert "not checked" in r.output


def test_an_interrupted_check_leaves_the_readme_not_checked(tmp_path, monkeypatch):
    from epid.codegen import check as chk

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(chk, "check_b2b", interrupted)
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--check"])
    assert r.exit_code != 0
    assert "**Not checked.**" in (tmp_path / "c" / "README.md").read_text()
    assert not (tmp_path / "c" / "checks.json").exists()


def test_checks_json_and_the_readme_agree(tmp_path):
    need("make", "cc")
    out = tmp_path / "c"
    # --keep-gains: the paper's own gains (without, export-c retunes them by the robust
    # design, whose linear loop passes: issue 19), so two checks fail
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(out), "--check",
                            "--json", "--keep-gains"])  # fmt: skip
    assert r.exit_code == 1
    data = json.loads(r.stdout)
    rec = json.loads((out / "checks.json").read_text())
    assert rec["check"] == data["check"] and rec["epid_version"] == epid.__version__
    assert datetime.datetime.fromisoformat(rec["date"]).tzinfo is not None  # UTC, ISO 8601
    assert rec["command"] == "epid export-c --law paper --prefix epid --check"
    assert rec["units"]["check.checks.accuracy.max_overshoot"] == "m"
    readme = (out / "README.md").read_text()
    failed = [n for n, c in rec["check"]["checks"].items() if c["status"] == "FAIL"]
    assert failed[:2] == ["accuracy", "linear loop"]
    assert f"> **Checks FAILED** ({', '.join(failed)})" in readme
    for name, c in rec["check"]["checks"].items():
        assert f"| {name} | {c['status']} |" in readme
    # a new export into the folder drops the old verdict with the old files
    r = runner.invoke(app, ["export-c", "--out", str(out), "--force"])
    assert r.exit_code == 0 and not (out / "checks.json").exists()
    assert "**Not checked.**" in (out / "README.md").read_text()
