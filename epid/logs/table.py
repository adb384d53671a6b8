"""The table of a log: its cells parsed into columns, the one place that calls pandas.

:func:`parse` sniffs the dialect (:mod:`epid.logs.dialect`) on the source's text
(:mod:`epid.logs.source`) and parses the table:

- a plain numeric table (no missing cells, no quotes, decimal point, one comment
  character at most, no date-times) by ``numpy.loadtxt`` without importing pandas, or,
  when the file is named by its path and from :data:`PLAIN_BYTES` on, by
  :mod:`epid.logs.plain` (whole-array numpy on the file's bytes, three times faster than
  loadtxt, no pandas), and from :data:`BIG_BYTES` on by pandas' C parser straight into
  float64 (faster still, worth its import from some 35 MB on); each reads such a table
  into the same arrays as loadtxt, and anything it reads otherwise than loadtxt would (a
  comment, a missing or non-finite cell, a stray field) sends the file on to loadtxt, so
  every check, warning and message stays that route's;
- anything else by pandas' C engine (the python engine for whitespace files with
  date-times), whose warnings become :class:`epid.errors.DataError` lines.

A large UTF-8 file is sniffed from its first 64 KB and handed to the parser by its path,
without being decoded here; the rest of it is scanned for comment characters and NUL
bytes only when the plain numeric route fails (that route refuses them all). When the
head cannot settle the dialect, or the parser rejects the file, it is parsed again from
the whole decoded text, so that messages and results are those of that path.
"""

from __future__ import annotations

import io
import mmap
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from epid.errors import DataError, EpidWarning
from epid.logs import dialect as dl
from epid.logs.cells import all_finite, datetimes, own, values
from epid.logs.frame import Table
from epid.logs.source import Source, open_source

__all__ = ["Table", "all_finite", "datetimes", "parse", "values"]


class _Retry(Exception):
    """The head or the fast route could not settle it: parse from the whole text."""


