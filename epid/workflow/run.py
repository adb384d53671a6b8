"""What every identification step of :mod:`epid.workflow` shares: the :class:`Run` it
returns, the reading of a log with the project's column map, and the saving of results.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from epid.errors import DataError
from epid.params import Project
from epid.provenance import with_records

if TYPE_CHECKING:
    from epid.logs import Log

__all__ = ["MEASURED_MAX", "Columns", "Run", "Units", "apply_updates", "is_paper_project"]

Columns = Mapping[str, str | int] | None
Units = Mapping[str, str] | None


ResultT = TypeVar("ResultT")
InfoT = TypeVar("InfoT")


@dataclass(frozen=True)
class Run(Generic[ResultT, InfoT]):
    """A result with the log it came from.

    log : Path
        The log file.
    result : ResultT
        The numerical core's result (``StepFitResult``, ``Calibration``, ``Hysteresis``,
        ``Breakaway``, ``StribeckFit``).
    data : Log
        The :class:`epid.logs.Log` read.
    info : InfoT
        What the command's rendering needs beside the result (:class:`~epid.workflow.step.
        StepInfo`, :class:`~epid.workflow.hysteresis.SweepInfo`,
        :class:`~epid.workflow.friction.ForceInfo`; None for calibrate).
    read : dict[str, float]
        ``{"section.key": value}``: what the function read from the project (set by
        :func:`epid.provenance.records_reads`; ``apply_updates(read=...)`` records it).
    """

    log: Path
    result: ResultT
    data: Log
    info: InfoT
    read: dict[str, float] = field(default_factory=dict)


def _read(log: Path, roles: list[str], optional: list[str] | None = None, *, project: Project,
          columns: Columns, units: Units, **kwargs: Any) -> Log:  # fmt: skip
    """:func:`epid.logs.read_log` with the project's ``[columns]`` map under the given one.

    The given ``columns`` / ``units`` (``--col``, ``--unit``, a manifest's) win over the
    project's. In each map the unqualified roles ``u``, ``p`` and valve A's ``u_A``,
    ``p_A`` stand for each other (:func:`epid.logs.roles.with_valve_a`): a rig's map of
    ``u_A`` serves fit-step, which reads ``u``, and a map of ``u`` serves
    ``hysteresis --valve A``. A project column for an optional role that this log lacks
    is dropped (the map names the rig's columns; not every log has all of them), and so is
    one the project map got from its counterpart; when the log cannot be read without
    that one either, the first error (naming the mapped column) is raised.
    """
    from epid.logs import read_log
    from epid.logs.roles import with_valve_a

    optional = list(optional or [])
    mine, mine_units, derived = with_valve_a(project.columns, project.column_units)
    given, given_units, _ = with_valve_a(columns or {}, units or {})
    cols = {**mine, **given}
    unts = {**mine_units, **given_units}
    soft = [r for r in optional if r in project.columns and r not in given]
    guessed = [r for r in derived if r not in given]
    try:
        return _measured(read_log(log, roles, optional, columns=cols, units=unts, **kwargs))
    except DataError as first:
        if not soft and not guessed:
            raise
        error = first
    for r in [*soft, *guessed]:
        cols.pop(r, None)
    for r in guessed:
        if r not in project.column_units and r not in given_units:
            unts.pop(r, None)
    try:
        return _measured(read_log(log, roles, optional, columns=cols, units=unts, **kwargs))
    except DataError:
        if not guessed:
            raise
        raise error from None


#: The largest magnitude a measured value may have, in SI (Pa, V, m, N) or as it was read
#: (raw): far beyond any drive's, and small enough that the fits' squares and products
#: of such values stay finite (issue 23: a step log near 1e300 crashed fit-step with a
#: NaN deep in the fit, near 1e90 its uncertainty came out NaN).
MEASURED_MAX = 1e30


def _measured(data: Log) -> Log:
    """``data`` when every value of its roles (time aside: :func:`epid.logs.read_log`
    bounds it) is within +/- :data:`MEASURED_MAX`, else a DataError naming the file, the
    column, the time and the value."""
    import numpy as np

    for role, values in data.data.items():
        if values.size and -MEASURED_MAX <= values.min() and values.max() <= MEASURED_MAX:
            continue  # two reductions, no temporaries (0.2 s less on 1e7 rows); NaN: below
        big = np.flatnonzero(np.abs(values) > MEASURED_MAX)
        if big.size:
            k = int(big[0])
            unit = data.labels.get(role, data.units.get(role, ""))
            raise DataError(
                f"{data.path}: column '{data.columns[role]}' gives {role} = "
                f"{float(values[k]):.4g} {unit} at t = {float(data.t[k]):g} s, beyond any "
                f"measurement (|value| <= {MEASURED_MAX:g}); check the column's unit or "
                "fix the cell"
            )
    return data


def is_paper_project(project: Project) -> bool:
    """The project is the paper's rig: its [plant] is Table 1's and no [transducer] value
    was identified. Messages compare with the paper's printed values only then.

    Parameters
    ----------
    project : Project
        The project to test.

    Returns
    -------
    bool
        True when its ``[plant]`` equals the default (Table 1) and no ``transducer.*`` key
        has a source.
    """
    from epid.params import Plant

    return project.plant == Plant() and not any(
        k.startswith("transducer.") for k in project.sources
    )


# ------------------------------------------------------------------------------ saving


def apply_updates(
    project: Project,
    updates: dict[str, dict[str, float]],
    source: str,
    *,
    command: str | None = None,
    read: dict[str, float] | None = None,
) -> Project:
    """The project with every section's values set and their source recorded.

    With ``command`` and ``read`` (a run's ``read``), each updated section also
    gets its ``"section@command"`` record of what was read (:mod:`epid.provenance`), so
    ``epid params --check`` can tell when the values it read change later.

    Parameters
    ----------
    project : Project
        The project to update (not changed: a new one is returned).
    updates : dict[str, dict[str, float]]
        Section -> key -> value in SI, as the ``*_updates`` functions give it.
    source : str
        The ``[sources]`` text of every value set (the command and the log).
    command : str | None
        The command whose read record to add (``"fit-step"`` ...); None: no record.
    read : dict[str, float] | None
        ``{"section.key": value}`` the run read from the project (a :class:`Run`'s ``read``).

    Returns
    -------
    Project
        The project with the values, their sources and (with ``command``) the records.
    """
    for section, values in updates.items():
        project = project.updated(section, values, source=source)
    if command is not None:
        project = with_records(project, updates, command, read)
    return project
