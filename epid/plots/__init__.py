"""Figures. This package alone imports matplotlib (with the Agg backend), and lazily.

One module per figure family (``plots/step.py``, ...); each function takes result objects
and arrays, writes a PNG and returns its path. :func:`figure` and :func:`save` are the
shared helpers.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any


class _AsWarning(logging.Handler):
    """matplotlib's log records as EpidWarnings, so the CLI prints them as its own
    ``epid: warning: the figure: ...`` lines (issue 23: matplotlib's logger printed bare
    lines on stderr, e.g. "posx and posy should be finite values")."""

    def emit(self, record: logging.LogRecord) -> None:
        import warnings

        from epid.errors import EpidWarning

        warnings.warn(f"the figure: {record.getMessage()}", EpidWarning, stacklevel=2)


def _route_matplotlib_log() -> None:
    log = logging.getLogger("matplotlib")
    if not any(isinstance(h, _AsWarning) for h in log.handlers):
        handler = _AsWarning(logging.WARNING)
        log.addHandler(handler)
        log.propagate = False  # not also Python's last-resort handler (a bare line)


def pyplot() -> Any:
    """matplotlib.pyplot with the non-interactive Agg backend (imported on first use);
    matplotlib's warnings in its log become EpidWarnings."""
    _route_matplotlib_log()  # before the import: its font-cache note is logged then
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(nrows: int = 1, ncols: int = 1, **kwargs: Any) -> tuple[Any, Any]:
    """A new figure and its axes, sized for a report page."""
    plt = pyplot()
    kwargs.setdefault("figsize", (8, 2.6 * nrows + 0.8))
    kwargs.setdefault("constrained_layout", True)
    return plt.subplots(nrows, ncols, **kwargs)


def save(fig: Any, path: Path) -> Path:
    """Write ``fig`` at 110 dpi to exactly ``path`` and close it.

    The format is the suffix's (PNG without one, :func:`epid.plots.formats.plot_format`).
    """
    from epid.paths import temporary_beside
    from epid.plots.formats import plot_format

    path = Path(path)
    try:
        with temporary_beside(path, "the figure") as tmp:  # a full disk leaves no half file
            fig.savefig(tmp, dpi=110, format=plot_format(path))
    finally:
        pyplot().close(fig)
    return path
