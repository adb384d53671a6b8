"""``epid calibrate``: the transducer line of Eq. 9 from a calibration log, and its save."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from epid.errors import DataError
from epid.params import Project
from epid.provenance import records_reads
from epid.workflow.run import Columns, Run, Units, _read

if TYPE_CHECKING:
    from epid.identify.calibration import Calibration
    from epid.logs import Log

    #: A calibrate run: the line, nothing beside it.
    CalibrationRun = Run[Calibration, None]


__all__ = ["calibrate_file", "calibrate_updates"]


@records_reads
def calibrate_file(
    log: Path, project: Project, *, columns: Columns = None, units: Units = None
) -> CalibrationRun:
    """``epid calibrate``: the transducer line p = gain * u_p + offset (Eq. 9).

    Parameters
    ----------
    log : Path
        The calibration log: the transducer voltage ``u_p`` (V) beside the reference
        pressure ``p_ref``.
    project : Project
        Its ``[columns]`` map and, for a plausibility warning only, the supply ``[plant] p_s``.
    columns : Mapping[str, str | int] | None
        Role -> column (name or 0-based index), over the project's map; None: the project's.
    units : Mapping[str, str] | None
        Role -> unit of its column (``--unit``), over the project's; None: the project's.

    Returns
    -------
    Run
        The :class:`~epid.identify.calibration.Calibration` (gain, Pa/V; offset, Pa) with the
        log read; ``info`` is None.

    Raises
    ------
    DataError
        The log cannot be read, ``u_p`` is not read in volts or ``p_ref`` not as a pressure.
    """
    from epid.identify.calibration import fit_calibration

    data = _read(
        log, ["u_p", "p_ref"], ["t"], project=project, columns=columns, units=units,
        transducer=project.transducer, min_rows=2,
    )  # fmt: skip
    if data.units["u_p"] != "V":
        raise DataError(
            f"{log}: the transducer voltage column {data.columns['u_p']} is read as "
            f"{data.units['u_p']}; the line of Eq. 9 needs volts: give --unit u_p=V (or mV)"
        )
    if data.units["p_ref"] != "Pa":
        raise DataError(
            f"{log}: the reference pressure column {data.columns['p_ref']} is read as "
            f"{data.units['p_ref']}; give its unit with --pressure-unit (MPa, bar, ...)"
        )
    # the supply pressure only bounds a plausibility warning: not an input of the line, so it
    # is read past the recording view (it would mark the saved line stale when p_s changes)
    p_supply = getattr(project, "_project", project).plant.p_s
    cal = fit_calibration(
        data["u_p"], data["p_ref"], name=str(log), p_supply=p_supply,
        swap_hint=_swap_hint(data),
    )  # fmt: skip
    return Run(Path(log), cal, data, None)


def _swap_hint(data: Log) -> str:
    """The calibrate options that read the two columns the other way round."""

    def name(role: str) -> str:
        col = data.columns[role]
        if col.startswith("column ") and col[7:].isdigit():
            return col[7:]  # a file without a header: the 0-based index
        return f'"{col}"' if any(c in col for c in " []") else col

    return (
        f"--voltage-col {name('p_ref')} --pressure-col {name('u_p')} --unit u_p=V "
        "--pressure-unit MPa (or that column's pressure unit)"
    )


def calibrate_updates(run: CalibrationRun) -> dict[str, dict[str, float]]:
    """``[transducer]`` gain and offset.

    Parameters
    ----------
    run : Run
        A :func:`calibrate_file` run.

    Returns
    -------
    dict[str, dict[str, float]]
        ``{"transducer": {"gain": Pa/V, "offset": Pa}}``, as :func:`apply_updates` takes it.
    """
    return {"transducer": {"gain": run.result.gain, "offset": run.result.offset}}
