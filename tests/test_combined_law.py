"""The combined law (issue 19 part 2): the damping-optimum I-PD of [controller] drives a
long move (MOVE, its brake MBRK), the adaptive law's jumps end it.

The gains are the project's (what ``epid tune --save`` writes): they reach the parameters,
the C constants and the export's JSON; the adaptive law's export has none of them. On the
simulator the MOVE stage makes a long move and hands over; the C is bit-identical to the
Python reference in back-to-back (the closed loop and the law's sequences, MOVE and MBRK
covered), on the paper's project and on a CI rig, and faults strike in MOVE and MBRK.
"""

import re

import numpy as np
import pytest

from epid.codegen import check as chk
from epid.codegen.export import b2b_ops, export_c
from epid.laws.adaptive import c_values as cad
from epid.laws.adaptive import checks as law
from epid.laws.adaptive import sequences as seqs
from epid.laws.adaptive.combined import CombinedParams, move_gains
from epid.laws.adaptive.law import AdaptiveController
from epid.laws.adaptive.params import PH_MBRK, PH_MOVE
from epid.laws.registry import LAWS, law_of
from epid.params import Project
from epid.rigs.family import CI_SEEDS, rig
from epid.rigs.loop import experiment
from epid.sim.closedloop import run_loop, step_results
from epid.sim.plant import SimConfig
from tests.test_codegen import chk_ops
from tests.toolchains import need

P = Project()
# a dead-time-robust damping optimum of the paper's unloaded drive (D2 0.37, D3 = D4 =
# 0.25: sampled-loop phase margin about 47 deg with the 10 ms dead time), as `epid tune
# --save` would write it: the law must read whatever the project holds
ROBUST = {"K_R": 1.739, "T_1": 0.4576, "T_D": 0.1212}
PR = P.updated("controller.unloaded", ROBUST, source="epid tune --save (test)")


def test_the_registry_says_the_combined_law_runs_the_gains():
    entry = LAWS["combined"]
    assert entry.gains and not LAWS["adaptive"].gains
    assert entry.templates == LAWS["adaptive"].templates  # one C template, MOVE by #if
    assert entry.phases == ("HOLD", "PRE", "SUS", "BRK", "MOVE", "MBRK")


def test_the_gains_are_the_projects():
    assert move_gains(PR, False) == (1.739, 0.4576, 0.1212)
    assert move_gains(PR, True) == (0.98, 0.525, 0.109)  # [controller.loaded] untouched
    p = CombinedParams.from_project(PR, False, prior=[0.0] * 19)
    assert (p.K_R, p.T_1, p.T_D, p.law) == (1.739, 0.4576, 0.1212, "combined")
    k = p.float32_constants()
    # the discrete law of epid.tuning at T = 10 ms, N = 20
    T_f = 0.1212 / 20
    assert k["c_i"] == np.float32(1.739 * 0.01 / 0.4576)
    assert k["a_d"] == np.float32(T_f / (T_f + 0.01))
    assert k["c_d"] == np.float32(1.739 * 0.1212 / (T_f + 0.01))
    # Eq. 11's force of a volt: A K_p (the paper's 3.2e-4 m^2... as the project holds)
    assert k["F_u"] == np.float32(P.plant.A * P.pressure.K_p)
    assert k["u_span"] == np.float32(p.F_max / (P.plant.A * P.pressure.K_p))


@pytest.fixture(scope="module")
def exports():
    return {
        loaded: export_c(PR, loaded, "epid", date="2000-01-01", law="combined")
        for loaded in (False, True)
    }


def test_the_c_carries_the_gains_with_their_source(exports):
    ex, _ = exports[False]
    text = ex.files["epid_ctrl.c"]
    k = ex.params.float32_constants()
    found = dict(re.findall(r"static const float (\w+) = ([^;]+);", text))
    for name, (key, _ctype, _doc, _src) in cad.MOVE_NAMES.items():
        assert np.float32(float(found[name][:-1])) == k[key], name
    assert "from [controller.unloaded] K_R = 1.739 (epid tune --save (test)" in text
    assert "#define EPID_MOVE 1" in ex.files["epid_ctrl.h"]
    # the export's constants (its --json) hold K_R, T_1 and T_D
    c = ex.constants
    assert (c["K_R"], c["T_1"], c["T_D"]) == tuple(
        float(np.float32(v)) for v in (1.739, 0.4576, 0.1212)
    )
    # the adaptive law runs no gains: none in its C, MOVE compiled out
    ad, _ = export_c(PR, False, "epid", date="2000-01-01", law="adaptive", python_run=False)
    assert "K_R" not in ad.constants and "C_I =" not in ad.files["epid_ctrl.c"]
    assert "#define EPID_MOVE 0" in ad.files["epid_ctrl.h"]


