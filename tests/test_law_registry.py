"""epid.laws.registry: one entry per law, read by export, checks, closed loop, chain and CLI."""

import dataclasses
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.codegen.export import Experiment, export_c
from epid.errors import DataError, UsageError
from epid.laws import registry as reg
from epid.params import Project
from epid.projectfile import parse_project
from epid.sim.closedloop import run_loop

P = Project()
runner = CliRunner()


def test_every_entry_resolves():
    # each "module:attribute" names what it says; each template is a file of the package
    assert reg.names() == ("combined", "adaptive", "paper", "improved")
    assert reg.DEFAULT_LAW == "combined" == reg.names()[0]
    assert set(reg.CHAIN_LAWS) <= set(reg.names()) and reg.CHAIN_LAWS[0] == reg.DEFAULT_LAW
    templates = resources.files("epid")
    for law in reg.LAWS.values():
        params = law.make_params(P, False)
        assert params.law == law.name and reg.law_of(params) is law
        c = law.make_controller(params)
        c.init(1024)
        a, b, flags = c.step(1024, 0.25)
        assert flags == 0 and 0 <= a <= params.dac_max and 0 <= b <= params.dac_max
        for name in law.templates:
            assert templates.joinpath(name).is_file(), name
        assert law.phase_name(c) in law.phases
        for field in ("values", "readme", "validate", "sequences", "coverage", "faults",
                      "phase_of", "step_note"):  # fmt: skip
            ref = getattr(law, field)
            assert ref == "" or callable(reg.resolve(ref)), (law.name, field)
        assert law.valves in (reg.VALVES_ONE, reg.VALVES_BOTH)
        assert law.state_size(params) > 0 and len(law.footprint) == 2
    assert reg.LAWS["adaptive"].valves == reg.VALVES_BOTH
    assert reg.LAWS["paper"].valves == reg.VALVES_ONE == reg.LAWS["improved"].valves
    # the bench's goals (bench/bench_instructions.py), never a user's verdict: issue 18's
    # 4 KiB and 1000 instructions for the adaptive law; the I-PD laws' 1536 B / 64 B (the
    # improved law 1792 B since issue 23's stuck-sensor fault, about 1.6 KB) and their worst
    # measured (101, 177 on the paper's drive, README) with about 40 % of margin
    assert reg.LAWS["adaptive"].footprint == (4096, 96)
    assert reg.LAWS["paper"].footprint == (1536, 64)
    assert reg.LAWS["improved"].footprint == (1792, 64)
    # the combined law: the adaptive law's C and its MOVE (5026 B and 100 B on the paper's
    # project, README)
    assert reg.LAWS["combined"].footprint == (5120, 112)
    assert {n: law.instructions for n, law in reg.LAWS.items()} == {
        "adaptive": 1000, "combined": 1000, "paper": 190, "improved": 310}  # fmt: skip
    # the laws that run the I-PD gains: their linear loop is checked, their gains retuned
    assert {n for n, law in reg.LAWS.items() if law.gains} == {"combined", "paper", "improved"}


def test_an_unknown_law_names_the_choices():
    choices = "choose combined, adaptive, paper or improved"
    with pytest.raises(UsageError, match=rf"--law 'pid': {choices}"):
        reg.get("pid")
    with pytest.raises(UsageError, match="choose combined, adaptive, paper or improved"):
        export_c(P, False, "epid", law="pid")
    with pytest.raises(UsageError, match="choose"):
        run_loop(P, False, np.full(10, 0.25), law="pid")


