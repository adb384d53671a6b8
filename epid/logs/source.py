"""The log file as bytes and text: read once, decoded once, with the file's own messages.

A regular file is read when needed: a large UTF-8 file only by its first 64 KB (the
dialect is sniffed from them and the table parser opens the file itself), anything else
whole. A FIFO, a pipe or a character device is read once, up to :data:`MAX_STREAM_BYTES`,
and parsed from memory (opening it twice would hang or find it empty).

Text: UTF-8 (with or without a BOM), UTF-16 with a BOM or without one (recognised by its
NUL bytes at every other position), else Latin-1. NUL bytes in the decoded text are binary
data.
"""

from __future__ import annotations

import codecs
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

from epid.errors import DataError

__all__ = ["Source", "open_source", "MAX_STREAM_BYTES"]

#: The most a non-regular file (a FIFO, a pipe) is read.
MAX_STREAM_BYTES = 1 << 30
HEAD_BYTES = 64 * 1024  # bytes sniffed without decoding a large file
_NONBLANK = re.compile(r"\S")


@dataclass
class Source:
    """One log file: ``raw`` holds its bytes once read (always for a non-regular file)."""

    path: Path
    regular: bool
    size: int
    raw: bytes | None = None
    _text: tuple[str, bytes | None, int] | None = field(default=None, repr=False)

    def head(self) -> str | None:
        """The first 64 KB of a large regular UTF-8 file without a BOM, decoded; None for
        anything else (then :meth:`text` gives the whole text)."""
        if not self.regular or self.size <= HEAD_BYTES:
            return None
        try:
            with open(self.path, "rb") as f:
                raw = f.read(HEAD_BYTES)
        except OSError:
            return None
        if raw.startswith((codecs.BOM_UTF8, codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
            return None
        if b"\x00" in raw:
            return None
        try:
            return codecs.getincrementaldecoder("utf-8")().decode(raw, final=False)
        except UnicodeDecodeError:
            return None

    def bytes(self) -> bytes:
        if self.raw is None:
            try:
                self.raw = self.path.read_bytes()
            except OSError as exc:
                raise DataError(
                    f"{self.path}: cannot read the file ({exc.strerror or exc})"
                ) from None
        return self.raw

    def text(self) -> tuple[str, bytes | None, int]:
        """(the whole text, the file's bytes when it is UTF-8, the byte offset of the text
        in them: a BOM's length)."""
        if self._text is None:
            self._text = decode(self.bytes(), self.path)
        return self._text


def open_source(path: Path) -> Source:
    """The file at ``path``; a non-regular file is read here, once.

    Parameters
    ----------
    path : pathlib.Path
        The log file, or a pipe or device (``/dev/stdin``).

    Returns
    -------
    Source
        The file (its size; the bytes, for a non-regular file) to read the text from.

    Raises
    ------
    DataError
        Not found, a folder, unreadable, or a stream longer than MAX_STREAM_BYTES.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise DataError(f"{path}: is a folder, not a log file")
    if stat.S_ISREG(st.st_mode):
        return Source(path, True, st.st_size)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_STREAM_BYTES + 1)
    except OSError as exc:
        raise DataError(f"{path}: cannot read the file ({exc.strerror or exc})") from None
    if len(raw) > MAX_STREAM_BYTES:
        raise DataError(
            f"{path}: more than {MAX_STREAM_BYTES >> 20} MiB from a pipe or device; write the "
            "log to a file first"
        )
    return Source(path, False, len(raw), raw)


def _utf16_without_bom(raw: bytes) -> str | None:
    """'utf-16-le' or 'utf-16-be' when NUL bytes sit at every other position of ASCII text."""
    sample = raw[:4096]
    if len(sample) < 4:
        return None
    even, odd = sample[0::2], sample[1::2]
    ne, no = even.count(0), odd.count(0)
    if no >= 0.9 * len(odd) and ne <= 0.1 * len(even):
        return "utf-16-le"
    if ne >= 0.9 * len(even) and no <= 0.1 * len(odd):
        return "utf-16-be"
    return None


def decode(raw: bytes, path: Path) -> tuple[str, bytes | None, int]:
    """The text of ``raw``; its bytes and the byte offset of the text when it is UTF-8."""
    utf8: bytes | None = None
    skip = 0
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            text = raw.decode("utf-16")
        except UnicodeDecodeError:
            raise DataError(f"{path}: not a text file (bad UTF-16)") from None
    elif b"\x00" in raw and (enc := _utf16_without_bom(raw)) is not None:
        try:
            text = raw.decode(enc)
        except UnicodeDecodeError:
            raise DataError(f"{path}: not a text file (bad UTF-16 without a BOM)") from None
    else:
        try:
            skip = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
            text = raw[skip:].decode("utf-8") if skip else raw.decode("utf-8")
            utf8 = raw
        except UnicodeDecodeError:
            text = raw.decode("latin-1")
    if "\x00" in text:
        raise DataError(f"{path}: not a text log (binary data); export the log as CSV text")
    if _NONBLANK.search(text) is None:
        raise DataError(f"{path}: the file is empty")
    return text, utf8, skip
