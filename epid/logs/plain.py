"""A plain numeric body parsed straight into numpy: no pandas, no Python per cell.

The body (the lines below the header) is read as bytes and parsed by whole-array numpy
operations when every byte is a digit, ``.``, ``e``/``E``, ``+``, ``-``, the one-byte
separator or a line end (LF or CR LF), every line has the table's fields, and every
field is a number ``[+-]digits[.digits][(e|E)[+-]digits]`` with a digit before its
exponent (``5.`` and ``.5`` are numbers, as for ``float``). Anything else (a comment, a
quote, a blank, an empty cell, ``nan``, a line of other length, a CR alone, a byte beyond
ASCII): :func:`read_plain` returns None and the caller's route (numpy.loadtxt, pandas)
reads the file, with its checks and its messages.

Each number is read exactly. Its mantissa digits (the point dropped) are an integer M,
converted 8 digits at a time from an 8-byte window by the SWAR steps of simdjson's
``parse_eight_digits_unrolled``; its power of ten is k = decimals - exponent. When
M <= 2**53 and |k| <= 22, M and 10**|k| are exact doubles and the one IEEE division (or
product) M / 10**k is the correctly rounded value of the decimal number (Clinger's fast
path: W. D. Clinger, "How to read floating point numbers accurately", PLDI 1990): the
double numpy.loadtxt, pandas' round-trip parser and Python's ``float`` give, as all three
round correctly. A number outside that range (more than 16 significant digits, a power
beyond 22, a subnormal) is read by ``float`` itself.

The body is cut after line ends into blocks of :data:`BLOCK_BYTES` (their temporaries
stay in the cache), and the blocks into one run per idle core, each in a thread (numpy
releases the GIL in these operations).
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np

__all__ = ["BLOCK_BYTES", "read_plain"]

#: Bytes of the body parsed at once (its temporaries: about 10 bytes per byte of text).
BLOCK_BYTES = 256 << 10
#: The bytes a thread parses at least (below: one thread).
THREAD_BYTES = 4 << 20

_PAD = 1  # a byte after the file: the line end of a last line without one
_P10 = np.array([10.0**k for k in range(23)])  # exact doubles
_MAX_EXACT = 1 << 53
_MAX_ODD = 4096  # numbers read by float() in a block, at most (more: the caller's route)
_ZEROS = np.uint64(0x3030303030303030)  # "00000000"
_M1, _M2 = np.uint64(0x00FF00FF00FF00FF), np.uint64(0x0000FFFF0000FFFF)
_F1, _F2 = np.uint64(1 + (10 << 8)), np.uint64(1 + (100 << 16))
_F3 = np.uint64(1 + (10000 << 32))
_S1, _S8, _S16, _S32 = np.uint64(1), np.uint64(8), np.uint64(16), np.uint64(32)
_LF, _DOT, _PLUS, _MINUS, _E = 10, 46, 43, 45, 101


def read_plain(path: Path, skip: int, sep: str, ncol: int) -> np.ndarray | None:
    """The table of a plain numeric file as a (rows, ncol) float64 array with each column
    contiguous, or None when its body is not one (module docstring).

    Parameters
    ----------
    path : pathlib.Path
        The log file.
    skip : int
        Lines above the first data line (each ended by LF or CR LF).
    sep : str
        The dialect's separator: ``","``, ``";"``, ``"\\t"`` or ``"ws"`` (then one blank or
        one tab between fields, the same throughout).
    ncol : int
        Fields of each line.

    Returns
    -------
    numpy.ndarray | None
        The values, exactly as a correctly rounding parser reads them.
    """
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            data = np.empty(size + _PAD, dtype=np.uint8)
            if f.readinto(memoryview(data)[:size]) != size:
                return None
    except OSError:
        return None
    if size == 0 or ncol < 1:
        return None
    cr = np.flatnonzero(data[:size] == 13)
    if cr.size and (cr[-1] + 1 == size or not (np.take(data, cr + 1) == 10).all()):
        return None  # a CR that is no CR LF ends a line: the caller's route
    start = _line_start(data[:size], skip)
    if start is None or start >= size:
        return None
    if data[size - 1] != 10:  # a last line without a line end
        data[size] = 10
        size += 1
    body = data[start:size]
    if cr.size:
        body = np.compress(body != 13, body)  # CR LF: LF
    sepc = _sep_byte(body, sep)
    if sepc is None:
        return None
    threads = max(1, min(_idle_cores(), 4, body.size // THREAD_BYTES))
    cuts = _cuts(body, -(-body.size // threads))
    parts: list[list[np.ndarray] | None] = [None] * (len(cuts) - 1)

    def run(k: int) -> None:
        parts[k] = _blocks(body[cuts[k] : cuts[k + 1]], sepc, ncol)

    if len(parts) > 1:
        pool = [threading.Thread(target=run, args=(k,)) for k in range(1, len(parts))]
        for th in pool:
            th.start()
        run(0)
        for th in pool:
            th.join()
    else:
        run(0)
    if any(p is None for p in parts):
        return None
    blocks = [b for p in parts for b in p]  # type: ignore[union-attr]
    nrows = sum(b.shape[0] for b in blocks)
    out = np.empty((ncol, nrows))
    r = 0
    for b in blocks:
        out[:, r : r + b.shape[0]] = b.T
        r += b.shape[0]
    return out.T


def _idle_cores() -> int:
    """The cores not busy (by the load average): on a loaded machine a second thread
    only costs (1e6 rows at load 5 on 2 cores: 7 % more CPU, no less wall time)."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return 1
    return max(1, int(cores - load + 0.5))


