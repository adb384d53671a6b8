"""issue 11 through ``epid fit-step`` on files that look like the real thing: each of the
points 1-12, 14, 15, the linear range and the play, on a synthetic log with known truth.

Truth (unless a test says otherwise): the pressure lag T_p = 0.15 s, K_p = 0.22 MPa/V,
dead time 0.02 s, initial level 0.08 MPa (the simulator's, tests/test_step.py); logs made
by :func:`epid.identify.step.step_model` (exact ZOH response, checked against the closed
form in tests/test_step.py) plus white noise of 2 kPa (1 % of a 0.22 MPa step).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.identify.step import fit_step, step_model
from epid.projectfile import load_project
from epid.valve import Curve

T, K, TH, Y0 = 0.15, 0.22e6, 0.02, 0.08e6
DATA = Path(__file__).resolve().parent.parent / "data"
GAIN, OFFSET = 0.248e6, -0.273e6  # Eq. 9
runner = CliRunner()


def staircase(t, levels, hold, t0=0.5):
    u = np.full(t.size, float(levels[0]))
    for j, v in enumerate(levels[1:]):
        u[t >= t0 + j * hold - 1e-12] = v
    return u


def noisy(p, seed=0, sd=2e3):
    return p + sd * np.random.default_rng(seed).standard_normal(p.size)


def write_csv(path, header, cols, sep=",", decimal=".", fmt="{:.7g}"):
    lines = [sep.join(header)]
    for row in zip(*cols, strict=True):
        cells = [c if isinstance(c, str) else fmt.format(c) for c in row]
        lines.append(sep.join(x.replace(".", decimal) for x in cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def fit_json(*args, project=None):
    extra = ["--project", str(project)] if project else []
    res = runner.invoke(app, ["fit-step", *map(str, args), "--json", *extra])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout), res.stderr


# ------------------------------------------------------------------- reading real files


def test_1_u_before_for_a_log_that_starts_at_the_step(tmp_path):
    # the logger started with the step: the first sample already holds the new command
    t = np.arange(0, 3.0, 0.01)
    u = np.full(t.size, 2.5)
    p = noisy(step_model(t, u, T, K, TH, Y0, u_rest=1.5))
    f = write_csv(tmp_path / "starts.csv", ["t", "u", "p [Pa]"], [t, u, p])
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 1 and "--u-before" in res.output
    d, _ = fit_json(f, "--u-before", "1.5")
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    assert abs(d["dead_time"] - TH) < 0.01 and d["u_rest"] == 1.5


def test_2_repeated_time_stamp_where_the_command_changes(tmp_path):
    # heater-kit style: at each step two rows at the same time, old and new command
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    rows = ["t,u,p [Pa]"]
    for i in range(t.size):
        if i and u[i] != u[i - 1]:
            rows.append(f"{t[i]:.2f},{u[i - 1]:g},{p[i]:.1f}")
        rows.append(f"{t[i]:.2f},{u[i]:g},{p[i]:.1f}")
    f = tmp_path / "repeats.csv"
    f.write_text("\n".join(rows) + "\n")
    d, err = fit_json(f)
    assert "2 time stamp(s) repeat where the command changes" in err
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)


def test_3_iso_date_times(tmp_path):
    # whitespace separated, a date and a time of day per row (the split that broke it)
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    base = np.datetime64("2021-03-04T12:00:00.000")
    stamps = [str(base + np.timedelta64(int(round(x * 1000)), "ms")).replace("T", " ") for x in t]
    rows = zip(stamps, u, p, strict=True)
    lines = ["date u p_kPa"] + [f"{s} {a:g} {b / 1e3:.4f}" for s, a, b in rows]
    f = tmp_path / "dates.txt"
    f.write_text("\n".join(lines) + "\n")
    d, _ = fit_json(f)
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    assert_allclose(d["steps"][0]["t"], 1.0, atol=1e-9)  # seconds since the first stamp


def test_4_sample_time_for_a_log_without_a_time_column(tmp_path):
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    f = write_csv(tmp_path / "notime.csv", ["u", "p [Pa]"], [u, p])
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 1 and "--sample-time" in res.output
    d, _ = fit_json(f, "--sample-time", "0.01")
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)


def test_10_units_from_the_log(tmp_path):
    # a heater in % and degC: K in degC/%, not raw/V (truth K = 0.6 degC/%, T = 150 s)
    t = np.arange(0, 1800.0, 1.0)
    q = staircase(t, (0, 50, 20), 600.0, t0=60.0)
    y = step_model(t, q, 150.0, 0.6, 10.0, 21.0)
    y += 0.05 * np.random.default_rng(1).standard_normal(t.size)
    f = write_csv(tmp_path / "heater.csv", ["t [s]", "Q1 [%]", "T1 [degC]"], [t, q, y])
    d, _ = fit_json(f, "--input-col", "Q1", "--output-col", "T1")
    assert d["units"]["K_p"] == "degC/%" and d["units"]["initial_level"] == "degC"
    assert_allclose([d["T_p"], d["K_p"]], [150.0, 0.6], rtol=0.02)
    res = runner.invoke(app, ["fit-step", str(f), "--input-col", "Q1", "--output-col", "T1"])
    assert "degC/%" in res.stdout and "raw" not in res.stdout


def test_11_per_step_off_for_prbs_and_by_option(tmp_path):
    rng = np.random.default_rng(2)
    h = 0.01
    bits = np.repeat(rng.integers(0, 2, 120), rng.integers(4, 12, 120))
    u = 1.5 + 1.0 * bits[:3000].astype(float)
    t = np.arange(u.size) * h
    p = noisy(step_model(t, u, T, K, TH, Y0))
    f = write_csv(tmp_path / "prbs.csv", ["t", "u", "p [Pa]"], [t, u, p])
    d, _ = fit_json(f)
    assert d["steps"] == [] and "PRBS" in d["per_step_note"]
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    d2, _ = fit_json(f, "--per-step")
    assert len(d2["steps"]) > 20
    res = runner.invoke(app, ["fit-step", str(f)])
    assert "per-step fits skipped" in res.stdout and res.stdout.count("\n") < 30
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    g = write_csv(tmp_path / "stair.csv", ["t", "u", "p [Pa]"], [t, u, p])
    assert len(fit_json(g)[0]["steps"]) == 2 and fit_json(g, "--no-per-step")[0]["steps"] == []


def test_12_the_paper_only_for_the_papers_project(tmp_path):
    p_ref = np.linspace(0, 0.5e6, 11)
    u_p = (p_ref - OFFSET) / GAIN
    f = write_csv(tmp_path / "cal.csv", ["p_ref [Pa]", "u_p [V]"], [p_ref, u_p])
    res = runner.invoke(app, ["calibrate", str(f), "--project", str(tmp_path / "none.toml")])
    assert res.exit_code in (0, 2)
    res = runner.invoke(app, ["calibrate", str(f)])
    assert res.exit_code == 0 and "(the paper: p = 0.248 u_p - 0.273)" in res.stdout
    rig = tmp_path / "rig.toml"
    rig.write_text("[plant]\nA = 3.14e-4\n")
    res = runner.invoke(app, ["calibrate", str(f), "--project", str(rig)])
    assert res.exit_code == 0 and "the paper" not in res.stdout


def test_14_time_in_ms_without_a_unit(tmp_path):
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    f = write_csv(tmp_path / "ms.csv", ["t", "u", "p [Pa]"], [np.round(t * 1000), u, p])
    d, err = fit_json(f)
    assert "--time-unit ms" in err and "T_p would be 0.1" in err
    assert_allclose(d["T_p"], 150.0, rtol=0.02)  # read in s, as told: the warning says why
    d, err = fit_json(f, "--time-unit", "ms")
    assert_allclose(d["T_p"], T, rtol=0.02) and "--time-unit" not in err


def test_15_every_missing_column_at_once(tmp_path):
    f = write_csv(tmp_path / "ramp.csv", ["time", "a", "b", "c"], [np.arange(20.0)] * 4)
    res = runner.invoke(app, ["breakaway", str(f)])
    assert res.exit_code == 1
    msg = res.output.strip()
    assert len(msg.splitlines()) == 1
    assert "--col u_A=NAME --col u_B=NAME --col p_A=NAME --col p_B=NAME --col x=NAME" in msg


# --------------------------------------------------------------- fitting real responses


def test_5_dead_time_over_the_range_the_data_support(tmp_path):
    # PRBS-type input, bits of 0.05-0.15 s, dead time 0.22 s: longer than half the
    # shortest hold (the old cap: 0.025 s) and than every hold (at most 0.15 s)
    rng = np.random.default_rng(3)
    h = 0.01
    u = 1.5 + np.repeat(rng.integers(0, 2, 400), rng.integers(5, 16, 400)).astype(float)[:4000]
    t = np.arange(u.size) * h
    p = noisy(step_model(t, u, T, K, 0.22, Y0))
    r = fit_step(t, u, p)
    assert abs(r.dead_time - 0.22) < h
    assert_allclose([r.T_p, r.K_p], [T, K], rtol=0.02)
    # the same log as a file through the CLI (a command without a unit: a raw input, so
    # neither the valve's play nor its linear range enter)
    f = write_csv(tmp_path / "prbs.csv", ["t [s]", "u", "p [Pa]"], [t, u, p])
    d, err = fit_json(f)
    assert abs(d["dead_time"] - 0.22) < h and "upper bound" not in err
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    lo, hi = d["ci95"]["dead_time"]
    assert lo <= 0.22 <= hi and hi - lo < 0.02  # an estimate, not a bound: a real interval
    # a dead time beyond half the data after the step (0.9 s of 1.5 s) sits on the
    # bound: a warning that names it (0.745 s = half of the 1.99 - 0.5 s after the step),
    # through the CLI too
    t = np.arange(0, 2.0, 0.01)
    u = np.where(t >= 0.5, 2.5, 1.5)
    p = noisy(step_model(t, u, 0.05, K, 0.9, Y0))
    r = fit_step(t, u, p)
    assert any("upper bound" in w for w in r.warnings), r.warnings
    g = write_csv(tmp_path / "late.csv", ["t [s]", "u", "p [Pa]"], [t, u, p])
    d, err = fit_json(g)
    assert "late.csv" in err and "the dead time sits at its upper bound 0.745 s" in err
    assert_allclose(d["dead_time"], 0.745, rtol=1e-3)


def test_6_saturation_from_the_sensor_range_not_the_shape(tmp_path):
    # a long dead time (0.4 s) before a falling response from the log's maximum: the
    # output waits at its maximum, which is no saturation
    t = np.arange(0, 8.0, 0.01)
    u = staircase(t, (2.0, 3.0, 1.5), 3.0, t0=1.0)
    p = step_model(t, u, T, K, 0.4, Y0)
    p = GAIN * np.round((p - OFFSET) / GAIN * 204.8) / 204.8 + OFFSET  # 12-bit transducer
    r = fit_step(t, u, p)
    assert_allclose([r.T_p, r.K_p, r.dead_time], [T, K, 0.4], rtol=0.02)
    # the sensor's range given: an output at its limit is saturated
    f = write_csv(tmp_path / "sat.csv", ["t", "u", "p [Pa]"], [t, u, np.minimum(p, 0.25e6)])
    res = runner.invoke(app, ["fit-step", str(f), "--sensor-range", "0", "250000"])
    assert res.exit_code == 1 and "sensor's range" in res.output and "sat.csv" in res.output


def test_6_the_sensor_range_of_a_transducer_column_is_told_in_mpa(tmp_path):
    # the range given in the column's unit (transducer volts), the message in the unit
    # the output is fitted in: -0.025 .. 0.25 MPa = Eq. 9 at 1.0 and 2.10887 V
    t = np.arange(0, 8.0, 0.01)
    u = staircase(t, (2.0, 3.0, 1.5), 3.0, t0=1.0)
    p = np.minimum(step_model(t, u, T, K, 0.4, Y0), 0.25e6)
    f = write_csv(tmp_path / "sat_v.csv", ["t", "u", "u_p [V]"], [t, u, (p - OFFSET) / GAIN])
    res = runner.invoke(app, ["fit-step", str(f), "--sensor-range", "1.0", "2.10887"])
    assert res.exit_code == 1
    assert "reaches the sensor's range -0.025 MPa .. 0.25 MPa after the step" in res.output


def test_8_y0_fixes_the_initial_level(tmp_path):
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    p = noisy(step_model(t, u, T, K, TH, Y0))
    f = write_csv(tmp_path / "y0.csv", ["t", "u", "u_p [V]"], [t, u, (p - OFFSET) / GAIN])
    u0 = (Y0 - OFFSET) / GAIN  # the rest level as the transducer voltage of the column
    d, _ = fit_json(f, "--y0", f"{u0:.9f}")
    assert d["initial_level_fixed"] and d["stderr"]["initial_level"] == 0.0
    assert_allclose(d["initial_level"], Y0, rtol=1e-6)
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)


def test_9_a_start_not_at_rest_is_flagged_and_crop_recorded(tmp_path, monkeypatch):
    # the log starts 0.2 s after a step 1.0 -> 1.5 V: the output still rises
    tt = np.round(np.arange(-0.2, 7.0, 0.01), 9)
    uu = np.where(tt < 0, 1.0, staircase(tt, (1.5, 2.5, 2.0), 2.0, t0=3.0))
    keep = tt >= 0
    t, u = tt[keep], uu[keep]
    p = noisy(step_model(tt, uu, T, K, TH, Y0)[keep])
    f = write_csv(tmp_path / "runup.csv", ["t", "u", "p [Pa]"], [t, u, p])
    monkeypatch.chdir(tmp_path)
    d, err = fit_json(f)
    assert "not at rest" in err and "--from" in err
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)  # the free initial state
    res = runner.invoke(app, ["fit-step", str(f), "--from", "2", "--save"])
    assert res.exit_code == 0, res.output
    assert "not at rest" not in res.stderr
    proj = load_project(tmp_path / "epid.toml")
    assert "--from 2" in proj.source("pressure", "T_p")
    assert_allclose(proj.pressure.T_p, T, rtol=0.02)


def test_9_the_shipped_step_log_is_not_at_rest_and_says_so_in_mpa():
    # data/step.csv (the simulator, seed 1) starts with the chamber vented, p = 0.7 kPa
    # at t = 0, while u_A already holds 1.2 V: the pressure settles at 55 kPa within
    # 0.8 s (5 T_p). The rule (detection.start_drift) compares the first and the last
    # quarter of the 2 s before the first step: means 37.5 and 54.9 kPa, 17.4 kPa apart,
    # above 2 % of the log's 0.48 MPa range and many times the noise: the log is not at
    # rest and the warning is right. The value is a pressure (the column is a transducer
    # voltage, fitted in Pa by Eq. 9), so it is printed in MPa, not as 1.741e+04 beside
    # "[V]"
    res = runner.invoke(app, ["fit-step", str(DATA / "step.csv")])
    assert res.exit_code == 0, res.output
    assert "the output column up_A [V] moves by 0.01741 MPa before the first step" in res.stderr
    assert "e+04" not in res.stderr


# ---------------------------------------------------------------------- linear range


def saturating_valve_log(u_sat=2.85, seed=0):
    """A staircase to 3.0 V through a valve that saturates at u_sat (p_sat = 0.22 MPa/V
    x (u_sat - 0.95 V)): the simulator's valve curve, then the lag."""
    t = np.arange(0, 14.5, 0.01)
    u = staircase(t, (1.5, 2.0, 2.5, 3.0, 2.5, 2.0, 1.5), 2.0)
    curve = Curve(0.95, K, K * (u_sat - 0.95), 0.0, knee_lo=0.05, knee_hi=0.02)
    p_static = curve.rising_array(u)  # the valve's static pressure, then the lag
    p = noisy(step_model(t, p_static, T, 1.0, TH, 0.0), seed)
    return t, u, p


