"""Typer options that choose a log's columns and units, shared by every command that reads one.

Import-light: no numpy or pandas here; :func:`column_map` imports :mod:`epid.logs` when
called (inside a command function). A command uses them like this::

    def fit_step_cmd(log: Path, time_col: TimeColOpt = None, output_col: OutputColOpt = None,
                     output_unit: OutputUnitOpt = None, col: ColOpt = None, unit: UnitOpt = None):
        from epid.logs import read_log
        opts = column_map(time_col=time_col, output_col=output_col, output_unit=output_unit,
                          col=col, unit=unit)
        data = read_log(log, ["u", "p"], **opts)   # opts = {"columns": {...}, "units": {...}}

A column is given by its header name or by its 0-based index (a value of digits only).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Annotated

import typer

from epid.errors import UsageError

LogArg = Annotated[
    Path, typer.Argument(exists=True, dir_okay=False, readable=True, help="The log file.")
]


def _text_option(flag: str, metavar: str, help: str, kind: type = str) -> object:
    """A column or unit option: ``kind | None``, default None (not given)."""
    return Annotated[kind | None, typer.Option(flag, metavar=metavar, help=help)]


TimeColOpt = _text_option(
    "--time-col",
    "NAME|N",
    "Time column: header name or 0-based index. Default: found by name (t, time, ...).",
)
InputColOpt = _text_option(
    "--input-col",
    "NAME|N",
    "Input (command) column: name or 0-based index. Default: u, command, input, ...",
)
OutputColOpt = _text_option(
    "--output-col",
    "NAME|N",
    "Output (pressure) column: name or 0-based index. Default: p, pressure, output, ...",
)
TimeUnitOpt = _text_option(
    "--time-unit",
    "s|ms",
    "Unit of the time column (also us, min). Default: from the header, else s.",
)
OutputUnitOpt = _text_option(
    "--output-unit",
    "V|Pa|kPa|MPa|bar|raw",
    "Unit of the output column: V is a transducer voltage (converted by the project's "
    "transducer line), raw keeps the numbers. Default: from the header, else MPa.",
)
ColOpt = _text_option(
    "--col",
    "ROLE=NAME|N",
    "Column of a role (t, u, u_A, u_B, p, p_A, p_B, u_p, p_ref, x, F); repeatable.",
    list[str],
)
UnitOpt = _text_option(
    "--unit",
    "ROLE=UNIT",
    "Unit of a role's column, e.g. p=bar, x=mm, t=ms, p=raw; repeatable.",
    list[str],
)
PressureUnitOpt = _text_option(
    "--pressure-unit",
    "MPa|kPa|bar|Pa|psi",
    "Unit of the reference pressure column. Default: from the header, else MPa.",
)
VoltageColOpt = _text_option(
    "--voltage-col",
    "NAME|N",
    "Transducer voltage column: name or 0-based index. Default: u_p, up, ...",
)
PressureColOpt = _text_option(
    "--pressure-col",
    "NAME|N",
    "Reference pressure column: name or 0-based index. Default: p_ref, p, ...",
)

# The named column options a command may declare (epid.cli.identification), by parameter
# name; --col and --unit come with every command that reads a log.
COLUMN_OPTIONS = {
    "time_col": TimeColOpt,
    "input_col": InputColOpt,
    "output_col": OutputColOpt,
    "time_unit": TimeUnitOpt,
    "output_unit": OutputUnitOpt,
    "voltage_col": VoltageColOpt,
    "pressure_col": PressureColOpt,
    "pressure_unit": PressureUnitOpt,
}

# option stem -> role, for column_map's keyword arguments
_STEMS = {"time": "t", "input": "u", "output": "p", "pressure": "p", "voltage": "u_p"}


def _value(text: str) -> str | int:
    text = text.strip()
    return int(text) if text.isdigit() else text


def _pairs(items: Iterable[str] | None, option: str) -> list[tuple[str, str]]:
    out = []
    for item in items or ():
        role, eq, value = str(item).partition("=")
        if not eq or not role.strip() or not value.strip():
            raise UsageError(f"{option} expects ROLE=VALUE, e.g. {option} p=3; got '{item}'")
        out.append((role.strip(), value.strip()))
    return out


def column_map(
    *,
    input_role: str = "u",
    output_role: str = "p",
    col: Iterable[str] | None = None,
    unit: Iterable[str] | None = None,
    free_units: Iterable[str] = (),
    **opts: str | int | None,
) -> dict[str, dict]:
    """Turn the given column and unit options into ``read_log``'s ``columns`` and ``units``.

    Parameters
    ----------
    input_role, output_role
        The roles that ``--input-col`` and ``--output-col`` / ``--output-unit`` (and
        ``pressure_*``) stand for: ``"u"`` and ``"p"`` by default, e.g.
        ``output_role="p_ref"`` for calibrate.
    col, unit
        The repeatable ``--col ROLE=NAME|N`` and ``--unit ROLE=UNIT`` values.
    free_units
        Roles whose unit may be any text (``%``, ``degF``): read as raw, shown as given
        (fit-step's command and output).
    **opts
        ``<stem>_col`` and ``<stem>_unit`` values, None when not given; ``stem`` is
        ``time``, ``input``, ``output``, ``pressure`` or a role name (``x_col``,
        ``u_p_col``). A column of digits only is a 0-based index.

    Returns
    -------
    dict
        ``{"columns": {role: name or index}, "units": {role: unit}}``, to pass on as
        ``read_log(path, roles, **column_map(...))``.

    Raises
    ------
    UsageError
        An unknown role or unit, a ``--col`` / ``--unit`` value without ``=``, or two
        options that set the same role's column or unit to different values
        (``--col u=1 --input-col 3``).
    """
    from epid.logs import ROLES, UNITS, canonical_unit

    stems = dict(_STEMS, input=input_role, output=output_role, pressure=output_role)
    columns: dict[str, str | int] = {}
    units: dict[str, str] = {}
    named: list[tuple[str, str, str, str]] = []  # (col|unit, role, option shown, value)
    given: dict[tuple[str, str], tuple[str, str]] = {}  # (col|unit, role) -> (shown, value)

    def claim(what: str, role: str, shown: str, value: str) -> None:
        """Two options that set the same role's column (or unit) differently: refuse."""
        prev = given.setdefault((what, role), (shown, value))
        if prev[1] != value:
            thing = "column" if what == "col" else "unit"
            raise UsageError(
                f"{prev[0]} and {shown} both set the {thing} of role {role}; give only one"
            )

    for key, value in opts.items():
        if value is None:
            continue
        stem, _, what = key.rpartition("_")
        if what not in ("col", "unit") or not stem:
            raise TypeError(f"column_map() got an unexpected option '{key}'")
        role = stems.get(stem, stem)
        option = f"--{stem.replace('_', '-')}-{what}"
        named.append((what, role, f"{option} {value}", str(value)))
        claim(what, role, f"{option} {value}", str(value))
        if what == "col":
            columns[role] = value if isinstance(value, int) else _value(str(value))
        else:
            units[role] = str(value)
    for role, value in _pairs(col, "--col"):
        named.append(("col", role, f"--col {role}={value}", value))
        claim("col", role, f"--col {role}={value}", value)
        columns[role] = _value(value)
    for role, value in _pairs(unit, "--unit"):
        named.append(("unit", role, f"--unit {role}={value}", value))
        claim("unit", role, f"--unit {role}={value}", value)
        units[role] = value
    for what, role, shown, value in named:
        if role not in ROLES:
            raise UsageError(f"{shown}: unknown role '{role}'; known roles: {', '.join(ROLES)}")
        if what == "unit" and role not in free_units:
            allowed = UNITS[ROLES[role].kind]
            canon = canonical_unit(value)
            if canon is None or canon not in allowed:
                raise UsageError(
                    f"{shown}: unknown unit for {ROLES[role].what}; known units: "
                    f"{', '.join(allowed)}"
                )
    return {"columns": columns, "units": units}
