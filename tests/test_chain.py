"""The whole chain: epid demo end to end, epid run on a folder with a manifest, the report."""

import json
import re
import shutil
import subprocess
import tomllib
from html import unescape
from pathlib import Path

import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from epid.chain.manifest import MANIFEST, load_manifest
from epid.cli.app import app
from epid.errors import DataError
from epid.sim.datasets import generate
from tests.toolchains import need, ran

runner = CliRunner()


#: The C checks that fail in the demo: the paper's law, exported for comparison, hunts some
#: mm around the set point (accuracy). Its gains are the robust design's (issue 19), so its
#: linear loop with the 10 ms dead time passes (the paper's own gains failed it). Findings,
#: shown: they do not fail the demo (issue 18).
KNOWN_FAILURES = {"C export, unloaded-paper: accuracy", "C export, loaded-paper: accuracy"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "out"
    r = runner.invoke(app, ["demo", "--out", str(out), "--json"])
    d = json.loads(r.stdout)
    assert r.exit_code == (0 if d["ok"] else 1), r.output
    return out, d


def _failed(d):
    return {c["check"] for c in d["checks"] if c["passed"] is False}


def test_demo_writes_everything_and_reproduces_the_paper(demo):
    out, d = demo
    # the paper's law fails as a finding; the recommended controllers pass: exit 0
    assert _failed(d) == KNOWN_FAILURES, _failed(d)
    assert d["ok"] is True
    assert d["verdict"] == (
        "the recommended controllers pass their checks: flash c-unloaded/ and c-loaded/"
    )
    rec = [c for c in d["controllers"] if c["recommended"]]
    assert [(c["case"], c["passed"]) for c in rec] == [("unloaded", True), ("loaded", True)]
    arm = shutil.which("arm-none-eabi-gcc") is not None
    qemu = arm and shutil.which("qemu-system-arm") is not None
    for c in rec:
        assert c["accuracy"].startswith("10/10 moves within 1 mm (worst ")
        assert (out / f"c-{c['case']}/checks.json").exists()
        # the real-time and footprint figures need the Cortex-M4F tools (not run without)
        assert c["cpu"].endswith(" % of T at 48 MHz") if qemu else c["cpu"] == ""
        assert c["footprint"].startswith("flash ") if arm else c["footprint"] == ""
    for f in ("epid.toml", "report.html", "c-unloaded/epid_ctrl.c", "c-loaded/Makefile",
              "c-unloaded-paper/epid_ctrl.c", "c-loaded-paper/epid_ctrl.h"):  # fmt: skip
        assert (out / f).exists(), f
    # the default law's C in c-*, the paper's beside it in c-*-paper (issue 10, part 5)
    # the combined law: the adaptive template with its MOVE
    assert "#define EPID_LAW_ADAPTIVE 1" in (out / "c-loaded/epid_ctrl.h").read_text()
    assert "#define EPID_MOVE 1" in (out / "c-loaded/epid_ctrl.h").read_text()
    assert "#define EPID_LAW_IMPROVED 0" in (out / "c-loaded-paper/epid_ctrl.h").read_text()
    names = [s["name"] for s in d["stages"]]
    for stage in ("simulate square (combined law, unloaded)",
                  "simulate square (paper law, loaded)", "export-c --loaded --check",
                  "export-c --loaded --law paper --check"):  # fmt: skip
        assert stage in names, stage
    # every stage is done: the comparison law's failed checks are findings (its note says)
    for st in d["stages"]:
        assert st["status"] == "done", st
    assert "failed (accuracy)," in next(
        st["note"] for st in d["stages"] if st["name"] == "export-c --law paper --check"
    )
    # the identified values against the paper's printed ones (tolerances: issue targets)
    by = {c["quantity"]: c for c in d["comparisons"]}
    tol = {
        "T_p, pressure time constant (Eq. 8)": 0.02,
        "K_p, pressure gain (Eq. 8)": 0.02,
        "transducer gain (Eq. 9)": 0.002,
        "transducer offset (Eq. 9)": 0.002,
        "valve slope (Figure 2b)": 0.03,
        "F_s, breakaway force, unloaded (Figure 5)": 0.05,
        "F_s, breakaway force, loaded (Figure 5)": 0.05,
        "k_f, viscous friction (Table 1)": 0.10,
        "K_R, unloaded (Eq. 15, the paper's design)": 0.03,
        "T_1, unloaded (Eq. 15, the paper's design)": 0.03,
        "T_D, unloaded (Eq. 15, the paper's design)": 0.03,
    }
    for q, rel in tol.items():
        assert_allclose(by[q]["epid"], by[q]["paper"], rtol=rel, err_msg=q)
    for which, u in (("unloaded", 1.85), ("loaded", 2.25)):
        assert abs(by[f"u_co, command at breakaway, {which}"]["epid"] - u) < 0.05
    # no other check of the C failed; one not run names its tool and skips (CI installs them
    # all); the real-time check ran for every export (4 x 13 checks: the combined and the
    # paper's law run the gains, their linear loop is checked)
    assert d["checks"] and len(d["checks"]) == 4 * 13
    assert {c["check"] for c in d["checks"] if c["check"].endswith(": real-time")} == {
        f"C export, {case}: real-time"
        for case in ("unloaded", "loaded", "unloaded-paper", "loaded-paper")
    }
    assert all(bool(c["missing"]) == (c["passed"] is None) for c in d["checks"])
    assert any("PIL" in c["check"] for c in d["checks"])
    ran(d["checks"])


def test_demo_project_file_records_sources(demo):
    out, _ = demo
    data = tomllib.loads((out / "epid.toml").read_text())
    src = data["sources"]
    assert src["pressure.T_p"].startswith("epid fit-step step.csv, in epid demo (")
    assert src["transducer.gain"].startswith("epid calibrate calibration.csv, in epid demo")
    assert src["friction.loaded.F_s"].startswith("epid breakaway --loaded ramp_loaded.csv")
    assert src["controller.unloaded.K_R"].startswith("epid tune, robust design, in epid demo")
    # the exported design is the robust one (issue 19): 1.84 V/V on the paper's drive
    assert abs(data["controller"]["unloaded"]["K_R"] / 1.8366 - 1) < 0.05


def test_demo_logs_are_the_shipped_ones(demo):
    out, _ = demo
    data = Path(__file__).resolve().parent.parent / "data"
    for f in ("step.csv", "ramp.csv", "friction.csv"):
        assert (out / "logs" / f).read_bytes() == (data / f).read_bytes()


def test_demo_refuses_a_full_folder_without_force(demo):
    out, _ = demo
    r = runner.invoke(app, ["demo", "--out", str(out)])
    assert r.exit_code == 2 and "--force" in r.output


def test_report_leads_with_the_answer_and_is_one_file(demo):
    out, d = demo
    html = (out / "report.html").read_text()
    # the order: the summary, then the figures, then the details
    i_sum, i_fig, i_det = (html.index(x) for x in ("id='summary'", "<h2>Figures", "<h2>Details"))
    assert i_sum < i_fig < i_det and html.index("<img ") > i_fig
    summary = unescape(html[i_sum:i_fig])
    # the verdict sentence, the identified values beside the paper's, the controllers'
    # closed-loop figures, the C checks' count (the same line as the demo prints)
    assert "The combined law holds the paper's +/-1 mm on the simulator" in summary
    for word in ("T_p (Eq. 8)", "0.1501", "0.15", "K_p (Eq. 8)", "F_s, loaded", "k_f (Table 1)",
                 "overshoot", "error at rest", "settles in", "phase margin"):  # fmt: skip
        assert word in summary, word
    assert f"every export: {d['check_summary']['line']}." in summary
    # the verdict first: which folders to flash, then every export with its figures
    assert summary.index(
        "The recommended controllers pass their checks: flash c-unloaded/"
    ) < summary.index("c-unloaded/ (flash, unloaded) passes: 10/10 moves within 1 mm")
    assert "c-unloaded-paper/ (paper law, for comparison, unloaded) FAILS" in summary
    assert summary.count("<li>") == 11  # 4 exports; gains of both loads, 2 laws x 2 loads, reach
    # self-contained: no file or URL outside the page
    assert "<link" not in html and "src='http" not in html and 'src="http' not in html
    assert html.count("src='data:image/png;base64,") == html.count("<img ")


def test_report_renders_in_chromium_with_every_image(demo):
    out, _ = demo
    need("chromium")
    chromium = shutil.which("chromium")
    html = (out / "report.html").read_text()
    n_img = html.count("<img ")
    assert n_img >= 10
    for word in ("0.248", "10.45", "1.85", "2.25", "paper"):
        assert word in html
    profile = out.parent / "chromium-profile"
    cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={profile}", "--window-size=1280,800", "--virtual-time-budget=5000",
           "--dump-dom", (out / "report.html").resolve().as_uri()]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    title = re.search(r"<title>(.*?)</title>", r.stdout).group(1)
    # the page's own script: images decoded, and where the summary lies in the window
    m = re.fullmatch(r"epid report: images (\d+)/(\d+); summary (-?\d+)-(\d+) of (\d+) px, "
                     r"(\d+) of (\d+)", title)  # fmt: skip
    assert m, title
    ok, total, top, bottom, height, right, width = (int(g) for g in m.groups())
    assert ok == total == n_img
    # the whole summary inside the first viewport of a 1280x800 window (headless Chromium
    # may count its window frame in the 800: the test holds the smaller of the two)
    assert width == 1280 and height <= 800
    assert 0 <= top < bottom <= height and right <= width


