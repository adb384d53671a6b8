"""Each identification step from a log file to a result: the I/O edge the CLI and the chain share.

A ``*_file`` function reads a log with :func:`epid.logs.read_log`, checks what only the
file can tell (units, which columns), calls the numerical core and returns a small run
object (the result, what was read). ``*_updates`` turns a result into the project values
that ``--save`` writes, and ``plot_*`` draws its figure. ``epid fit-step`` and friends and
``epid demo`` / ``epid run`` call exactly these, so a log gives the same numbers both ways.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epid.errors import DataError, EpidWarning, FitError, UsageError
from epid.params import Project
from epid.provenance import records_reads, with_records

Columns = Mapping[str, str | int] | None
Units = Mapping[str, str] | None


@dataclass(frozen=True)
class Run:
    """A result with the log it came from: ``data`` is the :class:`epid.logs.Log` read."""

    log: Path
    result: Any
    data: Any
    info: dict[str, Any]


def _read(log: Path, roles: list[str], optional: list[str] | None = None, *, project: Project,
          columns: Columns, units: Units, **kwargs: Any) -> Any:  # fmt: skip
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


def _measured(data: Any) -> Any:
    """``data`` when every value of its roles (time aside: :func:`epid.logs.read_log`
    bounds it) is within +/- :data:`MEASURED_MAX`, else a DataError naming the file, the
    column, the time and the value."""
    import numpy as np

    for role, values in data.data.items():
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
    was identified. Messages compare with the paper's printed values only then."""
    from epid.params import Plant

    return project.plant == Plant() and not any(
        k.startswith("transducer.") for k in project.sources
    )


