"""epid.cli.progress: a line per finished part, a bar on a terminal only (issue 22, part 1)."""

import io
import re

import pytest

from epid.chain.run import step_count
from epid.cli import style
from epid.cli.progress import WIDTH, Progress, bar_text


def _plain(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;]*m", "", text)


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture(autouse=True)
def _normal(monkeypatch):
    for k in ("NO_COLOR", "FORCE_COLOR", "EPID_NO_PROGRESS"):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("TERM", "xterm")
    style.set_verbosity(0)
    style.set_no_color(False)
    yield
    style.set_verbosity(0)
    style.set_no_color(False)


def test_bar_text():
    # 7 of 17 parts: round(20 * 7 / 17) = 8 of the 20 characters filled
    assert bar_text(7, 17, 12.4) == "[########------------]  7/17  12 s"
    assert bar_text(0, 4, 0) == "[--------------------]  0/4  0 s"
    assert bar_text(5, 4, 1) == "[####################]  4/4  1 s"  # never beyond the total


def test_a_terminal_gets_a_bar_below_the_lines_and_it_is_cleared_at_the_end():
    tty = _Tty()
    with Progress(3, tty) as p:
        p("[ 1] calibrate ...")
        p.finished("     done in 1.0 s")
        p.finished("     done in 2.0 s")
    out = tty.getvalue()
    plain = _plain(out)
    assert "[ 1] calibrate ...\n" in plain and "     done in 2.0 s\n" in plain
    assert "[#############-------]  2/3" in plain  # after the second finished line
    assert "\x1b[36m[" in out  # cyan on a terminal
    assert out.endswith("\r\x1b[K")  # the bar is cleared: the lines stay
    # every bar drawn is cleared before the next line
    assert out.count("\r\x1b[K") == out.count("\x1b[36m[")


@pytest.mark.parametrize("how", ["NO_COLOR", "--no-color"])
def test_no_color_keeps_the_bar_without_colour(how, monkeypatch):
    if how == "NO_COLOR":
        monkeypatch.setenv("NO_COLOR", "1")
    else:
        style.set_no_color(True)
    tty = _Tty()
    with Progress(2, tty) as p:
        p.finished("     done in 1.0 s")
    assert "[##########----------]  1/2" in tty.getvalue() and "\x1b[3" not in tty.getvalue()


def test_no_bar_when_piped_nor_under_quiet_nor_without_a_count(monkeypatch):
    piped = io.StringIO()
    with Progress(2, piped) as p:
        p.finished("     done in 1.0 s")
    assert piped.getvalue() == "     done in 1.0 s\n"
    tty = _Tty()
    with Progress(None, tty) as p:
        p.finished("     done in 1.0 s")
    assert _plain(tty.getvalue()) == "     done in 1.0 s\n"
    style.set_verbosity(-1)  # -q: no progress at all
    tty = _Tty()
    with Progress(2, tty) as p:
        p("[ 1] calibrate ...")
        p.finished("     done")
    assert tty.getvalue() == ""
    style.set_verbosity(0)
    monkeypatch.setenv("EPID_NO_PROGRESS", "1")
    tty = _Tty()
    with Progress(2, tty) as p:
        p.finished("     done")
    assert _plain(tty.getvalue()) == "     done\n"


def test_a_long_line_is_cut_to_the_width_and_whole_under_verbose():
    long = "     done in 6.0 s: max |sse|: " + ", ".join(f"law {i}, 0.34 mm" for i in range(9))
    out = io.StringIO()
    Progress(None, out)(long)
    line = out.getvalue().rstrip("\n")
    assert len(line) <= WIDTH and line.endswith(" ...") and long.startswith(line[:-4])
    style.set_verbosity(1)
    out = io.StringIO()
    Progress(None, out)(long)
    assert out.getvalue() == long + "\n"


def test_the_chain_counts_its_finished_lines():
    # 6 identification stages, 2 tunes, the compare, then per law (adaptive, paper) and
    # load a square wave and an export's checks: 9 + 2 * 2 * 2
    assert step_count() == 17


