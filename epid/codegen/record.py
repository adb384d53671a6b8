"""The verdict kept with the code: ``checks.json`` and the README's banner and Checks section.

An export folder says at the top of its README whether its files were checked:

- written without ``--check``, or when the checks were interrupted (Ctrl-C, SIGTERM): *not
  checked*, with the command that checks them; no ``checks.json``;
- after ``--check``: whether every check passed, which failed and which did not run, and a
  Checks section with one row per check, written from the same results as ``checks.json``
  (the object of ``--json``'s ``check``, plus the epid version, the date and the command).

Both files are written by :func:`epid.paths.write_file` (a temporary name in the folder,
then a rename), so an interrupted write leaves the previous text, never half of one.
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from epid.codegen.verdict import Verdict

__all__ = [
    "CHECKS_FILE", "banner", "check_command", "checks_record", "checks_section", "write_checks",
]  # fmt: skip

#: The verdict's file in the export folder.
CHECKS_FILE = "checks.json"


def check_command(command: str) -> str:
    """The command line that checks an export made by ``command``.

    Parameters
    ----------
    command : str
        The ``epid export-c ...`` command line that made the export.

    Returns
    -------
    str
        ``command`` with ``--check --require-all``.
    """
    return f"{command} --check --require-all"


def banner(verdict: Verdict | None, command: str, require_all: bool = False) -> str:
    """The README's first lines on what was checked (``verdict`` None: nothing ran).

    Parameters
    ----------
    verdict : Verdict | None
        The checks' :class:`epid.codegen.verdict.Verdict`; None: no check ran.
    command : str
        The ``epid export-c ...`` command line that made the export.
    require_all : bool
        ``--require-all``: a check not run counts as a failure.

    Returns
    -------
    str
        A Markdown quote: not checked (with the command that checks), checks FAILED (which),
        checked in part, or checked.
    """
    if verdict is None:
        return (
            "> **Not checked.** No check has run on these files. Check them before they go "
            f"on the rig:\n> `{check_command(command)} --force --out <this folder>`"
        )
    line = verdict.summary(require_all)
    if not verdict.ok(require_all):
        failed = ", ".join(c.name for c in verdict.checks if c.passed is False)
        return (
            f"> **Checks FAILED** ({failed}): {line}. Do not flash this controller; see "
            f"Checks below and `{CHECKS_FILE}`."
        )
    if any(c.passed is None for c in verdict.checks):
        return (
            f"> **Checked in part:** {line}. The checks not run are listed below; run "
            f"`{check_command(command)}` where their tools are installed."
        )
    return f"> **Checked: {line}** (see Checks below and `{CHECKS_FILE}`)."


def checks_section(
    verdict: Verdict | None, command: str, date: str, require_all: bool = False
) -> str:
    """The README's Checks section: one row per check (what ran, passed, failed, not run).

    Parameters
    ----------
    verdict : Verdict | None
        The checks' :class:`epid.codegen.verdict.Verdict`; None: no check ran.
    command : str
        The ``epid export-c ...`` command line that made the export.
    date : str
        When the checks ran, as written in the section.
    require_all : bool
        ``--require-all``: a check not run counts as a failure.

    Returns
    -------
    str
        Markdown: the verdict line and a table (check, verdict, figure); with ``verdict``
        None, what the checks are and the command that runs them.
    """
    if verdict is None:
        return (
            "No check has run on these files. `epid export-c --check` compiles and runs "
            "them: the closed loop on the project's drive (accuracy), the linear loop with "
            "the dead time (I-PD laws), back-to-back against the Python reference, SIL, PIL "
            "on an emulated Cortex-M4F, strict warnings, cppcheck, sanitizers, the fault "
            "cases above (also built with -Ofast; a frozen mid-range ADC among them), the "
            "footprint and the real-time bound. Run:\n\n"
            f"    {check_command(command)}"
        )
    rows = "\n".join(
        f"| {c.name} | {c.status} | {c.figure.replace('|', '/')} |" for c in verdict.checks
    )
    return (
        f"`{command} --check` ran on {date}: **{verdict.summary(require_all)}**. The same "
        f"results are in `{CHECKS_FILE}`.\n\n| check | verdict | figure |\n|---|---|---|\n" + rows
    )


def checks_record(verdict: Verdict, command: str, require_all: bool = False) -> dict[str, Any]:
    """The object of ``checks.json``: ``--json``'s ``check`` with its units, the epid
    version, the date and time (UTC, ISO 8601) and the command.

    Parameters
    ----------
    verdict : Verdict
        The checks' verdict (not None).
    command : str
        The ``epid export-c ...`` command line that made the export.
    require_all : bool
        ``--require-all``: a check not run counts as a failure.

    Returns
    -------
    dict
        ``epid_version``, ``date``, ``command``, ``check`` (:meth:`Verdict.to_dict`) and
        ``units`` (SI, keyed ``check.<path>``).
    """
    from epid import __version__

    return {
        "epid_version": __version__,
        "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "command": f"{command} --check" + (" --require-all" if require_all else ""),
        "check": verdict.to_dict(require_all),
        "units": {"check." + k: u for k, u in verdict.units().items()},
    }


def write_checks(folder: Path, verdict: Verdict, command: str, readme: str,
                 require_all: bool = False) -> None:  # fmt: skip
    """``checks.json`` and the README (``readme``, its text with the verdict) into
    ``folder``.

    Parameters
    ----------
    folder : Path
        The export folder.
    verdict : Verdict
        The checks' verdict (not None).
    command : str
        The ``epid export-c ...`` command line that made the export.
    readme : str
        The README's whole text, already carrying the verdict (:func:`banner`,
        :func:`checks_section`).
    require_all : bool
        ``--require-all``: a check not run counts as a failure.

    Raises
    ------
    DataError
        When a file cannot be written (:func:`epid.paths.write_file`; the previous text is
        kept).
    """
    from epid.paths import write_file

    record = checks_record(verdict, command, require_all)
    text = json.dumps(record, indent=2, default=_json) + "\n"
    write_file(Path(folder) / CHECKS_FILE, text, "the checks' record")
    write_file(Path(folder) / "README.md", readme, "the export's README")


def _json(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple | set):
        return list(o)
    raise TypeError(f"not JSON: {type(o).__name__}")
