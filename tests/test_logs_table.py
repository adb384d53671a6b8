"""epid.logs.table: the plain numeric route (numpy.loadtxt, no pandas; for a big file pandas'
C parser straight into float64) and the general route (pandas' C parser) read the same file
into the same table, bit for bit, with the same warnings and the same error messages (the
oracle: the general route, forced by turning the plain route off).

Decimal numbers of up to 17 significant digits are rounded correctly by both parsers; a
file of such numbers is what a logger writes (``%.7g``, ``%.17g``, ``%e``, integers).
One difference, of no numerical consequence: a cell ``-0`` is -0.0 by numpy, 0.0 by
pandas (an integer zero has no sign).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import epid.logs.table as tb
from epid.errors import DataError
from epid.logs import read_log, read_table
from epid.params import Transducer
from tests.realdata import REALDATA

TR = Transducer()


def _read(path: Path, plain: bool, monkeypatch, how: str = "table", big: bool = False):
    """What the file reads to: ("ok", names, arrays) or ("error", message), and the
    warnings; ``plain=False`` turns the plain route off, ``big=True`` makes every file
    big (pandas' plain route first). ``route``: which one read it."""
    used = []
    real = tb._loadtxt

    def spy(*a, **k):
        arr = real(*a, **k) if plain else None
        used.append(arr is not None)
        return arr

    with monkeypatch.context() as m:
        m.setattr(tb, "_loadtxt", spy)
        m.setattr(tb, "BIG_BYTES", 0 if big else 1 << 60)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                if how == "table":
                    df = read_table(path)
                    out = ("ok", list(df.columns), [df[c].to_numpy() for c in df.columns])
                else:
                    log = read_log(path, ["u", "p"], transducer=TR)
                    out = ("ok", log.columns, [log.t, log["u"], log["p"]])
            except DataError as exc:
                out = ("error", str(exc))
    return out, [str(w.message) for w in caught], any(used)


def _same(path: Path, monkeypatch, how: str = "table", big: bool = False) -> tuple[bool, list[str]]:
    """Assert both routes agree (``big``: the plain route as for a big file, and agreeing
    with numpy.loadtxt's too); return whether the plain route read the file, and the
    warnings."""
    (a, wa, plain), (b, wb, _) = (
        _read(path, True, monkeypatch, how, big),
        _read(path, False, monkeypatch, how),
    )
    if big:
        _agree(a, _read(path, True, monkeypatch, how)[0])
    assert wa == wb
    _agree(a, b)
    return plain, wa


def _agree(a, b, signed_zeros: bool = False) -> None:
    assert a[0] == b[0], (a, b)
    if a[0] == "error":
        assert a[1] == b[1]
    else:
        assert a[1] == b[1]
        for x, y in zip(a[2], b[2], strict=True):
            assert x.dtype == y.dtype == np.float64
            np.testing.assert_array_equal(x, y)  # the same values (NaN where NaN)
            # bit for bit, but for the sign of a zero: pandas reads a cell "-0" as the
            # integer 0, numpy as -0.0 (equal numbers; -0.0 only when written so)
            zero = x == 0
            assert np.array_equal(x[~zero].view(np.int64), y[~zero].view(np.int64))
            if signed_zeros:  # pandas' plain route parses every cell as float64: -0.0
                assert np.array_equal(np.signbit(x), np.signbit(y))


ROWS = "\n".join(f"{i * 1e-3:.4f},{1.5 + (i > 50)},{0.5 + 1e-3 * i:.6g}" for i in range(100))
FILES = {
    "comma": "t,u,p\n" + ROWS + "\n",
    "crlf": ("t,u,p\n" + ROWS + "\n").replace("\n", "\r\n"),
    "semicolon": ("t;u;p\n" + ROWS + "\n").replace(",", ";"),
    "tab": ("t\tu\tp\n" + ROWS + "\n").replace(",", "\t"),
    "whitespace": ("t u p\n" + ROWS + "\n").replace(",", "  "),
    "no header": ROWS + "\n",
    "units row": "t,u,p\ns,V,MPa\n" + ROWS + "\n",
    "comments and blank lines": "# rig 3\nt,u,p\n"
    + ROWS.replace("\n0.0500", "\n\n# x\n0.0500")
    + "\n",
    "text above the header": "Date: 2024-01-02\nt,u,p\n" + ROWS + "\n",
    "no final newline": "t,u,p\n" + ROWS,
    "trailing separator": "t,u,p,\n" + ROWS.replace("\n", ",\n") + ",\n",
    "17 digits": "t,u,p\n"
    + "\n".join(f"{i / 7:.17g},{1 + i / 3:.17g},{-i / 11:.17e}" for i in range(100))
    + "\n",
    "signs and exponents": "t,u,p\n"
    + "\n".join(f"{i},{(-1) ** i * 1e-300:+g},{-0.0 if i % 2 else 1e300:g}" for i in range(100))
    + "\n",
    "near the largest float": "t,u,p\n"
    + "".join(f"{i},1.7976931348623157e308,-1e308\n" for i in range(5)),
    "inf in a cell": "t,u,p\n" + ROWS.replace("\n0.0300,1.5,", "\n0.0300,inf,", 1) + "\n",
    "a text cell": "t,u,p\n" + ROWS.replace("\n0.0300,1.5,", "\n0.0300,open,", 1) + "\n",
    "a missing cell": "t,u,p\n" + ROWS.replace("\n0.0300,1.5,", "\n0.0300,,", 1) + "\n",
    "a long line": "t,u,p\n" + ROWS.replace("\n0.0300,1.5,", "\n0.0300,1.5,7,", 1) + "\n",
    "a short line": "t,u,p\n" + ROWS.replace("\n0.0300,1.5,", "\n0.0300,", 1) + "\n",
    "empty": "t,u,p\n",
}
PLAIN = {"comma", "crlf", "semicolon", "tab", "whitespace", "no header", "units row",
         "comments and blank lines", "text above the header", "no final newline",
         "17 digits", "signs and exponents", "near the largest float"}  # fmt: skip


@pytest.mark.parametrize("name", list(FILES))
def test_plain_route_reads_as_the_general_route(tmp_path, monkeypatch, name):
    path = tmp_path / "log.csv"
    path.write_bytes(FILES[name].encode())
    assert name in PLAIN or FILES[name] != FILES["comma"]  # the fault is in the file
    plain, warned = _same(path, monkeypatch)
    assert plain == (name in PLAIN)  # the plain route took these
    # (a sum of values near 1e308 overflowed: numpy's warning leaked)
    assert [w for w in warned if "overflow" in w or "invalid value" in w] == []
    if name in ("comma", "crlf", "units row", "17 digits", "a text cell", "a long line"):
        _same(path, monkeypatch, how="log")  # and so does read_log, its messages too


@pytest.mark.parametrize("name", list(FILES))
def test_the_big_file_route_reads_as_numpy_loadtxt(tmp_path, monkeypatch, name):
    # every file taken for big: pandas' plain route first, then loadtxt if it declines
    path = tmp_path / "log.csv"
    path.write_bytes(FILES[name].encode())
    took = []
    real = tb._read_csv_plain

    def spy(*a, **k):
        arr = real(*a, **k)
        took.append(arr is not None)
        return arr

    monkeypatch.setattr(tb, "_read_csv_plain", spy)
    plain, _ = _same(path, monkeypatch, big=True)
    assert plain == (name in PLAIN)
    # pandas read every plain file named by its path, but for the one with -1e308 +
    # 1.8e308 (the sum that checks finiteness overflows: loadtxt's route decides)
    assert any(took) == (name in PLAIN - {"near the largest float"})
    if name in ("comma", "crlf", "units row", "17 digits", "a text cell", "a long line"):
        _same(path, monkeypatch, how="log", big=True)
    if name in PLAIN:  # pandas parses "-0" as float64 -0.0, as loadtxt does
        _agree(
            _read(path, True, monkeypatch, big=True)[0],
            _read(path, True, monkeypatch)[0],
            signed_zeros=True,
        )


def test_the_big_file_route_is_taken_from_big_bytes_on(tmp_path, monkeypatch):
    rows = "\n".join(
        f"{i * 1e-4:.4f},{1.5 + (i > 20000)},{0.5 + 1e-7 * i:.7g}" for i in range(40000)
    )
    path = tmp_path / "big.csv"
    path.write_text("t,u,u_p\n" + rows + "\n")
    took = []
    monkeypatch.setattr(tb, "_read_csv_plain", lambda *a, **k: took.append(1))
    read_log(path, ["u", "p"], transducer=TR)
    assert took == []  # 1 MB: numpy.loadtxt
    monkeypatch.setattr(tb, "BIG_BYTES", path.stat().st_size)
    read_log(path, ["u", "p"], transducer=TR)
    assert took == [1]


def test_a_large_file_read_from_its_head_reads_as_the_general_route(tmp_path, monkeypatch):
    # beyond the 64 KB head: the path handed to numpy.loadtxt, the rest not scanned
    rows = "\n".join(
        f"{i * 1e-4:.4f},{1.5 + (i > 20000)},{0.5 + 1e-7 * i:.7g}" for i in range(40000)
    )
    path = tmp_path / "big.csv"
    path.write_text("t,u,u_p\n" + rows + "\n")
    assert _same(path, monkeypatch, how="log")[0]
    assert _same(path, monkeypatch, how="log", big=True)[0]
    path.write_text("t,u,u_p\n" + rows.replace("\n3.0000,", "\n3.0000,x", 1) + "\n")
    assert not _same(path, monkeypatch, how="log")[0]  # a text cell: the general route's error
    assert not _same(path, monkeypatch, how="log", big=True)[0]
    # a missing cell, "NA", a short line, a line of blanks, a quoted number far beyond
    # the head: pandas' plain route declines, the message or the fill is loadtxt's route's
    for bad in (",,", ",NA,", ",1.5\n", ',"1.5",'):
        path.write_text("t,u,u_p\n" + rows.replace("\n3.0000,1.5,", f"\n3.0000{bad}", 1) + "\n")
        _same(path, monkeypatch, how="log", big=True)
    path.write_text("t,u,u_p\n" + rows.replace("\n3.0000,", "\n   \n3.0000,", 1) + "\n")
    _same(path, monkeypatch, how="log", big=True)


NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.floats(-1e6, 1e6).map(lambda x: round(x, 3)),
    st.integers(-(10**9), 10**9).map(float),
    st.sampled_from([0.0, -0.0, 1e-320, 5e-324, 1.7976931348623157e308]),
)
FORMATS = ["{!r}", "{:.17g}", "{:.7g}", "{:.6e}", "{:.3f}", "{:g}"]