def test_linear_range_from_the_project_and_from_a_plateau(tmp_path):
    t, u, p = saturating_valve_log()
    # fitted like the others, the saturated step biases T_p and K_p
    r0 = fit_step(t, u, p)
    assert abs(r0.K_p / K - 1) > 0.03 or abs(r0.T_p / T - 1) > 0.03
    # the project's identified range: the step to 3.0 V is left out, the rest is right
    r = fit_step(t, u, p, linear_range=(1.1, 2.8))
    assert [s.u_after for s in r.excluded] == [3.0]
    assert_allclose([r.T_p, r.K_p], [T, K], rtol=0.02)
    assert any("3 above the valve's linear range (u_hi = 2.8)" in w for w in r.warnings)
    # no identified range: the plateau of the settled output tells
    r = fit_step(t, u, p, plateaus=True)
    assert [s.u_after for s in r.excluded] == [3.0]
    assert_allclose([r.T_p, r.K_p], [T, K], rtol=0.02)
    # through the CLI with a project whose range hysteresis identified
    f = write_csv(tmp_path / "sat.csv", ["t", "u", "p [Pa]"], [t, u, p])
    proj = tmp_path / "rig.toml"
    proj.write_text(
        '[valve]\nu_lo = 1.1\nu_hi = 2.8\n[sources]\n"valve.u_lo" = "epid hysteresis"\n'
        '"valve.u_hi" = "epid hysteresis"\n'
    )
    d, err = fit_json(f, project=proj)
    assert [s["u_after"] for s in d["excluded_steps"]] == [3.0] and "left out" in err
    # the human table flags the step left out, on its own row, and names the range
    res = runner.invoke(app, ["fit-step", str(f), "--project", str(proj)])
    assert res.exit_code == 0, res.output
    assert "left out of the joint fit (u_lo..u_hi = 1.1..2.8 V): the step at 4.5 s to 3" in (
        res.stdout
    )
    rows = _step_rows(res.stdout)
    assert [r.split()[0] for r in rows] == ["0.5", "2.5", "4.5", "6.5", "8.5", "10.5"]
    flagged = [r.split()[0] for r in rows if "outside the linear range" in r]
    assert flagged == ["4.5"]  # the step to 3.0 V, the third: at t = 0.5 + 2 x 2 s
    # every step outside: an error that says which levels to record
    with pytest.raises(
        Exception, match=r"no step is left inside the valve's linear range 1.1 .. 1.4"
    ):
        fit_step(t, u, p, linear_range=(1.1, 1.4))


