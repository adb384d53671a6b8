"""How ``--save`` edits the project file, under a lock and atomically.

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
from pathlib import Path

from epid.errors import DataError, UsageError
from epid.params import Project
from epid.paths import check_kind
from epid.projectfile.read import (
    DEFAULT_PROJECT,
    decode_project,
    parse_project,
    read_project_bytes,
)
from epid.projectfile.write import apply_changes, new_project_text, project_changes

__all__ = ["LOCK_TIMEOUT", "check_backup", "check_save_target", "save_project", "write_atomic",
           "write_project_text"]  # fmt: skip

LOCK_TIMEOUT = 60.0  # s: another epid saving into the same file holds the lock this long at most
BACKUP_MARK = "user.epid.backup"  # the extended attribute of a NAME.bak that epid wrote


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
    not write (a user's own file), unless ``force``.

    Parameters
    ----------
    path : Path | str
        The project file to be saved (a symlink: the file it points to has the ``.bak``).
    force : bool
        Allow replacing a ``NAME.bak`` that epid did not write.

    Raises
    ------
    UsageError
        ``path`` exists, its ``NAME.bak`` exists without epid's mark and ``force`` is
        False.
    """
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

    Parameters
    ----------
    target : Path
        The file to replace or create (not a symlink: :func:`check_save_target` resolves it).
    text : str
        The new content, written as UTF-8.
    backup : bool
        Keep the previous file as ``NAME.bak``.
    force : bool
        A ``NAME.bak`` epid did not write may be replaced.

    Raises
    ------
    UsageError
        The ``NAME.bak`` is not epid's and ``force`` is False (:func:`check_backup`).
    OSError
        The write or the rename fails (the target is left as it was).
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
    would block).

    Parameters
    ----------
    path : Path | str
        The project file to save.

    Returns
    -------
    Path
        The file the save writes: ``path``, or the file its symlink chain points to.

    Raises
    ------
    UsageError
        ``path``, the target, its ``.bak`` or its ``.lock`` is a device, a FIFO or a socket.
    """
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
    ``epid.toml``: a write stays in its folder).

    Parameters
    ----------
    path : Path | str
        The project file to replace or create.
    text : str
        Its new content (TOML).
    force : bool
        A ``NAME.bak`` epid did not write may be replaced.
    follow : bool
        Write through a symlink ``path`` (else the link is replaced by the file).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    UsageError
        A special file in the way, or a ``.bak`` that is not epid's without ``force``.
    DataError
        The file cannot be written or its lock is held by another epid.
    """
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

    Parameters
    ----------
    project : Project
        The values (SI) and sources to save; its ``base`` is what was read.
    path : Path | str
        The project file (a symlink is written through); default ``./epid.toml``.
    force : bool
        A ``NAME.bak`` epid did not write may be replaced.

    Returns
    -------
    Path
        ``path`` (as given, even when it is a symlink that was written through).

    Raises
    ------
    DataError
        The file cannot be read, written or locked, or the merged file would not be valid
        (another writer changed a value this one depends on).
    UsageError
        The file, its ``.bak`` or ``.lock`` is a device, a FIFO or a socket, or the
        ``.bak`` is not epid's and ``force`` is False.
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
                apply_changes(doc, project_changes(project))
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
