"""epid.sim.reach: the smallest move from rest, the accuracy to expect and the warning."""

from __future__ import annotations

import json

import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.laws.adaptive.params import KNOTS, AdaptiveParams
from epid.params import Project
from epid.sim import reach as rc

COUNT = 1.0 / (20.0 * 204.8)  # m, one ADC count of Table 1's chain (K_m 20 V/m, K_AD 204.8)

#: A drive that cannot reach 1 mm: a steep Stribeck drop (F_c / F_s = 0.55, F_s 50 N, the
#: rig family's ends) and a slow valve (T_p 0.3 s, 25 ms dead time: the family's ends).
SLOW_STEEP = """
[pressure]
T_p = 0.3
theta = 0.025

[friction.unloaded]
F_s = 50.0
F_c = 27.5
"""


def slow_steep() -> Project:
    p = Project().updated("pressure", {"T_p": 0.3, "theta": 0.025}, source="test")
    return p.updated("friction.unloaded", {"F_s": 50.0, "F_c": 27.5}, source="test")


def test_accuracy_is_the_give_up_rule_plus_half_a_count():
    # hand: a 1.8 mm smallest move, give_f 0.8: the law jumps across an error e when the
    # landing 1.8 - e is nearer than 0.8 e, i.e. e > 1.8 / 1.8 = 1 mm; it keeps 1 mm, and
    # the count rounds by half a count more
    assert_allclose(rc.accuracy_of(1.8e-3, COUNT, 0.8), 1e-3 + COUNT / 2, rtol=1e-12)
    # a drive whose smallest move is one count: 1/1.8 + 1/2 = 1.0556 counts
    assert_allclose(rc.accuracy_of(COUNT, COUNT, 0.8), COUNT * (1 / 1.8 + 0.5), rtol=1e-12)


def _fake_twin(monkeypatch, jumps):
    """Make every jump of the twin ``jumps(u)`` [m] (the definition, without the sim)."""
    calls = []

    def jump(self, u):
        calls.append(float(u))
        return jumps(float(u))

    monkeypatch.setattr(rc._Twin, "__init__", lambda self, p, consts=None: None)
    monkeypatch.setattr(rc._Twin, "jump", jump)
    return calls


def test_a_cliff_of_the_table_is_the_laws_smallest_move(monkeypatch):
    """J(u): creep below u = 3.77, 1.2 mm from there, 8 mm at the knot u = 4."""
    p = AdaptiveParams.from_project(Project(), False, prior=[0.0] * len(KNOTS))

    def jumps(u):
        return 8e-3 if u >= 4.0 else (1.2e-3 if u >= 3.77 else 1e-5 * u)

    calls = _fake_twin(monkeypatch, jumps)
    m = rc.smallest_move(p)
    # the knots are scanned up to the first that moves a count (4.0: KNOTS[11]); the
    # segment 3.5 .. 4.0 rises 8 - 0.035 mm > 2 allow = 1 mm: a cliff, which the law uses
    # at its ends only, so its smallest move is the knot's 8 mm
    assert calls[:12] == list(KNOTS[:12])
    assert (m.step, m.step_knob) == (8e-3, 4.0)
    # the drive's own smallest jump: 6 bisections of 3.5 .. 4.0 end at the first multiple
    # of 0.5/64 = 0.0078125 at or above 3.77: 3.5 + 35 x 0.0078125 = 3.7734375
    assert m.knob == 3.7734375 and m.slip == 1.2e-3
    assert_allclose(m.creep, 1e-5 * (3.7734375 - 0.0078125), rtol=1e-12)


