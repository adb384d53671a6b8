"""``epid breakaway`` (static friction and the offset u_co from a ramp log, Figure 5) and
``epid friction`` (the Stribeck curve of Eq. 2 from constant-velocity moves)."""

from __future__ import annotations

from enum import StrEnum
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
    report_reads,
    save_result,
    use_project,
)
from epid.cli.logopts import ColOpt, LogArg, UnitOpt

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
    from epid.workflow import breakaway_file, breakaway_updates, plot_breakaway

    proj, where = use_project(project)
    if plot is not None:
        check_writable(plot, force)
    run = breakaway_file(log, proj, **column_map(col=col, unit=unit))
    section = "friction.loaded" if loaded else "friction.unloaded"
    report_reads(proj, run, written=(f"{section}.F_s", f"{section}.u_co"))
    res = run.result
    if plot is not None:
        plot_breakaway(run, plot)
    key = "u_static" if offset is Offset.static else "u_co"
    path = where.save_path
    if save:
        updates = breakaway_updates(run, loaded, offset.value)
        save_result(proj, where, updates, f"epid breakaway {log} ({key})", command="breakaway",
                    run=run)  # fmt: skip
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


@app.command(
    "friction", short_help="Fit the Stribeck friction curve (Eq 2) to constant-speed moves."
)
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
    from epid.workflow import friction_file, friction_updates

    proj, where = use_project(project)
    if plot is not None:
        check_writable(plot, force)
    run = friction_file(log, proj, **column_map(col=col, unit=unit), area=area, bias=bias)
    report_reads(proj, run, written=("plant.k_f",))
    fit, A = run.result, run.info["area"]
    if plot is not None:
        from epid.plots.friction import plot_friction

        plot_friction(fit, plot)
    section = "friction.loaded" if loaded else "friction.unloaded"
    path = where.save_path
    if save:
        updates = friction_updates(run, proj, loaded)
        save_result(proj, where, updates, f"epid friction {log}", command="friction", run=run)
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
        written = ", ".join(updates[section])
        typer.echo(f"saved [{section}] {written} and [plant] k_f to {path}")
    if plot is not None:
        typer.echo(f"wrote {plot}")