@st.composite
def numeric_table(draw):
    ncol = draw(st.integers(1, 5))
    nrow = draw(st.integers(1, 30))
    sep = draw(st.sampled_from([",", ";", "\t", " "]))
    fmt = draw(st.sampled_from(FORMATS))
    cells = draw(st.lists(NUMBERS, min_size=ncol * nrow, max_size=ncol * nrow))
    lines = []
    if draw(st.booleans()):
        lines.append(sep.join(f"c{k}" for k in range(ncol)))
    for r in range(nrow):
        lines.append(sep.join(fmt.format(x) for x in cells[r * ncol : (r + 1) * ncol]))
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# note")
    return "\n".join(lines) + draw(st.sampled_from(["", "\n", "\r\n"]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=numeric_table(), big=st.booleans())
def test_random_numeric_tables_read_the_same_by_both_routes(text, big):
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        path = Path(tmp) / "log.csv"
        path.write_text(text, newline="")
        _same(path, mp, big=big)


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "data").glob("*.csv"))
REAL = sorted(p for p in REALDATA.glob("*") if p.suffix in (".csv", ".tsv"))


@pytest.mark.parametrize("path", SHIPPED + REAL, ids=lambda p: p.name)
def test_shipped_and_real_logs_read_the_same_as_big_files(path, monkeypatch):
    # the logs as they are, each taken for big (pandas' plain route) and not
    assert len(SHIPPED) >= 8 and len(REAL) >= 2
    big, warned_big, _ = _read(path, True, monkeypatch, big=True)
    small, warned, _ = _read(path, True, monkeypatch)
    assert big[0] == "ok" and warned_big == warned
    _agree(big, small, signed_zeros=True)


