"""epid.margins: the loop's margins against python-control, by hand, and by invariants.

python-control (a test dependency only) is the oracle on the continuous loop; the sampled
loop's discretisation is held against a simulation of the continuous plant with the
delayed held command, and each margin against the closed-loop poles it promises.
"""

import json
import math

import control  # python-control: a test dependency only (the [test] extra)
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.margins import (
    continuous_loop,
    frequency_response,
    margins,
    sampled_open_loop,
    zoh_plant,
)
from epid.params import Project
from epid.tuning import sampled_loop, tune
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
def test_sampled_margins_match_python_control_on_the_same_loop():
    t = tune(P, True)
    num, den = sampled_open_loop(t.plant, t.law, t.dead_time)
    m = margins(num, den, t.law.T)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(
        control.tf(num, den, t.law.T), returnall=True
    )
    assert_allclose([m.gain_margin, m.gain_margin_frequency], [gm[0], wpc[0]], rtol=1e-6)
    assert_allclose([math.degrees(m.phase_margin), m.crossover_frequency], [pm[0], wgc[0]],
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
    r = runner.invoke(app, ["tune", "--loaded", "--json"])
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
    r = runner.invoke(app, ["tune"], terminal_width=200)
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    head = next(ln for ln in lines if ln.startswith("margins"))
    assert "continuous" in head and "sampled (ZOH, T = 0.01 s, dead time 10 ms)" in head
    row = {ln.split("  ")[0]: ln.split() for ln in lines if ln.startswith(("phase margin",
           "gain margin", "delay margin", "crossover", "closed loop"))}  # fmt: skip
    assert row["phase margin"][2:5] == ["33.995", "deg", "-7.6737"]
    assert row["gain margin"][2:5] == ["20.463", "dB", "unstable"]
    assert row["crossover frequency"][2:4] == ["35.698", "rad/s"]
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
        assert f"GM {loop.gain_margin_db:.1f} dB" in texts
        assert f"PM {math.degrees(loop.phase_margin):.1f} deg" in texts
    assert layout_problems(fig) == []
    labels = [x.get_text() for x in ax_mag.get_legend().get_texts()]
    assert labels[0].startswith("continuous: GM 25.3 dB, PM 41.4 deg")
    assert labels[1].startswith("sampled, dead time 10 ms: GM 11.7 dB, PM 33.0 deg")
    r = runner.invoke(app, ["tune", "--plot", str(tmp_path / "t.png")])
    assert r.exit_code == 0 and (tmp_path / "t.png").stat().st_size > 10_000
