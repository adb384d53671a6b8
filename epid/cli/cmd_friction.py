"""``epid breakaway`` (static friction and the offset u_co from a ramp log, Figure 5) and
``epid friction`` (the Stribeck curve of Eq. 2 from constant-velocity moves)."""

from __future__ import annotations

from enum import StrEnum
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
from epid.cli.logopts import ColOpt, UnitOpt

LogArg = Annotated[
    Path, typer.Argument(exists=True, dir_okay=False, readable=True, help="The log file.")
]
LoadedOpt = Annotated[
    bool,
    typer.Option("--loaded", help="The load block was on: --save writes [friction.loaded]."),
]


class Offset(StrEnum):
    static = "static"
    logged = "logged"


@app.command("breakaway")
@command
def breakaway_cmd(
    log: LogArg,
    loaded: LoadedOpt = False,
    offset: Annotated[
        Offset,
        typer.Option(
            "--offset",
            help="Which command --save writes as u_co: 'static' (default) or 'logged'.",
        ),
    ] = Offset.static,
    col: ColOpt = None,
    unit: UnitOpt = None,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = None,
    save: SaveOpt = False,
    force: ForceOpt = False,
) -> None:
    """Static friction F_s and the offset u_co from a ramp log (the paper's Figure 5).

    The log holds time, both commands (u_A, u_B), both chamber pressures (transducer
    voltages up_A/up_B, or pressures) and the position (m, mm or potentiometer V) while one
    valve ramps slowly and the other is held; a ramp each way gives one event per
    direction. The motion onset is found by a change-point fit of the position (robust to
    the potentiometer's noise and 12-bit steps); at that instant F_s = A |p_A - p_B|, u_co
    is the active valve's logged command, and u_static the steady command whose pressure
    on the valve's rising static curve is F_s / A.

    Which offset the controller uses: u_static (what --save writes unless --offset logged).
    The controller adds u_co to the active valve and vents the other one, and near rest it
    acts quasi-statically, so the chamber reaches the static pressure of its command: the
    offset that just balances F_s is the static equivalent with the opposite chamber
    vented. The logged command also holds the valve lag (about rate x T_p on a ramp) and
    whatever back pressure the test kept in the other chamber, which are properties of the
    test, not of the drive. The paper prints the logged values (1.85 V, 2.25 V; the project
    defaults); unloaded they agree with u_static, loaded the paper's test had about 35 kPa
    in the opposite chamber (u_static 2.08 V, see data/README.md).

    Example: epid breakaway data/ramp.csv --save
    """
    from epid.cli.logopts import column_map
    from epid.identify.breakaway import find_breakaways
    from epid.logs import read_log
    from epid.params import DEFAULT_PROJECT, load_project, save_project
    from epid.valve import Curve

    proj = load_project(project)
    if plot is not None:
        check_writable(plot, force)
    opts = column_map(col=col, unit=unit)
    data = read_log(
        log,
        ["u_A", "u_B", "p_A", "p_B", "x"],
        **opts,
        transducer=proj.transducer,
        K_m=proj.plant.K_m,
    )
    pl = proj.plant
    res = find_breakaways(
        data.t,
        data["u_A"],
        data["u_B"],
        data["p_A"],
        data["p_B"],
        data["x"],
        A=pl.A,
        curve=Curve.from_valve(proj.valve),
        T_p=proj.pressure.T_p,
        quantum=1.0 / (pl.K_AD * pl.K_m),
        stroke=pl.stroke,
        where=str(log),
    )
    if plot is not None:
        from epid.plots.friction import plot_breakaway

        plot_breakaway(
            res, data.t, data["u_A"], data["u_B"], data["p_A"], data["p_B"], data["x"], plot
        )
    section = "friction.loaded" if loaded else "friction.unloaded"
    key = "u_static" if offset is Offset.static else "u_co"
    if save:
        u_save = res.mean(key)
        if u_save is None:
            from epid.errors import DataError

            raise DataError(
                f"{log}: no static-equivalent offset (the breakaway pressure is outside the "
                "valve's curve); use --offset logged"
            )
        path = project or DEFAULT_PROJECT
        values = {"F_s": res.mean("F_s"), "u_co": u_save}
        new = proj.updated(section, values, source=f"epid breakaway {log} ({key})")
        save_project(new, path)
    if json_out:
        print_json(res.to_dict(), res.units())
        return
    for e in res.events:
        side = "A" if e.direction > 0 else "B"
        rows = [
            ("F_s = A |p_A - p_B|", e.F_s, "N", e.sigma_F),
            ("u_co (logged command)", e.u_co, "V", e.sigma_u),
            ("u_static (static curve, other vented)", e.u_static, "V"),
            ("t_break", e.t_break, "s", e.sigma_t),
            ("direction", e.direction, "1"),
            ("ramp rate", e.rate, "V/s"),
            ("valve lag rate*T_p", e.lag, "V"),
            ("x at rest", e.x_rest, "m"),
        ]
        print_table(
            [(r[0], "n/a" if r[1] is None else r[1], *r[2:]) for r in rows],
            header=("quantity", "value", "unit", "std"),
            title=f"breakaway {side}",
        )
        typer.echo("")
    if len(res.events) > 1:
        means = [
            ("F_s (mean)", res.mean("F_s"), "N"),
            ("u_co (mean)", res.mean("u_co"), "V"),
            ("u_static (mean)", res.mean("u_static"), "V"),
        ]
        print_table([(a, "n/a" if b is None else b, c) for a, b, c in means])
    if save:
        typer.echo(f"saved [{section}] F_s and u_co (= {key}) to {path}")
    if plot is not None:
        typer.echo(f"wrote {plot}")


