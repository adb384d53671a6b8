"""The valve's static curve model (epid/valve.py)."""

import numpy as np
from numpy.testing import assert_allclose

from epid.params import Valve
from epid.valve import Curve

C = Curve.from_valve(Valve())


def test_defaults_agree_with_the_paper():
    # Rising branch: linear from u_dz + knee_lo = 0.95 + 0.15 = 1.10 V (paper: 1.1 V) to
    # u_dz + p_sat/slope - knee_hi = 0.95 + 0.5/0.22 - 0.05 = 3.173 V (paper: ~3.2 V).
    lo, hi = C.linear_range
    assert_allclose([lo, hi], [1.10, 3.1727], atol=1e-3)
    # The unloaded breakaway pressure F_s/A = 35 N / 1.767e-4 m^2 needs 1.85 V (paper: 1.85 V).
    assert_allclose(C.inverse_rising(35 / 1.767e-4), 1.85, atol=0.005)


def test_curve_is_continuous_and_monotone():
    u = np.linspace(0, 5, 50001)
    p = C.rising_array(u)
    assert np.all(np.diff(p) >= -1e-9)
    assert np.max(np.abs(np.diff(p))) < 0.22e6 * 1e-4 * 1.001  # slope never above S
    assert p[0] == 0 and p[-1] == C.p_sat


def test_scalar_and_vector_agree_and_inverse_inverts():
    u = np.linspace(0.5, 3.5, 301)
    assert_allclose([C.rising(x) for x in u], C.rising_array(u), rtol=0, atol=1e-6)
    for x in u:
        p = C.rising(x)
        if 1.0 < p < C.p_sat - 1.0:
            assert_allclose(C.inverse_rising(p), x, atol=1e-9)


def test_play_operator_gives_the_loop_width():
    # Up the sweep z = u - w/2, down z = u + w/2: the falling branch is the rising one moved
    # left by w = 0.2 V, so at 2.0 V the gap is slope * w = 0.044 MPa.
    u = np.concatenate([np.linspace(0, 5, 501), np.linspace(5, 0, 501)])
    p = C.static(u)
    up = p[:501][200]  # u = 2.0 V rising
    down = p[501:][300]  # u = 2.0 V falling
    assert_allclose(down - up, 0.22e6 * 0.2, rtol=1e-9)
