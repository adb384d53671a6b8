"""Reading measurement logs: the only module that knows CSV dialects and column names.

A log is a text table of samples, one row per sample time. :func:`read_log` finds the
columns a command needs by *role* (``t``, ``u``, ``p``, ``p_A``, ``x``, ...), converts them
to SI units and validates them; :func:`read_table` gives the sniffed raw table.

Dialects (sniffed from the first lines):

- separator: tab, semicolon, comma or runs of whitespace;
- decimal comma (``1,25;3,5``) when the separator is not a comma;
- a header row or none (then columns are named ``"0"``, ``"1"``, ... and must be given
  by 0-based index); an optional units row under the header (``s;V;bar``);
- comment lines starting with ``#`` or ``%`` and blank lines are skipped anywhere;
- a UTF-8 byte order mark, UTF-16 with a BOM, and Latin-1 text are accepted.

Column names are matched case-insensitively on their *base name*; a unit may follow in
brackets or parentheses (``t [ms]``, ``p (bar)``), after a slash (``p/bar``) or after an
underscore (``time_ms``, ``p_bar``, ``x_mm``). Roles, their names and units: see
:data:`ROLES` and :data:`UNITS`. A pressure column given in V is a transducer voltage and
becomes Pa through the transducer line ``p = gain * u_p + offset`` (Eq. 9); a position in
V is a potentiometer voltage, ``x = u / K_m``. ``raw`` leaves the numbers as they are.

Validation raises :class:`epid.errors.DataError` with one line that names the file and
the column or the 1-based line of the file. Up to 3 missing values in a row are filled
by linear interpolation (inside the log) or cut (at its ends), with an
:class:`epid.errors.EpidWarning`. Uneven sampling and gaps are not errors.

Speed: the table itself is parsed by pandas' C engine on the sniffed dialect; Python
only looks at the first lines, and at the whole file only to locate an error.
"""

from __future__ import annotations

import codecs
import io
import math
import mmap
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from epid.errors import DataError, EpidWarning

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from epid.params import Transducer

__all__ = ["Log", "read_log", "read_table", "ROLES", "UNITS", "MAX_GAP_FILL"]

#: Missing values in a row (per column) that are still filled; a longer run is an error.
MAX_GAP_FILL = 3

# ------------------------------------------------------------------------------ units

# canonical unit -> (kind, factor to the SI unit of that kind); "V" of a pressure or a
# position is converted by the transducer line / K_m, not by a factor.
_UNIT_FACTORS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "min": ("time", 60.0),
    "h": ("time", 3600.0),
    "V": ("voltage", 1.0),
    "mV": ("voltage", 1e-3),
    "Pa": ("pressure", 1.0),
    "kPa": ("pressure", 1e3),
    "MPa": ("pressure", 1e6),
    "bar": ("pressure", 1e5),
    "mbar": ("pressure", 1e2),
    "psi": ("pressure", 6894.757293168),
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "cm": ("length", 1e-2),
    "um": ("length", 1e-6),
    "N": ("force", 1.0),
    "kN": ("force", 1e3),
    "raw": ("raw", 1.0),
}

# spelling (lower case) -> canonical unit
_UNIT_SPELLINGS: dict[str, str] = {
    **{u.lower(): u for u in _UNIT_FACTORS},
    "sec": "s",
    "secs": "s",
    "second": "s",
    "seconds": "s",
    "msec": "ms",
    "µs": "us",
    "μs": "us",
    "usec": "us",
    "hr": "h",
    "volt": "V",
    "volts": "V",
    "µm": "um",
    "μm": "um",
    "counts": "raw",
    "count": "raw",
}

#: Units each kind of role accepts, in the order they are listed in messages.
UNITS: dict[str, tuple[str, ...]] = {
    "time": ("s", "ms", "us", "min", "h"),
    "voltage": ("V", "mV", "raw"),
    "pressure": ("V", "Pa", "kPa", "MPa", "bar", "mbar", "psi", "raw"),
    "position": ("m", "mm", "cm", "um", "V", "raw"),
    "force": ("N", "kN", "raw"),
}

# kind -> SI unit of the converted values
_SI = {"time": "s", "voltage": "V", "pressure": "Pa", "position": "m", "force": "N"}


@dataclass(frozen=True)
class _Role:
    kind: str
    names: tuple[str, ...]  # base names, lower case, by priority
    default_unit: str
    what: str
    fallback: tuple[str, ...] = ()  # names tried last, when none of ``names`` is there


