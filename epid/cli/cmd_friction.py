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
)
from epid.cli.logopts import ColOpt, LogArg, UnitOpt

LoadedOpt = Annotated[
    bool,
    typer.Option("--loaded", help="The load block was on: --save writes [friction.loaded]."),
]


def check_area(area: float | None) -> None:
    """--area: a finite piston area in (0, 1) m^2, refused at the edge (exit 2)."""
    from epid.workflow import _check_area

    _check_area(area)


class Offset(StrEnum):
    static = "static"
    logged = "logged"


AreaOpt = Annotated[
    float | None,
    typer.Option(
        "--area",
        metavar="M^2",
        help="Piston area in m^2 for the force area (p_A - p_B), between 0 and 1 "
        "(the paper's 15 mm bore: 1.767e-4). Default: the project's A.",
    ),
]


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
    area: AreaOpt = None,
    col: ColOpt = None,
    unit: UnitOpt = None,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    plot: PlotOpt = None,
    save: SaveOpt = False,
    force: ForceOpt = False,
) -> None:
    """Static friction F_s, offset u_co (Figure 5) and F_c from the run-away, from a ramp log.

    The log holds time, both commands (u_A, u_B), both chamber pressures (transducer
    voltages up_A/up_B, or pressures) and the position (m, mm or potentiometer V) while one
    valve ramps slowly and the other is held; a ramp each way gives one event per
    direction. The motion onset is found by a change-point fit of the position (robust to
    the potentiometer's noise and 12-bit steps); at that instant F_s = A |p_A - p_B|, u_co
    is the active valve's logged command, and u_static the steady command whose pressure
    on the valve's rising static curve is F_s / A.

    Other logs: one pressure only (--col p=N, the other chamber vented, with --area when
    the piston is not the project's), or a force sensor column F (the force on the slider,
    + towards +x) with or without pressures; without commands there is no u_co.

    F_c (Coulomb friction) comes from the slide after each breakaway, no force sensor
    needed: m dv/dt = A (p_A - p_B) - F_c - k_f v (Eq. 1 and 2 once the Stribeck drop has
    decayed), integrated over the fast part of the slide, with the project's moving mass
    (m_p, + m_L with --loaded) and k_f. Its 95 % interval also covers the Stribeck speeds
    5-40 mm/s (0.25-2 x the default v_s; 0.8-1.25 x a v_s from 'epid friction'), so a slow
    run-away gets a wide interval. A wrong k_f moves F_c by dk_f times the run-away speed
    (shown). Per direction: F_c towards +x and -x and their asymmetry (+x - -x)/2.

    Which offset the controller uses: u_static (what --save writes unless --offset logged).
    The controller adds u_co to the active valve and vents the other one, and near rest it
    acts quasi-statically, so the chamber reaches the static pressure of its command: the
    offset that just balances F_s is the static equivalent with the opposite chamber
    vented. The logged command also holds the valve lag (about rate x T_p on a ramp) and
    whatever back pressure the test kept in the other chamber, which are properties of the
    test, not of the drive. The paper prints the logged values (1.85 V, 2.25 V; the project
    defaults); unloaded they agree with u_static, loaded the paper's test had about 35 kPa
    in the opposite chamber (u_static 2.08 V, see data/README.md).

    --save writes [friction.unloaded] (or .loaded) F_s, u_co and F_c; with both directions
    F_s and F_c are their means and F_s_asym, F_c_asym half their differences (0 when the
    difference's 95 % interval holds zero). An F_c measured by 'epid friction' is kept.
    While F_c is not identified it is 0.7 F_s.

    Example: epid breakaway data/ramp.csv --save
    """
    from epid.cli.logopts import column_map
    from epid.params import DEFAULT_PROJECT, load_project, save_project
    from epid.workflow import apply_updates, breakaway_file, breakaway_updates, plot_breakaway

    check_area(area)
    proj = load_project(project)
    if plot is not None:
        check_writable(plot, force)
    run = breakaway_file(log, proj, loaded=loaded, area=area, **column_map(col=col, unit=unit))
    res = run.result
    if plot is not None:
        plot_breakaway(run, plot)
    section = "friction.loaded" if loaded else "friction.unloaded"
    key = "u_static" if offset is Offset.static else "u_co"
    if save:
        path = project or DEFAULT_PROJECT
        updates = breakaway_updates(run, loaded, offset.value, project=proj)
        save_project(apply_updates(proj, updates, f"epid breakaway {log} ({key})"), path)
    if json_out:
        d, u = res.to_dict(), res.units()
        d.update(area=run.info["area"], force=run.info["force"])
        u["area"] = "m^2"
        print_json(d, u)
        return
    for e in res.events:
        side = (
            ("A" if e.direction > 0 else "B")
            if e.u_co is not None
            else f"{e.direction:+d}"[0] + "x"
        )
        r = e.runaway
        rows = [
            (f"F_s = {run.info['force']}", e.F_s, "N", e.sigma_F),
            ("u_co (logged command)", e.u_co, "V", e.sigma_u),
            ("u_static (static curve, other vented)", e.u_static, "V"),
            ("t_break", e.t_break, "s", e.sigma_t),
            ("direction", e.direction, "1"),
            ("ramp rate", e.rate, "V/s"),
            ("valve lag rate*T_p", e.lag, "V"),
            ("x at rest", e.x_rest, "m"),
            ("F_c from the run-away", None if r is None else r.F_c, "N",
             None if r is None or r.F_c is None else r.stderr),
            ("run-away speed (dF_c/dk_f = -it)", None if r is None else r.w_mean, "m/s"),
        ]  # fmt: skip
        print_table(
            [(r_[0], "n/a" if r_[1] is None else r_[1], *r_[2:]) for r_ in rows],
            header=("quantity", "value", "unit", "std"),
            title=f"breakaway {side}",
        )
        if r is not None and r.note:
            typer.echo(f"note: {r.note}")
        typer.echo("")
    _direction_table(res)
    if save:
        written = ", ".join(updates[section])
        typer.echo(f"saved [{section}] {written} (u_co = {key}) to {path}")
    if plot is not None:
        typer.echo(f"wrote {plot}")


