"""read_log on large files sniffed from their first 64 KB (epid.logs.source.Source.head) gives the
results, messages and warnings of the whole-text path (expected values: that path)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import epid.logs as L
from epid.errors import DataError
from epid.logs.source import Source

N = 40000  # ~700 KB: beyond the 64 KB head
BASE = "t,u,u_p\n" + "".join(f"{i * 1e-3:.4f},{1.5 + (i > N // 2)},0.5\n" for i in range(N))
LINES = BASE.split("\n")


def _with(line: int, text: str) -> str:
    out = list(LINES)
    out[line] = text
    return "\n".join(out)


CASES = {
    "plain": BASE.encode(),
    "crlf": BASE.replace("\n", "\r\n").encode(),
    "text above": ("Date: today\nOperator: me\n" + BASE).encode(),
    "comment late": _with(20000, "# a note").encode(),
    "percent in a cell": _with(20000, "20.0000,50%,0.5").encode(),
    "latin-1 comment": _with(20000, "# Temp \xb0C").encode("latin-1"),
    "latin-1 cell": _with(20000, "20.0000,2.5\xb0,0.5").encode("latin-1"),
    "nul": _with(20000, "20.0000,2.5,\x000.5").encode(),
    "time repeats": _with(20000, LINES[19999]).encode(),
    "long line": _with(20000, "20.0000,2.5,0.5,7").encode(),
    "gap": _with(20000, "20.0000,,").encode(),
    "semicolons": BASE.replace(",", ";").replace(".", ",").encode(),
    # after the head, what numpy.loadtxt without comments must refuse (epid.logs.table
    # scans the rest of the file only then)
    "percent comment late": _with(20000, "% a note").encode(),
    "comment at the end": (BASE + "# end of log\n").encode(),
    "note after a cell late": _with(20000, "20.0000,2.5,0.5 # valve warm").encode(),
    "nul padding at the end": BASE.encode() + b"\x00" * 5000,
    "nul line late": _with(20000, "\x00\x00\x00").encode(),
    "blank lines late": _with(20000, "").encode() + b"\n\n",
    "blanks on a line late": _with(20000, "   ").encode(),
    "inf late": _with(20000, "20.0000,inf,0.5").encode(),
    "whitespace, comment late": BASE.replace(",", " ")
    .replace("t u u_p", "t u u_p")
    .replace("\n20.0000 ", "\n# pause\n20.0000 ")
    .encode(),
}


def _read(path, head: bool, monkeypatch):
    with monkeypatch.context() as m:
        if not head:
            m.setattr(Source, "head", lambda self: None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                log = L.read_log(path, ["u", "p"])
                out = ("ok", log.t, log["u"], log["p"], log.columns, log.t.flags.writeable)
            except DataError as exc:
                out = ("error", str(exc))
    return out, [str(w.message) for w in caught]


@pytest.mark.parametrize("name", list(CASES))
def test_head_sniff_matches_whole_text(tmp_path, monkeypatch, name):
    path = tmp_path / "big.csv"
    path.write_bytes(CASES[name])
    (a, wa), (b, wb) = _read(path, True, monkeypatch), _read(path, False, monkeypatch)
    assert wa == wb
    assert a[0] == b[0]
    if a[0] == "error":
        assert a[1] == b[1]
    else:
        for x, y in zip(a[1:4], b[1:4], strict=True):
            np.testing.assert_array_equal(x, y)  # the same parse: bit for bit
        assert a[4:] == b[4:]
        assert a[5]  # the Log's arrays are writable
