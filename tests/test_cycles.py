"""The instruction counts (epid/codegen/cycles.py, check.check_instructions): the figures of
``bench/bench_instructions.py`` against the laws' goals (a benchmark, not a user's check)."""

from __future__ import annotations

import numpy as np
import pytest

from epid.codegen import check as chk
from epid.codegen import cycles, toolchain
from epid.codegen.export import export_c
from epid.laws.registry import LAWS, law_of
from epid.params import Project
from tests.toolchains import need

P = Project()

# A controller whose cost is known: step k loops ADC times over a volatile store (a fixed
# number of instructions an iteration), and calls a helper that is never inlined when the
# ADC is odd. Its counts are then c0 + c1 * adc (+ the helper's) call by call: a total
# divided by the calls, or counts taken at the wrong place, cannot give that.
FAKE_H = """#include <stdint.h>
typedef struct { uint32_t n; } fake_ctrl_state;
void fake_ctrl_init(fake_ctrl_state *s, uint16_t adc_pos);
uint8_t fake_ctrl_step(fake_ctrl_state *s, uint16_t adc_pos, float ref_m, uint16_t *dac_a,
                       uint16_t *dac_b);
"""
FAKE_C = """#include "fake_ctrl.h"
static volatile uint32_t sink;

__attribute__((noinline)) static void odd(uint16_t adc)
{
    sink = adc;
}

void fake_ctrl_init(fake_ctrl_state *s, uint16_t adc_pos)
{
    s->n = adc_pos;
}

uint8_t fake_ctrl_step(fake_ctrl_state *s, uint16_t adc_pos, float ref_m, uint16_t *dac_a,
                       uint16_t *dac_b)
{
    uint16_t i;
    for (i = 0; i < adc_pos; i++) {
        sink = i;
    }
    if (adc_pos & 1u) {
        odd(adc_pos);
    }
    s->n++;
    *dac_a = (uint16_t)(ref_m > 0.0f);
    *dac_b = 0;
    return 0;
}
"""
ADCS = [10, 12, 14, 40, 16, 18, 20, 22, 25]  # the worst is step 3 (40, the longest loop)


def _fake(tmp_path):
    ops = [("I", 1)] + [("S", a, 0.1) for a in ADCS]
    (tmp_path / "fake_ctrl.h").write_text(FAKE_H)
    (tmp_path / "fake_ctrl.c").write_text(FAKE_C)
    (tmp_path / "cycles_main.c").write_text(cycles.driver_source("fake", ops))
    return ops


def _check_linear(counts):
    # even ADCs: c0 + c1 * adc exactly; the worst call is the longest loop
    even = [(a, n) for a, n in zip(ADCS, counts.per_call, strict=True) if a % 2 == 0]
    c1 = (even[1][1] - even[0][1]) / (even[1][0] - even[0][0])
    assert c1 >= 2 and c1 == int(c1)
    c0 = even[0][1] - c1 * even[0][0]
    for a, n in even:
        assert n == c0 + c1 * a
    # odd ADCs: the same plus the helper's call
    for a, n in zip(ADCS, counts.per_call, strict=True):
        if a % 2:
            assert n > c0 + c1 * a
    assert counts.worst_step == 3 and counts.worst == c0 + c1 * 40
    assert counts.median == float(np.median(counts.per_call))


def test_per_call_counts_on_the_host_follow_the_known_cost(tmp_path):
    need("valgrind")
    _fake(tmp_path)
    counts = cycles.host_counts(tmp_path, "fake", len(ADCS))
    _check_linear(counts)
    by = dict(counts.worst_functions)
    assert sum(by.values()) == counts.worst and by["fake_ctrl_step"] == counts.worst
    with pytest.raises(
        chk.ToolError, match="9 profiles for 10 steps"
    ):  # a count that does not add up
        cycles.host_counts(tmp_path, "fake", len(ADCS) + 1)


def test_per_call_counts_on_the_cortex_m4_follow_the_known_cost(tmp_path):
    need("arm-none-eabi-gcc", "qemu-system-arm")
    ex, _ = export_c(P, False, "epid", date="2000-01-01", python_run=False)
    for n in ("startup_mps2.s", "mps2_an386.ld"):
        (tmp_path / n).write_text(ex.files[n])
    _fake(tmp_path)
    counts = cycles.target_counts(tmp_path, "fake", len(ADCS))
    _check_linear(counts)
    assert counts.build.startswith("Cortex-M4F")
    assert dict(counts.worst_functions) == {"fake_ctrl_step": counts.worst}  # step 3: even


def test_a_profile_is_parsed_by_source_function():
    src = "static int f(int x)\n{\n    return x;\n}\n\n"
    src += "int g(int y,\n      int z)\n{\n    return y;\n}\n"
    spans = cycles.function_spans(src)
    assert spans == [(1, 4, "f"), (6, 10, "g")]
    profile = "\n".join([
        "events: Ir", "summary: 17", "ob=/x", "fl=/w/a_ctrl.c", "fn=g", "9 5",
        "cfl=/w/a_ctrl.c", "cfn=h", "calls=1 3", "9 7",  # inclusive: not g's self cost
        "3 2",  # f's line, inlined into g
        "fl=/usr/lib/libm.c", "fn=sqrtf", "12 10",
    ])  # fmt: skip
    total, by = cycles.parse_callgrind(profile, "a_ctrl.c", spans)
    assert total == 17 and dict(by) == {"g": 5, "f": 2, "sqrtf": 10}
    with pytest.raises(chk.ToolError, match="add to"):
        cycles.parse_callgrind(profile.replace("summary: 17", "summary: 18"), "a_ctrl.c", spans)


