"""A parsed table's column as numbers (:func:`values`, :func:`all_finite`) or
date-times (:func:`datetimes`), with the line of a bad cell in its message."""

from __future__ import annotations

import math
import warnings

import numpy as np

from epid.errors import DataError
from epid.logs import dialect as dl
from epid.logs.frame import Table

__all__ = ["all_finite", "datetimes", "own", "values"]


def values(table: Table, k: int) -> np.ndarray:
    """Column ``k`` as float64 (NaN = missing); a non-numeric or infinite cell is an error."""
    s = table.cols[k]
    if isinstance(s, np.ndarray):
        if k in table.handed:
            vals = np.array(s, dtype=np.float64)
        else:
            vals = np.ascontiguousarray(s, dtype=np.float64)
        table.handed.add(k)
        return _check_inf(table, k, vals)
    import pandas as pd

    kind = s.dtype.kind
    if kind in "fiu":
        vals = s.to_numpy(dtype=np.float64)
        if k in table.handed or not own(vals):
            vals = vals.copy()
        table.handed.add(k)
    else:
        txt = s.astype("string").str.strip()
        if table.dialect.decimal == ",":
            txt = txt.str.replace(",", ".", regex=False)
        num = pd.to_numeric(txt, errors="coerce")
        vals = np.asarray(num.to_numpy(dtype=np.float64, na_value=np.nan), dtype=np.float64)
        blank = (s.isna() | (txt == "").fillna(True)).to_numpy(dtype=bool)
        bad = np.flatnonzero(np.isnan(vals) & ~blank)
        if bad.size and table.dialect.decimal == "." and table.dialect.sep != ",":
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
    return _check_inf(table, k, vals)


def all_finite(vals: np.ndarray) -> bool:
    """Every value finite, by one sum (False may still mean finite: a sum that overflows,
    values near 1e308; check those exactly). No numpy warning for an overflow."""
    with np.errstate(over="ignore", invalid="ignore"):
        return math.isfinite(float(vals.sum()))


def _check_inf(table: Table, k: int, vals: np.ndarray) -> np.ndarray:
    inf = np.flatnonzero(np.isinf(vals)) if not all_finite(vals) else vals[:0]
    if inf.size:
        r = int(inf[0])
        raise DataError(
            f"{table.path}: line {table.line_of(r)}, {table.quoted(k)}: "
            "the value is infinite or too large; fix the cell or delete the line"
        )
    return vals


def datetimes(table: Table, k: int) -> tuple[np.ndarray, str] | None:
    """Column ``k`` as seconds since its first date-time, and that first one as text;
    None when the column is not ISO date-times."""
    s = table.cols[k]
    if isinstance(s, np.ndarray) or s.dtype.kind in "fiub":
        return None
    txt = s.astype("string").str.strip()
    first = txt.dropna()
    if first.empty or not dl.DATETIME.match(str(first.iloc[0])):
        return None
    import pandas as pd

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # times with a UTC offset are taken in UTC (offsets may differ, as across a
            # change of summer time); the seconds between them are what counts
            zoned = bool(txt.str.contains(r":\d\d(?:[.,]\d+)?(?:Z|[+-]\d\d(?::?\d\d)?)$").any())
            dt = pd.to_datetime(txt.str.replace(",", ".", regex=False), format="ISO8601",
                                utc=zoned)  # fmt: skip
    except (ValueError, TypeError):
        bad = next(
            (i for i, v in enumerate(txt.tolist()) if v and not dl.DATETIME.match(str(v))), 0
        )
        raise DataError(
            f"{table.path}: line {table.line_of(bad)}, {table.quoted(k)}: '{txt.iloc[bad]}' is "
            "not an ISO date-time (YYYY-MM-DD hh:mm:ss); fix the cell or delete the line"
        ) from None
    ns = dt.to_numpy(dtype="datetime64[ns]")
    valid = ~np.isnat(ns)
    if not valid.any():
        return None
    i0 = int(np.argmax(valid))
    secs = np.full(ns.size, np.nan)
    secs[valid] = (ns[valid] - ns[i0]).astype(np.int64) / 1e9
    return secs, str(dt.iloc[i0])


def own(vals: np.ndarray) -> bool:
    """Make pandas' read-only view of a column writable for the Log (the DataFrame is
    this module's and dropped after reading).

    Parameters
    ----------
    vals : numpy.ndarray
        A column as parsed.

    Returns
    -------
    bool
        True when ``vals`` is writable now; False when it cannot be made so (copy it).
    """
    if vals.flags.writeable:
        return True
    try:
        vals.flags.writeable = True
    except ValueError:
        return False
    return True