@app.command("friction")
@command
def friction_cmd(
    log: LogArg,
    loaded: LoadedOpt = False,
    area: Annotated[
        float | None,
        typer.Option(
            "--area",
            help="Piston area in m^2 for F_f = F + area (p_A - p_B). Default: the project's A.",
        ),
    ] = None,
    bias: Annotated[
        bool,
        typer.Option("--bias", help="Also fit a constant force offset (a sensor zero error)."),
    ] = False,
    col: ColOpt = None,
    unit: UnitOpt = None,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = None,
    save: SaveOpt = False,
    force: ForceOpt = False,
) -> None:
    """The Stribeck friction curve of Eq. 2 from constant-velocity moves, with intervals.

    The log holds time, the position x and the force F that an external drive applies to
    the slider (+ towards +x, through a load cell) while it moves the slider at several
    constant speeds both ways, and the chamber pressures p_A, p_B (either may be absent:
    a vented chamber; a single pressure given as --col p=N counts as p_A, the chamber that
    pushes towards +x). On each stretch of constant speed F_f = F + A (p_A - p_B); the fit
    gives F_c, F_s, v_s, delta and k_f with 95 % intervals. --save writes F_c, F_s, v_s,
    delta to [friction.unloaded] (or .loaded) and k_f to [plant].

    Example: epid friction data/friction.csv --plot friction.png
    """
    from epid.cli.logopts import column_map
    from epid.errors import DataError, EpidWarning, UsageError
    from epid.identify.friction import friction_from_log
    from epid.logs import read_log
    from epid.params import DEFAULT_PROJECT, load_project, save_project

    proj = load_project(project)
    if plot is not None:
        check_writable(plot, force)
    if area is not None and not area > 0:
        raise UsageError(f"--area {area}: the piston area must be positive (m^2)")
    opts = column_map(col=col, unit=unit)
    optional = ["p_A", "p_B"]
    if "p" in opts["columns"]:
        if "p_A" in opts["columns"]:
            raise UsageError("--col p and --col p_A name the same chamber; give one of them")
        optional = ["p", "p_B"]
    data = read_log(
        log, ["x", "F"], optional, **opts, transducer=proj.transducer, K_m=proj.plant.K_m
    )
    p_A = data["p"] if "p" in data else (data["p_A"] if "p_A" in data else None)
    p_B = data["p_B"] if "p_B" in data else None
    if p_A is None and p_B is None:
        import warnings

        warnings.warn(
            f"{log}: no chamber pressure columns; taking the friction as F alone",
            EpidWarning,
            stacklevel=2,
        )
        p_A = 0.0 * data["x"]
    elif p_A is None:
        p_A = 0.0 * p_B
    A = area if area is not None else proj.plant.A
    fit = friction_from_log(data.t, data["x"], data["F"], p_A, p_B, A=A, bias=bias, where=str(log))
    if fit.F_c < 0:
        raise DataError(
            f"{log}: the friction points along the motion (F_c = {fit.F_c:.3g} N): the force "
            "or the pressure acts the other way; F must push towards +x and p_A towards +x "
            "(map a pressure that pushes towards -x to p_B)"
        )
    if plot is not None:
        from epid.plots.friction import plot_friction

        plot_friction(fit, plot)
    section = "friction.loaded" if loaded else "friction.unloaded"
    if save:
        if fit.model != "stribeck":
            raise DataError(
                f"{log}: only {fit.model} could be fitted; --save needs all of F_c, F_s, v_s, "
                "delta and k_f (moves at more speeds)"
            )
        path = project or DEFAULT_PROJECT
        src = f"epid friction {log}"
        new = proj.updated(
            section,
            {"F_c": fit.F_c, "F_s": fit.F_s, "v_s": fit.v_s, "delta": fit.delta},
            source=src,
        )
        new = new.updated("plant", {"k_f": fit.k_f}, source=src)
        save_project(new, path)
    if json_out:
        d = fit.to_dict()
        d["area"] = A
        u = fit.units()
        u["area"] = "m^2"
        print_json(d, u)
        return
    from epid.identify.friction import NAMES, UNITS

    rows = []
    for name in (*NAMES, "bias"):
        val = fit.value(name) if name != "bias" else fit.bias
        if val is None:
            if name != "bias":
                rows.append((name, "not identified", ""))
            continue
        lo, hi = fit.ci.get(name, (float("nan"), float("nan")))
        rows.append((name, val, UNITS[name], lo, hi))
    print_table(
        rows,
        header=("parameter", "value", "unit", "95% lo", "95% hi"),
        title=f"Stribeck friction, Eq. 2 ({fit.model}; {len(fit.segments)} segments, "
        f"rms {fit.rms:.3g} N)",
    )
    if save:
        typer.echo(f"saved [{section}] F_c, F_s, v_s, delta and [plant] k_f to {path}")
    if plot is not None:
        typer.echo(f"wrote {plot}")
