"""What the fuzz harness (tests/test_fuzz.py, issue 14) found, each case reproduced.

Every test here failed on main before its fix; the comment above it names the command
line the harness drew.
"""

from __future__ import annotations

import json

import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app

runner = CliRunner()


# ---------------------------------------------------------------- tune's D ratios
# Drawn: epid tune --D2 0.5 --D3 0.03125 --D4 0.5 --save --plot fig.png
# tune took D3 = 0.03125 (its own range was 0.01 .. 0.99), did the work, then --save
# refused it ("the update: ... outside the plausible range 0.05 .. 0.95"): exit 1 after the
# work, naming no file. The option now takes the project's range, so the value is refused
# when parsed.


@pytest.mark.parametrize("key", ["D2", "D3", "D4"])
def test_tune_takes_the_ratios_the_project_file_can_hold(key):
    from epid.cli.bounds import declared_ranges
    from epid.params import parameter_range

    found = {(cmd, opt): b for cmd, opt, b in declared_ranges(app)}
    b = found[("tune", f"--{key}")]
    for section in ("controller.unloaded", "controller.loaded"):
        lo, hi, _ = parameter_range(section, key)
        assert (b.lo, b.hi) == (lo, hi), (key, section)


def test_tune_save_of_a_ratio_the_project_cannot_hold_is_refused_before_any_work(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["tune", "--D3", "0.03125", "--save"])
    assert r.exit_code == 2, r.output
    assert "--D3" in r.output and "0.05 .. 0.95" in r.output
    assert not (tmp_path / "epid.toml").exists()


# ------------------------------------------------------- a value --save cannot hold
# Drawn with the above: a value that --save refused was "the update: [section] key = ...",
# naming no file. Reproduced by a log read in the wrong time unit: T_p = 540 s.


def test_a_value_save_cannot_hold_names_the_log_it_came_from(tmp_path, monkeypatch):
    from tests.fuzzing import DATA

    monkeypatch.chdir(tmp_path)
    log = DATA / "step.csv"
    r = runner.invoke(app, ["fit-step", str(log), "--time-unit", "h", "--save"])
    assert r.exit_code == 1, r.output
    error = r.stderr.strip().splitlines()[-1]
    # T_p = 0.150 s of the shipped log, read in hours instead of seconds: 540 s
    assert error.startswith(f"epid: error: epid fit-step {log}: [pressure] T_p = 540.")
    assert "np.float64" not in error and "the update" not in error
    assert "0.001 .. 100 s" in error
    assert not (tmp_path / "epid.toml").exists()


# ------------------------------------------- sanitizers under an address-space limit
# Drawn: epid export-c --loaded --law improved --out ctrl-loaded --check --project p.toml
# Under the harness's memory cap (RLIMIT_AS, as 'ulimit -v' sets it on shared machines)
# AddressSanitizer cannot reserve its shadow memory (terabytes of address space), and the
# check said "sanitizers FAIL ... output differs": a fault of the controller that is not
# there. It is "not run", with the reason.

_UNDER_ULIMIT = """
import json, resource, subprocess, sys
limit = 3 << 30
r = subprocess.run([sys.executable, "-m", "epid", "export-c", "--out", sys.argv[1], "--check",
                    "--json"], capture_output=True, text=True,
                   preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit)))
print(r.stdout)
"""


@pytest.mark.long  # 12 s: the sanitizer build and run under a limit (README: Development)
def test_sanitizers_under_an_address_space_limit_are_not_run_not_failed(tmp_path):
    import json
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-c", _UNDER_ULIMIT, str(tmp_path / "c")],
        capture_output=True, text=True, timeout=600, cwd=tmp_path,
    )  # fmt: skip
    data = json.loads(r.stdout)
    san = data["check"]["checks"]["sanitizers"]
    assert san["status"] == "not run", san
    assert "ulimit -v" in san["figure"] and "3072 MB" in san["figure"]


