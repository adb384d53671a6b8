"""Identification from logs: ``epid fit-step`` (the pressure lag, Eq. 8, Figures 1a and 7).

``epid calibrate`` and ``epid hysteresis`` join this module in their own sections.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from epid.cli.app import app
from epid.cli.common import (
    ForceOpt,
    JsonOpt,
    PlotOpt,
    ProjectOpt,
    SaveOpt,
    check_writable,
    command,
    print_json,
    print_table,
)
from epid.cli.logopts import (
    ColOpt,
    InputColOpt,
    OutputColOpt,
    OutputUnitOpt,
    TimeColOpt,
    TimeUnitOpt,
    UnitOpt,
)
from epid.errors import DataError, UsageError

LogArg = Annotated[
    Path, typer.Argument(exists=True, dir_okay=False, readable=True, help="The log file.")
]


# ---------------------------------------------------------------------------- fit-step
# (self-contained section: its own imports, so the other commands of this module can
# change without touching it)

_NoDeadTimeOpt = Annotated[
    bool, typer.Option("--no-dead-time", help="Fix the dead time theta at 0 (default: fit it).")
]


@app.command("fit-step")
@command
def fit_step_cmd(
    log: LogArg,
    no_dead_time: _NoDeadTimeOpt = False,
    time_col: TimeColOpt = None,
    input_col: InputColOpt = None,
    output_col: OutputColOpt = None,
    time_unit: TimeUnitOpt = None,
    output_unit: OutputUnitOpt = None,
    col: ColOpt = None,
    unit: UnitOpt = None,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = None,
    save: SaveOpt = False,
    force: ForceOpt = False,
) -> None:
    """Fit the pressure lag K_p/(T_p s + 1) with a dead time to a step log (Eq. 8, Fig. 1a, 7).

    The log holds time, the valve command u [V] and the pressure (p, or the transducer
    voltage u_p, converted by the project's [transducer] line, Eq. 9), with one step or
    many (a staircase, up and down). Steps are found in the command; the model is fitted
    by least squares to the exact response to the logged (held) command, jointly over all
    steps and on each step's own window; the initial level is estimated. K_p is dp/du.
    For a pressure log the joint fit applies the valve's hysteresis (a play operator of the
    project's [valve] width) to the command, so reversal steps (flagged in the step table,
    their apparent gain is lower) do not bias K_p. --output-unit raw fits any first-order
    log (a heater): K is then in output units per input unit and no hysteresis is applied.
    The 95 % intervals are from the Jacobian (noise correlation accounted for when the
    residuals are correlated, e.g. valve chatter); fit % is NRMSE as in MATLAB's compare.
    --save writes [pressure] T_p, K_p.

    Example: epid fit-step data/step.csv --plot step.png --save
    """
    import warnings

    from epid.cli.logopts import column_map
    from epid.errors import EpidWarning
    from epid.identify.step import fit_step
    from epid.logs import read_log
    from epid.params import DEFAULT_PROJECT, load_project, save_project

    proj = load_project(project)
    if plot is not None:
        check_writable(plot, force)
    opts = column_map(
        time_col=time_col,
        input_col=input_col,
        output_col=output_col,
        time_unit=time_unit,
        output_unit=output_unit,
        col=col,
        unit=unit,
    )
    data = read_log(log, ["u", "p"], **opts, transducer=proj.transducer)
    y_unit = data.units["p"] if data.units["p"] in ("Pa", "V") else "raw"
    u_unit = data.units["u"] if data.units["u"] == "V" else "raw"
    pressure = y_unit == "Pa"
    if save and not pressure:
        raise UsageError(
            f"--save writes [pressure] T_p, K_p, but {log}'s output column "
            f"{data.columns['p']} is {data.units['p']}, not a pressure; drop --save, or give "
            "--output-unit V|Pa|kPa|MPa|bar"
        )
    width = proj.valve.width if pressure and u_unit == "V" else 0.0
    names = {"u": f"command column {data.columns['u']}", "y": f"output column {data.columns['p']}"}
    try:
        res = fit_step(
            data.t,
            data["u"],
            data["p"],
            dead_time=not no_dead_time,
            play_width=width,
            T_hint=proj.pressure.T_p if pressure else None,
            names=names,
            warn_reversals=pressure,
        )
    except DataError as exc:
        raise DataError(f"{log}: {exc}") from None
    for w in res.warnings:
        warnings.warn(w, EpidWarning, stacklevel=1)
    if plot is not None:
        from epid.identify.step import step_model
        from epid.plots.step import plot_step_fit

        yhat = step_model(
            data.t, data["u"], res.T_p, res.K_p, res.dead_time, res.initial_level, width,
            z0=res.z_initial,
        )  # fmt: skip
        scale, ylab = (1e-6, "p [MPa]") if pressure else (1.0, f"{data.columns['p']} (raw)")
        plot_step_fit(res, data.t, data["u"], data["p"], yhat, plot, ylab, scale,
                      f"{data.columns['u']} [{u_unit}]")  # fmt: skip
    path = project or DEFAULT_PROJECT
    if save:
        new = proj.updated(
            "pressure", {"T_p": res.T_p, "K_p": res.K_p}, source=f"epid fit-step {log}"
        )
        save_project(new, path)
    k_unit = f"{y_unit}/{u_unit}"
    if json_out:
        d = res.to_dict()
        payload = {
            "file": str(log),
            "command": data.columns["u"],
            "output": data.columns["p"],
            **d,
        }
        units = res.units(y_unit, u_unit)
        print_json(payload, units)
        return
    rows = []
    for key, label, unit_ in (
        ("T_p", "T_p", "s"),
        ("K_p", "K_p", k_unit),
        ("dead_time", "theta", "s"),
        ("initial_level", "initial level", y_unit),
    ):
        lo, hi = res.ci95[key]
        rows.append((label, getattr(res, key), unit_, res.stderr[key], lo, hi))
    rows.append(("fit", res.fit_percent, "%"))
    rows.append(("residual rms", res.rms, y_unit))
    if width:
        rows.append(("valve play applied", width, "V"))
    print_table(
        rows,
        header=("quantity", "value", "unit", "std. error", "95% low", "95% high"),
        title=(
            f"first-order step fit of {log} ({len(res.steps)} step(s), {res.n} samples"
            + (", theta fixed at 0" if res.dead_time_fixed else "")
            + ")"
        ),
    )
    typer.echo(f"std. errors: {res.stderr_method} (see 'epid fit-step --help')")
    typer.echo("")
    from epid.units import to_display

    srows = []
    for s in res.steps:
        st = s.step
        note = s.note
        if st.reversal and not note.startswith("reversal"):
            note = "; ".join(x for x in ("reversal", note) if x)
        srows.append(
            (
                f"{st.t:.6g}",
                f"{st.size:+.4g}",
                f"{s.T_p:.4g}",
                f"{to_display(s.K_p, k_unit)[0]:.4g}",
                f"{s.dead_time:.4g}",
                f"{s.fit_percent:.1f}",
                note,
            )
        )
    hdr = ("step at [s]", f"du [{u_unit}]", "T_p [s]", f"K_p [{_disp_unit(k_unit)}]",
           "theta [s]", "fit %", "note")  # fmt: skip
    widths = [max(len(h), *(len(r[i]) for r in srows)) for i, h in enumerate(hdr)]
    typer.echo("each step on its own window (K_p: the step's apparent gain dp/du)")
    typer.echo("  ".join(h.ljust(w) for h, w in zip(hdr, widths, strict=True)).rstrip())
    for r in srows:
        typer.echo("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    if any(s.step.reversal for s in res.steps) and width:
        typer.echo(
            f"reversal steps move the valve by |du| - {width:g} V only: their own K_p is the "
            "apparent gain; the joint K_p above has the play operator applied"
        )
    if save:
        typer.echo(f"saved [pressure] T_p, K_p to {path}")
    if plot is not None:
        typer.echo(f"wrote {plot}")


def _disp_unit(unit: str) -> str:
    from epid.units import display_unit

    return display_unit(unit)
