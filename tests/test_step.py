"""Tests of epid.identify.step (fit K_p/(T_p s + 1) e^(-theta s), Eq. 8) and ``epid fit-step``.

Truth: T_p = 0.15 s (paper, Figure 1a), K_p = 0.22 MPa/V (paper, slope of Figure 2a),
theta = 0.02 s (a dead time chosen between samples at 1 kHz, on a sample at 100 Hz).
Synthetic logs are made here with the closed-form continuous-time response
``y0 + sum_k K du_k (1 - exp(-(t - t_k - theta)/T))`` (hand derivation: superposition of
delayed steps of a first-order lag), independently of the estimator's recursions.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid.errors import DataError, FitError
from epid.identify.step import find_steps, fit_step, play, step_model
from epid.valve import Curve
from tests.realdata import REALDATA

T_TRUE = 0.15  # s, paper Figure 1a
K_TRUE = 0.22e6  # Pa/V, paper (0.22 MPa/V)
TH_TRUE = 0.02  # s
Y0 = 0.08e6  # Pa, initial pressure
GAIN, OFFSET = 0.248e6, -0.273e6  # Eq. 9: p = 0.248 u_p - 0.273 (MPa, V)
K_AD = 204.8  # count/V, Table 1 (12-bit A/D)
HEATER = REALDATA / "tclab_heater_steps.csv"


def closed_form(t, u, T=T_TRUE, K=K_TRUE, th=TH_TRUE, y0=Y0):
    """y0 + K * sum of delayed first-order step responses to the jumps of the held u."""
    y = np.full(t.size, y0, dtype=float)
    k = np.flatnonzero(np.diff(u) != 0) + 1
    for i in k:
        tau = t - t[i] - th
        y += K * (u[i] - u[i - 1]) * np.where(tau > 0, -np.expm1(-np.clip(tau, 0, None) / T), 0)
    return y


def staircase(t, levels, hold, t0=0.5):
    """Command: levels[0] until t0, then each following level for ``hold`` seconds."""
    u = np.full(t.size, float(levels[0]))
    for j, v in enumerate(levels[1:]):
        u[t >= t0 + j * hold - 1e-12] = v
    return u


def chatter(t, rms, rng, band=(20.0, 40.0)):
    """Band-limited noise (valve chatter, paper Section 'E/P valves'), rms in Pa.

    White noise on a 2 kHz grid, zero-phase Butterworth band-pass 20-40 Hz, interpolated
    at the sample times, scaled to ``rms``.
    """
    from scipy.signal import butter, sosfiltfilt

    fs = 2000.0
    tg = np.arange(t[0] - 1.0, t[-1] + 1.0, 1.0 / fs)
    sos = butter(4, band, btype="bandpass", fs=fs, output="sos")
    e = sosfiltfilt(sos, rng.standard_normal(tg.size))
    e = np.interp(t, tg, e)
    return rms * e / np.sqrt(np.mean(e**2))


def quantise(p):
    """12-bit transducer voltage at 204.8 counts/V (Table 1), through Eq. 9 and back."""
    u_p = (p - OFFSET) / GAIN
    return GAIN * np.round(u_p * K_AD) / K_AD + OFFSET


def log(fs, noise, seed=0, levels=(1.5, 2.5, 3.0, 2.0, 1.5), hold=2.0, uneven=False):
    rng = np.random.default_rng(seed)
    span = 0.5 + hold * (len(levels) - 1)
    if uneven:
        n = int(span * fs)
        t = np.sort(rng.uniform(0, span, n))
        # two gaps of 30 and 80 ms (lost packets), away from the step instants
        t = t[~(((t > 1.2) & (t < 1.23)) | ((t > 3.3) & (t < 3.38)))]
    else:
        t = np.arange(int(round(span * fs))) / fs
    u = staircase(t, levels, hold)
    p = closed_form(t, u)
    if noise == "quant":
        p = quantise(p)
    elif noise == "chatter":
        p = p + chatter(t, 5e3, rng)
    else:
        p = p + noise * rng.standard_normal(t.size)
    return t, u, p


# ------------------------------------------------------------------ model exactness


def test_model_is_exact_for_uniform_and_uneven_sampling():
    # The discrete recursions (lfilter with a split ZOH interval; chunked exponential sum)
    # must equal the closed form at the samples, for a fractional dead time.
    t, u, _ = log(1000.0, 0.0)
    for th in (0.0, 0.02, 0.0234, 0.1006):
        assert_allclose(
            step_model(t, u, T_TRUE, K_TRUE, th, Y0), closed_form(t, u, th=th), atol=1e-6
        )
    t, u, _ = log(300.0, 0.0, uneven=True)
    for th in (0.0, 0.0234):
        assert_allclose(
            step_model(t, u, T_TRUE, K_TRUE, th, Y0), closed_form(t, u, th=th), atol=1e-6
        )


def test_long_log_exponential_sum_does_not_overflow():
    # 2000 s with T = 0.15 s (13000 time constants): chunking keeps exponents bounded.
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 2000, 20000))
    u = np.where(t > 1000, 2.0, 1.0)
    assert_allclose(step_model(t, u, 0.15, 1.0, 0.01), closed_form(t, u, 0.15, 1.0, 0.01, 0.0))


def test_play_matches_valve_curve():
    # epid.valve.Curve.play is the simulator's reference play operator.
    rng = np.random.default_rng(2)
    u = np.repeat(rng.uniform(1, 3, 40), 25)
    z0 = u[0] - 0.1
    assert_allclose(play(u, 0.2, z0), Curve(0.95, 0.22e6, 0.5e6, 0.2).play(u, z0))


# ------------------------------------------------------------------ step detection


def test_find_steps_staircase():
    t, u, _ = log(100.0, 0.0)
    steps = find_steps(t, u)
    assert [round(s.t, 6) for s in steps] == [0.5, 2.5, 4.5, 6.5]
    assert_allclose([s.size for s in steps], [1.0, 0.5, -1.0, -0.5])
    assert_allclose([s.duration for s in steps], [2.0, 2.0, 2.0, t[-1] - 6.5])


def test_find_steps_ignores_command_noise():
    rng = np.random.default_rng(3)
    t = np.arange(2000) / 100.0
    u = np.where(t >= 5, 2.0, 1.0) + 0.002 * rng.standard_normal(t.size)
    steps = find_steps(t, u)
    assert len(steps) == 1
    assert_allclose(steps[0].size, 1.0, atol=0.01)


# ------------------------------------------------------------------ accuracy


@pytest.mark.parametrize("fs", [100.0, 1000.0])
@pytest.mark.parametrize("noise", [0.0, 2e3, 5e3, "chatter", "quant"])
def test_accuracy_uniform(fs, noise):
    """Staircase 1.5-2.5-3.0-2.0-1.5 V, 2 s per level; noise levels: white 0, 2 and 5 kPa
    rms; band-limited chatter 20-40 Hz of 5 kPa rms; 12-bit quantisation of the transducer
    voltage (204.8 counts/V, 1.21 kPa steps). Criterion (issue 3): T_p and K_p within 2 %,
    theta within one sample."""
    t, u, p = log(fs, noise)
    r = fit_step(t, u, p)
    assert_allclose(r.T_p, T_TRUE, rtol=0.02)
    assert_allclose(r.K_p, K_TRUE, rtol=0.02)
    assert abs(r.dead_time - TH_TRUE) <= 1.0 / fs
    assert_allclose(r.initial_level, Y0, atol=3e3)
    if noise == 0.0:  # exact data: exact answer
        assert_allclose([r.T_p, r.K_p, r.dead_time], [T_TRUE, K_TRUE, TH_TRUE], rtol=1e-6)
        assert r.fit_percent > 99.99
    # the interval covers the truth (4 standard errors: a deterministic seed, not a coin)
    if noise != 0.0:
        assert abs(r.T_p - T_TRUE) < 4 * r.stderr["T_p"]
        assert abs(r.K_p - K_TRUE) < 4 * r.stderr["K_p"]


@pytest.mark.parametrize("noise", [0.0, 2e3, 5e3, "chatter", "quant"])
def test_accuracy_uneven_with_gaps(noise):
    """Uneven sampling (uniform random times, mean rate 300 Hz) with 30 ms and 80 ms gaps;
    the same noise levels as the uniform test. theta within one mean sample (3.3 ms)."""
    t, u, p = log(300.0, noise, uneven=True)
    r = fit_step(t, u, p)
    assert not r.uniform
    assert_allclose(r.T_p, T_TRUE, rtol=0.02)
    assert_allclose(r.K_p, K_TRUE, rtol=0.02)
    assert abs(r.dead_time - TH_TRUE) <= 1.0 / 300.0


def test_single_step_figure_1a():
    """One step 1.5 -> 2.5 V at 1 kHz, white noise 2 kPa: per-step fit = joint fit."""
    t, u, p = log(1000.0, 2e3, levels=(1.5, 2.5), hold=3.0)
    r = fit_step(t, u, p)
    assert len(r.steps) == 1
    s = r.steps[0]
    assert_allclose([s.T_p, s.K_p], [T_TRUE, K_TRUE], rtol=0.02)
    assert_allclose([r.T_p, r.K_p], [s.T_p, s.K_p], rtol=1e-3)


def test_initial_level_is_estimated_not_first_sample():
    # First sample 20 kPa off (a spike): the level comes from all pre-step samples.
    t, u, p = log(1000.0, 0.0)
    p[0] += 20e3
    r = fit_step(t, u, p)
    assert_allclose(r.initial_level, Y0, atol=100.0)


def test_no_dead_time_option():
    t, u, p = log(1000.0, 0.0, levels=(1.5, 2.5), hold=3.0)
    p0 = closed_form(t, u, th=0.0)
    r = fit_step(t, u, p0, dead_time=False)
    assert r.dead_time == 0.0 and r.dead_time_fixed
    assert_allclose([r.T_p, r.K_p], [T_TRUE, K_TRUE], rtol=1e-6)
    # fixing theta = 0 on data with a delay is biased toward a larger T_p
    r2 = fit_step(t, u, p, dead_time=False)
    assert r2.T_p > T_TRUE


def test_stderr_against_monte_carlo_white():
    # 40 runs of white 5 kPa at 100 Hz: the spread of T_p is near the reported stderr.
    est, se = [], []
    for seed in range(40):
        t, u, p = log(100.0, 5e3, seed=seed)
        r = fit_step(t, u, p, per_step=False)
        est.append(r.T_p)
        se.append(r.stderr["T_p"])
    ratio = np.std(est) / np.mean(se)
    assert 0.7 < ratio < 1.4


# ------------------------------------------------------------------ hysteresis


def hysteretic_log(fs=1000.0, width=0.2, seed=0):
    """Staircase up and down through a play operator of width w, then the lag (simulator)."""
    t, u, _ = log(fs, 0.0, levels=(1.5, 2.0, 2.5, 3.0, 2.5, 2.0, 1.5), hold=1.5)
    z = Curve(0.95, K_TRUE, 0.5e6, width).play(u, u[0] - width / 2)
    p = closed_form(t, z) + 2e3 * np.random.default_rng(seed).standard_normal(t.size)
    return t, u, p


def test_hysteresis_reversal_flagged_and_joint_gain_honest():
    """Valve play w = 0.2 V ([valve] width): the first step down (0.5 V) moves the valve by
    0.3 V only, its apparent gain is 0.22 * 0.3 / 0.5 = 0.132 MPa/V; the joint fit with the
    play operator returns the slope 0.22 MPa/V."""
    t, u, p = hysteretic_log()
    r = fit_step(t, u, p, play_width=0.2)
    assert_allclose(r.K_p, K_TRUE, rtol=0.02)
    assert_allclose(r.T_p, T_TRUE, rtol=0.02)
    rev = [s for s in r.steps if s.step.reversal]
    assert len(rev) == 1 and abs(rev[0].step.t - 5.0) < 1e-9
    assert_allclose(rev[0].step.du_effective, -0.3, atol=1e-9)
    assert_allclose(rev[0].K_p, K_TRUE * 0.3 / 0.5, rtol=0.03)
    others = [s.K_p for s in r.steps if not s.step.reversal]
    assert_allclose(others, K_TRUE, rtol=0.03)
    # without the play operator the joint model cannot follow the reversal: a worse fit,
    # T_p or K_p off by more than 2 %, and a warning that says why
    r0 = fit_step(t, u, p, play_width=0.0)
    assert r0.fit_percent < r.fit_percent - 1.0
    assert abs(r0.T_p / T_TRUE - 1) > 0.02 or abs(r0.K_p / K_TRUE - 1) > 0.02
    assert r0.warnings and "reverse" in r0.warnings[0]


# ------------------------------------------------------------------ bad input


def test_no_step_is_an_error():
    t = np.arange(500) / 100.0
    with pytest.raises(DataError, match="no step"):
        fit_step(t, np.full(t.size, 2.0), np.full(t.size, 1e5))


def test_short_log_warns_and_still_reports():
    """Issue 11 point 7: 0.3 s after the step < 3 T_p = 0.45 s is a warning that names the
    figure, and the fit is reported (truth 0.15 s, 0.22 MPa/V; 2 kPa white noise)."""
    t, u, p = log(1000.0, 2e3, levels=(1.5, 2.5), hold=0.3)
    r = fit_step(t, u, p)
    assert any("less than 3 T_p" in w and "0.299 s" in w for w in r.warnings), r.warnings
    assert_allclose([r.T_p, r.K_p], [T_TRUE, K_TRUE], rtol=0.05)


def test_saturated_sensor_is_an_error():
    t, u, p = log(1000.0, 0.0, levels=(1.5, 2.5, 3.0), hold=2.0)
    p = np.minimum(p, Y0 + 0.2e6)  # clipped at 0.28 MPa while the command steps on
    with pytest.raises(DataError, match="saturated"):
        fit_step(t, u, p)


def test_no_response_is_a_fit_error():
    rng = np.random.default_rng(4)
    t = np.arange(2000) / 100.0
    u = np.where(t >= 5, 2.0, 1.0)
    with pytest.raises((FitError, DataError)):
        fit_step(t, u, 1e5 + 1e3 * rng.standard_normal(t.size))


def test_result_dict_and_units():
    t, u, p = log(100.0, 2e3)
    r = fit_step(t, u, p)
    d = r.to_dict()
    for k in ("T_p", "K_p", "dead_time", "stderr", "fit_percent", "steps"):
        assert k in d
    assert set(d["stderr"]) >= {"T_p", "K_p", "dead_time"}
    units = r.units("Pa", "V")
    assert units["K_p"] == "Pa/V" and units["steps.K_p"] == "Pa/V"
    assert len(d["steps"]) == 4
    assert all(math.isfinite(s["K_p"]) for s in d["steps"])


# ------------------------------------------------------------------ CLI


def _write(path, t, u, p, pressure_col="u_p"):
    """A log as a user's DAQ writes it: t [s], u [V], the transducer voltage u_p [V] (Eq. 9)."""
    col = (p - OFFSET) / GAIN if pressure_col == "u_p" else p
    lines = [f"t,u,{pressure_col}"] + [
        f"{a:.6f},{b:.6g},{c:.7g}" for a, b, c in zip(t, u, col, strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cli_fit_step_json_plot_save(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from epid.cli.app import app
    from epid.projectfile import load_project

    monkeypatch.chdir(tmp_path)
    t, u, p = hysteretic_log()
    f = _write(tmp_path / "stair.csv", t, u, p)
    runner = CliRunner()
    res = runner.invoke(app, ["fit-step", str(f), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    # simulator truth, through Eq. 9 and the project's default valve width 0.2 V
    assert_allclose([d["T_p"], d["K_p"]], [T_TRUE, K_TRUE], rtol=0.02)
    assert abs(d["dead_time"] - TH_TRUE) < 1e-3
    assert set(d["stderr"]) >= {"T_p", "K_p", "dead_time"}
    assert d["units"]["K_p"] == "Pa/V" and d["units"]["T_p"] == "s"
    assert len(d["steps"]) == 6 and [s["reversal"] for s in d["steps"]].count(True) == 1
    # the log reverses: the play is estimated from it (simulator truth 0.2 V, issue 11)
    assert d["play_estimated"] and abs(d["play_width"] - 0.2) < 0.01
    assert d["ci95"]["play_width"][0] <= 0.2 <= d["ci95"]["play_width"][1]

    res = runner.invoke(
        app, ["fit-step", str(f), "--plot", str(tmp_path / "f.png"), "--save", "--no-dead-time"]
    )
    assert res.exit_code == 0, res.output
    assert "MPa/V" in res.stdout and "T_p" in res.stdout and "fit" in res.stdout
    assert (tmp_path / "f.png").stat().st_size > 1000
    proj = load_project(tmp_path / "epid.toml")
    assert_allclose(proj.pressure.T_p, T_TRUE, rtol=0.2)  # theta fixed at 0: T_p absorbs it
    assert "fit-step" in proj.source("pressure", "T_p")
    # the plot is not overwritten without --force
    res = runner.invoke(app, ["fit-step", str(f), "--plot", str(tmp_path / "f.png")])
    assert res.exit_code == 2 and "--force" in res.output


def test_cli_bad_logs(tmp_path):
    from typer.testing import CliRunner

    from epid.cli.app import app

    runner = CliRunner()
    t = np.arange(500) / 100.0
    f = _write(tmp_path / "flat.csv", t, np.full(t.size, 2.0), np.full(t.size, 1e5))
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 1 and "no step" in res.output and "record" in res.output
    assert len(res.output.strip().splitlines()) == 1
    t, u, p = log(1000.0, 2e3, levels=(1.5, 2.5), hold=0.3)
    f = _write(tmp_path / "short.csv", t, u, p)
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 0 and "less than 3 T_p" in res.stderr
    t, u, p = log(1000.0, 0.0, levels=(1.5, 2.5, 3.0))
    f = _write(tmp_path / "sat.csv", t, u, np.minimum(p, Y0 + 0.2e6))
    res = runner.invoke(app, ["fit-step", str(f)])
    assert res.exit_code == 1 and "saturated" in res.output
    res = runner.invoke(app, ["fit-step", str(f), "--output-unit", "raw", "--save"])
    assert res.exit_code == 2 and "--save" in res.output


def test_cli_heater_log_raw():
    """Real TCLab heater log (APMonitor, /work/shared/realdata): PWM 0-255 in, degF out.

    Expected: a time constant of a few minutes (README of realdata). epid gives
    T_p ~ 229 s, K ~ 0.243 degF per PWM unit, fit ~ 92.6 % (recorded when written)."""
    from typer.testing import CliRunner

    from epid.cli.app import app

    args = ["fit-step", str(HEATER), "--input-col", "voltage", "--output-col", "temperature"]
    res = CliRunner().invoke(app, [*args, "--output-unit", "raw", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert 120.0 < d["T_p"] < 400.0  # "a few minutes"
    assert_allclose(d["T_p"], 229.3, rtol=0.02)
    assert_allclose(d["K_p"], 0.2434, rtol=0.02)
    assert d["fit_percent"] > 90.0
    assert d["units"]["K_p"] == "raw/V" and d["play_width"] == 0.0
    assert len(d["steps"]) == 3


@pytest.mark.parametrize("fs, n", [(10_000, 70_000), (5_000, 35_000)])
def test_per_step_levels_and_residuals_on_both_paths(fs, n):
    """Each step's own fit: its initial level is the noise-free model just before the step
    (truth from step_model), its residual RMS the white noise's 2 kPa. 70,000 uniform rows
    take the block-mean path of fit_step, 35,000 the sample path; both must agree."""
    t = np.arange(n) / fs
    u = np.full(n, 1.5)
    for ts, v in ((1.0, 2.5), (3.0, 3.0), (5.0, 2.0)):
        u[t >= ts] = v
    clean = step_model(t, u, T_TRUE, K_TRUE, TH_TRUE, Y0, play_width=0.2)
    p = clean + 2e3 * np.random.default_rng(0).standard_normal(n)
    res = fit_step(t, u, p, play_width=0.2, T_hint=0.15)
    for s in res.steps:
        k = s.step.index
        assert_allclose(s.initial_level, clean[k - 1], atol=1e3)
        assert_allclose(s.rms, 2e3, rtol=0.1)
        assert s.fit_percent > 90


def test_fit_step_takes_its_options_as_a_dataclass_or_as_keywords():
    from epid.identify.step import FitStepOptions

    t = np.arange(3000) * 0.005
    u = np.where(t >= 2.0, 2.5, 1.5)
    y = step_model(t, u, 0.3, 2e5, 0.04, 1e5) + 500.0 * np.random.default_rng(5).standard_normal(
        t.size
    )
    opts = FitStepOptions(dead_time=False, per_step=False)
    a = fit_step(t, u, y, opts)
    b = fit_step(t, u, y, dead_time=False, per_step=False)
    c = fit_step(t, u, y, FitStepOptions(dead_time=True), dead_time=False, per_step=False)
    assert a == b == c  # the same fit whichever way the options come
    assert a.dead_time == 0.0 and a.dead_time_fixed and a.steps == ()
    assert_allclose(a.K_p, 2e5, rtol=0.01)  # the gain's truth; T_p absorbs the dead time
    assert fit_step(t, u, y).dead_time == pytest.approx(0.04, abs=0.005)  # default: estimated
    with pytest.raises(TypeError, match="bogus"):
        fit_step(t, u, y, bogus=1)
