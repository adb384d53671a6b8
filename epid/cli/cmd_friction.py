"""``epid breakaway`` (static friction and the offset u_co from a ramp log, Figure 5) and
``epid friction`` (the Stribeck curve of Eq. 2 from constant-velocity moves).

Both declare only what differs from the shared path of :mod:`epid.cli.identification`.
"""

from __future__ import annotations

from enum import StrEnum
from typing import TYPE_CHECKING, Annotated

import typer

from epid.cli.bounds import bounded
from epid.cli.identification import Fit, Outcome, identification
from epid.cli.options import loaded_option
from epid.cli.render import CI_HIGH, CI_LOW, STD_ERROR, print_table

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


@identification(commands, "breakaway")
def breakaway(ctx: Fit, loaded: LoadedOpt = False, offset: OffsetOpt = Offset.static) -> Outcome:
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
    from epid.workflow import breakaway_file, breakaway_updates, plot_breakaway

    run = breakaway_file(ctx.log, ctx.project, **ctx.columns())
    key = "u_static" if offset is Offset.static else "u_co"
    return Outcome(
        payload=run.result.to_dict(),
        units=run.result.units(),
        render=lambda: _render_breakaway(run),
        columns=run.data.columns,
        plot=lambda path: plot_breakaway(run, path, offset.value),
        updates=lambda: breakaway_updates(run, loaded, offset.value),
        source=f"epid breakaway {ctx.log} ({key})",
        saved_note=f" (u_co = {key})",
        run=run,
        writes=(f"friction.{'loaded' if loaded else 'unloaded'}",),
    )


def _render_breakaway(run: Run) -> None:
    res = run.result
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
            header=("quantity", "value", "unit", STD_ERROR),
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


AreaOpt = Annotated[
    float | None,
    bounded(
        "--area",
        1e-6,
        0.1,
        "m^2",
        help="Piston area in m^2 for F_f = F + area (p_A - p_B). Default: the project's A.",
    ),
]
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
    gives F_c, F_s, v_s, delta and k_f with 95 % intervals. --save writes F_c, F_s, v_s,
    delta to [friction.unloaded] (or .loaded) and k_f to [plant].

    Example: epid friction data/friction.csv --plot friction.png
    """
    from epid.workflow import friction_file, friction_updates

    run = friction_file(ctx.log, ctx.project, **ctx.columns(), area=area, bias=bias)
    fit = run.result

    def plot(path):  # noqa: ANN001, ANN202
        from epid.plots.friction import plot_friction

        plot_friction(fit, path)

    return Outcome(
        payload={**fit.to_dict(), "area": run.info["area"]},
        units={**fit.units(), "area": "m^2"},
        render=lambda: _render_friction(run),
        columns=run.data.columns,
        plot=plot,
        updates=lambda: friction_updates(run, ctx.project, loaded),
        run=run,
        writes=(f"friction.{'loaded' if loaded else 'unloaded'}", "plant.k_f"),
    )


def _render_friction(run: Run) -> None:
    from epid.identify.friction import NAMES, UNITS

    fit = run.result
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
        header=("parameter", "value", "unit", CI_LOW, CI_HIGH),
        title=f"Stribeck friction, Eq. 2 ({fit.model}; {len(fit.segments)} segments, "
        f"rms {fit.rms:.3g} N)",
    )
