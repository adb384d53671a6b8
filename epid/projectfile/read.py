"""Reading a project file: the bytes, the text, the TOML, and the checked :class:`Project`.

The file is TOML (the sections and keys: :mod:`epid.params`); every value is checked
against its key's range as it is read (:func:`epid.params.check_value`), so a typo cannot
reach the numerics. Which file is :mod:`epid.projectfile.lookup`'s rule.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from epid.errors import DataError
from epid.params import (
    SECTIONS,
    Project,
    check_project,
    check_section,
    check_source,
    check_value,
    key_of,
    with_followers,
)

__all__ = ["DEFAULT_PROJECT", "decode_project", "load_project", "parse_project",
           "project_from_dict", "read_project_bytes", "read_project_text"]  # fmt: skip

#: The project file of the working folder.
DEFAULT_PROJECT = Path("epid.toml")


def _check_columns(body: Any, where: str) -> tuple[dict[str, str | int], dict[str, str]]:
    """The ``[columns]`` table: role = column name or 0-based index, ``units`` = {role = unit}."""
    from epid.logs import ROLES, UNITS, canonical_unit

    if not isinstance(body, dict):
        raise DataError(f'{where}: [columns] must be a table of role = "column name"')
    columns: dict[str, str | int] = {}
    units: dict[str, str] = {}
    for role, value in body.items():
        if role == "units":
            if not isinstance(value, dict):
                raise DataError(f'{where}: [columns.units] must be a table of role = "unit"')
            for r, u in value.items():
                if r not in ROLES:
                    raise DataError(
                        f"{where}: [columns.units] unknown role '{r}'; known roles: "
                        f"{', '.join(ROLES)}"
                    )
                allowed = UNITS[ROLES[r].kind]
                if not isinstance(u, str) or canonical_unit(u) not in allowed:
                    raise DataError(
                        f"{where}: [columns.units] {r} = {u!r}: unknown unit for "
                        f"{ROLES[r].what}; known units: {', '.join(allowed)}"
                    )
                units[r] = u
            continue
        if role not in ROLES:
            raise DataError(
                f"{where}: [columns] unknown role '{role}'; known roles: {', '.join(ROLES)}"
            )
        if isinstance(value, bool) or not isinstance(value, str | int) or value == "":
            raise DataError(
                f"{where}: [columns] {role} must be a column name (text) or a 0-based index, "
                f"got {value!r}"
            )
        if isinstance(value, int) and value < 0:
            raise DataError(f"{where}: [columns] {role} = {value}: an index counts from 0")
        columns[role] = value
    return columns, units


def _refuse_law(section: str, where: str) -> None:
    """The controller law is chosen per export (``--law``), not kept in the project file:
    the file holds the drive's values (each a number with a unit, a range and a source), and
    ``epid demo`` / ``epid run`` export two laws side by side from one project."""
    from epid.laws.registry import DEFAULT_LAW, choices_text

    raise DataError(
        f"{where}: [{section}] law: the controller law is not a project value; choose it "
        f"with --law ({choices_text()}; default {DEFAULT_LAW}) and remove this key"
    )


def project_from_dict(data: dict[str, Any], where: str = "project") -> Project:
    """Build a :class:`Project` from the parsed TOML mapping, checking every key.

    The result knows which keys the mapping held (``in_file``) and is its own ``base``.

    Parameters
    ----------
    data : dict[str, Any]
        The parsed TOML: sections of keys in SI, ``[sources]`` and ``[columns]``.
    where : str
        The file's name in error messages (and the project's ``file_name``).

    Returns
    -------
    Project
        The checked project.

    Raises
    ------
    DataError
        An unknown section or key, a value out of its range, a ``law`` key, or a malformed
        ``[sources]`` or ``[columns]`` table.
    """
    kwargs: dict[str, Any] = {}
    flat: dict[str, Any] = {}
    for top, body in data.items():
        if top in ("sources", "columns"):
            continue
        if top in ("friction", "controller") and isinstance(body, dict):
            for sub, inner in body.items():
                if top == "controller" and sub == "law":
                    _refuse_law("controller", where)
                flat[f"{top}.{sub}"] = inner
        else:
            flat[top] = body
    in_file: set[str] = set()
    for name, body in flat.items():
        if name not in SECTIONS:
            known = ", ".join(f"[{s}]" for s in (*SECTIONS, "columns", "sources"))
            raise DataError(f"{where}: unknown section [{name}]; known sections: {known}")
        if not isinstance(body, dict):
            raise DataError(f"{where}: [{name}] must be a table of keys")
        attr, cls, default = SECTIONS[name]
        for key, value in body.items():
            if key == "law" and name.startswith("controller"):
                _refuse_law(name, where)
            check_value(cls, name, key, value, where)
        in_file.update(key_of(name, k) for k in body)
        body = with_followers(name, body, default)
        obj = dataclasses.replace(default, **{k: float(v) for k, v in body.items()})
        check_section(name, obj, where)
        kwargs[attr] = obj
    sources = data.get("sources", {})
    if not isinstance(sources, dict):
        raise DataError(f'{where}: [sources] must be a table of "section.key" = "text"')
    for k, v in sources.items():
        check_source(k, v, where)
    if "columns" in data:
        kwargs["columns"], kwargs["column_units"] = _check_columns(data["columns"], where)
    proj = Project(
        **kwargs, sources=dict(sources), in_file=frozenset(in_file), file_name=Path(where).name
    )
    check_project(proj, where)
    return dataclasses.replace(proj, base=proj)


def read_project_bytes(path: Path) -> bytes:
    """The bytes of a project file, which must be a regular file: a device, a FIFO or a
    socket is a UsageError before anything is read (opened without blocking, so a FIFO
    never hangs); a folder, a missing file or a failed read are a DataError.

    Parameters
    ----------
    path : Path
        The project file.

    Returns
    -------
    bytes
        Its content.

    Raises
    ------
    UsageError
        ``path`` is a device, a FIFO or a socket.
    DataError
        ``path`` is a folder, is missing or cannot be read.
    """
    import os
    import stat

    from epid.errors import UsageError

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise DataError(f"{path}: cannot read the project file ({exc})") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise DataError(f"{path}: is a folder, not a project file")
        if not stat.S_ISREG(mode):
            raise UsageError(f"{path} is not a regular file (the project file); give a .toml file")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as exc:
        raise DataError(f"{path}: cannot read the project file ({exc})") from None
    finally:
        os.close(fd)


def read_project_text(path: Path) -> str:
    """The text of a project file (:func:`read_project_bytes`), UTF-8 with or without a
    byte order mark, its line ends read as newlines; bad bytes are a DataError.

    Parameters
    ----------
    path : Path
        The project file.

    Returns
    -------
    str
        Its text, without a byte order mark, CRLF read as LF.

    Raises
    ------
    UsageError, DataError
        As :func:`read_project_bytes`; a DataError too for bytes that are not UTF-8.
    """
    return decode_project(read_project_bytes(path), path)


def decode_project(raw: bytes, path: Path | str) -> str:
    """The text of a project file's bytes (see :func:`read_project_text`).

    Parameters
    ----------
    raw : bytes
        The file's bytes.
    path : Path | str
        The file, named in the error.

    Returns
    -------
    str
        The text, without a byte order mark, CRLF read as LF.

    Raises
    ------
    DataError
        The bytes are not UTF-8.
    """
    try:
        return raw.decode("utf-8-sig").replace("\r\n", "\n")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: cannot read the project file ({exc})") from None


def parse_project(text: str, where: str) -> Project:
    """A :class:`Project` from the text of a project file (``where`` names it in errors).

    Parameters
    ----------
    text : str
        The file's text (TOML).
    where : str
        The file's name in errors.

    Returns
    -------
    Project
        The checked project (:func:`project_from_dict`).

    Raises
    ------
    DataError
        Not valid TOML, or a section, key or value that :func:`project_from_dict` refuses.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{where}: not valid TOML ({exc})") from None
    return project_from_dict(data, where=where)


def load_project(path: Path | None = None, *, allow_missing: bool = True) -> Project:
    """Read a project file; a missing default file means all defaults.

    Which file a command uses is :func:`epid.projectfile.find_project`'s rule; this reads
    one given file.

    Parameters
    ----------
    path : Path | None
        The file, or None for ``./epid.toml``.
    allow_missing : bool
        If False, a missing file that was named explicitly is an error.

    Returns
    -------
    Project
        The file's values (SI), checked; the paper's defaults (``Project()``) when the
        file is missing (and allowed to be).

    Raises
    ------
    DataError
        The file cannot be read, is not valid TOML or holds an unknown or out-of-range
        key, or (``allow_missing`` False) the named file is missing.
    """
    explicit = path is not None
    path = Path(path) if explicit else DEFAULT_PROJECT
    if not path.exists():
        if explicit and not allow_missing:
            raise DataError(
                f"{path}: project file not found; create one with "
                f"'epid params --init --project {path}'"
            )
        return Project()
    return parse_project(read_project_text(path), str(path))
