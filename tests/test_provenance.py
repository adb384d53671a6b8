"""What saved values were computed from (epid/provenance.py), stale gains, and the project's
ranges, [columns] map and --init (issues 12 and 14)."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError
from epid.params import SECTIONS, Project
from epid.projectfile import load_project

runner = CliRunner()
DATA = Path(__file__).resolve().parent.parent / "data"
BORE_25 = "[plant]\nA = 4.909e-4   # 25 mm bore\n"


def _tuned_K_R(text: str, loaded: bool = False) -> float:
    """K_R of tune's default design (the robust damping optimum, issue 19) for the project
    text (the tuner, not the export, is the truth here)."""
    import warnings

    from epid.errors import EpidWarning
    from epid.projectfile import parse_project
    from epid.tuning import default_design

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EpidWarning)
        return default_design(parse_project(text, "p"), loaded)[0].K_R


def _export(tmp_path: Path, project: Path, *extra: str):
    # the paper's I-PD: these are its gains (the adaptive law has none)
    out = tmp_path / f"c{len(list(tmp_path.iterdir()))}"
    r = runner.invoke(
        app,
        ["export-c", "--law", "paper", "--out", str(out), "--project", str(project), "--json",
         *extra],
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout), r.stderr


# ------------------------------------------------------------------------------ gains


def test_export_on_another_plant_retunes_and_says_why(tmp_path):
    # issue 12, point 4: with a 25 mm bore export-c exported the paper's K_R = 10.45, exit 0
    f = tmp_path / "rig.toml"
    f.write_text(BORE_25)
    data, err = _export(tmp_path, f)
    expected = _tuned_K_R(BORE_25)  # Eq. 15 with A = 4.909e-4: K_R scales as 1/A
    # (the loop gain K_R b0 and so the robust ratios are the 15 mm bore's: K_R 1.8366 there)
    assert_allclose(expected, 1.8366 * 1.767e-4 / 4.909e-4, rtol=0.01)
    assert_allclose(data["constants"]["K_R"], expected, rtol=1e-6)
    assert "retuned [controller.unloaded]" in err and "plant.A 176.7 mm^2 -> 490.9 mm^2" in err
    # --keep-gains exports the saved (here the paper's) gains, with a warning
    data, err = _export(tmp_path, f, "--keep-gains")
    assert_allclose(data["constants"]["K_R"], 10.45, rtol=1e-6)
    assert "warning: --keep-gains: using the paper's gains" in err and "plant.A" in err


def test_the_papers_plant_exports_the_robust_design(tmp_path):
    # issue 19: the default gains (the paper's design) are unstable with the paper's own
    # 10 ms dead time; export-c retunes them by tune's default, the robust design
    f = tmp_path / "rig.toml"
    f.write_text("[plant]\nm_p = 0.91\n")  # the paper's value, typed in
    data, err = _export(tmp_path, f)
    assert_allclose(data["constants"]["K_R"], _tuned_K_R(""), rtol=1e-6)
    assert "retuned [controller.unloaded]: the default gains, the paper's design, miss" in err
    data, err = _export(tmp_path, f, "--keep-gains")  # the paper's, and nothing to warn of
    assert_allclose(data["constants"]["K_R"], 10.45, rtol=1e-6)
    assert "retuned" not in err and "warning" not in err


@pytest.mark.parametrize(
    "command", [pytest.param("run", marks=pytest.mark.long), "demo"]
)  # the same warnings by both fronts; run's in the long profile
def test_the_chain_keeping_the_gains_of_another_plant_warns_with_the_changed_values(
    tmp_path, command, monkeypatch
):
    # issue 12, point 4 for the chain (epid.chain.run._tune_stages): --keep-gains on a 25 mm
    # bore uses the paper's gains, and says so naming the values that changed, as
    # export-c does: a warning line, and the tune stages' notes (the report's). The exports'
    # C checks are not what this test holds (tests/test_chain.py runs them): a stand-in
    # verdict saves their 20 s
    from epid.codegen import check as chk
    from epid.codegen.verdict import Check, Verdict

    def run_checks(files, project, traj, params, prefix, case, **kwargs):  # noqa: ARG001
        return Verdict(case, [Check("accuracy", True, "stand-in")])

    monkeypatch.setattr(chk, "run_checks", run_checks)
    f = tmp_path / "rig.toml"
    f.write_text(BORE_25)
    if command == "run":
        logs = tmp_path / "rig"
        logs.mkdir()
        (logs / "step.csv").write_text((DATA / "step.csv").read_text())
        (logs / "epid-run.toml").write_text('[step]\nfile = "step.csv"\n')
        args = ["run", str(logs)]
    else:
        args = ["demo"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "out"), "--no-pil", "--keep-gains",
                            "--project", str(f), "--json"])  # fmt: skip
    d = json.loads(r.stdout)
    # the controllers are judged on this project's drive (a 25 mm bore fed the 15 mm rig's
    # logs): its verdict decides the exit code; the warnings are what this test holds
    assert r.exit_code == (0 if d["ok"] else 1), r.output
    notes = {s["name"]: s["note"] for s in d["stages"]}
    for stage, section in (("tune", "unloaded"), ("tune --loaded", "loaded")):
        # plant.A: BORE_25 against Table 1's 15 mm bore (176.7 mm^2)
        # (other values may follow; the step's T_p under run, 0.09 % off the paper's
        # 0.15 s, is within the 1 % staleness tolerance and is not one of them)
        said = (f"--keep-gains: using the paper's gains of [controller.{section}], tuned for "
                "other values (plant.A 176.7 mm^2 -> 490.9 mm^2")  # fmt: skip
        assert said in notes[stage]
        assert f"epid: warning: {said}" in r.stderr
    # the gains kept are the paper's (Table 2), not retuned for the bore (K_R ~ 1/A: 3.76)
    by = {c["quantity"]: c["epid"] for c in d["comparisons"]}
    assert_allclose([by["K_R, unloaded (Eq. 15)"], by["K_R, loaded (Eq. 15)"]], [10.45, 0.98])


def test_tune_save_records_what_it_tuned_from(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text(BORE_25)
    r = runner.invoke(app, ["tune", "--save", "--project", str(f)])
    assert r.exit_code == 0, r.output
    rec = tomllib.loads(f.read_text())["sources"]["controller.unloaded@tune"]
    assert "plant.A = 0.0004909" in rec and "pressure.T_p = 0.15" in rec
    data, err = _export(tmp_path, f)
    assert "retuned" not in err
    assert_allclose(data["constants"]["K_R"], _tuned_K_R(BORE_25), rtol=1e-6)
    r = runner.invoke(app, ["params", "--check", "--project", str(f)])
    # the loaded section still holds the paper's gains, for the 15 mm bore
    assert r.exit_code == 1 and "[controller.unloaded]" not in r.stdout
    assert "[controller.loaded] K_R, T_1, T_D: the paper's gains" in r.stdout
    # T_p identified afterwards: the saved gains are stale
    text = f.read_text().replace("[plant]", "[pressure]\nT_p = 0.3\n\n[plant]")
    f.write_text(text)
    data, err = _export(tmp_path, f)
    assert "pressure.T_p 0.15 s -> 0.3 s" in err
    assert_allclose(data["constants"]["K_R"], _tuned_K_R(text), rtol=1e-6)
    r = runner.invoke(app, ["params", "--check", "--project", str(f)])
    assert r.exit_code == 1 and "[controller.unloaded] K_R, T_1, T_D" in r.stdout


def test_gains_typed_by_hand_are_used_as_given(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text(BORE_25 + "[controller.unloaded]\nK_R = 5.0\n")
    data, err = _export(tmp_path, f)
    assert data["constants"]["K_R"] == 5.0
    assert "gains set in the project file: used as given" in err


def test_simulate_square_retunes_too(tmp_path):
    f = tmp_path / "rig.toml"
    f.write_text(BORE_25)
    args = ["simulate", "square", "--duration", "2", "--out", str(tmp_path / "sq.csv")]
    r = runner.invoke(app, [*args, "--project", str(f)])
    assert r.exit_code == 0, r.output
    assert "retuned [controller.unloaded]" in r.stderr


def test_tune_load_mass_save_records_the_mass(tmp_path):
    # issue 14, point 8: 'tune --load-mass 0 --save' wrote the 0.91 kg gains into the
    # loaded section without recording the mass
    f = tmp_path / "rig.toml"
    f.write_text("")
    r = runner.invoke(app, ["tune", "--load-mass", "0", "--save", "--project", str(f)])
    assert r.exit_code == 0, r.output
    assert "[plant] m_L = 0 kg (--load-mass)" in r.stdout
    p = load_project(f)
    assert p.plant.m_L == 0.0
    # m = m_p: the unloaded design (the robust one, exported by default: issue 19)
    assert_allclose(p.controller(True).K_R, _tuned_K_R(""), rtol=1e-9)
    from epid.tuning.gains import check_gains

    assert check_gains(p, True).status == "tuned"


# ------------------------------------------------------------------ order independence


def test_stale_breakaway_after_hysteresis_and_what_fit_step_took(tmp_path):
    # issue 12, point 5: results depended on the order of the commands, silently
    f = tmp_path / "rig.toml"
    f.write_text("")
    r = runner.invoke(app, ["breakaway", str(DATA / "ramp.csv"), "--save", "--project", str(f)])
    assert r.exit_code == 0, r.output
    assert "took " in r.stderr and "valve.u_dz = 0.95 V" in r.stderr
    r = runner.invoke(app, ["params", "--check", "--project", str(f)])
    assert r.exit_code == 0, r.output
    r = runner.invoke(
        app, ["hysteresis", str(DATA / "sweep.csv"), "--valve", "A", "--save", "--project", str(f)]
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["params", "--check", "--project", str(f)])
    assert r.exit_code == 1
    line = next(x for x in r.stdout.splitlines() if "friction.unloaded.F_s" in x)
    assert "epid breakaway" in line and "valve.width" in line and "breakaway --save" in line
    r = runner.invoke(app, ["fit-step", str(DATA / "step.csv"), "--project", str(f)])
    assert r.exit_code == 0, r.output
    took = next(x for x in r.stderr.splitlines() if "valve.width" in x)
    assert "from the project (epid hysteresis" in took


# --------------------------------------------------------------------------- columns


def test_columns_map_is_used_and_overridden(tmp_path):
    text = (DATA / "step.csv").read_text().splitlines()
    text[0] = "time,cmd_A,cmd_B,pa_volts,pb_volts,pos"
    log = tmp_path / "rig_step.csv"
    log.write_text("\n".join(text) + "\n")
    ref = runner.invoke(app, ["fit-step", str(DATA / "step.csv"), "--json"])
    T_ref = json.loads(ref.stdout)["T_p"]
    f = tmp_path / "rig.toml"
    f.write_text(
        '[columns]\nt = "time"\nu = "cmd_A"\np = "pa_volts"\nx = "pos"\n'
        '[columns.units]\np = "V"\nt = "s"\n'
    )
    r = runner.invoke(app, ["fit-step", str(log), "--json", "--project", str(f)])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["T_p"] == T_ref and json.loads(r.stdout)["output"] == "pa_volts"
    # --col wins over the map
    r = runner.invoke(app, ["fit-step", str(log), "--json", "--project", str(f),
                            "--col", "u=cmd_B"])  # fmt: skip
    assert r.exit_code == 1 and "no step" in r.stderr  # valve B's command is not stepped
    # a bad map is refused with the role
    f.write_text('[columns]\nq = "x"\n')
    r = runner.invoke(app, ["fit-step", str(log), "--project", str(f)])
    assert r.exit_code == 1 and "[columns] unknown role 'q'" in r.stderr


def _rig_log(tmp_path, name):
    """A shipped log with the README rig's column names, time in ms, position in mm
    (the same numbers: a fit of it must give the shipped log's result)."""
    lines = (DATA / f"{name}.csv").read_text().splitlines()
    rows = [[float(v) for v in ln.split(",")] for ln in lines[1:]]
    out = ["time_ms,cmd_A,cmd_B,pA_volts,pB_volts,pos"]
    out += [",".join(f"{v:.10g}" for v in (1e3 * r[0], *r[1:5], 1e3 * r[5])) for r in rows]
    log = tmp_path / f"rig_{name}.csv"
    log.write_text("\n".join(out) + "\n")
    return log


def test_columns_map_by_valve_role_serves_the_unqualified_roles_and_back(tmp_path):
    # issue 12: the README's map names valve A's roles (u_A, p_A); fit-step and a plain
    # hysteresis read u and p, and failed "no column for role 'u'". Mapped as u / p,
    # hysteresis --valve A failed "no column for role 'u_A'". Expected numbers: the same
    # command on the shipped log (the same samples under the paper's names).
    step, sweep = _rig_log(tmp_path, "step"), _rig_log(tmp_path, "sweep")
    units = '[columns.units]\nt = "ms"\np_A = "V"\np_B = "V"\nx = "mm"\n'
    by_valve = tmp_path / "readme.toml"  # the README's map
    by_valve.write_text(
        '[columns]\nt = "time_ms"\nu_A = "cmd_A"\nu_B = "cmd_B"\np_A = "pA_volts"\n'
        'p_B = "pB_volts"\nx = "pos"\n' + units
    )
    plain = tmp_path / "plain.toml"  # the unqualified roles (and their units)
    plain.write_text(
        '[columns]\nt = "time_ms"\nu = "cmd_A"\np = "pA_volts"\n'
        + units.replace("p_A", "p").replace('p_B = "V"\n', "")
    )

    def run(*args):
        r = runner.invoke(app, [*args, "--json"])
        assert r.exit_code == 0, r.output
        return json.loads(r.stdout)

    T_ref = run("fit-step", str(DATA / "step.csv"))["T_p"]
    hy_ref = run("hysteresis", str(DATA / "sweep.csv"))
    for project in (by_valve, plain):
        fit = run("fit-step", str(step), "--project", str(project))
        assert (fit["command"], fit["output"]) == ("cmd_A", "pA_volts")
        assert_allclose(fit["T_p"], T_ref, rtol=1e-9)
        for extra in ([], ["--valve", "A"]):
            hy = run("hysteresis", str(sweep), "--project", str(project), *extra)
            assert (hy["command"], hy["pressure"]) == ("cmd_A", "pA_volts")
            assert_allclose([hy["K_p"], hy["u_lo"]], [hy_ref["K_p"], hy_ref["u_lo"]], rtol=1e-9)
    # --col still wins over the counterpart the map lent: valve B's command is not stepped
    r = runner.invoke(app, ["fit-step", str(step), "--project", str(by_valve),
                            "--col", "u=cmd_B"])  # fmt: skip
    assert r.exit_code == 1 and "no step" in r.stderr, r.output
    # and --col names a pair too: u_A given on the command line serves fit-step's u
    r = runner.invoke(app, ["fit-step", str(step), "--project", str(by_valve),
                            "--col", "u_A=cmd_B"])  # fmt: skip
    assert r.exit_code == 1 and "no step" in r.stderr, r.output


def test_a_counterpart_lent_by_the_map_gives_way_on_a_log_without_it(tmp_path):
    from epid.workflow import breakaway_file, breakaway_updates, fit_step_file

    # a step rig's map of u / p (columns this ramp log lacks): breakaway reads u_A and
    # p_A, which the map lends from u / p; on this log they are found by name instead,
    # as before the map lent them (F_s: the shipped log's own result)
    ref = breakaway_file(DATA / "ramp.csv", Project())
    p = Project(columns={"u": "command", "p": "pressure"})
    run = breakaway_file(DATA / "ramp.csv", p)
    assert run.data.columns["u_A"] == "u_A [V]"
    assert breakaway_updates(run, False) == breakaway_updates(ref, False)
    # a misspelt map on a log that needs it: the error names the mapped column
    with pytest.raises(DataError, match="no column named 'cmdA' for role 'u'"):
        fit_step_file(_rig_log(tmp_path, "step"), Project(columns={"u_A": "cmdA"}))


def test_project_columns_for_an_absent_optional_role_are_dropped(tmp_path):
    from epid.workflow import calibrate_file

    p = Project(columns={"t": "time"})  # the rig's time column; a calibration table has none
    run = calibrate_file(DATA / "calibration.csv", p)
    assert_allclose(run.result.gain, 0.248e6, rtol=0.01)  # Eq. 9


# ---------------------------------------------------------------------------- ranges


@pytest.mark.parametrize(
    "text",
    ["[plant]\nm_p = 1e308\n", "[plant]\nm_p = 1e-308\n", "[controller.unloaded]\nK_R = 1e300\n",
     "[pressure]\nT_p = 1e-300\n", "[plant]\nT = 1e9\n", "[plant]\nstroke = 0.001\n",
     "[plant]\nK_AD = 1e300\n", "[plant]\nA = 1e400\n"],
)  # fmt: skip
def test_implausible_values_are_refused_with_the_range(tmp_path, text):
    # issue 14, point 6: these crashed or looped
    f = tmp_path / "p.toml"
    f.write_text(text)
    r = runner.invoke(app, ["tune", "--project", str(f)])
    assert r.exit_code == 1, r.output
    assert "outside the plausible range" in r.stderr and str(f) in r.stderr
    assert "Traceback" not in r.output


def test_ranges_admit_other_rigs(tmp_path):
    """A 32 mm bore, 1 m stroke, the laws' 12-bit DAC over 10 V (a 16-bit DAC's 1.526e-4
    V/count writes at most 0.62 V, below the valve's u_hi: tests/test_params_adc.py), 1 ms
    sampling, a sensor of 10 V/m over the stroke read by the laws' 12-bit ADC over 10.24 V
    (4000 counts; a 16-bit ADC, 655360 counts, is more than the laws read): loads, tunes
    and exports."""
    f = tmp_path / "big.toml"
    f.write_text(
        "[plant]\nA = 8.04e-4\nV = 8.04e-4\nstroke = 1.0\nm_p = 2.5\nk_f = 150.0\n"
        "K_AD = 400.0\nK_DA = 2.442e-3\nK_m = 10.0\nT = 0.001\np_s = 6e5\n"
    )
    data, err = _export(tmp_path, f)
    assert_allclose(data["constants"]["K_R"], _tuned_K_R(f.read_text()), rtol=1e-6)
    # the adaptive law (the default) holds at most 4 samples of valve dead time in its C
    # state: at T = 1 ms the default theta = 10 ms is refused in one line, naming the fix
    # and the file; the project's data (exit 1), not an option (issue 23)
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "a"), "--project", str(f)])
    assert r.exit_code == 1 and "theta = 10 ms must be within 0 .. 4 ms" in r.output
    assert "big.toml: adaptive law" in r.stderr
    assert "sample faster or shorten the tubing" in r.output and "Traceback" not in r.output


