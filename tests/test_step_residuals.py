"""Tests of the step fit's residual analysis and validation (epid.identify.step.residuals;
``epid fit-step`` residual whiteness and ``--validate``, issue 22 point 8).

Truth: the synthetic logs of tests/test_step.py (closed-form first-order response,
T_p = 0.15 s, K_p = 0.22 MPa/V, theta = 0.02 s, y0 = 0.08 MPa at u = 1.5 V); white noise
is Gaussian, coloured noise is that module's band-limited chatter (20-40 Hz) or an AR(1).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid.identify.step import fit_step
from epid.identify.step.residuals import LAGS, Z99, chi2_sf, validate, whiteness
from tests.test_step import K_TRUE, T_TRUE, Y0, _write, closed_form, log, staircase


def second_log(T=T_TRUE, K=K_TRUE, th=0.02, seed=7):
    """Another staircase (other levels, 1 kHz, 2 kPa white noise) of a plant whose rest
    pressure is Y0 at 1.5 V: y0 = Y0 + K (u[0] - 1.5), the same static line as log()'s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, 8, 1e-3)
    u = staircase(t, (2.0, 3.0, 1.5, 2.5), 2.0)
    y = closed_form(t, u, T=T, K=K, th=th, y0=Y0 + K * (u[0] - 1.5))
    return t, u, y + 2e3 * rng.standard_normal(t.size)


def test_chi2_tail_matches_scipy():
    # scipy.stats.chi2.sf as the reference, both parities, far into the tail
    from scipy.stats import chi2

    for k in (1, 2, 7, 24, 25):
        for x in (0.1, 3.0, 25.0, 60.0, 400.0):
            assert_allclose(chi2_sf(x, k), chi2.sf(x, k), rtol=1e-9, atol=1e-300)
    assert chi2_sf(8e4, 25) == 0.0 and chi2_sf(0.0, 25) == 1.0


def test_acf_of_an_ar1_and_the_band():
    # AR(1) with a = 0.6: rho_k = a^k (hand derivation); 20,000 samples give a standard
    # error of about 1/sqrt(N) = 0.007 per lag
    rng = np.random.default_rng(3)
    e = rng.standard_normal(20000)
    r = np.empty_like(e)
    r[0] = e[0]
    for i in range(1, e.size):
        r[i] = 0.6 * r[i - 1] + e[i]
    w = whiteness(r, 1e-3)
    assert len(w.acf) == LAGS
    assert_allclose(w.acf[:3], [0.6, 0.36, 0.216], atol=0.03)
    assert_allclose(w.band, Z99 / math.sqrt(20000), rtol=1e-12)  # 2.58 / sqrt(N)
    assert not w.white and w.outside >= 5
    assert w.lag_time == 1e-3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_white_noise_gives_white(seed):
    # a correct model with white Gaussian noise: residuals white at the 1 % level
    t, u, p = log(1000.0, 2e3, seed=seed)
    w = fit_step(t, u, p).residuals
    assert w.white and w.p_value >= 0.01, w.verdict
    assert w.outside <= 2  # 99 % band: about 0.25 of 25 lags expected outside
    assert w.verdict.startswith("white")


def test_coloured_noise_is_not_white():
    # band-limited valve chatter (20-40 Hz, 5 kPa): correlated; the intervals are then
    # from batch means (uncertainty.py), which the verdict's note points to
    t, u, p = log(1000.0, "chatter")
    res = fit_step(t, u, p)
    w = res.residuals
    assert not w.white and w.p_value < 1e-4
    assert w.share_outside > 0.5
    assert res.stderr_method.startswith("batch means")
    assert w.verdict.startswith("correlated")


def test_validate_same_plant_and_other_plant():
    t, u, p = log(1000.0, 2e3)
    res = fit_step(t, u, p)
    # the same plant on another command: fit ~98 % (the noise of 2 kPa is ~1.7 % of the
    # output's spread; measured 98.3 %)
    same = validate(res, *second_log())
    assert same.fit_percent > 95
    assert_allclose(same.initial_level, Y0 + K_TRUE * 0.5, rtol=1e-3)  # at rest at 2.0 V
    # another plant (T_p 0.4 s, K_p 0.18 MPa/V, theta 0.05 s): clearly lower (measured 25 %)
    other = validate(res, *second_log(T=0.4, K=0.18e6, th=0.05))
    assert other.fit_percent < 60 and other.fit_percent < same.fit_percent - 30
    assert other.rms > 10 * same.rms


def test_validate_ignores_the_other_logs_output_level():
    # an offset of the other log's output counts against the fit (nothing is taken from it)
    t, u, p = log(1000.0, 2e3)
    res = fit_step(t, u, p)
    t2, u2, y2 = second_log()
    assert validate(res, t2, u2, y2 + 0.05e6).fit_percent < validate(res, t2, u2, y2).fit_percent


