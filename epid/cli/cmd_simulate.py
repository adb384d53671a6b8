"""``epid simulate EXPERIMENT``: run one experiment on the simulated drive and write its log.

One sub-command per row of :data:`epid.sim.registry.EXPERIMENTS`, generated here with the
options every experiment shares (``--loaded``, ``--seed``, ``--no-noise``, ``--out``,
``--project``, ``--force``, ``--json``; ``--plot`` for the closed loop) and one option per
:class:`epid.sim.registry.Param` of the experiment, its range checked when parsed
(:mod:`epid.cli.bounds`). Adding an experiment or an option is a row in the registry.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Annotated, Any

import typer

from epid.cli.bounds import bounded, choice
from epid.cli.common import (
    check_plot,
    check_writable,
    command,
    fit_gains,
    open_project,
    print_json,
    print_table,
)
from epid.cli.group import ExperimentGroup
from epid.cli.options import ForceOpt, JsonOpt, KeepGainsOpt, PlotOpt, ProjectOpt, loaded_option
from epid.sim.registry import EXPERIMENTS, Experiment, Param

__all__ = ["commands"]

simulate = typer.Typer(
    cls=ExperimentGroup,
    no_args_is_help=True,
    help=(
        "Run an experiment on the simulated drive and write the log a DAQ would record.\n\n"
        "Experiments: step (Figure 7), sweep (Figure 2a), calibration (Figure 1b), ramp "
        "(Figure 5), friction (constant-velocity moves), square (closed loop, Figure 8). "
        "Columns: t [s], u_A [V], u_B [V], up_A [V], up_B [V], x [m] (friction adds F [N]).\n\n"
        "Example: epid simulate ramp --loaded --out ramp_loaded.csv"
    ),
    short_help="Run an experiment on the simulated drive and write its log.",
)
commands = typer.Typer()
commands.add_typer(simulate, name="simulate")

_P = inspect.Parameter

LoadedOpt = loaded_option("With the load mass m_L.")
SeedOpt = Annotated[int, bounded("--seed", 0, 2**32 - 1, help="Noise seed.", integer=True)]
NoNoiseOpt = Annotated[
    bool, typer.Option("--no-noise", help="No sensor noise (quantisation stays).")
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out", help="CSV log to write. Default: EXPERIMENT[_loaded].csv", dir_okay=False
    ),
]

_SHARED = (
    ("loaded", LoadedOpt, False),
    ("seed", SeedOpt, 0),
    ("no_noise", NoNoiseOpt, False),
    ("out", OutOpt, None),
)
_TAIL = (("project", ProjectOpt, None), ("force", ForceOpt, False), ("json_out", JsonOpt, False))


def _option(name: str, p: Param) -> tuple[str, Any, Any]:
    """The typer option of one experiment parameter (declared range, CLI unit).

    Its default is None, so an option not given leaves the experiment's own default; the
    help names that default.
    """
    flag = "--" + name.replace("_", "-")
    unit = p.cli_unit or p.unit
    shown = unit if unit and unit != "1" else ""
    if p.choices:
        text = f"{p.help}: {' | '.join(p.choices)} (default {p.default})"
        return name, Annotated[str | None, choice(flag, p.choices, help=text)], None
    scale = p.cli_scale
    lo = None if p.lo is None else _round(p.lo / scale)
    hi = None if p.hi is None else _round(p.hi / scale)
    default = _round(float(p.default) / scale)
    text = f"{p.help}, {shown}; default {default:g}" if shown else f"{p.help}; default {default:g}"
    kind = int if p.integer else float
    ann = Annotated[kind | None, bounded(flag, lo, hi, unit, help=text, integer=p.integer)]
    return name, ann, None


def _round(x: float) -> float:
    return float(f"{x:.12g}")


def _make(exp: Experiment) -> None:
    own = [_option(n, p) for n, p in exp.options.items()]
    loop = (("plot", PlotOpt, None), ("keep_gains", KeepGainsOpt, False))
    rows = [*_SHARED, *own, *loop * exp.closed_loop, *_TAIL]
    params = [_P(n, _P.KEYWORD_ONLY, annotation=a, default=d) for n, a, d in rows]

    def run(**kw: Any) -> None:
        options = {}
        for name, p in exp.options.items():
            value = kw.pop(name)
            if value is not None:
                options[name] = value if p.choices or p.cli_scale == 1 else value * p.cli_scale
        _simulate(exp, options, **kw)

    run.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    run.__annotations__ = {p.name: p.annotation for p in params}
    run.__name__ = run.__qualname__ = f"simulate_{exp.name}"
    extra = (
        "\n\nPer-step overshoot, rise time, 2 % settling time and steady-state error; the "
        "default law is the combined one (epid.laws.registry), --law adaptive the adaptive "
        "law alone, --law paper the paper's "
        "I-PD, --law improved epid 0.1's improved law; --plot draws Figure 8. "
        "Gains tuned for other values (or the paper's on another plant) are retuned first, "
        "and a line says so; --keep-gains runs the saved gains, with a warning."
        if exp.closed_loop
        else ""
    )
    what = exp.help[0].upper() + exp.help[1:]
    run.__doc__ = (
        f"{what}: write the log a DAQ would record.{extra}\n\n"
        f"Example: epid simulate {exp.name}{' --loaded' if exp.name == 'ramp' else ''} "
        f"--out {exp.name}.csv"
    )
    simulate.command(exp.name, short_help=what)(command(run))


for _exp in EXPERIMENTS.values():
    _make(_exp)


def _simulate(
    exp: Experiment,
    options: dict[str, Any],
    *,
    loaded: bool,
    seed: int,
    no_noise: bool,
    out: Path | None,
    project: Path | None,
    force: bool,
    json_out: bool,
    plot: Path | None = None,
    keep_gains: bool = False,
) -> None:
    from epid.sim.registry import run_experiment
    from epid.sim.write import write_log

    path = out or Path(f"{exp.name}{'_loaded' if loaded else ''}.csv")
    check_writable(path, force)
    check_plot(plot, force)
    proj, _ = open_project(project)
    if exp.closed_loop:
        proj = fit_gains(proj, loaded, keep_gains, f"epid simulate {exp.name}")
    log = run_experiment(exp.name, proj, loaded=loaded, seed=seed, noise=not no_noise, **options)
    write_log(log, path)
    t = log.columns.get("t [s]")
    span = float(t[-1] - t[0]) if t is not None and len(t) > 1 else 0.0
    if plot is not None:
        from epid.plots.closedloop import plot_square

        plot_square(log, plot)
    if json_out:
        units = {"rows": "1", "duration": "s"}
        data = {
            "experiment": exp.name,
            "file": str(path),
            "rows": len(log),
            "duration": span,
            "columns": list(log.columns),
            "truth": log.truth,
        }
        if log.result is not None:  # closed loop: the metrics at the top level (steps, max_*)
            data.update(log.result.to_dict())
            units.update({"max_overshoot": "m", "max_steady_state_error": "m",
                          "max_steady_state_spread": "m", "max_settling_time": "s",
                          "min_quiet": "1", "steps": "per key: step_units"})  # fmt: skip
        print_json(data, units)
        return
    rows = [("file", str(path), ""), ("rows", len(log), ""), ("duration", span, "s")]
    rows += list(log.summary)
    for i, st in enumerate(log.result.steps if log.result is not None else (), start=1):
        label = f"step {i} ({st.x_from * 1e3:.0f} -> {st.x_ref * 1e3:.0f} mm)"
        not_reached = "not reached"
        rows += [
            (f"{label} overshoot", st.overshoot, "m"),
            (f"{label} rise time", st.rise_time if st.rise_time is not None
             else not_reached, "s"),
            (f"{label} settling time (2 %)", st.settling_time if st.settling_time
             is not None else not_reached, "s"),
            (f"{label} steady-state error", st.steady_state_error, "m"),
        ]  # fmt: skip
    if plot is not None:
        rows.append(("plot", str(plot), ""))
    # a closed loop's positions are the measured ones: to the ADC count (0.59 mm, not 0.5859)
    closed = log.result is not None
    count = {"m": 1.0 / (proj.plant.K_m * proj.plant.K_AD)} if closed else None
    print_table(rows, title=f"simulated {exp.name}{' (loaded)' if loaded else ''}", step=count)
