"""``epid simulate``: run one experiment on the simulated drive and write its log."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from epid.cli.app import app
from epid.cli.common import (
    ForceOpt,
    JsonOpt,
    KeepGainsOpt,
    PlotOpt,
    ProjectOpt,
    check_writable,
    command,
    fit_gains,
    print_json,
    print_table,
    use_project,
)
from epid.errors import UsageError

Num = Annotated[float | None, typer.Option(show_default=False)]


@app.command("simulate")
@command
def simulate_cmd(
    experiment: Annotated[
        str,
        typer.Argument(
            help="step | sweep | calibration | ramp | friction | square", show_default=False
        ),
    ],
    loaded: Annotated[bool, typer.Option("--loaded", help="With the load mass m_L.")] = False,
    seed: Annotated[int, typer.Option("--seed", help="Noise seed.")] = 0,
    no_noise: Annotated[
        bool, typer.Option("--no-noise", help="No sensor noise (quantisation stays).")
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="CSV log to write. Default: EXPERIMENT[_loaded].csv", dir_okay=False
        ),
    ] = None,
    rate: Annotated[float | None, typer.Option("--rate", help="ramp: ramp rate, V/s.")] = None,
    hold: Annotated[float | None, typer.Option("--hold", help="step, sweep: hold time, s.")] = None,
    u_hold: Annotated[
        float | None, typer.Option("--u-hold", help="ramp: opposite valve's command, V.")
    ] = None,
    amplitude: Annotated[
        float | None, typer.Option("--amplitude", help="square: half the step, mm.")
    ] = None,
    period: Annotated[float | None, typer.Option("--period", help="square: period, s.")] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="square: duration, s.")
    ] = None,
    law: Annotated[
        str | None,
        typer.Option("--law", help="square: controller law, paper | improved (default paper)."),
    ] = None,
    project: ProjectOpt = None,
    keep_gains: KeepGainsOpt = False,
    plot: PlotOpt = None,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Run an experiment on the simulated drive and write the log a DAQ would record.

    Experiments: step (Figure 7), sweep (Figure 2a), calibration (Figure 1b), ramp
    (Figure 5), friction (constant-velocity moves), square (closed loop, Figure 8).
    Columns: t [s], u_A [V], u_B [V], up_A [V], up_B [V], x [m] (friction adds F [N]).

    square: per-step overshoot, rise time, 2 % settling time and steady-state error; --law
    improved runs the in-position/creep law of epid.controller; --plot draws Figure 8.
    Gains tuned for other values (or the paper's on another plant) are retuned first, and
    a line says so; --keep-gains runs the saved gains, with a warning.

    Example: epid simulate ramp --loaded --out ramp_loaded.csv
    """
    from epid.sim.experiments import EXPERIMENTS, run_experiment
    from epid.simlog import write_log

    if experiment not in EXPERIMENTS:
        raise UsageError(
            f"unknown experiment '{experiment}'; choose one of: {', '.join(EXPERIMENTS)}"
        )
    given = {
        "rate": rate,
        "hold": hold,
        "u_hold": u_hold,
        "amplitude": None if amplitude is None else amplitude * 1e-3,
        "period": period,
        "duration": duration,
        "law": law,
    }
    from epid.controller import LAWS

    if law is not None and law not in LAWS:
        raise UsageError(f"--law {law!r}: choose {' or '.join(LAWS)}")
    opts = {k: v for k, v in given.items() if v is not None}
    for k in opts:
        if k not in EXPERIMENTS[experiment].options:
            known = ", ".join("--" + o.replace("_", "-") for o in EXPERIMENTS[experiment].options)
            raise UsageError(
                f"--{k.replace('_', '-')} does not apply to '{experiment}'; "
                f"its options: {known or 'none'}"
            )
    path = out or Path(f"{experiment}{'_loaded' if loaded else ''}.csv")
    check_writable(path, force)
    if plot is not None:
        if not EXPERIMENTS[experiment].closed_loop:
            raise UsageError(f"--plot applies to the closed-loop experiments, not '{experiment}'")
        check_writable(plot, force)
    proj, _ = use_project(project)
    if EXPERIMENTS[experiment].closed_loop:
        proj = fit_gains(proj, loaded, keep_gains, f"epid simulate {experiment}")
    log = run_experiment(experiment, proj, loaded=loaded, seed=seed, noise=not no_noise, **opts)
    write_log(log, path)
    t = log.columns.get("t [s]")
    span = float(t[-1] - t[0]) if t is not None and len(t) > 1 else 0.0
    if plot is not None:
        from epid.plots.closedloop import plot_square

        plot_square(log, plot)
    if json_out:
        units = {"rows": "1", "duration": "s"}
        data = {
            "experiment": experiment,
            "file": str(path),
            "rows": len(log),
            "duration": span,
            "columns": list(log.columns),
            "truth": log.truth,
        }
        if log.result:  # closed loop: the metrics at the top level (steps, max_*)
            data.update(log.result)
            units.update({"max_overshoot": "m", "max_steady_state_error": "m",
                          "max_steady_state_spread": "m", "max_settling_time": "s",
                          "min_quiet": "1", "steps": "per key: step_units"})  # fmt: skip
        print_json(data, units)
        return
    rows = [("file", str(path), ""), ("rows", len(log), ""), ("duration", span, "s")]
    rows += list(log.summary)
    for i, st in enumerate(log.result.get("steps", []), start=1):
        label = f"step {i} ({st['x_from'] * 1e3:.0f} -> {st['x_ref'] * 1e3:.0f} mm)"
        not_reached = "not reached"
        rows += [
            (f"{label} overshoot", st["overshoot"], "m"),
            (f"{label} rise time", st["rise_time"] if st["rise_time"] is not None
             else not_reached, "s"),
            (f"{label} settling time (2 %)", st["settling_time"] if st["settling_time"]
             is not None else not_reached, "s"),
            (f"{label} steady-state error", st["steady_state_error"], "m"),
        ]  # fmt: skip
    if plot is not None:
        rows.append(("plot", str(plot), ""))
    print_table(rows, title=f"simulated {experiment}{' (loaded)' if loaded else ''}")
