"""epid export-c (epid/codegen): golden text first, then compile-and-run against Python.

Tier 1 (golden text) checks what the templates receive: names, numbers that round-trip,
the exact interface of the issue, no double in the controller. Tier 2 compiles and runs
the C with gcc, clang, arm-none-eabi-gcc, qemu-system-arm and cppcheck (installed by
.ci/run) and holds it against epid.laws / epid.sim.closedloop (the truth).
"""

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.codegen import check as chk
from epid.codegen import toolchain
from epid.codegen.export import (
    CTemplate,
    c_double,
    c_float,
    export_c,
    validate_prefix,
    write,
)
from epid.errors import UsageError
from epid.laws.improved.checks import B2B_PHASES, mode_coverage, settle_ops
from epid.laws.improved.law import ImprovedParams
from epid.laws.paper.law import ControllerParams
from epid.laws.registry import LAWS, law_of
from epid.params import Project
from tests.toolchains import ran

P = Project()
runner = CliRunner()


# the paper's I-PD (the adaptive law's export: tests/test_adaptive_export.py)
@pytest.fixture(scope="module")
def unloaded():
    return export_c(P, False, "epid", date="2000-01-01", law="paper")


@pytest.fixture(scope="module")
def loaded():
    return export_c(P, True, "rig_loaded", date="2000-01-01", law="paper")


# ------------------------------------------------------------------ tier 1: golden text


def test_float_literals_round_trip():
    # %.9g identifies every float32 (IEEE 754: 9 significant digits suffice); the f suffix
    # and a decimal point make a float literal even for whole numbers.
    rng = np.random.default_rng(1)
    values = [20.0, 0.1, 1.85, 1e-7, 409.8360655737705, -3.25, 1.17549435e-38]
    values += list(rng.standard_normal(200) * 10.0 ** rng.integers(-8, 8, 200))
    for v in values:
        lit = c_float(v)
        assert lit.endswith("f") and re.search(r"[.e]", lit)
        assert np.float32(float(lit[:-1])) == np.float32(v)
    assert c_float(20.0) == "20.0f"


def test_double_literals_round_trip():
    rng = np.random.default_rng(2)
    for v in [0.5, 1e-3, 2.0 * np.pi, *rng.standard_normal(200) * 1e5]:
        lit = c_double(float(v))
        assert float(lit) == float(v) and re.search(r"[.e]", lit)
    assert c_double(4.0) == "4.0"
    with pytest.raises(ValueError):
        c_float(float("nan"))


def test_prefix_validation():
    for ok in ("epid", "rig_2", "_drive", "A"):
        assert validate_prefix(ok) == ok
    for bad in ("", "1abc", "my-drive", "a b", "int", "static", "__x", "_X1", "x" * 30):
        with pytest.raises(UsageError):
            validate_prefix(bad)


def test_prefix_validation_cli(tmp_path):
    res = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--prefix", "9lives"])
    assert res.exit_code == 2
    assert "not a C identifier" in res.output


def test_template_only_knows_braced_names():
    t = CTemplate("$(CC) $@ ${prefix}_ctrl.o $$ $x")
    assert t.substitute(prefix="abc") == "$(CC) $@ abc_ctrl.o $$ $x"
    with pytest.raises(KeyError):
        CTemplate("${missing}").substitute({})


def test_files_and_names(unloaded, loaded):
    for (ex, _), prefix in ((unloaded, "epid"), (loaded, "rig_loaded")):
        names = set(ex.files)
        assert {f"{prefix}_ctrl.h", f"{prefix}_ctrl.c", f"{prefix}_plant.h", f"{prefix}_plant.c",
                "sil_main.c", "b2b_main.c", "b2b_input.txt", "Makefile", "startup_mps2.s",
                "mps2_an386.ld", "README.md"} == names  # fmt: skip
        for name, text in ex.files.items():
            assert "${" not in text, name  # every placeholder filled
        assert "epid_" not in ex.files[f"{prefix}_ctrl.c"].replace(f"{prefix}_", "")