@pytest.mark.parametrize("section", list(SECTIONS))
def test_every_key_has_a_range_and_its_ends_do_not_crash(section):
    import warnings
    from dataclasses import fields

    from epid.errors import EpidError, EpidWarning
    from epid.params import parameter_range
    from epid.tuning import tune
    from epid.tuning.gains import tune_inputs

    cls = SECTIONS[section][1]
    for f in fields(cls):
        lo, hi, text = parameter_range(section, f.name)
        assert lo < hi and (f.metadata["unit"] in text or f.metadata["unit"] == "1")
        default = getattr(SECTIONS[section][2], f.name)
        assert lo <= default <= hi
        for v in (lo, hi):
            if (v == lo and f.metadata["open_lo"]) or (v == hi and f.metadata["open_hi"]):
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # a numpy overflow would be a finding
                warnings.simplefilter("ignore", EpidWarning)  # epid's own advice is fine
                try:
                    p = Project().updated(section, {f.name: v}, source="t")
                    # tune at what it reads; not at T = 0.1 ms, where its margins take
                    # ~10 s (a 100-sample dead-time model), which says nothing more
                    name = f"{section}.{f.name}"
                    if name in tune_inputs(p, True) and (name, v) != ("plant.T", lo):
                        tune(p, loaded=True)
                except EpidError:
                    pass  # refused with a message (e.g. F_c > F_s): fine; a crash is not


