"""The position sensor fits the laws' 12-bit ADC (issue 23, "ranges that are true"): a
project whose stroke reads more than 4093 counts, stroke x K_m x K_AD, or fewer than 16, is
refused in one line naming the three keys, their product in counts and what to do
(epid.spans.check_sensor_span); every end of the three keys' ranges still loads with
partners that fit.

Before: a 10 m stroke at 20 V/m and 204.8 count/V (40960 counts) exported, and its
``--check`` failed back-to-back, PIL, cppcheck ("Condition 'adc>ADC_STROKE' is always
false") and the faults check ("the ADC reads 1 m of the 10 m stroke"); a 10 mm stroke at
0.5 V/m and 40 count/V spans 0.2 counts (mid-stroke reads the rail: every law's faults
check failed, cppcheck "always true").
"""

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError
from epid.laws.common import COUNT_LENGTH_MAX, STROKE_COUNT_MAX, adc_stroke, dac_limit
from epid.laws.registry import LAWS
from epid.params import Project, parameter_range
from epid.projectfile import load_project
from epid.spans import SPAN_MIN, dac_needed
from tests.toolchains import need

runner = CliRunner()


def _plant(**values):
    return Project().updated("plant", values, source="test")


def test_a_sensor_wider_than_the_adc_is_one_line_exit_1(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text("[plant]\nstroke = 10.0\n")
    r = runner.invoke(app, ["params", "--project", str(f)])
    assert r.exit_code == 1 and "Traceback" not in r.output
    [line] = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    assert "long.toml: [plant] stroke x K_m x K_AD = 10 m x 20 V/m x 204.8 count/V" in line
    assert "= 40960 counts, more than the 12-bit position ADC reads" in line
    assert "at most 4093 counts" in line
    # what to do: each fix within its own key's range (K_AD 20.46 count/V is not)
    assert line.endswith("lower K_m to at most 1.998 V/m or stroke to at most 0.9992 m")
    # the fixes it names load (rounded down: 4092 and 4093 counts)
    assert _plant(stroke=10.0, K_m=1.998).plant.K_m == 1.998
    assert _plant(stroke=0.9992).plant.stroke == 0.9992


def test_just_inside_and_just_outside_the_adc():
    # 0.5 m x 20 V/m: K_AD 409.3 count/V is 4093 counts, the stroke's end below the count
    # that reads beyond the stroke (4094) and the rail (4095)
    assert _plant(K_AD=409.3).plant.K_AD == 409.3
    with pytest.raises(DataError, match=r"= 4093\.1 counts, more than the 12-bit") as e:
        _plant(K_AD=409.31)
    assert "lower K_m to at most 19.99 V/m or K_AD to at most 409.3 count/V" in str(e.value)
    # the stroke's end reads 4093, within adc_stroke: no fault at the end of the stroke
    p = LAWS["paper"].make_params(_plant(K_AD=409.3), False)
    assert round(p.stroke * p.K_m * p.K_AD) == STROKE_COUNT_MAX == 4093
    assert p.float32_constants()["adc_stroke"] == 4093


def test_too_few_counts_over_the_stroke_are_refused():
    # 10 mm at 7.8125 V/m and 204.8 count/V: 16 counts, 0.625 mm a count
    assert _plant(stroke=0.01, K_m=7.8125).plant.K_m == 7.8125
    with pytest.raises(DataError) as e:
        _plant(stroke=0.01, K_m=7.8)
    msg = str(e.value)
    assert "stroke x K_m x K_AD = 0.01 m x 7.8 V/m x 204.8 count/V = 15.9744 counts" in msg
    assert f"fewer than the {SPAN_MIN} the laws need over the stroke" in msg
    assert msg.endswith(
        "raise K_m to at least 7.813 V/m or K_AD to at least 205.2 count/V or stroke to at "
        "least 0.01002 m"
    )
    # the corner of the three ranges: 0.2 counts over the stroke (a count of 50 mm)
    with pytest.raises(DataError, match=r"= 0\.2 counts, fewer than the 16"):
        _plant(stroke=0.01, K_m=0.5, K_AD=40.0)


def test_a_file_is_refused_when_read(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text("[plant]\nK_AD = 41000.0\n")
    with pytest.raises(DataError, match=r"rig\.toml: \[plant\] stroke x K_m x K_AD .* 410000"):
        load_project(f)


# every end of the three keys' ranges loads: with the paper's other values, or with
# partners that fit (the others refused alone are the upper ends: 40960, 1.024e6, 410000)
ENDS = {
    ("stroke", "lo"): {},  # 41 counts
    ("stroke", "hi"): {"K_m": 0.5},  # 1024 counts, 9.8 mm a count
    ("K_m", "lo"): {},  # 51 counts
    ("K_m", "hi"): {"stroke": 0.01, "K_AD": 40.0},  # 4000 counts
    ("K_AD", "lo"): {},  # 400 counts
    ("K_AD", "hi"): {"stroke": 0.01, "K_m": 0.5},  # 205 counts
}


@pytest.mark.parametrize(("key", "end"), list(ENDS))
def test_every_end_of_the_sensor_keys_loads(key, end):
    lo, hi, _ = parameter_range("plant", key)
    value = lo if end == "lo" else hi
    p = _plant(**{key: value, **ENDS[(key, end)]})
    n = p.plant.stroke * p.plant.K_m * p.plant.K_AD
    assert SPAN_MIN <= n <= STROKE_COUNT_MAX
    if ENDS[(key, end)]:  # refused alone: the partners lift it
        with pytest.raises(DataError, match="stroke x K_m x K_AD"):
            _plant(**{key: value})


def test_the_range_fault_stays_below_the_rail():
    # 10 mm at 1e4 V/m and 40 count/V: the stroke reads 4000 counts and its 10 mm margin
    # another 4000; adc_stroke was 4095, the rail itself ('adc > ADC_STROKE' could never
    # hold: cppcheck failed). The margin shrinks to what the ADC shows
    assert adc_stroke(0.01, 0.01, 1e4, 40.0) == 4093
    assert adc_stroke(0.5, 0.01, 20.0, 204.8) == 2088  # the paper's rig, as before
    for law in ("paper", "adaptive"):
        p = LAWS[law].make_params(_plant(stroke=0.01, K_m=1e4, K_AD=40.0), False)
        assert p.float32_constants()["adc_stroke"] == 4093


def test_cppcheck_passes_where_the_margin_does_not_fit(tmp_path):
    # 0.5 m x 20 V/m x 409 count/V: 4090 counts, 4171 with the margin (measured before:
    # "cppcheck FAIL epid_ctrl.c:313:13: style: Condition 'adc>ADC_STROKE' is always false")
    need("cppcheck")
    from epid.codegen.checks.cppcheck import check_cppcheck
    from epid.codegen.checks.strict import c_files
    from epid.codegen.export import export_c

    ex, _ = export_c(_plant(K_AD=409.0), False, python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    assert "static const uint16_t ADC_STROKE = 4093u;" in ex.files["epid_ctrl.c"]
    c = check_cppcheck(tmp_path, c_files(tmp_path))
    assert c.passed is True, c.figure


# ------------------------------------------------ one count at most 15 mm (issue 23)


def test_a_count_longer_than_the_laws_resolve_is_refused():
    # 0.5 m at 0.5 V/m and 64 count/V: 16 counts, 31.25 mm a count (the improved law's
    # CREEP and the combined law's MOVE at rest were "not reached"); 133.3 count/V is
    # 15.004 mm, 133.4 is 14.993 mm
    with pytest.raises(DataError) as e:
        _plant(K_m=0.5, K_AD=64.0)
    msg = str(e.value)
    assert "[plant] K_m x K_AD = 0.5 V/m x 64 count/V = 32 counts a metre" in msg
    assert "one count is 31.25 mm, longer than the 15 mm the laws resolve" in msg
    assert msg.endswith("raise K_m to at least 1.042 V/m or K_AD to at least 133.4 count/V")
    with pytest.raises(DataError, match="one count is 15.004 mm"):
        _plant(K_m=0.5, K_AD=133.3)
    p = _plant(K_m=0.5, K_AD=133.4).plant
    assert 1.0 / (p.K_m * p.K_AD) <= COUNT_LENGTH_MAX
    # the fixes it names load
    assert _plant(K_m=1.042, K_AD=64.0).plant.K_m == 1.042
    # the longest stroke at the K_m end: 50 mm a count at 40 count/V, refused
    with pytest.raises(DataError, match="one count is 50 mm"):
        _plant(stroke=10.0, K_m=0.5, K_AD=40.0)


def test_the_longest_count_is_the_improved_laws_creep_zone():
    from epid.laws.improved.law import IMPROVED_E_NEAR

    assert COUNT_LENGTH_MAX == IMPROVED_E_NEAR == 15e-3


# ------------------------------ the laws' 12-bit DAC reaches the valve's u_hi (issue 23)


def test_a_dac_below_the_valves_drive_is_one_line_exit_1(tmp_path):
    # a 16-bit DAC's 1.526e-4 V/count: the laws' 4095 counts are 0.62 V, below u_lo =
    # 1.1 V (before: it exported, every command the same count, accuracy 200 mm off)
    f = tmp_path / "dac16.toml"
    f.write_text("[plant]\nK_DA = 1.526e-4\n")
    r = runner.invoke(app, ["export-c", "--project", str(f), "--out", str(tmp_path / "c")])
    assert r.exit_code == 1 and "Traceback" not in r.output
    [line] = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    assert "dac16.toml: [plant] K_DA x 4095 = 0.0001526 V/count x 4095 counts = 0.6249 V" in line
    assert "below the valve's u_hi = 3.2 V" in line
    # u_hi at 0.6249 V would be below u_lo: only K_DA is named
    assert line.endswith("raise K_DA to at least 0.0007815 V/count")
    assert not (tmp_path / "c").exists()
    assert 4095 * _plant(K_DA=7.815e-4).plant.K_DA >= 3.2


def test_just_inside_and_just_outside_the_valves_drive():
    # 4095 x 7.815e-4 = 3.2002 V reaches u_hi = 3.2 V; 7.81e-4 is 3.198 V
    assert _plant(K_DA=7.815e-4).plant.K_DA == 7.815e-4
    with pytest.raises(DataError) as e:
        _plant(K_DA=7.81e-4)
    msg = str(e.value)
    assert "= 3.198 V, below the valve's u_hi = 3.2 V" in msg
    assert msg.endswith(
        "raise K_DA to at least 0.0007815 V/count, or lower [valve] u_hi to at most 3.198 V"
    )
    # the u_hi it names loads with that DAC
    p = Project().updated("valve", {"u_hi": 3.198}, source="test")
    assert p.updated("plant", {"K_DA": 7.81e-4}, source="test").valve.u_hi == 3.198
    # the check spans sections: raising u_hi under a DAC that fits no more is refused
    q = _plant(K_DA=7.815e-4)
    with pytest.raises(DataError, match=r"K_DA x 4095 .* below the valve's u_hi = 3.3 V"):
        q.updated("valve", {"u_hi": 3.3}, source="test")


def test_a_valve_above_5_V_needs_the_dacs_5_V(tmp_path):
    # no law writes above the valves' 5 V input (dac_limit): u_hi = 24 V needs 5 V
    assert dac_needed(Project().updated("valve", {"u_hi": 24.0}, source="t").valve) == 5.0
    f = tmp_path / "v24.toml"
    f.write_text("[plant]\nK_DA = 1.2e-3\n[valve]\nu_hi = 24.0\n")
    with pytest.raises(DataError) as e:
        load_project(f)
    msg = str(e.value)
    assert "= 4.914 V, below the valves' 5 V input (u_hi = 24 V is above it)" in msg
    assert msg.endswith("raise K_DA to at least 0.001222 V/count")
    f.write_text("[plant]\nK_DA = 1.222e-3\n[valve]\nu_hi = 24.0\n")
    assert load_project(f).plant.K_DA == 1.222e-3


def test_the_dac_range_ends_load():
    lo, hi, _ = parameter_range("plant", "K_DA")
    assert (lo, hi) == (1.22e-4, 1.0)
    # 1e-8 (the old end: 41 uV for the laws' 4095 counts) is outside the range
    with pytest.raises(DataError, match="outside the plausible range"):
        _plant(K_DA=1e-8)
    # the low end: 0.4996 V, with a valve of u_hi 0.45 V
    with pytest.raises(DataError, match="K_DA x 4095"):
        _plant(K_DA=lo)
    valve = {"u_dz": 0.05, "u_lo": 0.1, "u_hi": 0.45, "slope": 1.2e6}
    p = Project().updated("valve", valve, source="test")
    p = p.updated("friction.unloaded", {"u_co": 0.3}, source="test")
    p = p.updated("plant", {"K_DA": lo}, source="test")
    for law in LAWS:
        assert LAWS[law].make_params(p, False).dac_max == 4095
    # the coarse end: 5 counts to 5 V, not refused (every check but accuracy passes)
    p = _plant(K_DA=hi)
    assert dac_limit(p.plant.K_DA) == 5
    assert LAWS["combined"].make_params(p, False).dac_max == 5
