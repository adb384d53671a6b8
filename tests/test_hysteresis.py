"""Tests of epid.identify.hysteresis (the valve's static curve, Figure 2a) and the CLI."""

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
from epid.identify.hysteresis import fit_hysteresis, split_sweep
from epid.logs import read_log
from epid.params import Transducer, Valve
from epid.projectfile import load_project
from epid.valve import Curve

runner = CliRunner()
DATA = Path(__file__).resolve().parent.parent / "data"

# truth: the simulator's default valve (epid/params.py [valve]): u_dz 0.95 V, 0.22 MPa/V,
# p_sat 0.50 MPa, loop width 0.2 V, corners 0.15 / 0.05 V
TRUTH = Curve.from_valve(Valve())
KEYS = ("u_dz", "slope", "p_sat", "width", "knee_lo", "knee_hi")


def sweep_command(top: float = 5.0, step: float = 0.01) -> np.ndarray:
    """0 -> top -> 0 V in ``step`` increments (the paper's sweep)."""
    n = round(top / step)
    return np.r_[np.arange(n + 1), np.arange(n - 1, -1, -1)] * step


def sweep(curve: Curve = TRUTH, noise: float = 0.0, seed: int = 0, **kw) -> tuple:
    u = sweep_command(**kw)
    p = curve.static(u)
    if noise:
        rng = np.random.default_rng(seed)
        p = p + rng.normal(0.0, noise, u.size)
        p = np.round(p / 1.2e3) * 1.2e3  # 12-bit ADC on the transducer: ~1.2 kPa a count
    return u, p


def test_noise_free_sweep_recovers_the_curve_exactly():
    u, p = sweep()
    h = fit_hysteresis(u, p)
    for k in KEYS:
        assert_allclose(getattr(h.model, k), getattr(TRUTH, k), rtol=1e-6, err_msg=k)
    assert h.fit_percent > 99.999
    # each branch: the rising curve itself; the falling one moved left by the width
    lo, hi = TRUTH.linear_range  # 1.1 V, 3.1727 V (the paper reads 1.1-3.2 V)
    assert_allclose([h.rising.u_lo, h.rising.u_hi], [lo, hi], rtol=1e-6)
    assert_allclose([h.falling.u_lo, h.falling.u_hi], [lo - 0.2, hi - 0.2], rtol=1e-6)
    assert_allclose(h.rising.K_p, 0.22e6, rtol=1e-6)
    assert_allclose(h.falling.K_p, 0.22e6, rtol=1e-6)
    assert_allclose(h.rising.u_dz, 0.95, rtol=1e-6)
    assert_allclose(h.falling.u_dz, 0.75, rtol=1e-6)
    assert_allclose(h.rising.u_knee, 0.95 + 0.5 / 0.22, rtol=1e-6)
    assert_allclose(h.falling.p_sat, 0.5e6, rtol=1e-6)
    # loop: horizontal gap = width; largest vertical gap = slope * width = 44 kPa
    assert_allclose(h.width_u, 0.2, rtol=1e-6)
    assert_allclose(h.gap_p, 0.22e6 * 0.2, rtol=1e-6)


@pytest.mark.parametrize("noise", [1e3, 3e3])
def test_noisy_sweep_within_3_percent(noise):
    # 1 and 3 kPa white noise plus ADC quantisation; the bar: 3 % of the truth
    u, p = sweep(noise=noise, seed=3)
    h = fit_hysteresis(u, p)
    for k in ("u_dz", "slope", "p_sat", "width"):
        assert_allclose(getattr(h.model, k), getattr(TRUTH, k), rtol=0.03, err_msg=k)
    lo, hi = TRUTH.linear_range
    assert_allclose([h.rising.u_lo, h.rising.u_hi], [lo, hi], rtol=0.03)
    assert_allclose(h.model.linear_range, [lo, hi], rtol=0.03)
    assert_allclose(h.width_u, 0.2, rtol=0.03)
    assert_allclose(h.gap_p, 44e3, rtol=0.03)
    # corners: smaller, so within their own standard error x 4
    for k in ("knee_lo", "knee_hi"):
        assert abs(getattr(h.model, k) - getattr(TRUTH, k)) < 4 * h.model_stderr[k] + 1e-3
    assert h.fit_percent > 95