def _range_ends():
    """(section, key, value) of every key at both ends of its range (an excluded end
    left out)."""
    from dataclasses import fields

    from epid.params import parameter_range

    for section, (_, cls, _) in SECTIONS.items():
        for f in fields(cls):
            lo, hi, _ = parameter_range(section, f.name)
            if not f.metadata["open_lo"]:
                yield section, f.name, lo
            if not f.metadata["open_hi"]:
                yield section, f.name, hi


def _export_at(tmp_path, section, key, value, *extra):
    """``epid export-c`` on a project holding only ``[section] key = value``: exit 0, or
    exit 1 with one ``epid: error:`` line naming the file; never a traceback."""
    f = tmp_path / f"{section}.{key}.{value:g}.toml"
    f.write_text(f"[{section}]\n{key} = {value!r}\n")
    out = tmp_path / f.stem
    r = runner.invoke(app, ["export-c", "--project", str(f), "--out", str(out), *extra])
    case = f"[{section}] {key} = {value!r}"
    assert "Traceback" not in r.output, (case, r.output)
    assert r.exception is None or isinstance(r.exception, SystemExit), (case, r.exception)
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    if "--check" in extra and r.exit_code == 1 and not errors:
        return r, out  # a verdict: checks.json says which check failed
    assert r.exit_code in (0, 1), (case, r.exit_code, r.stderr)
    if r.exit_code == 1:
        assert len(errors) == 1 and f.name in errors[0], (case, r.stderr)
    return r, out


