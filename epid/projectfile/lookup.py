"""Which project file a command uses.

The lookup rule (:func:`find_project`), the same for every command, ``run`` and ``demo``
included:

1. ``--project PATH``; a path that does not exist is an error (exit 2), not a fallback;
2. else ``$EPID_PROJECT`` (the same: it must exist);
3. else ``./epid.toml``;
4. else the nearest ``epid.toml`` in a parent folder (up to the file system's root, or to
   ``$EPID_PROJECT_CEILING`` when set, as git's ceiling directories: a ceiling that is not
   the working folder or above it does not apply);
5. else none: the paper's defaults (``--save`` then creates ``./epid.toml``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from epid.errors import UsageError
from epid.params import Project
from epid.paths import check_kind
from epid.projectfile.read import DEFAULT_PROJECT, parse_project, read_project_text

__all__ = ["CEILING_ENV", "ENV", "ProjectChoice", "find_project", "open_project"]

ENV = "EPID_PROJECT"
CEILING_ENV = "EPID_PROJECT_CEILING"
NAME = DEFAULT_PROJECT.name


@dataclass(frozen=True)
class ProjectChoice:
    """The project file a command uses: ``path`` (None: the paper's defaults) and the rule
    that found it (``"--project"``, ``"$EPID_PROJECT"``, ``"./epid.toml"``,
    ``"parent folder"`` or ``"none"``)."""

    path: Path | None
    found_by: str

    @property
    def save_path(self) -> Path:
        """Where ``--save`` writes: the file in use, or ``./epid.toml`` when there is none."""
        return self.path if self.path is not None else DEFAULT_PROJECT

    def label(self) -> str:
        """The stderr line: ``project: ./epid.toml`` or ``project: none, the paper's defaults``."""
        if self.path is None:
            return "project: none, the paper's defaults"
        if self.found_by == "./epid.toml":
            return f"project: ./{NAME}"
        if self.found_by == "parent folder":
            return f"project: {self.path} (the nearest {NAME} in a parent folder)"
        if self.found_by == f"${ENV}":
            return f"project: {self.path} (from ${ENV})"
        return f"project: {self.path}"

    def to_dict(self) -> dict[str, Any]:
        """For ``--json``: ``{"path": str | None, "found_by": ...}``."""
        return {"path": None if self.path is None else str(self.path), "found_by": self.found_by}


def _given(path: Path, how: str) -> ProjectChoice:
    check_kind(path, f"the project, given by {how}")  # no device, FIFO, socket, long name
    if path.is_dir():
        raise UsageError(f"{path}: the project ({how}) is a folder; give a .toml file")
    if not path.exists():
        broken = " (a broken symbolic link)" if path.is_symlink() else ""
        raise UsageError(
            f"{path}: project file not found{broken} (given by {how}); check the name, or "
            f"create it with 'epid params --init --project {path}'"
        )
    return ProjectChoice(path, how)


def _ceiling(value: str, here: Path) -> Path | None:
    """The ceiling of the parent search (``$EPID_PROJECT_CEILING``, folders separated by
    ``os.pathsep`` as git's): the nearest one that is ``here`` or above it; one elsewhere
    does not apply (git ignores it too), so it never turns the search off."""
    stops = [Path(c).resolve() for c in value.split(os.pathsep) if c]
    above = [c for c in stops if c == here or c in here.parents]
    return max(above, key=lambda c: len(c.parts)) if above else None


def find_project(
    option: Path | str | None,
    *,
    cwd: Path | None = None,
    environ: dict[str, str] | None = None,
) -> ProjectChoice:
    """The project file to use, by the rule of the module docstring.

    Parameters
    ----------
    option
        The ``--project`` value, or None.
    cwd
        The folder to start from (default: the current one).
    environ
        The environment (default ``os.environ``): ``EPID_PROJECT``, ``EPID_PROJECT_CEILING``.

    Returns
    -------
    ProjectChoice

    Raises
    ------
    UsageError
        A ``--project`` or ``$EPID_PROJECT`` that does not exist or is a folder, or a
        ``./epid.toml`` that is not a file.
    """
    env = os.environ if environ is None else environ
    if option is not None:
        return _given(Path(option), "--project")
    if env.get(ENV):
        return _given(Path(env[ENV]), f"${ENV}")
    here = Path(cwd) if cwd is not None else Path.cwd()
    local = here / NAME
    if local.exists() or local.is_symlink():
        if not local.is_file():
            raise UsageError(f"./{NAME} is not a readable file; remove it or give --project")
        return ProjectChoice(DEFAULT_PROJECT if cwd is None else local, "./epid.toml")
    stop = _ceiling(env.get(CEILING_ENV, ""), here.resolve())
    for parent in here.resolve().parents:
        if stop is not None and (parent == stop or stop not in parent.parents):
            break
        if (parent / NAME).is_file():
            return ProjectChoice(parent / NAME, "parent folder")
    return ProjectChoice(None, "none")


def open_project(
    option: Path | str | None, *, cwd: Path | None = None, environ: dict[str, str] | None = None
) -> tuple[Project, ProjectChoice]:
    """The project a command uses (:func:`find_project`) and the choice, read and checked.

    Parameters
    ----------
    option : Path | str | None
        The ``--project`` option; None: ``$EPID_PROJECT``, ``./epid.toml`` or a parent
        folder's (:func:`find_project`).
    cwd : Path | None
        The folder to look from; None: the working folder.
    environ : dict[str, str] | None
        The environment to read ``EPID_PROJECT`` (and ``EPID_PROJECT_CEILING``) from; None:
        ``os.environ``.

    Returns
    -------
    tuple[Project, ProjectChoice]
        The project read and checked (the paper's defaults when no file is found) and which
        file was chosen by which rule.

    Raises
    ------
    DataError
        The chosen file cannot be read or is not a valid project file.
    """
    choice = find_project(option, cwd=cwd, environ=environ)
    if choice.path is None:
        return Project(), choice
    path = choice.path
    return parse_project(read_project_text(path), str(path)), choice
