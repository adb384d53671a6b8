"""Tests of epid.logs (reading logs) and epid.cli.logopts (the column options).

Expected numbers are hand conversions (1 bar = 1e5 Pa, 1 ms = 1e-3 s, ...) or the paper's
Eq. 9, p [MPa] = 0.248 u_p - 0.273, unless a comment says otherwise.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from epid.cli.logopts import (
    ColOpt,
    InputColOpt,
    OutputColOpt,
    OutputUnitOpt,
    TimeColOpt,
    TimeUnitOpt,
    UnitOpt,
    column_map,
)
from epid.errors import DataError, EpidWarning, UsageError
from epid.logs import ROLES, Log, read_log, read_table
from epid.params import Plant, Transducer
from tests.realdata import REALDATA

DATA = Path(__file__).resolve().parents[1] / "data"
TR = Transducer()  # the paper's line (Eq. 9), which the caller of read_log gives


def write(tmp_path: Path, text: str, name: str = "log.csv", encoding: str = "utf-8") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode(encoding))
    return path


def rows(n: int, fmt: str, sep: str = ",") -> str:
    """n lines of ``fmt.format(i=i)`` joined by newlines."""
    return "\n".join(fmt.format(i=i).replace(",", sep) for i in range(n)) + "\n"


# ------------------------------------------------------------------------------ dialects


def test_comma_header(tmp_path):
    path = write(tmp_path, "t,u,p\n" + rows(12, "{i},1.5,0.2"))
    log = read_log(path, ["u", "p"])
    assert isinstance(log, Log) and len(log) == 12
    assert_allclose(log.t, np.arange(12.0))
    assert_allclose(log["u"], 1.5)
    assert_allclose(log["p"], 0.2e6)  # no unit: MPa by default
    assert log.units == {"t": "s", "u": "V", "p": "Pa"}
    assert log.columns == {"t": "t", "u": "u", "p": "p"}


def test_semicolon_decimal_comma(tmp_path):
    text = "Zeit [ms];Command;Pressure [bar]\n" + "\n".join(f"{10 * i};1,25;3,5" for i in range(12))
    log = read_log(write(tmp_path, text), ["u", "p"])
    assert_allclose(log.t[:3], [0.0, 0.01, 0.02])  # 10 ms steps
    assert_allclose(log["u"], 1.25)
    assert_allclose(log["p"], 3.5e5)  # 3.5 bar


def test_tab_decimal_comma_crlf(tmp_path):
    text = "time\tu\tp [kPa]\r\n" + "".join(f"{i},5\t2,0\t150,5\r\n" for i in range(12))
    log = read_log(write(tmp_path, text), ["u", "p"])
    assert_allclose(log.t[:2], [0.5, 1.5])
    assert_allclose(log["p"], 150.5e3)


def test_whitespace_separated_with_bracket_units(tmp_path):
    text = "t [ms]   u [V]   p (bar)   x [mm]\n" + rows(12, "  {i}0   1.0   2.0   25.0", " ")
    log = read_log(write(tmp_path, text, "log.txt"), ["u", "p", "x"])
    assert log.columns == {"t": "t [ms]", "u": "u [V]", "p": "p (bar)", "x": "x [mm]"}
    assert_allclose(log.t[1], 0.01)
    assert_allclose(log["p"], 2e5)
    assert_allclose(log["x"], 0.025)


def test_whitespace_decimal_comma(tmp_path):
    text = "t u p\n" + "\n".join(f"{i},5 1,25 0,3" for i in range(12))
    log = read_log(write(tmp_path, text), ["u", "p"])
    assert_allclose(log.t[0], 0.5)
    assert_allclose(log["u"], 1.25)


def test_underscore_and_slash_units(tmp_path):
    text = "time_ms,u_cmd,p_bar,x_mm,f_load\n" + rows(12, "{i}000,1,2,3,4")
    log = read_log(write(tmp_path, text), ["u", "p", "x", "F"])
    assert_allclose(log.t[:2], [0.0, 1.0])  # 1000 ms
    assert_allclose([log["p"][0], log["x"][0], log["F"][0]], [2e5, 3e-3, 4.0])
    text = "t/s;u/V;p/MPa\n" + rows(12, "{i};1;0,5")
    log = read_log(write(tmp_path, text, "b.csv"), ["u", "p"])
    assert_allclose(log["p"], 0.5e6)


def test_comments_blank_lines_anywhere(tmp_path):
    text = (
        "# exported by the DAQ\n% MATLAB style\n\n"
        "t,u,p\n" + rows(6, "{i},1,0.1") + "\n# operator note\n   \n% more\n"
        "6,1,0.1\n7,1,0.1\n8,1,0.1\n9,1,0.1\n"
    )
    log = read_log(write(tmp_path, text), ["u", "p"])
    assert_allclose(log.t, np.arange(10.0))


def test_line_numbers_count_comments(tmp_path):
    # the bad cell is on file line 9: 3 comment/blank lines, the header, 4 rows, then it
    text = "# a\n\n% b\nt,u\n" + rows(4, "{i},1") + "4,oops\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"line 9, column 'u': 'oops' is not a number"):
        read_log(write(tmp_path, text), ["u"])


def test_line_numbers_with_comments_inside(tmp_path):
    # one kind of comment, at line starts (pandas drops them): the bad cell is on line 8
    text = "t,u\n" + rows(3, "{i},1") + "# marker\n\n" + "3,1\n" + "4,bad\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"line 8, column 'u': 'bad' is not a number"):
        read_log(write(tmp_path, text), ["u"])
    # a '%' inside a cell is not a comment: the cell is reported
    text = "t,u\n" + rows(3, "{i},1") + "% marker\n3,50%\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"line 6, column 'u': '50%' is not a number"):
        read_log(write(tmp_path, text), ["u"])
    # a line of tabs is an empty row (pandas keeps it) and the lines still count right
    text = "t\tu\n" + rows(3, "{i}\t1") + "\t\n3\t1\n4\tbad\n" + rows(8, "1{i}\t1")
    with pytest.raises(DataError, match=r"line 7, column 'u': 'bad'"):
        read_log(write(tmp_path, text), ["u"])


def test_bom_utf16_latin1_quotes_units_row(tmp_path):
    body = rows(12, "{i},1,2")
    log = read_log(write(tmp_path, "\ufefft,u,p\n" + body, "bom.csv"), ["u", "p"])
    assert log.columns["t"] == "t"
    log = read_log(write(tmp_path, "t\tu\tp\n" + body.replace(",", "\t"), "w.txt", "utf-16"), ["p"])
    assert_allclose(log["p"], 2e6)
    text = "t,u,temperature [°C]\n" + body
    log = read_log(
        write(tmp_path, text, "l1.csv", "latin-1"),
        ["p"],
        columns={"p": "temperature [°C]"},
        units={"p": "raw"},
    )
    assert_allclose(log["p"], 2.0)
    log = read_log(write(tmp_path, '"t","u","p"\n' + body, "q.csv"), ["u", "p"])
    assert log.columns == {"t": "t", "u": "u", "p": "p"}
    # a row of units under the header
    log = read_log(write(tmp_path, "t;u;p\nms;V;bar\n" + body.replace(",", ";"), "u.csv"), ["p"])
    assert_allclose([log.t[1], log["p"][0]], [1e-3, 2e5])
    assert log.columns["p"] == "p [bar]"


def test_text_above_the_header_and_late_decimal_commas(tmp_path):
    text = "Date: 2024-05-01\nOperator: me, you\nRig;3\n\nt;u;p\ns;V;bar\n" + rows(12, "{i};1;2")
    text += "12;1,5;2\n"  # the first decimal comma after the sniffed lines
    with pytest.warns(EpidWarning, match=r"skipped 3 line\(s\) of text above the header on line 5"):
        log = read_log(write(tmp_path, text), ["u", "p"])
    assert log.columns == {"t": "t [s]", "u": "u [V]", "p": "p [bar]"}
    assert_allclose([log["u"][-1], log["p"][0]], [1.5, 2e5])


def test_trailing_separator_and_cr_only(tmp_path):
    log = read_log(write(tmp_path, "t,u,p,\n" + rows(12, "{i},1,2,")), ["u", "p"])
    assert len(log) == 12
    log = read_log(
        write(tmp_path, "t,u\r" + rows(12, "{i},1").replace("\n", "\r"), "cr.csv"), ["u"]
    )
    assert len(log) == 12


def test_no_header_by_index(tmp_path):
    path = write(tmp_path, rows(12, "{i},1,2,3"))
    log = read_log(path, ["u", "p"], columns={"t": 0, "u": "1", "p": 3})
    assert log.columns == {"t": "column 0", "u": "column 1", "p": "column 3"}
    assert_allclose(log["p"], 3e6)
    # every missing role at once, with a line to paste (issue 11 point 15)
    with pytest.raises(
        DataError,
        match=r"no header row \(4 columns found\).*roles 't' \(time\), 'u' .*--col t=N --col u=N",
    ):
        read_log(path, ["u"])
    with pytest.raises(DataError, match=r"no header row \(4 columns found\).*role 'u'"):
        read_log(path, ["u"], columns={"t": 0})
    with pytest.raises(DataError, match=r"no column named 'volt'.*no header row \(4 columns"):
        read_log(path, ["u"], columns={"t": 0, "u": "volt"})
    # the arrays belong to the Log: writable
    log["p"][0] = 1.0
    log.t[0] = -1.0


def test_names_case_insensitive_aliases_and_simulator_header(tmp_path):
    text = "T [S],U_A [V],u_b [V],up_A [V],upB [V],X [M]\n" + rows(12, "{i},1,2,2.0,1.5,0.1")
    log = read_log(write(tmp_path, text), ["u_A", "u_B", "p_A", "p_B", "x"], transducer=TR)
    # Eq. 9: 0.248 * 2.0 - 0.273 = 0.223 MPa; 0.248 * 1.5 - 0.273 = 0.099 MPa
    assert_allclose(log["p_A"], 0.223e6, rtol=1e-12)
    assert_allclose(log["p_B"], 0.099e6, rtol=1e-12)
    assert log.units["p_A"] == "Pa" and log.units["x"] == "m"
    # the same file read as a one-valve step: u and p fall back on valve A
    log = read_log(write(tmp_path, text), ["u", "p"], transducer=TR)
    assert log.columns == {"t": "T [S]", "u": "U_A [V]", "p": "up_A [V]"}


def test_shipped_simulator_logs():
    for name in ("step", "sweep", "ramp", "ramp_loaded", "friction"):
        path = DATA / f"{name}.csv"
        if not path.exists():  # written by another developer; the header is what matters
            continue
        log = read_log(path, ["u_A", "u_B", "p_A", "p_B", "x"], ["F"], transducer=TR)
        assert log.units["p_A"] == "Pa" and np.all(np.diff(log.t) > 0)
    path = DATA / "calibration.csv"
    if path.exists():
        log = read_log(path, ["u_p", "p_ref"], optional=["t"])
        assert log.units == {"t": "raw", "u_p": "V", "p_ref": "Pa"}


# ------------------------------------------------------------------------------ units


def test_unit_conversions(tmp_path):
    body = rows(12, "{i},2.0,2.0,2.0,2.0")
    path = write(tmp_path, "t,p,u_p,x,F\n" + body)
    log = read_log(
        path, ["p", "u_p", "x", "F"], units={"p": "bar", "x": "mm", "F": "kN", "t": "ms"}
    )
    assert_allclose(log.t[1], 1e-3)
    assert_allclose([log["p"][0], log["x"][0], log["F"][0]], [2e5, 2e-3, 2e3])
    assert log["u_p"][0] == 2.0 and log.units["u_p"] == "V"  # a voltage stays a voltage
    log = read_log(path, ["p"], units={"p": "psi"})
    assert_allclose(log["p"], 2 * 6894.757293168)
    log = read_log(path, ["p"], units={"p": "raw"})
    assert_allclose(log["p"], 2.0) and log.units["p"] == "raw"


def test_transducer_and_potentiometer_voltages(tmp_path):
    path = write(tmp_path, "t [s],u_p [V],x [V]\n" + rows(12, "{i},2.0,5.0"))
    # u_p is a voltage name: read as the pressure p it is converted by Eq. 9
    # logs builds no defaults: the caller gives the transducer line and K_m
    with pytest.raises(DataError, match="transducer line"):
        read_log(path, ["p"])
    with pytest.raises(DataError, match="K_m"):
        read_log(path, ["x"])
    log = read_log(path, ["p", "x"], transducer=TR, K_m=Plant().K_m)
    assert_allclose(log["p"], 0.223e6, rtol=1e-12)  # 0.248 * 2.0 - 0.273 = 0.223 MPa
    assert_allclose(log["x"], 0.25)  # 5 V / 20 V/m (Table 1's K_m)
    log = read_log(path, ["p", "x"], transducer=Transducer(gain=1e5, offset=-1e4), K_m=50.0)
    assert_allclose([log["p"][0], log["x"][0]], [1.9e5, 0.1])  # 1e5*2 - 1e4 Pa; 5/50 m
    log = read_log(path, ["u_p"])
    assert log["u_p"][0] == 2.0


def test_tclab_heater_log():
    log = read_log(
        REALDATA / "tclab_heater_steps.csv",
        ["u", "p"],
        columns={"u": "voltage", "p": "temperature"},
        units={"p": "raw"},
    )
    assert len(log) == 851 and log.units["p"] == "raw"
    assert_allclose(log.t[[0, -1]], [0.0, 850.0])  # 1 s sampling (README)
    assert set(np.unique(log["u"])) == {0.0, 50.0, 100.0, 255.0}  # the PWM steps (README)
    assert 70 < log["p"].min() < log["p"].max() < 200  # degF


def test_delft_piston_log():
    path = REALDATA / "delft_piston_friction_4bar.tsv"
    log = read_log(
        path,
        ["x", "p", "F"],
        columns={"t": 0, "x": 4, "p": 5, "F": 6},
        units={"t": "ms", "x": "mm", "p": "bar"},
    )
    assert len(log) == 4183 and log.columns["x"] == "column 4"
    assert_allclose(log.t[:3], [0.0, 0.279, 0.289])  # first lines: 0, 279, 289 ms
    assert_allclose(log["p"][0], 4.018e5)  # 4.018 bar on line 1
    assert_allclose(log["x"][1], 1.71e-3)  # 1.710 mm on line 2
    assert 3e5 < np.median(log["p"]) < 5e5  # "about 4 bar" (README)
    table = read_table(path)
    assert list(table.columns) == [str(k) for k in range(7)]
    assert table.attrs["sep"] == "\t" and not table.attrs["has_header"]


def test_read_table(tmp_path):
    table = read_table(write(tmp_path, "a;b [V];b [V]\n" + rows(3, "{i};1,5;")))
    assert list(table.columns) == ["a", "b [V]", "b [V].1"]
    assert all(table[c].dtype == np.float64 for c in table.columns)
    assert_allclose(table["b [V]"], 1.5)
    assert np.isnan(table["b [V].1"]).all()
    assert table.attrs["decimal"] == ","


# ------------------------------------------------------------------------------ errors


def test_file_errors(tmp_path):
    with pytest.raises(DataError, match="nope.csv: file not found"):
        read_log(tmp_path / "nope.csv", ["u"])
    with pytest.raises(DataError, match="folder"):
        read_log(tmp_path, ["u"])
    for text, what in [
        ("", "empty"),
        ("\n  \n", "empty"),
        ("# only a comment\n\n", "only comments"),
        ("t,u,p\n", "no data rows"),
        ("t,u\n# nothing\n", "no data rows"),
    ]:
        with pytest.raises(DataError, match=what):
            read_log(write(tmp_path, text), ["u"])
    with pytest.raises(DataError, match="binary"):
        (tmp_path / "b.csv").write_bytes(b"\x00\x01\x02t,u\n")
        read_log(tmp_path / "b.csv", ["u"])


def test_missing_column_lists_found_and_option(tmp_path):
    path = write(tmp_path, "t [s],u_A [V],up_A [V]\n" + rows(12, "{i},1,2"))
    with pytest.raises(DataError) as exc:
        read_log(path, ["u_A", "x"])
    msg = str(exc.value)
    assert "no column for role 'x'" in msg and "columns found: t [s], u_A [V], up_A [V]" in msg
    assert "--col x=NAME" in msg and str(path) in msg
    with pytest.raises(DataError, match=r"no column for role 't'.*--time-col"):
        read_log(write(tmp_path, "a,u\n" + rows(12, "{i},1"), "b.csv"), ["u"])
    with pytest.raises(DataError, match="no column named 'volts' for role 'u'"):
        read_log(path, ["u"], columns={"u": "volts"})
    with pytest.raises(DataError, match=r"'u_A' for role 'u' matches several columns"):
        read_log(
            write(tmp_path, "t,u_A [V],u_A (mV)\n" + rows(12, "{i},1,2"), "c.csv"),
            ["u"],
            columns={"u": "u_A"},
        )
    with pytest.raises(DataError, match=r"column index 7 for role 'u' is out of range.*3 columns"):
        read_log(path, ["u"], columns={"u": 7})
    # optional roles may be absent
    log = read_log(path, ["u_A"], optional=["x", "F"])
    assert "x" not in log and "u_A" in log and "t" in log
    with pytest.raises(DataError, match="no 'x' column"):
        log["x"]


def test_non_numeric_cell_names_line_and_column(tmp_path):
    text = "t,u,p\n" + rows(5, "{i},1,2") + "5,1,2.3.4\n" + rows(6, "1{i},1,2")
    with pytest.raises(DataError, match=r"line 7, column 'p': '2.3.4' is not a number"):
        read_log(write(tmp_path, text), ["u", "p"])
    # an unused column may hold text
    log = read_log(write(tmp_path, text), ["u"])
    assert len(log) == 12
    with pytest.raises(DataError, match=r"line 7, column 'p'"):
        read_table(write(tmp_path, text))
    text = rows(5, "{i},1") + "5,x\n" + rows(6, "1{i},1")
    with pytest.raises(DataError, match=r"line 6, column 1: 'x' is not a number"):
        read_log(write(tmp_path, text), ["u"], columns={"t": 0, "u": 1})
    with pytest.raises(DataError, match=r"line 3, column 'u': the value is infinite"):
        read_log(write(tmp_path, "t,u\n0,1\n1,inf\n" + rows(10, "1{i},1")), ["u"])


def test_time_not_increasing(tmp_path):
    text = "t,u\n" + rows(4, "{i},1") + "3,1\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"time repeats on line 6 .*as on line 5"):
        read_log(write(tmp_path, text), ["u"])
    text = "t,u\n" + rows(4, "{i},1") + "2.5,1\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"time goes back on line 6 .*2.5 after 3 on line 5"):
        read_log(write(tmp_path, text), ["u"])


def test_uneven_sampling_and_gaps_are_fine(tmp_path):
    t = np.cumsum(np.r_[0.0, np.full(10, 0.01), 2.5, np.full(10, 0.013)])
    text = "t,u\n" + "".join(f"{x:.4f},1\n" for x in t)
    log = read_log(write(tmp_path, text), ["u"])
    assert_allclose(log.t, np.round(t, 4))


def test_missing_values(tmp_path):
    # isolated gaps inside: interpolated in time with a warning naming the lines
    text = "t,u,p\n0,0,1\n1,1,1\n2,,1\n4,4,\n5,5,1\n" + rows(8, "1{i},1,1")
    with pytest.warns(EpidWarning, match=r"filled 2 missing value.*'u' line 4.*'p' line 5"):
        log = read_log(write(tmp_path, text), ["u", "p"])
    assert_allclose(log["u"][:5], [0, 1, 2, 4, 5])  # u(t=2) interpolated between t=1 and t=4
    # a truncated last row (the logger stopped mid-line) is an error naming the line (issue
    # 23: it used to be cut with a warning); a last row with an empty cell is cut, warned
    text = "t,u,p\n" + rows(12, "{i},1,2") + "12,1"
    with pytest.raises(DataError, match=r"line 14 \(the last\) has 2 of .* looks truncated"):
        read_log(write(tmp_path, text), ["u", "p"])
    text = "t,u,p\n" + rows(12, "{i},1,2") + "12,1,\n"
    with pytest.warns(EpidWarning, match=r"ignored 1 incomplete row.*line 14"):
        log = read_log(write(tmp_path, text), ["u", "p"])
    assert len(log) == 12
    # more than 3 in a row is an error naming the lines
    text = "t,u,p\n" + rows(5, "{i},1,2") + rows(4, "5{i},NaN,2") + rows(5, "6{i},1,2")
    with pytest.raises(DataError, match=r"column 'u' .*4 missing or NaN values .*lines 7-10"):
        read_log(write(tmp_path, text), ["u", "p"])
    # 3 in a row are still filled
    text = "t,u,p\n" + rows(5, "{i},1,2") + rows(3, "5{i},,2") + rows(5, "6{i},1,2")
    with pytest.warns(EpidWarning, match="filled 3"):
        read_log(write(tmp_path, text), ["u", "p"])


def test_too_few_rows_and_long_rows(tmp_path):
    with pytest.raises(DataError, match=r"only 3 samples; at least 10"):
        read_log(write(tmp_path, "t,u\n" + rows(3, "{i},1")), ["u"])
    assert len(read_log(write(tmp_path, "t,u\n" + rows(3, "{i},1")), ["u"], min_rows=3)) == 3
    text = "t,u\n" + rows(4, "{i},1") + "4,1,7\n" + rows(8, "1{i},1")
    with pytest.raises(DataError, match=r"line 6 has 3 fields where the table has 2"):
        read_log(write(tmp_path, text), ["u"])


def test_unknown_units(tmp_path):
    path = write(tmp_path, "t,u,p [furlong]\n" + rows(12, "{i},1,2"))
    with pytest.raises(
        DataError, match=r"unknown unit 'mph' for role 'u'.*known units: V, mV, raw"
    ):
        read_log(path, ["u"], units={"u": "mph"})
    with pytest.raises(DataError, match=r"'p \[furlong\]' .*unit 'furlong'.*known units: V, Pa"):
        read_log(path, ["p"])
    assert read_log(path, ["p"], units={"p": "raw"}).units["p"] == "raw"
    with pytest.raises(DataError, match="unknown role 'q'"):
        read_log(path, ["q"])


# ----------------------------------------------------------------------- property tests


def _read_all_ways(path: Path) -> None:
    """Every reader on ``path`` either returns a valid result or raises DataError."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", EpidWarning)
        try:
            table = read_table(path)
            assert all(table[c].dtype == np.float64 for c in table.columns)
        except DataError as exc:
            assert "\n" not in str(exc).strip()
        for roles, kw in [
            (["u", "p"], {}),
            (["u"], {"columns": {"t": 0, "u": 1}}),
            (["p"], {"columns": {"t": "0", "p": "2"}, "units": {"p": "raw"}, "min_rows": 1}),
            (["x"], {"optional": ["t", "F"], "min_rows": 2}),
        ]:
            try:
                log = read_log(path, roles, **kw)
            except DataError as exc:
                assert "\n" not in str(exc).strip()
                continue
            assert isinstance(log, Log) and len(log) >= 1
            assert log.t.dtype == np.float64 and np.all(np.diff(log.t) > 0)
            for role in log.data:
                assert log[role].shape == log.t.shape and np.isfinite(log[role]).all()