@pytest.mark.long  # every key at both ends through export-c (about 30 s)
def test_every_key_at_both_ends_of_its_range_exports(tmp_path):
    """Issue 23, "ranges that are true": every key of every section at its range's lo
    and hi through ``epid export-c`` (the adaptive law, unloaded): exit 0 or one
    DataError line naming the file (a cross check with another key, e.g. F_c above the
    default F_s), never a traceback nor exit 2. ~30 s (122 exports). Before: [plant]
    stroke = 0.01 crashed (the 100 mm square wave left the stroke) and the law's
    refusals (A = 1e-6 m^2, T = 0.1 ms, theta = 2 s, ...) exited 2."""
    refused = {}
    for section, key, value in _range_ends():
        r, _ = _export_at(tmp_path, section, key, value)
        if r.exit_code:
            refused[f"{section}.{key} = {value:g}"] = r.stderr
    # the ends refused here, each by a cross check that another key's value lifts: the
    # sensor's upper ends with the paper's other two (40960, 1.024e6, 410000 counts), which
    # load with partners that fit (tests/test_params_adc.py)
    span = {k for k, err in refused.items() if "stroke x K_m x K_AD" in err}
    assert span == {"plant.stroke = 10", "plant.K_m = 10000", "plant.K_AD = 41000"}
    # the DAC's low end (4095 counts over 0.5 V) with the paper's u_hi = 3.2 V: it loads
    # with a valve of u_hi up to 0.4996 V (tests/test_params_adc.py)
    dac = {k for k, err in refused.items() if "K_DA x 4095" in err}
    assert dac == {"plant.K_DA = 0.000122"}