def test_other_valve_and_sharp_corners():
    # a different valve: sharp corners, wider loop, lower saturation
    truth = Curve(u_dz=1.3, slope=0.3e6, p_sat=0.4e6, width=0.35, knee_lo=0.0, knee_hi=0.0)
    u, p = sweep(truth, noise=1e3, seed=5)
    h = fit_hysteresis(u, p)
    for k in ("u_dz", "slope", "p_sat", "width"):
        assert_allclose(getattr(h.model, k), getattr(truth, k), rtol=0.03, err_msg=k)
    assert h.model.knee_lo < 0.05 and h.model.knee_hi < 0.05


def test_a_sweep_that_starts_at_rest_and_dwells_at_the_top():
    # leading zeros and a dwell at 5 V belong to neither branch but are in the loop fit
    u0, _ = sweep()
    u = np.r_[np.zeros(20), u0[:501], np.full(30, 5.0), u0[501:]]
    p = TRUTH.static(u)
    h = fit_hysteresis(u, p)
    assert_allclose(h.model.width, 0.2, rtol=1e-6)
    assert h.rising.n_points == 20 + 501 and h.falling.n_points == 1 + 500
    assert h.i_top == 20 + 500


def test_to_dict_keys_and_units():
    u, p = sweep()
    h = fit_hysteresis(u, p)
    d, units = h.to_dict(), h.units()
    for key in ("K_p", "u_lo", "u_hi", "p_sat", "width_u", "gap_p", "fit_percent"):
        assert key in d and key in units
        assert key in d["falling"] or key in ("width_u", "gap_p")
    assert set(d["model"]) >= set(KEYS)
    assert units["K_p"] == "Pa/V" and units["gap_p"] == "Pa" and units["width_u"] == "V"

    def flat(obj, prefix=""):
        for k, v in obj.items():
            if isinstance(v, dict):
                yield from flat(v, f"{prefix}{k}.")
            else:
                yield prefix + k

    assert set(flat(d)) == set(units)
    vals = h.valve_values()
    assert set(vals) == set(KEYS) | {"u_lo", "u_hi"}
    assert_allclose(vals["u_lo"], 1.1, rtol=1e-6)


# ------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "u, message",
    [
        (np.arange(0, 5.001, 0.01), "does not go up and come back"),  # up only
        (np.arange(5, -0.001, -0.01), "does not go up and come back"),  # down only
        (np.full(100, 2.0), "the command is constant (2 V)"),
        (
            np.r_[np.arange(0, 3, 0.01), np.arange(3, 1, -0.01), np.arange(1, 5, 0.01), 4.9, 4.8]
            * 1.0,
            "does not go up and come back",
        ),
        (  # up to 3 V (sample 300), down to 1 V, up to 5 V and back: two loops
            np.r_[np.arange(0, 3, 0.01), np.arange(3, 1, -0.01), np.arange(1, 5, 0.01)].tolist()
            + np.arange(4.99, -0.001, -0.01).tolist(),
            "the command reverses at sample 300 (3 V), before its maximum",
        ),
        (  # 0 -> 5 -> 1 -> 3 V: turns up again at 1 V (sample 900)
            np.r_[np.arange(501), np.arange(499, 99, -1), np.arange(101, 300)] * 0.01,
            "reverses at sample 900 (1 V), after its maximum",
        ),
    ],
)
def test_not_one_sweep(u, message):
    u = np.asarray(u, dtype=float)
    with pytest.raises(DataError) as exc:
        fit_hysteresis(u, TRUTH.static(u), name="sweep.csv")
    assert message in str(exc.value)
    assert "record a sweep 0 -> 5 -> 0 V" in str(exc.value)
    assert str(exc.value).startswith("sweep.csv: ")


def test_split_sweep_slices():
    u = sweep_command()
    rs, fs = split_sweep(u)
    assert (rs.start, rs.stop, fs.start, fs.stop) == (0, 501, 500, 1001)


def test_no_saturation_is_an_error():
    u, p = sweep(top=2.5)  # the valve saturates near 3.2 V
    with pytest.raises(DataError, match="does not reach saturation.*0 -> 5 V"):
        fit_hysteresis(u, p)


def test_no_pressure_is_an_error():
    u = sweep_command()
    with pytest.raises(DataError, match="does not rise above zero.*check the pressure column"):
        fit_hysteresis(u, np.zeros_like(u))


def test_too_coarse_sweep_is_an_error():
    # rests at 0 and 5 V with only 1 and 2 V in between: one point on the linear part
    u = np.r_[np.zeros(10), 1.0, 2.0, np.full(10, 5.0), 2.0, 1.0, np.zeros(10)]
    with pytest.raises(DataError, match="points between 20 % and 80 %.*smaller increments"):
        fit_hysteresis(u, TRUTH.static(u))


