"""epid.logs.plain: a plain numeric body parsed straight into numpy reads every number as
Python's ``float`` (and numpy.loadtxt, pandas' round-trip parser) does, bit for bit, and
declines everything else, which the caller's route then reads as before (the oracle: the
general route, forced by turning the plain routes off; tests/test_logs_table.py).

Where the expected doubles come from: ``float`` of each cell's text (correctly rounded,
as is numpy.loadtxt's parser).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import epid.logs.plain as pl
import epid.logs.table as tb
from epid.logs import read_log, read_table
from epid.params import Transducer
from tests.realdata import REALDATA
from tests.test_logs_table import FILES, _agree, _read

TR = Transducer()


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.int64)


def _plain(path: Path, skip: int, sep: str, ncol: int) -> np.ndarray | None:
    return pl.read_plain(path, skip, sep, ncol)


def _expected(rows: list[list[str]]) -> np.ndarray:
    return np.array([[float(x) for x in r] for r in rows], dtype=np.float64).reshape(len(rows), -1)


def _write(tmp: Path, rows: list[list[str]], sep: str, header: bool = True) -> Path:
    path = tmp / "log.csv"
    head = sep.join(f"c{k}" for k in range(len(rows[0]))) + "\n" if header else ""
    path.write_bytes((head + "".join(sep.join(r) + "\n" for r in rows)).encode())
    return path


# -------------------------------------------------------------- numbers, bit for bit
NUMBERS = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64),
    st.floats(-1e6, 1e6).map(lambda x: round(x, 3)),
    st.integers(-(10**18), 10**18).map(float),
    st.sampled_from([0.0, -0.0, 1e-320, 5e-324, 2.2250738585072014e-308, 1e22, 1e23, 9e15]),
)
FORMATS = [
    "{!r}", "{:.17g}", "{:.16g}", "{:.15g}", "{:.9f}", "{:.7g}", "{:.6g}", "{:.6e}",
    "{:.6E}", "{:+.4e}", "{:.3f}", "{:g}", "{:.0f}", "{:.12f}", "{:.20f}",
]  # fmt: skip
#: Cells as some writers leave them: a point without decimals or without an integer
#: part, a plus sign, leading zeros, a three- and a four-digit exponent.
ODD_CELLS = ["5.", ".5", "+1.5", "-.25", "007.50", "1e5", "1E-5", "-0", "+0.0", "1e-0320",
             "12345678901234567890", "0.000000000000000000000000123", "1.5e+022",
             "4.9e-324", "123456789012345.678", "9007199254740993", "1e0022"]  # fmt: skip


@st.composite
def cells(draw):
    ncol = draw(st.integers(1, 6))
    nrow = draw(st.integers(1, 40))
    fmts = [draw(st.sampled_from(FORMATS)) for _ in range(ncol)]  # one format a column
    rows = []
    for _ in range(nrow):
        row = []
        for k in range(ncol):
            if draw(st.integers(0, 9)) == 0:
                row.append(draw(st.sampled_from(ODD_CELLS)))
            else:
                row.append(fmts[k].format(draw(NUMBERS)))
        rows.append(row)
    return rows


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rows=cells(), sep=st.sampled_from([",", ";", "\t", " "]), header=st.booleans())
def test_every_number_reads_as_float_reads_it(rows, sep, header):
    with tempfile.TemporaryDirectory() as tmp:
        path = _write(Path(tmp), rows, sep, header)
        got = _plain(path, int(header), "ws" if sep == " " else sep, len(rows[0]))
        assert got is not None
        want = _expected(rows)
        assert got.shape == want.shape
        assert np.array_equal(_bits(got), _bits(want)), (rows, got, want)  # -0.0 too
        for k in range(got.shape[1]):
            assert got[:, k].flags.c_contiguous  # each column contiguous


def test_blocks_and_threads_cut_at_line_ends_and_keep_the_order(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((20000, 3)) * 10.0 ** rng.integers(-5, 6, (20000, 3))
    rows = [[f"{v:.9g}" for v in r] for r in x]
    path = _write(tmp_path, rows, ",")
    want = _expected(rows)
    started = []

    class Thread(pl.threading.Thread):
        def start(self):
            started.append(1)
            super().start()

    monkeypatch.setattr(pl.threading, "Thread", Thread)
    for block, thread in ((1 << 20, 1 << 30), (4096, 1 << 30), (4096, 100_000), (997, 50_000)):
        monkeypatch.setattr(pl, "BLOCK_BYTES", block)
        monkeypatch.setattr(pl, "THREAD_BYTES", thread)
        monkeypatch.setattr(pl.os, "cpu_count", lambda: 4)
        monkeypatch.setattr(pl.os, "getloadavg", lambda: (0.2, 0.1, 0.1))
        started.clear()
        got = _plain(path, 1, ",", 3)
        assert np.array_equal(_bits(got), _bits(want)), (block, thread)
        assert len(started) == (3 if thread < 1 << 30 else 0)  # 4 runs: 3 threads beside


# ------------------------------------------------------------------- what it declines
DECLINED = {
    "a CR": "1.5,2\r3,4\n",
    "a CR before a separator": "1.5\r,2\r\n3,4\r\n",
    "a CR at the end": "1.5,2\r\n3,4\r",
    "a comment line": "1.5,2\n# x\n3,4\n",
    "a comment after a number": "1.5,2 # x\n3,4\n",
    "a quoted number": '1.5,"2"\n3,4\n',
    "a blank in a field": "1.5, 2\n3,4\n",
    "an empty cell": "1.5,\n3,4\n",
    "a blank line": "1.5,2\n\n3,4\n",
    "a line of blanks": "1.5,2\n   \n3,4\n",
    "nan": "1.5,nan\n3,4\n",
    "inf": "1.5,inf\n3,4\n",
    "a short line": "1.5,2\n3\n",
    "a long line": "1.5,2\n3,4,5\n",
    "a trailing separator": "1.5,2,\n3,4,\n",
    "an exponent without digits": "1.5,2e\n3,4\n",
    "an exponent's sign without digits": "1.5,2e+\n3,4\n",
    "two points": "1.5,2.2.2\n3,4\n",
    "two exponents": "1.5,2e1e1\n3,4\n",
    "two signs": "1.5,--2\n3,4\n",
    "a sign inside": "1.5,2-1\n3,4\n",
    "two signs in the exponent": "1.5,2e+-1\n3,4\n",
    "a point in the exponent": "1.5,2e1.5\n3,4\n",
    "a sign alone": "1.5,-\n3,4\n",
    "a point alone": "1.5,.\n3,4\n",
    "no digit before the exponent": "1.5,e5\n3,4\n",
    "a point before the exponent only": "1.5,.e5\n3,4\n",
    "a decimal comma": "1.5;2,5\n3;4\n",
    "a letter": "1.5,2x\n3,4\n",
    "hexadecimal": "1.5,0x1p3\n3,4\n",
    "a Fortran exponent": "1.5,2d5\n3,4\n",
    "an underscore": "1.5,1_000\n3,4\n",
    "beyond ASCII": "1.5,2\u00a0\n3,4\n",
    "a NUL byte": "1.5,2\x00\n3,4\n",
    "two blanks (whitespace)": "1.5  2\n3  4\n",
    "a leading blank (whitespace)": " 1.5 2\n 3 4\n",
    "blanks and tabs (whitespace)": "1.5 2\t7\n3 4\t8\n",
}


@pytest.mark.parametrize("name", list(DECLINED))
def test_anything_but_plain_numbers_is_declined(tmp_path, name):
    text = DECLINED[name]
    path = tmp_path / "log.csv"
    path.write_bytes(text.encode())
    sep = "ws" if "whitespace" in name else (";" if "comma" in name else ",")
    ncol = 3 if "tabs" in name else 2
    assert _plain(path, 0, sep, ncol) is None


@pytest.mark.parametrize("name", list(DECLINED))
def test_a_declined_file_reads_as_the_general_route(tmp_path, monkeypatch, name):
    # the caller's route reads it (or names its fault) as it would without the plain route
    path = tmp_path / "log.csv"
    path.write_bytes(("a,b\n" + DECLINED[name]).encode())
    monkeypatch.setattr(tb, "PLAIN_BYTES", 0)
    _agree(_read(path, True, monkeypatch)[0], _read(path, False, monkeypatch)[0])


# ----------------------------------------- the route: which files, the same tables
def _route(monkeypatch, route: str) -> None:
    """``plain``: every file named by its path by logs/plain; ``loadtxt``: none;
    ``pandas``: every one by pandas' big-file route."""
    monkeypatch.setattr(tb, "PLAIN_BYTES", 0 if route == "plain" else 1 << 60)
    monkeypatch.setattr(tb, "PANDAS_BYTES", 1 << 60)
    monkeypatch.setattr(tb, "BIG_BYTES", 0 if route == "pandas" else 1 << 60)


