"""The position sensor fits the laws' 12-bit ADC (issue 23, "ranges that are true"): a
project whose stroke reads more than 4093 counts, stroke x K_m x K_AD, or fewer than 16, is
refused in one line naming the three keys, their product in counts and what to do
(epid.params.check_sensor_span); every end of the three keys' ranges still loads with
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
from epid.laws.common import STROKE_COUNT_MAX, adc_stroke
from epid.laws.registry import LAWS
from epid.params import SPAN_MIN, Project, parameter_range
from epid.projectfile import load_project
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
    ("stroke", "hi"): {"K_m": 0.5, "K_AD": 40.0},  # 200 counts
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