# ----------------------------------------------------------------------------- fit-step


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
) -> Run:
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
        ``info``: ``pressure`` (the output is a pressure), ``valve`` (a pressure against a
        command in V: the valve's play and linear range apply), ``width`` (the play in the
        joint fit, V), ``y_unit``, ``u_unit`` (the units shown: SI, or the log's own),
        ``crop`` (the ``--from/--to`` text, "" if none), ``linear_range`` (the range used,
        or None).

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
    src = project.sources
    width_known = "valve.width" in src
    range_known = "valve.u_lo" in src and "valve.u_hi" in src
    width = project.valve.width if valve and width_known else 0.0
    lin = (project.valve.u_lo, project.valve.u_hi) if valve and range_known else None

    def to_si(v: float | None) -> float | None:
        if v is None:
            return None
        return float(convert(float(v), "p", data.read_units["p"], project.transducer)[0])

    srange = None
    if sensor_range is not None:
        if not all(math.isfinite(v) for v in sensor_range) or sensor_range[0] == sensor_range[1]:
            raise UsageError(
                f"--sensor-range {sensor_range[0]:g} {sensor_range[1]:g}: give two "
                "different finite limits of the sensor, LO HI"
            )
        lo, hi = sorted(to_si(v) for v in sensor_range)
        srange = (lo, hi)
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
    crop = " ".join(
        f"{opt} {v:g}" for opt, v in (("--from", t_from), ("--to", t_to)) if v is not None
    )
    info = {
        "pressure": pressure, "valve": valve, "width": res.play_width, "y_unit": y_unit,
        "u_unit": u_unit, "crop": crop, "linear_range": lin,
    }  # fmt: skip
    return Run(Path(log), res, data, info)


def validate_step_file(
    run: Run,
    other: Path,
    project: Project,
    *,
    columns: Columns = None,
    units: Units = None,
    sample_time: float | None = None,
) -> Any:
    """``epid fit-step LOG --validate OTHER``: the fitted lag on a log it was not fitted to.

    OTHER is read with LOG's columns and units (the same rig's logger) and the project's
    transducer line; its output must be in LOG's unit. The model is simulated on OTHER's
    command from rest (:func:`epid.identify.step.residuals.validate`; nothing is taken from
    OTHER's output) and compared with its output: a
    :class:`~epid.identify.step.residuals.Validation` (fit %, RMS).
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

        shown, unit = to_display(check.start_drift, run.info["y_unit"])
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
            f"outside {lo:.4g} .. {hi:.4g} {run.info['u_unit']}, the levels {run.log} was "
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


def _pressure_unit_check(data: Any, res: Any, project: Project) -> list[str]:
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
    """Factor from a pressure unit of :mod:`epid.logs` to Pa."""
    from epid.logs.roles import unit_factor

    return unit_factor(unit)


def _time_unit_check(data: Any, res: Any, pressure: bool) -> list[str]:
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


def step_source(run: Run, command: str = "epid fit-step") -> str:
    """The ``[sources]`` text of a fit-step result: the command, the log, the crop."""
    crop = run.info.get("crop", "")
    return f"{command} {run.log}" + (f" {crop}" if crop else "")


def _not_pressure(log: Path, data: Any) -> None:
    raise UsageError(
        f"--save writes [pressure] T_p, K_p, but {log}'s output column "
        f"{data.columns['p']} is {data.units['p']}, not a pressure; drop --save, "
        "or give --output-unit V|Pa|kPa|MPa|bar"
    )


def step_updates(run: Run) -> dict[str, dict[str, float]]:
    if not run.info["pressure"]:
        _not_pressure(run.log, run.data)
    r = run.result
    return {"pressure": {"T_p": r.T_p, "K_p": r.K_p, "theta": r.dead_time}}


def plot_fit_step(run: Run, path: Path) -> Path:
    """Save :func:`draw_fit_step`'s figure to ``path`` (format by suffix)."""
    from epid.plots import save

    save(draw_fit_step(run), path)
    return Path(path)


def draw_fit_step(run: Run) -> Any:
    """The fit-step figure (matplotlib Figure): the output in MPa (residual in kPa) for a
    pressure log, in its own unit otherwise (as the log names it); the axes named by the
    log's columns; the time axis the log's own (a date-time column: seconds from its first
    time stamp)."""
    from epid.identify.step import predict
    from epid.plots.step import StepAxes, draw_step_fit

    res, data = run.result, run.data
    yhat = predict(res, data.t, data["u"])
    u_name = _plain(data.columns["u"])
    if run.info["pressure"]:
        axes = StepAxes("p", "MPa", 1e-6, "kPa", 1e-3, u_name, run.info["u_unit"])
    else:
        y_name, y_unit = _plain(data.columns["p"]), run.info["y_unit"]
        axes = StepAxes(y_name, y_unit, 1.0, y_unit, 1.0, u_name, run.info["u_unit"])
    t_label = "t [s]" + (f" from {data.t_origin}" if data.t_origin else "")
    return draw_step_fit(res, data.t, data["u"], data["p"], yhat, axes, t_label=t_label)


def _plain(header: str) -> str:
    """A column header without its unit: ``u_A [V]`` -> ``u_A``, ``p (bar)`` -> ``p``."""
    import re

    return re.sub(r"\s*[\[(][^\])]*[\])]\s*$", "", header.strip()) or header.strip()


# ---------------------------------------------------------------------------- calibrate


@records_reads
def calibrate_file(
    log: Path, project: Project, *, columns: Columns = None, units: Units = None
) -> Run:
    """``epid calibrate``: the transducer line p = gain * u_p + offset (Eq. 9)."""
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
    return Run(Path(log), cal, data, {})


def _swap_hint(data: Any) -> str:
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


def calibrate_updates(run: Run) -> dict[str, dict[str, float]]:
    return {"transducer": {"gain": run.result.gain, "offset": run.result.offset}}


# --------------------------------------------------------------------------- hysteresis


def _sweep_roles(data: Any, log: Path, valve: str | None) -> tuple[str, str]:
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
) -> Run:
    """``epid hysteresis``: the valve's static curve and loop from a 0 -> 5 -> 0 V sweep.

    ``info``: ``u_role``, ``p_role`` (the columns used).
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
    return Run(Path(log), hy, data, {"u_role": u_role, "p_role": p_role})


def hysteresis_updates(run: Run) -> dict[str, dict[str, float]]:
    return {"valve": run.result.valve_values()}


# ---------------------------------------------------------------------------- breakaway


def _pressures(log: Path, columns: Columns) -> list[str]:
    """The optional pressure roles to read: ``--col p=N`` stands for chamber A."""
    if columns and "p" in columns:
        if "p_A" in columns:
            raise UsageError("--col p and --col p_A name the same chamber; give one of them")
        return ["p", "p_B"]
    return ["p_A", "p_B"]


def _chamber(data: Any, role: str) -> Any:
    if role == "p_A" and "p" in data:
        return data["p"]
    return data[role] if role in data else None


@records_reads
def breakaway_file(
    log: Path,
    project: Project,
    *,
    loaded: bool = False,
    columns: Columns = None,
    units: Units = None,
    area: float | None = None,
) -> Run:
    """``epid breakaway``: F_s and u_co at each motion onset of a ramp log (Figure 5), and
    F_c from the run-away after it (:mod:`epid.identify.runaway`).

    The driving force is ``area (p_A - p_B) + F``: both chamber pressures (the paper's
    rig), one (the other vented), or a force sensor column ``F`` (+ towards +x), with or
    without pressures. The commands u_A, u_B are optional (without them there is no
    u_co). ``info``: ``area`` (m^2), ``force`` (what the driving force was made of).
    """
    from epid.identify.breakaway import find_breakaways
    from epid.identify.runaway import Slide
    from epid.valve import Curve

    _check_area(area)
    pl = project.plant
    opts = {"project": project, "columns": columns, "units": units,
            "transducer": project.transducer, "K_m": pl.K_m}  # fmt: skip
    flexible = ["u_A", "u_B", *_pressures(log, columns), "F"]
    try:  # the paper's ramp log; its error names every column it lacks
        data = _read(log, ["u_A", "u_B", "p_A", "p_B", "x"], ["F"], **opts)
    except DataError as full:
        # another log (a force sensor, one pressure, no commands): read what it has; if
        # that is not enough either, the paper's log's error says what to give
        try:
            data = _read(log, ["x"], flexible, **opts)
        except DataError:
            raise full from None
        if not {"p", "p_A", "p_B", "F"} & set(data.columns):
            raise full from None
    p_A, p_B = _chamber(data, "p_A"), _chamber(data, "p_B")
    F = data["F"] if "F" in data else None
    parts = [name for name, a in (("p_A", p_A), ("p_B", p_B)) if a is not None]
    single = bool(columns) and "p" in columns  # one pressure, named on purpose
    if len(parts) == 1 and F is None and not single and "u_A" in data and "u_B" in data:
        other = "p_B" if parts == ["p_A"] else "p_A"
        warnings.warn(
            f"{log}: only {parts[0]} found, so {other} is taken as vented (0); if the log "
            f"has it, name it with --col {other}=COLUMN",
            EpidWarning,
            stacklevel=2,
        )
    has_u = "u_A" in data and "u_B" in data
    A = area if area is not None else pl.A
    section = f"friction.{'loaded' if loaded else 'unloaded'}"
    fr = project.friction(loaded)
    slide = Slide.for_values(
        project.moving_mass(loaded), pl.k_f, fr.v_s, fr.delta,
        vs_known=_is_set(project, section, "v_s"), kf_known=_is_set(project, "plant", "k_f"),
    )  # fmt: skip
    res = find_breakaways(
        data.t, data["u_A"] if has_u else None, data["u_B"] if has_u else None, p_A, p_B,
        data["x"], A=A, F_ext=F, curve=Curve.from_valve(project.valve) if F is None else None,
        T_p=project.pressure.T_p, quantum=1.0 / (pl.K_AD * pl.K_m), stroke=pl.stroke,
        slide=slide, where=str(log), names=_chamber_names(data),
    )  # fmt: skip
    terms = [{2: "A (p_A - p_B)", 1: f"A {parts[0]}" if parts else ""}.get(len(parts), "")]
    force = " + ".join([x for x in terms if x] + ["F"] * (F is not None))
    return Run(Path(log), res, data, {"area": A, "force": force, "loaded": loaded})


def _chamber_names(data: Any) -> dict[str, str]:
    """Role -> the log's column name for the breakaway's messages (p_A is read from the
    role p when there is one, as :func:`_chamber`)."""
    names = dict(data.columns)
    if "p" in names:
        names["p_A"] = names["p"]
    return names


AREA_RANGE = (1e-6, 0.1)  # m^2, the piston areas accepted (the CLI's --area range)


def _is_set(project: Project, section: str, key: str) -> bool:
    """Was ``section.key`` set: in the project file or recorded by a command (not a default)?"""
    return not project.is_default(section, key)


def _by_friction(project: Project, key: str) -> bool:
    """Was ``section.key`` identified by ``epid friction``?"""
    return project.sources.get(key, "").startswith("epid friction")


def _check_area(area: float | None) -> None:
    """The piston area of a call that did not come through the CLI's bounded --area."""
    lo, hi = AREA_RANGE
    if area is not None and not (math.isfinite(area) and lo <= area <= hi):
        raise UsageError(
            f"--area {area}: the piston area must be a finite number within {lo:g} .. {hi:g} "
            "m^2 (the paper's 15 mm bore: 1.767e-4)"
        )


