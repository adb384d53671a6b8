"""Golden outputs: every command's ``--json`` on the shipped data (its numbers to 1e-9),
and the exported C of every law and load (byte for byte), equal what they were when the
golden files were written (issue 20:
"a golden test"; a behaviour-preserving refactor leaves them unchanged).

The files are tests/golden/<name>.json (the JSON, paths of the scratch folder and timings
replaced) and tests/golden/c-<law>[-loaded]/ (the C). An intended change of an output (a
new design, a new key) rewrites them: ``EPID_GOLDEN_UPDATE=1 pytest tests/test_golden.py``,
and the diff of tests/golden/ is part of the commit that changes the behaviour.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app

GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("EPID_GOLDEN_UPDATE") == "1"
#: keys whose values are wall times or dates, not behaviour
VOLATILE = re.compile(r'("(?:seconds|elapsed|wall|date|created|time_s)": )[^,\n]+')

COMMANDS = {
    "calibrate": ["calibrate", "data/calibration.csv", "--json"],
    "hysteresis": ["hysteresis", "data/sweep.csv", "--json"],
    "fit-step": ["fit-step", "data/step.csv", "--json"],
    "breakaway": ["breakaway", "data/ramp.csv", "--json"],
    "breakaway-loaded": ["breakaway", "data/ramp_loaded.csv", "--loaded", "--json"],
    "friction": ["friction", "data/friction.csv", "--json"],
    "tune": ["tune", "--json"],
    "tune-loaded": ["tune", "--loaded", "--json"],
    "params": ["params", "--json"],
    "simulate-square": ["simulate", "square", "--out", "sq.csv", "--json"],
}
LAWS = ("adaptive", "combined", "paper", "improved")


@pytest.fixture(scope="module")
def scratch(tmp_path_factory, data_dir):
    work = tmp_path_factory.mktemp("golden")
    shutil.copytree(data_dir, work / "data")
    return work


def _run(work: Path, args: list[str], monkeypatch) -> tuple[int, str]:
    monkeypatch.chdir(work)
    monkeypatch.delenv("EPID_PROJECT", raising=False)
    r = CliRunner().invoke(app, args, env={"NO_COLOR": "1", "EPID_NO_PROGRESS": "1"})
    return r.exit_code, r.stdout


def _scrub(text: str, work: Path) -> str:
    return VOLATILE.sub(r'\1"<volatile>"', text.replace(str(work), "<work>"))


@pytest.mark.parametrize("name", list(COMMANDS))
def test_json_output_is_the_golden_one(name, scratch, monkeypatch):
    code, out = _run(scratch, COMMANDS[name], monkeypatch)
    got = f"# exit {code}\n" + _scrub(out, scratch)
    path = GOLDEN / f"{name}.json"
    if UPDATE:
        path.write_text(got, encoding="utf-8")
    want = path.read_text(encoding="utf-8")
    assert got.split("\n", 1)[0] == want.split("\n", 1)[0], name  # the exit code
    # the same keys, texts and numbers; a number to 1e-9 (numpy, scipy and pandas releases
    # change last bits: the oldest versions pyproject allows gave 1e-14 apart in a CI)
    _same(json.loads(got.split("\n", 1)[1]), json.loads(want.split("\n", 1)[1]), name)


def _same(got, want, where: str) -> None:  # noqa: ANN001
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), where
        for k in want:
            _same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _same(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert isinstance(got, int | float), where
        assert math.isclose(got, want, rel_tol=1e-9, abs_tol=1e-12), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.mark.parametrize("loaded", [False, True], ids=["unloaded", "loaded"])
@pytest.mark.parametrize("law", LAWS)
def test_exported_c_is_the_golden_one(law, loaded, scratch, monkeypatch):
    tag = f"c-{law}{'-loaded' if loaded else ''}"
    args = ["export-c", "--law", law, "--out", tag, "--force", *(["--loaded"] if loaded else [])]
    code, _ = _run(scratch, args, monkeypatch)
    assert code == 0
    made = {f.name: f.read_bytes() for f in sorted((scratch / tag).iterdir())
            if f.suffix in (".c", ".h")}  # fmt: skip
    # the retuned gains' provenance comments carry the day they were tuned
    made = {k: re.sub(rb"\d{4}-\d{2}-\d{2}", b"<date>", v) for k, v in made.items()}
    folder = GOLDEN / tag
    if UPDATE:
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir(parents=True)
        for k, v in made.items():
            (folder / k).write_bytes(v)
    want = {f.name: f.read_bytes() for f in sorted(folder.iterdir())}
    assert sorted(made) == sorted(want)
    for k in made:
        assert made[k] == want[k], f"{tag}/{k} differs from tests/golden/{tag}/{k}"
