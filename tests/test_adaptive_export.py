"""The adaptive law's C export (``epid export-c --law adaptive``, issue 10 part 5).

Tier 1, text: the files, the C API of ctrl.h, float32 only and no libm, every constant the
reference's float32 with its source. Tier 2, compiled: back-to-back bit-exact on the
nominal project and on rigs of :mod:`epid.rigs.family` (CI seeds), with the coverage of every
phase asserted; faults in every phase; every check of ``run_checks``. Then the CLI: the
default law is the combined one (tests/test_combined_law.py), ``--law adaptive`` keeps the
adaptive law and ``--law paper`` the paper's.
"""

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.codegen import check as chk
from epid.codegen.export import b2b_ops, export_c
from epid.laws.adaptive import c_values as cad
from epid.laws.adaptive import checks as law
from epid.laws.adaptive import sequences as seqs
from epid.laws.adaptive.law import AdaptiveController
from epid.laws.adaptive.params import AdaptiveParams
from epid.laws.registry import LAWS, law_of
from epid.params import Project
from epid.rigs.family import CI_SEEDS, rig
from epid.rigs.loop import experiment
from tests.test_codegen import chk_ops
from tests.toolchains import need, ran

P = Project()
runner = CliRunner()
ENTRY = LAWS["adaptive"]


@pytest.fixture(scope="module")
def nominal():
    return {loaded: export_c(P, loaded, "epid", date="2000-01-01", law="adaptive")
            for loaded in (False, True)}  # fmt: skip


# ------------------------------------------------------------------ tier 1: the text


def test_files_and_the_c_api_of_ctrl_h(nominal):
    for ex, _ in nominal.values():
        assert ex.params.law == "adaptive"
        assert {"epid_ctrl.h", "epid_ctrl.c", "epid_plant.h", "epid_plant.c", "sil_main.c",
                "b2b_main.c", "b2b_input.txt", "Makefile", "startup_mps2.s", "mps2_an386.ld",
                "README.md"} == set(ex.files)  # fmt: skip
        for name, text in ex.files.items():
            assert "${" not in text, name
        h = re.sub(r"\s+", " ", ex.files["epid_ctrl.h"])
        # the same API as the paper's ctrl.h (the harnesses and the firmware call these)
        assert "} epid_ctrl_state;" in h and "#define EPID_LAW_ADAPTIVE 1" in h
        assert "void epid_ctrl_init(epid_ctrl_state *s, uint16_t adc_pos);" in h
        assert ("uint8_t epid_ctrl_step(epid_ctrl_state *s, uint16_t adc_pos, float ref_m, "
                "uint16_t *dac_a, uint16_t *dac_b);") in h  # fmt: skip
        for flag in ("EPID_FAULT_REF 1u", "EPID_FAULT_ADC_RAIL 2u", "EPID_FAULT_ADC_RANGE 4u",
                     "EPID_FAULT_NOT_INIT 8u", "EPID_FAULT_ADC_STUCK 16u"):  # fmt: skip
            assert flag in h, flag


def test_the_controller_is_float32_only_and_needs_no_libm(nominal):
    libm = r"\b(sqrt|fabs|exp|log|pow|floor|ceil|round|lround|fmin|fmax|sin|cos|tanh)f?\s*\("
    for ex, _ in nominal.values():
        for name in ("epid_ctrl.h", "epid_ctrl.c"):
            code = re.sub(r"/\*.*?\*/", "", ex.files[name], flags=re.S)
            assert not re.search(r"\bdouble\b", code), name
            assert "math.h" not in code and "malloc" not in code, name
            assert not re.search(libm, code), (name, re.search(libm, code))
            for lit in re.findall(r"(?<![\w.])\d+\.\d*(?:e[-+]?\d+)?[fF]?", code):
                assert lit.endswith("f"), (name, lit)


def test_every_constant_is_the_reference_float32_with_its_source(nominal):
    for loaded, (ex, _) in nominal.items():
        params = ex.params
        k = params.float32_constants()
        text = ex.files["epid_ctrl.c"]
        # each literal with the comment before it (its meaning, value and source)
        found = dict(re.findall(r"static const float (\w+) = ([^;]+);", text))
        for name, (key, _ctype, _doc, src) in cad.C_NAMES.items():
            assert np.float32(float(found[name][:-1])) == k[key], name
            block = text[: text.index(f"static const float {name} =")].rsplit("*/", 2)[-2]
            if src is None:
                assert "the law's default (epid/laws/adaptive.py" in block, name
            else:
                section = src[0]
                if section == "friction":
                    section = f"friction.{'loaded' if loaded else 'unloaded'}"
                assert f"from [{section}] {src[1]} = " in block, name
        # the knots and the prior (the twin's jumps, epid/laws/twin.py) as arrays
        knots = re.search(r"KNOTS\[(\d+)\] = \{([^}]*)\}", text)
        assert int(knots.group(1)) == len(k["knots"])
        vals = [np.float32(float(v.strip()[:-1])) for v in knots.group(2).split(",")]
        assert vals == [np.float32(v) for v in k["knots"]]
        prior = re.search(r"PRIOR\[\d+\] = \{([^}]*)\}", text).group(1)
        assert [int(v.strip()[:-1]) for v in prior.split(",")] == list(k["prior_code"])
        # the F_s of the case reaches the C's comments from its section
        assert f"[friction.{'loaded' if loaded else 'unloaded'}] F_s" in text