def _step_rows(stdout: str) -> list[str]:
    """The rows of the per-step table (after its header) of a human run."""
    lines = stdout.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("step at [s]"))
    rows = []
    for ln in lines[i + 1 :]:
        if not ln.strip() or not ln.split()[0].replace(".", "").isdigit():
            break
        rows.append(ln)
    return rows


def test_linear_range_from_a_plateau_through_the_cli(tmp_path, monkeypatch):
    # no project, so no identified range: the plateau of the settled output at 3.0 V
    # (the valve saturates at 2.85 V, saturating_valve_log) marks the step to leave out
    monkeypatch.chdir(tmp_path)
    t, u, p = saturating_valve_log()
    f = write_csv(tmp_path / "plateau.csv", ["t [s]", "u_A [V]", "p [Pa]"], [t, u, p])
    d, err = fit_json(f)
    assert [s["u_after"] for s in d["excluded_steps"]] == [3.0]
    assert "plateau.csv" in err and "the step at t = 4.5 s to 3 is left out" in err
    assert "shows a plateau" in err
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 0, res.output
    assert "left out of the joint fit (a plateau of the output): the step at 4.5 s" in res.stdout
    flagged = [r.split()[0] for r in _step_rows(res.stdout) if "left out" in r]
    assert flagged == ["4.5"]
    # no play in the valve: the estimate, -0.0002 V, is no loop for a reversal note
    # (it printed "move the valve by |du| - -0.000218 V only")
    assert abs(d["play_width"]) < 0.002 and "reversal steps move the valve" not in res.stdout