TAKEN = {"comma", "crlf", "semicolon", "tab", "no header", "units row", "text above the header",
         "no final newline", "17 digits", "signs and exponents"}  # fmt: skip


@pytest.mark.parametrize("name", list(FILES))
def test_the_plain_route_reads_the_dialects_as_the_general_route(tmp_path, monkeypatch, name):
    path = tmp_path / "log.csv"
    path.write_bytes(FILES[name].encode())
    took = []
    real = tb._read_plain

    def spy(*a):
        arr = real(*a)
        took.append(arr is not None)
        return arr

    monkeypatch.setattr(tb, "_read_plain", spy)
    got = []
    for how in ("table", "log"):
        monkeypatch.setattr(tb, "PLAIN_BYTES", 0)
        plain, warned, _ = _read(path, True, monkeypatch, how)
        general, warned_general, _ = _read(path, False, monkeypatch, how)
        assert warned == warned_general
        _agree(plain, general)
        got.append(plain)
    # the plain route read these (blanks between fields, comments: not;
    # the file near the largest double: read, but declined as its sum overflows)
    assert any(took) == (name in TAKEN)
    if name in TAKEN:  # -0.0 as numpy.loadtxt reads it
        with monkeypatch.context() as m:
            _route(m, "loadtxt")
            _agree(got[0], _read(path, True, m)[0], signed_zeros=True)


