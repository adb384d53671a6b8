"""``epid compare``: two or more controllers on the same simulated experiment.

Parses which controllers (``--law``, ``--gains``, ``--project``, ``--loaded`` /
``--both-loads``), calls :func:`epid.sim.compare.compare` and renders its
:class:`~epid.sim.compare.Comparison`: a table (mm, s, %), ``--json`` (SI, with ``units``)
and ``--plot`` (:func:`epid.plots.compare.plot_compare`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from epid.cli.bounds import bounded, choice
from epid.cli.common import check_plot, command, fit_gains, open_project, print_json
from epid.cli.options import ForceOpt, JsonOpt, KeepGainsOpt, PlotOpt, loaded_option
from epid.cli.render import print_cells
from epid.cli.style import note
from epid.errors import UsageError
from epid.laws.registry import DEFAULT_LAW, LAWS, choices_text
from epid.sim.registry import EXPERIMENTS as _SIM

if TYPE_CHECKING:
    from epid.params import Project
    from epid.sim.compare import Comparison, Gains

__all__ = ["commands"]

commands = typer.Typer()

#: the experiments of epid.sim.compare.EXPERIMENTS (not imported here: it loads numpy)
_EXPERIMENTS = ("square", "moves")
_SQUARE = _SIM["square"].options  # the ranges of simulate square's options
_WITH_GAINS = ", ".join(n for n, e in LAWS.items() if e.gains)


#: the options (their help texts), kept apart so the command reads in a minute
_LawOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--law",
        metavar="LAW[,LAW...]",
        help="The laws to compare, comma-separated or repeated: "
        f"{choices_text()} "
        f"(epid.laws.registry). Default: the default law ({DEFAULT_LAW}), or with "
        "--gains the first that runs I-PD gains.",
    ),
]
_GainsOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--gains",
        metavar="K_R,T_1,T_D|PROJECT",
        help=f"I-PD gains for the laws that run them ({_WITH_GAINS}): three numbers "
        "(V/V, s, s), or a project file whose [controller.*] gains are taken. Repeat "
        "it to compare several.",
    ),
]
#: texts, made paths in _projects: open_project checks each (a folder, a device: one line),
#: and the plain coercion (epid.cli.coerce) keeps typer's pydantic route unimported
_ProjectOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--project",
        metavar="FILE",
        help="Project file (TOML); repeat it to compare the controllers made from "
        "each. The first is the drive every controller runs on. Default: "
        "$EPID_PROJECT, else ./epid.toml, else the nearest epid.toml in a parent "
        "folder, else the paper's values.",
    ),
]
_BothLoadsOpt = Annotated[
    bool,
    typer.Option("--both-loads", help="Run every controller unloaded and loaded."),
]
_ExperimentOpt = Annotated[
    str,
    choice(
        "--experiment",
        _EXPERIMENTS,
        help="square: the paper's Figure 8 (epid simulate square); moves: Figure 8 "
        "then eight moves of 3-200 mm held 4 s (8 s loaded), the accuracy check's "
        "(export-c --check). Default: square.",
    ),
]
_DurationOpt = Annotated[
    float | None,
    bounded(
        "--duration",
        _SQUARE["duration"].lo,
        _SQUARE["duration"].hi,
        "s",
        help="Length of each run; default the experiment's (16 s; the whole plan of moves)",
    ),
]
_PeriodOpt = Annotated[
    float | None,
    bounded(
        "--period",
        _SQUARE["period"].lo,
        _SQUARE["period"].hi,
        "s",
        help="Period of the square wave; default 8",
    ),
]
_AmplitudeOpt = Annotated[
    float | None,
    bounded(
        "--amplitude",
        1e3 * _SQUARE["amplitude"].lo,
        1e3 * _SQUARE["amplitude"].hi,
        "mm",
        help="Half the square wave's step; default 100",
    ),
]
_SeedOpt = Annotated[
    int, bounded("--seed", 0, 2**32 - 1, help="Noise seed of every run.", integer=True)
]
_NoNoiseOpt = Annotated[
    bool, typer.Option("--no-noise", help="No sensor noise (quantisation stays).")
]


@commands.command(
    "compare", short_help="Compare two or more controllers on the same simulated experiment."
)
@command
def compare_cmd(
    law: _LawOpt = None,
    gains: _GainsOpt = None,
    project: _ProjectOpt = None,
    loaded: loaded_option("The drive with the load mass m_L, and the loaded controllers.") = False,
    both_loads: _BothLoadsOpt = False,
    experiment: _ExperimentOpt = "square",
    duration: _DurationOpt = None,
    period: _PeriodOpt = None,
    amplitude: _AmplitudeOpt = None,
    seed: _SeedOpt = 0,
    no_noise: _NoNoiseOpt = False,
    keep_gains: KeepGainsOpt = False,
    plot: PlotOpt = None,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Compare two or more controllers on the same simulated experiment.

    Each controller (a law, gains, a project, a load case: every combination of the
    options given) runs on the same drive (the first project's) against the same
    reference with the same noise seed, so the rows differ by the controller alone. The
    table gives each one's worst overshoot, settled error (the largest |x - x_ref| over
    the last 0.5 s of a hold), 2 % settling time, the share of holds with both valves
    vented at rest, the valve switches (A <-> B) and the moves within +/-1 mm; --plot
    draws the positions and the errors over one another with the +/-1 mm band.

    Example: epid compare --law adaptive,paper --both-loads --plot compare.png
    """
    from epid.sim.compare import compare, controllers

    if loaded and both_loads:
        raise UsageError("--loaded and --both-loads: give one (--both-loads runs both)")
    if experiment != "square" and (period is not None or amplitude is not None):
        given = "--period" if period is not None else "--amplitude"
        raise UsageError(f"{given} shapes the square wave; --experiment {experiment} has none")
    laws = _laws(law)
    check_plot(plot, force)
    projects, plant_path = _projects(project)
    gain_sets = [_gains(g) for g in gains or ()]
    if gain_sets and not law:  # gains without a law: the paper's law runs them
        laws = ["paper"]
    loads = (False, True) if both_loads else (loaded,)

    def prepare(proj: Project, case: bool) -> Project:
        return fit_gains(proj, case, keep_gains, "epid compare")

    cases = controllers(laws, projects, gain_sets, loads, prepare)
    options: dict[str, Any] = {}
    if period is not None:
        options["period"] = period
    if amplitude is not None:
        options["amplitude"] = 1e-3 * amplitude
    result = compare(projects[0][1], cases, experiment, plant_name=plant_path, seed=seed,
                     noise=not no_noise, duration=duration, **options)  # fmt: skip
    if plot is not None:
        from epid.plots.compare import plot_compare

        plot_compare(result, plot)
    if json_out:
        data = result.to_dict()
        if plot is not None:
            data["plot"] = str(plot)
        print_json(data, result.units())
        return
    _render(result)
    if plot is not None:
        note(f"wrote {plot}")


