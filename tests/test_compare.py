"""epid compare (issue 22, part 3): two or more controllers on the same simulated
experiment; the core (epid.sim.compare), the figure (epid.plots.compare) and the command.

The runs are short (2-4 s of the square wave, 9 s of the moves) to keep the module fast;
the truths are epid's own: the same law twice gives the same run, a controller's figures
are those of ``epid simulate square`` with its law, and those of the accuracy check's
functions on the same run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from typer.testing import CliRunner

from epid.cli.app import app
from epid.params import Project
from epid.sim.closedloop import Trajectory
from epid.sim.compare import (
    MAX_SIMULATED,
    Comparison,
    Gains,
    Metrics,
    compare,
    controllers,
    reference,
)
from tests.figures import layout_problems, legend_covers_data

runner = CliRunner()
P = Project()
#: a short square wave: up at one sample, down at 2 s, 4 s in all (two steps)
SHORT = {"duration": 4.0, "period": 4.0}


def _invoke(*args: str):
    return runner.invoke(app, ["compare", *args])


@pytest.fixture(scope="module")
def laws2() -> Comparison:
    """adaptive and paper, both loads, on the short square wave."""
    cases = controllers(["adaptive", "paper"], [("p", P)], loads=(False, True))
    return compare(P, cases, "square", **SHORT)


# ------------------------------------------------------------------------------- core


def test_a_law_compared_with_itself_gives_identical_rows():
    # the same controller twice on the same drive, reference and noise seed: every sample
    # and every figure equal (the seed is the comparison's, not a new one per run)
    cases = controllers(["paper", "paper"], [("p", P)])
    assert [c.label for c in cases] == ["paper", "paper #2"]
    a, b = compare(P, cases, "square", **SHORT).runs
    assert a.metrics.to_dict() == b.metrics.to_dict()
    assert_array_equal(a.trajectory.x, b.trajectory.x)
    assert_array_equal(a.trajectory.dac_a, b.trajectory.dac_a)


def test_another_seed_gives_another_run_the_same_seed_the_same():
    cases = controllers(["paper", "paper"], [("p", P)])
    one = compare(P, cases, "square", seed=1, duration=2.0)
    zero = compare(P, cases, "square", seed=0, duration=2.0)
    assert one.seed == 1 and zero.seed == 0
    assert not np.array_equal(one.runs[0].trajectory.x, zero.runs[0].trajectory.x)
    assert_array_equal(one.runs[0].trajectory.x, one.runs[1].trajectory.x)


def test_each_row_is_what_simulate_square_reports_for_its_law_and_load(laws2):
    # the simulator truth of `epid simulate square --law L [--loaded]` (the same run): its
    # maxima and its steps, exactly
    from epid.sim.experiments import run_experiment

    for run in laws2.runs:
        c = run.controller
        r = run_experiment("square", P, loaded=c.loaded, law=c.law, **SHORT).result.to_dict()
        m = run.metrics.to_dict()
        for key in ("max_overshoot", "max_steady_state_error", "max_settling_time"):
            assert m[key] == r[key], (c.label, key)
        assert m["steps"] == r["steps"]
    by = {r.controller.label: r.metrics for r in laws2.runs}
    # the paper's law hunts (docs/closed_loop.md: several mm, valves never quiet); the
    # adaptive law holds +/-1 mm
    assert by["paper, unloaded"].max_steady_state_error > 3e-3
    assert by["paper, unloaded"].quiet_share == 0.0
    assert by["adaptive, unloaded"].max_steady_state_error <= 1e-3
    assert by["adaptive, unloaded"].within == by["adaptive, unloaded"].moves == 2


def test_the_moves_are_the_accuracy_checks_and_judged_by_its_functions():
    # the accuracy check's experiment (epid.codegen.checks.accuracy): start 150 mm, Figure 8's
    # 350 -> 150 mm, then the rig family's plan, each held 4 s unloaded; 9 s = 3 steps
    from epid.codegen.checks.accuracy import AccuracyExperiment, evaluate, moves

    exp = AccuracyExperiment.of(P, False)
    ref, x0, config = reference("moves", P, False, duration=9.0)
    assert x0 == exp.x0 == 0.15
    assert_array_equal(ref, exp.reference(P)[:900])
    assert config.valve_delay == P.pressure.theta and config.seed == 0
    cases = controllers(["adaptive", "improved"], [("p", P)])
    cmp = compare(P, cases, "moves", duration=9.0)
    targets = moves(P.plant.stroke)[1]
    for run in cmp.runs:
        assert [s.x_ref for s in run.metrics.steps] == list(targets[:3])
        acc = evaluate(run.trajectory, x0, 1e-3)
        assert run.metrics.quiet_share == acc.quiet_share
        assert run.metrics.within == sum(acc.within)


def test_valve_switches_count_reversals_between_a_and_b():
    # by hand: A, A, vented, B, B, A, vented, A, B: A->B, B->A, A->B = 3 (vented skipped)
    a = np.array([5, 5, 0, 0, 0, 7, 0, 3, 0, 0], float)
    b = np.array([0, 0, 0, 4, 4, 0, 0, 0, 2, 0], float)
    n = a.size
    t = np.arange(n) * 0.01
    ref = np.r_[0.15, np.full(n - 1, 0.16)]
    z = np.zeros(n)
    tr = Trajectory(t, ref, ref.copy(), ref.copy(), a, b, z, z, z, z, z, z)
    m = Metrics.of(tr, 0.15)
    assert m.valve_switches == 3
    assert m.moves == 1 and m.max_overshoot == 0.0  # x == x_ref throughout


def test_gains_reach_the_controller_and_label_it():
    g1, g2 = Gains.of(10.45, 0.138, 0.043), Gains.of(5.0, 0.2, 0.05)
    cases = controllers(["adaptive", "paper"], [("p", P)], [g1, g2])
    # the adaptive law runs no gains: one controller; the paper's law one per gain set
    assert [c.label for c in cases] == [
        "adaptive", "paper, K_R 10.45, T_1 0.138 s, T_D 0.043 s",
        "paper, K_R 5, T_1 0.2 s, T_D 0.05 s",
    ]  # fmt: skip
    assert cases[2].to_dict()["gains"] == {"K_R": 5.0, "T_1": 0.2, "T_D": 0.05}
    from epid.laws.registry import make_params

    params = make_params("paper", cases[2].project, False)
    assert params.K_R == 5.0 and params.T_1 == 0.2 and params.T_D == 0.05
    # gains from another project: its [controller.*], per load case
    other = P.updated("controller.loaded", {"K_R": 2.0}, source="test")
    g = Gains("gains of other.toml", project=other)
    assert g.values_for(True) == (2.0, P.controller_loaded.T_1, P.controller_loaded.T_D)
    assert g.values_for(False) == (10.45, 0.138, 0.043)


def test_labels_name_what_varies():
    q = P.updated("plant", {"m_L": 3.0}, source="test")
    cases = controllers(["paper"], [("a.toml", P), ("b.toml", q)], loads=(False, True))
    assert [c.label for c in cases] == ["a.toml, unloaded", "a.toml, loaded",
                                        "b.toml, unloaded", "b.toml, loaded"]  # fmt: skip
    assert [c.name for c in cases] == ["a.toml", "a.toml", "b.toml", "b.toml"]


def test_prepare_is_called_once_per_project_and_load_for_laws_with_gains():
    calls = []

    def prepare(p, loaded):
        calls.append(loaded)
        return p

    controllers(["adaptive", "paper", "improved"], [("p", P)], loads=(False, True),
                prepare=prepare)  # fmt: skip
    assert sorted(calls) == [False, True]
    calls.clear()
    controllers(["adaptive"], [("p", P)], loads=(False, True), prepare=prepare)
    assert calls == []  # the adaptive law runs no gains: nothing to retune


def test_the_core_refuses_what_cannot_be_compared():
    from epid.errors import UsageError

    with pytest.raises(UsageError, match="two or more controllers, got 1"):
        controllers(["paper"], [("p", P)])
    gainless = "runs no I-PD gains; add --law combined or paper or improved"
    with pytest.raises(UsageError, match=gainless):
        controllers(["adaptive"], [("p", P)], [Gains.of(1.0, 0.1, 0.01)] * 2)
    with pytest.raises(UsageError, match="at most 8"):
        controllers(["paper"] * 9, [("p", P)])
    cases = controllers(["adaptive", "paper"], [("p", P)])
    with pytest.raises(UsageError, match=f"more than {MAX_SIMULATED:.0f} s"):
        compare(P, cases, "square", duration=0.6 * MAX_SIMULATED)
    with pytest.raises(UsageError, match="no step"):
        compare(P, cases, "square", duration=0.01)
    with pytest.raises(UsageError, match="choose square or moves"):
        compare(P, cases, "ramp")


# ------------------------------------------------------------------------------ figure


def test_the_figure_overlays_every_controller_with_the_band_and_errors(laws2):
    from epid.plots.compare import draw_compare

    fig = draw_compare(laws2)
    assert len(fig.axes) == 4  # position and error panels, unloaded and loaded columns
    ax_x, ax_x2, ax_e = fig.axes[0], fig.axes[1], fig.axes[2]
    assert ax_x.get_ylabel() == "x [mm], unloaded" and ax_x2.get_ylabel() == "x [mm], loaded"
    assert ax_e.get_ylabel() == "x - x_ref [mm]" and ax_e.get_xlabel() == "t [s]"
    lines = {ln.get_label(): ln for ln in ax_x2.get_lines()}
    run = next(r for r in laws2.runs if r.controller.label == "paper, loaded")
    assert_allclose(lines["paper"].get_ydata(), 1e3 * run.trajectory.x)
    # one colour a controller in both columns; the hunting paper's law drawn below
    first = {ln.get_label(): ln for ln in ax_x.get_lines()}
    assert first["paper"].get_color() == lines["paper"].get_color()
    assert first["paper"].get_color() != first["adaptive"].get_color()
    assert first["paper"].get_zorder() < first["adaptive"].get_zorder()
    # the +/-1 mm band around each target once held: 350 mm then 150 mm
    spans = []
    for band in ax_x.collections:  # the bands are the panel's only filled areas
        v = band.get_paths()[0].vertices
        spans.append((v[:, 0].min(), v[:, 0].max(), v[:, 1].min(), v[:, 1].max()))
    T = P.plant.T  # the wave (period 4 s) is one sample late: up at T, down at 2 s + T
    assert_allclose(sorted(spans), [(T, 2 + T, 349.0, 351.0), (2 + T, 4.0, 149.0, 151.0)],
                    atol=1e-9)  # fmt: skip
    assert {t.get_text() for t in ax_x.get_legend().get_texts()} == {
        "reference x_ref",
        "+/-1 mm",
        "adaptive",
        "paper",
    }
    assert {t.get_text() for t in ax_e.get_legend().get_texts()} == {
        "+/-1 mm",
        "+/-1 count (0.2441 mm)",
    }
    assert layout_problems(fig) == []
    assert [legend_covers_data(ax) for ax in fig.axes] == [0, 0, 0, 0]


# --------------------------------------------------------------------------------- CLI


def test_cli_paper_overshoot_is_simulate_squares(tmp_path):
    # the acceptance truth: the paper's law's figures in epid compare are those of
    # epid simulate square --law paper --json on the same experiment
    args = ["--duration", "4", "--period", "4"]
    sq = runner.invoke(app, ["simulate", "square", "--law", "paper", "--json",
                             "--out", str(tmp_path / "sq.csv"), *args])  # fmt: skip
    cmp = _invoke("--law", "paper,adaptive", "--json", *args)
    assert sq.exit_code == 0 and cmp.exit_code == 0, cmp.output
    s, c = json.loads(sq.stdout), json.loads(cmp.stdout)
    row = c["controllers"][0]
    assert row["law"] == "paper" and row["label"] == "paper"
    assert row["max_overshoot"] == s["max_overshoot"]
    assert row["max_steady_state_error"] == s["max_steady_state_error"]
    assert row["steps"] == s["steps"]


def test_cli_json_is_si_with_a_unit_for_every_number():
    r = _invoke("--law", "adaptive", "--law", "improved", "--json", "--duration", "2")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    units = d["units"]
    assert units["controllers.max_overshoot"] == "m" and units["count"] == "m"
    assert units["controllers.max_settling_time"] == "s"
    assert units["controllers.steps.overshoot"] == "m"
    assert d["count"] == 1 / (20.0 * 204.8)  # one ADC count, Table 1: K_m 20 V/m, K_AD 204.8
    assert d["tolerance"] == 1e-3 and d["experiment"] == "square"
    assert [c["label"] for c in d["controllers"]] == ["adaptive", "improved"]

    def numbers(obj, prefix=""):
        for k, v in obj.items():
            key = f"{prefix}{k}"
            if isinstance(v, dict):
                yield from numbers(v, key + ".")
            elif isinstance(v, list) and v and isinstance(v[0], dict):
                for item in v:
                    yield from numbers(item, key + ".")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                yield key

    missing = {k for k in numbers({x: y for x, y in d.items() if x not in ("units", "project")})
               if k not in units}  # fmt: skip
    assert missing == set()
    # the improved law runs I-PD gains (shown, SI); the adaptive law none. The project's
    # default gains (the paper's design) are retuned, as export-c does, to the design epid
    # tune exports (robust to the dead time: issue 19)
    from epid.tuning import default_design

    assert d["controllers"][0]["gains"] is None
    t, _ = default_design(P, False)
    assert d["controllers"][1]["gains"] == {"K_R": t.K_R, "T_1": t.T_1, "T_D": t.T_D}


def test_cli_table_in_mm_s_and_percent(tmp_path):
    png = tmp_path / "cmp.png"
    r = _invoke(
        "--law",
        "paper",
        "--both-loads",
        "--duration",
        "4",
        "--period",
        "4",
        "--plot",
        str(png),
        "--keep-gains",
    )  # fmt: skip  (the paper's own gains)
    assert r.exit_code == 0, r.output
    assert png.stat().st_size > 0 and f"wrote {png}" in r.stdout
    lines = r.stdout.splitlines()
    head = next(ln for ln in lines if ln.startswith("controller"))
    assert "overshoot mm" in head and "settling 2 % s" in head and "quiet holds %" in head
    cases = controllers(["paper"], [("p", P)], loads=(False, True))
    want = compare(P, cases, "square", **SHORT)
    for run in want.runs:
        m = run.metrics
        row = next(ln for ln in lines if ln.startswith(run.controller.label + " "))
        cells = row.split()
        assert f"{1e3 * m.max_overshoot:.2f}" == cells[2]  # mm
        assert f"{100 * m.quiet_share:.0f}" in cells and f"{m.within}/{m.moves}" == cells[-1]
    # the gains each I-PD ran, where the label does not show them
    assert "paper, unloaded: paper law, K_R 10.45 V/V, T_1 0.138 s, T_D 0.043 s" in r.stdout
    again = _invoke("--law", "paper", "--both-loads", "--duration", "2", "--plot", str(png))
    assert again.exit_code == 2 and "--force" in again.stderr


def test_cli_gains_from_numbers_and_from_a_project(tmp_path):
    other = tmp_path / "other.toml"
    other.write_text("[controller.unloaded]\nK_R = 4.0\nT_1 = 0.3\nT_D = 0.05\n")
    r = _invoke("--gains", "10.45,0.138,0.043", "--gains", str(other), "--json",
                "--duration", "2")  # fmt: skip
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)["controllers"]
    assert [c["law"] for c in rows] == ["paper", "paper"]  # the law that runs gains
    assert rows[0]["label"] == "K_R 10.45, T_1 0.138 s, T_D 0.043 s"
    assert rows[1]["label"] == f"gains of {other}"
    assert rows[1]["gains"] == {"K_R": 4.0, "T_1": 0.3, "T_D": 0.05}


def test_cli_projects_run_on_the_first_projects_drive(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("")
    b.write_text("[controller.unloaded]\nK_R = 4.0\nT_1 = 0.3\nT_D = 0.05\n")
    r = _invoke("--law", "paper", "--project", str(a), "--project", str(b), "--json",
                "--duration", "2", "--keep-gains")  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["plant"] == str(a) and d["project"]["path"] == str(a)
    assert [c["project"] for c in d["controllers"]] == [str(a), str(b)]
    assert d["controllers"][1]["gains"]["K_R"] == 4.0


@pytest.mark.parametrize(
    "args, message",
    [
        (["--law", "adaptive,papr"], "--law 'papr': no such law; did you mean 'paper'?"),
        (["--law", "paper"], "two or more controllers, got 1"),
        ([], "two or more controllers, got 1"),
        (["--law", "adaptive", "--gains", "1,0.1,0.01", "--gains", "2,0.1,0.01"],
         "runs no I-PD gains"),
        (["--gains", "1,0.1"], "give three numbers K_R,T_1,T_D"),
        (["--gains", "1,0,0.01", "--gains", "2,0.1,0.01"], "--gains T_1 0: must be within"),
        (["--gains", "nosuch.toml", "--law", "paper,improved"], "or a project file; no such"),
        (["--law", "adaptive,paper", "--loaded", "--both-loads"], "give one"),
        (["--law", "adaptive,paper", "--experiment", "moves", "--period", "2"],
         "--period shapes the square wave"),
        (["--law", "adaptive,paper", "--duration", "3600"], "more than 3600 s"),
        (["--law", "adaptive,paper", "--experiment", "ramp"], "choose square or moves"),
        (["--law", "adaptive,paper", "--amplitude", "300"], "leaves the stroke"),
    ],
)  # fmt: skip
def test_cli_errors_are_one_line_and_exit_2(args, message):
    r = _invoke(*args)
    assert r.exit_code == 2, r.output
    err = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    assert len(err) == 1 and message in err[0], r.stderr
    assert "Traceback" not in r.output


def test_cli_json_error_is_one_object():
    r = _invoke("--law", "paper", "--json")
    assert r.exit_code == 2
    assert json.loads(r.stdout) == {"error": r.stderr.split("epid: error: ")[1].strip(),
                                    "exit_code": 2}  # fmt: skip


def test_help_teaches_with_an_example():
    r = runner.invoke(app, ["compare", "--help"])
    assert r.exit_code == 0
    assert "Example: epid compare --law adaptive,paper --both-loads --plot compare.png" in (
        " ".join(r.output.split())
    )


def test_the_chain_compares_the_chain_laws_with_the_core(tmp_path, monkeypatch):
    # the report's comparison figure is epid compare's, on the project the chain tuned;
    # its figures equal the chain's per-law square runs (the report's numbers). Both take
    # their reference from closedloop.square_wave: cut to 2 s here, to keep the test fast
    import epid.plots.closedloop as pcl
    import epid.sim.closedloop as cl
    from epid.chain.result import Case
    from epid.chain.run import ChainResult, _closed_loop_stages

    wave = cl.square_wave
    monkeypatch.setattr(cl, "square_wave", lambda p, a, per, d: wave(p, a, per, 2.0))
    monkeypatch.setattr(pcl, "plot_square", lambda log, path: path)  # not this test's figure
    res = ChainResult(tmp_path, P)
    (tmp_path / "figures").mkdir()
    _closed_loop_stages(res, lambda _m: None, tmp_path / "figures")
    st = res.stages[0]
    assert st.name == "simulate compare (combined vs paper, both loads)" and st.status == "done"
    assert st.figure == tmp_path / "figures" / "compare.png" and st.figure.exists()
    for run in st.result.runs:
        c = run.controller
        loop = res.closed_loop[Case(c.law, c.loaded)]
        assert run.metrics.max_overshoot == loop.max_overshoot
        assert run.metrics.max_steady_state_error == loop.max_steady_state_error


def test_the_readme_lists_the_command():
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    assert "| `epid compare` |" in readme and "epid compare --law adaptive,paper" in readme