def test_an_identified_value_reaches_the_c_with_its_source():
    proj = P.updated("pressure", {"T_p": 0.12}, source="epid fit-step data/step.csv")
    ex, _ = export_c(proj, False, "epid", python_run=False)
    assert "[pressure] T_p = 0.12 (epid fit-step data/step.csv (" in ex.files["epid_ctrl.c"]
    assert ex.params.T_p == 0.12


def test_the_readme_says_both_valves_and_the_law(nominal):
    ex, _ = nominal[False]
    text = ex.files["README.md"]
    params = ex.params
    assert "the adaptive law in C" in text and "Both may be non-zero at once" in text
    assert "epid/laws/adaptive.py" in text and "| controller law | adaptive |" in text
    assert f"{ENTRY.state_size(params)}" in text


def test_the_state_size_is_the_headers_layout():
    # ctrl_adaptive.h: 8 floats and a uint32 (36 B), 2 x NBUF uint16 (NBUF = n_delay + 1),
    # 5 uint16 (10 B), one byte a knot, 10 uint8/int8; padded to 4. Nominal: theta = 10 ms =
    # one sample, NBUF 2; 19 knots: 36 + 8 + 10 + 19 + 10 = 83 -> 84 B (the footprint check
    # measures the compiler's sizeof: test_figures); issue 23's stuck-sensor fault added
    # a uint16 and an int8 to the 80 B before
    params = AdaptiveParams.from_project(P, False)
    assert params.n_delay == 1 and len(params.knots) == 19
    assert ENTRY.state_size(params) == 84
    # 4 samples of dead time (theta = 40 ms, the most the C holds): NBUF 5, 96 B
    slow = AdaptiveParams.from_project(P.updated("pressure", {"theta": 0.04}, source="t"), False)
    assert slow.n_delay == 4 and ENTRY.state_size(slow) == 96


# ------------------------------------------------------------ the b2b input's coverage


def test_the_b2b_input_covers_every_phase(nominal):
    for ex, _ in nominal.values():
        params = ex.params
        cov = law.coverage(params, chk_ops(ex))
        assert cov.missing == [], cov.text
        for key in law.REQUIRED:
            assert cov.counts[key] > 0, key
        # the sequences alone cover every phase, whatever the closed loop did
        alone = law.coverage(params, seqs.sequences(params))
        assert alone.missing == [], alone.text


def test_coverage_says_what_a_sequence_misses():
    # a piston held still never runs away, so the brake guard never ends a SUS: the
    # coverage of the held sequence alone must name it (a coverage that cannot fail is no
    # check); the runaway sequence has it
    params = ENTRY.make_params(P, False)
    held = law.coverage(params, seqs.held_ops(params))
    assert "guard_brakes" in held.missing and held.counts["knob_ends"] > 0
    runaway = law.coverage(params, seqs.runaway_ops(params))
    assert runaway.counts["guard_brakes"] > 0
    assert law.coverage(params, [("I", 1024)]).missing == list(law.REQUIRED)


# ------------------------------------------------------------------------ faults


def test_fault_scenarios_strike_in_every_phase():
    params = ENTRY.make_params(P, True)
    scen = law.fault_scenarios(params)
    labels = [s[0] for s in scen]
    assert not [x for x in labels if "not reached" in x]
    for ph in law.PHASE_NAMES:
        for what in ("ref NaN", "ADC at 4095"):
            assert f"{what} in {ph}" in labels and f"{what} in {ph}, latched" in labels
        assert f"re-init after a fault in {ph}" in labels
    # on the reference: the step before the fault is in the named phase, and there the law
    # drives at least one valve in PRE, SUS and BRK; at the fault both are vented with the flag
    for label, ops, idx, flag in scen:
        if "latched" in label or "re-init" in label or " in " not in label:
            continue
        phase = label.rsplit(" in ", 1)[1]
        c = AdaptiveController(params)
        out = []
        for op in ops:
            if op[0] == "I":
                c.init(op[1])
                continue
            out.append(c.step(op[1], op[2]))
            if len(out) == idx:
                assert law.PHASE_NAMES[c.phase] == phase, label
        a, b, f = out[idx]
        assert f & flag == flag and a == 0 and b == 0, label
        if phase != "HOLD":
            assert out[idx - 1][0] > 0 or out[idx - 1][1] > 0, label
    # the common scenarios (before init, ADC stuck, beyond the stroke) come first
    common = " | ".join(s[0] for s in chk.fault_scenarios(law_of(params), params))
    assert "step before init" in common and "ADC stuck at 0" in common
    assert "ADC frozen mid-range while the reference moves, latched" in common