# the ends --check runs on (~7 s each; the whole walk with --check takes ~15 min, beyond
# a unit test): the stroke and the sampling time, which size every check's sequences
CHECKED_ENDS = [("plant", "stroke", 0.01), ("plant", "stroke", 10.0), ("plant", "T", 1.0)]


@pytest.mark.parametrize(("section", "key", "value"), CHECKED_ENDS)
def test_range_ends_export_and_check(tmp_path, section, key, value):
    """``export-c --check`` at a range end: runs to a verdict or one DataError line."""
    r, out = _export_at(tmp_path, section, key, value, "--check")
    if r.exit_code == 0 or (out / "checks.json").exists():
        checks = json.loads((out / "checks.json").read_text())["check"]["checks"]
        assert checks, r.output


def test_float32_underflow_is_refused_before_export():
    # issue 14, point 6: K_AD = 1e300 exported INV_K_AD = 0.0f
    import dataclasses

    from epid.codegen.export import check_float32, export_c
    from epid.laws.paper.law import ControllerParams

    with pytest.raises(DataError, match=r"K_AD = 1e\+300 overflows float32"):
        export_c(Project(), False, K_AD=1e300)
    params = ControllerParams.from_project(Project(), False)
    check_float32(params)  # the paper's values pass
    with pytest.raises(DataError, match="u_co = 1e-40 underflows float32"):
        check_float32(dataclasses.replace(params, u_co=1e-40))


