"""``epid export-c``: the controller in C for the target, the plant in C, and the checks."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from epid.cli.common import (
    check_folder,
    command,
    fit_gains,
    open_project,
    print_json,
    print_table,
)
from epid.cli.options import ForceOpt, JsonOpt, KeepGainsOpt, ProjectOpt, loaded_option
from epid.cli.progress import WIDTH
from epid.cli.style import note, short, status, verbosity
from epid.laws.registry import DEFAULT_LAW, LAWS
from epid.laws.registry import get as get_law

__all__ = ["commands"]

commands = typer.Typer()

LAW_HELP = f"Controller law (default {DEFAULT_LAW}): " + "; ".join(
    f"{law.name}: {law.help}" for law in LAWS.values()
)


#: the options (their help texts), kept apart so the command reads in a minute
_OutOpt = Annotated[Path, typer.Option("--out", help="Output folder (created).", file_okay=False)]
_PrefixOpt = Annotated[
    str, typer.Option("--prefix", help="Name prefix of the C files and symbols.")
]
_LawOpt = Annotated[
    str,
    typer.Option("--law", help=LAW_HELP),
]
_CheckOpt = Annotated[
    bool,
    typer.Option(
        "--check",
        help="Compile and run the C against the Python reference (back-to-back, SIL, "
        "PIL on qemu, strict warnings, cppcheck, sanitizers, faults, footprint); exit 1 "
        "on a failure. A check whose tool is not installed is 'not run', named with the "
        "package to install.",
    ),
]
_RequireAllOpt = Annotated[
    bool,
    typer.Option(
        "--require-all",
        help="With --check: a check that could not run (a tool missing) fails too "
        "(exit 1). Use it before a controller goes on the rig.",
    ),
]


@commands.command("export-c")
@command
def export_c_cmd(
    loaded: loaded_option("Export the loaded gains and friction offset.") = False,
    out: _OutOpt = Path("epid-c"),
    prefix: _PrefixOpt = "epid",
    law: _LawOpt = DEFAULT_LAW,
    check: _CheckOpt = False,
    require_all: _RequireAllOpt = False,
    project: ProjectOpt = None,
    keep_gains: KeepGainsOpt = False,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Write the controller (and the plant, for checking) as C for a microcontroller.

    Writes NAME_ctrl.h/.c (C99, float32, no heap), NAME_plant.h/.c (the simulator in C),
    sil_main.c, b2b_main.c with a recorded sensor sequence, a Makefile (make sil / b2b /
    target / pil), a start-up file and linker script for qemu's mps2-an386, and README.md.

    The default law is the combined one: the damping-optimum I-PD of [controller] (K_R,
    T_1, T_D, what 'epid tune --save' writes) drives a move longer than 20 mm, the adaptive
    law (a model of both valves, learned jumps and a brake guard, both valves driven around
    a bias pressure) ends it: it holds +/-1 mm on rigs where the paper's I-PD hunts.
    --law adaptive exports the adaptive law alone (no gains), --law paper the paper's I-PD,
    --law improved epid 0.1's improved law (in-position window and creep pulses).

    Gains tuned for other values than the project's (or the paper's gains on another
    plant) are retuned first, and a line says which values changed; --keep-gains exports
    the saved gains instead, with a warning.

    --check runs, in a temporary folder, and prints each check as it finishes:

    \b
    - accuracy: the exported C in closed loop (SIL) on the project's drive with its dead
      time, Figure 8 and eight moves of 3-200 mm: overshoot and settled error within
      [target] tolerance (1 mm), valves quiet at rest; the 2 % settling time;
    - linear loop (the I-PD laws): the sampled loop with the dead time is stable, with
      its margins;
    - back-to-back, SIL, PIL: the C does what the Python reference does (host, qemu);
    - strict warnings (gcc, clang, arm-none-eabi-gcc), cppcheck, sanitizers, faults;
    - footprint: flash and RAM at most a quarter of [target] flash / ram (64 KiB, 16 KiB);
    - real-time: a bound on the worst step's cycles on the Cortex-M4F, at most
      [target] cpu_share_max (10 %) of T at [target] clock_hz (48 MHz).

    It ends with one line, e.g. "13 passed" or "2 failed (accuracy, linear loop), 11
    passed", writes checks.json into the folder and the verdict at the top of its
    README.md. Without --check the README says that the code is not checked.
    --require-all makes a check not run (a tool missing) fail.

    Example: epid export-c --loaded --out ctrl-loaded --check
    """
    from epid.codegen.export import export_c, validate_prefix, write
    from epid.errors import UsageError

    validate_prefix(prefix)
    if require_all and not check:
        raise UsageError("--require-all needs --check (it decides how the checks are judged)")
    entry = get_law(law)
    check_folder(out, force)
    proj, path = open_project(project)
    if entry.gains:  # a law that does not run the I-PD gains is not retuned, nor warned of
        proj = fit_gains(proj, loaded, keep_gains, "epid export-c")
    name = str(path) if path.exists() else "the paper's values (no project file)"
    flags = (" --loaded" if loaded else "") + ("" if law == DEFAULT_LAW else f" --law {law}")
    cmd = f"epid export-c{flags} --prefix {prefix}"
    ex, traj = export_c(proj, loaded, prefix, command=cmd, project_name=name, law=entry)
    written = write(ex, out, force=force)
    from epid.cli import reach  # what this rig can reach (epid.sim.reach; the adaptive law)

    rch = reach.warn(ex.reach)
    case = "loaded" if loaded else "unloaded"
    verdict = None
    if check:
        from epid.cli.progress import Progress, check_line
        from epid.codegen.check import check_count, run_checks
        from epid.codegen.record import write_checks

        # each check's line as it finishes, a bar on a terminal (none under --json, -q)
        with Progress(check_count(entry), quiet=True if json_out else None) as bar:
            verdict = run_checks(ex.files, proj, traj, ex.params, prefix, case,
                                 progress=lambda c, s: bar.finished(check_line(case, c, s)),
                                 law=entry)  # fmt: skip
        readme = ex.readme(verdict=verdict, require_all=require_all)
        write_checks(out, verdict, cmd, readme, require_all)
    if json_out:
        _print_json(ex, out, prefix, case, law, written, verdict, rch, require_all)
    else:
        _print_human(ex, entry, out, prefix, case, law, written, verdict, rch, cmd, require_all)
    if verdict is not None and not verdict.ok(require_all):
        raise typer.Exit(1)