_CELLS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-(10**30), 10**30).map(str),
    st.sampled_from(["", " ", "nan", "NA", "abc", "1,5", "-", '"', '"1"', "#", "%", "1e400"]),
    st.sampled_from(["True", "t", "u", "p [bar]", "[V]", "x_mm", "\t", ";", ","]),
    st.text(max_size=6),
)
_HEADERS = st.lists(
    st.sampled_from(["t", "time [ms]", "u", "u_A [V]", "p", "p [bar]", "up_A [V]", "x_mm", "F"]),
    min_size=1,
    max_size=6,
)


@st.composite
def malformed_csv(draw) -> bytes:
    """Mostly-numeric tables with random separators, cells, truncated rows and comments."""
    sep = draw(st.sampled_from([",", ";", "\t", " ", "  ", "|"]))
    ncol = draw(st.integers(1, 5))
    lines = []
    if draw(st.booleans()):
        lines.append(sep.join(draw(_HEADERS)))
    for i in range(draw(st.integers(0, 25))):
        kind = draw(st.integers(0, 12))
        if kind == 0:
            lines.append(draw(st.sampled_from(["", "# note", "% note", "   "])))
            continue
        step = draw(st.sampled_from([1, 1, 1, 0.5, 0, -1]))
        cells = [str(i * step)]
        for _ in range(ncol - 1):
            cells.append(draw(_CELLS) if kind == 1 else repr(draw(st.floats(-1e3, 1e3))))
        if kind == 2:
            cells = cells[: draw(st.integers(0, len(cells)))]
        if kind == 3:
            cells.append("9")
        lines.append(sep.join(cells))
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    text = newline.join(lines) + draw(st.sampled_from(["", newline]))
    enc = draw(st.sampled_from(["utf-8", "utf-8-sig", "latin-1", "utf-16"]))
    return text.encode(enc, errors="replace")


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=400))
def test_property_random_bytes(tmp_path, data):
    path = tmp_path / "random.csv"
    path.write_bytes(data)
    _read_all_ways(path)


@settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=malformed_csv())
def test_property_malformed_csv(tmp_path, data):
    path = tmp_path / "malformed.csv"
    path.write_bytes(data)
    _read_all_ways(path)


@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.text(alphabet='0123456789.,;\t -+eE#%\n\r"tupx[]', max_size=300))
def test_property_random_text(tmp_path, data):
    path = tmp_path / "text.csv"
    path.write_text(data, encoding="utf-8", newline="")
    _read_all_ways(path)


@st.composite
def valid_log(draw):
    """A well-formed table in a random dialect, and the numbers written into it."""
    n = draw(st.integers(10, 40))
    dt = draw(st.lists(st.integers(1, 1000), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[0], np.cumsum(dt)]) / 1000.0
    u = np.array(draw(st.lists(st.integers(-5000, 5000), min_size=n, max_size=n))) / 1000.0
    p = np.array(draw(st.lists(st.integers(0, 600000), min_size=n, max_size=n))) / 1000.0
    sep = draw(st.sampled_from([",", ";", "\t", " ", "   "]))
    decimal = "," if sep != "," and draw(st.booleans()) else "."
    header = draw(st.booleans())
    time_unit = draw(st.sampled_from(["s", "ms"]))
    p_unit = draw(st.sampled_from(["kPa", "bar", "MPa"]))
    tv = t * (1000.0 if time_unit == "ms" else 1.0)

    def num(x: float) -> str:
        return f"{x:.6g}".replace(".", decimal)

    lines = [
        draw(st.sampled_from(["", "# comment", "% comment"]))
        for _ in range(draw(st.integers(0, 2)))
    ]
    if header:
        lines.append(sep.join([f"t [{time_unit}]", "u [V]", f"p [{p_unit}]"]))
    for i in range(n):
        lines.append(sep.join([num(tv[i]), num(u[i]), num(p[i])]))
    newline = draw(st.sampled_from(["\n", "\r\n"]))
    text = newline.join(lines) + newline
    factor = {"kPa": 1e3, "bar": 1e5, "MPa": 1e6}[p_unit]
    return text, header, time_unit, p_unit, t, u, p * factor


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(case=valid_log(), bom=st.booleans())
def test_property_round_trip_any_dialect(tmp_path, case, bom):
    text, header, time_unit, p_unit, t, u, p_si = case
    path = tmp_path / "valid.csv"
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode("utf-8"))
    if header:
        log = read_log(path, ["u", "p"])
    else:
        log = read_log(
            path,
            ["u", "p"],
            columns={"t": 0, "u": 1, "p": 2},
            units={"t": time_unit, "p": p_unit},
        )
    # the values written with 6 significant digits come back to that precision
    assert_allclose(log.t, t, rtol=1e-5, atol=1e-9)
    assert_allclose(log["u"], u, rtol=1e-5, atol=1e-9)
    assert_allclose(log["p"], p_si, rtol=1e-5, atol=1e-6)
    assert log.units == {"t": "s", "u": "V", "p": "Pa"}


