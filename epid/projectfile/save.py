"""Which project file a command uses, and how ``--save`` edits it.

The lookup rule (:func:`find_project`), the same for every command, ``run`` and ``demo``
included:

1. ``--project PATH``; a path that does not exist is an error (exit 2), not a fallback;
2. else ``$EPID_PROJECT`` (the same: it must exist);
3. else ``./epid.toml``;
4. else the nearest ``epid.toml`` in a parent folder (up to the file system's root, or to
   ``$EPID_PROJECT_CEILING`` when set, as git's ceiling directories: a ceiling that is not
   the working folder or above it does not apply);
5. else none: the paper's defaults (``--save`` then creates ``./epid.toml``).

Saving (:func:`save_project`) edits the file, it does not regenerate it:

- only the values that differ from what was read (``Project.base``) and their
  ``[sources]`` lines are written; every other line, comment, order and format of the user's
  file stays (tomlkit's round trip);
- the read-modify-write runs under a lock (``NAME.lock`` beside the file, filelock), and
  the changes are applied to the file as it is *then*, so two simultaneous saves of
  different values both land;
- the new text goes to a temporary file of a unique name beside the target (never a fixed
  name that could be a user's file or a symlink), is fsynced, and replaces the target by a
  rename; a SIGKILL at any moment leaves either the old file or the new one;
- a symlinked ``epid.toml`` is written through to the file it points to (the link stays);
- the previous file is kept as ``NAME.bak`` beside the target, marked as epid's (the
  extended attribute ``user.epid.backup``); a ``NAME.bak`` without the mark is a user's
  file, which a save replaces only with ``--force`` (a file system without extended
  attributes cannot tell: there the ``.bak`` is replaced, as before);
- the file's line ends (CRLF or LF) and a UTF-8 byte order mark are kept.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from epid.errors import DataError, UsageError
from epid.params import (
    DEFAULT_PROJECT,
    SECTIONS,
    Project,
    decode_project,
    follows_default,
    key_comment,
    parse_project,
    read_project_bytes,
    read_project_text,
)
from epid.paths import check_kind

__all__ = [
    "CEILING_ENV",
    "ENV",
    "LOCK_TIMEOUT",
    "ProjectChoice",
    "check_backup",
    "check_save_target",
    "find_project",
    "new_project_text",
    "open_project",
    "save_project",
    "write_atomic",
    "write_project_text",
]

ENV = "EPID_PROJECT"
CEILING_ENV = "EPID_PROJECT_CEILING"
LOCK_TIMEOUT = 60.0  # s: another epid saving into the same file holds the lock this long at most
NAME = DEFAULT_PROJECT.name
BACKUP_MARK = "user.epid.backup"  # the extended attribute of a NAME.bak that epid wrote


# ------------------------------------------------------------------------------ lookup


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
    """The project a command uses (:func:`find_project`) and the choice, read and checked."""
    choice = find_project(option, cwd=cwd, environ=environ)
    if choice.path is None:
        return Project(), choice
    path = choice.path
    return parse_project(read_project_text(path), str(path)), choice


# ------------------------------------------------------------------------------ saving


def _changes(project: Project) -> dict[str, Any]:
    """What ``project`` changed relative to what was read: values, sources and columns."""
    base = project.base if project.base is not None else Project()
    values: dict[str, float] = {}
    for name, (attr, cls, _) in SECTIONS.items():
        new, old = getattr(project, attr), getattr(base, attr)
        for f in fields(cls):
            key = f"{name}.{f.name}"
            moved = getattr(new, f.name) != getattr(old, f.name)
            resourced = project.sources.get(key) != base.sources.get(key)
            if moved and key not in project.sources and follows_default(new, f.name):
                continue  # F_c following F_s: the file's F_s gives it back
            if moved or (resourced and key in project.sources):
                values[key] = float(getattr(new, f.name))
    sources = {k: v for k, v in project.sources.items() if base.sources.get(k) != v}
    columns = {k: v for k, v in project.columns.items() if base.columns.get(k) != v}
    units = {k: v for k, v in project.column_units.items() if base.column_units.get(k) != v}
    return {"values": values, "sources": sources, "columns": columns, "units": units}


def _table(doc: Any, dotted: str, *, comment: str | None = None) -> Any:
    """The table ``dotted`` ("plant", "friction.loaded") of a tomlkit document, created when
    missing: at the end, before ``[sources]`` (a new sub-table after its siblings)."""
    import tomlkit

    node = doc
    parts = dotted.split(".")
    for i, part in enumerate(parts):
        if part not in node:
            last = i == len(parts) - 1
            t = tomlkit.table(is_super_table=not last)
            if last and comment:
                t.comment(comment)
            if i == 0 and part != "sources" and "sources" in doc:
                sources = doc["sources"]  # a new section goes before [sources], kept last
                doc.remove("sources")
                doc.add(part, t)
                doc.add("sources", sources)
            else:
                node.add(part, t)
        node = node[part]
    return node


def _set(table: Any, key: str, value: Any, comment: str | None) -> None:
    """Set ``key``, keeping an existing key's comment and place; a new key gets ``comment``."""
    import tomlkit
    import tomlkit.items

    if key in table:
        old = table[key]
        item = tomlkit.item(value)
        trivia = getattr(old, "trivia", None)
        if trivia is not None and hasattr(item, "trivia"):
            item.trivia.comment = trivia.comment
            item.trivia.comment_ws = trivia.comment_ws
            item.trivia.indent = trivia.indent
        table[key] = item
        return
    item = tomlkit.item(value)
    if comment and not isinstance(table, tomlkit.items.InlineTable):
        item.comment(comment)
    table[key] = item


