"""Random and malformed CSV files through every command that reads a log: each ends with
exit code 0, 1 or 2 and a message, never with an uncaught exception (a traceback)."""

import string
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from epid.cli.app import app

runner = CliRunner()

HEADERS = ["t", "t [s]", "time_ms", "u", "u_A [V]", "u_B", "up_A [V]", "up_B", "p", "p_ref [MPa]",
           "u_p", "x [m]", "x_mm", "F [N]", "temperature", "", "?"]  # fmt: skip
CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**6), 10**6).map(str),
    st.text(string.printable, max_size=6),
    st.sampled_from(["", "nan", "1,5", "1e400", "--", "0x10", " "]),
)


@st.composite
def csv_text(draw):
    sep = draw(st.sampled_from([",", ";", "\t", " ", "|"]))
    ncol = draw(st.integers(1, 7))
    lines = []
    if draw(st.booleans()):
        lines.append(
            sep.join(draw(st.lists(st.sampled_from(HEADERS), min_size=ncol, max_size=ncol)))
        )
    nrow = draw(st.integers(0, 40))
    monotone = draw(st.booleans())
    for i in range(nrow):
        row = draw(st.lists(CELLS, min_size=0, max_size=ncol + 1))
        if monotone and row:
            row[0] = f"{0.01 * i:.2f}"
        lines.append(sep.join(row))
    if draw(st.booleans()):
        lines.insert(0, "# a comment")
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))


COMMANDS = [
    ["fit-step"],
    ["fit-step", "--output-unit", "raw"],
    ["calibrate"],
    ["hysteresis"],
    ["breakaway"],
    ["friction"],
]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=csv_text(), which=st.sampled_from(COMMANDS))
def test_no_command_lets_an_exception_escape(text, which):
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "log.csv"
        f.write_text(text, encoding="utf-8")
        r = runner.invoke(
            app, [which[0], str(f), *which[1:], "--project", str(Path(tmp) / "p.toml")]
        )
    assert r.exit_code in (0, 1, 2), r.output
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
    if r.exit_code:
        assert "Traceback" not in r.output
        assert r.output.strip(), "an error must say what is wrong"


@settings(max_examples=25, deadline=None)
@given(data=st.binary(max_size=300), which=st.sampled_from(COMMANDS))
def test_random_bytes_are_refused_cleanly(data, which):
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "log.csv"
        f.write_bytes(data)
        r = runner.invoke(app, [which[0], str(f), *which[1:]])
    assert r.exit_code in (0, 1, 2)
    assert r.exception is None or isinstance(r.exception, SystemExit), repr(r.exception)
