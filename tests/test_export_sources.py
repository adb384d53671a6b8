"""The exported C README's sources come from the project's [sources] (issue 22 point 7b):
each row names where each of its values came from, never a fixed text.

Truth: the project's own ``source()`` of every key (epid.params); the rows are from the
laws' ``readme_rows`` (epid.laws.adaptive.checks, epid.laws.paper.c_values).
"""

from __future__ import annotations

import pytest

from epid.laws.registry import get, make_params, resolve
from epid.params import Project
from epid.provenance import sources_of

BRK = "epid breakaway --loaded data/ramp_loaded.csv"
FRI = "epid friction data/friction.csv"


def _rows(law, project, loaded):
    params = make_params(law, project, loaded)
    return {q: src for q, _v, src in resolve(get(law).readme)(project, loaded, params)}


def _identified():
    """F_s by breakaway, F_c by friction, the valve range by hysteresis (loaded case)."""
    p = Project().updated("friction.loaded", {"F_s": 44.0, "u_co": 2.1}, BRK)
    p = p.updated("friction.loaded", {"F_c": 25.0}, FRI)
    return p.updated("valve", {"u_lo": 1.1, "u_hi": 3.2}, "epid hysteresis data/sweep.csv")


def test_sources_of_one_or_several():
    p = _identified()
    sec = "friction.loaded"
    assert sources_of(p, ("F_s", sec, "F_s"), ("u_co", sec, "u_co")) == p.source(sec, "F_s")
    both = sources_of(p, ("F_s", sec, "F_s"), ("F_c", sec, "F_c"))
    assert both.startswith(f"F_s: {BRK}") and f"; F_c: {FRI}" in both


def test_adaptive_readme_credits_F_c_to_friction_and_the_mass_to_its_sources():
    p = _identified()
    rows = _rows("adaptive", p, loaded=True)
    # F_c came from friction, not from the breakaway run that gave F_s
    assert f"F_s: {BRK}" in rows["F_s / F_c"] and f"F_c: {FRI}" in rows["F_s / F_c"]
    # the default masses are Table 1's, not "weighed"
    mass = rows["moving mass"]
    assert "weighed" not in mass
    assert mass == sources_of(p, ("m_p", "plant", "m_p"), ("m_L", "plant", "m_L"))
    assert p.source("plant", "m_p") in mass
    # a mass the user weighed is credited as given
    w = p.updated("plant", {"m_p": 2.0, "m_L": 3.8}, "weighed by the user")
    assert _rows("adaptive", w, loaded=True)["moving mass"].startswith("weighed by the user")
    assert _rows("adaptive", p, loaded=False)["moving mass"] == p.source("plant", "m_p")
    assert rows["u_lo .. u_hi"].startswith("epid hysteresis data/sweep.csv")


@pytest.mark.parametrize("law", ["paper", "improved"])
def test_ipd_readme_sources(law):
    p = _identified()
    rows = _rows(law, p, loaded=True)
    assert rows["u_co (friction offset)"].startswith(BRK)
    assert rows["u_lo .. u_hi"].startswith("epid hysteresis data/sweep.csv")
    # u_hi from another source than u_lo: both named
    q = p.updated("valve", {"u_hi": 3.0}, "set by hand")
    assert "u_hi: set by hand" in _rows(law, q, loaded=True)["u_lo .. u_hi"]
    # the direction switch is no project key: the controller's defaults, or an override
    assert "DEFAULT_DEADBAND" in rows["deadband / hysteresis"]
    params = make_params(law, p, True, deadband=0.1)
    src = dict((q, s) for q, _v, s in resolve(get(law).readme)(p, True, params))
    assert src["deadband / hysteresis"].startswith("an override")