#: Every role a log column can play: its kind, the names it is found by, its default unit.
#: ``u`` and ``p`` fall back on valve A's columns (``u_A``, ``p_A``/``up_A``) so that a
#: one-valve step logged by the simulator reads without options; ``Log.columns`` says
#: which column was taken.
ROLES: dict[str, _Role] = {
    "t": _Role("time", ("t", "time", "zeit", "timestamp", "time_stamp"), "s", "time"),
    "u": _Role(
        "voltage",
        ("u", "command", "cmd", "input", "voltage", "u_cmd", "u_in"),
        "V",
        "command voltage",
        fallback=("u_a", "ua"),
    ),
    "u_A": _Role("voltage", ("u_a", "ua", "u_cmd_a"), "V", "command voltage of valve A"),
    "u_B": _Role("voltage", ("u_b", "ub", "u_cmd_b"), "V", "command voltage of valve B"),
    "p": _Role(
        "pressure",
        ("p", "pressure", "output", "y", "up", "u_p"),
        "MPa",
        "output pressure",
        fallback=("p_a", "pa", "up_a", "upa", "u_pa", "u_p_a"),
    ),
    "p_A": _Role(
        "pressure", ("p_a", "pa", "up_a", "upa", "u_pa", "u_p_a"), "MPa", "pressure in chamber A"
    ),
    "p_B": _Role(
        "pressure", ("p_b", "pb", "up_b", "upb", "u_pb", "u_p_b"), "MPa", "pressure in chamber B"
    ),
    "u_p": _Role(
        "voltage",
        ("u_p", "up", "transducer", "transducer_voltage", "u_transducer"),
        "V",
        "transducer voltage",
    ),
    "p_ref": _Role(
        "pressure", ("p_ref", "pref", "reference", "p_reference", "p"), "MPa", "reference pressure"
    ),
    "x": _Role("position", ("x", "position", "pos", "s"), "m", "position"),
    "F": _Role("force", ("f", "force", "load", "f_load"), "N", "force"),
}

# base names that mean a voltage: a pressure found under one of these defaults to V
_VOLTAGE_NAMES = frozenset(
    ROLES["u_p"].names + ("up_a", "upa", "u_pa", "u_p_a", "up_b", "upb", "u_pb", "u_p_b", "voltage")
)
_ALL_NAMES = frozenset(n for r in ROLES.values() for n in r.names)

# options that name a role's column, for the hints in messages (see epid.cli.logopts)
_OPTION = {"t": "--time-col", "u": "--input-col", "p": "--output-col"}


def _col_hint(role: str) -> str:
    return _OPTION.get(role, f"--col {role}=NAME")


def _canonical_unit(text: str) -> str | None:
    return _UNIT_SPELLINGS.get(text.strip().lower())


def _known_units(kind: str) -> str:
    return ", ".join(UNITS[kind])


def _norm_name(text: str) -> str:
    return re.sub(r"[\s\-]+", "_", text.strip().strip("\"'").strip()).lower()


_BRACKET = re.compile(r"^(?P<base>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")
_SLASH = re.compile(r"^(?P<base>[^/]+?)\s*/\s*(?P<unit>[^/\s]+)$")


def _split_header(name: str) -> tuple[str, str | None]:
    """Base name (normalised, lower case) and unit text (or None) of a column header."""
    text = name.strip().strip("\"'").strip()
    m = _BRACKET.match(text)
    if m and m.group("base"):
        return _norm_name(m.group("base")), m.group("unit").strip()
    base = _norm_name(text)
    if base in _ALL_NAMES:
        return base, None
    m = _SLASH.match(text)
    if m and _canonical_unit(m.group("unit")):
        return _norm_name(m.group("base")), m.group("unit")
    head, sep, tail = base.rpartition("_")
    if sep and head and _canonical_unit(tail):
        return head, tail
    return base, None


# ------------------------------------------------------------------------------- Log


@dataclass(frozen=True, eq=False)
class Log:
    """A validated log: time and the requested roles, in SI units (or raw).

    Attributes
    ----------
    path : Path
        The file read.
    t : ndarray, s
        Sample times, float64, strictly increasing (not shifted to start at 0).
    data : dict[str, ndarray]
        Role -> values, converted to SI (V, Pa, m, N) or left as they are (``raw``).
    units : dict[str, str]
        Role -> ``"s"``, ``"V"``, ``"Pa"``, ``"m"``, ``"N"`` or ``"raw"`` (``t`` included).
    columns : dict[str, str]
        Role -> the column's header, or ``"column N"`` (0-based) in a file without one.
    """

    path: Path
    t: np.ndarray
    data: dict[str, np.ndarray]
    units: dict[str, str]
    columns: dict[str, str]

    def __getitem__(self, role: str) -> np.ndarray:
        if role == "t":
            return self.t
        try:
            return self.data[role]
        except KeyError:
            have = ", ".join(["t", *self.data]) or "none"
            raise DataError(
                f"{self.path}: the log has no '{role}' column (roles read: {have})"
            ) from None

    def __contains__(self, role: object) -> bool:
        return role == "t" or role in self.data

    def __len__(self) -> int:
        return int(self.t.shape[0])


# ---------------------------------------------------------------------------- sniffing

_NL = re.compile(r"\r\n|\r|\n")
_HEAD_CHARS = 256 * 1024
_SAMPLE_LINES = 50


def _iter_lines(text: str, start: int = 0, stop: int | None = None):
    """(line text, offset of its start, offset after its terminator) from ``start``."""
    end = len(text) if stop is None else stop
    pos = start
    while pos < end:
        m = _NL.search(text, pos, end)
        if m is None:
            yield text[pos:end], pos, end
            return
        yield text[pos : m.start()], pos, m.end()
        pos = m.end()


def _is_skipped(line: str) -> bool:
    s = line.strip()
    return not s or s[0] in "#%"


