"""Tests of epid.tuning: the damping optimum of the paper (Eq. 10-16) and its sampled loop."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import EpidWarning, UsageError
from epid.params import Project
from epid.projectfile import load_project
from epid.tuning import (
    characteristic_ratios,
    closed_loop_polynomial,
    d4_by_eq16,
    damping_optimum_gains,
    damping_optimum_pid,
    damping_optimum_polynomial,
    discrete_ipd,
    mass_fitting_gains,
    plant_from_project,
    sampled_loop,
    step_metrics,
    tune,
)

P = Project()


def test_plant_eq11_unloaded():
    # b0 = A K_p / k_f = 1.767e-4 * 0.22e6 / 65; a1 = 0.91/65 + 0.15; a2 = 0.91 * 0.15 / 65
    pl = plant_from_project(P, loaded=False)
    assert_allclose([pl.b0, pl.a1, pl.a2], [0.5980615384615, 0.164, 0.0021], rtol=1e-12)


def test_paper_gains_unloaded_to_printed_digits():
    # paper, "Controller design": K_R = 10.45, T_1 = 0.138 s, T_D = 0.043 s
    r = tune(P, loaded=False)
    assert round(r.K_R, 2) == 10.45
    assert round(r.T_1, 3) == 0.138
    assert round(r.T_D, 3) == 0.043
    assert r.T_e == r.T_1


def test_paper_gains_loaded_within_one_percent():
    # m = 0.91 + 3.8 kg: 0.974 / 0.528 / 0.110; paper prints 0.98 / 0.525 / 0.109
    r = tune(P, loaded=True)
    assert_allclose([r.K_R, r.T_1, r.T_D], [0.974, 0.528, 0.110], atol=6e-4)
    assert_allclose([r.K_R, r.T_1, r.T_D], [0.98, 0.525, 0.109], rtol=0.01)


def test_printed_loaded_gains_fit_4p67_kg():
    # docstring of epid.tuning: the printed loaded gains fit about 4.67 kg of moving mass
    m = mass_fitting_gains(P, (0.98, 0.525, 0.109))
    assert_allclose(m, 4.67, atol=0.01)
    r = tune(P, load_mass=m - P.plant.m_p)
    assert_allclose([r.K_R, r.T_1, r.T_D], [0.98, 0.525, 0.109], rtol=0.003)


def test_load_mass_implies_loaded():
    r = tune(P, load_mass=2.0)
    assert r.loaded and r.plant.m == pytest.approx(2.91)


@pytest.mark.parametrize("loaded", [False, True])
@pytest.mark.parametrize("ratios", [(0.37, 0.5, 0.5), (0.5, 0.5, 0.5), (0.45, 0.6, 0.4)])
def test_numpy_polynomial_product_matches_eq13(loaded, ratios):
    # independent check: multiply plant and controller polynomials with numpy.
    # Loop: x = b0/(s (a2 s^2 + a1 s + 1)) u, u = K_R[(r-y)/(T_1 s) - y - T_D s y], y = K_m x.
    # Characteristic: T_1 s * s (a2 s^2 + a1 s + 1) + K_R K_m b0 (T_1 T_D s^2 + T_1 s + 1).
    D2, D3, D4 = ratios
    pl = plant_from_project(P, loaded)
    K_R, T_1, T_D = damping_optimum_gains(pl, D2, D3, D4)
    plant_den = np.polymul([1.0, 0.0], [pl.a2, pl.a1, 1.0])  # s (a2 s^2 + a1 s + 1)
    ctrl_den = [T_1, 0.0]  # T_1 s
    ctrl_num = K_R * np.array([T_1 * T_D, T_1, 1.0])
    char = np.polyadd(np.polymul(plant_den, ctrl_den), pl.K_m * pl.b0 * ctrl_num)
    char = char[::-1] / char[-1]  # ascending, constant term 1
    assert_allclose(char, damping_optimum_polynomial(T_1, D2, D3, D4), rtol=1e-9)
    assert_allclose(closed_loop_polynomial(pl, K_R, T_1, T_D), char, rtol=1e-12)
    assert_allclose(characteristic_ratios(char), (T_1, D2, D3, D4), rtol=1e-9)
    # Eq. 16 returns the chosen D4 with the exact gains
    assert_allclose(d4_by_eq16(pl, K_R, T_1, D2, D3), D4, rtol=1e-12)


def test_textbook_damping_optimum_pid():
    # plant 0.5/((s+2)(s+1)(s+0.5)) = 0.5/(s^3 + 3.5 s^2 + 3.5 s + 1), ideal PID, all D = 0.5.
    # By hand: T_e = 1/(3.5 * 0.125) = 16/7; Ki = 3.5/(0.5 * 0.125 * T_e^3) = 4.689453125;
    # Kd = (0.5 T_e^2 0.5 Ki - 3.5)/0.5 = 5.25; Kp = (T_e 0.5 Ki - 1)/0.5 = 8.71875.
    den = np.polymul(np.polymul([1, 2], [1, 1]), [1, 0.5])
    Kp, Ki, Kd, T_e = damping_optimum_pid(0.5, den, 0.5, 0.5, 0.5)
    assert_allclose([Kd, Kp, Ki, T_e], [5.25, 8.71875, 4.689453125, 16 / 7], rtol=1e-12)
    # the mapping to the textbook form K (1 + 1/(T_i s) + T_d s): K = Kp, T_i = Kp/Ki, T_d = Kd/Kp
    char = np.polyadd(np.polymul([1, 0], den), 0.5 * np.array([Kd, Kp, Ki]))[::-1]
    assert_allclose(characteristic_ratios(char), (T_e, 0.5, 0.5, 0.5), rtol=1e-12)


def test_general_pid_reduces_to_eq15():
    # For the paper's plant the general design gives Kp = K_R, Ki = K_R/T_1, Kd = K_R T_D.
    pl = plant_from_project(P, False)
    K_R, T_1, T_D = damping_optimum_gains(pl)
    Kp, Ki, Kd, T_e = damping_optimum_pid(pl.K_m * pl.b0, [pl.a2, pl.a1, 1, 0], 0.37, 0.5, 0.5)
    assert_allclose([Kp, Ki, Kd, T_e], [K_R, K_R / T_1, K_R * T_D, T_1], rtol=1e-12)


def test_all_half_gives_naslin_response():
    # paper, after Eq. 13 (Naslin): all D_i = 0.5 -> overshoot 6 %, t_100 = 1.8 T_e
    r = tune(P, D2=0.5)
    assert_allclose(r.predicted.overshoot, 6.0, atol=0.5)
    assert_allclose(r.predicted.t_100 / r.T_e, 1.8, atol=0.05)


def test_aperiodic_design_has_no_overshoot():
    # D2 = 0.37: aperiodic (paper); the linear loop has no overshoot, so no t_100
    r = tune(P)
    assert r.predicted.overshoot == 0.0 and r.predicted.t_100 is None
    assert all(p.real < 0 for p in r.poles)
    assert 0.1 < r.predicted.rise_time < r.predicted.settling_time < 0.5


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"D2": 0.0}, "D2"),
        ({"D3": 1.0}, "D3"),
        ({"D4": -0.1}, "D4"),
        ({"D3": 0.9, "D2": 0.7}, "D3"),
    ],
)
def test_unrealisable_ratios_are_refused(kwargs, name):
    with pytest.raises(UsageError, match=name):
        tune(P, **kwargs)


def test_negative_derivative_time_refused_naming_d4():
    # loaded: T_D < 0 when D4 < a2/a1^2 = 0.01087/0.2225^2 = 0.2196
    with pytest.raises(UsageError, match=r"increase D4 above a2/a1\^2 = 0.22"):
        tune(P, loaded=True, D4=0.2)


def test_discrete_coefficients_by_hand():
    # c_i = K_R T/T_1; T_f = T_D/N; a_d = T_f/(T_f+T); c_d = K_R T_D/(T_f+T)
    law = discrete_ipd(10.0, 0.2, 0.05, 0.01, N=10.0)
    assert_allclose([law.c_i, law.T_f, law.a_d, law.c_d], [0.5, 0.005, 1 / 3, 0.5 / 0.015])


def test_sampled_loop_against_time_simulation():
    # The sampled-loop polynomial against a direct simulation of the law with the exact ZOH
    # plant (scipy's state-space discretisation): the step responses agree.
    from scipy.signal import cont2discrete, dlti, dstep

    r = tune(P, dead_time=0.0)  # this loop without the valve's dead time (test_margins: with)
    pl, law = r.plant, r.law
    A, B, C, D, _ = cont2discrete(
        (np.array([[0, 1, 0], [0, 0, 1], [0, -1 / pl.a2, -pl.a1 / pl.a2]]),
         np.array([[0], [0], [pl.K_m * pl.b0 / pl.a2]]), np.array([[1, 0, 0]]), 0), law.T,
    )  # fmt: skip
    x = np.zeros((3, 1))
    integ = Dk = y_prev = 0.0
    ys = []
    for _ in range(200):
        y = float((C @ x)[0, 0])
        integ += law.c_i * (1.0 - y)
        Dk = law.a_d * Dk - law.c_d * (y - y_prev)
        y_prev = y
        u = integ - law.K_R * y + Dk
        ys.append(y)
        x = A @ x + B * u
    num, den = sampled_loop(pl, law)
    _, (yd,) = dstep(dlti(num, den, dt=law.T), n=200)
    assert_allclose(np.ravel(yd), ys, atol=1e-9)
    assert r.stable and max(abs(z) for z in r.z_poles) < 0.95


def test_large_sampling_time_warns():
    slow = P.updated("plant", {"T": 0.03}, source="test")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        tune(slow)
    assert any(issubclass(x.category, EpidWarning) and "sampling time" in str(x.message) for x in w)


def test_step_metrics_by_hand():
    # first-order step y = 1 - exp(-t): rise 10-90 % = ln 9; settling 2 % = ln 50
    t = np.linspace(0, 10, 100001)
    m = step_metrics(t, 1 - np.exp(-t), 0.0, 1.0)
    assert_allclose([m.rise_time, m.settling_time], [np.log(9), np.log(50)], atol=1e-4)
    assert m.overshoot == 0 and m.t_100 is None
    # a downward step of 2 with 10 % overshoot
    y = np.r_[np.full(10, 3.0), np.linspace(3, 0.8, 10), np.full(10, 1.0)]
    m = step_metrics(np.arange(30.0), y, 3.0, 1.0)
    assert_allclose(m.overshoot, 10.0)


def test_cli_tune_json_keys_and_save(tmp_path):
    runner = CliRunner()
    proj = tmp_path / "p.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    res = runner.invoke(app, ["tune", "--loaded", "--json", "--save", "--project", str(proj)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    # the exported design's keys as before, then both designs and the search (issue 19)
    keys = {"K_R", "T_1", "T_D", "T_e", "D2", "D3", "D4", "b0", "a1", "a2", "poles",
            "predicted", "discrete", "margins", "units", "project", "exported", "designs",
            "robust_search", "warning", "reach"}  # fmt: skip
    assert set(data) == keys and data["exported"] == "robust"
    assert data["project"] == {"path": str(proj), "found_by": "--project"}
    assert data["units"]["K_R"] == "V/V" and data["units"]["b0"] == "m/(V*s)"
    saved = load_project(proj).controller(True)
    assert_allclose([saved.K_R, saved.T_1, saved.T_D], [data["K_R"], data["T_1"], data["T_D"]])


def test_cli_tune_table_and_refusal():
    runner = CliRunner()
    res = runner.invoke(app, ["tune", "--paper"])  # the paper's design in full
    assert res.exit_code == 0 and "paper 10.45" in res.output
    res = runner.invoke(app, ["tune", "--D2", "1.5"])
    assert res.exit_code == 2 and "D2" in res.output


def test_cli_tune_plot(tmp_path):
    out = tmp_path / "t.png"
    res = CliRunner().invoke(app, ["tune", "--plot", str(out)])
    assert res.exit_code == 0 and out.stat().st_size > 1000