def test_interface_is_exactly_the_issue(unloaded):
    ex, _ = unloaded
    h = re.sub(r"\s+", " ", ex.files["epid_ctrl.h"])
    assert "} epid_ctrl_state;" in h
    assert "void epid_ctrl_init(epid_ctrl_state *s, uint16_t adc_pos);" in h
    assert (
        "uint8_t epid_ctrl_step(epid_ctrl_state *s, uint16_t adc_pos, float ref_m, "
        "uint16_t *dac_a, uint16_t *dac_b);" in h
    )


def test_controller_is_float32_only(unloaded, loaded):
    for ex, _ in (unloaded, loaded):
        for name, text in ex.files.items():
            if "_ctrl." in name:
                code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)  # comments may say "double"
                assert not re.search(r"\bdouble\b", code), name
                assert "malloc" not in code and "math.h" not in code
                # every float literal carries the f suffix
                for lit in re.findall(r"(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?[fF]?", code):
                    assert lit.endswith("f"), (name, lit)


def test_constants_are_the_reference_float32(unloaded, loaded):
    # the literals in NAME_ctrl.c are ControllerParams.float32_constants(), bit for bit
    for (ex, _), is_loaded, prefix in ((unloaded, False, "epid"), (loaded, True, "rig_loaded")):
        k = ControllerParams.from_project(P, is_loaded).float32_constants()
        text = ex.files[f"{prefix}_ctrl.c"]
        lits = dict(re.findall(r"static const float (\w+) = ([^;]+);", text))
        pairs = (("K_R", "K_R"), ("C_I", "c_i"), ("A_D", "a_d"), ("C_D", "c_d"),
                 ("INV_K_AD", "inv_K_AD"), ("INV_K_DA", "inv_K_DA"), ("U_CO", "u_co"),
                 ("U_SPAN", "u_span"), ("REF_MAX", "ref_max"))  # fmt: skip
        for c_name, key in pairs:
            assert np.float32(float(lits[c_name][:-1])) == k[key], c_name
        # each parameter names its project key and its source
        assert f"[controller.{'loaded' if is_loaded else 'unloaded'}] K_R" in text
        assert "default: paper, identified value" in text


def test_sources_from_the_project_file_reach_the_comments():
    proj = P.updated("controller.unloaded", {"K_R": 9.5}, source="epid tune data/step.csv")
    ex, _ = export_c(proj, False, "epid", law="paper")
    text = ex.files["epid_ctrl.c"]
    assert "[controller.unloaded] K_R = 9.5 (epid tune data/step.csv (" in text
    assert c_float(9.5) in text


def test_overwrite_refused_without_force(tmp_path, unloaded):
    out = tmp_path / "c"
    write(unloaded[0], out)
    with pytest.raises(UsageError):
        write(unloaded[0], out)
    res = runner.invoke(app, ["export-c", "--out", str(out)])
    assert res.exit_code == 2 and "--force" in res.output
    res = runner.invoke(app, ["export-c", "--out", str(out), "--force"])
    assert res.exit_code == 0, res.output
    assert (out / "epid_ctrl.c").exists() and (out / "README.md").exists()


def test_readme_names_the_integration_and_the_numbers(unloaded):
    text = unloaded[0].files["README.md"]
    for needle in ("TIMER_IRQHandler", "epid_ctrl_step(&ctrl", "EPID_FAULT_ADC_RAIL",
                   "10 ms", "| K_R | 10.45 V/V |", "-ffp-contract=off"):  # fmt: skip
        assert needle in text
    # the stuck-sensor fault and how its window came from the drive (issue 23): 2 x 0.1406 s
    # at T = 10 ms (tests/test_controller.py derives it by hand)
    assert "| `EPID_FAULT_ADC_STUCK` | 16 |" in text and "for 29 samples (290 ms)" in text
    assert "`N_STUCK` = ceil(2 t_1 / T) = 29 samples" in text and "= 0.1406 s" in text


