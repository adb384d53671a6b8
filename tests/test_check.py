"""epid.codegen.check's verdicts: what ran, what did not and why, and the footprint limits.

The compile-and-run checks themselves are tested in test_codegen.py; here the one line
every output shows (export-c --check, demo, report), ``--require-all`` and the limits.
"""

import json

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.codegen import check as chk
from epid.codegen.export import export_c
from epid.laws.registry import LAWS, law_of
from epid.params import Project, parameter_range
from tests.toolchains import need

runner = CliRunner()
P = Project()


def _checks():
    return [
        chk.Check("back-to-back", True, "100 %"),
        chk.Check("SIL", True, "RMS 0 mm"),
        chk.Check(
            "PIL", None, "not run: qemu-system-arm not installed", missing=("qemu-system-arm",)
        ),  # fmt: skip
        chk.Check("strict clang", None, "not run: clang not installed", missing=("clang",)),
        chk.Check("footprint", False, "Cortex-M4F text 1552 B of 1536 B max"),
    ]


def test_line_names_failures_counts_and_what_to_install():
    v = chk.Verdict("unloaded", _checks())
    # 2 passed, 1 failed (footprint), 2 not run for 2 missing tools (one package each)
    assert v.summary() == (
        "1 failed (footprint), 2 passed, 2 not run (install: apt-get install qemu-system-arm clang)"
    )
    assert not v.passed and not v.ok()
    t = v.tally()
    assert (t.passed, t.failed, t.not_run, t.total) == (
        2,
        ("footprint",),
        ("PIL", "strict clang"),
        5,
    )


def test_not_run_is_no_failure_unless_require_all():
    v = chk.Verdict("unloaded", _checks()[:4])
    assert v.summary() == "2 passed, 2 not run (install: apt-get install qemu-system-arm clang)"
    assert v.ok() and not v.ok(require_all=True)
    assert v.summary(require_all=True).endswith("; --require-all: a check not run fails")
    d = v.to_dict(require_all=True)
    assert d["ok"] is False and d["passed"] is True and d["require_all"] is True
    assert d["tally"]["not_run"] == ["PIL", "strict clang"]
    assert d["tally"]["install"] == "apt-get install qemu-system-arm clang"
    # all ran and passed: the line is the count alone
    assert chk.Verdict("x", _checks()[:2]).summary() == "2 passed"


def test_a_check_not_run_for_another_reason_says_why():
    checks = [chk.Check("SIL", True, ""), chk.Check("PIL", None, "not run: --no-pil")]
    assert chk.tally(checks).line() == "1 passed, 1 not run (PIL: --no-pil)"
    assert chk.tally(checks, "loaded: ").not_run == ("loaded: PIL",)


def test_footprint_limits_are_a_quarter_of_the_targets_memory_or_a_budget():
    # [target] flash 65536 B, ram 16384 B (a small Cortex-M4F part): a quarter of each
    for law in ("adaptive", "paper", "improved"):
        lim = chk.footprint_limits(law, P)
        assert (lim.text, lim.state, lim.flash, lim.ram) == (16384, 4096, 65536, 16384)
        assert lim.text_source == "25% of [target] flash = 65536 B"
    # the laws' own numbers are bench goals (issue 18: the adaptive law's 4 KiB of text)
    assert chk.law_footprint("adaptive") == (4096, 96) == LAWS["adaptive"].footprint
    big = P.updated("target", {"flash": 2.0**20, "ram": 2.0**17}, source="test")
    assert (chk.footprint_limits("", big).text, chk.footprint_limits("", big).state) == (
        2**18, 2**15,
    )  # fmt: skip
    # a budget of your own applies where it is below the share
    proj = P.updated("target", {"text_max": 2048, "state_max": 96}, source="test")
    lim = chk.footprint_limits("paper", proj)
    assert (lim.text, lim.state) == (2048, 96)
    assert lim.text_source == "project [target] text_max"
    only_text = P.updated("target", {"text_max": 600}, source="test")
    lim = chk.footprint_limits("paper", only_text)
    assert (lim.text, lim.state) == (600, 4096)
    fig = chk.footprint_figure({"text": 664, "data": 0, "bss": 0, "state": 20}, lim)
    # 664 / 65536 = 1.0 %, 20 / 16384 = 0.12 %
    assert fig == (
        "flash 664 B (1 % of 65536 B, max 600 B), RAM 20 B (0.12 % of 16384 B, max 4096 B); "
        "Cortex-M4F text 664, data 0, bss 0, state 20"
    )


