"""Tests of epid.sim.closedloop: the square-wave closed loop on the simulator."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from epid.params import Project
from epid.sim.closedloop import run_loop, square_reference, step_results, summary
from epid.sim.experiments import EXPERIMENTS
from epid.sim.plant import SimConfig


def test_square_is_registered():
    assert "square" in EXPERIMENTS and EXPERIMENTS["square"].closed_loop


def test_square_reference():
    t = np.arange(0, 8, 0.5)
    r = square_reference(t, 0.25, 0.1, 4.0)
    assert_allclose(r[:4], 0.35) and assert_allclose(r[4:8], 0.15)


def test_loop_reaches_the_reference_without_faults():
    # one 200 mm step, unloaded, noise-free: the piston gets there (within the limit cycle
    # amplitude found on the simulator, docs/closed_loop.md) and no fault is raised
    p = Project()
    T = p.plant.T
    ref = np.r_[np.full(1, 0.15), np.full(int(3.0 / T), 0.35)]
    tr = run_loop(p, False, ref, SimConfig(noise=False), x0=0.15)
    assert not tr.faults.any()
    (st,) = step_results(tr)
    assert abs(st.steady_state_error) < 0.015
    assert st.rise_time is not None and 0.1 < st.rise_time < 1.0
    s = summary([st])
    assert s["max_overshoot"] == st.overshoot >= 0


def _square(loaded, law, seed):
    from epid.sim.experiments import run_experiment

    return run_experiment("square", Project(), loaded=loaded, seed=seed, law=law).result


def test_paper_law_hunts_on_the_simulator():
    # docs/closed_loop.md: the paper's law ends in a stick-slip limit cycle of several mm
    # (simulator: 7.7 mm overshoot, 6.7 mm |sse| unloaded, seed 0) with the valves never quiet
    r = _square(False, "paper", 0)
    assert r.max_steady_state_error > 3e-3 and r.min_quiet < 0.1


def test_improved_law_meets_the_targets_unloaded_and_loaded():
    # the targets: overshoot <= 1 mm, |sse| <= 1 mm, valves quiet at rest. Simulator,
    # seeds 0-7 both loads (docs/closed_loop.md): worst 0.83 mm overshoot, 0.63 mm |sse|
    for loaded in (False, True):
        for seed in (0, 1):
            r = _square(loaded, "improved", seed)
            assert r.max_overshoot <= 1.0e-3, (loaded, seed, r.max_overshoot)
            assert r.max_steady_state_error <= 1.0e-3, (loaded, seed)
            assert r.min_quiet == 1.0, (loaded, seed)  # both valves vented at rest
            assert r.max_settling_time is not None and r.max_settling_time < 2.5
            assert len(r.steps) == 4 and r.law == "improved"


def test_improved_law_meets_the_targets_with_the_identified_offset():
    # epid's identification writes the static-equivalent offset u_co = inverse_rising(F_s / A)
    # of the valve curve (1.8503 V unloaded, 2.0819 V loaded; the paper's loaded 2.25 V had a
    # test back pressure in it). Same targets; docs/closed_loop.md has seeds 0-7 (worst
    # 0.83 mm overshoot, 0.63 mm |sse|, quiet). The drive is the same simulator.
    import dataclasses

    from epid.sim.experiments import run_experiment
    from epid.valve import Curve

    p = Project()
    curve = Curve.from_valve(p.valve)
    fr = {}
    for name in ("friction_unloaded", "friction_loaded"):
        f = getattr(p, name)
        fr[name] = dataclasses.replace(f, u_co=float(curve.inverse_rising(f.F_s / p.plant.A)))
    q = dataclasses.replace(p, **fr)
    assert abs(q.friction_loaded.u_co - 2.0819) < 1e-3
    for loaded in (False, True):
        for seed in (0, 1):
            r = run_experiment("square", q, loaded=loaded, seed=seed, law="improved").result
            assert r.max_overshoot <= 1.0e-3, (loaded, seed, r.max_overshoot)
            assert r.max_steady_state_error <= 1.0e-3, (loaded, seed)
            assert r.min_quiet == 1.0, (loaded, seed)


def test_cli_square_json_top_level_and_plot(tmp_path):
    import json

    from typer.testing import CliRunner

    from epid.cli.app import app

    out, png = tmp_path / "sq.csv", tmp_path / "sq.png"
    res = CliRunner().invoke(
        app, ["simulate", "square", "--law", "improved", "--duration", "4", "--json",
              "--out", str(out), "--plot", str(png)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert {"steps", "max_overshoot", "max_steady_state_error"} <= set(d)
    assert {"overshoot", "rise_time", "settling_time", "steady_state_error"} <= set(d["steps"][0])
    assert d["max_steady_state_error"] <= 1e-3 and png.stat().st_size > 0
    assert out.read_text().splitlines()[0] == "t [s],r [m],u_A [V],u_B [V],up_A [V],up_B [V],x [m]"
    bad = CliRunner().invoke(app, ["simulate", "square", "--law", "fuzzy", "--out", str(out)])
    assert bad.exit_code == 2 and "paper or improved" in bad.output
