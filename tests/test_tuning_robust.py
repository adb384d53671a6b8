"""The damping optimum robust to the dead time (epid/tuning/robust.py, designs.py; issue 19,
part 1): its margins, that it is the fastest of its family, the paper's oracles beside it,
the CLI's --paper / --D flags, --json with both designs, and --save -> export-c."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import EpidWarning
from epid.params import Project
from epid.projectfile import load_project
from epid.tuning import (
    PAPER_RATIOS,
    Requirements,
    damping_optimum_gains,
    discrete_ipd,
    plant_from_project,
    robust_ratios,
    tune_designs,
)
from epid.tuning.margins import sampled_margins
from epid.tuning.robust import D_MAX, REL_TOL
from tests.rigs import VALIDATION, rig

P = Project()
REQ = Requirements()
runner = CliRunner()


def _sampled(project: Project, loaded: bool, d: float, theta: float):
    """The full sampled margins (epid.tuning.margins, as tune reports them) of (0.37, d, d)."""
    plant = plant_from_project(project, loaded)
    law = discrete_ipd(*damping_optimum_gains(plant, 0.37, d, d), project.plant.T)
    return sampled_margins(plant, law, theta)


def _designs(project: Project = P, loaded: bool = False, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EpidWarning)
        return tune_designs(project, loaded, **kw)


# ------------------------------------------------------------- the paper's project


@pytest.mark.parametrize("loaded", [False, True])
def test_the_robust_design_keeps_45_deg_and_6_db_with_the_dead_time(loaded):
    d = _designs(loaded=loaded)
    assert d.exported == "robust" and d.search.found
    r = d.robust
    m = r.margins.sampled  # ZOH at T = 10 ms, theta = 10 ms ([pressure] theta), N = 20
    assert r.margins.dead_time == 0.01 and r.law.T == 0.01 and r.law.N == 20
    assert m.stable and m.phase_margin >= math.radians(45.0)
    assert m.gain_margin_db >= 6.0
    assert m.lower_gain_margin is None  # stable down to zero gain (nothing more asked)
    # the damping-optimum shape: D2 the paper's, D3 = D4 lowered; Eq. 15 holds (T_1 = T_e)
    assert r.D2 == 0.37 and r.D3 == r.D4 < 0.5
    assert_allclose((r.K_R, r.T_1, r.T_D), damping_optimum_gains(r.plant, r.D2, r.D3, r.D4))
    # PM is the binding margin: within the bisection's tolerance of 45 deg
    assert math.degrees(m.phase_margin) < 45.0 + 0.2
    # and the step with the dead time is aperiodic-like and settles (sampled, theta)
    s = r.sampled_dead_time
    assert s is not None and s.overshoot < 1.0 and s.settling_time < 3.0


def test_the_robust_designs_numbers_on_the_papers_project():
    # measured with this search (the README's table); the paper's design beside them is
    # the oracle of Eq. 15 (10.45 / 0.138 / 0.043 and 0.98 / 0.525 / 0.109)
    u, lo = _designs(), _designs(loaded=True)
    assert_allclose([u.robust.D3, u.robust.K_R, u.robust.T_1, u.robust.T_D],
                    [0.2800, 1.8366, 0.4413, 0.1178], rtol=2e-3)  # fmt: skip
    assert_allclose([lo.robust.D3, lo.robust.K_R, lo.robust.T_1, lo.robust.T_D],
                    [0.4368, 0.6493, 0.6921, 0.1273], rtol=2e-3)  # fmt: skip
    # to the printed digits unloaded; loaded within 1 % (tests/test_tuning.py: the printed
    # values fit 4.67 kg, Table 1's load gives 4.71 kg)
    assert [round(u.paper.K_R, 2), round(u.paper.T_1, 3), round(u.paper.T_D, 3)] == [
        10.45, 0.138, 0.043]  # fmt: skip
    assert_allclose([lo.paper.K_R, lo.paper.T_1, lo.paper.T_D], [0.98, 0.525, 0.109], rtol=0.01)
    assert (u.paper.D2, u.paper.D3, u.paper.D4) == PAPER_RATIOS
    # the paper's design misses: unstable unloaded (PM -7.7 deg), 33 deg loaded
    assert u.meets("paper") == ["unstable"]
    assert not lo.paper.margins.sampled.phase_margin >= math.radians(45.0)
    assert_allclose(math.degrees(u.paper.margins.sampled.phase_margin), -7.67, atol=0.01)


@pytest.mark.parametrize("loaded", [False, True])
def test_the_robust_design_is_the_fastest_of_its_family(loaded):
    s = _designs(loaded=loaded).search
    d = s.scale
    # the search's bracket: d meets the margins, the next one up (within REL_TOL) misses
    assert s.faster is not None and s.faster / d - 1.0 <= REL_TOL
    assert s.faster_misses and "phase margin" in s.faster_misses[0]
    # by the full margins (not the search's lighter judge): d meets them, 1 % faster misses
    assert REQ.violations(_sampled(P, loaded, d, 0.01)) == []
    faster = REQ.violations(_sampled(P, loaded, d * 1.01, 0.01))
    assert faster and faster[0].startswith("phase margin")
    # faster = larger d = smaller T_e = a2 / (a1 D2 d^2)
    plant = plant_from_project(P, loaded)
    T_e = damping_optimum_gains(plant, 0.37, d, d)[1]
    assert damping_optimum_gains(plant, 0.37, d * 1.01, d * 1.01)[1] < T_e


# --------------------------------------------------- validated on other plants (seeds)


@pytest.mark.parametrize("seed", list(VALIDATION)[:8])
def test_the_search_on_the_rig_familys_validation_plants(seed):
    # tests/rigs.py's validation rigs (seeds 100-107): their plants and valve delays (0-25
    # ms); the search was written on the paper's project alone
    proj, delay = rig(seed)
    proj = dataclasses.replace(proj, pressure=dataclasses.replace(proj.pressure, theta=delay))
    for loaded in (False, True):
        plant = plant_from_project(proj, loaded)
        s = robust_ratios(plant, proj.plant.T, delay)
        assert s.found, s.reason
        assert REQ.violations(_sampled(proj, loaded, s.scale, delay)) == []
        if s.scale < D_MAX:  # not the paper's design already: 1 % faster misses
            assert REQ.violations(_sampled(proj, loaded, s.scale * 1.01, delay))


@pytest.mark.parametrize("theta", [0.0, 0.005, 0.02, 0.04])
def test_the_search_judges_as_the_full_margins_do(theta):
    # the search's light judge (_misses: PM first, 3 eigenproblems) against
    # Requirements.violations of the full margins, across d, at several dead times
    from epid.tuning.loops import plant_response
    from epid.tuning.robust import _misses, _search_grid

    plant = plant_from_project(P, False)
    grid = _search_grid(plant, 0.01, 0.37, 0.078)
    G = plant_response(plant, 0.01, theta, grid)
    for d in np.geomspace(0.1, 0.5, 12):
        law = discrete_ipd(*damping_optimum_gains(plant, 0.37, d, d), 0.01)
        full = REQ.violations(sampled_margins(plant, law, theta))
        light = _misses(plant, law, theta, grid, G, REQ)
        assert bool(full) == bool(light), (d, full, light)


def test_the_robust_design_slows_as_the_dead_time_grows():
    scales = [robust_ratios(plant_from_project(P, False), 0.01, th).scale
              for th in (0.0, 0.01, 0.02, 0.05)]  # fmt: skip
    assert all(a > b for a, b in zip(scales, scales[1:], strict=False))
    # without any dead time the ZOH and the D filter alone still need a slower design than
    # the paper's (its sampled loop has 14 deg then: tests/test_margins.py)
    assert scales[0] < 0.5


def test_a_dead_time_too_long_exports_the_papers_design_with_a_warning(tmp_path):
    # 0.8 s of dead time at T = 0.1 s: no D3 = D4 down to the floor (0.078) keeps 45 deg
    slow = dataclasses.replace(
        P,
        plant=dataclasses.replace(P.plant, T=0.1),
        pressure=dataclasses.replace(P.pressure, theta=0.8),
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", EpidWarning)
        d = tune_designs(slow)
    assert d.robust is None and d.exported == "paper" and not d.search.found
    said = [str(w.message) for w in caught if "no damping optimum" in str(w.message)]
    assert len(said) == 1 and "shorter dead time" in said[0] and "exporting the paper's" in said[0]
    # the CLI: one warning line, exit 0, the paper's design exported
    f = tmp_path / "slow.toml"
    f.write_text("[plant]\nT = 0.1\n\n[pressure]\ntheta = 0.8\n")
    r = runner.invoke(app, ["tune", "--json", "--project", str(f)])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data["exported"] == "paper" and "robust" not in data["designs"]
    assert (
        data["robust_search"]["found"] is False and data["K_R"] == data["designs"]["paper"]["K_R"]
    )
    lines = [ln for ln in r.stderr.splitlines() if "no damping optimum" in ln]
    assert len(lines) == 1 and lines[0].startswith("epid: warning:")


# --------------------------------------------------------------------------- the CLI


def test_cli_json_holds_both_designs_and_marks_the_exported_one():
    r = runner.invoke(app, ["tune", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["exported"] == "robust" and set(d["designs"]) == {"paper", "robust"}
    # the top-level keys are the exported design's (as before this change)
    for k in ("K_R", "T_1", "T_D", "D2", "D3", "D4"):
        assert d[k] == d["designs"]["robust"][k]
    assert d["designs"]["robust"]["meets_requirements"] is True
    assert d["designs"]["paper"]["meets_requirements"] is False
    assert d["designs"]["paper"]["misses"] == ["unstable"]
    assert_allclose(d["designs"]["paper"]["K_R"], 10.4527, rtol=1e-4)
    assert d["robust_search"]["requirements"]["phase_margin"] == math.radians(45.0)
    u = d["units"]
    assert (
        u["designs.paper.K_R"] == "V/V"
        and u["designs.robust.margins.sampled.phase_margin"] == "rad"
    )
    assert u["robust_search.dead_time"] == "s"


def test_cli_paper_and_ratio_flags_choose_the_exported_design():
    r = runner.invoke(app, ["tune", "--json", "--paper"])
    d = json.loads(r.stdout)
    assert d["exported"] == "paper" and d["K_R"] == d["designs"]["paper"]["K_R"]
    r = runner.invoke(app, ["tune", "--json", "--D3", "0.3", "--D4", "0.35"])
    d = json.loads(r.stdout)
    assert d["exported"] == "ratios" and set(d["designs"]) == {"paper", "robust", "ratios"}
    assert (d["D2"], d["D3"], d["D4"]) == (0.37, 0.3, 0.35)  # D2 the paper's when not given
    # the measurement: about 30 deg at 24 rad/s with the 10 ms dead time
    s = d["margins"]["sampled"]
    assert_allclose([math.degrees(s["phase_margin"]), s["crossover_frequency"]], [30, 24], atol=2)
    r = runner.invoke(app, ["tune", "--paper", "--D3", "0.3"])
    assert r.exit_code == 2 and "--paper" in r.output


def test_cli_table_shows_the_designs_side_by_side():
    r = runner.invoke(app, ["tune"], terminal_width=200)
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    head = next(ln for ln in lines if ln.startswith("design "))
    assert head.split() == ["design", "paper", "unit", "robust", "(exported)"]
    k_r = next(ln for ln in lines if ln.startswith("K_R ")).split()
    assert k_r == ["K_R", "10.45", "V/V", "1.837"]  # 4 significant digits
    pm = next(ln for ln in lines if ln.startswith("phase margin, sampled, 10 ms")).split()
    assert pm[5:8] == ["-7.674", "deg", "45.03"]
    meets = next(ln for ln in lines if ln.startswith("meets the margins")).split()
    assert meets[3:] == ["no:", "unstable", "yes"]
    assert "exported: the robust design" in r.output


def test_save_then_export_c_carries_the_saved_gains(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text("")
    r = runner.invoke(app, ["tune", "--save", "--json", "--project", str(f)])
    assert r.exit_code == 0, r.output
    tuned = json.loads(r.stdout)
    saved = load_project(f)
    c = saved.controller(False)
    assert_allclose([c.K_R, c.T_1, c.T_D, c.D3], [tuned["K_R"], tuned["T_1"], tuned["T_D"],
                                                  tuned["D3"]])  # fmt: skip
    assert saved.sources["controller.unloaded.K_R"].startswith("epid tune, robust design")
    out = tmp_path / "c"
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(out), "--json",
                            "--project", str(f)])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert_allclose(json.loads(r.stdout)["constants"]["K_R"], tuned["K_R"], rtol=1e-6)
    assert "retuned" not in r.stderr
    # --paper --save: the paper's gains, and export-c carries those
    r = runner.invoke(app, ["tune", "--paper", "--save", "--force", "--project", str(f)])
    assert r.exit_code == 0, r.output
    assert_allclose(load_project(f).controller(False).K_R, 10.4527, rtol=1e-4)
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(out), "--force",
                            "--json", "--project", str(f)])  # fmt: skip
    assert_allclose(json.loads(r.stdout)["constants"]["K_R"], 10.4527, rtol=1e-4)


def test_export_c_on_the_default_gains_exports_the_robust_design(tmp_path):
    # no project file: the [controller] defaults are the paper's design; export-c retunes
    # them by tune's default design (the robust one) and says so; --keep-gains keeps them
    out = tmp_path / "c"
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    robust = _designs().robust
    assert_allclose(json.loads(r.stdout)["constants"]["K_R"], robust.K_R, rtol=1e-6)
    assert "retuned [controller.unloaded]: the default gains, the paper's design, miss" in r.stderr
    assert "warning" not in r.stderr  # nothing about a phase margin of gains not exported
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(out), "--force",
                            "--json", "--keep-gains"])  # fmt: skip
    assert json.loads(r.stdout)["constants"]["K_R"] == pytest.approx(10.45, rel=1e-6)
    assert "retuned" not in r.stderr


def test_the_requirements_judge_each_margin_and_the_lower_gain_margin_only_where_there_is_one():
    from epid.tuning.margins import Margins

    def m(pm_deg: float, gm_db: float | None, lgm_db: float | None, stable: bool = True):
        f = lambda db: None if db is None else 10 ** (db / 20)  # noqa: E731
        return Margins(stable, f(gm_db), 1.0, f(lgm_db), 1.0, math.radians(pm_deg), 1.0, 0.1)

    assert REQ.violations(m(45.0, 6.0, None)) == []  # at the limits: met
    assert REQ.violations(m(50.0, None, -6.0)) == []  # GM infinite, lower GM at -6 dB
    assert REQ.violations(m(44.9, 6.0, None)) == ["phase margin 44.90 deg < 45 deg"]
    assert REQ.violations(m(50.0, 5.9, None)) == ["gain margin 5.90 dB < 6 dB"]
    # conditionally stable: a gain that may drop only to -3 dB is not enough (-6 dB asked)
    assert REQ.violations(m(50.0, 8.0, -3.0)) == ["lower gain margin -3.00 dB > -6 dB"]
    assert REQ.violations(m(-5.0, None, None, stable=False)) == ["unstable"]


def test_the_search_is_short():
    # 12 candidates unloaded, 10 loaded on the paper's project (bench/bench_tune.py: about
    # 20 ms of CPU each search); a scan or bisection that lost its way would take more
    for loaded, most in ((False, 12), (True, 10)):
        s = robust_ratios(plant_from_project(P, loaded), 0.01, 0.01)
        assert s.evaluations <= most