def test_without_a_cliff_the_law_reaches_the_drives_smallest_move(monkeypatch):
    """J(u) = 0.8 mm per sample of knob: the segment 0.25 .. 0.5 mm is no cliff."""
    p = AdaptiveParams.from_project(Project(), False, prior=[0.0] * len(KNOTS))
    _fake_twin(monkeypatch, lambda u: 0.8e-3 * u)
    m = rc.smallest_move(p)
    # first knot at a count: 0.5 (0.4 mm); below it 0.0 (0 mm): 0.4 mm < 1 mm, no cliff;
    # bisection of 0 .. 0.5 ends at the first multiple of 0.5/64 with 0.8 mm u >= COUNT
    k = 0.5 / 64
    u = k * -(-COUNT / 0.8e-3 // k)
    assert_allclose(m.knob, u, rtol=1e-12)
    assert m.step == m.slip and m.step_knob == m.knob
    assert_allclose(m.step, 0.8e-3 * u, rtol=1e-12)


def test_the_prediction_on_the_paper_drive_is_the_twins_prior():
    """The jump at the first knot of the table is the one the law's prior holds
    (epid.laws.twin.jump_prior, the export's own simulation of the same jumps)."""
    from epid.laws.registry import make_params

    prior = make_params("adaptive", Project(), False).prior  # the registry adds the prior
    r = rc.reach(Project(), False)
    i = list(KNOTS).index(r.knob)
    assert_allclose(r.step, prior[i], rtol=1e-12)
    assert prior[i - 1] < COUNT <= prior[i] and prior[i] - prior[i - 1] > 1e-3  # a cliff
    # unloaded: knot 1.75 moves 1.27 mm (the prior's printed value, README), so 0.83 mm
    assert r.knob == 1.75
    assert_allclose(r.step, 1.267e-3, atol=2e-6)
    assert_allclose(r.accuracy, r.step / 1.8 + COUNT / 2, rtol=1e-12)
    assert not r.exceeds and r.levers == () and r.warning() is None


def test_a_slow_valve_and_a_steep_drop_cannot_reach_1mm():
    r = rc.reach(slow_steep(), False)
    assert r.accuracy > 1e-3 and r.exceeds
    assert r.step >= r.slip >= COUNT
    assert {lv.name for lv in r.levers} == {"supply", "valve", "bias"}
    valve = next(lv for lv in r.levers if lv.name == "valve")
    assert valve.accuracy < r.accuracy  # a faster valve helps this drive
    w = r.warning()
    assert w.startswith("reach (unloaded): this drive is expected to end moves up to ")
    assert "a valve 30 % faster (T_p 300 -> 210 ms, dead time 25 -> 17 ms)" in w


@pytest.fixture
def steep_project(tmp_path):
    path = tmp_path / "epid.toml"
    path.write_text(SLOW_STEEP, encoding="utf-8")
    return path


def test_tune_and_export_c_warn_when_the_rig_cannot_reach_the_tolerance(steep_project, tmp_path):
    runner = CliRunner()
    r = runner.invoke(app, ["tune", "--project", str(steep_project)])
    assert r.exit_code == 0, r.output
    assert "what this rig can reach (unloaded, adaptive law" in r.stdout
    assert "epid: warning: reach (unloaded): this drive is expected to end moves up to" in r.stderr
    r = runner.invoke(app, ["tune", "--project", str(steep_project), "--json"])
    d = json.loads(r.stdout)
    assert d["reach"]["exceeds"] is True and d["reach"]["accuracy"] > 1e-3
    assert d["units"]["reach.accuracy"] == "m"
    out = tmp_path / "c"
    r = runner.invoke(app, ["export-c", "--project", str(steep_project), "--out", str(out),
                            "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "epid: warning: reach (unloaded): this drive is expected to end moves up to" in r.stderr
    d = json.loads(r.stdout)
    assert d["reach"]["exceeds"] is True
    text = (out / "README.md").read_text(encoding="utf-8")
    assert "## What this rig can reach" in text and "**more than [target] tolerance" in text


def test_the_paper_drive_is_not_warned_of(tmp_path):
    runner = CliRunner()
    path = tmp_path / "epid.toml"
    path.write_text("", encoding="utf-8")
    r = runner.invoke(app, ["tune", "--loaded", "--project", str(path)])
    assert r.exit_code == 0, r.output
    assert "reach (loaded)" not in r.stderr
    assert "[target] tolerance" in r.stdout and "EXCEEDED" not in r.stdout


def test_the_identification_cache_does_not_hash_this_module(monkeypatch):
    """epid.rigs.identify.CHAIN_EXCLUDE: editing epid/sim/reach.py keeps the rigs' cache."""
    from epid.rigs import identify as rigfamily
    from epid.rigs.family import rig

    r = rig(1000)
    key = rigfamily.chain_hash(r)
    monkeypatch.setattr(rigfamily, "CHAIN_EXCLUDE", ())
    assert rigfamily.chain_hash(r) != key  # the module is under sim/, which is hashed


def test_a_drive_the_adaptive_law_refuses_is_not_predicted_and_says_why(tmp_path):
    path = tmp_path / "epid.toml"
    path.write_text("[pressure]\ntheta = 0.05\n", encoding="utf-8")  # > 4 samples of T
    r = CliRunner().invoke(app, ["tune", "--project", str(path), "--json"])
    assert r.exit_code == 0, r.output
    assert "reach" not in json.loads(r.stdout)
    assert "epid: reach: not predicted (adaptive law: the valve dead time theta = 50 ms" in r.stderr


def test_the_report_says_it_and_carries_the_warning(tmp_path):
    from epid.chain import ChainResult
    from epid.chain.summary import build_report

    rep = build_report(ChainResult(tmp_path, slow_steep()))
    said = [c for c in rep.summary.controllers if c.text.startswith("Predicted reach")]
    assert (
        len(said) == 1 and said[0].ok is False and "MORE than the tolerance 1.00 mm" in said[0].text
    )
    assert any(n.startswith("reach (unloaded): this drive is expected to end") for n in rep.notes)
