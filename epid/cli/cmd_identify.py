"""Identification from logs: ``epid fit-step`` (the pressure lag, Eq. 8, Figures 1a and 7),
``epid calibrate`` (the transducer line, Eq. 9, Figure 1b) and ``epid hysteresis`` (the
valve's static curve, Figure 2a), each in its own section.

Each command declares only what differs from the shared path of
:mod:`epid.cli.identification` (its options, its columns, its result's rendering).
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from epid.cli.bounds import bounded
from epid.cli.identification import Fit, Outcome, identification
from epid.cli.render import CI_HIGH, CI_LOW, STD_ERROR, print_cells, print_table
from epid.errors import DataError, UsageError

if TYPE_CHECKING:
    from epid.identify.step.residuals import Validation, Whiteness
    from epid.params import Project
    from epid.workflow import Run

__all__ = ["commands"]

commands = typer.Typer()

# ---------------------------------------------------------------------------- fit-step

NoDeadTimeOpt = Annotated[
    bool, typer.Option("--no-dead-time", help="Fix the dead time theta at 0 (default: fit it).")
]
UBeforeOpt = Annotated[
    float | None,
    bounded(
        "--u-before", -1e12, 1e12, metavar="U",
        help="The command before the log, in the command's unit: for a log that starts at "
        "the step (the plant rested at U)",
    ),
]  # fmt: skip
Y0Opt = Annotated[
    float | None,
    bounded(
        "--y0", -1e12, 1e12, metavar="Y",
        help="Fix the initial level (the output at rest) at Y, in the output column's unit "
        "(a transducer voltage goes through the [transducer] line). Default: estimated",
    ),
]  # fmt: skip
SampleTimeOpt = Annotated[
    float | None,
    bounded(
        "--sample-time", 1e-9, 1e6, "s", metavar="S",
        help="Sampling interval of a log without a time column (t = row x S)",
    ),
]  # fmt: skip
FromOpt = Annotated[
    float | None,
    bounded("--from", -1e11, 1e11, "s", metavar="T", help="Fit only from the log's time T on"),
]
ToOpt = Annotated[
    float | None,
    bounded("--to", -1e11, 1e11, "s", metavar="T", help="Fit only up to the log's time T"),
]
PerStepOpt = Annotated[
    bool | None,
    typer.Option(
        "--per-step/--no-per-step",
        help="Fit each step on its own window too. Default: yes, unless the input is "
        "PRBS-like (more than 20 steps held under 3 T_p on median).",
        show_default=False,
    ),
]
SensorRangeOpt = Annotated[
    tuple[float, float] | None,
    typer.Option(
        "--sensor-range",
        metavar="LO HI",
        help="The output sensor's range in the output column's unit: samples at its "
        "limits are saturated. Default: an output held exactly at its extreme while a step "
        "pushes it further.",
    ),
]
ValidateOpt = Annotated[
    Path | None,
    typer.Option(
        "--validate", metavar="OTHER.csv", exists=True, dir_okay=False, readable=True,
        help="A second log of the same rig, not used to fit: the identified lag (with its "
        "dead time) is simulated on its command from rest and compared with its output "
        "(fit %, as MATLAB's compare). Read with LOG's columns and units",
    ),
]  # fmt: skip


@identification(
    commands,
    "fit-step",
    columns=("time_col", "input_col", "output_col", "time_unit", "output_unit"),
)
def fit_step(
    ctx: Fit,
    no_dead_time: NoDeadTimeOpt = False,
    u_before: UBeforeOpt = None,
    y0: Y0Opt = None,
    sample_time: SampleTimeOpt = None,
    t_from: FromOpt = None,
    t_to: ToOpt = None,
    per_step: PerStepOpt = None,
    sensor_range: SensorRangeOpt = None,
    validate: ValidateOpt = None,
) -> Outcome:
    """Fit the pressure lag K_p/(T_p s + 1) with a dead time to a step log (Eq. 8, Fig. 1a, 7).

    The log holds time, the valve command u [V] and the pressure (p, or the transducer
    voltage u_p, converted by the project's [transducer] line, Eq. 9), with one step or
    many (a staircase, up and down). Steps are found in the command; the model is fitted
    by least squares to the exact response to the logged (held) command, jointly over all
    steps and on each step's own window; the initial level is estimated (--y0 fixes it).
    K_p is dp/du. Any first-order log fits too (a heater: --output-unit raw, or a unit
    in the header such as 'T [degF]' and 'Q1 [%]'): K is then in the log's units.

    What it assumes. The plant rests at the first command level (or at --u-before) when
    the log starts, and the first step is a full step of the valve. In a staircase that
    reverses, the valve's play swallows its loop width w of each reversal step: when the
    log has a reversal, w is estimated from those steps, reported with its interval and
    compared with the project's [valve] width; without one the play has no effect. Steps
    to a level outside the valve's linear range (the project's u_lo..u_hi once 'epid
    hysteresis --save' identified it, or a plateau of the settled output) are flagged and
    left out of the joint fit, so run hysteresis before fit-step.

    Real files: a repeated time stamp where the command changes is one sample; ISO
    date-times are read as seconds; --sample-time for a log without a time column;
    --from/--to crop the log (recorded in [sources] by --save). The 95 % intervals are
    from the Jacobian (batch means when the residuals are correlated, e.g. valve chatter);
    fit % is NRMSE as in MATLAB's compare. --save writes [pressure] T_p, K_p and the dead
    time theta.

    Residuals, as MATLAB's resid: their autocorrelation at lags 1..25 samples with the
    99 % band +-2.58/sqrt(N), and a whiteness verdict (Ljung-Box over those lags at 1 %).
    Valve chatter makes a real valve's residuals correlated: that verdict is expected, the
    estimates stand and their intervals come from batch means. --validate OTHER.csv gives
    the fit % of the identified model on a log that was not used to fit.

    Example: epid fit-step data/step.csv --plot step.png --save
    """
    from epid.workflow import (
        fit_step_file,
        plot_fit_step,
        step_source,
        step_updates,
        validate_step_file,
    )

    if validate is not None:  # as every file an option names (epid.paths): no FIFO, device
        from epid.paths import check_kind

        check_kind(validate, "--validate")
    run = fit_step_file(
        ctx.log, ctx.project, **ctx.columns(),
        dead_time=not no_dead_time, require_pressure=ctx.save, u_before=u_before, y0=y0,
        sample_time=sample_time, t_from=t_from, t_to=t_to, per_step=per_step,
        sensor_range=sensor_range,
    )  # fmt: skip
    res, data = run.result, run.data
    payload = {"file": str(ctx.log), "command": data.columns["u"], "output": data.columns["p"]}
    if run.info.crop:
        payload["crop"] = {"from": t_from, "to": t_to}
    units = res.units(run.info.y_unit, run.info.u_unit)
    if run.info.crop:
        units.update({"crop.from": "s", "crop.to": "s"})
    check = None
    if validate is not None:
        check = validate_step_file(
            run, validate, ctx.project, **ctx.columns(), sample_time=sample_time
        )
        units.update(check.units(run.info.y_unit, run.info.u_unit))
    extra = {} if check is None else {"validation": {"file": str(validate), **check.to_dict()}}
    return Outcome(
        payload={**payload, **res.to_dict(), **extra},
        units=units,
        render=lambda: _render_fit_step(run, validate, check),
        columns=run.data.columns,
        plot=lambda path: plot_fit_step(run, path),
        updates=lambda: step_updates(run),
        source=step_source(run),
        run=run,
        writes=("pressure",),
    )


def _render_fit_step(run: Run, other: Path | None = None, check: Validation | None = None) -> None:
    from epid.units import display_unit, fmt, to_display

    res = run.result
    y_unit, u_unit, width = run.info.y_unit, run.info.u_unit, res.play_width
    k_unit = f"{y_unit}/{u_unit}"
    rows = []
    for key, label, unit_ in (
        ("T_p", "T_p", "s"),
        ("K_p", "K_p", k_unit),
        ("dead_time", "theta", "s"),
        ("initial_level", "initial level" + (" (fixed)" if res.initial_level_fixed else ""),
         y_unit),
    ):  # fmt: skip
        lo, hi = res.ci95[key]
        rows.append((label, getattr(res, key), unit_, res.stderr[key], lo, hi))
    if res.play_estimated:
        lo, hi = res.ci95["play_width"]
        rows.append(("valve play (from the reversals)", width, u_unit,
                     res.stderr["play_width"], lo, hi))  # fmt: skip
    elif width:
        rows.append(("valve play applied ([valve] width)", width, u_unit))
    rows.append(("fit", res.fit_percent, "%"))
    rows.append(("residual rms", res.rms, y_unit))
    n_steps = len(res.all_steps) or len(res.steps)
    crop = run.info.crop
    print_table(
        rows,
        header=("quantity", "value", "unit", STD_ERROR, CI_LOW, CI_HIGH),
        title=(
            f"first-order step fit of {run.log} ({n_steps} step(s), {res.n} samples"
            + (f", {crop}" if crop else "")
            + (", theta fixed at 0" if res.dead_time_fixed else "")
            + ")"
        ),
    )
    typer.echo(f"{STD_ERROR}s: {res.stderr_method} (see 'epid fit-step --help')")
    if res.excluded:
        lin = run.info.linear_range
        where = f"u_lo..u_hi = {lin[0]:g}..{lin[1]:g} V" if lin else "a plateau of the output"
        typer.echo(
            f"left out of the joint fit ({where}): "
            + ", ".join(f"the step at {s.t:g} s to {s.u_after:.4g}" for s in res.excluded)
        )
    if res.residuals is not None:
        _render_residuals(res.residuals)
    if check is not None:
        print_table(
            [("fit", check.fit_percent, "%"), ("residual rms", check.rms, y_unit)],
            title=f"validation on {other} ({check.n} samples, the model simulated on its "
            "command from rest)",
        )
    typer.echo("")
    if not res.steps:
        if res.per_step_note:
            typer.echo(res.per_step_note)
        return
    srows = []
    for s in res.steps:
        st = s.step
        note = s.note
        if st.reversal and "reversal" not in note:
            note = "; ".join(x for x in ("reversal", note) if x)
        srows.append(
            (
                f"{st.t:.6g}",
                f"{st.size:+.4g}",
                fmt(s.T_p),
                fmt(to_display(s.K_p, k_unit)[0]),
                fmt(to_display(s.dead_time, "s", "theta")[0]),
                f"{s.fit_percent:.1f}",
                note,
            )
        )
    hdr = ("step at [s]", f"du [{u_unit}]", "T_p [s]", f"K_p [{display_unit(k_unit)}]",
           f"theta [{display_unit('s', 'theta')}]", "fit %", "note")  # fmt: skip
    print_cells(
        srows, hdr, title="each step on its own window (K_p: the step's apparent gain dy/du)"
    )
    if any(s.step.reversal for s in res.steps) and width > 0:  # not an estimate below 0
        typer.echo(
            f"reversal steps move the valve by |du| - {width:.3g} V only: their own K_p is the "
            "apparent gain; the joint K_p above has the play operator applied"
        )


def _render_residuals(w: Whiteness) -> None:
    """The verdict, then the autocorrelation in rows of five lags (* outside the band)."""
    typer.echo(f"residuals: {w.verdict}")
    if not w.white:
        typer.echo(
            "  expected with valve chatter (band-limited noise): the estimates stand and "
            "their intervals come from batch means; structure after each step in the "
            "residual plot (--plot) would mean the model does not fit"
        )
    cells = [f"{a:+.3f}{'*' if abs(a) > w.band else ' '}" for a in w.acf]
    rows = [
        [f"{k + 1}-{min(k + 5, len(cells))}", *cells[k : k + 5]] for k in range(0, len(cells), 5)
    ]
    print_cells(
        rows,
        ("lags", "autocorrelation"),
        title=f"residual autocorrelation, one lag = {w.lag_time:.4g} s, 99 % band "
        f"+-{w.band:.3g} (* outside)",
    )


# --------------------------------------------------------------------------- calibrate


@identification(
    commands,
    "calibrate",
    columns=("pressure_unit", "voltage_col", "pressure_col"),
    short_help="Fit the transducer line p = gain u_p + offset (Eq 9, Fig. 1b).",
)
def calibrate(ctx: Fit) -> Outcome:
    """Fit the pressure transducer line p = gain * u_p + offset (Eq. 9, Figure 1b).

    The log holds pairs of a reference pressure (column p_ref or p; unit from the header
    or --pressure-unit, MPa by default) and the transducer's voltage (column u_p or up, V).
    The reference is taken as exact and the voltage as noisy (classical calibration).
    Prints gain and offset with 95 % intervals, R^2 and the largest deviation in % of the
    full scale (the span of the reference pressures); --save writes [transducer], which
    every later command uses to turn transducer voltages into pressures. A point more than
    5 % of the span off a robust line is an outlier (named by row, left out of the fit);
    an outlier, R^2 under 0.99 or a point used more than 5 % off make the calibration
    implausible, and --save then refuses it unless --force.

    Example: epid calibrate data/calibration.csv --save
    """
    from epid.workflow import calibrate_file, calibrate_updates

    pressure_unit = ctx.column_options["pressure_unit"]
    if pressure_unit is not None and pressure_unit.strip().lower() in ("v", "mv", "raw"):
        raise UsageError(
            f"--pressure-unit {pressure_unit}: the reference pressure must be in a pressure "
            "unit (Pa, kPa, MPa, bar, mbar, psi)"
        )
    run = calibrate_file(ctx.log, ctx.project, **ctx.columns("u_p", "p_ref"))
    cal = run.result
    if ctx.save and not ctx.force and cal.problems:
        raise DataError(
            f"{ctx.log}: not saved, the calibration is implausible: {'; '.join(cal.problems)}; "
            "re-record the calibration, or give --force to save this line"
        )

    def plot(path):  # noqa: ANN001, ANN202
        from epid.plots.identify import plot_calibration

        plot_calibration(cal, path)

    return Outcome(
        payload={"file": str(ctx.log), **cal.to_dict()},
        units=cal.units(),
        render=lambda: _render_calibrate(run, ctx.project),
        columns=run.data.columns,
        plot=plot,
        updates=lambda: calibrate_updates(run),
        run=run,
        writes=("transducer",),
    )


def _render_calibrate(run: Run, project: Project) -> None:
    cal = run.result
    print_table(
        [
            ("gain", cal.gain, "Pa/V", *cal.ci_gain),
            ("offset", cal.offset, "Pa", *cal.ci_offset),
            ("R^2", f"{cal.r2:.6f}", ""),
            ("largest deviation", cal.max_error_fs_percent, "%"),
            ("full scale", cal.full_scale, "Pa"),
            ("rms residual", cal.rms_error, "Pa"),
            ("points used", cal.n_points, "1"),
            *[
                (f"outlier, row {o.row} (left out)", o.deviation_fs_percent, "%")
                for o in cal.outliers
            ],
        ],
        header=("quantity", "value", "unit", CI_LOW, CI_HIGH),
        title=f"transducer line from {run.log} (Eq. 9)",
    )
    from epid.workflow import is_paper_project

    sign = "-" if cal.offset < 0 else "+"
    typer.echo(
        f"p [MPa] = {cal.gain * 1e-6:.4g} u_p [V] {sign} {abs(cal.offset) * 1e-6:.4g}"
        + ("   (the paper: p = 0.248 u_p - 0.273)" if is_paper_project(project) else "")
    )
    from epid.identify.calibration import MAX_DEV_FS, R2_MIN

    limits = f"R^2 >= {R2_MIN:g}, every point within {MAX_DEV_FS:g} % of the full scale"
    if cal.plausible:
        typer.echo(f"plausible: {limits}")
    else:
        typer.echo(f"implausible ({limits}): " + "; ".join(cal.problems))


# -------------------------------------------------------------------------- hysteresis


class ValveName(StrEnum):
    A = "A"
    B = "B"


ValveOpt = Annotated[
    ValveName | None,
    typer.Option(
        "--valve",
        help="The swept valve: read u_A/p_A (up_A) or u_B/p_B. Default: u/p, or the "
        "valve whose command changes.",
    ),
]


@identification(commands, "hysteresis", columns=("input_col", "output_col", "output_unit"))
def hysteresis(ctx: Fit, valve: ValveOpt = None) -> Outcome:
    """Fit the E/P valve's static curve and hysteresis loop to a 0 -> 5 -> 0 V sweep.

    The log holds the valve command (u, or u_A / u_B) and the outlet pressure (p, or
    p_A / p_B; transducer voltages up_A / up_B are converted by the project's [transducer]
    line), one row per command step, each held until the pressure settled (Figure 2a).
    Each branch (split at the command's maximum) gives its dead-zone end, linear range,
    slope K_p, saturation knee and pressure; the loop its horizontal width and largest
    vertical gap; and the model of the whole loop (a play operator of width w, then the
    saturated line with rounded corners, the simulator's valve model) its fit %.
    --save writes [valve] from the model: its linear range u_lo..u_hi becomes the
    controller's command limits.

    Example: epid hysteresis data/sweep.csv --valve A --save
    """
    from epid.workflow import hysteresis_file, hysteresis_updates

    roles = ("u", "p") if valve is None else (f"u_{valve.value}", f"p_{valve.value}")
    which = None if valve is None else valve.value
    run = hysteresis_file(ctx.log, ctx.project, valve=which, **ctx.columns(*roles))
    hy, data = run.result, run.data
    u_role, p_role = run.info.u_role, run.info.p_role
    payload = {"file": str(ctx.log), "command": data.columns[u_role]}
    payload["pressure"] = data.columns[p_role]
    lo, hi = hy.model.linear_range

    def plot(path):  # noqa: ANN001, ANN202
        from epid.plots.identify import plot_hysteresis

        plot_hysteresis(hy, path)

    return Outcome(
        payload={**payload, **hy.to_dict()},
        units=hy.units(),
        render=lambda: _render_hysteresis(run),
        columns=run.data.columns,
        plot=plot,
        updates=lambda: hysteresis_updates(run),
        saved_note=f"; the controller's command limits are now {lo:.3g}-{hi:.3g} V",
        run=run,
        writes=("valve",),
    )


def _render_hysteresis(run: Run) -> None:
    hy, data = run.result, run.data
    u_role, p_role = run.info.u_role, run.info.p_role
    r, f, m = hy.rising, hy.falling, hy.model
    print_table(
        [
            ("K_p (slope)", r.K_p, "Pa/V", f.K_p),
            # a branch's own ends, not named u_dz, u_lo ...: those are the model's, below
            # (the values saved; one screen showed two different u_lo, issue 22)
            ("dead-zone end", r.u_dz, "V", f.u_dz),
            ("linear range, low end", r.u_lo, "V", f.u_lo),
            ("linear range, high end", r.u_hi, "V", f.u_hi),
            ("saturation knee", r.u_knee, "V", f.u_knee),
            ("saturation pressure", r.p_sat, "Pa", f.p_sat),
            ("corner half-width lo", r.knee_lo, "V", f.knee_lo),
            ("corner half-width hi", r.knee_hi, "V", f.knee_hi),
            ("branch fit", r.fit_percent, "%", f.fit_percent),
            ("points", r.n_points, "1", f.n_points),
        ],
        header=("branch", "rising", "unit", "falling"),
        title=f"valve static curve from {run.log} ({data.columns[u_role]}, {data.columns[p_role]})",
    )
    typer.echo("")
    print_table(
        [("width (horizontal gap)", hy.width_u, "V"), ("largest vertical gap", hy.gap_p, "Pa")],
        header=("loop", "value", "unit"),
    )
    typer.echo("")
    se = hy.model_stderr
    lo, hi = m.linear_range
    print_table(
        [
            ("u_dz", m.u_dz, "V", se["u_dz"]),
            ("slope", m.slope, "Pa/V", se["slope"]),
            ("p_sat", m.p_sat, "Pa", se["p_sat"]),
            ("width", m.width, "V", se["width"]),
            ("knee_lo", m.knee_lo, "V", se["knee_lo"]),
            ("knee_hi", m.knee_hi, "V", se["knee_hi"]),
            ("u_lo (linear range)", lo, "V"),
            ("u_hi (linear range)", hi, "V"),
            ("fit", hy.fit_percent, "%"),
        ],
        header=("model: play + saturated line", "value", "unit", STD_ERROR),
    )