def test_b2b_sequence_saturates_and_switches(unloaded):
    # the issue asks for a sequence from a closed loop that saturates and switches valves
    ex, traj = unloaded
    params = ex.params
    py = chk.python_outputs(law_of(params), params, chk_ops(ex))
    fig = chk.sequence_figures(py, 1311)  # 1311 = round(3.2 V / 2.44 mV), u_hi
    assert fig["saturated"] > 10 and fig["valve_switches"] > 10


def chk_ops(ex):
    ops = []
    for line in ex.files["b2b_input.txt"].split("\n"):
        if not line:
            continue
        parts = line.split()
        if parts[0] == "I":
            ops.append(("I", int(parts[1])))
        else:
            ref = np.array([int(parts[2], 16)], dtype=np.uint32).view(np.float32)[0]
            ops.append(("S", int(parts[1]), float(ref)))
    return ops


# --------------------------------------------------------- tier 2: compile and run


def _verdict(ex_traj, case):
    ex, traj = ex_traj
    return chk.run_checks(ex.files, P, traj, ex.params, ex.prefix, case)


@pytest.fixture(scope="module")
def verdict_unloaded(unloaded):
    return _verdict(unloaded, "unloaded")


@pytest.fixture(scope="module")
def verdict_loaded(loaded):
    return _verdict(loaded, "loaded")


@pytest.mark.parametrize("case", ["verdict_unloaded", "verdict_loaded"])
def test_every_check_of_the_c_passes(case, request):
    # a check of the C that ran passed; one not run names its tool and skips this test (CI,
    # with EPID_REQUIRE_TOOLCHAINS=1, fails instead)
    v = request.getfixturevalue(case)
    names = [c.name for c in v.checks]
    assert names == ["accuracy", "linear loop", "back-to-back", "SIL", "PIL", "strict gcc",
                     "strict clang", "strict arm-none-eabi-gcc", "cppcheck", "sanitizers",
                     "faults", "footprint", "real-time"]  # fmt: skip
    # the paper's law hunts some mm around the set point (issue 18): the accuracy check
    # fails it, and its unloaded gains are unstable with the 10 ms dead time
    by = {c.name: c for c in v.checks}
    assert by["accuracy"].passed is False and "moves within 1 mm (worst" in by["accuracy"].figure
    assert by["linear loop"].passed is (v.case == "loaded")
    for c in v.checks[2:]:
        assert c.passed is not False, f"{c.name}: {c.status}: {c.figure}"
        assert (c.passed is None) == bool(c.missing), c.name
    ran(v.checks)


@pytest.mark.parametrize("case", ["verdict_unloaded", "verdict_loaded"])
def test_figures_meet_the_issue(case, request):
    checks = request.getfixturevalue(case).checks
    ran(checks, ("back-to-back", "PIL", "SIL", "footprint"))
    v = {c.name: c for c in checks}
    for name in ("back-to-back", "PIL"):
        assert v[name].values["match"] >= 0.999 and v[name].values["max_diff"] <= 1
        assert v[name].values["samples"] == 1600
    assert v["SIL"].values["rms_position_diff"] <= 0.5e-3
    assert v["SIL"].values["max_settled_diff"] <= 1.0
    assert v["footprint"].values["text"] < 1536 and v["footprint"].values["state"] < 64
    ran(checks, ("real-time",))
    # the paper's law: 159 instructions at worst on the M4F (README), far below 1 % of T
    assert v["real-time"].values["worst_instructions"] <= 190
    assert v["real-time"].values["cpu_share"] < 0.01 and v["real-time"].passed


