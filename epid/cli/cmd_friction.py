"""``epid breakaway`` (static friction and the offset u_co from a ramp log, Figure 5) and
``epid friction`` (the Stribeck curve of Eq. 2 from constant-velocity moves).

Both declare only what differs from the shared path of :mod:`epid.cli.identification`.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING, Annotated, Any

import typer

from epid.cli.bounds import bounded
from epid.cli.identification import Fit, Outcome, identification
from epid.cli.options import loaded_option
from epid.cli.render import CI_HIGH, CI_LOW, STD_ERROR, print_table

AREA_RANGE = (1e-6, 0.1)  # m^2, as epid.workflow.AREA_RANGE (not imported: --help stays light)

if TYPE_CHECKING:
    from epid.workflow import Run

__all__ = ["commands"]

commands = typer.Typer()

LoadedOpt = loaded_option("The load block was on: --save writes [friction.loaded].")


class Offset(StrEnum):
    static = "static"
    logged = "logged"


OffsetOpt = Annotated[
    Offset,
    typer.Option(
        "--offset",
        help="Which command --save writes as u_co: 'static' (default) or 'logged'.",
    ),
]


AreaOpt = Annotated[
    float | None,
    bounded(
        "--area",
        *AREA_RANGE,
        "m^2",
        help="Piston area in m^2 for the force area (p_A - p_B). Default: the project's A.",
    ),
]


@identification(commands, "breakaway")
def breakaway(
    ctx: Fit, loaded: LoadedOpt = False, offset: OffsetOpt = Offset.static, area: AreaOpt = None
) -> Outcome:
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
    from epid.workflow import breakaway_file, breakaway_updates, plot_breakaway

    run = breakaway_file(ctx.log, ctx.project, loaded=loaded, area=area, **ctx.columns())
    key = "u_static" if offset is Offset.static else "u_co"
    payload = {**run.result.to_dict(), "area": run.info.area, "force": run.info.force}
    return Outcome(
        payload=payload,
        units={**run.result.units(), "area": "m^2"},
        render=lambda: _render_breakaway(run),
        columns=run.data.columns,
        plot=lambda path: plot_breakaway(run, path, offset.value),
        updates=lambda: breakaway_updates(run, loaded, offset.value, project=ctx.project),
        source=f"epid breakaway {ctx.log} ({key})",
        saved_note=f" (u_co = {key})",
        run=run,
        writes=(f"friction.{'loaded' if loaded else 'unloaded'}",),
    )


def _render_breakaway(run: Run) -> None:
    res = run.result
    for e in res.events:
        if e.u_co is not None:
            side = "A" if e.direction > 0 else "B"
        else:
            side = "+x" if e.direction > 0 else "-x"
        r = e.runaway
        F_c = None if r is None else r.F_c
        rows = [
            (f"F_s = {run.info.force}", e.F_s, "N", e.sigma_F),
            ("u_co (logged command)", e.u_co, "V", e.sigma_u),
            ("u_static (static curve, other vented)", e.u_static, "V"),
            ("t_break", e.t_break, "s", e.sigma_t),
            ("direction", e.direction, "1"),
            ("ramp rate", e.rate, "V/s"),
            ("valve lag rate*T_p", e.lag, "V"),
            ("x at rest", e.x_rest, "m"),
            ("F_c from the run-away", F_c, "N", None if F_c is None else r.stderr),
            ("run-away speed (dF_c/dk_f = -it)", None if F_c is None else r.w_mean, "m/s"),
        ]
        print_table(
            [(r_[0], "n/a" if r_[1] is None else r_[1], *r_[2:]) for r_ in rows],
            header=("quantity", "value", "unit", STD_ERROR),
            title=f"breakaway {side}",
        )
        if r is not None and r.note:
            typer.echo(f"note: {r.note}")
        typer.echo("")
    _direction_table(res)


def _direction_table(res: Any) -> None:
    """F_s and F_c per direction, their means and the asymmetries, with 95 % intervals."""
    rows: list[tuple] = []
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
        for k, label, unit in (("F_s", "F_s (mean)", "N"), ("u_co", "u_co (mean)", "V"),
                               ("u_static", "u_static (mean)", "V")):  # fmt: skip
            v = res.mean(k)
            rows.append((label, "n/a" if v is None else v, unit))
    if rows:
        print_table(rows, header=("by direction", "value", "unit", CI_LOW, CI_HIGH))


BiasOpt = Annotated[
    bool, typer.Option("--bias", help="Also fit a constant force offset (a sensor zero error).")
]


@identification(
    commands,
    "friction",
    short_help="Fit the Stribeck friction curve (Eq 2) to constant-speed moves.",
)
def friction(
    ctx: Fit, loaded: LoadedOpt = False, area: AreaOpt = None, bias: BiasOpt = False
) -> Outcome:
    """The Stribeck friction curve of Eq. 2 from constant-velocity moves, with intervals.

    The log holds time, the position x and the force F that an external drive applies to
    the slider (+ towards +x, through a load cell) while it moves the slider at several
    constant speeds both ways, and the chamber pressures p_A, p_B (either may be absent:
    a vented chamber; a single pressure given as --col p=N counts as p_A, the chamber that
    pushes towards +x). On each stretch of constant speed F_f = F + A (p_A - p_B); the fit
    gives F_c, F_s, v_s, delta and k_f with 95 % intervals.

    With moves both ways F_c (and F_s, v_s when the speeds span the Stribeck region each
    way) are fitted per direction: the table gives their mean, each direction's value and
    the asymmetry (+x - -x)/2 with its interval; k_f and delta are shared. A force sensor's
    zero error looks exactly like an asymmetry of F_c: --bias fits the offset with one F_c
    for both ways instead.

    --save writes F_c, F_s, v_s, delta (and F_c_asym, F_s_asym: the asymmetry when its
    interval excludes zero, else 0) to [friction.unloaded] (or .loaded) and k_f to [plant].

    Example: epid friction data/friction.csv --plot friction.png
    """
    from epid.workflow import friction_file, friction_updates

    run = friction_file(ctx.log, ctx.project, **ctx.columns(), area=area, bias=bias)
    fit = run.result

    def plot(path):  # noqa: ANN001, ANN202
        from epid.plots.friction import plot_friction

        plot_friction(fit, path)

    return Outcome(
        payload={**fit.to_dict(), "area": run.info.area},
        units={**fit.units(), "area": "m^2"},
        render=lambda: _render_friction(run),
        columns=run.data.columns,
        plot=plot,
        updates=lambda: friction_updates(run, ctx.project, loaded),
        run=run,
        writes=(f"friction.{'loaded' if loaded else 'unloaded'}", "plant.k_f"),
    )


def _render_friction(run: Run) -> None:
    from epid.identify.friction import NAMES, SIDED, UNITS

    fit = run.result
    rows = []
    for name in (*NAMES, "bias"):
        val = fit.value(name) if name != "bias" else fit.bias
        if val is None:
            if name != "bias":
                rows.append((name, "not identified", ""))
            continue
        lo, hi = fit.ci.get(name, (float("nan"), float("nan")))
        label = f"{name} (mean of both ways)" if name in fit.asym else name
        rows.append((label, val, UNITS[name], lo, hi))
    print_table(
        rows,
        header=("parameter", "value", "unit", CI_LOW, CI_HIGH),
        title=f"Stribeck friction, Eq. 2 ({fit.model}; {len(fit.segments)} segments, "
        f"rms {fit.rms:.3g} N)",
    )
    if not fit.by_direction:
        return
    rows = []
    for name in (k for k in SIDED if k in fit.asym):
        unit = UNITS[name]
        rows.append((f"{name} towards +x", fit.side(name, 1), unit, *fit.side_ci[f"{name}+"]))
        rows.append((f"{name} towards -x", fit.side(name, -1), unit, *fit.side_ci[f"{name}-"]))
        rows.append((f"{name} asymmetry (+x - -x)/2", fit.asym[name], unit, *fit.asym_ci[name]))
    typer.echo("")
    print_table(rows, header=("by direction", "value", "unit", CI_LOW, CI_HIGH))