#: appended to a copy of the report: each table's box and its container's, in the DOM
_MEASURE = """<script>
window.addEventListener('load', function () {
  var out = [], ts = document.getElementsByTagName('table');
  for (var i = 0; i < ts.length; i++) {
    var r = ts[i].getBoundingClientRect(), p = ts[i].parentElement.getBoundingClientRect();
    out.push({left: r.left, right: r.right, scroll: ts[i].scrollWidth,
              client: ts[i].clientWidth, box: p.right,
              head: ts[i].rows[0].textContent});
  }
  var d = document.createElement('pre');
  d.id = 'epid-widths';
  d.textContent = JSON.stringify({tables: out, page: document.documentElement.scrollWidth,
                                  viewport: window.innerWidth});
  document.body.appendChild(d);
});
</script>"""


def test_report_tables_fit_1280_px_in_chromium(demo, tmp_path):
    """Issue 22, part 7: every table of the report inside its column and the window of
    1280 px (the summary's "from" column overflowed its column by 1 px before
    ``td.src { overflow-wrap: anywhere }``), and no horizontal scroll of the page."""
    out, _ = demo
    need("chromium")
    page = tmp_path / "report.html"
    page.write_text((out / "report.html").read_text().replace("</body>", _MEASURE + "</body>"))
    cmd = [shutil.which("chromium"), "--headless", "--no-sandbox", "--disable-gpu",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           "--window-size=1280,800", "--virtual-time-budget=5000", "--dump-dom",
           page.resolve().as_uri()]  # fmt: skip
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="epid-widths">(.*?)</pre>', r.stdout, re.S)
    assert m, r.stderr[-2000:]
    d = json.loads(unescape(m.group(1)))
    assert d["viewport"] == 1280 and d["page"] <= 1280
    assert len(d["tables"]) >= 3  # the summary's, every number of the paper's, the checks
    for t in d["tables"]:
        # half a pixel for the collapsed borders' rounding
        assert t["right"] <= t["box"] + 0.5 and t["right"] <= 1280, t
        assert t["scroll"] <= t["client"], t


