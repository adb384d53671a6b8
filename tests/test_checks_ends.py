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
from epid.errors import DataError
from epid.laws.adaptive import sequences as seqs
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
    ("plant", "K_DA", 1.0),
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


@pytest.mark.parametrize("law", list(LAWS))
def test_the_common_scenarios_sit_at_mid_stroke_of_a_10_m_stroke(law):
    # a 10 m stroke is refused at 20 V/m (40960 counts: tests/test_params_adc.py); at
    # 0.5 V/m it spans 1024 counts, and every scenario is built at mid-stroke
    with pytest.raises(DataError, match="stroke x K_m x K_AD"):
        _params(law, "plant", "stroke", 10.0)
    p = Project().updated("plant", {"stroke": 10.0, "K_m": 0.5}, source="test")
    params = LAWS[law].make_params(p, False)
    scen = faults.fault_scenarios(LAWS[law], params)
    assert scen[0][1][0] == ("I", 512)  # the init's count: mid-stroke
    assert [s[0] for s in scen if s[3] < 0] == []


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


# ------------------------------------------- the improved law's CREEP on a short stroke


def test_the_improved_creep_faults_are_built_on_the_shortest_stroke():
    # [plant] stroke = 0.01 m (its range's end): the creep target was 8 mm beyond the
    # piston at mid-stroke, 12.9 mm, beyond the 10 mm stroke: a reference fault (flags 1)
    # and "CREEP vent/preload/pulse/brake: not reached". Now the error fits the stroke
    # (12 counts, 2.9 mm) and is still in the creep zone (beyond e_in, within e_near)
    from epid.laws.improved import checks as improved

    params = _params("improved", "plant", "stroke", 0.01)
    per_count = params.K_m * params.K_AD
    assert improved.room(params) == 19 and improved.creep_off(params) == 12
    assert params.e_in < 12 / per_count <= params.e_near
    scen = faults.fault_scenarios(LAWS["improved"], params)
    assert [s[0] for s in scen if s[3] < 0] == []
    creep = [s for s in scen if s[0].startswith("ref NaN in CREEP")]
    names = {f"ref NaN in CREEP {p}{x}" for p in ("vent", "preload", "pulse", "brake")
             for x in ("", ", latched")}  # fmt: skip
    assert {s[0] for s in creep} == names
    for _, ops, _, _ in creep:
        assert all(op[2] <= params.stroke for op in ops if op[0] == "S" and op[2] == op[2])
    # the paper's stroke: the same 33 counts (8 mm) as before
    assert improved.creep_off(_params("improved", "plant", "T", 0.01)) == 33


@pytest.mark.parametrize("stroke", [0.01, 0.02])
def test_the_improved_sequences_read_inside_a_short_stroke(stroke):
    # the learning sequence started 33 counts below mid-stroke, at count -13 of a 10 mm
    # stroke (a fault: 13390 samples that compared a vented law), and the relaunch at -52
    from epid.laws.improved import checks as improved

    params = _params("improved", "plant", "stroke", stroke)
    top = int(params.stroke * params.K_m * params.K_AD)
    ops = improved.sequences(params)
    assert min(op[1] for op in ops) >= 1 and max(op[1] for op in ops) <= top
    assert max(op[2] for op in ops if op[0] == "S") <= params.stroke
    assert improved.coverage(params, ops).missing == []
    # I6 starts from an error of (e_near + e_far) / 2 = 17.5 mm at rest: a 20 mm stroke
    # holds it (target raised to 73 counts), a 10 mm one cannot (no relaunch sequence)
    relaunch = improved.relaunch_ops(params)
    assert (relaunch == []) == (stroke == 0.01)


