"""epid.cli.progress: a line per finished part, a bar on a terminal only (issue 22, part 1)."""

import io

import pytest

from epid.chain import step_count
from epid.cli import style
from epid.cli.progress import WIDTH, Progress, bar_text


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
    assert "[ 1] calibrate ...\n" in out and "     done in 2.0 s\n" in out
    plain = out.replace("\x1b[36m", "").replace("\x1b[0m", "")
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
    assert tty.getvalue() == "     done in 1.0 s\n"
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
    assert tty.getvalue() == "     done\n"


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