def test_run_on_a_folder_with_a_manifest_skips_what_is_missing(tmp_path):
    logs = tmp_path / "rig"
    generate(logs)
    # a user's folder: no calibration, a step log whose columns are named explicitly
    (logs / MANIFEST).write_text(
        '[step]\nfile = "step.csv"\ncolumns = { u = "u_A [V]", p = "up_A [V]" }\n'
        '[sweep]\nfile = "sweep.csv"\n[ramp]\nfile = "ramp.csv"\n'
    )
    out = tmp_path / "result"
    r = runner.invoke(app, ["run", str(logs), "--out", str(out), "--no-pil", "--json"])
    d = json.loads(r.stdout)
    assert _failed(d) <= KNOWN_FAILURES and r.exit_code == 0 and d["ok"], r.output
    st = {s["name"]: s for s in d["stages"]}
    assert st["calibrate"]["status"] == "skipped" and "project's values" in st["calibrate"]["note"]
    assert st["breakaway --loaded"]["status"] == "skipped"
    assert st["fit-step"]["status"] == "done"
    by = {c["quantity"]: c for c in d["comparisons"]}
    assert_allclose(by["T_p, pressure time constant (Eq. 8)"]["epid"], 0.15, rtol=0.02)
    assert by["transducer gain (Eq. 9)"]["source"].startswith("default")
    assert any(c["passed"] is None and "PIL" in c["check"] for c in d["checks"])
    assert "skipped" in (out / "report.html").read_text()


