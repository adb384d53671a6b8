"""The command line's conventions: help, version, errors, exit codes, no overwrite."""

import json
import subprocess
import sys

from typer.testing import CliRunner

from epid import __version__
from epid.cli.app import app

runner = CliRunner()


def test_version_and_help_list_every_command():
    r = runner.invoke(app, ["--version"])
    assert r.exit_code == 0 and __version__ in r.output
    r = runner.invoke(app, ["--help"])
    assert r.exit_code == 0
    for cmd in ("params", "simulate", "demo"):
        assert cmd in r.output


def test_python_dash_m_runs():
    r = subprocess.run([sys.executable, "-m", "epid", "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and __version__ in r.stdout


def test_the_command_line_runs_openblas_on_one_thread_unless_the_user_chose():
    """epid.cli.main: OpenBLAS's thread pool is not started (0.03 s CPU at numpy's import)
    unless a thread count is set: the command runs with OPENBLAS_NUM_THREADS=1."""
    import os

    code = (
        "import os, sys\nfrom epid.cli import main\nsys.argv = ['epid', 'params', '--json']\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print(os.environ.get('OPENBLAS_NUM_THREADS'))"
    )
    clean = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    for extra, want in (({}, "1"), ({"OMP_NUM_THREADS": "2"}, "None"),
                        ({"OPENBLAS_NUM_THREADS": "3"}, "3")):  # fmt: skip
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           env={**clean, **extra})  # fmt: skip
        assert r.returncode == 0, r.stderr
        assert r.stdout.split()[-1] == want, (extra, r.stdout[-300:])


def test_the_command_line_freezes_the_gc_objects_when_done(tmp_path):
    """epid.cli.main: gc.freeze() at the end spares the shutdown's collections (0.02 s
    CPU); a file the command wrote is complete (closed by its with block)."""
    out = tmp_path / "p.toml"
    code = (
        "import gc, sys\nfrom epid.cli import main\n"
        f"sys.argv = ['epid', 'params', '--init', '--project', {str(out)!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    print('exit', e.code)\n"
        "print('frozen', gc.get_freeze_count() > 1000)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.split()[-3:] == ["0", "frozen", "True"], r.stdout + r.stderr
    assert "[plant]" in out.read_text()


def test_help_does_not_import_heavy_libraries():
    code = (
        "import sys; from epid.cli.app import app\n"
        "heavy = [m for m in ('numpy', 'scipy', 'pandas', 'matplotlib') if m in sys.modules]\n"
        "print(','.join(heavy))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""


def test_params_init_writes_and_refuses_to_overwrite(tmp_path):
    f = tmp_path / "rig.toml"
    r = runner.invoke(app, ["params", "--init", "--project", str(f)])
    assert r.exit_code == 0 and f.exists()
    r = runner.invoke(app, ["params", "--init", "--project", str(f)])
    assert r.exit_code == 2 and "--force" in r.output
    r = runner.invoke(app, ["params", "--init", "--project", str(f), "--force"])
    assert r.exit_code == 0


def test_params_json_is_si_with_units(tmp_path):
    r = runner.invoke(app, ["params", "--json"])
    d = json.loads(r.stdout)
    assert d["pressure"]["K_p"] == 0.22e6 and d["units"]["pressure.K_p"] == "Pa/V"
    assert d["sources"]["plant.m_L"].startswith("default")


def test_params_human_output_is_in_engineering_units():
    r = runner.invoke(app, ["params"])
    line = next(x for x in r.output.splitlines() if x.startswith("pressure.K_p"))
    assert "0.22" in line and "MPa/V" in line


def test_bad_project_file_is_exit_1_one_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[plant]\nm_p = -3\n")
    r = runner.invoke(app, ["params", "--project", str(f)])
    assert r.exit_code == 1
    assert "m_p" in r.output and "Traceback" not in r.output


def test_simulate_writes_log_and_bad_usage_is_exit_2(tmp_path):
    out = tmp_path / "s.csv"
    r = runner.invoke(app, ["simulate", "step", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_text().startswith("t [s],u_A [V],u_B [V],up_A [V],up_B [V],x [m]\n")
    r = runner.invoke(app, ["simulate", "step", "--out", str(out)])
    assert r.exit_code == 2 and "--force" in r.output
    r = runner.invoke(app, ["simulate", "nonsense", "--out", str(tmp_path / "n.csv")])
    assert r.exit_code == 2 and "step" in r.output
    r = runner.invoke(app, ["simulate", "step", "--rate", "1", "--out", str(tmp_path / "n.csv")])
    assert r.exit_code == 2 and "--rate" in r.output
    r = runner.invoke(app, ["simulate", "ramp", "--json", "--out", str(tmp_path / "r.csv")])
    d = json.loads(r.stdout)
    assert d["rows"] > 1000 and d["units"]["duration"] == "s"
    assert [e["direction"] for e in d["truth"]["events"]] == [1, -1]


# A command that raises warnings epid did not raise (a pandas-style ParserWarning, a numpy
# RuntimeWarning, twice) beside an EpidWarning, run in a child with 2 GB of address space
# and a time-out, so that the endless re-recording loop of epid 0.1 fails this test
# instead of taking the machine down.
_FOREIGN_WARNINGS = """
import resource, warnings
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
import typer
from epid.cli.common import command
from epid.errors import EpidWarning

class ParserWarning(UserWarning):
    pass

@command
def run():
    warnings.warn("Falling back to the 'python' engine", ParserWarning)
    for _ in range(2):
        warnings.warn("overflow encountered in multiply", RuntimeWarning)
    warnings.warn("the log is short", EpidWarning)
    print("done")

run()
"""


def test_foreign_warnings_are_printed_once_and_the_command_ends():
    r = subprocess.run(
        [sys.executable, "-c", _FOREIGN_WARNINGS], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout == "done\n"
    lines = r.stderr.splitlines()
    assert lines == [
        "epid: warning: Falling back to the 'python' engine (ParserWarning in <string>; "
        "please report it if it persists)",
        "epid: warning: overflow encountered in multiply (RuntimeWarning in <string>; "
        "please report it if it persists)",
        "epid: warning: the log is short",
    ]