def test_cli_residuals_and_validate(tmp_path):
    from typer.testing import CliRunner

    from epid.cli.app import app

    f = _write(tmp_path / "fit.csv", *log(1000.0, 2e3))
    same = _write(tmp_path / "same.csv", *second_log())
    other = _write(tmp_path / "other.csv", *second_log(T=0.4, K=0.18e6, th=0.05))
    runner = CliRunner()
    res = runner.invoke(app, ["fit-step", str(f), "--validate", str(same), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["residuals"]["verdict"] == "white" and len(d["residuals"]["acf"]) == 25
    assert d["units"]["residuals.band"] == "1" and d["units"]["residuals.lag_time"] == "s"
    assert d["validation"]["file"] == str(same) and d["validation"]["fit_percent"] > 95
    assert d["units"]["validation.fit_percent"] == "%" and d["units"]["validation.rms"] == "Pa"
    res = runner.invoke(app, ["fit-step", str(f), "--validate", str(other)])
    assert res.exit_code == 0, res.output
    assert "residuals: white" in res.stdout
    assert f"validation on {other}" in res.stdout
    fits = [ln.split()[1] for ln in res.stdout.splitlines() if ln.startswith("fit ")]
    assert float(fits[-1]) < 60  # the other plant (the first "fit" row is the fit's own)
    # a validation log of other quantities is refused, naming both files
    raw = tmp_path / "raw.csv"
    rows = "".join(f"{i * 0.01:.2f},{20 * (i > 50)},{1 + (i > 55)}\n" for i in range(200))
    raw.write_text("t [s],u [%],u_p [V]\n" + rows)
    res = runner.invoke(app, ["fit-step", str(f), "--validate", str(raw)])
    assert res.exit_code == 1 and "--validate" in res.output, res.output


def test_shipped_step_log_says_correlated_plainly(data_dir):
    # data/step.csv: valve chatter, so correlated residuals; told as expected, no warning
    from typer.testing import CliRunner

    from epid.cli.app import app

    res = CliRunner().invoke(app, ["fit-step", str(data_dir / "step.csv")])
    assert res.exit_code == 0, res.output
    assert "residuals: correlated" in res.stdout
    assert "expected with valve chatter" in res.stdout
    assert "residual" not in "".join(ln for ln in res.output.splitlines() if "warning" in ln)


def test_long_residual_uses_its_middle():
    # more than MAX_N samples: the figures are of the middle MAX_N (speed), band of that N
    from epid.identify.step.residuals import MAX_N

    r = np.random.default_rng(5).standard_normal(MAX_N + 100_000)
    w = whiteness(r, 1e-3)
    assert w.n == MAX_N
    assert_allclose(w.band, Z99 / math.sqrt(MAX_N), rtol=1e-12)
    assert w.white


def test_validate_on_a_log_not_at_rest_warns(tmp_path):
    # the other log's output still settles before its first step (a start-up from 0.02 MPa
    # below its rest level, decaying with T_p): flagged, and counted against its fit
    from typer.testing import CliRunner

    from epid.cli.app import app

    t, u, y = second_log()
    y = y - 0.02e6 * np.exp(-t / T_TRUE)
    f = _write(tmp_path / "fit.csv", *log(1000.0, 2e3))
    other = _write(tmp_path / "other.csv", t, u, y)
    res = CliRunner().invoke(app, ["fit-step", str(f), "--validate", str(other), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    # detection.start_drift: the mean of the last quarter of the 0.5 s before the step
    # minus that of the first, of -0.02 MPa exp(-t/T_p) (hand integral): 12.4 kPa
    k, q, T = 0.5, 0.125, T_TRUE
    drift = 0.02e6 * T / q * ((1 - math.exp(-q / T)) - (math.exp(-(k - q) / T) - math.exp(-k / T)))
    assert_allclose(d["validation"]["start_drift"], drift, rtol=0.05)
    assert "did not start at rest" in res.stderr


def test_validate_refuses_a_fifo_before_reading(tmp_path):
    # epid.paths: a file an option names is a regular file; a FIFO would block the read
    import os

    from typer.testing import CliRunner

    from epid.cli.app import app

    f = _write(tmp_path / "fit.csv", *log(100.0, 2e3))
    fifo = tmp_path / "other.csv"
    os.mkfifo(fifo)
    res = CliRunner().invoke(app, ["fit-step", str(f), "--validate", str(fifo)])
    assert res.exit_code == 2 and "FIFO" in res.output, res.output


def test_validate_says_when_the_command_leaves_the_fitted_range(tmp_path):
    # log() steps 1.5 .. 3.0 V; second_log() stays inside (share 0); a staircase to 4 V
    # for 2 of its 8 s is outside a quarter of the time (hand count: 2000 of 8000 samples)
    from typer.testing import CliRunner

    from epid.cli.app import app

    res = fit_step(*log(1000.0, 2e3))
    inside = validate(res, *second_log())
    assert inside.outside_share == 0.0
    assert_allclose(inside.command_range, (1.5, 3.0), atol=1e-12)
    t = np.arange(0, 8, 1e-3)
    u = staircase(t, (2.0, 3.0, 4.0, 2.5), 2.0)
    y = closed_form(t, u, y0=Y0 + K_TRUE * 0.5)
    out = validate(res, t, u, y)
    assert_allclose(out.outside_share, 2000 / 8000, atol=1e-3)
    f = _write(tmp_path / "fit.csv", *log(1000.0, 2e3))
    other = _write(tmp_path / "other.csv", t, u, y)
    cli = CliRunner().invoke(app, ["fit-step", str(f), "--validate", str(other), "--json"])
    assert cli.exit_code == 0, cli.output
    assert "25 % of its samples have the command outside 1.5 .. 3 V" in cli.stderr
    assert json.loads(cli.stdout)["units"]["validation.command_range"] == "V"