def test_back_to_back_catches_a_wrong_constant(unloaded, tmp_path):
    # a controller whose K_R literal is off by 1 % must fail the back-to-back
    ex, traj = unloaded
    k_r = c_float(ex.params.K_R)
    files = dict(ex.files)
    files["epid_ctrl.c"] = files["epid_ctrl.c"].replace(
        f"K_R = {k_r}", f"K_R = {c_float(1.01 * ex.params.K_R)}"
    )
    for n, text in files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(ex.params), ex.params, chk_ops(ex))
    assert c.passed is False and c.values["match"] < 0.999


def test_fault_scenarios_cover_the_issue():
    params = ControllerParams.from_project(P, False)
    labels = " | ".join(s[0] for s in chk.fault_scenarios(law_of(params), params))
    for needle in ("ref NaN", "ADC stuck at 0", "ADC stuck at 4095", "beyond the stroke",
                   "step before init"):  # fmt: skip
        assert needle in labels


def test_cli_check_json(tmp_path):
    out = tmp_path / "c"
    # the improved law, loaded: every check passes (the paper's law fails its accuracy)
    res = runner.invoke(app, ["export-c", "--law", "improved", "--loaded", "--out", str(out),
                              "--check", "--json"])  # fmt: skip
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["check"]["passed"] is True and data["case"] == "loaded"
    assert data["check"]["checks"]["SIL"]["status"] == "pass"
    assert data["units"]["check.checks.SIL.rms_position_diff"] == "m"
    assert "epid_ctrl.c" in data["files"]


def test_pil_says_not_run_when_qemu_is_missing(monkeypatch, tmp_path):
    # the only allowed skip: a clear "not run" verdict naming the missing tool
    monkeypatch.setattr(toolchain, "have", lambda tool: tool != "qemu-system-arm")
    params = ControllerParams.from_project(P, False)
    c = chk.check_pil(tmp_path, law_of(params), params, [("I", 1024)])
    assert c.passed is None and c.figure == "not run: qemu-system-arm not installed"
    assert c.missing == ("qemu-system-arm",)
    v = chk.Verdict("unloaded", [c])
    assert v.passed and v.to_dict()["checks"]["PIL"]["status"] == "not run"
    assert v.missing == ("qemu-system-arm",)
    assert chk.install_hint(v.missing) == "apt-get install qemu-system-arm"


def test_every_check_says_not_run_on_a_machine_without_tools(monkeypatch, tmp_path):
    # a machine with Python only: every check of the C names what it lacks; the linear
    # loop needs no tool (it fails the paper's unloaded gains with the dead time anywhere)
    monkeypatch.setattr(toolchain, "have", lambda tool: False)
    ex, traj = export_c(P, False, "epid", date="2000-01-01", law="paper")
    v = chk.run_checks(ex.files, P, traj, ex.params, "epid", "unloaded")
    assert [c.passed for c in v.checks] == [None, False] + [None] * 11
    assert v.checks[4].missing == ("make", "arm-none-eabi-gcc", "qemu-system-arm")
    assert v.missing == ("make", "cc", "arm-none-eabi-gcc", "qemu-system-arm", "gcc", "clang",
                         "cppcheck")  # fmt: skip
    assert chk.install_hint(v.missing) == (
        "apt-get install make gcc gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm "
        "clang cppcheck"
    )


def test_b2b_outputs_in_range_helper():
    # 451..1311 = the counts of u_lo = 1.1 V and u_hi = 3.2 V at K_DA = 2.44 mV
    ok = np.array([[0, 0, 0], [451, 0, 0], [0, 1311, 0]])
    assert chk.outputs_in_range(ok, 451, 1311)
    assert not chk.outputs_in_range(np.array([[1312, 0, 0]]), 451, 1311)
    assert not chk.outputs_in_range(np.array([[300, 0, 0]]), 451, 1311)
    assert not chk.outputs_in_range(np.array([[500, 500, 0]]), 451, 1311)


# ------------------------------------------------------- the improved law (law="improved")


@pytest.fixture(scope="module")
def improved_unloaded():
    return export_c(P, False, "epid", date="2000-01-01", law="improved")


