"""The project file (epid/params.py): defaults, validation, sources, round trip."""

import tomllib

import pytest
from numpy.testing import assert_allclose

from epid.errors import DataError
from epid.params import Project
from epid.projectfile import dumps_project, load_project, project_from_dict, save_project


def test_defaults_are_the_papers_values():
    p = Project()
    # Table 1 (m_L: the 3.8 kg block of the experiments, not Table 1's 3.98 kg)
    pl = p.plant
    assert_allclose([pl.A, pl.V, pl.p_s, pl.m_p, pl.m_L], [1.767e-4, 8.835e-5, 5.2e5, 0.91, 3.8])
    assert_allclose([pl.k_f, pl.K_DA, pl.K_AD, pl.K_m, pl.T], [65, 2.44e-3, 204.8, 20, 0.01])
    # identified values: T_p, K_p (Eq. 8 text), Eq. 9, F_s / u_co (Figure 5 text)
    assert_allclose([p.pressure.T_p, p.pressure.K_p], [0.15, 0.22e6])
    assert_allclose([p.transducer.gain, p.transducer.offset], [0.248e6, -0.273e6])
    assert_allclose([p.friction(False).F_s, p.friction(False).u_co], [35, 1.85])
    assert_allclose([p.friction(True).F_s, p.friction(True).u_co], [44, 2.25])
    assert_allclose([p.valve.u_lo, p.valve.u_hi], [1.1, 3.2])
    assert_allclose(p.moving_mass(True), 4.71)
    assert p.controller(False).K_R == 10.45 and p.controller(True).T_1 == 0.525


def test_partial_file_keeps_defaults(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[pressure]\nT_p = 0.2\n[friction.loaded]\nF_s = 50.0\n")
    p = load_project(f)
    assert p.pressure.T_p == 0.2 and p.pressure.K_p == 0.22e6
    assert p.friction_loaded.F_s == 50.0 and p.friction_loaded.u_co == 2.25


@pytest.mark.parametrize(
    "text, words",
    [
        ("[plant]\nmass = 1.0\n", ["unknown key 'mass'", "[plant]"]),
        ("[plnt]\nA = 1.0\n", ["unknown section [plnt]"]),
        ("[plant]\nm_p = -1.0\n", ["m_p", "plausible range 0.001 .. 1000 kg"]),
        ("[plant]\nA = 0\n", ["A", "plausible range"]),
        ('[plant]\nA = "big"\n', ["A", "number"]),
        ("[plant]\nA = true\n", ["A", "number"]),
        ("[controller.unloaded]\nD2 = 1.5\n", ["D2", "0.05 .. 0.95"]),
        ("[friction.unloaded]\nF_c = 40.0\n", ["F_c", "exceeds F_s"]),
        ("[plant\nA=1\n", ["not valid TOML"]),
        ('[sources]\n"plant.Q" = "x"\n', ["plant.Q"]),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(DataError) as exc:
        load_project(f)
    for w in words:
        assert w in str(exc.value)
    assert str(f) in str(exc.value)


def test_missing_explicit_file_is_an_error_only_when_required(tmp_path):
    f = tmp_path / "nope.toml"
    assert load_project(f) == Project()
    with pytest.raises(DataError, match="epid params --init"):
        load_project(f, allow_missing=False)


def test_round_trip_with_sources(tmp_path):
    p = Project().updated("pressure", {"T_p": 0.161, "K_p": 2.3e5}, source="epid fit-step a.csv")
    assert p.source("pressure", "T_p").startswith("epid fit-step a.csv (")
    assert p.source("pressure", "K_p") != p.source("plant", "A")
    assert p.source("plant", "A") == "default: paper, Table 1"
    f = save_project(p, tmp_path / "x.toml")
    q = load_project(f)
    assert q == p
    tomllib.loads(dumps_project(q))  # valid TOML


def test_update_is_checked():
    with pytest.raises(DataError, match="T_p"):
        Project().updated("pressure", {"T_p": -1.0}, source="x")
    with pytest.raises(DataError, match="unknown key"):
        Project().updated("pressure", {"Tp": 1.0}, source="x")


def test_project_from_dict_accepts_ints():
    assert project_from_dict({"plant": {"m_p": 1}}).plant.m_p == 1.0
