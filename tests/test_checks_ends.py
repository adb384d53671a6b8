"""The faults check at the range ends of issue 23 ("every key's range end checks"): its
scenarios are sized from the project (the stuck-sensor window from T and n_stuck, a live
sensor where a held piston trips the stuck fault before a phase, the scenarios inside what
the ADC reads), so a phase is never "not reached" because a scenario was too short.

The walk of every key's ends through ``export-c`` is the long profile's
(tests/test_provenance.py, EPID_LONG=1); these are the ends that failed before, fast.
"""

import pytest

from epid.codegen.checks import faults, scenarios
from epid.codegen.export import export_c
from epid.laws.registry import LAWS
from epid.params import Project, parameter_range
from tests.toolchains import need

#: the ends whose fault scenarios could not be built before (issue 23), each with the
#: laws it failed for: "ADC frozen mid-range ...: no fault" (the 10 s search shorter than
#: the stuck window: T = 1 s has n_stuck = 20 samples, T_p = 100 s 2000) or "BRK: not
#: reached" / "CREEP pulse: not reached" (the stuck fault latched first on the held
#: piston: a slow drive's SUS is longer than the window)
ENDS = [
    ("plant", "T", 1.0),
    ("pressure", "T_p", 100.0),
    ("plant", "k_f", 1e5),
    ("plant", "K_DA", 1e-8),
    ("valve", "u_dz", -5.0),
]


def _params(law, section, key, value):
    p = Project().updated(section, {key: value}, source="test")
    return LAWS[law].make_params(p, False)


@pytest.mark.parametrize(("section", "key", "value"), ENDS)
@pytest.mark.parametrize("law", list(LAWS))
def test_every_fault_scenario_is_built_at_the_ends(law, section, key, value):
    lo, hi, _ = parameter_range(section, key)
    assert value in (lo, hi)  # still a range end
    params = _params(law, section, key, value)
    scen = faults.fault_scenarios(LAWS[law], params)
    unbuilt = [name for name, _, _, flag in scen if flag < 0]
    assert unbuilt == [], unbuilt
    # every law's own phases are among them (none dropped)
    assert len(scen) == len(faults.fault_scenarios(LAWS[law], _params(law, "plant", "T", 0.01)))


def test_the_stuck_window_is_sized_from_T_and_n_stuck():
    # T = 1 s: the adaptive law's 20-sample window counts only in its jumps' SUS; the fault
    # comes at step 142 (the old 10 s search stopped at step 10: "no fault")
    params = _params("adaptive", "plant", "T", 1.0)
    assert params.n_stuck == 20
    assert faults.stuck_window(params) == 10 + faults.STUCK_DUTY * 20
    adc = int(round(0.5 * params.stroke * params.K_m * params.K_AD))
    (name, seq, i, flag), *_ = faults.stuck_scenarios(LAWS["adaptive"], params, adc)
    assert flag == faults.FAULT_STUCK and i == 142 > 10, (name, i)
    # the paper's drive: found where it always was (the window only bounds the search)
    p0 = _params("paper", "plant", "T", 0.01)
    adc0 = int(round(0.5 * p0.stroke * p0.K_m * p0.K_AD))
    assert faults.stuck_scenarios(LAWS["paper"], p0, adc0)[0][2] < round(10 / 0.01)


def test_a_phase_after_the_stuck_window_is_found_on_a_live_sensor():
    # k_f = 1e5 N s/m: the adaptive law's SUS on a held piston lasts longer than its 29
    # samples of stuck window; the fault latched in SUS and BRK was "not reached". On a
    # sensor that reads one count of noise every 10 samples the law gets to BRK
    params = _params("adaptive", "plant", "k_f", 1e5)
    scen = [s for s in faults.fault_scenarios(LAWS["adaptive"], params) if " in BRK" in s[0]]
    assert scen and all(flag > 0 for _, _, _, flag in scen[:2])
    ops = scen[0][1]
    adc = ops[0][1]
    flicker = [i for i, op in enumerate(ops) if op[0] == "S" and op[1] == adc - 1]
    assert flicker and all(i % scenarios.FLICKER_EVERY == 0 for i in flicker)
    # on the paper's drive the piston stays held (no flicker: the same scenarios as before)
    p0 = _params("adaptive", "plant", "T", 0.01)
    ops0 = [s for s in faults.fault_scenarios(LAWS["adaptive"], p0) if " in BRK" in s[0]][0][1]
    assert {op[1] for op in ops0 if op[0] == "S"} == {ops0[0][1]}


def test_gains_that_never_drive_are_not_expected_to_trip_the_stuck_fault():
    # K_R = 1e-6: the I-PD never drives a valve up to u_stuck, so no fault is due; the case
    # is that none is raised (before: "no fault", a failed scenario)
    params = _params("paper", "controller.unloaded", "K_R", 1e-6)
    adc = int(round(0.5 * params.stroke * params.K_m * params.K_AD))
    [(name, ops, i, flag)] = faults.stuck_scenarios(LAWS["paper"], params, adc)
    assert flag == 0 and "no fault due" in name and i == len(ops) - 2


def test_the_common_scenarios_sit_where_the_adc_reads():
    # a 10 m stroke at 20 V/m and 204.8 count/V spans 40960 counts: the ADC reads 1 m
    params = _params("paper", "plant", "stroke", 10.0)
    span = scenarios.measured_span(params)
    assert span == pytest.approx(4094 / (20 * 204.8))
    scen = faults.fault_scenarios(LAWS["paper"], params)
    mid = scen[0][1][0][1]  # the init's count
    assert 0 < mid < params.adc_max and mid == round(0.5 * span * 20 * 204.8)
    assert [s[0] for s in scen if s[3] < 0] == []
    assert "the ADC reads 1 m of the 10 m stroke" in faults.span_note(params)
    # the paper's stroke is read whole: the scenarios as before
    assert scenarios.measured_span(_params("paper", "plant", "T", 0.01)) == 0.5
    assert faults.span_note(_params("paper", "plant", "T", 0.01)) == ""


@pytest.mark.parametrize("law", ["adaptive", "paper"])
def test_the_faults_check_passes_at_T_1_s(law, tmp_path):
    # the C at T = 1 s through every fault case (host gcc and -Ofast): before, the
    # frozen-ADC case was never built ("no fault" within 10 s)
    need("make", "cc")
    proj = Project().updated("plant", {"T": 1.0}, source="test")
    ex, _ = export_c(proj, False, law=law, python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    params = ex.params
    c = faults.check_faults(tmp_path, LAWS[law], params)
    assert c.passed is True, c.figure
    assert c.values["failed"] == [] and c.values["fast_math_failed"] == []