# ------------------------------------------------------------------------------ play


def no_hysteresis_log(tmp_path):
    """A staircase from a valve without hysteresis: semicolon, decimal comma, ms, a 30 ms
    dead time; truth T_p = 0.09 s, K_p = 0.19 MPa/V (issue 11)."""
    t = np.arange(0, 14.5, 0.005)
    u = staircase(t, (1.5, 2.0, 2.5, 3.0, 2.5, 2.0, 1.5), 2.0)
    p = noisy(step_model(t, u, 0.09, 0.19e6, 0.03, 0.05e6))
    f = write_csv(tmp_path / "nohyst.csv", ["t [ms]", "u [V]", "p [kPa]"],
                  [np.round(t * 1000, 3), u, p / 1e3], sep=";", decimal=",")  # fmt: skip
    return f


def test_play_from_the_data_and_order_independence(tmp_path):
    f = no_hysteresis_log(tmp_path)
    d, err = fit_json(f)
    assert d["play_estimated"]
    lo, hi = d["ci95"]["play_width"]
    assert lo <= 0.0 <= hi and abs(d["play_width"]) < 0.01
    assert_allclose([d["T_p"], d["K_p"]], [0.09, 0.19e6], rtol=0.02)
    assert "the project's [valve] width is 0.2" in err
    # after `hysteresis --save` identified another width, the same answer
    proj = tmp_path / "after.toml"
    proj.write_text('[valve]\nwidth = 0.35\n[sources]\n"valve.width" = "epid hysteresis"\n')
    d2, _ = fit_json(f, project=proj)
    assert_allclose([d2["T_p"], d2["K_p"]], [d["T_p"], d["K_p"]], rtol=1e-9)
    # a valve with a 0.2 V play: the width comes back with an interval that covers it
    t = np.arange(0, 14.5, 0.01)
    u = staircase(t, (1.5, 2.0, 2.5, 3.0, 2.5, 2.0, 1.5), 2.0)
    p = noisy(step_model(t, u, T, K, TH, Y0, play_width=0.2))
    r = fit_step(t, u, p, estimate_play=True, play_reference=0.2)
    lo, hi = r.ci95["play_width"]
    assert lo <= 0.2 <= hi and abs(r.play_width - 0.2) < 0.01
    assert not any("differs" in w for w in r.warnings)
    assert_allclose([r.T_p, r.K_p], [T, K], rtol=0.02)
    # the same log as a file through the CLI: the project's 0.2 V (the default) agrees,
    # no warning; a project whose hysteresis run saved 0.35 V is told it differs
    f = write_csv(tmp_path / "play.csv", ["t [s]", "u_A [V]", "p [Pa]"], [t, u, p])
    d, err = fit_json(f)
    assert d["play_estimated"] and abs(d["play_width"] - 0.2) < 0.01
    lo, hi = d["ci95"]["play_width"]
    assert lo <= 0.2 <= hi and "differs" not in err
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    res = runner.invoke(app, ["fit-step", str(f)])
    row = next(ln for ln in res.stdout.splitlines() if ln.startswith("valve play"))
    assert row.split()[4:6] == ["reversals)", f"{d['play_width']:.4g}"]
    d2, err = fit_json(f, project=proj)
    assert_allclose(d2["play_width"], d["play_width"], rtol=1e-9)  # from the data, not 0.35
    assert "the project's [valve] width is 0.35" in err and "play.csv" in err