def _print_json(ex, out, prefix, case, law, written, verdict, rch, require_all) -> None:  # noqa: ANN001
    """``--json``: the export (SI), its checks and what the rig can reach."""
    from epid.cli import reach

    data = {
        "checked": verdict is not None,
        "out": str(out),
        "prefix": prefix,
        "case": case,
        "law": law,
        "files": [p.name for p in written],
        "constants": ex.constants,
    }
    units = {"constants": "per key, as in the C (V, V/V, m, count)"}
    if verdict is not None:
        data["check"] = verdict.to_dict(require_all)
        units.update({"check." + k: u for k, u in verdict.units().items()})
    if rch is not None:
        data["reach"] = rch.to_dict()
        units.update(reach.json_units(rch))
    print_json(data, units)


def _print_human(
    ex, entry, out, prefix, case, law, written, verdict, rch, cmd, require_all
) -> None:  # noqa: ANN001, E501
    """The export's table, the reach, the checks' table and the lines after them."""
    from epid.cli import reach

    p = ex.params
    rows = [("folder", str(out), ""), ("files", len(written) + (verdict is not None), "")]
    if entry.gains:  # the I-PD laws' gains
        rows += [("K_R", p.K_R, "V/V"), ("T_1", p.T_1, "s"), ("T_D", p.T_D, "s")]
        if hasattr(p, "u_co"):  # the paper's and the improved law's offset
            rows.append(("u_co", p.u_co, "V"))
    if hasattr(p, "F_s"):  # the adaptive and combined laws: what identification gave
        rows += [("F_s", p.F_s, "N"), ("F_c", p.F_c, "N"), ("T_p", p.T_p, "s"),
                 ("theta", p.theta, "s")]  # fmt: skip
    rows += [("T", p.T, "s"), ("law", law, "")]
    print_table(rows, title=f"epid export-c: wrote {out}/ ({prefix}_ctrl.c, {case}, {law})")
    if rch is not None:
        reach.print_reach(rch)
    if verdict is not None:
        typer.echo("")
        # a row of at most WIDTH characters: the figure cut at a word (whole under -v)
        room = WIDTH - max(len(c.name) for c in verdict.checks) - len("  verdict  ")
        print_table(
            [
                (c.name, status(c.status), c.figure if verbosity() > 0 else short(c.figure, room))
                for c in verdict.checks
            ],  # fmt: skip
            header=("check", "verdict", "figure"),
            title=f"checks ({case}):",
        )
        typer.echo(f"checks ({case}): {verdict.summary(require_all)}")
        note(f"wrote {out / 'checks.json'} and the verdict into {out / 'README.md'}",
             err=True)  # fmt: skip
    else:
        note(f"not checked: {out / 'README.md'} says so; check with "
             f"'{cmd} --check --force --out {out}'", err=True)  # fmt: skip