# ------------------------------------------------------------------------------- logopts


def test_column_map():
    opts = column_map(
        time_col="0",
        input_col="voltage",
        output_col="temperature",
        time_unit="ms",
        output_unit="raw",
        col=["x=4", "F = 6"],
        unit=["x=mm"],
    )
    assert opts == {
        "columns": {"t": 0, "u": "voltage", "p": "temperature", "x": 4, "F": 6},
        "units": {"t": "ms", "p": "raw", "x": "mm"},
    }
    assert column_map(time_col=None, output_col=None) == {"columns": {}, "units": {}}
    cal = column_map(output_role="p_ref", pressure_unit="bar", u_p_col="volts")
    assert cal == {"columns": {"u_p": "volts"}, "units": {"p_ref": "bar"}}
    with pytest.raises(UsageError, match=r"--output-unit furlong: unknown unit.*MPa, bar"):
        column_map(output_unit="furlong")
    with pytest.raises(UsageError, match="--time-unit V: unknown unit"):
        column_map(time_unit="V")
    with pytest.raises(UsageError, match="expects ROLE=VALUE"):
        column_map(col=["x"])
    with pytest.raises(UsageError, match="unknown role 'zz'"):
        column_map(unit=["zz=V"])
    assert set(ROLES) >= {"t", "u", "u_A", "u_B", "p", "p_A", "p_B", "u_p", "p_ref", "x", "F"}


