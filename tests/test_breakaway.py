"""Breakaway detection (epid.identify.breakaway) and ``epid breakaway``.

Truths: the simulator's (``run_experiment("ramp")``: F_s 35 N unloaded / 44 N loaded from
``[friction]``, the command at the true breakaway in ``truth["events"]``), the paper's
Figure 5 values (35 N / 1.85 V, 44 N / 2.25 V) for the shipped logs, and hand-made
synthetic arrays.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError, EpidWarning
from epid.identify.breakaway import find_breakaways
from epid.params import Project
from epid.projectfile import load_project
from epid.sim.experiments import run_experiment
from epid.sim.write import write_log
from epid.valve import Curve
from tests.rigs import ramp_arrays

DATA = Path(__file__).resolve().parents[1] / "data"
P = Project()
Q = 1.0 / (P.plant.K_AD * P.plant.K_m)  # one position count, 0.244 mm
runner = CliRunner()


def _arrays(sim) -> dict[str, np.ndarray]:
    return ramp_arrays(P, sim)


def _find(d: dict, **kw):
    opts = dict(
        A=P.plant.A,
        curve=Curve.from_valve(P.valve),
        T_p=P.pressure.T_p,
        quantum=Q,
        stroke=P.plant.stroke,
    )
    opts.update(kw)
    return find_breakaways(d["t"], d["u_A"], d["u_B"], d["p_A"], d["p_B"], d["x"], **opts)


@pytest.mark.parametrize("loaded", [False, True])
@pytest.mark.parametrize("rate", [0.05, 0.1])
@pytest.mark.parametrize("seed,noise", [(0, True), (7, True), (0, False)])
def test_simulated_ramps_within_targets(loaded: bool, rate: float, seed: int, noise: bool):
    # simulator truth: F_s of [friction], u_co = command at the true breakaway (issue 4:
    # F_s within 5 %, u_co within 0.05 V, both directions)
    sim = run_experiment("ramp", P, loaded=loaded, seed=seed, noise=noise, rate=rate)
    res = _find(_arrays(sim))
    truth = sim.truth["events"]
    assert [e.direction for e in res.events] == [+1, -1]
    for e, tr in zip(res.events, truth, strict=True):
        assert_allclose(e.F_s, tr["F_s"], rtol=0.05)
        assert_allclose(e.u_co, tr["u_co"], atol=0.05)
        # the onset is found after the true one by the creep before the first count
        assert -0.02 <= e.t_break - tr["t_break"] <= 0.3
        assert e.sigma_F > 0 and e.sigma_t > 0


def test_faster_ramp_warns_and_stays_close():
    # 0.3 V/s: rate * T_p = 0.045 V > 0.02 V -> EpidWarning; still within the targets
    sim = run_experiment("ramp", P, loaded=False, seed=3, rate=0.3)
    with pytest.warns(EpidWarning, match="leads the pressure"):
        res = _find(_arrays(sim))
    for e, tr in zip(res.events, sim.truth["events"], strict=True):
        assert_allclose(e.F_s, 35.0, rtol=0.05)
        assert_allclose(e.u_co, tr["u_co"], atol=0.05)


def test_static_equivalent_is_the_valve_curve_inverse():
    # u_static = u_dz + (F_s / A) / slope on the linear part: 0.95 + 35 N / A / 0.22 MPa/V
    # = 1.850 V for F_s = 35 N (the project's unloaded pair), 2.082 V for 44 N
    sim = run_experiment("ramp", P, loaded=True, seed=1, noise=False)
    res = _find(_arrays(sim))
    for e in res.events:
        assert_allclose(e.u_static, 0.95 + e.F_s / P.plant.A / 0.22e6, atol=1e-9)
    assert_allclose(res.mean("u_static"), 0.95 + 44.0 / P.plant.A / 0.22e6, atol=0.02)


@pytest.mark.parametrize(
    "name,loaded,F_paper,u_paper",
    [("ramp.csv", False, 35.0, 1.85), ("ramp_loaded.csv", True, 44.0, 2.25)],
)
def test_shipped_logs_give_the_papers_values(name, loaded, F_paper, u_paper):
    # paper, Figure 5: 35 N / 1.85 V unloaded, 44 N / 2.25 V loaded
    r = runner.invoke(app, ["breakaway", str(DATA / name), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert len(d["events"]) == 2
    assert [e["direction"] for e in d["events"]] == [1, -1]
    for e in d["events"]:
        assert_allclose(e["F_s"], F_paper, rtol=0.05)
        assert_allclose(e["u_co"], u_paper, atol=0.05)
    assert_allclose(d["F_s"], F_paper, rtol=0.05)
    assert d["units"]["F_s"] == "N" and d["units"]["events.u_co"] == "V"


def test_synthetic_onset_sub_sample():
    # constant, then x = c + 0.5 a tau^2 from t0 = 5.034 s (between samples): the fit must
    # find t0 to a fraction of the 10 ms sample; F = 4 N/s * t, so F_s = 4 * t0
    t = np.arange(0.0, 8.0, 0.01)
    t0 = 5.034
    tau = np.maximum(t - t0, 0.0)
    x = 0.25 + 0.5 * 2.0 * tau**2
    A = P.plant.A
    u_A = np.where(t > 1.0, 1.0 + 0.1 * (t - 1.0), 0.0)
    p_A = 4.0 * t / A
    res = find_breakaways(t, u_A, 0 * t, p_A, 0 * t, x, A=A)
    (e,) = res.events
    assert_allclose(e.t_break, t0, atol=0.003)
    assert_allclose(e.F_s, 4.0 * t0, atol=0.02)
    assert_allclose(e.u_co, 1.0 + 0.1 * (t0 - 1.0), atol=1e-3)
    assert e.direction == 1


def _synthetic_ramp(n: float = 8.0):
    t = np.arange(0.0, n, 0.01)
    tau = np.maximum(t - 5.0, 0.0)
    x = 0.25 + tau**2
    u = np.where(t > 1.0, 1.0 + 0.2 * (t - 1.0), 0.0)
    p = np.clip(0.22e6 * (u - 0.95), 0.0, None)
    return t, u, p, x


def test_no_motion_names_the_largest_force():
    sim = run_experiment("ramp", P, loaded=False, seed=0)
    d = _arrays(sim)
    k = int(np.searchsorted(d["t"], sim.truth["events"][0]["t_break"] - 2.0))
    cut = {key: v[:k] for key, v in d.items()}
    # 2 s before the breakaway: 35 N - 2 s * 0.05 V/s * 0.22 MPa/V * A = 31.1 N
    msg = r"no motion.*largest force reached was 3[01]\.\d N.*longer"
    with pytest.raises(DataError, match=msg):
        _find(cut, where="cut.csv")


def test_motion_from_the_first_sample():
    t, u, p, x = _synthetic_ramp()
    x = 0.25 + 0.05 * t  # moving all along
    with pytest.raises(DataError, match="moves from the first sample"):
        find_breakaways(t, u, 0 * t, p, 0 * t, x, A=P.plant.A, quantum=Q, where="m.csv")


def test_end_stop():
    t, u, p, x = _synthetic_ramp()
    x = P.plant.stroke - (x - 0.25)  # rests at the stroke end, moves back
    x = np.where(t < 5.0, P.plant.stroke, x)
    with pytest.raises(DataError, match="end stop"):
        find_breakaways(t, u, 0 * t, 0 * t, p, x, A=P.plant.A, stroke=P.plant.stroke)


def test_both_valves_ramping():
    t, u, p, x = _synthetic_ramp()
    with pytest.raises(DataError, match="both valves"):
        find_breakaways(t, u, u, p, 0.5 * p, x, A=P.plant.A)


def test_cli_save_and_offset_choice(tmp_path: Path):
    proj = tmp_path / "rig.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    log = str(DATA / "ramp_loaded.csv")
    r = runner.invoke(app, ["breakaway", log, "--loaded", "--save", "--project", str(proj)])
    assert r.exit_code == 0, r.output
    assert "saved [friction.loaded]" in r.stdout
    fr = load_project(proj).friction(True)
    # default --offset static: u_co = the static equivalent, 0.95 + 44 N / A / K_p = 2.08 V
    assert_allclose(fr.u_co, 2.08, atol=0.03)
    assert_allclose(fr.F_s, 44.0, rtol=0.05)
    r = runner.invoke(
        app,
        ["breakaway", str(DATA / "ramp_loaded.csv"), "--loaded", "--save", "--offset", "logged",
         "--project", str(proj)],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    assert_allclose(load_project(proj).friction(True).u_co, 2.25, atol=0.05)  # paper, Fig. 5b


def test_cli_plot_and_errors(tmp_path: Path):
    png = tmp_path / "b.png"
    r = runner.invoke(app, ["breakaway", str(DATA / "ramp.csv"), "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert png.stat().st_size > 1000
    assert "breakaway A" in r.stdout and "breakaway B" in r.stdout
    # a log without motion: exit 1, one line
    sim = run_experiment("ramp", P, loaded=False, seed=0)
    k = int(np.searchsorted(sim.columns["t [s]"], 3.0))
    sim.columns = {key: v[:k] for key, v in sim.columns.items()}
    path = tmp_path / "short.csv"
    write_log(sim, path)
    r = runner.invoke(app, ["breakaway", str(path)])
    assert r.exit_code == 1
    assert "no motion" in r.output and "Traceback" not in r.output


def test_too_few_samples():
    t = np.arange(0.0, 0.2, 0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DataError, match="samples"):
            find_breakaways(t, t, t, t, t, t, A=P.plant.A)


# ------------------------------------------------------------- F_c from the run-away, CLI


@pytest.mark.parametrize("name,loaded", [("ramp.csv", False), ("ramp_loaded.csv", True)])
def test_shipped_logs_give_F_c_per_direction(name, loaded):
    # the shipped logs' truth: F_c = 0.7 F_s = 24.5 N unloaded, 30.8 N loaded (data/README)
    args = ["breakaway", str(DATA / name), "--json"] + ["--loaded"] * loaded
    r = runner.invoke(app, args)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    truth = 30.8 if loaded else 24.5
    for key in ("pos", "neg"):
        c = d["coulomb"][key]
        assert_allclose(c["F_c"], truth, rtol=0.01)
        assert c["ci"][0] <= truth <= c["ci"][1]
    assert_allclose(d["F_c"], truth, rtol=0.01)
    a = d["coulomb"]["asymmetry"]
    assert a["ci"][0] <= 0.0 <= a["ci"][1]
    assert d["units"]["coulomb.pos.F_c"] == "N" and d["units"]["events.runaway.w_mean"] == "m/s"


def _rig_log(tmp_path: Path, project: Project, name: str = "rig.csv", **cut) -> Path:
    sim = run_experiment("ramp", project, loaded=False, seed=2)
    if cut:
        k = int(np.searchsorted(sim.columns["t [s]"], cut["until"]))
        sim.columns = {key: v[:k] for key, v in sim.columns.items()}
    return write_log(sim, tmp_path / name)


def test_save_on_a_rig_whose_F_s_is_below_the_old_default(tmp_path: Path):
    # issue 10: F_s = 23.7 N < the default F_c 24.5 N refused --save and lost the result;
    # now F_s and the run-away's F_c (truth 0.8 * 23.7 = 18.96 N) are saved
    import dataclasses

    fr = dataclasses.replace(P.friction_unloaded, F_s=23.7, F_c=18.96)
    log = _rig_log(tmp_path, dataclasses.replace(P, friction_unloaded=fr))
    proj = tmp_path / "rig.toml"
    proj.write_text("")  # a --project must exist (issue 14)
    r = runner.invoke(app, ["breakaway", str(log), "--save", "--project", str(proj)])
    assert r.exit_code == 0, r.output
    saved = load_project(proj).friction(False)
    assert_allclose([saved.F_s, saved.F_c], [23.7, 18.96], rtol=0.02)
    assert saved.F_s_asym == 0.0 and saved.F_c_asym == 0.0  # not significant: symmetric
    assert "F_c" in r.stdout and "F_c_asym" in r.stdout  # the saved line names them


def test_a_run_away_that_is_cut_saves_F_s_and_the_relative_F_c(tmp_path: Path):
    # the log ends 0.12 s after A's breakaway (t 19.17 s in the seed-2 log): no F_c from it;
    # F_c stays a default and follows the new F_s (0.7 F_s)
    sim = run_experiment("ramp", P, loaded=False, seed=2)
    t_break = sim.truth["events"][0]["t_break"]
    log = _rig_log(tmp_path, P, until=t_break + 0.12)
    proj = tmp_path / "p.toml"
    proj.write_text("")
    r = runner.invoke(app, ["breakaway", str(log), "--save", "--project", str(proj), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["F_c"] is None and "the log ends at the breakaway" in d["events"][0]["runaway"]["note"]
    fr = load_project(proj).friction(False)
    assert_allclose(fr.F_c, 0.7 * fr.F_s)
    assert "friction.unloaded.F_c" not in load_project(proj).sources


def _force_log(tmp_path: Path, keep: tuple[str, ...], until: float | None = None) -> Path:
    """The shipped unloaded ramp with its force A (p_A - p_B) as a sensor column F [N]."""
    import pandas as pd

    df = pd.read_csv(DATA / "ramp.csv")
    tr = P.transducer
    p_A = tr.gain * df["up_A [V]"] + tr.offset
    p_B = tr.gain * df["up_B [V]"] + tr.offset
    df["F [N]"] = P.plant.A * (p_A - p_B)
    if until is not None:
        df = df[df["t [s]"] < until]
    path = tmp_path / "force.csv"
    df[list(keep)].to_csv(path, index=False)
    return path


def test_a_force_sensor_log_without_commands(tmp_path: Path):
    # t, x and a force sensor only: the same events (F_s 35 N, F_c 24.5 N), no u_co
    log = _force_log(tmp_path, ("t [s]", "x [m]", "F [N]"))
    proj = tmp_path / "p.toml"
    proj.write_text("")
    r = runner.invoke(app, ["breakaway", str(log), "--json", "--save", "--project", str(proj)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert [e["direction"] for e in d["events"]] == [1, -1]
    assert all(e["u_co"] is None and e["u_static"] is None for e in d["events"])
    assert_allclose([e["F_s"] for e in d["events"]], [35.0, 35.0], rtol=0.03)
    assert_allclose(d["F_c"], 24.5, rtol=0.01)
    assert d["force"] == "F"
    saved = load_project(proj)
    assert_allclose(saved.friction(False).F_c, 24.5, rtol=0.01)
    assert "friction.unloaded.u_co" not in saved.sources  # no command: u_co not written
    png = tmp_path / "f.png"
    r = runner.invoke(app, ["breakaway", str(log), "--plot", str(png)])
    assert r.exit_code == 0 and "breakaway +x" in r.stdout and "breakaway -x" in r.stdout
    assert png.stat().st_size > 1000  # the figure without commands or pressures


def test_one_pressure_and_another_area(tmp_path: Path):
    # valve A's ramp only, chamber B vented (0 V) and not logged: F = area * p_A; with
    # twice the project's area the breakaway force doubles (2 x 35 N)
    log = _force_log(tmp_path, ("t [s]", "u_A [V]", "up_A [V]", "x [m]"), until=30.0)
    base = ["breakaway", str(log), "--col", "p=up_A [V]", "--json"]
    r = runner.invoke(app, base)
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert_allclose(d["F_s"], 35.0, rtol=0.03)
    assert d["force"] == "A p_A"
    r2 = runner.invoke(app, [*base, "--area", str(2 * P.plant.A)])
    assert r2.exit_code == 0, r2.output
    assert_allclose(json.loads(r2.stdout)["F_s"], 2 * d["F_s"], rtol=1e-6)


def test_no_force_column_names_what_is_needed(tmp_path: Path):
    # neither pressures nor a force sensor: the paper's ramp log's columns that are missing,
    # all at once, ready to paste (issue 11, point 15)
    log = _force_log(tmp_path, ("t [s]", "u_A [V]", "u_B [V]", "x [m]"))
    r = runner.invoke(app, ["breakaway", str(log)])
    assert r.exit_code == 1
    assert "--col p_A=NAME --col p_B=NAME" in r.stderr
    assert "Traceback" not in r.output


@pytest.mark.parametrize("value", ["inf", "nan", "0", "-1e-4", "1e300"])
def test_area_out_of_range_is_refused_at_the_edge(value):
    for cmd in ("breakaway", "friction"):
        r = runner.invoke(app, [cmd, str(DATA / "ramp.csv"), "--area", value])
        assert r.exit_code == 2, (cmd, value, r.output)
        assert "1e-06 .. 0.1 m^2" in r.stderr


# ------------------------------------------------------ stuck transducer (issue 23)


def _frozen(tmp_path: Path, column: int, value: str | None = None, name: str = "x.csv") -> Path:
    """data/ramp.csv with one column (3: up_A, 4: up_B) frozen at its first reading (or at
    ``value``), as a transducer that is stuck writes it."""
    lines = (DATA / "ramp.csv").read_text().splitlines()
    first = value if value is not None else lines[1].split(",")[column]
    out = [lines[0]]
    for line in lines[1:]:
        f = line.split(",")
        f[column] = first
        out.append(",".join(f))
    path = tmp_path / name
    path.write_text("\n".join(out) + "\n")
    return path


def test_a_stuck_chamber_A_transducer_is_an_error_naming_its_column(tmp_path: Path):
    """Issue 23: up_A frozen while u_A ramps gave F_s = 0.17 N, saved, with only a warning
    about the direction of x. The share (a quarter of the valve curve's rise) was chosen on
    data/ramp.csv (both chambers rise by 0.89 of it); validated on the cases below."""
    log = _frozen(tmp_path, 3)
    proj = tmp_path / "rig.toml"
    proj.write_text("")
    r = runner.invoke(app, ["breakaway", str(log), "--save", "--project", str(proj)])
    assert r.exit_code == 1, r.output
    err = [x for x in r.output.splitlines() if x.startswith("epid: error:")]
    assert len(err) == 1
    assert "chamber A (column up_A [V]) stays at" in err[0]
    assert "valve A's command (column u_A [V]) ramps from 0 to 1.89 V" in err[0]
    assert "stuck or disconnected" in err[0] and "--col p_A=COLUMN" in err[0]
    assert proj.read_text() == ""  # nothing saved


def test_a_stuck_chamber_B_transducer_is_an_error(tmp_path: Path):
    # validation: the other chamber, frozen at a mid-range reading (2 V, 0.22 MPa)
    r = runner.invoke(app, ["breakaway", str(_frozen(tmp_path, 4, "2.000000"))])
    assert r.exit_code == 1 and "chamber B (column up_B [V]) stays at 0.223 MPa" in r.output


def test_a_transducer_reading_only_noise_is_an_error():
    # validation: chamber A's transducer disconnected (its noise around 0 Pa only)
    sim = run_experiment("ramp", P, seed=3)
    d = _arrays(sim)
    d["p_A"] = np.random.default_rng(3).normal(0.0, 2.8e3, d["p_A"].size)
    with pytest.raises(DataError, match=r"chamber A \(column p_A\) barely moves .* looks stuck"):
        _find(d)


@pytest.mark.parametrize(
    "loaded, seed, rate", [(False, 1, 0.02), (True, 2, 0.05), (True, 5, 0.1), (False, 9, 0.1)]
)
def test_working_transducers_are_not_flagged(loaded: bool, seed: int, rate: float):
    # validation: simulated ramps of other seeds, rates and loads (their chambers rise by
    # 0.86-0.91 of the curve's rise) find both breakaways
    sim = run_experiment("ramp", P, loaded=loaded, seed=seed, rate=rate)
    res = _find(_arrays(sim))
    assert [e.direction for e in res.events] == [+1, -1]


def test_a_project_curve_with_a_dead_zone_0_4_V_low_does_not_flag(tmp_path: Path):
    # validation: the check reads the project's curve; one whose dead zone is 0.4 V too
    # low expects 0.29 MPa where the shipped log rises by 0.18 (0.62 of it, over 0.25)
    proj = tmp_path / "rig.toml"
    proj.write_text("[valve]\nu_dz = 0.55\n")
    for name in ("ramp.csv", "ramp_loaded.csv"):
        r = runner.invoke(app, ["breakaway", str(DATA / name), "--project", str(proj)])
        assert r.exit_code == 0, r.output
