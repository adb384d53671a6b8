"""Real public logs (tests/data/real, README there): epid's value beside the published one.

Each expected number is the one the log's authors published (the README gives the source
and why the tolerance is what it is).
"""

from __future__ import annotations

import json
from pathlib import Path

from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app

REAL = Path(__file__).resolve().parent / "data" / "real"
runner = CliRunner()


def _json(*args: str) -> dict:
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_tclab_heater_against_apmonitor():
    """APMonitor's fit of this log (main.py beside data.csv): K = 0.255487983 degF per PWM
    unit, tau = 231.4510971 s, no dead time, the initial level pinned at the first sample
    (73.09766 degF). Theirs minimises the l1 norm, epid the squares: 1 %."""
    d = _json(
        "fit-step", str(REAL / "tclab_heater_steps.csv"), "--input-col", "voltage",
        "--output-col", "temperature", "--output-unit", "raw", "--y0", "73.09766",
        "--no-dead-time",
    )  # fmt: skip
    assert_allclose(d["K_p"], 0.255487983, rtol=0.01)
    assert_allclose(d["T_p"], 231.4510971, rtol=0.01)
    assert d["initial_level"] == 73.09766 and d["fit_percent"] > 90.0
    # the published value lies inside epid's own interval
    assert d["ci95"]["T_p"][0] < 231.4510971 < d["ci95"]["T_p"][1]
    assert d["ci95"]["K_p"][0] < 0.255487983 < d["ci95"]["K_p"][1]


def test_nist_norris_calibration_against_the_certified_line():
    """NIST StRD Norris (certified): y = B0 + B1 x with B0 = -0.262323073774029,
    B1 = 1.00211681802045, R^2 = 0.999993745883712. epid regresses the reading (the
    voltage role) on the reference (the pressure role) and inverts the line:
    gain = 1/B1, offset = -B0/B1."""
    B0, B1 = -0.262323073774029, 1.00211681802045
    d = _json(
        "calibrate", str(REAL / "nist_norris_ozone_calibration.txt"), "--pressure-col", "x",
        "--voltage-col", "y", "--pressure-unit", "Pa",
    )  # fmt: skip
    assert_allclose(d["gain"], 1.0 / B1, rtol=1e-9)
    assert_allclose(d["offset"], -B0 / B1, rtol=1e-9)
    assert_allclose(d["r2"], 0.999993745883712, rtol=1e-12)
    assert d["n_points"] == 36 and d["n_clipped"] == 0