# --------------------------------------------------------- '--' as an option's value
# Drawn: epid simulate friction --load-cell-noise -- --project data/step.csv --json
#        --no-such-option
# click takes '--' as the value of --load-cell-noise and reads --json as the flag, but the
# error path took '--' for the end of the options: no JSON error object under --json.


def test_json_error_when_an_option_takes_dashdash_as_its_value():
    import json

    r = runner.invoke(
        app, ["simulate", "friction", "--load-cell-noise", "--", "--json", "--no-such-option"]
    )
    assert r.exit_code == 2
    assert json.loads(r.stdout) == {"error": json.loads(r.stdout)["error"], "exit_code": 2}
    assert "--no-such-option" in r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ["fit-step", "--", "--json"],  # after '--': a file named --json, not the flag
        ["fit-step", "--col", "--json", "x.csv"],  # the value of --col
    ],
)
def test_json_that_is_not_the_flag_prints_no_json(args):
    r = runner.invoke(app, args)
    assert r.exit_code == 2 and r.stdout == "", r.output


# ---------------------------------------------------- tune's predicted sampled step
# Drawn: epid tune --save --plot fig.pdf --json --force --load-mass 1000 --D2 0.01 --D4 0.01
# (75 s of CPU, 1.1 GB). On a project of a heavy, slow drive sampled at 1 ms (m = 11 t,
# k_f = 0.001 N s/m, T_p = 0.1 s, D2 = D3 = D4 = 0.05: each in its range) the predicted
# step of the sampled loop asks for 15 T_e / T = 1.2e7 samples: minutes of dlsim and
# gigabytes. The step is computed at most at STEP_POINTS instants (every k-th sample,
# exactly), so tune stays within seconds.

_SLOW_DESIGN = """
import resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
resource.setrlimit(resource.RLIMIT_CPU, (60, 60))
from epid.params import Project, Plant, Pressure
from epid.tuning import tune
p = Project(plant=Plant(T=1e-3, m_p=1000.0, m_L=10000.0, k_f=1e-3),
            pressure=Pressure(T_p=0.1))
t0 = time.process_time()
r = tune(p, loaded=True, D2=0.05, D3=0.05, D4=0.05)
print(time.process_time() - t0, r.T_e, r.sampled.settling_time)
"""


def test_tune_of_a_slow_design_on_a_fast_sampling_stays_bounded(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    # this checkout's epid, not the one pip installed (another worktree's, maybe)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    r = subprocess.run(
        [sys.executable, "-c", _SLOW_DESIGN], capture_output=True, text=True, timeout=300,
        cwd=tmp_path, env=env,
    )  # fmt: skip
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])  # -24: 60 s of CPU were not enough
    seconds, T_e, settling = map(float, r.stdout.split())
    assert seconds < 20
    # T_e = a2 / (a1 D2 D3 D4) = T_p / 0.05^3 = 800 s (a2 / a1 = m T_p / (m + k_f T_p) = T_p
    # for m / k_f = 1.1e7 s >> T_p); the step settles within its horizon of 15 T_e
    assert abs(T_e - 800) < 1 and T_e < settling < 15 * T_e


def test_the_sampled_step_at_every_kth_sample_is_the_full_one_there():
    import numpy as np
    from numpy.testing import assert_allclose

    from epid.params import Project
    from epid.tuning import STEP_POINTS, tune
    from epid.tuning.sampled import _sampled_step

    r = tune(Project(), dead_time=0.0)
    n = 7 * STEP_POINTS  # every 7th sample
    t, y = _sampled_step(r.plant, r.law, n)
    # the full response by the recursion of the sampled loop's transfer function
    from scipy.signal import lfilter

    from epid.tuning import sampled_loop

    num, den = (np.atleast_1d(np.squeeze(a)) for a in sampled_loop(r.plant, r.law))
    full = lfilter(np.concatenate([np.zeros(len(den) - len(num)), num]), den, np.ones(n))
    assert len(y) <= STEP_POINTS and t[1] == 7 * r.law.T
    assert_allclose(y, full[::7], rtol=1e-9, atol=1e-9)


