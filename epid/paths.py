"""What a path epid reads or writes may be, and how a file is written (the I/O edge).

The rules (README, "Files epid reads and writes"):

- every file epid reads or writes (``--project``, ``$EPID_PROJECT``, ``--out``, ``--plot``,
  the ``--save`` target, the files of an export folder) is a regular file or a missing
  one; a device, a FIFO, a socket, or a name with a component over 255 bytes is a usage
  error (exit 2) before anything is opened (:func:`check_kind`), so a FIFO never blocks
  and a device is never read or replaced;
- an output is written to a temporary file of a unique name in its folder, then renamed
  onto its name (:func:`write_file`): a failed write (a full disk) leaves the old file or
  none, never a truncated one, and is a one-line DataError;
- a symbolic link given as an output (``--out``, ``--plot``, a file of an export folder) is
  replaced by the new file, never written through: a write never leaves the folder it
  targets (an existing link, dangling or not, needs ``--force`` as a file would). The
  project file is the one exception, by design: a symlinked ``epid.toml`` is edited
  where it points (:mod:`epid.projectfile`), and that file must be a regular one.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from pathlib import Path

from epid.errors import DataError, UsageError

__all__ = ["NAME_MAX", "check_kind", "check_name", "kind", "write_file"]

NAME_MAX = 255  # bytes in one path component (Linux, macOS, Windows)

_KINDS = {
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFSOCK: "a socket",
}


def check_name(path: Path | str, what: str) -> None:
    """A UsageError when a component of ``path`` is longer than :data:`NAME_MAX` bytes.

    Parameters
    ----------
    path : Path | str
        The path to check.
    what : str
        What the path is for, named in the error (``"the project file"``).

    Raises
    ------
    UsageError
        A component of ``path`` is longer than :data:`NAME_MAX` bytes (UTF-8).
    """
    for part in Path(path).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise UsageError(
                f"{str(path)[:60]}...: a name in the path of {what} is "
                f"{len(os.fsencode(part))} bytes long (at most {NAME_MAX}); give a shorter one"
            )


def kind(path: Path | str, *, follow: bool = True) -> str | None:
    """What ``path`` is: None (missing, or a dangling link when ``follow``), "file",
    "folder", "symlink" (only when not ``follow``) or one of the special kinds ("a
    character device", "a FIFO (named pipe)", ...).

    Parameters
    ----------
    path : Path | str
        The path to look at (nothing is opened).
    follow : bool
        Follow a symlink (``os.stat``); else look at the link itself (``os.lstat``).

    Returns
    -------
    str | None
        None, ``"file"``, ``"folder"``, ``"symlink"`` or the special kind's name; None too
        when there is no permission to look.

    Raises
    ------
    UsageError
        The path is too long for the system, or a loop of symbolic links.
    """
    try:
        st = os.stat(path) if follow else os.lstat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        return None
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            short = str(path)[:60]
            raise UsageError(f"{short}...: the path is too long; give a shorter one") from None
        if exc.errno == errno.ELOOP:
            raise UsageError(f"{path}: a loop of symbolic links; fix or remove it") from None
        return None  # no permission to look: the open that follows says so
    mode = stat.S_IFMT(st.st_mode)
    if mode == stat.S_IFREG:
        return "file"
    if mode == stat.S_IFDIR:
        return "folder"
    if mode == stat.S_IFLNK:
        return "symlink"
    return _KINDS.get(mode, "not a regular file")


def check_kind(path: Path | str, what: str, *, follow: bool = True) -> str | None:
    """Check ``path`` before any work: a regular file, a folder or missing (or, when not
    ``follow``, a symlink), else a one-line UsageError naming ``what`` it is for.

    Parameters
    ----------
    path : Path | str
        The path to check.
    what : str
        What the path is for, named in the error (``"the project file"``).
    follow : bool
        Follow a symlink (else a symlink is accepted as such).

    Returns
    -------
    str | None
        :func:`kind` of ``path``: None (missing), ``"file"``, ``"folder"`` or ``"symlink"``.

    Raises
    ------
    UsageError
        ``path`` is a device, a FIFO, a socket, has too long a name or is a symlink loop.
    """
    check_name(path, what)
    k = kind(path, follow=follow)
    if k in (None, "file", "folder", "symlink"):
        return k
    raise UsageError(f"{path} is {k}, not a regular file ({what}); give a file name")


def _not_special(path: Path, what: str) -> None:
    """The last guard of a write: the name itself is no device, FIFO or socket (a rename
    onto it would replace the node)."""
    check_kind(path, what, follow=False)


def _mode_for(path: Path) -> int:
    try:
        st = os.lstat(path)
        if stat.S_ISREG(st.st_mode):
            return st.st_mode & 0o7777
    except OSError:
        pass
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_file(path: Path | str, data: str | bytes, what: str = "the file") -> Path:
    """Write ``data`` (text as UTF-8) to ``path``: a temporary file of a unique name in
    its folder, then a rename onto ``path`` (a symlink there is replaced, not followed).

    A failure (a full disk, a folder that refuses files) removes the temporary file,
    leaves ``path`` as it was, and is a DataError naming the path and the reason.

    Parameters
    ----------
    path : Path | str
        The file to write (a symlink there is replaced by the file).
    data : str | bytes
        The content; text is written as UTF-8.
    what : str
        What the file is, named in errors (``"the C source"``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    UsageError
        ``path`` is a device, a FIFO or a socket, or has too long a name.
    DataError
        The write or the rename failed; ``path`` is left as it was.
    """
    raw = data.encode("utf-8") if isinstance(data, str) else data
    with temporary_beside(path, what) as tmp, open(tmp, "wb") as fh:
        fh.write(raw)
    return Path(path)


@contextlib.contextmanager
def temporary_beside(path: Path | str, what: str = "the file"):  # noqa: ANN201
    """A temporary name in ``path``'s folder for a writer that wants a name (matplotlib):
    yields it; renamed onto ``path`` when the block ends, removed when it fails (an
    OSError becomes the DataError of :func:`write_file`)."""
    import tempfile

    path = Path(path)
    _not_special(path, what)
    mode = _mode_for(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name[:200]}.",
                                   suffix=".tmp")  # fmt: skip
        os.close(fd)
    except OSError as exc:
        raise DataError(f"{path}: cannot write {what} ({exc.strerror or exc}); "
                        "choose another folder") from None  # fmt: skip
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise DataError(
                f"{path}: cannot write {what} ({exc.strerror or exc}); nothing was written "
                "there: free some space or choose another path"
            ) from None
        raise
