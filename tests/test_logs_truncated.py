"""A log cut off while it was written is an error naming its last line (issue 23).

Finding: ``epid simulate --out`` on a full disk leaves a CSV that stops mid-line, and
``fit-step`` read it without a word (a number cut short) or with a warning about an
incomplete row (a row short of fields). The rules (epid.logs.truncated) were made on the
simulator's step log cut at every byte of its last two lines; they are validated on
the shipped logs (none flagged), complete files without a final newline in a fixed and
in a free number format (none flagged), and a decimal-comma, semicolon file cut short.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from epid.cli.app import app
from epid.errors import DataError
from epid.logs.read import read_log
from epid.params import Project
from epid.sim.experiments import run_experiment
from epid.sim.write import write_log

DATA = Path(__file__).resolve().parents[1] / "data"
runner = CliRunner()
ROLES = ["u_A", "p_A"]


@pytest.fixture(scope="module")
def step_log(tmp_path_factory) -> bytes:
    """The simulator's step log as ``epid simulate step --out`` writes it."""
    path = tmp_path_factory.mktemp("sim") / "step.csv"
    write_log(run_experiment("step", Project(), seed=1), path)
    return path.read_bytes()


def test_a_cut_at_any_byte_of_the_last_lines_is_an_error_or_a_complete_row(tmp_path, step_log):
    # cut at every byte of the last two lines: either the cut row is refused (the file looks
    # truncated, on its last line), or every row read is complete (a cut just after a row
    # or just after its last digit)
    body = step_log.rstrip(b"\n")
    start = body.rfind(b"\n", 0, body.rfind(b"\n")) + 1  # the start of the last-but-one line
    n_lines = step_log.count(b"\n")  # header + rows
    refused = kept = 0
    for cut in range(start + 1, len(step_log)):
        data = step_log[:cut]
        f = tmp_path / "cut.csv"
        f.write_bytes(data)
        tail = data[data.rfind(b"\n") + 1 :]
        complete = tail == b"" or step_log[cut : cut + 1] == b"\n"  # the row is whole
        try:
            log = read_log(f, ROLES, transducer=Project().transducer)
        except DataError as exc:
            assert not complete, (cut, tail)
            line = data.count(b"\n") + 1
            assert f"line {line} (the last)" in str(exc) and "looks truncated" in str(exc)
            refused += 1
        else:
            assert complete, (cut, tail)
            assert len(log) == data.count(b"\n") - 1 + (tail != b"")
            kept += 1
    assert refused > 80 and kept == 3  # two cuts after a newline, one after a last digit
    assert n_lines > 1000


def test_fit_step_on_a_truncated_simulator_log_names_the_line(tmp_path, step_log):
    # the finding itself: the number cut short (no newline) and a row short of fields
    lines = step_log.decode().splitlines()
    n = len(lines)
    for name, text in (
        ("number.csv", "\n".join(lines[:-1]) + "\n" + lines[-1][:-3]),
        ("fields.csv", "\n".join(lines[:-1]) + "\n" + lines[-1][: lines[-1].index(",", 10)]),
    ):
        f = tmp_path / name
        f.write_text(text)
        r = runner.invoke(app, ["fit-step", str(f)])
        assert r.exit_code == 1, r.output
        err = [x for x in r.output.splitlines() if x.startswith("epid: error:")]
        assert len(err) == 1 and f"line {n} (the last)" in err[0], r.output
        assert "looks truncated" in err[0]


@pytest.mark.parametrize("name", sorted(p.name for p in DATA.glob("*.csv")))
def test_shipped_logs_are_not_flagged(name):
    # validation: every shipped log reads as before
    pr = Project()
    opt = ["t", "u_A", "p_A", "u_p", "p_ref", "x", "F"]
    read_log(DATA / name, [], optional=opt, transducer=pr.transducer, K_m=pr.plant.K_m)


def test_complete_files_without_a_final_newline_are_not_flagged(tmp_path):
    # validation: a fixed format whose last row is whole, and a free format (%g) whose
    # decimals vary, both without the newline at the end
    f = tmp_path / "a.csv"
    f.write_text((DATA / "calibration.csv").read_text().rstrip("\n"))
    assert len(read_log(f, ["u_p", "p_ref"], optional=["t"])) == 21
    f.write_text("t,u\n" + "\n".join(f"{k * 0.1:g},{k / 8:g}" for k in range(20)))
    assert len(read_log(f, ["u"])) == 20


def test_a_semicolon_decimal_comma_file_cut_short(tmp_path):
    # validation: another dialect; the last number 1,25 cut to 1,2 (the others 1,2500)
    f = tmp_path / "c.csv"
    rows = "".join(f"{k},{k}0;1,2500\n" for k in range(10))
    f.write_text("t;u\n" + rows + "10,10;1,2")
    with pytest.raises(DataError, match=r"line 12 \(the last\) ends in '1,2' without a newline"):
        read_log(f, ["u"])