# ------------------------------------------------- a sample time not a multiple of 1 ms
# Drawn (EPID_FUZZ=long, seed 20261216): a project with [plant] T = 0.0001 (and others),
# then epid export-c --loaded --law improved --out ctrl-loaded --check: a ValueError
# traceback, "sample time 0.0001 s is not a whole multiple of dt 0.001 s". Any T inside
# the key's range (0.1 ms .. 1 s) that is not a whole multiple of the simulator's 1 ms
# step (2.5 ms, 0.5 ms, 0.1 ms) did so, in export-c and in every simulate experiment.
# The drive now integrates with the largest step below 1 ms that divides T.


def test_the_integration_step_divides_any_sample_time():
    from epid.sim.plant import integration_step

    assert integration_step(0.01, 1e-3) == (1e-3, 10)  # the paper's T: unchanged, exactly
    assert integration_step(0.0025, 1e-3) == (0.0025 / 3, 3)
    assert integration_step(1e-4, 1e-3) == (1e-4, 1)
    for T in (1e-4, 3.3e-4, 0.0025, 0.0137, 1.0):
        h, n = integration_step(T, 1e-3)
        assert h <= 1e-3 and abs(n * h - T) <= 1e-12 * T, T


@pytest.mark.parametrize("T", [0.0025, 0.0001])
def test_a_drive_sampled_at_a_fraction_of_a_millisecond_simulates_and_fits(tmp_path, T):
    # simulator truth: T_p 0.15 s, K_p 0.22 MPa/V, dead time 0.01 s (the project's
    # defaults, Table 1); fit-step finds them in the noise-free step log of this T as on
    # the paper's 10 ms (0.1501 s, 0.2200 MPa/V there)
    p = tmp_path / "rig.toml"
    p.write_text(f"[plant]\nT = {T}\n")
    log = tmp_path / "step.csv"
    r = runner.invoke(app, ["simulate", "step", "--no-noise", "--out", str(log),
                            "--project", str(p)])  # fmt: skip
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["fit-step", str(log), "--project", str(p), "--json"])
    assert r.exit_code == 0, r.output
    fit = json.loads(r.stdout)
    assert_allclose([fit["T_p"], fit["K_p"]], [0.15, 0.22e6], rtol=0.01)
    assert_allclose(fit["dead_time"], 0.01, rtol=0.05)


@pytest.mark.long  # 12 s: a whole export-c --check at T = 2.5 ms (README: Development)
def test_export_check_on_a_2_5_ms_drive_runs_and_its_c_passes(tmp_path):
    # the drawn command (gcc is assumed; PIL runs where qemu is, and is not asserted): every
    # check of the C passes; the closed loop is judged, not assumed (issue 18): the improved
    # law's loaded gains at 2.5 ms overshoot by some mm there (2.78 mm on 2026-12-22), and
    # the accuracy check says so in mm
    p = tmp_path / "rig.toml"
    p.write_text("[plant]\nT = 0.0025\n")
    out = tmp_path / "c"
    r = runner.invoke(app, ["export-c", "--loaded", "--law", "improved", "--check", "--out",
                            str(out), "--project", str(p), "--json"])  # fmt: skip
    check = json.loads(r.stdout)["check"]
    closed_loop = {"accuracy", "linear loop"}
    c_failed = [n for n, c in check["checks"].items()
                if c["status"] == "FAIL" and n not in closed_loop]  # fmt: skip
    assert c_failed == [], r.output
    assert check["checks"]["back-to-back"]["status"] == "pass"
    assert check["checks"]["SIL"]["status"] == "pass"
    acc = check["checks"]["accuracy"]
    assert acc["status"] in ("pass", "FAIL") and " mm (worst " in acc["figure"]
    assert r.exit_code == (0 if acc["status"] == "pass" else 1)
    assert "static const int N_SUB = 3;" in (out / "epid_plant.c").read_text()  # 3 x 0.833 ms