@pytest.fixture(scope="module")
def improved_loaded():
    return export_c(P, True, "rig_loaded", date="2000-01-01", law="improved")


def _strip_improved(text, guard):
    # the text without its "#if GUARD_LAW_IMPROVED ... #endif" blocks (none is nested)
    return re.sub(rf"#if {guard}_LAW_IMPROVED\n.*?#endif[^\n]*\n", "", text, flags=re.S)


def test_law_is_a_constant_python_sets(unloaded, improved_unloaded):
    # Python decides: the header carries the law as a preprocessor constant, 0 or 1
    assert "#define EPID_LAW_IMPROVED 0\n" in unloaded[0].files["epid_ctrl.h"]
    assert "#define EPID_LAW_IMPROVED 1\n" in improved_unloaded[0].files["epid_ctrl.h"]
    # the paper's file defines none of the improved law's constants (unused-const warnings)
    paper_c = unloaded[0].files["epid_ctrl.c"]
    for name in ("E_IN", "E_NEAR", "U_PRE0", "PRE_GAIN", "N_STILL", "N_BRAKE"):
        assert f" {name} = " not in paper_c
        assert f" {name} = " in improved_unloaded[0].files["epid_ctrl.c"]


def test_paper_code_path_is_the_same_text_in_both_laws(unloaded, improved_unloaded):
    # outside the #if EPID_LAW_IMPROVED blocks the two files differ only in the law's
    # name on line 4 and in the improved law's extra constants: the paper's steps 1-7
    # are one text, so the paper law keeps its bit-identity (and its object code)
    def body(text):
        text = _strip_improved(text, "EPID")
        text = re.sub(r"Controller law: \w+\.", "", text)
        names = (
            "E_IN|E_OUT|E_NEAR|E_FAR|E_COAST|U_PRE0|PRE_STEP|PRE_GAIN|E_PRE|PRE_MAX|PRE_SLOPE|"
            "PRE_UP0|PRE_UP|PRE_UP_MAX|CAP_DROP|CAP_UP|"
            "N_STILL|N_VENT|N_PRE|N_PULSE|N_BRAKE|N_ABORT|N_ABORT_FROM"
        )
        const = rf"/\*(?:(?!\*/).)*\*/\nstatic const \w+ (?:{names}) = [^;]+;\n"
        return re.sub(const, "", text, flags=re.S)

    paper = unloaded[0].files["epid_ctrl.c"]
    improved = improved_unloaded[0].files["epid_ctrl.c"]
    assert body(paper) == body(improved)

    def header(text):  # the same apart from the law's value
        return re.sub(r"LAW_IMPROVED [01]\n", "LAW_IMPROVED ?\n", _strip_improved(text, "EPID"))

    assert header(unloaded[0].files["epid_ctrl.h"]) == header(
        improved_unloaded[0].files["epid_ctrl.h"]
    )


def test_improved_constants_are_the_reference_float32(improved_unloaded, improved_loaded):
    # E_IN .. PRE_GAIN are ControllerParams.float32_constants() bit for bit; the counts
    # are the integer parameters (defaults IMPROVED_* of epid.laws.improved.law; the C's
    # comment keeps the name epid.controller, bit-identical C)
    for (ex, _), is_loaded, prefix in (
        (improved_unloaded, False, "epid"),
        (improved_loaded, True, "rig_loaded"),
    ):
        p = ImprovedParams.from_project(P, is_loaded)
        k = p.float32_constants()
        text = ex.files[f"{prefix}_ctrl.c"]
        lits = dict(re.findall(r"static const float (\w+) = ([^;]+);", text))
        pairs = (("E_IN", "e_in"), ("E_OUT", "e_out"), ("E_NEAR", "e_near"), ("U_PRE0", "u_pre0"),
                 ("PRE_STEP", "pre_step"), ("PRE_GAIN", "pre_gain"), ("U_HI", "u_hi"),
                 ("U_LO", "u_lo"))  # fmt: skip
        for c_name, key in pairs:
            assert np.float32(float(lits[c_name][:-1])) == k[key], c_name
        ints = dict(re.findall(r"static const uint16_t (\w+) = (\d+)u;", text))
        for c_name, key in (("N_STILL", "n_still"), ("N_VENT", "n_vent"), ("N_PRE", "n_pre"),
                            ("N_PULSE", "n_pulse"), ("N_BRAKE", "n_brake")):  # fmt: skip
            assert int(ints[c_name]) == getattr(p, key), c_name
        assert "the default epid.controller.IMPROVED_E_IN" in text
        assert f"#define {prefix.upper()}_LAW_IMPROVED 1\n" in ex.files[f"{prefix}_ctrl.h"]


