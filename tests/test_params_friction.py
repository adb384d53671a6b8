"""The [friction] sections of the project file: the relative F_c default and the per-direction
keys (epid/params.py; kept apart from test_params.py, which the project-file work owns).

Expected numbers: the rule F_c = 0.7 F_s (params.F_C_RATIO, the README's default) applied by
hand, e.g. 0.7 * 23.7 N = 16.59 N.
"""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from epid.errors import DataError
from epid.params import F_C_RATIO, Friction, Project
from epid.projectfile import load_project, save_project


def test_a_new_F_s_below_the_old_default_F_c_is_saved():
    # issue 10: "the update: [friction.unloaded] F_c = 24.5 N exceeds F_s = 23.7 N" lost the
    # identified result; F_c is a default (0.7 * 35 N), so it follows: 0.7 * 23.7 = 16.59 N
    p = Project().updated("friction.unloaded", {"F_s": 23.7, "u_co": 1.61}, "epid breakaway r.csv")
    fr = p.friction(False)
    assert_allclose([fr.F_s, fr.F_c], [23.7, 16.59])
    assert "friction.unloaded.F_c" not in p.sources  # still a default: it keeps following
    assert p.source("friction.unloaded", "F_c").startswith("default: epid default: 0.7 F_s")
    q = p.updated("friction.unloaded", {"F_s": 40.0}, "epid breakaway s.csv")
    assert_allclose(q.friction(False).F_c, 28.0)
    # the loaded section likewise (default 30.8 = 0.7 * 44 N)
    loaded = Project().updated("friction.loaded", {"F_s": 30.0}, "x")
    assert_allclose(loaded.friction(True).F_c, 21.0)


def test_the_default_follows_through_a_saved_file(tmp_path):
    f = tmp_path / "p.toml"
    save_project(Project(), f)  # writes F_c = 24.5 without a source
    p = load_project(f).updated("friction.unloaded", {"F_s": 20.0}, "epid breakaway r.csv")
    assert_allclose(p.friction(False).F_c, 14.0)


def test_a_file_with_F_s_only_gets_the_relative_default(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[friction.unloaded]\nF_s = 20.0\nF_s_asym = 2.0\n")
    fr = load_project(f).friction(False)
    assert_allclose([fr.F_c, fr.F_c_asym], [14.0, 1.4])
    assert_allclose([fr.breakaway(1), fr.breakaway(-1)], [22.0, 18.0])
    assert_allclose([fr.coulomb(1), fr.coulomb(-1)], [15.4, 12.6])


def test_an_identified_or_typed_F_c_is_kept():
    # identified: recorded in [sources]; it stays when F_s changes
    p = Project().updated("friction.unloaded", {"F_c": 20.0}, "epid friction f.csv")
    q = p.updated("friction.unloaded", {"F_s": 30.0}, "epid breakaway r.csv")
    assert_allclose(q.friction(False).F_c, 20.0)
    # typed by the user (not 0.7 F_s, no source): kept as well
    typed = Project(friction_unloaded=Friction(F_s=35.0, F_c=21.0))
    kept = typed.updated("friction.unloaded", {"F_s": 30.0}, "x")
    assert_allclose(kept.friction(False).F_c, 21.0)
    # a real conflict between two set values is still refused, with the way out
    with pytest.raises(DataError, match="F_c = 20 N exceeds F_s = 19 N"):
        p.updated("friction.unloaded", {"F_s": 19.0}, "epid breakaway r.csv")


def test_per_direction_checks(tmp_path):
    f = tmp_path / "p.toml"
    # towards +x: F_c = 21 + 5 = 26 N, F_s = 30 - 6 = 24 N
    f.write_text("[friction.unloaded]\nF_s = 30.0\nF_c = 21.0\nF_c_asym = 5.0\nF_s_asym = -6.0\n")
    with pytest.raises(DataError, match=r"F_c = 26 N exceeds F_s = 24 N towards \+x"):
        load_project(f)
    f.write_text("[friction.unloaded]\nF_s = 30.0\nF_s_asym = 31.0\n")
    with pytest.raises(DataError, match="must be smaller than F_s and F_c"):
        load_project(f)
    assert F_C_RATIO == 0.7