def _apply(doc: Any, changes: dict[str, Any]) -> None:
    """Write ``changes`` into the tomlkit document, leaving everything else as it is."""
    for full, value in changes["values"].items():
        section, _, key = full.rpartition(".")
        _set(_table(doc, section), key, value, key_comment(section, key))
    if changes["columns"] or changes["units"]:
        cols = _table(doc, "columns")
        for role, col in changes["columns"].items():
            _set(cols, role, col, None)
        if changes["units"]:
            units = _table(doc, "columns.units")
            for role, unit in changes["units"].items():
                _set(units, role, unit, None)
    if changes["sources"]:
        src = _table(doc, "sources", comment="where each value came from (written by epid)")
        for k in sorted(changes["sources"]):
            _set(src, k, changes["sources"][k], None)


def new_project_text(project: Project) -> str:
    """A new project file holding only what is not a default: the values the project read
    from a file, those a command identified, and those that differ from the default."""
    import tomlkit

    doc = tomlkit.document()
    doc.add(tomlkit.comment("epid project file: values in SI units, keys are the paper's symbols."))
    doc.add(tomlkit.comment("Keys not written here take the paper's defaults ('epid params')."))
    default = Project()
    changes: dict[str, Any] = {"values": {}, "sources": dict(project.sources),
                               "columns": dict(project.columns),
                               "units": dict(project.column_units)}  # fmt: skip
    for name, (attr, cls, _) in SECTIONS.items():
        obj, ref = getattr(project, attr), getattr(default, attr)
        for f in fields(cls):
            key = f"{name}.{f.name}"
            v = getattr(obj, f.name)
            kept = key in project.in_file or key in project.sources
            if kept or (v != getattr(ref, f.name) and not follows_default(obj, f.name)):
                changes["values"][key] = float(v)
    _apply(doc, changes)
    return tomlkit.dumps(doc)


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _replace(dest: Path, data: bytes, mode: int, *, sync: bool = True, mark: bool = False) -> None:
    """Write ``data`` to a new temporary file of a unique name beside ``dest`` (fsync it
    when ``sync``; give it epid's backup mark when ``mark``) and rename it onto ``dest``
    (atomic on POSIX)."""
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if sync:
                os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        if mark:
            with contextlib.suppress(OSError, AttributeError):  # a file system without xattrs
                os.setxattr(tmp, BACKUP_MARK, b"1")
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def backup_of(target: Path) -> Path:
    """``NAME.bak`` beside ``target``."""
    return target.with_name(target.name + ".bak")


def _backup_is_epids(bak: Path) -> bool:
    """Whether a save may replace ``bak``: missing, marked as epid's backup (the extended
    attribute ``user.epid.backup``), or on a file system that cannot tell (no extended
    attributes: as before the mark)."""
    if not os.path.lexists(bak):
        return True
    try:
        os.getxattr(bak, BACKUP_MARK, follow_symlinks=False)
    except AttributeError:
        return True  # no xattrs in this Python (not Linux)
    except OSError as exc:
        return exc.errno != errno.ENODATA  # ENODATA: a file that is not epid's backup
    return True


def check_backup(path: Path | str, force: bool) -> None:
    """A UsageError when the save of ``path`` would replace a ``NAME.bak`` that epid did
    not write (a user's own file), unless ``force``."""
    bak = backup_of(_target(Path(path)))
    if not force and Path(path).exists() and not _backup_is_epids(bak):
        raise UsageError(
            f"{bak} is not a backup epid made, and a save would replace it; move it away, "
            "or pass --force to let the save replace it"
        )