def test_improved_files_are_float32_only_and_complete(improved_unloaded, improved_loaded):
    for ex, _ in (improved_unloaded, improved_loaded):
        for name, text in ex.files.items():
            assert "${" not in text, name
            if "_ctrl." in name:
                code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
                assert not re.search(r"\bdouble\b", code), name
                assert "malloc" not in code and "math.h" not in code
                for lit in re.findall(r"(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?[fF]?", code):
                    assert lit.endswith("f"), (name, lit)
        # the README names the law and the state size the footprint check measures (40 B)
        assert "| controller law | improved |" in ex.files["README.md"]
        assert "state, 52 bytes" in ex.files["README.md"]


def test_improved_override_reaches_the_c_and_the_reference():
    ex, traj = export_c(P, False, "epid", law="improved", n_pulse=3, e_in=0.4e-3)
    text = ex.files["epid_ctrl.c"]
    assert "static const uint16_t N_PULSE = 3u;" in text
    assert "ImprovedParams.n_pulse = 3 (an override)" in text
    assert ex.params.n_pulse == 3 and ex.params.law == "improved"


def test_improved_counts_must_fit_the_c_counters():
    with pytest.raises(UsageError, match="n_pre"):
        export_c(P, False, "epid", law="improved", n_pre=70000)


def test_b2b_input_covers_every_mode_of_the_improved_law(improved_unloaded, improved_loaded):
    # the closed-loop sequence holds, creeps (pulses and brakes) and moves; the learning
    # sequence after it moves the preload (rule I4) to both limits
    for ex, _ in (improved_unloaded, improved_loaded):
        params = ex.params
        cov = mode_coverage(params, chk_ops(ex))
        for phase in B2B_PHASES:
            assert cov[phase] > 0, phase
        assert cov["preload_learned"] > 20 and cov["creep_decisions"] > cov["preload_learned"]
        u_learn = []
        from epid.laws.improved.law import ImprovedController

        c = ImprovedController(params)
        for op in chk_ops(ex):
            if op[0] == "I":
                c.init(op[1])
            else:
                c.step(op[1], op[2])
                u_learn.append(c.u_learn)
        k = params.float32_constants()
        assert max(u_learn) == k["u_hi"] and min(u_learn) == k["u_lo"]  # both clamps hit


def test_improved_fault_scenarios_strike_in_every_phase():
    # every phase of the improved law gets a NaN reference and a rail ADC; in the preload,
    # pulse and brake phases a valve is on at the step before: the fault vents it
    params = ImprovedParams.from_project(P, True)
    scen = chk.fault_scenarios(law_of(params), params)
    labels = [s[0] for s in scen]
    for phase in ("HOLD", "CREEP vent", "CREEP preload", "CREEP pulse", "CREEP brake"):
        assert f"ref NaN in {phase}" in labels and f"ADC at 4095 in {phase}" in labels
    for label, ops, idx, _flag in scen:
        if label.startswith("ref NaN in CREEP") and label.split()[-1] in ("preload", "pulse",
                                                                           "brake"):  # fmt: skip
            py = chk.python_outputs(law_of(params), params, ops)
            assert py[idx - 1, :2].max() > 0 and py[idx].tolist() == [0, 0, 1], label
    improved = ControllerParams.from_project(P, True)
    assert len(scen) == len(chk.fault_scenarios(law_of(improved), improved)) + 25