@pytest.mark.long  # a whole chain with its exports and checks (about 20 s)
def test_run_reports_a_bad_log_as_a_failed_stage(tmp_path):
    logs = tmp_path / "rig"
    logs.mkdir()
    (logs / "step.csv").write_text("t,u,p\n0,1,2\n1,1,2\n")
    (logs / MANIFEST).write_text('[step]\nfile = "step.csv"\n')
    r = runner.invoke(app, ["run", str(logs), "--out", str(tmp_path / "o"), "--no-pil"])
    assert r.exit_code == 1
    assert "stage failed: fit-step" in r.output


@pytest.mark.parametrize(
    "text, words",
    [
        ('[stpe]\nfile = "a.csv"\n', ["unknown experiment [stpe]"]),
        ("[step]\ncolumns = {}\n", ["needs file"]),
        ('[step]\nfile = "missing.csv"\n', ["does not exist"]),
        ('[step]\nfile = "a.csv"\ncolour = 1\n', ["unknown key", "colour"]),
        ('[sweep]\nfile = "a.csv"\nvalve = "C"\n', ["valve must be"]),
    ],
)
def test_manifest_errors_name_the_problem(tmp_path, text, words):
    (tmp_path / "a.csv").write_text("t,u\n")
    (tmp_path / MANIFEST).write_text(text)
    with pytest.raises(DataError) as exc:
        load_manifest(tmp_path)
    for w in words:
        assert w in str(exc.value)


def test_run_without_manifest_is_a_one_line_error(tmp_path):
    r = runner.invoke(app, ["run", str(tmp_path)])
    assert r.exit_code == 1 and MANIFEST in r.output


# ---------------------------------------------------------------- verdict lines (fast)


def _fake_checks(footprint_passes):
    from epid.codegen import check as chk

    def run_checks(files, project, traj, params, prefix, case, pil=True, progress=None, law=None):
        return chk.Verdict(case, [
            chk.Check("SIL", True, "RMS 0 mm"),
            chk.Check("PIL", None, "not run: qemu-system-arm not installed",
                      missing=("qemu-system-arm",)),
            chk.Check("footprint", footprint_passes, "flash 1552 B (max 1536 B)"),
        ])  # fmt: skip

    return run_checks


@pytest.mark.parametrize("footprint_passes", [False, True])
def test_no_row_shows_a_failure_beside_pass(monkeypatch, tmp_path, capsys, footprint_passes):
    # issue 13, point 3: a stage row read "FAILED: footprint" beside a green "pass"
    from epid.chain import run as chain
    from epid.chain.summary import build_report
    from epid.cli.cmd_demo import _render
    from epid.codegen import check as chk
    from epid.params import Project

    monkeypatch.setattr(chk, "run_checks", _fake_checks(footprint_passes))
    res = chain.ChainResult(tmp_path, Project())
    chain._export_stages(res, lambda _msg: None, None, "test")
    rows = build_report(res).verdicts
    stage_rows = [v for v in rows if v.check.startswith("stage: export-c")]
    assert len(stage_rows) == 4
    for v in rows:
        if "fail" in v.figure.lower():
            assert v.passed is False, v
    n_pass = 2 if footprint_passes else 1
    expect = ("" if footprint_passes else "1 failed (footprint), ") + (
        f"{n_pass} passed, 1 not run (install: apt-get install qemu-system-arm)"
    )
    assert all(v.figure.endswith(expect) for v in stage_rows)
    assert all(v.passed is footprint_passes for v in stage_rows)
    assert res.ok is footprint_passes  # the recommended (default law's) exports decide
    # the demo's first lines: the verdict, the folders to flash, the comparison law after
    res.comparisons, res.report, res.project_file = [], tmp_path / "r.html", tmp_path / "p.toml"
    _render(res, json_out=False)
    lines = capsys.readouterr().out.splitlines()
    if footprint_passes:
        assert lines[0] == ("verdict: the recommended controllers pass their checks: flash "
                            "c-unloaded/ and c-loaded/")  # fmt: skip
        assert "  for comparison: c-unloaded-paper/ passes" in lines
    else:
        assert lines[0] == ("verdict: do not flash: c-unloaded/ failed (footprint); c-loaded/ "
                            "failed (footprint)")  # fmt: skip
    assert lines[1].split()[:2] == ["c-unloaded/", "pass" if footprint_passes else "FAIL"]
    # the tally over the four exports after the table: each check once, with its count of
    # exports (issue 22: the line was 214 characters in the demo); whole under -v
    line = next(ln for ln in lines if ln.startswith("C checks, 4 exports:"))
    body = line[len("C checks, 4 exports: ") :]
    assert body == ("" if footprint_passes else "4 failed (footprint in 4), ") + (
        f"{4 * n_pass} passed, 4 not run (PIL in 4; tools missing)"
    )
    assert lines[lines.index(line) + 1] == (
        "  the checks not run need: apt-get install qemu-system-arm"
    )
    assert all(len(ln) <= 100 for ln in lines), [ln for ln in lines if len(ln) > 100]
    from epid.cli import style

    style.set_verbosity(1)
    try:
        _render(res, json_out=False)
    finally:
        style.set_verbosity(0)
    lines = capsys.readouterr().out.splitlines()
    line = next(ln for ln in lines if ln.startswith("C checks, 4 exports:"))
    assert line[len("C checks, 4 exports: ") :] == res.checks_line()
    res.require_all = True
    assert res.ok is False and res.checks_line().endswith("--require-all: a check not run fails")