def test_verdicts_are_coloured_on_a_terminal_only(monkeypatch):
    line = "     c-loaded-paper/ in 8.6 s: 1 failed (accuracy), 11 passed, 1 not run (PIL)"
    tty = _Tty()
    Progress(None, tty)(line)
    out = tty.getvalue()
    assert "\x1b[31m\x1b[1m1 failed\x1b[0m" in out and "\x1b[32m11 passed\x1b[0m" in out
    assert "\x1b[33m1 not run\x1b[0m" in out
    tty = _Tty()
    Progress(None, tty)("     done in 1.0 s: K_R 10.45")
    assert tty.getvalue().startswith("     \x1b[32mdone\x1b[0m in 1.0 s")
    monkeypatch.setenv("NO_COLOR", "1")
    tty = _Tty()
    Progress(None, tty)(line)
    assert tty.getvalue() == line + "\n"
    piped = io.StringIO()
    monkeypatch.delenv("NO_COLOR")
    Progress(None, piped)(line)
    assert piped.getvalue() == line + "\n"


def test_the_rig_family_tells_each_rig_as_it_finishes(monkeypatch):
    import epid.rigs.evaluate as rigeval

    # the rigs themselves are tests/test_rigs.py's (10 s each): here a stand-in outcome
    monkeypatch.setattr(rigeval, "_one_rig", lambda task: ("outcome", task[0]))
    seen = []
    res = rigeval.evaluate([5000, 5001, 5002], ["paper"], jobs=1, progress=seen.append)
    assert seen == [("outcome", 5000), ("outcome", 5001), ("outcome", 5002)]
    assert res.outcomes == tuple(seen)


def test_bench_rigs_line():
    from types import SimpleNamespace as NS

    from bench.bench_rigs import rig_line

    rec = [NS(within_1mm=True)] * 9 + [NS(within_1mm=False)]
    ok = NS(rig=NS(seed=1003), identified=NS(ok=True, cached=True), records=rec, failures=(),
            seconds=12.34)  # fmt: skip
    assert rig_line(ok) == "rig 1003: 10 moves, 1 beyond 1 mm in 12.3 s (identified: cached)"
    bad = NS(rig=NS(seed=7), identified=NS(ok=False, failed_step="fit-step", cached=False),
             records=[], failures=(), seconds=1.0)  # fmt: skip
    assert rig_line(bad) == "rig 7: identification failed at fit-step in 1.0 s"
    assert len(rig_line(ok)) <= WIDTH


# --------------------------------------------------------------- epid export-c --check


def _fake_checks(monkeypatch, n_seen):
    """run_checks stand-in: check_count(law) checks, each told to progress as it finishes
    (the real checks take 20-60 s: tests/test_check.py runs them)."""
    from epid.codegen import check as chk

    def run_checks(files, project, traj, params, prefix, case, pil=True, progress=None,
                   law=None):  # fmt: skip
        checks = [chk.Check(f"check {i}", i != 2, f"figure {i}: " + "word " * 30)
                  for i in range(chk.check_count(law))]  # fmt: skip
        checks[-1] = chk.Check("PIL", None, "not run: --no-pil")
        for c in checks:
            n_seen.append(c)
            if progress is not None:
                progress(c, 1.25)
        return chk.Verdict(case, checks)

    monkeypatch.setattr(chk, "run_checks", run_checks)


def _export(tmp_path, monkeypatch, *args, tty=True, env=None):
    from typer.testing import CliRunner

    import epid.cli.progress as prog
    from epid.cli.app import app

    monkeypatch.setattr(prog, "_tty", lambda stream: tty)  # CliRunner's stderr is no tty
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("EPID_PROJECT", raising=False)
    env = {"FORCE_COLOR": "1" if tty else "", **(env or {})}  # colour as on a terminal
    r = CliRunner().invoke(app, ["export-c", "--check", "--out", "c", *args], env=env)
    return r