def test_the_registry_imports_no_law_and_no_numpy():
    # its entries name modules; nothing is imported (or registered) until a law is used
    code = (
        "import sys; import epid.laws.registry\n"
        "print(','.join(m for m in ('numpy', 'epid.laws.paper.law', 'epid.laws.improved.law', "
        "'epid.laws.adaptive.law', 'epid.laws.adaptive.params', "
        "'epid.codegen.export') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_run_loop_takes_the_law_by_name():
    ref = np.full(300, 0.25)
    ref[0] = 0.20
    paper = run_loop(P, False, ref, x0=0.20, law="paper")
    adaptive = run_loop(P, False, ref, x0=0.20)  # the default law
    # the paper's I-PD drives one valve at a time and logs its action u_c [V]
    assert np.all((paper.dac_a == 0) | (paper.dac_b == 0)) and np.any(paper.u_c != 0)
    # the adaptive law drives both valves at once around its bias pressure, no u_c
    assert np.any((adaptive.dac_a > 0) & (adaptive.dac_b > 0)) and np.all(adaptive.u_c == 0)
    # both reach 250 mm within 3 s from 200 mm (the simulator's truth, noise on)
    assert abs(paper.x_true[-1] - 0.25) < 10e-3 and abs(adaptive.x_true[-1] - 0.25) < 1e-3


def test_adding_a_law_is_one_entry(monkeypatch, tmp_path):
    # a new law: one entry (here the paper's I-PD under another name); export, checks'
    # inputs, closed loop and the CLI's --law take it with no other change
    twin = dataclasses.replace(reg.LAWS["paper"], name="twin", title="the twin law",
                               params="tests.test_law_registry:TwinParams")  # fmt: skip
    monkeypatch.setitem(reg.LAWS, "twin", twin)
    ex, traj = export_c(P, False, "epid", law="twin", experiment=Experiment(duration=2.0))
    assert ex.params.law == "twin" and "twin law" in ex.files["README.md"]
    ref = ex.files["epid_ctrl.c"]
    paper, _ = export_c(P, False, "epid", law="paper", experiment=Experiment(duration=2.0))
    assert ref.replace("twin", "paper") == paper.files["epid_ctrl.c"]
    r = runner.invoke(app, ["export-c", "--law", "twin", "--out", str(tmp_path / "c"),
                            "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["simulate", "square", "--law", "paper", "--duration", "1",
                            "--out", str(tmp_path / "sq.csv")])  # fmt: skip
    assert r.exit_code == 0, r.output


def _twin_params():
    from epid.laws.paper.law import IPDParams

    @dataclasses.dataclass(frozen=True)
    class TwinParams(IPDParams):
        law = "twin"

    return TwinParams


TwinParams = _twin_params()


def test_the_law_is_not_a_project_value():
    # decided (README, "Controller laws"): the project file holds the drive's values, each a
    # number with a unit, a range and a source; the law is chosen per export with --law (the
    # chain exports two side by side), so a [controller] law key is refused in one line
    with pytest.raises(DataError, match=r"\[controller\] law: the controller law is not a "
                       r"project value; choose it with --law"):  # fmt: skip
        parse_project('[controller]\nlaw = "paper"\n', "rig.toml")
    with pytest.raises(DataError, match=r"rig.toml: .*--law"):
        parse_project('[controller.unloaded]\nlaw = "paper"\n', "rig.toml")


def test_the_adaptive_laws_parameters_are_built_without_the_simulator():
    # from_project imports neither the simulator nor the prior (its prior is zeros); the
    # twin's prior is the entry's next step in make_params, skipped for a given prior
    code = (
        "import sys\n"
        "from epid.params import Project\n"
        "from epid.laws.adaptive.params import AdaptiveParams\n"
        "p = AdaptiveParams.from_project(Project(), False)\n"
        "print(sorted(set(p.prior)), 'epid.sim.plant' in sys.modules, "
        "'epid.laws.adaptive.prior' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[0.0] False False"
    from epid.laws.adaptive.params import AdaptiveParams
    from epid.laws.adaptive.prior import jump_prior

    bare = AdaptiveParams.from_project(P, False)
    p = reg.make_params("adaptive", P, False)
    assert p.prior == tuple(jump_prior(bare)) and p.prior[-1] > 0.05  # m, the largest knob
    assert dataclasses.replace(p, prior=bare.prior) == bare
    given = tuple(0.001 * i for i in range(len(bare.knots)))
    assert reg.make_params("adaptive", P, False, prior=given).prior == given
