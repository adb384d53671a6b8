"""read_log: the columns a command needs, found by role, converted to SI and validated."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from epid.errors import DataError, EpidWarning
from epid.logs import roles as R
from epid.logs.columns import column_unit, convert, find_column, missing_columns
from epid.logs.table import Table, all_finite, datetimes, parse, values
from epid.logs.truncated import check_truncated

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from epid.params import Transducer

# convert comes from .columns; it is part of what read_log offers
__all__ = ["Log", "read_log", "read_table", "convert", "MAX_GAP_FILL", "MAX_TIME"]

#: Missing values in a row (per column) that are still filled; a longer run is an error.
MAX_GAP_FILL = 3
#: The largest time accepted, s (3000 years: beyond it the column holds no times).
MAX_TIME = 1e11


@dataclass(frozen=True, eq=False)
class Log:
    """A validated log: time and the requested roles, in SI units (or raw).

    Attributes
    ----------
    path : Path
        The file read.
    t : ndarray, s
        Sample times, float64, strictly increasing (not shifted to start at 0; a
        date-time column: seconds since its first time stamp, ``t_origin``).
    data : dict[str, ndarray]
        Role -> values, converted to SI (V, Pa, m, N) or left as they are (``raw``).
    units : dict[str, str]
        Role -> ``"s"``, ``"V"``, ``"Pa"``, ``"m"``, ``"N"`` or ``"raw"`` (``t`` included).
    columns : dict[str, str]
        Role -> the column's header, or ``"column N"`` (0-based) in a file without one.
    labels : dict[str, str]
        Role -> the unit to show: the SI unit, or for a raw column the unit its header
        names (``"%"``, ``"degF"``), else ``"raw"``.
    defaulted : tuple of str
        Roles whose unit was assumed (no unit in the header, none given).
    t_origin : str or None
        The date-time of t = 0 for a date-time column.
    read_units : dict[str, str]
        Role -> the canonical unit the column was read in (``"ms"``, ``"bar"``, ``"V"``),
        for converting a value given in the column's unit (:func:`convert`).
    before : dict[str, float]
        Role (of ``repeats``) -> its value, converted like the column, in the first row
        when the first two rows share their time stamp and that role changes between
        them: the command before a log that starts at its step (fit-step takes it as
        ``--u-before``).
    """

    path: Path
    t: np.ndarray
    data: dict[str, np.ndarray]
    units: dict[str, str]
    columns: dict[str, str]
    labels: dict[str, str] = field(default_factory=dict)
    defaulted: tuple[str, ...] = ()
    t_origin: str | None = None
    read_units: dict[str, str] = field(default_factory=dict)
    before: dict[str, float] = field(default_factory=dict)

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


def read_table(path: Path) -> pandas.DataFrame:
    """The sniffed raw table: every column as float64, named by the header.

    Parameters
    ----------
    path
        A CSV-like text file (see :mod:`epid.logs` for the dialects).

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

    table = parse(Path(path))
    names = table.names if table.has_header else [str(k) for k in range(table.ncol)]
    out = pd.DataFrame(
        {name: values(table, k) for k, name in enumerate(names)}, columns=names, copy=False
    )
    d = table.dialect
    out.attrs.update(
        path=str(table.path),
        has_header=table.has_header,
        sep="whitespace" if d.sep == "ws" else d.sep,
        decimal=d.decimal,
    )
    return out