def write_atomic(target: Path, text: str, *, backup: bool = True, force: bool = False) -> None:
    """Replace ``target`` by ``text`` atomically; keep the previous file as ``NAME.bak``
    (marked as epid's: a ``NAME.bak`` without the mark is a user's file, replaced only
    with ``force``, :func:`check_backup`).

    The new text is fsynced before the rename and the folder after it; the backup is a
    copy made first (not fsynced: the target itself is never in a partial state).
    """
    if target.exists():
        mode = target.stat().st_mode & 0o7777
        if backup:
            check_backup(target, force)
            _replace(backup_of(target), target.read_bytes(), mode, sync=False, mark=True)
    else:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    _replace(target, text.encode("utf-8"), mode)
    _fsync_dir(target.parent)


def _target(path: Path) -> Path:
    """The file a save writes: ``path``, or the file a symlink (chain) points to."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def check_save_target(path: Path | str) -> Path:
    """The file a save of ``path`` writes (:func:`_target`), checked: it, its ``.bak``
    and its ``.lock`` are regular files or missing (a UsageError names the one that is a
    device, a FIFO or a socket: a rename onto it would replace the node, opening a FIFO
    would block)."""
    path = Path(path)
    check_kind(path, "the project file")
    target = _target(path)
    check_kind(target, "the project file")
    check_kind(target.with_name(target.name + ".bak"), "the backup of the project file")
    check_kind(target.with_name(target.name + ".lock"), "the lock of the project file")
    return target


@contextlib.contextmanager
def project_lock(target: Path) -> Iterator[None]:
    """Hold ``NAME.lock`` beside ``target`` (filelock) for a read-modify-write."""
    from filelock import FileLock, Timeout

    lock = FileLock(str(target) + ".lock", timeout=LOCK_TIMEOUT)
    try:
        lock.acquire(poll_interval=0.002)  # a second saver waits ms, not filelock's 50 ms
    except Timeout:
        raise DataError(
            f"{target}: another epid has held {target.name}.lock for {LOCK_TIMEOUT:g} s; "
            "wait for it, or remove the lock file if no epid is running"
        ) from None
    try:
        yield
    finally:
        lock.release()


def write_project_text(
    path: Path | str, text: str, *, force: bool = False, follow: bool = True
) -> Path:
    """Replace the project file ``path`` by ``text`` (``epid params --init --force``), by the
    same lock, unique temporary file, fsync, rename, symlink and ``.bak`` rules as a save
    (``force``: a ``NAME.bak`` epid did not write may be replaced). ``follow`` False: a
    symlink ``path`` is replaced by the file, not written through (an output folder's
    ``epid.toml``: a write stays in its folder)."""
    path = Path(path)
    target = check_save_target(path) if follow else path
    if not follow:
        check_kind(path, "the project file", follow=False)
    try:
        with project_lock(target):
            write_atomic(target, text, backup=True, force=force)
    except OSError as exc:
        raise DataError(f"{path}: cannot write the project file ({exc})") from None
    return path


def _like(raw: bytes, text: str) -> str:
    """``text`` with the line ends (CRLF or LF) and the byte order mark of the file it
    edits (``raw``), so a save changes only the values."""
    if b"\r\n" in raw:
        text = text.replace("\r\n", "\n").replace("\n", "\r\n")
    if raw.startswith(b"\xef\xbb\xbf"):
        text = "\ufeff" + text
    return text


def save_project(
    project: Project, path: Path | str = DEFAULT_PROJECT, *, force: bool = False
) -> Path:
    """Save what ``project`` changed into ``path`` (editing it), or create it.

    See the module docstring. An existing file gets only the values that differ from
    ``project.base`` (what was read; the defaults for a project built in code) and their
    ``[sources]`` lines, applied under the lock to the file as it is then. A new file gets
    every value that is not a default.

    Returns
    -------
    Path
        ``path`` (as given, even when it is a symlink that was written through).

    Raises
    ------
    DataError
        The file cannot be read, written or locked, or the merged file would not be valid
        (another writer changed a value this one depends on).
    """
    path = Path(path)
    target = check_save_target(path)
    if target.is_dir():
        raise DataError(f"{path}: is a folder, not a project file")
    try:
        with project_lock(target):
            if target.exists():
                import tomlkit

                raw = read_project_bytes(target)
                text = decode_project(raw, path)
                parse_project(text, str(path))  # the file as it is now must be valid
                doc = tomlkit.parse(text)
                _apply(doc, _changes(project))
                new = tomlkit.dumps(doc)
                if new == text:
                    return path
                parse_project(new, str(path))
                write_atomic(target, _like(raw, new), force=force)
            else:
                write_atomic(target, new_project_text(project), backup=False)
    except OSError as exc:
        raise DataError(f"{path}: cannot write the project file ({exc})") from None
    return path