def test_footprint_check_fails_beyond_its_limit_and_prints_it(tmp_path):
    need("make", "arm-none-eabi-gcc")
    ex, _ = export_c(P, False, "epid", date="2000-01-01", law="paper")
    for n, text in ex.files.items():
        (tmp_path / n).write_text(text)
    ok = chk.check_footprint(tmp_path, "epid", chk.footprint_limits("paper", P))
    # the paper law's controller: 752 B text, 24 B state (README benchmark table)
    assert ok.passed and "max 16384 B" in ok.figure and "max 4096 B" in ok.figure
    assert ok.values["flash_max"] == 16384 and ok.units["flash_max"] == "byte"
    flash = ok.values["flash_used"]
    tight = chk.FootprintLimits(flash - 1, 64, "test", "test")
    bad = chk.check_footprint(tmp_path, "epid", tight)
    assert bad.passed is False and f"flash {flash} B (max {flash - 1} B)" in bad.figure
    exact = chk.FootprintLimits(flash, ok.values["ram_used"])  # "at most": the limit passes
    assert chk.check_footprint(tmp_path, "epid", exact).passed
    small = P.updated("target", {"flash": 4096.0}, source="test")  # a quarter: 1024 B
    assert chk.check_footprint(tmp_path, "epid", chk.footprint_limits("", small)).passed
    tiny_ram = P.updated("target", {"ram": 1024.0, "state_max": 16.0}, source="test")
    bad = chk.check_footprint(tmp_path, "epid", chk.footprint_limits("", tiny_ram))
    state = ok.values["state"]  # 24 B (README): 2.3 % of 1024 B
    assert bad.passed is False and f"RAM {state} B (" in bad.figure
    assert "of 1024 B, max 16 B)" in bad.figure


def _no_optional_tools(monkeypatch):
    """A machine with Python and a C compiler only (gcc, cc, make)."""
    from epid.codegen import toolchain

    monkeypatch.setattr(toolchain, "have", lambda tool: tool in ("make", "cc", "gcc"))


def test_export_check_prints_what_ran_and_what_to_install(monkeypatch, tmp_path):
    _no_optional_tools(monkeypatch)
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--check"])
    assert r.exit_code == 0, r.output
    last = r.stdout.strip().splitlines()[-1]  # the last line of the result
    # accuracy, the linear loop (the default combined law runs the gains), back-to-back,
    # SIL, strict gcc, sanitizers, faults ran; PIL, clang, arm gcc, cppcheck, footprint,
    # real-time need the optional packages
    assert last == (
        "checks (unloaded): 7 passed, 6 not run (install: apt-get install gcc-arm-none-eabi "
        "libnewlib-arm-none-eabi qemu-system-arm clang cppcheck)"
    )
    assert "all passed" not in r.output


def test_require_all_turns_not_run_into_failure(monkeypatch, tmp_path):
    _no_optional_tools(monkeypatch)
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--check", "--require-all",
                            "--json"])  # fmt: skip
    assert r.exit_code == 1
    d = json.loads(r.stdout)
    assert d["check"]["ok"] is False and d["check"]["passed"] is True
    assert d["check"]["summary"].startswith("7 passed, 6 not run (install: apt-get install ")
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "d"), "--require-all"])
    assert r.exit_code == 2 and "--require-all needs --check" in r.output


def test_project_limit_fails_the_export(tmp_path):
    need("make", "arm-none-eabi-gcc")
    proj = tmp_path / "epid.toml"
    proj.write_text("[target]\ntext_max = 600\n")
    # the adaptive law (about 4 KB of text), whose every other check passes
    r = runner.invoke(app, ["-v", "export-c", "--out", str(tmp_path / "c"), "--check",
                            "--project", str(proj)])  # fmt: skip
    assert r.exit_code == 1
    row = next(ln for ln in r.output.splitlines() if ln.startswith("footprint"))
    assert "FAIL" in row and "max 600 B)" in row
    assert "1 failed (footprint)" in r.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("key", ["text_max", "instructions_max"])
