"""Every check of ``export-c --check`` fails on the defect it guards (issue 18).

A defect is put into the rendered files of the paper law's export (small, fast to build),
and the one check that guards against it must fail: SIL (the C plant moved), PIL (the
controller differs on the Cortex-M4F only), strict (a warning), sanitizers (undefined
behaviour at run time), faults (a NaN reference no longer flagged). The accuracy, linear
loop, real-time and footprint checks fail in tests/test_verdicts.py and test_check.py,
back-to-back in test_codegen.py.
"""

from __future__ import annotations

import pytest

from epid.codegen import check as chk
from epid.codegen.export import b2b_ops, export_c
from epid.laws.registry import law_of
from epid.params import Project
from tests.toolchains import need

P = Project()


@pytest.fixture(scope="module")
def paper():
    ex, traj = export_c(P, False, "epid", date="2000-01-01", law="paper")
    return ex, traj, ex.params


def _write(tmp_path, files, name, old, new):
    """The export's files into tmp_path, ``old`` replaced by ``new`` in file ``name``."""
    files = dict(files)
    assert old in files[name], (name, old)
    files[name] = files[name].replace(old, new, 1)
    for n, text in files.items():
        (tmp_path / n).write_text(text)


def test_sil_fails_when_the_c_closed_loop_goes_elsewhere(paper, tmp_path):
    need("make", "cc")
    ex, traj, _ = paper
    # the C loop's first reference 5 mm off the Python run's (150 -> 155 mm)
    first = ex.files["sil_main.c"].split("REF_M[N_REF] = {", 1)[1].split(",", 1)[0]
    _write(tmp_path, ex.files, "sil_main.c", "REF_M[N_REF] = {" + first,
           "REF_M[N_REF] = {0.155f")  # fmt: skip
    c = chk.check_sil(tmp_path, P, traj)
    assert c.passed is False and c.values["rms_position_diff"] > 0.5e-3, c.figure


def test_pil_fails_when_the_controller_differs_on_the_target_only(paper, tmp_path):
    need("make", "arm-none-eabi-gcc", "qemu-system-arm")
    ex, traj, params = paper
    # one count more on every DAC write, on the Cortex-M4F only
    skew = "#if defined(__arm__)\n#define DEFECT 1.0f\n#else\n#define DEFECT 0.0f\n#endif\n"
    files = dict(ex.files)
    src = files["epid_ctrl.c"].replace("#include", skew + "#include", 1)
    files["epid_ctrl.c"] = src.replace("m = m * INV_K_DA + 0.5f;",
                                       "m = m * INV_K_DA + 0.5f + DEFECT;")  # fmt: skip
    _write(tmp_path, files, "epid_ctrl.c", "DEFECT;", "DEFECT;")
    ops = b2b_ops(P, traj, params)
    assert chk.check_b2b(tmp_path, law_of(params), params, ops).passed  # the host build is right
    c = chk.check_pil(tmp_path, law_of(params), params, ops)
    assert c.passed is False and c.values["match"] < 1.0, c.figure


def test_strict_fails_on_a_warning(paper, tmp_path):
    need("gcc")
    ex, _, _ = paper
    _write(tmp_path, ex.files, "epid_ctrl.c", "#include", "static int defect_unused;\n#include")
    by = {c.name: c for c in chk.check_strict(tmp_path)}
    assert by["strict gcc"].passed is False and "defect_unused" in by["strict gcc"].values.get(
        "error", by["strict gcc"].figure)  # fmt: skip


def test_sanitizers_fail_on_undefined_behaviour(paper, tmp_path):
    need("gcc")
    ex, _, _ = paper
    ub = "int main(void)\n{\n    { volatile int big = 2147483647; int one = 1; big = big + one; }"
    _write(tmp_path, ex.files, "sil_main.c", "int main(void)\n{", ub)
    by = {c.name: c for c in chk.check_strict(tmp_path)}
    c = by["sanitizers"]
    if c.passed is None:  # an address-space limit keeps ASan from running
        pytest.skip(c.figure)
    assert c.passed is False and "sanitizer report" in c.figure, c.figure


def test_faults_fail_when_a_nan_reference_is_not_flagged(paper, tmp_path):
    need("make", "cc")
    ex, _, params = paper
    _write(tmp_path, ex.files, "epid_ctrl.c", "flags |= EPID_FAULT_REF;", "flags |= 0u;")
    c = chk.check_faults(tmp_path, law_of(params), params)
    assert c.passed is False and "ref NaN" in c.figure, c.figure
