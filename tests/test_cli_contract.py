"""The command line's contract under bad input (issue 14) and its terminal conventions
(issue 13): ranges checked when an option is parsed, outputs checked before any work, one
line per error (and one JSON object under --json), no traceback, colour only on a terminal.

Each test here reproduces a reported finding and failed on epid 0.1 (the commit before the
shared path). Cases that hung or ate memory there run in a child process with a time-out
and a memory cap, so that they fail instead of taking the machine down.
"""

import json
import os
import pty
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
runner = CliRunner()

# ------------------------------------------------------------------- option ranges

# (arguments, the option named in the error). On epid 0.1: a MemoryError of 745 GiB
# (--duration 1e9), an OverflowError (--D2 1e-300), 5.59 TiB (--D2 1e-10), hangs
# (--period 0, --rate 1e-9, --hold 1e9, --D2 1e-6), tracebacks or silent runs otherwise.
OUT_OF_RANGE = [
    (["simulate", "square", "--duration", "0"], "--duration"),
    (["simulate", "square", "--duration", "nan"], "--duration"),
    (["simulate", "square", "--duration", "inf"], "--duration"),
    (["simulate", "square", "--duration", "1e9"], "--duration"),
    (["simulate", "step", "--hold", "0"], "--hold"),
    (["simulate", "step", "--hold", "1e9"], "--hold"),
    (["simulate", "square", "--amplitude", "0"], "--amplitude"),
    (["simulate", "square", "--amplitude", "1e9"], "--amplitude"),
    (["simulate", "square", "--period", "nan"], "--period"),
    (["simulate", "square", "--period", "0"], "--period"),
    (["simulate", "ramp", "--rate", "nan"], "--rate"),
    (["simulate", "ramp", "--rate", "1e-9"], "--rate"),
    (["simulate", "ramp", "--u-hold", "inf"], "--u-hold"),
    (["tune", "--D2", "1e-300"], "--D2"),
    (["tune", "--D2", "1e-10"], "--D2"),
    (["tune", "--D2", "1e-6"], "--D2"),
    (["tune", "--load-mass", "1e20"], "--load-mass"),
    (["simulate", "step", "--seed", "-1"], "--seed"),
    (["simulate", "calibration", "--readings", "1e9"], "--readings"),
]

_CHILD = """
import json, resource, signal, sys
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
from typer.testing import CliRunner
from epid.cli.app import app

def timeout(*_):
    raise TimeoutError("no answer within 20 s")

signal.signal(signal.SIGALRM, timeout)
results = []
for args in json.loads(sys.argv[1]):
    signal.alarm(20)
    try:
        r = CliRunner().invoke(app, args)
        results.append([r.exit_code, r.output, repr(r.exception)])
    except BaseException as exc:
        results.append([None, "", repr(exc)])
    signal.alarm(0)
print(json.dumps(results))
"""


def test_out_of_range_options_are_refused_at_the_edge(tmp_path):
    cases = [[*args, "--out", str(tmp_path / f"{i}.csv")] if args[0] == "simulate" else args
             for i, (args, _) in enumerate(OUT_OF_RANGE)]  # fmt: skip
    r = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps(cases)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    results = json.loads(r.stdout.splitlines()[-1])
    for (args, option), (code, output, exc) in zip(OUT_OF_RANGE, results, strict=True):
        assert code == 2, f"{args}: exit {code}, {exc}, {output[-300:]}"
        lines = output.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in output, (args, output)
        assert option in lines[0] and "within" in lines[0], (args, lines[0])
    assert not list(tmp_path.glob("*.csv"))  # refused before any work


