"""``epid tune``: the I-PD gains by the damping optimum, their checks and the sampled loop."""

from __future__ import annotations

from typing import Annotated

import typer

from epid.cli.app import app
from epid.cli.common import (
    ForceOpt,
    JsonOpt,
    PlotOpt,
    ProjectOpt,
    SaveOpt,
    command,
    print_json,
    print_table,
    use_project,
)


@app.command("tune", short_help="Tune the I-PD controller by the damping optimum (Eq 13-16).")
@command
def tune_cmd(
    loaded: Annotated[
        bool, typer.Option("--loaded", help="Tune for m = m_p + m_L (the load block on).")
    ] = False,
    load_mass: Annotated[
        float | None,
        typer.Option("--load-mass", help="Load mass in kg instead of m_L (implies --loaded)."),
    ] = None,
    D2: Annotated[
        float, typer.Option("--D2", help="Characteristic ratio D2 (aperiodic: 0.37).")
    ] = 0.37,
    D3: Annotated[float, typer.Option("--D3", help="Characteristic ratio D3.")] = 0.5,
    D4: Annotated[float, typer.Option("--D4", help="Characteristic ratio D4.")] = 0.5,
    project: ProjectOpt = None,
    json_out: JsonOpt = False,
    save: SaveOpt = False,
    plot: PlotOpt = None,
    force: ForceOpt = False,
) -> None:
    """Tune the I-PD position controller by the damping optimum (Eq. 15) and check it.

    Prints the plant of Eq. 11, the gains, D4 by Eq. 16, the closed-loop poles, the
    predicted linear step response and the discrete law at the sampling time T with the
    sampled loop's stability.

    Example: epid tune --loaded --save
    """
    from epid.params import save_project
    from epid.provenance import tuned_project
    from epid.tuning import tune

    proj, where = use_project(project)
    if plot is not None:
        from epid.cli.common import check_writable

        check_writable(plot, force)
    res = tune(proj, loaded=loaded, load_mass=load_mass, D2=D2, D3=D3, D4=D4)
    if plot is not None:
        from epid.plots.tune import plot_tuning
        from epid.tuning import linear_responses

        plot_tuning(res, *linear_responses(res), plot)
    if save:
        # the record of what the gains were tuned from goes with them ([sources]); a
        # --load-mass is saved as [plant] m_L, so the loaded section and the plant agree
        section = "controller.loaded" if res.loaded else "controller.unloaded"
        path = where.save_path
        save_project(tuned_project(proj, res, "epid tune", load_mass=load_mass), path)
    if json_out:
        print_json(res.to_dict(), res.units())
        return
    _render(res)
    if save:
        mass = "" if load_mass is None else f"[plant] m_L = {load_mass:g} kg (--load-mass) and "
        typer.echo(
            f"saved {mass}[{section}] K_R, T_1, T_D, D2, D3, D4 to {path}, with the values "
            "they were tuned from"
        )
    if plot is not None:
        typer.echo(f"wrote {plot}")


def _render(res) -> None:  # noqa: ANN001 (a Tuning; imported lazily)
    p = res.plant
    which = f"loaded, m = {p.m:.3g} kg" if res.loaded else f"unloaded, m = {p.m:.3g} kg"
    print_table(
        [("b0 = A K_p / k_f", p.b0, "m/(V*s)"), ("a1 = m/k_f + T_p", p.a1, "s"),
         ("a2 = m T_p / k_f", p.a2, "s^2"), ("K_m (in the loop gain)", p.K_m, "V/m")],
        title=f"plant, Eq. 11 ({which})",
    )  # fmt: skip
    rows = [("K_R", res.K_R, "V/V"), ("T_1 = T_e", res.T_1, "s"), ("T_D", res.T_D, "s")]
    if res.paper_gains:
        rows = [(*r, f"paper {g:g}") for r, g in zip(rows, res.paper_gains, strict=True)]
    rows += [
        ("D2, D3, D4 (chosen)", f"{res.D2:g}, {res.D3:g}, {res.D4:g}", ""),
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
    pr, sa = res.predicted, res.sampled
    metric_rows = []
    labels = (
        ("overshoot", "overshoot"),
        ("t_100", "t_100"),
        ("rise time 10-90 %", "rise_time"),
        ("settling time 2 %", "settling_time"),
    )
    for label, key in labels:
        unit = "%" if key == "overshoot" else "s"
        a = getattr(pr, key)
        b = getattr(sa, key) if sa is not None else None
        metric_rows.append(
            (label, "never" if a is None else float(a), unit, "never" if b is None else float(b))
        )
    print_table(
        metric_rows,
        header=("predicted step", "linear loop", "unit", f"sampled at T = {res.law.T:g} s"),
    )
    typer.echo("  (band and rise times relative to the step size; interpolated between samples)")
    typer.echo("")
    law = res.law
    print_table(
        [("c_i = K_R T / T_1", law.c_i, "V/V"), ("K_R", law.K_R, "V/V"),
         ("a_d = T_f / (T_f + T)", law.a_d, "1"), ("c_d = K_R T_D / (T_f + T)", law.c_d, "V/V"),
         ("N (T_f = T_D / N)", law.N, "1"),
         ("largest |z| of the sampled loop", max(abs(z) for z in res.z_poles), "1",
          "stable" if res.stable else "UNSTABLE")],
        title="discrete law: I += c_i (r - y); D = a_d D - c_d (y - y_prev); u = I - K_R y + D",
    )  # fmt: skip