def _bench_log(path: Path, n: int) -> None:
    """A step log as bench/bench_fit_step_speed.py writes one: t to its decimals, the
    command and the transducer voltage %.9f, a position %.6e."""
    t = np.arange(n) * 1e-3
    u = np.where(t < n * 5e-4, 1.5, 2.5)
    rng = np.random.default_rng(1)
    up = 1.4 + 0.8 * (t > n * 5e-4) * (1 - np.exp(-(t - n * 5e-4) / 0.15).clip(0, 1))
    up = up + 0.012 * rng.standard_normal(n)
    x = -0.05 + 0.1 * rng.random(n)
    with open(path, "w") as f:
        f.write("t,u,u_p,x\n")
        np.savetxt(f, np.column_stack([t, u, up, x]), fmt=["%.3f", "%.9f", "%.9f", "%.6e"],
                   delimiter=",")  # fmt: skip


def test_the_big_file_and_small_file_routes_read_the_same_arrays(tmp_path, monkeypatch):
    path = tmp_path / "big.csv"
    _bench_log(path, 40000)
    took = []
    real = pl.read_plain
    monkeypatch.setattr(pl, "read_plain", lambda *a: took.append(1) or real(*a))
    logs = {}
    for route in ("loadtxt", "plain", "pandas"):
        with monkeypatch.context() as m:
            _route(m, route)
            logs[route] = read_log(path, ["u", "p"], ["x"], transducer=TR)
    assert took == [1]  # once, by the plain route
    for route in ("plain", "pandas"):
        for a, b in zip(
            (logs[route].t, logs[route]["u"], logs[route]["p"], logs[route]["x"]),
            (logs["loadtxt"].t, logs["loadtxt"]["u"], logs["loadtxt"]["p"], logs["loadtxt"]["x"]),
            strict=True,
        ):
            assert np.array_equal(_bits(a), _bits(b)), route
    # and as read by default: 1.8 MB, the plain route's size
    assert tb.PLAIN_BYTES <= path.stat().st_size < tb.BIG_BYTES
    df = read_table(path)
    assert took == [1, 1]
    assert np.array_equal(_bits(df["u_p"].to_numpy()), _bits(np.loadtxt(path, delimiter=",",
                          skiprows=1)[:, 2]))  # fmt: skip


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "data").glob("*.csv"))
REAL = sorted(p for p in REALDATA.glob("*") if p.suffix in (".csv", ".tsv"))


