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