@pytest.fixture(scope="module")
def verdict_improved_unloaded(improved_unloaded):
    return _verdict(improved_unloaded, "unloaded")


@pytest.fixture(scope="module")
def verdict_improved_loaded(improved_loaded):
    return _verdict(improved_loaded, "loaded")


@pytest.mark.parametrize("case", ["verdict_improved_unloaded", "verdict_improved_loaded"])
def test_improved_every_check_passes(case, request):
    v = request.getfixturevalue(case)
    assert [c.name for c in v.checks] == ["accuracy", "linear loop", "back-to-back", "SIL",
                                          "PIL", "strict gcc", "strict clang",
                                          "strict arm-none-eabi-gcc", "cppcheck", "sanitizers",
                                          "faults", "footprint", "real-time"]  # fmt: skip
    # the improved law holds 1 mm on the paper's drive, with the paper's gains: unstable as
    # a linear loop unloaded (the in-position window stops the hunting)
    for c in v.checks:
        if c.name != "linear loop":
            assert c.passed is not False, f"{c.name}: {c.status}: {c.figure}"
    assert v.checks[1].passed is (v.case == "loaded")
    ran(v.checks)


@pytest.mark.parametrize("case", ["verdict_improved_unloaded", "verdict_improved_loaded"])
def test_improved_figures(case, request):
    checks = request.getfixturevalue(case).checks
    ran(checks, ("back-to-back", "PIL", "SIL", "faults", "footprint"))
    v = {c.name: c for c in checks}
    for name in ("back-to-back", "PIL"):
        vals = v[name].values
        # bit-identical: every DAC count of every sample, fault flags too
        assert vals["match"] == 1.0 and vals["max_diff"] == 0 and vals["fault_flags_equal"]
        # the closed loop (16 s at T = 10 ms), then the settle and the learning sequences
        params = ImprovedParams.from_project(P, case.endswith("_loaded"))
        settle = sum(op[0] == "S" for op in settle_ops(params))
        assert vals["samples"] == 1600 + settle + vals["learning_samples"]
        assert vals["modes_missing"] == [] and "HOLD" in v[name].figure
    # the C closed loop is the Python closed loop of the improved law, sample for sample
    assert v["SIL"].values["identical_trajectory"] is True
    assert v["faults"].values["failed"] == [] and v["faults"].values["cases"] == 51
    text_max = LAWS["improved"].footprint[0]  # 1792 B since the stuck-sensor fault
    assert v["footprint"].values["text"] < text_max and v["footprint"].values["state"] == 52


def test_improved_b2b_catches_a_wrong_learning_step(improved_unloaded, tmp_path):
    # a PRE_STEP (the one-count raise) 10 % off must be caught by the learning sequence
    # (its one-count move), whatever the closed-loop part did
    ex, _ = improved_unloaded
    params = ex.params
    good = c_float(params.pre_step)
    files = dict(ex.files)
    files["epid_ctrl.c"] = files["epid_ctrl.c"].replace(
        f"PRE_STEP = {good}", f"PRE_STEP = {c_float(1.1 * params.pre_step)}"
    )
    assert files["epid_ctrl.c"] != ex.files["epid_ctrl.c"]
    for n, text in files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(params), params, chk_ops(ex))
    assert c.passed is False and c.values["match"] < 0.999


def test_cli_law_option(tmp_path):
    out = tmp_path / "c"
    res = runner.invoke(app, ["export-c", "--law", "improved", "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["law"] == "improved"
    text = (out / "epid_ctrl.h").read_text()
    assert "#define EPID_LAW_IMPROVED 1" in text and "--law improved" in text
    res = runner.invoke(app, ["export-c", "--law", "pid", "--out", str(tmp_path / "d")])
    assert res.exit_code == 2 and "choose combined, adaptive, paper or improved" in res.output