def test_the_improved_faults_check_passes_on_a_10_mm_stroke(tmp_path):
    # before: "4 of 35 cases wrong: CREEP vent: not reached (flags 1 on the way); ..."
    need("make", "cc")
    proj = Project().updated("plant", {"stroke": 0.01}, source="test")
    ex, _ = export_c(proj, False, law="improved", python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    c = faults.check_faults(tmp_path, LAWS["improved"], ex.params)
    assert c.passed is True, c.figure
    assert c.values["cases"] == 51 and c.values["failed"] == []


# ------------------------------------ the adaptive law's coverage at T = 1 s, T_p = 100 s


SLOW_ENDS = [("plant", "T", 1.0), ("pressure", "T_p", 100.0)]


@pytest.mark.parametrize(("section", "key", "value"), SLOW_ENDS)
def test_the_adaptive_sequences_cover_every_phase_at_the_ends(section, key, value):
    # before: T = 1 s "not covered: guard_brakes" (4 s of hold were 4 samples, and the
    # runaway's 8 counts a sample, 2 mm/s, never showed the guard a speed above v_min);
    # T_p = 100 s "not covered: knob_ends" (every jump's knob is the last knot, 64.0, a
    # whole number, which the old count did not tell from a guard's brake)
    from epid.laws.adaptive import checks as adaptive

    params = _params("adaptive", section, key, value)
    cov = adaptive.coverage(params, seqs.sequences(params))
    assert cov.missing == [], cov.text


def test_a_whole_knob_that_runs_out_is_a_knob_end():
    from epid.laws.adaptive import checks as adaptive

    params = _params("adaptive", "pressure", "T_p", 100.0)
    ops = seqs.held_ops(params)
    c = seqs.controller_of(params)
    knobs = set()
    for op in ops:
        if op[0] == "I":
            c.init(op[1])
            continue
        before = c.phase
        c.step(op[1], op[2])
        if before == 1 and c.phase == 2:  # PRE -> SUS: the knob is set
            knobs.add(float(c.u))
    assert knobs == {64.0}  # the table's last knot: no jump of the twin moves at all
    cov = adaptive.coverage(params, ops)
    assert cov.counts["knob_ends"] >= 2 and cov.counts["guard_brakes"] == 0


def test_the_runaway_is_sized_for_a_slow_sampling():
    from epid.laws.adaptive import checks as adaptive

    params = _params("adaptive", "plant", "T", 1.0)
    assert seqs.run_speed(params) == 328  # 4 v_min T: 80 mm a sample
    assert seqs.jump_samples(params) == 170
    ops = seqs.runaway_ops(params)
    assert len(ops) == 1 + 170  # 3 s were 3 samples, before PRE had ended
    adc = [op[1] for op in ops]
    assert max(adc) == adc[0] + 2 * 328  # two samples of run, on the target
    assert adaptive.coverage(params, ops).counts["guard_brakes"] >= 1
    # the paper's T: as before (8 counts a sample, 300 samples)
    p0 = _params("adaptive", "plant", "T", 0.01)
    assert seqs.run_speed(p0) == 8 and len(seqs.runaway_ops(p0)) == 301


@pytest.mark.parametrize(("section", "key", "value"), SLOW_ENDS)
def test_the_adaptive_back_to_back_passes_at_the_ends(section, key, value, tmp_path):
    need("make", "cc")
    from epid.codegen.checks.b2b import check_b2b
    from tests.test_codegen import chk_ops

    proj = Project().updated(section, {key: value}, source="test")
    ex, _ = export_c(proj, False, law="adaptive", python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    c = check_b2b(tmp_path, LAWS["adaptive"], ex.params, chk_ops(ex))
    assert c.passed is True, c.figure
    assert c.values["modes_missing"] == [] and c.values["match"] == 1.0


def test_a_coarse_sensor_reaches_the_combined_laws_phases():
    # 0.5 m at 0.5 V/m and 133.4 count/V: 33 counts, 15 mm a count (the longest count the
    # laws admit, tests/test_params_adc.py). 1.5 d_move is two counts, inside the HOLD
    # window (2.5 counts): the MOVE target is three. On 10 m at 0.5 V/m (9.8 mm a count)
    # a jump's target beyond the HOLD window is beyond d_move: PRE, SUS, BRK were "not
    # reached"; now after a MOVE
    from epid.laws.adaptive import checks as adaptive

    p = Project().updated("plant", {"K_m": 0.5, "K_AD": 133.4}, source="test")
    params = LAWS["combined"].make_params(p, False)
    assert seqs.move_off(params, 17) == 3
    scen = faults.fault_scenarios(LAWS["combined"], params)
    assert [s[0] for s in scen if s[3] < 0] == []
    assert {"ref NaN in MOVE", "ref NaN in MBRK"} <= {s[0] for s in scen}
    cov = adaptive.coverage(params, seqs.sequences(params))
    assert cov.missing == [] and cov.counts["move_rests"] >= 1, cov.text
    p = Project().updated("plant", {"stroke": 10.0, "K_m": 0.5}, source="test")
    params = LAWS["combined"].make_params(p, False)
    [pre] = [s for s in faults.fault_scenarios(LAWS["combined"], params)
             if s[0] == "ref NaN in PRE"]  # fmt: skip
    c = seqs.controller_of(params)
    phases = set()
    for op in pre[1][: pre[2] + 1]:  # the init and the steps before the fault
        if op[0] == "I":
            c.init(op[1])
        else:
            c.step(op[1], op[2])
            phases.add(c.phase)
    assert 4 in phases and c.phase == 1  # through MOVE, then PRE
    # the paper's sensor: the MOVE target as before (1.5 d_move, 123 counts)
    assert seqs.move_off(_params("combined", "plant", "T", 0.01), 1024) == 123


def test_the_improved_creep_is_reached_on_the_longest_count():
    # 15 mm a count (0.5 m at 0.5 V/m and 133.4 count/V): the creep error is one count,
    # inside e_near = 15 mm; at 15.6 mm (128 count/V) CREEP's preload, pulse and brake
    # were "not reached", and such a sensor is refused now (tests/test_params_adc.py)
    from epid.laws.improved import checks as improved

    params = _params("improved", "plant", "K_AD", 204.8)  # the paper's: 33 counts, 8 mm
    assert improved.creep_off(params) == 33
    p = Project().updated("plant", {"K_m": 0.5, "K_AD": 133.4}, source="test")
    params = LAWS["improved"].make_params(p, False)
    assert improved.creep_off(params) == 1
    cov = improved.coverage(params, improved.sequences(params))
    assert cov.missing == [] and cov.counts["pulse"] > 0, cov.text


@pytest.mark.parametrize(("section", "key", "value"), [*SLOW_ENDS, ("plant", "A", 0.1)])
def test_the_combined_sequences_cover_every_phase_at_the_ends(section, key, value):
    # the combined law: T = 1 s "not covered: guard_brakes" (its jumps start within d_move
    # = 20 mm, and a run fast enough for the guard, 2 v_min T = 40 mm in a sample, is
    # beyond it: now a jump after a MOVE, guard_after_move_ops); A = 0.1 m^2 "not covered:
    # move_rests" (the guard braked the MOVE's run: now a count only at v_min)
    from epid.laws.adaptive import checks as adaptive

    params = _params("combined", section, key, value)
    cov = adaptive.coverage(params, seqs.sequences(params))
    assert cov.missing == [], cov.text


def test_the_combined_guard_after_a_move_only_where_the_runaways_miss_it():
    params = _params("combined", "plant", "T", 1.0)
    ops = seqs.guard_after_move_ops(params)
    assert seqs._guard_brakes(params, ops) == 1
    # the piston reads the target in the jump's one SUS sample: 0.8 of mid-stroke away
    assert max(op[1] for op in ops) == 1024 + int(0.8 * 1024)
    # the paper's T: the runaways brake by the guard, the sequence as before
    p0 = _params("combined", "plant", "T", 0.01)
    short = max(8, int(0.8 * p0.d_move / seqs.count_of(p0)))
    runs = seqs.runaway_ops(p0, off=min(200, short)) + seqs.runaway_ops(p0)
    assert seqs._guard_brakes(p0, runs) >= 1
    assert len(seqs.sequences(p0)) == len(
        seqs.held_ops(p0) + runs + seqs.moving_ops(p0) + seqs.move_rest_ops(p0)
    )


def test_the_move_that_rests_is_slow_where_the_guard_would_brake_it():
    # A = 0.1 m^2: one count a sample (24 mm/s) is above v_min, and the large bore's
    # model force predicts a long stop: the guard braked (MBRK), MOVE never rested
    from epid.laws.adaptive import checks as adaptive

    params = _params("combined", "plant", "A", 0.1)
    fast, rested = seqs._move_rest(params, 1, 6, 2.0, slow=False)
    assert not rested
    ops = seqs.move_rest_ops(params)
    assert adaptive.coverage(params, ops).counts["move_rests"] == 1
    # the paper's drive: the run of one count a sample rests, the sequence as before
    p0 = _params("combined", "plant", "T", 0.01)
    ops0, rested0 = seqs._move_rest(p0, 1, 6, 2.0, slow=False)
    assert rested0 and seqs.move_rest_ops(p0) == ops0


@pytest.mark.parametrize(("section", "key", "value"), [("plant", "T", 1.0), ("plant", "A", 0.1)])
def test_the_combined_back_to_back_passes_at_the_ends(section, key, value, tmp_path):
    need("make", "cc")
    from epid.codegen.checks.b2b import check_b2b
    from tests.test_codegen import chk_ops

    proj = Project().updated(section, {key: value}, source="test")
    ex, _ = export_c(proj, False, law="combined", python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    c = check_b2b(tmp_path, LAWS["combined"], ex.params, chk_ops(ex))
    assert c.passed is True, c.figure
    assert c.values["modes_missing"] == [] and c.values["match"] == 1.0


def test_a_big_bores_frozen_adc_is_caught_at_the_capped_watched_force():
    # A = 0.1 m^2 with the gains export-c retunes there (K_R = 0.0032): F_max is 49.5 kN,
    # and halfway to it, (F_s + F_max) / 2 = 24.8 kN, was a force the combined law's MOVE
    # never asks (it builds 3.9 kN in the window): its stuck counter never counted, and a
    # frozen ADC drove the piston unwatched (the faults check then expected no fault). The
    # watched force is now at most 3 F_s = 105 N (STUCK_FORCE_MAX): the fault is due and set
    # within n_stuck = 20 drive samples, in both the latched and the plain case
    p = Project().updated("plant", {"A": 0.1}, source="test")
    gains = {"K_R": 0.0032452409307999427, "T_1": 0.4412772275273301, "T_D": 0.11775137071290696}
    p = p.updated("controller.unloaded", gains, source="test")
    params = LAWS["combined"].make_params(p, False)
    assert params.F_stuck == pytest.approx(3.0 * params.F_s) and params.n_stuck == 20
    adc = int(round(0.5 * params.stroke * params.K_m * params.K_AD))
    cases = faults.stuck_scenarios(LAWS["combined"], params, adc)
    frozen = [c for c in cases if c[0].startswith("ADC frozen mid-range")]
    assert len(frozen) == 2 and all(flag == faults.FAULT_STUCK for _, _, _, flag in frozen)
    assert all("no fault due" not in name for name, *_ in cases)
    # the paper's bore: the fault is found, as before
    p0 = _params("combined", "plant", "T", 0.01)
    assert faults.stuck_scenarios(LAWS["combined"], p0, 1024)[0][3] == faults.FAULT_STUCK