def test_export_c_check_draws_a_bar_and_a_line_per_check_time_first(tmp_path, monkeypatch):
    from epid.codegen.check import check_count
    from epid.laws.registry import DEFAULT_LAW
    from epid.laws.registry import get as get_law

    seen = []
    _fake_checks(monkeypatch, seen)
    r = _export(tmp_path, monkeypatch)
    assert r.exit_code == 1, r.output  # check 2 failed
    n = check_count(get_law(DEFAULT_LAW))
    assert n == 13 and len(seen) == n  # the combined law has gains: the linear loop too
    err = _plain(r.stderr)
    lines = [ln for ln in err.replace("\r\x1b[K", "\n").splitlines() if " s  " in ln]
    checks = [ln for ln in lines if "[unloaded]" in ln]
    assert len(checks) == n
    # each check's line: its time first, then its verdict, the case, its name and figure
    assert checks[0].startswith("  1.2 s  pass     [unloaded] check 0: figure 0: word word")
    assert checks[2].startswith("  1.2 s  FAIL     [unloaded] check 2: ")
    assert checks[-1] == "  1.2 s  not run  [unloaded] PIL: not run: --no-pil"
    assert all(len(ln) <= WIDTH for ln in checks)  # the figure cut (whole under -v)
    # the bar after each finished check, cleared at the end
    for k in (1, n // 2, n):
        assert f"] {k:2d}/{n}  " in err
    assert r.stderr.count("\r\x1b[K") == n  # every bar drawn is cleared
    assert "\x1b[32mpass\x1b[0m" in r.stderr and "\x1b[31m\x1b[1mFAIL\x1b[0m" in r.stderr
    # the checks' table and the tally after it: rows within WIDTH, the figure cut
    out = r.stdout.splitlines()
    assert "checks (unloaded): 1 failed (check 2), 11 passed, 1 not run (PIL: --no-pil)" in out
    assert all(len(ln) <= WIDTH for ln in out), [ln for ln in out if len(ln) > WIDTH]


@pytest.mark.parametrize("how", ["piped", "-q", "--json"])
def test_export_c_check_has_no_bar_when_piped_nor_under_quiet(how, tmp_path, monkeypatch):
    seen = []
    _fake_checks(monkeypatch, seen)
    args = {"piped": (), "-q": ("-q",), "--json": ("--json",)}[how]
    r = _export(tmp_path, monkeypatch, *args, tty=how != "piped")
    assert r.exit_code == 1 and len(seen) == 13
    assert "\x1b[" not in r.stderr and "/13" not in r.stderr  # no bar, no colour
    lines = [ln for ln in r.stderr.splitlines() if "[unloaded]" in ln]
    assert len(lines) == (13 if how == "piped" else 0)  # -q, --json: no progress at all


@pytest.mark.parametrize("how", ["NO_COLOR", "--no-color"])
def test_export_c_check_bar_without_colour(how, tmp_path, monkeypatch):
    """As demo/run (test_no_color_keeps_the_bar_without_colour): NO_COLOR and --no-color
    take the colour away, the bar stays on a terminal."""
    seen = []
    _fake_checks(monkeypatch, seen)
    args, env = ((), {"NO_COLOR": "1"}) if how == "NO_COLOR" else (("--no-color",), {})
    r = _export(tmp_path, monkeypatch, *args, env=env)
    assert r.exit_code == 1
    assert "\x1b[3" not in r.stderr and "] 13/13  " in r.stderr


def test_check_line_puts_the_time_first():
    from epid.cli.progress import check_line
    from epid.codegen.verdict import Check

    line = check_line("loaded-paper", Check("accuracy", False, "0/10 moves within 1 mm"), 6.04)
    assert line == "  6.0 s  FAIL     [loaded-paper] accuracy: 0/10 moves within 1 mm"
    tty = _Tty()
    Progress(None, tty)(line)
    assert tty.getvalue().startswith("  6.0 s  \x1b[31m\x1b[1mFAIL\x1b[0m     [loaded-paper]")