def test_other_gains_change_the_export():
    other = PR.updated("controller.unloaded", {"K_R": 2.5}, source="t")
    ex, _ = export_c(other, False, "epid", law="combined", python_run=False)
    assert ex.constants["K_R"] == 2.5
    assert "from [controller.unloaded] K_R = 2.5 (t" in ex.files["epid_ctrl.c"]


def test_the_state_size_adds_the_move():
    p = CombinedParams.from_project(PR, False, prior=[0.0] * 19)
    # the adaptive law's 83 B before padding (test_adaptive_export) plus 4 floats and a
    # byte: 100 B (the footprint check measured the compiler's sizeof: 100 B)
    assert LAWS["combined"].state_size(p) == 100


def test_a_long_move_runs_the_ipd_then_the_jumps():
    # the paper's drive, 150 -> 350 mm and back: MOVE drives it (at most a few jumps after),
    # within 1 mm, and faster than the adaptive law's jumps
    n = 800
    ref = np.r_[[0.15], np.full(n, 0.35), np.full(n, 0.15)]
    cfg = SimConfig(seed=3)
    phases = []
    params = LAWS["combined"].make_params(PR, False)
    c = AdaptiveController(params)
    orig = c.step

    def step(adc, r):
        out = orig(adc, r)
        phases.append(c.phase)
        return out

    c.step = step  # type: ignore[method-assign]
    from epid.sim.plant import Drive

    d = Drive(PR, loaded=False, config=cfg, x0=0.15)
    xs = []
    for k in range(len(ref)):
        adc, _, _ = d.measure()
        if k == 0:
            c.init(adc)
        a, b, _f = c.step(adc, float(ref[k]))
        xs.append(d.x)
        d.advance(a, b)
    ph = np.array(phases)
    assert np.sum(ph == PH_MOVE) > 50 and np.any(ph == PH_MBRK)
    assert abs(xs[n] - 0.35) < 1e-3 and abs(xs[-1] - 0.15) < 1e-3
    comb = step_results(run_loop(PR, False, ref, cfg, x0=0.15, law="combined"))
    adap = step_results(run_loop(PR, False, ref, cfg, x0=0.15, law="adaptive"))
    for s in comb:
        assert s.overshoot <= 1e-3 and abs(s.steady_state_error) <= 1e-3
    assert max(s.settling_time for s in comb) < min(s.settling_time for s in adap)


def test_coverage_and_faults_name_move_and_mbrk():
    p = LAWS["combined"].make_params(PR, True)  # with the twin's prior
    cov = law.coverage(p, seqs.sequences(p))
    assert cov.missing == [], cov.text
    for key in ("MOVE", "MBRK", "move_brakes", "move_rests"):
        assert cov.counts[key] > 0, key
    # without the move-to-rest sequence nothing ends a MOVE at rest: the coverage says so
    bare = law.coverage(p, seqs.held_ops(p) + seqs.runaway_ops(p))
    assert "move_rests" in bare.missing
    labels = [s[0] for s in law.fault_scenarios(p)]
    assert not [x for x in labels if "not reached" in x]
    for ph in ("MOVE", "MBRK"):
        assert f"ref NaN in {ph}" in labels and f"ADC at 4095 in {ph}, latched" in labels


@pytest.mark.parametrize("loaded", [False, True])
def test_back_to_back_bit_exact(exports, loaded, tmp_path):
    need("make")
    ex, traj = exports[loaded]
    params = ex.params
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(params), params, chk_ops(ex))
    assert c.passed, c.figure
    assert c.values["match"] == 1.0 and c.values["max_diff"] == 0
    assert c.values["modes_missing"] == [] and c.values["modes"]["MOVE"] > 0


def test_back_to_back_bit_exact_on_a_rig(tmp_path):
    need("make")
    r = rig(CI_SEEDS[3])
    exp, cfg = experiment(r, False)
    proj = r.project().updated("controller.unloaded", ROBUST, source="t")
    ex, traj = export_c(proj, False, "epid", experiment=exp, plant_config=cfg, law="combined")
    params = ex.params
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(params), params, b2b_ops(proj, traj, params))
    assert c.passed, c.figure
    assert c.values["match"] == 1.0 and c.values["modes"]["MOVE"] > 0
