"""The roles a log column can play, the units each accepts, and how headers name them.

This is the public role mapping: :data:`ROLES` (role -> :class:`Role`), :data:`UNITS`
(kind -> accepted units) and :func:`canonical_unit`. To add a role (a new sensor), add one
:class:`Role` entry to :data:`ROLES`; every lookup below reads the table when called.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

__all__ = [
    "ROLES",
    "UNITS",
    "Role",
    "VALVE_A",
    "canonical_unit",
    "col_hint",
    "known_units",
    "split_header",
    "unit_factor",
    "with_valve_a",
]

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

#: kind -> SI unit of the converted values
SI = {"time": "s", "voltage": "V", "pressure": "Pa", "position": "m", "force": "N"}


@dataclass(frozen=True)
class Role:
    """What a column of a role holds.

    Attributes
    ----------
    kind : str
        A key of :data:`UNITS` (``"time"``, ``"voltage"``, ``"pressure"``, ...).
    names : tuple of str
        Base names (lower case) that a header may use, by priority.
    default_unit : str
        The unit of a column whose header names none.
    what : str
        Words for messages ("command voltage").
    fallback : tuple of str
        Names tried last, when none of ``names`` is there.
    """

    kind: str
    names: tuple[str, ...]
    default_unit: str
    what: str
    fallback: tuple[str, ...] = ()


_A = ("p_a", "pa", "up_a", "upa", "u_pa", "u_p_a")
_B = ("p_b", "pb", "up_b", "upb", "u_pb", "u_p_b")

#: Every role a log column can play: its kind, the names it is found by, its default unit.
#: ``u`` and ``p`` fall back on valve A's columns (``u_A``, ``p_A``/``up_A``) so that a
#: one-valve step logged by the simulator reads without options; ``Log.columns`` says
#: which column was taken.
ROLES: dict[str, Role] = {
    "t": Role(
        "time", ("t", "time", "zeit", "timestamp", "time_stamp", "datetime", "date"), "s", "time"
    ),  # fmt: skip
    "u": Role(
        "voltage",
        ("u", "command", "cmd", "input", "voltage", "u_cmd", "u_in"),
        "V",
        "command voltage",
        fallback=("u_a", "ua"),
    ),
    "u_A": Role("voltage", ("u_a", "ua", "u_cmd_a"), "V", "command voltage of valve A"),
    "u_B": Role("voltage", ("u_b", "ub", "u_cmd_b"), "V", "command voltage of valve B"),
    "p": Role(
        "pressure",
        ("p", "pressure", "output", "y", "up", "u_p"),
        "MPa",
        "output pressure",
        fallback=_A,
    ),  # fmt: skip
    "p_A": Role("pressure", _A, "MPa", "pressure in chamber A"),
    "p_B": Role("pressure", _B, "MPa", "pressure in chamber B"),
    "u_p": Role(
        "voltage",
        ("u_p", "up", "transducer", "transducer_voltage", "u_transducer"),
        "V",
        "transducer voltage",
    ),
    "p_ref": Role(
        "pressure", ("p_ref", "pref", "reference", "p_reference", "p"), "MPa", "reference pressure"
    ),
    "x": Role("position", ("x", "position", "pos", "s"), "m", "position"),
    "F": Role("force", ("f", "force", "load", "f_load"), "N", "force"),
}

#: The unqualified roles and valve A's: one and the same column of a one-valve log. A
#: column map (``[columns]``, ``--col``, a manifest's ``columns``) that names one of a pair
#: names the other too (:func:`with_valve_a`), as the names do (``u`` falls back on the
#: names of ``u_A``).
VALVE_A = {"u": "u_A", "p": "p_A"}


def with_valve_a(
    columns: Mapping[str, str | int], units: Mapping[str, str]
) -> tuple[dict[str, str | int], dict[str, str], frozenset[str]]:
    """A column map with each role of :data:`VALVE_A` filled from its counterpart.

    Parameters
    ----------
    columns
        Role -> column name or index, of one source (the project's map, or ``--col``).
    units
        Role -> unit, of the same source.

    Returns
    -------
    columns, units, added
        The map with ``u`` <- ``u_A``, ``u_A`` <- ``u``, ``p`` <- ``p_A``, ``p_A`` <- ``p``
        where one of a pair is mapped and the other is not (its unit goes with it when
        the other has none of its own), and the roles so added.
    """
    cols, unts = dict(columns), dict(units)
    added: set[str] = set()
    for a, b in [*VALVE_A.items(), *((b, a) for a, b in VALVE_A.items())]:
        if a not in columns and b in columns:
            cols[a] = columns[b]
            added.add(a)
            if a not in units and b in units:
                unts[a] = units[b]
    return cols, unts, frozenset(added)


# options that name a role's column, for the hints in messages (see epid.cli.logopts)
_OPTION = {"t": "--time-col", "u": "--input-col", "p": "--output-col"}


def voltage_names() -> frozenset[str]:
    """Base names that mean a voltage: a pressure found under one of these defaults to V."""
    return frozenset(ROLES["u_p"].names + _A[2:] + _B[2:] + ("voltage",))


def all_names() -> frozenset[str]:
    return frozenset(n for r in ROLES.values() for n in r.names)


def col_hint(role: str) -> str:
    """The option that names the column of ``role``.

    Parameters
    ----------
    role : str
        A role of :data:`ROLES`.

    Returns
    -------
    str
        The option's text, e.g. ``--col t=NAME`` (or the role's own option when it has one).
    """
    return _OPTION.get(role, f"--col {role}=NAME")


def canonical_unit(text: str) -> str | None:
    """The canonical spelling of a unit (``"msec"`` -> ``"ms"``), None if unknown.

    Parameters
    ----------
    text : str
        A unit as written (case and surrounding blanks ignored).

    Returns
    -------
    str | None
        The canonical unit, or None for a spelling not known.
    """
    return _UNIT_SPELLINGS.get(text.strip().lower())


def unit_factor(unit: str) -> float:
    """Factor from a canonical unit to its SI unit (1 for V, raw).

    Parameters
    ----------
    unit : str
        A canonical unit (:func:`canonical_unit`); a KeyError for any other.

    Returns
    -------
    float
        The factor: SI value = factor * value (e.g. 1e5 for bar, 1e-3 for ms and mm).
    """
    return _UNIT_FACTORS[unit][1]


def known_units(kind: str) -> str:
    """The units accepted for a kind, listed for a message.

    Parameters
    ----------
    kind : str
        A kind of :data:`UNITS` (``"time"``, ``"pressure"``, ...).

    Returns
    -------
    str
        The canonical units, comma-separated.
    """
    return ", ".join(UNITS[kind])


def norm_name(text: str) -> str:
    return re.sub(r"[\s\-]+", "_", text.strip().strip("\"'").strip()).lower()


_BRACKET = re.compile(r"^(?P<base>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")
_SLASH = re.compile(r"^(?P<base>[^/]+?)\s*/\s*(?P<unit>[^/\s]+)$")


def split_header(name: str) -> tuple[str, str | None]:
    """Base name (normalised, lower case) and unit text (or None) of a column header.

    Parameters
    ----------
    name : str
        A header as written: ``p_ref [MPa]``, ``p_ref (bar)``, ``t/ms``, ``x_mm``.

    Returns
    -------
    tuple[str, str | None]
        The base name (blanks and dashes as ``_``, lower case) and the unit's text as
        written, None when the header carries no unit.
    """
    text = name.strip().strip("\"'").strip()
    m = _BRACKET.match(text)
    if m and m.group("base"):
        return norm_name(m.group("base")), m.group("unit").strip()
    base = norm_name(text)
    if base in all_names():
        return base, None
    m = _SLASH.match(text)
    if m and canonical_unit(m.group("unit")):
        return norm_name(m.group("base")), m.group("unit")
    head, sep, tail = base.rpartition("_")
    if sep and head and canonical_unit(tail):
        return head, tail
    return base, None
