"""Tests of the rig family (epid.rigs.family), its chain (epid.rigs.identify), its closed loop
(epid.rigs.loop) and its statistics (epid.rigs.stats); issue 10, parts 1 and 2."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epid.params import Plant, Project
from epid.rigs import identify as rigfamily
from epid.rigs.evaluate import evaluate
from epid.rigs.family import (
    CI_SEEDS,
    DESIGN_SEEDS,
    MARGIN,
    RANGES,
    VALIDATION_SEEDS,
    Rig,
    move_plan,
    rig,
)
from epid.rigs.identify import chain_hash, identify_rig, user_project
from epid.rigs.loop import HOLD, LawSpec, experiment, moves_of, run_c, run_python
from epid.rigs.stats import (
    COUNT,
    IDENT_QUANTITIES,
    MoveRecord,
    RigFailure,
    error_stats,
    identification_errors,
    summarise,
)
from epid.sim.experiments import STEP_LEVELS, step_levels
from epid.valve import Curve

# ------------------------------------------------------------------------- the generator


def test_seed_ranges_are_disjoint():
    d, v, c = set(DESIGN_SEEDS), set(VALIDATION_SEEDS), set(CI_SEEDS)
    assert not (d & v or d & c or v & c)
    assert len(v) >= 100 and len(c) == 10


def test_rigs_lie_inside_the_issues_ranges_and_repeat():
    rigs = [rig(s) for s in range(400)]
    for r in rigs:
        for key, (lo, hi, _) in RANGES.items():
            if key == "loaded_ratio":
                assert 1.1 <= r.F_s_loaded / r.F_s <= 1.4
            elif key != "valve_delay":
                assert lo <= getattr(r, key) <= hi, (r.seed, key)
        assert r.valve_delay * 1e3 == round(r.valve_delay * 1e3) and 0 <= r.valve_delay <= 0.025
        assert r.push_margin() >= MARGIN
    assert rig(17) == rig(17) and rig(17) != rig(18)
    # uniform draws: each range is covered to within 10 % of its ends by 400 rigs
    for key in ("m_p", "F_s", "T_p", "K_p", "u_dz", "width"):
        lo, hi, _ = RANGES[key]
        v = np.array([getattr(r, key) for r in rigs])
        assert v.min() < lo + 0.1 * (hi - lo) and v.max() > hi - 0.1 * (hi - lo)
    delays = {round(r.valve_delay * 1e3) for r in rigs}
    assert {0, 25} <= delays
    # the redraw rule rejects a few per cent (module docstring: about 6 %)
    redrawn = sum(r.redraws for r in rigs)
    assert 0.02 < redrawn / (redrawn + len(rigs)) < 0.12


def test_a_rig_is_a_consistent_set_of_truths():
    r = rig(1003)
    p = r.project()
    # the valve: one slope for the lag and the curve; usable range = linear range
    assert p.valve.slope == p.pressure.K_p == r.K_p
    assert p.pressure.theta == r.valve_delay == r.config().valve_delay
    c = Curve.from_valve(p.valve)
    assert (p.valve.u_lo, p.valve.u_hi) == c.linear_range
    assert_allclose(p.valve.u_lo, r.u_dz + 0.15)  # knee_lo stays the epid default
    assert_allclose(p.valve.u_hi, r.u_dz + r.p_sat / r.K_p - 0.05)
    # u_co: the static equivalent of F_s (A f(u_co) = F_s)
    for loaded, F_s in ((False, r.F_s), (True, r.F_s_loaded)):
        fr = p.friction(loaded)
        assert_allclose(p.plant.A * c.rising(fr.u_co), F_s, rtol=1e-12)
        assert_allclose(fr.F_c, r.F_c_ratio * F_s)
    # everything else is the paper's
    paper = Plant()
    for key in ("A", "V", "p_s", "K_m", "K_AD", "K_DA", "T", "stroke"):
        assert getattr(p.plant, key) == getattr(paper, key)
    assert p.transducer == Project().transducer
    assert r.config(seed=3).valve_delay == r.valve_delay and r.config(seed=3).seed == 3
    assert r.describe().startswith("rig 1003: m_p ") and "\n" not in r.describe()
    assert set(r.units()) >= {"m_p", "F_s_loaded", "valve_delay", "seed"}


def test_move_plan():
    t = move_plan(1000)
    assert t[:2] == (0.35, 0.15) and len(t) == 10 and move_plan(1000) == t
    sizes = np.abs(np.diff((0.15, *t)))[2:]
    assert np.all(sizes >= 3e-3 - 5e-5) and np.all(sizes <= 0.2 + 5e-5)
    assert all(0.025 <= x <= 0.475 for x in t)
    # one size in each of the 8 log strata of 3-200 mm
    strata = np.floor(8 * np.log(sizes / 3e-3) / np.log(0.2 / 3e-3) + 1e-9)
    assert sorted(np.clip(strata, 0, 7).astype(int).tolist()) == list(range(8))
    assert move_plan(1001) != t


def test_step_levels_map_the_paper_staircase():
    assert step_levels() == list(STEP_LEVELS)  # the default is the paper's, exactly
    lv = step_levels(1.4, 2.6)
    assert_allclose([lv[0], max(lv)], [1.4, 2.6])
    assert_allclose(np.diff(lv), np.diff(STEP_LEVELS) * 1.2 / 1.9)


# ------------------------------------------------------------------------- the chain

# Tolerances of the identification on the rigs: the largest error over 170 rigs (seeds
# 0-59, 1000-1099 by bench_rigs.py, 5000-5009), then some room. Biased ones, and why:
# - valve width: +3.5 mV mean, up to 9.9 mV (rig 1011, T_p 0.30 s); the sweep's 0.4 s hold
#   is not quasi-static for a slow valve: the lag shifts the rising branch right and the
#   falling branch left by about rate x T_p each (rate 0.025 V/s);
# - T_p: -1.2 % mean, up to -6.2 % (rig 1011), worse for a large T_p: fit-step applies the
#   project's (too wide) play to the command; on rig 53 the truth's width gives -0.8 %
#   instead of -4.6 %;
# - K_p: +1.1 % mean, up to +2.3 % (also without noise); theta: -2.0 ms mean, up to -6 ms;
# - F_s, u_co: +0.5 % and +6 mV mean (the detected onset is a little late on the ramp).
TOL = {"T_p": 0.08, "K_p": 0.03, "slope": 0.01, "p_sat": 0.005, "F_s": 0.02}
TOL_V = {"u_dz": 0.015, "width": 0.015, "u_co": 0.02, "theta": 0.008}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("rigcache")


@pytest.fixture(scope="module")
def identified(cache):
    return {s: identify_rig(rig(s), cache=cache) for s in (5007, 5009)}


def test_the_chain_recovers_the_truths(identified):
    for seed, ident in identified.items():
        r = rig(seed)
        assert ident.ok, ident.error
        p, t = ident.project, r.project()
        assert_allclose(p.pressure.T_p, r.T_p, rtol=TOL["T_p"])
        assert_allclose(p.pressure.K_p, r.K_p, rtol=TOL["K_p"])
        assert_allclose(p.valve.slope, r.K_p, rtol=TOL["slope"])
        assert_allclose(p.valve.p_sat, r.p_sat, rtol=TOL["p_sat"])
        assert_allclose(p.valve.u_dz, r.u_dz, atol=TOL_V["u_dz"])
        assert_allclose(p.valve.width, r.width, atol=TOL_V["width"])
        assert_allclose(p.pressure.theta, r.valve_delay, atol=TOL_V["theta"])
        for loaded in (False, True):
            assert_allclose(p.friction(loaded).F_s, t.friction(loaded).F_s, rtol=TOL["F_s"])
            assert_allclose(p.friction(loaded).u_co, t.friction(loaded).u_co, atol=TOL_V["u_co"])
        # what was not identified stays the default, the masses are the user's
        assert (p.plant.m_p, p.plant.m_L) == (r.m_p, r.m_L)
        assert p.plant.k_f == Plant().k_f and p.friction(False).v_s == 0.02
        assert p.source("controller.loaded", "K_R").startswith("epid tune --loaded")
        assert p.source("valve", "width").startswith("epid hysteresis sweep.csv")


def test_the_chain_records_adaptations_and_saves_a_low_F_s(identified):
    # rig 5007's F_s (23.5 N) is below the old absolute default F_c = 24.5 N, which made
    # breakaway --save refuse it (issue 10); the save goes through (F_c follows 0.7 F_s
    # while it is not set), and breakaway also saves F_c from the run-away: with the
    # default k_f 65 N s/m against the rig's 106 it is high by about 41 N s/m times the
    # run-away speed, within its reported interval
    r = rig(5007)
    assert r.F_s < 24.5
    p = identified[5007].project
    for loaded in (False, True):
        fr = p.friction(loaded)
        section = f"friction.{'loaded' if loaded else 'unloaded'}"
        assert p.source(section, "F_c").startswith("epid breakaway")
        assert r.F_c_ratio * fr.F_s < fr.F_c < fr.F_s
    # the paper's staircase leaves this valve's usable range: the step was adapted
    assert any(n.startswith("adapted: step staircase") for n in identified[5007].notes)


def test_a_failing_step_is_the_rigs_outcome():
    # a valve too weak to break the loaded slider away, even with the other one vented
    weak = dataclasses.replace(rig(5001), F_s_loaded=90.0)
    ident = identify_rig(weak)
    assert not ident.ok and ident.project is None
    assert ident.failed_step == "breakaway --loaded"
    assert "ramp_loaded.csv" in ident.error
    assert any("opposite valve vented" in n for n in ident.notes)


def test_the_cache_is_keyed_by_the_rig_and_the_code(cache, identified, monkeypatch):
    r = rig(5007)
    first = identified[5007]
    assert not first.cached and first.seconds > 0
    again = identify_rig(r, cache=cache)
    assert again.cached and again.project == first.project and again.notes == first.notes
    assert len(list(cache.glob("rig-5007-*.toml"))) == 1
    other = dataclasses.replace(r, T_p=r.T_p * 1.01)
    assert chain_hash(other) != chain_hash(r)
    # the key covers whole packages: without identify/ (the step fit's package) it differs
    key = chain_hash(r)
    monkeypatch.setattr(rigfamily, "CHAIN_SOURCES",
                        tuple(x for x in rigfamily.CHAIN_SOURCES if x != "identify"))  # fmt: skip
    assert chain_hash(r) != key
    assert user_project(r).source("plant", "m_p").startswith("weighed by the user")


# ------------------------------------------------------------------------ the closed loop


def test_c_and_python_closed_loops_agree_bit_for_bit(identified):
    r = rig(5009)
    p = identified[5009].project
    spec = LawSpec.of("improved")
    c = run_c(r, p, spec, loaded=True)
    py = run_python(r, p, spec, loaded=True)
    exp, cfg = experiment(r, True)
    assert len(c.t) == 1 + len(exp.targets) * round(HOLD[True] / 0.01)
    assert cfg.valve_delay == r.valve_delay
    assert np.array_equal(c.dac_a, py.dac_a) and np.array_equal(c.dac_b, py.dac_b)
    assert np.array_equal(c.x, py.x)  # the ADC counts
    assert_allclose(c.x_true, py.x_true, atol=1e-12)
    mc, mp = moves_of(r, "improved", True, c), moves_of(r, "improved", True, py)
    # the same moves; settling times to rounding (the C prints t with 6 decimals)
    assert len(mc) == 10
    for a, b in zip(mc, mp, strict=True):
        assert dataclasses.replace(a, settling_time=0.0) == dataclasses.replace(b, settling_time=0)
        assert (a.settling_time is None) == (b.settling_time is None)
        if a.settling_time is not None:
            assert_allclose(a.settling_time, b.settling_time, atol=1e-9)
    assert_allclose([m.size for m in mc[:2]], [0.2, 0.2])


def test_evaluate_runs_the_family(cache, identified):
    res = evaluate([5007], laws=("paper", LawSpec("paper", (("deadband", 0.05),))),
                   loads=(False,), cache=cache, backend="python")  # fmt: skip
    assert res.laws == ("paper", "paper (deadband=0.05)")
    assert res.outcomes[0].identified.cached
    s = res.summary("paper", False)
    assert (s.rigs, s.moves) == (1, 10) and s.failures == ()
    assert res.summary("paper (deadband=0.05)", False).moves == 10
    assert s.worst[0].seed == 5007 and s.worst[0].text.startswith("rig 5007")
    assert [seed for seed, _ in res.adaptations()] == [5007]


# ------------------------------------------------------------------------- statistics


def _rec(seed, size, overshoot, err, settle, quiet=1.0, loaded=False):
    return MoveRecord(seed, "law", loaded, 0.25, size, overshoot, err, settle, quiet)


def test_summary_statistics_on_hand_made_moves():
    mm = 1e-3
    recs = [
        _rec(1, 0.2, 0.0, 0.1 * mm, 1.0),  # within 1 mm and one count
        _rec(1, 0.2, 0.5 * mm, -0.9 * mm, 1.4),  # within 1 mm, not one count
        _rec(1, 0.01, 1.2 * mm, 0.2 * mm, None, quiet=0.5),  # overshoot > 1 mm
        _rec(2, 0.2, 0.0, 3.0 * mm, None, quiet=0.0),  # settled 3 mm away
        _rec(2, 0.05, 0.0, -COUNT, 0.6),  # exactly one count: within it
        _rec(3, 0.2, 0.0, 0.0, 2.0, loaded=True),  # another load: ignored
    ]
    fails = [RigFailure(4, "fit-step", "no steps")]
    s = summarise("law", False, recs, fails, {1: "rig one", 2: "rig two"}, n_worst=2)
    assert (s.rigs, s.moves) == (2, 5)
    assert_allclose(s.within_1mm, 3 / 5)  # moves 1, 2 and 5
    assert_allclose(s.within_count, 3 / 5)  # 0.1 mm, 0.2 mm and one count
    # |errors| 0.1, 0.9, 0.2, 3.0, 0.244 mm: median 0.244 mm; p95 by linear interpolation
    assert_allclose(s.settled_median, COUNT)
    assert_allclose(s.settled_p95, np.percentile([0.1, 0.9, 0.2, 3.0, COUNT * 1e3], 95) * mm)
    # settling: 1.0, 1.4, inf, inf, 0.6 -> median 1.4 s; the 200 mm moves 1.0, 1.4, inf
    assert s.settling_median == 1.4 and s.settling_median_200 == 1.4
    assert_allclose(s.settled_2pct, 3 / 5)
    assert_allclose(s.quiet, 3 / 5)
    # worst: rig 1 has 2 of 3 within 1 mm, rig 2 has 1 of 2: rig 2 first
    assert [w.seed for w in s.worst] == [2, 1] and s.worst[0].text == "rig two"
    assert_allclose(s.worst[0].worst, 3.0 * mm)
    assert s.failures == tuple(fails)
    assert s.row().startswith("| law | unloaded | 2 | 5 | 60.0 | 60.0 | 0.24 |")
    assert set(s.units()) >= {"settled_median", "settling_median_200", "worst.worst"}
    # more than half never settle: the median is None ("not settled")
    slow = summarise("law", False, [_rec(1, 0.2, 0, 0, None)] * 2 + [_rec(1, 0.2, 0, 0, 1.0)])
    assert slow.settling_median is None and "not settled" in slow.row()
    with pytest.raises(ValueError, match="no moves"):
        summarise("other", False, recs)
    assert math.isfinite(s.settled_p95)


def test_rig_dataclass_round_trips():
    r = rig(5)
    assert Rig(**r.to_dict()) == r


def test_export_c_takes_the_truth_as_its_plant(identified):
    # the controller's constants from the identified project, the plant's from the truth
    from epid.codegen.export import c_float, export_c

    r = rig(5009)
    p = identified[5009].project
    exp, cfg = experiment(r, False)
    ex, traj = export_c(p, False, "epid", experiment=exp, plant=r.project(), plant_config=cfg,
                        python_run=False, law="paper")  # fmt: skip
    assert traj is None
    plant, ctrl = ex.files["epid_plant.c"], ex.files["epid_ctrl.c"]
    # the C plant holds the friction per direction (F_S_P towards +x; symmetric rigs)
    assert f"F_S_P = {r.F_s!r};" in plant and f"F_S_P = {p.friction(False).F_s!r};" not in plant
    u_co = ex.params.u_co
    assert u_co == p.friction(False).u_co != r.project().friction(False).u_co
    # the valve delay of the rig: a ring buffer of delay / dt + 1 entries
    n_buf = round(r.valve_delay / 1e-3) + 1
    assert f"EPID_PLANT_NBUF {n_buf} " in ex.files["epid_plant.h"]
    assert f"SEED = {cfg.seed}u" in ex.files["sil_main.c"]
    assert f"U_CO = {c_float(u_co)};" in ctrl


def test_identification_errors_against_the_truths():
    r = rig(5003)
    # the truth itself has no error
    assert all(v == 0.0 for v in identification_errors(r, r.project()).values())
    t = r.project()
    off = dataclasses.replace(
        t,
        pressure=dataclasses.replace(t.pressure, T_p=1.1 * r.T_p, theta=r.valve_delay - 2e-3),
        valve=dataclasses.replace(t.valve, width=r.width + 0.01),
    )
    e = identification_errors(r, off)
    assert_allclose([e["T_p"], e["theta"], e["width"]], [0.1, -2e-3, 0.01], atol=1e-12)
    assert e["K_p"] == 0.0 and set(e) == set(IDENT_QUANTITIES)
    stats = {s.quantity: s for s in error_stats({1: e, 2: identification_errors(r, t)})}
    # T_p errors 0.1 and 0: mean 0.05, sd 0.05, largest 0.1 on rig 1
    st = stats["T_p"]
    assert_allclose([st.mean, st.sd, st.max_abs], [0.05, 0.05, 0.1]) and st.seed == 1
    assert st.row() == "| T_p | % | +5.00 | 5.00 | 10.00 | 1 |"
    assert stats["theta"].row() == "| theta | ms | -1.00 | 1.00 | 2.00 | 1 |"
    assert error_stats({}) == []


def test_moves_of_reports_the_piston_beside_the_reading():
    """A piston that rests 0.1 mm from its target while the ADC reading, with noise, strays
    one and a half counts: the reading's move misses a count, the piston's is within it (and
    the summary carries both shares)."""
    from types import SimpleNamespace

    from epid.rigs.loop import moves_of
    from epid.rigs.stats import COUNT
    from epid.sim.closedloop import Trajectory

    t = np.arange(0.0, 4.0, 0.01)
    x_ref = np.where(t < 1.0, 0.15, 0.16)
    x_true = np.where(t < 1.2, 0.15, 0.16 + 1e-4)  # rests 0.1 mm past the target
    x = x_true.copy()
    x[-10] += 1.5 * COUNT  # one noisy sample in the last 0.5 s
    z = np.zeros_like(t)
    traj = Trajectory(t=t, x_ref=x_ref, x=x, x_true=x_true, dac_a=z, dac_b=z, u_a=z, u_b=z,
                      u_c=z, up_a=z, up_b=z, faults=z)  # fmt: skip
    (rec,) = moves_of(SimpleNamespace(seed=7), "law", False, traj)
    assert_allclose(rec.settled_error, 1e-4 + 1.5 * COUNT)
    assert_allclose(rec.true_settled_error, 1e-4)
    assert_allclose(rec.true_overshoot, 1e-4)
    assert not rec.within_count and rec.true_within_count and rec.true_within_1mm
    s = summarise("law", False, [rec])
    assert (s.within_count, s.true_within_count, s.true_within_1mm) == (0.0, 1.0, 1.0)
    assert s.row().endswith("| 100.0 | 100.0 |")
    # a record without a true position leaves the piston's shares out, not as zero
    bare = summarise("law", False, [_rec(1, 0.2, 0.0, 0.0, 1.0)])
    assert bare.true_within_count is None and bare.row().endswith("| - | - |")
