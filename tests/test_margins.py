"""epid.tuning.margins: the loop's margins against python-control, by hand, and by invariants.

python-control (a test dependency only) is the oracle on the continuous loop; the sampled
loop's discretisation is held against a simulation of the continuous plant with the
delayed held command, and each margin against the closed-loop poles it promises.
"""

import dataclasses
import json
import math

import control  # python-control: a test dependency only (the [test] extra)
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.params import Plant, Pressure, Project
from epid.tuning import sampled_loop, sampled_poles, tune
from epid.tuning.margins import (
    continuous_loop,
    frequency_response,
    inside_unit_circle,
    margins,
    sampled_open_loop,
    sampled_open_loop_states,
    sampled_response,
    state_response,
    zoh_plant,
)
from epid.tuning.sampled import _closed_loop_delta
from epid.units import fmt
from tests.figures import layout_problems

P = Project()
runner = CliRunner()


def _tunings():
    heavy = P.updated("plant", {"k_f": 130.0, "m_L": 8.0}, source="test")  # another rig
    return [tune(P, False, dead_time=0.0), tune(P, True), tune(heavy, True)]


@pytest.mark.parametrize("t", _tunings(), ids=["unloaded", "loaded", "other rig"])
def test_continuous_margins_match_python_control(t):
    num, den = continuous_loop(t.plant, t.K_R, t.T_1, t.T_D, t.law.N)
    m = margins(num, den)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den), returnall=True)
    # python-control lists every phase crossover's 1/|L|: ours are the nearest above and
    # below 1 (the loop is stable between them)
    above = [(g, w) for g, w in zip(gm, wpc, strict=True) if g > 1]
    below = [(g, w) for g, w in zip(gm, wpc, strict=True) if 0 < g < 1]
    if above:
        g, w = min(above)
        assert_allclose([m.gain_margin, m.gain_margin_frequency], [g, w], rtol=1e-6)
    else:
        assert m.gain_margin is None
    if below:
        g, w = max(below)
        assert_allclose([m.lower_gain_margin, m.lower_gain_margin_frequency], [g, w], rtol=1e-6)
    else:
        assert m.lower_gain_margin is None
    i = int(np.argmin(pm))
    assert_allclose(math.degrees(m.phase_margin), pm[i], rtol=1e-6)
    assert_allclose(m.crossover_frequency, wgc[i], rtol=1e-6)
    assert_allclose(m.delay_margin, min(np.radians(pm) / wgc), rtol=1e-6)
    assert m.stable


def test_the_issue_numbers_for_the_paper_designs():
    # issue 13: the continuous unloaded loop, no sampling, no delay: about 34 deg, 20.5 dB
    c = tune(P, dead_time=0.0).margins.continuous
    assert_allclose([math.degrees(c.phase_margin), c.gain_margin_db], [34.0, 20.46], atol=0.02)
    # loaded: 41.4 deg, 25.3 dB (python-control gives the same, test above)
    c = tune(P, True).margins.continuous
    assert_allclose([math.degrees(c.phase_margin), c.gain_margin_db], [41.42, 25.27], atol=0.02)


@pytest.mark.filterwarnings("ignore:stability_margins")  # python-control's own fall-back
@pytest.mark.parametrize("form", ["states", "polynomial"])
def test_sampled_margins_match_python_control_on_the_same_loop(form):
    t = tune(P, True)
    T = t.law.T
    if form == "states":  # what tune reports: the delta form, python-control on Ad = I + F
        m = t.margins.sampled
        F, B, C = sampled_open_loop_states(t.plant, t.law, t.dead_time)
        sys = control.ss(F + np.eye(F.shape[0]), B, C, 0, T)
    else:
        num, den = sampled_open_loop(t.plant, t.law, t.dead_time)
        m = margins(num, den, T)
        sys = control.tf(num, den, T)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(sys, returnall=True)
    # the loop's phase starts at -180 deg (two integrators): where the rounding of the
    # polynomial puts it a hair above or below, python-control may list a phase crossover
    # at ~1e-5 rad/s with 1/|L| ~ 1e-11, which depends on numpy's last digits. The gain
    # margin is the nearest crossover factor above 1, as in the continuous test.
    g, w = min((g, w) for g, w in zip(gm, wpc, strict=True) if g > 1)
    assert_allclose([m.gain_margin, m.gain_margin_frequency], [g, w], rtol=1e-6)
    i = int(np.argmin(pm))
    assert_allclose([math.degrees(m.phase_margin), m.crossover_frequency], [pm[i], wgc[i]],
                    rtol=1e-6)  # fmt: skip