@pytest.mark.parametrize("levels", [(1.5, 2.0, 2.5, 3.0), (3.0, 2.5, 2.0, 1.5)])
def test_play_without_a_reversal_leaves_the_fit_unchanged(tmp_path, levels):
    # a staircase that only rises (or only falls): no reversal, so the width is not
    # identifiable from the log. The project's width is applied only when identified
    # (`epid hysteresis`), and then has no effect: on steps of one direction the play
    # operator shifts every level by the same -+w/2 (the first step is a full step), so
    # each jump, and the fit, is the same
    t = np.arange(0, 8.5, 0.01)
    u = staircase(t, levels, 2.0)
    p = noisy(step_model(t, u, T, K, TH, Y0, play_width=0.2))
    f = write_csv(tmp_path / "rising.csv", ["t [s]", "u_A [V]", "p [Pa]"], [t, u, p])
    d0, err0 = fit_json(f)
    assert not d0["play_estimated"] and d0["play_width"] == 0.0  # default width: not used
    assert "reverse" not in err0
    assert_allclose([d0["T_p"], d0["K_p"], d0["dead_time"]], [T, K, TH], rtol=0.03)
    proj = tmp_path / "identified.toml"
    proj.write_text('[valve]\nwidth = 0.35\n[sources]\n"valve.width" = "epid hysteresis"\n')
    d1, _ = fit_json(f, project=proj)
    assert not d1["play_estimated"] and d1["play_width"] == 0.35  # applied, as identified
    for key in ("T_p", "K_p", "dead_time", "initial_level", "fit_percent"):
        assert_allclose(d1[key], d0[key], rtol=1e-7, atol=1e-12, err_msg=key)  # rounding only
    assert [s["K_p"] for s in d1["steps"]] == pytest.approx([s["K_p"] for s in d0["steps"]])


