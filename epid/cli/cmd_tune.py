"""``epid tune``: the I-PD gains by the damping optimum, their checks and the sampled loop."""

from __future__ import annotations

from typing import Annotated

import typer

from epid.cli.bounds import bounded
from epid.cli.common import check_plot, check_save, command, open_project, print_json
from epid.cli.options import ForceOpt, JsonOpt, PlotOpt, ProjectOpt, SaveOpt, loaded_option
from epid.cli.render import print_table
from epid.cli.style import header, note
from epid.units import show

__all__ = ["commands"]

commands = typer.Typer()

# The characteristic ratios: the damping optimum takes each in (0, 1) (0.5 is the
# standard form, D2 = 0.37 aperiodic). The range is the project file's for D2, D3, D4
# (epid.params, [controller.*]), so every ratio tune takes can be saved; a test holds the
# two equal (epid.params is not imported here: it would slow 'epid --help'). It covers
# every design in use and keeps the predicted responses short to compute (at 0.01 with a
# 1000 kg load they took 30 s and 0.6 GB; their horizon grows without bound below).
_D = (0.05, 0.95)


def _ratio(name: str, what: str) -> object:
    return bounded(f"--{name}", *_D, help=f"Characteristic ratio {name}{what}.")


@commands.command("tune", short_help="Tune the I-PD controller by the damping optimum (Eq 13-16).")
@command
def tune_cmd(
    loaded: loaded_option("Tune for m = m_p + m_L (the load block on).") = False,
    load_mass: Annotated[
        float | None,
        bounded(
            "--load-mass",
            0.0,
            1000.0,
            "kg",
            help="Load mass in kg instead of m_L (implies --loaded).",
        ),
    ] = None,
    D2: Annotated[float | None, _ratio("D2", " (the paper's: 0.37, aperiodic)")] = None,
    D3: Annotated[float | None, _ratio("D3", " (the paper's: 0.5)")] = None,
    D4: Annotated[float | None, _ratio("D4", " (the paper's: 0.5)")] = None,
    paper: Annotated[
        bool, typer.Option("--paper", help="Export the paper's design (D2 0.37, D3 = D4 = 0.5).")
    ] = False,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    save: SaveOpt = False,
    plot: PlotOpt = None,
    force: ForceOpt = False,
) -> None:
    """Tune the I-PD position controller by the damping optimum (Eq. 15) and check it.

    Two designs side by side: the paper's (D2 = 0.37, D3 = D4 = 0.5) and the robust one,
    the fastest damping optimum (D2 = 0.37, D3 = D4 lowered) whose sampled loop, with the
    valve's dead time ([pressure] theta), keeps a phase margin of 45 deg and a gain margin
    of 6 dB. Each with its gains, margins (continuous, and sampled with the dead time) and
    predicted step (sampled, with the dead time). The robust design is exported (--save,
    --json's top-level keys, --plot); --paper exports the paper's, --D2/--D3/--D4 export
    the ratios given (the others the paper's). Without a robust design (a dead time too
    long) the paper's is exported with a warning.

    Then the exported design in full: the plant of Eq. 11, the gains, D4 by Eq. 16, the
    closed-loop poles, the predicted steps (linear, sampled, sampled with the dead time),
    the margins broken at the valve command, and the discrete law at T. --plot adds its
    Bode plot with the margins.

    Example: epid tune --loaded --save
    """
    from epid.projectfile import save_project
    from epid.tuning import tune_designs
    from epid.tuning.gains import tuned_project

    proj, path = open_project(project)
    check_plot(plot, force)
    if save:
        check_save(path, force)
    designs = tune_designs(proj, loaded=loaded, load_mass=load_mass, paper=paper,
                           D2=D2, D3=D3, D4=D4)  # fmt: skip
    res = designs.export
    if plot is not None:
        from epid.plots.tune import plot_tuning

        plot_tuning(res, plot)
    if save:
        # the record of what the gains were tuned from goes with them ([sources]); a
        # --load-mass is saved as [plant] m_L, so the loaded section and the plant agree
        section = "controller.loaded" if res.loaded else "controller.unloaded"
        source = f"epid tune, {designs.exported} design"
        save_project(tuned_project(proj, res, source, load_mass=load_mass), path,
                     force=force)  # fmt: skip
    from epid.cli import reach  # what this rig can reach (epid.sim.reach)

    at = proj if load_mass is None else proj.updated("plant", {"m_L": load_mass}, "--load-mass")
    r = reach.predict(at, res.loaded)
    if json_out:
        data, units = designs.to_dict(), designs.units()
        if r is not None:
            data, units = {**data, "reach": r.to_dict()}, {**units, **reach.json_units(r)}
        print_json(data, units)
        return
    _render_plant(res)
    typer.echo("")
    _render_designs(designs)
    typer.echo("")
    typer.echo(header(f"exported: {designs.describe()}"))
    _render(res)
    if r is not None:
        reach.print_reach(r)
    if save:
        mass = "" if load_mass is None else f"[plant] m_L = {load_mass:g} kg (--load-mass) and "
        note(
            f"saved {mass}[{section}] K_R, T_1, T_D, D2, D3, D4 of the {designs.exported} "
            f"design to {path}, with the values they were tuned from"
        )
    if plot is not None:
        note(f"wrote {plot}")