def _closed_loop_stable(num, den, k, T=None):
    poles = np.roots(np.polyadd(den, k * np.asarray(num)))
    return bool(np.all(np.abs(poles) < 1)) if T else bool(np.all(poles.real < 0))


def test_gain_margins_are_where_the_closed_loop_goes_unstable():
    t = tune(P, dead_time=0.0)  # unloaded: conditionally stable, a lower and an upper margin
    num, den = continuous_loop(t.plant, t.K_R, t.T_1, t.T_D, t.law.N)
    c = t.margins.continuous
    for g, inside in ((c.gain_margin, 1 - 1e-4), (c.gain_margin, 1 + 1e-4)):
        assert _closed_loop_stable(num, den, g * inside) is (inside < 1)
    lo = c.lower_gain_margin
    assert _closed_loop_stable(num, den, lo * 1.001) and not _closed_loop_stable(
        num, den, lo / 1.001
    )
    s = tune(P, True).margins.sampled
    tl = tune(P, True)
    sn, sd = sampled_open_loop(tl.plant, tl.law, tl.dead_time)
    assert _closed_loop_stable(sn, sd, s.gain_margin * 0.999, tl.law.T)
    assert not _closed_loop_stable(sn, sd, s.gain_margin * 1.001, tl.law.T)


def test_delay_margin_is_the_extra_dead_time_the_sampled_loop_bears():
    # loaded: 71 ms of extra dead time; PM/w_c is exact only for whole samples, so +/-10 %
    t = tune(P, True)
    dm = t.margins.sampled.delay_margin
    assert 0.06 < dm < 0.08
    for factor, stable in ((0.9, True), (1.1, False)):
        n, d = sampled_open_loop(t.plant, t.law, t.dead_time + factor * dm)
        assert _closed_loop_stable(n, d, 1.0, t.law.T) is stable


def test_the_unloaded_design_is_unstable_with_the_valve_dead_time():
    # the paper's unloaded gains: 14 deg of phase margin sampled without a delay, none with
    # the simulator's 10 ms valve delay (PM -7.7 deg; python-control gives the same)
    without = tune(P, dead_time=0.0).margins.sampled
    assert without.stable and abs(math.degrees(without.phase_margin) - 14.02) < 0.02
    with pytest.warns(Warning, match="unstable as a linear loop"):
        t = tune(P)
    s = t.margins.sampled
    assert not s.stable and s.gain_margin is None and s.delay_margin is None
    assert abs(math.degrees(s.phase_margin) - (-7.67)) < 0.02
    lo, hi = s.stable_gain_range
    n, d = sampled_open_loop(t.plant, t.law, t.dead_time)
    assert _closed_loop_stable(n, d, 0.5 * (lo + hi), t.law.T)
    assert not _closed_loop_stable(n, d, 1.01 * hi, t.law.T) and hi < 1
    assert t.sampled_dead_time is None and t.sampled is not None


