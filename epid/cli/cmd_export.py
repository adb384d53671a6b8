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

__all__ = ["commands"]

commands = typer.Typer()


@commands.command("export-c")
@command
def export_c_cmd(
    loaded: loaded_option("Export the loaded gains and friction offset.") = False,
    out: Annotated[
        Path, typer.Option("--out", help="Output folder (created).", file_okay=False)
    ] = Path("epid-c"),
    prefix: Annotated[
        str, typer.Option("--prefix", help="Name prefix of the C files and symbols.")
    ] = "epid",
    law: Annotated[
        str,
        typer.Option(
            "--law",
            help="Controller law: paper (the paper's I-PD) or improved (in-position window "
            "and creep pulses, epid.controller).",
        ),
    ] = "paper",
    check: Annotated[
        bool,
        typer.Option(
            "--check",
            help="Compile and run the C against the Python reference (back-to-back, SIL, "
            "PIL on qemu, strict warnings, cppcheck, sanitizers, faults, footprint); exit 1 "
            "on a failure. A check whose tool is not installed is 'not run', named with the "
            "package to install.",
        ),
    ] = False,
    require_all: Annotated[
        bool,
        typer.Option(
            "--require-all",
            help="With --check: a check that could not run (a tool missing) fails too "
            "(exit 1). Use it before a controller goes on the rig.",
        ),
    ] = False,
    project: ProjectOpt = None,
    keep_gains: KeepGainsOpt = False,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Write the controller (and the plant, for checking) as C for a microcontroller.

    Writes NAME_ctrl.h/.c (C99, float32, no heap), NAME_plant.h/.c (the simulator in C),
    sil_main.c, b2b_main.c with a recorded sensor sequence, a Makefile (make sil / b2b /
    target / pil), a start-up file and linker script for qemu's mps2-an386, and README.md.

    --law improved exports the improved law (rest detector, in-position window, creep
    pulses with a learned preload) instead of the paper's I-PD.

    Gains tuned for other values than the project's (or the paper's gains on another
    plant) are retuned first, and a line says which values changed; --keep-gains exports
    the saved gains instead, with a warning.

    --check ends with one line, e.g. "8 passed, 2 not run (install: apt-get install clang
    cppcheck)"; --require-all makes a check not run fail. The footprint limits are the law's
    (1536 B text, 64 B state) unless the project's [target] text_max / state_max set them.

    Example: epid export-c --loaded --law improved --out ctrl-loaded --check
    """
    from epid.codegen.export import export_c, validate_prefix, write
    from epid.controller import LAWS
    from epid.errors import UsageError

    validate_prefix(prefix)
    if require_all and not check:
        raise UsageError("--require-all needs --check (it decides how the checks are judged)")
    if law not in LAWS:
        raise UsageError(f"--law {law!r}: choose {' or '.join(LAWS)}")
    check_folder(out, force)
    proj, path = open_project(project)
    proj = fit_gains(proj, loaded, keep_gains, "epid export-c")
    name = str(path) if path.exists() else "the paper's values (no project file)"
    flags = (" --loaded" if loaded else "") + (" --law improved" if law == "improved" else "")
    cmd = f"epid export-c{flags} --prefix {prefix}"
    ex, traj = export_c(proj, loaded, prefix, command=cmd, project_name=name, law=law)
    written = write(ex, out, force=force)
    case = "loaded" if loaded else "unloaded"
    verdict = None
    if check:
        from epid.codegen.check import run_checks

        verdict = run_checks(ex.files, proj, traj, ex.info["params"], prefix, case)
    if json_out:
        data = {
            "out": str(out),
            "prefix": prefix,
            "case": case,
            "law": law,
            "files": [p.name for p in written],
            "constants": ex.info["constants"],
        }
        units = {"constants": "per key, as in the C (V, V/V, m, count)"}
        if verdict is not None:
            data["check"] = verdict.to_dict(require_all)
            units.update({"check." + k: u for k, u in verdict.units().items()})
        print_json(data, units)
    else:
        p = ex.info["params"]
        rows = [
            ("folder", str(out), ""),
            ("files", len(written), ""),
            ("K_R", p.K_R, "V/V"),
            ("T_1", p.T_1, "s"),
            ("T_D", p.T_D, "s"),
            ("u_co", p.u_co, "V"),
            ("T", p.T, "s"),
            ("law", law, ""),
        ]
        print_table(rows, title=f"epid export-c: wrote {out}/ ({prefix}_ctrl.c, {case}, {law})")
        if verdict is not None:
            typer.echo("")
            print_table(
                [(c.name, c.status, c.figure) for c in verdict.checks],
                header=("check", "verdict", "figure"),
                title=f"checks ({case}):",
            )
            typer.echo(f"checks ({case}): {verdict.summary(require_all)}")
    if verdict is not None and not verdict.ok(require_all):
        raise typer.Exit(1)
