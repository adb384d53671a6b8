"""The dialect of a log's text: separator, decimal mark, header, units row, where the data
start. Pure: text in, a :class:`Dialect` out (no files, no pandas).

Dialects (sniffed from the first 50 lines that are not comments or blank):

- separator: tab, semicolon, comma or runs of whitespace;
- decimal comma (``1,25;3,5``) when the separator is not a comma;
- a header row or none; an optional units row under the header (``s;V;bar``); lines of
  text above the header (``Date: ...``) are skipped with a note;
- comment lines starting with ``#`` or ``%`` and blank lines are skipped anywhere;
- a date and a time of day in a whitespace-separated file (``2021-03-04 12:00:01``) are
  one field (``datetime_split``).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field

from epid.errors import DataError
from epid.logs.roles import canonical_unit

__all__ = ["Dialect", "sniff", "iter_lines", "is_skipped", "split", "comment_char"]

SAMPLE_LINES = 50
_NL = re.compile(r"\r\n|\r|\n")
_DEC_COMMA = re.compile(r"^[+-]?(\d+,\d*|,\d+)([eE][+-]?\d+)?$")
_NUMS_IN_SPACE = re.compile(r"\d\s+[-+]?[\d.,]")
_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}$")
_TIME = re.compile(r"^\d{1,2}:\d{2}(:\d{2}([.,]\d+)?)?$")
DATETIME = re.compile(  # a UTC offset (Z, +01:00, -0500) may follow the time
    r"^\s*\d{4}-\d{2}-\d{2}([ T]\d{1,2}:\d{2}(:\d{2}([.,]\d+)?)?(Z|[+-]\d{2}(:?\d{2})?)?)?\s*$"
)


@dataclass
class Dialect:
    """How the table is written, and where its data start in the text."""

    sep: str  # "\t", ";", "," or "ws"
    decimal: str  # "." or ","
    has_header: bool
    names: list[str]  # header names (units row merged), [] without a header
    body_start: int  # offset of the first data line in the text
    body_line: int  # its 1-based line number
    ncol: int  # fields of the table
    datetime_split: bool = False  # whitespace file with "date time" fields
    notes: list[str] = field(default_factory=list)


def iter_lines(
    text: str, start: int = 0, stop: int | None = None
) -> Iterator[tuple[str, int, int]]:
    """(line text, offset of its start, offset after its terminator) from ``start``.

    Parameters
    ----------
    text : str
        The log's text; CR LF, CR and LF all end a line.
    start : int
        Offset in ``text`` of the first line.
    stop : int | None
        Offset where to stop; None: the end of ``text``.

    Yields
    ------
    tuple[str, int, int]
        Each line without its terminator, its start offset, and the offset after its
        terminator (the next line's start).
    """
    end = len(text) if stop is None else stop
    pos = start
    while pos < end:
        m = _NL.search(text, pos, end)
        if m is None:
            yield text[pos:end], pos, end
            return
        yield text[pos : m.start()], pos, m.end()
        pos = m.end()


def is_skipped(line: str) -> bool:
    """Whether ``line`` is blank or a comment (its first non-blank character ``#`` or ``%``).

    Parameters
    ----------
    line : str
        One line of the log, without its terminator.

    Returns
    -------
    bool
        True for a line the parser skips.
    """
    s = line.strip()
    return not s or s[0] in "#%"


def split(line: str, sep: str) -> list[str]:
    """The fields of ``line`` split at ``sep``.

    Parameters
    ----------
    line : str
        One line of the log.
    sep : str
        A tab, ``";"``, ``","``, or ``"ws"`` for runs of whitespace.

    Returns
    -------
    list[str]
        The fields, unstripped (with ``"ws"``, no empty ones).
    """
    return line.split() if sep == "ws" else line.split(sep)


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


def is_number(tok: str, decimal: str) -> bool:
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
            if any(_NUMS_IN_SPACE.search(tok) and not DATETIME.match(tok) for tok in toks):
                continue  # numbers separated by blanks, with decimal commas
        return sep
    return "ws"


def _merge_datetime(toks: list[str]) -> list[str]:
    """Whitespace tokens with a date followed by a time of day joined into one."""
    out: list[str] = []
    for tok in toks:
        if out and _TIME.match(tok) and _DATE.match(out[-1]):
            out[-1] = f"{out[-1]} {tok}"
        else:
            out.append(tok)
    return out


_MAX_SNIFF_LINE = 64 * 1024  # longer lines are sniffed by their start only


@dataclass(frozen=True)
class _Fields:
    """How the sampled lines split into fields, and what a field is."""

    sep: str
    decimal: str

    def fields(self, line: str) -> list[str]:
        toks = split(line, self.sep)
        return _merge_datetime(toks) if self.sep == "ws" else toks

    def numeric(self, line: str) -> bool:
        return all(
            is_number(t, self.decimal) or not t.strip() or DATETIME.match(t)
            for t in self.fields(line)
        )

    def units_row(self, line: str) -> list[str] | None:
        toks = [tok.strip().strip("\"'[]()").strip() for tok in split(line, self.sep)]
        if any(toks) and all(not tok or canonical_unit(tok) for tok in toks):
            return toks
        return None


def sniff(text: str, complete: bool, path: object = "") -> Dialect | None:
    """The dialect of ``text``; None when ``text`` is only the file's head and cannot tell
    (then sniff the whole text).

    Parameters
    ----------
    text : str
        The log's text, or its head.
    complete : bool
        ``text`` is the whole file (else its last line may be cut).
    path : object
        The file's name, for messages.

    Returns
    -------
    Dialect | None
        Separator, decimal mark, header names, where the data start, and the column count;
        None when ``complete`` is False and the head cannot settle it.

    Raises
    ------
    DataError
        No data (only comments or blank lines), no data rows under the header, or a data
        line among the first with more fields than the table.
    """
    sample = _sample(text, complete, path)
    if sample is None:
        return None
    lines = [s[0][:_MAX_SNIFF_LINE] for s in sample]
    sep = _sniff_sep(lines)
    f = _Fields(sep, _sniff_decimal(lines, sep))
    notes: list[str] = []
    has_header = not f.numeric(lines[0])
    names, body_idx = _header(lines, sample, f, path, notes) if has_header else ([], 0)
    if body_idx >= len(sample):
        if not complete:
            return None
        raise DataError(f"{path}: no data rows under the header; the log is empty")
    body = sample[body_idx:]
    ncol = _ncol(body, f, len(names) if has_header else 0, path)
    dt_split = sep == "ws" and any(len(f.fields(s[0])) < len(split(s[0], sep)) for s in body)
    return Dialect(sep, f.decimal, has_header, names, body[0][1], body[0][3], ncol, dt_split, notes)


def _sample(text: str, complete: bool, path: object) -> list[tuple[str, int, int, int]] | None:
    """The first lines that are not comments or blank: (line, start, end, 1-based number);
    None when the head of a file cannot tell (its last line perhaps cut, or no data yet)."""
    sample: list[tuple[str, int, int, int]] = []
    lineno = 0
    for line, start, end in iter_lines(text):
        lineno += 1
        if end == len(text) and not complete:
            return None  # perhaps cut: only the whole text can tell
        if is_skipped(line):
            continue
        sample.append((line, start, end, lineno))
        if len(sample) >= SAMPLE_LINES:
            break
    if not sample:
        if not complete:
            return None
        raise DataError(f"{path}: no data, only comments or blank lines")
    return sample


def _sniff_decimal(lines: list[str], sep: str) -> str:
    """A decimal comma when a field of the data lines is written with one (not with a
    comma separator)."""
    if sep != ",":
        toks = [tok.strip().strip("\"'") for ln in lines[1:] or lines for tok in split(ln, sep)]
        if any(_DEC_COMMA.match(tok) for tok in toks):
            return ","
    return "."


def _header(lines, sample, f: _Fields, path, notes: list[str]) -> tuple[list[str], int]:
    """The header's names (a units row under it merged) and the index of the first data
    line in ``sample``; lines of text above the header are noted in ``notes``."""
    head_idx, unit_idx = 0, None
    if len(sample) > 1 and f.units_row(lines[1]):
        unit_idx = 1
    body_idx = 2 if unit_idx else 1
    above = _text_above_header(lines, f, body_idx)
    if above is not None:
        head_idx, unit_idx, body_idx = above
        notes.append(
            f"{path}: skipped {head_idx} line(s) of text above the header on line "
            f"{sample[head_idx][3]}"
        )
    names = _split_header_line(lines[head_idx], f.sep)
    if unit_idx is not None:
        toks = f.units_row(lines[unit_idx]) or []
        names = [
            f"{n} [{u}]" if u else n
            for n, u in zip(names, toks + [""] * (len(names) - len(toks)), strict=False)
        ]
    return names, body_idx


def _text_above_header(lines, f: _Fields, body_idx: int) -> tuple[int, int | None, int] | None:
    """Lines of text before the header ("Date: ...", "Operator: ..."): the header is the
    last line of text above the first numeric row, when it looks like one. Returns (header,
    units row or None, first data line), or None."""
    first_num = next((i for i, ln in enumerate(lines) if f.numeric(ln)), None)
    if first_num is None or first_num <= body_idx:
        return None
    h = first_num - 1
    u = None
    if h >= 1 and f.units_row(lines[h]):
        h, u = h - 1, h
    cand = _split_header_line(lines[h], f.sep)
    if len(cand) == len(f.fields(lines[first_num])) and not any(
        is_number(t, f.decimal) for t in cand
    ):
        return h, u, first_num
    return None


def _ncol(body, f: _Fields, n_names: int, path) -> int:
    """The table's fields: the typical count of the sampled data lines (at least the
    header's); a sampled line with more (a trailing separator aside) is an error."""
    counts = [len(f.fields(s[0])) for s in body]
    typical = sorted(counts)[len(counts) // 2]
    ncol = max(n_names, typical, 1)
    for (line, _, _, no), c in zip(body, counts, strict=True):
        if c > ncol and not (f.sep != "ws" and line.rstrip().endswith(f.sep) and c == ncol + 1):
            raise DataError(
                f"{path}: line {no} has {c} fields where the table has {ncol}; fix or delete "
                "that line"
            )
    return ncol


def comment_char(text: str, start: int, limit: int = 10000) -> str | None:
    """How comments occur after ``start``: None (none), ``"#"`` or ``"%"`` (only that
    character, and only at the start of lines), or ``"mixed"`` (anything else).

    Parameters
    ----------
    text : str
        The log's text.
    start : int
        Offset of the first data line; text before it is not looked at.
    limit : int
        At most this many occurrences are checked; beyond it the answer is ``"mixed"``.

    Returns
    -------
    str | None
        None, ``"#"``, ``"%"`` or ``"mixed"``.
    """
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