def breakaway_updates(
    run: Run, loaded: bool, offset: str = "static", project: Project | None = None
) -> dict[str, dict[str, float]]:
    """The friction section's F_s (per direction), u_co and F_c (from the run-away).

    Per direction: with both directions, ``F_s`` is their mean and ``F_s_asym`` half their
    difference when its 95 % interval excludes zero, else 0 (likewise F_c); with one, that
    direction's value is written so that the project's asymmetry is kept. u_co is the mean
    over the events (the static-equivalent offset, or the logged command). F_c is left out
    while ``epid friction`` measured it (its source says so) or the run-away gave none; an
    F_c above the direction's F_s within its interval is saved as F_s, beyond it left out
    with a warning.
    """
    res = run.result
    section = "friction.loaded" if loaded else "friction.unloaded"
    fr = project.friction(loaded) if project is not None else None
    values: dict[str, float] = {}
    F_s = {d: res.breakaway_force(d) for d in res.directions()}
    values.update(_by_direction("F_s", F_s, fr, res.breakaway_asymmetry()))
    key = "u_static" if offset == "static" else "u_co"
    if any(e.u_co is not None for e in res.events):
        u_save = res.mean(key)
        if u_save is None:
            raise DataError(
                f"{run.log}: no static-equivalent offset (the breakaway pressure is outside "
                "the valve's curve); use --offset logged"
            )
        values["u_co"] = u_save
    measured = project is not None and _by_friction(project, f"{section}.F_c")
    if not measured:
        F_c = {}
        for d in F_s:
            r = res.coulomb(d)
            if r is None:
                continue
            if r.F_c <= F_s[d]:
                F_c[d] = r.F_c
            elif r.ci[0] <= F_s[d]:
                F_c[d] = F_s[d]
            else:
                warnings.warn(
                    f"{run.log}: the run-away gives F_c = {r.F_c:.4g} N above F_s = "
                    f"{F_s[d]:.4g} N towards {'+' if d > 0 else '-'}x, beyond its interval; "
                    "check the moving mass and k_f in the project; F_c not saved",
                    EpidWarning,
                    stacklevel=2,
                )
        if len(F_c) == len(F_s):
            values.update(_by_direction("F_c", F_c, fr, res.asymmetry()))
    return {section: values}