# --------------------------------------------------------- tier 2: compile and run


@pytest.fixture(scope="module")
def verdicts(nominal):
    return {
        loaded: chk.run_checks(
            ex.files, P, traj, ex.params, "epid", "loaded" if loaded else "unloaded"
        )  # fmt: skip
        for loaded, (ex, traj) in nominal.items()
    }


@pytest.mark.parametrize("loaded", [False, True])
def test_every_check_passes(verdicts, loaded):
    # the default law passes every check, the accuracy on the paper's drive among them
    # (issue 18); it runs no I-PD gains, so there is no linear-loop check
    v = verdicts[loaded]
    assert [c.name for c in v.checks] == [
        "accuracy", "back-to-back", "SIL", "PIL", "strict gcc", "strict clang",
        "strict arm-none-eabi-gcc", "cppcheck", "sanitizers", "faults", "footprint", "real-time",
    ]  # fmt: skip
    for c in v.checks:
        assert (c.passed is None) == bool(c.missing), c.name
        assert c.passed is not False, f"{c.name}: {c.status}: {c.figure}"
    ran(v.checks)


@pytest.mark.parametrize("loaded", [False, True])
def test_the_real_time_check_reports_the_worst_step_as_a_share_of_t(verdicts, loaded):
    (c,) = [c for c in verdicts[loaded].checks if c.name == "real-time"]
    ran([c])
    v = c.values
    # about 3200 M4F instructions at worst (README), about 9300 cycles with one wait state:
    # about 2 % of 10 ms at the default 48 MHz, under its 10 %
    assert 2000 < v["worst_instructions"] < 5000 and v["worst_cycles"] > v["worst_instructions"]
    assert v["cpu_share"] == pytest.approx(v["worst_cycles"] / v["clock_hz"] / v["T"])
    assert v["cpu_share"] < 0.05 and v["cpu_share_max"] == 0.1 and c.passed
    assert f"{v['worst_instructions']} instructions (median " in c.figure
    assert "jump ended" in v["worst_phase"] and 0 < v["median_instructions"] < 1000


@pytest.mark.parametrize("loaded", [False, True])
def test_figures(verdicts, nominal, loaded):
    checks = verdicts[loaded].checks
    ran(checks, ("back-to-back", "PIL", "SIL", "faults", "footprint"))
    v = {c.name: c for c in checks}
    ex, traj = nominal[loaded]
    params = ex.params
    own = sum(op[0] == "S" for op in seqs.sequences(params))
    for name in ("back-to-back", "PIL"):
        vals = v[name].values
        # bit-identical: every DAC count and fault flag of the closed loop (16 s at 10 ms)
        # and of the law's own sequences
        assert vals["match"] == 1.0 and vals["max_diff"] == 0 and vals["fault_flags_equal"]
        assert vals["samples"] == len(traj.t) + own
        assert vals["modes_missing"] == [] and "brake guard" in v[name].figure
    assert v["SIL"].values["rms_position_diff"] == 0.0
    assert v["faults"].values["failed"] == [] and "HOLD, PRE, SUS, BRK" in v["faults"].figure
    assert "both valves at once allowed" in v["faults"].figure
    fp = v["footprint"].values
    # a quarter of the default target's 64 KiB flash and 16 KiB RAM, printed beside them
    assert (fp["flash_max"], fp["ram_max"]) == (16384, 4096)
    assert "max 16384 B" in v["footprint"].figure and "max 4096 B" in v["footprint"].figure
    assert fp["text"] < 5000 and fp["state"] < 100  # about 4065 B and 80 B (README)
    assert fp["state"] == ENTRY.state_size(params)  # the compiler's sizeof, the layout's


def test_back_to_back_catches_a_wrong_constant(nominal, tmp_path):
    need("make")
    ex, traj = nominal[False]
    params = ex.params
    files = dict(ex.files)
    slope = re.search(r"SLOPE = ([^;]+);", files["epid_ctrl.c"]).group(1)
    wrong = f"{1.01 * float(slope[:-1])!r}f"
    files["epid_ctrl.c"] = files["epid_ctrl.c"].replace(f"SLOPE = {slope};", f"SLOPE = {wrong};")
    for n, text in files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(params), params, b2b_ops(P, traj, params))
    assert c.passed is False and c.values["match"] < 1.0


