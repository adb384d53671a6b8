"""Stribeck friction (epid.identify.friction, Eq. 2) and ``epid friction``.

Truths: the simulator's ``friction`` experiment (F_c 24.5 N, F_s 35 N, v_s 0.02 m/s,
delta 2, k_f 65 N s/m unloaded; F_c 30.8 N, F_s 44 N loaded), Eq. 2 evaluated by hand,
and the real Delft log (a 25 mm piston at about 4 bar) for reading cleanly.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError, EpidWarning
from epid.identify.friction import Segment, fit_stribeck, friction_from_log, stribeck
from epid.params import Project
from epid.projectfile import load_project
from epid.sim.experiments import run_experiment
from tests.realdata import REALDATA

DATA = Path(__file__).resolve().parents[1] / "data"
DELFT = REALDATA / "delft_piston_friction_4bar.tsv"
P = Project()
runner = CliRunner()
TRUTH = {"F_c": 24.5, "F_s": 35.0, "v_s": 0.02, "delta": 2.0, "k_f": 65.0}


def _seg(v: float, F: float) -> Segment:
    return Segment(0.0, 1.0, float(v), 1e-5, float(F), 0.5, 100)


def test_stribeck_by_hand():
    # Eq. 2 at v = v_s: F_c + (F_s - F_c) e^-1 + k_f v_s = 24.5 + 10.5/e + 1.3 = 29.6627 N
    assert_allclose(stribeck(0.02, 24.5, 35.0, 0.02, 2.0, 65.0), 24.5 + 10.5 / math.e + 1.3)
    assert_allclose(stribeck(-0.02, 24.5, 35.0, 0.02, 2.0, 65.0), -(24.5 + 10.5 / math.e + 1.3))
    assert stribeck(0.0, 24.5, 35.0, 0.02, 2.0, 65.0) == 0.0


def test_fit_exact_synthetic_segments():
    v = np.array([0.003, 0.007, 0.015, 0.03, 0.06, 0.12, 0.25])
    v = np.concatenate([v, -v])
    F = stribeck(v, **TRUTH)
    segs = [_seg(a, b) for a, b in zip(v, F, strict=True)]
    fit = fit_stribeck(segs)
    assert fit.model == "stribeck"
    for k, val in TRUTH.items():
        assert_allclose(getattr(fit, k), val, rtol=1e-4)


@pytest.mark.parametrize("loaded,seed", [(False, 6), (True, 11)])
def test_simulator_parameters_within_10_percent(loaded: bool, seed: int):
    # simulator truth; issue 4: within 10 %
    sim = run_experiment("friction", P, loaded=loaded, seed=seed, noise=True)
    c = sim.columns
    tr = P.transducer
    fit = friction_from_log(
        c["t [s]"], c["x [m]"], c["F [N]"],
        tr.gain * c["up_A [V]"] + tr.offset, tr.gain * c["up_B [V]"] + tr.offset,
        A=P.plant.A,
    )  # fmt: skip
    for k in TRUTH:
        assert_allclose(getattr(fit, k), sim.truth[k], rtol=0.10)
        lo, hi = fit.ci[k]
        assert lo < getattr(fit, k) < hi
    assert len(fit.segments) == 14  # 7 speeds, both ways


def test_one_speed_falls_back_to_coulomb():
    v = np.array([0.01, 0.0102, -0.0099, -0.01])
    F = np.sign(v) * 7.0 + 1.0
    segs = [_seg(a, b) for a, b in zip(v, F, strict=True)]
    with pytest.warns(EpidWarning, match="do not span the Stribeck region"):
        fit = fit_stribeck(segs, bias=True)
    assert fit.model == "coulomb" and fit.F_s is None and fit.k_f is None
    assert_allclose([fit.F_c, fit.bias], [7.0, 1.0], atol=1e-9)


def test_no_segments():
    t = np.arange(0.0, 5.0, 0.01)
    with pytest.raises(DataError, match="constant velocity"):
        friction_from_log(t, 0 * t + 0.1, 0 * t, 0 * t, None, A=P.plant.A, where="rest.csv")


def test_cli_shipped_log_json_and_save(tmp_path: Path):
    proj = tmp_path / "rig.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    png = tmp_path / "f.png"
    r = runner.invoke(
        app,
        ["friction", str(DATA / "friction.csv"), "--json", "--save", "--project", str(proj),
         "--plot", str(png)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for k, val in TRUTH.items():
        assert_allclose(d[k], val, rtol=0.10)
        assert d["units"][k] in ("N", "m/s", "1", "N*s/m")
    new = load_project(proj)
    assert_allclose(new.plant.k_f, 65.0, rtol=0.10)
    assert_allclose(new.friction(False).v_s, 0.02, rtol=0.10)
    assert png.stat().st_size > 1000


def test_cli_table():
    r = runner.invoke(app, ["friction", str(DATA / "friction.csv")])
    assert r.exit_code == 0, r.output
    assert "F_c" in r.stdout and "k_f" in r.stdout and "95% low" in r.stdout


def test_delft_log_reads_cleanly():
    # real rig: 25 mm bore (A = 4.909e-4 m^2), constant ~4 bar that pushes towards -x
    # (hence p_B), load cell force pushing towards +x; one speed each way (~11 and ~15 mm/s)
    # With --bias: one F_c for both ways plus a force offset (the two cannot be told
    # apart); tests/test_real_friction.py holds the per-direction fit to the published values
    args = ["friction", str(DELFT), "--col", "t=0", "--col", "x=4", "--col", "p_B=5",
            "--col", "F=6", "--unit", "t=ms", "--unit", "x=mm", "--unit", "p_B=bar",
            "--area", "4.909e-4", "--bias", "--json"]  # fmt: skip
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["model"] == "coulomb"  # one speed level each way: F_s, v_s, delta not identified
    assert d["F_s"] is None and d["asymmetry"] == {}
    assert 5.0 < d["F_c"] < 9.0  # about 7 N either way, with a 4.8 N offset between them
    assert 3.0 < d["bias"] < 6.5
    assert "do not span" in r.stderr


def test_delft_wrong_chamber_is_a_one_line_error():
    args = ["friction", str(DELFT), "--col", "t=0", "--col", "x=4", "--col", "p=5",
            "--col", "F=6", "--unit", "t=ms", "--unit", "x=mm", "--unit", "p=bar",
            "--area", "4.909e-4"]  # fmt: skip
    r = runner.invoke(app, args)
    assert r.exit_code == 1
    assert "points along the motion" in r.stderr and "towards -x" in r.stderr
    assert "Traceback" not in r.output


def test_cli_save_refuses_partial_fit(tmp_path: Path):
    args = ["friction", str(DELFT), "--col", "t=0", "--col", "x=4", "--col", "p_B=5",
            "--col", "F=6", "--unit", "t=ms", "--unit", "x=mm", "--unit", "p_B=bar",
            "--area", "4.909e-4", "--save", "--project", str(tmp_path / "p.toml")]  # fmt: skip
    (tmp_path / "p.toml").write_text("")
    r = runner.invoke(app, args)
    assert r.exit_code == 1
    assert "--save needs" in r.stderr


# ------------------------------------------------------------------ friction by direction


def _asym_project(F_c_asym: float, F_s_asym: float) -> Project:
    import dataclasses

    fr = dataclasses.replace(P.friction_unloaded, F_c_asym=F_c_asym, F_s_asym=F_s_asym)
    return dataclasses.replace(P, friction_unloaded=fr)


def _fit(project: Project, seed: int, **kw):
    sim = run_experiment("friction", project, seed=seed)
    c = sim.columns
    tr = project.transducer
    return friction_from_log(
        c["t [s]"], c["x [m]"], c["F [N]"], tr.gain * c["up_A [V]"] + tr.offset,
        tr.gain * c["up_B [V]"] + tr.offset, A=project.plant.A, **kw,
    )  # fmt: skip


def test_asymmetric_friction_intervals_cover_the_truth():
    # simulator truth: F_c 24.5 +- 3 N (27.5 N towards +x, 21.5 N towards -x), F_s 35 +- 2 N;
    # over 20 seeds each direction's interval and the asymmetry's cover the truth in at
    # least 16 (bench/friction_accuracy.py measures 85-100 % over 60 seeds: the 95 %
    # intervals run slightly narrow, the errors being 0.01-0.1 % of the values)
    project = _asym_project(3.0, 2.0)
    hits = {k: 0 for k in ("F_c+", "F_c-", "F_s+", "F_s-", "aF_c", "aF_s", "k_f")}
    seeds = range(20, 40)
    for seed in seeds:
        fit = _fit(project, seed)
        assert fit.by_direction and fit.model == "stribeck"
        assert_allclose([fit.side("F_c", 1), fit.side("F_c", -1)], [27.5, 21.5], rtol=0.005)
        assert_allclose([fit.side("F_s", 1), fit.side("F_s", -1)], [37.0, 33.0], rtol=0.005)
        truth = {"F_c+": 27.5, "F_c-": 21.5, "F_s+": 37.0, "F_s-": 33.0}
        for k, val in truth.items():
            lo, hi = fit.side_ci[k]
            hits[k] += lo <= val <= hi
        for k, val in (("F_c", 3.0), ("F_s", 2.0)):
            lo, hi = fit.asym_ci[k]
            hits[f"a{k}"] += lo <= val <= hi
        lo, hi = fit.ci["k_f"]
        hits["k_f"] += lo <= 65.0 <= hi
    assert all(h >= 16 for h in hits.values()), hits


def test_one_level_for_both_ways_misfits_an_asymmetric_drive():
    # F_c 27.5 N towards +x, 21.5 N towards -x: one F_c for both ways (main's fit) lands
    # near the mean with a residual of about 3 N and an interval some 9 N wide, where the
    # fit by direction resolves each direction to within 0.1 N
    sym = _fit(_asym_project(3.0, 0.0), 21, by_direction=False)
    assert sym.asym == {} and sym.rms > 2.0
    assert sym.ci["F_c"][1] - sym.ci["F_c"][0] > 5.0
    both = _fit(_asym_project(3.0, 0.0), 21)
    for k, val in (("F_c+", 27.5), ("F_c-", 21.5)):
        lo, hi = both.side_ci[k]
        assert lo <= val <= hi and hi - lo < 0.2
    assert both.rms < 0.1


def test_cli_by_direction_table_and_save(tmp_path: Path):
    from epid.sim.write import write_log

    sim = run_experiment("friction", _asym_project(3.0, 2.0), seed=5)
    log = write_log(sim, tmp_path / "asym.csv")
    proj = tmp_path / "p.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    r = runner.invoke(app, ["friction", str(log), "--save", "--project", str(proj)])
    assert r.exit_code == 0, r.output
    assert "F_c towards +x" in r.stdout and "F_c asymmetry (+x - -x)/2" in r.stdout
    fr = load_project(proj).friction(False)
    assert_allclose([fr.F_c_asym, fr.F_s_asym], [3.0, 2.0], rtol=0.02)
    assert_allclose([fr.coulomb(1), fr.coulomb(-1)], [27.5, 21.5], rtol=0.005)
    # a symmetric drive saves no asymmetry (its interval holds 0)
    (tmp_path / "q.toml").write_text("")
    r = runner.invoke(app, ["friction", str(DATA / "friction.csv"), "--save", "--project",
                            str(tmp_path / "q.toml")])  # fmt: skip
    assert r.exit_code == 0, r.output
    q = load_project(tmp_path / "q.toml").friction(False)
    assert q.F_c_asym == 0.0 and q.F_s_asym == 0.0


def test_bias_and_direction_together_are_refused():
    segs = [_seg(v, stribeck(v, **TRUTH)) for v in (0.01, 0.05, 0.2, -0.01, -0.05, -0.2)]
    with pytest.raises(DataError, match="look the same"):
        fit_stribeck(segs, bias=True, by_direction=True)