def test_every_numeric_option_of_simulate_and_tune_declares_its_range():
    from epid.cli.bounds import Bounds, declared_ranges

    found = {(cmd, opt): b for cmd, opt, b in declared_ranges(app)}
    # the ranges a fuzzer finds (epid.sim.registry and cmd_tune declare them)
    assert found[("simulate square", "--duration")] == Bounds(0.1, 3600.0, "s")
    assert found[("simulate square", "--amplitude")] == Bounds(0.1, 500.0, "mm")
    assert found[("simulate step", "--hold")] == Bounds(0.05, 600.0, "s")
    assert found[("tune", "--D2")] == Bounds(0.05, 0.95, "")  # the project file's range
    assert found[("tune", "--load-mass")] == Bounds(0.0, 1000.0, "kg")
    assert found[("simulate calibration", "--readings")].integer
    assert found[("simulate step", "--seed")] == Bounds(0, 2**32 - 1, "", integer=True)
    cmds = {c for c, _ in found}
    assert {f"simulate {e}" for e in ("step", "sweep", "calibration", "ramp", "friction")} <= cmds


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "step", "--hold", "0.05"],  # the lower ends of the ranges still run
        ["simulate", "ramp", "--rate", "5"],
        ["tune", "--D2", "0.05"],
        ["tune", "--load-mass", "1000"],
    ],
)
def test_the_ends_of_the_ranges_run(args, tmp_path):
    extra = ["--out", str(tmp_path / "x.csv")] if args[0] == "simulate" else []
    r = runner.invoke(app, [*args, *extra])
    assert r.exit_code == 0, r.output


def test_sweep_whose_options_together_run_too_long_is_refused(tmp_path):
    # 60 s at each of 10,000 increments of 1 mV: 600,000 s of simulated time (> 4 h)
    r = runner.invoke(app, ["simulate", "sweep", "--hold", "60", "--increment", "0.001",
                            "--out", str(tmp_path / "s.csv")])  # fmt: skip
    assert r.exit_code == 2 and "simulated time" in r.output


# ------------------------------------------------------------------------- --plot


def test_plot_writes_exactly_the_name_given(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "fig.png").write_bytes(b"the user's own figure")
    r = runner.invoke(app, ["tune", "--plot", "fig"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "fig").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # a PNG, named fig
    assert (tmp_path / "fig.png").read_bytes() == b"the user's own figure"
    assert "wrote fig\n" in r.output
    r = runner.invoke(app, ["tune", "--plot", "fig"])  # exists now: not without --force
    assert r.exit_code == 2 and "--force" in r.output
    r = runner.invoke(app, ["tune", "--plot", "fig.svg"])  # a format by its suffix
    assert r.exit_code == 0 and (tmp_path / "fig.svg").read_text().lstrip().startswith("<?xml")


def test_plot_refuses_a_format_matplotlib_cannot_write(tmp_path):
    r = runner.invoke(app, ["tune", "--plot", str(tmp_path / "x.xyz")])
    assert r.exit_code == 2 and "cannot write .xyz" in r.output
    assert r.output.count("\n") == 1 and not (tmp_path / "x.xyz").exists()


def test_plot_formats_are_ones_matplotlib_writes():
    from matplotlib.figure import Figure

    from epid.plots.formats import FORMATS

    assert set(FORMATS) <= set(Figure().canvas.get_supported_filetypes())


# ------------------------------------------------------------------- output paths

UNWRITABLE = [
    ["export-c", "--out", "/proc/epid-test-c"],
    ["demo", "--out", "/proc/epid-test-demo"],
    ["tune", "--plot", "/proc/epid-test.png"],
    ["simulate", "step", "--out", "/proc/epid-test.csv"],
    ["fit-step", str(DATA / "step.csv"), "--plot", "/proc/epid-step.png"],
]
# a --project that does not exist is refused first (exit 2, issue 14), before --save's folder
MISSING_PROJECT = [
    ["tune", "--save", "--project", "/proc/epid-test.toml"],
    ["fit-step", str(DATA / "step.csv"), "--save", "--project", "/proc/epid-test.toml"],
]


@pytest.mark.parametrize("args", UNWRITABLE, ids=lambda a: " ".join(a[:1] + a[-2:]))
def test_unwritable_output_is_one_line_before_any_work(args):
    t0 = time.perf_counter()
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (r.output, r.exception)
    assert r.output.count("\n") == 1 and "/proc" in r.output and "cannot write" in r.output
    assert time.perf_counter() - t0 < 5  # refused before the work (the demo takes a minute)


@pytest.fixture
def read_only(tmp_path, monkeypatch):
    """A folder that answers as a read-only mount does (access(2) W_OK false; creating a
    file or folder in it EROFS): os.access, os.open and os.mkdir are wrapped for it alone.
    (A real one needs mount privileges; by hand, under ``unshare -m`` with a tmpfs mounted
    ro, epid says the same.)"""
    import errno

    ro = tmp_path / "ro"
    ro.mkdir()
    real_open, real_access, real_mkdir = os.open, os.access, os.mkdir

    def inside(path) -> bool:
        if not isinstance(path, (str, bytes, os.PathLike)):
            return False  # a descriptor
        return Path(os.fsdecode(path)).resolve().is_relative_to(ro)

    def erofs(path):
        return OSError(errno.EROFS, os.strerror(errno.EROFS), os.fsdecode(path))

    def fake_open(path, flags, *args, **kwargs):
        writes = os.O_CREAT | os.O_WRONLY | os.O_RDWR | getattr(os, "O_TMPFILE", 0)
        if flags & writes and inside(path):
            raise erofs(path)
        return real_open(path, flags, *args, **kwargs)

    def fake_access(path, mode, *args, **kwargs):
        if mode & os.W_OK and inside(path):
            return False
        return real_access(path, mode, *args, **kwargs)

    def fake_mkdir(path, *args, **kwargs):
        if inside(path):
            raise erofs(path)
        return real_mkdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake_open)
    monkeypatch.setattr(os, "access", fake_access)
    monkeypatch.setattr(os, "mkdir", fake_mkdir)
    return ro


