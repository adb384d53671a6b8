"""Which column holds each role, in which unit, and the conversion to SI."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from epid.errors import DataError, EpidWarning
from epid.logs import roles as R
from epid.logs.table import Table

if TYPE_CHECKING:  # pragma: no cover
    from epid.params import Transducer

__all__ = ["find_column", "missing_columns", "column_unit", "convert"]


def find_column(table: Table, role: str, given: str | int | None, used: set[int]) -> int | None:
    """The 0-based index of the column for ``role``; None when it is not found by name.

    Parameters
    ----------
    table : Table
        The parsed log.
    role : str
        A role of :data:`epid.logs.roles.ROLES` (``"t"``, ``"p_ref"``, ...).
    given : str | int | None
        The column the caller names: a header (matched without case, or by its base name
        when one header alone has it), or a 0-based index (an int or its text); None: look
        for the role's names and fallbacks among the headers.
    used : set[int]
        Indices already taken by other roles, skipped when looking by name.

    Returns
    -------
    int | None
        The column's index; None when ``given`` is None and no free header names the role.

    Raises
    ------
    DataError
        ``given`` is a bool, names no column (or several), or is an index out of range.
    """
    ncol = table.ncol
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
                base = R.split_header(text)[0]
                hits = [k for k, n in enumerate(table.names) if R.split_header(n)[0] == base]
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
        bases = [R.split_header(n)[0] for n in table.names]
        spec = R.ROLES[role]
        for alias in spec.names + spec.fallback:
            for k, b in enumerate(bases):
                if b == alias and k not in used:
                    return k
    return None


def missing_columns(table: Table, missing: list[str]) -> DataError:
    """One error for every role without a column, with a ``--col`` line to paste.

    Parameters
    ----------
    table : Table
        The parsed log (its path, header and column count go into the message).
    missing : list[str]
        The roles without a column (at least one).

    Returns
    -------
    DataError
        The error to raise (not raised here): one role, or all of them in one message.
    """
    path, ncol = table.path, table.ncol
    if len(missing) == 1:
        role = missing[0]
        what = R.ROLES[role].what
        if not table.has_header:
            hint = R.col_hint(role) + (" N" if role in R._OPTION else "")
            return DataError(
                f"{path}: the file has no header row ({ncol} columns found); give the "
                f"column for role '{role}' ({what}) by 0-based index with {hint}"
            )
        return DataError(
            f"{path}: no column for role '{role}' ({what}); columns found: "
            f"{', '.join(table.names)}; name one with {R.col_hint(role)}"
            + (" (fit-step: or give --sample-time S for a log without one)" if role == "t" else "")
        )
    listed = ", ".join(f"'{r}' ({R.ROLES[r].what})" for r in missing)
    if not table.has_header:
        paste = " ".join(f"--col {r}=N" for r in missing)
        return DataError(
            f"{path}: the file has no header row ({ncol} columns found); give the columns "
            f"for roles {listed} by 0-based index: {paste}"
        )
    paste = " ".join(f"--col {r}=NAME" for r in missing)
    return DataError(
        f"{path}: no columns for roles {listed}; columns found: {', '.join(table.names)}; "
        f"name them with {paste}"
    )


def column_unit(
    table: Table, role: str, k: int, override: str | None, free: bool
) -> tuple[str, str, bool]:
    """(canonical unit, the unit to show, assumed) of column ``k`` read as ``role``.

    ``free``: a unit outside the role's kind *in the header* (``Q1 [%]``, ``T [degF]``) is
    read as raw, shown as written. A unit *given* (``override``: an option, the project's
    ``[columns]``) must be one of the kind's (:data:`epid.logs.roles.UNITS`): a typo
    (``bars``) is refused rather than read as raw, which would change the fit; ``raw``
    stands for any other. A given unit that contradicts the header's (``--pressure-unit
    bar`` on ``p_ref [MPa]``) is used, with an :class:`~epid.errors.EpidWarning` naming
    both (the header may be wrong; the option is the later word); not when the header's
    name is another role's (a column mapped to this role on purpose).

    Parameters
    ----------
    table : Table
        The parsed log.
    role : str
        The role the column is read as (its kind sets the accepted units).
    k : int
        0-based index of the column.
    override : str | None
        A unit given by the caller; None: the header's unit, else the role's default (V
        for a pressure column named like a voltage).
    free : bool
        Read a header unit outside the role's kind as raw instead of refusing it.

    Returns
    -------
    tuple[str, str, bool]
        The canonical unit (``"raw"`` for a free one), the unit as shown, and whether it was
        assumed (the header gives none).

    Raises
    ------
    DataError
        ``override`` is not a unit of the role's kind, or (not ``free``) the header's is not.
    """
    spec = R.ROLES[role]
    allowed = R.UNITS[spec.kind]
    base, text = R.split_header(table.names[k]) if table.has_header else ("", None)
    if override is not None:
        unit = R.canonical_unit(str(override))
        if unit is None or unit not in allowed:
            raise DataError(
                f"{table.path}: unknown unit '{override}' for role '{role}' "
                f"({spec.what}); known units: {R.known_units(spec.kind)} (raw for any other)"
            )
        said = R.canonical_unit(text) if text else None
        # a header that names another role (u_p [V] taken as p_ref: the columns swapped
        # on purpose) describes that role's quantity, not this one's
        other = base in R.all_names() and base not in spec.names + spec.fallback
        if said in allowed and said != unit and unit != "raw" and not other:
            warnings.warn(
                f"{table.path}: {table.quoted(k)} (role '{role}') says {said} in its header, "
                f"but {unit} was given (an option or the project's [columns]): read in "
                f"{unit}; if the header is right, drop that unit",
                EpidWarning,
                stacklevel=4,
            )
        return unit, unit, False
    if text is None or not text.strip():
        if spec.kind == "pressure" and base in R.voltage_names():
            return "V", "V", True
        return spec.default_unit, spec.default_unit, True
    unit = R.canonical_unit(text)
    if unit is None or unit not in allowed:
        if free:
            return "raw", text.strip(), False
        raise DataError(
            f"{table.path}: {table.quoted(k)} (role '{role}') has unit '{text}', "
            f"which is not a unit of {spec.what}; known units: {R.known_units(spec.kind)}; "
            f"give the unit with --unit {role}=UNIT (or raw)"
        )
    return unit, unit, False


def convert(
    values: np.ndarray | float,
    role: str,
    unit: str,
    transducer: Transducer | None = None,
    K_m: float | None = None,
    inplace: bool = False,
):
    """``values`` of ``role`` in ``unit`` converted to SI units, and the SI unit.

    A pressure in V goes through the transducer line ``p = gain * u_p + offset`` (Eq. 9), a
    position in V through ``x = u / K_m``, both given by the caller (the project's: logs
    builds no defaults; a DataError when one is needed and not given); ``raw`` is unchanged.
    ``inplace`` overwrites ``values`` (an array the caller owns).

    Parameters
    ----------
    values : numpy.ndarray | float
        The column's values in ``unit``.
    role : str
        The role they are read as (its kind picks the conversion).
    unit : str
        A canonical unit (:func:`epid.logs.roles.canonical_unit`), or ``"raw"``.
    transducer : Transducer | None
        The pressure transducer line (gain in Pa/V, offset in Pa); needed only for a
        pressure in V.
    K_m : float | None, V/m
        Gain of the position measurement; needed only for a position in V.
    inplace : bool
        Scale a writeable array in place (pressure in V only) instead of copying it.

    Returns
    -------
    tuple[numpy.ndarray | float, str]
        The values in SI (unchanged for ``raw``) and their unit (``"Pa"``, ``"m"``, ``"s"``,
        ``"V"``, ``"N"`` or ``"raw"``).

    Raises
    ------
    DataError
        A pressure in V without ``transducer``, or a position in V without a positive
        ``K_m``.
    """
    kind = R.ROLES[role].kind
    if unit == "raw":
        return values, "raw"
    if kind == "pressure" and unit == "V":
        if transducer is None:
            raise DataError(
                f"the {R.ROLES[role].what} is in V: converting it needs the transducer line "
                "p = gain * u_p + offset (Eq. 9), which the caller gives (transducer=)"
            )
        if inplace and isinstance(values, np.ndarray) and values.flags.writeable:
            values *= transducer.gain
            values += transducer.offset
            return values, "Pa"
        return transducer.gain * values + transducer.offset, "Pa"
    if kind == "position" and unit == "V":
        if K_m is None:
            raise DataError(
                f"the {R.ROLES[role].what} is in V: converting it needs the gain K_m of the "
                "position measurement, which the caller gives (K_m=)"
            )
        if not K_m > 0:
            raise DataError(f"K_m = {K_m} V/m must be positive to convert a position in V")
        return values / K_m, "m"
    factor = R.unit_factor(unit)
    return (values * factor if factor != 1.0 else values), R.SI[kind]