@pytest.mark.parametrize("bad", ["-1", '"big"'])
def test_target_limits_are_checked(tmp_path, bad, key):
    proj = tmp_path / "epid.toml"
    proj.write_text(f"[target]\n{key} = {bad}\n")
    r = runner.invoke(app, ["export-c", "--out", str(tmp_path / "c"), "--project", str(proj)])
    assert r.exit_code == 1 and f"[target] {key}" in r.output


def test_a_cppcheck_finding_is_the_figure(tmp_path):
    # the figure names the file, line and finding (not "cppcheck ...: exit 1")
    need("cppcheck")
    (tmp_path / "t_ctrl.c").write_text(
        "int f(int a);\nint f(int a) {\n    int b;\n    if (a > 0) {\n        b = 2 * a;\n"
        "        return b;\n    }\n    return 0;\n}\n"
    )
    (c,) = [c for c in chk.check_strict(tmp_path) if c.name == "cppcheck"]
    assert c.passed is False
    assert c.figure.startswith("t_ctrl.c:3:") and "variableScope" in c.figure, c.figure
    assert c.values["findings"][0] == c.figure


def _exported(law: str, tmp_path, valve: dict | None = None):
    """The files of law ``law`` (no closed-loop run) written into ``tmp_path``, with the
    ``[valve]`` keys of ``valve``; returns its params."""
    proj = P.updated("valve", valve, source="test") if valve else P
    ex, _ = export_c(proj, False, law=law, python_run=False, date="2000-01-01")
    for name, text in ex.files.items():
        (tmp_path / name).write_text(text)
    return ex.params


@pytest.mark.parametrize("law", list(LAWS))
def test_a_nan_reference_vents_the_valves_when_built_with_fast_math(law, tmp_path):
    # issue 23: built with -Ofast (-ffast-math assumes no NaN), the C's range test of the
    # reference was folded away and a NaN reference drove the valves in every law; the
    # faults check builds it so and runs every fault case, NaN in every phase among them
    need("make", "cc")
    params = _exported(law, tmp_path)
    c = chk.check_faults(tmp_path, law_of(params), params)
    assert c.passed is True and c.values["fast_math_failed"] == [], c.figure
    assert "built with -Ofast too" in c.figure and c.values["fast_math_identical"] > 0
    assert "not_finite(ref_m)" in (tmp_path / "epid_ctrl.c").read_text()


@pytest.mark.parametrize(
    ("law", "key", "end"),
    [("adaptive", "u_hi", 1), ("adaptive", "slope", 1), ("adaptive", "u_dz", 0),
     ("paper", "u_hi", 1), ("improved", "u_hi", 1)],
)  # fmt: skip
def test_extreme_valve_keys_export_and_pass_the_sanitizers(law, key, end, tmp_path):
    # issue 23: at the ends of their ranges (params.parameter_range: u_hi = 24 V, slope =
    # 1e8 Pa/V, u_dz = -5 V) the adaptive law's C converted set pressures of up to 507100
    # x 10 Pa to uint16_t (undefined behaviour, which gcc's -fsanitize=undefined does not
    # look for); the codes are limited to 65535 before the conversion, in the C and the
    # reference alike, and the sanitizers check adds float-cast-overflow
    need("make", "gcc")
    value = parameter_range("valve", key)[end]
    params = _exported(law, tmp_path, {key: value})
    from epid.codegen.checks.sanitizers import check_sanitizers

    c = check_sanitizers(tmp_path)
    if c.passed is None:  # AddressSanitizer cannot start on this machine: no verdict
        pytest.skip(c.figure)
    assert c.passed is True and "float-cast-overflow" in c.figure, c.figure
    # the C and the reference agree on the law's own sequences (every phase) there too
    ops = LAWS[law].call("sequences", params) or []
    if ops:
        from epid.codegen.export import b2b_text

        (tmp_path / "ops.txt").write_text(b2b_text(ops))
        chk.make("b2b_host", tmp_path)
        c_out = chk.parse_b2b(chk.run(["./b2b_host", "ops.txt"], tmp_path))
        assert (c_out == chk.python_outputs(law_of(params), params, ops)).all()