_STEP_ROWS = (
    ("overshoot", "overshoot", "%"),
    ("t_100", "t_100", "s"),
    ("rise time 10-90 %", "rise_time", "s"),
    ("settling time 2 %", "settling_time", "s"),
)


def _render_designs(designs) -> None:  # noqa: ANN001 (a Designs; imported lazily)
    """The designs side by side: ratios, gains, margins, the predicted step."""
    items = designs.items()
    theta = show(designs.search.dead_time, "s", "theta")

    def row(label: str, unit: str, cell) -> tuple:  # noqa: ANN001
        cells = [cell(t) for _, t in items]
        return (label, cells[0], unit, *cells[1:])

    rows = [
        row("D2, D3, D4", "", lambda t: f"{t.D2:.4g}, {t.D3:.4g}, {t.D4:.4g}"),
        row("K_R", "V/V", lambda t: t.K_R),
        row("T_1 = T_e", "s", lambda t: t.T_1),
        row("T_D", "s", lambda t: t.T_D),
    ]
    for loop, label in (("continuous", "continuous"), ("sampled", f"sampled, {theta}")):
        rows += [
            row(f"phase margin, {label}", "rad",
                lambda t, lp=loop: _margin_cell(getattr(t.margins, lp), "phase_margin")),
            row(f"gain margin, {label}", "dB",
                lambda t, lp=loop: _margin_cell(getattr(t.margins, lp), "gain_margin_db")),
        ]  # fmt: skip
    rows += [
        row(f"lower gain margin, sampled, {theta}", "dB",
            lambda t: _margin_cell(t.margins.sampled, "lower_gain_margin_db")),
        row(f"crossover, sampled, {theta}", "rad/s",
            lambda t: _margin_cell(t.margins.sampled, "crossover_frequency")),
        row("meets the margins", "", lambda t: _meets(designs, t)),
    ]  # fmt: skip
    for label, key, unit in _STEP_ROWS:
        rows.append(row(f"step {label}", unit, lambda t, k=key: _metric(t.sampled_dead_time, k)))
    head = [f"{n}{' (exported)' if n == designs.exported else ''}" for n, _ in items]
    print_table(
        rows,
        header=("design", head[0], "unit", *head[1:]),
        title=(f"designs side by side; required of the sampled loop: "
               f"{designs.search.requirements.text()}; step: sampled at "
               f"T = {designs.paper.law.T:g} s with the {theta} dead time"),
    )  # fmt: skip
    s = designs.search
    if s.found:
        faster = "" if s.faster is None else (
            f"; D3 = D4 = {s.faster:.4g} misses: {', '.join(s.faster_misses)}")  # fmt: skip
        typer.echo(
            f"  robust: D2 = {s.ratios[0]:g} kept, D3 = D4 lowered from 0.5 to the largest "
            f"that keeps the margins ({s.evaluations} candidates){faster}"
        )
    else:
        typer.echo(f"  robust: none; {s.reason}")


def _meets(designs, t) -> str:  # noqa: ANN001 (a Designs, a Tuning)
    misses = designs.search.requirements.violations(t.margins.sampled)
    return "yes" if not misses else "no: " + ", ".join(misses)


def _render_plant(res) -> None:  # noqa: ANN001 (a Tuning)
    p = res.plant
    which = f"loaded, m = {p.m:.3g} kg" if res.loaded else f"unloaded, m = {p.m:.3g} kg"
    print_table(
        [("b0 = A K_p / k_f", p.b0, "m/(V*s)"), ("a1 = m/k_f + T_p", p.a1, "s"),
         ("a2 = m T_p / k_f", p.a2, "s^2"), ("K_m (in the loop gain)", p.K_m, "V/m")],
        title=f"plant, Eq. 11 ({which})",
    )  # fmt: skip


