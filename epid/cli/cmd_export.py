"""``epid export-c``: the controller in C for the target, the plant in C, and the checks."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from epid.cli.app import app
from epid.cli.common import (
    ForceOpt,
    JsonOpt,
    KeepGainsOpt,
    ProjectOpt,
    command,
    fit_gains,
    print_json,
    print_table,
    use_project,
)


@app.command("export-c")
@command
def export_c_cmd(
    loaded: Annotated[
        bool, typer.Option("--loaded", help="Export the loaded gains and friction offset.")
    ] = False,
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
            "PIL on qemu, strict warnings, cppcheck, sanitizers, faults); exit 1 on a failure.",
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

    Gains that were tuned for other values than the project's (or the paper's gains on
    another plant) are retuned first, and a line says which values changed; --keep-gains
    exports the saved gains instead, with a warning.

    Example: epid export-c --loaded --law improved --out ctrl-loaded --check
    """
    from epid.codegen.export import export_c, validate_prefix, write
    from epid.controller import LAWS
    from epid.errors import UsageError

    validate_prefix(prefix)
    if law not in LAWS:
        raise UsageError(f"--law {law!r}: choose {' or '.join(LAWS)}")
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise UsageError(f"{out} exists and is not empty; pass --force to overwrite its files")
    proj, where = use_project(project)
    proj = fit_gains(proj, loaded, keep_gains, "epid export-c")
    name = str(where.path) if where.path else "the paper's values (no project file)"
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
            data["check"] = verdict.to_dict()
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
                title=f"checks ({case}): {'all passed' if verdict.passed else 'FAILED'}",
            )
    if verdict is not None and not verdict.passed:
        raise typer.Exit(1)
