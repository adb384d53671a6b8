"""``epid demo``: the whole chain on the shipped logs (the README's first command)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from epid.cli.app import app
from epid.cli.common import ForceOpt, command, print_table


@app.command("demo")
@command
def demo_cmd(
    out: Annotated[Path, typer.Option("--out", help="Output folder.", file_okay=False)] = Path(
        "epid-demo"
    ),
    force: ForceOpt = False,
) -> None:
    """Run the chain on the simulated drive and write every result into a folder.

    Example: epid demo --out /tmp/epid-demo
    """
    from epid.errors import UsageError
    from epid.sim.datasets import DATASETS, generate

    if out.exists() and any(out.iterdir()) and not force:
        raise UsageError(f"{out} exists and is not empty; pass --force to overwrite its files")
    paths = generate(out)
    rows = []
    for ds, p in zip(DATASETS, paths, strict=True):
        rows.append(
            (
                ds.file,
                f"{ds.experiment}{' --loaded' if ds.loaded else ''}",
                "",
                f"{p.stat().st_size / 1024:.0f} KiB",
            )
        )
    print_table(rows, header=("log", "experiment", "", "size"), title=f"epid demo: wrote {out}/")
    # last step: the controller exported to C and checked against Python (epid export-c)
    from epid.cli.cmd_export import demo_export

    if not demo_export(out, force):
        raise typer.Exit(1)