def test_the_fit_step_path_imports_neither_pandas_nor_scipy(tmp_path):
    """issue 11, speed: a plain numeric log is read by numpy and fitted without scipy;
    importing pandas and scipy.optimize costs 0.3 and 0.45 s at start-up."""
    import subprocess
    import sys

    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    u_p = (noisy(step_model(t, u, T, K, TH, Y0)) - OFFSET) / GAIN
    f = write_csv(tmp_path / "plain.csv", ["t", "u", "u_p"], [t, u, u_p])
    code = (
        "import sys\nfrom epid.cli import main\n"
        "sys.argv = ['epid', 'fit-step', sys.argv[1], '--json']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('pandas', 'scipy', 'matplotlib') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout[-500:]


# ------------------------------------------ issue 21, point 4: files from other labs


def test_21_4a_a_repeat_in_the_first_two_rows_fits_like_one_mid_log(tmp_path):
    # heater-kit style, the logger started at the step: the first two rows share t = 0,
    # the command before the step and after it; the next step (at 3 s) is written the same
    # way. It used to be "no step in the command column"; the first row is now the
    # command before the log (as --u-before 1.5 says), the mid-log pair one sample.
    t = np.arange(0, 6.0, 0.01)
    u = np.where(t < 3.0 - 1e-9, 2.5, 2.0)
    p = noisy(step_model(t, u, T, K, TH, Y0, u_rest=1.5))
    rows = ["t,u,p [Pa]", f"0.00,1.5,{Y0:.1f}"]
    for i in range(t.size):
        if i and u[i] != u[i - 1]:
            rows.append(f"{t[i]:.2f},{u[i - 1]:g},{p[i]:.1f}")
        rows.append(f"{t[i]:.2f},{u[i]:g},{p[i]:.1f}")
    f = tmp_path / "starts_repeated.csv"
    f.write_text("\n".join(rows) + "\n")
    d, err = fit_json(f)
    assert "2 time stamp(s) repeat where the command changes" in err
    assert "the first row's command is the one before the log" in err
    assert d["u_rest"] == 1.5 and len(d["steps"]) == 2
    assert_allclose([d["T_p"], d["K_p"]], [T, K], rtol=0.02)
    assert abs(d["dead_time"] - TH) < 0.01
    # the same as giving the command before with --u-before on the log without that row
    g = tmp_path / "starts.csv"
    g.write_text("\n".join(rows[:1] + rows[2:]) + "\n")
    e, _ = fit_json(g, "--u-before", "1.5")
    # the first row's output is averaged into the first sample: the same fit to 1e-3
    assert_allclose([d["T_p"], d["K_p"]], [e["T_p"], e["K_p"]], rtol=1e-3)


def _bar_log(tmp_path, name="bar.csv"):
    # a lab that logs the pressure in bar under a bare header "pressure" (Delft's
    # friction logs are in bar too), the command in V
    t = np.arange(0, 6.0, 0.01)
    u = staircase(t, (1.5, 2.5, 2.0), 2.0, t0=1.0)
    # Pa: from 0.15 MPa at rest (u = 1.5 V) up to 0.15 + 0.22 = 0.37 MPa = 3.7 bar
    p = noisy(step_model(t, u, T, K, TH, 0.15e6))
    return write_csv(tmp_path / name, ["time", "command", "pressure"], [t, u, p / 1e5])


def test_21_4b_bar_in_a_column_without_a_unit_warns_and_names_it(tmp_path):
    f = _bar_log(tmp_path)
    d, err = fit_json(f)
    # read in MPa (the default): K_p = 2.2 MPa/V, 10 times the valve's slope 0.22 MPa/V
    assert_allclose(d["K_p"], 10 * K, rtol=0.02)
    assert "the output column pressure has no unit and was read in MPa" in err
    assert "values up to 3.7" in err and "above the supply p_s = 0.52 MPa" in err
    assert re.search(r"K_p = 2.2 MPa/V, (9\.9\d|10\.0) times the valve's slope 0.22", err)
    assert "bar? give --unit p=bar (K_p would be 0.22 MPa/V)" in err
    d, err = fit_json(f, "--unit", "p=bar")
    assert_allclose(d["K_p"], K, rtol=0.02)
    assert "has no unit" not in err
    # the same column in MPa (the default's right) draws no warning
    g = tmp_path / "mpa.csv"
    g.write_text("\n".join(
        [ln if i == 0 else ",".join([*ln.split(",")[:2], f"{float(ln.split(',')[2]) / 10:.6g}"])
         for i, ln in enumerate(f.read_text().splitlines())]) + "\n")  # fmt: skip
    d, err = fit_json(g)
    assert_allclose(d["K_p"], K, rtol=0.02)
    assert "has no unit" not in err


def test_21_4c_an_unknown_unit_is_refused_with_the_known_ones(tmp_path):
    f = _bar_log(tmp_path)
    for args in (["--unit", "p=bars"], ["--output-unit", "bars"], ["--unit", "u=volt5"]):
        r = runner.invoke(app, ["fit-step", str(f), *args])
        assert r.exit_code == 2, (args, r.output)
        assert "unknown unit" in r.stderr and "known units:" in r.stderr, r.stderr
    r = runner.invoke(app, ["fit-step", str(f), "--unit", "p=bars"])
    assert "V, Pa, kPa, MPa, bar, mbar, psi, raw" in r.stderr
    # raw stays the way to fit a column in a unit epid does not know
    r = runner.invoke(app, ["fit-step", str(f), "--unit", "p=raw", "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["units"]["K_p"] == "raw/V"