def _line_start(data: np.ndarray, skip: int) -> int | None:
    """The offset after the ``skip``-th LF."""
    if skip == 0:
        return 0
    pos, seen = 0, 0
    while pos < data.size:
        nl = np.flatnonzero(data[pos : pos + (1 << 16)] == 10)
        if seen + nl.size >= skip:
            return pos + int(nl[skip - seen - 1]) + 1
        seen += nl.size
        pos += 1 << 16
    return None


def _sep_byte(body: np.ndarray, sep: str) -> int | None:
    """The separator's byte; for whitespace, the one blank or tab of the first line."""
    if sep != "ws":
        return ord(sep) if len(sep) == 1 else None
    nl = np.flatnonzero(body[: 1 << 16] == 10)
    line = body[: nl[0]] if nl.size else body
    blank, tab = bool((line == 32).any()), bool((line == 9).any())
    if blank and tab:
        return None
    return 9 if tab else 32


def _blocks(part: np.ndarray, sepc: int, ncol: int) -> list[np.ndarray] | None:
    """The values of ``part``'s lines, block by block, or None."""
    out = []
    cuts = _cuts(part, BLOCK_BYTES)
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        v = _block(part[a:b], sepc, ncol)
        if v is None:
            return None
        out.append(v)
    return out


def _cuts(body: np.ndarray, block: int) -> list[int]:
    """Offsets cutting the body after a line end, about ``block`` bytes apart."""
    cuts = [0]
    n = body.size
    while n - cuts[-1] > block:
        pos = cuts[-1] + block
        nl = np.flatnonzero(body[pos : pos + 65536] == 10)
        if nl.size == 0:
            break  # a line of 64 KB: one block
        cuts.append(pos + int(nl[0]) + 1)
    cuts.append(n)
    return cuts


def _swar(x: np.ndarray) -> np.ndarray:
    """The integer of the 8 ASCII digits less "0" in each uint64, the first in its lowest
    byte (zero bytes are leading zeros): simdjson's parse_eight_digits_unrolled."""
    x = ((x * _F1) >> _S8) & _M1
    x = ((x * _F2) >> _S16) & _M2
    return (x * _F3) >> _S32


