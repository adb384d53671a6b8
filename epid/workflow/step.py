"""``epid fit-step``: the pressure lag from a step log, its checks, its save and its figure."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from epid.errors import DataError, EpidWarning, FitError, UsageError
from epid.params import Project
from epid.provenance import records_reads
from epid.workflow.run import Columns, Run, Units, _read

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from epid.identify.step import StepFitResult
    from epid.identify.step.residuals import Validation
    from epid.logs import Log

    #: A fit-step run: the step fit and its :class:`StepInfo`.
    StepRun = Run[StepFitResult, "StepInfo"]


__all__ = ["PRESSURE_UNIT_FACTOR", "StepInfo", "draw_fit_step", "fit_step_file",
           "plot_fit_step", "step_source", "step_updates", "unit_factor_of",
           "validate_step_file"]  # fmt: skip


@dataclass(frozen=True)
class StepInfo:
    """What a fit-step run knows beside its result.

    pressure : bool        the output is a pressure
    valve : bool           a pressure against a command in V: the valve's play and linear
                           range apply
    width : float, V       the play in the joint fit
    y_unit, u_unit : str   the units shown: SI, or the log's own
    crop : str             the ``--from/--to`` text, "" if none
    linear_range : (float, float) | None, V   the range used, or None
    """

    pressure: bool
    valve: bool
    width: float
    y_unit: str
    u_unit: str
    crop: str
    linear_range: tuple[float, float] | None


@records_reads
def fit_step_file(
    log: Path,
    project: Project,
    *,
    columns: Columns = None,
    units: Units = None,
    dead_time: bool = True,
    require_pressure: bool = False,
    u_before: float | None = None,
    y0: float | None = None,
    sample_time: float | None = None,
    t_from: float | None = None,
    t_to: float | None = None,
    per_step: bool | None = None,
    sensor_range: tuple[float, float] | None = None,
) -> StepRun:
    """``epid fit-step``: the pressure lag K_p/(T_p s + 1) with dead time (Eq. 8).

    Parameters
    ----------
    log, project
        The step log and the project (its transducer line, valve play and linear range).
    columns, units
        ``read_log``'s column and unit choices.
    dead_time
        Estimate theta (False: fix it at 0).
    require_pressure
        ``--save``: refuse a non-pressure output before any fitting.
    u_before : float, input unit
        The command before the log (a log that starts at the step).
    y0 : float, output column's unit
        Fix the initial level (converted like the column: a transducer voltage by Eq. 9).
    sample_time : float, s
        The sampling interval of a log without a time column.
    t_from, t_to : float, s
        Crop the log to this time range (the log's own time); recorded in ``[sources]``.
    per_step
        Fit each step on its own window (None: unless the input is PRBS-like).
    sensor_range : (float, float), output column's unit
        The sensor's range (converted like the column): an output at its limits is
        saturated.

    Returns
    -------
    Run
        The :class:`~epid.identify.step.StepFitResult` and its :class:`StepInfo`.

    What is taken from the project (the decisions): the transducer line; for a valve log
    the play width only when ``[sources]`` says it was identified (``epid hysteresis``),
    and then only when the log has no reversal step (with one, the width is estimated from
    the log and compared with the project's); the linear range ``u_lo..u_hi`` only when
    identified (else plateaus of the settled output mark the levels to leave out). So the
    result does not depend on the order in which the commands ran, beyond what the
    identified linear range excludes.
    """
    from epid.identify.step import fit_step
    from epid.logs import convert

    t_range = None if t_from is None and t_to is None else (t_from, t_to)
    if t_from is not None and t_to is not None and not t_from < t_to:
        raise UsageError(f"--from {t_from:g} must be before --to {t_to:g}")
    data = _read(
        log, ["u", "p"], project=project, columns=columns, units=units,
        transducer=project.transducer,
        sample_time=sample_time, repeats=("u",), free_units=("u", "p"), t_range=t_range,
    )  # fmt: skip
    pressure = data.units["p"] == "Pa"
    valve = pressure and data.units["u"] == "V"
    if u_before is None and "u" in data.before:
        # the first two rows share t0, the command before the step and after it
        u_before = data.before["u"]
    y_unit = "Pa" if pressure else data.labels.get("p", "raw")
    u_unit = "V" if data.units["u"] == "V" else data.labels.get("u", "raw")
    if require_pressure and not pressure:
        _not_pressure(log, data)
    width, lin = _identified_valve(project, valve)

    def to_si(v: float | None) -> float | None:
        if v is None:
            return None
        return float(convert(float(v), "p", data.read_units["p"], project.transducer)[0])

    srange = _sensor_range(sensor_range, to_si)
    names = {
        "u": f"command column {data.columns['u']}",
        "y": f"output column {data.columns['p']}",
        "y_unit": "" if y_unit == "raw" else y_unit,  # a transducer voltage is fitted in Pa
    }
    try:
        res = fit_step(
            data.t, data["u"], data["p"], dead_time=dead_time, play_width=width,
            estimate_play=valve, play_reference=project.valve.width if valve else None,
            T_hint=project.pressure.T_p if pressure else None, per_step=per_step,
            names=names, warn_reversals=valve, u_before=u_before, y0=to_si(y0),
            sensor_range=srange, linear_range=lin, plateaus=valve and lin is None,
        )  # fmt: skip
    except (DataError, FitError) as exc:
        raise type(exc)(f"{log}: {exc}") from None
    warn = list(res.warnings)
    warn += _time_unit_check(data, res, pressure)
    warn += _pressure_unit_check(data, res, project) if pressure else []
    for w in warn:
        warnings.warn(f"{log}: {w}", EpidWarning, stacklevel=2)
    crop = _crop_text(t_from, t_to)
    info = StepInfo(pressure=pressure, valve=valve, width=res.play_width, y_unit=y_unit,
                    u_unit=u_unit, crop=crop, linear_range=lin)  # fmt: skip
    return Run(Path(log), res, data, info)


def _identified_valve(project: Project, valve: bool) -> tuple[float, tuple[float, float] | None]:
    """The play width [V] and the linear range [V] that a valve log's fit takes from the
    project: each only when ``[sources]`` says it was identified (else 0 and None)."""
    src = project.sources
    width_known = "valve.width" in src
    range_known = "valve.u_lo" in src and "valve.u_hi" in src
    width = project.valve.width if valve and width_known else 0.0
    lin = (project.valve.u_lo, project.valve.u_hi) if valve and range_known else None
    return width, lin


def _sensor_range(
    sensor_range: tuple[float, float] | None, to_si: Callable[[float], float | None]
) -> tuple[float, float] | None:
    """``--sensor-range LO HI`` in SI (sorted), checked: two different finite limits."""
    if sensor_range is None:
        return None
    if not all(math.isfinite(v) for v in sensor_range) or sensor_range[0] == sensor_range[1]:
        raise UsageError(
            f"--sensor-range {sensor_range[0]:g} {sensor_range[1]:g}: give two "
            "different finite limits of the sensor, LO HI"
        )
    lo, hi = sorted(to_si(v) for v in sensor_range)
    return lo, hi


def _crop_text(t_from: float | None, t_to: float | None) -> str:
    """The ``--from/--to`` options as given ("" for none), for ``[sources]``."""
    return " ".join(
        f"{opt} {v:g}" for opt, v in (("--from", t_from), ("--to", t_to)) if v is not None
    )


def validate_step_file(
    run: StepRun,
    other: Path,
    project: Project,
    *,
    columns: Columns = None,
    units: Units = None,
    sample_time: float | None = None,
) -> Validation:
    """``epid fit-step LOG --validate OTHER``: the fitted lag on a log it was not fitted to.

    OTHER is read with LOG's columns and units (the same rig's logger) and the project's
    transducer line; its output must be in LOG's unit. The model is simulated on OTHER's
    command from rest (:func:`epid.identify.step.residuals.validate`; nothing is taken from
    OTHER's output) and compared with its output: a
    :class:`~epid.identify.step.residuals.Validation` (fit %, RMS).

    Parameters
    ----------
    run : Run
        The :func:`fit_step_file` run whose model is validated.
    other : Path
        The log to validate on.
    project : Project
        Its column map and transducer line.
    columns : Mapping[str, str | int] | None
        Role -> column, as given for LOG; None: the project's map.
    units : Mapping[str, str] | None
        Role -> unit, as given for LOG; None: the project's.
    sample_time : float | None, s
        The sampling interval of a log without a time column.

    Returns
    -------
    Validation
        Fit in %, the residual RMS (output unit), the command range fitted and the share of
        OTHER's samples outside it.

    Raises
    ------
    DataError
        OTHER's command or output is in another unit than LOG's, it has fewer than 2
        samples, or it cannot be read.
    """
    from epid.identify.step.residuals import validate

    data = _read(
        other, ["u", "p"], project=project, columns=columns, units=units,
        transducer=project.transducer, sample_time=sample_time, repeats=("u",),
        free_units=("u", "p"),
    )  # fmt: skip
    mine = run.data.units
    if (data.units["u"], data.units["p"]) != (mine["u"], mine["p"]):
        raise DataError(
            f"{other}: its command and output are in {data.units['u']} and {data.units['p']}, "
            f"{run.log}'s in {mine['u']} and {mine['p']}; give --validate a log of the same "
            "quantities"
        )
    if data.t.size < 2:
        raise DataError(f"{other}: only {data.t.size} sample(s) to validate on")
    check = validate(run.result, data.t, data["u"], data["p"])
    if check.start_drift is not None:
        from epid.units import to_display

        shown, unit = to_display(check.start_drift, run.info.y_unit)
        warnings.warn(
            f"{other}: the output moves by {shown:.4g} {unit} before the first step: the "
            "log did not start at rest, and its start-up counts against the validation fit "
            "(the model starts at rest); validate on a log that starts at rest",
            EpidWarning,
            stacklevel=2,
        )
    if check.outside_share > 0.05:
        lo, hi = check.command_range
        warnings.warn(
            f"{other}: {100 * check.outside_share:.0f} % of its samples have the command "
            f"outside {lo:.4g} .. {hi:.4g} {run.info.u_unit}, the levels {run.log} was "
            "fitted on: the linear lag extrapolates there (a valve's dead zone and "
            "saturation are not in it), which lowers the validation fit",
            EpidWarning,
            stacklevel=2,
        )
    return check


#: Pressure units a column without one may really be in, with their factor to Pa.
_PRESSURE_GUESSES = (("bar", 1e5), ("psi", 6894.757293168), ("kPa", 1e3), ("mbar", 1e2),
                     ("Pa", 1.0))  # fmt: skip
#: A pressure above this many times the supply, or a K_p this many times off the valve's
#: slope (either way), from a column whose unit was assumed, is a unit question.
PRESSURE_UNIT_FACTOR = 3.0


def _pressure_unit_check(data: Log, res: StepFitResult, project: Project) -> list[str]:
    """An output pressure column without a unit (read in MPa by default) whose values or
    gain fit another pressure unit better (issue 21: bar in a bare column gave
    K_p = 2.2 MPa/V, silently).

    Two signs, either enough: the largest value is above ``PRESSURE_UNIT_FACTOR`` times the
    supply ``[plant] p_s`` (an absolute pressure of a valve fed at p_s cannot be), or K_p is
    more than that factor off the valve's slope ``[valve] slope`` (the static gain the
    pressure lag's K_p is; Table 1: both 0.22 MPa/V). The unit named is the one that puts
    the values below that bound and K_p nearest the slope (within a factor 2, else none is
    named); a column whose unit the header or an option names is never questioned, nor one in V
    (the transducer line converts it).
    """
    import numpy as np

    if "p" not in data.defaulted or data.read_units.get("p") in ("V", "raw"):
        return []
    unit = data.read_units["p"]
    p_s, slope = project.plant.p_s, project.valve.slope
    top = float(np.max(data["p"]))  # Pa
    shown = top / unit_factor_of(unit)  # as written in the file
    high = top > PRESSURE_UNIT_FACTOR * p_s
    ratio = abs(res.K_p) / slope if slope > 0 else 1.0
    off = not (1.0 / PRESSURE_UNIT_FACTOR <= ratio <= PRESSURE_UNIT_FACTOR)
    if not (high or off):
        return []
    # the unit that puts the values below the supply (with the same slack) and K_p
    # nearest the valve's slope
    scale = unit_factor_of(unit)
    fits = [(u, f) for u, f in _PRESSURE_GUESSES
            if u != unit and shown * f <= PRESSURE_UNIT_FACTOR * p_s]  # fmt: skip
    guess = min(fits, key=lambda uf: abs(math.log(ratio * uf[1] / scale)), default=None)
    if guess is not None and abs(math.log(ratio * guess[1] / scale)) > math.log(2.0):
        guess = None
    col = data.columns["p"]
    why = []
    if high:
        why.append(f"values up to {shown:.3g} ({top * 1e-6:.3g} MPa, above the supply "
                   f"p_s = {p_s * 1e-6:.3g} MPa)")  # fmt: skip
    if off:
        why.append(f"K_p = {res.K_p * 1e-6:.3g} MPa/V, {ratio:.3g} times the valve's slope "
                   f"{slope * 1e-6:.3g} MPa/V")  # fmt: skip
    hint = (
        f"{guess[0]}? give --unit p={guess[0]} (K_p would be "
        f"{res.K_p * guess[1] / unit_factor_of(unit) * 1e-6:.3g} MPa/V)"
        if guess is not None
        else "check its unit and give it with --unit p=UNIT"
    )
    return [
        f"the output column {col} has no unit and was read in {unit}: "
        + " and ".join(why)
        + f"; {hint}"
    ]


def unit_factor_of(unit: str) -> float:
    """Factor from a pressure unit of :mod:`epid.logs` to Pa.

    Parameters
    ----------
    unit : str
        A pressure unit name (``Pa``, ``kPa``, ``MPa``, ``bar``, ``psi`` ...).

    Returns
    -------
    float
        Pa per one ``unit``.
    """
    from epid.logs.roles import unit_factor

    return unit_factor(unit)


def _time_unit_check(data: Log, res: StepFitResult, pressure: bool) -> list[str]:
    """A time column read as seconds by default whose figures fit milliseconds better.

    A pressure lag of an E/P valve is some 10 ms to a few s; a sample time of a second or
    more, or T_p above 10 s, from a time column without a unit is more likely a time in
    ms (issue 11, 14). Only for pressure logs: a heater's minutes are plausible in s.
    """
    if not pressure or "t" not in data.defaulted:
        return []
    h, T = res.sample_time, res.T_p
    if h < 0.5 and T <= 10.0:
        return []
    return [
        f"the time column {data.columns['t']} has no unit and was read in s: a sample time "
        f"of {h:.4g} s and T_p = {T:.4g} s are implausible for a valve's pressure lag; if "
        f"it is in ms, give --time-unit ms (T_p would be {T * 1e-3:.4g} s)"
    ]


def step_source(run: StepRun, command: str = "epid fit-step") -> str:
    """The ``[sources]`` text of a fit-step result: the command, the log, the crop.

    Parameters
    ----------
    run : Run
        A :func:`fit_step_file` run.
    command : str
        The command named first.

    Returns
    -------
    str
        ``"<command> <log>"``, then the ``--from``/``--to`` crop when there was one.
    """
    crop = run.info.crop
    return f"{command} {run.log}" + (f" {crop}" if crop else "")


def _not_pressure(log: Path, data: Log) -> None:
    raise UsageError(
        f"--save writes [pressure] T_p, K_p, but {log}'s output column "
        f"{data.columns['p']} is {data.units['p']}, not a pressure; drop --save, "
        "or give --output-unit V|Pa|kPa|MPa|bar"
    )


def step_updates(run: StepRun) -> dict[str, dict[str, float]]:
    """``[pressure]`` T_p, K_p, theta of a fit on a pressure log (else a UsageError).

    Parameters
    ----------
    run : Run
        A :func:`fit_step_file` run.

    Returns
    -------
    dict[str, dict[str, float]]
        ``{"pressure": {"T_p": s, "K_p": Pa/V, "theta": s}}``, as :func:`apply_updates`
        takes it.

    Raises
    ------
    UsageError
        The log's output is not a pressure.
    """
    if not run.info.pressure:
        _not_pressure(run.log, run.data)
    r = run.result
    return {"pressure": {"T_p": r.T_p, "K_p": r.K_p, "theta": r.dead_time}}


def plot_fit_step(run: StepRun, path: Path) -> Path:
    """Save :func:`draw_fit_step`'s figure to ``path`` (format by suffix).

    Parameters
    ----------
    run : Run
        A :func:`fit_step_file` run.
    path : Path
        The figure's file.

    Returns
    -------
    Path
        ``path``.
    """
    from epid.plots import save

    save(draw_fit_step(run), path)
    return Path(path)


def draw_fit_step(run: StepRun) -> Figure:
    """The fit-step figure (matplotlib Figure): the output in MPa (residual in kPa) for a
    pressure log, in its own unit otherwise (as the log names it); the axes named by the
    log's columns; the time axis the log's own (a date-time column: seconds from its first
    time stamp).

    Parameters
    ----------
    run : Run
        A :func:`fit_step_file` run.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, not saved.
    """
    from epid.identify.step import predict
    from epid.plots.step import StepAxes, draw_step_fit

    res, data = run.result, run.data
    yhat = predict(res, data.t, data["u"])
    u_name = _plain(data.columns["u"])
    if run.info.pressure:
        axes = StepAxes("p", "MPa", 1e-6, "kPa", 1e-3, u_name, run.info.u_unit)
    else:
        y_name, y_unit = _plain(data.columns["p"]), run.info.y_unit
        axes = StepAxes(y_name, y_unit, 1.0, y_unit, 1.0, u_name, run.info.u_unit)
    t_label = "t [s]" + (f" from {data.t_origin}" if data.t_origin else "")
    return draw_step_fit(res, data.t, data["u"], data["p"], yhat, axes, t_label=t_label)


def _plain(header: str) -> str:
    """A column header without its unit: ``u_A [V]`` -> ``u_A``, ``p (bar)`` -> ``p``."""
    import re

    return re.sub(r"\s*[\[(][^\])]*[\])]\s*$", "", header.strip()) or header.strip()
