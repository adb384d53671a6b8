"""F_c from the run-away after breakaway (epid.identify.runaway), without a force sensor.

Truths: the simulator's [friction] F_c (and F_c_asym) of each rig of tests/rigs.py, and a
slide built by hand from the closed-form solution of m dw/dt = f - F_c - k_f w.
The rigs used here are the validation seeds (tests/rigs.VALIDATION), disjoint from the
tuning seeds on which runaway.WINDOW, HALF_WINDOW and PLATEAU were chosen.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid.identify.breakaway import find_breakaways
from epid.identify.runaway import Slide, coulomb_from_runaway
from epid.params import Project
from tests.rigs import VALIDATION, ramp_arrays, rig, simulate

P = Project()


def _identify(project: Project, loaded: bool, seed: int, delay: float, v_s: float | None,
              k_f: float | None = None, **ramp):  # fmt: skip
    """breakaway + run-away on the simulated ramp; ``v_s``, ``k_f`` None: the truth,
    identified; a number: the project's (default) value."""
    log = simulate("ramp", project, loaded, seed, delay, **ramp)
    a = ramp_arrays(project, log)
    fr, pl = project.friction(loaded), project.plant
    slide = Slide.for_values(
        project.moving_mass(loaded), pl.k_f if k_f is None else k_f,
        fr.v_s if v_s is None else v_s, fr.delta, vs_known=v_s is None, kf_known=k_f is None,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return find_breakaways(
            a["t"], a["u_A"], a["u_B"], a["p_A"], a["p_B"], a["x"], A=pl.A,
            quantum=1 / (pl.K_AD * pl.K_m), stroke=pl.stroke, slide=slide,
        )  # fmt: skip


def test_closed_form_slide():
    # m dw/dt = f - F_c - k_f w with f constant and no Stribeck drop (v_s tiny):
    # w = w_T (1 - exp(-t / tau)), w_T = (f - F_c) / k_f, tau = m / k_f,
    # s = w_T (t - tau (1 - exp(-t / tau))); F_c comes back within 0.05 % (the end
    # parabolas' bias on the exponential: -0.004 N)
    m, k_f, F_c, f = 2.0, 50.0, 20.0, 27.0
    dt = 1e-3
    t = np.arange(0.0, 3.0, dt)
    t_on = 1.0
    tau, w_T = m / k_f, (f - F_c) / k_f
    tt = np.maximum(t - t_on, 0.0)
    s = w_T * (tt - tau * (1.0 - np.exp(-tt / tau)))
    x = 0.1 + s
    F = np.full_like(t, f)
    k = int(np.searchsorted(t, t_on, side="right"))
    r = coulomb_from_runaway(
        t, F, x, direction=1, index=k, x_rest=0.1, F_s=f, m=m, k_f=k_f, v_s=1e-6, delta=2.0
    )
    assert_allclose(r.F_c, F_c, atol=0.01)
    assert r.ci[1] - r.ci[0] < 0.01  # noise-free: the interval is only rounding wide
    assert_allclose(r.w_mean, w_T, rtol=0.05)  # the stretch is near the terminal speed


@pytest.mark.parametrize("loaded", [False, True])
@pytest.mark.parametrize("seed", [0, 3, 9])
def test_nominal_drive_both_directions(loaded: bool, seed: int):
    # the paper's drive: F_c = 0.7 F_s = 24.5 N unloaded, 30.8 N loaded; m, k_f, v_s known
    # (identified: the interval covers k_f +-10 % and v_s +-25 %)
    res = _identify(P, loaded, seed, 0.01, None)
    truth = P.friction(loaded).F_c
    for d in (1, -1):
        r = res.coulomb(d)
        assert_allclose(r.F_c, truth, rtol=0.01)
        assert r.ci[0] <= truth <= r.ci[1]
        assert r.stderr < 0.01 * truth  # the noise part: under 1 %
        # informative: k_f +-10 % at about 0.12-0.15 m/s moves F_c by +-1 N (+-4 %)
        assert r.ci[1] - r.ci[0] < 0.1 * truth
    assert_allclose(res.F_c, truth, rtol=0.01)
    a = res.asymmetry()
    assert a.ci[0] <= 0.0 <= a.ci[1]


def _family(v_s: float | None, k_f: float | None = None, asym: float = 0.0) -> np.ndarray:
    rows = []
    for seed in VALIDATION[:10]:
        project, delay = rig(seed, asym)
        for loaded in (False, True):
            res = _identify(project, loaded, seed, delay, v_s, k_f, u_hold=0.0)
            fr = project.friction(loaded)
            for d in (1, -1):
                r = res.coulomb(d)
                truth = fr.coulomb(d)
                rows.append((r.F_c - truth, r.F_c / truth - 1, r.ci[0] <= truth <= r.ci[1]))
            a = res.asymmetry()
            rows.append((a.asym - fr.F_c_asym, np.nan, a.ci[0] <= fr.F_c_asym <= a.ci[1]))
    return np.array(rows, dtype=float)


def test_rig_family_with_the_stribeck_speed_known():
    # 10 validation rigs x 2 loads x 2 directions (F_c/F_s 0.55-0.9, v_s 5-40 mm/s, k_f
    # 30-120 N s/m, m 0.6-7 kg, T_p 0.08-0.3 s, delay 0-25 ms), k_f and v_s identified
    # (the truth): bench/runaway_accuracy.py measures bias -0.03 N, rms 0.06 N on all 40
    e = _family(None)
    fc, asym = e[~np.isnan(e[:, 1])], e[np.isnan(e[:, 1])]
    assert abs(np.mean(fc[:, 0])) < 0.1  # N
    assert np.max(np.abs(fc[:, 1])) < 0.015  # 1.5 % of F_c at worst
    assert np.mean(fc[:, 2]) >= 0.95 and np.mean(asym[:, 2]) >= 0.95


def test_rig_family_with_the_default_stribeck_speed():
    # v_s is the project's default 20 mm/s whatever the rig's (5-40 mm/s); the interval
    # covers v_s 5-40 mm/s, so it still covers the truth
    e = _family(0.02, asym=0.1)
    fc, asym = e[~np.isnan(e[:, 1])], e[np.isnan(e[:, 1])]
    assert abs(np.mean(fc[:, 0])) < 0.2  # N
    assert np.max(np.abs(fc[:, 1])) < 0.08
    assert np.mean(fc[:, 2]) >= 0.95 and np.mean(asym[:, 2]) >= 0.95


def test_rig_family_with_default_v_s_and_k_f():
    # the user without a load cell: v_s 20 mm/s and k_f 65 N s/m are defaults whatever the
    # rig's (k_f 30-120 N s/m); F_c is then off by -dk_f * speed (up to ~30 %), and the
    # interval, which covers k_f 32.5-130 N s/m, still covers the truth
    e = _family(0.02, 65.0, asym=0.1)
    fc, asym = e[~np.isnan(e[:, 1])], e[np.isnan(e[:, 1])]
    assert np.mean(fc[:, 2]) >= 0.95 and np.mean(asym[:, 2]) >= 0.95
    assert np.max(np.abs(fc[:, 1])) > 0.05  # the k_f error shows: the test can fail


def test_asymmetric_friction_is_found():
    # F_c 24.5 N -/+ 3 N: 27.5 N towards +x, 21.5 N towards -x; F_s 35 N +- 2 N
    import dataclasses

    fr = dataclasses.replace(P.friction_unloaded, F_c_asym=3.0, F_s_asym=2.0)
    project = dataclasses.replace(P, friction_unloaded=fr)
    res = _identify(project, False, 4, 0.01, None)
    assert_allclose([res.coulomb(1).F_c, res.coulomb(-1).F_c], [27.5, 21.5], rtol=0.01)
    assert_allclose([res.breakaway_force(1), res.breakaway_force(-1)], [37.0, 33.0], rtol=0.03)
    a = res.asymmetry()
    assert_allclose([a.asym, a.F_c], [3.0, 24.5], atol=0.1)
    assert a.ci[0] <= 3.0 <= a.ci[1] and a.ci[0] > 2.0


def test_a_slide_too_short_gives_no_F_c():
    t = np.arange(0.0, 2.0, 0.01)
    x = np.where(t < 1.0, 0.2, 0.2 + 0.01 * np.minimum(t - 1.0, 0.04))  # 40 ms of motion
    r = coulomb_from_runaway(
        t, 30.0 + 0 * t, x, direction=1, index=101, x_rest=0.2, F_s=30.0, m=1.0, k_f=50.0,
        v_s=0.02, delta=2.0, stop=110,
    )  # fmt: skip
    assert r.F_c is None and "slide lasts only" in r.note
    assert math.isnan(r.ci[0])


def test_two_runs_one_way_are_averaged_by_their_errors():
    # hand-made: 20 N (se 0.1) and 21 N (se 0.2): weights 4:1 -> 20.2 N, se sqrt(0.8^2 0.01
    # + 0.2^2 0.04) = 0.0894 N; the corners average the same way
    from epid.identify.runaway import Runaway, combine

    def run(F_c: float, se: float, corners: tuple) -> Runaway:
        return Runaway(1, F_c, (F_c - 3 * se, F_c + 3 * se), se, corners, 0.0, 1.0, 0.1,
                       0.12, 5, 8)  # fmt: skip

    c = combine([run(20.0, 0.1, (19.0, 19.5, 20.5, 21.0)), run(21.0, 0.2, (20.0,) * 4)])
    assert_allclose([c.F_c, c.stderr], [20.2, math.sqrt(0.8**2 * 0.01 + 0.2**2 * 0.04)])
    assert_allclose(c.corners, [19.2, 19.6, 20.4, 20.8])
    assert c.dof == 16 and c.ci[0] < 19.2 and c.ci[1] > 20.8
    assert combine([]) is None