def _by_direction(key: str, by: dict[int, float], fr: Any, asym: Any) -> dict[str, float]:
    """``key`` and ``key_asym`` from per-direction values (``asym``: their Asymmetry)."""
    if len(by) == 2:
        half = 0.5 * (by[1] - by[-1]) if asym is not None and asym.significant else 0.0
        return {key: 0.5 * (by[1] + by[-1]), f"{key}_asym": half}
    ((d, val),) = by.items()
    asym = getattr(fr, f"{key}_asym") if fr is not None else 0.0
    return {key: val - d * asym}


def plot_breakaway(run: Run, path: Path, offset: str = "static") -> Path:
    """The breakaway figure, with the offset that ``--save`` writes for ``offset`` marked."""
    from epid.plots.friction import plot_breakaway as _plot

    d = run.data
    key = "u_static" if offset == "static" else "u_co"
    value = run.result.mean(key)
    what = "static equivalent u_static" if key == "u_static" else "the logged u_co"
    saved = None if value is None else (float(value), f"mean {what}; --save writes it")
    import numpy as np

    def col(role: str) -> Any:  # a column the log does not have: nothing drawn
        got = _chamber(d, role) if role.startswith("p_") else (d[role] if role in d else None)
        return np.full(len(d), np.nan) if got is None else got

    cols = [col(r) for r in ("u_A", "u_B", "p_A", "p_B")]
    _plot(run.result, d.t, *cols, d["x"], path, saved, breakaway_force(run))
    return Path(path)