def test_the_templates_functions_are_found():
    from epid.codegen.export import template

    spans = cycles.function_spans(template("laws/adaptive/templates/ctrl_adaptive.c").template)
    names = [n for _, _, n in spans]
    assert {"learn", "decide", "stop_distance", "jump", "force", "encode"} <= set(names)
    assert all(a < b for a, b, _ in spans) and len(names) == len(set(names))


def test_limits_per_law_and_from_the_project():
    # the goals on the M4F (registry): issue 18's 1000 for the adaptive law; the paper's and
    # the improved law's host goals (their worst 101 and 177 with ~40 %) times 1.25
    assert cycles.instruction_limit(LAWS["adaptive"], P) == cycles.InstructionLimit(
        1000, "goal of the adaptive law"
    )
    assert cycles.instruction_limit(LAWS["paper"]).limit == 190
    assert cycles.instruction_limit(LAWS["improved"]).limit == 310
    proj = P.updated("target", {"instructions_max": 1000}, source="test")
    assert cycles.instruction_limit(LAWS["paper"], proj) == cycles.InstructionLimit(
        1000, "project [target] instructions_max"
    )


@pytest.mark.long  # the bench's host count (callgrind over 5000 steps, about 10 s)
def test_the_check_prints_its_limit_and_fails_beyond_it(tmp_path):
    need("valgrind")
    ex, traj = export_c(P, False, "epid", date="2000-01-01", law="paper")
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    params = ex.params
    from epid.codegen.export import b2b_ops

    ops = b2b_ops(P, traj, params)
    ok = chk.check_instructions(tmp_path, law_of(params), params, ops, "epid", project=P)
    # the paper's law: 101 instructions at worst on the host (README), a step of one path
    assert ok.passed, ok.figure
    assert "of 190 max (host x86-64 gcc -O2, callgrind)" in ok.figure
    assert "(limit: goal of the paper law)" in ok.figure and "(I-PD" in ok.figure
    n_b2b = sum(op[0] == "S" for op in ops)
    assert ok.values["steps"] == n_b2b + 7 * 2 * 250  # the ladder: 7 rungs, 2 x 2.5 s each
    assert 60 <= ok.values["median"] <= ok.values["worst"] <= 190
    assert ok.units["worst"] == "instruction" and ok.values["limit"] == 190
    worst = ok.values["worst"]
    tight = chk.check_instructions(tmp_path, law_of(params), params, ops, "epid",
                                   cycles.InstructionLimit(worst - 1, "test"))  # fmt: skip
    assert tight.passed is False and f"worst {worst} of {worst - 1} max" in tight.figure
    exact = chk.check_instructions(tmp_path, law_of(params), params, ops, "epid",
                                   cycles.InstructionLimit(worst, "test"))  # fmt: skip
    assert exact.passed  # "at most": the limit itself passes
    if "cortex_m4" in ok.values:
        assert ok.values["cortex_m4"]["steps"] == ok.values["steps"]
        assert "Cortex-M4F -Os (qemu): worst" in ok.figure


def test_the_check_is_not_run_without_valgrind(monkeypatch, tmp_path):
    monkeypatch.setattr(toolchain, "have", lambda tool: tool != "valgrind")
    c = chk.check_instructions(tmp_path, LAWS["paper"], None, [], "epid")
    assert c.passed is None and c.missing == ("valgrind",)
    assert chk.install_hint(c.missing) == "apt-get install valgrind"


def test_the_ladder_moves_the_drive_from_a_fresh_init_each_rung():
    from epid.laws.paper.law import ControllerParams

    params = ControllerParams.from_project(P, False)
    ops = cycles.worst_path_ops(P, False, law_of(params), params)
    inits = [i for i, op in enumerate(ops) if op[0] == "I"]
    assert len(inits) == len(cycles.LADDER) and inits[0] == 0
    adc = np.array([op[1] for op in ops])
    per_mm = P.plant.K_m * P.plant.K_AD * 1e-3  # counts per mm
    # mid-stroke (250 mm) up by 200 mm at the last rung: the piston got there (the paper's
    # law overshoots by some mm) and stayed about mid-stroke and above
    assert adc.max() >= (250 + 190) * per_mm and adc.min() >= (250 - 20) * per_mm


def test_the_adaptive_laws_phases_name_the_end_of_a_jump():
    from epid.laws.registry import make_params

    params = make_params("adaptive", P, False)
    ops = cycles.worst_path_ops(P, False, law_of(params), params)
    labels = cycles.step_phases(law_of(params), params, ops)
    assert len(labels) == sum(op[0] == "S" for op in ops)
    assert any(lb.startswith("BRK->PRE: jump ended, learned") for lb in labels)
    assert any(lb.endswith("brake guard") for lb in labels) and "HOLD" in labels


def test_a_project_instruction_budget_fails_the_real_time_check(tmp_path):
    need("arm-none-eabi-gcc", "qemu-system-arm")
    from typer.testing import CliRunner

    from epid.cli.app import app

    proj = tmp_path / "epid.toml"
    proj.write_text("[target]\ninstructions_max = 50\n")  # below the paper law's 125 (M4F)
    args = ["-v", "export-c", "--out", str(tmp_path / "c"), "--check", "--project", str(proj)]
    r = CliRunner().invoke(app, args)
    row = next(ln for ln in r.output.splitlines() if ln.startswith("real-time"))
    assert "FAIL" in row and "instructions at most 50 ([target] instructions_max)" in row
    assert r.exit_code == 1 and "1 failed (real-time)" in r.stdout.strip().splitlines()[-1]
