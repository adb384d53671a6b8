"""epid.sim.registry: the explicit table of experiments, their options and ranges."""

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from epid.errors import UsageError
from epid.params import Project
from epid.sim.registry import EXPERIMENTS, Param, run_experiment

SIM = Path(__file__).resolve().parent.parent / "epid" / "sim"


@pytest.mark.parametrize("name", sorted(EXPERIMENTS))
def test_each_row_names_a_function_that_takes_its_options(name):
    exp = EXPERIMENTS[name]
    params = inspect.signature(exp.run).parameters
    assert list(params)[:3] == ["project", "loaded", "config"]
    for opt, p in exp.options.items():
        # the function's own default is the row's default (the CLI leaves it when not given)
        assert params[opt].default == p.default, (name, opt)
        if not p.choices:
            assert p.lo is not None and p.hi is not None and p.lo <= p.default <= p.hi


def test_run_experiment_checks_the_ranges_for_python_callers():
    with pytest.raises(UsageError, match=r"step hold 0: must be within 0.05 .. 600 s"):
        run_experiment("step", Project(), hold=0.0)
    with pytest.raises(UsageError, match="must be within"):
        run_experiment("square", Project(), period=float("nan"))
    with pytest.raises(UsageError, match="choose combined or adaptive or paper or improved"):
        run_experiment("square", Project(), law="fuzzy")
    with pytest.raises(UsageError, match="has no option 'rate'"):
        run_experiment("step", Project(), rate=1.0)
    with pytest.raises(UsageError, match="whole number"):
        run_experiment("calibration", Project(), readings=2.5)


def test_square_amplitude_must_stay_inside_the_stroke():
    # stroke 0.5 m (Table 1), the square wave runs around mid-stroke: less than 250 mm
    with pytest.raises(UsageError, match="choose less than 250 mm"):
        run_experiment("square", Project(), amplitude=0.25)


def test_param_check_refuses_non_finite_values():
    p = Param(1.0, "s", "a time", 0.0, 10.0)
    assert p.check("x", "2.5") == 2.5
    for bad in (float("nan"), float("inf"), -1.0, 11.0, "abc"):
        with pytest.raises(UsageError):
            p.check("x", bad)


def test_the_registry_is_light_and_nothing_registers_on_import():
    code = (
        "import sys; import epid.sim.registry\n"
        "print(','.join(m for m in ('numpy', 'epid.sim.experiments', 'epid.sim.closedloop')"
        " if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "", r.stdout + r.stderr


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_experiments_and_closedloop_do_not_import_each_other():
    assert "epid.sim.closedloop" not in _imports(SIM / "experiments.py")
    assert "epid.sim.experiments" not in _imports(SIM / "closedloop.py")