def test_pandas_before_3_1_parses_with_its_round_trip_converter():
    # its default ('high') converter can be an ulp off; 3.1 has one converter, deprecating
    # the argument (a warning there would send every big file to loadtxt)
    assert tb._exact("2.2.2") == tb._exact("3.0.3") == {"float_precision": "round_trip"}
    assert tb._exact("3.1.2") == tb._exact("4.0.0.dev0+12") == {}
    assert tb._exact("unknown") == {"float_precision": "round_trip"}


def test_pandas_is_imported_only_for_a_big_plain_file(tmp_path):
    rows = "".join(
        f"{i * 1e-3:.3f},{1.5 + (i > 5000)},{0.5 + 1e-6 * i:.7g}\n" for i in range(10000)
    )
    path = tmp_path / "log.csv"
    path.write_text("t,u,u_p\n" + rows)
    code = (
        "import sys; import epid.logs.table as tb; from epid.logs import read_log\n"
        "from epid.params import Transducer\n"
        "tb.BIG_BYTES = int(sys.argv[2])\n"
        "read_log(sys.argv[1], ['u', 'p'], transducer=Transducer())\n"
        "print('pandas' in sys.modules)"
    )
    size = path.stat().st_size
    for big, imported in ((size + 1, "False"), (size, "True")):
        r = subprocess.run(
            [sys.executable, "-c", code, str(path), str(big)], capture_output=True, text=True
        )
        assert r.stdout.strip() == imported, r.stderr
