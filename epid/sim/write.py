"""Writing simulator logs as CSV files a lab DAQ would produce (the I/O edge of epid.sim)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from epid.sim.log import SimLog

# decimals per column unit: enough to hold the 12-bit quantisation exactly enough
_FORMATS = {"[s]": "%.4f", "[V]": "%.6f", "[m]": "%.7f", "[N]": "%.3f", "[MPa]": "%.4f"}


def format_log(log: SimLog) -> str:
    """The log as CSV text: one header row (names with units), then one row a sample."""
    names = list(log.columns)
    fmts = []
    for n in names:
        unit = n[n.find("[") :] if "[" in n else ""
        fmts.append(_FORMATS.get(unit, "%.6g"))
    data = np.column_stack([log.columns[n] for n in names])
    lines = [",".join(names)]
    fmt_row = ",".join(fmts)
    lines += [fmt_row % tuple(row) for row in data.tolist()]
    return "\n".join(lines) + "\n"


def write_log(log: SimLog, path: Path) -> Path:
    """Write ``log`` to ``path`` (the caller has checked that it may be overwritten)."""
    from epid.paths import write_file

    return write_file(Path(path), format_log(log), "the log")