def _comment_char_file(src: Source, start: int, limit: int = 10000) -> str | None:
    """:func:`dl.comment_char` on the file's bytes from byte ``start`` (``#``, ``%``,
    blanks and line ends are single bytes in UTF-8); a NUL byte anywhere: _Retry (the
    whole text's message, binary data)."""
    with open(src.path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        if mm.find(b"\x00") >= 0:
            raise _Retry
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


_UNSCANNED = "unscanned"  # the file after its head not yet scanned for comments
_MARKS = re.compile("[#%\x00]")


def _scan_file(src: Source, head: str, body_start: int) -> str | None:
    """The comment character of the file after the head's ``body_start`` (see
    :func:`_comment_char_file`); comment characters inside data lines: _Retry."""
    comment = _comment_char_file(src, len(head[:body_start].encode("utf-8")))
    if comment == "mixed":
        raise _Retry
    return comment


def parse(path: Path | Source) -> Table:
    """Sniff the dialect and parse the whole table (module docstring).

    The dialect's notes (text skipped above the header) are issued as
    :class:`~epid.errors.EpidWarning`.

    Parameters
    ----------
    path : pathlib.Path | Source
        The log file, or a :class:`Source` already opened.

    Returns
    -------
    Table
        The raw columns (floats; text cells kept), their names and the row count.

    Raises
    ------
    DataError
        The file cannot be read, or has no data, no data rows or no data columns, or a line
        that does not fit the table.
    """
    src = path if isinstance(path, Source) else open_source(Path(path))
    head = src.head()
    table = None
    if head is not None:
        try:
            table = _parse(src, head)
        except _Retry:
            table = None
    if table is None:
        table = _parse(src, None)
    for msg in table.dialect.notes:
        warnings.warn(msg, EpidWarning, stacklevel=3)
    return table


def _parse(src: Source, head: str | None) -> Table:
    """Parse from the head (``head`` given: raise _Retry when it cannot settle it) or
    from the whole text."""
    path = src.path
    more = head is not None
    if more:
        text, utf8, bom = head, None, 0
    else:
        text, utf8, bom = src.text()
    d = dl.sniff(text, complete=not more, path=path)
    if d is None:
        raise _Retry
    comment = _comments(src, text, d.body_start, more)
    if comment != "mixed":
        source, skiprows = _source(src, text, d.body_start, utf8, bom, more)
        kept_lines = None
    else:
        source, kept_lines = _without_comment_lines(text, d)
        skiprows, comment = 0, None
    table = Table(path, src, d, [], [], 0, complete=not more, kept_lines=kept_lines)
    cols, nrows = _cells(table, text, source, comment, skiprows, more)
    if nrows == 0:
        if more:
            raise _Retry
        raise DataError(f"{path}: no data rows; the log is empty")
    labels, kept = _named_columns(d.names, cols, path)
    table.cols = kept
    table.nrows = nrows
    table.names = labels if d.has_header else [f"column {k}" for k in range(len(kept))]
    return table


def _comments(src: Source, text: str, body_start: int, more: bool) -> str | None:
    """The comment character of the body (:func:`dl.comment_char`), or _UNSCANNED."""
    if not more:
        return dl.comment_char(text, body_start)
    # the rest of a large file is scanned for comment characters and NUL bytes only
    # when needed (10 ms on 20 MB): a body whose head holds none is first read by
    # numpy.loadtxt without comments, which refuses any '#', '%' or NUL (none is part
    # of a number), so its success shows the file has none (see _scan_file)
    clean = _MARKS.search(text, body_start) is None
    return _UNSCANNED if clean else _scan_file(src, text, body_start)


def _source(src: Source, text: str, body_start: int, utf8, bom: int, more: bool):
    """What the parser reads (the path, bytes or text from the first data line) and the
    lines it skips; _Retry for a head whose lines above the data the parser would count
    otherwise."""
    prefix = text[:body_start]
    plain = (
        (body_start or not bom)
        and not any(q in prefix for q in "\"'")
        and (prefix.count("\r") == prefix.count("\r\n") or "\n" not in prefix)
    )
    if more and not plain:
        raise _Retry
    if (more or (utf8 is not None and src.regular)) and plain:
        # fastest: the parser opens the file itself and skips the lines above the
        # first data line; without quotes or mixed line ends above it, its line count
        # is ours
        return src.path, len(dl._NL.findall(prefix))
    if utf8 is not None:
        offset = bom + len(text[:body_start].encode("utf-8"))
        return io.BytesIO(memoryview(utf8)[offset:]), 0
    return io.StringIO(text[body_start:]), 0


def _without_comment_lines(text: str, d: dl.Dialect) -> tuple[io.StringIO, np.ndarray]:
    """Comment characters inside data lines or both kinds of comment: the comment lines
    dropped here (slower, but rare), and the file line of each line kept."""
    keep: list[str] = []
    nums: list[int] = []
    ln_no = d.body_line - 1
    for line, _, _ in dl.iter_lines(text, d.body_start):
        ln_no += 1
        if dl.is_skipped(line):
            continue
        keep.append(line)
        nums.append(ln_no)
    return io.StringIO("\n".join(keep)), np.asarray(nums, dtype=np.int64)


def _cells(table: Table, text: str, source: Any, comment, skiprows: int, more: bool):
    """The columns and the row count: a plain numeric table by :func:`_loadtxt`, anything
    else by :func:`_pandas`."""
    d = table.dialect
    ncol = d.ncol
    arr = None
    numeric = d.decimal == "." and not d.datetime_split
    numeric = numeric and not _has_quotes_or_dates(text, d.body_start)
    if numeric:
        arr = _loadtxt(source, d, ncol, None if comment is _UNSCANNED else comment, skiprows)
    if comment is _UNSCANNED:
        if arr is not None:
            comment = None  # loadtxt read every line as numbers: no comment, no NUL
        else:
            comment = _scan_file(table.source, text, d.body_start)
            if numeric and comment is not None:
                arr = _loadtxt(source, d, ncol, comment, skiprows)
    if arr is not None:
        return [arr[:, k] for k in range(arr.shape[1])], arr.shape[0]
    if hasattr(source, "seek"):
        source.seek(0)
    return _pandas(table, source, ncol, comment, skiprows, more)


def _named_columns(names: list[str], cols: list[Any], path: Path) -> tuple[list[str], list[Any]]:
    """Header names, "column k" for extra or headerless columns, repeated names made
    unique (``p``, ``p.1``); empty columns left by trailing separators dropped."""
    labels: list[str] = []
    kept: list[Any] = []
    for k, col in enumerate(cols):
        name = names[k] if k < len(names) else ""
        if not name and _all_missing(col):
            continue
        labels.append(name if name else f"column {k}")
        kept.append(col)
    if not kept:
        raise DataError(f"{path}: no data columns found")
    seen: dict[str, int] = {}
    for i, name in enumerate(labels):
        key = name.lower()
        if key in seen:
            seen[key] += 1
            labels[i] = f"{name}.{seen[key]}"
        else:
            seen[key] = 0
    return labels, kept


_DATEISH = re.compile(r"\d{4}-\d{2}-\d{2}|\d:\d\d")


def _has_quotes_or_dates(text: str, start: int) -> bool:
    """Quotes or date-times in the first data lines (the fast route cannot read them)."""
    chunk = text[start : start + 4096]
    return '"' in chunk or "'" in chunk or _DATEISH.search(chunk) is not None


def _all_missing(col: Any) -> bool:
    if isinstance(col, np.ndarray):
        return bool(np.isnan(col).all())
    return bool(col.isna().all())


#: A plain numeric file named by its path, from this size on, is read by
#: :func:`epid.logs.plain.read_plain` first (about 10 ms/MB, numpy.loadtxt takes about
#: 30 ms/MB, and no pandas) ...
PLAIN_BYTES = 64 << 10
#: ... and, where that one declines it (a comment, CR line ends, long numbers), from this
#: size on by pandas' C parser before numpy.loadtxt (about 5 ms/MB: its import, about
#: 0.25 s, paid back) ...
PANDAS_BYTES = 8 << 20
#: ... and from this size on by pandas' C parser first (logs/plain's 5 ms/MB more pay for
#: pandas' import from about 35 MB on).
BIG_BYTES = 32 << 20


def _loadtxt(source: Any, d: dl.Dialect, ncol: int, comment, skiprows: int):
    """The plain numeric route: the table as a 2-D float64 array (each column
    contiguous), or None when it is not a plain numeric table."""
    if isinstance(source, Path):
        size = _size(source)
        arr = None
        if size < BIG_BYTES and size >= PLAIN_BYTES and comment not in ("#", "%"):
            arr = _read_plain(source, d, ncol, skiprows)
        if arr is None and size >= min(BIG_BYTES, PANDAS_BYTES):
            arr = _read_csv_plain(source, d, ncol, comment, skiprows)
        if arr is not None:
            return arr
    return _numpy_loadtxt(source, d, ncol, comment, skiprows)


def _read_plain(path: Path, d: dl.Dialect, ncol: int, skiprows: int):
    """:func:`epid.logs.plain.read_plain`, or None for the next route to decide: anything
    but digits, points, exponents, signs, the separator and LF or CR LF line ends (a
    comment, a quote, a blank, a CR alone, a missing cell, ``nan``), a line of another
    length, a value beyond the largest double (numpy.loadtxt's route names its line).
    What it reads, it reads as numpy.loadtxt does, bit for bit (both round correctly)."""
    from epid.logs.plain import read_plain

    arr = read_plain(path, skiprows, d.sep, ncol)
    if arr is None or arr.shape[1] != ncol or arr.shape[0] == 0 or not all_finite(arr):
        return None
    return arr


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except OSError:
        return 0


def _read_csv_plain(path: Path, d: dl.Dialect, ncol: int, comment, skiprows: int):
    """A big plain numeric file by pandas' C parser, every cell parsed as float64 (both
    parsers round decimal numbers correctly: the same bits), or None for numpy.loadtxt to
    decide: a cell that is not a number (quotes are not stripped: QUOTE_NONE), a missing
    or non-finite cell (pandas reads ``NA`` or an empty cell as NaN where loadtxt refuses
    them), a short or long line, any warning. What pandas reads with every value finite,
    loadtxt reads the same (or, where it refuses the file, the general route does: a line
    of blanks, a trailing separator), so the arrays are the same."""
    import pandas as pd

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            df = pd.read_csv(
                path,
                sep=r"\s+" if d.sep == "ws" else d.sep,
                engine="c",
                header=None,
                names=list(range(ncol)),
                index_col=False,
                dtype=np.float64,
                quoting=3,  # csv.QUOTE_NONE: a quoted cell is no plain number
                skip_blank_lines=True,
                comment=comment if comment in ("#", "%") else None,
                skiprows=skiprows,
                encoding="utf-8",
                **_exact(pd.__version__),
            )
    except (
        ValueError,
        OverflowError,
        UnicodeDecodeError,
        TypeError,
        Warning,
        pd.errors.ParserError,
    ):
        return None
    if df.shape[1] != ncol or df.shape[0] == 0:
        return None
    arr = df.to_numpy(dtype=np.float64)  # one block: a column-major view of it
    del df
    if not all_finite(arr):
        return None  # NaN (loadtxt refuses "NA", takes "nan") or inf: loadtxt decides
    if not own(arr):
        arr = np.asfortranarray(arr.copy(order="F"))
    return arr


def _exact(version: str) -> dict[str, str]:
    """What makes pandas' C parser round every decimal number correctly, as numpy (and
    Python's float) do: its one converter from pandas 3.1 on; before, the ``round_trip``
    one (the default ``high`` one can be an ulp off on long numbers)."""
    try:
        major, minor = (int(x) for x in version.split(".")[:2])
    except ValueError:
        return {"float_precision": "round_trip"}
    return {} if (major, minor) >= (3, 1) else {"float_precision": "round_trip"}


def _numpy_loadtxt(source: Any, d: dl.Dialect, ncol: int, comment, skiprows: int):
    """numpy.loadtxt of a plain numeric table, or None when it is not one."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            arr = np.loadtxt(
                source,
                delimiter=None if d.sep == "ws" else d.sep,
                comments=comment if comment in ("#", "%") else None,
                skiprows=skiprows,
                dtype=np.float64,
                ndmin=2,
                encoding="utf-8" if isinstance(source, Path) else None,
            )
    except (ValueError, UserWarning, OverflowError, UnicodeDecodeError, TypeError):
        return None
    if arr.shape[1] != ncol or arr.shape[0] == 0:
        return None
    if not all_finite(arr) and np.isinf(arr).any():
        return None  # the slow route finds the line
    return arr


def _pandas(table: Table, source: Any, ncol: int, comment, skiprows: int, more: bool):
    """The columns by pandas (every pandas warning is a DataError)."""
    import pandas as pd

    d = table.dialect
    path = table.path
    if d.datetime_split:
        kw: dict[str, Any] = {"sep": r"\s+(?!\d{1,2}:\d{2})", "engine": "python"}
    else:
        kw = {"sep": r"\s+" if d.sep == "ws" else d.sep, "engine": "c"}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a pandas warning is a message for the user
            warnings.simplefilter("ignore", pd.errors.DtypeWarning)  # (checked first)
            df = pd.read_csv(
                source,
                decimal=d.decimal,
                header=None,
                names=list(range(ncol)),
                index_col=False,
                skip_blank_lines=True,
                comment=comment if comment in ("#", "%") else None,
                skiprows=skiprows,
                encoding="utf-8" if isinstance(source, Path) else None,
                **kw,
            )
    except pd.errors.EmptyDataError:
        if more:
            raise _Retry from None
        raise DataError(f"{path}: no data rows; the log is empty") from None
    except (pd.errors.ParserError, ValueError, OverflowError, Warning) as exc:
        if more:
            raise _Retry from None  # Latin-1 after the head, a bad line: the slow path
        long = table.first_long_line(ncol)
        if long is not None:
            raise DataError(
                f"{path}: line {long[0]} has {long[1]} fields where the table has {ncol}; "
                "fix or delete that line"
            ) from None
        msg = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: cannot parse the table ({msg})") from None
    if len(df) == 0 and more:
        raise _Retry
    return [df[k] for k in range(df.shape[1])], len(df)