def test_too_few_samples_and_nan():
    with pytest.raises(DataError, match="12 samples; a sweep needs at least 20"):
        fit_hysteresis(np.r_[0:6, 5:-1:-1] * 1.0, np.zeros(12))
    u, p = sweep()
    p[10] = np.nan
    with pytest.raises(DataError, match=r"1 sample\(s\) are not finite.*sample 10"):
        fit_hysteresis(u, p)
    with pytest.raises(DataError, match="1001 commands but 1000 pressures"):
        fit_hysteresis(u, p[:-1])


def test_sweep_starting_above_the_dead_zone_warns():
    u = sweep_command()
    keep = u >= 1.0
    u = u[keep]
    with pytest.warns(EpidWarning, match="above the valve's dead zone.*Start the sweep at 0 V"):
        fit_hysteresis(u, TRUTH.static(u))


def test_reversed_loop_warns():
    # time reversed: the pressure follows the falling branch first
    u, p = sweep()
    rev = Curve(0.75, 0.22e6, 0.5e6, 0.0, 0.15, 0.05)
    p = np.where(np.arange(u.size) <= 500, rev.rising_array(u), TRUTH.rising_array(u))
    with pytest.warns(EpidWarning, match="falling branch lies to the right"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            fit_hysteresis(u, p)


# ------------------------------------------------------------- the shipped sweep, CLI


def test_shipped_sweep_recovers_the_simulator_valve():
    # data/sweep.csv: valve A with the [valve] defaults (TRUTH), 0.4 s per 0.01 V step
    # (2.7 T_p: the pressure lags ~0.0008 V per branch), 3 kPa chatter, 12-bit transducer
    log = read_log(DATA / "sweep.csv", ["u_A", "p_A"], transducer=Transducer())  # Eq. 9's
    h = fit_hysteresis(log["u_A"], log["p_A"])
    for k in ("u_dz", "slope", "p_sat", "width"):
        assert_allclose(getattr(h.model, k), getattr(TRUTH, k), rtol=0.03, err_msg=k)
    # the corners are small beside the noise (the saturation corner deviates at most
    # S c / 4 = 2.8 kPa from a sharp one): within 2 standard errors, not 3 %
    for k in ("knee_lo", "knee_hi"):
        assert abs(getattr(h.model, k) - getattr(TRUTH, k)) < 2 * h.model_stderr[k], k
    lo, hi = TRUTH.linear_range
    assert_allclose(h.model.linear_range, [lo, hi], rtol=0.03)
    assert_allclose([h.rising.u_lo, h.rising.u_hi], [lo, hi], rtol=0.03)
    assert_allclose([h.falling.u_lo, h.falling.u_hi], [lo - 0.2, hi - 0.2], rtol=0.06)
    assert_allclose([h.rising.K_p, h.falling.K_p], 0.22e6, rtol=0.03)
    assert_allclose([h.rising.p_sat, h.falling.p_sat], 0.5e6, rtol=0.03)
    assert_allclose(h.width_u, 0.2, rtol=0.03)
    # width and gap from the whole-loop model: the gap is slope x width = 0.22 MPa/V x 0.2 V
    # (valve defaults); the sweep's 0.4 s hold widens the measured loop by about 1 %
    assert_allclose(h.gap_p, 44e3, rtol=0.03)
    assert h.fit_percent > 97


def test_cli_shipped_sweep_json_and_save(tmp_path):
    proj = tmp_path / "rig.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    png = tmp_path / "loop.png"
    args = ["hysteresis", str(DATA / "sweep.csv"), "--project", str(proj)]
    r = runner.invoke(app, [*args, "--json", "--save", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["command"] == "u_A [V]" and d["pressure"] == "up_A [V]"
    assert_allclose(d["K_p"], 0.22e6, rtol=0.03)
    assert_allclose([d["u_lo"], d["u_hi"]], TRUTH.linear_range, rtol=0.03)
    assert_allclose(d["falling"]["K_p"], 0.22e6, rtol=0.03)
    assert_allclose(d["width_u"], 0.2, rtol=0.03)
    assert_allclose(d["model"]["width"], 0.2, rtol=0.03)
    assert d["units"]["K_p"] == "Pa/V" and d["units"]["falling.u_lo"] == "V"
    assert d["units"]["model.stderr.slope"] == "Pa/V"
    assert png.stat().st_size > 1000
    v = load_project(proj).valve
    assert_allclose([v.u_lo, v.u_hi], Curve.from_valve(v).linear_range, rtol=1e-12)
    assert_allclose([v.u_dz, v.slope, v.p_sat, v.width], [0.95, 0.22e6, 0.5e6, 0.2], rtol=0.03)
    assert load_project(proj).source("valve", "width").startswith("epid hysteresis ")
    r = runner.invoke(app, [*args, "--valve", "A", "--save"])
    assert r.exit_code == 0, r.output
    assert "saved [valve]" in r.output and "command limits are now 1.1-3.18 V" in r.output
    assert "MPa/V" in r.output and "falling" in r.output


def test_cli_valve_b_of_the_sweep_is_constant():
    r = runner.invoke(app, ["hysteresis", str(DATA / "sweep.csv"), "--valve", "B"])
    assert r.exit_code == 1
    assert "the command is constant (0 V)" in r.output and "Traceback" not in r.output


def test_cli_plain_u_p_columns_and_units(tmp_path):
    # a lab's file: semicolons, decimal commas, no time, pressure in bar
    u, p = sweep(noise=1e3, seed=9)
    f = tmp_path / "sweep_bar.csv"
    body = "".join(f"{a:.2f};{b / 1e5:.5f}\n".replace(".", ",") for a, b in zip(u, p, strict=True))
    f.write_text("command [V];pressure [bar]\n" + body)
    r = runner.invoke(app, ["hysteresis", str(f), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert_allclose(d["model"]["slope"], 0.22e6, rtol=0.03)
    assert_allclose(d["p_sat"], 0.5e6, rtol=0.03)


def test_cli_bad_sweeps(tmp_path):
    u = np.arange(0, 5.001, 0.01)
    f = tmp_path / "up.csv"
    f.write_text(
        "u [V],p [MPa]\n"
        + "".join(f"{a},{b / 1e6}\n" for a, b in zip(u, TRUTH.static(u), strict=True))
    )
    r = runner.invoke(app, ["hysteresis", str(f)])
    assert r.exit_code == 1
    assert "does not go up and come back" in r.output and "record a sweep 0 -> 5 -> 0 V" in r.output
    # both valves swept: which one?
    g = tmp_path / "both.csv"
    uu, pp = sweep()
    rows = "".join(f"{a},{a},{b / 1e6},{b / 1e6}\n" for a, b in zip(uu, pp, strict=True))
    g.write_text("u_A [V],u_B [V],p_A [MPa],p_B [MPa]\n" + rows)
    r = runner.invoke(app, ["hysteresis", str(g)])
    assert r.exit_code == 2 and "--valve A or --valve B" in r.output
    r = runner.invoke(app, ["hysteresis", str(g), "--valve", "B", "--json"])
    assert r.exit_code == 0, r.output
    h = tmp_path / "none.csv"
    h.write_text("a,b\n" + "".join(f"{i},{i}\n" for i in range(30)))
    r = runner.invoke(app, ["hysteresis", str(h)])
    assert r.exit_code == 1 and "no column for role 'u'" in r.output
    assert "columns found: a, b" in r.output
    k = tmp_path / "nop.csv"
    k.write_text("u [V],q\n" + "".join(f"{i},{i}\n" for i in range(30)))
    r = runner.invoke(app, ["hysteresis", str(k)])
    assert r.exit_code == 1 and "no pressure column for the command u [V]" in r.output


# ------------------------------------------------------------------ property tests

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from epid.errors import EpidError  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(
        st.tuples(st.floats(-10, 10), st.floats(-1e6, 1e6) | st.just(float("nan"))),
        max_size=120,
    )
)
def test_property_random_samples_raise_only_epid_errors(values):
    u = np.array([a for a, _ in values], dtype=float)
    p = np.array([b for _, b in values], dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            h = fit_hysteresis(u, p)
        except EpidError:
            return
    assert np.isfinite([h.model.slope, h.width_u, h.gap_p, h.fit_percent]).all()


@settings(max_examples=15, deadline=None)
@given(
    noise=st.floats(0, 5e4),
    start=st.integers(0, 600),
    stop=st.integers(400, 1001),
    every=st.integers(1, 40),
    seed=st.integers(0, 1000),
)
def test_property_damaged_sweeps_raise_only_epid_errors(noise, start, stop, every, seed):
    # real sweeps cut short, decimated and noisy: a result or a one-line error
    u, p = sweep(noise=noise, seed=seed)
    u, p = u[start:stop:every], p[start:stop:every]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            h = fit_hysteresis(u, p)
        except EpidError:
            return
    assert np.isfinite([h.model.slope, h.width_u, h.gap_p, h.fit_percent]).all()


_cell = st.one_of(
    st.floats(-1, 6).map(lambda x: f"{x:.3f}"),
    st.sampled_from(["", "nan", "x", "1,5", "5", "0"]),
)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    header=st.sampled_from(["u [V],p [MPa]", "t,u_A,up_A", "command;pressure", "a,b", ""]),
    rows=st.lists(st.lists(_cell, min_size=1, max_size=3), max_size=40),
)
def test_property_cli_random_csv_exits_cleanly(tmp_path, header, rows):
    f = tmp_path / "sweep.csv"
    text = (header + "\n" if header else "") + "".join(",".join(r) + "\n" for r in rows)
    f.write_text(text)
    (tmp_path / "none.toml").write_text("")  # an empty project: the paper's values
    r = runner.invoke(app, ["hysteresis", str(f), "--project", str(tmp_path / "none.toml")])
    assert r.exit_code in (0, 1, 2), r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)


# ----------------------------------------------------------------------------- big logs


def _held_sweep(per: int, noise: float = 3e3, seed: int = 1):
    """The paper's sweep with every level held ``per`` samples (a DAQ logging fast)."""
    u0 = sweep_command()
    u = np.repeat(u0, per)
    p = TRUTH.static(u) + np.random.default_rng(seed).normal(0.0, noise, u.size)
    return u, p


def test_a_big_sweep_is_fitted_on_its_runs_exactly(monkeypatch):
    # 1001 levels x 60 samples = 60,060 > MAX_POINTS: fitted on 1003 weighted points (the top
    # level split at its first and last sample, where the branches meet); the
    # same samples fitted one by one (MAX_POINTS raised) give the same numbers: the model is
    # one value per held level, so the least squares are the same problem
    import epid.identify.hysteresis as hyst

    u, p = _held_sweep(60)
    assert u.size > hyst.MAX_POINTS
    big = fit_hysteresis(u, p)
    assert big.u.size == 1003 and big.n_samples == u.size
    monkeypatch.setattr(hyst, "MAX_POINTS", 10**7)
    full = fit_hysteresis(u, p)
    assert full.u.size == u.size
    for k in KEYS:
        assert_allclose(getattr(big.model, k), getattr(full.model, k), rtol=1e-6, err_msg=k)
        assert_allclose(big.model_stderr[k], full.model_stderr[k], rtol=1e-3, err_msg=k)
    assert_allclose(big.fit_percent, full.fit_percent, rtol=1e-7)  # the optimiser stops
    assert_allclose(big.rising.fit_percent, full.rising.fit_percent, rtol=1e-7)  # a hair apart
    assert big.rising.n_points == full.rising.n_points
    assert big.to_dict()["n_points"] == u.size


def test_a_big_continuous_sweep_is_averaged_in_blocks():
    # a continuous ramp 0 -> 5 -> 0 V over 120,001 samples (no two equal commands): blocks
    # of 3 samples, 40,001 points; the curve still comes back within 1 % (truth: [valve])
    u = np.r_[np.linspace(0.0, 5.0, 60_001), np.linspace(5.0, 0.0, 60_001)[1:]]
    p = TRUTH.static(u) + np.random.default_rng(2).normal(0.0, 3e3, u.size)
    h = fit_hysteresis(u, p)
    assert h.u.size < 50_000 and h.n_samples == u.size
    for k in ("u_dz", "slope", "p_sat", "width"):
        assert_allclose(getattr(h.model, k), getattr(TRUTH, k), rtol=0.01, err_msg=k)


def test_a_big_sweep_names_samples_in_messages():
    # up to 5 V, down to 2.5 V, up to 4 V, down to 0 V, each level held 60 samples: the
    # reversal at 2.5 V is level 750, its first sample 750 * 60 = 45,000
    lv = np.r_[np.arange(0, 501), np.arange(499, 249, -1), np.arange(251, 401),
               np.arange(399, -1, -1)] * 0.01  # fmt: skip
    u = np.repeat(lv, 60)
    with pytest.raises(DataError, match=r"reverses at sample 45000 \(2\.5 V\)"):
        fit_hysteresis(u, TRUTH.static(u))
