"""The fault campaign of issue 23, its remaining findings, each reproduced.

Every test here failed on main before its fix (the comment above it says how).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.laws.registry import LAWS, law_of

runner = CliRunner()
DATA = Path(__file__).resolve().parent.parent / "data"


def _scaled(tmp_path: Path, name: str, factor: float, columns: slice) -> Path:
    """``data/<name>`` with the values of ``columns`` multiplied by ``factor``."""
    lines = (DATA / name).read_text().splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        f[columns] = [repr(float(v) * factor) for v in f[columns]]
        out.append(",".join(f))
    path = tmp_path / f"x{factor:g}.csv"
    path.write_text("\n".join(out) + "\n")
    return path


def _one_line_error(r, code: int = 1) -> str:
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    assert len(lines) == 1, r.stderr
    return lines[0]


# ------------------------------------------------------------ 1. tracebacks
# Before: `epid fit-step` on data/step.csv times 1e300 ended in "ValueError: cannot
# convert float NaN to integer" (response.x_uniform); at 1e90 the fit's uncertainty came
# out NaN and the error blamed the columns ("gain 2.2e+05 +- nan").


@pytest.mark.parametrize("factor", [1e300, 1e90, -1e31])
def test_fit_step_on_values_beyond_any_measurement_is_one_line(tmp_path, factor):
    log = _scaled(tmp_path, "step.csv", factor, slice(1, None))
    line = _one_line_error(runner.invoke(app, ["fit-step", str(log)]))
    assert str(log) in line and "column 'u_A [V]'" in line and "t = 0 s" in line
    assert "beyond any measurement" in line


def test_values_up_to_the_bound_still_fit(tmp_path):
    # data/step.csv times 1e20 (V and Pa both far below 1e30): a fit, not a refusal
    log = _scaled(tmp_path, "step.csv", 1e20, slice(1, None))
    r = runner.invoke(app, ["fit-step", str(log), "--json"])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("column", [1, 3, 5])
def test_breakaway_with_a_1_8e308_cell_is_one_line(tmp_path, column):
    lines = (DATA / "ramp.csv").read_text().splitlines()
    f = lines[50].split(",")
    f[column] = "1.8e308"
    lines[50] = ",".join(f)
    log = tmp_path / "r.csv"
    log.write_text("\n".join(lines) + "\n")
    line = _one_line_error(runner.invoke(app, ["breakaway", str(log)]))
    assert str(log) in line and "line 51" in line


def test_breakaway_on_a_pressure_beyond_any_measurement_is_one_line(tmp_path):
    log = _scaled(tmp_path, "ramp.csv", 1e300, slice(3, 5))
    line = _one_line_error(runner.invoke(app, ["breakaway", str(log)]))
    assert "column 'up_A [V]' gives p_A" in line


# Before: `[plant] stroke = 0.01` (its range's minimum) in export-c ended in "ValueError:
# initial position -0.095 m is outside the stroke 0..0.01 m" (the 100 mm square wave of
# the export); with --check, the faults' "good" reference (mid-stroke + 50 mm), the
# runaway sequence's target (200 counts on) and the phases' jumps (40 counts) left the
# stroke: back-to-back, PIL and faults failed on the checks' own sequences.


def test_export_on_the_shortest_stroke(tmp_path):
    proj = tmp_path / "p.toml"
    proj.write_text("[plant]\nstroke = 0.01\n")
    r = runner.invoke(app, ["export-c", "--project", str(proj), "--out", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(
    "stroke", [0.01, pytest.param(0.03, marks=pytest.mark.long)]
)  # the range's end in the README's command, 30 mm in the long profile
def test_check_on_a_short_stroke_judges_the_controller_not_its_own_sequences(tmp_path, stroke):
    from epid.codegen.check import fault_scenarios
    from epid.codegen.export import Experiment, export_c
    from epid.laws.registry import make_params
    from epid.params import Project

    p = Project().updated("plant", {"stroke": stroke}, source="t")
    ref = Experiment().reference(p)
    assert 0 < ref.min() < ref.max() < stroke
    export_c(p, False, "epid")  # was a ValueError
    params = make_params("adaptive", p, False)
    # every common fault scenario's good reference is inside the stroke
    for name, ops, _, _ in fault_scenarios(law_of(params), params):
        if name == "init clears the faults":
            assert all(0 <= op[2] <= stroke for op in ops if op[0] == "S"), name
    out = tmp_path / "c"
    r = runner.invoke(app, ["export-c", "--project", _write(tmp_path, stroke), "--out",
                            str(out), "--check"])  # fmt: skip
    assert "Traceback" not in r.output
    checks = json.loads((out / "checks.json").read_text())["check"]["checks"]
    for name in ("back-to-back", "faults", "SIL"):
        assert checks[name]["status"] == "pass", (name, checks[name]["figure"])


def _write(tmp_path: Path, stroke: float) -> str:
    f = tmp_path / "s.toml"
    f.write_text(f"[plant]\nstroke = {stroke}\n")
    return str(f)


# ------------------------------------------------------ 4. exit codes of project data
# Before: a project value the law refuses (here T = 0.1 ms with the default theta = 10 ms,
# more dead time than the adaptive law's C state holds) was a UsageError: exit 2, as if
# an option were wrong, naming no file.


def test_a_project_value_the_law_refuses_is_a_data_error(tmp_path):
    proj = tmp_path / "fast.toml"
    proj.write_text("[plant]\nT = 1e-4\n")
    r = runner.invoke(app, ["export-c", "--project", str(proj), "--out", str(tmp_path / "a")])
    line = _one_line_error(r, code=1)
    assert "fast.toml: adaptive law: the valve dead time theta = 10 ms" in line
    # the same refusal for a value given to the parameters themselves stays a usage error
    from epid.errors import UsageError
    from epid.laws.registry import make_params
    from epid.params import Project

    with pytest.raises(UsageError, match="theta"):
        make_params("adaptive", Project(), False, theta=1.0)


# ------------------------------------------------- 3. a fast sampling, T = 0.1 ms
# Before: `[plant] T = 1e-4` (with theta = 0.4 ms, what the adaptive law's C state holds)
# ran export-c --check for 133 s, and its real-time check failed on the tool, not the
# controller: the 705 000 steps of the back-to-back input and the ladder overflowed the
# board's flash by 0.7 MB. Now at most cycles.MAX_STEPS steps are traced.


def test_the_real_time_sequence_is_capped_by_cutting_holds():
    from epid.codegen.cycles import capped

    ops = [("I", 5), *[("S", 5, 0.1)] * 10, *[("S", 6, 0.2)] * 3, ("I", 6), *[("S", 6, 0.2)] * 8]
    assert capped(ops, 21) == (ops, None)  # fits: unchanged
    out, h = capped(ops, 12)  # the largest h with min(10, h) + min(3, h) + min(8, h) <= 12
    assert h == 4 and sum(op[0] == "S" for op in out) == 11
    assert out[0] == ("I", 5) and out[1:5] == [("S", 5, 0.1)] * 4 and ("I", 6) in out
    # a hold ends at an init even when the reference stays
    assert out.index(("I", 6)) == 1 + 4 + 3


def test_the_ladder_at_a_fast_sampling_has_at_most_its_share_of_steps():
    from epid.codegen import cycles
    from epid.laws.registry import make_params
    from epid.params import Project

    p = Project().updated("plant", {"T": 1e-4}, source="t")
    p = p.updated("pressure", {"theta": 4e-4}, source="t")
    params = make_params("adaptive", p, False)
    half = cycles.MAX_STEPS // 2
    ladder = cycles.worst_path_ops(p, False, law_of(params), params, max_steps=half)
    assert sum(op[0] == "S" for op in ladder) <= half
    # the paper's T = 10 ms: the ladder is the full one (2.5 s holds)
    q = Project()
    full = cycles.worst_path_ops(q, False, LAWS["adaptive"], make_params("adaptive", q, False),
                                 max_steps=half)  # fmt: skip
    assert sum(op[0] == "S" for op in full) == 2 * len(cycles.LADDER) * 250


# ------------------------------------------------ 4. matplotlib's bare lines on stderr
# Before: matplotlib's logger (e.g. "posx and posy should be finite values" for a text
# at an infinite position, "Locator attempting to generate ... ticks") printed bare lines on
# stderr through Python's last-resort handler, beside epid's "epid: warning:" lines.


def test_matplotlibs_log_lines_are_epid_warnings(capfd):
    import logging

    from epid.errors import EpidWarning
    from epid.plots import pyplot

    pyplot()  # what every figure of epid takes matplotlib from
    msg = "Locator attempting to generate 2001 ticks, which exceeds Locator.MAXTICKS (1000)."
    with pytest.warns(EpidWarning, match="the figure: Locator attempting"):
        logging.getLogger("matplotlib.ticker").warning(msg)  # as matplotlib.ticker logs it
    assert "Locator" not in capfd.readouterr().err
