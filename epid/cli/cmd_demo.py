"""``epid demo`` (the chain on the shipped logs) and ``epid run DIR`` (on the user's logs)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from epid.cli.common import check_folder, command, open_project, print_json
from epid.cli.options import ForceOpt, JsonOpt, KeepGainsOpt, ProjectOpt
from epid.cli.style import note

if TYPE_CHECKING:
    from epid.chain.manifest import Manifest
    from epid.params import Project

__all__ = ["commands"]

commands = typer.Typer()

OutOpt = Annotated[Path | None, typer.Option("--out", help="Output folder.", file_okay=False)]
RequireAllOpt = Annotated[
    bool,
    typer.Option(
        "--require-all",
        help="A C check that could not run (a tool missing, --no-pil) fails the run (exit 1).",
    ),
]
PilOpt = Annotated[
    bool | None,
    typer.Option(
        "--pil/--no-pil", help="Run the C on emulated Cortex-M (default: if qemu is installed)."
    ),
]


def _progress(msg: str) -> None:
    note(msg, err=True)


def _render(res, json_out: bool) -> None:  # noqa: ANN001 (a ChainResult; imported lazily)
    from epid.cli.common import print_table
    from epid.cli.style import verbosity
    from epid.codegen.verdict import install_hint

    if json_out:
        data = {
            "ok": res.ok,
            "verdict": res.verdict_line(),
            "controllers": [c.to_dict() for c in res.controllers()],
            "report": str(res.report),
            "project_file": str(res.project_file),
            "stages": [
                {"name": s.name, "log": None if s.log is None else str(s.log), "status": s.status,
                 "note": s.note, "seconds": s.seconds}
                for s in res.stages
            ],
            "comparisons": [
                {"quantity": c.quantity, "unit": c.unit, "paper": c.paper, "epid": c.epid,
                 "source": c.source}
                for c in res.comparisons
            ],
            "checks": [{"check": v.check, "figure": v.figure, "passed": v.passed,
                        "missing": list(v.missing)} for v in res.verdicts],
            "check_summary": {**res.tally().to_dict(), "line": res.checks_line(),
                              "require_all": res.require_all},
            "closed_loop": res.closed_loop_dict(),
        }  # fmt: skip
        print_json(data, {"stages.seconds": "s", "comparisons.paper": "comparisons.unit",
                          "comparisons.epid": "comparisons.unit",
                          "check_summary.passed": "1"})  # fmt: skip
        return
    _render_verdict(res)
    from epid.units import display_unit, fmt, quantity_of, to_display

    rows = []
    for c in res.comparisons:
        if c.paper is None or c.epid is None:
            continue
        d, rel = c.difference()
        if c.step is None:
            rows.append((c.quantity, c.epid, c.unit, c.paper, d, rel))
        else:  # a measured position: to its ADC count (epid.units.fmt_step)
            unit = display_unit(c.unit, quantity_of(c.quantity))
            paper = fmt(to_display(c.paper, c.unit)[0])
            rows.append((c.quantity, c.shown(c.epid), unit, paper, d, rel))
    print_table(rows, header=("quantity", "epid", "unit", "paper", "difference", "%"),
                title="the paper's numbers beside epid's")  # fmt: skip
    failed = [s for s in res.stages if s.status == "failed"]
    typer.echo("")
    typer.echo(_checks_brief(res))
    if res.tally().missing and verbosity() <= 0:  # what to install, on a line of its own
        typer.echo(f"  the checks not run need: {install_hint(res.tally().missing)}")
    if res.require_all and res.tally().not_run and verbosity() <= 0:
        typer.echo("  --require-all: a check not run fails")
    for s in failed:
        typer.echo(_fit(f"stage failed: {s.name}: {s.note}"))
    typer.echo(f"project file: {res.project_file}")
    typer.echo(f"report: {res.report}")


def _render_verdict(res) -> None:  # noqa: ANN001 (a ChainResult)
    """The first lines: the answer, each recommended controller with its figures, then the
    comparison law's findings."""
    from epid.cli.style import header, status

    typer.echo(header(_fit(f"verdict: {res.verdict_line()}")))
    controllers = res.controllers()  # each export's checks judged once
    # the folder names the load (and the law when it is not the default): c-loaded-paper/
    width = max((len(c.folder.name) + 1 for c in controllers if c.recommended), default=0)
    for c in controllers:
        if c.recommended:
            word = status("pass" if c.passed else "FAIL")  # in colour on a terminal
            lines = _wrap([c.accuracy, c.cpu, c.footprint], indent=width + 10)
            typer.echo(f"  {c.folder.name + '/':<{width}}  {word}  {lines[0] if lines else ''}")
            for more in lines[1:]:  # the figures that did not fit, below the first
                typer.echo(" " * (width + 10) + more)
    for c in controllers:
        if c.recommended:
            continue
        # a failed accuracy is said by its figure; another failed check by its name
        other = [n for n in c.failed if n != "accuracy" or not c.accuracy]
        what = "passes" if c.passed else "fails" + (f" ({', '.join(other)})" if other else "")
        typer.echo(_fit(f"  for comparison: {c.folder.name}/ {what}"
                        + (f": {c.accuracy}" if c.accuracy else "")))  # fmt: skip
    typer.echo("")