# ------------------------------------------------------------------------ missing values


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the runs of True in ``mask``, stop exclusive."""
    if not mask.any():
        return []
    d = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _fmt_lines(table: Table, rows: list[int]) -> str:
    lines = table.lines_of(rows)
    return ", ".join(str(n) for n in lines[:8]) + (", ..." if len(lines) > 8 else "")


def _fill_missing(table: Table, cols: dict[str, int], raw: dict[str, np.ndarray]) -> range:
    """Fill short interior NaN runs, cut short ones at the ends; return the kept rows."""
    n = next(iter(raw.values())).shape[0]
    lo, hi = 0, n  # rows kept: lo..hi-1
    filled: list[tuple[str, list[int]]] = []
    gaps = [r for r, v in raw.items() if not all_finite(v)]
    for role in gaps:
        for a, b in _runs(np.isnan(raw[role])):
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
    for role in sorted(raw, key=lambda r: r != "t"):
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


# ------------------------------------------------------------------------------ read_log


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
    sample_time: float | None = None,
    repeats: Sequence[str] = (),
    free_units: Sequence[str] = (),
    t_range: tuple[float | None, float | None] | None = None,
) -> Log:
    """Read a log and return the columns of the given roles in SI units.

    Parameters
    ----------
    path
        The log file (any dialect of :mod:`epid.logs`).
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
        The line ``p = gain * u_p + offset`` (Eq. 9) for pressure columns in V (the
        project's ``[transducer]``); needed only when such a column is read.
    K_m : float, V/m
        Gain of the position measurement, for a position column in V (the project's);
        needed only when such a column is read.
    min_rows
        The fewest samples accepted (after the crop).
    sample_time : float, s
        The sampling interval of a log without a time column: t = k * sample_time (a
        time column is then not read).
    repeats
        Roles (the command) whose change explains a repeated time stamp: two rows at the
        same time, before and after a command change, become one row (the later row's
        values of these roles, the mean of both rows' other values).
    free_units
        Roles whose header may name a unit outside the role's kind (``Q1 [%]``,
        ``T [degF]``): read as raw, the unit kept in ``Log.labels``.
    t_range
        (from, to) in s of the log's time: only the rows inside are kept (None: open).

    Returns
    -------
    Log
        Time in s (strictly increasing) and ``data[role]`` in V, Pa, m, N or raw.

    Raises
    ------
    DataError
        With one line naming the file and the column or line: missing or empty file,
        no column for one or several roles (all named at once), a non-numeric cell,
        time not increasing or repeated, more than 3 missing values in a row, fewer than
        ``min_rows`` samples, an unknown unit, times beyond ``MAX_TIME``.
    """
    path = Path(path)
    columns = dict(columns or {})
    units = dict(units or {})
    wanted = _wanted(roles, optional, columns, units, sample_time)
    table = parse(path)
    check_truncated(table)  # a last line cut off (issue 23): before its NaNs are cut
    cols = _find_columns(table, wanted, roles, optional, columns)
    if not cols:  # every role optional and none found (no command asks so; a caller might)
        looked = ", ".join(f"'{r}'" for r in optional) or "none asked for"
        raise DataError(f"{path}: no column read (optional roles: {looked}); name the "
                        "columns in a header row, or give them by index")  # fmt: skip
    spec = {
        r: column_unit(table, r, k, units.get(r), r in set(free_units)) for r, k in cols.items()
    }
    raw, t_origin = _raw(table, cols, spec)
    unit_of = {r: s[0] for r, s in spec.items()}
    rows: range | np.ndarray = _fill_missing(table, cols, raw)  # each sample's table row
    before_raw: dict[str, float] = {}
    if "t" in cols and repeats:
        rows = _merge_repeats(table, raw, rows, cols, [r for r in repeats if r in raw], before_raw)
    t = _time(table, raw, rows, cols, unit_of, sample_time)
    data, out_units, labels = _converted(raw, cols, spec, transducer, K_m, sample_time)
    before = {
        r: float(convert(np.array([v]), r, unit_of[r], transducer, K_m)[0][0])
        for r, v in before_raw.items()
    }
    if t_range is not None:
        if t_range[0] is not None and t_range[0] > t[0]:
            before = {}  # the crop starts later: the first row is not the log's start
        t, data = _crop(path, t, data, t_range)
    _check_rows(path, t.size, min_rows, t_range)
    return Log(
        path=path,
        t=np.ascontiguousarray(t, dtype=np.float64),
        data=data,
        units=out_units,
        columns=_column_names(table, cols, sample_time),
        labels=labels,
        defaulted=tuple(r for r, s in spec.items() if s[2]),
        t_origin=t_origin,
        read_units=dict(unit_of),
        before=before,
    )


def _wanted(roles, optional, columns, units, sample_time) -> list[str]:
    """The roles to read, time first (not with a sample time); unknown roles refused."""
    wanted = ["t"] + [r for r in roles if r != "t"]
    wanted += [r for r in optional if r not in wanted]
    for role in [*wanted, *columns, *units]:
        if role not in R.ROLES:
            raise DataError(f"unknown role '{role}'; known roles: {', '.join(R.ROLES)}")
    if sample_time is not None:
        if not (math.isfinite(sample_time) and sample_time > 0):
            raise DataError(f"the sample time {sample_time!r} s must be positive")
        wanted.remove("t")
    return wanted


def _find_columns(table: Table, wanted, roles, optional, columns) -> dict[str, int]:
    """Role -> column index, in the order of ``wanted``; every required role missing is
    named in one error."""
    # a role only in `optional` may be absent; so may the time when "t" is optional
    # (a calibration table has none): then t is the row number, unit "raw"
    required = set(wanted) - (set(optional) - set(roles))
    cols: dict[str, int] = {}
    used: set[int] = set()
    missing: list[str] = []
    # explicit columns first, so that names found automatically do not take them
    for role in sorted(wanted, key=lambda r: r not in columns):
        k = find_column(table, role, columns.get(role), used)
        if k is not None:
            cols[role] = k
            used.add(k)
        elif role in required:
            missing.append(role)
    if missing:
        raise missing_columns(table, [r for r in wanted if r in missing])
    return {r: cols[r] for r in wanted if r in cols}


def _raw(
    table: Table, cols: dict[str, int], spec: dict
) -> tuple[dict[str, np.ndarray], str | None]:
    """Each role's values as read (a date-time column in s since its first time stamp,
    ``spec["t"]`` then set to s), and that first time stamp."""
    t_origin = None
    raw: dict[str, np.ndarray] = {}
    for r, k in cols.items():
        if r == "t":
            dt = datetimes(table, k)
            if dt is not None:
                raw[r], t_origin = dt
                spec["t"] = ("s", "s", False)
                continue
        raw[r] = values(table, k)
    return raw, t_origin


def _time(table: Table, raw, rows, cols, unit_of, sample_time) -> np.ndarray:
    """The time in s, checked; without a time column the row number (times the sample time)."""
    if "t" not in cols:
        h = 1.0 if sample_time is None else float(sample_time)
        return np.arange(len(rows), dtype=np.float64) * h
    t = _check_time(table, raw["t"], rows, cols["t"])
    t, _ = convert(t, "t", unit_of["t"])
    _check_time_range(table, t, cols["t"])
    return t


def _converted(raw, cols, spec, transducer, K_m, sample_time):
    """Each role but time converted to SI (in place), its unit and its label."""
    data: dict[str, np.ndarray] = {}
    out_units = {"t": "s" if ("t" in cols or sample_time is not None) else "raw"}
    labels = {"t": out_units["t"]}
    for role in cols:
        if role == "t":
            continue
        vals, unit = convert(raw[role], role, spec[role][0], transducer, K_m, inplace=True)
        data[role] = np.ascontiguousarray(vals, dtype=np.float64)
        out_units[role] = unit
        labels[role] = unit if unit != "raw" else spec[role][1]
    return data, out_units, labels


def _check_rows(path: Path, n: int, min_rows: int, t_range) -> None:
    n_min = max(int(min_rows), 1)
    if n < n_min:
        raise DataError(
            f"{path}: only {n} samples"
            + (" in the time range given" if t_range is not None else "")
            + f"; at least {n_min} are needed, record a longer log"
        )


def _column_names(table: Table, cols: dict[str, int], sample_time) -> dict[str, str]:
    names = {r: table.label(k) for r, k in cols.items()}
    if "t" not in cols:
        names = {"t": "row number" if sample_time is None else f"row x {sample_time:g} s", **names}
    return names


def _crop(path, t, data, t_range):
    lo, hi = t_range
    a = 0 if lo is None else int(np.searchsorted(t, lo, side="left"))
    b = t.size if hi is None else int(np.searchsorted(t, hi, side="right"))
    if a >= b:
        raise DataError(
            f"{path}: no sample between {lo if lo is not None else '-inf'} and "
            f"{hi if hi is not None else 'inf'} s; the log runs from {t[0]:g} to {t[-1]:g} s"
        )
    return t[a:b], {r: v[a:b] for r, v in data.items()}


def _merge_repeats(table, raw, rows, cols, by, before) -> range | np.ndarray:
    """Rows at a repeated time where a role of ``by`` changes become the later row.

    A repeat in the first two rows has no sample before it that holds the old command
    (mid-log the previous sample does): the first row's values of ``by`` go into
    ``before`` (the log starts at its step from there), so it fits as a mid-log repeat
    does instead of leaving a log without a step.
    """
    t = raw["t"]
    dup = np.flatnonzero(t[1:] == t[:-1])
    if dup.size == 0 or not by:
        return rows
    changed = np.zeros(dup.size, dtype=bool)
    for r in by:
        changed |= raw[r][dup + 1] != raw[r][dup]
    merge = dup[changed]
    if merge.size == 0:
        return rows
    if merge[0] == 0:
        before.update({r: float(raw[r][0]) for r in by})
    for r, v in raw.items():
        if r not in by and r != "t":
            v[merge + 1] = 0.5 * (v[merge] + v[merge + 1])
    keep = np.ones(t.size, dtype=bool)
    keep[merge] = False
    lines = table.lines_of([int(rows[i + 1]) for i in merge[:8].tolist()])
    warnings.warn(
        f"{table.path}: {merge.size} time stamp(s) repeat where the command changes (line "
        f"{', '.join(map(str, lines))}{', ...' if merge.size > 8 else ''}): each pair is one "
        "sample, with the new command from that time on"
        + (" (the first row's command is the one before the log)" if merge[0] == 0 else ""),
        EpidWarning,
        stacklevel=3,
    )
    for r in list(raw):
        raw[r] = raw[r][keep]
    return np.asarray(rows)[keep]


def _check_time(table: Table, t_raw: np.ndarray, rows, k: int) -> np.ndarray:
    """``t_raw`` if strictly increasing, else a DataError naming the first bad line."""
    path = table.path
    with np.errstate(all="ignore"):
        ok = (t_raw[1:] > t_raw[:-1]).all()
    if ok:
        return t_raw
    bad = np.flatnonzero(~(t_raw[1:] > t_raw[:-1]))
    i = int(bad[0])
    l1, l2 = table.lines_of([int(rows[i]), int(rows[i + 1])])
    name = table.quoted(k)
    if t_raw[i + 1] == t_raw[i]:
        raise DataError(
            f"{path}: time repeats on line {l2} ({name} = {t_raw[i + 1]:g}, as on "
            f"line {l1}); remove the repeated rows"
        )
    raise DataError(
        f"{path}: time goes back on line {l2} ({name} = {t_raw[i + 1]:g} after "
        f"{t_raw[i]:g} on line {l1}); the time must increase, sort the rows or split the log"
    )


def _check_time_range(table: Table, t: np.ndarray, k: int) -> None:
    big = max(abs(float(t[0])), abs(float(t[-1])))
    if not big <= MAX_TIME or not math.isfinite(float(t[-1] - t[0])):
        raise DataError(
            f"{table.path}: {table.quoted(k)} holds times up to {big:.3g} s, which are no "
            f"times of a log (more than {MAX_TIME:.0e} s); check the time column "
            "(--time-col) and its unit (--time-unit)"
        )