def _decode(path: Path) -> tuple[str, bytes | None, int]:
    """The file's text; its bytes and the byte offset of the text when it is UTF-8."""
    if not path.exists():
        raise DataError(f"{path}: file not found")
    if path.is_dir():
        raise DataError(f"{path}: is a folder, not a log file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    utf8: bytes | None = None
    skip = 0
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            text = raw.decode("utf-16")
        except UnicodeDecodeError:
            raise DataError(f"{path}: not a text file (bad UTF-16)") from None
    else:
        try:
            skip = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
            text = raw[skip:].decode("utf-8") if skip else raw.decode("utf-8")
            utf8 = raw
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
    if "\x00" in text:
        raise DataError(f"{path}: not a text log (binary data); export the log as CSV text")
    if _NONBLANK.search(text) is None:
        raise DataError(f"{path}: the file is empty")
    return text, utf8, skip


_NONBLANK = re.compile(r"\S")


def _split(line: str, sep: str) -> list[str]:
    if sep == "ws":
        return line.split()
    return line.split(sep)


def _split_header_line(line: str, sep: str) -> list[str]:
    """Header tokens; with whitespace separators ``t [s]`` stays one name."""
    if sep != "ws":
        return [tok.strip().strip("\"'").strip() for tok in line.split(sep)]
    out: list[str] = []
    for tok in line.split():
        if out and tok[0] in "[(":
            out[-1] = f"{out[-1]} {tok}"
        else:
            out.append(tok.strip("\"'"))
    return out


_DEC_COMMA = re.compile(r"^[+-]?(\d+,\d*|,\d+)([eE][+-]?\d+)?$")
_NUMS_IN_SPACE = re.compile(r"\d\s+[-+]?[\d.,]")


def _is_number(tok: str, decimal: str) -> bool:
    t = tok.strip().strip("\"'").strip()
    if decimal == ",":
        t = t.replace(",", ".")
    try:
        float(t)
    except ValueError:
        return False
    return True


def _sniff_sep(lines: list[str]) -> str:
    """The separator of the sampled lines: tab, ';', ',' or 'ws' (runs of whitespace)."""
    data = lines[1:] or lines
    for sep in ("\t", ";", ","):
        counts = sorted(ln.count(sep) for ln in data)
        if counts[len(counts) // 2] < 1:
            continue
        if sep == ",":
            toks = [tok.strip() for ln in data for tok in ln.split(",")]
            if any(_NUMS_IN_SPACE.search(tok) for tok in toks):
                continue  # numbers separated by blanks, with decimal commas
        return sep
    return "ws"


@dataclass
class _Table:
    """The parsed raw table and what is needed to point at a file line."""

    path: Path
    df: Any  # pandas.DataFrame with integer column labels 0..n-1
    names: list[str]  # header name or "column k" per column
    has_header: bool
    sep: str
    decimal: str
    head: str  # the file's text, or only its first lines (complete False)
    complete: bool
    body_start: int  # offset of the first data line in text
    body_line: int  # its 1-based line number
    kept_lines: np.ndarray | None  # 1-based file line of every row (slow path only)
    handed: set[int] = field(default_factory=set)  # columns whose array a Log owns

    @property
    def text(self) -> str:
        """The whole text, decoded when first needed (to locate an error)."""
        if not self.complete:
            self.head, self.complete = _decode(self.path)[0], True
        return self.head

    def label(self, k: int) -> str:
        return self.names[k]

    def quoted(self, k: int) -> str:
        """``column 'p [bar]'``, or ``column 3`` (0-based) in a file without a header."""
        return f"column '{self.names[k]}'" if self.has_header else self.names[k]

    def lines_of(self, rows: Sequence[int]) -> list[int]:
        """1-based file lines of the given 0-based data rows."""
        if self.kept_lines is not None:
            return [int(self.kept_lines[r]) for r in rows]
        wanted = sorted(set(int(r) for r in rows))
        found: dict[int, int] = {}
        row = -1
        lineno = self.body_line - 1
        j = 0
        for line, _, _ in _iter_lines(self.text, self.body_start):
            lineno += 1
            s = line.strip()
            if s[:1] in ("#", "%") and s:
                continue  # a comment line (dropped by pandas' comment option)
            if not s and not (self.sep == "\t" and "\t" in line):
                continue  # a blank line (pandas skips it; a line of tabs is a row)
            row += 1
            while j < len(wanted) and wanted[j] == row:
                found[row] = lineno
                j += 1
            if j == len(wanted):
                break
        return [found.get(int(r), lineno) for r in rows]

    def line_of(self, row: int) -> int:
        return self.lines_of([row])[0]

    def first_long_line(self, nfields: int) -> tuple[int, int] | None:
        """(line, fields) of the first data line with more than ``nfields`` fields."""
        lineno = self.body_line - 1
        for line, _, _ in _iter_lines(self.text, self.body_start):
            lineno += 1
            if _is_skipped(line):
                continue
            n = len(_split(line, self.sep))
            if n > nfields:
                return lineno, n
        return None


def _comment_char(text: str, start: int, limit: int = 10000) -> str | None:
    """How comments occur after ``start``: None (none), ``"#"`` or ``"%"`` (only that
    character, and only at the start of lines), or ``"mixed"`` (anything else)."""
    chars = [c for c in "#%" if text.find(c, start) >= 0]
    if not chars:
        return None
    if len(chars) > 1:
        return "mixed"
    c = chars[0]
    pos = text.find(c, start)
    for _ in range(limit):
        if pos < 0:
            return c
        j = pos - 1
        while j >= start and text[j] in " \t":
            j -= 1
        if j >= start and text[j] not in "\r\n":
            return "mixed"  # inside a data line: "50%", "#N/A", "1,2 # note"
        pos = text.find(c, pos + 1)
    return "mixed"


class _NeedText(Exception):
    """The sniff of the file's first bytes cannot decide: decode the whole file."""


_FAST_HEAD = 64 * 1024  # bytes sniffed without decoding the file


def _head(path: Path) -> str | None:
    """The first 64 KB of a large UTF-8 file without a BOM, decoded; None for anything
    else (then :func:`_decode` reads the whole file, with its messages). A NUL byte
    anywhere sends the file to that path too, from :func:`_comment_char_file` (one scan
    of the file's bytes for both)."""
    try:
        with open(path, "rb") as f:
            raw = f.read(_FAST_HEAD)
            if len(raw) < _FAST_HEAD or raw.startswith(
                (codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)
            ):
                return None
            if os.fstat(f.fileno()).st_size <= _FAST_HEAD:
                return None
        return codecs.getincrementaldecoder("utf-8")().decode(raw, final=False)
    except (OSError, ValueError):  # also UnicodeDecodeError: perhaps Latin-1
        return None


def _comment_char_file(path: Path, start: int, limit: int = 10000) -> str | None:
    """:func:`_comment_char` on the file's bytes from byte ``start`` (``#``, ``%``, blanks
    and line ends are single bytes in UTF-8: the same answer as on the text); a NUL byte
    anywhere in the file raises :class:`_NeedText` (binary data: the whole text's
    message)."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        if mm.find(b"\x00") >= 0:
            raise _NeedText
        chars = [c for c in b"#%" if mm.find(bytes([c]), start) >= 0]
        if not chars:
            return None
        if len(chars) > 1:
            return "mixed"
        c = bytes(chars)
        pos = mm.find(c, start)
        for _ in range(limit):
            if pos < 0:
                return c.decode()
            j = pos - 1
            while j >= start and mm[j] in b" \t":
                j -= 1
            if j >= start and mm[j] not in b"\r\n":
                return "mixed"
            pos = mm.find(c, pos + 1)
        return "mixed"


def _parse(path: Path) -> _Table:
    """Sniff the dialect and parse the whole table with pandas' C engine.

    A large UTF-8 file is sniffed from its first 64 KB and handed to pandas without
    being decoded here; anything the head cannot settle (or pandas rejects) is parsed
    again from the whole decoded text, so messages and results are those of that path.
    """
    path = Path(path)
    notes: list[str] = []
    head = _head(path)
    try:
        table = _parse_text(path, head, notes)
    except _NeedText:
        notes.clear()
        table = _parse_text(path, None, notes)
    for msg in notes:
        warnings.warn(msg, EpidWarning, stacklevel=3)
    return table


def _parse_text(path: Path, head: str | None, notes: list[str]) -> _Table:
    """:func:`_parse` on the whole text (``head`` None) or on the file's first bytes."""
    import pandas as pd

    more = head is not None  # the text is only the head: the file goes on
    if head is None:
        text, utf8, bom = _decode(path)
    else:
        text, utf8, bom = head, None, 0

    # the first lines, skipping the leading comments and blanks
    head_end = min(len(text), _HEAD_CHARS)
    sample: list[tuple[str, int, int, int]] = []  # line, start, end, 1-based number
    lineno = 0
    for line, start, end in _iter_lines(text, 0, head_end):
        lineno += 1
        if end == head_end and (head_end < len(text) or more):
            if more:
                raise _NeedText  # perhaps cut: only the whole text can tell
            break  # a line cut by the sample window
        if _is_skipped(line):
            continue
        sample.append((line, start, end, lineno))
        if len(sample) >= _SAMPLE_LINES:
            break
    if not sample:
        if more:
            raise _NeedText
        raise DataError(f"{path}: no data, only comments or blank lines")

    lines = [s[0] for s in sample]
    sep = _sniff_sep(lines)
    decimal = "."
    if sep != ",":
        toks = [tok.strip().strip("\"'") for ln in lines[1:] or lines for tok in _split(ln, sep)]
        if any(_DEC_COMMA.match(tok) for tok in toks):
            decimal = ","

    def numeric(line: str) -> bool:
        toks = _split(line, sep)
        return all(_is_number(t, decimal) or not t.strip() for t in toks)

    def units_row(line: str) -> list[str] | None:
        toks = [tok.strip().strip("\"'[]()").strip() for tok in _split(line, sep)]
        if any(toks) and all(not tok or _canonical_unit(tok) for tok in toks):
            return toks
        return None

    has_header = not numeric(lines[0])
    names: list[str] = []
    body_idx = 0
    if has_header:
        head_idx, unit_idx = 0, None
        if len(sample) > 1 and units_row(lines[1]):
            unit_idx = 1
        body_idx = 2 if unit_idx else 1
        # lines of text before the header ("Date: ...", "Operator: ..."): the header is the
        # last line of text above the first numeric row, when it looks like one
        first_num = next((i for i, ln in enumerate(lines) if numeric(ln)), None)
        if first_num is not None and first_num > body_idx:
            h = first_num - 1
            u = None
            if h >= 1 and units_row(lines[h]):
                h, u = h - 1, h
            cand = _split_header_line(lines[h], sep)
            if len(cand) == len(_split(lines[first_num], sep)) and not any(
                _is_number(t, decimal) for t in cand
            ):
                notes.append(
                    f"{path}: skipped {h} line(s) of text above the header on line {sample[h][3]}"
                )
                head_idx, unit_idx, body_idx = h, u, first_num
        names = _split_header_line(lines[head_idx], sep)
        if unit_idx is not None:
            toks = units_row(lines[unit_idx]) or []
            names = [
                f"{n} [{u}]" if u else n
                for n, u in zip(names, toks + [""] * (len(names) - len(toks)), strict=False)
            ]
    if body_idx >= len(sample):
        if more:
            raise _NeedText
        # the header is all there is, unless the sample window cut the file short
        rest = text[sample[-1][2] :]
        if all(_is_skipped(ln) for ln, _, _ in _iter_lines(rest)):
            raise DataError(f"{path}: no data rows under the header; the log is empty")
        body_start, body_line = sample[-1][2], sample[-1][3] + 1
        n_first = len(names)
    else:
        body_start, body_line = sample[body_idx][1], sample[body_idx][3]
        n_first = len(_split(sample[body_idx][0], sep))

    source: io.IOBase | Path
    kept_lines = None
    skiprows = 0
    if more:
        comment = _comment_char_file(path, len(text[:body_start].encode("utf-8")))
    else:
        comment = _comment_char(text, body_start)
    if more and comment == "mixed":
        raise _NeedText
    if comment != "mixed":
        # the fast path: pandas reads the bytes from the first data line on (and drops
        # whole-line comments itself when they all start with the same character)
        prefix = text[:body_start]
        plain = (
            (body_start or not bom)
            and not any(q in prefix for q in "\"'")
            and (prefix.count("\r") == prefix.count("\r\n") or "\n" not in prefix)
        )
        if more and not plain:
            raise _NeedText
        if (more or utf8 is not None) and plain:
            # fastest: pandas opens the file itself (it splits a large file between
            # threads, ~2x faster than reading a Python buffer) and skips the lines above
            # the first data line; without quotes or mixed line ends above it, its line
            # count is ours
            source = path
            skiprows = len(_NL.findall(prefix))
        elif utf8 is not None:
            offset = bom + len(text[:body_start].encode("utf-8"))
            source = io.BytesIO(memoryview(utf8)[offset:])
        else:
            source = io.StringIO(text[body_start:])
    else:
        # comment characters inside data lines or both kinds of comment: drop the
        # comment lines here (slower, but rare)
        keep: list[str] = []
        nums: list[int] = []
        ln_no = body_line - 1
        for line, _, _ in _iter_lines(text, body_start):
            ln_no += 1
            if _is_skipped(line):
                continue
            keep.append(line)
            nums.append(ln_no)
        source = io.StringIO("\n".join(keep))
        kept_lines = np.asarray(nums, dtype=np.int64)

    ncol = max(len(names), n_first, 1)
    table = _Table(
        path=path,
        df=None,
        names=[],
        has_header=has_header,
        sep=sep,
        decimal=decimal,
        head=text,
        complete=not more,
        body_start=body_start,
        body_line=body_line,
        kept_lines=kept_lines,
    )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", pd.errors.DtypeWarning)
            df = pd.read_csv(
                source,
                sep=r"\s+" if sep == "ws" else sep,
                decimal=decimal,
                header=None,
                names=list(range(ncol)),
                index_col=False,
                engine="c",
                skip_blank_lines=True,
                comment=comment if comment in ("#", "%") else None,
                skiprows=skiprows,
                encoding="utf-8" if source is path else None,
            )
    except pd.errors.EmptyDataError:
        if more:
            raise _NeedText from None
        raise DataError(f"{path}: no data rows; the log is empty") from None
    except (pd.errors.ParserError, ValueError, OverflowError) as exc:
        if more:
            raise _NeedText from None  # Latin-1 after the head, a bad line: the slow path
        long = table.first_long_line(ncol)
        if long is not None:
            raise DataError(
                f"{path}: line {long[0]} has {long[1]} fields where the table has {ncol}; "
                "fix or delete that line"
            ) from None
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: cannot parse the table ({msg})") from None
    if len(df) == 0:
        if more:
            raise _NeedText
        raise DataError(f"{path}: no data rows; the log is empty")

    # names: header names, "column k" for extra or headerless columns; drop empty
    # columns left by trailing separators
    labels: list[str] = []
    drop: list[int] = []
    for k in range(df.shape[1]):
        name = names[k] if k < len(names) else ""
        if not name and df[k].isna().all():
            drop.append(k)
            continue
        labels.append(name if name else f"column {k}")
    if drop:
        df = df.drop(columns=drop)
        df.columns = range(df.shape[1])
    if df.shape[1] == 0:
        raise DataError(f"{path}: no data columns found")
    # make header names unique (x, x.1, ...) so every column can be named
    seen: dict[str, int] = {}
    for i, name in enumerate(labels):
        key = name.lower()
        if key in seen:
            seen[key] += 1
            labels[i] = f"{name}.{seen[key]}"
        else:
            seen[key] = 0
    table.df = df
    table.names = labels if has_header else [f"column {k}" for k in range(df.shape[1])]
    return table


def _own(vals: np.ndarray) -> bool:
    """Make pandas' read-only view of a column writable for the Log (the DataFrame is
    this module's and dropped after reading); False when it cannot be."""
    if vals.flags.writeable:
        return True
    try:
        vals.flags.writeable = True
    except ValueError:
        return False
    return True


def _values(table: _Table, k: int) -> np.ndarray:
    """Column ``k`` as float64 (NaN = missing); a non-numeric or infinite cell is an error."""
    import pandas as pd

    s = table.df[k]
    kind = s.dtype.kind
    if kind in "fiu":
        vals = s.to_numpy(dtype=np.float64)  # pandas' own array when float64
        if k in table.handed or not _own(vals):
            vals = vals.copy()  # writable, owned by the Log
        table.handed.add(k)
    else:
        txt = s.astype("string").str.strip()
        if table.decimal == ",":
            txt = txt.str.replace(",", ".", regex=False)
        num = pd.to_numeric(txt, errors="coerce")
        vals = np.asarray(num.to_numpy(dtype=np.float64, na_value=np.nan), dtype=np.float64)
        blank = (s.isna() | (txt == "").fillna(True)).to_numpy(dtype=bool)
        bad = np.flatnonzero(np.isnan(vals) & ~blank)
        if bad.size and table.decimal == "." and table.sep != ",":
            # decimal commas that first appear after the sniffed lines
            num2 = pd.to_numeric(txt.str.replace(",", ".", regex=False), errors="coerce")
            vals2 = np.asarray(num2.to_numpy(dtype=np.float64, na_value=np.nan))
            if not (np.isnan(vals2) & ~blank).any():
                vals, bad = vals2, bad[:0]
        if kind == "b":
            bad = np.arange(min(1, len(s)))
        if bad.size:
            r = int(bad[0])
            cell = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(s.iloc[r]))
            if len(cell) > 20:
                cell = cell[:20] + "..."
            raise DataError(
                f"{table.path}: line {table.line_of(r)}, {table.quoted(k)}: "
                f"'{cell}' is not a number; fix the cell or delete the line"
            )
        vals[blank] = np.nan
    # a finite sum: no infinite value (and no NaN)
    inf = np.flatnonzero(np.isinf(vals)) if not math.isfinite(float(vals.sum())) else vals[:0]
    if inf.size:
        r = int(inf[0])
        raise DataError(
            f"{table.path}: line {table.line_of(r)}, {table.quoted(k)}: "
            "the value is infinite or too large; fix the cell or delete the line"
        )
    return vals


def read_table(path: Path) -> pandas.DataFrame:
    """The sniffed raw table: every column as float64, named by the header.

    Parameters
    ----------
    path
        A CSV-like text file (see the module docstring for the dialects).

    Returns
    -------
    pandas.DataFrame
        One float64 column per file column (missing cells are NaN), named by the header,
        or ``"0"``, ``"1"``, ... when the file has no header. ``attrs`` holds ``path``,
        ``has_header``, ``sep`` (``"\\t"``, ``";"``, ``","`` or ``"whitespace"``) and
        ``decimal``.

    Raises
    ------
    DataError
        Missing, unreadable or empty file; a non-numeric or infinite cell (with its line).
    """
    import pandas as pd

    table = _parse(Path(path))
    names = table.names if table.has_header else [str(k) for k in range(table.df.shape[1])]
    out = pd.DataFrame(
        {name: _values(table, k) for k, name in enumerate(names)}, columns=names, copy=False
    )
    out.attrs.update(
        path=str(table.path),
        has_header=table.has_header,
        sep="whitespace" if table.sep == "ws" else table.sep,
        decimal=table.decimal,
    )
    return out


# ----------------------------------------------------------------------------- read_log


def _find_column(
    table: _Table, role: str, given: str | int | None, used: set[int], required: bool
) -> int | None:
    """The 0-based index of the column for ``role``, or None if optional and absent."""
    ncol = table.df.shape[1]
    found = ", ".join(table.names)
    if given is not None:
        if isinstance(given, bool):
            raise DataError(f"{table.path}: column for role '{role}' must be a name or index")
        if isinstance(given, str):
            text = given.strip()
            for k, name in enumerate(table.names):
                if name.strip().lower() == text.lower():
                    return k
            hits: list[int] = []
            if table.has_header:
                base = _split_header(text)[0]
                hits = [k for k, n in enumerate(table.names) if _split_header(n)[0] == base]
                if len(hits) == 1:
                    return hits[0]
            if not text.lstrip("-").isdigit():
                if not table.has_header:
                    raise DataError(
                        f"{table.path}: no column named '{given}' for role '{role}': the file "
                        f"has no header row ({ncol} columns found); give a 0-based index"
                    )
                if len(hits) > 1:
                    several = ", ".join(table.names[k] for k in hits)
                    raise DataError(
                        f"{table.path}: '{given}' for role '{role}' matches several columns "
                        f"({several}); give the full header or a 0-based index"
                    )
                raise DataError(
                    f"{table.path}: no column named '{given}' for role '{role}'; "
                    f"columns found: {found}"
                )
            given = int(text)
        idx = int(given)
        if not 0 <= idx < ncol:
            raise DataError(
                f"{table.path}: column index {idx} for role '{role}' is out of range; "
                f"the file has {ncol} columns (0 to {ncol - 1})"
            )
        return idx
    if table.has_header:
        bases = [_split_header(n)[0] for n in table.names]
        for alias in ROLES[role].names + ROLES[role].fallback:
            for k, b in enumerate(bases):
                if b == alias and k not in used:
                    return k
    if not required:
        return None
    if not table.has_header:
        raise DataError(
            f"{table.path}: the file has no header row ({ncol} columns found); give the "
            f"column for role '{role}' ({ROLES[role].what}) by 0-based index with "
            f"{_col_hint(role)}" + (" N" if role in _OPTION else "")
        )
    raise DataError(
        f"{table.path}: no column for role '{role}' ({ROLES[role].what}); columns found: "
        f"{found}; name one with {_col_hint(role)}"
    )


def _column_unit(table: _Table, role: str, k: int, override: str | None) -> str:
    """The canonical unit of column ``k`` read as ``role``."""
    spec = ROLES[role]
    allowed = UNITS[spec.kind]
    if override is not None:
        unit = _canonical_unit(str(override))
        if unit is None or unit not in allowed:
            raise DataError(
                f"{table.path}: unknown unit '{override}' for role '{role}' "
                f"({spec.what}); known units: {_known_units(spec.kind)}"
            )
        return unit
    base, text = _split_header(table.names[k]) if table.has_header else ("", None)
    if text is None or not text.strip():
        if spec.kind == "pressure" and base in _VOLTAGE_NAMES:
            return "V"
        return spec.default_unit
    unit = _canonical_unit(text)
    if unit is None or unit not in allowed:
        raise DataError(
            f"{table.path}: {table.quoted(k)} (role '{role}') has unit '{text}', "
            f"which is not a unit of {spec.what}; known units: {_known_units(spec.kind)}; "
            f"give the unit with --unit {role}=UNIT (or raw)"
        )
    return unit


def _convert(
    values: np.ndarray,
    role: str,
    unit: str,
    transducer: Transducer | None,
    K_m: float | None,
    inplace: bool = False,
) -> tuple[np.ndarray, str]:
    """``values`` in SI units (``inplace``: overwriting ``values``, which the caller owns;
    the same numbers, without new arrays of the log's length)."""
    kind = ROLES[role].kind
    if unit == "raw":
        return values, "raw"
    if kind == "pressure" and unit == "V":
        if transducer is None:
            from epid.params import Transducer

            transducer = Transducer()
        # Eq. 9: p = gain * u_p + offset
        if inplace and values.flags.writeable:
            values *= transducer.gain
            values += transducer.offset
            return values, "Pa"
        return transducer.gain * values + transducer.offset, "Pa"
    if kind == "position" and unit == "V":
        if K_m is None:
            from epid.params import Plant

            K_m = Plant().K_m
        if not K_m > 0:
            raise DataError(f"K_m = {K_m} V/m must be positive to convert a position in V")
        return values / K_m, "m"
    factor = _UNIT_FACTORS[unit][1]
    return (values * factor if factor != 1.0 else values), _SI[kind]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in ``mask``, stop exclusive."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


def _fmt_lines(table: _Table, rows: list[int]) -> str:
    lines = table.lines_of(rows)
    return ", ".join(str(n) for n in lines[:8]) + (", ..." if len(lines) > 8 else "")


def _fill_missing(table: _Table, cols: dict[str, int], raw: dict[str, np.ndarray]) -> range:
    """Fill short interior NaN runs, cut short ones at the ends; return the kept rows."""
    n = next(iter(raw.values())).shape[0]
    lo, hi = 0, n  # rows kept: lo..hi-1
    filled: list[tuple[str, list[int]]] = []
    gaps = [r for r, v in raw.items() if not math.isfinite(float(v.sum()))]
    for role in gaps:
        mask = np.isnan(raw[role])
        for a, b in _runs(mask):
            if b - a > MAX_GAP_FILL:
                la, lb = table.lines_of([a, b - 1])
                where = f"line {la}" if la == lb else f"lines {la}-{lb}"
                raise DataError(
                    f"{table.path}: {table.quoted(cols[role])} (role '{role}') has "
                    f"{b - a} missing or NaN values in a row on {where}; fill them or cut the "
                    f"log there (up to {MAX_GAP_FILL} in a row are interpolated)"
                )
            if a == 0:
                lo = max(lo, b)
            elif b == n:
                hi = min(hi, a)
    if lo >= hi:
        raise DataError(f"{table.path}: no complete row in the columns read")
    cut = list(range(lo)) + list(range(hi, n))
    if cut:
        warnings.warn(
            f"{table.path}: ignored {len(cut)} incomplete row(s) at the start or end of the "
            f"log (line {_fmt_lines(table, cut)})",
            EpidWarning,
            stacklevel=3,
        )
    order = sorted(raw, key=lambda r: r != "t")
    for role in order:
        vals = raw[role][lo:hi]
        mask = np.isnan(vals) if role in gaps else None
        if mask is not None and mask.all():  # nothing left to interpolate from
            raise DataError(
                f"{table.path}: {table.quoted(cols[role])} (role '{role}') has no value in "
                "the rows where the other columns are complete; fill it or cut the log"
            )
        if mask is not None and mask.any():
            idx = np.arange(lo, hi, dtype=np.float64)
            x = raw["t"] if role != "t" and "t" in raw else idx  # t is filled first
            vals = vals.copy()
            vals[mask] = np.interp(x[mask], x[~mask], vals[~mask])
            filled.append((role, (np.flatnonzero(mask) + lo).tolist()))
        raw[role] = vals
    if filled:
        parts = [
            f"{table.quoted(cols[role])} line {_fmt_lines(table, rows)}" for role, rows in filled
        ]
        warnings.warn(
            f"{table.path}: filled {sum(len(r) for _, r in filled)} missing value(s) by "
            f"linear interpolation: {'; '.join(parts)}",
            EpidWarning,
            stacklevel=3,
        )
    return range(lo, hi)


def read_log(
    path: Path,
    roles: Sequence[str],
    optional: Sequence[str] = (),
    *,
    columns: Mapping[str, str | int] | None = None,
    units: Mapping[str, str] | None = None,
    transducer: Transducer | None = None,
    K_m: float | None = None,
    min_rows: int = 10,
) -> Log:
    """Read a log and return the columns of the given roles in SI units.

    Parameters
    ----------
    path
        The log file (any dialect of the module docstring).
    roles
        Roles that must be present, e.g. ``["u", "p"]``; the time ``t`` is always read.
    optional
        Roles read when a column is found (or given), skipped otherwise.
    columns
        Role -> column header or 0-based index (a string of digits is an index when no
        header has that name). Roles not given are found by name (:data:`ROLES`).
    units
        Role -> unit of the column, overriding the header: e.g. ``{"p": "bar"}``,
        ``{"p": "raw"}``, ``{"t": "ms"}``. Known units per kind: :data:`UNITS`.
    transducer
        The line ``p = gain * u_p + offset`` (Eq. 9) for pressure columns in V; default
        the paper's (gain 0.248 MPa/V, offset -0.273 MPa).
    K_m : float, V/m
        Gain of the position measurement, for a position column in V; default Table 1's.
    min_rows
        The fewest samples accepted.

    Returns
    -------
    Log
        Time in s (strictly increasing) and ``data[role]`` in V, Pa, m, N or raw.

    Raises
    ------
    DataError
        With one line naming the file and the column or line: missing or empty file,
        no column for a role, a non-numeric cell, time not increasing or repeated,
        more than 3 missing values in a row, fewer than ``min_rows`` samples, an unknown
        unit.
    """
    path = Path(path)
    columns = dict(columns or {})
    units = dict(units or {})
    wanted = ["t"] + [r for r in roles if r != "t"]
    wanted += [r for r in optional if r not in wanted]
    for role in [*wanted, *columns, *units]:
        if role not in ROLES:
            raise DataError(f"unknown role '{role}'; known roles: {', '.join(ROLES)}")
    table = _parse(path)

    # a role only in `optional` may be absent; so may the time when "t" is optional
    # (a calibration table has none): then t is the row number, unit "raw"
    required = set(wanted) - (set(optional) - set(roles))
    cols: dict[str, int] = {}
    used: set[int] = set()
    # explicit columns first, so that names found automatically do not take them
    for role in sorted(wanted, key=lambda r: r not in columns):
        k = _find_column(table, role, columns.get(role), used, role in required)
        if k is not None:
            cols[role] = k
            used.add(k)
    cols = {r: cols[r] for r in wanted if r in cols}

    unit_of = {r: _column_unit(table, r, k, units.get(r)) for r, k in cols.items()}
    raw = {r: _values(table, k) for r, k in cols.items()}
    rows = _fill_missing(table, cols, raw)

    if len(rows) < max(int(min_rows), 1):
        raise DataError(
            f"{path}: only {len(rows)} samples; at least {max(int(min_rows), 1)} are needed, "
            "record a longer log"
        )

    if "t" not in cols:
        t = np.arange(len(rows), dtype=np.float64)
    else:
        t = _check_time(table, raw["t"], rows, cols["t"])
        t, _ = _convert(t, "t", unit_of["t"], None, None)
    data: dict[str, np.ndarray] = {}
    out_units = {"t": "s" if "t" in cols else "raw"}
    for role in cols:
        if role == "t":
            continue
        vals, unit = _convert(raw[role], role, unit_of[role], transducer, K_m, inplace=True)
        data[role] = np.ascontiguousarray(vals, dtype=np.float64)
        out_units[role] = unit
    names = {r: table.label(k) for r, k in cols.items()}
    if "t" not in cols:
        names = {"t": "row number", **names}
    return Log(
        path=path,
        t=np.ascontiguousarray(t, dtype=np.float64),
        data=data,
        units=out_units,
        columns=names,
    )


def _check_time(table: _Table, t_raw: np.ndarray, rows: range, k: int) -> np.ndarray:
    """``t_raw`` if strictly increasing, else a DataError naming the first bad line."""
    path = table.path
    if (t_raw[1:] > t_raw[:-1]).all():
        return t_raw
    d = np.diff(t_raw)
    bad = np.flatnonzero(~(d > 0))
    if bad.size:
        i = int(bad[0])
        l1, l2 = table.lines_of([int(rows[i]), int(rows[i + 1])])
        name = table.quoted(k)
        if d[i] == 0:
            raise DataError(
                f"{path}: time repeats on line {l2} ({name} = {t_raw[i + 1]:g}, as on "
                f"line {l1}); remove the repeated rows"
            )
        raise DataError(
            f"{path}: time goes back on line {l2} ({name} = {t_raw[i + 1]:g} after "
            f"{t_raw[i]:g} on line {l1}); the time must increase, sort the rows or split the log"
        )
    return t_raw