def _wrap(parts: list[str], indent: int) -> list[str]:
    """``parts`` joined by ``; `` into lines of at most :data:`epid.cli.progress.WIDTH`
    characters after ``indent`` (a part is not split; one line under -v)."""
    from epid.cli.progress import WIDTH
    from epid.cli.style import verbosity

    parts = [p for p in parts if p]
    if verbosity() > 0:
        return ["; ".join(parts)] if parts else []
    lines: list[str] = []
    for p in parts:
        if lines and indent + len(lines[-1]) + 2 + len(p) <= WIDTH:
            lines[-1] += "; " + p
        else:
            lines.append(p)
    return lines


def _fit(line: str) -> str:
    """A result line of at most :data:`epid.cli.progress.WIDTH` characters, cut at a word
    (whole under -v; every detail is in --json)."""
    from epid.cli.progress import WIDTH
    from epid.cli.style import short, verbosity

    return line if verbosity() > 0 else short(line, WIDTH)


def _checks_brief(res) -> str:  # noqa: ANN001 (a ChainResult)
    """The C checks of every export in one line: the failed and not-run checks by name
    with the count of exports (``accuracy in 2``), each reason once; the exports' own
    names are in --json (``check_summary``), in -v and in each export's checks.json."""
    from collections import Counter

    from epid.cli.style import verbosity

    t = res.tally()
    head = f"C checks, {len(res.exports)} exports: "
    if verbosity() > 0:
        return head + res.checks_line()

    # a reason: "unloaded: PIL: --no-pil" -> the check "PIL", why "--no-pil"
    why = dict(r.split(": ", 1)[-1].split(": ", 1) for r in t.reasons if r.count(": ") >= 2)

    def names(cases: tuple[str, ...]) -> str:
        n = Counter(x.split(": ", 1)[-1] for x in cases)  # "loaded-paper: accuracy"
        return ", ".join((k if v == 1 else f"{k} in {v}") + (f": {why[k]}" if k in why else "")
                         for k, v in n.items())  # fmt: skip

    parts = [f"{len(t.failed)} failed ({names(t.failed)})"] if t.failed else []
    parts.append(f"{t.passed} passed")
    if t.not_run:
        missing = "; tools missing" if t.missing else ""  # the packages on the next line
        parts.append(f"{len(t.not_run)} not run ({names(t.not_run)}{missing})")
    return _fit(head + ", ".join(parts))