def _laws(given: list[str] | None) -> list[str]:
    """The laws of ``--law`` (comma-separated or repeated), each known; the default law
    when none is given. An unknown one: a usage error with the closest name."""
    from epid.cli.group import closest
    from epid.laws.registry import names

    if not given:
        return [DEFAULT_LAW]
    laws = [w.strip() for text in given for w in text.split(",")]
    for w in laws:
        if w not in names():
            guess = closest(w, names())
            hint = f"did you mean '{guess}'? " if guess else ""
            raise UsageError(f"--law '{w}': no such law; {hint}(choose {choices_text()})")
    return laws


def _projects(given: list[str] | None) -> tuple[list[tuple[str, Project]], str]:
    """(name, project) of each ``--project`` (or the one the lookup finds), and the
    drive's name (the first). ``--json``'s ``project`` is the drive's."""
    from epid.cli.render import RUN

    out = []
    first = None
    for text in given or [None]:
        path = None if text is None else Path(text)
        proj, _ = open_project(path)
        first = first or RUN.get("project")
        name = str(path) if path is not None else (proj.file_name or "the paper's defaults")
        out.append((name, proj))
    if first is not None:
        RUN["project"] = first  # open_project records the last one opened
    return out, out[0][0]


def _gains(text: str) -> Gains:
    """One ``--gains``: ``K_R,T_1,T_D`` (each within its project range) or a project file."""
    from epid.params import parameter_range
    from epid.sim.compare import Gains
    from epid.sim.registry import check_range
    from epid.tuning.gains import GAINS

    if "," in text:
        parts = text.split(",")
        if len(parts) != 3:
            raise UsageError(f"--gains {text!r}: give three numbers K_R,T_1,T_D (V/V, s, s)")
        values = []
        for key, part in zip(GAINS, parts, strict=True):
            lo, hi, _ = parameter_range("controller.unloaded", key)
            unit = "V/V" if key == "K_R" else "s"
            values.append(check_range(f"--gains {key}", part.strip(), lo, hi, unit))
        return Gains.of(*values)
    path = Path(text)
    if not path.is_file():
        raise UsageError(
            f"--gains {text!r}: give three numbers K_R,T_1,T_D (V/V, s, s) or a project "
            "file; no such file"
        )
    proj, _ = open_project(path)
    return Gains(f"gains of {path}", project=proj)


def _render(cmp: Comparison) -> None:
    """The table: one row a controller, in mm, s and %."""

    def mm(v: float) -> str:
        return f"{1e3 * v:.2f}"

    rows = []
    for r in cmp.runs:
        m = r.metrics
        settle = "never" if m.max_settling_time is None else f"{m.max_settling_time:.2f}"
        rows.append([r.controller.label, mm(m.max_overshoot), mm(m.max_steady_state_error),
                     settle, f"{100 * m.quiet_share:.0f}", str(m.valve_switches),
                     f"{m.within}/{m.moves}"])  # fmt: skip
    what = {"square": "Figure 8 square wave", "moves": "the rig family's moves"}[cmp.experiment]
    noise = f"noise seed {cmp.seed}" if cmp.noise else "no noise"
    tol = f"{1e3 * cmp.tolerance:g} mm"
    print_cells(
        rows,
        header=("controller", "overshoot mm", "settled error mm", "settling 2 % s",
                "quiet holds %", "valve switches", f"within {tol}"),
        title=f"{what} on one drive ({cmp.plant}), {noise}: the worst step of each",
        rule=True,
    )  # fmt: skip
    for r in cmp.runs:  # the gains each I-PD ran, where its label does not say them
        c = r.controller.to_dict()
        if c["gains"] and not (r.controller.gains and r.controller.gains.values):
            g = c["gains"]
            typer.echo(f"  {r.controller.label}: {r.controller.law} law, K_R {g['K_R']:.4g} "
                       f"V/V, T_1 {g['T_1']:.4g} s, T_D {g['T_D']:.4g} s")  # fmt: skip
