"""Tests of the I-PD laws (epid.laws.paper, epid.laws.improved, epid.laws.common): the
reference controllers, sample by sample, in float32."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid.errors import UsageError
from epid.laws.common import (
    FAULT_ADC_RAIL,
    FAULT_ADC_RANGE,
    FAULT_ADC_STUCK,
    FAULT_NOT_INIT,
    FAULT_REF,
    STUCK_N_MAX,
    STUCK_N_MIN,
    fault_text,
    stuck_samples,
)
from epid.laws.improved.law import ImprovedController, ImprovedParams
from epid.laws.paper.law import ControllerParams, IPDController, IPDParams
from epid.laws.registry import law_of
from epid.params import Project
from epid.tuning import discrete_ipd

f32 = np.float32

# simple numbers for hand computation; K_AD = 204.8 makes 1/K_AD = 10/2048 exact in binary
BASE = dict(
    K_R=2.0, c_i=0.5, a_d=0.5, c_d=1.0, T=0.01, T_1=0.04, T_D=0.0075, N=10.0, K_m=20.0,
    K_AD=204.8, K_DA=2.44e-3, u_co=1.5, u_lo=1.1, u_hi=3.2, stroke=0.5,
)  # fmt: skip


def make(improved: bool = False, **kw) -> IPDController:
    if improved:
        return ImprovedController(ImprovedParams(**{**BASE, **kw}))
    return IPDController(IPDParams(**{**BASE, **kw}))


def dac(u: float) -> int:
    # step 7: floor(m / K_DA + 0.5) in float32
    return int(np.floor(f32(u) * f32(1 / 2.44e-3) + f32(0.5)))


def test_hand_computed_first_step():
    c = make()
    c.init(1024)  # y = 1024/204.8 = 5 V exactly (x = 0.25 m); I = K_R y = 10
    assert c.I == f32(10.0) and c.y_prev == f32(5.0)
    a, b, flags = c.step(1024, 0.26)
    # r = f32(0.26)*20, e = r - 5 ~ 0.2; D = 0; I = 10 + 0.5 e; u = (I - 10) + 0 ~ 0.1
    r = f32(0.26) * f32(20.0)
    e = r - f32(5.0)
    ic = f32(10.0) + f32(0.5) * e
    u = (ic - f32(2.0) * f32(5.0)) + f32(0.0)
    assert c.u == u and c.I == ic
    assert_allclose(float(u), 0.1, atol=1e-6)
    assert (a, b, flags) == (dac(f32(1.5) + u), 0, 0)  # valve A: 1.5 + 0.1 V -> 656 counts
    assert a == 656


def test_second_step_derivative_on_measurement():
    c = make()
    c.init(1024)
    c.step(1024, 0.25)  # e = 0, u = 0: idle
    a, b, _ = c.step(1014, 0.25)  # the piston moved 10 counts towards -x
    # y = 1014 * 10/2048; t = y - 5; D = 0.5*0 - 1*t = +0.048828125; e = 5 - y = 0.048828125
    y = f32(1014) * f32(10 / 2048)
    t = y - f32(5.0)
    D = f32(0.5) * f32(0.0) - f32(1.0) * t
    e = f32(5.0) - y
    ic = f32(10.0) + f32(0.5) * e
    u = (ic - f32(2.0) * y) + D
    assert c.D == D and c.u == u
    assert_allclose(float(u), 0.0244140625 + 0.09765625 + 0.048828125, rtol=1e-6)
    assert (a, b) == (dac(f32(1.5) + u), 0)


def test_all_state_is_float32():
    c = make()
    c.init(900)
    for k in range(20):
        c.step(900 + k, 0.3)
    for v in (c.I, c.D, c.y_prev, c.u):
        assert isinstance(v, np.float32)


def test_saturation_and_anti_windup():
    c = make(n_stuck=STUCK_N_MAX)  # a held piston: the stuck-sensor fault after 2000 samples
    c.init(1024)
    a, _, _ = c.step(1024, 0.5)  # e = 5 V: candidate u = 2.5 > u_span = 3.2 - 1.5 = 1.7
    assert a == dac(3.2) == 1311  # limited to u_hi
    assert_allclose(float(c.u), 1.7, atol=1e-6)
    assert_allclose(float(c.I), 11.7, atol=1e-5)  # clamped: I = 10 + 2.5 - (2.5 - 1.7)
    for _ in range(200):  # the piston does not move: the integral must not wind up
        a, _, _ = c.step(1024, 0.5)
    assert a == 1311
    assert_allclose(float(c.I), 11.7, atol=1e-5)
    # a reference just below the position: the integral comes down at once (no windup)
    c.step(1024, 0.24)
    assert_allclose(float(c.I), 11.7 - 0.5 * 0.2, atol=1e-5)


def test_lower_limit_u_lo():
    c = make(u_co=0.5)
    c.init(1024)
    a, _, _ = c.step(1024, 0.2501)  # u tiny: 0.5 + u < u_lo = 1.1 -> limited to 1.1 V
    assert a == dac(1.1)


def test_dac_max_limits_counts():
    c = make(u_hi=4.9, dac_max=1500)
    c.init(1024)
    a, _, _ = c.step(1024, 0.5)
    assert a == 1500


def test_valve_switching_by_sign_of_action():
    c = make()
    c.init(1024)
    a, b, _ = c.step(1024, 0.24)  # e < 0 -> u < 0 -> valve B, A vented
    assert a == 0 and b == dac(f32(1.5) - c.u) and b > 0
    a, b, _ = c.step(1024, 0.27)  # I = 10 - 0.1 + 0.2: u = +0.1, valve A
    assert b == 0 and a > 0


def test_deadband_and_hysteresis():
    # c_i ~ 0, c_d = 0, a_d = 0: u = K_R (y0 - y) = 2 * 4.8828125 mV per count below 1024
    c = make(c_i=1e-12, c_d=0.0, a_d=0.0, deadband=0.05, hysteresis=0.05)
    c.init(1024)
    assert c.step(1024 - 8, 0.25)[:2] == (0, 0)  # u = 0.078 < u_db + u_hy = 0.1: idle
    assert c.step(1024 - 12, 0.25)[0] > 0  # u = 0.117 > 0.1: valve A on
    assert c.step(1024 - 7, 0.25)[0] > 0  # u = 0.068 >= u_db: A stays on (hysteresis)
    assert c.step(1024 - 3, 0.25)[:2] == (0, 0)  # u = 0.029 < u_db: idle, both vented
    assert c.step(1024 + 8, 0.25)[:2] == (0, 0)  # u = -0.078: inside the band
    assert c.step(1024 + 12, 0.25)[1] > 0  # u = -0.117: valve B


def test_direction_by_error_option():
    c = make(by_error=True, e_band=1e-3, e_hysteresis=0.5e-3)
    c.init(1024)
    assert c.step(1024, 0.25 + 1.2e-3)[:2] == (0, 0)  # |e| < 1.5 mm: idle
    assert c.step(1024, 0.25 + 2e-3)[0] > 0  # e > 1.5 mm: valve A


def test_integration_band_freezes_integral():
    c = make(e_band=1e-3)
    c.init(1024)
    c.step(1024, 0.2505)  # |e| = 0.5 mm <= 1 mm: I unchanged
    assert c.I == f32(10.0)
    c.step(1024, 0.252)  # 2 mm: integrates
    assert c.I > f32(10.0)


def test_bumpless_start():
    c = make()
    c.init(1234)
    x = 1234 / (20.0 * 204.8)
    a, b, flags = c.step(1234, x)
    assert (a, b, flags) == (0, 0, 0)
    assert abs(float(c.u)) < 1e-5


@pytest.mark.parametrize(
    "adc, ref, bit",
    [
        (1024, float("nan"), FAULT_REF),
        (1024, -0.01, FAULT_REF),
        (1024, 0.51, FAULT_REF),
        (0, 0.25, FAULT_ADC_RAIL),
        (4095, 0.25, FAULT_ADC_RAIL),
        (5000, 0.25, FAULT_ADC_RANGE),
        (-3, 0.25, FAULT_ADC_RANGE),
        (2200, 0.25, FAULT_ADC_RANGE),  # beyond stroke + 10 mm = 2088 counts
    ],
)
def test_faults_vent_and_latch(adc, ref, bit):
    c = make()
    c.init(1024)
    c.step(1024, 0.5)  # valve A active
    assert c.step(adc, ref) == (0, 0, bit)
    # sticky: a good sample afterwards still vents until init()
    assert c.step(1024, 0.3) == (0, 0, bit)
    c.init(1024)
    assert c.step(1024, 0.3)[2] == 0
    assert fault_text(bit)


def test_step_before_init_is_a_fault():
    c = make()
    assert c.step(1024, 0.25) == (0, 0, FAULT_NOT_INIT)


def test_from_project_uses_the_tuning_law():
    p = Project()
    cp = ControllerParams.from_project(p, loaded=False)
    ctl = p.controller(False)
    law = discrete_ipd(ctl.K_R, ctl.T_1, ctl.T_D, p.plant.T)
    assert_allclose([cp.K_R, cp.c_i, cp.a_d, cp.c_d], [law.K_R, law.c_i, law.a_d, law.c_d])
    assert cp.u_co == 1.85 and (cp.u_lo, cp.u_hi) == (1.1, 3.2)
    assert cp.dac_max == math.floor(5.0 / 2.44e-3) == 2049
    assert ControllerParams.from_project(p, loaded=True).u_co == 2.25


def test_bad_parameters_refused():
    with pytest.raises(UsageError, match="u_co"):
        ControllerParams(**{**BASE, "u_co": 3.5})
    with pytest.raises(UsageError, match="a_d"):
        ControllerParams(**{**BASE, "a_d": 1.0})


# ---------------------------------------------------------------- the improved law
# BASE: K_m = 20 V/m, 1/K_AD = 10/2048 V a count (0.244 mm); windows e_in 0.5 mm, e_out 1 mm,
# e_near 15 mm, e_far 20 mm, e_coast 3 mm (epid.laws.improved.law defaults);
# u_pre0 = u_co - pre_drop = 1.5 - 0.15 V; the extra preload (pre_gain / K_m) (|e| - e_pre)
# = 1.0 V/V (|e| - 0.005 V).
IMP = dict(improved=True, n_still=3, n_vent=2, n_pre=3, n_pulse=2, n_brake=2)
ONE = 1024 / (20.0 * 204.8)  # m, the position of ADC count 1024


def _extra(ref: float) -> np.float32:
    """pre_gain' (|e| - e_pre) at ADC 1024 (y = 5 V) in the controller's float32 order."""
    return f32(1.0) * ((f32(ref) * f32(20.0) - f32(5.0)) - f32(0.25e-3 * 20.0))


def test_improved_in_position_window_vents_and_holds_the_integral():
    c = make(**IMP)
    c.init(1024)
    ref = 1024 / (20.0 * 204.8) + 0.3e-3  # 0.3 mm above the piston: inside e_in
    outs = [c.step(1024, ref) for _ in range(4)]
    # I1: the first sample anchors the count, three more at rest -> HOLD (rule MOVE -> HOLD)
    assert c.mode == 1 and outs[-1] == (0, 0, 0)
    I_held = c.I
    for _ in range(50):  # I2: vented and the integral held while |e| <= e_out
        assert c.step(1024, ref) == (0, 0, 0)
    assert c.I == I_held
    # 0.9 mm still inside e_out = 1 mm (hysteresis); 1.2 mm leaves to CREEP
    assert c.step(1024, ref + 0.6e-3) == (0, 0, 0) and c.mode == 1
    c.step(1024, ref + 0.9e-3)
    assert c.mode == 2


def test_improved_creep_cycle_sequence_and_learning():
    c = make(**IMP)
    c.init(1024)
    ref = ONE + 3e-3  # 3 mm: near zone, outside the window
    seq = [c.step(1024, ref)[:2] for _ in range(3 + 1 + 2 + 3 + 2 + 2 + 2)]
    # MOVE for 3 samples (paper law: valve A at the offset), then CREEP starts
    assert all(a > 0 and b == 0 for a, b in seq[:3])
    assert c.mode == 2
    cyc = seq[4:]  # the first sample in CREEP was the transition (vented)
    assert cyc[0] == cyc[1] == (0, 0)  # n_vent = 2
    # decision: u_pre = u_learn + pre_gain' (|e| - e_pre) with u_learn = 1.35 V (I3)
    u_pre = f32(1.35) + _extra(ref)
    assert c.u_pre == u_pre
    assert cyc[2] == cyc[3] == cyc[4] == (dac(u_pre), 0)  # preload on A, n_pre = 3
    assert cyc[5] == cyc[6] == (dac(3.2), 0)  # pulse, n_pulse = 2
    assert cyc[7] == cyc[8] == (0, dac(3.2))  # brake with B, n_brake = 2
    assert cyc[9] == cyc[10] == (0, 0)  # vent of the next cycle
    # I4: the piston did not move, so the next decision raises u_learn by pre_up0 = 0.06 V
    # and the raise after it becomes pre_up_max = 0.08 V
    assert c.u_learn == f32(1.35)
    c.step(1024, ref)
    assert c.u_learn == f32(1.35) + f32(0.06) and c.u_up == f32(0.08)
    u_pre = c.u_pre
    # a pulse that moved the piston 20 counts (past the target: valve B next): u_learn is
    # the preload at which it would have moved one count, u_pre - 19 pre_slope
    for _ in range(8):  # a cycle: decision, 3 + 2 + 2, two vented samples, decision
        c.step(1024, ref)
    c.step(1024 + 20, ref)
    assert c.u_learn == u_pre - f32(19) * f32(0.0087)
    assert c.creep_dir == -1 and c.u_up == f32(0.04)


def test_improved_one_count_short_raises_by_pre_step():
    c = make(**IMP)
    c.init(1024)
    ref = ONE + 3e-3
    for _ in range(3 + 1 + 2 + 3 + 2 + 2 + 2):  # up to the second decision's sample
        c.step(1024, ref)
    c.step(1025, ref)  # one count toward the target, still short
    assert c.u_learn == f32(1.35) + f32(0.015) and c.u_up == f32(0.04)


def test_improved_preload_abort_brakes_and_limits_the_preload():
    c = make(**IMP, n_abort_from=1)
    c.init(1024)
    ref = ONE + 3e-3
    for _ in range(3 + 1 + 2 + 1):  # MOVE, transition, vent, decision (preload sample 0)
        c.step(1024, ref)
    u_pre = c.u_pre
    # I7: two counts toward the target during the preload: brake with B at once
    assert c.step(1026, ref)[:2] == (0, dac(3.2))
    assert c.u_cap == u_pre - f32(0.05) and c.skip == 1
    assert c.step(1026, ref)[:2] == (0, dac(3.2))  # the brake's second sample (n_brake 2)
    assert c.step(1026, ref)[:2] == (0, 0)  # then the vent
    c.step(1026, ref)
    c.step(1026, ref)  # the next decision: nothing learned, preload at most u_cap
    assert c.u_learn == f32(1.35) and c.skip == 0
    assert c.u_pre == min(f32(1.35) + _extra(ref) - f32(2 * 10 / 2048), c.u_cap)


def test_improved_relaunch_brake():
    c = make(**IMP)
    c.init(1024)
    ref = ONE + 17e-3  # 17 mm: beyond e_near = 15 mm, within e_far = 20 mm
    for _ in range(4):  # the I-PD drives, the piston stuck: I6 notes it (relaunch)
        a, b, _ = c.step(1024, ref)
        assert a > 0 and b == 0 and c.mode == 0
    assert c.relaunch == 1
    # it breaks loose and arrives within e_coast = 3 mm: brake with B, a creep cycle
    assert c.step(1024 + 60, ref)[:2] == (0, dac(3.2))  # 60 counts = 14.6 mm
    assert c.mode == 2 and c.creep_dir == 1 and c.skip == 1 and c.relaunch == 0
    assert c.u == 0


def test_improved_creep_zone_hysteresis():
    c = make(**IMP)
    c.init(1024)
    for _ in range(4):
        c.step(1024, ONE + 3e-3)
    assert c.mode == 2
    c.step(1024, ONE + 18e-3)  # beyond e_near, within e_far: stays in CREEP
    assert c.mode == 2
    c.step(1024, ONE + 21e-3)  # beyond e_far: the paper's I-PD (I5)
    assert c.mode == 0


def test_improved_far_error_runs_the_paper_law():
    imp, pap = make(**IMP), make()
    imp.init(1024), pap.init(1024)
    for ref in (0.3, 0.3, 0.31, 0.2, 0.2):  # |e| > e_near: steps 6-7 of the paper's law
        assert imp.step(1024, ref) == pap.step(1024, ref)
    assert imp.mode == 0


def test_each_controller_runs_only_its_own_rules():
    # the improved law's controller extends the paper's (issue 20): given the other law's
    # parameters, either refuses instead of running rules they were not made for
    with pytest.raises(TypeError, match="improved"):
        IPDController(ImprovedParams(**BASE))
    with pytest.raises(TypeError, match="paper"):
        ImprovedController(IPDParams(**BASE))
    assert type(make(improved=True)) is ImprovedController and type(make()) is IPDController


def test_improved_parameters_checked():
    # the law is the class (epid.laws.registry): a law= field is no more
    assert ImprovedParams.law == "improved" and IPDParams.law == "paper"
    assert ControllerParams is IPDParams  # epid 0.1's name of the paper's parameters
    with pytest.raises(TypeError, match="law"):
        IPDParams(**{**BASE, "law": "fuzzy"})
    with pytest.raises(UsageError, match="e_in < e_out < e_near < e_far"):
        ImprovedParams(**{**BASE, "e_in": 2e-3})
    with pytest.raises(UsageError, match="e_in < e_out < e_near < e_far"):
        ImprovedParams(**{**BASE, "e_far": 10e-3})
    with pytest.raises(UsageError, match="e_coast < e_near"):
        ImprovedParams(**{**BASE, "e_coast": 16e-3})
    with pytest.raises(UsageError, match="n_abort"):
        ImprovedParams(**{**BASE, "n_abort": 0})
    with pytest.raises(UsageError, match="n_pulse"):
        ImprovedParams(**{**BASE, "n_pulse": 0})


def test_the_paper_parameters_hold_only_the_paper_fields():
    # issue 10, part 6: ControllerParams had 47 fields, 23 of them the improved law's; the
    # paper's I-PD now has its 24 (23 fields and its law's name), the improved law extends it;
    # issue 23 added the stuck-sensor fault's three (n_stuck, t_stuck, F_stuck)
    from dataclasses import fields

    paper = {f.name for f in fields(IPDParams)}
    improved = {f.name for f in fields(ImprovedParams)}
    assert len(paper) == 26 and len(improved - paper) == 23 and paper < improved
    assert "e_in" not in paper and "n_pulse" in improved
    p = IPDParams.from_project(Project(), False)
    assert "e_in" not in p.float32_constants() and p.to_dict()["law"] == "paper"
    q = ImprovedParams.from_project(Project(), False)
    k = q.float32_constants()
    assert {key: v for key, v in k.items() if key in p.float32_constants()} == p.float32_constants()
    assert k["e_in"] == f32(0.5e-3 * q.K_m) and q.to_dict()["n_pulse"] == 4


# ------------------------------------------------------------ the stuck-sensor fault (issue 23)


def test_the_stuck_window_from_the_papers_drive():
    # hand derivation (epid.laws.common, "The stuck-sensor fault"): A slope = 1.767e-4 m^2 x
    # 0.22 MPa/V = 38.874 N/V; unloaded F_k = 35 + 38.874 (3.2 - 1.85) / 2 = 61.24 N, t_1 =
    # 0.01 + 0.15 ln(61.24 / 26.24) + sqrt(2 0.91 kg 0.2441 mm / 36.74 N) = 0.1406 s, N =
    # ceil(2 t_1 / 10 ms) = 29; loaded F_k = 44 + 38.874 x 0.475 = 62.47 N, t_1 = 0.01 +
    # 0.15 ln(62.47 / 18.47) + sqrt(2 4.71 kg 0.2441 mm / 31.67 N) = 0.2013 s, N = 41. The
    # adaptive law's F_k = (F_s + A slope (u_hi - u_dz)) / 2 = (44 + 87.47) / 2 = 65.73 N
    # loaded: 0.1841 s, N = 37 (unloaded 61.23 N: 29 again, u_co's force being F_s there)
    from epid.laws.registry import make_params

    proj = Project()
    for law, loaded, n, t_1, F_k in (
        ("paper", False, 29, 0.1406, 61.24), ("paper", True, 41, 0.2013, 62.47),
        ("improved", True, 41, 0.2013, 62.47), ("adaptive", False, 29, 0.1406, 61.23),
        ("adaptive", True, 37, 0.1841, 65.73),
    ):  # fmt: skip
        p = make_params(law, proj, loaded)
        assert p.n_stuck == n, (law, loaded)
        assert_allclose(p.t_stuck, t_1, atol=2e-4)
        assert_allclose(p.F_stuck, F_k, atol=0.01)
    assert stuck_samples(0.01, 0.15, 0.01, 1.0, 1e-4, 30.0, 30.0, 30.0)[0] == STUCK_N_MAX
    assert stuck_samples(1.0, 0.15, 0.01, 1.0, 1e-4, 30.0, 20.0, 60.0)[0] == STUCK_N_MIN


def test_the_stuck_fault_counts_drive_samples_without_a_count():
    c = make()  # n_stuck = 50 (STUCK_N_DEFAULT), u_stuck = (1.5 + 3.2) / 2 = 2.35 V
    assert c.params.n_stuck == 50 and c.params.dac_stuck == dac(2.35)
    c.init(1024)
    for k in range(50):  # full drive toward 0.5 m, the ADC frozen: 50 samples of drive
        a, b, f = c.step(1024, 0.5)
        assert a == 1311 and f == 0, k
    a, b, f = c.step(1024, 0.5)  # ... and the 51st step finds no count: vented
    assert (a, b, f) == (0, 0, FAULT_ADC_STUCK) and "frozen" in fault_text(f)
    assert c.step(1100, 0.3) == (0, 0, FAULT_ADC_STUCK)  # latched until init
    c.init(1024)
    assert c.step(1024, 0.5)[2] == 0
    # one count of motion restarts the count; so does a drive below u_stuck
    c.init(1024)
    for k in range(200):
        adc = 1024 + (k // 40)  # a count every 40 samples
        assert c.step(adc, 0.5)[2] == 0, k
    c = make()
    c.init(1024)
    for _ in range(200):  # a small push (u_c < 0.2 V above u_co, 1.5 V): not watched
        a, _, f = c.step(1024, 0.2501)
        assert 0 < a < dac(2.35) and f == 0


def _frozen_run(law: str, loaded: bool, proj: Project) -> tuple[float, int]:
    """The Python closed loop at mid-stroke; after 1 s the ADC freezes and the reference
    moves 100 mm: (the largest true position [m], the faults set)."""
    from epid.laws.registry import get
    from epid.sim.plant import Drive, SimConfig

    entry = get(law)
    c = entry.make_controller(entry.make_params(proj, loaded))
    x0 = 0.5 * proj.plant.stroke
    drive = Drive(proj, loaded=loaded, config=SimConfig(), x0=x0)
    frozen, x_max, flags = None, x0, 0
    for k in range(600):  # 6 s
        adc, _, _ = drive.measure()
        if k == 0:
            c.init(adc)
        if k >= 100:
            frozen = adc if frozen is None else frozen
        a, b, f = c.step(adc if frozen is None else frozen, x0 if k < 100 else x0 + 0.1)
        flags |= f
        drive.advance(a, b)
        x_max = max(x_max, drive.x)
    return x_max, flags


@pytest.mark.parametrize("loaded", [False, True], ids=["unloaded", "loaded"])
def test_a_frozen_adc_no_longer_drives_the_piston_into_the_end_stop(loaded):
    # before issue 23 every law drove the piston the 250 mm from mid-stroke into its end
    # stop (x = stroke) and set no fault; now the fault vents both valves. Simulated: the
    # I-PDs stop within 111 / 166 mm (unloaded / loaded), the adaptive law (its jumps'
    # drives counted over the jumps) within 102 / 119 mm
    from epid.laws.registry import names

    proj = Project()
    for law in names():
        x_max, flags = _frozen_run(law, loaded, proj)
        assert flags == FAULT_ADC_STUCK, law
        assert x_max < proj.plant.stroke - 0.02, (law, x_max)


def test_no_stuck_fault_on_the_papers_figure_8_experiment():
    # epid simulate square (the paper's Figure 8, 0.1 m steps every 4 s), both loads, every
    # law: no fault at all (the most drive samples without a count there are 13, of 29)
    from epid.laws.registry import names
    from epid.sim.closedloop import square
    from epid.sim.plant import SimConfig

    proj = Project()
    for law in names():
        for loaded in (False, True):
            tr = square(proj, loaded, SimConfig(), law=law).trajectory
            assert not np.any(tr.faults), (law, loaded)


def test_a_frozen_adc_is_caught_between_the_adaptive_laws_jumps():
    # a 25 mm bore (A = 4.909e-4 m^2): the adaptive law pushes a frozen piston in jumps of
    # at most 16 samples of full drive (a preload before, a brake after), fewer than its
    # n_stuck = 20; counting only consecutive samples it never set the fault (the demo's
    # chain found it), counting the drive since the last count it does within 60 steps
    from epid.codegen.check import stuck_scenarios
    from epid.laws.adaptive.law import AdaptiveController
    from epid.laws.registry import make_params

    proj = Project().updated("plant", {"A": 4.909e-4}, source="test")
    for loaded in (False, True):
        p = make_params("adaptive", proj, loaded)
        assert p.n_stuck == 20
        adc = 1024
        ref = float(f32(adc * p.count + 0.2 * p.stroke))
        c = AdaptiveController(p)
        c.init(adc)
        flags = [c.step(adc, ref)[2] for _ in range(60)]
        assert FAULT_ADC_STUCK in flags, loaded
        scen = stuck_scenarios(law_of(p), p, adc)
        assert len(scen) == 3 and all(flag >= 0 for _, _, _, flag in scen), scen[0][0]
