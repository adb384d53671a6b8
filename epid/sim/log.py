"""The log a simulated experiment returns: :class:`SimLog` and the open-loop column names.

Import-light (no numpy at import time), so :mod:`epid.sim.registry` and the command line can
name it without starting the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["OPEN_LOOP_COLUMNS", "SimLog"]

OPEN_LOOP_COLUMNS = ("t [s]", "u_A [V]", "u_B [V]", "up_A [V]", "up_B [V]", "x [m]")


@dataclass
class SimLog:
    """A simulated log: ``columns`` (header -> array, in file order), ``truth`` (the
    parameters behind it, SI, JSON-safe) and ``summary`` (rows ``(label, value SI, unit)``
    that ``epid simulate`` prints). Closed-loop experiments also fill ``result`` (their
    metrics, SI, JSON-safe; ``epid simulate --json`` puts its keys at the top level) and
    ``trajectory`` (the run itself, for plots).
    """

    name: str
    columns: dict[str, Any]
    truth: dict[str, Any] = field(default_factory=dict)
    summary: list[tuple[str, Any, str]] = field(default_factory=list)
    result: dict[str, Any] = field(default_factory=dict)
    trajectory: Any = None

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))