def _render(res) -> None:  # noqa: ANN001 (a Tuning; imported lazily)
    rows = [("K_R", res.K_R, "V/V"), ("T_1 = T_e", res.T_1, "s"), ("T_D", res.T_D, "s")]
    if res.paper_gains:
        rows = [(*r, f"paper {g:g}") for r, g in zip(rows, res.paper_gains, strict=True)]
    rows += [
        ("D2, D3, D4", f"{res.D2:.4g}, {res.D3:.4g}, {res.D4:.4g}", ""),
        ("D4 by Eq. 16 (these gains)", res.D4_eq16, "1"),
    ]
    if res.D4_eq16_paper is not None:
        rows.append(("D4 by Eq. 16 (paper's gains)", res.D4_eq16_paper, "1"))
    typer.echo("")
    print_table(rows, title="I-PD gains, Eq. 15 (prefilter 1/(1 + T_1 s + T_1 T_D s^2))")
    typer.echo("")
    poles = ", ".join(
        f"{q.real:.4g}" if abs(q.imag) < 1e-12 else f"{q.real:.4g}{q.imag:+.4g}j" for q in res.poles
    )
    typer.echo(f"closed-loop poles (Eq. 12): {poles} 1/s")
    typer.echo("")
    loops = (res.predicted, res.sampled, res.sampled_dead_time)
    metric_rows = []
    labels = (
        ("overshoot", "overshoot"),
        ("t_100", "t_100"),
        ("rise time 10-90 %", "rise_time"),
        ("settling time 2 %", "settling_time"),
    )
    for label, key in labels:
        unit = "%" if key == "overshoot" else "s"
        cells = [_metric(m, key) for m in loops]
        metric_rows.append((label, cells[0], unit, *cells[1:]))
    theta = show(res.dead_time, "s", "theta")
    print_table(
        metric_rows,
        header=("predicted step", "linear loop", "unit", f"sampled at T = {res.law.T:g} s",
                f"sampled, dead time {theta}"),
    )  # fmt: skip
    typer.echo("  (band and rise times relative to the step size; interpolated between samples)")
    typer.echo("")
    _render_margins(res)
    typer.echo("")
    law = res.law
    zmax = max(abs(z) for z in res.z_poles)
    print_table(
        [("c_i = K_R T / T_1", law.c_i, "V/V"), ("K_R", law.K_R, "V/V"),
         ("a_d = T_f / (T_f + T)", law.a_d, "1"), ("c_d = K_R T_D / (T_f + T)", law.c_d, "V/V"),
         ("N (T_f = T_D / N)", law.N, "1"),
         ("largest |z|, sampled loop without dead time", zmax, "1",
          f"{'stable' if res.stable else 'UNSTABLE'} (|z| - 1 = {zmax - 1:.2g})")],
        title="discrete law: I += c_i (r - y); D = a_d D - c_d (y - y_prev); u = I - K_R y + D",
    )  # fmt: skip


def _metric(m, key: str) -> object:  # noqa: ANN001 (a StepMetrics or None)
    if m is None:
        return "unstable"
    v = getattr(m, key)
    return "never" if v is None else float(v)


def _render_margins(res) -> None:  # noqa: ANN001 (a Tuning)
    lm = res.margins
    rows = []
    for label, key, unit in (
        ("gain margin", "gain_margin_db", "dB"),
        ("  at (phase crossover)", "gain_margin_frequency", "rad/s"),
        ("lower gain margin", "lower_gain_margin_db", "dB"),
        ("  at (phase crossover)", "lower_gain_margin_frequency", "rad/s"),
        ("phase margin", "phase_margin", "rad"),
        ("crossover frequency", "crossover_frequency", "rad/s"),
        ("delay margin", "delay_margin", "s"),
    ):
        cells = [_margin_cell(m, key) for m in (lm.continuous, lm.sampled)]
        rows.append((label, cells[0], unit, cells[1]))
    rows.append(("closed loop", *(("stable" if m.stable else "UNSTABLE") for m in
                                  (lm.continuous,)), "", "stable" if lm.sampled.stable
                 else "UNSTABLE"))  # fmt: skip
    print_table(
        rows,
        header=("margins", "continuous", "unit", f"sampled (ZOH, T = {res.law.T:g} s, "
                f"dead time {show(lm.dead_time, 's', 'theta')})"),
        title=f"loop margins, broken at the {lm.break_point}; D filter N = {res.law.N:g}",
    )  # fmt: skip
    s = lm.sampled
    if not s.stable and s.stable_gain_range is not None:
        lo, hi = s.stable_gain_range
        typer.echo(
            f"  the sampled loop would be stable with the loop gain (K_R, K_p) scaled by "
            f"{lo:.3g} ... {hi:.3g}"
        )
    if lm.continuous.lower_gain_margin is not None or s.lower_gain_margin is not None:
        typer.echo(
            "  lower gain margin: two integrators (plant and I) make the loop conditionally "
            "stable; a gain that drops below it destabilises it too"
        )


def _margin_cell(m, key: str) -> object:  # noqa: ANN001 (a Margins)
    v = getattr(m, key)
    if v is not None:
        return float(v)
    if not m.stable:
        return "unstable"
    return {"gain_margin_db": "infinite", "lower_gain_margin_db": "none"}.get(key, "")
