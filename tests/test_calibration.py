"""Tests of epid.identify.calibration (the transducer line, Eq. 9) and ``epid calibrate``."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError, EpidWarning
from epid.identify.calibration import fit_calibration
from epid.projectfile import load_project
from tests.realdata import REALDATA

runner = CliRunner()
DATA = Path(__file__).resolve().parent.parent / "data"

# Eq. 9 of the paper: p [MPa] = 0.248 u_p [V] - 0.273
GAIN, OFFSET = 0.248e6, -0.273e6
P_LEVELS = np.r_[np.arange(0, 0.55e6, 0.05e6), np.arange(0.45e6, -1, -0.05e6)]


def volts(p: np.ndarray) -> np.ndarray:
    """The transducer voltage of Eq. 9 inverted: u_p = (p - offset) / gain."""
    return (p - OFFSET) / GAIN


def test_exact_line_is_recovered():
    # truth: Eq. 9; noise-free points lie on the line, so residuals, errors are zero
    cal = fit_calibration(volts(P_LEVELS), P_LEVELS)
    assert_allclose(cal.gain, GAIN, rtol=1e-12)
    assert_allclose(cal.offset, OFFSET, rtol=1e-12)
    assert_allclose(cal.r2, 1.0, rtol=0, atol=1e-12)
    assert_allclose(cal.residuals, 0.0, atol=1e-6)
    assert cal.max_error_fs_percent < 1e-9
    assert cal.full_scale == 0.5e6
    assert cal.n_points == P_LEVELS.size and cal.n_clipped == 0
    assert_allclose(cal.pressure(2.0), 2.0 * GAIN + OFFSET, rtol=1e-12)


def test_noisy_line_within_interval_and_stderr_by_delta_method():
    from scipy import stats

    rng = np.random.default_rng(7)
    u = volts(P_LEVELS) + rng.normal(0.0, 2e-3, P_LEVELS.size)  # 2 mV transducer noise
    cal = fit_calibration(u, P_LEVELS)
    assert_allclose(cal.gain, GAIN, rtol=5e-3)
    assert_allclose(cal.offset, OFFSET, rtol=5e-3)
    # classical calibration: u = a p + b by OLS (linregress), gain = 1/a, se = se(a) / a^2
    lr = stats.linregress(P_LEVELS, u)
    assert_allclose(cal.gain, 1.0 / lr.slope, rtol=1e-12)
    assert_allclose(cal.offset, -lr.intercept / lr.slope, rtol=1e-12)
    assert_allclose(cal.stderr_gain, lr.stderr / lr.slope**2, rtol=1e-9)
    # the interval is gain +- t(0.975, n-2) se
    tq = stats.t.ppf(0.975, P_LEVELS.size - 2)
    assert_allclose(np.diff(cal.ci_gain)[0], 2 * tq * cal.stderr_gain, rtol=1e-12)
    assert_allclose(cal.r2, lr.rvalue**2, rtol=1e-12)


def test_interval_coverage_is_95_percent():
    # 400 noisy calibrations: the 95 % intervals must hold the truth ~95 % of the time
    # (binomial: 380 +- 4.4 standard deviations; the bounds are +- 3 sigma)
    rng = np.random.default_rng(11)
    hits_g = hits_o = 0
    for _ in range(400):
        u = volts(P_LEVELS) + rng.normal(0.0, 2e-3, P_LEVELS.size)
        cal = fit_calibration(u, P_LEVELS)
        hits_g += cal.ci_gain[0] < GAIN < cal.ci_gain[1]
        hits_o += cal.ci_offset[0] < OFFSET < cal.ci_offset[1]
    assert 367 <= hits_g <= 393
    assert 367 <= hits_o <= 393


def test_max_error_in_percent_of_full_scale():
    # hand derivation: three points on the line and one 5 kPa high, three points at a 0.4 MPa
    # span; the fitted line and its residuals by numpy's polyfit of u on p (inverted)
    p = np.array([0.0, 0.1e6, 0.2e6, 0.4e6])
    u = volts(p - np.array([0.0, 0.0, 5e3, 0.0]))  # the 0.2 MPa point reads 5 kPa low
    cal = fit_calibration(u, p)
    a, b = np.polyfit(p, u, 1)
    res = p - (u - b) / a
    assert_allclose(cal.residuals, res, rtol=1e-9, atol=1e-9)
    assert_allclose(cal.max_error_fs_percent, 100 * np.abs(res).max() / 0.4e6, rtol=1e-9)
    assert_allclose(cal.rms_error, np.sqrt(np.mean(res**2)), rtol=1e-9)


def test_to_dict_and_units():
    cal = fit_calibration(volts(P_LEVELS), P_LEVELS)
    d, units = cal.to_dict(), cal.units()
    for key in ("gain", "offset", "r2", "max_error_fs_percent"):
        assert key in d
    assert units["gain"] == "Pa/V" and units["offset"] == "Pa"
    # every numeric key has a unit; a list of objects (outliers) per object key; the
    # verdict (plausible, problems) is not a number
    flat = [k for k, v in d.items() if isinstance(v, float | int) and not isinstance(v, bool)]
    flat += [f"{k}.{s}" for k, v in d.items() if isinstance(v, dict) for s in v]
    flat += ["outliers.row", "outliers.u_p", "outliers.p_ref", "outliers.deviation_fs_percent"]
    assert set(flat) == set(units)
    assert d["outliers"] == [] and d["plausible"] is True and d["problems"] == []


@pytest.mark.parametrize(
    "u, p, message",
    [
        ([1.1, 1.5], [0.0, 0.1e6], "2 calibration point(s); at least 3 are needed"),
        ([1.1, 1.2, 1.15], [0.2e6] * 3, "every point has the same reference pressure"),
        ([2.0, 2.0, 2.0], [0.0, 0.1e6, 0.2e6], "the transducer voltage is 2 V at every"),
        ([1.1, np.nan, 1.9], [0.0, 0.1e6, 0.2e6], "1 point(s) are not finite"),
        ([1.1, 1.5, 1.9], [0.0, 0.1e6], "3 voltages but 2 reference pressures"),
    ],
)
def test_bad_input_messages(u, p, message):
    with pytest.raises(DataError) as exc:
        fit_calibration(np.array(u), np.array(p), name="cal.csv")
    assert message in str(exc.value)
    assert str(exc.value).startswith("cal.csv: ")


def test_few_points_says_what_to_record():
    with pytest.raises(DataError, match="Record the transducer voltage at 3 or more"):
        fit_calibration(np.array([1.0]), np.array([0.0]))


def test_saturated_transducer_warns_and_drops_flat_points():
    # truth: Eq. 9 below 2.9 V; the transducer clips at 2.9 V (0.4462 MPa), so the 0.45 and
    # 0.5 MPa points (and the 0.45 on the way down) read 2.9 V
    u = np.minimum(volts(P_LEVELS), 2.9)
    with pytest.warns(EpidWarning, match=r"flat at 2\.9 V for 3 points.*saturated"):
        cal = fit_calibration(u, P_LEVELS)
    assert cal.n_clipped == 3 and cal.n_points == P_LEVELS.size - 3
    assert_allclose(cal.gain, GAIN, rtol=1e-12)
    assert_allclose(cal.offset, OFFSET, rtol=1e-12)


def test_saturated_transducer_leaving_too_little_is_an_error():
    # clipped at the 0.2 MPa voltage: 0.2, 0.3, 0.4 MPa read alike, two points remain
    p = np.array([0.0, 0.1e6, 0.2e6, 0.3e6, 0.4e6])
    u = np.minimum(volts(p), volts(0.2e6) + 1e-6)
    with pytest.raises(DataError, match="remain below the saturated voltage"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EpidWarning)
            fit_calibration(u, p)


def test_almost_all_points_clipped_is_an_error():
    # one point below the clip voltage, four on it: nothing left to fit
    p = np.array([0.0, 0.1e6, 0.2e6, 0.3e6, 0.4e6])
    u = np.minimum(volts(p), volts(0.1e6) - 1e-3)
    with pytest.raises(DataError, match="only 1 point"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EpidWarning)
            fit_calibration(u, p)


def test_repeated_top_level_is_not_saturation():
    # three readings at the same 0.5 MPa are not a clipped transducer
    p = np.r_[P_LEVELS, 0.5e6, 0.5e6]
    with warnings.catch_warnings():
        warnings.simplefilter("error", EpidWarning)
        cal = fit_calibration(volts(p), p)
    assert cal.n_clipped == 0


def test_swapped_sign_warns():
    with pytest.warns(EpidWarning, match="falls as the pressure rises.*columns swapped"):
        fit_calibration(-volts(P_LEVELS), P_LEVELS)


# ------------------------------------------------------------------------------- CLI


def test_cli_recovers_eq9_from_the_shipped_calibration():
    # data/calibration.csv: the simulator's Eq. 9 transducer (0.248 MPa/V, -0.273 MPa),
    # 1 mV noise and 12-bit steps averaged over 100 readings per level (data/README.md)
    r = runner.invoke(app, ["calibrate", str(DATA / "calibration.csv"), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert round(d["gain"] * 1e-6, 3) == 0.248  # the paper's digits
    assert round(d["offset"] * 1e-6, 3) == -0.273
    assert_allclose(d["gain"], GAIN, rtol=1e-3)
    assert_allclose(d["offset"], OFFSET, rtol=1e-3)
    assert d["ci95"]["gain"][0] < GAIN < d["ci95"]["gain"][1]
    assert d["r2"] > 0.99999 and d["max_error_fs_percent"] < 0.1
    assert d["units"]["gain"] == "Pa/V" and d["units"]["offset"] == "Pa"
    assert d["n_points"] == 21
    r = runner.invoke(app, ["calibrate", str(DATA / "calibration.csv")])
    assert r.exit_code == 0
    assert "p [MPa] = 0.248 u_p [V] - 0.273" in r.output
    assert "MPa/V" in r.output


def test_cli_save_and_plot(tmp_path):
    proj = tmp_path / "rig.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    png = tmp_path / "cal.png"
    args = ["calibrate", str(DATA / "calibration.csv"), "--project", str(proj)]
    r = runner.invoke(app, [*args, "--save", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert png.stat().st_size > 1000 and f"saved [transducer] gain, offset to {proj}" in r.output
    p = load_project(proj)
    assert_allclose([p.transducer.gain, p.transducer.offset], [GAIN, OFFSET], rtol=1e-3)
    assert p.source("transducer", "gain").startswith("epid calibrate ")
    r = runner.invoke(app, [*args, "--plot", str(png)])
    assert r.exit_code == 2 and "--force" in r.output


def test_cli_dialects_and_units(tmp_path):
    # semicolons, decimal commas and bar in the header: 1 bar = 1e5 Pa
    f = tmp_path / "cal_bar.csv"
    lines = ["u_p [V];p_ref [bar]"] + [
        f"{u:.6f};{p / 1e5:.3f}".replace(".", ",")
        for u, p in zip(volts(P_LEVELS), P_LEVELS, strict=True)
    ]
    f.write_text("\n".join(lines) + "\n")
    r = runner.invoke(app, ["calibrate", str(f), "--json"])
    assert r.exit_code == 0, r.output
    assert_allclose(json.loads(r.stdout)["gain"], GAIN, rtol=1e-5)
    # no units in the header: --pressure-unit kPa, columns by name
    g = tmp_path / "cal_kpa.csv"
    g.write_text(
        "reading,volts,pressure\n"
        + "".join(
            f"{i},{u:.6f},{p / 1e3:.2f}\n"
            for i, (u, p) in enumerate(zip(volts(P_LEVELS), P_LEVELS, strict=True))
        )
    )
    args = ["calibrate", str(g), "--voltage-col", "volts", "--pressure-col", "pressure"]
    r = runner.invoke(app, [*args, "--pressure-unit", "kPa", "--json"])
    assert r.exit_code == 0, r.output
    assert_allclose(json.loads(r.stdout)["offset"], OFFSET, rtol=1e-5)
    r = runner.invoke(app, [*args, "--pressure-unit", "V"])
    assert r.exit_code == 2 and "must be in a pressure unit" in r.output


def test_cli_bad_calibrations(tmp_path):
    f = tmp_path / "two.csv"
    f.write_text("p_ref [MPa],u_p [V]\n0.0,1.1\n0.1,1.5\n")
    r = runner.invoke(app, ["calibrate", str(f)])
    assert r.exit_code == 1
    assert "2 calibration point(s); at least 3 are needed" in r.output
    assert "Traceback" not in r.output
    g = tmp_path / "one_level.csv"
    g.write_text("p_ref [MPa],u_p [V]\n0.2,1.90\n0.2,1.91\n0.2,1.89\n")
    r = runner.invoke(app, ["calibrate", str(g)])
    assert r.exit_code == 1 and "every point has the same reference pressure" in r.output
    h = tmp_path / "clipped.csv"
    u = np.minimum(volts(P_LEVELS), 2.9)
    h.write_text(
        "p_ref [MPa],u_p [V]\n"
        + "".join(f"{p / 1e6},{v}\n" for p, v in zip(P_LEVELS, u, strict=True))
    )
    r = runner.invoke(app, ["calibrate", str(h)])
    assert r.exit_code == 0
    assert "epid: warning:" in r.output and "saturated" in r.output
    k = tmp_path / "nocol.csv"
    k.write_text("a,b\n1,2\n3,4\n5,6\n")
    r = runner.invoke(app, ["calibrate", str(k)])
    assert r.exit_code == 1 and "columns found: a, b" in r.output


def test_narrow_band_warns():
    # 0.40 .. 0.42 MPa only: the zero of the line is extrapolated
    p = np.array([0.40e6, 0.41e6, 0.42e6])
    with pytest.warns(EpidWarning, match="span only 0.02 MPa.*whole working range"):
        fit_calibration(volts(p), p)


def test_cli_real_lab_file_without_header():
    # /work/shared/realdata: a Delft piston log, tab separated, no header, CRLF; column 2 is
    # the transducer voltage and column 5 the lab's own pressure in bar from it (2 bar/V,
    # printed to 3 decimals; see its README): the line is 0.2 MPa/V through zero
    f = REALDATA / "delft_piston_friction_4bar.tsv"
    args = ["calibrate", str(f), "--voltage-col", "2", "--pressure-col", "5"]
    r = runner.invoke(app, [*args, "--pressure-unit", "bar", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert_allclose(d["gain"], 0.2e6, rtol=1e-3)
    assert abs(d["offset"]) < 1e3  # Pa
    assert "span only" in r.stderr  # 3.9-4.1 bar: a narrow band, warned about
    r = runner.invoke(app, ["calibrate", str(f)])
    assert r.exit_code == 1 and "no header row" in r.output and "--col u_p=" in r.output


# ------------------------------------------------------------------ property tests

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from epid.errors import EpidError  # noqa: E402

_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e3, 1e3),
    st.sampled_from([0.0, 1.1, 2.9, 5.0, -1.0]),
)


@settings(max_examples=120, deadline=None)
@given(pairs=st.lists(st.tuples(_floats, _floats), max_size=30))
def test_property_random_points_raise_only_epid_errors(pairs):
    # any numbers: a result with finite numbers, or a DataError / FitError; nothing else
    u = np.array([a for a, _ in pairs], dtype=float)
    p = np.array([b for _, b in pairs], dtype=float) * 1e6
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            cal = fit_calibration(u, p)
        except EpidError:
            return
    assert np.isfinite([cal.gain, cal.offset, cal.r2, cal.max_error_fs_percent]).all()


_cell = st.one_of(
    st.floats(-10, 10).map(lambda x: f"{x:.4f}"),
    st.sampled_from(["", "nan", "abc", "1,5", "-", "1e400", "0.2", "0.2"]),
)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    header=st.sampled_from(["p_ref [MPa],u_p [V]", "u_p,p", "p [bar],up [V]", "a,b", ""]),
    rows=st.lists(st.lists(_cell, min_size=1, max_size=3), max_size=25),
)
def test_property_cli_random_csv_exits_cleanly(tmp_path, header, rows):
    f = tmp_path / "cal.csv"
    text = (header + "\n" if header else "") + "".join(",".join(r) + "\n" for r in rows)
    f.write_text(text)
    (tmp_path / "none.toml").write_text("")  # an empty project: the paper's values
    r = runner.invoke(app, ["calibrate", str(f), "--project", str(tmp_path / "none.toml")])
    assert r.exit_code in (0, 1, 2), r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)


# ------------------------------------------------------------------- plausibility (issue 14)


def _swapped(tmp_path: Path) -> Path:
    """The shipped calibration with its two headers exchanged: the voltages under
    ``p_ref [MPa]`` and the pressures under ``u_p [V]``."""
    lines = (DATA / "calibration.csv").read_text().splitlines()
    path = tmp_path / "swapped.csv"
    path.write_text("\n".join(["u_p [V],p_ref [MPa]", *lines[1:]]) + "\n")
    return path


def test_swapped_columns_warn_with_the_options_that_fix_them(tmp_path: Path):
    # issue 14: swapped columns saved p = 4.03 u + 1.10 MPa without a word (and fit-step
    # then reported a K_p 16 times too high); now the line's 1.10 MPa at 0 V and the
    # 3.1 MPa references (6 x the 0.52 MPa supply) each warn, naming the options
    log = _swapped(tmp_path)
    r = runner.invoke(app, ["calibrate", str(log), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert_allclose([d["gain"], d["offset"]], [4.03e6, 1.10e6], rtol=0.01)
    assert "reads 1.101 MPa at 0 V" in r.stderr and "over twice the supply" in r.stderr
    fix = '--voltage-col "p_ref [MPa]" --pressure-col "u_p [V]" --unit u_p=V --pressure-unit MPa'
    assert f"columns swapped? try {fix}" in r.stderr
    # the suggestion, pasted, gives Eq. 9 back (0.248 MPa/V, -0.273 MPa) without a warning
    args = ["calibrate", str(log), "--json", "--voltage-col", "p_ref [MPa]", "--pressure-col",
            "u_p [V]", "--unit", "u_p=V", "--pressure-unit", "MPa"]  # fmt: skip
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert_allclose([d["gain"], d["offset"]], [0.248e6, -0.273e6], rtol=0.01)
    assert "warning" not in r.stderr


@pytest.mark.parametrize(
    "gain,offset,p_top,p_s,expect",
    [
        (0.248e6, -0.273e6, 0.5e6, 0.52e6, []),  # the paper's transducer: plausible
        (-0.248e6, 0.9e6, 0.5e6, 0.52e6, ["falls as the pressure rises", "at 0 V"]),
        (4.03e6, 1.10e6, 3.1e6, 0.52e6, ["at 0 V", "over twice the supply"]),
        (0.248e6, 0.005e6, 0.5e6, 0.52e6, []),  # 5 kPa at 0 V: within 10 kPa
        (0.1e6, -0.1e6, 1.2e6, 0.52e6, ["over twice the supply"]),  # 2 x 0.52 + 0.1 MPa
    ],
)
def test_implausible_lines(gain, offset, p_top, p_s, expect):
    from epid.identify.calibration import implausible

    reasons = implausible(gain, offset, np.array([0.0, p_top]), p_s)
    assert len(reasons) == len(expect)
    for r, e in zip(reasons, expect, strict=True):
        assert e in r


def test_a_pressure_unit_that_contradicts_the_header_warns(tmp_path):
    # issue 21, point 4d: --pressure-unit bar on a p_ref [MPa] header was taken silently
    # (a gain 10 times too small). The option is used (it is the later word: a header may
    # be wrong) and a warning names both units; the same unit as the header says nothing.
    import json

    from typer.testing import CliRunner

    from epid.cli.app import app

    p = np.linspace(0.1, 0.6, 12)  # MPa; the line of Eq. 9: u = (p + 0.273) / 0.248
    f = tmp_path / "cal.csv"
    f.write_text("p_ref [MPa],u_p [V]\n" + "".join(
        f"{a:.4f},{(a + 0.273) / 0.248:.6f}\n" for a in p))  # fmt: skip
    runner = CliRunner()
    r = runner.invoke(app, ["calibrate", str(f), "--pressure-unit", "bar", "--json"])
    assert r.exit_code == 0, r.output
    assert "says MPa in its header, but bar was given" in r.stderr
    assert "if the header is right, drop that unit" in r.stderr
    assert abs(json.loads(r.stdout)["gain"] - 0.0248e6) < 5  # read in bar: 0.1 x 0.248 MPa/V
    for args in ([], ["--pressure-unit", "MPa"]):
        r = runner.invoke(app, ["calibrate", str(f), *args, "--json"])
        assert r.exit_code == 0 and "header" not in r.stderr, r.stderr
        assert abs(json.loads(r.stdout)["gain"] - 0.248e6) < 50


# ------------------------------------------------- outliers and plausibility (issue 23)

# the shipped calibration's line, fitted today by least squares on all 21 points
SHIPPED_GAIN, SHIPPED_OFFSET = 248024.78575670806, -273036.0238085026


def _shipped() -> tuple[np.ndarray, np.ndarray]:
    d = np.loadtxt(DATA / "calibration.csv", delimiter=",", skiprows=1)
    return d[:, 1], d[:, 0] * 1e6  # u_p [V], p_ref [Pa]


def test_clean_shipped_calibration_is_unchanged_and_plausible():
    # the numbers before the robust check (least squares on every point), to rounding
    u, p = _shipped()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cal = fit_calibration(u, p)
    assert_allclose([cal.gain, cal.offset], [SHIPPED_GAIN, SHIPPED_OFFSET], rtol=1e-12)
    assert cal.outliers == () and cal.problems == () and cal.plausible
    assert cal.n_points == 21


@pytest.mark.parametrize("row", range(21))
def test_a_0V_dropout_at_any_row_is_named_and_left_out(row):
    """Issue 23: one 0 V dropout at 0.5 MPa (row 11) gave gain +72 %, R^2 0.25 and a
    deviation of 215 % without a word. The threshold (5 % of the span) was chosen on these
    21 cases; it is validated on the noisy, Norris and 10 %-off cases below."""
    u, p = _shipped()
    u[row] = 0.0
    with pytest.warns(EpidWarning, match=rf"left out of the fit: data row {row + 1} \(u_p = 0 V"):
        cal = fit_calibration(u, p, name="cal.csv")
    # the other 20 points are the clean line to its standard error (0.02 %)
    assert_allclose(cal.gain, SHIPPED_GAIN, rtol=5e-4)
    assert_allclose(cal.offset, SHIPPED_OFFSET, rtol=5e-4)
    assert [o.row for o in cal.outliers] == [row + 1] and cal.n_points == 20
    assert cal.outliers[0].u_p == 0.0 and cal.outliers[0].p_ref == p[row]
    assert not cal.plausible and f"data row {row + 1}" in cal.problems[0]
    assert cal.r2 > 0.9999


def test_noisy_calibrations_are_not_flagged():
    # validation: 200 calibrations of Eq. 9 with 2 mV (0.5 kPa) noise: none has an outlier
    # or a problem (a false alarm would need a 50 sigma point)
    rng = np.random.default_rng(23)
    for _ in range(200):
        cal = fit_calibration(volts(P_LEVELS) + rng.normal(0.0, 2e-3, P_LEVELS.size), P_LEVELS)
        assert cal.plausible and cal.outliers == ()


def test_nist_norris_calibration_is_not_flagged():
    # validation: the certified NIST Norris line (36 points, tests/test_real_logs.py) has no
    # point 5 % of its span off, so it is fitted on every point, plausible
    f = Path(__file__).resolve().parent / "data" / "real" / "nist_norris_ozone_calibration.txt"
    args = ["calibrate", str(f), "--pressure-col", "x", "--voltage-col", "y"]
    r = runner.invoke(app, [*args, "--pressure-unit", "Pa", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["n_points"] == 36 and d["outliers"] == [] and d["plausible"] is True


@pytest.mark.parametrize("k", range(0, 21, 2))
def test_a_point_10_percent_off_is_flagged_at_any_level(k):
    # validation: Eq. 9 exact but point k reads 10 % of the span (50 kPa) high
    u = volts(P_LEVELS)
    u[k] += 0.05e6 / GAIN
    with pytest.warns(EpidWarning, match=f"data row {k + 1} "):
        cal = fit_calibration(u, P_LEVELS)
    assert_allclose(cal.gain, GAIN, rtol=1e-9)
    assert_allclose(cal.outliers[0].deviation_fs_percent, 10.0, rtol=1e-6)


def test_scatter_everywhere_is_implausible_not_outliers():
    # noise of 0.1 V (25 kPa, 5 % of the span) on every point: no single bad point to drop
    # (at most a quarter), but R^2 and the deviation are beyond their thresholds
    rng = np.random.default_rng(5)
    u = volts(P_LEVELS) + rng.normal(0.0, 0.1, P_LEVELS.size)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        cal = fit_calibration(u, P_LEVELS, name="cal.csv")
    assert not cal.plausible
    assert any("scatter about the line" in str(x.message) for x in w)
    assert cal.max_error_fs_percent > 5.0 or cal.r2 < 0.99


def test_cli_dropout_refuses_save_without_force(tmp_path):
    # issue 23: the dropout used to be saved (gain 0.426 MPa/V); now --save refuses it in
    # one line naming the row and --force, and --force saves the line without the dropout
    lines = (DATA / "calibration.csv").read_text().splitlines()
    lines[11] = "0.5000,0.000000"  # data row 11: 0.5 MPa, a 0 V dropout
    log = tmp_path / "dropout.csv"
    log.write_text("\n".join(lines) + "\n")
    proj = tmp_path / "rig.toml"
    proj.write_text("")
    args = ["calibrate", str(log), "--project", str(proj), "--save"]
    r = runner.invoke(app, args)
    assert r.exit_code == 1, r.output
    err = [x for x in r.output.splitlines() if x.startswith("epid: error:")]
    assert len(err) == 1 and "not saved, the calibration is implausible" in err[0]
    assert "data row 11 (u_p = 0 V at p_ref = 0.5 MPa" in err[0] and "--force" in err[0]
    assert proj.read_text() == ""
    r = runner.invoke(app, [*args, "--force"])
    assert r.exit_code == 0, r.output
    assert "outlier, row 11 (left out)" in r.output and "implausible" in r.output
    assert_allclose(load_project(proj).transducer.gain, SHIPPED_GAIN, rtol=5e-4)
    # JSON names the outlier in SI
    r = runner.invoke(app, ["calibrate", str(log), "--json"])
    d = json.loads(r.stdout)
    assert d["outliers"][0]["row"] == 11 and d["outliers"][0]["p_ref"] == 0.5e6
    assert d["plausible"] is False and d["units"]["outliers.p_ref"] == "Pa"


def test_a_long_calibration_log_takes_a_sample_of_pairs():
    # 20000 points (2e8 pairs): the robust line's median is over 50000 random pairs, so the
    # memory stays small; the dropout is still found (truth: Eq. 9, 2 mV noise)
    rng = np.random.default_rng(2)
    p = np.linspace(0.0, 0.5e6, 20000)
    u = volts(p) + rng.normal(0.0, 2e-3, p.size)
    u[1234] = 0.0
    with pytest.warns(EpidWarning, match="data row 1235 "):
        cal = fit_calibration(u, p)
    assert [o.row for o in cal.outliers] == [1235]
    assert_allclose(cal.gain, GAIN, rtol=1e-3)