def test_logopts_with_typer(tmp_path):
    import typer
    from typer.testing import CliRunner

    app = typer.Typer()
    seen = {}

    @app.command()
    def main(
        time_col: TimeColOpt = None,
        input_col: InputColOpt = None,
        output_col: OutputColOpt = None,
        time_unit: TimeUnitOpt = None,
        output_unit: OutputUnitOpt = None,
        col: ColOpt = None,
        unit: UnitOpt = None,
    ) -> None:
        seen.update(
            column_map(
                time_col=time_col,
                input_col=input_col,
                output_col=output_col,
                time_unit=time_unit,
                output_unit=output_unit,
                col=col,
                unit=unit,
            )
        )

    args = "--time-col 0 --output-col 5 --time-unit ms --output-unit bar --col x=4 --col F=6"
    result = CliRunner().invoke(app, [*args.split(), "--unit", "x=mm"])
    assert result.exit_code == 0, result.output
    assert seen["columns"] == {"t": 0, "p": 5, "x": 4, "F": 6}
    assert seen["units"] == {"t": "ms", "p": "bar", "x": "mm"}


def test_logopts_is_import_light():
    code = (
        "import sys, epid.cli.logopts; sys.exit(any(m in sys.modules for m in ('numpy', 'pandas')))"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_a_column_empty_in_every_complete_row_is_a_data_error(tmp_path):
    # found by test_hysteresis's property test: t is missing in the one row where u_A and
    # up_A are both present, so nothing is left to interpolate it from (was a numpy
    # ValueError, 'array of sample points is empty'); the last row's cells are written
    # empty (a last row short of fields is a truncated file, test_truncated_logs)
    f = tmp_path / "gap.csv"
    f.write_text("t,u_A,up_A\n0.000,0.000\n,0.000,0.000\n0.000,,\n")
    with pytest.raises(DataError, match=r"column 't' \(role 't'\) has no value"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EpidWarning)
            read_log(f, ["u_A", "p_A"], transducer=Transducer())


def test_a_log_with_no_column_found_for_any_optional_role_is_one_data_error(tmp_path):
    """A headerless file asked only for optional roles (and a time step) has no column to
    read: one DataError naming the file and the roles, not a StopIteration."""
    from epid.errors import DataError
    from epid.logs import read_log

    f = tmp_path / "nohead.csv"
    f.write_text("1,2\n3,4\n5,6\n")
    with pytest.raises(DataError, match=r"nohead\.csv: no column read \(optional roles: 'p'\)"):
        read_log(f, roles=(), optional=("p",), sample_time=0.01)
