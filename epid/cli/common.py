"""What every command shares: options, the project, output paths, errors and warnings.

The CLI is thin: a command parses its options, calls the numerical core or the I/O edge,
and renders the result with :func:`print_table` or :func:`print_json`
(:mod:`epid.cli.render`). Only :class:`epid.errors.EpidError` is caught (one line on
stderr, exit code 1 or 2, see :mod:`epid.cli.group`), so a bug still shows its traceback.

The one place a command loads its project is :func:`open_project`; the one place an output
path is checked (before any work) is :func:`check_writable` / :func:`check_plot` /
:func:`check_folder`.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from epid.cli.group import CommandFailed
from epid.cli.options import ForceOpt, JsonOpt, PlotOpt, ProjectOpt, SaveOpt
from epid.cli.render import RUN, print_json, print_table
from epid.cli.style import note, quiet, warning_line
from epid.errors import EpidError, EpidWarning, UsageError

if TYPE_CHECKING:
    from epid.params import Project

__all__ = [
    "ForceOpt",
    "JsonOpt",
    "PlotOpt",
    "ProjectOpt",
    "SaveOpt",
    "check_folder",
    "check_plot",
    "check_save",
    "check_writable",
    "command",
    "err",
    "fit_gains",
    "open_project",
    "print_json",
    "print_table",
    "report_reads",
    "warn",
    "warning_lines",
]


def err(message: str) -> None:
    """One line on stderr, prefixed so it is recognisable in scripts."""
    from epid.cli.style import error_line

    typer.echo(error_line(message), err=True)


def warn(message: str) -> None:
    """One ``epid: warning:`` line on stderr (not under ``-q``)."""
    if not quiet():
        typer.echo(warning_line(message), err=True)


def command(func: Callable) -> Callable:
    """Wrap a command: an EpidError becomes one line on stderr and its exit code.

    The error goes to :class:`epid.cli.group.EpidGroup` (as :class:`CommandFailed`), which
    prints it (and, under ``--json``, the JSON error object). Ctrl-C is ``interrupted``,
    exit code 130; SIGTERM and SIGHUP are ``terminated by SIGTERM`` (143) and ``... SIGHUP``
    (129): :class:`epid.cli.group.Terminated`, raised as Ctrl-C is, so the command
    unwinds. Warnings are recorded while the command runs and printed once it is done,
    each once, as ``epid: warning: ...`` lines. A warning that epid did not raise (numpy,
    pandas) gets its category and origin appended. They are printed after the recording
    context has closed: printing inside it would record them again, without end.
    """

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        RUN.clear()
        caught: list[warnings.WarningMessage] = []
        done = False
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", EpidWarning)
                try:
                    result = func(*args, **kwargs)
                    done = True
                    return result
                except typer.Exit:
                    done = True  # the command ran and chose its exit code (a failed check)
                    raise
                except EpidError as exc:
                    raise CommandFailed(str(exc), exc.exit_code) from None
                except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (Terminated)
                    signum = getattr(exc, "signum", 2)
                    what = "interrupted" if signum == 2 else f"terminated by {exc}"
                    raise CommandFailed(what, 128 + signum) from None
        finally:
            if done:  # an error stays one line: these go with a result only
                for line in RUN.get("notes", ()):
                    note(line, err=True)
            for line in warning_lines(caught):
                warn(line)

    return wrapper


def warning_lines(caught: Iterable[warnings.WarningMessage]) -> list[str]:
    """One line per distinct warning; a foreign one names its category and module."""
    lines = []
    for w in caught:
        text = (str(w.message).strip().splitlines() or [""])[0]
        if not issubclass(w.category, EpidWarning):
            origin = Path(w.filename).stem if w.filename else "?"
            text = f"{text} ({w.category.__name__} in {origin}; please report it if it persists)"
        lines.append(text)
    return list(dict.fromkeys(lines))


# ------------------------------------------------------------------------------ project


def open_project(project: Path | None, *, must_exist: bool = True) -> tuple[Project, Path]:
    """The project a command works on, and the file ``--save`` writes.

    The one place where a command loads its project, by the one lookup rule of
    :func:`epid.projectfile.find_project` (``--project``, ``$EPID_PROJECT``,
    ``./epid.toml``, the nearest ``epid.toml`` in a parent folder, the paper's defaults).
    A ``--project`` that does not exist is an error (exit 2), never the paper's defaults.
    Says on stderr which file it is (``project: ./epid.toml``, or ``project: none, the
    paper's defaults``), and :func:`print_json` carries it as ``"project"``.
    ``must_exist`` is kept for callers of the earlier signature: it is always so.
    """
    from epid.projectfile import open_project as _open

    proj, choice = _open(project)
    RUN["project"] = choice
    say(choice.label())
    return proj, choice.save_path


def say(line: str) -> None:
    """A line on stderr about the project (which file, what was taken from it, a retune),
    printed when the command has run (not with an error, which stays one line; not
    under -q)."""
    RUN.setdefault("notes", []).append(line)


def fit_gains(proj: Project, loaded: bool, keep_gains: bool, command: str) -> Project:
    """The project with controller gains that fit it (:func:`epid.tuning.gains.gains_for`):
    stale gains, or the paper's on another plant, are retuned (a line says which values
    changed), or kept with a warning under ``--keep-gains``."""
    from epid.tuning.gains import gains_for

    new, notes, warns = gains_for(proj, loaded, keep_gains=keep_gains, command=command)
    for line in notes:
        say(f"epid: {line}")
    for line in warns:
        warnings.warn(line, EpidWarning, stacklevel=2)
    return new


def report_reads(proj: Project, run: Any, written: Iterable[str] = ()) -> None:
    """Say on stderr what ``run`` took from the project and from where (not under -q)."""
    from epid.provenance import took_lines

    for line in took_lines(proj, run.read, written):
        say(f"epid: {line}")


# ------------------------------------------------------------------------- output paths


def _probe(folder: Path, target: Path) -> None:
    """Refuse a folder that cannot take a new file (read-only, /proc, no permission)."""
    import tempfile  # here, not at the top: it costs `epid --help` ~10 ms

    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise UsageError(
            f"{target}: cannot write into {folder} ({reason}); choose another path"
        ) from None


def check_writable(path: Path, force: bool) -> None:
    """Check an output file before any work: a regular file, a symbolic link (replaced by
    the new file, never written through) or missing, not a device, FIFO, socket or a name
    over 255 bytes (:mod:`epid.paths`); not a folder; no overwrite without ``--force``;
    and its folder exists and takes a new file."""
    from epid.paths import check_kind

    path = Path(path)
    k = check_kind(path, "an output", follow=False)
    if k == "folder" or (k == "symlink" and path.is_dir()):
        raise UsageError(f"{path} is a folder; give a file name")
    if k is not None and not force:
        link = " (a symbolic link)" if k == "symlink" else ""
        raise UsageError(f"{path} exists{link}; pass --force to overwrite it")
    parent = path.parent
    if not parent.exists():
        raise UsageError(f"{path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise UsageError(f"{path}: {parent} is not a folder")
    _probe(parent, path)


def check_save(path: Path, force: bool = False) -> None:
    """``--save``: the project file is a regular file or missing (and its ``.bak`` and
    ``.lock``: :func:`epid.projectfile.check_save_target`), a ``.bak`` there is epid's own
    unless ``force`` (:func:`epid.projectfile.check_backup`), and its folder exists and
    takes a new file (the save writes a temporary file beside it, then renames it),
    checked before any work."""
    from epid.projectfile import check_backup, check_save_target

    target = check_save_target(path)
    check_backup(path, force)
    folder = target.parent
    if not folder.is_dir():
        raise UsageError(f"{path}: folder {folder} does not exist (--save writes there)")
    _probe(folder, Path(path))


def check_plot(path: Path | None, force: bool) -> None:
    """``--plot PATH``: a format matplotlib writes (by the suffix; none means PNG, written
    to exactly the name given), then :func:`check_writable`."""
    if path is None:
        return
    from epid.paths import check_name
    from epid.plots.formats import plot_format

    check_name(path, "--plot")
    plot_format(path)  # a UsageError for a format matplotlib cannot write
    check_writable(path, force)


def check_folder(out: Path, force: bool) -> None:
    """An output folder: not a file, not a non-empty folder without ``--force``, and
    writable (or creatable under a writable folder) before any work starts. Its files are
    written by :func:`epid.paths.write_file` (a symbolic link in it is replaced, never
    followed out of it)."""
    from epid.paths import check_kind

    out = Path(out)
    k = check_kind(out, "an output folder")
    if k is not None and k != "folder":
        raise UsageError(f"{out} exists and is not a folder")
    if k is None and out.is_symlink():
        raise UsageError(f"{out} is a broken symbolic link; remove it or give another folder")
    if k == "folder" and any(out.iterdir()) and not force:
        raise UsageError(f"{out} exists and is not empty; pass --force to overwrite its files")
    existing = out
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise UsageError(f"{out}: {existing} is not a folder")
    _probe(existing, out)