# ------------------------------------------------------------------------------ init


def test_init_writes_the_papers_values(tmp_path, monkeypatch):
    # issue 14, point 8: 'params --init --project new.toml' copied ./epid.toml's values;
    # '--init --force' kept the old ones; '--init --json' printed text
    monkeypatch.chdir(tmp_path)
    Path("epid.toml").write_text("[plant]\nm_p = 2.0\n")
    r = runner.invoke(app, ["params", "--init", "--project", "new.toml"])
    assert r.exit_code == 0, r.output
    assert load_project(Path("new.toml")).plant.m_p == 0.91
    r = runner.invoke(app, ["params", "--init"])
    assert r.exit_code == 2 and "--force" in r.stderr
    r = runner.invoke(app, ["params", "--init", "--force", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["file"] == "epid.toml"
    assert load_project(Path("epid.toml")).plant.m_p == 0.91
    assert "m_p = 2.0" in Path("epid.toml.bak").read_text()
    # the written controller sections know what they were tuned from
    from epid.tuning.gains import check_gains

    p = load_project(Path("new.toml"))
    assert check_gains(p, False).status == "tuned"
    q = p.updated("plant", {"A": 4.909e-4}, source="t")
    assert check_gains(q, False).stale and math.isfinite(q.plant.A)


# ------------------------------------------- staleness with a tolerance (issue 21, point 5)

README_SEQUENCE = [
    ["calibrate", "calibration.csv"],
    ["hysteresis", "sweep.csv", "--valve", "A"],
    ["fit-step", "step.csv"],
    ["breakaway", "ramp.csv"],
    ["breakaway", "ramp_loaded.csv", "--loaded"],
    ["friction", "friction.csv"],
]


@pytest.fixture(scope="module")
def identified(tmp_path_factory) -> str:
    """The project text after the README's "Identify" sequence on the shipped logs."""
    d = tmp_path_factory.mktemp("sequence")
    f = d / "epid.toml"
    r = runner.invoke(app, ["params", "--init", "--project", str(f)])
    assert r.exit_code == 0, r.output
    for cmd, log, *extra in README_SEQUENCE:
        r = runner.invoke(app, [cmd, str(DATA / log), *extra, "--save", "--project", str(f)])
        assert r.exit_code == 0, (cmd, r.output)
    return f.read_text()


def _check(tmp_path: Path, text: str):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return runner.invoke(app, ["params", "--check", "--project", str(f)])


def test_the_readme_sequence_leaves_nothing_stale(tmp_path, identified):
    # it moved k_f by 0.02 % (65 -> 64.988 N s/m, friction), T_p by 0.09 % and K_p by
    # 0.02 % (fit-step): within their own 95 % intervals (0.4 %, 0.7 %, 0.02 % each way)
    # and the 1 % tolerance; that invalidated breakaway and the gains (6 entries, the
    # gains twice)
    r = _check(tmp_path, identified)
    assert r.exit_code == 0, r.output
    assert "no stale values" in r.stdout


@pytest.mark.parametrize("factor,stale", [(1.005, False), (1.02, True), (0.98, True)])
def test_an_input_is_stale_only_beyond_the_tolerance_and_listed_once(
    tmp_path, identified, factor, stale
):
    import re

    k_f = float(re.search(r"(?m)^k_f = ([0-9.e+-]+)", identified).group(1))
    text = re.sub(r"(?m)^k_f = [0-9.e+-]+", f"k_f = {k_f * factor!r}", identified)
    r = _check(tmp_path, text)
    assert r.exit_code == (1 if stale else 0), r.output
    if not stale:
        return
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("- ")]
    # breakaway (both) read k_f, and so did the two tunings: four sections, each once
    assert len(lines) == 4 and r.stdout.startswith("4 stale:")
    for section, refresh in (("friction.unloaded", "epid breakaway --save again"),
                             ("friction.loaded", "epid breakaway --loaded --save again"),
                             ("[controller.unloaded]", "epid tune --save"),
                             ("[controller.loaded]", "epid tune --loaded --save")):  # fmt: skip
        mine = [ln for ln in lines if ln.startswith(f"- {section}")]
        assert len(mine) == 1, (section, lines)
        assert "plant.k_f" in mine[0] and mine[0].endswith(refresh), mine[0]


def test_the_tolerance_is_relative_and_a_move_from_zero_counts():
    from epid.provenance import STALE_REL, _moved

    assert STALE_REL == 0.01
    assert not _moved(65.0, 65.0 * (1 + 0.9 * STALE_REL))
    assert _moved(65.0, 65.0 * (1 + 1.1 * STALE_REL)) and _moved(65.0, -65.0)
    assert _moved(0.0, 1e-12) and not _moved(0.0, 0.0)


def test_gains_a_drive_cannot_have_are_one_line_naming_the_file(tmp_path):
    """[plant] m_p = 0.001 kg (its range's end): no robust design, and the paper's gives
    K_R = 6.6e6 V/V, beyond K_R's range. The default (combined) law runs the gains, so
    export-c refuses in one line naming the project file (the long walk of the range ends
    found it: the line named no file)."""
    path = tmp_path / "p.toml"
    path.write_text("[plant]\nm_p = 0.001\n", encoding="utf-8")
    r = CliRunner().invoke(app, ["export-c", "--project", str(path), "--out", str(tmp_path / "c")])
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("epid: error:")]
    assert r.exit_code == 1 and len(errors) == 1, r.output
    assert "p.toml: the paper design for this drive gives [controller.unloaded] K_R" in errors[0]
    assert "--keep-gains" in errors[0]
