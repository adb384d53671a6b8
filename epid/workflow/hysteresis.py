"""``epid hysteresis``: the valve's static curve from a sweep log, and its save."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from epid.errors import DataError, UsageError
from epid.params import Project
from epid.provenance import records_reads
from epid.workflow.run import Columns, Run, Units, _read

if TYPE_CHECKING:
    from epid.identify.hysteresis import Hysteresis
    from epid.logs import Log

    #: A hysteresis run: the curve and its :class:`SweepInfo`.
    SweepRun = Run[Hysteresis, "SweepInfo"]


__all__ = ["SweepInfo", "hysteresis_file", "hysteresis_updates"]


@dataclass(frozen=True)
class SweepInfo:
    """The roles of the sweep's command and pressure columns (``u``/``p``, ``u_B``/``p_B``)."""

    u_role: str
    p_role: str


def _sweep_roles(data: Log, log: Path, valve: str | None) -> tuple[str, str]:
    """The (command, pressure) roles of the sweep: given by ``valve``, or found.

    Without a valve the log was read for ``u`` and ``p`` (which fall back on valve A's
    columns) and, if present, ``u_B`` and ``p_B``: valve B is taken when its command is the
    one that changes.
    """
    if valve is not None:
        return f"u_{valve}", f"p_{valve}"
    import numpy as np

    b_moves = "u_B" in data and "p_B" in data and np.ptp(data["u_B"]) > 0
    if b_moves and np.ptp(data["u"]) > 0:
        raise UsageError(
            f"{log}: both valves' commands change ({data.columns['u']} and "
            f"{data.columns['u_B']}); choose the swept one with --valve A or --valve B"
        )
    if b_moves:
        return "u_B", "p_B"
    if "p" not in data:
        raise DataError(
            f"{log}: no pressure column for the command {data.columns['u']}; the sweep "
            "needs a pressure (p, p_A/p_B, or transducer voltages up_A/up_B): name it with "
            "--output-col"
        )
    return "u", "p"


@records_reads
def hysteresis_file(
    log: Path,
    project: Project,
    *,
    valve: str | None = None,
    columns: Columns = None,
    units: Units = None,
) -> SweepRun:
    """``epid hysteresis``: the valve's static curve and loop from a 0 -> 5 -> 0 V sweep.

    Parameters
    ----------
    log : Path
        The sweep log: a valve command (V) and its pressure (a pressure column, or a
        transducer voltage converted by the project's ``[transducer]`` line).
    project : Project
        Its ``[columns]`` map and its transducer line.
    valve : str | None
        The valve swept, ``"A"`` or ``"B"`` (reads ``u_A``, ``p_A`` or ``u_B``, ``p_B``);
        None: ``u``, ``p``, or valve B when its command is the one that changes.
    columns : Mapping[str, str | int] | None
        Role -> column (name or 0-based index), over the project's map; None: the project's.
    units : Mapping[str, str] | None
        Role -> unit of its column, over the project's; None: the project's.

    Returns
    -------
    Run
        The :class:`~epid.identify.hysteresis.Hysteresis` (SI: V, Pa) with the log read;
        ``info``: the :class:`SweepInfo` (the roles of the columns used).

    Raises
    ------
    UsageError
        Without ``valve``, both valves' commands change.
    DataError
        The log cannot be read, it has no pressure column, the pressure is not read as a
        pressure or the command not in volts.
    """
    from epid.identify.hysteresis import fit_hysteresis

    tr = project.transducer
    if valve is None:
        data = _read(
            log, ["u"], ["t", "p", "u_B", "p_B"], project=project, columns=columns, units=units,
            transducer=tr,
        )  # fmt: skip
    else:
        roles = [f"u_{valve}", f"p_{valve}"]
        data = _read(log, roles, ["t"], project=project, columns=columns, units=units,
                     transducer=tr)  # fmt: skip
    u_role, p_role = _sweep_roles(data, log, valve)
    if data.units[p_role] != "Pa":
        raise DataError(
            f"{log}: the pressure column {data.columns[p_role]} is read as "
            f"{data.units[p_role]}; the valve curve needs a pressure: give its unit with "
            "--output-unit (V for a transducer voltage, MPa, bar, ...)"
        )
    if data.units[u_role] != "V":
        raise DataError(
            f"{log}: the command column {data.columns[u_role]} is read as "
            f"{data.units[u_role]}; give --unit {u_role}=V"
        )
    hy = fit_hysteresis(data[u_role], data[p_role], name=str(log))
    return Run(Path(log), hy, data, SweepInfo(u_role, p_role))


def hysteresis_updates(run: SweepRun) -> dict[str, dict[str, float]]:
    """``[valve]``: the identified curve's keys.

    Parameters
    ----------
    run : Run
        A :func:`hysteresis_file` run.

    Returns
    -------
    dict[str, dict[str, float]]
        ``{"valve": {...}}``: the curve's keys in SI (V, Pa, Pa/V), as
        :func:`apply_updates` takes it.
    """
    return {"valve": run.result.valve_values()}