@pytest.mark.parametrize(
    "args",
    [
        ["export-c", "--out", "c"],
        ["demo", "--out", "d"],
        ["tune", "--plot", "t.png"],
        ["simulate", "step", "--out", "s.csv"],
    ],  # fmt: skip
    ids=lambda a: " ".join(a),
)
def test_a_read_only_file_system_is_named_as_such_before_any_work(args, read_only):
    # issue 14, point 6 (commit bcd5feb): export-c --out / demo --out on a read-only file
    # system said "permission denied" (os.access, which a read-only mount also fails, was
    # asked before the probe); the probe alone decides, and names the reason
    *head, name = args
    t0 = time.perf_counter()
    r = runner.invoke(app, [*head, str(read_only / name)])
    assert r.exit_code == 2, (r.output, r.exception)
    assert r.output.count("\n") == 1, r.output
    assert f"cannot write into {read_only} (Read-only file system)" in r.output, r.output
    assert time.perf_counter() - t0 < 5 and list(read_only.iterdir()) == []


@pytest.mark.parametrize("args", MISSING_PROJECT, ids=lambda a: " ".join(a[:1] + a[-2:]))
def test_a_missing_project_is_one_line_before_any_work(args):
    r = runner.invoke(app, args)
    assert r.exit_code == 2, (r.output, r.exception)
    assert r.output.count("\n") == 1 and "/proc/epid-test.toml: project file not found" in r.output


# ---------------------------------------------------------------------- manifests