def _direction_table(res) -> None:  # noqa: ANN001
    """F_s and F_c per direction, their means and the asymmetry, with 95 % intervals."""
    rows = []
    for d, name in ((1, "+x"), (-1, "-x")):
        F_s = res.breakaway_force(d)
        if F_s is not None:
            rows.append((f"F_s towards {name}", F_s, "N"))
    b = res.breakaway_asymmetry()
    if b is not None:
        rows.append(("F_s asymmetry (+x - -x)/2", b.asym, "N", *b.ci))
    for d, name in ((1, "+x"), (-1, "-x")):
        r = res.coulomb(d)
        if r is not None:
            rows.append((f"F_c towards {name}", r.F_c, "N", *r.ci))
    a = res.asymmetry()
    if a is not None:
        rows.append(("F_c mean of both", a.F_c, "N"))
        rows.append(("F_c asymmetry (+x - -x)/2", a.asym, "N", *a.ci))
    if len(res.events) > 1:
        for k, label in (("F_s", "F_s (mean)"), ("u_co", "u_co (mean)"),
                         ("u_static", "u_static (mean)")):  # fmt: skip
            v = res.mean(k)
            rows.append((label, "n/a" if v is None else v, "N" if k == "F_s" else "V"))
    if rows:
        print_table(rows, header=("by direction", "value", "unit", "95% low", "95% high"))


@app.command(
    "friction", short_help="Fit the Stribeck friction curve (Eq 2) to constant-speed moves."
)
@command
def friction_cmd(
    log: LogArg,
    loaded: LoadedOpt = False,
    area: AreaOpt = None,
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
    from epid.params import DEFAULT_PROJECT, load_project, save_project
    from epid.workflow import apply_updates, friction_file, friction_updates

    check_area(area)
    proj = load_project(project)
    if plot is not None:
        check_writable(plot, force)
    run = friction_file(log, proj, **column_map(col=col, unit=unit), area=area, bias=bias)
    fit, A = run.result, run.info["area"]
    if plot is not None:
        from epid.plots.friction import plot_friction

        plot_friction(fit, plot)
    section = "friction.loaded" if loaded else "friction.unloaded"
    if save:
        path = project or DEFAULT_PROJECT
        updates = friction_updates(run, proj, loaded)
        save_project(apply_updates(proj, updates, f"epid friction {log}"), path)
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