@pytest.mark.parametrize(("seed", "loaded"), [(CI_SEEDS[0], False), (CI_SEEDS[7], True)])
def test_back_to_back_bit_exact_on_a_rig(seed, loaded, tmp_path):
    # a rig of the family (CI seeds 5000-5009) as the controller's project and the plant:
    # its moves (epid.rigs.loop.experiment) in closed loop, then the law's sequences
    need("make")
    r = rig(seed)
    exp, cfg = experiment(r, loaded)
    ex, traj = export_c(r.project(), loaded, "epid", experiment=exp, plant_config=cfg)
    params = ex.params
    assert params.theta == r.valve_delay
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    c = chk.check_b2b(tmp_path, law_of(params), params, b2b_ops(r.project(), traj, params))
    assert c.passed, c.figure
    assert c.values["match"] == 1.0 and c.values["max_diff"] == 0
    assert c.values["modes_missing"] == []
    assert c.values["samples"] == len(traj.t) + sum(op[0] == "S" for op in seqs.sequences(params))


# ------------------------------------------------------------------------- the CLI


def test_the_cli_check_of_the_default_law_passes(tmp_path):
    # every check runs for the default law and passes: exit 0
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--check", "--json"])
    data = json.loads(r.stdout)
    checks = data["check"]["checks"]
    failed = sorted(name for name, c in checks.items() if c["status"] == "FAIL")
    assert failed == [], {n: checks[n]["figure"] for n in failed}
    assert r.exit_code == 0 and data["checked"] is True
    # the combined law runs the I-PD gains: the linear loop is checked too (the default
    # project's gains retuned to the robust design)
    assert data["law"] == "combined" and len(checks) == 13 and "linear loop" in checks


def test_the_cli_default_is_the_combined_law_and_law_paper_keeps_the_papers(tmp_path):
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "a"), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["law"] == "combined"
    h = (tmp_path / "a" / "epid_ctrl.h").read_text()
    assert "#define EPID_LAW_ADAPTIVE 1" in h and "#define EPID_MOVE 1" in h
    r = runner.invoke(app, ["export-c", "--law", "adaptive", "--out", str(tmp_path / "d")])
    assert r.exit_code == 0, r.output
    assert "#define EPID_MOVE 0" in (tmp_path / "d" / "epid_ctrl.h").read_text()
    r = runner.invoke(app, ["export-c", "--law", "paper", "--out", str(tmp_path / "p")])
    assert r.exit_code == 0, r.output
    h = (tmp_path / "p" / "epid_ctrl.h").read_text()
    assert "#define EPID_LAW_IMPROVED 0" in h and "--law paper" in h
    assert "K_R" in r.output and "paper" in r.output
    r = runner.invoke(app, ["export-c", "--help"])
    assert "default combined" in r.output and "paper" in r.output


def test_simulate_square_runs_the_combined_law_by_default(tmp_path):
    for extra, name in (((), "combined"), (("--law", "paper"), "paper")):
        out = tmp_path / f"sq_{name}.csv"
        r = runner.invoke(app, ["simulate", "square", "--duration", "2", "--out", str(out),
                                "--json", *extra])  # fmt: skip
        assert r.exit_code == 0, r.output
        data = json.loads(r.stdout)
        assert data["truth"]["controller"]["law"] == name, data["truth"]["controller"]


def test_a_jump_below_a_count_carries_no_ratio():
    # the loaded paper drive's table: knot 2.5 jumps 0.1 mm (below a count, 0.244 mm),
    # knot 3.0 0.95 mm. A jump at 2.5 seen as 0 counts lowers that knot only: the knots
    # above keep their prior (before, the ratio 0 / 0.1 mm, clamped to 1 / g_max, halved
    # them, and the next aim at 3.0 jumped 0.9 mm where 0.34 mm was expected: the chain's
    # loaded check on a folder without the loaded friction logs, combined law)
    c = AdaptiveController(LAWS["adaptive"].make_params(P, True))
    kn = [float(v) for v in c.k["knots"]]
    b = kn.index(2.5)
    count = float(c.k["count"])
    prior = [float(c._pk(i)) for i in range(c.nk)]
    assert prior[b] < count < prior[b + 1]
    c._learn(np.float32(2.5), np.float32(0.0))
    assert float(c._jk(b)) < prior[b]
    assert [float(c._jk(i)) for i in range(b + 1, c.nk)] == prior[b + 1 :]
    # a jump of more than a count carries its ratio to the unseen knots above
    c = AdaptiveController(LAWS["adaptive"].make_params(P, True))
    c._learn(np.float32(3.0), np.float32(prior[b + 1] / 2))
    assert float(c._jk(b + 2)) < 0.75 * prior[b + 2]