def test_the_exports_are_checked_while_the_closed_loop_runs(monkeypatch, tmp_path):
    # issue 20, point 7: the C checks start once the gains are tuned and run beside the
    # closed-loop stages; their lines wait until those have printed theirs, and the stages
    # keep their order (the closed loop's, then the exports')
    import threading

    from epid.chain import run as chain
    from epid.chain.manifest import Manifest
    from epid.codegen import check as chk

    checking = threading.Event()
    fake = _fake_checks(True)

    def run_checks(*args, **kw):
        checking.set()
        return fake(*args, **kw)

    def closed_loop(res, say, fig):
        # the exports' checks start before this stage ends (30 s: far beyond a slow machine)
        ran = checking.wait(30)
        chain._stage(res, chain.StageKind.SIMULATE, "simulate square (x)", None, say,
                     lambda: (None, f"checks running: {ran}", None))  # fmt: skip

    monkeypatch.setattr(chk, "run_checks", run_checks)
    monkeypatch.setattr(chain, "_closed_loop_stages", closed_loop)
    lines: list[str] = []
    res = chain.run_chain(Manifest(tmp_path, {}), tmp_path / "out", progress=lines.append,
                          keep_gains=True)  # fmt: skip
    kinds = [s.kind.value for s in res.stages]
    assert kinds[-5:] == ["simulate", "export-c", "export-c", "export-c", "export-c"], kinds
    assert res.stages[-5].note == "checks running: True"
    head = next(i for i, ln in enumerate(lines) if "export-c --check: 4 exports" in ln)
    sim = next(i for i, ln in enumerate(lines) if "checks running" in ln)
    done = [i for i, ln in enumerate(lines) if ln.strip().startswith("c-")]
    assert len(done) == 4 and sim < head < min(done), lines
    assert res.ok and [c.export for c in res.exports] == ["unloaded", "loaded", "unloaded-paper",
                                                          "loaded-paper"]  # fmt: skip


def test_the_exports_lines_wait_for_the_header_then_pass_through():
    from epid.chain.run import _Held

    said: list[str] = []

    class Bar(list):  # a progress with finished(): epid.cli.progress.Progress counts those
        def __call__(self, line):
            said.append(line)

        def finished(self, line):
            said.append("finished: " + line)

    held = _Held(Bar())
    held.finished("c-loaded/ done")
    held("a note")
    assert said == []  # held until the header
    held.release("[14] export-c --check: 4 exports ...")
    held.finished("c-unloaded/ done")
    assert said == ["[14] export-c --check: 4 exports ...", "finished: c-loaded/ done",
                    "a note", "finished: c-unloaded/ done"]  # fmt: skip