def _simulate_delayed(plant, T, theta, u, fine=200):
    """The continuous plant, state space, fed the held command delayed by theta, exactly
    integrated on a grid of T/fine (theta a multiple of it); sampled at k T."""
    from scipy.linalg import expm

    a1, a2 = plant.a1, plant.a2
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0 / a2, -a1 / a2]])
    B = np.array([0.0, 0.0, plant.K_m * plant.b0 / a2])
    h = T / fine
    M = np.zeros((4, 4))
    M[:3, :3], M[:3, 3] = A * h, B * h
    E = expm(M)
    shift = int(round(theta / h))
    assert abs(shift * h - theta) < 1e-12
    x, y = np.zeros(3), []
    for i in range(len(u) * fine):
        if i % fine == 0:
            y.append(x[0])
        j = i - shift
        uj = u[j // fine] if j >= 0 else 0.0
        x = E[:3, :3] @ x + E[:3, 3] * uj
    return np.array(y)


@pytest.mark.parametrize("theta", [0.0, 0.02, 0.0137])
def test_zoh_plant_with_a_dead_time_against_a_simulation(theta):
    from scipy.signal import dlsim

    t = tune(P, True, dead_time=0.0)
    T = t.law.T
    rng = np.random.default_rng(1)
    u = rng.normal(size=60)
    num, den = zoh_plant(t.plant, T, theta)
    _, yd = dlsim((num, den, T), u)
    y = _simulate_delayed(t.plant, T, theta, u)
    assert_allclose(np.ravel(yd), y, atol=1e-9 * np.abs(y).max())


def test_zoh_plant_without_delay_is_scipys():
    from scipy.signal import cont2discrete

    t = tune(P, dead_time=0.0)
    pl = t.plant
    numd, dend, _ = cont2discrete(([pl.K_m * pl.b0], [pl.a2, pl.a1, 1.0, 0.0]), 0.01, "zoh")
    num, den = zoh_plant(pl, 0.01)
    w = np.geomspace(0.1, 300, 50)
    assert_allclose(frequency_response(num, den, w, 0.01),
                    frequency_response(np.ravel(numd), dend, w, 0.01), rtol=1e-9)  # fmt: skip


def test_sampled_closed_loop_with_dead_time_against_time_simulation():
    # the closed-loop polynomial of the law around the delayed ZOH plant: the step agrees
    # with the law run sample by sample on the delayed plant (loaded: stable with 10 ms)
    from scipy.signal import dlsim, dlti, dstep

    t = tune(P, True)
    law, theta = t.law, t.dead_time
    num, den = zoh_plant(t.plant, law.T, theta)
    # the plant as a difference equation on its own past inputs and outputs
    n_out = 300
    u_hist, y = [], []
    integ = d = y_prev = 0.0
    for _ in range(n_out):
        yk = dlsim((num, den, law.T), np.r_[u_hist, 0.0])[1][-1, 0] if u_hist else 0.0
        integ += law.c_i * (1.0 - yk)
        d = law.a_d * d - law.c_d * (yk - y_prev)
        y_prev = yk
        u_hist.append(integ - law.K_R * yk + d)
        y.append(yk)
    cn, cd = sampled_loop(t.plant, law, theta)
    _, (yd,) = dstep(dlti(cn, cd, dt=law.T), n=n_out)
    assert_allclose(np.ravel(yd), y, atol=1e-9)


def test_tune_json_has_every_margin_with_units():
    r = runner.invoke(app, ["tune", "--loaded", "--json", "--paper"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    m, u = d["margins"], d["units"]
    assert m["break_point"] == "valve command u (plant input)"
    assert_allclose(m["dead_time"], 0.01)
    for loop in ("continuous", "sampled"):
        for key, unit in (("gain_margin", "1"), ("gain_margin_db", "dB"),
                          ("gain_margin_frequency", "rad/s"), ("phase_margin", "rad"),
                          ("crossover_frequency", "rad/s"), ("delay_margin", "s")):  # fmt: skip
            assert isinstance(m[loop][key], float), (loop, key)
            assert u[f"margins.{loop}.{key}"] == unit
        assert m[loop]["stable"] is True
    assert_allclose(math.degrees(m["sampled"]["phase_margin"]), 33.03, atol=0.02)
    assert_allclose(m["sampled"]["gain_margin_db"], 11.74, atol=0.02)


def test_tune_prints_both_loops_margins():
    r = runner.invoke(app, ["tune", "--paper"], terminal_width=200)  # its margins in full
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    head = next(ln for ln in lines if ln.startswith("margins"))
    assert "continuous" in head and "sampled (ZOH, T = 0.01 s, dead time 10 ms)" in head
    row = {ln.split("  ")[0]: ln.split() for ln in lines if ln.startswith(("phase margin",
           "gain margin", "delay margin", "crossover", "closed loop"))}  # fmt: skip
    assert row["phase margin"][2:5] == ["34", "deg", "-7.674"]  # 4 significant digits
    assert row["gain margin"][2:5] == ["20.46", "dB", "unstable"]
    assert row["crossover frequency"][2:4] == ["35.7", "rad/s"]
    assert row["closed loop"][2:] == ["stable", "UNSTABLE"]
    assert "unstable as a linear loop" in r.output  # the warning says what to do


def test_tune_plot_marks_the_margins(tmp_path):
    from epid.plots.tune import draw_tuning

    t = tune(P, True)
    fig = draw_tuning(t)
    ax_step, ax_mag, ax_ph = fig.axes[:3]
    assert ax_step.get_ylabel() == "x / x_ref [1]" and ax_step.get_xlabel() == "t [s]"
    assert ax_mag.get_ylabel() == "|L| [dB]" and ax_ph.get_ylabel() == "phase of L [deg]"
    assert ax_ph.get_xlabel() == "frequency [rad/s]" and ax_mag.get_xscale() == "log"
    texts = [x.get_text() for a in (ax_mag, ax_ph) for x in a.texts]
    m = t.margins
    for loop in (m.continuous, m.sampled):
        assert f"GM {fmt(loop.gain_margin_db)} dB" in texts  # 4 digits (epid.units)
        assert f"PM {fmt(math.degrees(loop.phase_margin))} deg" in texts
    assert layout_problems(fig) == []
    labels = [x.get_text() for x in ax_mag.get_legend().get_texts()]
    assert labels[0].startswith("continuous: GM 25.27 dB, PM 41.42 deg")
    assert labels[1].startswith("sampled, dead time 10 ms: GM 11.74 dB, PM 33.03 deg")
    r = runner.invoke(app, ["tune", "--plot", str(tmp_path / "t.png")])
    assert r.exit_code == 0 and (tmp_path / "t.png").stat().st_size > 10_000


# ---------------------------------------- a slow design sampled fast (issue 21, point 1)
# m = 11 t, k_f = 0.001 N s/m, T_p = 0.1 s, T = 1 ms, D2 = D3 = D4 = 0.05 (the fuzz finding
# of tests/test_fuzz_findings.py): every pole of the sampled loop lies within 0.01 of
# z = 1. Rooting the polynomial of sampled_loop gave the largest |z| = 1.0002 on numpy
# 2.4.6 (an integrator pushed outside by rounding); the delta-form eigenproblem gives
# 1 - 1.32e-6.

SLOW = Project(plant=Plant(T=1e-3, m_p=1000.0, m_L=10000.0, k_f=1e-3), pressure=Pressure(T_p=0.1))


def _slow():
    return tune(SLOW, loaded=True, D2=0.05, D3=0.05, D4=0.05)


def _scaled(law, k):
    """The law with the loop gain scaled by k (every gain of C(z) by k)."""
    return dataclasses.replace(law, K_R=k * law.K_R, c_i=k * law.c_i, c_d=k * law.c_d)


def test_a_slow_design_sampled_fast_is_stable_and_its_slowest_pole_is_the_designs():
    t = _slow()
    assert t.stable and t.sampled is not None and t.margins.sampled.stable
    assert t.sampled_dead_time is not None
    # as T -> 0 the sampled poles go to e^{s T}: the slowest pole of Eq. 12, -1.3195e-3 1/s
    # (the continuous design; the derivative filter and the ZOH move it by 0.02 % here)
    slow_s = max(p.real for p in t.poles)
    z = t.z_poles[0]
    assert abs(z.imag) < 1e-12 and abs(z) < 1.0
    assert_allclose(np.log(abs(z)) / t.law.T, slow_s, rtol=2e-3)
    assert_allclose(slow_s, -1.3195e-3, rtol=1e-3)  # Eq. 12's roots, this design
    # every pole is 1 + lambda with lambda the delta form's: none is rounded onto the circle
    lam = np.linalg.eigvals(_closed_loop_delta(t.plant, t.law)[0])
    assert np.all(inside_unit_circle(lam))


def test_a_slow_design_scaled_beyond_its_gain_margins_is_unstable():
    # the rounding fix does not make everything stable: the loop gain scaled past either
    # gain margin (upper 17.1, lower 0.0025 here, with the 10 ms dead time) puts a pole
    # outside, by its eigenvalues
    t = _slow()
    m = t.margins.sampled
    assert m.gain_margin is not None and m.lower_gain_margin is not None
    for k, stable in ((0.97 * m.gain_margin, True), (1.03 * m.gain_margin, False),
                      (1.03 * m.lower_gain_margin, True),
                      (0.97 * m.lower_gain_margin, False)):  # fmt: skip
        z = sampled_poles(t.plant, _scaled(t.law, k), t.dead_time)
        assert bool(np.abs(z).max() < 1.0) is stable, (k, np.abs(z).max())


def test_the_paper_design_with_the_dead_time_stays_unstable_by_its_poles():
    # the paper's unloaded gains with the 10 ms valve delay: PM -7.7 deg (test above); the
    # closed loop's poles say the same as the margins (|z| > 1), and the loaded design's
    # are inside (it keeps 33 deg)
    with pytest.warns(Warning, match="unstable as a linear loop"):
        t = tune(P)
    assert np.abs(sampled_poles(t.plant, t.law, t.dead_time)).max() > 1.0
    assert not t.margins.sampled.stable
    tl = tune(P, True)
    assert np.abs(sampled_poles(tl.plant, tl.law, tl.dead_time)).max() < 1.0


def test_the_delta_form_is_the_polynomial_loop_where_that_is_well_conditioned():
    # at T = 10 ms (the paper's rig) the polynomial of sampled_loop is well conditioned:
    # its roots and the delta form's poles agree (the realisation's poles at z = 0
    # aside, which the transfer function cancels), and so do the two frequency responses
    for t in (tune(P, True), tune(P, dead_time=0.0)):
        for theta in (0.0, 0.01):
            z = sampled_poles(t.plant, t.law, theta)
            z = z[np.abs(z) > 1e-9]  # the state's poles at z = 0 (y_prev, delays) aside
            _, den = sampled_loop(t.plant, t.law, theta)
            roots = np.roots(den)
            assert_allclose(np.sort_complex(z), np.sort_complex(roots), atol=1e-9)
            F, B, C = sampled_open_loop_states(t.plant, t.law, theta)
            w = np.geomspace(1.0, 300.0, 40)  # away from z = 1, where the polynomial loses
            num, den = sampled_open_loop(t.plant, t.law, theta)
            assert_allclose(state_response(F, B, C, w, t.law.T),
                            frequency_response(num, den, w, t.law.T), rtol=1e-8)  # fmt: skip
            # tune's margins take L by its parts (a 3-state solve, z^-d): the same L,
            # down to 1e-4 rad/s where the polynomial has lost its digits
            w = np.geomspace(1e-4, 300.0, 40)
            assert_allclose(sampled_response(t.plant, t.law, theta, w),
                            state_response(F, B, C, w, t.law.T), rtol=1e-9)  # fmt: skip


def test_tune_of_the_slow_design_prints_a_stable_sampled_loop(tmp_path):
    proj = tmp_path / "epid.toml"
    proj.write_text("[plant]\nT = 0.001\nm_p = 1000.0\nm_L = 10000.0\nk_f = 0.001\n\n"
                    "[pressure]\nT_p = 0.1\n")  # fmt: skip
    r = runner.invoke(app, ["tune", "--project", str(proj), "--loaded", "--D2", "0.05",
                            "--D3", "0.05", "--D4", "0.05"], terminal_width=200)  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "unstable" not in r.output.lower(), r.output
    row = next(ln for ln in r.output.splitlines() if ln.startswith("largest |z|"))
    assert "stable (|z| - 1 = -1.3e-06)" in row


def test_the_slow_designs_sampled_bode_is_the_continuous_one_at_low_frequency():
    # the figure takes L by its parts too. Far below the Nyquist frequency (3142 rad/s) the
    # sampled loop is the continuous one (the ZOH's half sample and the 10 ms dead time
    # shift the phase by w (T/2 + theta) < 0.1 deg below 0.1 rad/s); its polynomial in z
    # gave a magnitude slope of -5 dB/decade at the grid's low end instead of the
    # continuous loop's -55 (its plant pole at k_f/m = 9e-8 rad/s and three integrators)
    from epid.plots.tune import _bode_lines

    lines = _bode_lines(_slow())
    ws, mag, ph = lines["sampled"]
    wc, magc, phc = lines["continuous"]
    low = ws < 0.1
    assert low.sum() > 100 and np.all(np.isfinite(mag)) and np.all(np.isfinite(ph))
    assert_allclose(mag[low], np.interp(ws[low], wc, magc), atol=0.05)
    assert_allclose(ph[low], np.interp(ws[low], wc, phc), atol=0.2)


def test_a_loop_stable_only_between_roundoff_close_factors_still_has_margins(tmp_path):
    """[plant] T = 1 s: the paper's design's sampled loop is stable at the nominal gain with
    no scaled gain tested stable around it (a phase crossover at |L| = 1 to roundoff): tune
    and export-c gave a StopIteration traceback (issue 19's merge)."""
    from typer.testing import CliRunner

    from epid.cli.app import app

    proj = tmp_path / "epid.toml"
    proj.write_text("[plant]\nT = 1.0\n", encoding="utf-8")
    r = CliRunner().invoke(app, ["tune", "--project", str(proj), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["exported"] == "robust" and d["designs"]["robust"]["meets_requirements"]
    r = CliRunner().invoke(app, ["export-c", "--law", "paper", "--project", str(proj),
                                 "--out", str(tmp_path / "c")])  # fmt: skip
    assert r.exit_code == 0, r.output