def _run_and_render(manifest: Manifest, out: Path, proj: Project, command_line: str,
                    pil: bool | None, require_all: bool, keep_gains: bool,
                    json_out: bool) -> None:  # fmt: skip
    """The chain of demo and run with the CLI's progress, rendered; exit 1 unless ok."""
    from epid.chain import run_chain
    from epid.chain.run import step_count
    from epid.cli.progress import Progress

    with Progress(step_count()) as progress:  # a bar on a terminal (epid.cli.progress)
        res = run_chain(manifest, out, project=proj, progress=progress, pil=pil,
                        command=command_line, require_all=require_all,
                        keep_gains=keep_gains)  # fmt: skip
    _render(res, json_out)
    if not res.ok:
        raise typer.Exit(1)


@commands.command("demo")
@command
def demo_cmd(
    out: OutOpt = None,
    project: ProjectOpt = None,
    keep_gains: KeepGainsOpt = False,
    pil: PilOpt = None,
    require_all: RequireAllOpt = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Run the whole chain on the shipped logs: identify, tune, simulate, export C, report.

    The logs are the ones in data/ (the simulator writes them anew into OUT/logs, byte for
    byte the same, so the demo also runs from an installed package). Writes OUT/epid.toml,
    OUT/figures/, the C in OUT/c-unloaded/ and OUT/c-loaded/ (the adaptive law, the
    default) and OUT/c-unloaded-paper/, OUT/c-loaded-paper/ (the paper's I-PD beside it),
    and OUT/report.html, which sets the paper's numbers beside epid's. Progress goes to
    stderr; exit code 1 if a stage or a check fails. The last lines say how many C checks
    passed, failed and did not run (and which packages to install for those).

    The chain starts from the project in use (the lookup rule of every command; none: the
    paper's values); what the chain identifies then replaces it. --keep-gains uses the
    project's controller gains instead of tuning them.

    Example: epid demo --out /tmp/epid-demo
    """
    from epid.chain.manifest import MANIFEST, default_manifest_text, load_manifest
    from epid.paths import write_file
    from epid.sim.datasets import generate

    proj, _ = open_project(project)
    out = out or Path("epid-demo")
    check_folder(out, force)
    logs = out / "logs"
    _progress(f"writing the shipped logs into {logs}/ ...")
    generate(logs)
    write_file(logs / MANIFEST, default_manifest_text(), "the manifest")
    _run_and_render(load_manifest(logs), out, proj, "epid demo", pil, require_all, keep_gains,
                    json_out)  # fmt: skip


@commands.command("run")
@command
def run_cmd(
    folder: Annotated[
        Path,
        typer.Argument(
            exists=True, file_okay=False, help="Folder with the logs and epid-run.toml."
        ),
    ],
    out: OutOpt = None,
    project: ProjectOpt = None,
    keep_gains: KeepGainsOpt = False,
    pil: PilOpt = None,
    require_all: RequireAllOpt = False,
    force: ForceOpt = False,
    json_out: JsonOpt = False,
) -> None:
    """Run the whole chain on a folder of your own logs named by FOLDER/epid-run.toml.

    The manifest says which log is which experiment (calibration, step, sweep, ramp,
    ramp_loaded, friction), with optional column and unit options per log. Missing
    experiments are skipped and the project's values are used for them, which the report
    says. The project is found as by every command (--project, $EPID_PROJECT, ./epid.toml,
    the nearest epid.toml in a parent folder, else the paper's values); its [columns] map
    applies to every log, under the manifest's columns. Output as for 'epid demo' (default
    OUT: FOLDER/epid-out). --keep-gains uses the project's gains instead of tuning them.

    \b
    Example manifest (FOLDER/epid-run.toml):
      [step]
      file = "step.csv"
      columns = { u = "u_A", p = "up_A" }
      [ramp]
      file = "ramp.csv"

    Example: epid run rig-logs/ --out rig-logs/result
    """
    from epid.chain.manifest import load_manifest

    proj, _ = open_project(project)
    manifest = load_manifest(folder)
    out = out or folder / "epid-out"
    check_folder(out, force)
    _run_and_render(manifest, out, proj, "epid run", pil, require_all, keep_gains, json_out)