def breakaway_force(run: Run) -> tuple[Any, str]:
    """The force [N] that drives the slider, as :func:`breakaway_file` took it (a missing
    chamber vented, a force sensor added), and what it is made of."""
    import numpy as np

    d = run.data
    F = np.zeros(len(d))
    for role, sign in (("p_A", 1.0), ("p_B", -1.0)):
        p = _chamber(d, role)
        if p is not None:
            F = F + sign * run.info["area"] * np.asarray(p, float)
    if "F" in d:
        F = F + np.asarray(d["F"], float)
    return F, run.info["force"]


# ----------------------------------------------------------------------------- friction


@records_reads
def friction_file(
    log: Path,
    project: Project,
    *,
    columns: Columns = None,
    units: Units = None,
    area: float | None = None,
    bias: bool = False,
) -> Run:
    """``epid friction``: the Stribeck curve of Eq. 2 from constant-velocity moves.

    ``info``: ``area`` (m^2, the piston area used).
    """
    from epid.identify.friction import friction_from_log

    _check_area(area)
    data = _read(
        log, ["x", "F"], _pressures(log, columns), project=project, columns=columns, units=units,
        transducer=project.transducer, K_m=project.plant.K_m,
    )  # fmt: skip
    p_A, p_B = _chamber(data, "p_A"), _chamber(data, "p_B")
    if p_A is None and p_B is None:
        warnings.warn(
            f"{log}: no chamber pressure columns; taking the friction as F alone",
            EpidWarning,
            stacklevel=2,
        )
        p_A = 0.0 * data["x"]
    elif p_A is None:
        p_A = 0.0 * p_B
    A = area if area is not None else project.plant.A
    fit = friction_from_log(data.t, data["x"], data["F"], p_A, p_B, A=A, bias=bias, where=str(log))
    for d, name in ((1, "+x"), (-1, "-x")):
        F_c = fit.side("F_c", d)
        if F_c < 0:
            way = f" towards {name}" if fit.by_direction else ""
            raise DataError(
                f"{log}: the friction points along the motion (F_c = {F_c:.3g} N{way}): the "
                "force or the pressure acts the other way; F must push towards +x and p_A "
                "towards +x (map a pressure that pushes towards -x to p_B)"
            )
    return Run(Path(log), fit, data, {"area": A})


def friction_updates(run: Run, project: Project, loaded: bool) -> dict[str, dict[str, float]]:
    """F_c, v_s, delta (and F_s) for the friction section, k_f for [plant].

    F_s is written only while the section's F_s was not measured by ``epid breakaway``:
    the breakaway test measures it directly, the Stribeck fit extrapolates it to v = 0.
    Fitted by direction, F_c_asym (and F_s_asym) are written too: the asymmetry when its
    95 % interval excludes zero, else 0. v_s is the mean of both directions'.
    """
    fit = run.result
    if fit.model != "stribeck":
        raise DataError(
            f"{run.log}: only {fit.model} could be fitted; --save needs all of F_c, F_s, v_s, "
            "delta and k_f (moves at more speeds)"
        )
    section = "friction.loaded" if loaded else "friction.unloaded"
    values = {"F_c": fit.F_c, "v_s": fit.v_s, "delta": fit.delta}
    keep_F_s = project.sources.get(f"{section}.F_s", "").startswith("epid breakaway")
    if not keep_F_s:
        values["F_s"] = fit.F_s
    if fit.by_direction:
        for key in ("F_c",) if keep_F_s else ("F_c", "F_s"):
            values[f"{key}_asym"] = fit.asym[key] if fit.significant(key) else 0.0
    return {section: values, "plant": {"k_f": fit.k_f}}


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

    With ``command`` and ``read`` (a run's ``info["read"]``), each updated section also
    gets its ``"section@command"`` record of what was read (:mod:`epid.provenance`), so
    ``epid params --check`` can tell when the values it read change later.
    """
    for section, values in updates.items():
        project = project.updated(section, values, source=source)
    if command is not None:
        project = with_records(project, updates, command, read)
    return project