def _run(windows: np.ndarray, end: np.ndarray, n: np.ndarray, wide: bool) -> np.ndarray:
    """The integer of the ``n`` (1-16) digits that end before byte ``end`` (``wide``:
    some ``n`` exceeds 8)."""
    lo_n = np.minimum(n, 8)
    x = np.take(windows, end - 8)
    sh = ((8 - lo_n) << 3).astype(np.uint64)  # the bytes before the digits: cleared
    x = _swar(((x >> sh) << sh) - ((_ZEROS >> sh) << sh))
    if wide:
        y = np.take(windows, end - 16)
        sh = ((8 - n + lo_n) << 3).astype(np.uint64)  # up to 64: in two shifts
        sa = sh >> _S1
        sb = sh - sa
        y = ((y >> sa) >> sb) << sb << sa
        x += _swar(y - (((_ZEROS >> sa) >> sb) << sb << sa)) * np.uint64(10**8)
    return x


class _Fields:
    """The fields of a block: its bytes that are no digit (``where``, ``c``), which of
    them end a field or are points, and each field's start and end."""

    __slots__ = ("c", "where", "is_end", "is_dot", "rest", "rare", "starts", "ends")

    def __init__(self, seg: np.ndarray, sepc: int):
        self.where = np.flatnonzero((seg - np.uint8(48)) >= 10)
        self.c = np.take(seg, self.where)
        self.is_end = (self.c == sepc) | (self.c == _LF)
        self.is_dot = self.c == _DOT
        self.rest = ~(self.is_end | self.is_dot)
        self.rare = bool(self.rest.any())  # exponents, signs (or a byte of no number)
        self.ends = np.compress(self.is_end, self.where)  # (np.compress: 4x a[mask])
        self.starts = np.empty_like(self.ends)

    def valid(self, ncol: int) -> bool:
        """Only bytes of numbers, ``ncol`` fields a line, none empty."""
        if self.rare:
            r = np.compress(self.rest, self.c)
            if not (((r | 32) == _E) | (r == _PLUS) | (r == _MINUS)).all():
                return False
        nf = self.ends.size
        if nf == 0 or nf % ncol:
            return False
        last = (np.compress(self.is_end, self.c) == _LF).reshape(-1, ncol)
        if not last[:, -1].all() or (ncol > 1 and last[:, :-1].any()):
            return False
        self.starts[0] = 0
        self.starts[1:] = self.ends[:-1] + 1
        return not (self.ends <= self.starts).any()

    def field_of(self) -> np.ndarray:
        """The field of each byte of ``where``."""
        return np.cumsum(self.is_end, dtype=np.int32) - self.is_end


def _once_each(f: np.ndarray) -> bool:
    return f.size < 2 or bool((f[1:] > f[:-1]).all())