@pytest.mark.parametrize(
    "text, words",
    [
        ('[step]\nfile = "step.csv"\ncolumns = { u = [1] }\n', "columns.u"),
        ('[step]\nfile = "step.csv"\nunits = { p = 3 }\n', "units.p"),
        ("[step]\nfile = 3\n", "file must be a text"),
    ],
)
def test_manifest_with_wrong_value_types_is_a_one_line_error(tmp_path, text, words):
    (tmp_path / "step.csv").write_text((DATA / "step.csv").read_text())
    (tmp_path / "epid-run.toml").write_text(text)
    r = runner.invoke(app, ["run", str(tmp_path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.exception
    assert r.output.count("\n") == 1 and words in r.output


def test_manifest_that_is_a_folder_is_a_one_line_error(tmp_path):
    (tmp_path / "epid-run.toml").mkdir()
    r = runner.invoke(app, ["run", str(tmp_path), "--out", str(tmp_path / "o")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.exception
    assert r.output.count("\n") == 1 and "not a file" in r.output


# ------------------------------------------------------------------------- Ctrl-C


def _console_script() -> list[str]:
    script = Path(sys.executable).with_name("epid")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from epid.cli import main; sys.exit(main())"]


def _ours(stderr: str) -> bool:
    """A traceback through epid's own code. Not one in the interpreter's start-up (site,
    the editable-install finder) or in the console-script wrapper's lookup of the package
    (``from epid.cli import main`` before the first line of ``epid/cli/__init__.py``
    runs): those come before any of epid's code and no package can guard them."""
    if "Traceback" not in stderr:
        return False
    package = str(ROOT / "epid") + os.sep
    return any(
        m.group(1).startswith(package)
        for m in re.finditer(r'^\s*File "([^"]+)"', stderr, flags=re.M)
    )


def test_ctrl_c_inside_a_class_creation_while_starting_is_an_interrupt(monkeypatch, capsys):
    # the full suite once caught SIGINT at 57 ms inside typer's import, in the stdlib's
    # uname_result class: Python 3.11 re-raised the KeyboardInterrupt of __set_name__ as
    # "RuntimeError: Error calling __set_name__ ..." and the traceback went through
    # epid/cli/__init__.py; now it is the interrupt it was, and another RuntimeError is not
    import epid.cli as cli

    def wrapped(cause):
        class Boom:
            def __getattr__(self, name):
                try:
                    raise cause
                except BaseException as exc:
                    raise RuntimeError("Error calling __set_name__ on 'x'") from exc

        return Boom()

    monkeypatch.setitem(sys.modules, "epid.cli.app", wrapped(KeyboardInterrupt()))
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 130 and capsys.readouterr().err == "epid: interrupted\n"
    monkeypatch.setitem(sys.modules, "epid.cli.app", wrapped(ValueError("other")))
    with pytest.raises(RuntimeError, match="__set_name__"):
        cli.main()


def test_ctrl_c_while_starting_ends_without_a_traceback():
    # SIGINT at 0 .. 90 ms after the start: epid 0.1 printed a traceback through
    # epid/cli/__init__.py and the app's imports for most delays past ~15 ms.
    cmd = _console_script() + ["--help"]
    ours = []
    for i in range(31):
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(0.003 * i)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=30)
        if _ours(err):
            ours.append((0.003 * i, p.returncode, err[-400:]))
    assert not ours, ours[0]


# ------------------------------------------------------------------ column options


def test_col_and_input_col_for_the_same_role_are_refused():
    r = runner.invoke(app, ["fit-step", str(DATA / "step.csv"), "--col", "u=1",
                            "--input-col", "3"])  # fmt: skip
    assert r.exit_code == 2, r.output
    assert "--input-col 3 and --col u=1" in r.output and "only one" in r.output


def test_col_and_a_named_option_that_agree_are_accepted():
    from epid.cli.logopts import column_map

    m = column_map(input_col="u_A", col=["u=u_A"], unit=["p=V"], output_unit="V")
    assert m == {"columns": {"u": "u_A"}, "units": {"p": "V"}}


# ---------------------------------------------------------------------------- JSON


def test_params_init_json_prints_one_json_object(tmp_path):
    f = tmp_path / "rig.toml"
    r = runner.invoke(app, ["params", "--init", "--json", "--project", str(f)])
    assert r.exit_code == 0 and json.loads(r.stdout) == {
        "file": str(f),
        "written": True,
        "units": {},
    }


@pytest.mark.parametrize(
    "args, code",
    [
        (["fit-step", "missing.csv", "--json"], 2),  # a parse error of click
        (["simulate", "step", "--hold", "0", "--json"], 2),  # a range
        (["simulate", "nonsense", "--json"], 2),  # an unknown experiment
        (["params", "--project", "missing.toml", "--json"], 2),  # a missing --project
        (["fit-step", str(DATA / "calibration.csv"), "--json"], 1),  # bad data
    ],
)
def test_errors_under_json_are_one_json_object_and_one_line(args, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert r.exit_code == code, r.output
    d = json.loads(r.stdout)  # exactly one object: json.loads refuses anything after it
    assert set(d) == {"error", "exit_code"} and d["exit_code"] == code
    assert r.stderr.count("\n") == 1 and r.stderr == f"epid: error: {d['error']}\n"


# ------------------------------------------------------------- terminal conventions


def _run_on_pty(args: list[str], env: dict[str, str]) -> str:
    """stdout and stderr of ``epid ARGS`` run on a pseudo-terminal."""
    master, slave = pty.openpty()
    p = subprocess.Popen(_console_script() + args, stdout=slave, stderr=slave, env=env)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    p.wait(timeout=60)
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def test_colour_on_a_terminal_none_when_piped_or_with_no_color(tmp_path):
    """NO_COLOR and --no-color: no colour on a terminal either."""
    env = {k: v for k, v in os.environ.items() if k not in ("NO_COLOR", "FORCE_COLOR")}
    env["TERM"] = "xterm"
    args = ["simulate", "calibration", "--out", str(tmp_path / "c.csv"), "--force"]
    assert "\x1b[" in _run_on_pty(args, env)
    assert "\x1b[" not in _run_on_pty(args, {**env, "NO_COLOR": "1"})
    assert "\x1b[" not in _run_on_pty(args + ["--no-color"], env)  # after the command too
    assert "\x1b[" not in _run_on_pty(["--no-color", *args], env)
    piped = subprocess.run(_console_script() + args, capture_output=True, text=True, env=env)
    assert piped.returncode == 0 and "\x1b[" not in piped.stdout + piped.stderr
    err = _run_on_pty(["simulate", "step", "--hold", "0"], env)
    assert "\x1b[" in err and "epid: error:" in re.sub(r"\x1b\[[0-9;]*m", "", err)


def test_quiet_hides_notes_and_warnings_verbose_says_what_was_read(tmp_path):
    png = tmp_path / "t.png"
    # D3 = 0.95 gives an unstable sampled loop: a warning (epid.tuning)
    r = runner.invoke(app, ["tune", "--D3", "0.95", "--plot", str(png)])
    assert "wrote" in r.output and "epid: warning:" in r.stderr
    r = runner.invoke(app, ["-q", "tune", "--D3", "0.95", "--plot", str(png), "--force"])
    assert r.exit_code == 0 and "wrote" not in r.output and r.stderr == ""
    assert "K_R" in r.stdout  # the result itself stays
    r = runner.invoke(app, ["-v", "fit-step", str(DATA / "step.csv")])
    assert r.exit_code == 0
    assert "project: none, the paper's defaults" in r.stderr and "u = column u_A [V]" in r.stderr


def test_shell_completion_is_offered():
    r = runner.invoke(app, ["--help"])
    assert "--install-completion" in r.output and "--show-completion" in r.output


def test_one_vocabulary_for_table_headers():
    # breakaway said 'std', friction '95% lo' / '95% hi' for what fit-step calls
    # 'std. error' and '95% low' / '95% high'
    r = runner.invoke(app, ["breakaway", str(DATA / "ramp.csv")])
    assert r.exit_code == 0 and re.search(r"unit\s+std\. error\n", r.stdout)
    r = runner.invoke(app, ["friction", str(DATA / "friction.csv")])
    assert r.exit_code == 0 and re.search(r"unit\s+95% low\s+95% high\n", r.stdout)
    sources = "".join(p.read_text() for p in (ROOT / "epid" / "cli").glob("cmd_*.py"))
    for word in ('"std"', '"95% lo"', '"95% hi"', '"std. error"', '"95% low"'):
        assert word not in sources  # headers come from epid.cli.render's vocabulary


def test_completion_without_a_shell_to_detect_is_a_one_line_usage_error(monkeypatch, capsys):
    # found by the fuzz harness: under a process with no shell above it, typer printed
    # 'Shell  not supported.' and exited 1 (no 'epid:', no hint)
    import shellingham

    from epid.cli import main

    def no_shell():
        raise shellingham.ShellDetectionFailure()

    for detect, found in (
        (no_shell, "no shell was found"),
        (lambda: ("tcsh", "/bin/tcsh"), "tcsh"),
    ):
        monkeypatch.setattr(shellingham, "detect_shell", detect)
        for flag in ("--show-completion", "--install-completion"):
            monkeypatch.setattr(sys, "argv", ["epid", flag])
            with pytest.raises(SystemExit) as e:
                main()
            err = capsys.readouterr().err
            assert e.value.code == 2, flag
            assert err.startswith(f"epid: error: {flag}: completion is for bash, zsh"), err
            assert found in err and err.count("\n") == 1
    monkeypatch.setattr(shellingham, "detect_shell", lambda: ("zsh", "/bin/zsh"))
    monkeypatch.setattr(sys, "argv", ["epid", "--show-completion"])  # a shell it knows
    with pytest.raises(SystemExit) as e:
        main()
    assert e.value.code == 0 and "compdef" in capsys.readouterr().out
