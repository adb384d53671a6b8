"""The figure formats ``--plot`` accepts, by file suffix (import-light: no matplotlib).

A path without a suffix is written as PNG under exactly the name given. Only formats that
matplotlib's Agg-based canvases write without extra tools are listed (no pgf, which needs
LaTeX); a test holds the table against matplotlib's own list.
"""

from __future__ import annotations

from pathlib import Path

from epid.errors import UsageError

__all__ = ["FORMATS", "plot_format"]

FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def plot_format(path: Path) -> str:
    """The matplotlib format for ``path``: its suffix, or ``png`` without one.

    Parameters
    ----------
    path : Path
        The figure's file name (``--plot``); the suffix is compared in lower case.

    Returns
    -------
    str
        One of :data:`FORMATS`, e.g. ``"png"``.

    Raises
    ------
    UsageError
        A suffix matplotlib cannot write.
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if not suffix:
        return "png"
    if suffix not in FORMATS:
        raise UsageError(
            f"--plot {path}: cannot write .{suffix} figures; give a name ending in "
            + ", ".join(f".{f}" for f in FORMATS)
        )
    return suffix