@pytest.mark.parametrize("path", SHIPPED + REAL, ids=lambda p: p.name)
def test_shipped_and_real_logs_read_the_same_by_the_plain_route(path, monkeypatch):
    with monkeypatch.context() as m:
        _route(m, "plain")
        plain, warned_plain, _ = _read(path, True, m)
    with monkeypatch.context() as m:
        _route(m, "loadtxt")
        loadtxt, warned, _ = _read(path, True, m)
    assert plain[0] == "ok" and warned_plain == warned
    _agree(plain, loadtxt, signed_zeros=True)


def test_threads_only_on_idle_cores(monkeypatch):
    monkeypatch.setattr(pl.os, "cpu_count", lambda: 2)
    for load, idle in ((0.1, 2), (0.6, 1), (1.4, 1), (5.0, 1)):
        monkeypatch.setattr(pl.os, "getloadavg", lambda load=load: (load, 0.0, 0.0))
        assert pl._idle_cores() == idle


def test_cr_lf_line_ends_are_read(tmp_path):
    rows = [["0.001", "1.5", "-2.5e-3"], ["0.002", "2", "+7"]]
    path = tmp_path / "log.csv"
    path.write_bytes(b"t,u,p\r\nunits: s,V,V\r\n" + b"".join(b",".join(x.encode() for x in r)
                     + b"\r\n" for r in rows))  # fmt: skip
    got = _plain(path, 2, ",", 3)
    assert np.array_equal(_bits(got), _bits(_expected(rows)))


def test_a_file_it_declines_goes_to_pandas_from_pandas_bytes_on(tmp_path, monkeypatch):
    # 17 significant digits everywhere: more numbers than float() may take in a block
    rng = np.random.default_rng(5)
    rows = [[repr(float(v)) for v in r] for r in rng.standard_normal((6000, 2)) / 7]
    path = _write(tmp_path, rows, ",")
    calls = []
    for name in ("_read_plain", "_read_csv_plain", "_numpy_loadtxt"):
        real = getattr(tb, name)
        monkeypatch.setattr(tb, name, lambda *a, _r=real, _n=name: calls.append(_n) or _r(*a))
    monkeypatch.setattr(tb, "PLAIN_BYTES", 0)
    for pandas_bytes, route in ((1 << 60, "_numpy_loadtxt"), (0, "_read_csv_plain")):
        monkeypatch.setattr(tb, "PANDAS_BYTES", pandas_bytes)
        calls.clear()
        df = read_table(path)
        assert calls == ["_read_plain", route]  # declined, then the next route read it
        got = np.column_stack([df[c].to_numpy() for c in df.columns])
        assert np.array_equal(_bits(got), _bits(_expected(rows)))


def test_whitespace_with_one_blank_or_one_tab_is_read(tmp_path):
    rows = [["0.001", "1.5", "-2.5e-3"], ["0.002", "2", "+7"]]
    for sep in (" ", "\t"):
        path = _write(tmp_path, rows, sep)
        got = _plain(path, 1, "ws", 3)
        assert np.array_equal(_bits(got), _bits(_expected(rows)))


def test_pandas_is_not_imported_for_a_file_of_the_plain_route(tmp_path):
    path = tmp_path / "log.csv"
    _bench_log(path, 20000)
    assert tb.PLAIN_BYTES <= path.stat().st_size < tb.BIG_BYTES
    code = (
        "import sys; from epid.logs import read_log; from epid.params import Transducer\n"
        "log = read_log(sys.argv[1], ['u', 'p'], transducer=Transducer())\n"
        "print('pandas' in sys.modules, 'epid.logs.plain' in sys.modules, len(log.t))"
    )
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    assert r.stdout.split() == ["False", "True", "20000"], r.stderr