class _Number:
    """Where each field's parts are: mantissa ``ms:me``, its digits ``n_m`` and
    decimals ``n_frac``, the points before the mantissa's end ``before``; the exponent's
    digits ``n_exp`` (0: none) and sign, the number's sign."""

    __slots__ = ("ms", "me", "n_m", "n_frac", "before", "n_exp", "e_neg", "neg")

    def __init__(self, f: _Fields, seg: np.ndarray):
        nf = f.ends.size
        dots = np.compress(f.is_dot, f.where)
        fid = None
        self.ms, self.me = f.starts, f.ends
        self.n_exp = self.e_neg = self.neg = None
        if f.rare:
            fid = f.field_of()
            self._exponent(f, fid, seg)
        if dots.size == nf and (dots > f.starts).all() and (dots < self.me).all():
            self.n_frac = self.me - dots - 1  # one point in every field's mantissa
            self.n_m = self.me - self.ms - 1
            self.before = np.arange(1, nf + 1)
            return
        fd = np.compress(f.is_dot, f.field_of() if fid is None else fid)
        if not _once_each(fd):
            raise ValueError("two points in a field")
        has = np.zeros(nf, dtype=bool)
        has[fd] = True
        dot = np.zeros(nf, dtype=np.int64)
        dot[fd] = dots
        if (has & (dot > self.me)).any():
            raise ValueError("a point in the exponent")
        self.n_frac = np.where(has, self.me - dot - 1, 0)
        self.n_m = self.me - self.ms - has
        self.before = np.cumsum(has, dtype=np.int32)

    def _exponent(self, f: _Fields, fid: np.ndarray, seg: np.ndarray) -> None:
        nf = f.ends.size
        is_e = f.rest & ((f.c | 32) == _E)
        is_sign = f.rest & ~is_e
        fe = np.compress(is_e, fid)
        if not _once_each(fe):
            raise ValueError("two exponents in a field")
        epos = np.full(nf, -1, dtype=np.int64)
        epos[fe] = np.compress(is_e, f.where)
        signs, fs = np.compress(is_sign, f.where), np.compress(is_sign, fid)
        lead = signs == np.take(f.starts, fs)
        if not (lead | (signs == np.take(epos, fs) + 1)).all():
            raise ValueError("a sign inside a number")
        self.neg = np.zeros(nf, dtype=bool)
        self.neg[fs[lead]] = np.take(seg, signs[lead]) == _MINUS
        self.ms = f.starts.copy()
        self.ms[fs[lead]] += 1
        has_e = epos >= 0
        self.me = np.where(has_e, epos, f.ends)
        e_sign = np.zeros(nf, dtype=bool)
        self.e_neg = np.zeros(nf, dtype=bool)
        after = fs[~lead]
        e_sign[after] = True
        self.e_neg[after] = np.take(seg, signs[~lead]) == _MINUS
        self.n_exp = np.where(has_e, f.ends - epos - 1 - e_sign, 0)
        if (has_e & (self.n_exp < 1)).any():
            raise ValueError("an exponent without digits")


def _block(seg: np.ndarray, sepc: int, ncol: int) -> np.ndarray | None:
    """The values of the lines of ``seg`` (ending with LF) as (rows, ncol), or None
    (module docstring)."""
    f = _Fields(seg, sepc)
    if not f.valid(ncol):
        return None
    try:
        num = _Number(f, seg)
    except ValueError:
        return None
    if (num.n_m < 1).any():
        return None  # no digit before the exponent
    # the digits without the points, contiguous, with 8 spare bytes either side: a
    # field's offset there is its offset here, plus 8, less the points before it
    comp = np.zeros(8 + seg.size - int(np.count_nonzero(f.is_dot)) + 8, dtype=np.uint8)
    np.compress(seg != _DOT, seg, out=comp[8:-8])
    windows = np.ndarray((comp.size - 7,), dtype="<u8", buffer=comp, strides=(1,))
    shift = 8 - num.before
    odd = num.n_m > 16
    n_m = np.minimum(num.n_m, 16)
    mant = _run(windows, num.me + shift, n_m, bool(n_m.max() > 8))
    k = num.n_frac
    if num.n_exp is not None:
        odd |= num.n_exp > 4
        has_e = num.n_exp > 0
        ev = _run(windows, f.ends + shift, np.clip(num.n_exp, 1, 4), False).astype(np.int64)
        ev = np.where(has_e, ev, 0)
        k = k - np.where(num.e_neg, -ev, ev)
    odd |= (mant > _MAX_EXACT) | (k > 22) | (k < -22)
    m = mant.astype(np.float64)
    if (k < 0).any():
        kk = np.clip(k, -22, 22)
        up = m * np.take(_P10, np.maximum(-kk, 0))
        val = np.where(kk >= 0, m / np.take(_P10, np.maximum(kk, 0)), up)
    else:
        val = m / np.take(_P10, np.minimum(k, 22))
    if num.neg is not None:
        np.negative(val, out=val, where=num.neg)
    if odd.any():
        idx = np.flatnonzero(odd)
        if idx.size > _MAX_ODD:
            return None  # many long numbers: the caller's parser
        for i in idx.tolist():
            val[i] = float(seg[f.starts[i] : f.ends[i]].tobytes())
    return val.reshape(-1, ncol)
